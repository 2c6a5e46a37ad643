//! `lsmdp run` and `lsmdp launch`: the multi-process system.

use std::path::PathBuf;
use std::process::ExitCode;

use agents::args::{AgentKind, PlannerArgs, PruneArgs};
use world::EpisodeArgs;

#[cfg(feature = "view")]
use crate::record_cmd::RecordFormatArg;
#[cfg(feature = "view")]
use crate::view_cmd::LiveViewArgs;
use runtime::console::emit;
use runtime::launch_file::{DEFAULT_DEADLINE_MS, LaunchFile, LaunchProblem, Override, RobotChoice};
use runtime::supervisor::{self, Ending};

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
    #[command(flatten)]
    output: RunOutput,
    /// Solver hosts to use instead of a solver here, comma-separated Zenoh endpoints of `lsmdp serve solver`s (tcp/HOST:7447[,tcp/HOST2:7447]).
    #[arg(long, value_name = "ENDPOINTS", value_delimiter = ',', value_parser = bus_schemas::endpoint::parse_endpoint)]
    solver: Vec<String>,
    /// A Zenoh configuration file (JSON5) for the bridges to the solver and robot hosts: TLS, see docs/user-guide.md.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// A robot on a robot host instead of here: ROBOT=ENDPOINT, such as 1=tcp/10.0.0.3:7448 (`lsmdp serve robot` there); repeat for both.
    #[arg(long, value_name = "ROBOT=ENDPOINT", value_parser = parse_robot_host)]
    robot_host: Vec<(u8, String)>,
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
    /// Replace a value of the file: KEY=VALUE, KEY its dotted path (episode.ticks=20, episode.layout=tiny, 'episode.levels=[1,0]', process.red.kind=human), VALUE TOML or else a string; repeatable, a later one wins.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = Override::parse)]
    overrides: Vec<Override>,
    #[command(flatten)]
    output: RunOutput,
}

/// What `run` and `launch` share: where the run writes, its bus, its live
/// viewer and its record's format.
#[derive(clap::Args)]
struct RunOutput {
    /// The folder for the record and every process's log [default: a fresh
    /// `lsmdp-run`, `lsmdp-run-2`, ...].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace the record already in --out (without it, an existing record is refused).
    #[arg(long)]
    force: bool,
    /// The run's iceoryx2 prefix, for tools that attach to it [default: a fresh one].
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: Option<String>,
    #[cfg(feature = "view")]
    #[command(flatten)]
    view: LiveViewArgs,
    #[cfg(feature = "view")]
    #[command(flatten)]
    record_format: RecordFormatArg,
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
            return Err(runtime::bad_input(format!(
                "--{name}-plan is for --{name} scripted, not {}",
                kind.name()
            )));
        }
    }
    let robots =
        [(args.yellow, args.yellow_plan), (args.red, args.red_plan)].map(|(kind, plan)| RobotChoice { kind, plan });
    let mut file = LaunchFile::standard(episode, args.planner, args.prune, args.deadline_ms, robots)
        .with_remote_solvers(&args.solver);
    for (i, (robot, endpoint)) in args.robot_host.iter().enumerate() {
        if args.robot_host[..i].iter().any(|(r, _)| r == robot) {
            return Err(runtime::bad_input(format!("--robot-host places robot {robot} twice")));
        }
        file = file.with_robot_host(*robot, endpoint);
    }
    file.zenoh_config = args.zenoh_config;
    // Flags, not a file: their mistakes are said as such.
    file.check().map_err(|e| match e {
        LaunchProblem::ZenohWithoutHosts => {
            runtime::bad_input("--zenoh-config is for runs with solvers or robots on other hosts (`host`)")
        }
        other => runtime::bad_input(other),
    })?;
    args.output.run(&file)
}

/// `ROBOT=ENDPOINT`: a robot, 0 or 1, and its robot host's Zenoh endpoint.
fn parse_robot_host(text: &str) -> Result<(u8, String), RobotHostFlagError> {
    let (robot, endpoint) = text
        .split_once('=')
        .ok_or_else(|| RobotHostFlagError::NoEquals(text.to_string()))?;
    let robot = match robot {
        "0" => 0,
        "1" => 1,
        other => return Err(RobotHostFlagError::NoRobot(other.to_string())),
    };
    Ok((robot, bus_schemas::endpoint::parse_endpoint(endpoint)?))
}

