//! The seam between the math and the hardware: a backend solves batches of
//! independent value-iteration problems and keeps their tables by id.

use thiserror::Error;

use crate::bellman::Model;
use crate::request::{SolveRequest, TableId};

/// Why a solve could not be done.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum SolveError {
    /// A request names a table (opponent policy or warm start) that is not held.
    #[error("table {0:016x} does not exist (never solved, or evicted)")]
    UnknownTable(u64),
    /// A request that makes no sense (robot, weights, states, tolerances).
    #[error("invalid solve request: {0}")]
    Invalid(String),
    /// The tables a request needs would not fit the device's memory.
    #[error("out of device memory: {0}")]
    OutOfMemory(String),
    /// No solver answered (a remote solver is down or unreachable).
    #[error("the solver is unavailable: {0}")]
    Unavailable(String),
}

/// How a backend's solve went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveStats {
    /// Sweeps run.
    pub sweeps: u32,
    /// `max|ΔV|` of the last sweep.
    pub residual: f32,
}

/// Value iteration on some hardware. Tables live in the backend (host memory
/// for the CPU, device buffers for a GPU), addressed by [`TableId`].
pub trait Backend {
    /// The backend's kind (`cpu`, `wgpu`), for records: results do not depend
    /// on anything else about it.
    fn name(&self) -> &'static str;

    /// What it runs on, in more detail, for logs and benchmarks.
    fn describe(&self) -> String;

    /// Solves each `(id, request)` and keeps its table under `id`. The requests
    /// of one batch are independent: none names another's table.
    fn solve_batch(&mut self, jobs: &[(TableId, &SolveRequest)]) -> Result<Vec<SolveStats>, SolveError>;

    /// `Q` and the policy at `states` of the table `id`, which `request` made.
    #[allow(clippy::type_complexity)]
    fn query(
        &self,
        id: TableId,
        request: &SolveRequest,
        states: &[u32],
    ) -> Result<(Vec<[f32; 5]>, Vec<[f32; 5]>), SolveError>;

    /// A copy of table `id`: its values, one per valid state, and its policy,
    /// five per valid state.
    fn read_table(&self, id: TableId) -> Result<(Vec<f32>, Vec<f32>), SolveError>;

    /// The bytes table `id` occupies, if held.
    fn table_bytes(&self, id: TableId) -> Option<usize>;

    /// Frees table `id`.
    fn remove(&mut self, id: TableId);

    /// State backups done so far (one state, all 25 joint actions), for benchmarks.
    fn backups(&self) -> u64;

    /// The layout's precomputed model (its valid states, its rewards).
    fn model(&self) -> &Model;
}
