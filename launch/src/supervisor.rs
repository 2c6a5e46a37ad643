//! Runs a [`LaunchFile`]: starts every process on a private bus prefix, waits
//! for each one's ready handshake, starts the world, shows one line per tick,
//! restarts what its policy says to restart, and stops everything cleanly —
//! at the end, on Ctrl-C or SIGTERM, or when a process it cannot do without
//! fails. Every process's stderr and stdout go to `DIR/<name>.log`; the world
//! writes the record to `DIR/record.jsonl`.

use std::fs::File;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use bus_schemas::{Bus, Command as BusCommand, HELLO_MAGIC, Role, Sub, Telemetry, WorldState};
use bus_schemas::{Hello, HostReport, check_schema};
use world::entity::ROBOT_NAMES;

use crate::cli::emit;
use crate::launch_file::{Kind, LaunchFile, ProcessSpec, Restart};

/// How long a process may take to say hello.
const READY_TIMEOUT: Duration = Duration::from_secs(60);

/// How long processes get to exit after the stop command.
pub(crate) const STOP_GRACE: Duration = Duration::from_secs(5);

/// One supervised process.
pub(crate) struct Managed {
    pub spec: ProcessSpec,
    pub args: Vec<String>,
    pub child: Option<Child>,
    pub restarts: u32,
}

impl Managed {
    /// `spec`, to be started with `args`.
    pub fn new(spec: ProcessSpec, args: Vec<String>) -> Managed {
        Managed {
            spec,
            args,
            child: None,
            restarts: 0,
        }
    }

    /// Starts it from `bin_dir`, its log in `out`, and waits for its hello
    /// on `hello` (one that is not ready is killed).
    pub fn start(
        &mut self,
        bin_dir: &Path,
        out: &Path,
        token: u64,
        bus: &Bus,
        hello: &Sub<Hello>,
    ) -> anyhow::Result<()> {
        spawn(self, bin_dir, out, token)?;
        wait_ready(bus, hello, self, out)
    }

    /// Its exit status, once it has exited (it is then no longer running).
    pub fn exited(&mut self) -> std::io::Result<Option<ExitStatus>> {
        let status = self.child.as_mut().map(Child::try_wait).transpose()?.flatten();
        if status.is_some() {
            self.child = None;
        }
        Ok(status)
    }
}

/// How a run ended.
#[derive(Debug, PartialEq, Eq)]
pub enum Ending {
    /// The episode completed.
    Completed,
    /// Stopped by a signal.
    Interrupted,
}

/// What the supervisor listens to.
struct Ears {
    hello: Sub<Hello>,
    /// The run's commands: a robot host's word that it gave up on a robot.
    commands: Sub<BusCommand>,
    /// The bridge's reports of remote solver hosts.
    hosts: Sub<HostReport>,
    states: Sub<WorldState>,
    telemetry: [Sub<Telemetry>; 2],
}

/// Something that sees every state and belief message the supervisor
/// takes in (the live viewer); `()` sees nothing.
pub trait Watch {
    /// The world's state of a tick.
    fn state(&mut self, state: &WorldState);
    /// Robot `robot`'s belief after a tick.
    fn telemetry(&mut self, robot: usize, telemetry: &Telemetry);
}

impl Watch for () {
    fn state(&mut self, _: &WorldState) {}
    fn telemetry(&mut self, _: usize, _: &Telemetry) {}
}

#[cfg(feature = "view")]
impl Watch for inspect::live::Assembler {
    fn state(&mut self, state: &WorldState) {
        inspect::live::Assembler::state(self, state);
    }
    fn telemetry(&mut self, robot: usize, telemetry: &Telemetry) {
        inspect::live::Assembler::telemetry(self, robot, telemetry);
    }
}

/// A fresh bus prefix for a run of this process.
pub fn fresh_prefix() -> String {
    format!("lsmdp_{}_{}", std::process::id(), unique_suffix())
}

