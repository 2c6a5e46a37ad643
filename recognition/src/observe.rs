//! Observers: what a model believes, tick by tick, about the interactions
//! of a target robot it watches (RECOGNITION.md §3–4).
//!
//! An observer sees the state of each tick (`before`, where model-based ones
//! solve what they need) and then the joint action taken in it (`after`). The
//! LSMDP observer is a non-acting social robot in the other seat
//! ([`agents::SocialRobot::infer`]); inverse planning is the flat Bayesian
//! observer of §4. Both read out a [`Reading`] after every tick.

use agents::belief::bayes_update;
use agents::hypothesis::GOAL_PAIRS;
use agents::{BeliefNode, Marginals, PlannerConfig, SocialRobot, SolveService};
use solver::reward::MOVE_COST;
use solver::{Opponent, Reward, SolveError, SolveRequest, TableId};
use world::{Action, Goal, InteractionKind, RobotSpec};

use crate::protocol::{IpVariant, Robot, TYPES};

/// One tick's posterior over the target's interactions.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    /// `q_t(ξ|g)` per grounding goal (in [`Goal::ALL`] order), or one row
    /// for a model whose output is not grounded.
    pub interaction: Rows,
    /// `P_t(none)`, reported apart.
    pub p_none: f64,
    /// `P_t(g ∈ G̃_k)` per goal, where the model infers goals.
    pub goal_marginal: Option<[f64; 3]>,
    /// `P_t(G̃_k = pair)` per goal pair of [`GOAL_PAIRS`], where known.
    pub goal_pair: Option<[f64; 3]>,
}

/// The interaction rows of a reading.
#[derive(Clone, Debug, PartialEq)]
pub enum Rows {
    /// One distribution over [`TYPES`] per grounding goal.
    Grounded([[f64; 5]; 3]),
    /// One distribution for every slot.
    Ungrounded([f64; 5]),
}

/// Uniform over the five types.
pub const UNIFORM: [f64; 5] = [0.2; 5];

impl Reading {
    /// The reading of belief marginals (a recorded belief's or an
    /// observer's, computed the same way so the two agree bit for bit):
    /// `q(ξ|g) = row_g[ξ] / Σ_{ξ'≠none} row_g[ξ']`, and `P(none)` recovered
    /// from the rows, which all hold `none / (S_g + none)` with `Σ_g S_g + none = 1`:
    /// `P(none) = 1 / (Σ_g 1/row_g[none] − 2)` (0 when a row has none at 0).
    pub fn of_marginals(goals: [f64; 3], rows: &[[f64; 6]; 3], goal_pair: Option<[f64; 3]>) -> Reading {
        let none = InteractionKind::None.index();
        let q = rows.map(|row| social_share(TYPES.map(|k| row[k.index()])));
        let p_none = if rows.iter().any(|r| r[none] <= 0.0) {
            0.0
        } else {
            1.0 / (rows.iter().map(|r| 1.0 / r[none]).sum::<f64>() - 2.0)
        };
        Reading {
            interaction: Rows::Grounded(q),
            p_none,
            goal_marginal: Some(goals),
            goal_pair,
        }
    }

    /// The reading of a belief node, with its goal pairs.
    pub fn of_belief(m: &Marginals) -> Reading {
        Reading::of_marginals(m.goals, &m.interactions, Some(m.goal_pairs))
    }

    /// What a level-0 observer (or a level-0 robot's "belief") says: nothing.
    pub fn uniform() -> Reading {
        Reading::of_belief(&BeliefNode::uniform().marginals())
    }

    /// The distribution a slot grounded on `goal` is read from.
    pub fn row(&self, goal: Goal) -> [f64; 5] {
        match &self.interaction {
            Rows::Grounded(rows) => rows[goal.index()],
            Rows::Ungrounded(row) => *row,
        }
    }
}

/// Normalises `weights` over the five types (uniform when they are all 0).
pub fn social_share(weights: [f64; 5]) -> [f64; 5] {
    let total: f64 = weights.iter().sum();
    if total > 0.0 {
        weights.map(|w| w / total)
    } else {
        UNIFORM
    }
}

