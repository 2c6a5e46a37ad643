//! Planner flags, shared by `lsmdp play`, `solve`, `bench`, `run` and the
//! agent process.

use clap::ValueEnum;
use solver::reward::{BETA, GAMMA, MOVE_COST};
use solver::solver::DEFAULT_BUDGET_BYTES;
use solver::{BackendChoice, BackendOptions};
use world::flag::{self, FlagValueError};
use world::record::Parameters;

use crate::social::PlannerConfig;

/// Value-iteration and threading flags (also the `[planner]` of launch files).
#[derive(clap::Args, Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerArgs {
    /// Value iteration stops when max|ΔV| < TOL ...
    #[arg(long, default_value_t = PlannerConfig::default().tol, value_parser = parse_tol)]
    pub tol: f32,
    /// ... or after this many sweeps.
    #[arg(long, default_value_t = PlannerConfig::default().max_sweeps, value_parser = parse_max_sweeps)]
    pub max_sweeps: u32,
    /// Solver threads (0: one per core; at most the machine's cores).
    #[arg(long, default_value_t = 0, value_parser = solver::parse_threads)]
    pub threads: usize,
    /// The solver backend: auto (a real GPU if there is one, else the CPU), cpu or wgpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Host memory the CPU backend may hold (tables, a batch's scratch, the layout's data), in MiB [default: what the machine has available].
    #[arg(long, value_name = "MIB", value_parser = solver::parse_mib)]
    pub memory_mib: Option<u64>,
    /// Solved tables the solver keeps for warm starts and repeats, in MiB; the least recently used beyond it are dropped [default: 2048; bench scaling: half of the memory limit; eval: half of what is available, at most 12 GiB].
    #[arg(long, value_name = "MIB", value_parser = solver::parse_mib)]
    pub cache_mib: Option<u64>,
}

/// Pruning flags (`play` and `run`; `solve` is exact; the `[pruning]` of launch files).
#[derive(clap::Args, Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PruneArgs {
    /// Hypotheses whose posterior falls below this are pruned.
    #[arg(long, default_value_t = PlannerConfig::default().prune_threshold, value_parser = parse_probability)]
    pub prune: f64,
    /// At most this many hypotheses per belief node are kept (ties at the cut too; 48 = all).
    #[arg(long, default_value_t = PlannerConfig::default().top_k as u64, value_parser = parse_top_k)]
    pub top_k: u64,
}

impl Default for PlannerArgs {
    fn default() -> PlannerArgs {
        let c = PlannerConfig::default();
        PlannerArgs {
            tol: c.tol,
            max_sweeps: c.max_sweeps,
            threads: 0,
            backend: BackendChoice::Auto,
            memory_mib: None,
            cache_mib: None,
        }
    }
}

impl Default for PruneArgs {
    fn default() -> PruneArgs {
        let c = PlannerConfig::default();
        PruneArgs {
            prune: c.prune_threshold,
            top_k: c.top_k as u64,
        }
    }
}

impl PlannerArgs {
    /// The planner settings, exact (no pruning) unless `prune` is given.
    pub fn config(&self, prune: Option<&PruneArgs>) -> PlannerConfig {
        let exact = PlannerConfig {
            tol: self.tol,
            max_sweeps: self.max_sweeps,
            ..PlannerConfig::default()
        }
        .exact();
        match prune {
            None => exact,
            Some(p) => PlannerConfig {
                prune_threshold: p.prune,
                top_k: usize::try_from(p.top_k).unwrap_or(usize::MAX),
                ..exact
            },
        }
    }

    /// Checks values that did not come through the flags' parsers (a launch
    /// file's `[planner]`) by the same rules.
    pub fn check(&self) -> Result<(), FieldValueError> {
        check_field("planner", "tol", self.tol, parse_tol)?;
        check_field("planner", "max_sweeps", self.max_sweeps, parse_max_sweeps)?;
        check_field("planner", "threads", self.threads, solver::parse_threads)?;
        for (name, mib) in [("memory_mib", self.memory_mib), ("cache_mib", self.cache_mib)] {
            if let Some(m) = mib {
                check_field("planner", name, m, solver::parse_mib)?;
            }
        }
        Ok(())
    }

