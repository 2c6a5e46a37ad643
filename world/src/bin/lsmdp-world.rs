//! `lsmdp-world`: the world process, the only writer of world state. It
//! publishes the state every tick, collects one action per robot on that
//! robot's own service until the tick's deadline (a robot that has not
//! answered stays, and that is recorded), draws clashes from the run's seed,
//! and writes the episode record, flushed every tick. It publishes the
//! run's header once (the layout and the record's absolute path), so a
//! viewer that joins late reads the ticks before it from the record.
//!
//! A restarted world (`--resume`) goes on from its record: the clash draw
//! depends only on the seed and the tick, so replaying the recorded actions
//! restores the state, and the recorded states are published again as the
//! history robots that join later rebuild from.

use bus_schemas::process::ProcessError;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use bus_schemas::{
    ActionMsg, Bus, CommandKind, FALLBACK_POLL, Pub, Role, RunHeader, Sub, Telemetry, WorldState, deliver_history,
};
use clap::Parser;
use world::record::{Header, Parameters, RecordError, RecordWriter, Solves, Tick, parse_parameters};
use world::wire::{accepts_telemetry, belief, check_action};
use world::{Action, EndReason, EndWatch, Episode, EpisodeArgs, TickOutcome};

/// The world of a run.
#[derive(Parser)]
#[command(name = "lsmdp-world", version)]
struct Args {
    /// The run's bus prefix.
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: String,
    #[command(flatten)]
    episode: EpisodeArgs,
    /// Where to write the record.
    #[arg(long, value_name = "FILE")]
    out: std::path::PathBuf,
    /// How long the world waits for each robot's action, in ms: one value for
    /// both, or YELLOW,RED.
    #[arg(long, default_value = "600000", value_parser = parse_deadlines)]
    deadline_ms: Deadlines,
    /// The planner parameters to record in the header, as JSON.
    #[arg(long, value_parser = parse_parameters)]
    parameters: Parameters,
    /// Start at once instead of waiting for the launcher's start command.
    #[arg(long)]
    no_wait: bool,
    /// Go on from the record at `--out` (a restart): keep its ticks, replay
    /// them, and play the rest. Starts at once.
    #[arg(long)]
    resume: bool,
}

fn main() -> ExitCode {
    let args = match bus_schemas::process::parse_args::<Args>("lsmdp-world") {
        Ok(a) => a,
        Err(code) => return code,
    };
    match run(&args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(3),
        Err(e) => e.exit("lsmdp-world"),
    }
}

/// What the world hears from robots.
struct Inputs {
    actions: [Sub<ActionMsg>; 2],
    telemetry: [Sub<Telemetry>; 2],
    commands: Sub<bus_schemas::Command>,
}

/// A tick played whose record line waits for the robots' beliefs.
struct Played {
    tick: u32,
    actions: [Action; 2],
    defaulted: [bool; 2],
    outcome: TickOutcome,
}

/// Runs the episode; false when it was stopped before the end.
fn run(args: &Args) -> Result<bool, ProcessError> {
    let episode = args.episode.resolve().map_err(|e| e.to_string())?;
    let layout = episode.layout.clone();
    let bus = Bus::join(&args.prefix, "world")?;
    let states = bus.world_state_publisher()?;
    let inputs = Inputs::open(&bus)?;
    let (mut record, recorded) = open_record(args, &Header::new(&episode, args.parameters.clone()))?;
    let header = bus.run_header_publisher()?;
    bus.send(&header, run_header(&args.out, &episode)?)?;
    let _hello = bus.say_hello(Role::World, 0)?;
    if !args.no_wait && !args.resume && !wait_for_start(&bus, &inputs, &header)? {
        return Ok(false);
    }
    let deadline = args.deadline_ms.0.map(Duration::from_millis);
    let mut world = Episode::new(&layout, episode.seed);
    let mut end = EndWatch::new(episode.end, &episode.scenario, &layout, &world.state(), episode.ticks);
    // What led to the state about to be published: the last joint action and its defaults.
    let mut previous = replay(args, &recorded, &mut world, &mut end, &bus, &states, episode.ticks)?;
    if args.resume {
        eprintln!(
            "lsmdp-world: resumed from {} at tick {}",
            args.out.display(),
            recorded.len()
        );
    }
    let mut gone = [false; 2];
    let mut played: Option<Played> = None;
    for tick in recorded.len() as u32..=episode.ticks {
        let done = end.ended().is_some();
        let mut message = WorldState::at(tick, episode.ticks, layout.state_flat(&world.state()), previous);
        if done {
            message = message.last();
        }
        bus.send(&states, message)?;
        let waiting = Waiting {
            tick,
            done,
            want_beliefs: played.is_some(),
            deadline,
        };
        let Some((actions, beliefs)) = collect(&bus, &inputs, (&states, &header), &waiting, &mut gone)? else {
            return Ok(false);
        };
        if let Some(p) = played.take() {
            let line = p.line(&layout, beliefs).ending(end.ended());
            record.tick(&line).map_err(|error| RecordError::Write {
                path: args.out.clone(),
                error,
            })?;
        }
        if done {
            break;
        }
        let next = Played::advance(&mut world, &mut end, tick, actions);
        previous = Some((next.actions.map(|a| a as u8), next.defaulted));
        played = Some(next);
    }
    let why = end.ended().map_or("?", EndReason::name);
    eprintln!("lsmdp-world: episode complete, {} ticks ({why})", end.ticks());
    Ok(true)
}

