//! Beyond one machine: solver hosts (`lsmdp serve solver`) and runs that use
//! them (`lsmdp run --solver`), each on its own iceoryx2 prefix, joined only
//! by Zenoh on the loopback (and, where the machine allows it, across two
//! network namespaces joined by a veth pair). Every episode must record what
//! `lsmdp play` records.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use bus_schemas::Role;
use lsmdp_tests::*;

const TINY: &str = "scenarios/layouts/tiny.toml";
const SMALL: &str = "scenarios/layouts/small.toml";

/// A solver host started by the test: `lsmdp serve solver`, in a process
/// group of its own (its bridge and solvers with it), its output in a file.
struct SolverHost {
    child: Child,
    endpoint: String,
    output: PathBuf,
}

impl SolverHost {
    /// Starts a host (of `layout` only, when given) listening on a free
    /// loopback port, with `flags` (`--memory-mib`, ...); waits until it serves.
    fn start(dir: &Path, name: &str, layout: Option<&str>, flags: &[&str]) -> SolverHost {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        SolverHost::start_at(dir, name, layout, flags, &endpoint, &[])
    }

    /// Starts a host listening on `endpoint`, run under `wrapper` (such as `ip netns exec NS`).
    fn start_at(
        dir: &Path,
        name: &str,
        layout: Option<&str>,
        flags: &[&str],
        endpoint: &str,
        wrapper: &[&str],
    ) -> SolverHost {
        use std::os::unix::process::CommandExt;
        let host_prefix = prefix(name);
        let output = dir.join(format!("{name}.out"));
        let file = std::fs::File::create(&output).unwrap();
        let mut args = vec![
            "serve",
            "solver",
            "--listen",
            endpoint,
            "--name",
            name,
            "--backend",
            "cpu",
            "--prefix",
            &host_prefix,
        ];
        if let Some(layout) = layout {
            args.extend(["--layout", layout]);
        }
        args.extend_from_slice(flags);
        let child = wrapped(wrapper, &args)
            .stdin(Stdio::null())
            .stdout(file.try_clone().unwrap())
            .stderr(file)
            .process_group(0)
            .spawn()
            .expect("lsmdp serve starts");
        let mut host = SolverHost {
            child,
            endpoint: endpoint.to_string(),
            output,
        };
        // Serving once it says so (its bridge listens); a host that ends
        // first fails the test at once.
        let started = Instant::now();
        while !host.said().contains("lsmdp serve solver: serving on") {
            if let Ok(Some(status)) = host.child.try_wait() {
                panic!("the solver host {name} {status} before it served: {}", host.said());
            }
            assert!(started.elapsed() < LONG, "the solver host {name} did not start");
            std::thread::sleep(Duration::from_millis(20));
        }
        host
    }

    /// What it printed so far.
    fn said(&self) -> String {
        std::fs::read_to_string(&self.output).unwrap_or_default()
    }

    /// The host as a machine that dies: its whole process group SIGKILLed at once.
    fn crash(mut self) {
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{}", self.child.id())])
            .status();
        let _ = self.child.wait();
    }

    /// Ctrl-C, and its output.
    fn stop(mut self) -> String {
        self.interrupt();
        self.said()
    }

