//! Choosing a backend: `--backend auto|cpu|wgpu` everywhere a solver runs.

use std::time::Instant;

use world::Layout;
use world::flag::{self, FlagValueError};

use crate::backend::{Backend, SolveError, SolveStats};
use crate::bellman::Model;
use crate::cpu::CpuBackend;
#[cfg(feature = "gpu")]
use crate::gpu::{Gpu, WgpuBackend};
use crate::request::{SolveRequest, TableId};

/// Which backend to solve on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum BackendChoice {
    /// wgpu when the adapter is a real GPU, else the CPU (lavapipe is slower
    /// than the CPU backend on small machines).
    #[default]
    Auto,
    /// The multi-threaded CPU backend.
    Cpu,
    /// wgpu on whatever adapter there is (lavapipe included).
    Wgpu,
}

/// The backend `choice` comes to on this machine: `cpu` or `wgpu`.
pub fn resolve(choice: BackendChoice) -> &'static str {
    match choice {
        BackendChoice::Cpu => "cpu",
        BackendChoice::Wgpu => "wgpu",
        #[cfg(feature = "gpu")]
        BackendChoice::Auto if real_gpu().is_some() => "wgpu",
        BackendChoice::Auto => "cpu",
    }
}

/// A real GPU's adapter, if the machine has one. On Linux, a machine without
/// GPU device nodes is not probed at all: the probe would find lavapipe only,
/// and Mesa's Vulkan driver prints noise on headless machines when probed.
#[cfg(feature = "gpu")]
fn real_gpu() -> Option<Gpu> {
    let nodes = ["/dev/dri", "/dev/nvidia0", "/dev/nvidiactl", "/dev/kfd"];
    if cfg!(target_os = "linux") && !nodes.iter().any(|n| std::path::Path::new(n).exists()) {
        return None;
    }
    Gpu::open().ok().filter(Gpu::is_real_gpu)
}

/// What the wgpu backend may use of the adapter. Both default to the adapter's
/// own: its binding limit, and its memory (an allocation it refuses).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DeviceBudget {
    /// The largest range bound at once, if lower than the adapter's limit.
    pub binding_bytes: Option<u64>,
    /// Device memory the backend may hold (tables and a solve's scratch),
    /// for sharing a GPU; a request that would exceed it is refused.
    pub memory_bytes: Option<u64>,
}

/// What a backend may use of the machine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BackendOptions {
    /// CPU threads (0: one per core).
    pub threads: usize,
    /// Host memory the CPU backend may hold: its tables, a batch's scratch and
    /// the layout's data (`None`: what the machine has available).
    pub memory_bytes: Option<u64>,
    /// What the wgpu backend may use of the adapter.
    pub device: DeviceBudget,
}

/// The largest memory flag in MiB (1 EiB): its bytes fit a `u64`.
const MAX_MIB: u64 = 1 << 40;

/// Parses a memory flag (`--memory-mib`, `--cache-mib`, `--gpu-memory-mib`):
/// at least 1 MiB, at most 2^40.
pub fn parse_mib(text: &str) -> Result<u64, FlagValueError> {
    flag::number(
        text,
        |m| (1..=MAX_MIB).contains(m),
        format!("a size in MiB from 1 to {MAX_MIB}"),
    )
}

/// Why a `--threads` value (or a launch file's `threads`) is refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ThreadsError {
    /// Not a whole number of threads.
    #[error(transparent)]
    NotACount(#[from] FlagValueError),
    /// More threads than this machine has cores.
    #[error("{threads} threads: this machine has {cores} cores (0 = one per core)")]
    OverCores {
        /// The threads asked for.
        threads: usize,
        /// The cores there are.
        cores: usize,
    },
}

/// Parses `--threads`: 0 (one per core) up to the cores this machine has.
pub fn parse_threads(text: &str) -> Result<usize, ThreadsError> {
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    match flag::number::<usize>(text, |_| true, "a thread count (0 = one per core)")? {
        n if n <= cores => Ok(n),
        threads => Err(ThreadsError::OverCores { threads, cores }),
    }
}

/// Opens the chosen backend for `layout` within `options`.
pub fn open_backend(
    choice: BackendChoice,
    layout: &Layout,
    options: BackendOptions,
) -> Result<Box<dyn Backend>, SolveError> {
    #[cfg(feature = "gpu")]
    let gpu = match choice {
        BackendChoice::Cpu => None,
        BackendChoice::Wgpu => Some(Gpu::open().map_err(|e| SolveError::Unavailable(e.to_string()))?),
        BackendChoice::Auto => real_gpu(),
    };
    #[cfg(feature = "gpu")]
    if let Some(gpu) = gpu {
        return Ok(Box::new(WgpuBackend::new(layout, gpu, options.device)?));
    }
    #[cfg(not(feature = "gpu"))]
    if choice == BackendChoice::Wgpu {
        return Err(SolveError::Unavailable(
            "this build has no wgpu backend (the solver crate's `gpu` feature is off)".into(),
        ));
    }
    let mut cpu = CpuBackend::new(layout, options.threads)?;
    if options.memory_bytes.is_some() {
        cpu.set_memory_limit(options.memory_bytes);
    }
    Ok(Box::new(cpu))
}

impl Backend for Box<dyn Backend> {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn describe(&self) -> String {
        (**self).describe()
    }
    fn adapter(&self) -> Option<String> {
        (**self).adapter()
    }
    fn solve_until(
        &mut self,
        jobs: &[(TableId, &SolveRequest)],
        until: Option<Instant>,
    ) -> Result<Vec<Option<SolveStats>>, SolveError> {
        (**self).solve_until(jobs, until)
    }
    fn query(
        &self,
        id: TableId,
        request: &SolveRequest,
        states: &[u32],
    ) -> Result<(Vec<[f32; 5]>, Vec<[f32; 5]>), SolveError> {
        (**self).query(id, request, states)
    }
    fn read_table(&self, id: TableId) -> Result<(Vec<f32>, Vec<f32>), SolveError> {
        (**self).read_table(id)
    }
    fn table_bytes(&self, id: TableId) -> Option<usize> {
        (**self).table_bytes(id)
    }
    fn remove(&mut self, id: TableId) {
        (**self).remove(id)
    }
    fn backups(&self) -> u64 {
        (**self).backups()
    }
    fn model(&self) -> &Model {
        (**self).model()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_and_thread_flags_refuse_with_their_lines() {
        assert_eq!(parse_mib("64"), Ok(64));
        assert_eq!(
            parse_mib("0").unwrap_err().to_string(),
            "`0` is not a size in MiB from 1 to 1099511627776"
        );
        assert_eq!(parse_threads("0"), Ok(0));
        assert_eq!(
            parse_threads("many").unwrap_err().to_string(),
            "`many` is not a thread count (0 = one per core)"
        );
        let cores = std::thread::available_parallelism().map_or(1, usize::from);
        assert_eq!(
            parse_threads(&(cores + 1).to_string()).unwrap_err().to_string(),
            format!(
                "{} threads: this machine has {cores} cores (0 = one per core)",
                cores + 1
            )
        );
    }
}