/// What watches an episode tick by tick.
pub trait Observer: Send {
    /// Sees the state (dense index) the robots are about to act in.
    fn before(&mut self, solver: &mut dyn SolveService, state: u32) -> Result<(), SolveError>;
    /// Sees the joint action they took (`defaulted`: imposed by the world).
    fn after(&mut self, actions: [Action; 2], defaulted: [bool; 2]);
    /// The posterior now.
    fn reading(&self) -> Reading;
    /// Solves asked so far and, of those, answered from the cache.
    fn cost(&self) -> (usize, usize);
}

/// The LSMDP observer: a level-`level` social robot in the seat of the
/// target's partner that never acts; its top belief node is about the target.
pub struct LsmdpObserver {
    robot: SocialRobot,
    solves: (usize, usize),
}

impl LsmdpObserver {
    /// An observer of `target` at `level` ≥ 1, in the other seat, with the
    /// planner settings the robots used. The seat's own goals and
    /// interactions are never used (it does not act), so none are given.
    pub fn new(target: Robot, level: u8, config: PlannerConfig) -> LsmdpObserver {
        let seat = target.other().index();
        let spec = RobotSpec {
            goals: Vec::new(),
            social: Vec::new(),
            level,
        };
        LsmdpObserver {
            robot: SocialRobot::new(seat, spec, config),
            solves: (0, 0),
        }
    }

    /// The marginals of its belief about the target.
    pub fn marginals(&self) -> Marginals {
        self.robot.marginals().expect("an observer is at level 1 or more")
    }
}

impl Observer for LsmdpObserver {
    fn before(&mut self, solver: &mut dyn SolveService, state: u32) -> Result<(), SolveError> {
        let (asked, cached) = self.robot.infer(solver, state)?;
        self.solves.0 += asked;
        self.solves.1 += cached;
        Ok(())
    }

    fn after(&mut self, actions: [Action; 2], defaulted: [bool; 2]) {
        self.robot.observe(actions, defaulted);
    }

    fn reading(&self) -> Reading {
        Reading::of_belief(&self.marginals())
    }

    fn cost(&self) -> (usize, usize) {
        self.solves
    }
}

/// `(ρ, κ)` of a type in flat inverse planning: the level-1 column of the
/// interaction table (RECOGNITION.md §4). Competition's ρ applies to all of
/// the partner's reward, or under [`IpVariant::SharedGoal`] to the goals
/// both pursue.
fn ip_weights(kind: InteractionKind) -> (f64, f64) {
    match kind {
        InteractionKind::Cooperation => (1.0, 0.0),
        InteractionKind::Conflict | InteractionKind::Competition => (-1.0, 0.0),
        InteractionKind::Coercion => (0.0, 1.0),
        InteractionKind::Exchange | InteractionKind::None => (0.0, 0.0),
    }
}

/// One hypothesis of flat inverse planning: the target's goal pair and type.
#[derive(Clone, Copy, Debug)]
struct IpHypothesis {
    goals: [Goal; 2],
    kind: InteractionKind,
}

/// Flat Bayesian inverse planning (Baker et al. 2009 with Ullman et al. 2009
/// social rewards): 18 hypotheses `(G̃_k, ξ)` about the target, each a plain
/// MDP with reward `(1 + κ_ξ) r(·, G̃_k, k) + ρ_ξ E[r_m] − c`, where `E[r_m]`
/// is the partner's reward under the observer's posterior on its goals
/// (inferred from its own actions with level-0 policies), and the partner
/// acts by its level-0 mixture. Ungrounded: one answer for every slot.
pub struct IpObserver {
    target: usize,
    variant: IpVariant,
    tol: f32,
    max_sweeps: u32,
    hypotheses: Vec<IpHypothesis>,
    probs: Vec<f64>,
    partner_goals: [f64; 3],
    /// Last tick's policies at the state: the partner's per goal pair, the target's per hypothesis.
    partner_policy: [[f32; 5]; 3],
    policy: Vec<[f32; 5]>,
    /// Last tick's tables, for warm starts.
    tables: Vec<Option<TableId>>,
    solves: (usize, usize),
}

impl IpObserver {
    /// An observer of `target`.
    pub fn new(target: Robot, variant: IpVariant, tol: f32, max_sweeps: u32) -> IpObserver {
        let hypotheses: Vec<IpHypothesis> = GOAL_PAIRS
            .iter()
            .flat_map(|&goals| InteractionKind::ALL.map(|kind| IpHypothesis { goals, kind }))
            .collect();
        let n = hypotheses.len();
        IpObserver {
            target: target.index(),
            variant,
            tol,
            max_sweeps,
            probs: vec![1.0 / n as f64; n],
            hypotheses,
            partner_goals: [1.0 / 3.0; 3],
            partner_policy: [[0.2; 5]; 3],
            policy: vec![[0.2; 5]; n],
            tables: vec![None; n],
            solves: (0, 0),
        }
    }

