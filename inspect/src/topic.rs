//! `lsmdp topic echo` and `lsmdp topic hz`: a subscriber to one topic of a
//! live run, printing its messages (one JSON object a line) or their
//! rate. Like the viewer it only subscribes, so it cannot slow the run.

use std::time::{Duration, Instant};

use bus_schemas::introspect::{Topic, run_is_live};
use bus_schemas::{
    ActionMsg, Bus, Command, FALLBACK_POLL, Hello, RunHeader, SolverStatsMsg, Sub, Telemetry, WorldState,
};
use serde_json::{Value, json};

/// How long a run may show none of its own processes before we say it has ended.
const GONE_AFTER: Duration = Duration::from_secs(1);

/// A subscriber to one topic.
enum Tap {
    State(Sub<WorldState>),
    Header(Sub<RunHeader>),
    Action(Sub<ActionMsg>),
    Telemetry(Sub<Telemetry>),
    Hello(Sub<Hello>),
    Command(Sub<Command>),
    Stats(Sub<SolverStatsMsg>),
}

/// Why a topic of a live run could not be subscribed to or read.
#[derive(Debug, thiserror::Error)]
pub enum TopicError {
    /// No process of the run lives on the prefix.
    #[error("no live run on bus prefix {prefix} (`lsmdp runs` lists them)")]
    NoLiveRun {
        /// The bus prefix asked for.
        prefix: String,
    },
    /// The bus refused to join or to subscribe.
    #[error(transparent)]
    Bus(#[from] bus_schemas::BusError),
    /// A message could not be taken from the subscriber.
    #[error("cannot receive: {0}")]
    Receive(iceoryx2::port::ReceiveError),
}

impl Tap {
    fn open(bus: &Bus, topic: Topic) -> Result<Tap, TopicError> {
        Ok(match topic {
            Topic::WorldState => Tap::State(bus.world_state_subscriber()?),
            Topic::RunHeader => Tap::Header(bus.run_header_subscriber()?),
            Topic::Action(r) => Tap::Action(bus.action_subscriber(r)?),
            Topic::Telemetry(r) => Tap::Telemetry(bus.telemetry_subscriber(r)?),
            Topic::Hello => Tap::Hello(bus.hello_subscriber()?),
            Topic::Command => Tap::Command(bus.command_subscriber()?),
            Topic::SolverStats => Tap::Stats(bus.stats_subscriber()?),
        })
    }

