//! The command line: clap definitions, dispatch, and the one rule for errors —
//! one line on stderr naming what is wrong, never a panic, and the exit code
//! of the error's class (`runtime::ExitClass`: bad input 2, a failure of the
//! work 1, interrupted 130).

use std::process::ExitCode;

use anyhow::Context;
use clap::Subcommand;

use crate::{bench_cmd, clean_cmd, play_cmd, run_cmd, scenarios_cmd, serve_cmd, solve_cmd, world_cmd};
#[cfg(feature = "view")]
use crate::{record_cmd, render_cmd, topic_cmd, view_cmd};

/// Linear Social MDPs: robots that help, hinder, compete, coerce and trade.
#[derive(clap::Parser)]
#[command(name = "lsmdp", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Look at a gridworld: draw it, step it, measure push distances.
    #[command(subcommand)]
    World(world_cmd::WorldCommand),
    /// The paper's 180 scenarios and scenario files.
    #[command(subcommand)]
    Scenarios(scenarios_cmd::ScenariosCommand),
    /// Run a whole episode with both robots in this process; write a JSON Lines record.
    Play(play_cmd::PlayArgs),
    /// One robot's plan at tick 0 (uniform beliefs, no pruning): Q at a state.
    Solve(solve_cmd::SolveArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(bench_cmd::BenchCommand),
    /// The main job: solver, world and two robots as four processes over iceoryx2.
    Run(Box<run_cmd::RunArgs>),
    /// Run the processes a launch file names (see examples/).
    Launch(run_cmd::LaunchArgs),
    /// Serve runs on other hosts, over Zenoh: `lsmdp serve solver` is a solver host, `lsmdp serve robot` a robot host.
    #[command(subcommand)]
    Serve(serve_cmd::ServeCommand),
    /// Load-test the shared solver with client processes that plan like robots.
    Loadtest(bench::loadtest::LoadtestArgs),
    /// Remove the shared memory of runs that were killed (SIGKILL) and left it behind.
    Clean(clean_cmd::CleanArgs),
    /// Experiments of the paper: recognition accuracy (Table 1).
    #[cfg(feature = "eval")]
    #[command(subcommand)]
    Eval(crate::eval_cmd::EvalCommand),
    /// Episodes with one process killed at a random moment each, checked against the undisturbed record.
    Soak(bench::soak::SoakArgs),
    #[cfg(feature = "view")]
    /// Draw a record as an animated GIF (or one PNG per tick).
    Render(render_cmd::RenderArgs),
    #[cfg(feature = "view")]
    /// Open a record, or a live run, in the web viewer (a local page).
    View(view_cmd::ViewArgs),
    #[cfg(feature = "view")]
    /// Records: convert between JSON Lines and MCAP, or play one on a bus as if live.
    #[command(subcommand)]
    Record(record_cmd::RecordCommand),
    #[cfg(feature = "view")]
    /// A live run's topics: list them, echo one, time one.
    #[command(subcommand)]
    Topic(topic_cmd::TopicCommand),
    #[cfg(feature = "view")]
    /// The runs alive on this machine: prefixes, processes, tick.
    Runs(topic_cmd::RunsArgs),
}

