//! One CPU solve from start to end: its buffers (the opponent's mixture, the
//! rewards, the starting values and `U`), the schedule of its sweeps, and a
//! group of solves run side by side on the pool.

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use super::kernel::{Sweep, split_dense};
use super::{CHUNK, CpuBackend, Job, Table, mix_at};
use crate::backend::{Outcome, SolveStats, cold_start, evaluations_between_sweeps, finished};
use crate::request::{Opponent, SolveRequest, TableId};
use crate::reward::GAMMA;

impl CpuBackend {
    /// `ψ̄` at every state by action then state, or `None` for uniform.
    fn mixture(&self, opponent: &Opponent) -> Option<Arc<[f32]>> {
        let Opponent::Mixture(parts) = opponent else {
            return None;
        };
        let tables: Vec<(f32, &Table)> = parts.iter().map(|(w, id)| (*w, &self.held.tables[id])).collect();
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
            Some(id) => self.held.tables[&id].values.clone(),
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

    /// Runs a group that fits in memory, each job new or resumed (`resumed`,
    /// in the group's order), until `until`; returns how each one ended, and
    /// the joint actions it backed up in this call.
    pub(super) fn run_group(
        &self,
        group: &[(TableId, &SolveRequest)],
        resumed: Vec<Option<Job>>,
        until: Option<Instant>,
    ) -> Vec<(Outcome<Table, Job>, u64)> {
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
                        let joint = std::mem::take(&mut job.joint_actions);
                        return (Outcome::Paused(job), joint);
                    }
                    let policy = self.policy_pass(&mut job);
                    let mut values = std::mem::take(&mut job.values);
                    values.truncate(n);
                    (Outcome::Done(Table { values, policy }, job.stats), job.joint_actions)
                })
                .collect()
        })
    }
}
