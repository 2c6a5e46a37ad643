//! What a viewer shows: the episode's description and its ticks so far,
//! shared between the server's threads and whatever fills it (a record at
//! once, or the bus tick by tick).

use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::Duration;

use serde_json::{Value, json};
use world::record::Tick;
use world::{Goal, InteractionKind, Landmark, Layout};

use crate::recording::Recording;

/// The episode's description, sent once with the page.
#[derive(Clone, Debug)]
pub struct Meta {
    /// The page's heading.
    pub title: String,
    /// The line under it.
    pub subtitle: String,
    /// The layout drawn.
    pub layout: Layout,
    /// Reasoning levels, yellow then red, where known (a viewer attached to
    /// a run learns them from the robots' telemetry).
    pub levels: [Option<u8>; 2],
    /// Whether ticks will still arrive.
    pub live: bool,
}

/// Why no more ticks will come to a page: each is its own server-sent
/// event, so the page can tell a finished episode from a run or a viewer
/// that stopped.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Ending {
    /// The world finished the episode; why, when its record says (`settled`, ...).
    EpisodeEnded {
        /// The record's end reason.
        reason: Option<String>,
    },
    /// The run stopped before the episode's end (its world went away, a
    /// record cut short, a state this viewer cannot draw).
    RunStopped {
        /// What happened.
        why: String,
    },
    /// This viewer was stopped (Ctrl-C on `lsmdp view`): the run may go on.
    ViewerStopped,
}

impl Ending {
    /// The server-sent event's name.
    pub fn event(&self) -> &'static str {
        match self {
            Ending::EpisodeEnded { .. } => "episode-ended",
            Ending::RunStopped { .. } => "run-stopped",
            Ending::ViewerStopped => "viewer-stopped",
        }
    }

    /// The event's data, its name included.
    pub fn json(&self) -> Value {
        match self {
            Ending::EpisodeEnded { reason } => json!({"event": self.event(), "reason": reason}),
            Ending::RunStopped { why } => json!({"event": self.event(), "why": why}),
            Ending::ViewerStopped => json!({"event": self.event()}),
        }
    }
}

/// Ticks that changed, for an event stream.
pub struct Update {
    /// The changed ticks as JSON, in the order they changed.
    pub ticks: Vec<Value>,
    /// Where the next wait starts.
    pub seq: u64,
    /// Why no more ticks will come, once none will.
    pub ending: Option<Ending>,
}

struct Shown {
    levels: [Option<u8>; 2],
    ticks: Vec<Option<Tick>>,
    /// The tick each change touched, in order: change `n` is `changes[n]`.
    changes: Vec<u32>,
    ending: Option<Ending>,
}

/// The viewer's data, filled by one thread and read by the server's.
pub struct Feed {
    meta: Meta,
    shown: Mutex<Shown>,
    changed: Condvar,
}

impl Feed {
    /// A feed that ticks will be put into.
    pub fn new(meta: Meta) -> Feed {
        Feed {
            shown: Mutex::new(Shown {
                levels: meta.levels,
                ticks: Vec::new(),
                changes: Vec::new(),
                ending: None,
            }),
            meta,
            changed: Condvar::new(),
        }
    }

    /// The whole of a record, ended: as the episode ended, or, cut short, as a run that stopped.
    pub fn replay(recording: &Recording) -> Feed {
        let header = &recording.header;
        let feed = Feed::new(Meta {
            title: format!("{}: levels {},{}", header.scenario, header.levels[0], header.levels[1]),
            subtitle: format!(
                "{} · {} · seed {} · {}",
                recording.path.display(),
                header.layout,
                header.seed,
                header.writer
            ),
            layout: recording.layout.clone(),
            levels: header.levels.map(Some),
            live: false,
        });
        for tick in &recording.ticks {
            feed.put(tick.clone());
        }
        feed.end(match &recording.cut_short {
            Some(why) => Ending::RunStopped { why: why.clone() },
            None => Ending::EpisodeEnded {
                reason: recording.ticks.last().and_then(|t| t.end).map(|r| r.name().to_string()),
            },
        });
        feed
    }

    fn lock(&self) -> MutexGuard<'_, Shown> {
        // A panicked filler leaves whole ticks behind: show them.
        self.shown.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Sets (or replaces) the tick `tick.tick`; the same tick again is no change.
    pub fn put(&self, tick: Tick) {
        let mut shown = self.lock();
        let at = tick.tick as usize;
        if shown.ticks.len() <= at {
            shown.ticks.resize(at + 1, None);
        }
        if shown.ticks[at].as_ref() == Some(&tick) {
            return;
        }
        shown.changes.push(tick.tick);
        shown.ticks[at] = Some(tick);
        self.changed.notify_all();
    }

    /// A robot's level, learned from the bus.
    pub fn set_level(&self, robot: usize, level: u8) {
        self.lock().levels[robot] = Some(level);
    }

    /// No more ticks will come, for `ending`; the first ending given stays.
    pub fn end(&self, ending: Ending) {
        let mut shown = self.lock();
        shown.ending.get_or_insert(ending);
        self.changed.notify_all();
    }

    /// Why no more ticks will come, once none will.
    pub fn ending(&self) -> Option<Ending> {
        self.lock().ending.clone()
    }

    /// How many leading ticks are complete.
    pub fn ticks(&self) -> usize {
        self.lock().ticks.iter().take_while(|t| t.is_some()).count()
    }

    /// Tick `tick`, when it is shown.
    pub fn tick(&self, tick: u32) -> Option<Tick> {
        self.lock().ticks.get(tick as usize).cloned().flatten()
    }

    /// Everything, for the page's first load.
    pub fn snapshot(&self) -> Value {
        let shown = self.lock();
        let layout = &self.meta.layout;
        let landmarks: Vec<Value> = Landmark::ALL
            .iter()
            .map(|&l| {
                let (x, y) = layout.xy(layout.landmark(l));
                json!({"name": l.name(), "letter": l.letter().to_string(), "x": x, "y": y})
            })
            .collect();
        json!({
            "meta": {
                "title": self.meta.title,
                "subtitle": self.meta.subtitle,
                "width": layout.width(),
                "height": layout.height(),
                "landmarks": landmarks,
                "levels": shown.levels,
                "goals": Goal::ALL.map(Goal::name),
                "kinds": InteractionKind::ALL.map(InteractionKind::name),
                "live": self.meta.live,
            },
            "ticks": shown.ticks,
            "seq": shown.changes.len(),
            "ending": shown.ending.as_ref().map(Ending::json),
        })
    }

    /// The ticks changed since change `seq`, waiting up to `timeout` for one.
    pub fn wait_since(&self, seq: u64, timeout: Duration) -> Update {
        let shown = self.lock();
        let (shown, _) = self
            .changed
            .wait_timeout_while(shown, timeout, |s| s.changes.len() as u64 <= seq && s.ending.is_none())
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let from = (seq as usize).min(shown.changes.len());
        let mut touched: Vec<u32> = shown.changes[from..].to_vec();
        touched.dedup();
        Update {
            ticks: touched
                .iter()
                .filter_map(|&t| shown.ticks[t as usize].as_ref())
                .map(|t| serde_json::to_value(t).expect("a tick serialises"))
                .collect(),
            seq: shown.changes.len() as u64,
            ending: shown.ending.clone(),
        }
    }
}
