//! The wgpu backend: the CPU backend's value iteration in `vi.wgsl`, tables in
//! device buffers. Only what a request needs comes back to the host: the
//! residual of each sweep, and Q and the policy at the query states.

use std::collections::HashMap;

use rayon::prelude::*;
use wgpu::util::DeviceExt;
use world::Layout;

use super::{DYNAMICS_WGSL, Gpu, GpuError, dispatch_size, neighbour_table};
use crate::backend::{Backend, SolveError, SolveStats};
use crate::bellman::Model;
use crate::request::{Opponent, SolveRequest, TableId};
use crate::reward::{BETA, GAMMA};

const VI_WGSL: &str = include_str!("vi.wgsl");

/// Sweeps encoded into one submission.
const SWEEPS_PER_SUBMISSION: u32 = 16;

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
    mix: wgpu::ComputePipeline,
    policy: wgpu::ComputePipeline,
    query: wgpu::ComputePipeline,
}

/// Value iteration on a wgpu adapter.
pub struct WgpuBackend {
    gpu: Gpu,
    model: Model,
    kernels: Kernels,
    neighbours: wgpu::Buffer,
    valid: wgpu::Buffer,
    tables: HashMap<TableId, GpuTable>,
    backups: u64,
}

/// The buffers one dispatch binds, in binding order 1..7.
struct Bindings<'a> {
    valid: &'a wgpu::Buffer,
    u: &'a wgpu::Buffer,
    values: &'a wgpu::Buffer,
    psi: &'a wgpu::Buffer,
    residual: &'a wgpu::Buffer,
    out: &'a wgpu::Buffer,
}

/// What one dispatch is told.
#[derive(Clone, Copy)]
struct Params {
    count: u32,
    robot: u32,
    move_cost: f32,
    uniform: bool,
    slot: u32,
    tol: f32,
    weight: f32,
}

fn gpu_error(e: GpuError) -> SolveError {
    SolveError::Unavailable(e.to_string())
}

impl WgpuBackend {
    /// A backend for `layout` on an opened adapter. Refuses a layout whose
    /// tables would not fit one binding of the adapter.
    pub fn new(layout: &Layout, gpu: Gpu) -> Result<WgpuBackend, SolveError> {
        let model = Model::new(layout);
        let dense = u64::from(layout.num_states()) * 4;
        let policy = model.valid().len() as u64 * 20;
        let limit = gpu.limits().max_storage_buffer_binding_size;
        if dense.max(policy) > limit {
            return Err(SolveError::Invalid(format!(
                "a {}x{} world needs {} MiB buffers; this adapter binds at most {} MiB (tables are not split yet)",
                layout.width(),
                layout.height(),
                dense.max(policy) >> 20,
                limit >> 20
            )));
        }
        let kernels = gpu.checked(|| Kernels::new(&gpu)).map_err(gpu_error)?;
        let neighbours = gpu.storage("neighbours", bytemuck::cast_slice(&neighbour_table(layout)));
        let valid = gpu.storage("valid", bytemuck::cast_slice(model.valid()));
        Ok(WgpuBackend {
            gpu,
            model,
            kernels,
            neighbours,
            valid,
            tables: HashMap::new(),
            backups: 0,
        })
    }

    fn buffer(&self, label: &str, floats: usize) -> wgpu::Buffer {
        self.gpu.storage(label, &vec![0u8; floats.max(1) * 4])
    }

    fn table(&self, id: TableId) -> Result<&GpuTable, SolveError> {
        self.tables.get(&id).ok_or(SolveError::UnknownTable(id.0))
    }

    /// Encodes one dispatch of `pipeline` over `threads` threads.
    fn dispatch(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::ComputePipeline,
        p: Params,
        b: &Bindings,
        threads: u32,
    ) {
        let (x, y, row) = dispatch_size(threads, self.gpu.limits().max_compute_workgroups_per_dimension);
        let words: [u32; 12] = [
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
            0,
        ];
        let params = self.gpu.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let buffers = [
            &params,
            &self.neighbours,
            b.valid,
            b.u,
            b.values,
            b.psi,
            b.residual,
            b.out,
        ];
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, buffer)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: buffer.as_entire_binding(),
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

    fn submit(&self, encoder: wgpu::CommandEncoder) {
        self.gpu.queue.submit([encoder.finish()]);
    }