    fn request(
        &self,
        robot: usize,
        reward: Reward,
        opponent: Opponent,
        warm: Option<TableId>,
        state: u32,
    ) -> SolveRequest {
        SolveRequest {
            robot: robot as u8,
            reward: reward.to_f32(),
            move_cost: MOVE_COST,
            opponent,
            warm_start: warm,
            tol: self.tol,
            max_sweeps: self.max_sweeps,
            query_states: vec![state],
        }
    }
}

impl Observer for IpObserver {
    fn before(&mut self, solver: &mut dyn SolveService, state: u32) -> Result<(), SolveError> {
        let (k, m) = (self.target, 1 - self.target);
        // The partner at level 0: one plain MDP per goal pair against a uniform target.
        let partner: Vec<SolveRequest> = GOAL_PAIRS
            .iter()
            .map(|g| self.request(m, Reward::physical(g, m), Opponent::Uniform, None, state))
            .collect();
        let answers = solver.solve_batch(&partner)?;
        self.solves.0 += answers.len();
        self.solves.1 += answers.iter().filter(|a| a.cached).count();
        for (p, a) in self.partner_policy.iter_mut().zip(&answers) {
            *p = a.policy[0];
        }
        let mixture = Opponent::Mixture(
            self.partner_goals
                .iter()
                .zip(&answers)
                .map(|(&w, a)| (w as f32, a.table))
                .collect(),
        );
        let expected_partner = |only: Option<&[Goal; 2]>| {
            GOAL_PAIRS
                .iter()
                .zip(self.partner_goals)
                .fold(Reward::ZERO, |sum, (pair, w)| {
                    let goals: Vec<Goal> = pair
                        .iter()
                        .copied()
                        .filter(|g| only.is_none_or(|o| o.contains(g)))
                        .collect();
                    sum + Reward::physical(&goals, m) * w
                })
        };
        let requests: Vec<SolveRequest> = self
            .hypotheses
            .iter()
            .zip(&self.tables)
            .map(|(h, &warm)| {
                let (rho, kappa) = ip_weights(h.kind);
                let shared = self.variant == IpVariant::SharedGoal && h.kind == InteractionKind::Competition;
                let partner = expected_partner(shared.then_some(&h.goals));
                let reward = Reward::physical(&h.goals, k) * (1.0 + kappa) + partner * rho;
                self.request(k, reward, mixture.clone(), warm, state)
            })
            .collect();
        let results = solver.solve_batch(&requests)?;
        self.solves.0 += results.len();
        self.solves.1 += results.iter().filter(|r| r.cached).count();
        self.policy = results.iter().map(|r| r.policy[0]).collect();
        self.tables = results.iter().map(|r| Some(r.table)).collect();
        Ok(())
    }

    fn after(&mut self, actions: [Action; 2], defaulted: [bool; 2]) {
        let (k, m) = (self.target, 1 - self.target);
        if !defaulted[m] {
            let a = actions[m].index();
            bayes_update(
                &mut self.partner_goals,
                self.partner_policy.iter().map(|p| f64::from(p[a])),
            );
        }
        if !defaulted[k] {
            let a = actions[k].index();
            bayes_update(&mut self.probs, self.policy.iter().map(|p| f64::from(p[a])));
        }
    }

    fn reading(&self) -> Reading {
        let mut by_type = [0.0; 5];
        let mut pairs = [0.0; 3];
        let mut goals = [0.0; 3];
        let mut none = 0.0;
        for (h, &p) in self.hypotheses.iter().zip(&self.probs) {
            let pair = GOAL_PAIRS.iter().position(|g| *g == h.goals).expect("a goal pair");
            pairs[pair] += p;
            for g in h.goals {
                goals[g.index()] += p;
            }
            match crate::protocol::type_index(h.kind) {
                Some(t) => by_type[t] += p,
                None => none += p,
            }
        }
        Reading {
            interaction: Rows::Ungrounded(social_share(by_type)),
            p_none: none,
            goal_marginal: Some(goals),
            goal_pair: Some(pairs),
        }
    }

    fn cost(&self) -> (usize, usize) {
        self.solves
    }
}
