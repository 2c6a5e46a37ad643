//! A live view of a run: the run's header, the ticks its record already
//! holds, then the world's state messages and the robots' telemetry as they
//! pass on the bus, put together into record ticks for a [`Feed`]. Only
//! subscribers and a reader of the record: a viewer that falls behind loses
//! messages from its own buffers (iceoryx2 overwrites the oldest), never
//! slows the world, and leaves the record alone.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use bus_schemas::{Bus, FALLBACK_POLL, RunHeader, SCHEMA_VERSION, Sub, Telemetry, WorldState};
use world::record::{Belief, Solves, Tick};
use world::{Action, Landmark, Layout};

use crate::recording::{RecordLines, RecordingError};
use crate::viewer::{Ending, Feed, Meta};

/// How long after the last state the robots' last beliefs may still come.
const LAST_BELIEFS_GRACE: Duration = Duration::from_secs(2);

/// How long a live run has to show its header to a viewer that joined it.
const HEADER_WITHIN: Duration = Duration::from_secs(10);

/// How long the states a run published before a viewer joined may take to
/// reach it after its header did (its publishers hand out their history
/// every poll).
const HISTORY_WITHIN: Duration = Duration::from_millis(200);

/// The longest episode taken in from a run without a header (followed on
/// the layout `--layout` gave).
const MOST_TICKS_WITHOUT_HEADER: u32 = 1 << 20;

/// Builds ticks from state and telemetry messages, in whatever order they
/// come, and puts each into the feed once: when its states and both robots'
/// beliefs after it are known, or the next tick closed without them; the
/// episode's last tick when the episode is over, with why it ended.
pub struct Assembler {
    layout: Layout,
    feed: Arc<Feed>,
    /// Ticks past this are not taken in (a rogue or broken publisher's).
    most_ticks: u32,
    /// Ticks below this came whole from the record: the bus's are not shown.
    from_record: u32,
    states: BTreeMap<u32, WorldState>,
    telemetry: BTreeMap<u32, [Option<Telemetry>; 2]>,
    /// The ticks played, once the world said the episode is over.
    done: Option<u32>,
    /// The ticks put into the feed.
    shown: std::collections::BTreeSet<u32>,
    /// Why a state could not be shown: it does not fit the layout.
    misfit: Option<String>,
}

impl Assembler {
    /// Fills `feed` with the ticks, at most `most_ticks`, of an episode
    /// played on `layout`.
    pub fn new(layout: Layout, feed: Arc<Feed>, most_ticks: u32) -> Assembler {
        Assembler {
            layout,
            feed,
            most_ticks,
            from_record: 0,
            states: BTreeMap::new(),
            telemetry: BTreeMap::new(),
            done: None,
            shown: Default::default(),
            misfit: None,
        }
    }

    /// Takes in the world's state of a tick.
    pub fn state(&mut self, s: &WorldState) {
        if s.schema != SCHEMA_VERSION || s.tick > s.horizon || s.horizon > self.most_ticks {
            return;
        }
        self.states.insert(s.tick, *s);
        if s.done != 0 {
            self.done = Some(s.tick);
        }
        // A state closes the tick before it, and says the one two before had all its beliefs it will get.
        for t in [s.tick.checked_sub(2), s.tick.checked_sub(1)].into_iter().flatten() {
            self.show(t, None);
        }
    }

    /// Takes in robot `robot`'s belief after a tick.
    pub fn telemetry(&mut self, robot: usize, t: &Telemetry) {
        if t.schema != SCHEMA_VERSION || robot > 1 || t.tick >= self.most_ticks {
            return;
        }
        self.feed.set_level(robot, u8::try_from(t.level).unwrap_or(u8::MAX));
        self.telemetry.entry(t.tick).or_default()[robot] = Some(*t);
        self.show(t.tick, None);
    }

    /// Whether the episode is over and every belief of its last tick is in.
    pub fn complete(&self) -> bool {
        self.done.is_some_and(|played| {
            played <= self.from_record
                || self
                    .telemetry
                    .get(&(played - 1))
                    .is_some_and(|b| b.iter().all(Option::is_some))
        })
    }

    /// No more messages will come: the ticks not yet shown are, with what
    /// arrived of them, and the feed ends, as the episode's end when the
    /// world said it is over (with the reason the last line of the record at
    /// `record` gives, if one is given and says it), else as a run that
    /// stopped.
    pub fn end(&mut self, record: Option<&std::path::Path>) {
        let reason = record
            .and_then(|r| RecordLines::read(r).ok())
            .and_then(|lines| lines.ticks.last()?.end);
        self.flush(reason);
        self.feed.end(match self.done {
            Some(_) => Ending::EpisodeEnded {
                reason: reason.map(|r| r.name().to_string()),
            },
            None => Ending::RunStopped {
                why: "the run stopped before the episode's end".into(),
            },
        });
    }

