//! The CPU backend: modified policy iteration (the schedule of
//! [`evaluations_between_sweeps`]) over the valid states, [`LANES`] states at
//! a time, in parallel chunks on a rayon pool. Every sweep is Jacobi: a
//! state's new value depends only on the previous sweep's `U`, so the result
//! is bit-identical whatever the thread count. Next states come from each
//! state's move code ([`crate::moves`]), read once per layout.
//!
//! Memory is bounded: a batch runs in groups whose scratch fits beside the
//! tables held, within the backend's limit (by default the memory the
//! machine has available), and a solve that cannot fit even alone is
//! refused with one line naming the sizes.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use world::Layout;

use crate::backend::{
    Backend, SolveError, SolveStats, cold_start, evaluations_between_sweeps, finished, over_memory_limit,
};
use crate::bellman::{Model, Real, UNIFORM, boltzmann, expected, mix, opponent_mass, q_value, single};
use crate::lanes::{LANES, Lanes, Words};
use crate::moves::{FixedMoves, Greedy, LaneMoves, MoveDeltas, encode_all};
use crate::request::{Opponent, SolveRequest, TableId};
use crate::reward::{GAMMA, action_cost};

/// States per parallel work item.
const CHUNK: usize = 64 * LANES;

/// A solved table: the values and the Boltzmann policy, one entry per valid
/// state (in [`Model::valid`] order).
struct Table {
    values: Vec<f32>,
    /// Five probabilities per state.
    policy: Vec<f32>,
}

/// Value iteration on the host's cores.
pub struct CpuBackend {
    model: Model,
    deltas: MoveDeltas,
    /// The valid states, padded to whole lanes with copies of the last.
    states: Vec<u32>,
    /// Their move codes, padded alike.
    codes: Vec<u32>,
    /// Where each chunk's states begin in the dense index (the first at 0),
    /// so a sweep can hand each chunk its own part of the dense `U` it writes.
    chunk_starts: Vec<usize>,
    tables: HashMap<TableId, Table>,
    /// Solves stopped at a round's deadline, to go on when asked again.
    paused: HashMap<TableId, Job>,
    pool: rayon::ThreadPool,
    memory_limit: Option<u64>,
    /// Joint actions backed up so far (25 per full state backup).
    joint_actions: u64,
}

/// The two kinds of sweep of modified policy iteration.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Sweep {
    /// Every own action; the greedy one is recorded.
    Plain,
    /// The recorded action only.
    Evaluation,
}

/// One solve while it runs, or while it waits to go on (paused between two
/// cycles of plain sweep and evaluations). Per-state arrays are padded like
/// [`CpuBackend::states`].
struct Job {
    request: SolveRequest,
    /// `ψ̄` by action then state (five runs of padded length), or `None` for
    /// uniform; shared by the jobs of one opponent model.
    psi: Option<Arc<[f32]>>,
    /// `R̂` at every state.
    rewards: Vec<f32>,
    values: Vec<f32>,
    /// The greedy action of the last plain sweep, packed with its clash bits.
    greedy: Vec<Greedy>,
    /// Its offset in the dense index.
    own: Vec<u32>,
    /// `U = R̂ + γ V`, dense (successors are looked up by state index): the
    /// sweep reads `u` and writes `u_next`, then they swap.
    u: Vec<f32>,
    u_next: Vec<f32>,
    stats: SolveStats,
    joint_actions: u64,
}

