//! The robots' minds: the 48 hypotheses one robot holds about the other
//! (docs/design.md §4), the nested belief model of a level-l robot and its update
//! (§6), and the social robot that turns beliefs into solve requests and an
//! action every tick.

pub mod args;
pub mod belief;
#[cfg(feature = "process")]
pub mod bus_solver;
pub mod hypothesis;
pub mod plan;
pub mod play;
pub mod social;
#[cfg(feature = "process")]
pub mod wire;

pub use belief::{BeliefNode, Marginals};
pub use hypothesis::Hypothesis;
pub use plan::Plan;
pub use social::{PlannerConfig, SocialRobot, SolveService, TickPlan};
