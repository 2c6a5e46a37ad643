//! `lsmdp loadtest`: a solver (started, or attached to) and N client
//! processes (`lsmdp-loadclient`) that each play a social robot against it;
//! a live progress line from the solver's counters, then the summary of
//! `crate::loadtest`, or with `--sweep-clients` one line per client count.

use std::fs::File;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, ExitCode, Stdio};
use std::time::{Duration, Instant};

use agents::args::PlannerArgs;
use anyhow::Context;
use bus_schemas::{Bus, Role, SolverStatsMsg, Sub};
use runtime::process::{RunCommands, child_command};
use solver::BackendChoice;

use crate::loadtest_report::{ClientFailure, ClientReport, SolverSide, Summary};
use runtime::Failed;
use runtime::console::emit;
use world::layout::LayoutArg;

/// `lsmdp loadtest` flags.
#[derive(clap::Args)]
pub struct LoadtestArgs {
    /// Client processes.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=24))]
    clients: u32,
    /// How long the clients send, in seconds ...
    #[arg(long, default_value_t = 10.0, value_parser = parse_seconds)]
    duration: f64,
    /// ... or how many batches each client sends.
    #[arg(long, conflicts_with = "duration", value_parser = clap::value_parser!(u64).range(1..))]
    requests: Option<u64>,
    #[command(flatten)]
    layout: LayoutArg,
    /// A mix file: `levels = [0, 1, 2]`, the clients' levels in turn [default: 0, 1].
    #[arg(long, value_name = "FILE")]
    mix: Option<PathBuf>,
    /// The solver's backend: auto, cpu or wgpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// Solver threads (0: one per core).
    #[arg(long, default_value_t = 0, value_parser = solver::parse_threads)]
    threads: usize,
    /// Batches the solver lets wait before it answers busy.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..))]
    queue_capacity: u32,
    /// Use the solver already serving on this bus prefix instead of starting one.
    #[arg(long, value_name = "PREFIX", value_parser = bus_schemas::parse_prefix)]
    attach: Option<String>,
    /// Also write the summary as JSON here.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Rogue clients beside the others, each sending the longest batches the
    /// solver takes (64 plain solves of 10,000 sweeps), one after another,
    /// until the others end: the solver's round budget should keep them
    /// from delaying the others by more than a round.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=4))]
    rogue: u32,
    /// Run once per client count and print throughput and p99 against it.
    #[arg(long, value_name = "N,N,...", value_delimiter = ',', conflicts_with = "clients",
          value_parser = clap::value_parser!(u32).range(1..=24))]
    sweep_clients: Option<Vec<u32>>,
}

fn parse_seconds(text: &str) -> Result<f64, world::flag::FlagValueError> {
    world::flag::number(
        text,
        |s: &f64| *s > 0.0 && s.is_finite(),
        "a positive number of seconds",
    )
}

/// The clients' levels, in turn.
fn mix_levels(path: Option<&Path>) -> anyhow::Result<Vec<u8>> {
    let Some(path) = path else {
        return Ok(vec![0, 1]);
    };
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| world::InputError::unreadable(&origin, &e))?;
    Ok(crate::loadtest_report::parse_mix(&text, &origin)?)
}

/// Runs the load test (or one per client count of `--sweep-clients`) and prints its summary.
pub fn run(args: LoadtestArgs) -> anyhow::Result<ExitCode> {
    let levels = mix_levels(args.mix.as_deref())?;
    args.layout.load()?; // a bad layout is refused before anything starts
    let counts = args.sweep_clients.clone().unwrap_or_else(|| vec![args.clients]);
    let mut summaries = Vec::new();
    for &clients in &counts {
        summaries.push(one_test(&args, clients, &levels)?);
    }
    if args.sweep_clients.is_some() {
        emit(&sweep_table(&summaries))?;
    } else {
        emit(&summaries[0].render())?;
    }
    if let Some(out) = &args.out {
        let json = match summaries.as_slice() {
            [one] => serde_json::to_string_pretty(one)?,
            all => serde_json::to_string_pretty(all)?,
        };
        std::fs::write(out, json + "\n").with_context(|| format!("{}: cannot write", out.display()))?;
    }
    let failed: Vec<String> = summaries
        .iter()
        .flat_map(|s| &s.per_client)
        .filter_map(|c| c.failed.as_ref().map(|why| format!("client {}: {why}", c.client)))
        .collect();
    if !failed.is_empty() {
        return Err(Failed(format!(
            "{} of the clients failed ({})",
            failed.len(),
            failed.join("; ")
        ))
        .into());
    }
    Ok(ExitCode::SUCCESS)
}

