//! The CPU backend: Jacobi value iteration over the valid states, in parallel
//! chunks on a rayon pool. Each state's new value depends only on the previous
//! sweep's values, so the result is bit-identical whatever the thread count.
//! Next states are computed from the state index ([`Model::successors`]); no
//! transition table exists.

use std::collections::HashMap;

use rayon::prelude::*;
use world::Layout;

use crate::backend::{Backend, SolveError, SolveStats};
use crate::bellman::{Model, Successors, UNIFORM, boltzmann, max_q, mix, q_values};
use crate::request::{Opponent, SolveRequest, TableId};
use crate::reward::GAMMA;

/// States per parallel work item: their successors are computed once and
/// shared by every solve of the batch.
const CHUNK: usize = 1024;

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
    /// `position[s]`: where dense state `s` is in the valid list (`u32::MAX` if invalid).
    position: Vec<u32>,
    tables: HashMap<TableId, Table>,
    pool: rayon::ThreadPool,
    backups: u64,
}

/// One solve of a batch while it runs.
struct Job<'a> {
    request: &'a SolveRequest,
    /// Index into the batch's distinct opponent distributions.
    opponent: usize,
    values: Vec<f32>,
    /// `R̂` at every valid state, computed once per solve.
    rewards: Vec<f32>,
    /// `U = R̂ + γ V`, dense (successors are looked up by state index).
    u: Vec<f32>,
    stats: SolveStats,
    done: bool,
}

impl CpuBackend {
    /// A backend for `layout` on `threads` threads (0: one per core).
    pub fn new(layout: &Layout, threads: usize) -> Result<CpuBackend, SolveError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| SolveError::Invalid(format!("cannot start {threads} threads: {e}")))?;
        let model = Model::new(layout);
        let mut position = vec![u32::MAX; layout.num_states() as usize];
        for (i, &s) in model.valid().iter().enumerate() {
            position[s as usize] = i as u32;
        }
        Ok(CpuBackend {
            model,
            position,
            tables: HashMap::new(),
            pool,
            backups: 0,
        })
    }

    /// Threads in the pool.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    fn table(&self, id: TableId) -> Result<&Table, SolveError> {
        self.tables.get(&id).ok_or(SolveError::UnknownTable(id.0))
    }

    /// `ψ̄` at every valid state (five per state), or `None` for uniform.
    fn mixture(&self, opponent: &Opponent) -> Option<Vec<f32>> {
        let Opponent::Mixture(parts) = opponent else {
            return None;
        };
        let tables: Vec<(f32, &Table)> = parts.iter().map(|(w, id)| (*w, &self.tables[id])).collect();
        let n = self.model.valid().len();
        let mut psi = vec![0.0f32; n * 5];
        psi.par_chunks_mut(5)
            .enumerate()
            .for_each(|(pos, out)| out.copy_from_slice(&mix_at(&tables, pos)));
        Some(psi)
    }

    /// `R̂` of `reward` at every valid state.
    fn rewards(&self, reward: &[f32; 6]) -> Vec<f32> {
        self.model
            .valid()
            .par_iter()
            .map(|&s| self.model.state_reward(reward, s))
            .collect()
    }

    /// Fills `u = R̂ + γ V` at every valid dense index.
    fn fill_u(&self, job: &mut Job) {
        let position = &self.position;
        let (rewards, values) = (&job.rewards, &job.values);
        job.u.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
            for (k, slot) in out.iter_mut().enumerate() {
                let pos = position[c * CHUNK + k];
                if pos != u32::MAX {
                    *slot = rewards[pos as usize] + GAMMA * values[pos as usize];
                }
            }
        });
    }
}

