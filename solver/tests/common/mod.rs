//! What the memory tests of both backends ask: a short level-0 solve of red
//! for one goal, against `opponent`.

use solver::reward::MOVE_COST;
use solver::{Opponent, Reward, SolveRequest};
use world::Goal;

/// Red's solve for `goal` against `opponent`, to a loose tolerance.
pub fn request(goal: Goal, opponent: Opponent) -> SolveRequest {
    SolveRequest {
        robot: 1,
        reward: Reward::physical(&[goal], 1).to_f32(),
        move_cost: MOVE_COST,
        opponent,
        warm_start: None,
        tol: 1e-2,
        max_sweeps: 20,
        query_states: Vec::new(),
    }
}
