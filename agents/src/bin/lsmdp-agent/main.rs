//! `lsmdp-agent`: one robot as its own process. It follows the world's state,
//! keeps its nested belief model, asks the shared solver for every solve,
//! publishes its action, and publishes its beliefs every tick.
//!
//! A restarted robot receives the world's history on joining, replays it
//! (planning at every past state, observing every past joint action — the
//! solver's cache answers the repeated requests) and rejoins at the current tick.

mod solver_client;

use std::process::ExitCode;
use std::time::Duration;

use agents::args::{PlannerArgs, PruneArgs};
use agents::{SocialRobot, SolveService, TickPlan};
use bus_schemas::{ActionMsg, Bus, Command, Pub, Role, SCHEMA_VERSION, Telemetry, WorldState, send};
use clap::Parser;
use solver::SolveError;
use world::{Action, EpisodeArgs, Layout};

use crate::solver_client::BusSolver;

/// One robot of a run.
#[derive(Parser)]
#[command(name = "lsmdp-agent", version)]
struct Args {
    /// The run's bus prefix.
    #[arg(long)]
    prefix: String,
    /// Which robot: 0 (yellow) or 1 (red).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=1))]
    robot: u8,
    #[command(flatten)]
    episode: EpisodeArgs,
    #[command(flatten)]
    planner: PlannerArgs,
    #[command(flatten)]
    prune: PruneArgs,
    /// How long one solve batch may wait before it is sent again, in ms.
    #[arg(long, default_value_t = 600_000)]
    solve_timeout_ms: u64,
}

fn main() -> ExitCode {
    let args = match bus_schemas::process::parse_args::<Args>("lsmdp-agent") {
        Ok(a) => a,
        Err(code) => return code,
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lsmdp-agent {}: error: {e}", args.robot);
            ExitCode::from(1)
        }
    }
}

/// The ports a robot speaks on.
struct Ports {
    actions: Pub<ActionMsg>,
    telemetry: Pub<Telemetry>,
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let me = usize::from(args.robot);
    let episode = args.episode.resolve().map_err(|e| e.to_string())?;
    let layout = episode.layout.clone();
    let bus = Bus::join(&args.prefix, &format!("agent-{me}"))?;
    let states = bus.world_state_subscriber()?;
    let commands = bus.command_subscriber()?;
    let ports = Ports {
        actions: bus.action_publisher(me)?,
        telemetry: bus.telemetry_publisher(me)?,
    };
    let mut solver = BusSolver::new(&bus, Duration::from_millis(args.solve_timeout_ms))?;
    let _hello = bus.say_hello(Role::Agent, me)?;
    let spec = episode.scenario.robots[me].clone();
    eprintln!(
        "lsmdp-agent {me}: social robot, level {}, goals {:?}",
        spec.level, spec.goals
    );
    let mut robot = SocialRobot::new(me, spec, args.planner.config(Some(&args.prune)));
    // The tick last planned, and that plan's solve counts.
    let mut planned: Option<(u32, TickPlan)> = None;

    while bus.wait(Duration::from_millis(1)) {
        while let Some(c) = commands.receive()? {
            if c.command == Command::STOP {
                return Ok(());
            }
        }
        let mut pending = Vec::new();
        while let Some(sample) = states.receive()? {
            pending.push(*sample);
        }
        let count = pending.len();
        for (i, msg) in pending.into_iter().enumerate() {
            let latest = i + 1 == count;
            if step(&layout, &mut robot, &mut solver, &ports, &mut planned, &msg, latest)? {
                return Ok(());
            }
        }
    }
    eprintln!("lsmdp-agent {me}: terminated by signal");
    Ok(())
}

/// Takes in one world state: observes the last joint action, then plans and,
/// for the latest state, acts. True when the episode is over.
fn step(
    layout: &Layout,
    robot: &mut SocialRobot,
    solver: &mut dyn SolveService,
    ports: &Ports,
    planned: &mut Option<(u32, TickPlan)>,
    msg: &WorldState,
    latest: bool,
) -> Result<bool, Box<dyn std::error::Error>> {
    if msg.schema != SCHEMA_VERSION {
        return Err(format!(
            "the world speaks bus schema {}, this robot {SCHEMA_VERSION}",
            msg.schema
        )
        .into());
    }
    if let Some((tick, plan)) = planned.take() {
        if tick + 1 != msg.tick {
            // A state we already took in (history after a reconnect): skip.
            *planned = Some((tick, plan));
            return Ok(false);
        }
        let actions = msg.last_actions.map(|a| Action::from_index(a).unwrap_or(Action::Stay));
        robot.observe(actions);
        send(&ports.telemetry, telemetry(robot, tick, &plan), "telemetry")?;
    } else if msg.tick > 0 && robot.level() > 0 {
        // Joined mid-episode without the history: beliefs cannot be rebuilt.
        return Err(format!("joined at tick {} without the world's history", msg.tick).into());
    }
    if msg.done != 0 {
        return Ok(true);
    }
    let xy = msg.state.map(i64::from);
    let state = layout
        .state_from_xy([[xy[0], xy[1]], [xy[2], xy[3]], [xy[4], xy[5]], [xy[6], xy[7]]])
        .map_err(|e| format!("the world sent an invalid state: {e}"))?;
    let index = layout.index(&state);
    let plan = loop {
        match robot.plan(solver, index) {
            Ok(plan) => break plan,
            Err(SolveError::UnknownTable(id)) => {
                eprintln!(
                    "lsmdp-agent {}: the solver lost table {id:016x}; planning from scratch",
                    robot.me()
                );
                robot.forget_tables();
            }
            Err(e) => return Err(e.into()),
        }
    };
    if latest {
        let action = ActionMsg {
            schema: SCHEMA_VERSION,
            robot: robot.me() as u32,
            tick: msg.tick,
            action: plan.action as u32,
        };
        send(&ports.actions, action, "action")?;
    }
    *planned = Some((msg.tick, plan));
    Ok(false)
}

fn telemetry(robot: &SocialRobot, tick: u32, plan: &TickPlan) -> Telemetry {
    let marginals = robot.marginals();
    Telemetry {
        schema: SCHEMA_VERSION,
        robot: robot.me() as u32,
        tick,
        kind: Telemetry::SOCIAL,
        level: u32::from(robot.level()),
        has_belief: u32::from(marginals.is_some()),
        held: marginals.as_ref().map_or(0, |m| m.held as u32),
        solves_asked: plan.solves as u32,
        solves_cached: plan.cached as u32,
        reserved: 0,
        goals: marginals.as_ref().map_or([0.0; 3], |m| m.goals),
        interactions: marginals.as_ref().map_or([[0.0; 6]; 3], |m| m.interactions),
    }
}