/// Runs `lsmdp` with the process's arguments.
pub fn main() -> ExitCode {
    let cli = match bus_schemas::process::parse_args::<Cli>("lsmdp") {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    let result = match cli.command {
        Command::World(cmd) => world_cmd::run(cmd).map(|()| ExitCode::SUCCESS),
        Command::Scenarios(cmd) => scenarios_cmd::run(cmd).map(|()| ExitCode::SUCCESS),
        Command::Play(args) => play_cmd::run(args).map(|()| ExitCode::SUCCESS),
        Command::Solve(args) => solve_cmd::run(args).map(|()| ExitCode::SUCCESS),
        Command::Bench(cmd) => bench_cmd::run(cmd).map(|()| ExitCode::SUCCESS),
        Command::Run(args) => run_cmd::run(*args),
        Command::Launch(args) => run_cmd::launch(args),
        Command::Serve(cmd) => serve_cmd::run(cmd),
        Command::Loadtest(args) => bench::loadtest::run(args),
        Command::Soak(args) => bench::soak::run(args),
        #[cfg(feature = "eval")]
        Command::Eval(cmd) => crate::eval_cmd::run(cmd).map(|()| ExitCode::SUCCESS),
        Command::Clean(args) => clean_cmd::run(args),
        #[cfg(feature = "view")]
        Command::Render(args) => render_cmd::run(args).map(|()| ExitCode::SUCCESS),
        #[cfg(feature = "view")]
        Command::View(args) => view_cmd::run(args).map(|()| ExitCode::SUCCESS),
        #[cfg(feature = "view")]
        Command::Record(cmd) => record_cmd::run(cmd).map(|()| ExitCode::SUCCESS),
        #[cfg(feature = "view")]
        Command::Topic(cmd) => topic_cmd::run(cmd).map(|()| ExitCode::SUCCESS),
        #[cfg(feature = "view")]
        Command::Runs(args) => topic_cmd::runs(args).map(|()| ExitCode::SUCCESS),
    };
    match result {
        Ok(code) => code,
        // A reader that went away (`lsmdp scenarios list | head`) is no error.
        Err(err) if is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("lsmdp: error: {}", one_line(&format!("{err:#}")));
            ExitCode::from(runtime::ExitClass::of(&err).code())
        }
    }
}

fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.downcast_ref::<std::io::Error>()
        .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
}

fn one_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Refuses to write over the records at `paths` unless `force`: a record is
/// never replaced by accident (as `ros2 bag record` refuses an existing
/// output).
pub fn refuse_to_replace(paths: &[std::path::PathBuf], force: bool) -> anyhow::Result<()> {
    match paths.iter().find(|p| p.exists()) {
        Some(p) if !force => Err(runtime::bad_input(format!(
            "{}: a record is already there (pass --force to replace it, or choose another --out)",
            p.display()
        ))),
        _ => Ok(()),
    }
}

/// The first of `STEM` + `extension`, `STEM-2` + `extension`, ... that does
/// not exist: where a record goes when no `--out` is given, as `ros2 bag
/// record` picks a fresh folder, so a second run never meets the first's.
pub fn fresh_path(stem: &str, extension: &str) -> std::path::PathBuf {
    (1u32..)
        .map(|n| match n {
            1 => format!("{stem}{extension}"),
            n => format!("{stem}-{n}{extension}"),
        })
        .map(std::path::PathBuf::from)
        .find(|p| !p.exists())
        .expect("some name is free")
}

/// Parses `X,Y` into two integers (checked against a layout later).
pub fn parse_xy(text: &str) -> Result<[i64; 2], XyFlagError> {
    let parts: Result<Vec<i64>, _> = text.split(',').map(|s| s.trim().parse::<i64>()).collect();
    match parts.as_deref() {
        Ok(&[x, y]) => Ok([x, y]),
        _ => Err(XyFlagError(text.to_string())),
    }
}

/// A cell flag's value that is not two integers.
#[derive(Debug, thiserror::Error)]
#[error("expected X,Y (two integers), got `{0}`")]
pub struct XyFlagError(pub String);

/// Adds the flag's name to an error about its value.
pub fn flag<T, E: std::fmt::Display>(name: &str, result: Result<T, E>) -> anyhow::Result<T> {
    result.map_err(runtime::bad_input).with_context(|| name.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fresh_path_skips_the_names_taken() {
        let dir = std::env::temp_dir().join(format!("lsmdp-fresh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let stem = dir.join("lsmdp-run").display().to_string();
        assert_eq!(fresh_path(&stem, ""), dir.join("lsmdp-run"));
        std::fs::create_dir(dir.join("lsmdp-run")).unwrap();
        std::fs::create_dir(dir.join("lsmdp-run-2")).unwrap();
        assert_eq!(fresh_path(&stem, ""), dir.join("lsmdp-run-3"));
        let play = dir.join("lsmdp-play").display().to_string();
        std::fs::write(dir.join("lsmdp-play.jsonl"), "").unwrap();
        assert_eq!(fresh_path(&play, ".jsonl"), dir.join("lsmdp-play-2.jsonl"));
        assert!(refuse_to_replace(&[dir.join("lsmdp-play.jsonl")], false).is_err());
        assert!(refuse_to_replace(&[dir.join("lsmdp-play.jsonl")], true).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
