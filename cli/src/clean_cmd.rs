//! `lsmdp clean`: removes the shared memory that runs killed with SIGKILL
//! left in `/dev/shm` and in iceoryx2's directory, exactly their own files
//! (see `Bus::remove_dead_run`).

use std::process::ExitCode;

use bus_schemas::Bus;

use runtime::Failed;
use runtime::console::{counted, emit};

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
            "lsmdp clean: removed {} of runs whose launcher is gone\n",
            counted(removed, "file")
        ))?;
        return Ok(ExitCode::SUCCESS);
    }
    // Counted from what was there: joining the bus to look makes files of its own.
    let found: Vec<_> = args.prefixes.iter().map(|p| bus_schemas::run_files(p)).collect();
    if let Some(i) = found.iter().position(Vec::is_empty) {
        return Err(runtime::bad_input(format!(
            "no run has files under bus prefix {} (`lsmdp runs` lists the live runs)",
            args.prefixes[i]
        )));
    }
    for (prefix, before) in args.prefixes.iter().zip(found) {
        let bus = Bus::join(prefix, "clean")?;
        bus.cleanup_dead_nodes();
        let others = bus.live_nodes().len().saturating_sub(1);
        drop(bus);
        if others > 0 {
            return Err(Failed(format!(
                "run {prefix} has {}; not cleaning it",
                counted(others, "live process")
            ))
            .into());
        }
        Bus::remove_dead_run(prefix);
        let removed = before.iter().filter(|f| !f.exists()).count();
        emit(&format!(
            "lsmdp clean: removed {} of run {prefix}\n",
            counted(removed, "file")
        ))?;
    }
    Ok(ExitCode::SUCCESS)
}