/// Throughput and latency against client count.
fn sweep_table(summaries: &[Summary]) -> String {
    let first = &summaries[0];
    let mut out = format!(
        "load test sweep on {}, solver {}, on {}\n clients  solves/s   backups/s   p50 ms    p99 ms   busy\n",
        first.layout, first.backend, first.machine
    );
    for s in summaries {
        let all: Vec<f64> = s.latency.values().map(|l| l.p99).collect();
        let p50: Vec<f64> = s.latency.values().map(|l| l.p50).collect();
        let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        out.push_str(&format!(
            " {:>7}  {:>8.1}   {:>9.3e}  {:>7.1}  {:>8.1}  {:>5}\n",
            s.clients,
            s.solves_per_s,
            s.backups_per_s,
            worst(&p50),
            worst(&all),
            s.exchanges.busy
        ));
    }
    out.push_str("(p50 and p99: the worst over the request kinds)\n");
    out
}

/// A solver process this command started.
struct OwnSolver {
    child: Child,
    /// What it serves on, as its hello says.
    backend: String,
    /// The token its commands carry.
    token: u64,
}

/// One load test with `clients` clients.
fn one_test(args: &LoadtestArgs, clients: u32, levels: &[u8]) -> anyhow::Result<Summary> {
    let bin_dir = runtime::process::bin_dir()?;
    let work = std::env::temp_dir().join(format!("lsmdp-loadtest-{}-{clients}", std::process::id()));
    std::fs::create_dir_all(&work).with_context(|| format!("{}: cannot create", work.display()))?;
    let prefix = args
        .attach
        .clone()
        .unwrap_or_else(|| format!("lsmdp_{}_load{clients}_", std::process::id()));
    let bus = Bus::join(&prefix, "loadtest")?;
    let stats = bus.stats_subscriber()?;
    let hello = bus.hello_subscriber()?;
    let mut own = match &args.attach {
        Some(_) if !bus.has_live_node("solver") => {
            // Nothing else is on this bus: what joining it made is ours to remove.
            let alone = bus.live_nodes().len() <= 1;
            drop((stats, hello, bus));
            if alone {
                Bus::remove_leftovers(&prefix);
            }
            let _ = std::fs::remove_dir_all(&work);
            return Err(Failed(format!(
                "no solver is serving on bus prefix {prefix} (an `lsmdp run --prefix {prefix}` starts one)"
            ))
            .into());
        }
        Some(_) => None,
        None => Some(start_solver(args, &bin_dir, &work, &prefix, &hello, &bus)?),
    };
    let result = drive(
        args,
        clients,
        levels,
        &bin_dir,
        &work,
        &prefix,
        &bus,
        &stats,
        own.as_mut(),
    );
    if let Some(solver) = &mut own {
        RunCommands::new(&bus, solver.token)?.stop([&mut solver.child]);
        drop((stats, hello, bus));
        Bus::remove_leftovers(&prefix);
    }
    // The folder's logs are worth keeping only when a client failed (the
    // failure names them).
    if result
        .as_ref()
        .is_ok_and(|s| s.per_client.iter().all(|c| c.failed.is_none()))
    {
        let _ = std::fs::remove_dir_all(&work);
    }
    result
}

