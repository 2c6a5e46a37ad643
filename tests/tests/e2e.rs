//! `lsmdp run` end to end: four real processes per run over iceoryx2.

use std::time::Duration;

use bus_schemas::{
    ActionMsg, MAX_BATCH, MAX_MIXTURE, MAX_QUERY, Role, SCHEMA_VERSION, SolveRequestMsg, SolveResultMsg, TableRequest,
};
use lsmdp_tests::*;

const TINY: &str = "scenarios/layouts/tiny.toml";
const LONG: Duration = Duration::from_secs(300);

/// Polls `f` until it yields, for answers from another process.
fn receive_one<T>(mut f: impl FnMut() -> Option<T>) -> T {
    let started = std::time::Instant::now();
    loop {
        if let Some(t) = f() {
            return t;
        }
        assert!(started.elapsed() < LONG, "no answer");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn two_runs_at_once_each_equal_play() {
    let dir = scratch("parity");
    let runs: Vec<_> = ["1,0", "2,1"]
        .iter()
        .map(|levels| {
            let out = dir.join(format!("run-{levels}"));
            let child = spawn_lsmdp(&[
                "run",
                "--layout",
                TINY,
                "--levels",
                levels,
                "--ticks",
                "10",
                "--fixed-length",
                "--out",
                out.to_str().unwrap(),
            ]);
            (levels, out, child)
        })
        .collect();
    for (levels, out, child) in runs {
        let o = child.wait_with_output().unwrap();
        assert!(
            o.status.success(),
            "run {levels}: {}\n{}",
            stdout(&o),
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(
            stdout(&o).lines().filter(|l| l.starts_with("tick")).count(),
            10,
            "{}",
            stdout(&o)
        );
        // Before the first tick: what it solves cold, counted from the robots' levels.
        let cold = match *levels {
            "1,0" => "50 solve requests",
            _ => "146 solve requests",
        };
        let printed = stdout(&o);
        let lines: Vec<&str> = printed.lines().collect();
        let said = lines
            .iter()
            .position(|l| l.starts_with("first tick: the robots solve every hypothesis cold, ") && l.contains(cold));
        assert!(
            said.is_some() && said < lines.iter().position(|l| l.starts_with("tick   0")),
            "{printed}"
        );
        let record = std::fs::read_to_string(out.join("record.jsonl")).unwrap();
        assert_eq!(ticks(&record).len(), 10);
        let play = play_record(
            &dir,
            &format!("play-{levels}.jsonl"),
            &["--layout", TINY, "--levels", levels, "--ticks", "10", "--fixed-length"],
        );
        assert_eq!(
            comparable(&record),
            comparable(&play),
            "run and play differ at levels {levels}"
        );
        for log in ["solver", "world", "yellow", "red"] {
            assert!(out.join(format!("{log}.log")).exists(), "no {log}.log");
        }
    }
}

/// Runs the tiny world with `args`, SIGKILLs the process `name` (of `role`)
/// once the world reaches `tick`, and checks the launcher reported the death
/// and the restart. Returns the run folder and its record's ticks.
fn kill_mid_run(
    name: &str,
    role: Role,
    robot: u32,
    tick: u32,
    args: &[&str],
) -> (std::path::PathBuf, Vec<serde_json::Value>) {
    let StartedRun {
        out,
        mut watcher,
        child,
        ..
    } = start_run(name, args);
    let pid = watcher.pid_of(role, robot, LONG);
    watcher.until_tick(tick, LONG);
    kill(pid, "-9");
    let o = child.wait_with_output().unwrap();
    let printed = stdout(&o);
    assert!(o.status.success(), "{printed}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(printed.contains(&format!("{name} was killed by signal 9")), "{printed}");
    assert!(printed.contains(&format!("restarting {name} (1 of 3)")), "{printed}");
    let log = std::fs::read_to_string(out.join(format!("{name}.log"))).unwrap();
    let starts = if role == Role::Agent { "social robot" } else { "serving" };
    assert_eq!(log.matches(starts).count(), 2, "{log}\n{printed}");
    let record = ticks(&std::fs::read_to_string(out.join("record.jsonl")).unwrap());
    (out, record)
}

#[test]
fn a_killed_robot_is_restarted_and_rejoins() {
    let (_, record) = kill_mid_run(
        "red",
        Role::Agent,
        1,
        2,
        &["--ticks", "12", "--fixed-length", "--deadline-ms", "4000"],
    );
    assert_eq!(record.len(), 12, "the record is incomplete");
    // The restarted robot rebuilt its beliefs and answered again.
    let last = record.last().unwrap();
    assert_eq!(last["defaulted"][1], false, "red never rejoined");
    let held = last["beliefs"][1]["held"].as_u64().unwrap();
    assert!(held < 48, "red's beliefs are the prior again ({held} hypotheses)");
}

#[test]
fn a_killed_solver_is_restarted_and_the_episode_completes() {
    let (_, record) = kill_mid_run("solver", Role::Solver, 0, 1, &["--ticks", "30", "--fixed-length"]);
    assert_eq!(record.len(), 30);
    let defaulted = record
        .iter()
        .filter(|t| t["defaulted"] != serde_json::json!([false, false]))
        .count();
    assert_eq!(defaulted, 0, "a robot was defaulted");
}

#[test]
fn invalid_messages_are_rejected_and_never_applied() {
    let StartedRun {
        dir,
        out,
        mut watcher,
        child,
        ..
    } = start_run("rogue", &["--levels", "1,0", "--ticks", "1500", "--fixed-length"]);
    let world = watcher.pid_of(Role::World, 0, LONG);
    // Clients made before the ticks they wait through: the solver has
    // connected to them by the time they send (a raw client does not resend).
    let client = watcher.bus.solve_client().unwrap();
    let rogue_client = watcher.bus.solve_client().unwrap();
    watcher.until_tick(2, LONG);
    let rogue = watcher.bus.action_publisher(0).unwrap();
    let tick = watcher.tick.expect("tick 2 was seen");
    let bad = [
        ActionMsg {
            schema: SCHEMA_VERSION,
            robot: 1,
            tick,
            action: 1,
        },
        ActionMsg {
            schema: SCHEMA_VERSION,
            robot: 0,
            tick,
            action: 7,
        },
        ActionMsg {
            schema: SCHEMA_VERSION,
            robot: 0,
            tick: 0,
            action: 1,
        },
    ];
    for m in bad {
        watcher.bus.send(&rogue, m).unwrap();
    }
    // The world paused while the solver is tried: the run cannot end meanwhile.
    kill(world, "-STOP");
    // A solve request naming a table that does not exist.
    let mut request = SolveRequestMsg {
        schema: SCHEMA_VERSION,
        robot: 0,
        reward: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        move_cost: 0.05,
        tol: 1e-3,
        max_sweeps: 10,
        has_warm_start: 0,
        warm_start: 0,
        mixture_len: 1,
        query_len: 0,
        mixture_weights: [0.0; MAX_MIXTURE],
        mixture_tables: [0; MAX_MIXTURE],
        query: [0; MAX_QUERY],
    };
    request.mixture_weights[0] = 1.0;
    request.mixture_tables[0] = 0xdead_beef;
    let solve = |request: SolveRequestMsg| -> SolveResultMsg {
        let pending = client
            .loan_slice_uninit(1)
            .unwrap()
            .write_from_slice(&[request])
            .send()
            .unwrap();
        receive_one(|| pending.receive().unwrap().map(|r| r.payload()[0]))
    };
    let answer = solve(request);
    assert_eq!(
        (answer.status, answer.table),
        (SolveResultMsg::UNKNOWN_TABLE, 0xdead_beef)
    );

    // An unbounded request (tol 0, 2^32 - 1 sweeps) is refused at once, not solved for months.
    request.mixture_len = 0;
    let unbounded = solve(SolveRequestMsg {
        tol: 0.0,
        max_sweeps: u32::MAX,
        ..request
    });
    assert_eq!(unbounded.status, SolveResultMsg::INVALID);

    // A long batch (64 plain solves of up to 10000 sweeps each) holds the
    // solver for a round at most (--round-budget-ms): a request sent after it
    // is answered while it still runs, and the rogue leaving drops it.
    let mut long = vec![request; MAX_BATCH];
    for (k, m) in long.iter_mut().enumerate() {
        (m.tol, m.max_sweeps, m.mixture_len) = (0.0, 10_000, 0);
        m.move_cost += k as f32 * 1e-3;
    }
    let rogue = rogue_client
        .loan_slice_uninit(long.len())
        .unwrap()
        .write_from_slice(&long)
        .send()
        .unwrap();
    std::thread::sleep(Duration::from_millis(100)); // the long batch is being solved
    assert_eq!(solve(request).status, SolveResultMsg::OK);
    if let Some(answer) = rogue.receive().unwrap() {
        let a = answer.payload()[0];
        panic!(
            "the long batch was answered first: status {}, {} sweeps",
            a.status, a.sweeps
        );
    }
    drop(rogue);
    drop(rogue_client);

    // A valid request; then its table, read from the solver's shared memory.
    let solved = solve(request);
    assert_eq!(solved.status, SolveResultMsg::OK);
    let tables = watcher.bus.table_client().unwrap();
    let read = |table| {
        let pending = tables
            .send_copy(TableRequest {
                schema: SCHEMA_VERSION,
                reserved: 0,
                table,
            })
            .unwrap();
        receive_one(|| pending.receive().unwrap().map(|r| r.payload().to_vec()))
    };
    let table = read(solved.table);
    let valid = 13 * 12 * 11 * 10; // four entities on the tiny world's 13 free cells
    assert_eq!(table.len(), valid * 6);
    for p in table[valid..].chunks(5) {
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-5, "{p:?}");
    }
    assert!(read(0xdead_beef).is_empty());
    kill(world, "-CONT");

    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stdout(&o));
    let world_log = std::fs::read_to_string(out.join("world.log")).unwrap();
    for reason in [
        "it claims to be from robot 1",
        "action 7 is outside 0..4",
        "tick 0 is from the past",
    ] {
        assert!(world_log.contains(reason), "world.log lacks `{reason}`:\n{world_log}");
    }
    let solver_log = std::fs::read_to_string(out.join("solver.log")).unwrap();
    assert!(
        solver_log.contains("table 00000000deadbeef does not exist"),
        "{solver_log}"
    );
    // Nothing rogue was applied: the run is the undisturbed episode.
    let play = ["--layout", TINY, "--levels", "1,0", "--ticks", "1500", "--fixed-length"];
    assert_same_as_play(&dir, &out, &play, "after rogue messages");
}

#[test]
fn a_process_of_another_schema_is_refused() {
    let dir = scratch("schema");
    let out = dir.join("run");
    let o = command(&[
        "run",
        "--layout",
        TINY,
        "--ticks",
        "2",
        "--fixed-length",
        "--out",
        out.to_str().unwrap(),
    ])
    .env("LSMDP_TEST_SCHEMA_VERSION", "99")
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains(&format!(
            "speaks bus schema version 99, this build speaks version {SCHEMA_VERSION}"
        )),
        "{err}"
    );
}

#[test]
fn sigterm_stops_every_process_and_the_prefix_can_be_used_again() {
    let StartedRun {
        dir,
        out,
        prefix: p,
        mut watcher,
        child,
    } = start_run("sigterm", &["--ticks", "40", "--fixed-length"]);
    let pids: Vec<u32> = [(Role::Solver, 0), (Role::World, 0), (Role::Agent, 0), (Role::Agent, 1)]
        .into_iter()
        .map(|(role, robot)| watcher.pid_of(role, robot, LONG))
        .collect();
    watcher.until_tick(1, LONG);
    // A second run on a prefix in use is refused, and the first goes on.
    let second = dir.join("second");
    let o = lsmdp(&[
        "run",
        "--layout",
        TINY,
        "--ticks",
        "3",
        "--fixed-length",
        "--prefix",
        &p,
        "--out",
        second.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("bus prefix {p} is in use by a live run")),
        "{err}"
    );
    kill(child.id(), "-TERM");
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stdout(&o));
    for pid in pids {
        assert!(
            !std::path::Path::new(&format!("/proc/{pid}")).exists(),
            "process {pid} outlived the run"
        );
    }
    // The record so far is intact.
    let record = std::fs::read_to_string(out.join("record.jsonl")).unwrap();
    assert!(
        record
            .lines()
            .all(|l| serde_json::from_str::<serde_json::Value>(l).is_ok())
    );
    drop(watcher);
    let leftovers = |p: &str| {
        std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.flatten()
                    .filter(|e| e.file_name().to_string_lossy().starts_with(p))
                    .count()
            })
            .unwrap_or(0)
    };
    assert_eq!(leftovers(&p), 0, "the run left shared memory behind");
    let again = lsmdp(&[
        "run",
        "--layout",
        TINY,
        "--levels",
        "1,0",
        "--ticks",
        "2",
        "--fixed-length",
        "--prefix",
        &p,
        "--out",
        dir.join("again").to_str().unwrap(),
    ]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
}

