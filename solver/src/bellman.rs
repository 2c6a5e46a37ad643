//! The Bellman backup of docs/design.md §7, written once for every backend:
//!
//! `Q_i(s,a_i) = −c(a_i) + Σ_{a_j} ψ̄_j(a_j|s) Σ_{s'} T(s'|s,a_i,a_j) [R̂_i(s') + γ V_i(s')]`
//!
//! over the one or two successors of a joint action (each p = 1/2 when two),
//! `V_i(s) = max_{a_i} Q_i(s,a_i)`. Callers pass `U(s') = R̂_i(s') + γ V_i(s')`
//! so the backup itself is lookups and multiply-adds in a fixed order.
//!
//! Tables are f32, and so is every operation here: the GPU kernels
//! (`gpu/vi.wgsl`, which has no f64) repeat these functions operation for
//! operation, so both backends produce the same bits. [`q_values`] forms the
//! large part of each sum exactly and rounds once, as accurate as f64
//! accumulation (the tables stay within 1e-6 of exact iteration; a plain f32
//! sum drifts to about 1.3e-6 of the value scale over a solve). `exp` is
//! written out too ([`exp_nonpositive`]), since libm's and a GPU's differ.

use std::ops::{Add, Mul, Neg, Sub};

use rayon::prelude::*;
use world::{DistanceTables, Goal, Layout, successor_indices};

use crate::request::SolveRequest;
use crate::reward::{BETA, GAMMA, action_cost};

/// The 25 joint actions' successors from one state, `[a0 * 5 + a1]`, each as
/// two dense indices (the same one twice when there is a single outcome).
pub type Successors = [[u32; 2]; 25];

/// What the backups need of a layout, computed once: the states that can
/// occur, and the base rewards `b(·, g, k)` per (robot cell, object cell).
#[derive(Clone, Debug)]
pub struct Model {
    layout: Layout,
    cells: u32,
    valid: Vec<u32>,
    /// `base[g][robot * C + object]`.
    base: [Vec<f32>; 3],
}

impl Model {
    /// Enumerates the valid states and tabulates the base rewards of `layout`.
    pub fn new(layout: &Layout) -> Model {
        let distances = DistanceTables::new(layout);
        let c = layout.cells();
        let base = Goal::ALL.map(|g| {
            (0..c * c)
                .map(|i| distances.reward(g, world::Cell((i / c) as u8), world::Cell((i % c) as u8)))
                .collect()
        });
        let valid = (0..layout.num_states())
            .into_par_iter()
            .filter(|&s| layout.is_valid(&layout.state(s)))
            .collect();
        Model {
            layout: layout.clone(),
            cells: c as u32,
            valid,
            base,
        }
    }

    /// The layout the model is of.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The valid dense state indices, ascending. Tables hold one entry per
    /// valid state, in this order.
    pub fn valid(&self) -> &[u32] {
        &self.valid
    }

    /// Where state `s` is in [`Model::valid`], if it is valid.
    pub fn position(&self, s: u32) -> Option<usize> {
        self.valid.binary_search(&s).ok()
    }

    /// The positions of dense `states`, or an error naming one that is not valid.
    pub fn positions(&self, states: &[u32]) -> Result<Vec<usize>, crate::SolveError> {
        states
            .iter()
            .map(|&s| {
                self.position(s)
                    .ok_or_else(|| crate::SolveError::Invalid(format!("state {s} is not a valid state of the layout")))
            })
            .collect()
    }

    /// The base-reward table of one goal, `robot * C + object`.
    pub fn base_rewards(&self, goal: Goal) -> &[f32] {
        &self.base[goal.index()]
    }

    /// `R̂(s) = Σ_{k,g} w[k*3+g] · b(s, g, k)`, summed k-major, g-minor.
    pub fn state_reward(&self, w: &[f32; 6], s: u32) -> f32 {
        let c = self.cells;
        let robots = [s / (c * c * c), (s / (c * c)) % c];
        let objects = [(s / c) % c, s % c];
        let mut acc = 0.0f32;
        for (k, robot) in robots.into_iter().enumerate() {
            for g in Goal::ALL {
                let object = objects[g.object().index()];
                acc += w[k * 3 + g.index()] * self.base[g.index()][(robot * c + object) as usize];
            }
        }
        acc
    }

    /// The successors of every joint action from `s`.
    pub fn successors(&self, s: u32) -> Successors {
        successor_indices(&self.layout, s)
    }

    /// `Q(s, ·)` of `request` from the values `value(s')` of a solved table,
    /// the opponent acting by `psi` at `s`: a query's answer.
    pub fn q_at(&self, s: u32, request: &SolveRequest, psi: &[f32; 5], value: impl Fn(u32) -> f32) -> [f32; 5] {
        let u = |s2: u32| self.state_reward(&request.reward, s2) + GAMMA * value(s2);
        q_values(&self.successors(s), request.robot, u, psi, request.move_cost)
    }
}

