//! The wgpu backend: the CPU backend's value iteration in `vi.wgsl`, tables in
//! device buffers. Only what a request needs comes back to the host: the
//! residual of each sweep, and the policy and successor values at the query
//! states (their Q is computed on the host, by the CPU backend's code).
//!
//! A table may be larger than one binding (the paper world's dense U is
//! 400 MB; lavapipe binds 128 MiB): every kernel then runs slice by slice
//! ([`Slice`]), each binding a range of each buffer.
//!
//! Here: the backend, its buffers and tables, and what it answers; a group
//! of solves in `group`, the kernels in `kernels`, the slices in `slices`.

use std::time::Instant;

use world::Layout;

use super::group::Job;
use super::kernels::Kernels;
use super::slices::{Slice, slices};
use super::{Gpu, GpuError, neighbour_table};
use crate::backend::{Backend, Held, SolveError, SolveStats, mib, solve_in_groups};
use crate::bellman::{Model, UNIFORM, mix};
use crate::request::{Opponent, SolveRequest, TableId};
use crate::select::DeviceBudget;

/// A table on the device.
pub(crate) struct GpuTable {
    pub(super) values: wgpu::Buffer,
    pub(super) policy: wgpu::Buffer,
}

/// Value iteration on a wgpu adapter.
pub struct WgpuBackend {
    pub(super) gpu: Gpu,
    pub(super) model: Model,
    pub(super) kernels: Kernels,
    pub(super) neighbours: wgpu::Buffer,
    pub(super) valid: wgpu::Buffer,
    /// Bound in place of the mixture when the opponent is uniform.
    pub(super) no_mixture: wgpu::Buffer,
    pub(super) slices: Vec<Slice>,
    pub(super) memory_limit: Option<u64>,
    /// Its tables, and the solves stopped at a round's deadline, with their
    /// buffers and how far they got, to go on when asked again.
    pub(super) held: Held<GpuTable, Job>,
    pub(super) backups: u64,
}

/// A failure of the device, as the solve's error.
pub(super) fn gpu_error(e: GpuError) -> SolveError {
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
        let slices =
            slices(&model, &neighbour_cells, binding, align).map_err(|e| SolveError::Invalid(e.to_string()))?;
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
            held: Held::new(),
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
        let tables: u64 = self
            .held
            .tables
            .values()
            .map(|t| t.values.size() + t.policy.size())
            .sum();
        let paused: u64 = self
            .held
            .paused
            .values()
            .map(|(s, _)| self.bytes_needed(&s.request))
            .sum();
        self.neighbours.size() + self.valid.size() + tables + paused
    }

    /// A zeroed device buffer of `floats` floats.
    pub(super) fn buffer(&self, label: &str, floats: usize) -> wgpu::Buffer {
        self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: floats.max(1) as u64 * 4,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    pub(super) fn table(&self, id: TableId) -> Result<&GpuTable, SolveError> {
        self.held.tables.get(&id).ok_or(SolveError::UnknownTable(id.0))
    }

    pub(super) fn submit(&self, encoder: wgpu::CommandEncoder) {
        self.gpu.queue.submit([encoder.finish()]);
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
        solve_in_groups(self, jobs, until)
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
        self.held
            .tables
            .get(&id)
            .map(|t| (t.values.size() + t.policy.size()) as usize)
    }

    fn remove(&mut self, id: TableId) {
        self.held.remove(id);
    }

    fn backups(&self) -> u64 {
        self.backups
    }

    fn model(&self) -> &Model {
        &self.model
    }
}