    /// Ctrl-C, as a user ends a host; its group SIGKILLed if it has not ended in 10 s.
    fn interrupt(&mut self) {
        if !matches!(self.child.try_wait(), Ok(None)) {
            return;
        }
        kill(self.child.id(), "-INT");
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline && matches!(self.child.try_wait(), Ok(None)) {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{}", self.child.id())])
            .stderr(Stdio::null())
            .status();
        let _ = self.child.wait();
    }
}

impl Drop for SolverHost {
    /// A test that fails leaves no host behind (a host outlives its shell).
    fn drop(&mut self) {
        self.interrupt();
    }
}

/// When a fault lands: a random tick of a range, then a random number of ms.
struct Moment {
    ticks: std::ops::Range<u64>,
    ms: std::ops::Range<u64>,
}

/// A tick of the tiny world's 40 (about 0.1 s each), early enough to leave
/// ticks after it.
const SOME_TICK: Moment = Moment {
    ticks: 1..34,
    ms: 0..30,
};

/// Within the small world's first tick at levels 1,1 (about 2 s: its
/// tables are solved; the ticks after it take a few ms, quicker than the
/// test sees them).
const IN_THE_FIRST_TICK: Moment = Moment {
    ticks: 0..1,
    ms: 0..1500,
};

impl Moment {
    /// Waits for a moment drawn from `moments`; the tick it is in.
    fn reach(&self, moments: &mut Moments, watcher: &mut Watcher) -> u32 {
        let at = moments.pick(self.ticks.clone()) as u32;
        watcher.until_tick(at, LONG);
        std::thread::sleep(Duration::from_millis(moments.pick(self.ms.clone())));
        at
    }
}

/// Kills a host of `run` on `layout` (`crash`) at a moment drawn from
/// `moments`; the episode must complete and the launcher report `host`
/// ("solver host first") gone. The run's folder, and the tick the host died in.
fn lose_a_host(
    run: StartedRun,
    moment: &Moment,
    moments: &mut Moments,
    layout: &str,
    host: &str,
    crash: impl FnOnce(),
) -> (PathBuf, u32) {
    let StartedRun {
        out,
        mut watcher,
        child,
        ..
    } = run;
    let world = watcher.pid_of(Role::World, 0, LONG);
    let at = moment.reach(moments, &mut watcher);
    eprintln!("{layout}: the {host} dies at tick {at}");
    mid_tick(world, crash);
    let printed = finish_ok(child, &format!("{layout}, the {host} killed at tick {at}"));
    assert!(
        printed.contains(host) && printed.contains("is gone"),
        "the launcher reports the {host} gone: {printed}"
    );
    (out, at)
}

/// Does `fault` with the world held still (SIGSTOP, then SIGCONT 100 ms
/// after), so that the tick it lands in cannot end first.
fn mid_tick(world: u32, fault: impl FnOnce()) {
    kill(world, "-STOP");
    fault();
    std::thread::sleep(Duration::from_millis(100));
    kill(world, "-CONT");
}

/// `lsmdp ARGS` in the repository root, run under `wrapper` when it is not empty.
fn wrapped(wrapper: &[&str], args: &[&str]) -> Command {
    if wrapper.is_empty() {
        return command(args);
    }
    let mut c = Command::new(wrapper[0]);
    c.args(&wrapper[1..])
        .arg(binary("lsmdp"))
        .args(args)
        .current_dir(root());
    c
}

/// A loopback port nothing listens on now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `lsmdp run --solver ENDPOINTS ARGS` on a fresh prefix, to its end.
fn run_with(dir: &Path, name: &str, endpoints: &[&str], args: &[&str], wrapper: &[&str]) -> (PathBuf, String) {
    let out = dir.join(name);
    let run_prefix = prefix(name);
    let solver = endpoints.join(",");
    let mut all = vec![
        "run",
        "--prefix",
        &run_prefix,
        "--out",
        out.to_str().unwrap(),
        "--solver",
        &solver,
    ];
    all.extend_from_slice(args);
    let child = wrapped(wrapper, &all)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("lsmdp run starts");
    let o = finish(child);
    let printed = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{name}: the run failed: {printed}{}\nbridge log: {}",
        String::from_utf8_lossy(&o.stderr),
        std::fs::read_to_string(out.join("bridge.log")).unwrap_or_default()
    );
    (out, printed)
}

