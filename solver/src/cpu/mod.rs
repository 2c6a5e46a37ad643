//! The CPU backend: modified policy iteration (the schedule of
//! [`crate::backend::evaluations_between_sweeps`]) over the valid states, [`LANES`] states at
//! a time, in parallel chunks on a rayon pool. Every sweep is Jacobi: a
//! state's new value depends only on the previous sweep's `U`, so the result
//! is bit-identical whatever the thread count. Next states come from each
//! state's move code ([`crate::moves`]), read once per layout.
//!
//! Memory is bounded: a batch runs in groups whose scratch fits beside the
//! tables held, within the backend's limit (by default the memory the
//! machine has available), and a solve that cannot fit even alone is
//! refused with one line naming the sizes.
//!
//! Here: the backend, its memory and its tables; one solve from start to
//! end in `solve`, the sweeps of lanes of states in `kernel`.

mod kernel;
mod solve;

use std::sync::Arc;
use std::time::Instant;

use world::Layout;

use crate::backend::{
    Backend, GroupBackend, Held, Outcome, SolveError, SolveStats, over_memory_limit, solve_in_groups,
};
use crate::bellman::{Model, UNIFORM, mix};
use crate::lanes::LANES;
use crate::moves::{Greedy, MoveDeltas, encode_all};
use crate::request::{Opponent, SolveRequest, TableId};

/// States per parallel work item.
const CHUNK: usize = 64 * LANES;

/// A solved table: the values and the Boltzmann policy, one entry per valid
/// state (in [`Model::valid`] order).
pub(crate) struct Table {
    values: Vec<f32>,
    /// Five probabilities per state.
    policy: Vec<f32>,
}

/// Value iteration on the host's cores.
pub struct CpuBackend {
    model: Model,
    deltas: MoveDeltas,
    /// The valid states, padded to whole lanes with copies of the last.
    states: Vec<u32>,
    /// Their move codes, padded alike.
    codes: Vec<u32>,
    /// Where each chunk's states begin in the dense index (the first at 0),
    /// so a sweep can hand each chunk its own part of the dense `U` it writes.
    chunk_starts: Vec<usize>,
    /// Its tables, and the solves stopped at a round's deadline, to go on
    /// when asked again.
    held: Held<Table, Job>,
    pool: rayon::ThreadPool,
    memory_limit: Option<u64>,
    /// Joint actions backed up so far (25 per full state backup).
    joint_actions: u64,
}

/// One solve while it runs, or while it waits to go on (paused between two
/// cycles of plain sweep and evaluations). Per-state arrays are padded like
/// [`CpuBackend::states`].
pub(crate) struct Job {
    request: SolveRequest,
    /// `ψ̄` by action then state (five runs of padded length), or `None` for
    /// uniform; shared by the jobs of one opponent model.
    psi: Option<Arc<[f32]>>,
    /// `R̂` at every state.
    rewards: Vec<f32>,
    values: Vec<f32>,
    /// The greedy action of the last plain sweep, packed with its clash bits.
    greedy: Vec<Greedy>,
    /// Its offset in the dense index.
    own: Vec<u32>,
    /// `U = R̂ + γ V`, dense (successors are looked up by state index): the
    /// sweep reads `u` and writes `u_next`, then they swap.
    u: Vec<f32>,
    u_next: Vec<f32>,
    stats: SolveStats,
    joint_actions: u64,
}

impl CpuBackend {
    /// A backend for `layout` on `threads` threads (0: one per core), whose
    /// memory limit is what the machine has available.
    pub fn new(layout: &Layout, threads: usize) -> Result<CpuBackend, SolveError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| SolveError::Invalid(format!("cannot start {threads} threads: {e}")))?;
        let (model, codes) = pool.install(|| {
            let model = Model::new(layout);
            let codes = encode_all(layout, model.valid());
            (model, codes)
        });
        let padded = model.valid().len().div_ceil(LANES) * LANES;
        let pad = |v: &[u32]| -> Vec<u32> {
            let mut out = v.to_vec();
            out.resize(padded, v.last().copied().unwrap_or(0));
            out
        };
        let states = pad(model.valid());
        let codes = pad(&codes);
        let chunk_starts = (0..padded.div_ceil(CHUNK))
            .map(|c| if c == 0 { 0 } else { states[c * CHUNK] as usize })
            .collect();
        Ok(CpuBackend {
            deltas: MoveDeltas::new(layout),
            model,
            states,
            codes,
            chunk_starts,
            held: Held::new(),
            pool,
            memory_limit: available_memory(),
            joint_actions: 0,
        })
    }

    /// Sets the memory the backend may hold (tables, scratch and the
    /// layout's data); `None` for no limit.
    pub fn set_memory_limit(&mut self, bytes: Option<u64>) {
        self.memory_limit = bytes;
    }

    /// Threads in the pool.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Bytes held: the layout's data, every table and every paused solve.
    pub fn memory_in_use(&self) -> u64 {
        let layout = 4 * (self.model.valid().len() + self.states.len() + self.codes.len());
        let tables: usize = self
            .held
            .tables
            .values()
            .map(|t| 4 * (t.values.len() + t.policy.len()))
            .sum();
        let paused: u64 = self
            .held
            .paused
            .values()
            .map(|job| self.job_bytes() + job.psi.as_ref().map_or(0, |_| self.mixture_bytes()))
            .sum();
        (layout + tables + 8 * self.chunk_starts.len()) as u64 + paused
    }

    fn table(&self, id: TableId) -> Result<&Table, SolveError> {
        self.held.tables.get(&id).ok_or(SolveError::UnknownTable(id.0))
    }

    /// Bytes one solve allocates: its scratch and its table.
    fn job_bytes(&self) -> u64 {
        let (n, padded) = (self.model.valid().len() as u64, self.states.len() as u64);
        let dense = u64::from(self.model.layout().num_states());
        // rewards, values, greedy actions and their offsets; two dense U; the policy it keeps.
        13 * padded + 8 * dense + 20 * n
    }

    /// Bytes one opponent mixture takes.
    fn mixture_bytes(&self) -> u64 {
        20 * self.states.len() as u64
    }
}

