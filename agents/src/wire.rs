//! What a robot takes from the world's state messages: the state and the
//! joint action before it, checked. They live here rather than in
//! `lsmdp-agent` so the fuzz targets (`fuzz/`) can call exactly the code the
//! robots run.

use bus_schemas::WorldState;
use world::{Action, Layout, State};

/// A world message whose state does not fit the layout: the robot refuses it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the world sent an invalid state: {0}")]
pub struct InvalidWorldState(pub world::state::StateError);

/// The state a world message carries, checked against the layout (a robot's
/// check of what the world publishes).
pub fn state_of(layout: &Layout, msg: &WorldState) -> Result<State, InvalidWorldState> {
    layout.state_from_flat(msg.state).map_err(InvalidWorldState)
}

/// The joint action that led to a world message's state (an action number
/// outside 0..4 reads as a stay).
pub fn last_actions(msg: &WorldState) -> [Action; 2] {
    msg.last_actions.map(|a| Action::from_index(a).unwrap_or(Action::Stay))
}
