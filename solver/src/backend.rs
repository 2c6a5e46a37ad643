//! The seam between the math and the hardware: a backend solves batches of
//! independent value-iteration problems and keeps their tables by id. Here
//! too is what every backend runs alike: the schedule of a solve's sweeps,
//! and a batch taken group by group (`solve_in_groups`).

use std::collections::HashMap;
use std::time::Instant;

use thiserror::Error;

use crate::bellman::Model;
use crate::request::{SolveRequest, TableId, check_request};
use crate::reward::GAMMA;

/// Why a solve could not be done.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum SolveError {
    /// A request names a table (opponent policy or warm start) that is not held.
    #[error("table {0:016x} does not exist (never solved, or evicted)")]
    UnknownTable(u64),
    /// A request that makes no sense (robot, weights, states, tolerances).
    #[error("invalid solve request: {0}")]
    Invalid(String),
    /// The tables and scratch a request needs would not fit the backend's
    /// memory (host memory for the CPU, device memory for a GPU).
    #[error("out of memory: {0}")]
    OutOfMemory(String),
    /// No solver answered (a remote solver is down or unreachable).
    #[error("the solver is unavailable: {0}")]
    Unavailable(String),
}

/// The one line refusing a solve that would take a backend past its memory
/// limit: what it needs, what is held, and the limit, in MiB, of `memory`
/// (host or device), set by `flag`.
pub(crate) fn over_memory_limit(
    need: u64,
    held: u64,
    tables: usize,
    limit: u64,
    memory: &str,
    flag: &str,
) -> SolveError {
    SolveError::OutOfMemory(format!(
        "a solve needs {} MiB of {memory} memory; {} MiB are held by {tables} tables and the layout: \
         {} MiB, over the {} MiB limit ({flag})",
        mib(need),
        mib(held),
        mib(need + held),
        mib(limit)
    ))
}

/// Mebibytes, for messages.
pub(crate) fn mib(bytes: u64) -> String {
    format!("{:.2}", bytes as f64 / f64::from(1 << 20))
}

/// How a backend's solve went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveStats {
    /// Plain Bellman sweeps run (every state, every action).
    pub sweeps: u32,
    /// Evaluation sweeps run between them (every state, its greedy action only).
    pub evaluations: u32,
    /// `max|ΔV|` of the last plain sweep.
    pub residual: f32,
}

impl SolveStats {
    /// Before the first sweep.
    pub const START: SolveStats = SolveStats {
        sweeps: 0,
        evaluations: 0,
        residual: f32::INFINITY,
    };
}

/// Evaluation sweeps after each plain sweep that has not converged: modified
/// policy iteration (docs/design.md §7 allows any method that reaches the same
/// fixed point and stops only on a plain sweep). A plain sweep backs up all
/// five own actions and records the greedy one; an evaluation sweep backs up
/// only that action, a fifth of the work, and the values still contract by
/// γ. Every backend runs exactly this schedule, so their tables stay equal:
///
/// `plain, (evaluation × k, plain)*`, ending on the first plain sweep whose
/// `max|ΔV| < tol`, or on the `max_sweeps`-th plain sweep.
///
/// A request with `tol = 0` can never converge: it asks for exactly
/// `max_sweeps` plain sweeps (benchmarks, checks against a reference), and
/// gets them with no evaluations between, from zero ([`cold_start`]).
pub fn evaluations_between_sweeps(request: &SolveRequest) -> u32 {
    if request.tol > 0.0 { EVALUATIONS } else { 0 }
}

/// `k` of [`evaluations_between_sweeps`], measured (see ARCHITECTURE.md, Numerics).
const EVALUATIONS: u32 = 16;

/// The value a solve with no warm start gives a state before the first
/// sweep, from the state's reward `R̂`: `R̂ / (1 − γ)`, its reward kept for
/// ever, which is nearer the fixed point than zero (values are tens, not
/// zero) and saves a quarter of a cold level-0 solve's sweeps. A plain solve
/// (`tol = 0`) starts from zero, as a reference iteration does.
pub fn cold_start(request: &SolveRequest, reward: f32) -> f32 {
    if request.tol > 0.0 { reward / (1.0 - GAMMA) } else { 0.0 }
}

