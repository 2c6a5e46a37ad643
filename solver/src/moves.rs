//! Each valid state's dynamics in one `u32`, so a sweep reads four bytes per
//! state instead of recomputing the world's rules (docs/design.md §2) every time.
//!
//! A move of robot `r` by action `a` (up, down, left, right) from a state
//! either fails (the robot stays), moves the robot alone, or moves it and
//! pushes the water or the log one cell on: two bits per (robot, action), the
//! low 16 bits of the code. What each adds to the dense state index follows
//! from the action and the pushed object alone ([`MoveDeltas`]). Bit
//! `16 + 4 (a0 − 1) + (a1 − 1)` says that robot 0's `a0` and robot 1's `a1`
//! clash: the two outcomes are then each robot's move alone, robot 0's first.
//! So a joint action's successors are `s + d0` and `s + d1` on a clash, else
//! `s + d0 + d1` twice — exactly [`world::successor_indices`], which the
//! codes are read from and checked against.

use rayon::prelude::*;
use world::{Layout, successor_indices};

use crate::bellman::Successors;
use crate::lanes::{LANES, Words};

/// What a robot's move does: bits of the code.
const STAYS: u32 = 0;
const MOVES: u32 = 1;
const PUSHES_WATER: u32 = 2;
const PUSHES_LOG: u32 = 3;

/// The index offsets of every move on a layout: `[robot][action][what]`
/// (wrapping, as `u32`), `what` one of the four two-bit values.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MoveDeltas {
    deltas: [[[u32; 4]; 5]; 2],
}

impl MoveDeltas {
    /// The offsets on `layout`: a cell step of `±1` (left, right) or `±W`
    /// (up, down), weighed by the moving entity's place in the index.
    pub fn new(layout: &Layout) -> MoveDeltas {
        let c = layout.cells() as u32;
        let w = u32::from(layout.width());
        // r0, r1, water, log.
        let weight = [c * c * c, c * c, c, 1];
        let steps = [0u32, w.wrapping_neg(), w, 1u32.wrapping_neg(), 1];
        let mut deltas = [[[0u32; 4]; 5]; 2];
        for (r, by_action) in deltas.iter_mut().enumerate() {
            for (a, d) in by_action.iter_mut().enumerate().skip(1) {
                let step = steps[a];
                d[MOVES as usize] = step.wrapping_mul(weight[r]);
                d[PUSHES_WATER as usize] = step.wrapping_mul(weight[r] + weight[2]);
                d[PUSHES_LOG as usize] = step.wrapping_mul(weight[r] + weight[3]);
            }
        }
        MoveDeltas { deltas }
    }

    /// The offset of robot `r`'s action `a` whose two bits are `what`.
    #[inline(always)]
    pub fn delta(&self, r: usize, a: usize, what: u32) -> u32 {
        self.deltas[r][a][what as usize]
    }
}

/// The two bits of robot `r`'s action `a` (1..=4) in a code.
#[inline(always)]
fn what(code: u32, r: usize, a: usize) -> u32 {
    (code >> (2 * (4 * r + a - 1))) & 3
}

/// The clash bit of robot 0's `a0` against robot 1's `a1` (both 1..=4).
#[inline(always)]
fn clash_bit(a0: usize, a1: usize) -> u32 {
    1 << (16 + 4 * (a0 - 1) + (a1 - 1))
}

/// The code of dense state `s`, read off [`successor_indices`].
pub fn encode(layout: &Layout, deltas: &MoveDeltas, s: u32) -> u32 {
    let succ = successor_indices(layout, s);
    let mut code = 0;
    for r in 0..2 {
        for a in 1..5 {
            // The robot's move alone: the other robot stays.
            let joint = if r == 0 { a * 5 } else { a };
            let d = succ[joint][0].wrapping_sub(s);
            let bits = [STAYS, MOVES, PUSHES_WATER, PUSHES_LOG]
                .into_iter()
                .find(|&what| what != STAYS && deltas.delta(r, a, what) == d)
                .unwrap_or(STAYS);
            assert!(
                bits != STAYS || d == 0,
                "state {s}: robot {r}'s action {a} adds {d} to the index, which no move does"
            );
            code |= bits << (2 * (4 * r + a - 1));
        }
    }
    for a0 in 1..5 {
        for a1 in 1..5 {
            let [x, y] = succ[a0 * 5 + a1];
            if x != y {
                code |= clash_bit(a0, a1);
            }
        }
    }
    code
}

