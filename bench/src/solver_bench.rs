//! `lsmdp bench solver`: one robot's tick-0 plan timed on either backend or
//! both. One backup = one state, all 25 joint actions; an evaluation backup
//! (the greedy action only, 5 joint actions) counts a fifth.

use std::time::Instant;

use agents::args::PlannerArgs;
use agents::{SocialRobot, TickPlan};
use serde::Serialize;
use solver::{Backend, BackendChoice, Solver};
use world::episode::{DEFAULT_SCENARIO, parse_level};
use world::{Layout, RobotSpec};

use runtime::console::emit;
use world::layout::LayoutArg;

use crate::measure::{cpu_model, peak_memory_mib, resolved_threads};

/// The backends a benchmark can time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchBackend {
    /// A real GPU if there is one, else the CPU.
    Auto,
    /// The CPU backend.
    Cpu,
    /// wgpu on whatever adapter there is.
    Wgpu,
    /// Both, and their ratio.
    Both,
}

/// `lsmdp bench solver` flags.
#[derive(clap::Args)]
pub struct SolverArgs {
    #[command(flatten)]
    layout: LayoutArg,
    /// The planning robot's level, 0..3.
    #[arg(long, default_value_t = 0, value_parser = parse_level)]
    level: u8,
    /// Run exactly this many plain sweeps per solve instead of stopping at
    /// the tolerance (the paper world takes minutes per converged solve).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(solver::backend::MAX_SWEEPS)))]
    sweeps: Option<u32>,
    /// CPU threads (0: one per core).
    #[arg(long, default_value_t = 0, value_parser = solver::parse_threads)]
    threads: usize,
    /// Which backend to time.
    #[arg(long, value_enum, default_value_t = BenchBackend::Auto)]
    backend: BenchBackend,
    /// Host memory the CPU backend may hold, in MiB [default: what the machine has available].
    #[arg(long, value_name = "MIB", value_parser = solver::parse_mib)]
    memory_mib: Option<u64>,
    /// Print one JSON object per backend timed instead of text.
    #[arg(long)]
    json: bool,
}

/// Times the plan `args` names on each backend it names, and prints it.
pub fn run(args: SolverArgs) -> anyhow::Result<()> {
    let mut planner = PlannerArgs {
        threads: args.threads,
        memory_mib: args.memory_mib,
        ..PlannerArgs::default()
    };
    if let Some(n) = args.sweeps {
        planner.tol = 0.0;
        planner.max_sweeps = n;
    }
    let layout = args.layout.load()?;
    let layout_name = match &args.layout.layout {
        Some(path) => path.display().to_string(),
        None => "small".to_string(),
    };
    let choices = match args.backend {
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
        let result = time_one(&layout, &layout_name, args.level, &planner)?;
        if args.json {
            emit(&format!("{}\n", serde_json::to_string(&result)?))?;
        } else {
            emit(&result.text())?;
        }
        rates.push(result.backups_per_s);
    }
    if let [cpu, gpu] = rates[..]
        && !args.json
    {
        emit(&format!("wgpu / cpu: {:.2}x\n", gpu / cpu))?;
    }
    Ok(())
}

/// One timed plan, as `bench solver --json` prints it.
#[derive(Serialize)]
struct SolverBenchResult {
    layout: String,
    states: u32,
    valid_states: usize,
    level: u8,
    /// Solve requests the plan made.
    requests: u64,
    /// Of those, solved (not answered from the cache).
    solves: u64,
    cached: u64,
    sweeps: u64,
    evaluations: u64,
    backups: u64,
    seconds: f64,
    setup_seconds: f64,
    backups_per_s: f64,
    peak_rss_mib: Option<f64>,
    backend: &'static str,
    adapter: Option<String>,
    /// CPU threads (null for the wgpu backend).
    threads: Option<usize>,
    cpu: String,
    #[serde(skip)]
    describe: String,
}

