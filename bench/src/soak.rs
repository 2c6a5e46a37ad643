//! `lsmdp soak`: episodes of `lsmdp run`, each with one of its four
//! processes SIGKILLed at a random moment, checked against the undisturbed
//! episode's record (`lsmdp play`'s): how many completed with a full and
//! equal record, and how long the run took to recover from each kill.

use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use bus_schemas::{Bus, Role};
use serde::Serialize;
use world::EpisodeArgs;

use runtime::Failed;
use runtime::console::emit;

/// `lsmdp soak` flags. The episode's flags are `lsmdp run`'s, with the
/// soak's own defaults in their help (see [`run`]).
#[derive(clap::Args)]
#[command(
    mut_arg("layout", |a| a.help("The layout file or built-in name [default: the built-in tiny world]")),
    mut_arg("levels", |a| a.help("Reasoning levels of yellow and red, each 0..3 [default: 1,0]")),
    mut_arg("ticks", |a| a.help("Ticks to run at most (the end rule may end the episode sooner) [default: 20]")),
)]
pub struct SoakArgs {
    /// Episodes to run, one process killed in each.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    episodes: u32,
    /// The episode [default: the tiny world, levels 1,0, at most 20 ticks].
    #[command(flatten)]
    episode: EpisodeArgs,
    /// The seed of the kill moments [default: from the clock].
    #[arg(long)]
    kill_seed: Option<u64>,
    /// The folder for the episodes' records and logs.
    #[arg(long, value_name = "DIR", default_value = "lsmdp-soak")]
    out: PathBuf,
    /// Also write the report as JSON here.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

/// How long an episode may take before it counts as stalled.
const STALL: Duration = Duration::from_secs(600);

/// The processes a soak kills, as they say hello.
const VICTIMS: [(&str, Role, u32); 4] = [
    ("solver", Role::Solver, 0),
    ("world", Role::World, 0),
    ("yellow", Role::Agent, 0),
    ("red", Role::Agent, 1),
];

/// One disturbed episode.
#[derive(Serialize)]
struct EpisodeReport {
    episode: u32,
    killed: &'static str,
    /// The tick the world had reached when the kill came.
    at_tick: u32,
    /// From the kill to the world's first new tick after the killed process's
    /// replacement said hello, in ms (none if it never came).
    recovery_ms: Option<f64>,
    completed: bool,
    /// The record equals the undisturbed run's (cache hit counts aside).
    equal: bool,
    /// Why not, when not.
    problem: Option<String>,
}

/// The whole soak.
#[derive(Serialize)]
struct SoakReport {
    episodes: u32,
    completed_equal: u32,
    kill_seed: u64,
    recovery_ms_mean: Option<f64>,
    recovery_ms_max: Option<f64>,
    runs: Vec<EpisodeReport>,
}

/// Plays the soak's episodes, each with one process killed at a random moment, and checks each record.
pub fn run(mut args: SoakArgs) -> anyhow::Result<ExitCode> {
    // The soak's own defaults: small and quick, so a hundred episodes take minutes.
    args.episode.layout.get_or_insert_with(|| "tiny".into());
    args.episode.levels.get_or_insert([1, 0]);
    args.episode.ticks.get_or_insert(20);
    // Bad episode flags are refused before anything starts.
    let episode = args.episode.resolve().map_err(runtime::bad_input)?;
    runtime::console::output_folder(&args.out)?;
    emit(&format!(
        "lsmdp soak: {} of {} on {}, levels {},{}, at most {} ticks, one process killed in each; records and logs in {}\n",
        runtime::console::counted(args.episodes as usize, "episode"),
        episode.scenario.name,
        episode.layout_origin,
        episode.scenario.robots[0].level,
        episode.scenario.robots[1].level,
        episode.ticks,
        args.out.display()
    ))?;
    let exe = std::env::current_exe()?;
    let reference = undisturbed(&exe, &args)?;
    let kill_seed = args.kill_seed.unwrap_or_else(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |d| d.as_nanos() as u64)
    });
    let mut moments = world::Draws::new(kill_seed);
    // The ticks the undisturbed episode played: the end rule may end it before --ticks.
    let played = reference.len().saturating_sub(1) as u32;
    let mut runs = Vec::new();
    for k in 0..args.episodes {
        let victim = VICTIMS[moments.below(4) as usize];
        // In the first half, so the kill lands mid-episode.
        let tick = 1 + moments.below(u64::from((played / 2).max(1))) as u32;
        // Up to a millisecond into it: a tick of the tiny world takes about that.
        let delay = Duration::from_micros(moments.below(1000));
        let report = one_episode(&exe, &args, k, victim, tick, delay, &reference)?;
        emit(&episode_line(k, &report, played))?;
        runs.push(report);
    }
    let recoveries: Vec<f64> = runs.iter().filter_map(|r| r.recovery_ms).collect();
    let report = SoakReport {
        episodes: args.episodes,
        completed_equal: runs.iter().filter(|r| r.completed && r.equal).count() as u32,
        kill_seed,
        recovery_ms_mean: (!recoveries.is_empty()).then(|| recoveries.iter().sum::<f64>() / recoveries.len() as f64),
        recovery_ms_max: recoveries.iter().copied().reduce(f64::max),
        runs,
    };
    emit(&format!(
        "soak: {} of {} episodes completed with the undisturbed record; recovery mean {}, max {} (--kill-seed {kill_seed})\n",
        report.completed_equal,
        report.episodes,
        report.recovery_ms_mean.map_or("-".into(), |ms| format!("{ms:.0} ms")),
        report.recovery_ms_max.map_or("-".into(), |ms| format!("{ms:.0} ms")),
    ))?;
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if report.completed_equal < report.episodes {
        return Err(Failed(format!(
            "{} of {} episodes did not complete with the undisturbed record; see {}",
            report.episodes - report.completed_equal,
            report.episodes,
            args.out.display()
        ))
        .into());
    }
    Ok(ExitCode::SUCCESS)
}

