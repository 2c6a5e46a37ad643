//! The caching front every caller talks to: [`Solver`] hashes each request,
//! answers repeats from the tables it holds, sends the rest to its backend as
//! one batch, and evicts the least recently used tables over a memory budget.

use std::collections::HashMap;
use std::time::Instant;

use crate::backend::{Backend, SolveError};
use crate::request::{Opponent, SolveRequest, SolveResult, TableId};

/// Counters since the solver started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SolverStats {
    /// Solve requests received.
    pub requests: u64,
    /// Of those, answered by a table already held.
    pub cached: u64,
    /// Plain sweeps run by the backend.
    pub sweeps: u64,
    /// Evaluation sweeps run by the backend between them.
    pub evaluations: u64,
    /// Tables evicted for the memory budget.
    pub evicted: u64,
}

struct Entry {
    sweeps: u32,
    residual: f32,
    bytes: usize,
    last_used: u64,
}

/// A backend behind a content-addressed table cache with a memory budget.
pub struct Solver<B: Backend> {
    backend: B,
    entries: HashMap<TableId, Entry>,
    /// Solves the backend paused at a deadline, with the tables each reads
    /// (kept from eviction until it is answered or abandoned).
    paused: HashMap<TableId, Vec<TableId>>,
    budget_bytes: usize,
    clock: u64,
    stats: SolverStats,
}

/// The default table-memory budget: 2 GiB (about 500 small-world tables, 20
/// medium-world ones, one of the paper world's).
pub const DEFAULT_BUDGET_BYTES: usize = 2 << 30;

impl<B: Backend> Solver<B> {
    /// A solver over `backend` keeping at most `budget_bytes` of tables
    /// (tables used by the batch in flight are never evicted).
    pub fn new(backend: B, budget_bytes: usize) -> Solver<B> {
        Solver {
            backend,
            entries: HashMap::new(),
            paused: HashMap::new(),
            budget_bytes,
            clock: 0,
            stats: SolverStats::default(),
        }
    }

    /// The backend, for its description and counters.
    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// Counters since start.
    pub fn stats(&self) -> SolverStats {
        self.stats
    }

    /// Bytes of tables held.
    pub fn table_bytes(&self) -> usize {
        self.entries.values().map(|e| e.bytes).sum()
    }

    /// Answers a batch of independent requests, in order. A warm start is
    /// a hint: one no longer held (evicted, or lost with a restarted solver)
    /// is dropped and that solve starts cold, its answer naming the table of
    /// the request without it. A mixture of unknown tables is an error.
    pub fn solve_batch(&mut self, requests: &[SolveRequest]) -> Result<Vec<SolveResult>, SolveError> {
        let results = self.solve_until(requests, None)?;
        Ok(results
            .into_iter()
            .map(|r| r.expect("with no deadline every solve finishes"))
            .collect())
    }

