//! The wgpu backend: the CPU backend's value iteration in `vi.wgsl`, tables in
//! device buffers. Only what a request needs comes back to the host: the
//! residual of each sweep, and the policy and successor values at the query
//! states (their Q is computed on the host, by the CPU backend's code).
//!
//! A table may be larger than one binding (the paper world's dense U is
//! 400 MB; lavapipe binds 128 MiB): every kernel then runs slice by slice
//! ([`Slice`]), each binding a range of each buffer.

use std::collections::HashMap;
use std::time::Instant;

use rayon::prelude::*;
use wgpu::util::DeviceExt;
use world::Layout;

use super::{DYNAMICS_WGSL, Gpu, GpuError, dispatch_size, neighbour_table};
use crate::backend::{Backend, SolveError, SolveStats, cold_start, evaluations_between_sweeps, mib, over_memory_limit};
use crate::bellman::{Model, UNIFORM, mix};
use crate::request::{Opponent, SolveRequest, TableId};
use crate::reward::{BETA, GAMMA};
use crate::select::DeviceBudget;

const VI_WGSL: &str = include_str!("vi.wgsl");

/// Plain sweeps encoded into one submission (each with the evaluation
/// sweeps after it).
const SWEEPS_PER_SUBMISSION: u32 = 4;

/// A table on the device.
struct GpuTable {
    values: wgpu::Buffer,
    policy: wgpu::Buffer,
}

/// The kernels of `vi.wgsl`.
struct Kernels {
    layout: wgpu::BindGroupLayout,
    fill_u: wgpu::ComputePipeline,
    sweep: wgpu::ComputePipeline,
    evaluate: wgpu::ComputePipeline,
    mix: wgpu::ComputePipeline,
    policy: wgpu::ComputePipeline,
}

/// A run of valid positions whose every binding fits the binding limit: the
/// tables indexed by position are bound from `start`, and the dense `U` from
/// `u_base`, low enough to hold every successor of the run's states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Slice {
    start: u32,
    len: u32,
    u_base: u32,
    u_len: u32,
}

/// Value iteration on a wgpu adapter.
pub struct WgpuBackend {
    gpu: Gpu,
    model: Model,
    kernels: Kernels,
    neighbours: wgpu::Buffer,
    valid: wgpu::Buffer,
    /// Bound in place of the mixture when the opponent is uniform.
    no_mixture: wgpu::Buffer,
    slices: Vec<Slice>,
    memory_limit: Option<u64>,
    tables: HashMap<TableId, GpuTable>,
    /// Solves stopped at a round's deadline, with their buffers and how far
    /// they got, to go on when asked again.
    paused: HashMap<TableId, (Scratch, SolveStats)>,
    backups: u64,
}

/// One binding: a range of a buffer, in bytes.
#[derive(Clone, Copy)]
struct Range<'a> {
    buffer: &'a wgpu::Buffer,
    offset: u64,
    size: u64,
}

