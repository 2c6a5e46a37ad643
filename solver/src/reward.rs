//! Rewards as linear combinations of the six base rewards `b(·, g, k)`.
//!
//! Every reward in the system — physical, social, nested — is such a
//! combination (docs/design.md §5), so a reward's state part is six numbers and the
//! solvers evaluate it from the small distance tables on the fly. The action
//! cost is kept apart: it is charged once, for the planning robot's own move.

use std::ops::{Add, Mul, Neg, Sub};

use world::Goal;

/// Discount `γ`.
pub const GAMMA: f32 = 0.95;

/// Action cost `c(a)` of a move; staying is free.
pub const MOVE_COST: f32 = 0.05;

/// Inverse temperature `β` of a modelled robot's Boltzmann policy.
pub const BETA: f32 = 5.0;

/// The state part of a reward: coefficient `coeffs[k * 3 + g]` of `b(·, g, k)`
/// (`g` in [`Goal::ALL`] order, `k` the robot). Kept in `f64` while beliefs
/// combine terms; a solve request carries it as `f32`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reward {
    /// The six coefficients.
    pub coeffs: [f64; 6],
}

impl Reward {
    /// The zero reward.
    pub const ZERO: Reward = Reward { coeffs: [0.0; 6] };

    /// `b(·, goal, robot)` alone.
    pub fn base(goal: Goal, robot: usize) -> Reward {
        let mut coeffs = [0.0; 6];
        coeffs[robot * 3 + goal.index()] = 1.0;
        Reward { coeffs }
    }

    /// `r(·, G, robot) = Σ_{g∈G} b(·, g, robot)`: a robot's physical reward.
    pub fn physical(goals: &[Goal], robot: usize) -> Reward {
        goals.iter().fold(Reward::ZERO, |r, &g| r + Reward::base(g, robot))
    }

    /// The coefficients as a solver takes them.
    pub fn to_f32(self) -> [f32; 6] {
        self.coeffs.map(|c| c as f32)
    }
}

impl Add for Reward {
    type Output = Reward;
    fn add(self, o: Reward) -> Reward {
        Reward {
            coeffs: std::array::from_fn(|i| self.coeffs[i] + o.coeffs[i]),
        }
    }
}

impl Sub for Reward {
    type Output = Reward;
    fn sub(self, o: Reward) -> Reward {
        self + -o
    }
}

impl Neg for Reward {
    type Output = Reward;
    fn neg(self) -> Reward {
        Reward {
            coeffs: self.coeffs.map(|c| -c),
        }
    }
}

impl Mul<f64> for Reward {
    type Output = Reward;
    fn mul(self, k: f64) -> Reward {
        Reward {
            coeffs: self.coeffs.map(|c| c * k),
        }
    }
}

/// `c(a)` for action number `a`.
pub fn action_cost(a: usize, move_cost: f32) -> f32 {
    if a == 0 { 0.0 } else { move_cost }
}
