//! Multi-process end-to-end tests: real `lsmdp run` launches (solver, world
//! and robot processes) on private iceoryx2 prefixes, provoked faults, and
//! checks of what came out of them. This library holds the shared helpers.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use bus_schemas::{Bus, Hello, Role, Sub, WorldState};

/// A workspace binary built next to the test (`cargo test --workspace` builds them all).
pub fn binary(name: &str) -> PathBuf {
    let dir = std::env::current_exe()
        .expect("test exe")
        .parent()
        .and_then(Path::parent)
        .expect("target dir")
        .to_path_buf();
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is not built: run `cargo build --workspace` first",
        path.display()
    );
    path
}

/// The repository root, where tests run commands.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A fresh folder for one test's outputs.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lsmdp-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A prefix no other test uses.
pub fn prefix(name: &str) -> String {
    format!("t{}_{name}_", std::process::id())
}

/// `lsmdp ARGS` in the repository root, in a headless-safe environment.
pub fn command(args: &[&str]) -> Command {
    let mut c = Command::new(binary("lsmdp"));
    c.args(args).current_dir(root());
    // Mesa's Vulkan driver asks Wayland for a display when wgpu probes for an
    // adapter, and libwayland prints two lines when XDG_RUNTIME_DIR is unset,
    // as on CI machines; give it a private one so stderr holds only our lines.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join(format!("lsmdp-xdg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::set_permissions(&dir, std::os::unix::fs::PermissionsExt::from_mode(0o700)).unwrap();
        c.env("XDG_RUNTIME_DIR", dir);
    }
    c
}

