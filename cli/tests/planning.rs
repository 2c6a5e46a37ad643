//! `lsmdp play`, `solve` and `bench` as a user runs them.

mod common;

use common::{rejected_with, stdout, temp};

const TINY: &str = "scenarios/layouts/tiny.toml";

#[test]
fn play_writes_a_complete_record_identical_for_any_thread_count() {
    let mut records = Vec::new();
    for threads in ["1", "2"] {
        let out = temp(&format!("play-{threads}.jsonl"));
        let args = [
            "play",
            "--layout",
            TINY,
            "--ticks",
            "3",
            "--threads",
            threads,
            "--out",
            out.to_str().unwrap(),
        ];
        let printed = stdout(&args);
        assert_eq!(
            printed.lines().filter(|l| l.starts_with("tick")).count(),
            3,
            "{printed}"
        );
        // The first tick's cold solves are announced before it, with their count.
        let lines: Vec<&str> = printed.lines().collect();
        let cold = lines
            .iter()
            .position(|l| l.starts_with("first tick: the robots solve every hypothesis cold, 146 solve requests"));
        let first = lines.iter().position(|l| l.starts_with("tick   0"));
        assert!(cold.is_some() && cold < first, "{printed}");
        records.push(std::fs::read_to_string(&out).unwrap());
    }
    assert_eq!(records[0], records[1], "the record depends on the thread count");

    let lines: Vec<serde_json::Value> = records[0].lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 4);
    let header = &lines[0];
    assert_eq!(header["kind"], "header");
    assert_eq!(header["scenario"], "paper scenario 77");
    assert_eq!(header["levels"], serde_json::json!([2, 1]));
    assert_eq!(header["seed"], 2024);
    for (t, tick) in lines[1..].iter().enumerate() {
        assert_eq!(tick["tick"], t);
        assert_eq!(tick["state"].as_array().unwrap().len(), 8);
        assert_eq!(tick["actions"].as_array().unwrap().len(), 2);
        for robot in 0..2 {
            let goals = tick["beliefs"][robot]["goals"].as_object().unwrap();
            let total: f64 = tick["beliefs"][robot]["interactions"]["water_tree"]
                .as_object()
                .unwrap()
                .values()
                .map(|v| v.as_f64().unwrap())
                .sum();
            assert_eq!(goals.len(), 3);
            assert!((total - 1.0).abs() < 1e-9);
            assert!(tick["solves"][robot]["asked"].as_u64().unwrap() >= 1);
        }
        if t > 0 {
            assert_eq!(tick["state"], lines[t]["next_state"], "ticks do not chain");
        }
    }
    // Beliefs moved from the uniform prior (P(g) = 2/3 for every goal).
    let goals = lines[3]["beliefs"][0]["goals"].as_object().unwrap();
    assert!(
        goals.values().any(|p| (p.as_f64().unwrap() - 2.0 / 3.0).abs() > 0.1),
        "{goals:?}"
    );
}