#[test]
fn a_solver_host_without_a_layout_serves_runs_of_any_layout() {
    // One host, no --layout: the tiny world's run, then the small world's,
    // each with a solver of its layout that the host starts when its run opens it.
    let dir = scratch("remote_solver");
    let host = SolverHost::start(&dir, "hostone", None, &[]);
    for (name, episode) in [
        (
            "tiny",
            ["--layout", TINY, "--ticks", "12", "--fixed-length", "--levels", "2,1"],
        ),
        (
            "small",
            ["--layout", SMALL, "--ticks", "3", "--fixed-length", "--levels", "1,1"],
        ),
    ] {
        let (out, printed) = run_with(&dir, name, &[&host.endpoint], &episode, &[]);
        assert!(
            printed.contains("solver host hostone") && printed.contains("serves this run"),
            "{name}: the launcher names its solver host: {printed}"
        );
        assert_same_as_play(&dir, &out, &episode, &format!("a {name}-world run on a remote solver"));
        // No local solver: the launcher started a bridge in its place.
        assert!(!out.join("solver.log").exists() && out.join("bridge.log").exists());
    }
    let served = host.stop();
    assert!(served.contains("listening on"), "{served}");
    let started: Vec<&str> = served
        .lines()
        .filter(|l| l.contains("starting a solver for layout"))
        .collect();
    assert!(
        started.len() == 2 && started[0].contains("(4x4,") && started[1].contains("(5x5,"),
        "one solver per layout, each started when its first run came: {served}"
    );
}