    /// The next message waiting, if any, its fields by name.
    fn next(&self) -> Result<Option<Value>, TopicError> {
        fn take<T: std::fmt::Debug + Copy + iceoryx2::prelude::ZeroCopySend>(
            sub: &Sub<T>,
            json: fn(&T) -> Value,
        ) -> Result<Option<Value>, TopicError> {
            let sample = sub.receive().map_err(TopicError::Receive)?;
            Ok(sample.map(|s| json(&s)))
        }
        match self {
            Tap::State(s) => take(s, state_json),
            Tap::Header(s) => take(s, header_json),
            Tap::Action(s) => take(
                s,
                |m| json!({"schema": m.schema, "robot": m.robot, "tick": m.tick, "action": m.action}),
            ),
            Tap::Telemetry(s) => take(s, telemetry_json),
            Tap::Hello(s) => take(s, |m| {
                json!({"magic": m.magic, "schema": m.schema, "role": m.role, "robot": m.robot, "pid": m.pid,
                    "detail": m.detail()})
            }),
            // The run's token stays with the run.
            Tap::Command(s) => take(s, |m| json!({"schema": m.schema, "command": m.command})),
            Tap::Stats(s) => take(s, stats_json),
        }
    }
}

fn state_json(m: &WorldState) -> Value {
    json!({"schema": m.schema, "tick": m.tick, "horizon": m.horizon, "state": m.state,
        "last_actions": m.last_actions, "defaulted": m.defaulted, "done": m.done})
}

fn header_json(m: &RunHeader) -> Value {
    let record = m.record().map(|p| p.display().to_string());
    json!({"schema": m.schema, "ticks": m.ticks, "seed": m.seed, "grid": m.grid, "cells": m.cells,
        "record": record})
}

fn telemetry_json(m: &Telemetry) -> Value {
    json!({"schema": m.schema, "robot": m.robot, "tick": m.tick, "kind": m.kind, "level": m.level,
        "has_belief": m.has_belief, "held": m.held, "solves_asked": m.solves_asked,
        "solves_cached": m.solves_cached, "goals": m.goals, "interactions": m.interactions})
}

fn stats_json(m: &SolverStatsMsg) -> Value {
    json!({"schema": m.schema, "batches": m.batches, "requests": m.requests, "cached": m.cached,
        "errors": m.errors, "sweeps": m.sweeps, "evicted": m.evicted, "table_bytes": m.table_bytes,
        "last_batch_ms": m.last_batch_ms, "backups": m.backups, "busy": m.busy,
        "abandoned": m.abandoned, "queued": m.queued})
}

/// A subscription to `topic` on the live run with `prefix`.
pub struct Subscription {
    bus: Bus,
    tap: Tap,
    prefix: String,
    alone_since: Option<Instant>,
}

impl Subscription {
    /// Joins the run on `prefix` (refused when no process of it lives) and
    /// subscribes to `topic`.
    pub fn open(prefix: &str, topic: Topic, role: &str) -> Result<Subscription, TopicError> {
        if !run_is_live(prefix) {
            return Err(TopicError::NoLiveRun {
                prefix: prefix.to_string(),
            });
        }
        let bus = Bus::join(prefix, &format!("{role}-{}", std::process::id()))?;
        let tap = Tap::open(&bus, topic)?;
        Ok(Subscription {
            bus,
            tap,
            prefix: prefix.to_string(),
            alone_since: None,
        })
    }

    /// The messages that came in the next moment; `None` once the run has
    /// ended (none of its own processes lives) or this process is asked to stop.
    pub fn poll(&mut self) -> Result<Option<Vec<Value>>, TopicError> {
        if !self.bus.wait(FALLBACK_POLL) {
            return Ok(None);
        }
        let mut got = Vec::new();
        while let Some(m) = self.tap.next()? {
            got.push(m);
        }
        if !got.is_empty() || run_is_live(&self.prefix) {
            self.alone_since = None;
        } else if self.alone_since.get_or_insert_with(Instant::now).elapsed() > GONE_AFTER {
            return Ok(None);
        }
        Ok(Some(got))
    }
}

/// Rates of a topic over windows of time, as `ros2 topic hz` prints them.
pub struct Rate {
    window: Duration,
    started: Instant,
    count: u64,
    total: u64,
    first: Option<Instant>,
}

impl Rate {
    /// Rates over windows of `window`.
    pub fn new(window: Duration) -> Rate {
        Rate {
            window,
            started: Instant::now(),
            count: 0,
            total: 0,
            first: None,
        }
    }

    /// Counts `n` messages; at the end of a window, its line.
    pub fn count(&mut self, n: usize) -> Option<String> {
        if n > 0 {
            self.first.get_or_insert_with(Instant::now);
        }
        self.count += n as u64;
        self.total += n as u64;
        let elapsed = self.started.elapsed();
        if elapsed < self.window {
            return None;
        }
        let line = format!(
            "{:.2} Hz over the last {:.1} s ({} messages; {} in all)",
            self.count as f64 / elapsed.as_secs_f64(),
            elapsed.as_secs_f64(),
            self.count,
            self.total
        );
        self.started = Instant::now();
        self.count = 0;
        Some(line)
    }

    /// The mean rate since the first message, for the closing line.
    pub fn summary(&self) -> String {
        let seconds = self.first.map_or(0.0, |f| f.elapsed().as_secs_f64());
        let rate = if seconds > 0.0 {
            self.total as f64 / seconds
        } else {
            0.0
        };
        format!("{} messages, {rate:.2} Hz on average", self.total)
    }
}
