//! The processes a launcher starts: their command lines' environment, their
//! logs, the hello each says once it listens, how their ends are described,
//! and how they are stopped. The launcher (`supervisor`), the robot host,
//! the solver host and the load tests all start processes this way.

use std::fs::File;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use bus_schemas::{Bus, CommandKind, HELLO_MAGIC, Hello, Role, Sub, check_schema};

use crate::launch_file::{Kind, ProcessSpec};
use crate::restart::{self, Decision, Exit};

/// How long a process may take to say hello.
pub const READY_TIMEOUT: Duration = Duration::from_secs(60);

/// How long processes get to exit after the stop command.
pub const STOP_GRACE: Duration = Duration::from_secs(5);

/// One supervised process.
pub struct Managed {
    /// What the launch file says of it.
    pub spec: ProcessSpec,
    /// Its command line, without the binary.
    pub args: Vec<String>,
    /// The running process, while it runs.
    pub child: Option<Child>,
    /// How often it has been restarted.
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

    /// What its restart policy makes of its exit with `status`.
    pub fn decide(&self, status: ExitStatus) -> Decision {
        restart::decide(
            self.spec.restart,
            self.spec.max_restarts,
            self.restarts,
            Exit::of(status),
        )
    }

    /// Starts it again after a failure, as [`Decision::Restart`] said: a
    /// world goes on from its record (`--resume`), not from tick 0.
    pub fn restart(&mut self, bin_dir: &Path, out: &Path, token: u64) -> anyhow::Result<()> {
        self.restarts += 1;
        if self.spec.kind == Kind::World && !self.args.iter().any(|a| a == "--resume") {
            self.args.push("--resume".into());
        }
        spawn(self, bin_dir, out, token)
    }
}

/// The folder of the running executable, where its sibling binaries are.
pub fn bin_dir() -> std::io::Result<PathBuf> {
    Ok(std::env::current_exe()?
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default())
}

/// The commands a launcher sends the processes it started, with its run's
/// token: they obey no one else's.
pub struct RunCommands<'a> {
    bus: &'a Bus,
    publisher: bus_schemas::Pub<bus_schemas::Command>,
    /// The run's token, which the launcher's children were given.
    pub token: u64,
}

impl<'a> RunCommands<'a> {
    /// Commands on `bus` under `token`.
    pub fn new(bus: &'a Bus, token: u64) -> anyhow::Result<RunCommands<'a>> {
        Ok(RunCommands {
            bus,
            publisher: bus.command_publisher()?,
            token,
        })
    }

    /// Sends `command` to every process of the run.
    pub fn send(&self, command: CommandKind) -> anyhow::Result<()> {
        let message = bus_schemas::Command::new(command, self.token);
        Ok(self.bus.send(&self.publisher, message)?)
    }

    /// The one way a launcher ends what it started: the stop command, then
    /// [`STOP_GRACE`] for all of `children` to exit, then a kill for any
    /// left, and the dead nodes' ports cleared from the bus.
    pub fn stop<'c>(&self, children: impl IntoIterator<Item = &'c mut Child>) {
        let _ = self.send(CommandKind::Stop);
        let deadline = Instant::now() + STOP_GRACE;
        for child in children {
            reap(child, deadline);
        }
        self.bus.cleanup_dead_nodes();
    }
}

/// A fresh bus prefix for a run of this process.
pub fn fresh_prefix() -> String {
    format!("lsmdp_{}_{}", std::process::id(), unique_suffix())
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

/// Where process `spec` of a run in `out` writes its output.
pub fn log_path(out: &Path, spec: &ProcessSpec) -> PathBuf {
    out.join(format!("{}.log", spec.name))
}

/// The last line a process wrote to its log: usually why it stopped.
pub fn last_log_line(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines().last().unwrap_or("(its log is empty)").to_string()
}

/// The command line of a process a launcher starts: `exe` (which must be
/// built) with `args`, told the launcher's pid, so that it ends with it, and
/// the run's `token`, when there is one, so that it obeys only this launcher.
pub fn child_command(exe: &Path, args: &[String], token: Option<u64>) -> anyhow::Result<Command> {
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
pub fn spawn(m: &mut Managed, bin_dir: &Path, out: &Path, token: u64) -> anyhow::Result<()> {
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
    await_hello(bus, hello, child, &starting).map(drop)
}

/// A process a launcher has started and waits for.
pub struct Starting<'a> {
    /// What errors call it.
    pub name: &'a str,
    /// The role its hello names.
    pub role: Role,
    /// For a robot: which.
    pub robot: u32,
    /// Its log, whose last line says why it stopped (none: its output is on the terminal).
    pub log: Option<&'a Path>,
}

/// Waits for the hello of `child`, started as `starting`, refusing one from
/// another schema, one that exits first, and one that takes longer than
/// [`READY_TIMEOUT`]: how every launcher waits for what it starts.
pub fn await_hello(bus: &Bus, hello: &Sub<Hello>, child: &mut Child, starting: &Starting) -> anyhow::Result<Hello> {
    let nothing = &mut || Ok(());
    let ready = await_hellos(
        bus,
        hello,
        child,
        std::slice::from_ref(starting),
        READY_TIMEOUT,
        nothing,
    );
    match ready {
        Ok(mut hellos) => Ok(hellos.remove(0)),
        Err(e) => {
            let _ = child.kill(); // not ready: not kept
            Err(e)
        }
    }
}

/// Waits for the hellos of every one of `awaited`, in any order (returned
/// in the order they came), all
/// started by `child` (itself, or on other hosts through it), within
/// `timeout`, refusing as [`await_hello`] does; `heard` looks at whatever
/// else comes meanwhile, and may end the wait with an error. Errors name
/// the first still awaited; `child` is left running (a relay carries the
/// launcher's stop to its robot hosts).
pub fn await_hellos(
    bus: &Bus,
    hello: &Sub<Hello>,
    child: &mut Child,
    awaited: &[Starting],
    timeout: Duration,
    heard: &mut dyn FnMut() -> anyhow::Result<()>,
) -> anyhow::Result<Vec<Hello>> {
    let mut waiting: Vec<&Starting> = awaited.iter().collect();
    let mut heard_from = Vec::new();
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
            heard_from.push(*h);
        }
        if waiting.is_empty() {
            return Ok(heard_from);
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
            return Err(crate::console::Interrupted(format!("interrupted while starting {name}")).into());
        }
    }
    Ok(heard_from)
}

/// "(pid N) exited with status 3" / "(pid N) was killed by signal 9".
pub fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with status {code}"),
        (None, Some(signal)) => format!("was killed by signal {signal}"),
        _ => "ended".to_string(),
    }
}

/// Waits for `child`, told to stop, to exit until `deadline`, then kills
/// it: how every process a launcher started is ended.
pub fn reap(child: &mut Child, deadline: Instant) {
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
