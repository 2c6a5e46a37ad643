//! `lsmdp loadtest` end to end: a real solver process and client processes
//! on the tiny and small worlds. The two tests load the same two cores, so they take
//! turns.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use lsmdp_tests::*;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn summary(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `sent = answered + busy + errors + unanswered`, for one set of counts.
fn adds_up(e: &serde_json::Value) -> bool {
    let n = |k: &str| e[k].as_u64().unwrap();
    n("sent") == n("answered") + n("busy") + n("errors") + n("unanswered")
}

#[test]
fn four_symmetric_clients_are_all_answered_and_served_fairly() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("loadtest");
    let mix = dir.join("mix.toml");
    // Level 0 everywhere: every batch is one solve, so clients ask alike.
    std::fs::write(&mix, "levels = [0]\n").unwrap();
    for capacity in ["64", "1"] {
        let out = dir.join(format!("summary-{capacity}.json"));
        let o = lsmdp(&[
            "loadtest",
            "--layout",
            "scenarios/layouts/tiny.toml",
            "--clients",
            "4",
            "--duration",
            "3",
            "--mix",
            mix.to_str().unwrap(),
            "--queue-capacity",
            capacity,
            "--out",
            out.to_str().unwrap(),
        ]);
        let report = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{report}\n{}", String::from_utf8_lossy(&o.stderr));
        assert!(report.contains("throughput:") && report.contains("p99"), "{report}");
        let s = summary(&out);
        assert!(adds_up(&s["exchanges"]), "{}", s["exchanges"]);
        for c in s["per_client"].as_array().unwrap() {
            assert!(adds_up(&c["exchanges"]), "{c}");
        }
        // Every batch got an answer or a busy: none lost, none refused.
        assert_eq!(
            (s["exchanges"]["errors"].as_u64(), s["exchanges"]["unanswered"].as_u64()),
            (Some(0), Some(0))
        );
        if capacity == "1" {
            // A queue of one: clients are told to come back, and do.
            assert!(s["exchanges"]["busy"].as_u64().unwrap() > 0, "{}", s["exchanges"]);
            assert_eq!(s["solver"]["busy"], s["exchanges"]["busy"]);
            continue;
        }
        let p99: Vec<f64> = s["per_client"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                assert!(c["exchanges"]["answered"].as_u64().unwrap() > 0, "{c}");
                c["latency"]["p99"].as_f64().unwrap()
            })
            .collect();
        let (low, high) = p99.iter().fold((f64::MAX, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(high <= 10.0 * low, "p99 per client: {p99:?}");
    }
}

#[test]
fn the_solver_carries_on_when_a_client_is_killed_mid_request() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("loadtest-kill");
    let mix = dir.join("mix.toml");
    // Level 2 on the small world: the first batch (97 solves) takes seconds,
    // so the kill lands in it.
    std::fs::write(&mix, "levels = [2]\n").unwrap();
    let out = dir.join("summary.json");
    let child = spawn_lsmdp(&[
        "loadtest",
        "--layout",
        "scenarios/layouts/small.toml",
        "--clients",
        "3",
        "--duration",
        "8",
        "--mix",
        mix.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let pattern = format!("lsmdp-loadclient --prefix lsmdp_{}_load3_ --client 1 ", child.id());
    let started = Instant::now();
    let pid = loop {
        let o = std::process::Command::new("pgrep")
            .args(["-f", &pattern])
            .output()
            .unwrap();
        if let Some(pid) = String::from_utf8_lossy(&o.stdout).split_whitespace().next() {
            break pid.parse::<u32>().unwrap();
        }
        assert!(started.elapsed() < Duration::from_secs(60), "client 1 never started");
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(800));
    kill(pid, "-9");
    let killed_at = started.elapsed().as_secs_f64();
    let o = child.wait_with_output().unwrap();
    let report = String::from_utf8_lossy(&o.stdout);
    // The test reports the dead client and fails, but finishes and sums up.
    assert_eq!(o.status.code(), Some(1), "{report}");
    assert!(
        report.contains("client 1 (level 2): was killed by signal 9"),
        "{report}"
    );
    let s = summary(&out);
    assert!(s["per_client"][1]["failed"].as_str().unwrap().contains("signal 9"));
    for c in [&s["per_client"][0], &s["per_client"][2]] {
        assert!(c["failed"].is_null(), "{c}");
        assert!(
            c["last_answer_s"].as_f64().unwrap() > killed_at - 0.5,
            "{c} (killed at {killed_at})"
        );
    }
    // Only the dead client's answers can have had nowhere to go: the batch it
    // had in flight, if the kill caught one (at most two may be in flight).
    assert!(s["solver"]["abandoned"].as_u64().unwrap() <= 2, "{}", s["solver"]);
}

#[test]
fn bad_load_test_input_gets_one_line() {
    let dir = scratch("loadtest-bad");
    let mix = dir.join("mix.toml");
    std::fs::write(&mix, "levels = [1, 5]\n").unwrap();
    let o = lsmdp(&["loadtest", "--mix", mix.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        err.trim(),
        format!("lsmdp: error: {}:1: level 5 is outside 0..3", mix.display())
    );
    let o = lsmdp(&["loadtest", "--clients", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(String::from_utf8_lossy(&o.stderr).lines().count(), 1);
}

#[test]
fn the_tiny_world_load_test_answers_every_batch_run_after_run() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("tinyload");
    // Twenty tests in a row with one client (the lone client that once
    // stalled), five crowded ones, and a long fixed count (reports far past
    // a pipe's 64 KiB). The issue asks for 5 s each; 1 and 2 s keep CI
    // inside its budget, and a stall showed in the first second.
    let runs: Vec<Vec<&str>> = std::iter::repeat_n(vec!["--clients", "1", "--duration", "1"], 20)
        .chain(std::iter::repeat_n(vec!["--clients", "8", "--duration", "2"], 5))
        .chain([vec!["--clients", "1", "--requests", "10000"]])
        .collect();
    for (k, run) in runs.iter().enumerate() {
        let out = dir.join(format!("summary-{k}.json"));
        let mut args = vec!["loadtest", "--layout", "tiny", "--out", out.to_str().unwrap()];
        args.extend(run);
        let o = lsmdp(&args);
        assert!(o.status.success(), "{run:?}: {}", String::from_utf8_lossy(&o.stderr));
        let s = summary(&out);
        let e = &s["exchanges"];
        assert!(adds_up(e) && e["sent"].as_u64() > Some(0), "{run:?}: {e}");
        assert_eq!(e["sent"], e["answered"], "{run:?}: a batch went unanswered: {e}");
    }
    assert_eq!(summary(&dir.join("summary-25.json"))["exchanges"]["answered"], 10000);
}

#[test]
fn attaching_to_a_prefix_without_a_solver_says_so() {
    let o = lsmdp(&[
        "loadtest",
        "--layout",
        "tiny",
        "--duration",
        "1",
        "--attach",
        "nosolverhere",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no solver is serving on bus prefix nosolverhere"), "{err}");
    let left = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("nosolverhere."))
        .count();
    assert_eq!(left, 0, "looking for a solver left shared memory behind");
}