#[test]
fn solve_json_is_one_line_of_the_documented_shape() {
    let out = stdout(&[
        "solve",
        "--layout",
        TINY,
        "--robot",
        "1",
        "--goals",
        "water_tree,log_fire",
        "--social",
        "cooperation@water_tree",
        "--level",
        "1",
        "--state",
        "0,0,3,3,1,2,2,2",
        "--json",
    ]);
    assert_eq!(out.lines().count(), 1);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let at = |key: &str| {
        out.find(&format!("\"{key}\":"))
            .unwrap_or_else(|| panic!("no {key}: {out}"))
    };
    assert!(
        at("q") < at("v") && at("v") < at("action") && at("action") < at("sweeps") && at("sweeps") < at("residual")
    );
    assert_eq!(v.as_object().unwrap().len(), 5);
    let q: Vec<f64> = v["q"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let best = q.iter().copied().fold(f64::MIN, f64::max);
    assert_eq!(v["v"].as_f64().unwrap(), best);
    assert_eq!(q[v["action"].as_u64().unwrap() as usize], best);
    assert!(v["sweeps"].as_u64().unwrap() >= 1);
}

#[test]
fn bench_prints_throughput_and_the_machine() {
    let out = stdout(&[
        "bench",
        "solver",
        "--layout",
        TINY,
        "--level",
        "0",
        "--sweeps",
        "3",
        "--threads",
        "1",
    ]);
    assert!(out.contains("backups/s on cpu (1 threads)"), "{out}");
    assert!(out.contains("3 plain and 0 evaluation sweeps"), "{out}");
}

#[test]
fn bench_json_has_every_figure() {
    let out = stdout(&[
        "bench",
        "solver",
        "--layout",
        TINY,
        "--level",
        "1",
        "--threads",
        "1",
        "--backend",
        "cpu",
        "--json",
    ]);
    assert_eq!(out.lines().count(), 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    for key in [
        "layout",
        "states",
        "valid_states",
        "level",
        "requests",
        "solves",
        "cached",
        "sweeps",
        "evaluations",
        "backups",
        "seconds",
        "backups_per_s",
        "peak_rss_mib",
        "backend",
        "adapter",
        "threads",
        "cpu",
    ] {
        assert!(v.get(key).is_some(), "{key} missing: {out}");
    }
    assert_eq!(v["layout"], TINY);
    assert_eq!((v["states"].as_u64(), v["level"].as_u64()), (Some(65_536), Some(1)));
    // A level-1 tick 0: 48 hypotheses over 3 goal pairs, and the robot's own.
    assert_eq!((v["requests"].as_u64(), v["solves"].as_u64()), (Some(49), Some(4)));
    assert_eq!(v["cached"].as_u64(), Some(45));
    assert_eq!((v["backend"].as_str(), v["threads"].as_u64()), (Some("cpu"), Some(1)));
    assert!(v["adapter"].is_null());
    assert!(v["backups"].as_u64().unwrap() > 0 && v["backups_per_s"].as_f64().unwrap() > 0.0);
    assert!(v["peak_rss_mib"].as_f64().unwrap() > 1.0);
}

#[test]
fn a_solve_over_the_memory_limit_fails_in_one_line() {
    let out = common::lsmdp(&[
        "solve",
        "--robot",
        "0",
        "--goals",
        "water_tree",
        "--level",
        "0",
        "--state",
        "0,4,4,4,1,2,3,2",
        "--backend",
        "cpu",
        "--memory-mib",
        "1",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(
        err.trim_end(),
        "lsmdp: error: out of memory: a solve needs 8.51 MiB of host memory; 2.01 MiB are held by 0 tables \
         and the layout: 10.52 MiB, over the 1.00 MiB limit (--memory-mib)"
    );
    rejected_with(&["solve", "--memory-mib", "0"], "--memory-mib");
}

#[test]
fn bad_input_to_play() {
    rejected_with(&["play", "--scenario", "181"], "unknown scenario 181");
    rejected_with(&["play", "--levels", "4,1"], "level 4 is outside 0..3");
    rejected_with(&["play", "--levels", "2"], "expected two levels");
    rejected_with(&["play", "--ticks", "0"], "--ticks");
    rejected_with(&["play", "--layout", "no/such.toml"], "no/such.toml: cannot read");
    let file = temp("bad-scenario.toml");
    std::fs::write(
        &file,
        "[yellow]\ngoals = [\"water_tree\"]\nsocial = [\"kindness@log_fire\"]\n[red]\ngoals = [\"log_fire\"]\n",
    )
    .unwrap();
    rejected_with(
        &["play", "--scenario-file", file.to_str().unwrap()],
        "3: yellow.social: unknown interaction `kindness`",
    );
}

#[test]
fn bad_input_to_solve() {
    let solve = |extra: &[&str], expected: &str| {
        let mut args = vec!["solve", "--layout", TINY];
        args.extend_from_slice(extra);
        for (flag, default) in [("--robot", "0"), ("--state", "0,0,3,3,1,2,2,2")] {
            if !extra.contains(&flag) {
                args.extend_from_slice(&[flag, default]);
            }
        }
        rejected_with(&args, expected);
    };
    solve(
        &["--goals", "water_tree", "--level", "1", "--social", "kindness@log_fire"],
        "unknown interaction `kindness`",
    );
    solve(&["--goals", "log_sow", "--level", "1"], "unknown goal `log_sow`");
    solve(
        &["--goals", "water_tree,water_tree", "--level", "1"],
        "one or two distinct goals",
    );
    solve(&["--goals", "water_tree", "--level", "4"], "level 4 is outside 0..3");
    solve(
        &["--goals", "water_tree", "--level", "1", "--state", "0,0,3"],
        "expected eight integers",
    );
    solve(&["--goals", "water_tree", "--level", "1", "--robot", "2"], "--robot");
}

#[test]
fn bad_input_to_bench() {
    rejected_with(&["bench", "solver", "--level", "4"], "level 4 is outside 0..3");
    rejected_with(
        &["bench", "solver", "--layout", "no/such.toml"],
        "no/such.toml: cannot read",
    );
    rejected_with(&["bench", "solver", "--sweeps", "0"], "--sweeps");
    rejected_with(&["bench", "solver", "--threads", "x"], "--threads");
    rejected_with(&["bench", "solver", "--threads", "100000"], "this machine has");
    // 2^44 MiB would overflow the bytes; refused, not wrapped to a tiny limit.
    rejected_with(&["bench", "solver", "--memory-mib", "17592186044416"], "--memory-mib");
    rejected_with(&["play", "--cache-mib", "17592186044416"], "--cache-mib");
}

#[test]
fn layouts_by_name() {
    let out = stdout(&["bench", "solver", "--layout", "tiny", "--sweeps", "1", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["valid_states"], 17160, "{out}");
}

#[test]
fn play_on_wgpu_gives_the_cpu_record() {
    if std::env::var("LSMDP_REQUIRE_GPU").as_deref() != Ok("1") && solver::gpu::Gpu::open().is_err() {
        eprintln!("skipped: no wgpu adapter (LSMDP_REQUIRE_GPU=1 makes this a failure)");
        return;
    }
    let records: Vec<Vec<serde_json::Value>> = ["cpu", "wgpu"]
        .iter()
        .map(|backend| {
            let out = temp(&format!("play-{backend}.jsonl"));
            let args = [
                "play",
                "--layout",
                TINY,
                "--levels",
                "1,0",
                "--ticks",
                "5",
                "--backend",
                backend,
            ];
            stdout(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
            let text = std::fs::read_to_string(out).unwrap();
            text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
        })
        .collect();
    let [mut cpu, mut gpu] = <[_; 2]>::try_from(records).unwrap();
    assert_eq!(gpu[0]["parameters"]["backend"], "wgpu");
    for header in [&mut cpu[0], &mut gpu[0]] {
        header["parameters"].as_object_mut().unwrap().remove("backend");
    }
    assert_eq!(cpu.len(), 6, "header and five ticks");
    // Bit for bit: every belief, trajectory step and solve count.
    for (a, b) in cpu.iter().zip(&gpu) {
        assert_eq!(a, b);
    }
}
