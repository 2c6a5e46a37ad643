//! Runs a [`LaunchFile`]: starts every process on a private bus prefix, waits
//! for each one's ready handshake, starts the world, shows one line per tick,
//! restarts what its policy says to restart, and stops everything cleanly —
//! at the end, on Ctrl-C or SIGTERM, or when a process it cannot do without
//! fails. Every process's stderr and stdout go to `DIR/<name>.log`; the world
//! writes the record to `DIR/record.jsonl`.

use std::path::Path;

use anyhow::{anyhow, bail};
use bus_schemas::Hello;
use bus_schemas::{
    Bus, Command as BusCommand, CommandKind, HostEvent, HostReport, Role, SolverStatsMsg, Sub, Telemetry, WorldState,
};

use crate::command_line::{arguments, zenoh_config_flag};
use crate::console::bad_input;
use crate::launch_file::{Kind, LaunchFile, Origin, ProcessSpec, Restart};
use crate::process::{
    Managed, READY_TIMEOUT, RunCommands, Starting, await_hellos, bin_dir, describe, fresh_prefix, last_log_line,
    log_path, spawn,
};
use crate::progress::{Console, Progress, Unanswered, report_hosts};
use crate::restart::{Decision, Exit};

/// How a run ended.
#[derive(Debug, PartialEq, Eq)]
pub enum Ending {
    /// The episode completed.
    Completed,
    /// Stopped by a signal.
    Interrupted,
}

/// What the launcher subscribes to on its run's bus.
pub(crate) struct Listeners {
    pub hello: Sub<Hello>,
    /// The run's commands: a robot host's word that it gave up on a robot.
    pub commands: Sub<BusCommand>,
    /// The bridge's reports of remote solver hosts.
    pub hosts: Sub<HostReport>,
    pub states: Sub<WorldState>,
    pub telemetry: [Sub<Telemetry>; 2],
    /// The solver's counters: the first tick's requests answered so far.
    pub stats: Sub<SolverStatsMsg>,
}