fn start_solver(
    args: &LoadtestArgs,
    bin_dir: &Path,
    work: &Path,
    prefix: &str,
    hello: &Sub<bus_schemas::Hello>,
    bus: &Bus,
) -> anyhow::Result<OwnSolver> {
    let log = work.join("solver.log");
    let planner = PlannerArgs {
        backend: args.backend,
        threads: args.threads,
        ..PlannerArgs::default()
    };
    let token = bus_schemas::new_run_token();
    let mut solver_args = vec!["--prefix".to_string(), prefix.to_string()];
    solver_args.extend(planner.solver_args());
    solver_args.extend(["--queue-capacity".to_string(), args.queue_capacity.to_string()]);
    if let Some(layout) = &args.layout.layout {
        solver_args.extend(["--layout".to_string(), layout.display().to_string()]);
    }
    let mut command = child_command(&bin_dir.join("lsmdp-solver"), &solver_args, Some(token))?;
    let output = File::create(&log).with_context(|| format!("{}: cannot create", log.display()))?;
    let mut child = command
        .stdin(Stdio::null())
        .stdout(output.try_clone()?)
        .stderr(output)
        .spawn()
        .with_context(|| format!("cannot start {}", bin_dir.join("lsmdp-solver").display()))?;
    let starting = runtime::process::Starting {
        name: "the solver",
        role: Role::Solver,
        robot: 0,
        log: Some(&log),
    };
    let backend = runtime::process::await_hello(bus, hello, &mut child, &starting)?.detail();
    Ok(OwnSolver { child, backend, token })
}

/// The clients started, each with its number and level, and the rogues
/// (killed when dropped).
type Started = (Vec<(u32, u8, Option<Child>)>, KillOnDrop);

