//! `lsmdp-agent`: one robot as its own process. It follows the world's state
//! and publishes an action and its telemetry every tick. What decides the
//! action is its kind: the social planner (`social.rs`), a plan file
//! (`scripted.rs`), or a person at the keyboard (`human.rs`). The world
//! cannot tell them apart.
//!
//! A restarted robot receives the world's history on joining, replays it
//! (the social robot plans at every past state and observes every past joint
//! action — the solver's cache answers the repeated requests) and rejoins at
//! the current tick. A state it has already answered (a restarted world asks
//! again) gets the same answer again.

mod human;
mod scripted;
mod social;

use bus_schemas::process::ProcessError;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use agents::args::{AgentKind, PlannerArgs, PruneArgs};
use agents::wire::{last_actions, state_of};
use bus_schemas::{ActionMsg, Bus, Command, CommandKind, Pub, Role, SCHEMA_VERSION, Sub, Telemetry, WorldState};
use clap::Parser;
use world::{Action, EpisodeArgs};

/// One robot of a run.
#[derive(Parser)]
#[command(name = "lsmdp-agent", version)]
struct Args {
    /// The run's bus prefix.
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: String,
    /// Which robot: 0 (yellow) or 1 (red).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=1))]
    robot: u8,
    /// What drives the robot.
    #[arg(long, value_enum, default_value_t = AgentKind::Social)]
    kind: AgentKind,
    /// The plan file a scripted robot plays.
    #[arg(long, value_name = "FILE", required_if_eq("kind", "scripted"))]
    plan: Option<PathBuf>,
    #[command(flatten)]
    episode: EpisodeArgs,
    #[command(flatten)]
    planner: PlannerArgs,
    #[command(flatten)]
    prune: PruneArgs,
    /// The world's record: where a robot that joins later than the bus's
    /// history reaches back (1024 ticks) finds the ticks before it.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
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
        Err(e) => e.exit(&format!("lsmdp-agent {}", args.robot)),
    }
}

/// What decides one robot's actions.
trait Driver {
    /// Takes in one world state (the history first, then each new tick) and,
    /// for the latest state of an unfinished episode, acts. True when the
    /// episode is over.
    fn take(&mut self, msg: &WorldState, latest: bool, ports: &Ports) -> Result<bool, ProcessError>;

    /// Runs while no state is waiting; true to leave.
    fn idle(&mut self, _ports: &Ports) -> Result<bool, ProcessError> {
        Ok(false)
    }
}

/// The ports a robot speaks on.
struct Ports<'a> {
    bus: &'a Bus,
    me: usize,
    actions: Pub<ActionMsg>,
    telemetry: Pub<Telemetry>,
    /// What was sent for the last few states, to send again when asked again.
    answers: RefCell<VecDeque<Answer>>,
}

/// What a robot sent on taking in the state of `tick`: its telemetry after
/// tick − 1 and its action.
#[derive(Clone, Copy)]
struct Answer {
    tick: u32,
    telemetry: Option<Telemetry>,
    action: Option<ActionMsg>,
}

/// How many states back a robot can answer again (a restarted world asks for
/// the tick after its record's last line, at most two behind a robot).
const ANSWERS_KEPT: usize = 4;

impl Ports<'_> {
    /// Plays `action` at `tick`.
    fn act(&self, tick: u32, action: Action) -> Result<(), ProcessError> {
        let msg = ActionMsg {
            schema: SCHEMA_VERSION,
            robot: self.me as u32,
            tick,
            action: action as u32,
        };
        self.answer(tick).action = Some(msg);
        Ok(self.bus.send(&self.actions, msg)?)
    }

    /// Publishes telemetry after `msg.tick`.
    fn send_telemetry(&self, msg: Telemetry) -> Result<(), ProcessError> {
        self.answer(msg.tick + 1).telemetry = Some(msg);
        Ok(self.bus.send(&self.telemetry, msg)?)
    }

    /// The answer being made to the state of `tick`.
    fn answer(&self, tick: u32) -> std::cell::RefMut<'_, Answer> {
        let mut answers = self.answers.borrow_mut();
        if answers.back().is_none_or(|a| a.tick != tick) {
            answers.push_back(Answer {
                tick,
                telemetry: None,
                action: None,
            });
            if answers.len() > ANSWERS_KEPT {
                answers.pop_front();
            }
        }
        std::cell::RefMut::map(answers, |a| a.back_mut().expect("just pushed"))
    }

    /// The latest tick this robot has answered (its action, or at the
    /// episode's end only its last beliefs).
    fn answered_until(&self) -> Option<u32> {
        self.answers
            .borrow()
            .iter()
            .rev()
            .find(|a| a.action.is_some() || a.telemetry.is_some())
            .map(|a| a.tick)
    }

    /// Sends again what was sent for the state of `tick`, if it is still kept.
    fn answer_again(&self, tick: u32) -> Result<(), ProcessError> {
        let Some(answer) = self.answers.borrow().iter().find(|a| a.tick == tick).copied() else {
            return Ok(());
        };
        if let Some(t) = answer.telemetry {
            self.bus.send(&self.telemetry, t)?;
        }
        if let Some(a) = answer.action {
            self.bus.send(&self.actions, a)?;
        }
        Ok(())
    }

    /// Tells the world (and any viewer) that a robot of `kind`, which holds no
    /// beliefs, has taken in the joint action of `tick`.
    fn no_beliefs(&self, tick: u32, kind: u32) -> Result<(), ProcessError> {
        let msg = Telemetry {
            schema: SCHEMA_VERSION,
            robot: self.me as u32,
            tick,
            kind,
            level: 0,
            has_belief: 0,
            held: 0,
            solves_asked: 0,
            solves_cached: 0,
            reserved: 0,
            goals: [0.0; 3],
            interactions: [[0.0; 6]; 3],
        };
        self.send_telemetry(msg)
    }
}