/// The successors of every joint action from `s`, decoded: equal to
/// [`successor_indices`] for the state `code` was made from.
pub fn decode(deltas: &MoveDeltas, s: u32, code: u32) -> Successors {
    let mut out = [[s; 2]; 25];
    for a0 in 0..5 {
        for a1 in 0..5 {
            let d0 = if a0 == 0 {
                0
            } else {
                deltas.delta(0, a0, what(code, 0, a0))
            };
            let d1 = if a1 == 0 {
                0
            } else {
                deltas.delta(1, a1, what(code, 1, a1))
            };
            let clash = a0 > 0 && a1 > 0 && code & clash_bit(a0, a1) != 0;
            out[a0 * 5 + a1] = if clash {
                [s.wrapping_add(d0), s.wrapping_add(d1)]
            } else {
                [s.wrapping_add(d0).wrapping_add(d1); 2]
            };
        }
    }
    out
}

/// The codes of `valid` states, in their order.
pub fn encode_all(layout: &Layout, valid: &[u32]) -> Vec<u32> {
    let deltas = MoveDeltas::new(layout);
    valid.par_iter().map(|&s| encode(layout, &deltas, s)).collect()
}

/// One robot's five moves in [`LANES`] states: their index offsets, stay first.
pub struct RobotMoves {
    offsets: [Words; 5],
}

impl RobotMoves {
    /// Decodes robot `r`'s moves from the codes of [`LANES`] states.
    #[inline(always)]
    pub fn new(deltas: &MoveDeltas, codes: &Words, r: usize) -> RobotMoves {
        let mut offsets = [[0u32; LANES]; 5];
        for (a, lanes) in offsets.iter_mut().enumerate().skip(1) {
            let [_, moves, water, log] = deltas.deltas[r][a];
            for k in 0..LANES {
                // Branch-free, so the lanes decode side by side.
                let what = what(codes[k], r, a);
                let mask = |bits: u32| 0u32.wrapping_sub(u32::from(what == bits));
                lanes[k] = (moves & mask(MOVES)) | (water & mask(PUSHES_WATER)) | (log & mask(PUSHES_LOG));
            }
        }
        RobotMoves { offsets }
    }
}

/// [`LANES`] states' moves, decoded for a plain sweep: both robots' offsets
/// and the clash bits.
///
/// A clash's two outcomes are each robot's move alone, which are the
/// outcomes of `(a0, stay)` and `(stay, a1)`: so the `U` of all 25 joint
/// actions' successors comes from 25 lookups, at [`LaneMoves::target`], and a
/// clash picks two of them.
pub struct LaneMoves {
    s: Words,
    robots: [RobotMoves; 2],
    codes: Words,
}

/// A robot's greedy action in a state and what an evaluation sweep needs of
/// it, packed in a byte: the action in bits 0..3, and in bit `2 + a_j` whether
/// it clashes with the other robot's action `a_j` (1..=4).
pub type Greedy = u8;

impl LaneMoves {
    /// Decodes the codes of [`LANES`] states `s`.
    #[inline(always)]
    pub fn new(deltas: &MoveDeltas, s: &Words, codes: &Words) -> LaneMoves {
        LaneMoves {
            s: *s,
            robots: [RobotMoves::new(deltas, codes, 0), RobotMoves::new(deltas, codes, 1)],
            codes: *codes,
        }
    }

    /// `s + d0 + d1` of joint action `(a0, a1)` per lane: its one successor
    /// when the moves do not clash (else an index of no use, maybe past the end).
    #[inline(always)]
    pub fn target(&self, a0: usize, a1: usize) -> Words {
        let (d0, d1) = (&self.robots[0].offsets[a0], &self.robots[1].offsets[a1]);
        std::array::from_fn(|k| self.s[k].wrapping_add(d0[k]).wrapping_add(d1[k]))
    }

    /// Whether joint action `(a0, a1)` clashes, per lane.
    #[inline(always)]
    pub fn clashes(&self, a0: usize, a1: usize) -> [bool; LANES] {
        if a0 == 0 || a1 == 0 {
            return [false; LANES];
        }
        let bit = clash_bit(a0, a1);
        std::array::from_fn(|k| self.codes[k] & bit != 0)
    }