impl CpuBackend {
    /// A backend for `layout` on `threads` threads (0: one per core), whose
    /// memory limit is what the machine has available.
    pub fn new(layout: &Layout, threads: usize) -> Result<CpuBackend, SolveError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| SolveError::Invalid(format!("cannot start {threads} threads: {e}")))?;
        let (model, codes) = pool.install(|| {
            let model = Model::new(layout);
            let codes = encode_all(layout, model.valid());
            (model, codes)
        });
        let padded = model.valid().len().div_ceil(LANES) * LANES;
        let pad = |v: &[u32]| -> Vec<u32> {
            let mut out = v.to_vec();
            out.resize(padded, v.last().copied().unwrap_or(0));
            out
        };
        let states = pad(model.valid());
        let codes = pad(&codes);
        let chunk_starts = (0..padded.div_ceil(CHUNK))
            .map(|c| if c == 0 { 0 } else { states[c * CHUNK] as usize })
            .collect();
        Ok(CpuBackend {
            deltas: MoveDeltas::new(layout),
            model,
            states,
            codes,
            chunk_starts,
            tables: HashMap::new(),
            paused: HashMap::new(),
            pool,
            memory_limit: available_memory(),
            joint_actions: 0,
        })
    }

    /// Sets the memory the backend may hold (tables, scratch and the
    /// layout's data); `None` for no limit.
    pub fn set_memory_limit(&mut self, bytes: Option<u64>) {
        self.memory_limit = bytes;
    }

    /// Threads in the pool.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Bytes held: the layout's data, every table and every paused solve.
    pub fn memory_in_use(&self) -> u64 {
        let layout = 4 * (self.model.valid().len() + self.states.len() + self.codes.len());
        let tables: usize = self
            .tables
            .values()
            .map(|t| 4 * (t.values.len() + t.policy.len()))
            .sum();
        let paused: u64 = self
            .paused
            .values()
            .map(|job| self.job_bytes() + job.psi.as_ref().map_or(0, |_| self.mixture_bytes()))
            .sum();
        (layout + tables + 8 * self.chunk_starts.len()) as u64 + paused
    }

    fn table(&self, id: TableId) -> Result<&Table, SolveError> {
        self.tables.get(&id).ok_or(SolveError::UnknownTable(id.0))
    }

    /// Bytes one solve allocates: its scratch and its table.
    fn job_bytes(&self) -> u64 {
        let (n, padded) = (self.model.valid().len() as u64, self.states.len() as u64);
        let dense = u64::from(self.model.layout().num_states());
        // rewards, values, greedy actions and their offsets; two dense U; the policy it keeps.
        13 * padded + 8 * dense + 20 * n
    }

    /// Bytes one opponent mixture takes.
    fn mixture_bytes(&self) -> u64 {
        20 * self.states.len() as u64
    }

    /// The longest run of `jobs` from the first that fits the memory limit
    /// beside what is held, or the one line saying why not even one fits.
    fn group(&self, jobs: &[(TableId, &SolveRequest)]) -> Result<usize, SolveError> {
        let Some(limit) = self.memory_limit else {
            return Ok(jobs.len());
        };
        let held = self.memory_in_use();
        let mut mixtures: Vec<&Opponent> = Vec::new();
        let mut bytes = 0;
        for (k, (id, r)) in jobs.iter().enumerate() {
            if self.paused.contains_key(id) {
                continue; // its memory is held already
            }
            let mut need = self.job_bytes();
            if r.opponent != Opponent::Uniform && !mixtures.contains(&&r.opponent) {
                need += self.mixture_bytes();
            }
            if held + bytes + need > limit {
                if k > 0 {
                    return Ok(k);
                }
                return Err(over_memory_limit(
                    need,
                    held,
                    self.tables.len(),
                    limit,
                    "host",
                    "--memory-mib",
                ));
            }
            bytes += need;
            if r.opponent != Opponent::Uniform && !mixtures.contains(&&r.opponent) {
                mixtures.push(&r.opponent);
            }
        }
        Ok(jobs.len())
    }

    /// `ψ̄` at every state by action then state, or `None` for uniform.
    fn mixture(&self, opponent: &Opponent) -> Option<Arc<[f32]>> {
        let Opponent::Mixture(parts) = opponent else {
            return None;
        };
        let tables: Vec<(f32, &Table)> = parts.iter().map(|(w, id)| (*w, &self.tables[id])).collect();
        let (n, padded) = (self.model.valid().len(), self.states.len());
        let mut psi = vec![0.0f32; 5 * padded];
        let (first, rest) = psi.split_at_mut(padded);
        let (second, rest) = rest.split_at_mut(padded);
        let (third, rest) = rest.split_at_mut(padded);
        let (fourth, fifth) = rest.split_at_mut(padded);
        (first, second, third, fourth, fifth)
            .into_par_iter()
            .enumerate()
            .for_each(|(pos, (a0, a1, a2, a3, a4))| {
                let p = mix_at(&tables, pos.min(n - 1));
                [*a0, *a1, *a2, *a3, *a4] = p;
            });
        Some(psi.into())
    }

    /// `R̂` of `reward` at every state.
    fn rewards(&self, reward: &[f32; 6]) -> Vec<f32> {
        self.states
            .par_iter()
            .map(|&s| self.model.state_reward(reward, s))
            .collect()
    }

    /// A job's starting buffers.
    fn job(&self, request: &SolveRequest, psi: Option<Arc<[f32]>>) -> Job {
        let padded = self.states.len();
        let rewards = self.rewards(&request.reward);
        let mut values = match request.warm_start {
            Some(id) => self.tables[&id].values.clone(),
            None => rewards.iter().map(|&r| cold_start(request, r)).collect(),
        };
        values.resize(padded, values.last().copied().unwrap_or(0.0));
        let dense = self.model.layout().num_states() as usize;
        let mut u = vec![0.0f32; dense];
        split_dense(&mut u, &self.chunk_starts)
            .into_par_iter()
            .enumerate()
            .for_each(|(c, part)| {
                let base = self.chunk_starts[c];
                for p in c * CHUNK..((c + 1) * CHUNK).min(padded) {
                    part[self.states[p] as usize - base] = rewards[p] + GAMMA * values[p];
                }
            });
        Job {
            request: request.clone(),
            psi,
            rewards,
            values,
            greedy: vec![0; padded],
            own: vec![0; padded],
            u,
            u_next: vec![0.0; dense],
            stats: SolveStats::START,
            joint_actions: 0,
        }
    }

    /// Runs one solve on: plain sweeps, evaluations between, to its end
    /// (true), or to the first cycle that ends past `until` (false). Every
    /// call runs one cycle at least, and a paused solve goes on exactly as
    /// it would have, so its table does not depend on where it paused.
    fn solve_job(&self, job: &mut Job, until: Option<Instant>) -> bool {
        let evaluations = evaluations_between_sweeps(&job.request);
        loop {
            job.stats.residual = self.sweep(job, Sweep::Plain);
            job.stats.sweeps += 1;
            if finished(&job.request, &job.stats) {
                return true;
            }
            for _ in 0..evaluations {
                self.sweep(job, Sweep::Evaluation);
                job.stats.evaluations += 1;
            }
            if until.is_some_and(|t| Instant::now() >= t) {
                return false;
            }
        }
    }

    /// One Jacobi sweep of `job`: new values from `u`, and the `U` of the
    /// new values into `u_next`, chunk by chunk. Returns `max|ΔV|`.
    fn sweep(&self, job: &mut Job, kind: Sweep) -> f32 {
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
    fn policy_pass(&self, job: &mut Job) -> Vec<f32> {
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

    /// Runs a group that fits in memory, each job new or resumed (`resumed`,
    /// in the group's order), until `until`; returns how each one ended.
    fn solve_group(
        &self,
        group: &[(TableId, &SolveRequest)],
        resumed: Vec<Option<Job>>,
        until: Option<Instant>,
    ) -> Vec<Outcome> {
        let n = self.model.valid().len();
        self.pool.install(|| {
            // The distinct opponent models of the new jobs, each mixed once.
            let mut opponents: Vec<&Opponent> = Vec::new();
            for ((_, r), job) in group.iter().zip(&resumed) {
                if job.is_none() && !opponents.contains(&&r.opponent) {
                    opponents.push(&r.opponent);
                }
            }
            let mixtures: Vec<Option<Arc<[f32]>>> = opponents.iter().map(|o| self.mixture(o)).collect();
            let jobs: Vec<Job> = group
                .iter()
                .zip(resumed)
                .map(|((_, r), job)| {
                    job.unwrap_or_else(|| {
                        let k = opponents.iter().position(|o| **o == r.opponent).expect("listed");
                        self.job(r, mixtures[k].clone())
                    })
                })
                .collect();
            jobs.into_par_iter()
                .map(|mut job| {
                    if !self.solve_job(&mut job, until) {
                        return Outcome::Paused(Box::new(job));
                    }
                    let policy = self.policy_pass(&mut job);
                    let mut values = std::mem::take(&mut job.values);
                    values.truncate(n);
                    Outcome::Done(Table { values, policy }, job.stats, job.joint_actions)
                })
                .collect()
        })
    }
}

/// How a job of a group ended.
enum Outcome {
    /// Solved: its table, its stats and the joint actions it backed up.
    Done(Table, SolveStats, u64),
    /// Stopped at the deadline, to go on later.
    Paused(Box<Job>),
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
fn split_dense<'a>(mut u: &'a mut [f32], starts: &[usize]) -> Vec<&'a mut [f32]> {
    let mut parts = Vec::with_capacity(starts.len());
    for w in starts.windows(2) {
        let (head, tail) = u.split_at_mut(w[1] - w[0]);
        parts.push(head);
        u = tail;
    }
    parts.push(u);
    parts
}