/// Starts `clients` clients, playing `levels` in turn, and the rogues,
/// their reports and logs in `work`.
fn start_clients(
    args: &LoadtestArgs,
    clients: u32,
    levels: &[u8],
    bin_dir: &Path,
    work: &Path,
    prefix: &str,
) -> anyhow::Result<Started> {
    let start = |k: u32, extra: &[String], stdout: Stdio, log: String| -> anyhow::Result<Child> {
        client_command(args, bin_dir, prefix, k)?
            .args(extra)
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(File::create(work.join(log))?)
            .spawn()
            .with_context(|| format!("cannot start {}", bin_dir.join("lsmdp-loadclient").display()))
    };
    let mut children = Vec::new();
    for k in 0..clients {
        let level = levels[k as usize % levels.len()];
        let end = match args.requests {
            Some(n) => ["--batches".to_string(), n.to_string()],
            None => ["--duration-ms".to_string(), ((args.duration * 1e3) as u64).to_string()],
        };
        let extra = [&["--level".to_string(), level.to_string()][..], &end].concat();
        // The report goes to a file, not a pipe: a pipe read only after the
        // client exits fills (64 KiB of latencies) and blocks the client.
        let report = File::create(work.join(format!("client-{k}.json")))?;
        children.push((
            k,
            level,
            Some(start(k, &extra, report.into(), format!("client-{k}.log"))?),
        ));
    }
    let rogue = ["--rogue", "--batches", "1000000"].map(String::from);
    let rogues = (clients..clients + args.rogue)
        .map(|k| start(k, &rogue, Stdio::null(), format!("rogue-{k}.log")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // Rogues end with the others (their batches are abandoned then).
    Ok((children, KillOnDrop(rogues)))
}

/// Starts the clients, shows progress until all have ended, and sums up.
#[allow(clippy::too_many_arguments)]
fn drive(
    args: &LoadtestArgs,
    clients: u32,
    levels: &[u8],
    bin_dir: &Path,
    work: &Path,
    prefix: &str,
    bus: &Bus,
    stats: &Sub<SolverStatsMsg>,
    own: Option<&mut OwnSolver>,
) -> anyhow::Result<Summary> {
    // Counters before the test (an attached solver has served before).
    std::thread::sleep(Duration::from_millis(50));
    let mut first: Option<SolverStatsMsg> = None;
    let mut last: Option<SolverStatsMsg> = None;
    while let Some(s) = stats.receive()? {
        first = Some(*s);
    }
    let (mut children, _rogues) = start_clients(args, clients, levels, bin_dir, work, prefix)?;
    let started = Instant::now();
    let live = std::io::stderr().is_terminal();
    let mut shown = Instant::now();
    let mut reports = Vec::new();
    while children.iter().any(|c| c.2.is_some()) {
        if !bus.wait(bus_schemas::FALLBACK_POLL) {
            for (_, _, child) in &mut children {
                if let Some(c) = child {
                    let _ = c.kill();
                }
            }
            return Err(runtime::console::Interrupted("interrupted".into()).into());
        }
        while let Some(s) = stats.receive()? {
            last = Some(*s);
        }
        // A client still sending a minute after the test's time is stuck: stop it.
        let overdue = args.requests.is_none() && started.elapsed().as_secs_f64() > args.duration + 60.0;
        for (k, level, slot) in &mut children {
            let Some(child) = slot else { continue };
            if overdue {
                let _ = child.kill();
            }
            let Some(status) = child.try_wait()? else { continue };
            reports.push((*k, *level, client_outcome(work, *k, status)));
            *slot = None;
        }
        if shown.elapsed() >= Duration::from_secs(1) {
            shown = Instant::now();
            let line = progress(started.elapsed(), last.as_ref(), first.as_ref());
            if live {
                eprint!("\r{line}\x1b[K");
            } else {
                eprintln!("{line}");
            }
        }
    }
    if live {
        eprintln!();
    }
    reports.sort_by_key(|r| r.0);
    let solver = solver_side(first.unwrap_or_default(), last.unwrap_or_default());
    let backend = match own {
        Some(own) => own.backend.clone(),
        None => format!("attached on {prefix}"),
    };
    let layout = args
        .layout
        .layout
        .as_ref()
        .map_or("the small world".to_string(), |p| p.display().to_string());
    Ok(Summary::new(
        crate::measure::cpu_model(),
        backend,
        layout,
        reports,
        args.rogue,
        solver,
    ))
}

/// What client `k`, ended with `status`, reported in `work`.
fn client_outcome(work: &Path, k: u32, status: std::process::ExitStatus) -> Result<ClientReport, ClientFailure> {
    if !status.success() {
        return Err(ClientFailure::Exited {
            how: runtime::process::describe(status),
            log: work.join(format!("client-{k}.log")),
        });
    }
    std::fs::read_to_string(work.join(format!("client-{k}.json")))
        .map_err(|e| e.to_string())
        .and_then(|out| serde_json::from_str::<ClientReport>(out.trim()).map_err(|e| e.to_string()))
        .map_err(ClientFailure::UnreadableReport)
}

/// The solver's share of the test: its counters at the end less those at the start.
fn solver_side(first: SolverStatsMsg, last: SolverStatsMsg) -> SolverSide {
    SolverSide {
        backups: last.backups.saturating_sub(first.backups),
        table_bytes: last.table_bytes,
        evicted: last.evicted.saturating_sub(first.evicted),
        busy: last.busy.saturating_sub(first.busy),
        abandoned: last.abandoned.saturating_sub(first.abandoned),
    }
}

/// An `lsmdp-loadclient` numbered `k` on `prefix`, on the test's layout,
/// ending with this process.
fn client_command(args: &LoadtestArgs, bin_dir: &Path, prefix: &str, k: u32) -> anyhow::Result<Process> {
    let mut client_args = vec![
        "--prefix".to_string(),
        prefix.to_string(),
        "--client".into(),
        k.to_string(),
    ];
    if let Some(layout) = &args.layout.layout {
        client_args.extend(["--layout".to_string(), layout.display().to_string()]);
    }
    child_command(&bin_dir.join("lsmdp-loadclient"), &client_args, None)
}

/// Child processes killed, and waited for, when it goes.
struct KillOnDrop(Vec<Child>);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The progress line: the solver's counters since the start.
fn progress(elapsed: Duration, last: Option<&SolverStatsMsg>, first: Option<&SolverStatsMsg>) -> String {
    let (Some(now), base) = (last, first.copied().unwrap_or_default()) else {
        return format!("{:>6.1} s  waiting for the first answer", elapsed.as_secs_f64());
    };
    let solves = now.requests.saturating_sub(base.requests);
    format!(
        "{:>6.1} s  {} batches  {} solves ({:.1}/s)  busy {}  errors {}  queued {}",
        elapsed.as_secs_f64(),
        now.batches.saturating_sub(base.batches),
        solves,
        solves as f64 / elapsed.as_secs_f64().max(1e-3),
        now.busy.saturating_sub(base.busy),
        now.errors.saturating_sub(base.errors),
        now.queued
    )
}
