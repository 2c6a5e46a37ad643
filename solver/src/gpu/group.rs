//! A group of solves on the device together: each solve's buffers
//! ([`Scratch`]) within the memory limit, then submissions that each carry a
//! few sweeps of every solve still running, the residuals read back between
//! them, and the policy of each finished solve. wgpu's validation errors come
//! back as the group's error.

use std::time::Instant;

use rayon::prelude::*;

use super::backend::{GpuTable, WgpuBackend, gpu_error};
use super::kernels::Params;
use crate::backend::{
    GroupBackend, Held, Outcome, SolveError, SolveStats, cold_start, evaluations_between_sweeps, mib, over_memory_limit,
};
use crate::request::{Opponent, SolveRequest, TableId};

/// Plain sweeps encoded into one submission (each with the evaluation
/// sweeps after it).
const SWEEPS_PER_SUBMISSION: u32 = 4;

/// Scratch bytes one group of solves may hold at once.
const GROUP_BYTES: u64 = 1 << 30;

/// A solve of a group while it runs, or while it waits to go on: its
/// buffers and how far it got.
pub(crate) type Job = (Scratch, SolveStats);

/// One solve's device buffers while it runs; `values` and `policy` become its table.
pub(crate) struct Scratch {
    pub request: SolveRequest,
    pub u: wgpu::Buffer,
    pub values: wgpu::Buffer,
    /// The mixture `ψ̄`, five per state (none for a uniform opponent).
    pub psi: Option<wgpu::Buffer>,
    pub residual: wgpu::Buffer,
    rewards: wgpu::Buffer,
    /// The greedy action of the last plain sweep, per state.
    pub actions: wgpu::Buffer,
    policy: wgpu::Buffer,
}

impl Scratch {
    /// What every dispatch of this solve is told.
    fn params(&self) -> Params {
        Params {
            count: 0,
            robot: u32::from(self.request.robot),
            move_cost: self.request.move_cost,
            uniform: self.psi.is_none(),
            slot: 0,
            check: 0,
            tol: self.request.tol,
            weight: 0.0,
            u_base: 0,
        }
    }
}

impl WgpuBackend {
    /// `R̂` of `request`'s reward at every valid state, as the CPU backend
    /// computes it, and the values a cold solve starts from.
    fn rewards(&self, request: &SolveRequest) -> (wgpu::Buffer, wgpu::Buffer) {
        let r: Vec<f32> = self
            .model
            .valid()
            .par_iter()
            .map(|&s| self.model.state_reward(&request.reward, s))
            .collect();
        let start: Vec<f32> = r.iter().map(|&r| cold_start(request, r)).collect();
        (
            self.gpu.storage("rewards", bytemuck::cast_slice(&r)),
            self.gpu.storage("values", bytemuck::cast_slice(&start)),
        )
    }

    /// Device bytes a solve of `request` allocates: its scratch and its table.
    pub(super) fn bytes_needed(&self, request: &SolveRequest) -> u64 {
        let n = self.model.valid().len() as u64;
        let dense = u64::from(self.model.layout().num_states());
        let psi = if request.opponent == Opponent::Uniform {
            0
        } else {
            5 * n
        };
        // U, values, rewards, actions, policy, and the mixture.
        4 * (dense + n + n + n + 5 * n + psi)
    }

    /// Refuses a request that would take the backend past its memory limit,
    /// beside `pending` bytes of other solves' scratch.
    fn check_memory(&self, request: &SolveRequest, pending: u64) -> Result<(), SolveError> {
        let Some(limit) = self.memory_limit else {
            return Ok(());
        };
        let (need, held) = (self.bytes_needed(request), self.memory_in_use() + pending);
        if held + need > limit {
            return Err(over_memory_limit(
                need,
                held,
                self.held.tables.len(),
                limit,
                "device",
                "--gpu-memory-mib",
            ));
        }
        Ok(())
    }

    /// The buffers of one solve, allocated where the adapter's own
    /// out-of-memory error comes back as an error instead of a panic.
    fn scratch(&self, request: &SolveRequest, pending: u64) -> Result<Scratch, SolveError> {
        self.check_memory(request, pending)?;
        let n = self.model.valid().len();
        let scope = self.gpu.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let (rewards, values) = self.rewards(request);
        let scratch = Scratch {
            request: request.clone(),
            u: self.buffer("u", self.model.layout().num_states() as usize),
            values,
            psi: (request.opponent != Opponent::Uniform).then(|| self.buffer("psi", n * 5)),
            residual: self.buffer("residual", SWEEPS_PER_SUBMISSION as usize),
            rewards,
            actions: self.buffer("actions", n),
            policy: self.buffer("policy", n * 5),
        };
        match pollster::block_on(scope.pop()) {
            None => Ok(scratch),
            Some(e) => Err(SolveError::OutOfMemory(format!(
                "the adapter cannot allocate the {} MiB a solve needs ({} MiB held by {} tables): {}",
                mib(self.bytes_needed(request)),
                mib(self.memory_in_use()),
                self.held.tables.len(),
                e.to_string().replace('\n', " ")
            ))),
        }
    }