fn run(args: &Args) -> Result<(), ProcessError> {
    let me = usize::from(args.robot);
    let episode = args.episode.resolve().map_err(|e| e.to_string())?;
    let layout = episode.layout.clone();
    let bus = Bus::join(&args.prefix, &format!("agent-{me}"))?;
    let states = bus.world_state_subscriber()?;
    let commands = bus.command_subscriber()?;
    let ports = Ports {
        bus: &bus,
        me,
        actions: bus.action_publisher(me)?,
        telemetry: bus.telemetry_publisher(me)?,
        answers: RefCell::new(VecDeque::new()),
    };
    let mut driver: Box<dyn Driver + '_> = match args.kind {
        AgentKind::Social => Box::new(social::Social::new(
            &bus,
            &episode,
            me,
            args.planner.config(Some(&args.prune)),
            Duration::from_millis(args.solve_timeout_ms),
        )?),
        AgentKind::Scripted => {
            let path = args.plan.as_deref().expect("clap requires --plan");
            Box::new(scripted::Scripted::new(&layout, me, path)?)
        }
        AgentKind::Human => Box::new(human::Human::new(&bus, &episode, me)?),
    };
    let _hello = bus.say_hello(Role::Agent, me)?;
    follow(
        &bus,
        &commands,
        &states,
        &ports,
        driver.as_mut(),
        args.record.as_deref(),
    )?;
    Ok(())
}

/// The states of ticks `0..first` as the world sent them, rebuilt from its
/// record, for a robot whose bus history begins at `first`.
fn states_before(first: &WorldState, record: &std::path::Path) -> Result<Vec<WorldState>, ProcessError> {
    let ticks = world::record::WholeRecord::read(record)?.ticks;
    let wanted = first.tick as usize;
    if ticks.len() < wanted {
        return Err(format!(
            "{}: holds {} ticks, the bus's history begins at tick {wanted}",
            record.display(),
            ticks.len()
        )
        .into());
    }
    Ok((0..wanted)
        .map(|j| {
            let previous = j.checked_sub(1).map(|p| (ticks[p].actions, ticks[p].defaulted));
            WorldState::at(j as u32, first.horizon, ticks[j].state, previous)
        })
        .collect())
}

/// Feeds the driver every world state until the episode ends, the launcher
/// says stop, or a signal comes.
fn follow(
    bus: &Bus,
    commands: &Sub<Command>,
    states: &Sub<WorldState>,
    ports: &Ports,
    driver: &mut dyn Driver,
    record: Option<&std::path::Path>,
) -> Result<(), ProcessError> {
    let mut joined = false;
    while bus.wait(bus_schemas::FALLBACK_POLL) {
        while let Some(c) = commands.receive()? {
            if bus.obeys(&c) && c.kind() == Some(CommandKind::Stop) {
                return Ok(());
            }
        }
        let mut pending = Vec::new();
        while let Some(sample) = states.receive()? {
            if sample.schema != SCHEMA_VERSION {
                return Err(format!(
                    "the world speaks bus schema {}, this robot {SCHEMA_VERSION}",
                    sample.schema
                )
                .into());
            }
            pending.push(*sample);
        }
        if let Some(first) = pending.first().filter(|_| !joined).copied() {
            joined = true;
            if first.tick > 0
                && let Some(record) = record
            {
                // Joined later than the bus's history reaches back: the rest is in the record.
                let mut all = states_before(&first, record)?;
                eprintln!(
                    "lsmdp-agent {}: the bus's history begins at tick {}; ticks before it from {}",
                    ports.me,
                    first.tick,
                    record.display()
                );
                all.append(&mut pending);
                pending = all;
            }
        }
        let count = pending.len();
        for (i, msg) in pending.into_iter().enumerate() {
            let latest = i + 1 == count;
            if ports.answered_until().is_some_and(|t| msg.tick <= t) {
                // Asked again (a restarted world): the same answer again.
                if latest {
                    ports.answer_again(msg.tick)?;
                }
                continue;
            }
            // Over: a robot a launcher started stays until its STOP, so a world
            // killed before writing its last line and restarted is answered again.
            if driver.take(&msg, latest, ports)? && !bus.supervised() {
                return Ok(());
            }
        }
        if count == 0 && driver.idle(ports)? {
            return Ok(());
        }
    }
    eprintln!("lsmdp-agent {}: terminated by signal", ports.me);
    Ok(())
}
