//! The `lsmdp` command: inspecting worlds and scenarios, whole episodes in one
//! process (`play`), single plans (`solve`) and solver benchmarks; launch files,
//! supervision, record/replay and load tests as they land.
//! It may use every crate of the workspace.

mod bench_cmd;
pub mod cli;
pub mod launch_file;
mod play_cmd;
pub mod render;
mod run_cmd;
mod scenarios_cmd;
mod solve_cmd;
pub mod supervisor;
mod world_cmd;