/// `lsmdp run ARGS --solver ENDPOINT` on the tiny world unless ARGS names a
/// layout, which must fail: its output, and how long it took.
fn refused_run(name: &str, endpoint: &str, args: &[&str]) -> (Output, Duration) {
    let mut all = vec!["--solver", endpoint];
    all.extend_from_slice(args);
    let started = Instant::now();
    let StartedRun { child, .. } = start_run(name, &all);
    let o = finish(child);
    let took = started.elapsed();
    assert!(
        !o.status.success(),
        "{name}: the run went on: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    (o, took)
}

#[test]
fn a_refusing_solver_host_ends_the_run_at_once_saying_why() {
    let dir = scratch("refusals");
    // A host of the tiny world only, and a run of the small world.
    let tiny = SolverHost::start(&dir, "tinyonly", Some(TINY), &[]);
    let episode = ["--layout", SMALL, "--ticks", "3", "--fixed-length"];
    let (o, took) = refused_run("wrong_layout", &tiny.endpoint, &episode);
    let err = String::from_utf8_lossy(&o.stderr);
    let refusal: Vec<&str> = err.lines().filter(|l| l.contains("refused this run")).collect();
    assert!(
        refusal.len() == 1
            && refusal[0].contains("solver host tinyonly")
            && refusal[0].contains("serves only the layout scenarios/layouts/tiny.toml")
            && refusal[0].contains(SMALL),
        "one line naming the host and why: {err}"
    );
    // CI machines are slow: the point is that it comes at once, not after 31 s of silence.
    assert!(took < Duration::from_secs(10), "the refusal took {took:?}: {err}");
    // A host whose memory holds no solver of this layout (64 MiB of cache
    // and the tiny world's 4 MiB, over 50).
    let small = SolverHost::start(&dir, "smallbox", None, &["--memory-mib", "50", "--cache-mib", "64"]);
    let (o, took) = refused_run("no_room", &small.endpoint, &["--ticks", "3", "--fixed-length"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.lines().any(|l| l.contains("solver host smallbox")
            && l.contains("refused this run")
            && l.contains("68 MiB")
            && l.contains("over the host's 50 MiB (lsmdp serve solver --memory-mib)")),
        "one line naming the host and why: {err}"
    );
    assert!(took < Duration::from_secs(10), "the refusal took {took:?}: {err}");
    assert!(tiny.stop().contains("refused run"));
    small.stop();
}

#[test]
fn a_run_where_no_solver_host_answers_says_so_and_keeps_trying() {
    use std::io::BufRead;
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let StartedRun { mut child, .. } = start_run("nobody", &["--solver", &endpoint, "--ticks", "3"]);
    let stdout = child.stdout.take().expect("piped");
    let (lines, heard) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = lines.send((Instant::now(), line));
        }
    });
    let started = Instant::now();
    let said = format!("no solver host answers at {endpoint}");
    let mut printed = String::new();
    let at = loop {
        let Ok((at, line)) = heard.recv_timeout(Duration::from_secs(20)) else {
            let _ = child.kill();
            panic!("no line saying so within 20 s: {printed}");
        };
        printed.push_str(&line);
        printed.push('\n');
        if line.contains(&said) {
            break at;
        }
    };
    let after = at - started;
    assert!(
        after >= Duration::from_secs(2) && after < Duration::from_secs(10),
        "said after {after:?}: {printed}"
    );
    assert!(printed.ends_with("retrying\n"), "{printed}");
    // The user stops it: the run ends as interrupted.
    kill(child.id(), "-INT");
    let deadline = Instant::now() + Duration::from_secs(20);
    while matches!(child.try_wait(), Ok(None)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_solver_host_killed_mid_episode_hands_its_robots_to_another() {
    let mut moments = Moments::new();
    // The small world at levels 1,1: its level-2 robot would take most of a
    // minute to rebuild its tables in a debug build.
    for (layout, levels, ticks, moment) in [
        (TINY, "2,1", 40, SOME_TICK),
        (TINY, "2,1", 40, SOME_TICK),
        (SMALL, "1,1", 10, IN_THE_FIRST_TICK),
    ] {
        let dir = scratch("failover");
        let first = SolverHost::start(&dir, "first", None, &[]);
        let second = SolverHost::start(&dir, "second", None, &[]);
        let ticks_text = ticks.to_string();
        let episode = [
            "--layout",
            layout,
            "--ticks",
            &ticks_text,
            "--fixed-length",
            "--levels",
            levels,
        ];
        let run = start_run_with_solvers(&dir, &[&first.endpoint, &second.endpoint], &episode);
        let (out, at) = lose_a_host(run, &moment, &mut moments, layout, "solver host first", || {
            first.crash()
        });
        assert_same_as_play(
            &dir,
            &out,
            &episode,
            &format!("{layout}, the first host killed at tick {at}"),
        );
        second.stop();
    }
}

#[test]
fn a_run_bridge_killed_mid_episode_is_restarted_and_the_episode_completes() {
    let mut moments = Moments::new();
    let dir = scratch("bridge_kill");
    let host = SolverHost::start(&dir, "steady", None, &[]);
    let episode = ["--layout", TINY, "--ticks", "40", "--fixed-length"];
    let StartedRun {
        out,
        mut watcher,
        child,
        ..
    } = start_run_with_solvers(&dir, &[&host.endpoint], &episode);
    let bridge = watcher.pid_of(Role::Solver, 0, Duration::from_secs(60));
    let at = moments.pick(1..30) as u32;
    watcher.until_tick(at, LONG);
    std::thread::sleep(Duration::from_millis(moments.pick(0..30)));
    eprintln!("the run's bridge dies at tick {at}");
    kill(bridge, "-KILL");
    let printed = finish_ok(child, &format!("bridge killed at tick {at}"));
    assert!(printed.contains("restarting bridge"), "{printed}");
    assert_same_as_play(&dir, &out, &episode, &format!("the run's bridge killed at tick {at}"));
    host.stop();
}

/// `lsmdp run` on the remote solvers at `endpoints`, watched (see [`start_run`]).
fn start_run_with_solvers(dir: &Path, endpoints: &[&str], episode: &[&str]) -> StartedRun {
    let solver = endpoints.join(",");
    let mut args = vec!["--solver", &solver];
    args.extend_from_slice(episode);
    let mut run = start_run("failover_run", &args);
    run.dir = dir.to_path_buf();
    run
}

#[test]
fn a_bridge_of_another_schema_version_is_refused_in_one_line() {
    let dir = scratch("schema");
    let host = SolverHost::start(&dir, "current", Some(TINY), &[]);
    let old = bus_schemas::SCHEMA_VERSION - 1;
    let child = Command::new(binary("lsmdp-bridge"))
        .args([
            "run",
            "--prefix",
            &prefix("oldbridge"),
            "--solver",
            &host.endpoint,
            "--host-timeout-s",
            "3",
        ])
        .env("LSMDP_TEST_SCHEMA_VERSION", old.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A bridge that took the host would run on: a failure, not a wait.
    let mut o = child;
    let started = Instant::now();
    while matches!(o.try_wait(), Ok(None)) && started.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = o.kill();
    let o = o.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(4),
        "a bridge whose only host is refused cannot go on: {err}"
    );
    assert!(started.elapsed() < Duration::from_secs(10), "at once: {err}");
    let versions =
        |line: &&str| line.contains(&format!("version {old}")) && line.contains(&format!("version {}", old + 1));
    let refusals: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("refused solver host current"))
        .collect();
    assert!(
        refusals.len() == 1 && refusals.iter().all(versions),
        "the old bridge refuses the host once: {err}"
    );
    // The host, for its part, refuses the old bridge: one line naming both versions.
    let said = host.stop();
    let refusals: Vec<&str> = said
        .lines()
        .filter(|l| l.starts_with("lsmdp-bridge: refused"))
        .collect();
    assert!(
        refusals.len() == 1 && refusals.iter().all(versions),
        "the host refuses the old bridge once: {said}"
    );
}

