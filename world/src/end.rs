//! When an episode ends: the one rule every episode follows, in the world
//! process, `lsmdp play` and the recognition experiment alike. An episode
//! ends after the first tick at which
//!
//! - every goal of both robots has been achieved at least once (latched, the
//!   start state included): [`EndReason::GoalsDone`];
//! - the state has not changed for `K` ticks in a row: [`EndReason::Settled`];
//! - the tick cap is reached: [`EndReason::MaxTicks`].
//!
//! The first two are the early ends; [`EndRule::fixed`] turns them off. The
//! rule sees only states, so a world that replays its record reaches the
//! same end as one never stopped.

use serde::{Deserialize, Serialize};

use crate::entity::ROBOT_NAMES;
use crate::goal::Goal;
use crate::layout::Layout;
use crate::record::Tick;
use crate::scenario::Scenario;
use crate::state::State;

/// `K` of the settled rule when none is given.
pub const DEFAULT_SETTLE_TICKS: u32 = 5;

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// Every goal of both robots was achieved at least once.
    GoalsDone,
    /// The state did not change for the rule's `K` ticks.
    Settled,
    /// The tick cap was reached first.
    MaxTicks,
}

impl EndReason {
    /// The name records and reports use.
    pub fn name(self) -> &'static str {
        match self {
            EndReason::GoalsDone => "goals_done",
            EndReason::Settled => "settled",
            EndReason::MaxTicks => "max_ticks",
        }
    }
}

/// Which early ends apply besides the tick cap.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndRule {
    /// End once every goal of both robots was achieved.
    pub goals_done: bool,
    /// End once the state has not changed for this many ticks (0: never).
    pub settle_ticks: u32,
}

impl Default for EndRule {
    fn default() -> EndRule {
        EndRule {
            goals_done: true,
            settle_ticks: DEFAULT_SETTLE_TICKS,
        }
    }
}

impl EndRule {
    /// Only the tick cap: episodes of a fixed length.
    pub fn fixed() -> EndRule {
        EndRule {
            goals_done: false,
            settle_ticks: 0,
        }
    }
}

/// The first time a goal was seen achieved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Achieved {
    /// The goal.
    pub goal: Goal,
    /// The tick whose move achieved it; `None` when the start state did.
    pub tick: Option<u32>,
    /// The robot that pushed its object there, if one did.
    pub by: Option<usize>,
}

/// Watches an episode tick by tick and says when it ends.
#[derive(Clone, Debug)]
pub struct EndWatch {
    rule: EndRule,
    cap: u32,
    /// Every goal of either robot, sorted, without repeats.
    wanted: Vec<Goal>,
    achieved: [Option<Achieved>; 3],
    /// Ticks in a row that left the state as it was.
    still: u32,
    ticks: u32,
    ended: Option<EndReason>,
}

impl EndWatch {
    /// Watches an episode of `scenario` on `layout` from `start`, capped at
    /// `cap` ticks, under `rule`.
    pub fn new(rule: EndRule, scenario: &Scenario, layout: &Layout, start: &State, cap: u32) -> EndWatch {
        let mut wanted: Vec<Goal> = scenario.robots.iter().flat_map(|r| r.goals.clone()).collect();
        wanted.sort();
        wanted.dedup();
        let mut watch = EndWatch {
            rule,
            cap,
            wanted,
            achieved: [None; 3],
            still: 0,
            ticks: 0,
            ended: None,
        };
        watch.latch(layout, start, None);
        watch
    }

    /// Takes in the tick just played, from `before` to `after`; the reason
    /// the episode ends after it, if it does (and from then on).
    pub fn see(&mut self, layout: &Layout, before: &State, after: &State) -> Option<EndReason> {
        if self.ended.is_some() {
            return self.ended;
        }
        self.latch(layout, after, Some(before));
        self.ticks += 1;
        self.still = if after == before { self.still + 1 } else { 0 };
        self.ended = if self.rule.goals_done && self.all_done() {
            Some(EndReason::GoalsDone)
        } else if self.rule.settle_ticks > 0 && self.still >= self.rule.settle_ticks {
            Some(EndReason::Settled)
        } else if self.ticks >= self.cap {
            Some(EndReason::MaxTicks)
        } else {
            None
        };
        self.ended
    }

