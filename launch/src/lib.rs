//! The `lsmdp` command: inspecting worlds and scenarios now; episodes, launch
//! files, supervision, record/replay, load tests and rendering as they land.
//! It may use every crate of the workspace.

pub mod cli;
pub mod render;
mod scenarios_cmd;
mod world_cmd;
