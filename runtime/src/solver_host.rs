//! `lsmdp serve solver`: a solver host (a robot host is
//! [`crate::robot_host`]'s). Starts `lsmdp-solver` on a bus of
//! its own and `lsmdp-bridge host` beside it, which answers batches from
//! runs on other hosts (`lsmdp run --solver ENDPOINT`) over Zenoh, until
//! Ctrl-C.

use std::path::{Path, PathBuf};
use std::process::{Child, ExitCode, Stdio};
use std::time::Duration;

use anyhow::Context;
use bus_schemas::{Bus, Role};
use solver::BackendChoice;

use crate::Failed;
use crate::console::emit;
use crate::process::{RunCommands, Starting, await_hello, bin_dir, child_command, describe, fresh_prefix};

/// `lsmdp serve solver` flags.
#[derive(clap::Args)]
pub struct SolverHostArgs {
    /// The Zenoh endpoints to listen on, comma-separated (tcp/0.0.0.0:7447 for every interface).
    #[arg(long, value_delimiter = ',', default_value = "tcp/127.0.0.1:7447", value_parser = bus_schemas::endpoint::parse_endpoint)]
    listen: Vec<String>,
    /// How runs' logs name this host [default: the machine's name].
    #[arg(long)]
    name: Option<String>,
    /// The layout this host solves [default: the built-in small world]; runs of another layout refuse it.
    #[arg(long, value_name = "FILE")]
    layout: Option<PathBuf>,
    /// auto (a real GPU if there is one, else the CPU), cpu or wgpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// A Zenoh configuration file (JSON5), for TLS (see docs/user-guide.md).
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// This host's bus prefix [default: a fresh one].
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: Option<String>,
    /// More lsmdp-solver flags (--threads, --cache-mib, --memory-mib, ...), after `--`.
    #[arg(last = true, value_name = "SOLVER FLAGS")]
    solver_flags: Vec<String>,
}

/// Serves as a solver host until Ctrl-C, or until one of its processes ends.
pub fn serve(args: &SolverHostArgs) -> anyhow::Result<ExitCode> {
    let layout = match &args.layout {
        Some(path) => {
            world::Layout::load(path)?;
            Some(world::Layout::anchored(Path::new(""), path))
        }
        None => None,
    };
    let prefix = args.prefix.clone().unwrap_or_else(fresh_prefix);
    let bus = Bus::join(&prefix, "launcher")?;
    let hello = bus.hello_subscriber()?;
    let commands = RunCommands::new(&bus, bus_schemas::new_run_token())?;
    let token = commands.token;
    let bin_dir = bin_dir()?;
    let layout_flag: Vec<String> = layout
        .iter()
        .flat_map(|l| ["--layout".to_string(), l.display().to_string()])
        .collect();
    let backend = clap::ValueEnum::to_possible_value(&args.backend).expect("no skipped variants");
    let mut solver_args = vec![
        "--prefix".to_string(),
        prefix.clone(),
        "--backend".into(),
        backend.get_name().into(),
    ];
    solver_args.extend(layout_flag.iter().cloned());
    solver_args.extend(args.solver_flags.iter().cloned());
    let mut bridge_args = vec![
        "host".into(),
        "--prefix".into(),
        prefix.clone(),
        "--listen".into(),
        args.listen.join(","),
    ];
    bridge_args.extend(layout_flag);
    if let Some(name) = &args.name {
        bridge_args.extend(["--name".into(), name.clone()]);
    }
    if let Some(config) = &args.zenoh_config {
        bridge_args.extend(["--zenoh-config".into(), config.display().to_string()]);
    }
    let mut children: Vec<(&str, Child)> = Vec::new();
    let started = (|| -> anyhow::Result<()> {
        for (name, exe, role, argv) in [
            ("solver", "lsmdp-solver", Role::Solver, &solver_args),
            ("bridge", "lsmdp-bridge", Role::Bridge, &bridge_args),
        ] {
            let mut child = spawn(&bin_dir.join(exe), argv, token)?;
            let starting = Starting {
                name,
                role,
                robot: 0,
                log: None,
            };
            let ready = await_hello(&bus, &hello, &mut child, &starting);
            children.push((name, child));
            ready?;
        }
        Ok(())
    })();
    let ending = started.and_then(|()| {
        emit(&format!(
            "lsmdp serve solver: serving on {} (bus {prefix}); Ctrl-C to stop\n",
            args.listen.join(", ")
        ))?;
        watch(&bus, &mut children)
    });
    commands.stop(children.iter_mut().map(|(_, child)| child));
    drop((hello, commands));
    drop(bus);
    Bus::remove_leftovers(&prefix);
    ending.map(|()| ExitCode::SUCCESS)
}

/// Waits for Ctrl-C (or SIGTERM); a process that ends first ends the host.
fn watch(bus: &Bus, children: &mut [(&str, Child)]) -> anyhow::Result<()> {
    loop {
        if !bus.wait(Duration::from_millis(200)) {
            eprintln!("lsmdp serve solver: stopping");
            return Ok(());
        }
        for (name, child) in children.iter_mut() {
            if let Some(status) = child.try_wait()? {
                return Err(Failed(format!("the {name} {}; the host stops", describe(status))).into());
            }
        }
    }
}

/// Starts one of the host's processes, its output on this terminal.
fn spawn(exe: &Path, args: &[String], token: u64) -> anyhow::Result<Child> {
    child_command(exe, args, Some(token))?
        .stdin(Stdio::null())
        .spawn()
        .with_context(|| format!("cannot start {}", exe.display()))
}
