//! `lsmdp play`: a whole episode with both robots in this one process, using
//! the same libraries the world, robot and solver processes use.

use std::path::PathBuf;
use std::time::Instant;

use agents::{Marginals, SocialRobot};
use solver::reward::{BETA, GAMMA, MOVE_COST};
use solver::{Backend, CpuBackend, Solver};
use world::entity::ROBOT_NAMES;
use world::record::{Belief, Header, Parameters, RecordWriter, Solves, Tick};
use world::scenario::paper_scenario;
use world::{Episode, Goal, InteractionKind, Layout, Scenario};

use crate::cli::{LayoutArg, emit, load_layout};
use crate::planner_args::{PlannerArgs, PruneArgs, parse_levels};

/// The scenario `play` and `run` use when none is named.
pub const DEFAULT_SCENARIO: i64 = 77;

/// The seed of the clash draws when none is given.
pub const DEFAULT_SEED: u64 = 2024;

/// Which episode to run: shared by `play` and (later) `run`.
#[derive(clap::Args, Clone, Debug)]
pub struct EpisodeArgs {
    /// A paper scenario, 1..180 [default: 77].
    #[arg(long, conflicts_with = "scenario_file", allow_negative_numbers = true)]
    pub scenario: Option<i64>,
    /// A scenario file instead (see scenarios/examples/).
    #[arg(long, value_name = "FILE")]
    pub scenario_file: Option<PathBuf>,
    #[command(flatten)]
    pub layout: LayoutArg,
    /// Reasoning levels of yellow and red, each 0..3 [default: the scenario's, 2,1 for paper scenarios].
    #[arg(long, value_name = "LY,LR", value_parser = parse_levels)]
    pub levels: Option<[u8; 2]>,
    /// Ticks to run [default: the scenario's horizon, 40].
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u32).range(1..))]
    pub ticks: Option<u32>,
    /// The seed of the world's clash draws.
    #[arg(long, default_value_t = DEFAULT_SEED)]
    pub seed: u64,
}

impl EpisodeArgs {
    /// The scenario with `--levels` applied, its layout, and the tick count.
    pub fn resolve(&self) -> anyhow::Result<(Scenario, Layout, String, u32)> {
        let mut scenario = match &self.scenario_file {
            Some(path) => Scenario::load(path)?,
            None => paper_scenario(self.scenario.unwrap_or(DEFAULT_SCENARIO))?,
        };
        if let Some(levels) = self.levels {
            for (robot, level) in scenario.robots.iter_mut().zip(levels) {
                robot.level = level;
            }
        }
        let path = self.layout.layout.clone().or_else(|| scenario.layout.clone());
        let layout = load_layout(path.as_deref())?;
        let origin = path.map_or("built-in small (scenarios/layouts/small.toml)".to_string(), |p| {
            p.display().to_string()
        });
        let ticks = self.ticks.unwrap_or(scenario.horizon);
        Ok((scenario, layout, origin, ticks))
    }
}

/// `lsmdp play` flags.
#[derive(clap::Args)]
pub(crate) struct PlayArgs {
    #[command(flatten)]
    episode: EpisodeArgs,
    /// Where to write the JSON Lines record.
    #[arg(long, value_name = "FILE", default_value = "lsmdp-play.jsonl")]
    out: PathBuf,
    #[command(flatten)]
    planner: PlannerArgs,
    #[command(flatten)]
    prune: PruneArgs,
}