impl Listeners {
    fn on(bus: &Bus) -> anyhow::Result<Listeners> {
        Ok(Listeners {
            hello: bus.hello_subscriber()?,
            commands: bus.command_subscriber()?,
            hosts: bus.host_report_subscriber()?,
            states: bus.world_state_subscriber()?,
            telemetry: [bus.telemetry_subscriber(0)?, bus.telemetry_subscriber(1)?],
            stats: bus.stats_subscriber()?,
        })
    }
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

/// Runs `file`, writing logs and the record into `out`, on bus `prefix` (or
/// a fresh one), showing `watch` what passes.
pub fn run(file: &LaunchFile, out: &Path, prefix: Option<&str>, watch: &mut dyn Watch) -> anyhow::Result<Ending> {
    let episode = accepted(file)?;
    crate::console::output_folder(out)?;
    let prefix = prefix.map_or_else(fresh_prefix, String::from);
    let bus = join_unused(&prefix)?;
    let listeners = Listeners::on(&bus)?;
    let commands = RunCommands::new(&bus, bus_schemas::new_run_token())?;
    let mut managed = processes(file, &prefix, out, &episode, commands.token)?;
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
    let run = Run {
        cold_solves: cold_solves(file, &episode),
        console: &mut console,
        bus: &bus,
        listeners: &listeners,
        commands: &commands,
        out,
        remote: remote_robots(file),
    };
    // What goes wrong from here on is a failure of the run (or a signal's end).
    let result = run.supervise(&mut managed, watch);
    commands.stop(managed.iter_mut().filter_map(|m| m.child.as_mut()));
    drop((listeners, commands));
    drop(bus);
    Bus::remove_leftovers(&prefix);
    result
}

/// The episode `file` runs, once everything it names is accepted: bad input
/// is refused before anything starts.
fn accepted(file: &LaunchFile) -> anyhow::Result<world::ResolvedEpisode> {
    file.check().map_err(|e| bad_input(format!("launch file: {e}")))?;
    if let Some(config) = file.zenoh_config.as_deref().filter(|c| !c.is_file()) {
        return Err(bad_input(format!(
            "{}: no such Zenoh configuration file",
            config.display()
        )));
    }
    let episode = file.episode.resolve().map_err(bad_input)?;
    if let Some(human) = file
        .processes
        .iter()
        .find(|p| p.kind == Kind::Human && p.host.is_none())
    {
        use std::io::IsTerminal;
        if !(std::io::stdin().is_terminal() && std::io::stdout().is_terminal()) {
            return Err(bad_input(format!(
                "{} is a human robot, whose screen needs this terminal: run it with stdin and stdout on a terminal (not piped or redirected)",
                human.name
            )));
        }
    }
    for p in &file.processes {
        let Some(plan) = p.plan.as_deref() else { continue };
        agents::Plan::load(plan, &episode.layout).map_err(|e| match &file.origin {
            Origin::File(path) => bad_input(format!("{}: process {}: {e}", path.display(), p.name)),
            Origin::Flags => bad_input(format!("--{}-plan: {e}", p.name)),
        })?;
    }
    Ok(episode)
}

/// The solve requests the first tick makes of this host's solver: those of
/// every social robot not on a robot host.
fn cold_solves(file: &LaunchFile, episode: &world::ResolvedEpisode) -> u64 {
    let config = file.planner.config(Some(&file.pruning));
    file.processes
        .iter()
        .filter(|p| p.kind == Kind::Social && p.host.is_none())
        .filter_map(|p| p.robot_played())
        .map(|r| agents::SocialRobot::new(r, episode.scenario.robots[r].clone(), config).solves_next_plan() as u64)
        .sum()
}

/// Joins bus `prefix` as the launcher, refusing one where another run's
/// processes live (observers, a test's watcher, may be there).
fn join_unused(prefix: &str) -> anyhow::Result<Bus> {
    let reclaimed = Bus::reclaim_dead_runs();
    if reclaimed > 0 {
        eprintln!(
            "lsmdp run: removed {} that runs killed earlier left behind",
            crate::console::counted(reclaimed, "shared-memory file")
        );
    }
    let bus = Bus::join(prefix, "launcher")?;
    bus.cleanup_dead_nodes();
    let others = bus
        .live_nodes()
        .iter()
        .filter(|n| bus_schemas::introspect::RUN_PROCESSES.contains(&n.as_str()))
        .count()
        - 1;
    if others > 0 {
        return Err(bad_input(format!(
            "bus prefix {prefix} is in use by a live run ({others} processes); choose another --prefix"
        )));
    }
    Ok(bus)
}

/// The processes this launcher starts for `file`, with their command lines,
/// in the order they start: solver, then world, then robots, then the relay
/// that offers the others to their hosts, each listening before the next
/// speaks. Writes the offers to robot hosts.
fn processes(
    file: &LaunchFile,
    prefix: &str,
    out: &Path,
    episode: &world::ResolvedEpisode,
    token: u64,
) -> anyhow::Result<Vec<Managed>> {
    let backend = solver::select::resolve(file.planner.backend);
    let parameters = file.planner.config(Some(&file.pruning)).record_parameters(backend);
    let offers = crate::robot_host::write_offers(file, prefix, out, episode, token)?;
    let mut managed: Vec<Managed> = local_processes(file)
        .iter()
        .map(|spec| {
            let args = match spec.kind {
                Kind::Relay => [
                    crate::robot_host::relay_arguments(prefix, &offers),
                    zenoh_config_flag(file.zenoh_config.as_deref()),
                ]
                .concat(),
                _ => arguments(file, spec, prefix, out, episode, &parameters),
            };
            Managed::new(spec.clone(), args)
        })
        .collect();
    managed.sort_by_key(|m| m.spec.kind as u8);
    Ok(managed)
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

/// A robot a robot host runs for this run.
struct RemoteRobot {
    name: String,
    robot: u8,
    endpoint: String,
}

/// The robots `file` places on robot hosts.
fn remote_robots(file: &LaunchFile) -> Vec<RemoteRobot> {
    file.robot_hosts()
        .into_iter()
        .flat_map(|(endpoint, specs)| {
            specs.into_iter().map(move |p| RemoteRobot {
                name: p.name.clone(),
                robot: p.robot.unwrap_or(0),
                endpoint: endpoint.clone(),
            })
        })
        .collect()
}

/// A run being supervised: what the launcher holds while it keeps its processes.
struct Run<'a> {
    console: &'a mut Console,
    bus: &'a Bus,
    listeners: &'a Listeners,
    commands: &'a RunCommands<'a>,
    out: &'a Path,
    remote: Vec<RemoteRobot>,
    /// The first tick's solve requests of the social robots on this host.
    cold_solves: u64,
}

impl Run<'_> {
    /// Starts `managed`, then the world, and keeps them until the episode
    /// ends, a signal comes, or a process it cannot do without fails.
    fn supervise(mut self, managed: &mut [Managed], watch: &mut dyn Watch) -> anyhow::Result<Ending> {
        let bin_dir = bin_dir()?;
        for m in managed.iter_mut() {
            match m.spec.kind == Kind::Solver && m.spec.host.is_some() {
                true => self.start_remote_solver(m, &bin_dir)?,
                false => m.start(&bin_dir, self.out, self.commands.token, self.bus, &self.listeners.hello)?,
            }
        }
        self.await_remote_robots(managed)?;
        self.commands.send(CommandKind::Start)?;
        let mut progress = Progress::new(self.cold_solves, self.console)?;
        let mut stayed = [false; 2];
        loop {
            if !self.bus.wait(bus_schemas::FALLBACK_POLL) {
                self.console.say("lsmdp run: interrupted; stopping every process\n")?;
                return Ok(Ending::Interrupted);
            }
            progress.take_in(self.listeners, self.console, watch)?;
            report_hosts(&self.listeners.hosts, self.console)?;
            self.hear_robots_gone(&mut stayed)?;
            for m in managed.iter_mut() {
                let Some(status) = m.exited()? else { continue };
                if m.spec.kind == Kind::World && status.success() {
                    progress.take_in(self.listeners, self.console, watch)?;
                    progress.flush(self.console)?;
                    return Ok(Ending::Completed);
                }
                self.after_exit(m, status, &bin_dir)?;
            }
        }
    }

