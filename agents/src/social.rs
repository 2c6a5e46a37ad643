//! The social robot: a level-l planner with its nested belief model.
//!
//! A level-l robot i holds nodes `N_l, …, N_1`: `N_l` is its belief about j,
//! `N_{l−1}` its model of j's belief about i, and so on, alternating. Node
//! `N_m` is about robot `subject(m)` and is updated with that robot's
//! level-(m−1) policies `π^{m−1}(h)`, one per hypothesis `h` it holds.
//!
//! Every tick, for `m = 1..=l` (bottom up), one batch of solves computes
//! `π^{m−1}(h)` for all `h ∈ N_m`, with reward `r(·, G̃_h) + S^{m−1}(h)` and
//! the other robot modelled as `Σ_{h'∈N_{m−1}} P(h') π^{m−2}(h')` (uniform at
//! m = 1). Then robot i solves its own level-l problem against
//! `Σ_{h∈N_l} P(h) π^{l−1}(h)` and acts by argmax Q.

use solver::reward::MOVE_COST;
use solver::{
    Backend, Opponent, Reward, SolveError, SolveRequest, SolveResult, Solver, TableId, WeightedHypothesis,
    linear_combination,
};
use world::{Action, Goal, GroundedInteraction, InteractionKind, RobotSpec};

use crate::belief::{BeliefNode, Marginals};
use crate::hypothesis::Hypothesis;

/// Whatever answers solve requests: the in-process [`Solver`], or (in the
/// multi-process system) a client of the solver process.
pub trait SolveService {
    /// Answers a batch of independent requests, in order.
    fn solve_batch(&mut self, requests: &[SolveRequest]) -> Result<Vec<SolveResult>, SolveError>;
}

impl<B: Backend> SolveService for Solver<B> {
    fn solve_batch(&mut self, requests: &[SolveRequest]) -> Result<Vec<SolveResult>, SolveError> {
        Solver::solve_batch(self, requests)
    }
}

/// Planner settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerConfig {
    /// Value iteration stops at `max|ΔV| < tol` ...
    pub tol: f32,
    /// ... or after this many sweeps.
    pub max_sweeps: u32,
    /// Hypotheses below this posterior are pruned.
    pub prune_threshold: f64,
    /// At most this many hypotheses per node are kept (ties at the cut too).
    pub top_k: usize,
}

impl Default for PlannerConfig {
    fn default() -> PlannerConfig {
        PlannerConfig {
            tol: 1e-4,
            max_sweeps: 200,
            prune_threshold: 1e-3,
            top_k: 16,
        }
    }
}

impl PlannerConfig {
    /// No pruning at all: every node keeps all 48 hypotheses.
    pub fn exact(self) -> PlannerConfig {
        PlannerConfig {
            prune_threshold: 0.0,
            top_k: usize::MAX,
            ..self
        }
    }
}

/// The last solve of one robot-model: what it asked, and what it got.
#[derive(Clone, Debug)]
struct Slot {
    /// The request's content hash without its warm start.
    content: TableId,
    /// The warm start it was asked with.
    warm_start: Option<TableId>,
    /// The table it produced.
    table: TableId,
    /// The policy at the state planned from (the likelihood of the next update).
    policy: [f32; 5],
}

/// What the nested solves of one tick leave for the robot's own solve.
struct NestedSolves {
    /// `S^{l−1}(h)` over the hypotheses of `N_l`.
    social: Vec<Reward>,
    /// `π^{l−1}(h)` over the same hypotheses.
    tables: Vec<TableId>,
    /// Solves asked.
    solves: usize,
    /// Of those, answered from the cache.
    cached: usize,
}

/// One node of the nested model and the policies of its hypotheses.
struct Node {
    /// The robot the hypotheses are about.
    subject: usize,
    belief: BeliefNode,
    slots: Vec<Option<Slot>>,
}

