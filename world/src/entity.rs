//! The seven entities of a layout: three landmarks, two objects, two robots.

use std::fmt;

/// A landmark: a fixed cell that is a wall for robots and objects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Landmark {
    /// The tree, where the water can is wanted.
    Tree,
    /// The saw, one place the log is wanted.
    Saw,
    /// The fire, the other place the log is wanted.
    Fire,
}

impl Landmark {
    /// All landmarks, in the order layouts store them.
    pub const ALL: [Landmark; 3] = [Landmark::Tree, Landmark::Saw, Landmark::Fire];

    /// The landmark's key in layout files.
    pub fn name(self) -> &'static str {
        match self {
            Landmark::Tree => "tree",
            Landmark::Saw => "saw",
            Landmark::Fire => "fire",
        }
    }

    /// The landmark's letter on a drawn grid (capitals: landmarks).
    pub fn letter(self) -> char {
        match self {
            Landmark::Tree => 'T',
            Landmark::Saw => 'S',
            Landmark::Fire => 'F',
        }
    }
}

/// A movable object, pushed by robots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Object {
    /// The water can (index 0 in a state).
    Water,
    /// The log (index 1 in a state).
    Log,
}

impl Object {
    /// Both objects, in the order states store them.
    pub const ALL: [Object; 2] = [Object::Water, Object::Log];

    /// The object's position in [`crate::State::objects`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The object's key in layout files.
    pub fn name(self) -> &'static str {
        match self {
            Object::Water => "water",
            Object::Log => "log",
        }
    }

    /// The object's letter on a drawn grid (lower case: objects).
    pub fn letter(self) -> char {
        match self {
            Object::Water => 'w',
            Object::Log => 'l',
        }
    }
}

/// The robots' letters on a drawn grid, by robot index.
pub const ROBOT_LETTERS: [char; 2] = ['Y', 'R'];

/// The robots' names, by robot index: yellow is robot 0, red is robot 1.
pub const ROBOT_NAMES: [&str; 2] = ["yellow", "red"];

/// The names of a state's four entities, in state order (robot 0, robot 1, water, log).
pub const STATE_ENTITY_NAMES: [&str; 4] = ["yellow", "red", "water", "log"];

impl fmt::Display for Landmark {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for Object {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
