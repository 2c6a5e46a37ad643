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

/// Ticks that changed, for an event stream.
pub struct Update {
    /// The changed ticks as JSON, in the order they changed.
    pub ticks: Vec<Value>,
    /// Where the next wait starts.
    pub seq: u64,
    /// Whether the episode is over.
    pub ended: bool,
}

struct Shown {
    levels: [Option<u8>; 2],
    ticks: Vec<Option<Tick>>,
    /// The tick each change touched, in order: change `n` is `changes[n]`.
    changes: Vec<u32>,
    ended: bool,
    note: Option<String>,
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
                ended: false,
                note: None,
            }),
            meta,
            changed: Condvar::new(),
        }
    }

    /// The whole of a record, ended (its note says when it was cut short).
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
        feed.end(recording.cut_short.clone());
        feed
    }

    fn lock(&self) -> MutexGuard<'_, Shown> {
        // A panicked filler leaves whole ticks behind: show them.
        self.shown.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Sets (or replaces) the tick `tick.tick`.
    pub fn put(&self, tick: Tick) {
        let mut shown = self.lock();
        let at = tick.tick as usize;
        if shown.ticks.len() <= at {
            shown.ticks.resize(at + 1, None);
        }
        shown.changes.push(tick.tick);
        shown.ticks[at] = Some(tick);
        self.changed.notify_all();
    }

    /// A robot's level, learned from the bus.
    pub fn set_level(&self, robot: usize, level: u8) {
        self.lock().levels[robot] = Some(level);
    }

    /// No more ticks will come; `note` says why, when it is not the end.
    pub fn end(&self, note: Option<String>) {
        let mut shown = self.lock();
        shown.ended = true;
        shown.note = note;
        self.changed.notify_all();
    }

    /// How many leading ticks are complete.
    pub fn ticks(&self) -> usize {
        self.lock().ticks.iter().take_while(|t| t.is_some()).count()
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
            "ended": shown.ended,
            "note": shown.note,
        })
    }

    /// The ticks changed since change `seq`, waiting up to `timeout` for one.
    pub fn wait_since(&self, seq: u64, timeout: Duration) -> Update {
        let shown = self.lock();
        let (shown, _) = self
            .changed
            .wait_timeout_while(shown, timeout, |s| s.changes.len() as u64 <= seq && !s.ended)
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
            ended: shown.ended,
        }
    }
}