/// Whether a solve is over after a plain sweep.
pub fn finished(request: &SolveRequest, stats: &SolveStats) -> bool {
    // A zero residual is the fixed point, whatever the tolerance (`tol = 0` stops there).
    stats.residual < request.tol || stats.residual == 0.0 || stats.sweeps >= request.max_sweeps
}

/// The most plain sweeps a request may ask for: a bound on how long one
/// request can hold the shared solver (converged solves take tens).
pub const MAX_SWEEPS: u32 = 10_000;

/// Value iteration on some hardware. Tables live in the backend (host memory
/// for the CPU, device buffers for a GPU), addressed by [`TableId`].
pub trait Backend {
    /// The backend's kind (`cpu`, `wgpu`), for records: results do not depend
    /// on anything else about it.
    fn name(&self) -> &'static str;

    /// What it runs on, in more detail, for logs and benchmarks.
    fn describe(&self) -> String;

    /// The GPU adapter it runs on, if it runs on one, for benchmarks.
    fn adapter(&self) -> Option<String> {
        None
    }

    /// Solves each `(id, request)` and keeps its table under `id`. The requests
    /// of one batch are independent: none names another's table.
    fn solve_batch(&mut self, jobs: &[(TableId, &SolveRequest)]) -> Result<Vec<SolveStats>, SolveError> {
        let stats = self.solve_until(jobs, None)?;
        Ok(stats
            .into_iter()
            .map(|s| s.expect("with no deadline every solve finishes"))
            .collect())
    }

    /// [`Backend::solve_batch`] with a deadline, so that one long solve
    /// cannot hold the shared solver from everyone else: a solve still
    /// running at `until` pauses at the end of its cycle (a plain sweep and
    /// its evaluations) and answers `None`; the backend keeps it under its
    /// id, with the memory it holds, and the next call naming that id goes
    /// on from there, to the same table as a solve never paused. Every call
    /// runs each solve one cycle at least, so each makes progress.
    /// [`Backend::remove`] drops a paused solve.
    fn solve_until(
        &mut self,
        jobs: &[(TableId, &SolveRequest)],
        until: Option<Instant>,
    ) -> Result<Vec<Option<SolveStats>>, SolveError>;

    /// `Q` and the policy at `states` of the table `id`, which `request` made.
    #[allow(clippy::type_complexity)]
    fn query(
        &self,
        id: TableId,
        request: &SolveRequest,
        states: &[u32],
    ) -> Result<(Vec<[f32; 5]>, Vec<[f32; 5]>), SolveError>;

    /// A copy of table `id`: its values, one per valid state (in
    /// [`Model::valid`] order), and its policy, five per valid state.
    fn read_table(&self, id: TableId) -> Result<(Vec<f32>, Vec<f32>), SolveError>;

    /// The bytes table `id` occupies, if held.
    fn table_bytes(&self, id: TableId) -> Option<usize>;

    /// Frees table `id`, or the paused solve of that id.
    fn remove(&mut self, id: TableId);

    /// State backups done so far, for benchmarks, in full backups (one state,
    /// all 25 joint actions): an evaluation backup (5 joint actions) counts a fifth.
    fn backups(&self) -> u64;

    /// The layout's precomputed model (its valid states, its rewards).
    fn model(&self) -> &Model;
}

/// What a backend holds between calls, by id: its solved tables (`T`, on
/// whatever memory it solves in), and the solves a deadline paused (`P`,
/// their buffers and how far they got).
pub(crate) struct Held<T, P> {
    /// The solved tables.
    pub tables: HashMap<TableId, T>,
    /// The paused solves, to go on when a call names them again.
    pub paused: HashMap<TableId, P>,
}

impl<T, P> Held<T, P> {
    /// Nothing held.
    pub fn new() -> Held<T, P> {
        Held {
            tables: HashMap::new(),
            paused: HashMap::new(),
        }
    }

