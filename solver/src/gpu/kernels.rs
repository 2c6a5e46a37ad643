//! The kernels of `vi.wgsl` and how one is dispatched: the pipelines and
//! their bind group layout, the parameters a dispatch is told, the ranges of
//! buffers it binds, and a kernel run over every slice of the tables.

use wgpu::util::DeviceExt;

use super::backend::WgpuBackend;
use super::group::Scratch;
use super::{DYNAMICS_WGSL, Gpu, dispatch_size};
use crate::reward::{BETA, GAMMA};

const VI_WGSL: &str = include_str!("vi.wgsl");

/// The kernels of `vi.wgsl`.
pub(super) struct Kernels {
    layout: wgpu::BindGroupLayout,
    pub fill_u: wgpu::ComputePipeline,
    pub sweep: wgpu::ComputePipeline,
    pub evaluate: wgpu::ComputePipeline,
    pub mix: wgpu::ComputePipeline,
    pub policy: wgpu::ComputePipeline,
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
pub(super) struct Params {
    pub count: u32,
    pub robot: u32,
    pub move_cost: f32,
    pub uniform: bool,
    /// The residual slot a plain sweep writes.
    pub slot: u32,
    /// 1 + the residual slot whose convergence skips the dispatch (0: none).
    pub check: u32,
    pub tol: f32,
    pub weight: f32,
    pub u_base: u32,
}

impl Kernels {
    /// Compiles `vi.wgsl` with the dynamics and makes its pipelines.
    pub(super) fn new(gpu: &Gpu) -> Kernels {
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

impl WgpuBackend {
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
    pub(super) fn each_slice(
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
}
