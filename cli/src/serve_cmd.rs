//! `lsmdp serve`: this machine as a host of other hosts' runs, over Zenoh.

use std::process::ExitCode;

/// `lsmdp serve` services.
#[derive(clap::Subcommand)]
pub(crate) enum ServeCommand {
    /// A solver host: a solver, and a bridge that serves runs on other hosts over Zenoh.
    Solver(runtime::solver_host::SolverHostArgs),
    /// A robot host: runs the robots that runs on other hosts place here (`host = ENDPOINT`, `run --robot-host`), one run after another.
    Robot(runtime::robot_host::RobotHostArgs),
}

pub(crate) fn run(command: ServeCommand) -> anyhow::Result<ExitCode> {
    match command {
        ServeCommand::Solver(args) => runtime::solver_host::serve(&args),
        ServeCommand::Robot(args) => runtime::robot_host::serve(&args),
    }
}