#[test]
fn launch_files_run_and_bad_ones_are_refused() {
    let dir = scratch("launch");
    let file = dir.join("tiny.toml");
    std::fs::write(
        &file,
        format!(
            "[episode]\nlayout = \"{}/scenarios/layouts/tiny.toml\"\nlevels = [1, 0]\nticks = 4\nfixed_length = true\n\n\
             [[process]]\nname = \"solver\"\nkind = \"solver\"\n\n[[process]]\nname = \"world\"\nkind = \"world\"\n\n\
             [[process]]\nname = \"y\"\nkind = \"social\"\nrobot = 0\n\n[[process]]\nname = \"r\"\nkind = \"social\"\nrobot = 1\nrestart = \"never\"\n",
            root().display()
        ),
    )
    .unwrap();
    let out = dir.join("run");
    let o = lsmdp(&["launch", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("y.log").exists() && out.join("r.log").exists());
    assert_eq!(
        ticks(&std::fs::read_to_string(out.join("record.jsonl")).unwrap()).len(),
        4
    );

    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[[process]]\nname = \"w\"\nkind = \"world\"\nrestart = \"sometimes\"\n",
    )
    .unwrap();
    let o = lsmdp(&["launch", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!((o.status.code(), err.lines().count()), (Some(2), 1), "{err}");
    assert!(err.contains("bad.toml:4:") && err.contains("sometimes"), "{err}");
    std::fs::write(&bad, "[[process]]\nname = \"w\"\nkind = \"world\"\n").unwrap();
    let err = String::from_utf8_lossy(&lsmdp(&["launch", bad.to_str().unwrap()]).stderr).into_owned();
    assert!(err.contains("exactly one solver and one world"), "{err}");

    // Planner values the flags would refuse are refused from a file too, before anything starts.
    let good = std::fs::read_to_string(&file).unwrap();
    for (value, problem) in [
        ("memory_mib = 0", "memory_mib"),
        ("threads = 100000", "threads"),
        ("max_sweeps = 0", "max_sweeps"),
    ] {
        std::fs::write(
            &bad,
            good.replace("[episode]", &format!("[planner]\n{value}\n\n[episode]")),
        )
        .unwrap();
        let o = lsmdp(&[
            "launch",
            bad.to_str().unwrap(),
            "--out",
            dir.join("never").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!((o.status.code(), err.lines().count()), (Some(2), 1), "{value}: {err}");
        assert!(err.contains(problem), "{value}: {err}");
        assert!(
            !dir.join("never").join("solver.log").exists(),
            "{value}: a process was started"
        );
    }
}

/// `lsmdp launch FILE --set ...` runs the file with those values replaced
/// (a later `--set` winning): the shipped default episode, on the tiny world,
/// at levels 1 and 0, three ticks long.
#[test]
fn launch_overrides_change_what_runs() {
    let dir = scratch("launch-set");
    let out = dir.join("run");
    let prefix = prefix("launchset");
    let mut args = vec![
        "launch",
        "examples/default.toml",
        "--out",
        out.to_str().unwrap(),
        "--prefix",
        &prefix,
    ];
    for set in [
        "episode.layout=tiny",
        "episode.ticks=9",
        "episode.levels=[1, 0]",
        "episode.fixed_length=true",
        "episode.ticks=3",
    ] {
        args.extend(["--set", set]);
    }
    let o = lsmdp(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let record = std::fs::read_to_string(out.join("record.jsonl")).unwrap();
    let header: serde_json::Value = serde_json::from_str(record.lines().next().unwrap()).unwrap();
    assert_eq!(header["layout"], "tiny", "{header}");
    assert_eq!(header["ticks"], 3, "{header}");
    assert_eq!(header["levels"], serde_json::json!([1, 0]), "{header}");
    assert_eq!(ticks(&record).len(), 3);
}

#[test]
fn a_solve_refused_for_memory_ends_the_run_with_its_reason() {
    let dir = scratch("refused");
    let o = lsmdp(&[
        "run",
        "--layout",
        "tiny",
        "--levels",
        "1,0",
        "--ticks",
        "3",
        "--fixed-length",
        "--memory-mib",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot go on") && err.contains("out of memory"), "{err}");
    // Not restarted into the same refusal, not waiting out the deadline.
    assert!(!String::from_utf8_lossy(&o.stdout).contains("restarting"));
}
