//! A live view of a run: the world's state messages and the robots'
//! telemetry, as they pass on the bus, put together into record ticks for a
//! [`Feed`]. Only subscribers: a viewer that falls behind loses messages
//! from its own buffers (iceoryx2 overwrites the oldest), never slows the
//! world, and leaves the record alone.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use bus_schemas::{Bus, FALLBACK_POLL, SCHEMA_VERSION, Telemetry, WorldState};
use world::record::{Belief, Solves, Tick};
use world::{Action, Layout};

use crate::viewer::Feed;

/// How long after the last state the robots' last beliefs may still come.
const LAST_BELIEFS_GRACE: Duration = Duration::from_secs(2);

/// Builds ticks from state and telemetry messages, in whatever order they
/// come, and puts each into the feed as soon as its states are known (again
/// when its beliefs arrive).
pub struct Assembler {
    layout: Layout,
    feed: Arc<Feed>,
    /// Ticks past this are not taken in (a rogue or broken publisher's).
    most_ticks: u32,
    states: BTreeMap<u32, WorldState>,
    telemetry: BTreeMap<u32, [Option<Telemetry>; 2]>,
    /// The horizon, once the world said the episode is over.
    done: Option<u32>,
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
            states: BTreeMap::new(),
            telemetry: BTreeMap::new(),
            done: None,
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
        if let Some(before) = s.tick.checked_sub(1) {
            self.emit(before);
        }
        self.emit(s.tick);
    }

    /// Takes in robot `robot`'s belief after a tick.
    pub fn telemetry(&mut self, robot: usize, t: &Telemetry) {
        if t.schema != SCHEMA_VERSION || robot > 1 || t.tick >= self.most_ticks {
            return;
        }
        self.feed.set_level(robot, u8::try_from(t.level).unwrap_or(u8::MAX));
        self.telemetry.entry(t.tick).or_default()[robot] = Some(*t);
        self.emit(t.tick);
    }

    /// Whether the episode is over and every belief of its last tick is in.
    pub fn complete(&self) -> bool {
        self.done.is_some_and(|horizon| {
            horizon == 0
                || self
                    .telemetry
                    .get(&(horizon - 1))
                    .is_some_and(|b| b.iter().all(Option::is_some))
        })
    }

    /// No more messages will come: the feed ends, saying so if the episode
    /// did not reach its end.
    pub fn end(&self) {
        let note = self
            .done
            .is_none()
            .then(|| "the run stopped before the episode's end".to_string());
        self.feed.end(note);
    }

    /// Puts tick `t` into the feed once the states before and after it are known.
    fn emit(&mut self, t: u32) {
        let after = t.checked_add(1).and_then(|next| self.states.get(&next));
        let (Some(before), Some(after)) = (self.states.get(&t), after) else {
            return;
        };
        let state = match self.layout.state_from_flat(before.state) {
            Ok(state) => state,
            Err(e) => {
                self.misfit = Some(format!(
                    "the state of tick {t}: {e} on this layout (give the run's with --layout)"
                ));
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
            end: None,
        });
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
}

/// Follows the run on bus `prefix` into `assembler` until its episode is
/// over, its world has gone for good, or this process is asked to stop.
pub fn follow(prefix: &str, mut assembler: Assembler) -> Result<Followed, FollowError> {
    let bus = Bus::join(prefix, &format!("viewer-{}", std::process::id()))?;
    let states = bus.world_state_subscriber()?;
    let telemetry = [0, 1].map(|r| bus.telemetry_subscriber(r));
    let [t0, t1] = telemetry;
    let telemetry = [t0?, t1?];
    let mut last_heard = Instant::now();
    let mut done_at = None;
    loop {
        if !bus.wait(FALLBACK_POLL) {
            assembler.feed.end(Some("the viewer was stopped".into()));
            return Ok(Followed::Stopped);
        }
        let fail = |error| FollowError::Receive {
            prefix: prefix.to_string(),
            error,
        };
        while let Some(s) = states.receive().map_err(fail)? {
            assembler.state(&s);
            last_heard = Instant::now();
        }
        for (r, sub) in telemetry.iter().enumerate() {
            while let Some(t) = sub.receive().map_err(fail)? {
                assembler.telemetry(r, &t);
            }
        }
        if let Some(misfit) = assembler.misfit.take() {
            assembler.feed.end(Some(misfit.clone()));
            return Err(FollowError::Misfit {
                prefix: prefix.to_string(),
                misfit,
            });
        }
        if assembler.done.is_some() && done_at.is_none() {
            done_at = Some(Instant::now());
        }
        if assembler.complete() || done_at.is_some_and(|d| d.elapsed() > LAST_BELIEFS_GRACE) {
            assembler.end();
            return Ok(Followed::RunEnded);
        }
        if last_heard.elapsed() > LAST_BELIEFS_GRACE && !bus.has_live_node("world") {
            assembler
                .feed
                .end(Some(format!("the run on bus prefix {prefix} has no world process")));
            return Ok(Followed::RunEnded);
        }
    }
}
