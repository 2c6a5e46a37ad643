//! Several states side by side. The CPU backend backs up [`LANES`] states at
//! once: every value is an array with one entry per state, and every
//! operation a loop over the lanes, which the compiler turns into SIMD
//! instructions. The arithmetic is [`crate::bellman`]'s own, instantiated for
//! [`Lanes`] instead of `f32`, so each lane computes the bits a lone `f32`
//! would.

use std::ops::{Add, Mul, Neg, Sub};

use crate::bellman::Real;

/// States backed up together: two AVX2 registers' worth, or one AVX-512's.
pub const LANES: usize = 16;

/// One f32 per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes(pub [f32; LANES]);

/// One u32 per lane: state indices, codes, masks.
pub type Words = [u32; LANES];

/// A lane-wise map of one or two arrays: the loop the compiler vectorises.
#[inline(always)]
fn map2(a: [f32; LANES], b: [f32; LANES], f: impl Fn(f32, f32) -> f32) -> Lanes {
    let mut out = [0.0; LANES];
    for k in 0..LANES {
        out[k] = f(a[k], b[k]);
    }
    Lanes(out)
}

impl Add for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn add(self, o: Lanes) -> Lanes {
        map2(self.0, o.0, |a, b| a + b)
    }
}

impl Sub for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn sub(self, o: Lanes) -> Lanes {
        map2(self.0, o.0, |a, b| a - b)
    }
}

impl Mul for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn mul(self, o: Lanes) -> Lanes {
        map2(self.0, o.0, |a, b| a * b)
    }
}

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        map2(self.0, self.0, |a, _| -a)
    }
}

impl Real for Lanes {
    #[inline(always)]
    fn splat(x: f32) -> Lanes {
        Lanes([x; LANES])
    }
    #[inline(always)]
    fn high_bits(self) -> Lanes {
        map2(self.0, self.0, |a, _| a.high_bits())
    }
}

impl Lanes {
    /// `table[index]` per lane; an index past the end reads the last entry
    /// (lanes whose value is not used may point anywhere).
    #[inline(always)]
    pub fn gather(table: &[f32], index: &Words) -> Lanes {
        let last = table.len() - 1;
        let mut out = [0.0; LANES];
        for k in 0..LANES {
            out[k] = table[(index[k] as usize).min(last)];
        }
        Lanes(out)
    }

    /// `if pick { a } else { b }` per lane.
    #[inline(always)]
    pub fn select(pick: &[bool; LANES], a: Lanes, b: Lanes) -> Lanes {
        let mut out = [0.0; LANES];
        for k in 0..LANES {
            out[k] = if pick[k] { a.0[k] } else { b.0[k] };
        }
        Lanes(out)
    }

    /// `self > o` per lane.
    #[inline(always)]
    pub fn gt(self, o: Lanes) -> [bool; LANES] {
        std::array::from_fn(|k| self.0[k] > o.0[k])
    }

    /// `max(self, |a − b|)` per lane: a running `max|ΔV|`, folded at the end
    /// (by [`Lanes::max_lane`]) rather than per block, so it stays in vectors.
    #[inline(always)]
    pub fn max_abs_diff(self, a: Lanes, b: Lanes) -> Lanes {
        let d = map2(a.0, b.0, |a, b| (a - b).abs());
        map2(d.0, self.0, |d, m| if d > m { d } else { m })
    }

    /// The largest lane.
    #[inline(always)]
    pub fn max_lane(self) -> f32 {
        self.0.into_iter().fold(0.0, f32::max)
    }
}