    /// Shows every tick whose states are known and that is not shown yet,
    /// the episode's last with `reason` as why it ended.
    fn flush(&mut self, reason: Option<world::EndReason>) {
        let known: Vec<u32> = self.states.keys().copied().collect();
        for t in known {
            self.show(t, Some(reason));
        }
    }

    /// Puts tick `t` into the feed, once: when the states before and after
    /// it are known and its beliefs are in (both, or the next tick closed
    /// without them), but the episode's last only at the end, `ending` with
    /// why it ended (then whatever arrived of a tick is shown).
    fn show(&mut self, t: u32, ending: Option<Option<world::EndReason>>) {
        let after = t.checked_add(1).and_then(|next| self.states.get(&next));
        let (Some(before), Some(after)) = (self.states.get(&t), after) else {
            return;
        };
        if t < self.from_record || self.shown.contains(&t) {
            return;
        }
        let last = self.done == Some(t + 1);
        let heard_all = self.telemetry.get(&t).is_some_and(|h| h.iter().all(Option::is_some));
        let closed = heard_all || self.states.contains_key(&(t + 2));
        if ending.is_none() && (last || !closed) {
            return;
        }
        let state = match self.layout.state_from_flat(before.state) {
            Ok(state) => state,
            Err(e) => {
                self.misfit = Some(format!("the state of tick {t}: {e} on the run's layout"));
                return;
            }
        };
        let actions = after
            .last_actions
            .map(|a| Action::from_index(a).unwrap_or(Action::Stay));
        let clash = world::step(&self.layout, &state, actions).as_slice().len() == 2;
        let heard = self.telemetry.get(&t).copied().unwrap_or_default();
        let beliefs = heard.map(|h| {
            h.filter(|h| h.has_belief != 0)
                .map(|h| Belief::from_marginals(h.goals, h.interactions, h.held as usize))
        });
        let solves = heard.map(|h| {
            h.map_or(Solves::default(), |h| Solves {
                asked: h.solves_asked as usize,
                cached: h.solves_cached as usize,
            })
        });
        self.feed.put(Tick {
            tick: t,
            state: before.state,
            actions: after.last_actions,
            defaulted: after.defaulted.map(|d| d != 0),
            next_state: after.state,
            clash,
            beliefs,
            solves,
            end: ending.flatten().filter(|_| last),
        });
        self.shown.insert(t);
    }
}

/// How following a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Followed {
    /// The episode ended, or its world went away.
    RunEnded,
    /// This process was asked to stop (Ctrl-C).
    Stopped,
}

/// Why following a live run failed.
#[derive(Debug, thiserror::Error)]
pub enum FollowError {
    /// The bus refused to join or to subscribe.
    #[error(transparent)]
    Bus(#[from] bus_schemas::BusError),
    /// A message could not be taken from a subscriber.
    #[error("bus prefix {prefix}: cannot receive: {error}")]
    Receive {
        /// The run's bus prefix.
        prefix: String,
        /// What the subscriber said.
        error: iceoryx2::port::ReceiveError,
    },
    /// A state that does not fit the episode's layout.
    #[error("bus prefix {prefix}: {misfit}")]
    Misfit {
        /// The run's bus prefix.
        prefix: String,
        /// Which state, and why it does not fit.
        misfit: String,
    },
    /// No run header came, and no `--layout` to follow the run on without it.
    #[error(
        "bus prefix {prefix}: the run published no header within {}s (a world older than this build?); give its layout with --layout",
        HEADER_WITHIN.as_secs()
    )]
    NoHeader {
        /// The run's bus prefix.
        prefix: String,
    },
    /// This process was asked to stop before the run's header came.
    #[error("bus prefix {prefix}: stopped while waiting for the run's header")]
    Stopped {
        /// The run's bus prefix.
        prefix: String,
    },
    /// The header's layout is none.
    #[error("bus prefix {prefix}: the run's header holds no layout (a {width}x{height} grid, cells {cells:?})")]
    HeaderLayout {
        /// The run's bus prefix.
        prefix: String,
        /// The grid's width in the header.
        width: u8,
        /// The grid's height in the header.
        height: u8,
        /// The entities' cells in the header.
        cells: [u8; 7],
    },
    /// `--layout` is another layout than the run's.
    #[error("--layout: {given} is not the layout of the run on bus prefix {prefix}, {run}")]
    OtherLayout {
        /// The run's bus prefix.
        prefix: String,
        /// The layout given, described.
        given: String,
        /// The run's layout, described.
        run: String,
    },
    /// The record the header names cannot be read.
    #[error("bus prefix {prefix}: the run's record: {error}")]
    Record {
        /// The run's bus prefix.
        prefix: String,
        /// Why the record cannot be read (boxed: it is large).
        error: Box<RecordingError>,
    },
}

