//! `lsmdp bench solver`: value-iteration throughput, in state backups per
//! second (one backup = one state, all 25 joint actions).

use std::time::Instant;

use agents::SocialRobot;
use clap::Subcommand;
use solver::Backend;
use world::{Goal, GroundedInteraction, InteractionKind, RobotSpec};

use crate::cli::{LayoutArg, emit};
use agents::args::PlannerArgs;
use world::episode::parse_level;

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
        #[command(flatten)]
        planner: PlannerArgs,
    },
}

pub(crate) fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    let BenchCommand::Solver {
        layout,
        level,
        sweeps,
        mut planner,
    } = cmd;
    if let Some(n) = sweeps {
        planner.tol = 0.0;
        planner.max_sweeps = n;
    }
    let layout = layout.load()?;
    let setup = Instant::now();
    let mut solver = crate::cli::local_solver(&layout, planner.threads)?;
    let valid = solver.backend().model().valid().len();
    emit(&format!(
        "layout {}x{}: {} states ({} valid); set-up {:.2} s\n",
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
    Ok(emit(&format!(
        "level {level}: {} solves ({} from cache), {} sweeps, {} backups in {wall:.3} s\n\
         {:.3e} backups/s on {} threads, {}\n",
        stats.requests,
        stats.cached,
        stats.sweeps,
        backups,
        backups as f64 / wall,
        solver.backend().threads(),
        cpu_model()
    ))?)
}

/// The CPU's model name, from /proc/cpuinfo where there is one.
fn cpu_model() -> String {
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