/// `ψ̄(·|s) = Σ_h w_h ψ_h(·|s)` from each hypothesis' weight and five
/// probabilities at `s`, summed in the mixture's order.
pub fn mix<'a>(terms: impl IntoIterator<Item = (f32, &'a [f32])>) -> [f32; 5] {
    let mut acc = [0.0f32; 5];
    for (w, row) in terms {
        for (o, p) in acc.iter_mut().zip(row) {
            *o += w * p;
        }
    }
    acc
}

/// The f32 arithmetic of a backup, on one state (`f32`) or on several side
/// by side (`crate::lanes::Lanes`, which the CPU backend's sweeps use): the
/// backup is written once, generically, so both compute the same bits.
pub trait Real: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self> {
    /// `x` in every lane.
    fn splat(x: f32) -> Self;
    /// The value with its low 12 mantissa bits cleared (the high half of [`split`]).
    fn high_bits(self) -> Self;
}

impl Real for f32 {
    #[inline(always)]
    fn splat(x: f32) -> f32 {
        x
    }
    #[inline(always)]
    fn high_bits(self) -> f32 {
        f32::from_bits(self.to_bits() & 0xffff_f000)
    }
}

/// `Σ_j ψ_j` exactly, as `(mass, mass_err)`: shared by the five actions' Q.
#[inline(always)]
pub fn opponent_mass<T: Real>(psi: &[T; 5]) -> (T, T) {
    let (mut mass, mut mass_err) = (T::splat(0.0), T::splat(0.0));
    for &p in psi {
        let (sum, err) = two_sum(mass, p);
        mass = sum;
        mass_err = mass_err + err;
    }
    (mass, mass_err)
}

/// `Q(s, a_i)` of one action of the planning robot, from `expected[a_j]`,
/// the mean `U` after `(a_i, a_j)` exactly, as `(m, m_err)` ([`expected`]),
/// the other robot's distribution `psi`, its exact mass, and the action's cost.
///
/// Written so that f32 operations alone give the accuracy of f64
/// accumulation (WGSL has no f64, and the GPU kernels repeat this function
/// operation for operation, so both backends compute the same bits). With
/// `m_j` the expected `U` after `(a_i, a_j)` and `r = m_0`,
///
/// `Σ_j ψ_j m_j = r · Σ_j ψ_j + Σ_j ψ_j (m_j − r)`:
///
/// the large first term is formed exactly ([`two_sum`], [`two_product`]), and
/// the second sums small differences, whose roundings are small too.
#[inline(always)]
pub fn q_value<T: Real>(expected: &[(T, T); 5], psi: &[T; 5], mass: (T, T), cost: T) -> T {
    let r = expected[0].0;
    let mut small = T::splat(0.0);
    for (&(m, m_err), &p) in expected.iter().zip(psi) {
        small = small + (p * (m - r) + p * m_err);
    }
    let (t, t_err) = two_product(r, mass.0);
    let (q, q_err) = two_sum(t, -cost);
    q + (q_err + (t_err + (r * mass.1 + small)))
}

/// `(m, m_err)`, the mean `U` of a joint action's two outcomes, exactly.
/// With one outcome, pass it twice, or skip the sums: `u + u` is exact and so
/// is its half, so the result is `(u, 0)` ([`single`]).
#[inline(always)]
pub fn expected<T: Real>(u1: T, u2: T) -> (T, T) {
    let (sum, err) = two_sum(u1, u2);
    (T::splat(0.5) * sum, T::splat(0.5) * err)
}

/// [`expected`] of a joint action with one outcome, of value `u`.
#[inline(always)]
pub fn single<T: Real>(u: T) -> (T, T) {
    (u, T::splat(0.0))
}

/// `Q(s, ·)` of the planning `robot` from the successors of `s`, `U` at any
/// state, and the other robot's action distribution `psi` at `s`: [`q_value`]
/// for each action.
#[inline]
pub fn q_values(succ: &Successors, robot: u8, u: impl Fn(u32) -> f32, psi: &[f32; 5], move_cost: f32) -> [f32; 5] {
    let mass = opponent_mass(psi);
    let mut q = [0.0; 5];
    for (a_i, q) in q.iter_mut().enumerate() {
        let mut means = [(0.0, 0.0); 5];
        for (a_j, mean) in means.iter_mut().enumerate() {
            let [s1, s2] = if robot == 0 {
                succ[a_i * 5 + a_j]
            } else {
                succ[a_j * 5 + a_i]
            };
            *mean = if s1 == s2 {
                single(u(s1))
            } else {
                expected(u(s1), u(s2))
            };
        }
        *q = q_value(&means, psi, mass, action_cost(a_i, move_cost));
    }
    q
}

/// `p + e = a · b` exactly, `p` the rounded product (Dekker's TwoProduct,
/// the factors split by masking their low 12 mantissa bits: every partial
/// product is exact, so fusing any of them changes nothing).
#[inline(always)]
fn two_product<T: Real>(a: T, b: T) -> (T, T) {
    let p = a * b;
    let (a_hi, a_lo) = split(a);
    let (b_hi, b_lo) = split(b);
    (p, ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo)
}

