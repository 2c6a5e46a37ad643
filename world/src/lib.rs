//! The gridworld of docs/design.md §2 and §3, and the single source of truth for it:
//! cells and layouts, the state of (robot 0, robot 1, water can, log) and its
//! dense index, the dynamics of one tick, the three goals, the push-distance
//! tables with their base rewards, and the scenario files that say who wants what.
//!
//! Every other crate asks this one how the world behaves; nothing here knows
//! about planning or processes, and only [`wire`] (the world process's checks
//! of what it receives) about the bus.

pub mod cell;
pub mod distance;
pub mod dynamics;
pub mod end;
pub mod entity;
pub mod episode;
pub mod flag;
pub mod goal;
pub mod input_error;
pub mod layout;
pub mod record;
pub mod rng;
pub mod scenario;
pub mod state;
#[cfg(feature = "process")]
pub mod wire;

pub use cell::{Action, Cell};
pub use distance::DistanceTables;
pub use dynamics::{ClashDraw, Draws, Outcome, Outcomes, step, successor_indices};
pub use end::{EndReason, EndRule, EndWatch};
pub use entity::{Landmark, Object};
pub use episode::{Episode, EpisodeArgs, ResolvedEpisode, TickOutcome};
pub use goal::Goal;
pub use input_error::InputError;
pub use layout::Layout;
pub use scenario::{GroundedInteraction, InteractionKind, RobotSpec, Scenario};
pub use state::{State, StateError};
