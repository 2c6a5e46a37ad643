//! The `lsmdp` command: inspecting worlds and scenarios, whole episodes in one
//! process (`play`), single plans (`solve`) and solver benchmarks; launch files,
//! supervision, and load tests of the solver; seeing runs (`render`, `view`,
//! `record convert`, `topic`, `runs`, over the `inspect` crate).
//! It may use every crate of the workspace.

mod bench_cmd;
mod bus_bench_cmd;
mod clean_cmd;
pub mod cli;
#[cfg(feature = "eval")]
mod eval_cmd;
pub mod launch_file;
pub mod loadtest;
mod loadtest_cmd;
pub mod measure;
mod play_cmd;
#[cfg(feature = "view")]
mod record_cmd;
pub mod render;
#[cfg(feature = "view")]
mod render_cmd;
mod robot_host;
mod run_cmd;
mod scaling_cmd;
mod scenarios_cmd;
mod serve_cmd;
mod soak_cmd;
mod solve_cmd;
pub mod supervisor;
#[cfg(feature = "view")]
mod topic_cmd;
#[cfg(feature = "view")]
mod view_cmd;
mod world_cmd;