    /// Runs a group of independent solves together, each new or resumed
    /// (`resumed`, in the group's order), until `until`: every submission
    /// carries a few sweeps of each solve still running, so the device has
    /// many solves' work at once. Pauses only between submissions, so a
    /// paused solve goes on exactly as it would have. Returns each one's
    /// table and stats, or its scratch and stats to go on with.
    fn run_group(
        &mut self,
        group: &[(TableId, &SolveRequest)],
        resumed: Vec<Option<Job>>,
        until: Option<Instant>,
    ) -> Result<Vec<Outcome<GpuTable, Job>>, SolveError> {
        let (mut jobs, fresh) = self.start_jobs(group, resumed)?;
        self.submit_starts(&jobs, &fresh)?;
        // Plain sweeps each running solve takes in the next submission (0: finished).
        let mut batches: Vec<u32> = jobs
            .iter()
            .map(|(s, stats)| SWEEPS_PER_SUBMISSION.min(s.request.max_sweeps - stats.sweeps))
            .collect();
        while batches.iter().any(|&b| b > 0) {
            self.submit_sweeps(&jobs, &batches);
            self.read_residuals(&mut jobs, &mut batches)?;
            if until.is_some_and(|t| Instant::now() >= t) {
                break;
            }
        }
        self.submit_policies(&jobs, &batches);
        Ok(jobs
            .into_iter()
            .zip(batches)
            .map(|((s, stats), batch)| match batch {
                0 => Outcome::Done(
                    GpuTable {
                        values: s.values,
                        policy: s.policy,
                    },
                    stats,
                ),
                _ => Outcome::Paused((s, stats)),
            })
            .collect())
    }

    /// The group's solves: each resumed one as it was, each new one with
    /// buffers of its own; and which of them are new.
    fn start_jobs(
        &self,
        group: &[(TableId, &SolveRequest)],
        resumed: Vec<Option<Job>>,
    ) -> Result<(Vec<Job>, Vec<bool>), SolveError> {
        let mut jobs: Vec<Job> = Vec::with_capacity(group.len());
        let mut pending = 0;
        let mut fresh = Vec::with_capacity(group.len());
        for ((_, request), resumed) in group.iter().zip(resumed) {
            fresh.push(resumed.is_none());
            jobs.push(match resumed {
                Some(job) => job,
                None => {
                    let s = self.scratch(request, pending)?;
                    pending += self.bytes_needed(request);
                    (s, SolveStats::START)
                }
            });
        }
        Ok((jobs, fresh))
    }

    /// Submits what each new solve starts from: its warm start's values, and
    /// `ψ̄`, mixed on the device in the request's order.
    fn submit_starts(&self, jobs: &[Job], fresh: &[bool]) -> Result<(), SolveError> {
        let n = self.model.valid().len();
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        for ((s, _), _) in jobs.iter().zip(fresh).filter(|(_, fresh)| **fresh) {
            if let Some(id) = s.request.warm_start {
                encoder.copy_buffer_to_buffer(&self.table(id)?.values, 0, &s.values, 0, n as u64 * 4);
            }
            if let Opponent::Mixture(parts) = &s.request.opponent {
                for (w, id) in parts {
                    let p = Params {
                        weight: *w,
                        ..s.params()
                    };
                    self.each_slice(&mut encoder, &self.kernels.mix, p, s, (&self.table(*id)?.policy, 5), 5);
                }
            }
        }
        self.submit(encoder);
        Ok(())
    }