    /// `R̂` of `reward` at every valid state, as the CPU backend computes it.
    fn rewards(&self, reward: &[f32; 6]) -> wgpu::Buffer {
        let r: Vec<f32> = self
            .model
            .valid()
            .par_iter()
            .map(|&s| self.model.state_reward(reward, s))
            .collect();
        self.gpu.storage("rewards", bytemuck::cast_slice(&r))
    }

    /// `ψ̄` at every valid state, mixed on the device in the request's order.
    fn mixture(&self, opponent: &Opponent, scratch: &Scratch) -> Result<(), SolveError> {
        let Opponent::Mixture(parts) = opponent else {
            return Ok(());
        };
        let n = self.model.valid().len() as u32;
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        for (w, id) in parts {
            let b = scratch.bindings(&self.valid, &self.table(*id)?.policy);
            let p = Params {
                weight: *w,
                ..scratch.params(n)
            };
            self.dispatch(&mut encoder, &self.kernels.mix, p, &b, n * 5);
        }
        self.submit(encoder);
        Ok(())
    }

    /// Rows `positions` of a five-per-state buffer, read back.
    fn rows(&self, buffer: &wgpu::Buffer, positions: &[usize]) -> Result<Vec<[f32; 5]>, SolveError> {
        let staging = self.buffer("rows", positions.len() * 5);
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        for (k, &pos) in positions.iter().enumerate() {
            encoder.copy_buffer_to_buffer(buffer, pos as u64 * 20, &staging, k as u64 * 20, 20);
        }
        self.submit(encoder);
        let bytes = self.gpu.read(&staging).map_err(gpu_error)?;
        let floats: &[f32] = bytemuck::cast_slice(&bytes);
        Ok(floats
            .chunks(5)
            .take(positions.len())
            .map(|r| r.try_into().expect("five"))
            .collect())
    }

    fn solve_one(&mut self, request: &SolveRequest) -> Result<(GpuTable, SolveStats), SolveError> {
        let n = self.model.valid().len();
        let dense = self.model.layout().num_states() as usize;
        let values = self.buffer("values", n);
        if let Some(id) = request.warm_start {
            let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
            encoder.copy_buffer_to_buffer(&self.table(id)?.values, 0, &values, 0, n as u64 * 4);
            self.submit(encoder);
        }
        let scratch = Scratch {
            request,
            u: self.buffer("u", dense),
            values,
            psi: self.buffer("psi", n * 5),
            residual: self.buffer("residual", SWEEPS_PER_SUBMISSION as usize),
            rewards: self.rewards(&request.reward),
        };
        self.mixture(&request.opponent, &scratch)?;
        let mut stats = SolveStats {
            sweeps: 0,
            residual: f32::INFINITY,
        };
        let zeros = vec![0u8; SWEEPS_PER_SUBMISSION as usize * 4];
        while stats.sweeps < request.max_sweeps {
            let batch = SWEEPS_PER_SUBMISSION.min(request.max_sweeps - stats.sweeps);
            self.gpu.queue.write_buffer(&scratch.residual, 0, &zeros);
            let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
            let b = scratch.bindings(&self.valid, &scratch.rewards);
            for slot in 0..batch {
                let p = Params {
                    slot,
                    ..scratch.params(n as u32)
                };
                self.dispatch(&mut encoder, &self.kernels.fill_u, p, &b, n as u32);
                self.dispatch(&mut encoder, &self.kernels.sweep, p, &b, n as u32);
            }
            self.submit(encoder);
            let bytes = self.gpu.read(&scratch.residual).map_err(gpu_error)?;
            let residuals: &[f32] = bytemuck::cast_slice(&bytes);
            let ran = residuals[..batch as usize].iter().position(|&r| r < request.tol);
            let done = ran.map_or(batch, |k| k as u32 + 1);
            stats.sweeps += done;
            stats.residual = residuals[done as usize - 1];
            self.backups += u64::from(done) * n as u64;
            if ran.is_some() {
                break;
            }
        }
        // The policy of the final values.
        let policy = self.buffer("policy", n * 5);
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        self.dispatch(
            &mut encoder,
            &self.kernels.fill_u,
            scratch.params(n as u32),
            &scratch.bindings(&self.valid, &scratch.rewards),
            n as u32,
        );
        self.dispatch(
            &mut encoder,
            &self.kernels.policy,
            scratch.params(n as u32),
            &scratch.bindings(&self.valid, &policy),
            n as u32,
        );
        self.submit(encoder);
        self.backups += n as u64;
        Ok((
            GpuTable {
                values: scratch.values,
                policy,
            },
            stats,
        ))
    }
}

