//! `lsmdp clean`: removes the shared memory that runs killed with SIGKILL
//! left in `/dev/shm` and in iceoryx2's directory, exactly their own files
//! (see `Bus::remove_dead_run`).

use std::process::ExitCode;

use bus_schemas::Bus;

use crate::cli::{Failed, emit};

/// `lsmdp clean` flags.
#[derive(clap::Args)]
pub(crate) struct CleanArgs {
    /// Runs to clean, by prefix [default: every run `lsmdp run` named itself whose launcher is gone].
    #[arg(value_name = "PREFIX", value_parser = bus_schemas::parse_prefix)]
    prefixes: Vec<String>,
}

pub(crate) fn run(args: CleanArgs) -> anyhow::Result<ExitCode> {
    if args.prefixes.is_empty() {
        let removed = Bus::reclaim_dead_runs();
        emit(&format!(
            "lsmdp clean: removed {removed} files of runs whose launcher is gone\n"
        ))?;
        return Ok(ExitCode::SUCCESS);
    }
    for prefix in &args.prefixes {
        let bus = Bus::join(prefix, "clean")?;
        bus.cleanup_dead_nodes();
        let others = bus.live_nodes().len().saturating_sub(1);
        drop(bus);
        if others > 0 {
            return Err(Failed(format!("run {prefix} has {others} live processes; not cleaning it")).into());
        }
        let removed = Bus::remove_dead_run(prefix);
        emit(&format!("lsmdp clean: removed {removed} files of run {prefix}\n"))?;
    }
    Ok(ExitCode::SUCCESS)
}