/// The record of the undisturbed episode (`lsmdp play`), comparable line by line.
fn undisturbed(exe: &Path, args: &SoakArgs) -> anyhow::Result<Vec<serde_json::Value>> {
    let reference = args.out.join("undisturbed.jsonl");
    let play = Process::new(exe)
        .arg("play")
        .args(args.episode.to_args())
        .arg("--out")
        .arg(&reference)
        .stdout(Stdio::null())
        .status()?;
    if !play.success() {
        bail!("lsmdp play of the undisturbed episode failed");
    }
    world::record::comparable(&std::fs::read_to_string(&reference)?)
        .map_err(|e| anyhow::anyhow!("{}: {e}", reference.display()))
}

/// The line of episode `k`, of an undisturbed episode `played` ticks long.
fn episode_line(k: u32, report: &EpisodeReport, played: u32) -> String {
    format!(
        "episode {:>3}: killed {:<6} at tick {:>3}: {}{}\n",
        k + 1,
        report.killed,
        report.at_tick,
        match (report.completed, report.equal) {
            (true, true) => "completed, record equal".to_string(),
            (true, false) => "completed, record differs".to_string(),
            _ => "did not complete".to_string(),
        },
        match report.recovery_ms {
            Some(ms) => format!(", recovered in {ms:.0} ms"),
            // The kill, on its way, came after the world's last tick: nothing was left to do.
            None if report.at_tick >= played => ", killed after the last tick".to_string(),
            None => String::new(),
        }
    )
}