/// `Σ_h w_h ψ_h(·|s)` at valid position `pos`, summed in the mixture's order.
fn mix_at(tables: &[(f32, &Table)], pos: usize) -> [f32; 5] {
    mix(tables.iter().map(|(w, t)| (*w, &t.policy[pos * 5..pos * 5 + 5])))
}

/// The memory this machine has available now (Linux's `MemAvailable`), if known.
pub fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib << 10)
}

impl Backend for CpuBackend {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn describe(&self) -> String {
        format!("cpu ({} threads)", self.threads())
    }

    fn solve_until(
        &mut self,
        batch: &[(TableId, &SolveRequest)],
        until: Option<Instant>,
    ) -> Result<Vec<Option<SolveStats>>, SolveError> {
        solve_in_groups(self, batch, until)
    }

    fn query(
        &self,
        id: TableId,
        request: &SolveRequest,
        states: &[u32],
    ) -> Result<(Vec<[f32; 5]>, Vec<[f32; 5]>), SolveError> {
        let table = self.table(id)?;
        let mut qs = Vec::with_capacity(states.len());
        let mut policies = Vec::with_capacity(states.len());
        for (&s, pos) in states.iter().zip(self.model.positions(states)?) {
            let psi = match &request.opponent {
                Opponent::Uniform => UNIFORM,
                Opponent::Mixture(parts) => {
                    let tables = parts
                        .iter()
                        .map(|(w, t)| Ok((*w, self.table(*t)?)))
                        .collect::<Result<Vec<_>, SolveError>>()?;
                    mix_at(&tables, pos)
                }
            };
            let value = |s2: u32| table.values[self.model.position(s2).expect("successors are valid")];
            qs.push(self.model.q_at(s, request, &psi, value));
            policies.push(table.policy[pos * 5..pos * 5 + 5].try_into().expect("five actions"));
        }
        Ok((qs, policies))
    }

    fn read_table(&self, id: TableId) -> Result<(Vec<f32>, Vec<f32>), SolveError> {
        let t = self.table(id)?;
        Ok((t.values.clone(), t.policy.clone()))
    }

    fn table_bytes(&self, id: TableId) -> Option<usize> {
        self.held.tables.get(&id).map(|t| (t.values.len() + t.policy.len()) * 4)
    }

    fn remove(&mut self, id: TableId) {
        self.held.remove(id);
    }

    fn backups(&self) -> u64 {
        self.joint_actions / 25
    }

    fn model(&self) -> &Model {
        &self.model
    }
}

impl GroupBackend for CpuBackend {
    type Table = Table;
    type Paused = Job;

    fn held(&self) -> &Held<Table, Job> {
        &self.held
    }

    fn held_mut(&mut self) -> &mut Held<Table, Job> {
        &mut self.held
    }

    /// The longest run of `jobs` from the first that fits the memory limit
    /// beside what is held, or the one line saying why not even one fits.
    fn group_len(&self, jobs: &[(TableId, &SolveRequest)]) -> Result<usize, SolveError> {
        let Some(limit) = self.memory_limit else {
            return Ok(jobs.len());
        };
        let held = self.memory_in_use();
        let mut mixtures: Vec<&Opponent> = Vec::new();
        let mut bytes = 0;
        for (k, (id, r)) in jobs.iter().enumerate() {
            if self.held.paused.contains_key(id) {
                continue; // its memory is held already
            }
            let mut need = self.job_bytes();
            if r.opponent != Opponent::Uniform && !mixtures.contains(&&r.opponent) {
                need += self.mixture_bytes();
            }
            if held + bytes + need > limit {
                if k > 0 {
                    return Ok(k);
                }
                return Err(over_memory_limit(
                    need,
                    held,
                    self.held.tables.len(),
                    limit,
                    "host",
                    "--memory-mib",
                ));
            }
            bytes += need;
            if r.opponent != Opponent::Uniform && !mixtures.contains(&&r.opponent) {
                mixtures.push(&r.opponent);
            }
        }
        Ok(jobs.len())
    }

    fn solve_group(
        &mut self,
        group: &[(TableId, &SolveRequest)],
        resumed: Vec<Option<Job>>,
        until: Option<Instant>,
    ) -> Result<Vec<Outcome<Table, Job>>, SolveError> {
        let ran = self.run_group(group, resumed, until);
        self.joint_actions += ran.iter().map(|(_, joint)| joint).sum::<u64>();
        Ok(ran.into_iter().map(|(outcome, _)| outcome).collect())
    }
}
