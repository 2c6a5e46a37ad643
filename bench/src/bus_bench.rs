//! `lsmdp bench bus`: what carrying a solve request costs. Times round trips
//! and throughput of batches the solver answers from its cache (so the
//! transport is what is measured) through iceoryx2 alone (a robot and the
//! solver on one host) and through the Zenoh bridge on the loopback (a
//! robot's host and a solver host), then sets them against a tick of the
//! default episode: its batches per tick times the round trip, over the
//! tick's time.

use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use agents::SocialRobot;
use agents::args::PlannerArgs;
use agents::bus_solver::BusSolver;
use agents::play::play_tick;
use agents::social::SolveService;
use anyhow::Context;
use bus_schemas::{Bus, Hello, MAX_BATCH, Role, Sub};
use solver::{Opponent, SolveError, SolveRequest, SolveResult};
use world::{Episode, Layout};

use crate::measure::cpu_model;
use runtime::console::emit;
use runtime::process::{STOP_GRACE, Starting, await_hello, child_command, fresh_prefix, reap};
use world::layout::LayoutArg;

/// `lsmdp bench bus` flags.
#[derive(clap::Args)]
pub struct BusBenchArgs {
    #[command(flatten)]
    layout: LayoutArg,
    /// Round trips of a one-request batch timed per transport.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u32).range(10..=1_000_000))]
    round_trips: u32,
    /// Full batches (64 requests) timed per transport, for the throughput.
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    batches: u32,
    /// Ticks of the default episode played to find a tick's batches and time (their mean: tick 0, which solves cold, costs most).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=1000))]
    ticks: u32,
}

/// What one transport did.
struct Timing {
    name: &'static str,
    /// Round-trip times of a one-request batch, sorted, in µs.
    round_trips_us: Vec<f64>,
    /// Full batches a second.
    batches_per_s: f64,
}

impl Timing {
    fn quantile(&self, q: f64) -> f64 {
        let i = ((self.round_trips_us.len() - 1) as f64 * q).round() as usize;
        self.round_trips_us[i]
    }

    fn mean(&self) -> f64 {
        self.round_trips_us.iter().sum::<f64>() / self.round_trips_us.len() as f64
    }
}

/// Times solve requests through iceoryx2 alone and through the bridge, and prints the table.
pub fn run(args: BusBenchArgs) -> anyhow::Result<()> {
    let layout = args.layout.load()?;
    let layout_file = args.layout.layout.as_deref().map(|p| p.display().to_string());
    let bin_dir = std::env::current_exe()?
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    emit(&format!(
        "lsmdp bench bus: {}x{} world, {} round trips and {} batches of {MAX_BATCH} per transport, on {} ({} cores)\n",
        layout.width(),
        layout.height(),
        args.round_trips,
        args.batches,
        cpu_model(),
        std::thread::available_parallelism().map_or(1, usize::from)
    ))?;
    let request = bench_request(&layout);
    let mut timings = Vec::new();
    {
        let local = Processes::local_solver(&bin_dir, layout_file.as_deref())?;
        timings.push(time_transport("iceoryx2 alone", &local.bus, &request, &args)?);
    }
    {
        let remote = Processes::solver_host(&bin_dir, layout_file.as_deref())?;
        timings.push(time_transport(
            "iceoryx2 + Zenoh bridge (loopback)",
            &remote.bus,
            &request,
            &args,
        )?);
    }
    emit("\ntransport                           round trip µs: mean    p50    p99   batches/s  requests/s\n")?;
    for t in &timings {
        emit(&format!(
            "{:<36}{:>17.1}{:>7.1}{:>7.1}{:>12.0}{:>12.0}\n",
            t.name,
            t.mean(),
            t.quantile(0.5),
            t.quantile(0.99),
            t.batches_per_s,
            t.batches_per_s * MAX_BATCH as f64
        ))?;
    }
    let (batches, tick_ms) = tick_cost(&layout, args.ticks)?;
    emit(&format!(
        "\na tick of the default episode (scenario {}, levels 2,1, both robots in one process, CPU; the mean of its first {}): {batches:.1} batches, {tick_ms:.1} ms\n",
        world::episode::DEFAULT_SCENARIO,
        args.ticks
    ))?;
    for t in &timings {
        let bus_ms = batches * t.mean() / 1e3;
        emit(&format!(
            "  {:<36} {bus_ms:>8.2} ms of it on the bus ({:.2}%)\n",
            t.name,
            100.0 * bus_ms / tick_ms
        ))?;
    }
    Ok(())
}