    /// Whether any lane's joint action `(a0, a1)` clashes.
    #[inline(always)]
    pub fn any_clash(&self, a0: usize, a1: usize) -> bool {
        self.clashes(a0, a1).contains(&true)
    }

    /// What an evaluation sweep needs of the planning `robot`'s action
    /// `own[k]` in each lane: its index offset, and the packed [`Greedy`].
    #[inline(always)]
    pub fn greedy(&self, robot: u8, own: &[u8; LANES]) -> (Words, [Greedy; LANES]) {
        let r = usize::from(robot);
        let mut offset = [0u32; LANES];
        let mut packed = *own;
        for a in 1..5 {
            for k in 0..LANES {
                // Bit a_j − 1 of `clashes`: action a clashes with the other's a_j.
                let clashes = if robot == 0 {
                    (self.codes[k] >> (16 + 4 * (a - 1))) & 0xf
                } else {
                    let column = self.codes[k] >> (16 + (a - 1));
                    (column & 1) | ((column >> 3) & 2) | ((column >> 6) & 4) | ((column >> 9) & 8)
                };
                if own[k] == a as u8 {
                    offset[k] = self.robots[r].offsets[a][k];
                    packed[k] |= (clashes as u8) << 3;
                }
            }
        }
        (offset, packed)
    }
}

/// The planning robot's greedy action in [`LANES`] states, for an
/// evaluation sweep: its offset and clash bits (from [`LaneMoves::greedy`])
/// and the other robot's moves.
pub struct FixedMoves {
    s: Words,
    own: Words,
    greedy: [Greedy; LANES],
    other: RobotMoves,
}

impl FixedMoves {
    /// The moves of `robot`'s greedy actions in states `s`.
    #[inline(always)]
    pub fn new(
        deltas: &MoveDeltas,
        s: &Words,
        codes: &Words,
        robot: u8,
        own: &Words,
        greedy: &[Greedy; LANES],
    ) -> FixedMoves {
        FixedMoves {
            s: *s,
            own: *own,
            greedy: *greedy,
            other: RobotMoves::new(deltas, codes, 1 - usize::from(robot)),
        }
    }

    /// The greedy action per lane.
    #[inline(always)]
    pub fn actions(&self) -> [usize; LANES] {
        std::array::from_fn(|k| usize::from(self.greedy[k] & 7))
    }

    /// The own action's move alone, per lane.
    #[inline(always)]
    pub fn alone(&self) -> Words {
        std::array::from_fn(|k| self.s[k].wrapping_add(self.own[k]))
    }

    /// The other robot's action `other` alone, per lane.
    #[inline(always)]
    pub fn other_alone(&self, other: usize) -> Words {
        let d = &self.other.offsets[other];
        std::array::from_fn(|k| self.s[k].wrapping_add(d[k]))
    }

    /// The one successor of the own action against the other's `other` when
    /// they do not clash, per lane (see [`LaneMoves::target`]).
    #[inline(always)]
    pub fn target(&self, other: usize) -> Words {
        let d = &self.other.offsets[other];
        std::array::from_fn(|k| self.s[k].wrapping_add(self.own[k]).wrapping_add(d[k]))
    }

    /// Whether the own action clashes with the other's `other` (1..=4), per lane.
    #[inline(always)]
    pub fn clashes(&self, other: usize) -> [bool; LANES] {
        std::array::from_fn(|k| self.greedy[k] & (1 << (2 + other)) != 0)
    }
}

/// A move code that does not say what the world does at its state: what
/// [`check`] finds when a layout's rules outgrow the code.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("state {state}: its move code {code:#010x} decodes to other successors")]
pub struct WrongMoveCode {
    /// The dense state.
    pub state: u32,
    /// Its code.
    pub code: u32,
}

/// Whether every state's decoded successors equal the world's (for tests,
/// and for layouts whose rules might outgrow the code).
pub fn check(layout: &Layout, valid: &[u32], codes: &[u32]) -> Result<(), WrongMoveCode> {
    let deltas = MoveDeltas::new(layout);
    valid.par_iter().zip(codes).try_for_each(|(&s, &code)| {
        if decode(&deltas, s, code) == successor_indices(layout, s) {
            Ok(())
        } else {
            Err(WrongMoveCode { state: s, code })
        }
    })
}
