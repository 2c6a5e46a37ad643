//! Flags shared by the commands that plan: `play`, `solve`, `bench`.

use agents::PlannerConfig;
use solver::solver::DEFAULT_BUDGET_BYTES;
use solver::{CpuBackend, Solver};
use world::Layout;
use world::scenario::MAX_LEVEL;

/// Value-iteration, pruning and threading flags.
#[derive(clap::Args, Clone, Debug)]
pub struct PlannerArgs {
    /// Value iteration stops when max|ΔV| < TOL ...
    #[arg(long, default_value_t = 1e-4, value_parser = parse_tol)]
    pub tol: f32,
    /// ... or after this many sweeps.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_sweeps: u32,
    /// Solver threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// Pruning flags (`play` only: `solve` is exact).
#[derive(clap::Args, Clone, Debug)]
pub struct PruneArgs {
    /// Hypotheses whose posterior falls below this are pruned.
    #[arg(long, default_value_t = 1e-3, value_parser = parse_probability)]
    pub prune: f64,
    /// At most this many hypotheses per belief node are kept (ties at the cut too; 48 = all).
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u64).range(1..))]
    pub top_k: u64,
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

    /// An in-process solver on the CPU for `layout`.
    pub fn solver(&self, layout: &Layout) -> anyhow::Result<Solver<CpuBackend>> {
        Ok(Solver::new(
            CpuBackend::new(layout, self.threads)?,
            DEFAULT_BUDGET_BYTES,
        ))
    }
}

/// A level 0..3.
pub fn parse_level(text: &str) -> Result<u8, String> {
    let n: i64 = text.trim().parse().map_err(|_| format!("`{text}` is not a level"))?;
    u8::try_from(n)
        .ok()
        .filter(|&l| l <= MAX_LEVEL)
        .ok_or_else(|| format!("level {n} is outside 0..{MAX_LEVEL}"))
}

/// `LY,LR`: yellow's and red's levels.
pub fn parse_levels(text: &str) -> Result<[u8; 2], String> {
    match text.split(',').collect::<Vec<_>>().as_slice() {
        [y, r] => Ok([parse_level(y)?, parse_level(r)?]),
        _ => Err(format!("expected two levels LY,LR, got `{text}`")),
    }
}

fn parse_tol(text: &str) -> Result<f32, String> {
    match text.parse::<f32>() {
        Ok(t) if t.is_finite() && t >= 0.0 => Ok(t),
        _ => Err(format!("`{text}` is not a tolerance (a number >= 0)")),
    }
}

fn parse_probability(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(p) if (0.0..1.0).contains(&p) => Ok(p),
        _ => Err(format!("`{text}` is not a threshold in [0, 1)")),
    }
}