/// Runs `file`, writing logs and the record into `out`, on bus `prefix` (or
/// a fresh one), showing `watch` what passes.
pub fn run(file: &LaunchFile, out: &Path, prefix: Option<&str>, watch: &mut dyn Watch) -> anyhow::Result<Ending> {
    file.check().map_err(|e| anyhow!("launch file: {e}"))?;
    if let Some(config) = file.zenoh_config.as_deref().filter(|c| !c.is_file()) {
        bail!("{}: no such Zenoh configuration file", config.display());
    }
    let episode = file.episode.resolve().map_err(|e| anyhow!("{e}"))?;
    // A bad plan file is bad input: refused before anything starts.
    for plan in file.processes.iter().filter_map(|p| p.plan.as_deref()) {
        agents::Plan::load(plan, &episode.layout)?;
    }
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create the run folder", out.display()))?;
    let prefix = prefix.map_or_else(fresh_prefix, String::from);
    let reclaimed = Bus::reclaim_dead_runs();
    if reclaimed > 0 {
        eprintln!("lsmdp run: removed {reclaimed} shared-memory files that runs killed earlier left behind");
    }
    let bus = Bus::join(&prefix, "launcher")?;
    // Another run's processes on this prefix (observers, a test's watcher, may be there).
    bus.cleanup_dead_nodes();
    let others = bus
        .live_nodes()
        .iter()
        .filter(|n| bus_schemas::introspect::RUN_PROCESSES.contains(&n.as_str()))
        .count()
        - 1;
    if others > 0 {
        bail!("bus prefix {prefix} is in use by a live run ({others} processes); choose another --prefix");
    }
    let ears = Ears {
        hello: bus.hello_subscriber()?,
        commands: bus.command_subscriber()?,
        hosts: bus.host_report_subscriber()?,
        states: bus.world_state_subscriber()?,
        telemetry: [bus.telemetry_subscriber(0)?, bus.telemetry_subscriber(1)?],
    };
    let commands = Orders {
        bus: &bus,
        publisher: bus.command_publisher()?,
        token: bus_schemas::new_run_token(),
    };
    let backend = solver::select::resolve(file.planner.backend);
    let parameters = file.planner.config(Some(&file.pruning)).record_parameters(backend);
    let offers = crate::robot_host::write_offers(file, &prefix, out, &episode, commands.token, |spec| {
        arguments(file, spec, &prefix, out, &episode, &parameters)
    })?;
    let mut managed: Vec<Managed> = local_processes(file)
        .iter()
        .map(|spec| {
            let args = match spec.kind {
                Kind::Relay => [
                    crate::robot_host::relay_arguments(&prefix, &offers),
                    zenoh_config_flag(file.zenoh_config.as_deref()),
                ]
                .concat(),
                _ => arguments(file, spec, &prefix, out, &episode, &parameters),
            };
            Managed::new(spec.clone(), args)
        })
        .collect();
    // Solver, then world, then robots, then the relay that offers the others
    // to their hosts: each listens before the next speaks.
    managed.sort_by_key(|m| m.spec.kind as u8);
    let mut console = Console::for_run(file, out)?;
    console.say(&format!(
        "lsmdp run: {} on {}, levels {},{}, at most {} ticks; logs and record in {}\n",
        episode.scenario.name,
        episode.layout_origin,
        episode.scenario.robots[0].level,
        episode.scenario.robots[1].level,
        episode.ticks,
        out.display()
    ))?;
    let remote: Vec<RemoteRobot> = file
        .robot_hosts()
        .into_iter()
        .flat_map(|(endpoint, specs)| {
            specs.into_iter().map(move |p| RemoteRobot {
                name: p.name.clone(),
                robot: p.robot.unwrap_or(0),
                endpoint: endpoint.clone(),
            })
        })
        .collect();
    let result = supervise(&mut console, &bus, &ears, &commands, &mut managed, out, watch, &remote)
        .map_err(|e| anyhow::Error::new(crate::cli::Failed(format!("{e:#}"))));
    let _ = commands.send(BusCommand::STOP);
    stop_all(&mut managed);
    bus.cleanup_dead_nodes();
    drop((ears, commands));
    drop(bus);
    Bus::remove_leftovers(&prefix);
    result
}

