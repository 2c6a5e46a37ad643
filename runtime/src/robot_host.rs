//! Robots on other hosts. A launch file's robot with `host = ENDPOINT`
//! runs on the robot host listening there (`lsmdp serve robot`): the
//! launcher writes an offer for each robot host (its robots' command lines,
//! the files they read, the run's token and solver), and its relay
//! (`lsmdp-bridge relay`) offers it over Zenoh. The robot host's relay takes
//! it; the robot host then starts a solver of its own (or a bridge to the
//! run's solver hosts) and the robots, on a bus of its own that its relay
//! joins to the run, restarts them as their `restart` says, and tells the
//! world of one it gives up on. Then it waits for the next run.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use bus_schemas::{Bus, CommandKind};

use bus_schemas::offer::{Offer, OfferedKind, OfferedRobot, ShippedFile};

use crate::command_line::{robot_arguments, zenoh_config_flag};
use crate::console::emit;
use crate::launch_file::{Kind, LaunchFile, ProcessSpec, Restart};
use crate::process::{Managed, RunCommands, bin_dir, describe, fresh_prefix, last_log_line};
use crate::restart::Decision;

/// Writes one offer per robot host of `file` into `out` (`offer-N.json`,
/// readable by this user alone: it holds the token). Returns their paths:
/// none when every robot is local.
pub fn write_offers(
    file: &LaunchFile,
    prefix: &str,
    out: &Path,
    episode: &world::ResolvedEpisode,
    token: u64,
) -> anyhow::Result<Vec<PathBuf>> {
    // Offers of an earlier run in this folder are not this run's.
    for stale in std::fs::read_dir(out).into_iter().flatten().flatten() {
        let name = stale.file_name().to_string_lossy().into_owned();
        if name.starts_with("offer-") && name.ends_with(".json") {
            let _ = std::fs::remove_file(stale.path());
        }
    }
    let mut paths = Vec::new();
    for (i, (endpoint, specs)) in file.robot_hosts().into_iter().enumerate() {
        let offer = offer(file, prefix, episode, token, endpoint, &specs)?;
        let path = out.join(format!("offer-{i}.json"));
        write_private(&path, &serde_json::to_string_pretty(&offer)?)?;
        paths.push(path);
    }
    Ok(paths)
}

/// The offer to the robot host at `endpoint` of its robots `specs`: their
/// command lines built with the names of the files shipped with it.
fn offer(
    file: &LaunchFile,
    prefix: &str,
    episode: &world::ResolvedEpisode,
    token: u64,
    endpoint: String,
    specs: &[&ProcessSpec],
) -> anyhow::Result<Offer> {
    let mut files: Vec<ShippedFile> = Vec::new();
    let mut ship = |path: &Path| -> anyhow::Result<PathBuf> {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read it", path.display()))?;
        let base = path
            .file_name()
            .map_or("file".into(), |n| n.to_string_lossy().into_owned());
        let name = format!("shipped-{}-{base}", files.len());
        files.push(ShippedFile {
            name: name.clone(),
            text,
        });
        Ok(PathBuf::from(name))
    };
    // The episode's flags as the robot host names its files.
    let mut there = file.episode.clone();
    there.layout = episode.layout_path.as_deref().map(&mut ship).transpose()?;
    there.scenario_file = file.episode.scenario_file.as_deref().map(&mut ship).transpose()?;
    let mut robots = Vec::new();
    for spec in specs {
        let plan = spec.plan.as_deref().map(&mut ship).transpose()?;
        let kind = match spec.kind {
            Kind::Scripted => OfferedKind::Scripted,
            _ => OfferedKind::Social,
        };
        robots.push(OfferedRobot {
            name: spec.name.clone(),
            kind,
            robot: spec.robot.unwrap_or(0),
            restart: spec.restart,
            max_restarts: spec.max_restarts,
            args: robot_arguments(file, spec, &there, plan.as_deref()),
        });
    }
    let solver_hosts = file.solver_hosts();
    let mut solver_args: Vec<String> = there
        .layout
        .iter()
        .flat_map(|l| ["--layout".to_string(), l.display().to_string()])
        .collect();
    if solver_hosts.is_empty() {
        solver_args.extend(file.planner.solver_args());
    }
    Ok(Offer {
        endpoint,
        run: prefix.to_string(),
        token,
        robots,
        solver_hosts,
        solver_args,
        files,
    })
}

