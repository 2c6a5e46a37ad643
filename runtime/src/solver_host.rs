//! `lsmdp serve solver`: a solver host (a robot host is
//! [`crate::robot_host`]'s). Starts `lsmdp-bridge host`, which answers runs
//! on other hosts (`lsmdp run --solver ENDPOINT`) over Zenoh, and one
//! `lsmdp-solver` for each layout those runs open, each on a bus of its own,
//! as the bridge asks: a want file `BUS.want` in the host's folder holds the
//! solver's layout and memory flags (one per line), and its removal stops
//! that solver; a solver that does not start is answered with `BUS.refused`
//! (one line). Until Ctrl-C.

use std::path::{Path, PathBuf};
use std::process::{Child, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use bus_schemas::{Bus, Command, CommandKind, Pub, Role};
use solver::BackendChoice;

use crate::Failed;
use crate::console::{Interrupted, bad_input, emit};
use crate::process::{
    RunCommands, STOP_GRACE, Starting, await_hello, bin_dir, child_command, describe, fresh_prefix, last_log_line, reap,
};

/// `lsmdp serve solver` flags.
#[derive(clap::Args)]
pub struct SolverHostArgs {
    /// The Zenoh endpoints to listen on, comma-separated (tcp/0.0.0.0:7447 for every interface).
    #[arg(long, value_delimiter = ',', default_value = "tcp/127.0.0.1:7447", value_parser = bus_schemas::endpoint::parse_endpoint)]
    listen: Vec<String>,
    /// How runs' logs name this host [default: the machine's name].
    #[arg(long)]
    name: Option<String>,
    /// Serve runs of this layout only (a file or a built-in name), its solver started at once; runs of another are refused [default: runs of any layout, a solver for each started when its first run comes].
    #[arg(long, value_name = "FILE")]
    layout: Option<PathBuf>,
    /// The host memory its solvers share, in MiB: a layout whose solver would take them over it is refused, once the solvers no run uses are stopped [default: what the machine has available].
    #[arg(long, value_name = "MIB", value_parser = solver::parse_mib)]
    memory_mib: Option<u64>,
    /// Each solver's table cache, in MiB.
    #[arg(long, value_name = "MIB", default_value_t = 2048, value_parser = solver::parse_mib)]
    cache_mib: u64,
    /// auto (a real GPU if there is one, else the CPU), cpu or wgpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// A Zenoh configuration file (JSON5), for TLS (see docs/user-guide.md).
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// This host's bus prefix [default: a fresh one].
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: Option<String>,
    /// More lsmdp-solver flags (--threads, --round-budget-ms, ...), after `--`.
    #[arg(last = true, value_name = "SOLVER FLAGS")]
    solver_flags: Vec<String>,
}

/// The lsmdp-solver flags this host sets for each solver itself.
const HOST_FLAGS: [&str; 5] = ["--prefix", "--layout", "--backend", "--memory-mib", "--cache-mib"];

/// Serves as a solver host until Ctrl-C, or until one of its processes ends.
pub fn serve(args: &SolverHostArgs) -> anyhow::Result<ExitCode> {
    if let Some(flag) = args
        .solver_flags
        .iter()
        .find(|f| HOST_FLAGS.contains(&f.split('=').next().unwrap_or_default()))
    {
        return Err(bad_input(format!(
            "{flag} after `--`: lsmdp serve solver sets it for each of its solvers (give --layout, --backend, --memory-mib or --cache-mib before `--`)"
        )));
    }
    let layout = match &args.layout {
        Some(path) => {
            world::Layout::load(path)?;
            Some(world::Layout::anchored(Path::new(""), path))
        }
        None => None,
    };
    let prefix = args.prefix.clone().unwrap_or_else(fresh_prefix);
    let folder = host_folder(&prefix)?;
    let bus = Bus::join(&prefix, "launcher")?;
    let hello = bus.hello_subscriber()?;
    let commands = RunCommands::new(&bus, bus_schemas::new_run_token())?;
    let bin_dir = bin_dir()?;
    let memory_mib = args
        .memory_mib
        .or_else(|| solver::cpu::available_memory().map(|bytes| bytes >> 20));
    let mut bridge_args = vec![
        "host".to_string(),
        "--prefix".into(),
        prefix.clone(),
        "--listen".into(),
        args.listen.join(","),
        "--solvers".into(),
        folder.display().to_string(),
        "--cache-mib".into(),
        args.cache_mib.to_string(),
    ];
    if let Some(mib) = memory_mib {
        bridge_args.extend(["--memory-mib".into(), mib.to_string()]);
    }
    if let Some(layout) = &layout {
        bridge_args.extend(["--layout".into(), layout.display().to_string()]);
    }
    if let Some(name) = &args.name {
        bridge_args.extend(["--name".into(), name.clone()]);
    }
    if let Some(config) = &args.zenoh_config {
        bridge_args.extend(["--zenoh-config".into(), config.display().to_string()]);
    }
    let backend = clap::ValueEnum::to_possible_value(&args.backend).map_or("auto".into(), |v| v.get_name().to_string());
    let mut solvers = Solvers {
        folder: &folder,
        exe: bin_dir.join("lsmdp-solver"),
        token: commands.token,
        flags: [vec!["--backend".to_string(), backend], args.solver_flags.clone()].concat(),
        running: Vec::new(),
    };
    let exe = bin_dir.join("lsmdp-bridge");
    let mut bridge = child_command(&exe, &bridge_args, Some(commands.token))?
        .stdin(Stdio::null())
        .spawn()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    let starting = Starting {
        name: "bridge",
        role: Role::Bridge,
        robot: 0,
        log: None,
    };
    let ending = await_hello(&bus, &hello, &mut bridge, &starting).and_then(|_| {
        emit(&format!(
            "lsmdp serve solver: serving on {} (bus {prefix}; solvers' logs in {}); Ctrl-C to stop\n",
            args.listen.join(", "),
            folder.display()
        ))?;
        watch(&bus, &mut bridge, &mut solvers)
    });
    commands.stop([&mut bridge]);
    solvers.stop_all();
    drop((hello, commands));
    drop(bus);
    Bus::remove_leftovers(&prefix);
    match ending {
        Err(e) if e.is::<Interrupted>() => Ok(ExitCode::SUCCESS),
        other => other.map(|()| ExitCode::SUCCESS),
    }
}

/// The host's folder, readable by this user alone: the bridge's want files,
/// the layouts runs shipped, and each solver's log. Made afresh: what a host
/// of this prefix that was killed left there is not this host's.
fn host_folder(prefix: &str) -> anyhow::Result<PathBuf> {
    use std::os::unix::fs::DirBuilderExt;
    let folder = std::env::temp_dir().join(format!("lsmdp-solver-host-{prefix}"));
    let _ = std::fs::remove_dir_all(&folder);
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(&folder)
        .with_context(|| format!("{}: cannot create the host's folder", folder.display()))?;
    Ok(folder)
}

/// Waits for Ctrl-C (or SIGTERM), starting and stopping solvers as the
/// bridge asks; the bridge, or a solver that served, ending first ends the host.
fn watch(bus: &Bus, bridge: &mut Child, solvers: &mut Solvers) -> anyhow::Result<()> {
    loop {
        if !bus.wait(Duration::from_millis(200)) {
            eprintln!("lsmdp serve solver: stopping");
            return Ok(());
        }
        if let Some(status) = bridge.try_wait()? {
            return Err(Failed(format!("the bridge {}; the host stops", describe(status))).into());
        }
        solvers.follow_wants()?;
    }
}

/// The solvers the bridge asked for, one per layout, each on a bus of its own.
struct Solvers<'a> {
    folder: &'a Path,
    exe: PathBuf,
    /// The host's run token: its solvers obey only its commands.
    token: u64,
    /// Every solver's flags beyond its bus and the want file's.
    flags: Vec<String>,
    running: Vec<LayoutSolver>,
}