/// The processes this launcher starts: the file's, but solvers on other
/// hosts are one bridge to all of them (`lsmdp-bridge run`), in their place,
/// and robots on other hosts one relay to all of theirs.
fn local_processes(file: &LaunchFile) -> Vec<ProcessSpec> {
    let hosts = file.solver_hosts();
    // With every robot on a robot host, no robot here asks a solver.
    let robots_here = file
        .processes
        .iter()
        .any(|p| p.robot_played().is_some() && p.host.is_none());
    let mut specs: Vec<ProcessSpec> = file
        .processes
        .iter()
        .filter(|p| p.host.is_none() && (robots_here || p.kind != Kind::Solver))
        .cloned()
        .collect();
    if !file.robot_hosts().is_empty() {
        specs.push(ProcessSpec::new("relay", Kind::Relay, None, Restart::OnFailure));
    }
    if let Some(solver) = file
        .processes
        .iter()
        .find(|p| p.kind == Kind::Solver && p.host.is_some())
        .filter(|_| robots_here)
    {
        specs.push(ProcessSpec {
            name: "bridge".into(),
            host: Some(hosts.join(",")),
            ..solver.clone()
        });
    }
    specs
}

/// Where the launcher's own lines go: the terminal, or, while a human
/// robot's screen holds the terminal, `DIR/progress.log`.
struct Console {
    file: Option<File>,
}

impl Console {
    fn for_run(file: &LaunchFile, out: &Path) -> anyhow::Result<Console> {
        if !file.processes.iter().any(|p| p.kind == Kind::Human) {
            return Ok(Console { file: None });
        }
        let path = out.join("progress.log");
        let log = File::create(&path).with_context(|| format!("{}: cannot create", path.display()))?;
        Ok(Console { file: Some(log) })
    }

    fn say(&mut self, text: &str) -> std::io::Result<()> {
        use std::io::Write;
        match &mut self.file {
            Some(f) => f.write_all(text.as_bytes()),
            None => emit(text),
        }
    }
}

/// A robot a robot host runs for this run.
struct RemoteRobot {
    name: String,
    robot: u8,
    endpoint: String,
}

#[allow(clippy::too_many_arguments)]
fn supervise(
    console: &mut Console,
    bus: &Bus,
    ears: &Ears,
    commands: &Orders,
    managed: &mut [Managed],
    out: &Path,
    watch: &mut dyn Watch,
    remote: &[RemoteRobot],
) -> anyhow::Result<Ending> {
    let bin_dir = std::env::current_exe()?
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let bin_dir = bin_dir.as_path();
    for m in managed.iter_mut() {
        m.start(bin_dir, out, commands.token, bus, &ears.hello)?;
    }
    await_remote_robots(console, bus, ears, managed, out, remote)?;
    commands.send(BusCommand::START)?;
    let mut progress = Progress::default();
    let mut stayed = [false; 2];
    loop {
        if !bus.wait(bus_schemas::FALLBACK_POLL) {
            console.say("lsmdp run: interrupted; stopping every process\n")?;
            return Ok(Ending::Interrupted);
        }
        progress.take_in(ears, console, watch)?;
        report_hosts(&ears.hosts, console)?;
        while let Some(c) = ears.commands.receive()? {
            let robot = [BusCommand::GONE_0, BusCommand::GONE_1]
                .iter()
                .position(|&g| g == c.command);
            if let Some(r) = remote
                .iter()
                .find(|r| c.token == commands.token && Some(usize::from(r.robot)) == robot)
                && !std::mem::replace(&mut stayed[usize::from(r.robot)], true)
            {
                console.say(&format!(
                    "lsmdp run: {} stays for the rest of the episode (see its robot host's log)\n",
                    r.name
                ))?;
            }
        }
        for m in managed.iter_mut() {
            let Some(status) = m.exited()? else { continue };
            if status.success() {
                // Robots and the solver end by themselves when the episode does.
                if m.spec.kind == Kind::World {
                    progress.take_in(ears, console, watch)?;
                    progress.flush(console)?;
                    return Ok(Ending::Completed);
                }
                if let Some(robot) = m.spec.robot_played() {
                    // A robot that left before the end (asked to): the world stops waiting for it.
                    commands.send(BusCommand::gone(robot))?;
                }
                continue;
            }
            console.say(&format!("lsmdp run: {} {}\n", m.spec.name, describe(status)))?;
            bus.cleanup_dead_nodes();
            if status.code() == Some(i32::from(bus_schemas::process::CANNOT_GO_ON)) {
                let log = log_path(out, &m.spec);
                bail!(
                    "{} cannot go on: {}; see {}",
                    m.spec.name,
                    last_log_line(&log),
                    log.display()
                );
            }
            if m.spec.restart == Restart::OnFailure && m.restarts < m.spec.max_restarts {
                m.restarts += 1;
                console.say(&format!(
                    "lsmdp run: restarting {} ({} of {})\n",
                    m.spec.name, m.restarts, m.spec.max_restarts
                ))?;
                if m.spec.kind == Kind::World && !m.args.iter().any(|a| a == "--resume") {
                    // The episode goes on from the record, not from tick 0.
                    m.args.push("--resume".into());
                }
                spawn(m, bin_dir, out, commands.token)?;
            } else if let Some(robot) = m.spec.robot_played() {
                console.say(&format!(
                    "lsmdp run: {} stays for the rest of the episode\n",
                    m.spec.name
                ))?;
                commands.send(BusCommand::gone(robot))?;
            } else {
                bail!(
                    "{} {}; see {}",
                    m.spec.name,
                    describe(status),
                    log_path(out, &m.spec).display()
                );
            }
        }
    }
}

