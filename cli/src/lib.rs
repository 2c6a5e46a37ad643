//! The `lsmdp` command: its flags, and thin adapters from them to the
//! libraries — `runtime` (runs, launch files, hosts), `bench` (benchmarks,
//! load and soak tests), `inspect` (seeing runs), `recognition` (Table 1),
//! and `world`, `agents` and `solver` for what runs in this one process
//! (`play`, `solve`, `world`, `scenarios`).

pub mod app;
mod bench_cmd;
mod clean_cmd;
#[cfg(feature = "eval")]
mod eval_cmd;
mod play_cmd;
#[cfg(feature = "view")]
mod record_cmd;
#[cfg(feature = "view")]
mod render_cmd;
mod run_cmd;
mod scenarios_cmd;
mod serve_cmd;
mod solve_cmd;
#[cfg(feature = "view")]
mod topic_cmd;
#[cfg(feature = "view")]
mod view_cmd;
mod world_cmd;