/// A `--robot-host` value that is not `ROBOT=ENDPOINT`.
#[derive(Debug, thiserror::Error)]
enum RobotHostFlagError {
    /// No `=` in it.
    #[error("`{0}`: write ROBOT=ENDPOINT, such as 1=tcp/10.0.0.3:7448")]
    NoEquals(String),
    /// A robot other than 0 or 1.
    #[error("`{0}` is not a robot: 0 (yellow) or 1 (red)")]
    NoRobot(String),
    /// An endpoint that is not one.
    #[error(transparent)]
    Endpoint(#[from] bus_schemas::endpoint::EndpointError),
}

pub(crate) fn launch(args: LaunchArgs) -> anyhow::Result<ExitCode> {
    let file = LaunchFile::load_with(&args.file, &args.overrides)?;
    args.output.run(&file)
}

/// What the summary line says of the episode whose record is at `record`.
fn summarize(
    file: &LaunchFile,
    record: &std::path::Path,
) -> anyhow::Result<(world::EndWatch, world::Scenario, world::record::Solves)> {
    let episode = file.episode.resolve().map_err(|e| anyhow::anyhow!(e))?;
    let whole = world::record::WholeRecord::read(record)?;
    let end = world::EndWatch::replay(whole.header.end_rule, &episode.scenario, &episode.layout, &whole.ticks)
        .ok_or_else(|| anyhow::anyhow!("{}: a state off the layout", record.display()))?;
    let solves = whole
        .ticks
        .iter()
        .fold(world::record::Solves::default(), |s, t| s + t.solves[0] + t.solves[1]);
    Ok((end, episode.scenario, solves))
}

impl RunOutput {
    fn run(self, file: &LaunchFile) -> anyhow::Result<ExitCode> {
        let out = match &self.out {
            Some(dir) => dir.clone(),
            None => crate::app::fresh_path("lsmdp-run", ""),
        };
        let records = ["record.jsonl", "record.mcap"].map(|name| out.join(name));
        crate::app::refuse_to_replace(&records, self.force)?;
        let prefix = self.prefix.clone().unwrap_or_else(runtime::process::fresh_prefix);
        let started = std::time::Instant::now();
        let ending = self.supervise(file, &out, &prefix)?;
        match ending {
            Ending::Completed => {
                let record = out.join("record.jsonl");
                let summary = summarize(file, &record);
                #[cfg(feature = "view")]
                let record = self.record_format.finish(&record)?;
                let line = match summary {
                    Ok((end, scenario, solves)) => runtime::terminal::episode_summary(
                        &end,
                        &scenario,
                        solves,
                        started.elapsed().as_secs_f64(),
                        &record,
                    ),
                    Err(e) => format!("done: record in {} ({e})\n", record.display()),
                };
                emit(&format!("lsmdp run: {line}"))?;
                Ok(ExitCode::SUCCESS)
            }
            Ending::Interrupted => Ok(ExitCode::from(130)),
        }
    }

    /// The run, with the live viewer beside it when `--view` asks.
    #[cfg(feature = "view")]
    fn supervise(&self, file: &LaunchFile, out: &std::path::Path, prefix: &str) -> anyhow::Result<Ending> {
        let Some((viewer, mut assembler)) = self.view.start(file, prefix)? else {
            return supervisor::run(file, out, Some(prefix), &mut ());
        };
        emit(&format!("lsmdp run: live viewer at {}\n", viewer.url()))?;
        let ending = supervisor::run(file, out, Some(prefix), &mut crate::view_cmd::LiveWatch(&mut assembler));
        assembler.end(Some(&out.join("record.jsonl")));
        drop(viewer);
        ending
    }

    #[cfg(not(feature = "view"))]
    fn supervise(&self, file: &LaunchFile, out: &std::path::Path, prefix: &str) -> anyhow::Result<Ending> {
        supervisor::run(file, out, Some(prefix), &mut ())
    }
}