/// The run's header: the episode's cap, seed and layout, and the record's
/// absolute path (one too long to carry is left out, and said).
fn run_header(out: &std::path::Path, episode: &world::ResolvedEpisode) -> Result<RunHeader, ProcessError> {
    let record = std::fs::canonicalize(out).map_err(|e| format!("{}: cannot find the record: {e}", out.display()))?;
    let layout = &episode.layout;
    let header = RunHeader::new(
        episode.ticks,
        episode.seed,
        [layout.width(), layout.height()],
        layout.entity_cells(),
        &record,
    );
    if header.record().is_none() {
        eprintln!(
            "lsmdp-world: {}: the path is too long for the run's header; viewers that join late see only the ticks the bus still holds",
            record.display()
        );
    }
    Ok(header)
}

impl Inputs {
    /// Subscribes to both robots' actions and telemetry and to the launcher's commands.
    fn open(bus: &Bus) -> Result<Inputs, bus_schemas::BusError> {
        Ok(Inputs {
            actions: [bus.action_subscriber(0)?, bus.action_subscriber(1)?],
            telemetry: [bus.telemetry_subscriber(0)?, bus.telemetry_subscriber(1)?],
            commands: bus.command_subscriber()?,
        })
    }
}

/// The record at `--out` with `header`: created afresh, or reopened with the
/// ticks it holds when the world resumes.
fn open_record(args: &Args, header: &Header) -> Result<(RecordWriter, Vec<Tick>), RecordError> {
    if args.resume {
        return RecordWriter::resume(&args.out, header);
    }
    let writer = RecordWriter::create(&args.out, header).map_err(|error| RecordError::Write {
        path: args.out.clone(),
        error,
    })?;
    Ok((writer, Vec::new()))
}

impl Played {
    /// Plays `tick` with the robots' `actions` (a robot that gave none stays,
    /// said on stderr) and takes the result through the end rule.
    fn advance(world: &mut Episode, end: &mut EndWatch, tick: u32, actions: [Option<Action>; 2]) -> Played {
        let defaulted = actions.map(|a| a.is_none());
        for (r, d) in defaulted.iter().enumerate() {
            if *d {
                eprintln!("lsmdp-world: robot {r} did not answer by the deadline of tick {tick}; it stays");
            }
        }
        let actions = actions.map(|a| a.unwrap_or(Action::Stay));
        let outcome = world.advance(actions);
        end.see(world.layout(), &outcome.before, &outcome.outcome.state);
        Played {
            tick,
            actions,
            defaulted,
            outcome,
        }
    }

    /// The record line of the tick, with the robots' telemetry after it.
    fn line(self, layout: &world::Layout, telemetry: [Option<Telemetry>; 2]) -> Tick {
        let solves = telemetry.map(|t| {
            t.map_or(Solves::default(), |t| Solves {
                asked: t.solves_asked as usize,
                cached: t.solves_cached as usize,
            })
        });
        let beliefs = telemetry.map(|t| t.and_then(belief));
        Tick::played(
            self.tick,
            layout,
            self.actions,
            self.defaulted,
            &self.outcome,
            beliefs,
            solves,
        )
    }
}

/// The last joint action and its defaults, and what led to the state about to be published.
type Previous = Option<([u8; 2], [bool; 2])>;

/// Plays the ticks of a resumed `recorded` episode again, publishing each
/// state (robots rejoin from them) and taking each through the end rule,
/// refusing a record that does not replay; what led to the state reached.
fn replay(
    args: &Args,
    recorded: &[world::record::Tick],
    world: &mut Episode,
    end: &mut EndWatch,
    bus: &Bus,
    states: &Pub<WorldState>,
    ticks: u32,
) -> Result<Previous, ProcessError> {
    let layout = world.layout().clone();
    let mut previous: Previous = None;
    for line in recorded {
        let at = |state: &world::State| layout.state_flat(state);
        if at(&world.state()) != line.state {
            return Err(format!(
                "{}: tick {} does not replay from the ticks before it",
                args.out.display(),
                line.tick
            )
            .into());
        }
        bus.send(states, WorldState::at(line.tick, ticks, at(&world.state()), previous))?;
        let actions = line.actions.map(|a| Action::from_index(a).unwrap_or(Action::Stay));
        let outcome = world.advance(actions);
        end.see(&layout, &outcome.before, &outcome.outcome.state);
        if at(&outcome.outcome.state) != line.next_state {
            return Err(format!(
                "{}: tick {} does not replay (another seed?)",
                args.out.display(),
                line.tick
            )
            .into());
        }
        previous = Some((line.actions, line.defaulted));
    }
    Ok(previous)
}