/// Waits for the hellos of the robots on robot hosts, which come through
/// the relay (the last process started) once their hosts have started
/// them; says what the relay finds meanwhile, and fails at once when a
/// robot host is refused or goes before its robots are ready.
fn await_remote_robots(
    console: &mut Console,
    bus: &Bus,
    ears: &Ears,
    managed: &mut [Managed],
    out: &Path,
    remote: &[RemoteRobot],
) -> anyhow::Result<()> {
    let Some(relay) = managed.iter_mut().find(|m| m.spec.kind == Kind::Relay) else {
        return Ok(());
    };
    let log = log_path(out, &relay.spec);
    let names: Vec<String> = remote
        .iter()
        .map(|r| {
            format!(
                "{} (on the robot host at {}: is `lsmdp serve robot` running there?)",
                r.name, r.endpoint
            )
        })
        .collect();
    let awaited: Vec<Starting> = remote
        .iter()
        .zip(&names)
        .map(|(r, name)| Starting {
            name,
            role: Role::Agent,
            robot: u32::from(r.robot),
            log: Some(&log),
        })
        .collect();
    let child = relay
        .child
        .as_mut()
        .ok_or_else(|| anyhow!("the relay was not started"))?;
    let mut heard = || -> anyhow::Result<()> {
        let events = report_hosts(&ears.hosts, console)?;
        if events
            .iter()
            .any(|e| [HostReport::ROBOTS_LOST, HostReport::ROBOTS_REFUSED].contains(e))
        {
            bail!(
                "a robot host went or was refused before its robots were ready; see {} (and that host's own output)",
                log.display()
            );
        }
        Ok(())
    };
    await_hellos(bus, &ears.hello, child, &awaited, READY_TIMEOUT, &mut heard)
}

/// Says what the bridges found of the remote solver and robot hosts (this
/// launcher cannot restart them, only report them); the events it said.
fn report_hosts(reports: &Sub<HostReport>, console: &mut Console) -> anyhow::Result<Vec<u32>> {
    let mut events = Vec::new();
    while let Some(r) = reports.receive()? {
        events.push(r.event);
        let robots = match r.clients {
            1 => "1 robot".to_string(),
            n => format!("{n} robots"),
        };
        let line = match r.event {
            HostReport::ROBOTS_JOINED => format!("robot host {} runs {robots} of this run", r.name()),
            HostReport::ROBOTS_LOST => format!(
                "robot host {} is gone (it runs on another host: this launcher cannot restart it)",
                r.name()
            ),
            HostReport::ROBOTS_REFUSED => format!("robot host {} refused (see relay.log)", r.name()),
            HostReport::ROBOTS_BUSY => format!(
                "robot host {} serves another run, or this run's robots offered at another endpoint; the robots offered there wait for it (a robot host serves one run at a time: name each by one endpoint; see relay.log)",
                r.name()
            ),
            HostReport::ROBOTS_WAITING => format!(
                "no robot host answers at {} yet (is `lsmdp serve robot --listen {}` running there?); still trying",
                r.name(),
                r.name()
            ),
            HostReport::JOINED => format!("solver host {} serves this run", r.name()),
            HostReport::LOST => format!(
                "solver host {} is gone (it runs on another host: this launcher cannot restart it); the batches of its {} robots go to another host once one is up",
                r.name(),
                r.clients
            ),
            HostReport::REFUSED => format!("solver host {} refused (see bridge.log)", r.name()),
            _ => continue,
        };
        console.say(&format!("lsmdp run: {line}\n"))?;
    }
    Ok(events)
}