/// `a = hi + lo` with at most 12 significant bits in each.
#[inline(always)]
fn split<T: Real>(a: T) -> (T, T) {
    let hi = a.high_bits();
    (hi, a - hi)
}

/// `s + e = a + b` exactly, `s` the rounded sum (Knuth's TwoSum: additions
/// only, so no compiler can fuse it into something else).
#[inline(always)]
fn two_sum<T: Real>(a: T, b: T) -> (T, T) {
    let s = a + b;
    let b_virtual = s - a;
    (s, (a - (s - b_virtual)) + (b - b_virtual))
}

/// The greedy action of `q`: the best, the lowest index among ties.
pub fn argmax(q: &[f32; 5]) -> usize {
    let mut best = 0;
    for a in 1..5 {
        if q[a] > q[best] {
            best = a;
        }
    }
    best
}

/// `max_a Q(s, a)`.
pub fn max_q(q: &[f32; 5]) -> f32 {
    q.iter().copied().fold(f32::NEG_INFINITY, f32::max)
}

/// The Boltzmann policy `ψ(a|s) ∝ exp(β Q(s,a))` (shifted by `max Q` so no
/// exponent overflows).
pub fn boltzmann(q: &[f32; 5]) -> [f32; 5] {
    let top = max_q(q);
    let e = q.map(|x| exp_nonpositive(BETA * (x - top)));
    let total: f32 = e.iter().sum();
    e.map(|x| x / total)
}

/// `exp(x)` for `x <= 0`, written out (as `vi.wgsl` writes it) because libm's
/// and a GPU's `exp` differ in the last bits. Within 2 ulp of `exp`; exactly 0
/// below -80, so no result or later quotient is subnormal.
pub fn exp_nonpositive(x: f32) -> f32 {
    if x < -80.0 {
        return 0.0;
    }
    // x = k ln 2 + r, |r| <= ln 2 / 2, with ln 2 in two parts (Cody and Waite):
    // k · LN2_HI is exact, so r loses nothing but LN2_LO's own rounding.
    let k = (x * std::f32::consts::LOG2_E).round_ties_even();
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // exp(r) by Cephes' expf polynomial.
    let mut p = 1.987_569_3e-4f32;
    for c in [1.398_199_9e-3, 8.333_452e-3, 4.166_579_6e-2, 1.666_666_6e-1, 0.5] {
        p = p * r + c;
    }
    let e = (p * (r * r) + r) + 1.0;
    // · 2^k, k in [-116, 0]: a normal power of two.
    e * f32::from_bits(((k as i32 + 127) as u32) << 23)
}

/// `ln 2 = LN2_HI + LN2_LO`, `LN2_HI` with nine significant bits.
const LN2_HI: f32 = 0.693_359_4; // 355 / 512 exactly
const LN2_LO: f32 = -2.121_944_4e-4;

/// The uniform action distribution of a level-0 opponent.
pub const UNIFORM: [f32; 5] = [0.2; 5];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_nonpositive_is_within_two_ulp_of_exp() {
        let mut x = 0.0f32;
        while x >= -80.0 {
            let want = f64::from(x).exp();
            let got = f64::from(exp_nonpositive(x));
            let ulp = f64::from(f32::from_bits((want as f32).to_bits() + 1)) - f64::from(want as f32);
            assert!((got - want).abs() <= 2.0 * ulp, "exp({x}) = {got}, want {want}");
            x -= 0.000_731;
        }
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert_eq!(exp_nonpositive(-80.5), 0.0);
        assert_eq!(exp_nonpositive(f32::NEG_INFINITY), 0.0);
    }

    #[test]
    fn q_values_sums_as_exactly_as_f64() {
        // Against f64 accumulation, on awkward magnitudes and a clash.
        let mut succ = [[0u32, 0u32]; 25];
        for (k, pair) in succ.iter_mut().enumerate() {
            *pair = [k as u32, (k as u32 * 7) % 25];
        }
        let u = |s: u32| 30.0 + (s as f32) * 1.000_1e-3 - if s.is_multiple_of(3) { 1e-5 } else { 0.0 };
        let psi = [0.1f32, 0.333_333_34, 0.2, 0.066_666_67, 0.3];
        for robot in 0..2u8 {
            let q = q_values(&succ, robot, u, &psi, 0.05);
            for (a_i, &got) in q.iter().enumerate() {
                let mut want = if a_i == 0 { 0.0f64 } else { -f64::from(0.05f32) };
                for (a_j, &p) in psi.iter().enumerate() {
                    let [s1, s2] = if robot == 0 {
                        succ[a_i * 5 + a_j]
                    } else {
                        succ[a_j * 5 + a_i]
                    };
                    want += f64::from(p) * 0.5 * (f64::from(u(s1)) + f64::from(u(s2)));
                }
                assert_eq!(got, want as f32, "robot {robot}, action {a_i}");
            }
        }
    }
}
