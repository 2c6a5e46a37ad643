//! Faults at moments the test does not choose: processes killed, paused and
//! orphaned at random ticks and delays, with the defaults a user gets (the
//! ten-minute deadline), and neighbours on the bus. Every episode must
//! complete with the record an undisturbed `lsmdp play` writes.

use std::time::{Duration, Instant};

use bus_schemas::Role;
use lsmdp_tests::*;

const TINY: &str = "scenarios/layouts/tiny.toml";
/// Long enough that a kill at a random tick of the first 30 lands mid-run
/// however fast the ticks go (hundreds a second on the tiny world).
const TICKS: &str = "400";

/// The undisturbed episode, as `lsmdp play` runs it.
const UNDISTURBED: [&str; 7] = ["--layout", TINY, "--levels", "1,0", "--ticks", TICKS, "--fixed-length"];

/// Runs the tiny episode, and once the world reaches a random tick waits a
/// random few milliseconds and does `fault` to the process of `role`
/// (robot `robot`); then checks the episode completed with play's record.
fn disturbed_run(name: &str, role: Role, robot: u32, moments: &mut Moments, fault: impl Fn(u32)) -> String {
    disturbed_run_on(TINY, name, role, robot, moments, fault)
}

/// [`disturbed_run`] on the layout `world`.
fn disturbed_run_on(
    world: &str,
    name: &str,
    role: Role,
    robot: u32,
    moments: &mut Moments,
    fault: impl Fn(u32),
) -> String {
    let StartedRun {
        dir,
        out,
        mut watcher,
        child,
        ..
    } = start_run(
        name,
        &["--layout", world, "--levels", "1,0", "--ticks", TICKS, "--fixed-length"],
    );
    let pid = watcher.pid_of(role, robot, LONG);
    let tick = moments.pick(1..30) as u32;
    watcher.until_tick(tick, LONG);
    std::thread::sleep(Duration::from_millis(moments.pick(0..10)));
    fault(pid);
    let printed = finish_ok(child, &format!("{name} at tick {tick}"));
    let play = ["--layout", world, "--levels", "1,0", "--ticks", TICKS, "--fixed-length"];
    assert_same_as_play(&dir, &out, &play, &format!("{name} at tick {tick}\n{printed}"));
    printed
}

#[test]
fn a_world_killed_at_random_moments_resumes_from_its_record() {
    let mut moments = Moments::new();
    for round in 0..3 {
        let printed = disturbed_run(&format!("w{round}"), Role::World, 0, &mut moments, |pid| {
            kill(pid, "-9")
        });
        assert!(printed.contains("restarting world (1 of 3)"), "{printed}");
    }
}

#[test]
fn a_world_killed_before_the_robots_settle_ends_where_play_does() {
    // The defaults a user gets: levels 2,1 and the end rule, so the episode
    // ends when the robots settle, long before its 40 ticks. The resumed
    // world replays its record through the end rule and ends at the same tick.
    let mut moments = Moments::new();
    for (round, world) in [TINY, TINY, "small"].into_iter().enumerate() {
        let name = format!("e{round}");
        let StartedRun {
            dir,
            out,
            mut watcher,
            child,
            ..
        } = start_run(&name, &["--layout", world]);
        let pid = watcher.pid_of(Role::World, 0, LONG);
        let tick = moments.pick(1..6) as u32;
        watcher.until_tick(tick, LONG);
        std::thread::sleep(Duration::from_millis(moments.pick(0..10)));
        kill(pid, "-9");
        let what = format!("{name} on {world} at tick {tick}");
        let printed = finish_ok(child, &what);
        assert!(printed.contains("restarting world (1 of 3)"), "{what}: {printed}");
        assert!(printed.contains("settled (no change for 5 ticks)"), "{what}: {printed}");
        assert_same_as_play(&dir, &out, &["--layout", world], &what);
        let record = std::fs::read_to_string(out.join("record.jsonl")).unwrap();
        let lines = ticks(&record);
        assert!(lines.len() < 40, "{what}: {} ticks", lines.len());
        assert_eq!(lines.last().unwrap()["end"], "settled", "{what}");
        assert!(
            lines[..lines.len() - 1].iter().all(|t| t.get("end").is_none()),
            "{what}"
        );
        // The last state said the episode was over, so no robot acted on it.
        let world_log = std::fs::read_to_string(out.join("world.log")).unwrap();
        let after_the_end = format!("tick {0} is not the one being played ({0})", lines.len());
        assert!(!world_log.contains(&after_the_end), "{what}: {world_log}");
    }
}

#[test]
fn robots_killed_at_random_moments_rejoin_within_the_default_deadline() {
    let mut moments = Moments::new();
    for round in 0..4 {
        let robot = moments.pick(0..2) as u32;
        let printed = disturbed_run(&format!("r{round}"), Role::Agent, robot, &mut moments, |pid| {
            kill(pid, "-9")
        });
        let name = ["yellow", "red"][robot as usize];
        assert!(printed.contains(&format!("restarting {name} (1 of 3)")), "{printed}");
        assert!(!printed.contains("no answer"), "a tick was defaulted:\n{printed}");
    }
}