/// The launcher's commands to its run, carrying the run's token: the
/// processes it started obey no one else's.
struct Orders<'a> {
    bus: &'a Bus,
    publisher: bus_schemas::Pub<BusCommand>,
    token: u64,
}

impl Orders<'_> {
    /// Sends `command` to every process of the run.
    fn send(&self, command: u32) -> anyhow::Result<()> {
        let message = BusCommand::new(command, self.token);
        Ok(self.bus.send(&self.publisher, message, "lsmdp/control/command")?)
    }
}

/// The per-tick lines: a tick is shown once both robots' beliefs after it
/// have arrived, or the next tick has begun without them.
#[derive(Default)]
struct Progress {
    /// The world state that closed the tick waiting to be shown.
    waiting: Option<WorldState>,
    /// Beliefs by the tick they took in, until that tick is shown.
    beliefs: std::collections::BTreeMap<u32, [Option<Telemetry>; 2]>,
}

impl Progress {
    fn take_in(&mut self, ears: &Ears, console: &mut Console, watch: &mut dyn Watch) -> anyhow::Result<()> {
        for (r, sub) in ears.telemetry.iter().enumerate() {
            while let Some(t) = sub.receive()? {
                watch.telemetry(r, &t);
                self.beliefs.entry(t.tick).or_default()[r] = Some(*t);
            }
        }
        while let Some(s) = ears.states.receive()? {
            watch.state(&s);
            self.flush(console)?;
            self.waiting = (s.tick > 0).then_some(*s);
        }
        let closed = |w: &WorldState| {
            self.beliefs
                .get(&(w.tick - 1))
                .is_some_and(|b| b.iter().all(Option::is_some))
        };
        if self.waiting.as_ref().is_some_and(closed) {
            self.flush(console)?;
        }
        Ok(())
    }

    /// Shows the waiting tick, with whatever beliefs arrived for it.
    fn flush(&mut self, console: &mut Console) -> anyhow::Result<()> {
        let Some(s) = self.waiting.take() else { return Ok(()) };
        let mut line = crate::render::tick_head(s.tick - 1, s.last_actions, s.defaulted.map(|d| d != 0));
        let beliefs = self.beliefs.remove(&(s.tick - 1)).unwrap_or_default();
        self.beliefs.retain(|&t, _| t >= s.tick);
        for (r, t) in beliefs.iter().enumerate() {
            if let Some(t) = t.filter(|t| t.has_belief != 0) {
                let (g, p) = world::Goal::ALL
                    .iter()
                    .map(|g| (g.name(), t.goals[g.index()]))
                    .fold(("", f64::MIN), |best, x| if x.1 > best.1 { x } else { best });
                line.push_str(&format!(
                    " | {} thinks {} wants {g} ({p:.2})",
                    ROBOT_NAMES[r],
                    ROBOT_NAMES[1 - r]
                ));
            }
        }
        line.push('\n');
        Ok(console.say(&line)?)
    }
}

/// The command line of a process of `file`.
fn arguments(
    file: &LaunchFile,
    spec: &ProcessSpec,
    prefix: &str,
    out: &Path,
    episode: &world::ResolvedEpisode,
    parameters: &world::record::Parameters,
) -> Vec<String> {
    let mut args = vec!["--prefix".to_string(), prefix.to_string()];
    match spec.kind {
        Kind::Solver if spec.host.is_some() => {
            args.insert(0, "run".into());
            args.extend(["--solver".into(), spec.host.clone().unwrap_or_default()]);
            if let Some(layout) = &episode.layout_path {
                args.extend(["--layout".into(), layout.display().to_string()]);
            }
            args.extend(zenoh_config_flag(file.zenoh_config.as_deref()));
        }
        Kind::Solver => {
            if let Some(layout) = &episode.layout_path {
                args.extend(["--layout".into(), layout.display().to_string()]);
            }
            args.extend(file.planner.solver_args());
        }
        Kind::World => {
            args.extend(file.episode.to_args());
            args.extend([
                "--out".into(),
                out.join("record.jsonl").display().to_string(),
                "--deadline-ms".into(),
                format!("{},{}", file.robot_deadline_ms(0), file.robot_deadline_ms(1)),
                "--parameters".into(),
                serde_json_string(parameters),
            ]);
        }
        Kind::Relay => unreachable!("the relay's arguments are its offers"),
        Kind::Social | Kind::Scripted | Kind::Human => {
            let kind = spec.kind.agent().expect("a robot").name();
            args.extend(["--robot".into(), spec.robot.unwrap_or(0).to_string()]);
            args.extend(["--kind".into(), kind.into()]);
            args.extend(["--record".into(), out.join("record.jsonl").display().to_string()]);
            if let Some(plan) = &spec.plan {
                args.extend(["--plan".into(), plan.display().to_string()]);
            }
            args.extend(file.episode.to_args());
            args.extend(file.planner.to_args());
            args.extend(file.pruning.to_args());
        }
    }
    args.extend(spec.args.iter().cloned());
    args
}

