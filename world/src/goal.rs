//! The three physical goals: an object next to a landmark.

use std::fmt;
use std::str::FromStr;

use thiserror::Error;

use crate::entity::{Landmark, Object};
use crate::layout::Layout;
use crate::state::State;

/// A physical goal: bring an object next to (4-neighbour of) a landmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Goal {
    /// The water can next to the tree.
    WaterTree,
    /// The log next to the fire.
    LogFire,
    /// The log next to the saw.
    LogSaw,
}

/// A name that is none of the three goals.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("unknown goal `{0}` (expected water_tree, log_fire or log_saw)")]
pub struct UnknownGoal(pub String);

impl Goal {
    /// All goals, in the order of the base-reward vector.
    pub const ALL: [Goal; 3] = [Goal::WaterTree, Goal::LogFire, Goal::LogSaw];

    /// The goal's position in [`Goal::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The goal's name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Goal::WaterTree => "water_tree",
            Goal::LogFire => "log_fire",
            Goal::LogSaw => "log_saw",
        }
    }

    /// The object the goal moves.
    pub fn object(self) -> Object {
        match self {
            Goal::WaterTree => Object::Water,
            Goal::LogFire | Goal::LogSaw => Object::Log,
        }
    }

    /// The landmark the object must end next to.
    pub fn landmark(self) -> Landmark {
        match self {
            Goal::WaterTree => Landmark::Tree,
            Goal::LogFire => Landmark::Fire,
            Goal::LogSaw => Landmark::Saw,
        }
    }

    /// Whether the goal's object is next to its landmark in `state`.
    pub fn is_satisfied(self, layout: &Layout, state: &State) -> bool {
        let object = state.objects[self.object().index()];
        layout.adjacent(object, layout.landmark(self.landmark()))
    }
}

impl FromStr for Goal {
    type Err = UnknownGoal;

    fn from_str(s: &str) -> Result<Goal, UnknownGoal> {
        Goal::ALL
            .into_iter()
            .find(|g| g.name() == s)
            .ok_or_else(|| UnknownGoal(s.to_string()))
    }
}

impl fmt::Display for Goal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