    /// Starts the bridge to the run's solver hosts (`lsmdp-bridge run`) and
    /// waits for its hello, which comes once a host serves: says meanwhile
    /// what it finds of the hosts, and when none has answered yet. A host's
    /// refusal ends the bridge, and so the wait, at once, with its reason.
    fn start_remote_solver(&mut self, m: &mut Managed, bin_dir: &Path) -> anyhow::Result<()> {
        spawn(m, bin_dir, self.out, self.commands.token)?;
        let log = log_path(self.out, &m.spec);
        let starting = Starting {
            name: &m.spec.name,
            role: Role::Solver,
            robot: 0,
            log: Some(&log),
        };
        let child = m
            .child
            .as_mut()
            .ok_or_else(|| anyhow!("{} was not started", m.spec.name))?;
        let mut silence = Unanswered::new(m.spec.host.as_deref().unwrap_or_default());
        let (listeners, console) = (self.listeners, &mut *self.console);
        let mut heard = || -> anyhow::Result<()> {
            let events = report_hosts(&listeners.hosts, console)?;
            silence.heard(&events, console)
        };
        let awaited = std::slice::from_ref(&starting);
        await_hellos(self.bus, &listeners.hello, child, awaited, READY_TIMEOUT, &mut heard).map(drop)
    }

    /// Says which robots on robot hosts their hosts gave up on (once each).
    fn hear_robots_gone(&mut self, stayed: &mut [bool; 2]) -> anyhow::Result<()> {
        while let Some(c) = self.listeners.commands.receive()? {
            let Some(CommandKind::Gone(robot)) = c.kind() else {
                continue;
            };
            if let Some(r) = self
                .remote
                .iter()
                .find(|r| c.token == self.commands.token && usize::from(r.robot) == robot)
                && !std::mem::replace(&mut stayed[usize::from(r.robot)], true)
            {
                self.console.say(&format!(
                    "lsmdp run: {} stays for the rest of the episode (see its robot host's log)\n",
                    r.name
                ))?;
            }
        }
        Ok(())
    }

    /// Does what the restart policy says about `m`, which exited with
    /// `status` (the world's success, the episode's end, is the caller's).
    fn after_exit(&mut self, m: &mut Managed, status: std::process::ExitStatus, bin_dir: &Path) -> anyhow::Result<()> {
        let decision = m.decide(status);
        if decision != Decision::Finished {
            self.console
                .say(&format!("lsmdp run: {} {}\n", m.spec.name, describe(status)))?;
            self.bus.cleanup_dead_nodes();
        }
        match decision {
            // Robots and the solver end by themselves when the episode does;
            // a robot that left before the end (asked to): the world stops waiting for it.
            Decision::Finished => match m.spec.robot_played() {
                Some(robot) => self.commands.send(CommandKind::Gone(robot)),
                None => Ok(()),
            },
            Decision::Restart { attempt, allowed } => {
                self.console.say(&format!(
                    "lsmdp run: restarting {} ({attempt} of {allowed})\n",
                    m.spec.name
                ))?;
                m.restart(bin_dir, self.out, self.commands.token)
            }
            Decision::GiveUp if Exit::of(status) == Exit::CannotGoOn => {
                let log = log_path(self.out, &m.spec);
                bail!(
                    "{} cannot go on: {}; see {}",
                    m.spec.name,
                    last_log_line(&log),
                    log.display()
                )
            }
            Decision::GiveUp => match m.spec.robot_played() {
                Some(robot) => {
                    self.console.say(&format!(
                        "lsmdp run: {} stays for the rest of the episode\n",
                        m.spec.name
                    ))?;
                    self.commands.send(CommandKind::Gone(robot))
                }
                None => bail!(
                    "{} {}; see {}",
                    m.spec.name,
                    describe(status),
                    log_path(self.out, &m.spec).display()
                ),
            },
        }
    }

    /// Waits for the hellos of the robots on robot hosts, which come through
    /// the relay (the last process started) once their hosts have started
    /// them; says what the relay finds meanwhile, and fails at once when a
    /// robot host is refused or goes before its robots are ready.
    fn await_remote_robots(&mut self, managed: &mut [Managed]) -> anyhow::Result<()> {
        let (bus, listeners, out, remote) = (self.bus, self.listeners, self.out, &self.remote);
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
            let events = report_hosts(&listeners.hosts, self.console)?;
            if events
                .iter()
                .any(|e| [HostEvent::RobotsLost, HostEvent::RobotsRefused].contains(e))
            {
                bail!(
                    "a robot host went or was refused before its robots were ready; see {} (and that host's own output)",
                    log.display()
                );
            }
            Ok(())
        };
        await_hellos(bus, &listeners.hello, child, &awaited, READY_TIMEOUT, &mut heard).map(drop)
    }
}