    /// The flags again, as arguments for a child process.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = vec![
            "--tol".into(),
            self.tol.to_string(),
            "--max-sweeps".into(),
            self.max_sweeps.to_string(),
        ];
        args.extend(self.solver_args());
        args
    }

    /// The flags the solver process takes: threads, backend and memory.
    pub fn solver_args(&self) -> Vec<String> {
        let backend = self.backend.to_possible_value().expect("no skipped variants");
        let mut args = vec![
            "--threads".into(),
            self.threads.to_string(),
            "--backend".into(),
            backend.get_name().to_string(),
        ];
        if let Some(mib) = self.memory_mib {
            args.extend(["--memory-mib".into(), mib.to_string()]);
        }
        if let Some(mib) = self.cache_mib {
            args.extend(["--cache-mib".into(), mib.to_string()]);
        }
        args
    }

    /// The bytes of solved tables the solver keeps, by `--cache-mib`.
    pub fn cache_bytes(&self) -> usize {
        self.cache_mib
            .map_or(DEFAULT_BUDGET_BYTES, |m| usize::try_from(m << 20).unwrap_or(usize::MAX))
    }

    /// An in-process solver for `layout` on the chosen backend (`play`,
    /// `solve`, the benchmarks).
    pub fn local_solver(
        &self,
        layout: &world::Layout,
    ) -> Result<solver::Solver<Box<dyn solver::Backend>>, solver::SolveError> {
        let backend = solver::open_backend(self.backend, layout, self.backend_options())?;
        Ok(solver::Solver::new(backend, self.cache_bytes()))
    }

    /// What the solver may use of the machine, by these flags.
    pub fn backend_options(&self) -> BackendOptions {
        BackendOptions {
            threads: self.threads,
            memory_bytes: self.memory_mib.map(|m| m << 20),
            device: Default::default(),
        }
    }
}

impl PruneArgs {
    /// Checks values that did not come through the flags' parsers (a launch
    /// file's `[pruning]`) by the same rules.
    pub fn check(&self) -> Result<(), FieldValueError> {
        check_field("pruning", "prune", self.prune, parse_probability)?;
        check_field("pruning", "top_k", self.top_k, parse_top_k)
    }

    /// The flags again, as arguments for a child process.
    pub fn to_args(&self) -> Vec<String> {
        vec![
            "--prune".into(),
            self.prune.to_string(),
            "--top-k".into(),
            self.top_k.to_string(),
        ]
    }
}

impl PlannerConfig {
    /// What a record's header says of these settings, solving on `backend`.
    pub fn record_parameters(&self, backend: &str) -> Parameters {
        Parameters {
            gamma: GAMMA,
            beta: BETA,
            move_cost: MOVE_COST,
            tol: self.tol,
            max_sweeps: self.max_sweeps,
            prune_threshold: self.prune_threshold,
            top_k: self.top_k as u64,
            backend: backend.to_string(),
        }
    }
}

fn parse_tol(text: &str) -> Result<f32, FlagValueError> {
    flag::number(
        text,
        |t: &f32| t.is_finite() && *t >= 0.0,
        "a tolerance (a number >= 0)",
    )
}

fn parse_max_sweeps(text: &str) -> Result<u32, FlagValueError> {
    let cap = solver::backend::MAX_SWEEPS;
    flag::number(
        text,
        |n| (1..=cap).contains(n),
        format!("a sweep count from 1 to {cap}"),
    )
}

fn parse_top_k(text: &str) -> Result<u64, FlagValueError> {
    flag::number(text, |n| *n >= 1, "a hypothesis count (1 or more)")
}

fn parse_probability(text: &str) -> Result<f64, FlagValueError> {
    flag::number(text, |p| (0.0..1.0).contains(p), "a threshold in [0, 1)")
}

/// A launch file's `[planner]` or `[pruning]` value that its flag would not
/// take: the field, and why.
#[derive(Debug, thiserror::Error)]
#[error("[{section}] {field}: {problem}")]
pub struct FieldValueError {
    /// `planner` or `pruning`.
    pub section: &'static str,
    /// The field's name in the file.
    pub field: &'static str,
    /// What the flag's parser said of the value.
    pub problem: Box<dyn std::error::Error + Send + Sync>,
}

/// The value of `field` in `section`, checked by its flag's `parse`r.
fn check_field<T: ToString, E: Into<Box<dyn std::error::Error + Send + Sync>>, V>(
    section: &'static str,
    field: &'static str,
    value: T,
    parse: impl Fn(&str) -> Result<V, E>,
) -> Result<(), FieldValueError> {
    parse(&value.to_string()).map(drop).map_err(|e| FieldValueError {
        section,
        field,
        problem: e.into(),
    })
}

/// What drives a robot: all three speak the same services, so the world
/// cannot tell them apart.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AgentKind {
    /// The nested-belief planner.
    #[default]
    Social,
    /// A plan file, played tick by tick, then staying.
    Scripted,
    /// A person at the keyboard, in a terminal UI.
    Human,
}

impl AgentKind {
    /// The kind's lower-case name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            AgentKind::Social => "social",
            AgentKind::Scripted => "scripted",
            AgentKind::Human => "human",
        }
    }
}
