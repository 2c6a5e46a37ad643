//! The CPU's sweeps: [`LANES`] states side by side, chunk by chunk on the
//! pool, compiled for AVX-512 and AVX2 and chosen at run time (the one
//! `unsafe` call); the plain and evaluation backups of a lane of states, and
//! the policy pass that ends a solve.

use rayon::prelude::*;

use super::{CHUNK, CpuBackend, Job};
use crate::bellman::{Real, UNIFORM, boltzmann, expected, opponent_mass, q_value, single};
use crate::lanes::{LANES, Lanes, Words};
use crate::moves::{FixedMoves, Greedy, LaneMoves};
use crate::request::SolveRequest;
use crate::reward::{GAMMA, action_cost};

/// The two kinds of sweep of modified policy iteration.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Sweep {
    /// Every own action; the greedy one is recorded.
    Plain,
    /// The recorded action only.
    Evaluation,
}

impl CpuBackend {
    /// One Jacobi sweep of `job`: new values from `u`, and the `U` of the
    /// new values into `u_next`, chunk by chunk. Returns `max|ΔV|`.
    pub(super) fn sweep(&self, job: &mut Job, kind: Sweep) -> f32 {
        let parts = split_dense(&mut job.u_next, &self.chunk_starts);
        let chunk = ChunkSweep {
            backend: self,
            request: &job.request,
            psi: job.psi.as_deref(),
            rewards: &job.rewards,
            u: &job.u,
            kind,
        };
        let residual = job
            .values
            .par_chunks_mut(CHUNK)
            .zip(job.greedy.par_chunks_mut(CHUNK))
            .zip(job.own.par_chunks_mut(CHUNK))
            .zip(parts)
            .enumerate()
            .map(|(c, (((values, greedy), own), next))| {
                chunk.run(
                    c,
                    ChunkParts {
                        values,
                        greedy,
                        own,
                        next,
                    },
                )
            })
            .reduce(|| 0.0, f32::max);
        std::mem::swap(&mut job.u, &mut job.u_next);
        let per_state = if kind == Sweep::Plain { 25 } else { 5 };
        job.joint_actions += per_state * self.model.valid().len() as u64;
        residual
    }

    /// The Boltzmann policy of a job's current `U`, five per valid state.
    pub(super) fn policy_pass(&self, job: &mut Job) -> Vec<f32> {
        let padded = self.states.len();
        let mut policy = vec![0f32; 5 * padded];
        let (request, psi, u) = (&job.request, job.psi.as_deref(), &job.u);
        policy.par_chunks_mut(5 * LANES).enumerate().for_each(|(b, out)| {
            let p = b * LANES;
            let s: &Words = self.states[p..p + LANES].try_into().expect("whole lanes");
            let codes: &Words = self.codes[p..p + LANES].try_into().expect("whole lanes");
            let moves = LaneMoves::new(&self.deltas, s, codes);
            let psi = lanes_of_psi(psi, padded, p);
            let q = plain_q(request, &moves, u, &psi);
            for (k, row) in out.chunks_exact_mut(5).enumerate() {
                row.copy_from_slice(&boltzmann(&q.map(|q| q.0[k])));
            }
        });
        policy.truncate(5 * self.model.valid().len());
        job.joint_actions += 25 * self.model.valid().len() as u64;
        policy
    }
}

/// What a sweep of one chunk of states reads.
struct ChunkSweep<'a> {
    backend: &'a CpuBackend,
    request: &'a SolveRequest,
    psi: Option<&'a [f32]>,
    rewards: &'a [f32],
    u: &'a [f32],
    kind: Sweep,
}

/// What a sweep of one chunk writes: its part of each per-state array, and
/// its part of the dense `U` of the new values.
struct ChunkParts<'a> {
    values: &'a mut [f32],
    greedy: &'a mut [Greedy],
    own: &'a mut [u32],
    next: &'a mut [f32],
}

impl ChunkSweep<'_> {
    /// Sweeps chunk `c`. Returns its `max|ΔV|`.
    fn run(&self, c: usize, parts: ChunkParts) -> f32 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512, checked just above.
            #[allow(unsafe_code)]
            return unsafe { self.run_avx512(c, parts) };
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            #[allow(unsafe_code)]
            return unsafe { self.run_avx2(c, parts) };
        }
        self.run_any(c, parts)
    }

    /// [`ChunkSweep::run`] compiled for AVX-512.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn run_avx512(&self, c: usize, parts: ChunkParts) -> f32 {
        self.run_any(c, parts)
    }

    /// [`ChunkSweep::run`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(&self, c: usize, parts: ChunkParts) -> f32 {
        self.run_any(c, parts)
    }

    #[inline(always)]
    fn run_any(&self, c: usize, parts: ChunkParts) -> f32 {
        let backend = self.backend;
        let padded = backend.states.len();
        let base = backend.chunk_starts[c];
        let mut residual = Lanes::splat(0.0);
        let blocks = parts
            .values
            .chunks_exact_mut(LANES)
            .zip(parts.greedy.chunks_exact_mut(LANES))
            .zip(parts.own.chunks_exact_mut(LANES));
        for (b, ((values, greedy), own)) in blocks.enumerate() {
            let p = c * CHUNK + b * LANES;
            let s: &Words = backend.states[p..p + LANES].try_into().expect("whole lanes");
            let codes: &Words = backend.codes[p..p + LANES].try_into().expect("whole lanes");
            let psi = lanes_of_psi(self.psi, padded, p);
            let greedy: &mut [Greedy; LANES] = greedy.try_into().expect("whole lanes");
            let own: &mut Words = own.try_into().expect("whole lanes");
            let v = match self.kind {
                Sweep::Plain => {
                    let moves = LaneMoves::new(&backend.deltas, s, codes);
                    let (v, actions) = plain_backup(self.request, &moves, self.u, &psi);
                    (*own, *greedy) = moves.greedy(self.request.robot, &actions);
                    v
                }
                Sweep::Evaluation => {
                    let fixed = FixedMoves::new(&backend.deltas, s, codes, self.request.robot, own, greedy);
                    evaluation_backup(self.request, &fixed, self.u, &psi)
                }
            };
            let old = Lanes(values.try_into().expect("whole lanes"));
            residual = residual.max_abs_diff(v, old);
            values.copy_from_slice(&v.0);
            for ((&s, &r), &v) in s.iter().zip(&self.rewards[p..p + LANES]).zip(&v.0) {
                parts.next[s as usize - base] = r + GAMMA * v;
            }
        }
        residual.max_lane()
    }
}

