//! `lsmdp clean`: removes the shared memory that runs killed with SIGKILL
//! left in `/dev/shm` and in iceoryx2's directory, exactly their own files
//! (see `Bus::remove_dead_run`).

use std::process::ExitCode;

use bus_schemas::Bus;

use runtime::Failed;
use runtime::console::emit;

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
        // Counted from what was there: joining the bus to look makes files of its own.
        let before = bus_schemas::run_files(prefix);
        let bus = Bus::join(prefix, "clean")?;
        bus.cleanup_dead_nodes();
        let others = bus.live_nodes().len().saturating_sub(1);
        drop(bus);
        if others > 0 {
            return Err(Failed(format!("run {prefix} has {others} live processes; not cleaning it")).into());
        }
        Bus::remove_dead_run(prefix);
        let removed = before.iter().filter(|f| !f.exists()).count();
        emit(&format!("lsmdp clean: removed {removed} files of run {prefix}\n"))?;
    }
    Ok(ExitCode::SUCCESS)
}
