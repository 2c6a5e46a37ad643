//! `lsmdp run` and `lsmdp launch`: the multi-process system.

use std::path::PathBuf;
use std::process::ExitCode;

use agents::args::{PlannerArgs, PruneArgs};
use world::EpisodeArgs;

use crate::cli::emit;
use crate::launch_file::{DEFAULT_DEADLINE_MS, LaunchFile};
use crate::supervisor::{self, Ending};

/// `lsmdp run` flags.
#[derive(clap::Args)]
pub(crate) struct RunArgs {
    /// The paper scenario, 1..180 (the same as --scenario) [default: 77].
    #[arg(value_name = "SCENARIO", conflicts_with_all = ["scenario", "scenario_file"])]
    number: Option<i64>,
    #[command(flatten)]
    episode: EpisodeArgs,
    #[command(flatten)]
    planner: PlannerArgs,
    #[command(flatten)]
    prune: PruneArgs,
    /// How long the world waits for each robot's action, in ms.
    #[arg(long, default_value_t = DEFAULT_DEADLINE_MS)]
    deadline_ms: u64,
    /// The folder for the record and every process's log.
    #[arg(long, value_name = "DIR", default_value = "lsmdp-run")]
    out: PathBuf,
    /// The run's iceoryx2 prefix, for tools that attach to it [default: a fresh one].
    #[arg(long)]
    prefix: Option<String>,
}

/// `lsmdp launch` flags.
#[derive(clap::Args)]
pub(crate) struct LaunchArgs {
    /// The launch file.
    file: PathBuf,
    /// The folder for the record and every process's log.
    #[arg(long, value_name = "DIR", default_value = "lsmdp-run")]
    out: PathBuf,
    /// The run's iceoryx2 prefix, for tools that attach to it [default: a fresh one].
    #[arg(long)]
    prefix: Option<String>,
}

pub(crate) fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let mut episode = args.episode;
    if args.number.is_some() {
        episode.scenario = args.number;
    }
    let file = LaunchFile::standard(episode, args.planner, args.prune, args.deadline_ms);
    finish(supervisor::run(&file, &args.out, args.prefix.as_deref())?, &args.out)
}

pub(crate) fn launch(args: LaunchArgs) -> anyhow::Result<ExitCode> {
    let file = LaunchFile::load(&args.file)?;
    finish(supervisor::run(&file, &args.out, args.prefix.as_deref())?, &args.out)
}

fn finish(ending: Ending, out: &std::path::Path) -> anyhow::Result<ExitCode> {
    match ending {
        Ending::Completed => {
            emit(&format!(
                "lsmdp run: episode complete; record in {}\n",
                out.join("record.jsonl").display()
            ))?;
            Ok(ExitCode::SUCCESS)
        }
        Ending::Interrupted => Ok(ExitCode::from(130)),
    }
}