/// What one tick's planning produced.
#[derive(Clone, Debug, PartialEq)]
pub struct TickPlan {
    /// The action chosen.
    pub action: Action,
    /// The robot's own Q at the state, actions 0..4.
    pub q: [f32; 5],
    /// Sweeps and residual of its own solve.
    pub sweeps: u32,
    /// `max|ΔV|` of its own solve's last sweep.
    pub residual: f32,
    /// Solve requests made this tick.
    pub solves: usize,
    /// Of those, answered from the solver's cache.
    pub cached: usize,
}

/// A robot that plans with a Linear Social MDP at level 0..=3.
pub struct SocialRobot {
    me: usize,
    spec: RobotSpec,
    config: PlannerConfig,
    /// `nodes[m − 1]` is `N_m`.
    nodes: Vec<Node>,
    own: Option<Slot>,
}

impl SocialRobot {
    /// Robot `me` (0 yellow, 1 red) with its goals, interactions and level,
    /// starting from uniform beliefs.
    pub fn new(me: usize, spec: RobotSpec, config: PlannerConfig) -> SocialRobot {
        let level = usize::from(spec.level);
        let nodes = (1..=level)
            .map(|m| Node {
                // N_l is about the other robot; subjects alternate downwards.
                subject: if (level - m) % 2 == 0 { 1 - me } else { me },
                belief: BeliefNode::uniform(),
                slots: vec![None; 48],
            })
            .collect();
        SocialRobot {
            me,
            spec,
            config,
            nodes,
            own: None,
        }
    }

    /// Which robot this is.
    pub fn me(&self) -> usize {
        self.me
    }

    /// Its level of reasoning.
    pub fn level(&self) -> u8 {
        self.spec.level
    }

    /// The solve requests its next [`SocialRobot::plan`] makes: one per
    /// hypothesis held in each node, and its own. Before the first tick every
    /// node holds all 48, so this is what the first tick solves cold (the
    /// launcher's progress bar counts towards it).
    pub fn solves_next_plan(&self) -> usize {
        self.nodes.iter().map(|n| n.belief.hypotheses().len()).sum::<usize>() + 1
    }

    /// Its belief about the other robot (`N_l`), if its level is at least 1.
    pub fn belief(&self) -> Option<&BeliefNode> {
        self.nodes.last().map(|n| &n.belief)
    }

    /// The marginals of its belief about the other robot.
    pub fn marginals(&self) -> Option<Marginals> {
        self.belief().map(BeliefNode::marginals)
    }

    /// Plans at dense state `state`: all the nested solves, then its own.
    pub fn plan(&mut self, solver: &mut dyn SolveService, state: u32) -> Result<TickPlan, SolveError> {
        let nested = self.solve_nodes(solver, state)?;
        let (lower_social, lower_tables) = (&nested.social, &nested.tables);
        let reward = Reward::physical(&self.spec.goals, self.me)
            + match self.nodes.last() {
                None => Reward::ZERO,
                Some(top) => social_term(
                    self.spec.level,
                    self.me,
                    &self.spec.goals,
                    &self.spec.social,
                    &top.belief,
                    lower_social,
                ),
            };
        let opponent = match self.nodes.last() {
            None => Opponent::Uniform,
            Some(top) => mixture(&top.belief, lower_tables),
        };
        let request = self.config.request(self.me, reward, opponent, self.own.as_ref(), state);
        let result = solver.solve_batch(std::slice::from_ref(&request))?.remove(0);
        self.own = Some(Slot::of(&request, &result));
        let q = result.q[0];
        Ok(TickPlan {
            action: argmax(&q),
            q,
            sweeps: result.sweeps,
            residual: result.residual,
            solves: nested.solves + 1,
            cached: nested.cached + usize::from(result.cached),
        })
    }