/// A request every solver here can take: a robot after the tree, alone; its
/// answer comes from the cache after the first.
fn bench_request(layout: &Layout) -> SolveRequest {
    SolveRequest {
        robot: 0,
        reward: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        move_cost: 0.1,
        opponent: Opponent::Uniform,
        warm_start: None,
        tol: 1e-4,
        max_sweeps: 200,
        query_states: vec![layout.index(&layout.start())],
    }
}

/// Round trips, then full batches, through the solver on `bus`.
fn time_transport(
    name: &'static str,
    bus: &Bus,
    request: &SolveRequest,
    args: &BusBenchArgs,
) -> anyhow::Result<Timing> {
    let mut client = BusSolver::new(bus, Duration::from_secs(60))?;
    let one = std::slice::from_ref(request);
    client.solve_batch(one)?; // solved once; cached from now on
    for _ in 0..args.round_trips / 10 {
        client.solve_batch(one)?; // warm-up
    }
    let mut round_trips_us: Vec<f64> = (0..args.round_trips)
        .map(|_| {
            let started = Instant::now();
            client.solve_batch(one).map(|_| started.elapsed().as_secs_f64() * 1e6)
        })
        .collect::<Result<_, _>>()?;
    round_trips_us.sort_by(f64::total_cmp);
    let full = vec![request.clone(); MAX_BATCH];
    let started = Instant::now();
    for _ in 0..args.batches {
        client.solve_batch(&full)?;
    }
    let batches_per_s = f64::from(args.batches) / started.elapsed().as_secs_f64();
    Ok(Timing {
        name,
        round_trips_us,
        batches_per_s,
    })
}

/// Batches a tick sends (as the bus client chunks them) and a tick's time,
/// over `ticks` ticks of the default episode played in this process.
fn tick_cost(layout: &Layout, ticks: u32) -> anyhow::Result<(f64, f64)> {
    let planner = PlannerArgs {
        backend: solver::BackendChoice::Cpu,
        ..PlannerArgs::default()
    };
    // Pruned as `lsmdp play` and `lsmdp run` prune by default.
    let config = planner.config(Some(&agents::args::PruneArgs::default()));
    let mut solver = planner.local_solver(layout)?;
    let scenario =
        world::scenario::paper_scenario(world::episode::DEFAULT_SCENARIO).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut robots = [0, 1].map(|r| SocialRobot::new(r, scenario.robots[r].clone(), config));
    let mut episode = Episode::new(layout, 0);
    let mut counting = Counting {
        inner: &mut solver,
        batches: 0,
    };
    let started = Instant::now();
    for _ in 0..ticks {
        play_tick(&mut robots, &mut counting, &mut episode)?;
    }
    let tick_ms = started.elapsed().as_secs_f64() * 1e3 / f64::from(ticks);
    Ok((counting.batches as f64 / f64::from(ticks), tick_ms))
}

/// A solver that counts the batches a bus client would send for it.
struct Counting<'a> {
    inner: &'a mut dyn SolveService,
    batches: u64,
}

impl SolveService for Counting<'_> {
    fn solve_batch(&mut self, requests: &[SolveRequest]) -> Result<Vec<SolveResult>, SolveError> {
        self.batches += requests.len().div_ceil(MAX_BATCH) as u64;
        self.inner.solve_batch(requests)
    }
}

/// The processes a measurement talks to, stopped on drop.
struct Processes {
    /// The bus a robot's client joins.
    bus: Bus,
    children: Vec<Child>,
    prefixes: Vec<String>,
}

