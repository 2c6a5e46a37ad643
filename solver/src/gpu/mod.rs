//! The GPU path, through wgpu: opening a device, and the world's dynamics
//! written once more in WGSL (`dynamics.wgsl`), checked against
//! `world::successor_indices` state by state. The value-iteration backend
//! builds its kernels on these: [`WgpuBackend`] (`backend`), a group of its
//! solves on the device (`group`), the kernels of `vi.wgsl` (`kernels`), and
//! tables cut to fit a binding (`slices`).

mod backend;
mod group;
mod kernels;
mod slices;

pub use backend::WgpuBackend;
use wgpu::util::DeviceExt;
use world::{Action, Cell, Layout};

use crate::bellman::Successors;

/// The world's dynamics in WGSL, shared by every kernel.
const DYNAMICS_WGSL: &str = include_str!("dynamics.wgsl");

/// The kernel that lists successors, for cross-checks.
const SUCCESSORS_WGSL: &str = include_str!("successors.wgsl");

/// Threads per workgroup of every kernel.
const WORKGROUP: u32 = 64;

/// Why the GPU path is not available or failed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum GpuError {
    /// No adapter at all (no driver, no lavapipe).
    #[error("no GPU adapter: {0}")]
    NoAdapter(String),
    /// The adapter would not open a device.
    #[error("cannot open the GPU device: {0}")]
    Device(String),
    /// A buffer readback failed.
    #[error("GPU readback failed: {0}")]
    Readback(String),
    /// wgpu refused a shader, pipeline, buffer or dispatch.
    #[error("GPU validation failed: {0}")]
    Validation(String),
}

/// An open wgpu device and what it is.
pub struct Gpu {
    info: wgpu::AdapterInfo,
    limits: wgpu::Limits,
    device: wgpu::Device,
    queue: wgpu::Queue,
}

impl Gpu {
    /// Opens the best adapter wgpu finds (a real GPU first, else lavapipe),
    /// with the adapter's own limits.
    pub fn open() -> Result<Gpu, GpuError> {
        // The primary APIs only (Vulkan, Metal, DX12): compute needs no GL, and
        // probing GL's display servers prints noise on headless machines.
        let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        if std::env::var_os("WGPU_BACKEND").is_none() {
            descriptor.backends = wgpu::Backends::PRIMARY;
        }
        let instance = wgpu::Instance::new(descriptor);
        let options = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        };
        let adapter =
            pollster::block_on(instance.request_adapter(&options)).map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let limits = adapter.limits();
        let descriptor = wgpu::DeviceDescriptor {
            label: Some("lsmdp"),
            required_limits: limits.clone(),
            ..Default::default()
        };
        let (device, queue) =
            pollster::block_on(adapter.request_device(&descriptor)).map_err(|e| GpuError::Device(e.to_string()))?;
        Ok(Gpu {
            info: adapter.get_info(),
            limits,
            device,
            queue,
        })
    }

    /// Whether the adapter is a real GPU rather than a software rasteriser.
    pub fn is_real_gpu(&self) -> bool {
        self.info.device_type != wgpu::DeviceType::Cpu
    }

    /// The adapter's name, type and API, for logs and benchmarks.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?})",
            self.info.name, self.info.device_type, self.info.backend
        )
    }

    /// The device's limits.
    pub fn limits(&self) -> &wgpu::Limits {
        &self.limits
    }

    fn storage(&self, label: &str, contents: &[u8]) -> wgpu::Buffer {
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        })
    }

    /// Runs `work` with wgpu's validation errors returned rather than raised
    /// (wgpu's default handler panics).
    fn checked<T>(&self, work: impl FnOnce() -> T) -> Result<T, GpuError> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let value = work();
        match pollster::block_on(scope.pop()) {
            None => Ok(value),
            Some(e) => Err(GpuError::Validation(e.to_string().replace('\n', " "))),
        }
    }

    /// Copies `buffer` back to the host.
    fn read(&self, buffer: &wgpu::Buffer) -> Result<Vec<u8>, GpuError> {
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: buffer.size(),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self.device.create_command_encoder(&Default::default());
        encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, buffer.size());
        self.queue.submit([encoder.finish()]);
        let slice = staging.slice(..);
        let (sender, receiver) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = sender.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        receiver
            .recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let bytes = slice
            .get_mapped_range()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .to_vec();
        staging.unmap();
        Ok(bytes)
    }
}

/// `neighbours[cell * 5 + action]` as the kernels read it: -1 where the move
/// leaves the grid or enters a landmark.
pub fn neighbour_table(layout: &Layout) -> Vec<i32> {
    (0..layout.cells())
        .flat_map(|c| Action::ALL.map(|a| layout.neighbour(Cell(c as u8), a).map_or(-1, |n| i32::from(n.0))))
        .collect()
}

/// A 1-D count of threads as a dispatch: `(x, y, threads per row)`, so more
/// than 65535 workgroups use the second dimension.
pub fn dispatch_size(threads: u32, max_per_dimension: u32) -> (u32, u32, u32) {
    let groups = threads.div_ceil(WORKGROUP).max(1);
    let x = groups.min(max_per_dimension);
    (x, groups.div_ceil(x), x * WORKGROUP)
}

/// The successors of every joint action from each of `states`, computed by
/// the WGSL dynamics.
pub fn successors(gpu: &Gpu, layout: &Layout, states: &[u32]) -> Result<Vec<Successors>, GpuError> {
    let pipeline = gpu.checked(|| {
        let source = format!("{SUCCESSORS_WGSL}\n{DYNAMICS_WGSL}");
        let module = gpu.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("successors"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        gpu.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("successors"),
            layout: None,
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        })
    })?;
    let neighbours = gpu.storage("neighbours", bytemuck::cast_slice(&neighbour_table(layout)));
    // Keep each output binding under the adapter's limit.
    let chunk = (gpu.limits.max_storage_buffer_binding_size as usize / SUCCESSOR_BYTES).max(1);
    let mut all = Vec::with_capacity(states.len());
    for part in states.chunks(chunk) {
        let output = gpu.checked(|| run_successors(gpu, &pipeline, &neighbours, layout, part))?;
        let bytes = gpu.read(&output)?;
        let words: &[u32] = bytemuck::cast_slice(&bytes);
        all.extend(
            words
                .chunks(50)
                .map(|w| std::array::from_fn(|k| [w[2 * k], w[2 * k + 1]])),
        );
    }
    Ok(all)
}

/// Bytes of one state's answer: 25 joint actions, two successors each.
const SUCCESSOR_BYTES: usize = 50 * 4;

/// Dispatches the successors kernel over `part`; returns its output buffer.
fn run_successors(
    gpu: &Gpu,
    pipeline: &wgpu::ComputePipeline,
    neighbours: &wgpu::Buffer,
    layout: &Layout,
    part: &[u32],
) -> wgpu::Buffer {
    let count = part.len() as u32;
    let (x, y, row) = dispatch_size(count, gpu.limits.max_compute_workgroups_per_dimension);
    let params = gpu.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("params"),
        contents: bytemuck::cast_slice(&[layout.cells() as u32, count, row, 0]),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let input = gpu.storage("states", bytemuck::cast_slice(part));
    let output = gpu.storage("successors", &vec![0u8; part.len() * SUCCESSOR_BYTES]);
    let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("successors"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: params.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: neighbours.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: input.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 3,
                resource: output.as_entire_binding(),
            },
        ],
    });
    let mut encoder = gpu.device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.dispatch_workgroups(x, y, 1);
    }
    gpu.queue.submit([encoder.finish()]);
    output
}