    /// What an observer that does not act does at dense state `state`: the
    /// nested solves that give every belief node the policies its next
    /// [`SocialRobot::observe`] weighs the observed actions with, and not the
    /// robot's own solve. The beliefs it leads to are those of a robot that
    /// plans ([`SocialRobot::plan`] runs the same solves first). Returns the
    /// solves asked and, of those, answered from the cache.
    pub fn infer(&mut self, solver: &mut dyn SolveService, state: u32) -> Result<(usize, usize), SolveError> {
        let nested = self.solve_nodes(solver, state)?;
        Ok((nested.solves, nested.cached))
    }

    /// For `m = 1..=l`, bottom up: one batch of solves for `π^{m−1}(h)`,
    /// `h ∈ N_m`.
    fn solve_nodes(&mut self, solver: &mut dyn SolveService, state: u32) -> Result<NestedSolves, SolveError> {
        let mut solves = 0;
        let mut cached = 0;
        // S^{m−2} and π^{m−2} over the hypotheses of N_{m−1}, bottom up.
        let mut lower_social: Vec<Reward> = Vec::new();
        let mut lower_tables: Vec<TableId> = Vec::new();
        for m in 1..=self.nodes.len() {
            let (below, above) = self.nodes.split_at_mut(m - 1);
            let node = &mut above[0];
            let lower = below.last();
            let subject = node.subject;
            let social: Vec<Reward> = node
                .belief
                .hypotheses()
                .iter()
                .map(|h| match (lower, h.on) {
                    (Some(lower), Some(on)) => {
                        let omega = GroundedInteraction { kind: h.kind, goal: on };
                        social_term(m as u8 - 1, subject, &h.goals, &[omega], &lower.belief, &lower_social)
                    }
                    _ => Reward::ZERO,
                })
                .collect();
            let opponent = match lower {
                None => Opponent::Uniform,
                Some(lower) => mixture(&lower.belief, &lower_tables),
            };
            let mut requests: Vec<SolveRequest> = node
                .belief
                .hypotheses()
                .iter()
                .zip(&social)
                .zip(&node.slots)
                .map(|((h, s), slot)| {
                    let reward = Reward::physical(&h.goals, subject) + *s;
                    self.config
                        .request(subject, reward, opponent.clone(), slot.as_ref(), state)
                })
                .collect();
            let results = solve_node(solver, node.belief.hypotheses(), &node.slots, &mut requests)?;
            solves += results.len();
            cached += results.iter().filter(|r| r.cached).count();
            node.slots = requests
                .iter()
                .zip(&results)
                .map(|(q, r)| Some(Slot::of(q, r)))
                .collect();
            lower_tables = results.iter().map(|r| r.table).collect();
            lower_social = social;
        }
        Ok(NestedSolves {
            social: lower_social,
            tables: lower_tables,
            solves,
            cached,
        })
    }

    /// Updates every node from the joint action taken at the state last
    /// planned from, then prunes. A node whose robot's action was `imposed`
    /// (the world defaulted it to stay) is left as it was: that robot chose nothing.
    pub fn observe(&mut self, actions: [Action; 2], imposed: [bool; 2]) {
        for node in self.nodes.iter_mut().filter(|n| !imposed[n.subject]) {
            let taken = actions[node.subject].index();
            let likelihoods: Vec<f64> = node
                .slots
                .iter()
                .map(|s| f64::from(s.as_ref().expect("observe follows plan").policy[taken]))
                .collect();
            node.belief.update(&likelihoods);
            let keep = node.belief.prune(self.config.prune_threshold, self.config.top_k);
            let mut k = keep.iter();
            node.slots.retain(|_| *k.next().expect("aligned"));
        }
    }
}

impl PlannerConfig {
    /// A request for `robot`'s table; warm-started from the slot's last table
    /// unless the request is the same as last time, which is then repeated
    /// exactly so the solver's cache answers it.
    fn request(
        &self,
        robot: usize,
        reward: Reward,
        opponent: Opponent,
        slot: Option<&Slot>,
        state: u32,
    ) -> SolveRequest {
        let mut request = SolveRequest {
            robot: robot as u8,
            reward: reward.to_f32(),
            move_cost: MOVE_COST,
            opponent,
            warm_start: None,
            tol: self.tol,
            max_sweeps: self.max_sweeps,
            query_states: vec![state],
        };
        if let Some(slot) = slot {
            request.warm_start = if slot.content == request.table_id() {
                slot.warm_start
            } else {
                Some(slot.table)
            };
        }
        request
    }
}