impl Processes {
    /// A solver on a bus of its own.
    fn local_solver(bin_dir: &Path, layout: Option<&str>) -> anyhow::Result<Processes> {
        let prefix = fresh_prefix();
        let bus = Bus::join(&prefix, "bench-client")?;
        let hello = bus.hello_subscriber()?;
        let mut args = vec!["--prefix".to_string(), prefix.clone(), "--backend".into(), "cpu".into()];
        args.extend(layout.iter().flat_map(|l| ["--layout".to_string(), l.to_string()]));
        let mut p = Processes {
            bus,
            children: Vec::new(),
            prefixes: vec![prefix],
        };
        p.start(&bin_dir.join("lsmdp-solver"), &args, &hello, "the solver", Role::Solver)?;
        Ok(p)
    }

    /// A solver host (`lsmdp serve solver` on a free loopback port) and a
    /// run-side bridge to it on a bus of its own, as two hosts would have.
    fn solver_host(bin_dir: &Path, layout: Option<&str>) -> anyhow::Result<Processes> {
        let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let (host_prefix, run_prefix) = (fresh_prefix(), fresh_prefix());
        let host_bus = Bus::join(&host_prefix, "bench-watcher")?;
        let host_hello = host_bus.hello_subscriber()?;
        let bus = Bus::join(&run_prefix, "bench-client")?;
        let hello = bus.hello_subscriber()?;
        let layout_flag: Vec<String> = layout
            .iter()
            .flat_map(|l| ["--layout".to_string(), l.to_string()])
            .collect();
        let mut serve = vec![
            "serve",
            "solver",
            "--listen",
            &endpoint,
            "--backend",
            "cpu",
            "--prefix",
            &host_prefix,
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        serve.extend(layout_flag.iter().cloned());
        let mut p = Processes {
            bus,
            children: Vec::new(),
            prefixes: vec![host_prefix.clone(), run_prefix.clone()],
        };
        p.start(
            &bin_dir.join("lsmdp"),
            &serve,
            &host_hello,
            "the solver host's bridge",
            Role::Bridge,
        )?;
        let mut bridge = vec![
            "run".to_string(),
            "--prefix".into(),
            run_prefix,
            "--solver".into(),
            endpoint,
        ];
        bridge.extend(layout_flag);
        p.start(
            &bin_dir.join("lsmdp-bridge"),
            &bridge,
            &hello,
            "the run's bridge",
            Role::Solver,
        )?;
        Ok(p)
    }

    fn start(&mut self, exe: &Path, args: &[String], hello: &Sub<Hello>, name: &str, role: Role) -> anyhow::Result<()> {
        let name_of = |n: usize| format!("lsmdp-bench-bus-{}-{n}.log", std::process::id());
        let log = std::env::temp_dir().join(name_of(self.children.len() + self.prefixes.len()));
        let output = std::fs::File::create(&log).with_context(|| format!("{}: cannot create", log.display()))?;
        let mut child = child_command(exe, args, None)?
            .stdin(Stdio::null())
            .stdout(output.try_clone()?)
            .stderr(output)
            .spawn()
            .with_context(|| format!("cannot start {}", exe.display()))?;
        let starting = Starting {
            name,
            role,
            robot: 0,
            log: Some(&log),
        };
        let ready = await_hello(&self.bus, hello, &mut child, &starting);
        self.children.push(child);
        ready.map(drop)
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        // SIGINT: each ends cleanly, a solver host with its own processes.
        for child in &self.children {
            if let Some(pid) = i32::try_from(child.id()).ok().and_then(rustix::process::Pid::from_raw) {
                let _ = rustix::process::kill_process(pid, rustix::process::Signal::INT);
            }
        }
        let deadline = Instant::now() + STOP_GRACE;
        for child in &mut self.children {
            reap(child, deadline);
        }
        for prefix in &self.prefixes {
            Bus::remove_leftovers(prefix);
        }
    }
}