/// The launcher's relay's command line: its bus and its offers.
pub fn relay_arguments(prefix: &str, offers: &[PathBuf]) -> Vec<String> {
    let mut args = vec!["relay".to_string(), "--prefix".into(), prefix.to_string()];
    for offer in offers {
        args.extend(["--offer".into(), offer.display().to_string()]);
    }
    args
}

fn write_private(path: &Path, text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .with_context(|| format!("{}: cannot write the offer", path.display()))
}

/// `lsmdp serve robot` flags.
#[derive(clap::Args)]
pub struct RobotHostArgs {
    /// The Zenoh endpoints to listen on, comma-separated (tcp/0.0.0.0:7448 for every interface).
    #[arg(long, value_delimiter = ',', default_value = "tcp/127.0.0.1:7448", value_parser = bus_schemas::endpoint::parse_endpoint)]
    listen: Vec<String>,
    /// How runs' logs name this host [default: the machine's name].
    #[arg(long)]
    name: Option<String>,
    /// The folder for each run's logs and the files it sends (one folder per run).
    #[arg(long, value_name = "DIR", default_value = "lsmdp-robot-host")]
    out: PathBuf,
    /// A Zenoh configuration file (JSON5), for TLS (see docs/user-guide.md).
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// How long a run may be gone (its launcher unreachable) before its robots here stop, in seconds.
    #[arg(long, value_name = "S", default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=86_400))]
    run_timeout_s: u64,
}

/// How serving one run ended.
enum Served {
    /// The run is over (or could not start here): wait for the next.
    Next,
    /// Ctrl-C or SIGTERM: the host stops.
    Stopped,
}

/// Serves runs one after another until Ctrl-C.
pub fn serve(args: &RobotHostArgs) -> anyhow::Result<ExitCode> {
    crate::console::output_folder(&args.out)?;
    let bin_dir = bin_dir()?;
    loop {
        let prefix = fresh_prefix();
        let served = serve_one(args, &bin_dir, &prefix);
        Bus::remove_leftovers(&prefix);
        match served? {
            Served::Next => continue,
            Served::Stopped => return Ok(ExitCode::SUCCESS),
        }
    }
}

/// The processes of one run on this host and their bus.
struct ServedRun<'a> {
    bus: &'a Bus,
    dir: PathBuf,
    bin_dir: &'a Path,
    relay: Managed,
    solver: Option<Managed>,
    robots: Vec<Managed>,
    /// The run's commands, under its token once its offer is taken.
    commands: RunCommands<'a>,
    /// The host's Zenoh configuration, for a bridge to the run's solver hosts too.
    zenoh_config: Option<PathBuf>,
}

/// Waits for a run's offer on bus `prefix`, runs its robots until the run ends.
fn serve_one(args: &RobotHostArgs, bin_dir: &Path, prefix: &str) -> anyhow::Result<Served> {
    let dir = std::fs::canonicalize(&args.out)?.join(prefix);
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let bus = Bus::join(prefix, "launcher")?;
    let hello = bus.hello_subscriber()?;
    let mut relay_args = vec![
        "robot-host".to_string(),
        "--prefix".into(),
        prefix.to_string(),
        "--listen".into(),
        args.listen.join(","),
        "--taken".into(),
        dir.join("offer.json").display().to_string(),
        "--run-timeout-s".into(),
        args.run_timeout_s.to_string(),
    ];
    if let Some(name) = &args.name {
        relay_args.extend(["--name".into(), name.clone()]);
    }
    relay_args.extend(zenoh_config_flag(args.zenoh_config.as_deref()));
    let mut served = ServedRun {
        bus: &bus,
        dir: dir.clone(),
        bin_dir,
        relay: Managed::new(process("relay", Kind::Relay, None, Restart::Never, 0), relay_args),
        solver: None,
        robots: Vec::new(),
        commands: RunCommands::new(&bus, 0)?,
        zenoh_config: args.zenoh_config.clone(),
    };
    // It says hello once it listens.
    let ending = match served.relay.start(bin_dir, &dir, 0, &bus, &hello) {
        Err(_) if bus_schemas::termination_requested() => Ok(Served::Stopped),
        Err(e) => Err(e),
        Ok(()) => {
            emit(&format!(
                "lsmdp serve robot: waiting for a run on {} (logs in {}); Ctrl-C to stop\n",
                args.listen.join(", "),
                dir.display()
            ))?;
            served.wait_for_offer().and_then(|offered| match offered {
                false => Ok(Served::Stopped),
                true => served.run(&hello).or_else(|e| {
                    // A run that cannot start here: its launcher hears that this host is gone.
                    eprintln!("lsmdp serve robot: error: {e:#}");
                    Ok(match bus_schemas::termination_requested() {
                        true => Served::Stopped,
                        false => Served::Next,
                    })
                }),
            })
        }
    };
    if matches!(ending, Ok(Served::Stopped)) {
        emit("lsmdp serve robot: stopping\n")?;
    }
    served.finish();
    ending
}

