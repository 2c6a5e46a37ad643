//! The world state: the cells of robot 0, robot 1, the water can and the log.

use thiserror::Error;

use crate::cell::Cell;
use crate::entity::STATE_ENTITY_NAMES;
use crate::layout::Layout;

/// Where the four movable entities are. Landmarks never move, so they live in
/// the [`Layout`]; the dense index of a state is [`Layout::index`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct State {
    /// Robot 0 (yellow) and robot 1 (red).
    pub robots: [Cell; 2],
    /// The water can and the log, in [`crate::Object`] order.
    pub objects: [Cell; 2],
}

/// Why a state does not fit a layout.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum StateError {
    /// Not the eight integers `x0,y0,x1,y1,xw,yw,xl,yl`.
    #[error("expected eight integers x0,y0,x1,y1,xw,yw,xl,yl, got `{0}`")]
    Malformed(String),
    /// An entity outside the grid.
    #[error("{entity} at [{x}, {y}] is off the {width}x{height} grid")]
    OffGrid {
        /// Which entity.
        entity: &'static str,
        /// Its x.
        x: i64,
        /// Its y.
        y: i64,
        /// The grid's width.
        width: u8,
        /// The grid's height.
        height: u8,
    },
    /// An entity on a landmark.
    #[error("{entity} at [{x}, {y}] is on the {landmark}")]
    OnLandmark {
        /// Which entity.
        entity: &'static str,
        /// Its x.
        x: i64,
        /// Its y.
        y: i64,
        /// The landmark there.
        landmark: &'static str,
    },
    /// Two entities in one cell.
    #[error("{first} and {second} are both at [{x}, {y}]")]
    Shared {
        /// The first entity there.
        first: &'static str,
        /// The second entity there.
        second: &'static str,
        /// The cell's x.
        x: i64,
        /// The cell's y.
        y: i64,
    },
}

impl State {
    /// The four cells in state order: robot 0, robot 1, water, log.
    pub fn entities(&self) -> [Cell; 4] {
        [self.robots[0], self.robots[1], self.objects[0], self.objects[1]]
    }

    /// Which object, if any, is at `cell`.
    pub fn object_at(&self, cell: Cell) -> Option<usize> {
        self.objects.iter().position(|&o| o == cell)
    }

    /// The same state with the two robots' roles exchanged.
    pub fn swap_robots(&self) -> State {
        State {
            robots: [self.robots[1], self.robots[0]],
            objects: self.objects,
        }
    }
}

impl Layout {
    /// Whether `state` can occur: four distinct cells, none a landmark.
    pub fn is_valid(&self, state: &State) -> bool {
        let e = state.entities();
        let distinct = (0..4).all(|i| (i + 1..4).all(|j| e[i] != e[j]));
        distinct && e.iter().all(|&c| self.landmark_at(c).is_none())
    }

    /// The state at coordinates `[x, y]` per entity, checked against the layout.
    pub fn state_from_xy(&self, xy: [[i64; 2]; 4]) -> Result<State, StateError> {
        let mut cells = [Cell(0); 4];
        for (i, [x, y]) in xy.into_iter().enumerate() {
            let entity = STATE_ENTITY_NAMES[i];
            let cell = self.cell(x, y).ok_or(StateError::OffGrid {
                entity,
                x,
                y,
                width: self.width(),
                height: self.height(),
            })?;
            if let Some(l) = self.landmark_at(cell) {
                return Err(StateError::OnLandmark {
                    entity,
                    x,
                    y,
                    landmark: l.name(),
                });
            }
            if let Some(j) = cells[..i].iter().position(|&c| c == cell) {
                return Err(StateError::Shared {
                    first: STATE_ENTITY_NAMES[j],
                    second: entity,
                    x,
                    y,
                });
            }
            cells[i] = cell;
        }
        Ok(State {
            robots: [cells[0], cells[1]],
            objects: [cells[2], cells[3]],
        })
    }

    /// Parses `x0,y0,x1,y1,xw,yw,xl,yl` and checks it against the layout.
    pub fn parse_state(&self, text: &str) -> Result<State, StateError> {
        let numbers: Result<Vec<i64>, _> = text.split(',').map(|s| s.trim().parse::<i64>()).collect();
        match numbers.as_deref() {
            Ok(&[x0, y0, x1, y1, xw, yw, xl, yl]) => self.state_from_xy([[x0, y0], [x1, y1], [xw, yw], [xl, yl]]),
            _ => Err(StateError::Malformed(text.to_string())),
        }
    }

    /// The state as the eight numbers `x0,y0,x1,y1,xw,yw,xl,yl` of records and messages.
    pub fn state_flat(&self, state: &State) -> [u8; 8] {
        let xy = self.state_xy(state);
        [
            xy[0][0], xy[0][1], xy[1][0], xy[1][1], xy[2][0], xy[2][1], xy[3][0], xy[3][1],
        ]
    }

    /// The state of the eight numbers `x0,y0,x1,y1,xw,yw,xl,yl` of records
    /// and messages, checked: the inverse of [`Layout::state_flat`].
    pub fn state_from_flat(&self, flat: [u8; 8]) -> Result<State, StateError> {
        let [x0, y0, x1, y1, xw, yw, xl, yl] = flat.map(i64::from);
        self.state_from_xy([[x0, y0], [x1, y1], [xw, yw], [xl, yl]])
    }

    /// The state's coordinates `[x, y]` per entity, in state order.
    pub fn state_xy(&self, state: &State) -> [[u8; 2]; 4] {
        state.entities().map(|c| {
            let (x, y) = self.xy(c);
            [x, y]
        })
    }
}