#[test]
fn two_runs_on_one_zenoh_network_do_not_meet() {
    // Two episodes at once on one host, told apart by their prefixes: each
    // gets its own answers, so each records what play does.
    let dir = scratch("two_runs");
    let host = SolverHost::start(&dir, "shared", None, &[]);
    let episodes = [
        ["--layout", TINY, "--ticks", "30", "--fixed-length", "--scenario", "77"],
        ["--layout", TINY, "--ticks", "30", "--fixed-length", "--scenario", "12"],
    ];
    let endpoint = host.endpoint.clone();
    let runs: Vec<(PathBuf, String)> = std::thread::scope(|s| {
        let handles: Vec<_> = episodes
            .iter()
            .enumerate()
            .map(|(i, episode)| {
                let (dir, endpoint) = (&dir, &endpoint);
                s.spawn(move || run_with(dir, &format!("run{i}"), &[endpoint], episode, &[]))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for ((out, _), episode) in runs.iter().zip(&episodes) {
        assert_same_as_play(&dir, out, episode, &format!("run of scenario {}", episode[5]));
    }
    let a = comparable(&std::fs::read_to_string(runs[0].0.join("record.jsonl")).unwrap());
    let b = comparable(&std::fs::read_to_string(runs[1].0.join("record.jsonl")).unwrap());
    assert_ne!(a, b, "the two scenarios must differ for the test to tell them apart");
    host.stop();
}

#[test]
fn a_solver_host_serves_run_after_run() {
    // More robots than a host keeps clients for (28), one short run after
    // another: each run's clients go when its bridge does.
    let dir = scratch("run_after_run");
    let host = SolverHost::start(&dir, "busy", Some(TINY), &[]);
    for i in 0..15 {
        run_with(
            &dir,
            &format!("short{i}"),
            &[&host.endpoint],
            &["--layout", TINY, "--ticks", "1", "--fixed-length"],
            &[],
        );
    }
    host.stop();
}

/// Two network namespaces joined by a veth pair, removed on drop.
struct Namespaces {
    names: [String; 2],
}

impl Namespaces {
    /// The pair, or why this machine cannot make one.
    fn make() -> Result<Namespaces, String> {
        let id = std::process::id() % 100_000;
        let names = [format!("lsmdp{id}a"), format!("lsmdp{id}b")];
        let ip = |args: &[&str]| -> Result<(), String> {
            let o = Command::new("ip").args(args).output().map_err(|e| format!("ip: {e}"))?;
            match o.status.success() {
                true => Ok(()),
                false => Err(format!(
                    "ip {}: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&o.stderr).trim()
                )),
            }
        };
        ip(&["netns", "add", &names[0]])?;
        let made = Namespaces { names: names.clone() };
        ip(&["netns", "add", &names[1]])?;
        let [a, b] = [format!("lz{id}a"), format!("lz{id}b")];
        ip(&[
            "link", "add", &a, "netns", &names[0], "type", "veth", "peer", "name", &b, "netns", &names[1],
        ])?;
        for (ns, link, address) in [(&names[0], &a, "10.213.7.1/24"), (&names[1], &b, "10.213.7.2/24")] {
            ip(&["-n", ns, "addr", "add", address, "dev", link])?;
            ip(&["-n", ns, "link", "set", link, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(made)
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        for ns in &self.names {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

#[test]
fn a_solver_host_and_a_robot_host_in_another_network_namespace_serve_a_run() {
    let namespaces = match Namespaces::make() {
        Ok(n) => n,
        Err(why) => {
            eprintln!("skipped: network namespaces are not available here ({why})");
            return;
        }
    };
    let dir = scratch("netns");
    let [host_ns, run_ns] = &namespaces.names;
    let host = SolverHost::start_at(
        &dir,
        "nshost",
        None,
        &[],
        "tcp/10.213.7.1:7447",
        &["ip", "netns", "exec", host_ns],
    );
    // Red there too, with a bridge of its own to the solver host beside it.
    let robots = RobotHost::start_at(
        &dir,
        "nsrobots",
        "tcp/10.213.7.1:7448",
        &["ip", "netns", "exec", host_ns],
    );
    let episode = ["--layout", TINY, "--ticks", "12", "--fixed-length"];
    let placed = ["--robot-host", "1=tcp/10.213.7.1:7448"];
    let started = Instant::now();
    let (out, printed) = run_with(
        &dir,
        "nsrun",
        &["tcp/10.213.7.1:7447"],
        &[&episode[..], &placed].concat(),
        &["ip", "netns", "exec", run_ns],
    );
    assert!(printed.contains("solver host nshost"), "{printed}");
    assert!(printed.contains("robot host nsrobots"), "{printed}");
    assert!(robots.said().contains("gives this host red"), "{}", robots.said());
    assert_same_as_play(
        &dir,
        &out,
        &episode,
        "a run whose solver and robot hosts are in another namespace",
    );
    eprintln!(
        "the run across namespaces took {:.1} s",
        started.elapsed().as_secs_f64()
    );
    host.stop();
}

/// A robot host started by the test: `lsmdp serve robot`, in a process
/// group of its own (its relay, solver and robots with it), its output in a file.
struct RobotHost {
    child: Child,
    endpoint: String,
    output: PathBuf,
}

impl RobotHost {
    /// Starts a robot host listening on a free loopback port; a run may
    /// start before it is up (its relay keeps trying).
    fn start(dir: &Path, name: &str) -> RobotHost {
        RobotHost::start_at(dir, name, &format!("tcp/127.0.0.1:{}", free_port()), &[])
    }

    /// Starts a robot host listening on `endpoint`, run under `wrapper`.
    fn start_at(dir: &Path, name: &str, endpoint: &str, wrapper: &[&str]) -> RobotHost {
        use std::os::unix::process::CommandExt;
        let output = dir.join(format!("{name}.out"));
        let file = std::fs::File::create(&output).unwrap();
        let out = dir.join(name);
        let child = wrapped(
            wrapper,
            &[
                "serve",
                "robot",
                "--listen",
                endpoint,
                "--name",
                name,
                "--out",
                out.to_str().unwrap(),
            ],
        )
        .stdin(Stdio::null())
        .stdout(file.try_clone().unwrap())
        .stderr(file)
        .process_group(0)
        .spawn()
        .expect("lsmdp serve robot starts");
        RobotHost {
            child,
            endpoint: endpoint.to_string(),
            output,
        }
    }

    /// What it printed so far.
    fn said(&self) -> String {
        std::fs::read_to_string(&self.output).unwrap_or_default()
    }

    /// The host as a machine that dies: its whole process group SIGKILLed at once.
    fn crash(mut self) {
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{}", self.child.id())])
            .status();
        let _ = self.child.wait();
    }
}

impl Drop for RobotHost {
    /// A test that fails leaves no host behind.
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{}", self.child.id())])
                .status();
            let _ = self.child.wait();
        }
    }
}

#[test]
fn robots_on_a_robot_host_record_what_play_does_run_after_run() {
    // Red, then yellow, then both, on one robot host: its relay carries
    // states, actions and beliefs; the world and record stay with the launcher.
    let dir = scratch("robot_host");
    let host = RobotHost::start(&dir, "robothost");
    let episode = ["--layout", TINY, "--ticks", "12", "--fixed-length"];
    for (i, robots) in [&["1"][..], &["0"], &["0", "1"]].iter().enumerate() {
        let placed: Vec<String> = robots.iter().map(|r| format!("{r}={}", host.endpoint)).collect();
        let mut args: Vec<&str> = episode.to_vec();
        for p in &placed {
            args.extend(["--robot-host", p]);
        }
        let StartedRun { out, child, .. } = start_run(&format!("robot_host_{i}"), &args);
        let printed = finish_ok(child, &format!("robots {robots:?} on the robot host"));
        assert!(
            printed.contains("robot host robothost (zenoh id") && printed.contains("runs"),
            "the launcher names the robot host: {printed}"
        );
        assert_same_as_play(&dir, &out, &episode, &format!("robots {robots:?} on a robot host"));
        // Those robots' logs are on the robot host, not beside the launcher.
        for (r, name) in [(0, "yellow"), (1, "red")] {
            let here = out.join(format!("{name}.log")).exists();
            assert_eq!(
                here,
                !robots.contains(&r.to_string().as_str()),
                "{name}.log, robots {robots:?}"
            );
        }
    }
    let said = host.said();
    assert_eq!(said.matches("the run is over").count(), 3, "{said}");
}

/// The tiny world's 40 ticks with red on a fresh robot host, twice, the
/// process that says hello as `victim` (robot `robot`) SIGKILLed at a random
/// tick each time: each episode completes with play's record. The robot
/// host and what the launcher printed, for each.
fn red_on_a_robot_host_killing(name: &str, victim: Role, robot: u32, who: &str) -> Vec<(RobotHost, String)> {
    let mut moments = Moments::new();
    (0..2)
        .map(|i| {
            let dir = scratch(&format!("{name}_{i}"));
            let host = RobotHost::start(&dir, "robots");
            let placed = format!("1={}", host.endpoint);
            let episode = ["--layout", TINY, "--ticks", "40", "--fixed-length"];
            let mut args = episode.to_vec();
            args.extend(["--robot-host", &placed]);
            let StartedRun {
                out,
                mut watcher,
                child,
                ..
            } = start_run(&format!("{name}_run"), &args);
            // A robot's hello comes through the relay, with its pid on (this) robot host.
            let pid = watcher.pid_of(victim, robot, LONG);
            let at = moments.pick(1..30) as u32;
            watcher.until_tick(at, LONG);
            std::thread::sleep(Duration::from_millis(moments.pick(0..30)));
            eprintln!("{who} dies at tick {at}");
            kill(pid, "-KILL");
            let what = format!("{who} killed at tick {at}");
            let printed = finish_ok(child, &what);
            assert_same_as_play(&dir, &out, &episode, &what);
            (host, printed)
        })
        .collect()
}

#[test]
fn a_robot_killed_on_its_robot_host_is_restarted_there() {
    for (host, _) in red_on_a_robot_host_killing("robot_restart", Role::Agent, 1, "red on its robot host") {
        assert!(host.said().contains("restarting red"), "{}", host.said());
    }
}

#[test]
fn a_robot_host_that_dies_mid_episode_is_reported_and_its_robot_stays() {
    let mut moments = Moments::new();
    for (layout, levels, length, moment) in [
        (TINY, "2,1", 40, SOME_TICK),
        ("scenarios/layouts/small.toml", "1,1", 10, IN_THE_FIRST_TICK),
    ] {
        let dir = scratch("robot_host_dies");
        let host = RobotHost::start(&dir, "doomed");
        let placed = format!("1={}", host.endpoint);
        let ticks_text = length.to_string();
        let episode = [
            "--layout",
            layout,
            "--ticks",
            &ticks_text,
            "--fixed-length",
            "--levels",
            levels,
        ];
        let mut args = episode.to_vec();
        args.extend(["--robot-host", &placed]);
        let run = start_run("robot_host_dies_run", &args);
        let (out, at) = lose_a_host(run, &moment, &mut moments, layout, "robot host doomed", || host.crash());
        // Red stays from the tick after it went; before, the record is play's.
        let record = std::fs::read_to_string(out.join("record.jsonl")).unwrap();
        let recorded = ticks(&record);
        assert_eq!(recorded.len(), length, "{layout}: every tick recorded");
        let play = play_record(&dir, "play", &episode);
        let played = comparable(&play);
        let mine = comparable(&record);
        let lost = (at as usize).min(recorded.len());
        assert_eq!(mine[..lost], played[..lost], "{layout}: the ticks before the host died");
        let last = &recorded[length - 1];
        assert_eq!(last["defaulted"][1], true, "{layout}: red stays at the end: {last}");
        assert_eq!(last["actions"][1], 0, "{layout}: red stays at the end: {last}");
    }
}

#[test]
fn the_launchers_relay_killed_mid_episode_is_restarted_and_the_episode_completes() {
    for (host, printed) in red_on_a_robot_host_killing("relay_kill", Role::Bridge, 0, "the launcher's relay") {
        assert!(printed.contains("restarting relay"), "{printed}");
        // The robot host served one run throughout: it was not handed the robot again.
        assert_eq!(host.said().matches("gives this host").count(), 1, "{}", host.said());
    }
}

#[test]
fn relays_of_another_schema_version_refuse_each_other_in_one_line() {
    let dir = scratch("relay_schema");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let old = bus_schemas::SCHEMA_VERSION - 1;
    let offer = dir.join("offer.json");
    let robot = bus_schemas::offer::OfferedRobot {
        name: "red".into(),
        kind: bus_schemas::offer::OfferedKind::Social,
        robot: 1,
        restart: bus_schemas::offer::Restart::Never,
        max_restarts: 0,
        args: Vec::new(),
    };
    let typed = bus_schemas::offer::Offer {
        endpoint: endpoint.clone(),
        run: prefix("newrun"),
        token: 7,
        robots: vec![robot],
        solver_hosts: Vec::new(),
        solver_args: Vec::new(),
        files: Vec::new(),
    };
    std::fs::write(&offer, serde_json::to_string(&typed).unwrap()).unwrap();
    let taken = dir.join("taken.json");
    let spawn = |args: &[&str], schema: Option<u32>| {
        let mut c = Command::new(binary("lsmdp-bridge"));
        c.args(args).env(bus_schemas::RUN_TOKEN, "7");
        if let Some(v) = schema {
            c.env("LSMDP_TEST_SCHEMA_VERSION", v.to_string());
        }
        c.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
    };
    let robot_host = spawn(
        &[
            "robot-host",
            "--prefix",
            &prefix("oldrobots"),
            "--listen",
            &endpoint,
            "--taken",
            taken.to_str().unwrap(),
        ],
        Some(old),
    );
    let launcher = spawn(
        &[
            "relay",
            "--prefix",
            &prefix("newrun"),
            "--offer",
            offer.to_str().unwrap(),
        ],
        None,
    );
    // Both refuse at once; give them a few seconds to refuse more than once.
    std::thread::sleep(Duration::from_secs(4));
    let versions =
        |line: &&str| line.contains(&format!("version {old}")) && line.contains(&format!("version {}", old + 1));
    for (who, mut child) in [("the old robot host", robot_host), ("the run's relay", launcher)] {
        let _ = child.kill();
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let refusals: Vec<&str> = err.lines().filter(|l| l.starts_with("lsmdp-bridge: refused")).collect();
        assert!(
            refusals.len() == 1 && refusals.iter().all(versions),
            "{who} refuses once: {err}"
        );
    }
    assert!(!taken.exists(), "the old robot host took the offer");
}