/// Runs episode `k`, kills `victim` once the world reaches `tick` and `delay`
/// has passed, and reports how it went.
fn one_episode(
    exe: &Path,
    args: &SoakArgs,
    k: u32,
    victim: (&'static str, Role, u32),
    tick: u32,
    delay: Duration,
    reference: &[serde_json::Value],
) -> anyhow::Result<EpisodeReport> {
    let prefix = format!("soak{}_{k}", std::process::id());
    let bus = Bus::join(&prefix, "soak")?;
    let hello = bus.hello_subscriber()?;
    let states = bus.world_state_subscriber()?;
    let out = args.out.join(format!("episode-{k}"));
    let mut child = start_run(exe, args, k, &prefix, &out)?;
    let started = Instant::now();
    let (name, role, robot) = victim;
    let mut report = EpisodeReport {
        episode: k,
        killed: name,
        at_tick: 0,
        recovery_ms: None,
        completed: false,
        equal: false,
        problem: None,
    };
    let mut pid = None;
    let mut seen = 0;
    // When the kill came, and the tick reached then; whether a replacement said hello since.
    let mut killed: Option<(Instant, u32)> = None;
    let mut replaced = false;
    let status = loop {
        // An exit is acted on after what the run sent before it is read.
        let exited = child.try_wait()?;
        while let Some(h) = hello.receive()? {
            if h.role == role as u32 && (role != Role::Agent || h.robot == robot) {
                replaced |= pid.is_some_and(|p| p != h.pid);
                pid.get_or_insert(h.pid);
            }
        }
        while let Some(s) = states.receive()? {
            if let Some((at, last)) = killed
                && replaced
                && report.recovery_ms.is_none()
                && s.tick > last
            {
                report.recovery_ms = Some(at.elapsed().as_secs_f64() * 1e3);
            }
            seen = seen.max(s.tick);
        }
        if let Some(status) = exited {
            break Some(status);
        }
        if started.elapsed() > STALL || !bus.wait(bus_schemas::FALLBACK_POLL) {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        if let (None, Some(p)) = (killed, pid)
            && seen >= tick
        {
            std::thread::sleep(delay);
            let at = Instant::now();
            kill_now(p);
            // States that came while the kill was on its way were published before it.
            while let Some(s) = states.receive()? {
                seen = seen.max(s.tick);
            }
            report.at_tick = seen;
            killed = Some((at, seen));
        }
    };
    drop((hello, states, bus));
    Bus::remove_leftovers(&prefix);
    judge(&mut report, status, killed.is_some(), &out, reference);
    Ok(report)
}

/// `lsmdp run` of episode `k` on bus `prefix`, its record in `out`, its
/// output in `episode-K.log`.
fn start_run(exe: &Path, args: &SoakArgs, k: u32, prefix: &str, out: &Path) -> anyhow::Result<Child> {
    let log = std::fs::File::create(args.out.join(format!("episode-{k}.log")))?;
    Ok(Process::new(exe)
        .arg("run")
        .args(args.episode.to_args())
        .args(["--prefix", prefix, "--out"])
        .arg(out)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()?)
}

/// SIGKILL to `pid` at once: a `kill` process would take milliseconds, ticks a fraction of one.
fn kill_now(pid: u32) {
    if let Some(pid) = i32::try_from(pid).ok().and_then(rustix::process::Pid::from_raw) {
        let _ = rustix::process::kill_process(pid, rustix::process::Signal::KILL);
    }
}

/// Fills in how episode `report` went: `lsmdp run` ended with `status`
/// (none: it stalled), after the kill (`killed`) or not, its record in
/// `out` against the undisturbed `reference`.
fn judge(
    report: &mut EpisodeReport,
    status: Option<std::process::ExitStatus>,
    killed: bool,
    out: &Path,
    reference: &[serde_json::Value],
) {
    report.completed = status.is_some_and(|s| s.success());
    if !killed {
        report.problem = Some("the episode ended before the kill".into());
    } else if !report.completed {
        report.problem = Some(match status {
            None => format!("stalled for {} s", STALL.as_secs()),
            Some(s) => format!("lsmdp run {}", runtime::process::describe(s)),
        });
    } else {
        let record = std::fs::read_to_string(out.join("record.jsonl")).unwrap_or_default();
        match world::record::comparable(&record) {
            Ok(lines) if lines == reference => report.equal = true,
            Ok(_) => report.problem = Some("the record differs from the undisturbed run's".into()),
            Err(e) => report.problem = Some(e.to_string()),
        }
    }
}