impl ServedRun<'_> {
    /// Waits until the relay has taken a run's offer: false on Ctrl-C or SIGTERM.
    fn wait_for_offer(&mut self) -> anyhow::Result<bool> {
        let taken = self.dir.join("offer.json");
        while !taken.exists() {
            if !self.bus.wait(Duration::from_millis(200)) {
                return Ok(false);
            }
            if let Some(status) = self.relay.exited()? {
                let log = self.dir.join("relay.log");
                return Err(crate::Failed(format!(
                    "the relay {}: {}; see {}",
                    describe(status),
                    last_log_line(&log),
                    log.display()
                ))
                .into());
            }
        }
        Ok(true)
    }

    /// Starts the offer's solver and robots, then keeps them until the run ends.
    fn run(&mut self, hello: &bus_schemas::Sub<bus_schemas::Hello>) -> anyhow::Result<Served> {
        let path = self.dir.join("offer.json");
        let text = std::fs::read_to_string(&path).with_context(|| format!("{}: cannot read", path.display()))?;
        let offer: Offer = serde_json::from_str(&text).with_context(|| format!("{}: not an offer", path.display()))?;
        self.commands.token = offer.token;
        for f in &offer.files {
            if f.name.contains('/') {
                anyhow::bail!("{}: a file named {} is not a plain name", path.display(), f.name);
            }
            std::fs::write(self.dir.join(&f.name), &f.text)?;
        }
        let names: Vec<&str> = offer.robots.iter().map(|r| r.name.as_str()).collect();
        emit(&format!(
            "lsmdp serve robot: run {} gives this host {}; starting them\n",
            offer.run,
            names.join(" and ")
        ))?;
        let here = |args: &[String]| -> Vec<String> {
            let shipped = |a: &String| offer.files.iter().any(|f| f.name == *a);
            args.iter()
                .map(|a| match shipped(a) {
                    true => self.dir.join(a).display().to_string(),
                    false => a.clone(),
                })
                .collect()
        };
        let prefix = self.bus.prefix().to_string();
        let solver_args = match offer.solver_hosts.is_empty() {
            true => [vec!["--prefix".into(), prefix.clone()], here(&offer.solver_args)].concat(),
            false => [
                vec!["run".into(), "--prefix".into(), prefix.clone()],
                vec!["--solver".into(), offer.solver_hosts.join(",")],
                here(&offer.solver_args),
                zenoh_config_flag(self.zenoh_config.as_deref()),
            ]
            .concat(),
        };
        let host = (!offer.solver_hosts.is_empty()).then(|| offer.solver_hosts.join(","));
        let solver = ProcessSpec {
            host,
            ..process("solver", Kind::Solver, None, Restart::OnFailure, 3)
        };
        let solver = self.solver.insert(Managed::new(solver, solver_args));
        solver.start(self.bin_dir, &self.dir, self.commands.token, self.bus, hello)?;
        for r in &offer.robots {
            let kind = match r.kind {
                OfferedKind::Social => Kind::Social,
                OfferedKind::Scripted => Kind::Scripted,
            };
            let spec = process(&r.name, kind, Some(r.robot), r.restart, r.max_restarts);
            let args = [vec!["--prefix".into(), prefix.clone()], here(&r.args)].concat();
            let mut m = Managed::new(spec, args);
            let ready = m.start(self.bin_dir, &self.dir, self.commands.token, self.bus, hello);
            self.robots.push(m);
            ready?;
        }
        emit(&format!("lsmdp serve robot: {} ready\n", names.join(" and ")))?;
        self.keep()
    }

    /// Keeps the run's processes until its relay ends (the run's STOP, or
    /// the run gone), restarting them as their policies say.
    fn keep(&mut self) -> anyhow::Result<Served> {
        let commands = self.bus.command_subscriber()?;
        let mut stopped = false;
        loop {
            if !self.bus.wait(Duration::from_millis(200)) {
                return Ok(Served::Stopped);
            }
            while let Some(c) = commands.receive()? {
                stopped |= c.kind() == Some(CommandKind::Stop) && c.token == self.commands.token;
            }
            if let Some(status) = self.relay.exited()? {
                let how = match status.success() {
                    true => "is over".to_string(),
                    false => format!("ended: the relay {}; see relay.log", describe(status)),
                };
                emit(&format!("lsmdp serve robot: the run {how}; waiting for the next\n"))?;
                return Ok(Served::Next);
            }
            let (solver, robots) = (&mut self.solver, &mut self.robots);
            for m in solver.iter_mut().chain(robots.iter_mut()) {
                let Some(status) = m.exited()? else { continue };
                if !status.success() {
                    self.bus.cleanup_dead_nodes();
                }
                after_exit(m, status, stopped, self.bin_dir, &self.dir, &self.commands)?;
            }
            if self
                .solver
                .as_ref()
                .is_some_and(|s| s.child.is_none() && s.restarts >= s.spec.max_restarts)
            {
                // Without a solver its robots cannot go on.
                for m in self.robots.iter_mut().filter(|m| m.child.is_some()) {
                    if let Some(mut child) = m.child.take() {
                        let _ = child.kill();
                        let _ = child.wait();
                    }
                    gone(m, &self.commands)?;
                }
                self.solver = None;
            }
        }
    }

    /// Ends what is left of the run here: the relay first, so that the stop
    /// sent to this host's processes goes no further.
    fn finish(&mut self) {
        if let Some(child) = self.relay.child.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
        let children = self.solver.iter_mut().chain(self.robots.iter_mut());
        self.commands.stop(children.filter_map(|m| m.child.as_mut()));
    }
}

