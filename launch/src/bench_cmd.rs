//! `lsmdp bench solver`: value-iteration throughput, in state backups per
//! second (one backup = one state, all 25 joint actions), on either backend or
//! both side by side.

use std::time::Instant;

use agents::SocialRobot;
use agents::args::PlannerArgs;
use clap::Subcommand;
use solver::{Backend, BackendChoice};
use world::episode::parse_level;
use world::{Goal, GroundedInteraction, InteractionKind, Layout, RobotSpec};

use crate::cli::{LayoutArg, emit};

/// The backends a benchmark can time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum BenchBackend {
    /// A real GPU if there is one, else the CPU.
    Auto,
    /// The CPU backend.
    Cpu,
    /// wgpu on whatever adapter there is.
    Wgpu,
    /// Both, and their ratio.
    Both,
}

#[derive(Subcommand)]
pub(crate) enum BenchCommand {
    /// Time one robot's tick-0 plan (exact, all hypotheses) at a level.
    Solver {
        #[command(flatten)]
        layout: LayoutArg,
        /// The planning robot's level, 0..3.
        #[arg(long, default_value_t = 0, value_parser = parse_level)]
        level: u8,
        /// Run exactly this many sweeps per solve instead of stopping at the
        /// tolerance (the paper world takes minutes per converged solve).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        sweeps: Option<u32>,
        /// CPU threads (0: one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Which backend to time.
        #[arg(long, value_enum, default_value_t = BenchBackend::Auto)]
        backend: BenchBackend,
    },
}

pub(crate) fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    let BenchCommand::Solver {
        layout,
        level,
        sweeps,
        threads,
        backend,
    } = cmd;
    let mut planner = PlannerArgs {
        threads,
        ..PlannerArgs::default()
    };
    if let Some(n) = sweeps {
        planner.tol = 0.0;
        planner.max_sweeps = n;
    }
    let layout = layout.load()?;
    let choices = match backend {
        BenchBackend::Auto => vec![BackendChoice::Auto],
        BenchBackend::Cpu => vec![BackendChoice::Cpu],
        BenchBackend::Wgpu => vec![BackendChoice::Wgpu],
        BenchBackend::Both => vec![BackendChoice::Cpu, BackendChoice::Wgpu],
    };
    let mut rates = Vec::new();
    for choice in choices {
        let planner = PlannerArgs {
            backend: choice,
            ..planner.clone()
        };
        rates.push(time_one(&layout, level, &planner)?);
    }
    if let [cpu, gpu] = rates[..] {
        emit(&format!("wgpu / cpu: {:.2}x\n", gpu / cpu))?;
    }
    Ok(())
}

/// Times one backend; returns its backups per second.
fn time_one(layout: &Layout, level: u8, planner: &PlannerArgs) -> anyhow::Result<f64> {
    let setup = Instant::now();
    let mut solver = crate::cli::local_solver(layout, planner)?;
    let valid = solver.backend().model().valid().len();
    emit(&format!(
        "{}: layout {}x{}, {} states ({} valid); set-up {:.2} s\n",
        solver.backend().describe(),
        layout.width(),
        layout.height(),
        layout.num_states(),
        valid,
        setup.elapsed().as_secs_f64()
    ))?;
    // Yellow of scenario 77: water_tree + log_saw, competing on red's water_tree.
    let spec = RobotSpec {
        goals: vec![Goal::WaterTree, Goal::LogSaw],
        social: vec![GroundedInteraction {
            kind: InteractionKind::Competition,
            goal: Goal::WaterTree,
        }],
        level,
    };
    let mut robot = SocialRobot::new(0, spec, planner.config(None));
    let started = Instant::now();
    robot.plan(&mut solver, layout.index(&layout.start()))?;
    let wall = started.elapsed().as_secs_f64();
    let stats = solver.stats();
    let backups = solver.backend().backups();
    let rate = backups as f64 / wall;
    emit(&format!(
        "  level {level}: {} solves ({} from cache), {} sweeps, {} backups in {wall:.3} s\n  \
         {rate:.3e} backups/s on {}, {}\n",
        stats.requests,
        stats.cached,
        stats.sweeps,
        backups,
        solver.backend().describe(),
        cpu_model()
    ))?;
    Ok(rate)
}

/// The CPU's model name, from /proc/cpuinfo where there is one.
pub(crate) fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| format!("unknown CPU ({})", std::env::consts::ARCH))
}