/// A live run joined: subscribed to its states and telemetry, its header
/// and layout known, and the record its header names read so far.
pub struct Attached {
    bus: Bus,
    prefix: String,
    states: Sub<WorldState>,
    telemetry: [Sub<Telemetry>; 2],
    header: Option<RunHeader>,
    layout: Layout,
    /// The record's path and the lines it held when read.
    record: Option<(PathBuf, RecordLines)>,
}

impl Attached {
    /// Joins the run on bus `prefix` and waits for its header; `layout`
    /// (`--layout`) must be the run's, and is followed on when no header
    /// comes. The record the header names is read after subscribing, so
    /// that what it lacks the bus brings.
    pub fn open(prefix: &str, layout: Option<Layout>) -> Result<Attached, FollowError> {
        let bus = Bus::join(prefix, &format!("viewer-{}", std::process::id()))?;
        let states = bus.world_state_subscriber()?;
        let [t0, t1] = [0, 1].map(|r| bus.telemetry_subscriber(r));
        let telemetry = [t0?, t1?];
        let headers = bus.run_header_subscriber()?;
        let fail = |error| FollowError::Receive {
            prefix: prefix.to_string(),
            error,
        };
        let asked = Instant::now();
        let header = loop {
            if let Some(h) = headers.receive().map_err(fail)?.filter(|h| h.schema == SCHEMA_VERSION) {
                break Some(*h);
            }
            if !bus.wait(FALLBACK_POLL) {
                return Err(FollowError::Stopped {
                    prefix: prefix.to_string(),
                });
            }
            if asked.elapsed() > HEADER_WITHIN {
                break None;
            }
        };
        let (layout, record) = match (header, layout) {
            (None, None) => {
                return Err(FollowError::NoHeader {
                    prefix: prefix.to_string(),
                });
            }
            (None, Some(given)) => (given, None),
            (Some(h), given) => {
                let [width, height] = h.grid;
                let run = Layout::from_entity_cells(width, height, h.cells).ok_or(FollowError::HeaderLayout {
                    prefix: prefix.to_string(),
                    width,
                    height,
                    cells: h.cells,
                })?;
                if let Some(given) = given.filter(|g| g.fingerprint() != run.fingerprint()) {
                    return Err(FollowError::OtherLayout {
                        prefix: prefix.to_string(),
                        given: describe(&given),
                        run: describe(&run),
                    });
                }
                let record = match h.record() {
                    Some(path) => {
                        let lines = RecordLines::read(&path).map_err(|error| FollowError::Record {
                            prefix: prefix.to_string(),
                            error: Box::new(error),
                        })?;
                        Some((path, lines))
                    }
                    None => None,
                };
                (run, record)
            }
        };
        Ok(Attached {
            bus,
            prefix: prefix.to_string(),
            states,
            telemetry,
            header,
            layout,
            record,
        })
    }

    /// The page's description of the run: from the record's header where
    /// there is one.
    pub fn meta(&self) -> Meta {
        let prefix = &self.prefix;
        let (title, subtitle, levels) = match &self.record {
            Some((path, lines)) => {
                let h = &lines.header;
                (
                    format!("{}: levels {},{} (live)", h.scenario, h.levels[0], h.levels[1]),
                    format!(
                        "bus prefix {prefix} · {} · seed {} · {}",
                        h.layout,
                        h.seed,
                        path.display()
                    ),
                    h.levels.map(Some),
                )
            }
            None => (
                format!("live: bus prefix {prefix}"),
                format!("{}x{} layout", self.layout.width(), self.layout.height()),
                [None, None],
            ),
        };
        Meta {
            title,
            subtitle,
            layout: self.layout.clone(),
            levels,
            live: true,
        }
    }

