//! `lsmdp run` and `lsmdp launch`: the multi-process system.

use std::path::PathBuf;
use std::process::ExitCode;

use agents::args::{AgentKind, PlannerArgs, PruneArgs};
use world::EpisodeArgs;

use crate::cli::emit;
use crate::launch_file::{DEFAULT_DEADLINE_MS, LaunchFile, RobotChoice};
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
    #[arg(long, default_value_t = DEFAULT_DEADLINE_MS, value_parser = clap::value_parser!(u64).range(1..))]
    deadline_ms: u64,
    /// The folder for the record and every process's log.
    #[arg(long, value_name = "DIR", default_value = "lsmdp-run")]
    out: PathBuf,
    /// The run's iceoryx2 prefix, for tools that attach to it [default: a fresh one].
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: Option<String>,
    /// What plays yellow.
    #[arg(long, value_enum, default_value_t = AgentKind::Social)]
    yellow: AgentKind,
    /// What plays red.
    #[arg(long, value_enum, default_value_t = AgentKind::Social)]
    red: AgentKind,
    /// Yellow's plan file, with --yellow scripted.
    #[arg(long, value_name = "FILE", required_if_eq("yellow", "scripted"))]
    yellow_plan: Option<PathBuf>,
    /// Red's plan file, with --red scripted.
    #[arg(long, value_name = "FILE", required_if_eq("red", "scripted"))]
    red_plan: Option<PathBuf>,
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
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: Option<String>,
}

pub(crate) fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let mut episode = args.episode;
    if args.number.is_some() {
        episode.scenario = args.number;
    }
    for (name, kind, plan) in [
        ("yellow", args.yellow, &args.yellow_plan),
        ("red", args.red, &args.red_plan),
    ] {
        if plan.is_some() && kind != AgentKind::Scripted {
            anyhow::bail!("--{name}-plan is for --{name} scripted, not {}", kind.name());
        }
    }
    let robots =
        [(args.yellow, args.yellow_plan), (args.red, args.red_plan)].map(|(kind, plan)| RobotChoice { kind, plan });
    let file = LaunchFile::standard(episode, args.planner, args.prune, args.deadline_ms, robots);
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