impl SolverBenchResult {
    fn text(&self) -> String {
        format!(
            "{}: layout {}, {} states ({} valid); set-up {:.2} s\n  \
             level {}: {} requests ({} solved, {} from cache), {} plain and {} evaluation sweeps, \
             {} backups in {:.3} s, peak memory {}\n  \
             {:.3e} backups/s on {}, {}\n",
            self.describe,
            self.layout,
            self.states,
            self.valid_states,
            self.setup_seconds,
            self.level,
            self.requests,
            self.solves,
            self.cached,
            self.sweeps,
            self.evaluations,
            self.backups,
            self.seconds,
            self.peak_rss_mib
                .map_or("unknown".to_string(), |m| format!("{m:.0} MiB")),
            self.backups_per_s,
            self.describe,
            self.cpu
        )
    }
}

/// Times one backend.
fn time_one(layout: &Layout, name: &str, level: u8, planner: &PlannerArgs) -> anyhow::Result<SolverBenchResult> {
    // Each backend's own peak, not the one timed before it.
    crate::measure::reset_peak_memory();
    let setup = Instant::now();
    let mut solver = planner.local_solver(layout)?;
    let setup_seconds = setup.elapsed().as_secs_f64();
    let mut robot = SocialRobot::new(0, yellow(level), planner.config(None));
    let (_, cost) = timed_plan(&mut solver, &mut robot, layout.index(&layout.start()))?;
    let backend = solver.backend();
    Ok(SolverBenchResult {
        layout: name.to_string(),
        states: layout.num_states(),
        valid_states: backend.model().valid().len(),
        level,
        requests: cost.requests,
        solves: cost.requests - cost.cached,
        cached: cost.cached,
        sweeps: cost.sweeps,
        evaluations: cost.evaluations,
        backups: cost.backups,
        seconds: cost.seconds,
        setup_seconds,
        backups_per_s: cost.backups as f64 / cost.seconds,
        peak_rss_mib: peak_memory_mib(),
        backend: backend.name(),
        adapter: backend.adapter(),
        threads: backend.adapter().is_none().then(|| resolved_threads(planner.threads)),
        cpu: cpu_model(),
        describe: backend.describe(),
    })
}

/// Yellow of the default scenario (77: water_tree and log_saw, competing on
/// red's water_tree) at `level`: the robot every benchmark plans for.
pub fn yellow(level: u8) -> RobotSpec {
    robot_of_default_scenario(0, level)
}

/// Robot `r` of the default scenario at `level`.
pub fn robot_of_default_scenario(r: usize, level: u8) -> RobotSpec {
    let scenario = world::scenario::paper_scenario(DEFAULT_SCENARIO).expect("the default scenario exists");
    RobotSpec {
        level,
        ..scenario.robots[r].clone()
    }
}

/// What one plan cost.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlanCost {
    /// Wall time of the plan.
    pub seconds: f64,
    /// Solve requests it made.
    pub requests: u64,
    /// Of those, answered from the cache.
    pub cached: u64,
    /// Plain sweeps solved.
    pub sweeps: u64,
    /// Evaluation sweeps solved.
    pub evaluations: u64,
    /// State backups (an evaluation backup counts a fifth).
    pub backups: u64,
}

impl std::ops::AddAssign for PlanCost {
    fn add_assign(&mut self, o: PlanCost) {
        self.seconds += o.seconds;
        self.requests += o.requests;
        self.cached += o.cached;
        self.sweeps += o.sweeps;
        self.evaluations += o.evaluations;
        self.backups += o.backups;
    }
}

/// `robot`'s plan at `state`, and what it cost the solver.
pub fn timed_plan<B: Backend>(
    solver: &mut Solver<B>,
    robot: &mut SocialRobot,
    state: u32,
) -> anyhow::Result<(TickPlan, PlanCost)> {
    let (before, backups) = (solver.stats(), solver.backend().backups());
    let started = Instant::now();
    let plan = robot.plan(solver, state)?;
    let seconds = started.elapsed().as_secs_f64();
    let after = solver.stats();
    let cost = PlanCost {
        seconds,
        requests: after.requests - before.requests,
        cached: after.cached - before.cached,
        sweeps: after.sweeps - before.sweeps,
        evaluations: after.evaluations - before.evaluations,
        backups: solver.backend().backups() - backups,
    };
    Ok((plan, cost))
}