/// `--zenoh-config FILE` for a bridge, when the run names one.
pub(crate) fn zenoh_config_flag(config: Option<&Path>) -> Vec<String> {
    config
        .iter()
        .flat_map(|c| ["--zenoh-config".to_string(), c.display().to_string()])
        .collect()
}

fn serde_json_string(parameters: &world::record::Parameters) -> String {
    serde_json::to_string(parameters).expect("parameters serialise")
}

fn binary(spec: &ProcessSpec) -> &'static str {
    match spec.kind {
        Kind::Solver if spec.host.is_some() => "lsmdp-bridge",
        Kind::Relay => "lsmdp-bridge",
        Kind::Solver => "lsmdp-solver",
        Kind::World => "lsmdp-world",
        Kind::Social | Kind::Scripted | Kind::Human => "lsmdp-agent",
    }
}

fn log_path(out: &Path, spec: &ProcessSpec) -> PathBuf {
    out.join(format!("{}.log", spec.name))
}

/// The last line a process wrote to its log: usually why it stopped.
pub(crate) fn last_log_line(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines().last().unwrap_or("(its log is empty)").to_string()
}

/// The command line of a process a launcher starts: `exe` (which must be
/// built) with `args`, told the launcher's pid, so that it ends with it, and
/// the run's `token`, when there is one, so that it obeys only this launcher.
pub(crate) fn child_command(exe: &Path, args: &[String], token: Option<u64>) -> anyhow::Result<Command> {
    if !exe.exists() {
        bail!(
            "{} is missing (build the workspace: cargo build --release --workspace)",
            exe.display()
        );
    }
    let mut command = Command::new(exe);
    command
        .args(args)
        .env(bus_schemas::LAUNCHER_PID, std::process::id().to_string());
    if let Some(token) = token {
        command.env(bus_schemas::RUN_TOKEN, token.to_string());
    }
    Ok(command)
}

/// Starts `m` from `bin_dir`, its output to its log in `out`.
pub(crate) fn spawn(m: &mut Managed, bin_dir: &Path, out: &Path, token: u64) -> anyhow::Result<()> {
    let exe = bin_dir.join(binary(&m.spec));
    let mut command = child_command(&exe, &m.args, Some(token))?;
    let log_file = log_path(out, &m.spec);
    let log = File::options()
        .create(true)
        .append(true)
        .open(&log_file)
        .with_context(|| format!("{}: cannot open the log", log_file.display()))?;
    // Every process ends with this launcher; a human's Ctrl-C comes back to it.
    command.stderr(log.try_clone()?);
    if m.spec.kind == Kind::Human {
        // The human's screen is this terminal.
        command.stdin(Stdio::inherit()).stdout(Stdio::inherit());
    } else {
        command.stdin(Stdio::null()).stdout(log);
    }
    let child = command
        .spawn()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    m.child = Some(child);
    Ok(())
}

/// Waits for `m`'s hello, refusing one from another schema.
fn wait_ready(bus: &Bus, hello: &Sub<Hello>, m: &mut Managed, out: &Path) -> anyhow::Result<()> {
    let role = match m.spec.kind {
        Kind::Solver => Role::Solver,
        Kind::Relay => Role::Bridge,
        Kind::World => Role::World,
        Kind::Social | Kind::Scripted | Kind::Human => Role::Agent,
    };
    let child = m
        .child
        .as_mut()
        .ok_or_else(|| anyhow!("{} was not started", m.spec.name))?;
    let starting = Starting {
        name: &m.spec.name,
        role,
        robot: u32::from(m.spec.robot.unwrap_or(0)),
        log: Some(&log_path(out, &m.spec)),
    };
    await_hello(bus, hello, child, &starting)
}