    /// [`Solver::solve_batch`] with a deadline (see [`Backend::solve_until`]):
    /// a request whose solve is still running at `until` answers `None`, and
    /// asking it again goes on with that solve, to the answer it would have
    /// had; [`Solver::abandon`] drops it instead.
    pub fn solve_until(
        &mut self,
        requests: &[SolveRequest],
        until: Option<Instant>,
    ) -> Result<Vec<Option<SolveResult>>, SolveError> {
        self.clock += 1;
        let requests: Vec<SolveRequest> = requests
            .iter()
            .map(|r| match r.warm_start {
                Some(id) if !self.entries.contains_key(&id) => r.cold(),
                _ => r.clone(),
            })
            .collect();
        let requests = &requests[..];
        let ids: Vec<TableId> = requests.iter().map(SolveRequest::table_id).collect();
        for r in requests {
            self.touch_inputs(r)?;
        }
        let mut fresh: Vec<(TableId, &SolveRequest)> = Vec::new();
        for (id, r) in ids.iter().zip(requests) {
            if !self.entries.contains_key(id) && !fresh.iter().any(|(f, _)| f == id) {
                fresh.push((*id, r));
            }
        }
        let stats = match self.backend.solve_until(&fresh, until) {
            Err(SolveError::OutOfMemory(_)) if self.evict_unused() > 0 => self.backend.solve_until(&fresh, until)?,
            answer => answer?,
        };
        for ((id, r), s) in fresh.iter().zip(&stats) {
            let Some(s) = s else {
                self.paused.insert(*id, inputs(r).collect());
                continue;
            };
            self.paused.remove(id);
            let bytes = self.backend.table_bytes(*id).unwrap_or(0);
            self.stats.sweeps += u64::from(s.sweeps);
            self.stats.evaluations += u64::from(s.evaluations);
            self.entries.insert(
                *id,
                Entry {
                    sweeps: s.sweeps,
                    residual: s.residual,
                    bytes,
                    last_used: self.clock,
                },
            );
        }
        let mut results = Vec::with_capacity(requests.len());
        for (i, (id, r)) in ids.iter().zip(requests).enumerate() {
            if self.paused.contains_key(id) {
                results.push(None);
                continue;
            }
            let first_fresh = fresh.iter().position(|(f, _)| f == id);
            let cached = match first_fresh {
                Some(_) => ids[..i].contains(id),
                None => true,
            };
            let (q, policy) = self.backend.query(*id, r, &r.query_states)?;
            let entry = self.entries.get_mut(id).expect("just solved or held");
            entry.last_used = self.clock;
            results.push(Some(SolveResult {
                table: *id,
                q,
                policy,
                sweeps: entry.sweeps,
                residual: entry.residual,
                cached,
            }));
        }
        self.stats.requests += results.iter().flatten().count() as u64;
        self.stats.cached += results.iter().flatten().filter(|r| r.cached).count() as u64;
        self.evict();
        Ok(results)
    }

    /// Drops the paused solves of `requests` (their client left), freeing
    /// what they hold.
    pub fn abandon(&mut self, requests: &[SolveRequest]) {
        for r in requests {
            for id in [r.table_id(), r.cold().table_id()] {
                if self.paused.remove(&id).is_some() {
                    self.backend.remove(id);
                }
            }
        }
    }

    /// Marks the tables a request reads as in use, or fails if one is missing.
    fn touch_inputs(&mut self, r: &SolveRequest) -> Result<(), SolveError> {
        for id in inputs(r) {
            let entry = self.entries.get_mut(&id).ok_or(SolveError::UnknownTable(id.0))?;
            entry.last_used = self.clock;
        }
        Ok(())
    }

    /// Whether table `id` may be evicted: not used by the batch in flight,
    /// nor read by a paused solve.
    fn evictable(&self, id: TableId, e: &Entry) -> bool {
        e.last_used < self.clock && !self.paused.values().any(|reads| reads.contains(&id))
    }

    /// Evicts every table that may be; returns how many.
    fn evict_unused(&mut self) -> usize {
        let unused: Vec<TableId> = self
            .entries
            .iter()
            .filter(|(id, e)| self.evictable(**id, e))
            .map(|(id, _)| *id)
            .collect();
        for id in &unused {
            self.drop_table(*id);
        }
        unused.len()
    }

    /// Frees table `id`; returns the bytes it held.
    fn drop_table(&mut self, id: TableId) -> usize {
        self.backend.remove(id);
        self.stats.evicted += 1;
        self.entries.remove(&id).map_or(0, |e| e.bytes)
    }

    fn evict(&mut self) {
        let mut held = self.table_bytes();
        while held > self.budget_bytes {
            let oldest = self
                .entries
                .iter()
                .filter(|(id, e)| self.evictable(**id, e))
                .min_by_key(|(id, e)| (e.last_used, **id))
                .map(|(id, _)| *id);
            let Some(id) = oldest else { break };
            held -= self.drop_table(id);
        }
    }
}

/// The tables a request reads: its opponent's mixture and its warm start.
fn inputs(r: &SolveRequest) -> impl Iterator<Item = TableId> + '_ {
    let mixture = match &r.opponent {
        Opponent::Uniform => &[][..],
        Opponent::Mixture(parts) => &parts[..],
    };
    mixture.iter().map(|(_, id)| *id).chain(r.warm_start)
}