/// `Σ_h w_h ψ_h(·|s)` at valid position `pos`, summed in the mixture's order.
fn mix_at(tables: &[(f32, &Table)], pos: usize) -> [f32; 5] {
    mix(tables.iter().map(|(w, t)| (*w, &t.policy[pos * 5..pos * 5 + 5])))
}

/// The memory this machine has available now (Linux's `MemAvailable`), if known.
pub fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib << 10)
}

/// Checks a request against a layout's model and the tables a backend holds
/// (public for the fuzz targets in `fuzz/`).
pub fn check_request(r: &SolveRequest, model: &Model, held: impl Fn(TableId) -> bool) -> Result<(), SolveError> {
    let bad = |m: String| Err(SolveError::Invalid(m));
    if r.robot > 1 {
        return bad(format!("robot {} is not 0 or 1", r.robot));
    }
    if !(r.tol >= 0.0 && r.tol.is_finite() && (1..=crate::backend::MAX_SWEEPS).contains(&r.max_sweeps)) {
        return bad(format!(
            "tolerance {} and sweep cap {} must be >= 0 and in 1..={}",
            r.tol,
            r.max_sweeps,
            crate::backend::MAX_SWEEPS
        ));
    }
    if r.reward.iter().chain([&r.move_cost]).any(|c| !c.is_finite()) {
        return bad("reward coefficients must be finite".into());
    }
    let known = |id: TableId| {
        if held(id) {
            Ok(())
        } else {
            Err(SolveError::UnknownTable(id.0))
        }
    };
    if let Opponent::Mixture(parts) = &r.opponent {
        if parts.is_empty() || parts.iter().any(|(w, _)| !(*w >= 0.0 && w.is_finite())) {
            return bad("mixture weights must be finite, non-negative, and at least one".into());
        }
        for (_, id) in parts {
            known(*id)?;
        }
    }
    if let Some(id) = r.warm_start {
        known(id)?;
    }
    if let Some(s) = r.query_states.iter().find(|&&s| model.position(s).is_none()) {
        return bad(format!("query state {s} is not a valid state of the layout"));
    }
    Ok(())
}