/// Checks a request against a layout's model and the tables a backend holds.
pub(crate) fn check_request(r: &SolveRequest, model: &Model, held: impl Fn(TableId) -> bool) -> Result<(), SolveError> {
    let bad = |m: String| Err(SolveError::Invalid(m));
    if r.robot > 1 {
        return bad(format!("robot {} is not 0 or 1", r.robot));
    }
    if !(r.tol >= 0.0 && r.tol.is_finite()) || r.max_sweeps == 0 {
        return bad(format!(
            "tolerance {} and sweep cap {} must be >= 0 and >= 1",
            r.tol, r.max_sweeps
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

/// New values of one chunk of valid states for every active job, job-major.
struct ChunkOut {
    len: usize,
    values: Vec<f32>,
}

impl CpuBackend {
    /// One Jacobi sweep of every active job, chunk by chunk: each chunk's
    /// successors are computed once and serve all jobs.
    fn backup_chunks(&self, jobs: &[&mut Job], psi: &[Option<Vec<f32>>]) -> Vec<ChunkOut> {
        let model = &self.model;
        model
            .valid()
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, states)| {
                let succ: Vec<Successors> = states.iter().map(|&s| model.successors(s)).collect();
                let mut values = Vec::with_capacity(jobs.len() * states.len());
                for job in jobs {
                    let (u, psi) = (&job.u, &psi[job.opponent]);
                    for (k, sc) in succ.iter().enumerate() {
                        let p = psi_at(psi, c * CHUNK + k);
                        let q = q_values(sc, job.request.robot, |s| u[s as usize], &p, job.request.move_cost);
                        values.push(max_q(&q));
                    }
                }
                ChunkOut {
                    len: states.len(),
                    values,
                }
            })
            .collect()
    }

    /// The Boltzmann policy of a job's current `U`, five per valid state.
    fn policy_pass(&self, job: &Job, psi: &Option<Vec<f32>>) -> Vec<f32> {
        let model = &self.model;
        let mut policy = vec![0f32; model.valid().len() * 5];
        policy.par_chunks_mut(CHUNK * 5).enumerate().for_each(|(c, out)| {
            for (k, slot) in out.chunks_mut(5).enumerate() {
                let pos = c * CHUNK + k;
                let succ = model.successors(model.valid()[pos]);
                let p = psi_at(psi, pos);
                let q = q_values(
                    &succ,
                    job.request.robot,
                    |s| job.u[s as usize],
                    &p,
                    job.request.move_cost,
                );
                slot.copy_from_slice(&boltzmann(&q));
            }
        });
        policy
    }
}

/// `Σ_h w_h ψ_h(·|s)` at valid position `pos`, summed in the mixture's order.
fn mix_at(tables: &[(f32, &Table)], pos: usize) -> [f32; 5] {
    mix(tables.iter().map(|(w, t)| (*w, &t.policy[pos * 5..pos * 5 + 5])))
}

/// `ψ̄` at valid position `pos`.
fn psi_at(psi: &Option<Vec<f32>>, pos: usize) -> [f32; 5] {
    match psi {
        None => UNIFORM,
        Some(t) => t[pos * 5..pos * 5 + 5].try_into().expect("five actions"),
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn describe(&self) -> String {
        format!("cpu ({} threads)", self.threads())
    }

    fn solve_batch(&mut self, batch: &[(TableId, &SolveRequest)]) -> Result<Vec<SolveStats>, SolveError> {
        for (_, r) in batch {
            check_request(r, &self.model, |id| self.tables.contains_key(&id))?;
        }
        let n = self.model.valid().len();
        let dense = self.model.layout().num_states() as usize;
        // The batch's distinct opponent models, each mixed once.
        let mut opponents: Vec<&Opponent> = Vec::new();
        let mut jobs: Vec<Job> = batch
            .iter()
            .map(|(_, r)| {
                let opponent = opponents.iter().position(|o| **o == r.opponent).unwrap_or_else(|| {
                    opponents.push(&r.opponent);
                    opponents.len() - 1
                });
                let values = match r.warm_start {
                    Some(id) => self.tables[&id].values.clone(),
                    None => vec![0.0; n],
                };
                Job {
                    request: r,
                    opponent,
                    values,
                    rewards: Vec::new(),
                    u: vec![0.0; dense],
                    stats: SolveStats {
                        sweeps: 0,
                        residual: f32::INFINITY,
                    },
                    done: false,
                }
            })
            .collect();
        let this = &*self;
        let result = this.pool.install(|| {
            let psi: Vec<Option<Vec<f32>>> = opponents.iter().map(|o| this.mixture(o)).collect();
            for job in jobs.iter_mut() {
                job.rewards = this.rewards(&job.request.reward);
            }
            let mut backups = 0u64;
            while jobs.iter().any(|j| !j.done) {
                let mut active: Vec<&mut Job> = jobs.iter_mut().filter(|j| !j.done).collect();
                for job in active.iter_mut() {
                    this.fill_u(job);
                }
                let chunks = this.backup_chunks(&active, &psi);
                for (j, job) in active.iter_mut().enumerate() {
                    let mut residual = 0.0f32;
                    for (c, out) in chunks.iter().enumerate() {
                        let new = &out.values[j * out.len..(j + 1) * out.len];
                        let old = &mut job.values[c * CHUNK..c * CHUNK + out.len];
                        for (v, &x) in old.iter_mut().zip(new) {
                            residual = residual.max((x - *v).abs());
                            *v = x;
                        }
                    }
                    job.stats.sweeps += 1;
                    job.stats.residual = residual;
                    job.done = residual < job.request.tol || job.stats.sweeps >= job.request.max_sweeps;
                }
                backups += (n * active.len()) as u64;
            }
            // The policy of the final values: one more backup pass per job.
            let mut policies = Vec::with_capacity(jobs.len());
            for job in jobs.iter_mut() {
                this.fill_u(job);
                policies.push(this.policy_pass(job, &psi[job.opponent]));
                backups += n as u64;
            }
            (policies, backups)
        });
        let (policies, backups) = result;
        self.backups += backups;
        let mut stats = Vec::with_capacity(jobs.len());
        for ((job, policy), (id, _)) in jobs.into_iter().zip(policies).zip(batch) {
            stats.push(job.stats);
            self.tables.insert(
                *id,
                Table {
                    values: job.values,
                    policy,
                },
            );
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
            let value = |s2: u32| table.values[self.position[s2 as usize] as usize];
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
    }

    fn backups(&self) -> u64 {
        self.backups
    }

    fn model(&self) -> &Model {
        &self.model
    }
}
