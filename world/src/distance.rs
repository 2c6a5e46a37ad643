//! Push distances and base rewards (docs/design.md §3).
//!
//! `D_g(p, o)` is the fewest ticks a robot alone, starting at `p`, needs to
//! push the goal's object from `o` to a cell next to the goal's landmark:
//! a breadth-first search over (robot cell, object cell) pairs with landmarks
//! as walls and every other entity ignored. The tables are small (`C^2` per
//! goal) and computed once per layout; rewards are read from them on the fly.

use std::collections::VecDeque;

use crate::cell::{Action, Cell};
use crate::goal::Goal;
use crate::layout::Layout;
use crate::state::State;

/// The entry of a pair from which the goal cannot be reached (or that cannot occur).
pub const UNREACHABLE: u16 = u16::MAX;

/// `ρ`, the base reward at the goal.
pub const RHO: f32 = 1.0;

/// `D_g` for the three goals of one layout, and the reward scale `δ`.
#[derive(Clone, Debug, PartialEq)]
pub struct DistanceTables {
    cells: usize,
    /// `tables[g][robot * C + object]`, [`UNREACHABLE`] where no push sequence exists.
    tables: [Vec<u16>; 3],
    delta: u16,
}

impl DistanceTables {
    /// Runs the three searches for `layout`.
    pub fn new(layout: &Layout) -> DistanceTables {
        let tables = Goal::ALL.map(|g| push_distances(layout, g));
        let delta = tables
            .iter()
            .flatten()
            .copied()
            .filter(|&d| d != UNREACHABLE)
            .max()
            .unwrap_or(0)
            .max(1);
        DistanceTables {
            cells: layout.cells(),
            tables,
            delta,
        }
    }

    /// `D_g(robot, object)`, or `None` when the goal cannot be reached from there.
    pub fn distance(&self, goal: Goal, robot: Cell, object: Cell) -> Option<u16> {
        let d = self.tables[goal.index()][robot.index() * self.cells + object.index()];
        (d != UNREACHABLE).then_some(d)
    }

    /// `δ`: the largest finite `D_g` over all goals and pairs of the layout, so
    /// every reachable pair has a positive reward and the reward is dense.
    pub fn delta(&self) -> u16 {
        self.delta
    }

    /// The raw table of one goal, `robot * C + object` to distance, for
    /// backends that copy it to a device.
    pub fn table(&self, goal: Goal) -> &[u16] {
        &self.tables[goal.index()]
    }

    /// `ρ · max(0, 1 − D_g(robot, object)/δ)`; 0 where unreachable.
    pub fn reward(&self, goal: Goal, robot: Cell, object: Cell) -> f32 {
        match self.distance(goal, robot, object) {
            Some(d) => RHO * (1.0 - f32::from(d) / f32::from(self.delta)).max(0.0),
            None => 0.0,
        }
    }

    /// `b(s, g, k)`: the base reward of goal `g` for robot `k` in state `s`.
    pub fn base_reward(&self, state: &State, goal: Goal, robot: usize) -> f32 {
        self.reward(goal, state.robots[robot], state.objects[goal.object().index()])
    }
}

/// Where one robot alone ends after `action` from `(robot, object)`, pushing
/// the object if it steps onto it; a blocked move leaves both where they are.
pub fn solo_push(layout: &Layout, robot: Cell, object: Cell, action: Action) -> (Cell, Cell) {
    match layout.neighbour(robot, action) {
        Some(to) if to == object => match layout.neighbour(object, action) {
            Some(beyond) => (to, beyond),
            None => (robot, object),
        },
        Some(to) => (to, object),
        None => (robot, object),
    }
}

/// Backward breadth-first search from every pair with the object next to the landmark.
fn push_distances(layout: &Layout, goal: Goal) -> Vec<u16> {
    let c = layout.cells();
    let pair = |r: Cell, o: Cell| r.index() * c + o.index();
    let free = |cell: Cell| layout.landmark_at(cell).is_none();
    let landmark = layout.landmark(goal.landmark());
    let cells = || (0..c).map(|i| Cell(i as u8)).filter(|&cell| free(cell));

    // predecessors[p] = the pairs one move away from p.
    let mut predecessors: Vec<Vec<u32>> = vec![Vec::new(); c * c];
    let mut distance = vec![UNREACHABLE; c * c];
    let mut frontier = VecDeque::new();
    for r in cells() {
        for o in cells().filter(|&o| o != r) {
            for a in &Action::ALL[1..] {
                let (r2, o2) = solo_push(layout, r, o, *a);
                predecessors[pair(r2, o2)].push(pair(r, o) as u32);
            }
            if layout.adjacent(o, landmark) {
                distance[pair(r, o)] = 0;
                frontier.push_back(pair(r, o));
            }
        }
    }
    while let Some(p) = frontier.pop_front() {
        for &q in &predecessors[p] {
            let q = q as usize;
            if distance[q] == UNREACHABLE {
                distance[q] = distance[p] + 1;
                frontier.push_back(q);
            }
        }
    }
    distance
}