#[test]
fn on_the_small_world_too_every_killed_process_is_replaced_and_the_record_kept() {
    let mut moments = Moments::new();
    for (k, (role, robot, name)) in [
        (Role::World, 0, "world"),
        (Role::Agent, 0, "yellow"),
        (Role::Solver, 0, "solver"),
    ]
    .into_iter()
    .enumerate()
    {
        let printed = disturbed_run_on("small", &format!("m{k}"), role, robot, &mut moments, |pid| {
            kill(pid, "-9")
        });
        assert!(printed.contains(&format!("restarting {name} (1 of 3)")), "{printed}");
    }
}

#[test]
fn a_solver_killed_at_random_moments_leaves_the_record_as_it_was() {
    // The robots solve their episode so far again on the new solver: the
    // same requests in the same order give the same tables and beliefs.
    let mut moments = Moments::new();
    for round in 0..2 {
        let printed = disturbed_run(&format!("s{round}"), Role::Solver, 0, &mut moments, |pid| {
            kill(pid, "-9")
        });
        assert!(printed.contains("restarting solver (1 of 3)"), "{printed}");
    }
}

#[test]
fn soak_kills_a_process_per_episode_and_reports_recovery() {
    let dir = scratch("soak");
    let report = dir.join("soak.json");
    let o = lsmdp(&[
        "soak",
        "--episodes",
        "4",
        "--ticks",
        "16",
        "--fixed-length",
        "--out",
        dir.join("episodes").to_str().unwrap(),
        "--json",
        report.to_str().unwrap(),
    ]);
    let printed = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{printed}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        printed.contains("soak: 4 of 4 episodes completed with the undisturbed record"),
        "{printed}"
    );
    // It says which episode it plays: its own defaults, the flags over them.
    assert!(
        printed.starts_with("lsmdp soak: 4 episodes of paper scenario 77 on tiny, levels 1,0")
            && printed.contains("at most 16 ticks, one process killed in each"),
        "{printed}"
    );
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    for run in runs {
        assert_eq!(
            (run["completed"].as_bool(), run["equal"].as_bool()),
            (Some(true), Some(true)),
            "{run}"
        );
        // A recovery, unless the kill landed after the world's last tick (16).
        let after_the_end = run["at_tick"].as_u64().is_some_and(|t| t >= 16);
        assert!(
            run["recovery_ms"].as_f64().is_some_and(|ms| ms >= 0.0) || after_the_end,
            "{run}"
        );
    }
}

#[test]
fn a_robot_paused_and_continued_goes_on_without_a_restart() {
    let mut moments = Moments::new();
    let printed = disturbed_run("stop", Role::Agent, 1, &mut moments, |pid| {
        kill(pid, "-STOP");
        std::thread::sleep(Duration::from_secs(2));
        kill(pid, "-CONT");
    });
    assert!(!printed.contains("restarting"), "{printed}");
    // Signals that are not terminations end nothing either.
    let printed = disturbed_run("urg", Role::Solver, 0, &mut moments, |pid| {
        for signal in ["-URG", "-USR1", "-CONT", "-PROF"] {
            kill(pid, signal);
        }
    });
    assert!(
        !printed.contains("restarting") && !printed.contains("exited"),
        "{printed}"
    );
}