    /// Drops table `id`, or the paused solve of that id.
    pub fn remove(&mut self, id: TableId) {
        self.tables.remove(&id);
        self.paused.remove(&id);
    }
}

/// How one solve of a group ended.
pub(crate) enum Outcome<T, P> {
    /// Solved: its table and stats.
    Done(T, SolveStats),
    /// Stopped at the deadline, to go on later.
    Paused(P),
}

/// A backend that runs a batch in groups of solves that fit its memory
/// together: what differs between backends, for the shape of
/// [`Backend::solve_until`] they share ([`solve_in_groups`]).
pub(crate) trait GroupBackend: Backend {
    /// A solved table, as the backend keeps it.
    type Table;
    /// A paused solve, as the backend keeps it.
    type Paused;

    /// Its tables and paused solves.
    fn held(&self) -> &Held<Self::Table, Self::Paused>;

    /// The same, to change.
    fn held_mut(&mut self) -> &mut Held<Self::Table, Self::Paused>;

    /// How many of `jobs`, from the first, go in the next group (one at
    /// least), or why not even the first can run.
    fn group_len(&self, jobs: &[(TableId, &SolveRequest)]) -> Result<usize, SolveError>;

    /// Runs a group, each solve new or resumed (`resumed`, in the group's
    /// order), until `until`; returns how each one ended, in order.
    #[allow(clippy::type_complexity)]
    fn solve_group(
        &mut self,
        group: &[(TableId, &SolveRequest)],
        resumed: Vec<Option<Self::Paused>>,
        until: Option<Instant>,
    ) -> Result<Vec<Outcome<Self::Table, Self::Paused>>, SolveError>;
}

/// [`Backend::solve_until`] of a [`GroupBackend`]: every new request checked
/// first, then the batch group by group, each solved table and paused solve
/// kept under its id. A batch fails whole: the tables and paused solves of
/// the groups before the one that failed are dropped.
pub(crate) fn solve_in_groups<B: GroupBackend>(
    backend: &mut B,
    jobs: &[(TableId, &SolveRequest)],
    until: Option<Instant>,
) -> Result<Vec<Option<SolveStats>>, SolveError> {
    let held = backend.held();
    for (id, request) in jobs {
        if !held.paused.contains_key(id) {
            check_request(request, backend.model(), |t| held.tables.contains_key(&t))?;
        }
    }
    let mut stats = Vec::with_capacity(jobs.len());
    let mut start = 0;
    while start < jobs.len() {
        let outcomes = match next_group(backend, &jobs[start..], until) {
            Ok(outcomes) => outcomes,
            Err(e) => {
                // A batch fails whole: drop the tables and paused solves it made.
                for (done, _) in &jobs[..start] {
                    backend.held_mut().remove(*done);
                }
                return Err(e);
            }
        };
        let len = outcomes.len();
        let held = backend.held_mut();
        for ((id, _), outcome) in jobs[start..].iter().zip(outcomes) {
            match outcome {
                Outcome::Done(table, s) => {
                    held.tables.insert(*id, table);
                    stats.push(Some(s));
                }
                Outcome::Paused(job) => {
                    held.paused.insert(*id, job);
                    stats.push(None);
                }
            }
        }
        start += len;
    }
    Ok(stats)
}

/// Runs the next group of `jobs` (from the first), its paused solves taken
/// back to go on; returns how each of the group's solves ended.
#[allow(clippy::type_complexity)]
fn next_group<B: GroupBackend>(
    backend: &mut B,
    jobs: &[(TableId, &SolveRequest)],
    until: Option<Instant>,
) -> Result<Vec<Outcome<B::Table, B::Paused>>, SolveError> {
    let group = &jobs[..backend.group_len(jobs)?];
    let resumed = group
        .iter()
        .map(|(id, _)| backend.held_mut().paused.remove(id))
        .collect();
    backend.solve_group(group, resumed, until)
}
