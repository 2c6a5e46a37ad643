//! What a robot asks of the solver, and what it gets back, and the checks a
//! request passes before any backend solves it.

use std::hash::Hasher;

use crate::backend::{MAX_SWEEPS, SolveError};
use crate::bellman::Model;

#[cfg(feature = "process")]
use bus_schemas::{MAX_MIXTURE, MAX_QUERY, SCHEMA_VERSION, SolveRequestMsg};

/// A solved table's address: the content hash of the request that made it, so
/// asking the same thing twice finds the same table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TableId(pub u64);

/// How the planning robot models the other robot's action.
#[derive(Clone, Debug, PartialEq)]
pub enum Opponent {
    /// Uniformly at random (level 0).
    Uniform,
    /// `ψ̄_j(a|s) = Σ_h w_h ψ_j^h(a|s)`: a weighted mixture of solved policy
    /// tables of the other robot. Weights are non-negative and sum to 1.
    Mixture(Vec<(f32, TableId)>),
}

/// One value-iteration problem (docs/design.md §7).
#[derive(Clone, Debug, PartialEq)]
pub struct SolveRequest {
    /// The planning robot, 0 or 1: its action is the one maximised.
    pub robot: u8,
    /// The state part `R̂` of its reward, as coefficients of `b(·, g, k)`.
    pub reward: [f32; 6],
    /// The cost of one of its moves.
    pub move_cost: f32,
    /// Its model of the other robot.
    pub opponent: Opponent,
    /// A table to start the values from (the same robot-model's last tick).
    pub warm_start: Option<TableId>,
    /// Stop when `max|ΔV| < tol` ...
    pub tol: f32,
    /// ... or after this many sweeps.
    pub max_sweeps: u32,
    /// The dense state indices whose Q and policy the caller wants back.
    pub query_states: Vec<u32>,
}

/// The answer to one [`SolveRequest`].
#[derive(Clone, Debug, PartialEq)]
pub struct SolveResult {
    /// The solved table (values and Boltzmann policy), for later requests.
    pub table: TableId,
    /// `Q(s, a)` for each query state, actions 0..4.
    pub q: Vec<[f32; 5]>,
    /// The table's Boltzmann policy `ψ(a|s)` at each query state.
    pub policy: Vec<[f32; 5]>,
    /// Sweeps the solve took (when it was computed).
    pub sweeps: u32,
    /// `max|ΔV|` of its last sweep.
    pub residual: f32,
    /// Whether the table was already there (the cache answered).
    pub cached: bool,
}

impl SolveRequest {
    /// The content hash of everything that determines the table (all but the
    /// query states): equal requests made the same table.
    pub fn table_id(&self) -> TableId {
        let mut h = Fnv1a::default();
        h.write_u8(self.robot);
        self.reward.iter().for_each(|c| h.write_u32(c.to_bits()));
        h.write_u32(self.move_cost.to_bits());
        match &self.opponent {
            Opponent::Uniform => h.write_u8(0),
            Opponent::Mixture(parts) => {
                h.write_u8(1);
                h.write_usize(parts.len());
                for (w, id) in parts {
                    h.write_u32(w.to_bits());
                    h.write_u64(id.0);
                }
            }
        }
        match self.warm_start {
            None => h.write_u8(0),
            Some(id) => {
                h.write_u8(1);
                h.write_u64(id.0);
            }
        }
        h.write_u32(self.tol.to_bits());
        h.write_u32(self.max_sweeps);
        TableId(h.finish())
    }

    /// The request without its warm start: what a solver that no longer holds
    /// the warm start solves (and names its answer after).
    pub fn cold(&self) -> SolveRequest {
        SolveRequest {
            warm_start: None,
            ..self.clone()
        }
    }
}

/// FNV-1a, 64-bit: a fixed hash, the same in every process and every build.
struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Hasher for Fnv1a {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
}

/// Checks a request against a layout's model and the tables a backend holds
/// (`held`): what every backend runs before solving a new request (public
/// for the fuzz targets in `fuzz/`).
pub fn check_request(r: &SolveRequest, model: &Model, held: impl Fn(TableId) -> bool) -> Result<(), SolveError> {
    let bad = |m: String| Err(SolveError::Invalid(m));
    if r.robot > 1 {
        return bad(format!("robot {} is not 0 or 1", r.robot));
    }
    if !(r.tol >= 0.0 && r.tol.is_finite() && (1..=MAX_SWEEPS).contains(&r.max_sweeps)) {
        return bad(format!(
            "tolerance {} and sweep cap {} must be >= 0 and in 1..={}",
            r.tol, r.max_sweeps, MAX_SWEEPS
        ));
    }
    if r.reward.iter().chain([&r.move_cost]).any(|c| !c.is_finite()) {
        return bad("reward coefficients must be finite".into());
    }
    let known = |id: TableId| {
        if held(id) {
            Ok(())
        } else {
            Err(SolveError::UnknownTable(id.0))
        }
    };
    if let Opponent::Mixture(parts) = &r.opponent {
        if parts.is_empty() || parts.iter().any(|(w, _)| !(*w >= 0.0 && w.is_finite())) {
            return bad("mixture weights must be finite, non-negative, and at least one".into());
        }
        for (_, id) in parts {
            known(*id)?;
        }
    }
    if let Some(id) = r.warm_start {
        known(id)?;
    }
    if let Some(s) = r.query_states.iter().find(|&&s| model.position(s).is_none()) {
        return bad(format!("query state {s} is not a valid state of the layout"));
    }
    Ok(())
}

/// Why a batch off `lsmdp/solver/solve` is not requests this solver reads:
/// the batch is refused whole, with this line.
#[cfg(feature = "process")]
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// A message of another schema version than this solver's.
    #[error("schema version {found} (this solver speaks {})", SCHEMA_VERSION)]
    Schema {
        /// The version the message carries.
        found: u32,
    },
    /// A robot other than 0 or 1, or more mixture parts or query states
    /// than a message holds.
    #[error("robot {robot}, mixture of {mixture}, {query} query states")]
    OutOfRange {
        /// The robot the message names.
        robot: u32,
        /// Its mixture length.
        mixture: usize,
        /// Its query length.
        query: usize,
    },
}

/// The wire requests as the library's, checked: how `lsmdp-solver` reads a
/// batch off `lsmdp/solver/solve` (here, not in the binary, so the fuzz
/// targets in `fuzz/` run the same code).
#[cfg(feature = "process")]
pub fn decode(batch: &[SolveRequestMsg]) -> Result<Vec<SolveRequest>, DecodeError> {
    batch
        .iter()
        .map(|m| {
            if m.schema != SCHEMA_VERSION {
                return Err(DecodeError::Schema { found: m.schema });
            }
            let (mixture, query) = (m.mixture_len as usize, m.query_len as usize);
            if mixture > MAX_MIXTURE || query > MAX_QUERY || m.robot > 1 {
                return Err(DecodeError::OutOfRange {
                    robot: m.robot,
                    mixture,
                    query,
                });
            }
            let opponent = match mixture {
                0 => Opponent::Uniform,
                n => Opponent::Mixture(
                    (0..n)
                        .map(|i| (m.mixture_weights[i], TableId(m.mixture_tables[i])))
                        .collect(),
                ),
            };
            Ok(SolveRequest {
                robot: m.robot as u8,
                reward: m.reward,
                move_cost: m.move_cost,
                opponent,
                warm_start: (m.has_warm_start != 0).then_some(TableId(m.warm_start)),
                tol: m.tol,
                max_sweeps: m.max_sweeps,
                query_states: m.query[..query].to_vec(),
            })
        })
        .collect()
}
