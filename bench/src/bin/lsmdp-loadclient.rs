//! `lsmdp-loadclient`: one client of `lsmdp loadtest`. It is a social robot
//! of a given level, planning through the shared solver tick after tick on a
//! random walk (the other robot moves at random), episode after episode, so
//! its stream is the one a real robot sends: cold solves, warm starts, and
//! cache hits where clients meet the same states. It times every batch and
//! prints its counts and latencies as one JSON line when time is up. A rogue
//! client (`--rogue`) sends the longest batches the solver takes instead,
//! one after another, until it is killed: the load the solver's round
//! budget keeps from delaying the others.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use agents::bus_solver::BusSolver;
use agents::{PlannerConfig, SocialRobot, SolveService};
use bench::loadtest_report::ClientReport;
use bus_schemas::Bus;
use bus_schemas::MAX_BATCH;
use bus_schemas::process::ProcessError;
use clap::Parser;
use solver::backend::MAX_SWEEPS;
use solver::{Opponent, Reward, SolveError, SolveRequest, SolveResult};
use world::dynamics::splitmix64;
use world::{Action, ClashDraw, EpisodeArgs, Goal, ResolvedEpisode, step};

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
    #[arg(long, value_parser = world::episode::parse_level, required_unless_present = "rogue")]
    level: Option<u8>,
    /// Send batches of 64 plain solves of 10,000 sweeps each (new ones each
    /// time) until killed, instead of playing a robot.
    #[arg(long, conflicts_with = "level")]
    rogue: bool,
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
        Err(e) => e.exit(&format!("lsmdp-loadclient {}", args.client)),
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

fn run(args: &Args) -> Result<ClientReport, ProcessError> {
    let episode = args.episode.resolve().map_err(|e| e.to_string())?;
    let bus = Bus::join(&args.prefix, &format!("loadclient-{}", args.client))?;
    let started = Instant::now();
    let mut timed = Timed {
        // Longer than any one batch of the small world takes; a batch lost on
        // the way is then counted unanswered and sent again, not waited on. A
        // rogue's batches are long by design: it waits until told to stop.
        solver: BusSolver::new(&bus, Duration::from_secs(if args.rogue { 24 * 3600 } else { 30 }))?,
        started,
        until: args.duration_ms.map(|ms| started + Duration::from_millis(ms)),
        batches_left: args.batches,
        report: ClientReport {
            client: args.client,
            level: args.level.unwrap_or(0),
            ..ClientReport::default()
        },
    };
    match args.level {
        Some(level) => play(&mut timed, &episode, level, args.client),
        None => rogue(&mut timed),
    }
    timed.report.exchanges = timed.solver.counts;
    timed.report.seconds = started.elapsed().as_secs_f64();
    Ok(timed.report)
}

/// Plays a social robot of `level` against random moves, episode after
/// episode, until the test is over.
fn play(timed: &mut Timed, episode: &ResolvedEpisode, level: u8, client: u32) {
    let layout = &episode.layout;
    let mut spec = episode.scenario.robots[0].clone();
    spec.level = level;
    // The other robot's moves and the clash draws, from the client's number.
    let seed = u64::from(client) + 1;
    let draw = ClashDraw::new(seed);
    let mut moves = 0u64;
    'episodes: while !timed.over() {
        let mut robot = SocialRobot::new(0, spec.clone(), PlannerConfig::default());
        let mut state = layout.start();
        for tick in 0..episode.ticks {
            let plan = match robot.plan(timed, layout.index(&state)) {
                Ok(plan) => plan,
                Err(SolveError::Unavailable(why)) if why == OVER => break 'episodes,
                Err(e) => {
                    eprintln!("lsmdp-loadclient {client}: {e}; starting a new episode");
                    continue 'episodes;
                }
            };
            moves += 1;
            let other = Action::ALL[(splitmix64(seed ^ splitmix64(moves)) % 5) as usize];
            let actions = [plan.action, other];
            state = draw.pick(u64::from(tick), &step(layout, &state, actions)).state;
            robot.observe(actions, [false; 2]);
        }
    }
}

/// Sends the longest batches the solver takes, each new (so no cache
/// answers them), until the test is over or the client is stopped.
fn rogue(timed: &mut Timed) {
    for batch in 0u32.. {
        let requests: Vec<SolveRequest> = (0..MAX_BATCH as u32)
            .map(|k| SolveRequest {
                robot: 0,
                reward: Reward::physical(&[Goal::LogFire], 0).to_f32(),
                move_cost: 0.05 + (batch * MAX_BATCH as u32 + k) as f32 * 1e-6,
                opponent: Opponent::Uniform,
                warm_start: None,
                tol: 0.0,
                max_sweeps: MAX_SWEEPS,
                query_states: Vec::new(),
            })
            .collect();
        if timed.solve_batch(&requests).is_err() {
            return; // over, or stopped
        }
    }
}