    /// Submits the next sweeps of every running solve, `batches` plain
    /// sweeps each (0: none), every plain sweep with its evaluations after
    /// it, into residual slots zeroed first.
    fn submit_sweeps(&self, jobs: &[Job], batches: &[u32]) {
        let zeros = vec![0u8; SWEEPS_PER_SUBMISSION as usize * 4];
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        for ((s, _), &batch) in jobs.iter().zip(batches) {
            if batch > 0 {
                self.gpu.queue.write_buffer(&s.residual, 0, &zeros);
            }
        }
        for slot in 0..SWEEPS_PER_SUBMISSION {
            for ((s, stats), &batch) in jobs.iter().zip(batches) {
                if slot >= batch {
                    continue;
                }
                // The plain sweep, skipped if the one before converged ...
                let p = Params {
                    slot,
                    check: slot,
                    ..s.params()
                };
                self.each_slice(&mut encoder, &self.kernels.fill_u, p, s, (&s.rewards, 1), 1);
                self.each_slice(&mut encoder, &self.kernels.sweep, p, s, (&s.rewards, 1), 1);
                // ... then the evaluations, unless it converged or was the last.
                if stats.sweeps + slot + 1 < s.request.max_sweeps {
                    let p = Params { check: slot + 1, ..p };
                    for _ in 0..evaluations_between_sweeps(&s.request) {
                        self.each_slice(&mut encoder, &self.kernels.fill_u, p, s, (&s.rewards, 1), 1);
                        self.each_slice(&mut encoder, &self.kernels.evaluate, p, s, (&s.rewards, 1), 1);
                    }
                }
            }
        }
        self.submit(encoder);
    }

    /// Reads back the residuals of the submission just made: each running
    /// solve's stats, and its plain sweeps in the next submission (0 once it
    /// has converged or reached its cap).
    fn read_residuals(&mut self, jobs: &mut [Job], batches: &mut [u32]) -> Result<(), SolveError> {
        let n = self.model.valid().len();
        for ((s, stats), batch) in jobs.iter_mut().zip(batches) {
            if *batch == 0 {
                continue;
            }
            let bytes = self.gpu.read(&s.residual).map_err(gpu_error)?;
            let residuals: &[f32] = bytemuck::cast_slice(&bytes);
            let ran = residuals[..*batch as usize].iter().position(|&r| r < s.request.tol);
            let done = ran.map_or(*batch, |k| k as u32 + 1);
            // Evaluations ran after every plain sweep but a converged or final one.
            let evaluated = (0..done)
                .filter(|&j| Some(j as usize) != ran && stats.sweeps + j + 1 < s.request.max_sweeps)
                .count() as u32;
            let k = evaluations_between_sweeps(&s.request);
            stats.sweeps += done;
            stats.evaluations += evaluated * k;
            stats.residual = residuals[done as usize - 1];
            self.backups += u64::from(done) * n as u64 + u64::from(evaluated * k) * n as u64 / 5;
            *batch = match ran {
                Some(_) => 0,
                None => SWEEPS_PER_SUBMISSION.min(s.request.max_sweeps - stats.sweeps),
            };
        }
        Ok(())
    }

    /// Submits the policy of each finished solve's values (`batches` 0).
    fn submit_policies(&mut self, jobs: &[Job], batches: &[u32]) {
        let n = self.model.valid().len();
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        for ((s, _), _) in jobs.iter().zip(batches).filter(|(_, batch)| **batch == 0) {
            self.each_slice(&mut encoder, &self.kernels.fill_u, s.params(), s, (&s.rewards, 1), 1);
            self.each_slice(&mut encoder, &self.kernels.policy, s.params(), s, (&s.policy, 5), 1);
            self.backups += n as u64;
        }
        self.submit(encoder);
    }
}

impl GroupBackend for WgpuBackend {
    type Table = GpuTable;
    type Paused = Job;

    fn held(&self) -> &Held<GpuTable, Job> {
        &self.held
    }

    fn held_mut(&mut self) -> &mut Held<GpuTable, Job> {
        &mut self.held
    }

    /// As many solves as fit the group's scratch and the device (one at least).
    fn group_len(&self, jobs: &[(TableId, &SolveRequest)]) -> Result<usize, SolveError> {
        let free = self
            .memory_limit
            .map_or(u64::MAX, |l| l.saturating_sub(self.memory_in_use()));
        let cap = GROUP_BYTES.min(free);
        let new_bytes = |(id, r): &(TableId, &SolveRequest)| match self.held.paused.contains_key(id) {
            true => 0,
            false => self.bytes_needed(r),
        };
        let mut end = 1;
        let mut bytes = new_bytes(&jobs[0]);
        while end < jobs.len() && bytes + new_bytes(&jobs[end]) <= cap {
            bytes += new_bytes(&jobs[end]);
            end += 1;
        }
        Ok(end)
    }

    /// [`WgpuBackend::run_group`], with wgpu's validation errors returned as
    /// the group's error rather than raised.
    fn solve_group(
        &mut self,
        group: &[(TableId, &SolveRequest)],
        resumed: Vec<Option<Job>>,
        until: Option<Instant>,
    ) -> Result<Vec<Outcome<GpuTable, Job>>, SolveError> {
        let scope = self.gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let solved = self.run_group(group, resumed, until);
        match pollster::block_on(scope.pop()) {
            Some(e) => Err(SolveError::Unavailable(
                format!("GPU validation failed: {e}").replace('\n', " "),
            )),
            None => solved,
        }
    }
}
