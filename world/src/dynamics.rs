//! One tick of the world (DESIGN.md §3): simultaneous moves, pushes and clashes.
//!
//! Each robot's move is first checked alone against the state at the start of
//! the tick. If both moves are possible but clash — applied together they would
//! put two entities in one cell, or both push the same object — exactly one of
//! them is applied, each with probability 1/2, and the other robot stays.

use crate::cell::{Action, Cell};
use crate::layout::Layout;
use crate::state::State;

/// One possible result of a tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// Its probability: 1, or 1/2 for each side of a clash.
    pub p: f32,
    /// The state after the tick.
    pub state: State,
    /// Whether each robot actually changed cell.
    pub moved: [bool; 2],
}

/// The one or two outcomes of a tick, without allocating (the solvers call
/// [`step`] for every state and joint action of every sweep).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcomes {
    items: [Outcome; 2],
    len: usize,
}

impl Outcomes {
    fn one(outcome: Outcome) -> Outcomes {
        Outcomes {
            items: [outcome, outcome],
            len: 1,
        }
    }

    /// The outcomes, in order: on a clash, robot 0's move alone first.
    pub fn as_slice(&self) -> &[Outcome] {
        &self.items[..self.len]
    }
}

/// A robot's move as checked alone against the state at the start of the tick.
#[derive(Clone, Copy, Debug, PartialEq)]
struct SoloMove {
    robot: usize,
    to: Cell,
    /// The object pushed and the cell it is pushed into.
    push: Option<(usize, Cell)>,
}

/// The outcomes of robot 0 taking `actions[0]` and robot 1 `actions[1]` from `state`.
pub fn step(layout: &Layout, state: &State, actions: [Action; 2]) -> Outcomes {
    let m0 = solo_move(layout, state, 0, actions[0]);
    let m1 = solo_move(layout, state, 1, actions[1]);
    let outcome = |p, moves: [Option<SoloMove>; 2]| Outcome {
        p,
        state: moves.iter().flatten().fold(*state, apply),
        moved: moves.map(|m| m.is_some()),
    };
    match (m0, m1) {
        (Some(a), Some(b)) if clash(state, &a, &b) => Outcomes {
            items: [outcome(0.5, [m0, None]), outcome(0.5, [None, m1])],
            len: 2,
        },
        _ => Outcomes::one(outcome(1.0, [m0, m1])),
    }
}

/// Robot `robot`'s move alone: `None` when it stays (by choice or blocked).
///
/// Blocked: off the grid, into a landmark, into the other robot's cell, or
/// pushing an object whose next cell is off the grid, a landmark, a robot or
/// the other object (no chains).
fn solo_move(layout: &Layout, state: &State, robot: usize, action: Action) -> Option<SoloMove> {
    if action == Action::Stay {
        return None;
    }
    let to = layout.neighbour(state.robots[robot], action)?;
    if to == state.robots[1 - robot] {
        return None;
    }
    let push = match state.object_at(to) {
        None => None,
        Some(object) => {
            let beyond = layout.neighbour(to, action)?;
            let occupied = state.robots.contains(&beyond) || state.objects[1 - object] == beyond;
            if occupied {
                return None;
            }
            Some((object, beyond))
        }
    };
    Some(SoloMove { robot, to, push })
}

fn apply(mut state: State, m: &SoloMove) -> State {
    state.robots[m.robot] = m.to;
    if let Some((object, cell)) = m.push {
        state.objects[object] = cell;
    }
    state
}

/// Whether two individually possible moves conflict when applied together.
fn clash(state: &State, a: &SoloMove, b: &SoloMove) -> bool {
    if let (Some((oa, _)), Some((ob, _))) = (a.push, b.push)
        && oa == ob
    {
        return true;
    }
    let e = apply(apply(*state, a), b).entities();
    (0..4).any(|i| (i + 1..4).any(|j| e[i] == e[j]))
}

/// The world's seeded draw between the two sides of a clash.
///
/// Counter-based: the side chosen at tick `t` depends only on the seed and `t`,
/// so an episode replays exactly from its recorded seed, and a restarted world
/// process draws as the original would have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClashDraw {
    seed: u64,
}

impl ClashDraw {
    /// A draw for the episode with this seed.
    pub fn new(seed: u64) -> ClashDraw {
        ClashDraw { seed }
    }

    /// The outcome the world takes at `tick`: the only one, or one side of a clash.
    pub fn pick<'a>(&self, tick: u64, outcomes: &'a Outcomes) -> &'a Outcome {
        let all = outcomes.as_slice();
        let bits = splitmix64(self.seed ^ splitmix64(tick));
        &all[(bits >> 63) as usize % all.len()]
    }
}

/// SplitMix64's finaliser: a fixed, well-mixed hash of a 64-bit word.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