impl Backend for CpuBackend {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn describe(&self) -> String {
        format!("cpu ({} threads)", self.threads())
    }

    fn solve_until(
        &mut self,
        batch: &[(TableId, &SolveRequest)],
        until: Option<Instant>,
    ) -> Result<Vec<Option<SolveStats>>, SolveError> {
        for (id, r) in batch {
            if !self.paused.contains_key(id) {
                check_request(r, &self.model, |id| self.tables.contains_key(&id))?;
            }
        }
        let mut stats = Vec::with_capacity(batch.len());
        let mut start = 0;
        while start < batch.len() {
            let end = match self.group(&batch[start..]) {
                Ok(len) => start + len,
                Err(e) => {
                    // A batch fails whole: drop the tables and paused solves it made.
                    for (done, _) in &batch[..start] {
                        self.remove(*done);
                    }
                    return Err(e);
                }
            };
            let group = &batch[start..end];
            let resumed = group.iter().map(|(id, _)| self.paused.remove(id)).collect();
            for ((id, _), outcome) in group.iter().zip(self.solve_group(group, resumed, until)) {
                match outcome {
                    Outcome::Done(table, s, joint) => {
                        self.tables.insert(*id, table);
                        self.joint_actions += joint;
                        stats.push(Some(s));
                    }
                    Outcome::Paused(mut job) => {
                        self.joint_actions += std::mem::take(&mut job.joint_actions);
                        self.paused.insert(*id, *job);
                        stats.push(None);
                    }
                }
            }
            start = end;
        }
        Ok(stats)
    }

    fn query(
        &self,
        id: TableId,
        request: &SolveRequest,
        states: &[u32],
    ) -> Result<(Vec<[f32; 5]>, Vec<[f32; 5]>), SolveError> {
        let table = self.table(id)?;
        let mut qs = Vec::with_capacity(states.len());
        let mut policies = Vec::with_capacity(states.len());
        for (&s, pos) in states.iter().zip(self.model.positions(states)?) {
            let psi = match &request.opponent {
                Opponent::Uniform => UNIFORM,
                Opponent::Mixture(parts) => {
                    let tables = parts
                        .iter()
                        .map(|(w, t)| Ok((*w, self.table(*t)?)))
                        .collect::<Result<Vec<_>, SolveError>>()?;
                    mix_at(&tables, pos)
                }
            };
            let value = |s2: u32| table.values[self.model.position(s2).expect("successors are valid")];
            qs.push(self.model.q_at(s, request, &psi, value));
            policies.push(table.policy[pos * 5..pos * 5 + 5].try_into().expect("five actions"));
        }
        Ok((qs, policies))
    }

    fn read_table(&self, id: TableId) -> Result<(Vec<f32>, Vec<f32>), SolveError> {
        let t = self.table(id)?;
        Ok((t.values.clone(), t.policy.clone()))
    }

    fn table_bytes(&self, id: TableId) -> Option<usize> {
        self.tables.get(&id).map(|t| (t.values.len() + t.policy.len()) * 4)
    }

    fn remove(&mut self, id: TableId) {
        self.tables.remove(&id);
        self.paused.remove(&id);
    }

    fn backups(&self) -> u64 {
        self.joint_actions / 25
    }

    fn model(&self) -> &Model {
        &self.model
    }
}