/// One layout's solver, and the host's seat on its bus.
struct LayoutSolver {
    prefix: String,
    bus: Bus,
    commands: Pub<Command>,
    child: Child,
}

impl Solvers<'_> {
    /// Stops the solvers whose want file is gone, and starts those wanted
    /// and not refused yet; a solver that ended by itself ends the host.
    fn follow_wants(&mut self) -> anyhow::Result<()> {
        let wanted = self.wanted();
        let (keep, gone): (Vec<_>, Vec<_>) = self.running.drain(..).partition(|s| wanted.contains(&s.prefix));
        self.running = keep;
        for solver in gone {
            emit(&format!(
                "lsmdp serve solver: stopping the solver on bus {}\n",
                solver.prefix
            ))?;
            solver.stop(self.token);
        }
        for solver in &mut self.running {
            if let Some(status) = solver.child.try_wait()? {
                let log = self.folder.join(format!("{}.log", solver.prefix));
                return Err(Failed(format!(
                    "the solver on bus {} {}: {}; the host stops (see {})",
                    solver.prefix,
                    describe(status),
                    last_log_line(&log),
                    log.display()
                ))
                .into());
            }
        }
        for prefix in wanted {
            let refused = self.folder.join(format!("{prefix}.refused"));
            if !self.running.iter().any(|s| s.prefix == prefix) && !refused.exists() {
                self.start(&prefix)?;
            }
        }
        Ok(())
    }

    /// The buses of the solvers the bridge wants now.
    fn wanted(&self) -> Vec<String> {
        let entries = std::fs::read_dir(self.folder).into_iter().flatten().flatten();
        entries
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                name.strip_suffix(".want")
                    .filter(|p| bus_schemas::parse_prefix(p).is_ok())
                    .map(String::from)
            })
            .collect()
    }

    /// Starts the solver on bus `prefix` with its want file's flags, and
    /// waits for its hello; one that does not start is answered in
    /// `PREFIX.refused`, and the host goes on.
    fn start(&mut self, prefix: &str) -> anyhow::Result<()> {
        let want = self.folder.join(format!("{prefix}.want"));
        let log = self.folder.join(format!("{prefix}.log"));
        let started = (|| -> anyhow::Result<LayoutSolver> {
            let wanted = std::fs::read_to_string(&want).with_context(|| format!("{}: cannot read", want.display()))?;
            let mut args = vec!["--prefix".to_string(), prefix.to_string()];
            args.extend(wanted.lines().map(String::from));
            args.extend(self.flags.iter().cloned());
            let bus = Bus::join(prefix, "launcher")?;
            bus.cleanup_dead_nodes();
            let hello = bus.hello_subscriber()?;
            let commands = bus.command_publisher()?;
            let output = std::fs::File::create(&log).with_context(|| format!("{}: cannot create", log.display()))?;
            let mut child = child_command(&self.exe, &args, Some(self.token))?
                .stdin(Stdio::null())
                .stdout(output.try_clone()?)
                .stderr(output)
                .spawn()
                .with_context(|| format!("cannot start {}", self.exe.display()))?;
            let starting = Starting {
                name: "the solver",
                role: Role::Solver,
                robot: 0,
                log: Some(&log),
            };
            await_hello(&bus, &hello, &mut child, &starting)?;
            Ok(LayoutSolver {
                prefix: prefix.to_string(),
                bus,
                commands,
                child,
            })
        })();
        match started {
            Ok(solver) => {
                emit(&format!(
                    "lsmdp serve solver: a solver serves on bus {prefix} (its log: {})\n",
                    log.display()
                ))?;
                self.running.push(solver);
                Ok(())
            }
            Err(e) if e.is::<Interrupted>() => Err(e),
            Err(e) => {
                let why = format!("{e:#}");
                eprintln!("lsmdp serve solver: {why}");
                Bus::remove_leftovers(prefix);
                std::fs::write(self.folder.join(format!("{prefix}.refused")), why)
                    .with_context(|| format!("{}: cannot answer the bridge", self.folder.display()))
            }
        }
    }

    fn stop_all(&mut self) {
        for solver in self.running.drain(..) {
            solver.stop(self.token);
        }
    }
}

impl LayoutSolver {
    /// Its stop command, [`STOP_GRACE`] to exit, then a kill; its bus's files removed.
    fn stop(mut self, token: u64) {
        let _ = self.bus.send(&self.commands, Command::new(CommandKind::Stop, token));
        reap(&mut self.child, Instant::now() + STOP_GRACE);
        self.bus.cleanup_dead_nodes();
        let prefix = std::mem::take(&mut self.prefix);
        drop(self);
        Bus::remove_leftovers(&prefix);
    }
}