impl<'a> Range<'a> {
    fn whole(buffer: &'a wgpu::Buffer) -> Range<'a> {
        Range {
            buffer,
            offset: 0,
            size: buffer.size(),
        }
    }

    /// Elements `start .. start + len` of `width` floats each.
    fn rows(buffer: &'a wgpu::Buffer, start: u32, len: u32, width: u64) -> Range<'a> {
        Range {
            buffer,
            offset: u64::from(start) * width * 4,
            size: u64::from(len.max(1)) * width * 4,
        }
    }
}

/// What one dispatch is told.
#[derive(Clone, Copy)]
struct Params {
    count: u32,
    robot: u32,
    move_cost: f32,
    uniform: bool,
    /// The residual slot a plain sweep writes.
    slot: u32,
    /// 1 + the residual slot whose convergence skips the dispatch (0: none).
    check: u32,
    tol: f32,
    weight: f32,
    u_base: u32,
}

fn gpu_error(e: GpuError) -> SolveError {
    SolveError::Unavailable(e.to_string())
}

impl WgpuBackend {
    /// A backend for `layout` on an opened adapter, within `budget`. Refuses a
    /// layout whose tables would not fit the adapter's largest buffer.
    pub fn new(layout: &Layout, gpu: Gpu, budget: DeviceBudget) -> Result<WgpuBackend, SolveError> {
        let model = Model::new(layout);
        let limits = gpu.limits();
        let dense = u64::from(layout.num_states()) * 4;
        let rows = model.valid().len() as u64 * 20;
        if dense.max(rows) > limits.max_buffer_size {
            return Err(SolveError::Invalid(format!(
                "a {}x{} world needs {} MiB buffers; this adapter allows at most {} MiB",
                layout.width(),
                layout.height(),
                mib(dense.max(rows)),
                mib(limits.max_buffer_size)
            )));
        }
        let binding = budget
            .binding_bytes
            .unwrap_or(u64::MAX)
            .min(limits.max_storage_buffer_binding_size);
        let align = u64::from(limits.min_storage_buffer_offset_alignment);
        let neighbour_cells = neighbour_table(layout);
        let slices = slices(&model, &neighbour_cells, binding, align).map_err(SolveError::Invalid)?;
        let kernels = gpu.checked(|| Kernels::new(&gpu)).map_err(gpu_error)?;
        let neighbours = gpu.storage("neighbours", bytemuck::cast_slice(&neighbour_cells));
        let valid = gpu.storage("valid", bytemuck::cast_slice(model.valid()));
        let no_mixture = gpu.storage("no mixture", &[0; 20]);
        Ok(WgpuBackend {
            gpu,
            model,
            kernels,
            neighbours,
            valid,
            no_mixture,
            slices,
            memory_limit: budget.memory_bytes,
            tables: HashMap::new(),
            paused: HashMap::new(),
            backups: 0,
        })
    }

    /// How many slices each kernel runs in (1 when every table fits a binding).
    pub fn slices(&self) -> usize {
        self.slices.len()
    }

    /// Bytes of device memory held: the layout's buffers, every table and
    /// every paused solve.
    pub fn memory_in_use(&self) -> u64 {
        let tables: u64 = self.tables.values().map(|t| t.values.size() + t.policy.size()).sum();
        let paused: u64 = self.paused.values().map(|(s, _)| self.bytes_needed(&s.request)).sum();
        self.neighbours.size() + self.valid.size() + tables + paused
    }

    /// A zeroed device buffer of `floats` floats.
    fn buffer(&self, label: &str, floats: usize) -> wgpu::Buffer {
        self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: floats.max(1) as u64 * 4,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    fn table(&self, id: TableId) -> Result<&GpuTable, SolveError> {
        self.tables.get(&id).ok_or(SolveError::UnknownTable(id.0))
    }

    /// Encodes one dispatch of `pipeline` over `threads` threads, binding
    /// `valid, u, values, psi, residual, out, actions` (bindings 2..8).
    fn dispatch(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::ComputePipeline,
        p: Params,
        ranges: [Range; 7],
        threads: u32,
    ) {
        let (x, y, row) = dispatch_size(threads, self.gpu.limits().max_compute_workgroups_per_dimension);
        let words: [u32; 16] = [
            self.model.layout().cells() as u32,
            p.count,
            row,
            p.robot,
            p.move_cost.to_bits(),
            GAMMA.to_bits(),
            u32::from(p.uniform),
            p.slot,
            p.tol.to_bits(),
            p.weight.to_bits(),
            BETA.to_bits(),
            0, // opaque_zero
            p.u_base,
            p.check,
            0,
            0,
        ];
        let params = self.gpu.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let all = [Range::whole(&params), Range::whole(&self.neighbours)];
        let entries: Vec<wgpu::BindGroupEntry> = all
            .iter()
            .chain(&ranges)
            .enumerate()
            .map(|(i, r)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: r.buffer,
                    offset: r.offset,
                    size: wgpu::BufferSize::new(r.size),
                }),
            })
            .collect();
        let group = self.gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &self.kernels.layout,
            entries: &entries,
        });
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &group, &[]);
        pass.dispatch_workgroups(x, y, 1);
    }

    /// Encodes `pipeline` over every slice, one thread per state (`per_state`
    /// threads per state for the five-per-state `mix`).
    fn each_slice(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::ComputePipeline,
        p: Params,
        s: &Scratch,
        out: (&wgpu::Buffer, u64),
        per_state: u32,
    ) {
        for slice in &self.slices {
            let (start, len) = (slice.start, slice.len);
            let ranges = [
                Range::rows(&self.valid, start, len, 1),
                Range::rows(&s.u, slice.u_base, slice.u_len, 1),
                Range::rows(&s.values, start, len, 1),
                match &s.psi {
                    Some(psi) => Range::rows(psi, start, len, 5),
                    None => Range::whole(&self.no_mixture),
                },
                Range::whole(&s.residual),
                Range::rows(out.0, start, len, out.1),
                Range::rows(&s.actions, start, len, 1),
            ];
            let p = Params {
                count: len,
                u_base: slice.u_base,
                ..p
            };
            self.dispatch(encoder, pipeline, p, ranges, len * per_state);
        }
    }

    fn submit(&self, encoder: wgpu::CommandEncoder) {
        self.gpu.queue.submit([encoder.finish()]);
    }

    /// `R̂` of `reward` at every valid state, as the CPU backend computes it.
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

    /// Rows `positions` of a `width`-per-state buffer, read back.
    fn rows(&self, buffer: &wgpu::Buffer, positions: &[usize], width: usize) -> Result<Vec<f32>, SolveError> {
        let staging = self.buffer("rows", positions.len() * width);
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        let bytes = width as u64 * 4;
        for (k, &pos) in positions.iter().enumerate() {
            encoder.copy_buffer_to_buffer(buffer, pos as u64 * bytes, &staging, k as u64 * bytes, bytes);
        }
        self.submit(encoder);
        let read = self.gpu.read(&staging).map_err(gpu_error)?;
        let floats: &[f32] = bytemuck::cast_slice(&read);
        Ok(floats[..positions.len() * width].to_vec())
    }

    /// Device bytes a solve of `request` allocates: its scratch and its table.
    fn bytes_needed(&self, request: &SolveRequest) -> u64 {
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
                self.tables.len(),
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
                self.tables.len(),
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
    fn solve_group(
        &mut self,
        requests: &[&SolveRequest],
        resumed: Vec<Option<(Scratch, SolveStats)>>,
        until: Option<Instant>,
    ) -> Result<Vec<GroupOutcome>, SolveError> {
        let n = self.model.valid().len();
        let mut jobs: Vec<(Scratch, SolveStats)> = Vec::with_capacity(requests.len());
        let mut pending = 0;
        let mut fresh = Vec::with_capacity(requests.len());
        for (request, resumed) in requests.iter().zip(resumed) {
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
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        for ((s, _), _) in jobs.iter().zip(&fresh).filter(|(_, fresh)| **fresh) {
            if let Some(id) = s.request.warm_start {
                encoder.copy_buffer_to_buffer(&self.table(id)?.values, 0, &s.values, 0, n as u64 * 4);
            }
            // ψ̄, mixed on the device in the request's order.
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
        let zeros = vec![0u8; SWEEPS_PER_SUBMISSION as usize * 4];
        // Plain sweeps each running solve takes in the next submission (0: finished).
        let mut batches: Vec<u32> = jobs
            .iter()
            .map(|(s, stats)| SWEEPS_PER_SUBMISSION.min(s.request.max_sweeps - stats.sweeps))
            .collect();
        while batches.iter().any(|&b| b > 0) {
            let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
            for ((s, _), &batch) in jobs.iter().zip(&batches) {
                if batch > 0 {
                    self.gpu.queue.write_buffer(&s.residual, 0, &zeros);
                }
            }
            for slot in 0..SWEEPS_PER_SUBMISSION {
                for ((s, stats), &batch) in jobs.iter().zip(&batches) {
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
            for ((s, stats), batch) in jobs.iter_mut().zip(&mut batches) {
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
            if until.is_some_and(|t| Instant::now() >= t) {
                break;
            }
        }
        // The policy of each finished solve's values.
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        for ((s, _), _) in jobs.iter().zip(&batches).filter(|(_, batch)| **batch == 0) {
            self.each_slice(&mut encoder, &self.kernels.fill_u, s.params(), s, (&s.rewards, 1), 1);
            self.each_slice(&mut encoder, &self.kernels.policy, s.params(), s, (&s.policy, 5), 1);
            self.backups += n as u64;
        }
        self.submit(encoder);
        Ok(jobs
            .into_iter()
            .zip(batches)
            .map(|((s, stats), batch)| match batch {
                0 => GroupOutcome::Done(
                    GpuTable {
                        values: s.values,
                        policy: s.policy,
                    },
                    stats,
                ),
                _ => GroupOutcome::Paused(Box::new((s, stats))),
            })
            .collect())
    }
}

/// How a solve of a group ended.
enum GroupOutcome {
    /// Solved: its table and stats.
    Done(GpuTable, SolveStats),
    /// Stopped at the deadline, to go on later.
    Paused(Box<(Scratch, SolveStats)>),
}

/// Scratch bytes one group of solves may hold at once.
const GROUP_BYTES: u64 = 1 << 30;

/// Cuts the valid positions into [`Slice`]s whose bindings fit `binding`
/// bytes, with offsets on `align`. A state's successors lie within `reach`
/// dense indices of it (each entity moves at most one cell), so a slice's U
/// window is its own span of states widened by `reach` on both sides.
fn slices(model: &Model, neighbours: &[i32], binding: u64, align: u64) -> Result<Vec<Slice>, String> {
    let c = model.layout().cells() as u64;
    let dense = u64::from(model.layout().num_states());
    let step = (0..neighbours.len())
        .filter(|&i| neighbours[i] >= 0)
        .map(|i| (i64::from(neighbours[i]) - (i / 5) as i64).unsigned_abs())
        .max()
        .unwrap_or(0);
    let reach = step * (c * c * c + c * c + c + 1);
    let align_rows = (align / 4).max(1);
    // Positions per slice come in multiples of this, so every offset is aligned.
    let granule = align_rows.max(64);
    let window = binding / 4;
    let Some(span) = window.checked_sub(2 * reach + align_rows + 1) else {
        return Err(format!(
            "U's window of ±{reach} states needs {} KiB bindings; this adapter binds at most {} KiB",
            ((2 * reach + align_rows + 1) * 4).div_ceil(1 << 10),
            binding >> 10
        ));
    };
    let per_slice = (binding / 20).min(u64::from(u32::MAX));
    let valid = model.valid();
    let mut out = Vec::new();
    let mut start = 0usize;
    while start < valid.len() {
        let first = u64::from(valid[start]);
        let fits = valid[start..].partition_point(|&s| u64::from(s) - first <= span) as u64;
        let mut len = fits.min(per_slice);
        if start as u64 + len < valid.len() as u64 {
            len -= len % granule;
        }
        if len == 0 {
            return Err(format!(
                "this adapter's {} KiB bindings cannot hold a slice of the world's tables",
                binding >> 10
            ));
        }
        let last = u64::from(valid[start + len as usize - 1]);
        let u_base = first.saturating_sub(reach) / align_rows * align_rows;
        let u_end = (last + reach + 1).min(dense);
        out.push(Slice {
            start: start as u32,
            len: len as u32,
            u_base: u_base as u32,
            u_len: (u_end - u_base) as u32,
        });
        start += len as usize;
    }
    Ok(out)
}

/// One solve's device buffers while it runs; `values` and `policy` become its table.
struct Scratch {
    request: SolveRequest,
    u: wgpu::Buffer,
    values: wgpu::Buffer,
    /// The mixture `ψ̄`, five per state (none for a uniform opponent).
    psi: Option<wgpu::Buffer>,
    residual: wgpu::Buffer,
    rewards: wgpu::Buffer,
    /// The greedy action of the last plain sweep, per state.
    actions: wgpu::Buffer,
    policy: wgpu::Buffer,
}

impl Scratch {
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

impl Kernels {
    fn new(gpu: &Gpu) -> Kernels {
        let device = &gpu.device;
        let storage = |binding, read_only| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let mut entries = vec![wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }];
        entries.extend([storage(1, true), storage(2, true)]);
        entries.extend((3..9).map(|b| storage(b, false)));
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("vi"),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("vi"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("vi"),
            source: wgpu::ShaderSource::Wgsl(format!("{VI_WGSL}\n{DYNAMICS_WGSL}").into()),
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        Kernels {
            fill_u: pipeline("fill_u"),
            sweep: pipeline("sweep"),
            evaluate: pipeline("evaluate"),
            mix: pipeline("mix"),
            policy: pipeline("policy"),
            layout,
        }
    }
}

impl Backend for WgpuBackend {
    fn name(&self) -> &'static str {
        "wgpu"
    }

    fn adapter(&self) -> Option<String> {
        Some(self.gpu.describe())
    }

    fn describe(&self) -> String {
        match self.slices.len() {
            1 => format!("wgpu on {}", self.gpu.describe()),
            n => format!("wgpu on {}, tables in {n} slices", self.gpu.describe()),
        }
    }

    fn solve_until(
        &mut self,
        jobs: &[(TableId, &SolveRequest)],
        until: Option<Instant>,
    ) -> Result<Vec<Option<SolveStats>>, SolveError> {
        for (id, request) in jobs {
            if !self.paused.contains_key(id) {
                crate::cpu::check_request(request, self.model(), |t| self.tables.contains_key(&t))?;
            }
        }
        let mut stats = Vec::with_capacity(jobs.len());
        let mut start = 0;
        while start < jobs.len() {
            // As many solves as fit the group's scratch and the device (one at least).
            let free = self
                .memory_limit
                .map_or(u64::MAX, |l| l.saturating_sub(self.memory_in_use()));
            let cap = GROUP_BYTES.min(free);
            let new_bytes = |(id, r): &(TableId, &SolveRequest)| match self.paused.contains_key(id) {
                true => 0,
                false => self.bytes_needed(r),
            };
            let mut end = start + 1;
            let mut bytes = new_bytes(&jobs[start]);
            while end < jobs.len() && bytes + new_bytes(&jobs[end]) <= cap {
                bytes += new_bytes(&jobs[end]);
                end += 1;
            }
            let group: Vec<&SolveRequest> = jobs[start..end].iter().map(|(_, r)| *r).collect();
            let resumed = jobs[start..end].iter().map(|(id, _)| self.paused.remove(id)).collect();
            let scope = self.gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
            let solved = self.solve_group(&group, resumed, until);
            let failed = match (pollster::block_on(scope.pop()), solved) {
                (Some(e), _) => SolveError::Unavailable(format!("GPU validation failed: {e}").replace('\n', " ")),
                (None, Err(e)) => e,
                (None, Ok(done)) => {
                    for ((id, _), outcome) in jobs[start..end].iter().zip(done) {
                        match outcome {
                            GroupOutcome::Done(table, s) => {
                                self.tables.insert(*id, table);
                                stats.push(Some(s));
                            }
                            GroupOutcome::Paused(job) => {
                                self.paused.insert(*id, *job);
                                stats.push(None);
                            }
                        }
                    }
                    start = end;
                    continue;
                }
            };
            // A batch fails whole: drop the tables and paused solves it made.
            for (done, _) in &jobs[..start] {
                self.remove(*done);
            }
            return Err(failed);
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
        let positions = self.model.positions(states)?;
        if positions.is_empty() {
            return Ok((Vec::new(), Vec::new()));
        }
        // ψ̄ at the query states, mixed on the host in the request's order.
        let psi: Vec<[f32; 5]> = match &request.opponent {
            Opponent::Uniform => vec![UNIFORM; positions.len()],
            Opponent::Mixture(parts) => {
                let rows = parts
                    .iter()
                    .map(|(w, t)| Ok((*w, self.rows(&self.table(*t)?.policy, &positions, 5)?)))
                    .collect::<Result<Vec<_>, SolveError>>()?;
                (0..positions.len())
                    .map(|k| mix(rows.iter().map(|(w, r)| (*w, &r[k * 5..k * 5 + 5]))))
                    .collect()
            }
        };
        // The values at every successor of the query states, read back, and
        // Q from them on the host.
        let mut successors: Vec<u32> = states
            .iter()
            .flat_map(|&s| self.model.successors(s).into_iter().flatten())
            .collect();
        successors.sort_unstable();
        successors.dedup();
        let values = self.rows(&table.values, &self.model.positions(&successors)?, 1)?;
        let value = |s: u32| values[successors.binary_search(&s).expect("a successor read back")];
        let q = states
            .iter()
            .zip(&psi)
            .map(|(&s, psi)| self.model.q_at(s, request, psi, value))
            .collect();
        let policy = self.rows(&table.policy, &positions, 5)?;
        Ok((q, policy.chunks(5).map(|r| r.try_into().expect("five")).collect()))
    }

    fn read_table(&self, id: TableId) -> Result<(Vec<f32>, Vec<f32>), SolveError> {
        let t = self.table(id)?;
        let read = |b: &wgpu::Buffer| -> Result<Vec<f32>, SolveError> {
            Ok(bytemuck::cast_slice(&self.gpu.read(b).map_err(gpu_error)?).to_vec())
        };
        Ok((read(&t.values)?, read(&t.policy)?))
    }

    fn table_bytes(&self, id: TableId) -> Option<usize> {
        self.tables
            .get(&id)
            .map(|t| (t.values.size() + t.policy.size()) as usize)
    }

    fn remove(&mut self, id: TableId) {
        self.tables.remove(&id);
        self.paused.remove(&id);
    }

    fn backups(&self) -> u64 {
        self.backups
    }

    fn model(&self) -> &Model {
        &self.model
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_cover_every_state_once_with_every_successor_in_their_window() {
        let layout = Layout::builtin("tiny").unwrap();
        let model = Model::new(&layout);
        let binding = 192 << 10;
        let cut = slices(&model, &neighbour_table(&layout), binding, 256).unwrap();
        assert!(cut.len() > 4, "{cut:?}");
        let mut next = 0;
        for slice in &cut {
            assert_eq!(slice.start, next);
            assert!(slice.len <= (binding / 20) as u32 && u64::from(slice.u_len) * 4 <= binding);
            assert_eq!((slice.start % 64, slice.u_base % 64), (0, 0), "aligned offsets");
            let window = slice.u_base..slice.u_base + slice.u_len;
            for &s in &model.valid()[slice.start as usize..(slice.start + slice.len) as usize] {
                for s2 in model.successors(s).into_iter().flatten() {
                    assert!(window.contains(&s2), "{s2} outside {window:?}");
                }
            }
            next += slice.len;
        }
        assert_eq!(next as usize, model.valid().len());
        // A binding too small for U's window is refused with the sizes.
        let refused = slices(&model, &neighbour_table(&layout), 64 << 10, 256).unwrap_err();
        assert!(
            refused.contains("U's window of ±17476 states needs 137 KiB"),
            "{refused}"
        );
    }
}