    /// Why the episode ended, once it has.
    pub fn ended(&self) -> Option<EndReason> {
        self.ended
    }

    /// Ticks seen.
    pub fn ticks(&self) -> u32 {
        self.ticks
    }

    /// The goals achieved so far, in [`Goal::ALL`] order.
    pub fn achieved(&self) -> impl Iterator<Item = Achieved> + '_ {
        self.achieved.iter().flatten().copied()
    }

    /// The goals of either robot not achieved yet, in [`Goal::ALL`] order.
    pub fn missing(&self) -> impl Iterator<Item = Goal> + '_ {
        self.wanted
            .iter()
            .copied()
            .filter(|g| self.achieved[g.index()].is_none())
    }

    /// The watch after the ticks of a record, for reports on an episode
    /// another process played; `None` when a recorded state does not fit
    /// `layout`.
    pub fn replay(rule: EndRule, scenario: &Scenario, layout: &Layout, ticks: &[Tick]) -> Option<EndWatch> {
        let start = match ticks.first() {
            Some(t) => layout.state_from_flat(t.state).ok()?,
            None => layout.start(),
        };
        let mut watch = EndWatch::new(rule, scenario, layout, &start, u32::MAX);
        for t in ticks {
            let before = layout.state_from_flat(t.state).ok()?;
            let after = layout.state_from_flat(t.next_state).ok()?;
            watch.see(layout, &before, &after);
        }
        watch.ended = ticks.last().and_then(|t| t.end).or(watch.ended);
        Some(watch)
    }

    /// What happened, in a few words: the ticks, why the episode ended,
    /// which goals were achieved, when and by whom, and which were not.
    pub fn describe(&self, scenario: &Scenario) -> String {
        let why = match self.ended {
            Some(EndReason::GoalsDone) => "every goal done".to_string(),
            Some(EndReason::Settled) => format!("settled (no change for {})", ticks(self.rule.settle_ticks)),
            Some(EndReason::MaxTicks) => "tick cap".to_string(),
            None => "not over".to_string(),
        };
        let whose = |g: Goal| {
            let owners: Vec<&str> = (0..2)
                .filter(|&r| scenario.robots[r].goals.contains(&g))
                .map(|r| ROBOT_NAMES[r])
                .collect();
            owners.join("+")
        };
        let mut goals: Vec<String> = self
            .achieved()
            .map(|a| {
                let when = match (a.tick, a.by) {
                    (None, _) => "at the start".to_string(),
                    (Some(t), Some(r)) => format!("by {} at tick {t}", ROBOT_NAMES[r]),
                    (Some(t), None) => format!("at tick {t}"),
                };
                format!("{} ({}'s) {when}", a.goal, whose(a.goal))
            })
            .collect();
        if goals.is_empty() {
            goals.push("none".into());
        }
        let missing: Vec<String> = self.missing().map(|g| format!("{g} ({}'s)", whose(g))).collect();
        let missing = if missing.is_empty() {
            String::new()
        } else {
            format!("; not reached: {}", missing.join(", "))
        };
        format!(
            "{} ticks, {why}; goals achieved: {}{missing}",
            self.ticks,
            goals.join(", ")
        )
    }

    fn all_done(&self) -> bool {
        self.missing().next().is_none()
    }

    /// Notes the goals satisfied in `state`, reached from `before` (none: the start).
    fn latch(&mut self, layout: &Layout, state: &State, before: Option<&State>) {
        for &goal in &self.wanted {
            if self.achieved[goal.index()].is_some() || !goal.is_satisfied(layout, state) {
                continue;
            }
            self.achieved[goal.index()] = Some(Achieved {
                goal,
                tick: before.map(|_| self.ticks),
                by: before.and_then(|b| pusher(b, state, goal)),
            });
        }
    }
}

/// `1 tick`, `5 ticks`.
fn ticks(n: u32) -> String {
    format!("{n} tick{}", if n == 1 { "" } else { "s" })
}

/// The robot that moved `goal`'s object from `before` to `after`: the one
/// now standing where the object stood (a push moves a robot into the
/// object's cell).
fn pusher(before: &State, after: &State, goal: Goal) -> Option<usize> {
    let object = goal.object().index();
    let was = before.objects[object];
    if after.objects[object] == was {
        return None;
    }
    after.robots.iter().position(|&r| r == was)
}