/// One solve's device buffers while it runs.
struct Scratch<'a> {
    request: &'a SolveRequest,
    u: wgpu::Buffer,
    values: wgpu::Buffer,
    psi: wgpu::Buffer,
    residual: wgpu::Buffer,
    rewards: wgpu::Buffer,
}

impl Scratch<'_> {
    fn params(&self, count: u32) -> Params {
        Params {
            count,
            robot: u32::from(self.request.robot),
            move_cost: self.request.move_cost,
            uniform: self.request.opponent == Opponent::Uniform,
            slot: 0,
            tol: self.request.tol,
            weight: 0.0,
        }
    }

    fn bindings<'b>(&'b self, valid: &'b wgpu::Buffer, out: &'b wgpu::Buffer) -> Bindings<'b> {
        Bindings {
            valid,
            u: &self.u,
            values: &self.values,
            psi: &self.psi,
            residual: &self.residual,
            out,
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
        entries.extend((3..8).map(|b| storage(b, false)));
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
            mix: pipeline("mix"),
            policy: pipeline("policy"),
            query: pipeline("query"),
            layout,
        }
    }
}

impl Backend for WgpuBackend {
    fn name(&self) -> &'static str {
        "wgpu"
    }

    fn describe(&self) -> String {
        format!("wgpu on {}", self.gpu.describe())
    }

    fn solve_batch(&mut self, jobs: &[(TableId, &SolveRequest)]) -> Result<Vec<SolveStats>, SolveError> {
        let mut stats = Vec::with_capacity(jobs.len());
        for (id, request) in jobs {
            crate::cpu::check_request(request, self.model(), |t| self.tables.contains_key(&t))?;
            let scope = self.gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
            let solved = self.solve_one(request);
            if let Some(e) = pollster::block_on(scope.pop()) {
                return Err(SolveError::Unavailable(
                    format!("GPU validation failed: {e}").replace('\n', " "),
                ));
            }
            let (table, s) = solved?;
            self.tables.insert(*id, table);
            stats.push(s);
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
        let mut psi = vec![[0.0f32; 5]; positions.len()];
        if let Opponent::Mixture(parts) = &request.opponent {
            for (w, t) in parts {
                for (acc, row) in psi.iter_mut().zip(self.rows(&self.table(*t)?.policy, &positions)?) {
                    for (o, p) in acc.iter_mut().zip(row) {
                        *o += w * p;
                    }
                }
            }
        }
        let n = self.model.valid().len() as u32;
        let scratch = Scratch {
            request,
            u: self.buffer("u", self.model.layout().num_states() as usize),
            values: self.buffer("unused", 1),
            psi: self.gpu.storage("psi", bytemuck::cast_slice(psi.as_flattened())),
            residual: self.buffer("residual", 1),
            rewards: self.rewards(&request.reward),
        };
        let out = self.buffer("q", positions.len() * 5);
        let listed = self.gpu.storage("states", bytemuck::cast_slice(states));
        let mut encoder = self.gpu.device.create_command_encoder(&Default::default());
        let fill = Bindings {
            values: &table.values,
            ..scratch.bindings(&self.valid, &scratch.rewards)
        };
        self.dispatch(&mut encoder, &self.kernels.fill_u, scratch.params(n), &fill, n);
        let k = positions.len() as u32;
        self.dispatch(
            &mut encoder,
            &self.kernels.query,
            scratch.params(k),
            &scratch.bindings(&listed, &out),
            k,
        );
        self.submit(encoder);
        let bytes = self.gpu.read(&out).map_err(gpu_error)?;
        let q = bytemuck::cast_slice::<u8, f32>(&bytes)
            .chunks(5)
            .map(|r| r.try_into().expect("five"))
            .collect();
        Ok((q, self.rows(&table.policy, &positions)?))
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
    }

    fn backups(&self) -> u64 {
        self.backups
    }

    fn model(&self) -> &Model {
        &self.model
    }
}