/// Waits for the launcher's start, handing the run's header to viewers that
/// join meanwhile; false on stop or a signal.
fn wait_for_start(bus: &Bus, inputs: &Inputs, header: &Pub<RunHeader>) -> Result<bool, ProcessError> {
    while bus.wait(FALLBACK_POLL) {
        deliver_history(header);
        while let Some(c) = inputs.commands.receive()? {
            if !bus.obeys(&c) {
                continue;
            }
            match c.kind() {
                Some(CommandKind::Start) => return Ok(true),
                Some(CommandKind::Stop) => return Ok(false),
                Some(CommandKind::Gone(_)) | None => {}
            }
        }
    }
    Ok(false)
}

/// What the world waits for in one tick.
struct Waiting {
    tick: u32,
    /// The episode is over: no actions, only the last beliefs.
    done: bool,
    /// The robots' beliefs after the previous tick are due (not when the
    /// previous tick's line is already in a resumed record).
    want_beliefs: bool,
    deadline: [Duration; 2],
}

/// The robots' actions for the tick and their beliefs after the previous one,
/// gathered until all are in or the deadline passes (at once for a robot
/// the launcher said is gone); `None` when stopped.
#[allow(clippy::type_complexity)]
fn collect(
    bus: &Bus,
    inputs: &Inputs,
    (states, header): (&Pub<WorldState>, &Pub<RunHeader>),
    waiting: &Waiting,
    gone: &mut [bool; 2],
) -> Result<Option<([Option<Action>; 2], [Option<Telemetry>; 2])>, ProcessError> {
    let Waiting {
        tick,
        done,
        want_beliefs,
        deadline,
    } = *waiting;
    let started = Instant::now();
    let mut actions = [None; 2];
    let mut beliefs = [None; 2];
    loop {
        for r in 0..2 {
            while let Some(m) = inputs.actions[r].receive()? {
                match check_action(&m, r, tick, done, actions[r].is_some()) {
                    Ok(a) => actions[r] = Some(a),
                    Err(why) => eprintln!("lsmdp-world: rejected an action on robot {r}'s service: {why}"),
                }
            }
            while let Some(t) = inputs.telemetry[r].receive()? {
                if want_beliefs && accepts_telemetry(&t, r, tick) {
                    beliefs[r] = Some(*t);
                }
            }
        }
        // Still waiting on a robot that has not answered in full, within its deadline.
        let left = (0..2)
            .filter(|&r| {
                let answered = (done || actions[r].is_some()) && (!want_beliefs || beliefs[r].is_some());
                !answered && !gone[r]
            })
            .map(|r| deadline[r].saturating_sub(started.elapsed()))
            .filter(|left| !left.is_zero())
            .min();
        let Some(left) = left else {
            return Ok(Some((actions, beliefs)));
        };
        while let Some(c) = inputs.commands.receive()? {
            if !bus.obeys(&c) {
                continue;
            }
            match c.kind() {
                Some(CommandKind::Stop) => return Ok(None),
                Some(CommandKind::Gone(r)) => {
                    eprintln!("lsmdp-world: robot {r} is gone for good; it stays from now on");
                    gone[r] = true;
                }
                Some(CommandKind::Start) | None => {}
            }
        }
        // A robot or viewer that (re)joined gets the history now, not at the next tick.
        deliver_history(states);
        deliver_history(header);
        if !bus.wait(left.min(FALLBACK_POLL)) {
            return Ok(None);
        }
    }
}

/// Each robot's deadline in ms.
#[derive(Clone, Copy, Debug)]
struct Deadlines([u64; 2]);

/// `MS` or `YELLOW_MS,RED_MS`, for `--deadline-ms`.
fn parse_deadlines(text: &str) -> Result<Deadlines, Box<dyn std::error::Error + Send + Sync>> {
    let values: Result<Vec<u64>, _> = text.split(',').map(|v| v.trim().parse::<u64>()).collect();
    match values.as_deref() {
        Ok(v) if v.contains(&0) => {
            Err(format!("a deadline of 0 ms leaves no robot time to answer, got `{text}`").into())
        }
        Ok(&[both]) => Ok(Deadlines([both; 2])),
        Ok(&[yellow, red]) => Ok(Deadlines([yellow, red])),
        _ => Err(format!("expected MS or YELLOW_MS,RED_MS, got `{text}`").into()),
    }
}