    /// Follows the run into `feed` until its episode is over, its world has
    /// gone for good, or this process is asked to stop: first the ticks the
    /// record held that the bus has published states past, then the bus's
    /// from there on, each tick once.
    pub fn follow(mut self, feed: Arc<Feed>) -> Result<Followed, FollowError> {
        let most = self.header.map_or(MOST_TICKS_WITHOUT_HEADER, |h| h.ticks);
        let mut assembler = Assembler::new(self.layout.clone(), Arc::clone(&feed), most);
        // The history may come a poll after the header: wait for it so long.
        let asked = Instant::now();
        let (mut states, mut telemetry) = self.drain()?;
        while states.is_empty() && asked.elapsed() < HISTORY_WITHIN && self.bus.wait(FALLBACK_POLL) {
            let (more_states, more_telemetry) = self.drain()?;
            states.extend(more_states);
            telemetry.extend(more_telemetry);
        }
        // A record player's record holds ticks not published yet: only those
        // whose next state the bus has shown are played.
        let published = states
            .iter()
            .filter(|s| s.schema == SCHEMA_VERSION && s.tick <= most)
            .map(|s| s.tick)
            .max()
            .unwrap_or(0);
        if let Some((_, lines)) = &self.record {
            let taken = lines.ticks.len().min(published as usize);
            for tick in &lines.ticks[..taken] {
                feed.put(tick.clone());
            }
            assembler.from_record = taken as u32;
        }
        for s in &states {
            assembler.state(s);
        }
        for (r, t) in &telemetry {
            assembler.telemetry(*r, t);
        }
        let mut last_heard = Instant::now();
        let mut done_at = None;
        loop {
            if let Some(misfit) = assembler.misfit.take() {
                feed.end(Ending::RunStopped { why: misfit.clone() });
                return Err(FollowError::Misfit {
                    prefix: self.prefix.clone(),
                    misfit,
                });
            }
            if assembler.done.is_some() && done_at.is_none() {
                done_at = Some(Instant::now());
            }
            if let Some(played) = assembler.done
                && (assembler.complete() || done_at.is_some_and(|d| d.elapsed() > LAST_BELIEFS_GRACE))
            {
                let reason = self.end_reason(played);
                assembler.flush(reason);
                feed.end(Ending::EpisodeEnded {
                    reason: reason.map(|r| r.name().to_string()),
                });
                return Ok(Followed::RunEnded);
            }
            if last_heard.elapsed() > LAST_BELIEFS_GRACE && !self.bus.has_live_node("world") {
                assembler.flush(None);
                feed.end(Ending::RunStopped {
                    why: format!("the run on bus prefix {} has no world process", self.prefix),
                });
                return Ok(Followed::RunEnded);
            }
            if !self.bus.wait(FALLBACK_POLL) {
                feed.end(Ending::ViewerStopped);
                return Ok(Followed::Stopped);
            }
            let (states, telemetry) = self.drain()?;
            if !states.is_empty() {
                last_heard = Instant::now();
            }
            for s in &states {
                assembler.state(s);
            }
            for (r, t) in &telemetry {
                assembler.telemetry(*r, t);
            }
        }
    }

    /// Every state and telemetry message waiting.
    #[allow(clippy::type_complexity)]
    fn drain(&self) -> Result<(Vec<WorldState>, Vec<(usize, Telemetry)>), FollowError> {
        let fail = |error| FollowError::Receive {
            prefix: self.prefix.clone(),
            error,
        };
        let mut states = Vec::new();
        while let Some(s) = self.states.receive().map_err(fail)? {
            states.push(*s);
        }
        let mut telemetry = Vec::new();
        for (r, sub) in self.telemetry.iter().enumerate() {
            while let Some(t) = sub.receive().map_err(fail)? {
                telemetry.push((r, *t));
            }
        }
        Ok((states, telemetry))
    }

    /// Why the episode of `played` ticks ended, from its record's last line
    /// (which the world writes once the last beliefs are in: read again for
    /// a moment until it is there).
    fn end_reason(&mut self, played: u32) -> Option<world::EndReason> {
        let last = played.checked_sub(1)?;
        let (path, lines) = self.record.as_mut()?;
        let asked = Instant::now();
        while lines.ticks.len() <= last as usize && asked.elapsed() < LAST_BELIEFS_GRACE {
            std::thread::sleep(FALLBACK_POLL);
            if let Ok(again) = RecordLines::read(path) {
                *lines = again;
            }
        }
        lines.ticks.get(last as usize)?.end
    }
}

/// A layout in a few words: its grid and its landmarks' cells.
fn describe(layout: &Layout) -> String {
    let landmarks: Vec<String> = Landmark::ALL
        .iter()
        .map(|&l| {
            let (x, y) = layout.xy(layout.landmark(l));
            format!("{} at ({x},{y})", l.name())
        })
        .collect();
    format!("{}x{} with {}", layout.width(), layout.height(), landmarks.join(", "))
}
