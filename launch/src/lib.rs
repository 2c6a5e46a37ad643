//! The `lsmdp` command: inspecting worlds and scenarios, whole episodes in one
//! process (`play`), single plans (`solve`) and solver benchmarks; launch files,
//! supervision, and load tests of the solver.
//! It may use every crate of the workspace.

mod bench_cmd;
mod clean_cmd;
pub mod cli;
#[cfg(feature = "eval")]
mod eval_cmd;
pub mod launch_file;
pub mod loadtest;
mod loadtest_cmd;
pub mod measure;
mod play_cmd;
pub mod render;
mod run_cmd;
mod scaling_cmd;
mod scenarios_cmd;
mod soak_cmd;
mod solve_cmd;
pub mod supervisor;
mod world_cmd;
