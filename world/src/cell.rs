//! Cells of the grid and the five actions of a robot.

use std::fmt;

/// A cell of the grid, by its index `y * width + x`.
///
/// Layouts have at most 255 cells, so a cell fits a byte and a dense state
/// index (four cells) fits a `u32`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Cell(pub u8);

impl Cell {
    /// The cell's index as a `usize`, for table lookups.
    pub fn index(self) -> usize {
        usize::from(self.0)
    }
}

/// One robot's action. The discriminant is the action's number everywhere:
/// on the command line, in records and on the bus.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Action {
    /// Do not move.
    Stay = 0,
    /// `y - 1`.
    Up = 1,
    /// `y + 1`.
    Down = 2,
    /// `x - 1`.
    Left = 3,
    /// `x + 1`.
    Right = 4,
}

impl Action {
    /// All five actions in index order.
    pub const ALL: [Action; 5] = [Action::Stay, Action::Up, Action::Down, Action::Left, Action::Right];

    /// The action with number `i`, if `i` is in 0..4.
    pub fn from_index(i: u8) -> Option<Action> {
        Action::ALL.get(usize::from(i)).copied()
    }

    /// The action's number, for indexing tables of five.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The step `(dx, dy)` the action takes, with `y` growing downward.
    pub fn delta(self) -> (i32, i32) {
        match self {
            Action::Stay => (0, 0),
            Action::Up => (0, -1),
            Action::Down => (0, 1),
            Action::Left => (-1, 0),
            Action::Right => (1, 0),
        }
    }

    /// The action's lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Action::Stay => "stay",
            Action::Up => "up",
            Action::Down => "down",
            Action::Left => "left",
            Action::Right => "right",
        }
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