/// The plain backup of [`LANES`] states: `Q` of all five own actions.
#[inline(always)]
fn plain_q(request: &SolveRequest, moves: &LaneMoves, u: &[f32], psi: &Psi) -> [Lanes; 5] {
    // U after every joint action that does not clash: `at[a0][a1]`.
    let mut at = [[Lanes::splat(0.0); 5]; 5];
    for (a0, row) in at.iter_mut().enumerate() {
        for (a1, slot) in row.iter_mut().enumerate() {
            *slot = Lanes::gather(u, &moves.target(a0, a1));
        }
    }
    let mut q = [Lanes::splat(0.0); 5];
    for (a_i, q) in q.iter_mut().enumerate() {
        let mut means = [single(Lanes::splat(0.0)); 5];
        for (a_j, mean) in means.iter_mut().enumerate() {
            let (a0, a1) = if request.robot == 0 { (a_i, a_j) } else { (a_j, a_i) };
            let both = at[a0][a1];
            *mean = if moves.any_clash(a0, a1) {
                // A clash: robot 0's move alone, or robot 1's.
                let clash = moves.clashes(a0, a1);
                expected(
                    Lanes::select(&clash, at[a0][0], both),
                    Lanes::select(&clash, at[0][a1], both),
                )
            } else {
                single(both)
            };
        }
        *q = q_value(
            &means,
            &psi.p,
            psi.mass,
            Lanes::splat(action_cost(a_i, request.move_cost)),
        );
    }
    q
}

/// A plain sweep's new values, `max_a Q`, and the greedy action (the
/// lowest index among ties).
#[inline(always)]
fn plain_backup(request: &SolveRequest, moves: &LaneMoves, u: &[f32], psi: &Psi) -> (Lanes, [u8; LANES]) {
    let q = plain_q(request, moves, u, psi);
    let mut best = q[0];
    let mut actions = [0; LANES];
    for (a, q) in q.iter().enumerate().skip(1) {
        let better = q.gt(best);
        best = Lanes::select(&better, *q, best);
        for k in 0..LANES {
            if better[k] {
                actions[k] = a as u8;
            }
        }
    }
    (best, actions)
}

/// An evaluation sweep's new values: `Q` of the greedy action.
#[inline(always)]
fn evaluation_backup(request: &SolveRequest, fixed: &FixedMoves, u: &[f32], psi: &Psi) -> Lanes {
    let alone = Lanes::gather(u, &fixed.alone());
    let mut means = [single(alone); 5];
    for (a_j, mean) in means.iter_mut().enumerate().skip(1) {
        let both = Lanes::gather(u, &fixed.target(a_j));
        let clash = fixed.clashes(a_j);
        *mean = if clash.contains(&true) {
            // A clash: the own move alone, or the other's; robot 0's first.
            let other = Lanes::gather(u, &fixed.other_alone(a_j));
            let (first, second) = if request.robot == 0 {
                (alone, other)
            } else {
                (other, alone)
            };
            expected(Lanes::select(&clash, first, both), Lanes::select(&clash, second, both))
        } else {
            single(both)
        };
    }
    let cost = Lanes(fixed.actions().map(|a| action_cost(a, request.move_cost)));
    q_value(&means, &psi.p, psi.mass, cost)
}

/// The other robot's distribution at [`LANES`] states, and its exact mass.
struct Psi {
    p: [Lanes; 5],
    mass: (Lanes, Lanes),
}

/// `ψ̄` at the [`LANES`] states from position `p`.
#[inline(always)]
fn lanes_of_psi(psi: Option<&[f32]>, padded: usize, p: usize) -> Psi {
    let p = match psi {
        None => UNIFORM.map(Lanes::splat),
        Some(t) => std::array::from_fn(|a| Lanes(t[a * padded + p..a * padded + p + LANES].try_into().expect("lanes"))),
    };
    Psi {
        mass: opponent_mass(&p),
        p,
    }
}

/// `u` cut at each chunk's first dense state: chunk `c` writes only its own part.
pub(super) fn split_dense<'a>(mut u: &'a mut [f32], starts: &[usize]) -> Vec<&'a mut [f32]> {
    let mut parts = Vec::with_capacity(starts.len());
    for w in starts.windows(2) {
        let (head, tail) = u.split_at_mut(w[1] - w[0]);
        parts.push(head);
        u = tail;
    }
    parts.push(u);
    parts
}
