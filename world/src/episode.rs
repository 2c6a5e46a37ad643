//! The world's side of an episode: the state, the tick counter and the seeded
//! clash draw, advanced by one joint action at a time.

use crate::cell::Action;
use crate::dynamics::{ClashDraw, Outcome, step};
use crate::layout::Layout;
use crate::state::State;

/// A running episode, as the world owns it.
#[derive(Clone, Debug)]
pub struct Episode {
    layout: Layout,
    state: State,
    tick: u32,
    draw: ClashDraw,
}

/// What one tick did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickOutcome {
    /// The state the actions were taken in.
    pub before: State,
    /// The outcome drawn.
    pub outcome: Outcome,
    /// Whether the moves clashed.
    pub clash: bool,
}

impl Episode {
    /// An episode from the layout's start state with clash draws from `seed`.
    pub fn new(layout: &Layout, seed: u64) -> Episode {
        Episode {
            layout: layout.clone(),
            state: layout.start(),
            tick: 0,
            draw: ClashDraw::new(seed),
        }
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.state
    }

    /// Ticks done so far.
    pub fn tick(&self) -> u32 {
        self.tick
    }

    /// The layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Applies one joint action.
    pub fn advance(&mut self, actions: [Action; 2]) -> TickOutcome {
        let outcomes = step(&self.layout, &self.state, actions);
        let outcome = *self.draw.pick(u64::from(self.tick), &outcomes);
        let before = self.state;
        self.state = outcome.state;
        self.tick += 1;
        TickOutcome {
            before,
            outcome,
            clash: outcomes.as_slice().len() == 2,
        }
    }
}
