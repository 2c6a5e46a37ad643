//! `lsmdp bench`: benchmarks anyone can rerun, each a module of the `bench`
//! crate.

use clap::Subcommand;

/// `lsmdp bench` benchmarks.
#[derive(Subcommand)]
pub(crate) enum BenchCommand {
    /// Time one robot's tick-0 plan (exact, all hypotheses) at a level.
    Solver(bench::solver_bench::SolverArgs),
    /// A table of tick-0 and warm-tick plan times, backups and peak memory
    /// for levels 1-3 on the tiny, small and medium worlds, and the paper
    /// world's cold level-0 solve and level-1 tick 0.
    Scaling(bench::scaling::ScalingArgs),
    /// Round trips and throughput of solve requests through iceoryx2 alone
    /// and through the Zenoh bridge on the loopback, and their share of a tick.
    Bus(bench::bus_bench::BusBenchArgs),
}

pub(crate) fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Solver(args) => bench::solver_bench::run(args),
        BenchCommand::Scaling(args) => bench::scaling::run(args),
        BenchCommand::Bus(args) => bench::bus_bench::run(args),
    }
}