/// Does what the restart policy says about `m` of a robot host's run, which
/// exited with `status`; `stopped`: the run has sent its stop.
fn after_exit(
    m: &mut Managed,
    status: std::process::ExitStatus,
    stopped: bool,
    bin_dir: &Path,
    dir: &Path,
    commands: &RunCommands,
) -> anyhow::Result<()> {
    match m.decide(status) {
        Decision::Finished if stopped => Ok(()),
        Decision::Finished => {
            // Left before the end (a signal asked it to): the world stops waiting for it.
            emit(&format!(
                "lsmdp serve robot: {} left before the run's end\n",
                m.spec.name
            ))?;
            gone(m, commands)
        }
        Decision::Restart { attempt, allowed } => {
            emit(&format!("lsmdp serve robot: {} {}\n", m.spec.name, describe(status)))?;
            emit(&format!(
                "lsmdp serve robot: restarting {} ({attempt} of {allowed})\n",
                m.spec.name
            ))?;
            m.restart(bin_dir, dir, commands.token)
        }
        Decision::GiveUp => {
            emit(&format!("lsmdp serve robot: {} {}\n", m.spec.name, describe(status)))?;
            gone(m, commands)
        }
    }
}

/// Tells the run that robot process `m` stays for the rest of the episode.
fn gone(m: &Managed, commands: &RunCommands) -> anyhow::Result<()> {
    if let Some(robot) = m.spec.robot_played() {
        emit(&format!(
            "lsmdp serve robot: {} stays for the rest of the episode\n",
            m.spec.name
        ))?;
        commands.send(CommandKind::Gone(robot))?;
    }
    Ok(())
}

fn process(name: &str, kind: Kind, robot: Option<u8>, restart: Restart, max_restarts: u32) -> ProcessSpec {
    ProcessSpec {
        max_restarts,
        ..ProcessSpec::new(name, kind, robot, restart)
    }
}
