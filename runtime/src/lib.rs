//! Running lsmdp's processes: what a launch file says (`launch_file`), the
//! launcher that starts, watches and restarts a run's processes
//! (`supervisor`), the hosts that serve other hosts' runs (`solver_host`,
//! `robot_host`), and what all of them share: starting and stopping
//! processes (`process`), the restart policy (`restart`), the terminal's
//! lines (`console`, `terminal`).

pub mod cold_start;
mod command_line;
pub mod console;
pub mod launch_file;
pub mod process;
mod progress;
pub mod restart;
pub mod robot_host;
pub mod solver_host;
pub mod supervisor;
pub mod terminal;

pub use console::{BadInput, ExitClass, Failed, bad_input};