/// `lsmdp ARGS`, started in the repository root, output captured.
pub fn spawn_lsmdp(args: &[&str]) -> Child {
    command(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("lsmdp starts")
}

/// `lsmdp ARGS` to its end.
pub fn lsmdp(args: &[&str]) -> Output {
    spawn_lsmdp(args).wait_with_output().expect("lsmdp runs")
}

/// Runs `lsmdp play` with `args` and returns its record.
pub fn play_record(dir: &Path, name: &str, args: &[&str]) -> String {
    let out = dir.join(name);
    // Tests of run after run compare each against play again: `--force`
    // replaces play's earlier record.
    let mut all = vec!["play", "--force", "--out", out.to_str().unwrap()];
    all.extend_from_slice(args);
    let o = lsmdp(&all);
    assert!(
        o.status.success(),
        "play failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::read_to_string(out).unwrap()
}

/// A test's own seat on a run's bus: it sees hellos and world states.
pub struct Watcher {
    /// The bus of the run.
    pub bus: Bus,
    hello: Sub<Hello>,
    states: Sub<WorldState>,
    /// The latest tick whose state was seen.
    pub tick: Option<u32>,
}

impl Watcher {
    /// Joins the run on `prefix` (before or after it starts).
    pub fn join(prefix: &str) -> Watcher {
        let bus = Bus::join(prefix, "test-watcher").expect("join the bus");
        Watcher {
            hello: bus.hello_subscriber().unwrap(),
            states: bus.world_state_subscriber().unwrap(),
            bus,
            tick: None,
        }
    }

    /// Waits until the world has published the state of `tick`; panics after `timeout`.
    pub fn until_tick(&mut self, tick: u32, timeout: Duration) {
        let started = Instant::now();
        while self.tick.is_none_or(|t| t < tick) {
            while let Some(s) = self.states.receive().unwrap() {
                self.tick = Some(self.tick.map_or(s.tick, |t| t.max(s.tick)));
            }
            assert!(started.elapsed() < timeout, "the world did not reach tick {tick}");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The process id a process of `role` (robot `robot`) said hello with.
    pub fn pid_of(&mut self, role: Role, robot: u32, timeout: Duration) -> u32 {
        let started = Instant::now();
        loop {
            if let Some(pid) = self.next_hello(role, robot) {
                return pid;
            }
            assert!(started.elapsed() < timeout, "no hello from {role:?} {robot}");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The pid of the next hello from a process of `role` (robot `robot`)
    /// that has arrived, if one has; the hellos before it are passed over.
    pub fn next_hello(&mut self, role: Role, robot: u32) -> Option<u32> {
        while let Some(h) = self.hello.receive().unwrap() {
            if h.role == role as u32 && (role != Role::Agent || h.robot == robot) {
                return Some(h.pid);
            }
        }
        None
    }
}

/// Stops `child` as a user would, so a failing test leaves no process or
/// shared memory behind: Ctrl-C first (a launcher stops its run's
/// processes, a player removes its bus), SIGKILL after 10 s.
pub fn stop_gently(child: &mut Child) {
    if matches!(child.try_wait(), Ok(Some(_))) {
        return; // reaped: its pid may be another process's now
    }
    // Not `kill`: a drop must not panic, even where the signal finds no one.
    let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let started = Instant::now();
    while child.try_wait().ok().flatten().is_none() && started.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// Sends `signal` (`-9`, `-INT`, ...) to `pid`, as a user's `kill` would.
pub fn kill(pid: u32, signal: &str) {
    let status = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success(), "kill {signal} {pid} failed");
}

/// The lines of a record after its header, parsed.
pub fn ticks(record: &str) -> Vec<serde_json::Value> {
    record
        .lines()
        .skip(1)
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect()
}

/// A `lsmdp run` started on its own prefix, with a test watching its bus.
pub struct StartedRun {
    /// The test's scratch folder.
    pub dir: PathBuf,
    /// The run's folder (record and logs).
    pub out: PathBuf,
    /// The run's bus prefix.
    pub prefix: String,
    /// The test's seat on the bus.
    pub watcher: Watcher,
    /// The launcher.
    pub child: Child,
}

/// Starts `lsmdp run ARGS --prefix P --out DIR` for the test `name`, on the
/// tiny world unless `ARGS` names a layout.
pub fn start_run(name: &str, args: &[&str]) -> StartedRun {
    let dir = scratch(name);
    let prefix = prefix(name);
    let watcher = Watcher::join(&prefix);
    let out = dir.join("run");
    let mut all = vec!["run", "--prefix", &prefix];
    if !args.contains(&"--layout") {
        all.extend(["--layout", "scenarios/layouts/tiny.toml"]);
    }
    all.extend(["--out", out.to_str().unwrap()]);
    all.extend_from_slice(args);
    let child = spawn_lsmdp(&all);
    StartedRun {
        dir,
        out,
        prefix,
        watcher,
        child,
    }
}

/// Asserts that the run in `out` recorded what `lsmdp play PLAY_ARGS`
/// records (cache hit counts aside); `what` says which run, for the failure.
pub fn assert_same_as_play(dir: &Path, out: &Path, play_args: &[&str], what: &str) {
    let record = std::fs::read_to_string(out.join("record.jsonl")).expect("the run's record");
    let play = play_record(dir, "play.jsonl", play_args);
    assert_eq!(
        comparable(&record),
        comparable(&play),
        "{what}: the record differs from play's"
    );
}

/// A record's lines with the solver-cache hit counts taken out
/// ([`world::record::comparable`]): what two runs of one episode share.
pub fn comparable(record: &str) -> Vec<serde_json::Value> {
    world::record::comparable(record).expect("a record")
}

/// Asserts that `o` is the refusal of bad input: exit 2 and one line on
/// stderr containing `expected`; `what` says which case, for the failure.
pub fn assert_refused(o: &Output, expected: &str, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{what}: {err}");
    assert_eq!(err.lines().count(), 1, "{what}: not one line: {err}");
    assert!(err.contains(expected), "{what}: {err}");
}

/// How long a run under test may take before it counts as stalled.
pub const LONG: Duration = Duration::from_secs(300);

/// The fault moments, seeded from the clock and printed, so a failure can be
/// replayed with `LSMDP_FAULT_SEED`.
pub struct Moments(world::Draws);

impl Default for Moments {
    fn default() -> Moments {
        Moments::new()
    }
}

impl Moments {
    /// Moments from `LSMDP_FAULT_SEED`, or from the clock.
    pub fn new() -> Moments {
        let seed = std::env::var("LSMDP_FAULT_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .unwrap()
                    .as_nanos() as u64
            });
        eprintln!("fault moments from LSMDP_FAULT_SEED={seed}");
        Moments(world::Draws::new(seed))
    }

    /// A number in `range`.
    pub fn pick(&mut self, range: std::ops::Range<u64>) -> u64 {
        range.start + self.0.below(range.end - range.start)
    }
}

/// The launcher's output once it exits; fails the test (killing it) if it
/// is still running after `LONG`: a stall is a failure, not a wait. Its
/// output is read as it comes, so a long episode never fills the pipe.
pub fn finish(mut child: Child) -> Output {
    use std::io::Read;
    let mut stdout = child.stdout.take().expect("piped");
    let reader = std::thread::spawn(move || {
        let mut text = Vec::new();
        let _ = stdout.read_to_end(&mut text);
        text
    });
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if started.elapsed() > LONG {
            let _ = child.kill();
            let _ = child.wait();
            let printed = reader.join().unwrap();
            panic!("the run stalled:\n{}", String::from_utf8_lossy(&printed));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stderr = child.wait_with_output().map(|o| o.stderr).unwrap_or_default();
    Output {
        status,
        stdout: reader.join().unwrap(),
        stderr,
    }
}

/// The launcher's stdout once it has exited 0 (see [`finish`]); fails the
/// test with both its outputs otherwise. `what` says which run.
pub fn finish_ok(child: Child, what: &str) -> String {
    let o = finish(child);
    let printed = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{what}: {printed}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    printed
}
