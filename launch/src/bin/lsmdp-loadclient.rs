//! `lsmdp-loadclient`: one client of `lsmdp loadtest`. It is a social robot
//! of a given level, planning through the shared solver tick after tick on a
//! random walk (the other robot moves at random), episode after episode, so
//! its stream is the one a real robot sends: cold solves, warm starts, and
//! cache hits where clients meet the same states. It times every batch and
//! prints its counts and latencies as one JSON line when time is up.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use agents::bus_solver::BusSolver;
use agents::{PlannerConfig, SocialRobot, SolveService};
use bus_schemas::Bus;
use clap::Parser;
use launch::loadtest::ClientReport;
use solver::{SolveError, SolveRequest, SolveResult};
use world::dynamics::splitmix64;
use world::{Action, ClashDraw, EpisodeArgs, step};

/// One load-test client.
#[derive(Parser)]
#[command(name = "lsmdp-loadclient", version)]
struct Args {
    /// The solver's bus prefix.
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: String,
    /// This client's number, for reports.
    #[arg(long)]
    client: u32,
    /// The planning level of the robot it plays.
    #[arg(long, value_parser = world::episode::parse_level)]
    level: u8,
    #[command(flatten)]
    episode: EpisodeArgs,
    /// Stop after this long, in ms ...
    #[arg(long)]
    duration_ms: Option<u64>,
    /// ... or after this many batches.
    #[arg(long, required_unless_present = "duration_ms")]
    batches: Option<u64>,
}

fn main() -> ExitCode {
    let args = match bus_schemas::process::parse_args::<Args>("lsmdp-loadclient") {
        Ok(a) => a,
        Err(code) => return code,
    };
    match run(&args) {
        Ok(report) => {
            println!("{}", serde_json::to_string(&report).expect("a report serialises"));
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("lsmdp-loadclient {}: error: {e}", args.client);
            ExitCode::from(1)
        }
    }
}

/// The solver, timed batch by batch, that says "over" once time is up.
struct Timed<'a> {
    solver: BusSolver<'a>,
    started: Instant,
    until: Option<Instant>,
    batches_left: Option<u64>,
    report: ClientReport,
}

/// The error a [`Timed`] solver gives when the load test is over.
const OVER: &str = "the load test is over";

impl Timed<'_> {
    fn over(&self) -> bool {
        self.until.is_some_and(|t| Instant::now() >= t) || self.batches_left == Some(0)
    }
}

impl SolveService for Timed<'_> {
    fn solve_batch(&mut self, requests: &[SolveRequest]) -> Result<Vec<SolveResult>, SolveError> {
        if self.over() {
            return Err(SolveError::Unavailable(OVER.into()));
        }
        let sent = Instant::now();
        let answer = self.solver.solve_batch(requests);
        if let Some(left) = &mut self.batches_left {
            *left -= 1;
        }
        let results = answer?;
        self.report.latencies_ms.push(sent.elapsed().as_secs_f64() * 1e3);
        self.report.solves += results.len() as u64;
        self.report.cached += results.iter().filter(|r| r.cached).count() as u64;
        self.report.last_answer_s = self.started.elapsed().as_secs_f64();
        Ok(results)
    }
}

fn run(args: &Args) -> Result<ClientReport, Box<dyn std::error::Error>> {
    let episode = args.episode.resolve().map_err(|e| e.to_string())?;
    let layout = episode.layout.clone();
    let bus = Bus::join(&args.prefix, &format!("loadclient-{}", args.client))?;
    let started = Instant::now();
    let mut timed = Timed {
        // Longer than any one batch of the small world takes; a batch lost on
        // the way is then counted unanswered and sent again, not waited on.
        solver: BusSolver::new(&bus, Duration::from_secs(30))?,
        started,
        until: args.duration_ms.map(|ms| started + Duration::from_millis(ms)),
        batches_left: args.batches,
        report: ClientReport {
            client: args.client,
            level: args.level,
            ..ClientReport::default()
        },
    };
    let mut spec = episode.scenario.robots[0].clone();
    spec.level = args.level;
    // The other robot's moves and the clash draws, from the client's number.
    let seed = u64::from(args.client) + 1;
    let draw = ClashDraw::new(seed);
    let mut moves = 0u64;
    'episodes: while !timed.over() {
        let mut robot = SocialRobot::new(0, spec.clone(), PlannerConfig::default());
        let mut state = layout.start();
        for tick in 0..episode.ticks {
            let plan = match robot.plan(&mut timed, layout.index(&state)) {
                Ok(plan) => plan,
                Err(SolveError::Unavailable(why)) if why == OVER => break 'episodes,
                Err(e) => {
                    eprintln!("lsmdp-loadclient {}: {e}; starting a new episode", args.client);
                    continue 'episodes;
                }
            };
            moves += 1;
            let other = Action::ALL[(splitmix64(seed ^ splitmix64(moves)) % 5) as usize];
            let actions = [plan.action, other];
            state = draw.pick(u64::from(tick), &step(&layout, &state, actions)).state;
            robot.observe(actions, [false; 2]);
        }
    }
    timed.report.exchanges = timed.solver.counts;
    timed.report.seconds = started.elapsed().as_secs_f64();
    Ok(timed.report)
}
