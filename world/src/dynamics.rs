//! One tick of the world (docs/design.md §2): simultaneous moves, pushes and clashes.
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
    combine(state, m0, m1)
}

/// The successors of all 25 joint actions from the state at dense index `s`,
/// as dense indices, `[a0 * 5 + a1]`: the one outcome twice, or the two sides
/// of a clash (robot 0's move alone first). The same rules as [`step`], on
/// index arithmetic, for solvers that back up every state every sweep.
pub fn successor_indices(layout: &Layout, s: u32) -> [[u32; 2]; 25] {
    let state = layout.state(s);
    let c = layout.cells() as u32;
    // How much each entity's cell weighs in the index: r0, r1, water, log.
    let weight = [c * c * c, c * c, c, 1];
    let delta = |from: Cell, to: Cell, w: u32| u32::from(to.0).wrapping_sub(u32::from(from.0)).wrapping_mul(w);
    // Each robot's five moves alone and what they add to the index (written
    // out with plain arrays: this runs for every state of every sweep).
    let mut moves = [[None; 5]; 2];
    let mut deltas = [[0u32; 5]; 2];
    for r in 0..2 {
        for a in Action::ALL {
            let Some(m) = solo_move(layout, &state, r, a) else {
                continue;
            };
            let mut d = delta(state.robots[r], m.to, weight[r]);
            if let Some((o, cell)) = m.push {
                d = d.wrapping_add(delta(state.objects[o], cell, weight[2 + o]));
            }
            moves[r][a.index()] = Some(m);
            deltas[r][a.index()] = d;
        }
    }
    let mut out = [[s; 2]; 25];
    for a0 in 0..5 {
        for a1 in 0..5 {
            let (d0, d1) = (deltas[0][a0], deltas[1][a1]);
            out[a0 * 5 + a1] = match (&moves[0][a0], &moves[1][a1]) {
                (Some(x), Some(y)) if clash(x, y) => [s.wrapping_add(d0), s.wrapping_add(d1)],
                _ => [s.wrapping_add(d0).wrapping_add(d1); 2],
            };
        }
    }
    out
}

/// Applies two solo moves together, or splits them when they clash.
fn combine(state: &State, m0: Option<SoloMove>, m1: Option<SoloMove>) -> Outcomes {
    let outcome = |p, moves: [Option<SoloMove>; 2]| Outcome {
        p,
        state: moves.iter().flatten().fold(*state, apply),
        moved: moves.map(|m| m.is_some()),
    };
    match (m0, m1) {
        (Some(a), Some(b)) if clash(&a, &b) => Outcomes {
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

/// Whether two individually possible moves conflict when applied together:
/// both robots into one cell, both pushing the same object, an object pushed
/// into the cell the other robot enters, or both objects into one cell.
/// (Nothing else can collide: a move into an object's cell pushes it, and a
/// push into an occupied cell was already blocked alone.)
fn clash(a: &SoloMove, b: &SoloMove) -> bool {
    let pushed_into = |m: &SoloMove, cell: Cell| m.push.is_some_and(|(_, c)| c == cell);
    let same_object = matches!((a.push, b.push), (Some((oa, ca)), Some((ob, cb))) if oa == ob || ca == cb);
    a.to == b.to || same_object || pushed_into(a, b.to) || pushed_into(b, a.to)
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

/// A sequence of seeded draws (which process to kill, when): the same seed
/// gives the same sequence, so a run that drew them can be replayed.
#[derive(Clone, Debug)]
pub struct Draws {
    seed: u64,
    drawn: u64,
}

impl Draws {
    /// The draws from `seed`.
    pub fn new(seed: u64) -> Draws {
        Draws { seed, drawn: 0 }
    }

    /// The next draw, in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: u64) -> u64 {
        self.drawn += 1;
        splitmix64(self.seed ^ splitmix64(self.drawn)) % n.max(1)
    }
}

pub use crate::rng::splitmix64;
