//! The math of planning, in one place: rewards as coefficient vectors over the
//! six base rewards (docs/design.md §3), the interaction table `X_l` of ICRA 2022's
//! Table I, and value iteration (§5) behind a [`Backend`] trait, with a
//! multi-threaded CPU backend and a caching front, [`Solver`], that addresses
//! solved tables by the content hash of the request that made them.

pub mod backend;
pub mod bellman;
pub mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod interaction;
pub mod lanes;
pub mod moves;
pub mod queue;
pub mod request;
pub mod reward;
pub mod select;
pub mod solver;

pub use backend::{Backend, SolveError};
pub use cpu::CpuBackend;
pub use interaction::{TermInputs, WeightedHypothesis, interaction_term, linear_combination};
pub use request::{Opponent, SolveRequest, SolveResult, TableId};
pub use reward::Reward;
pub use select::{BackendChoice, BackendOptions, DeviceBudget, ThreadsError, open_backend, parse_mib, parse_threads};
pub use solver::{Solver, SolverStats};