#[test]
fn a_run_whose_shell_exits_keeps_running() {
    let dir = scratch("orphan");
    let out = dir.join("run");
    let log = dir.join("launcher.log");
    let script = format!(
        "{} run --layout {TINY} --levels 1,0 --ticks {TICKS} --fixed-length --out {} >{} 2>&1 &",
        binary("lsmdp").display(),
        out.display(),
        log.display()
    );
    let status = std::process::Command::new("sh")
        .args(["-c", &script])
        .current_dir(root())
        .status()
        .unwrap();
    assert!(status.success());
    let started = Instant::now();
    loop {
        let printed = std::fs::read_to_string(&log).unwrap_or_default();
        if printed.contains("lsmdp run: done:") {
            break;
        }
        assert!(
            !printed.contains("interrupted") && started.elapsed() < LONG,
            "the orphaned run stopped:\n{printed}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_same_as_play(&dir, &out, &UNDISTURBED, "orphaned");
}

#[test]
fn runs_with_prefixes_p_and_p1_and_foreign_files_leave_each_other_alone() {
    let p = prefix("pp");
    let p1 = format!("{p}1");
    let foreign: Vec<std::path::PathBuf> = [format!("{p}_dummy_test"), format!("{p}XYZ"), format!("{p}.notours")]
        .iter()
        .map(|n| std::path::Path::new("/dev/shm").join(n))
        .collect();
    for f in &foreign {
        std::fs::write(f, b"not lsmdp's").unwrap();
    }
    let dir = scratch("pp");
    let start = |prefix: &str, ticks: &str| {
        let out = dir.join(prefix);
        let child = spawn_lsmdp(&[
            "run",
            "--layout",
            TINY,
            "--levels",
            "1,0",
            "--ticks",
            ticks,
            "--fixed-length",
            "--prefix",
            prefix,
            "--out",
            out.to_str().unwrap(),
        ]);
        (out, child)
    };
    // p1 runs longer, so p ends (and cleans up) while p1 is mid-episode.
    let (long_out, long) = start(&p1, "30");
    let (short_out, short) = start(&p, "3");
    for (out, child, want) in [(short_out, short, 3), (long_out, long, 30)] {
        let o = finish(child);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
        let record = std::fs::read_to_string(out.join("record.jsonl")).unwrap();
        assert_eq!(ticks(&record).len(), want);
    }
    for f in &foreign {
        assert!(f.exists(), "{} was deleted", f.display());
        let _ = std::fs::remove_file(f);
    }
}

#[test]
fn a_robot_killed_after_the_bus_history_rejoins_from_the_record() {
    // The bus keeps 1024 ticks of history; the rest comes from the record.
    let StartedRun {
        dir,
        out,
        mut watcher,
        child,
        ..
    } = start_run("long", &["--levels", "1,0", "--ticks", "1200", "--fixed-length"]);
    let pid = watcher.pid_of(Role::Agent, 1, LONG);
    watcher.until_tick(1100, LONG);
    kill(pid, "-9");
    let o = finish(child);
    let printed = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{printed}");
    assert!(printed.contains("restarting red (1 of 3)"), "{printed}");
    let log = std::fs::read_to_string(out.join("red.log")).unwrap();
    assert!(log.contains("ticks before it from"), "{log}");
    let play = ["--layout", TINY, "--levels", "1,0", "--ticks", "1200", "--fixed-length"];
    assert_same_as_play(&dir, &out, &play, "red rejoined after tick 1100");
}

#[test]
fn a_stop_from_anyone_but_the_launcher_is_ignored() {
    let mut moments = Moments::new();
    let StartedRun {
        dir,
        out,
        prefix,
        mut watcher,
        child,
    } = start_run("rogue", &["--levels", "1,0", "--ticks", TICKS, "--fixed-length"]);
    let rogue = bus_schemas::Bus::join(&prefix, "rogue").unwrap();
    let commands = rogue.command_publisher().unwrap();
    watcher.until_tick(moments.pick(1..20) as u32, LONG);
    for token in [0, 1, u64::MAX] {
        let stop = bus_schemas::Command::new(bus_schemas::CommandKind::Stop, token);
        rogue.send(&commands, stop).unwrap();
    }
    let o = finish(child);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    assert_same_as_play(&dir, &out, &UNDISTURBED, "after rogue stops");
    let log = std::fs::read_to_string(out.join("world.log")).unwrap();
    assert!(log.contains("not from this run's launcher"), "{log}");
}

#[test]
fn what_a_killed_launcher_leaves_is_removed_by_clean_and_its_processes_end() {
    let StartedRun {
        prefix,
        mut watcher,
        mut child,
        ..
    } = start_run("kl", &["--levels", "1,0", "--ticks", "400", "--fixed-length"]);
    let pids: Vec<u32> = [(Role::Solver, 0), (Role::World, 0), (Role::Agent, 0), (Role::Agent, 1)]
        .iter()
        .map(|&(role, robot)| watcher.pid_of(role, robot, LONG))
        .collect();
    watcher.until_tick(5, LONG);
    // The run's shared memory is open to this user only.
    let files = bus_schemas::run_files(&prefix);
    assert!(files.len() > 20, "{} files of the run", files.len());
    for f in &files {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(f).map_or(0, |m| m.permissions().mode());
        assert_eq!(mode & 0o077, 0, "{} is mode {mode:o}", f.display());
    }
    kill(child.id(), "-9");
    let _ = child.wait();
    drop(watcher);
    // Anything named for the run, in /dev/shm or anywhere under iceoryx2's directory.
    let run_files = || {
        let mut named = Vec::new();
        let mut dirs = vec![
            std::path::PathBuf::from("/dev/shm"),
            std::path::PathBuf::from("/tmp/iceoryx2"),
        ];
        while let Some(dir) = dirs.pop() {
            for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
                if e.file_type().is_ok_and(|t| t.is_dir()) {
                    dirs.push(e.path());
                } else if e.file_name().to_string_lossy().starts_with(&format!("{prefix}.")) {
                    named.push(e.path());
                }
            }
        }
        named
    };
    // Its processes follow it (they watch their launcher) ...
    let started = Instant::now();
    while pids
        .iter()
        .any(|p| std::path::Path::new(&format!("/proc/{p}")).exists())
    {
        assert!(started.elapsed() < LONG, "a process outlived its launcher");
        std::thread::sleep(Duration::from_millis(20));
    }
    // ... and `lsmdp clean` removes what is left of the run.
    let o = lsmdp(&["clean", &prefix]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        run_files(),
        Vec::<std::path::PathBuf>::new(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}