impl Slot {
    fn of(request: &SolveRequest, result: &SolveResult) -> Slot {
        let content = SolveRequest {
            warm_start: None,
            ..request.clone()
        }
        .table_id();
        Slot {
            content,
            warm_start: request.warm_start,
            table: result.table,
            policy: result.policy[0],
        }
    }
}

/// Solves one node's requests, one per hypothesis. A hypothesis with no
/// table of its own yet (tick 0, or the solver was lost) starts from its
/// nearest relative's: the hypothesis of the same goal pair under `none`,
/// solved first, whose table differs from its own only by the social term.
/// A request equal to its relative's is left as it is, so the cache answers
/// it. `requests` are updated to what was asked.
fn solve_node(
    solver: &mut dyn SolveService,
    hypotheses: &[Hypothesis],
    slots: &[Option<Slot>],
    requests: &mut [SolveRequest],
) -> Result<Vec<SolveResult>, SolveError> {
    let relative: Vec<Option<usize>> = hypotheses
        .iter()
        .zip(slots)
        .map(|(h, slot)| {
            if slot.is_some() || h.kind == InteractionKind::None {
                return None;
            }
            hypotheses
                .iter()
                .position(|r| r.goals == h.goals && r.kind == InteractionKind::None)
        })
        .collect();
    let (first, second): (Vec<usize>, Vec<usize>) = (0..requests.len()).partition(|&i| relative[i].is_none());
    let mut results: Vec<Option<SolveResult>> = vec![None; requests.len()];
    for phase in [first, second] {
        for &i in &phase {
            if let Some(j) = relative[i] {
                let table = results[j].as_ref().expect("relatives are solved first").table;
                if requests[i] != requests[j] {
                    requests[i].warm_start = Some(table);
                }
            }
        }
        let asked: Vec<SolveRequest> = phase.iter().map(|&i| requests[i].clone()).collect();
        if asked.is_empty() {
            continue;
        }
        for (&i, result) in phase.iter().zip(solver.solve_batch(&asked)?) {
            results[i] = Some(result);
        }
    }
    Ok(results.into_iter().map(|r| r.expect("every request solved")).collect())
}

/// Robot `me`'s social term toward the robot node `N` is about: the linear
/// combination over `N`'s hypotheses, with `other_social[i]` that robot's
/// level-(level−1) social term under hypothesis `i` (none at level 1).
fn social_term(
    level: u8,
    me: usize,
    my_goals: &[Goal],
    omega: &[GroundedInteraction],
    node: &BeliefNode,
    other_social: &[Reward],
) -> Reward {
    let hypotheses: Vec<WeightedHypothesis> = node
        .hypotheses()
        .iter()
        .zip(node.probs())
        .enumerate()
        .map(|(i, (h, &p))| WeightedHypothesis {
            p,
            goals: h.goals,
            kind: h.kind,
            social: other_social.get(i).copied().unwrap_or(Reward::ZERO),
        })
        .collect();
    linear_combination(level, me, my_goals, omega, &hypotheses)
}

/// `Σ_h P(h) π(h)` as an opponent model.
fn mixture(belief: &BeliefNode, tables: &[TableId]) -> Opponent {
    Opponent::Mixture(
        belief
            .probs()
            .iter()
            .map(|&p| p as f32)
            .zip(tables.iter().copied())
            .collect(),
    )
}

/// The best action, the lowest index among ties.
pub fn argmax(q: &[f32; 5]) -> Action {
    let mut best = 0;
    for a in 1..5 {
        if q[a] > q[best] {
            best = a;
        }
    }
    Action::ALL[best]
}
