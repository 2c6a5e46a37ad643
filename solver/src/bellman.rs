//! The Bellman backup of DESIGN.md §5, written once for every backend:
//!
//! `Q_i(s,a_i) = −c(a_i) + Σ_{a_j} ψ̄_j(a_j|s) Σ_{s'} T(s'|s,a_i,a_j) [R̂_i(s') + γ V_i(s')]`
//!
//! over the one or two successors of a joint action (each p = 1/2 when two),
//! `V_i(s) = max_{a_i} Q_i(s,a_i)`. Callers pass `U(s') = R̂_i(s') + γ V_i(s')`
//! so the backup itself is lookups and multiply-adds in a fixed order.
//! Tables are f32; each state's sum is accumulated in f64 and rounded once,
//! which keeps the tables within 1e-6 of exact iteration (f32 accumulation
//! drifts to about 1.3e-6 of the value scale over a solve).

use world::{DistanceTables, Goal, Layout, successor_indices};

use crate::reward::{BETA, action_cost};

/// The 25 joint actions' successors from one state, `[a0 * 5 + a1]`, each as
/// two dense indices (the same one twice when there is a single outcome).
pub type Successors = [[u32; 2]; 25];

/// What the backups need of a layout, computed once: the states that can
/// occur, and the base rewards `b(·, g, k)` per (robot cell, object cell).
#[derive(Clone, Debug)]
pub struct Model {
    layout: Layout,
    cells: u32,
    valid: Vec<u32>,
    /// `base[g][robot * C + object]`.
    base: [Vec<f32>; 3],
}

impl Model {
    /// Enumerates the valid states and tabulates the base rewards of `layout`.
    pub fn new(layout: &Layout) -> Model {
        let distances = DistanceTables::new(layout);
        let c = layout.cells();
        let base = Goal::ALL.map(|g| {
            (0..c * c)
                .map(|i| distances.reward(g, world::Cell((i / c) as u8), world::Cell((i % c) as u8)))
                .collect()
        });
        let valid = (0..layout.num_states())
            .filter(|&s| layout.is_valid(&layout.state(s)))
            .collect();
        Model {
            layout: layout.clone(),
            cells: c as u32,
            valid,
            base,
        }
    }

    /// The layout the model is of.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The valid dense state indices, ascending. Tables hold one entry per
    /// valid state, in this order.
    pub fn valid(&self) -> &[u32] {
        &self.valid
    }

    /// Where state `s` is in [`Model::valid`], if it is valid.
    pub fn position(&self, s: u32) -> Option<usize> {
        self.valid.binary_search(&s).ok()
    }

    /// The positions of dense `states`, or an error naming one that is not valid.
    pub fn positions(&self, states: &[u32]) -> Result<Vec<usize>, crate::SolveError> {
        states
            .iter()
            .map(|&s| {
                self.position(s)
                    .ok_or_else(|| crate::SolveError::Invalid(format!("state {s} is not a valid state of the layout")))
            })
            .collect()
    }

    /// The base-reward table of one goal, `robot * C + object`.
    pub fn base_rewards(&self, goal: Goal) -> &[f32] {
        &self.base[goal.index()]
    }

    /// `R̂(s) = Σ_{k,g} w[k*3+g] · b(s, g, k)`, summed k-major, g-minor.
    pub fn state_reward(&self, w: &[f32; 6], s: u32) -> f32 {
        let c = self.cells;
        let robots = [s / (c * c * c), (s / (c * c)) % c];
        let objects = [(s / c) % c, s % c];
        let mut acc = 0.0f32;
        for (k, robot) in robots.into_iter().enumerate() {
            for g in Goal::ALL {
                let object = objects[g.object().index()];
                acc += w[k * 3 + g.index()] * self.base[g.index()][(robot * c + object) as usize];
            }
        }
        acc
    }

    /// The successors of every joint action from `s`.
    pub fn successors(&self, s: u32) -> Successors {
        successor_indices(&self.layout, s)
    }
}

/// `Q(s, ·)` of the planning `robot` from the successors of `s`, `U` at any
/// state, and the other robot's action distribution `psi` at `s`.
#[inline]
pub fn q_values(succ: &Successors, robot: u8, u: impl Fn(u32) -> f32, psi: &[f32; 5], move_cost: f32) -> [f32; 5] {
    let mut q = [0.0f32; 5];
    for (a_i, q_a) in q.iter_mut().enumerate() {
        let mut acc = 0.0f64;
        for (a_j, &p_j) in psi.iter().enumerate() {
            let [s1, s2] = if robot == 0 {
                succ[a_i * 5 + a_j]
            } else {
                succ[a_j * 5 + a_i]
            };
            acc += f64::from(p_j) * (0.5 * (f64::from(u(s1)) + f64::from(u(s2))));
        }
        *q_a = (acc - f64::from(action_cost(a_i, move_cost))) as f32;
    }
    q
}

/// `max_a Q(s, a)`.
pub fn max_q(q: &[f32; 5]) -> f32 {
    q.iter().copied().fold(f32::NEG_INFINITY, f32::max)
}

/// The Boltzmann policy `ψ(a|s) ∝ exp(β Q(s,a))` (shifted by `max Q` so no
/// exponent overflows).
pub fn boltzmann(q: &[f32; 5]) -> [f32; 5] {
    let top = max_q(q);
    let e = q.map(|x| (BETA * (x - top)).exp());
    let total: f32 = e.iter().sum();
    e.map(|x| x / total)
}

/// The uniform action distribution of a level-0 opponent.
pub const UNIFORM: [f32; 5] = [0.2; 5];
