//! `lsmdp bench scaling`: how a robot's planning cost grows with the world
//! and its level. Each row is yellow of the default scenario (77) at level
//! `L` against red at `L − 1`, the default episode's pairing, in an episode
//! played as `lsmdp play` plays it (pruning included): yellow's tick-0 plan
//! (cold, all 48 hypotheses at every node), and the mean of its next warm
//! ticks. On the paper world, only the cold level-0 solve and the level-1
//! tick 0. Every row has its own solver, its own backups and its own peak memory.

use std::io::IsTerminal;
use std::time::Instant;

use agents::SocialRobot;
use agents::args::{PlannerArgs, PruneArgs};
use solver::Backend;
use solver::cpu::available_memory;
use world::{Episode, Layout};

use crate::measure::{cpu_model, peak_memory_mib, reset_peak_memory};
use crate::solver_bench::{PlanCost, robot_of_default_scenario, timed_plan};
use runtime::console::emit;

/// `lsmdp bench scaling` flags.
#[derive(clap::Args)]
pub struct ScalingArgs {
    /// A subset that takes under a minute (25 s on a 2-core Xeon): the tiny
    /// and small worlds, two warm ticks; no medium or paper world.
    #[arg(long)]
    quick: bool,
    /// Warm ticks timed after tick 0 [default: 5; 2 with --quick].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    warm_ticks: Option<u32>,
    #[command(flatten)]
    planner: PlannerArgs,
    #[command(flatten)]
    prune: PruneArgs,
}

/// What one row measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Measure {
    /// Tick 0, then warm ticks.
    Episode,
    /// Tick 0 only.
    TickZero,
}

/// One row of the table.
struct Row {
    world: &'static str,
    level: u8,
    measure: Measure,
}

/// What one row found.
struct Found {
    valid_states: usize,
    setup_seconds: f64,
    tick_zero: PlanCost,
    /// The mean warm tick, if measured.
    warm: Option<PlanCost>,
    peak_mib: Option<f64>,
    /// What the solver ran on.
    backend: String,
}

/// Measures every row of the scaling table and prints it.
pub fn run(mut args: ScalingArgs) -> anyhow::Result<()> {
    let warm_ticks = args.warm_ticks.unwrap_or(if args.quick { 2 } else { 5 });
    // A table cache that holds a tick's tables and the last tick's (its warm
    // starts) on every world: half the memory the solver may use.
    if args.planner.cache_mib.is_none() {
        let memory = args.planner.memory_mib.map(|m| m << 20).or_else(available_memory);
        args.planner.cache_mib = memory.map(|bytes| (bytes / 2) >> 20);
    }
    let rows = rows(args.quick);
    let own_peaks = reset_peak_memory();
    emit(&format!(
        "| world | valid states | level | set-up s | tick 0 s | tick 0 backups | warm tick s | warm tick backups | peak MiB{} |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        if own_peaks { "" } else { " (process)" }
    ))?;
    let started = Instant::now();
    let mut backend = String::new();
    for (k, row) in rows.iter().enumerate() {
        progress(&format!(
            "bench scaling: row {} of {}: {}, level {} ({:.0} s so far)",
            k + 1,
            rows.len(),
            row.world,
            row.level,
            started.elapsed().as_secs_f64()
        ));
        reset_peak_memory();
        let found = measure(row, warm_ticks, &args)?;
        progress("");
        emit(&line(row, &found))?;
        backend = found.backend;
    }
    progress("");
    emit(&format!(
        "\n{backend} on {}; table cache {} MiB; warm ticks: mean of {warm_ticks} after tick 0; {:.0} s in all\n",
        cpu_model(),
        args.planner.cache_bytes() >> 20,
        started.elapsed().as_secs_f64()
    ))?;
    Ok(())
}

/// The rows of a full or a quick run.
fn rows(quick: bool) -> Vec<Row> {
    let worlds: &[&'static str] = if quick {
        &["tiny", "small"]
    } else {
        &["tiny", "small", "medium"]
    };
    let mut rows: Vec<Row> = worlds
        .iter()
        .flat_map(|&world| {
            [1, 2, 3].map(move |level| Row {
                world,
                level,
                measure: Measure::Episode,
            })
        })
        .collect();
    if !quick {
        rows.extend([0, 1].map(|level| Row {
            world: "paper",
            level,
            measure: Measure::TickZero,
        }));
    }
    rows
}

/// Plays one row's episode and times yellow's plans.
fn measure(row: &Row, warm_ticks: u32, args: &ScalingArgs) -> anyhow::Result<Found> {
    let layout = Layout::builtin(row.world).expect("a built-in world");
    let setup = Instant::now();
    let mut solver = args.planner.local_solver(&layout)?;
    let setup_seconds = setup.elapsed().as_secs_f64();
    let config = args.planner.config(Some(&args.prune));
    let mut yellow = SocialRobot::new(0, robot_of_default_scenario(0, row.level), config);
    let mut red = SocialRobot::new(1, robot_of_default_scenario(1, row.level.saturating_sub(1)), config);
    let mut episode = Episode::new(&layout, world::episode::DEFAULT_SEED);
    let ticks = match row.measure {
        Measure::Episode => 1 + warm_ticks,
        Measure::TickZero => 1,
    };
    let mut tick_zero = PlanCost::default();
    let mut warm = PlanCost::default();
    for tick in 0..ticks {
        let state = layout.index(&episode.state());
        let (plan, cost) = timed_plan(&mut solver, &mut yellow, state)?;
        if tick == 0 {
            tick_zero = cost;
        } else {
            warm += cost;
        }
        if tick + 1 == ticks {
            break;
        }
        let actions = [plan.action, red.plan(&mut solver, state)?.action];
        episode.advance(actions);
        yellow.observe(actions, [false; 2]);
        red.observe(actions, [false; 2]);
    }
    let mean = |c: PlanCost, n: u32| PlanCost {
        seconds: c.seconds / f64::from(n),
        requests: c.requests / u64::from(n),
        cached: c.cached / u64::from(n),
        sweeps: c.sweeps / u64::from(n),
        evaluations: c.evaluations / u64::from(n),
        backups: c.backups / u64::from(n),
    };
    Ok(Found {
        valid_states: solver.backend().model().valid().len(),
        setup_seconds,
        tick_zero,
        warm: (ticks > 1).then(|| mean(warm, ticks - 1)),
        peak_mib: peak_memory_mib(),
        backend: solver.backend().describe(),
    })
}

/// A row of the table.
fn line(row: &Row, f: &Found) -> String {
    let level = match (row.world, row.level) {
        ("paper", 0) => "0 (one cold solve)".to_string(),
        (_, level) => level.to_string(),
    };
    let (warm_s, warm_b) = match &f.warm {
        Some(w) => (format!("{:.3}", w.seconds), format!("{:.2e}", w.backups as f64)),
        None => ("—".into(), "—".into()),
    };
    format!(
        "| {} | {} | {level} | {:.2} | {:.3} | {:.2e} | {warm_s} | {warm_b} | {} |\n",
        row.world,
        f.valid_states,
        f.setup_seconds,
        f.tick_zero.seconds,
        f.tick_zero.backups as f64,
        f.peak_mib.map_or("?".into(), |m| format!("{m:.0}"))
    )
}

/// Shows where the run is, on stderr: in place on a terminal, else one line
/// each. An empty `text` clears the line.
fn progress(text: &str) {
    let stderr = std::io::stderr();
    if stderr.is_terminal() {
        eprint!("\r\x1b[2K{text}");
    } else if !text.is_empty() {
        eprintln!("{text}");
    }
}