pub(crate) fn run(args: PlayArgs) -> anyhow::Result<()> {
    let (scenario, layout, layout_origin, ticks) = args.episode.resolve()?;
    let config = args.planner.config(Some(&args.prune));
    let mut solver = args.planner.solver(&layout)?;
    let mut robots = [0, 1].map(|r| SocialRobot::new(r, scenario.robots[r].clone(), config));
    let header = header(&scenario, &layout_origin, ticks, args.episode.seed, &config, &solver);
    let mut record = RecordWriter::create(&args.out, &header)
        .map_err(|e| anyhow::anyhow!("{}: cannot write the record: {e}", args.out.display()))?;
    emit(&format!(
        "{} on {}x{} ({}), levels {},{}, {} ticks, {}\n",
        scenario.name,
        layout.width(),
        layout.height(),
        layout_origin,
        scenario.robots[0].level,
        scenario.robots[1].level,
        ticks,
        solver.backend().describe()
    ))?;

    let mut episode = Episode::new(&layout, args.episode.seed);
    let started = Instant::now();
    for _ in 0..ticks {
        let tick_start = Instant::now();
        let index = layout.index(&episode.state());
        let mut plans = Vec::with_capacity(2);
        for robot in robots.iter_mut() {
            plans.push(robot.plan(&mut solver, index)?);
        }
        let actions = [plans[0].action, plans[1].action];
        let done = episode.advance(actions);
        for robot in robots.iter_mut() {
            robot.observe(actions);
        }
        let beliefs = robots.each_ref().map(|r| r.marginals());
        let tick = Tick {
            tick: episode.tick() - 1,
            state: flat(&layout, &done.before),
            actions: actions.map(|a| a as u8),
            defaulted: [false, false],
            next_state: flat(&layout, &done.outcome.state),
            clash: done.clash,
            beliefs: beliefs
                .clone()
                .map(|b| b.map(|m| Belief::from_marginals(m.goals, m.interactions, m.held))),
            solves: [0, 1].map(|r| Solves {
                asked: plans[r].solves,
                cached: plans[r].cached,
            }),
        };
        record
            .tick(&tick)
            .map_err(|e| anyhow::anyhow!("{}: cannot write the record: {e}", args.out.display()))?;
        emit(&progress_line(&tick, &beliefs, tick_start.elapsed().as_secs_f64()))?;
    }
    emit(&format!(
        "done: {ticks} ticks in {:.1} s, record in {}\n",
        started.elapsed().as_secs_f64(),
        args.out.display()
    ))?;
    Ok(())
}

fn flat(layout: &Layout, state: &world::State) -> [u8; 8] {
    layout.state_xy(state).as_flattened().try_into().expect("four cells")
}

/// The record header of an episode.
pub fn header(
    scenario: &Scenario,
    layout: &str,
    ticks: u32,
    seed: u64,
    config: &agents::PlannerConfig,
    solver: &Solver<CpuBackend>,
) -> Header {
    Header {
        kind: "header".into(),
        record_version: world::record::RECORD_VERSION,
        writer: format!("lsmdp {}", env!("CARGO_PKG_VERSION")),
        scenario: scenario.name.clone(),
        layout: layout.to_string(),
        levels: [scenario.robots[0].level, scenario.robots[1].level],
        goals: scenario
            .robots
            .each_ref()
            .map(|r| r.goals.iter().map(|g| g.to_string()).collect()),
        social: scenario
            .robots
            .each_ref()
            .map(|r| r.social.iter().map(|g| g.to_string()).collect()),
        ticks,
        seed,
        parameters: Parameters {
            gamma: GAMMA,
            beta: BETA,
            move_cost: MOVE_COST,
            tol: config.tol,
            max_sweeps: config.max_sweeps,
            prune_threshold: config.prune_threshold,
            top_k: config.top_k as u64,
            backend: solver.backend().name().to_string(),
        },
    }
}

/// `tick 3  yellow up    red left  | yellow thinks red: ... | solves ...`.
fn progress_line(tick: &Tick, beliefs: &[Option<Marginals>; 2], seconds: f64) -> String {
    let mut line = format!("tick {:>3}", tick.tick);
    for (name, &action) in ROBOT_NAMES.iter().zip(&tick.actions) {
        let action = world::Action::ALL[usize::from(action)];
        line.push_str(&format!("  {name} {:<5}", action.name()));
    }
    for (r, belief) in beliefs.iter().enumerate() {
        let (name, about) = (ROBOT_NAMES[r], ROBOT_NAMES[1 - r]);
        match belief {
            None => line.push_str(&format!(" | {name} (level 0)")),
            Some(m) => line.push_str(&format!(" | {name} on {about}: {}", top_beliefs(m))),
        }
    }
    let solves = &tick.solves;
    line.push_str(&format!(
        " | solves {}+{} ({} cached) | {seconds:.2} s\n",
        solves[0].asked,
        solves[1].asked,
        solves[0].cached + solves[1].cached
    ));
    line
}

/// The top goal pair and the top interaction of a belief, in a few words.
fn top_beliefs(m: &Marginals) -> String {
    let mut goals: Vec<(f64, Goal)> = Goal::ALL.iter().map(|&g| (m.goals[g.index()], g)).collect();
    goals.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (p, kind, on) = Goal::ALL
        .iter()
        .flat_map(|&g| {
            InteractionKind::ALL
                .iter()
                .map(move |&k| (m.interactions[g.index()][k.index()], k, g))
        })
        .filter(|(_, k, _)| *k != InteractionKind::None)
        .fold((f64::MIN, InteractionKind::None, Goal::WaterTree), |best, x| {
            if x.0 > best.0 { x } else { best }
        });
    format!(
        "{} {:.2} {} {:.2}, {kind}@{on} {p:.2}",
        goals[0].1, goals[0].0, goals[1].1, goals[1].0
    )
}