/// A process a launcher has started and waits for.
pub(crate) struct Starting<'a> {
    /// What errors call it.
    pub name: &'a str,
    pub role: Role,
    /// For a robot: which.
    pub robot: u32,
    /// Its log, whose last line says why it stopped (none: its output is on the terminal).
    pub log: Option<&'a Path>,
}

/// Waits for the hello of `child`, started as `starting`, refusing one from
/// another schema, one that exits first, and one that takes longer than
/// [`READY_TIMEOUT`]: how every launcher waits for what it starts.
pub(crate) fn await_hello(bus: &Bus, hello: &Sub<Hello>, child: &mut Child, starting: &Starting) -> anyhow::Result<()> {
    let nothing = &mut || Ok(());
    let ready = await_hellos(
        bus,
        hello,
        child,
        std::slice::from_ref(starting),
        READY_TIMEOUT,
        nothing,
    );
    if ready.is_err() {
        let _ = child.kill(); // not ready: not kept
    }
    ready
}

/// Waits for the hellos of every one of `awaited`, in any order, all
/// started by `child` (itself, or on other hosts through it), within
/// `timeout`, refusing as [`await_hello`] does; `heard` looks at whatever
/// else comes meanwhile, and may end the wait with an error. Errors name
/// the first still awaited; `child` is left running (a relay carries the
/// launcher's stop to its robot hosts).
pub(crate) fn await_hellos(
    bus: &Bus,
    hello: &Sub<Hello>,
    child: &mut Child,
    awaited: &[Starting],
    timeout: Duration,
    heard: &mut dyn FnMut() -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut waiting: Vec<&Starting> = awaited.iter().collect();
    let started = Instant::now();
    while let Some(&&Starting { name, log, .. }) = waiting.first() {
        if started.elapsed() >= timeout {
            bail!("{name} did not say it was ready within {} s", timeout.as_secs());
        }
        heard()?;
        while let Some(h) = hello.receive()? {
            let Some(i) = waiting.iter().position(|s| {
                h.magic == HELLO_MAGIC
                    && Role::from_u32(h.role) == Some(s.role)
                    && (s.role != Role::Agent || h.robot == s.robot)
            }) else {
                continue;
            };
            if let Some(refusal) = check_schema(&format!("{} (pid {})", waiting[i].name, h.pid), h.schema) {
                bail!("{refusal}; refusing to run it");
            }
            waiting.remove(i);
        }
        if waiting.is_empty() {
            return Ok(());
        }
        if let Some(status) = child.try_wait()? {
            match log {
                Some(log) => bail!(
                    "{name} {} before it was ready: {}; see {}",
                    describe(status),
                    last_log_line(log),
                    log.display()
                ),
                None => bail!("{name} {} before it was ready (its output is above)", describe(status)),
            }
        }
        if !bus.wait(bus_schemas::FALLBACK_POLL) {
            bail!("interrupted while starting {name}");
        }
    }
    Ok(())
}

/// "(pid N) exited with status 3" / "(pid N) was killed by signal 9".
pub(crate) fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with status {code}"),
        (None, Some(signal)) => format!("was killed by signal {signal}"),
        _ => "ended".to_string(),
    }
}

/// After the stop command: waits a moment, then kills whatever is left.
fn stop_all(managed: &mut [Managed]) {
    let deadline = Instant::now() + STOP_GRACE;
    for m in managed.iter_mut() {
        if let Some(child) = m.child.as_mut() {
            reap(child, deadline);
        }
        m.child = None;
    }
}

/// Waits for `child`, told to stop, to exit until `deadline`, then kills
/// it: how every process a launcher started is ended.
pub(crate) fn reap(child: &mut Child, deadline: Instant) {
    while Instant::now() < deadline {
        if matches!(child.try_wait(), Ok(Some(_))) {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// Distinguishes runs started by one process (tests start many).
fn unique_suffix() -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("{}{}", nanos % 100_000, COUNTER.fetch_add(1, Ordering::Relaxed))
}
