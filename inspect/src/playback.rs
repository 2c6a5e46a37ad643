//! A record played onto a bus as if its run were live (`lsmdp record
//! play`): the run's header, then each tick's world state and the robots'
//! telemetry after the tick before, at a steady rate, so the live viewer,
//! `lsmdp topic` and anything else that follows a run follow it. It joins
//! as the run's world, the one process a record stands for.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use bus_schemas::introspect::RUN_PROCESSES;
use bus_schemas::{
    Bus, BusError, FALLBACK_POLL, Pub, RunHeader, SCHEMA_VERSION, Telemetry, WorldState, deliver_history,
};
use world::record::Tick;
use world::{Goal, InteractionKind};

use crate::Recording;

/// Why a record could not be played onto a bus.
#[derive(Debug, thiserror::Error)]
pub enum PlaybackError {
    /// The bus refused to join or to publish.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// Another run's processes live on the prefix.
    #[error("bus prefix {prefix} is in use by a live run ({others} processes); choose another --prefix")]
    InUse {
        /// The bus prefix asked for.
        prefix: String,
        /// The run's processes found there.
        others: usize,
    },
    /// The record's absolute path could not be found.
    #[error("{path}: cannot find the record: {error}")]
    Path {
        /// The record's path as given.
        path: PathBuf,
        /// What looking it up said.
        error: std::io::Error,
    },
}

/// How far a playback went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Played {
    /// Every tick's state went out.
    All,
    /// Asked to stop (Ctrl-C) before the state of this tick went out.
    Stopped(u32),
}

/// The world's publishers of a run's bus, held by a record's playback.
pub struct Player {
    bus: Bus,
    header: Pub<RunHeader>,
    states: Pub<WorldState>,
    telemetry: [Pub<Telemetry>; 2],
}

impl Player {
    /// Joins bus `prefix` as its world, refusing a prefix where another
    /// run's processes live.
    pub fn join(prefix: &str) -> Result<Player, PlaybackError> {
        let bus = Bus::join(prefix, "world")?;
        bus.cleanup_dead_nodes();
        let ours = bus
            .live_nodes()
            .iter()
            .filter(|n| RUN_PROCESSES.contains(&n.as_str()))
            .count();
        if ours > 1 {
            return Err(PlaybackError::InUse {
                prefix: prefix.to_string(),
                others: ours - 1,
            });
        }
        Ok(Player {
            header: bus.run_header_publisher()?,
            states: bus.world_state_publisher()?,
            telemetry: [bus.telemetry_publisher(0)?, bus.telemetry_publisher(1)?],
            bus,
        })
    }

    /// Publishes `recording` at `rate` ticks per second: its header at once
    /// (naming the record's absolute path, where late joiners read the
    /// ticks before them), then state `t` with the telemetry of tick `t − 1`
    /// every `1/rate` s; the last state is marked done when the episode
    /// ended (a record cut short ends as a world that died would).
    pub fn publish(&self, recording: &Recording, rate: f64) -> Result<Played, PlaybackError> {
        let header = &recording.header;
        let layout = &recording.layout;
        let path = std::fs::canonicalize(&recording.path).map_err(|error| PlaybackError::Path {
            path: recording.path.clone(),
            error,
        })?;
        let run = RunHeader::new(
            header.ticks,
            header.seed,
            [layout.width(), layout.height()],
            layout.entity_cells(),
            &path,
        );
        self.bus.send(&self.header, run)?;
        let ticks = &recording.ticks;
        let ended = ticks.last().is_some_and(|t| t.end.is_some());
        let started = Instant::now();
        for t in 0..=ticks.len() {
            let due = started + Duration::from_secs_f64(t as f64 / rate);
            if !self.wait_until(due) {
                return Ok(Played::Stopped(t as u32));
            }
            let previous = t.checked_sub(1).map(|p| &ticks[p]);
            let state = match ticks.get(t) {
                Some(tick) => tick.state,
                None => previous.map_or_else(|| layout.state_flat(&layout.start()), |p| p.next_state),
            };
            let mut message = WorldState::at(
                t as u32,
                header.ticks,
                state,
                previous.map(|p| (p.actions, p.defaulted)),
            );
            if ended && t == ticks.len() {
                message = message.last();
            }
            self.bus.send(&self.states, message)?;
            if let Some(p) = previous {
                for (r, publisher) in self.telemetry.iter().enumerate() {
                    self.bus.send(publisher, telemetry(p, r, header.levels[r]))?;
                }
            }
        }
        Ok(Played::All)
    }

    /// Keeps the bus for late joiners (handing them the history) for
    /// `how_long`, or until asked to stop when `None`; false when asked to stop.
    pub fn hold(&self, how_long: Option<Duration>) -> bool {
        match how_long {
            Some(d) => self.wait_until(Instant::now() + d),
            None => {
                while self.wait_until(Instant::now() + FALLBACK_POLL) {}
                false
            }
        }
    }

    /// Leaves the bus and removes its shared memory, once no one else holds it.
    pub fn finish(self) {
        let prefix = self.bus.prefix().to_string();
        drop(self);
        Bus::remove_leftovers(&prefix);
    }

    /// Hands the history to whoever joined, until `due`; false when asked to stop.
    fn wait_until(&self, due: Instant) -> bool {
        loop {
            // The header last: a follower that has it has the states before it.
            deliver_history(&self.states);
            self.telemetry.iter().for_each(deliver_history);
            deliver_history(&self.header);
            let left = due.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return !bus_schemas::termination_requested();
            }
            if !self.bus.wait(left.min(FALLBACK_POLL)) {
                return false;
            }
        }
    }
}

/// Robot `robot`'s telemetry after `tick` as its record line has it (a
/// record does not say a robot's kind: social).
fn telemetry(tick: &Tick, robot: usize, level: u8) -> Telemetry {
    let belief = tick.beliefs[robot].as_ref();
    let (mut goals, mut interactions) = ([0.0; 3], [[0.0; 6]; 3]);
    for g in Goal::ALL {
        goals[g.index()] = belief.and_then(|b| b.goals.get(g.name())).copied().unwrap_or(0.0);
        let row = belief.and_then(|b| b.interactions.get(g.name()));
        for k in InteractionKind::ALL {
            interactions[g.index()][k.index()] = row.and_then(|r| r.get(k.name())).copied().unwrap_or(0.0);
        }
    }
    let count = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
    Telemetry {
        schema: SCHEMA_VERSION,
        robot: robot as u32,
        tick: tick.tick,
        kind: Telemetry::SOCIAL,
        level: u32::from(level),
        has_belief: u32::from(belief.is_some()),
        held: belief.map_or(0, |b| count(b.held)),
        solves_asked: count(tick.solves[robot].asked),
        solves_cached: count(tick.solves[robot].cached),
        reserved: 0,
        goals,
        interactions,
    }
}
