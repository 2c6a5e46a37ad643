//! `lsmdp eval recognition` as a user runs it: the quick experiment end to
//! end, its summary recomputed from its records, a run killed at a random
//! moment and resumed, and bad input refused with one line.

use std::path::Path;
use std::time::Instant;

use lsmdp_tests::{lsmdp, scratch, spawn_lsmdp};
use serde_json::Value;

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn records(dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("recognition.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The headline (reveal, shared ties) macro accuracy per (model, type),
/// scored here from the records alone, without the crate's scorer.
fn rescore(records: &[Value]) -> Vec<((String, String), f64)> {
    use std::collections::BTreeMap;
    let types: Vec<String> = records[0]["types"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap().to_string())
        .collect();
    let mut cells: BTreeMap<(String, String, String), (f64, f64)> = BTreeMap::new();
    for r in records {
        let target = r["target"].as_str().unwrap();
        if r["levels"][target].as_u64().unwrap() == 0 {
            continue;
        }
        let ticks: Vec<usize> = ["p25", "p50", "p75", "final"]
            .iter()
            .map(|k| r["readouts"][k].as_u64().unwrap() as usize)
            .collect();
        for slot in r["truth"]["slots"].as_array().unwrap() {
            let kind = slot["type"].as_str().unwrap();
            let Some(truth) = types.iter().position(|t| t == kind) else {
                continue;
            };
            let goal = slot["on"].as_str().unwrap();
            let rows = &r["series"]["interaction"];
            let rows = rows.get(goal).unwrap_or_else(|| &rows["*"]);
            let mut credit = 0.0;
            for &t in &ticks {
                let q: Vec<f64> = rows[t]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                let top = q.iter().copied().fold(f64::MIN, f64::max);
                let tied: Vec<usize> = (0..5).filter(|&i| q[i] >= top - 1e-9).collect();
                if tied.contains(&truth) {
                    credit += 1.0 / tied.len() as f64 / 4.0;
                }
            }
            let cell = cells
                .entry((r["model"].as_str().unwrap().into(), kind.into(), goal.into()))
                .or_default();
            cell.0 += credit;
            cell.1 += 1.0;
        }
    }
    let mut per_type: BTreeMap<(String, String), Vec<f64>> = BTreeMap::new();
    for ((model, kind, _), (credit, n)) in cells {
        per_type.entry((model, kind)).or_default().push(credit / n);
    }
    per_type
        .into_iter()
        .map(|(k, v)| (k, v.iter().sum::<f64>() / v.len() as f64))
        .collect()
}

#[test]
fn the_quick_experiment_writes_a_summary_its_records_reproduce() {
    let dir = scratch("recognition-quick");
    let out = dir.join("quick");
    let started = Instant::now();
    let run = lsmdp(&[
        "eval",
        "recognition",
        "--quick",
        "--plot",
        "77",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    eprintln!("--quick took {:.1} s", started.elapsed().as_secs_f64());
    assert!(
        stderr.contains("held-out accuracy"),
        "the LSTM's curve is printed: {stderr}"
    );
    // It says what it does before the first episode ends: what it runs, then each phase's size.
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        stdout.starts_with("lsmdp eval recognition: 2 scenarios at video levels 2, models lsmdp,ip,lstm, on tiny"),
        "{stdout}"
    );
    let first_step = stderr.find("episodes 1/").expect("a line per episode");
    assert!(
        stderr.find("episodes: 2 to do; a line as each one finishes") < Some(first_step),
        "{stderr}"
    );
    // 2 scenarios x 1 level x 2 targets x 3 models.
    let lines = records(&out);
    assert_eq!(lines.len(), 12);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["schema"], "lsmdp-recognition-summary/1");
    let table = summary["table"].as_array().unwrap();
    for ((model, kind), acc) in rescore(&lines) {
        let row = table
            .iter()
            .find(|r| r["model"] == model.as_str() && r["type"] == kind.as_str() && r["readout"] == "reveal")
            .unwrap_or_else(|| panic!("no row {model} {kind}"));
        let written = row["macro"].as_f64().unwrap();
        assert!(
            (written - acc).abs() < 1e-9,
            "{model} {kind}: written {written}, recomputed {acc}"
        );
    }
    // Red is level 1 at video level 2: a model-based observer ties conflict and competition.
    assert_eq!(
        summary["identical_classes"]["1"],
        serde_json::json!([["conflict", "competition"], ["exchange", "none"]])
    );
    let red = lines
        .iter()
        .find(|r| r["model"] == "lsmdp" && r["target"] == "red")
        .unwrap();
    assert_eq!(red["observer"]["same_as_robot_belief"], true);
    // --table-only rewrites the same summary from the records.
    let again = lsmdp(&[
        "eval",
        "recognition",
        "--quick",
        "--table-only",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(read_json(&out.join("summary.json")), summary);
    for f in [
        "table1.md",
        "table1.csv",
        "plots/fig4-s077-v2-red.svg",
        "plots/fig4-s077-v2-red.png",
        "plots/confusion-lstm.png",
        "lstm/weights.safetensors",
        "index.jsonl",
    ] {
        assert!(out.join(f).exists(), "{f} is written");
    }
    // A record whose truth was changed, or whose rows were cut, is refused with one line.
    let text = std::fs::read_to_string(out.join("recognition.jsonl")).unwrap();
    for (tamper, says) in [
        (
            text.replacen("\"type\":\"cooperation\"", "\"type\":\"conflict\"", 1),
            "truth",
        ),
        (
            text.replacen("\"log_saw\":[[", "\"log_sawx\":[[", 1),
            "interaction rows",
        ),
    ] {
        std::fs::write(out.join("recognition.jsonl"), tamper).unwrap();
        let refused = lsmdp(&[
            "eval",
            "recognition",
            "--quick",
            "--table-only",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&refused.stderr);
        assert_eq!(refused.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(says) && stderr.lines().count() == 1, "{stderr}");
    }
    std::fs::write(out.join("recognition.jsonl"), text).unwrap();
    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(
        md.contains("| cooperation | 0.798 |") && md.contains("conflict = competition"),
        "{md}"
    );
}

/// The summary without what depends on timing.
fn timeless(mut summary: Value) -> Value {
    summary.as_object_mut().unwrap().remove("cost");
    summary
}

#[test]
fn a_run_killed_at_a_random_moment_resumes_to_the_uninterrupted_summary() {
    let dir = scratch("recognition-resume");
    let args = |out: &Path| -> Vec<String> {
        [
            "eval",
            "recognition",
            "--quick",
            "--models",
            "lsmdp,ip",
            "--max-steps",
            "10",
            "--out",
            out.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    let whole = dir.join("whole");
    let started = Instant::now();
    let run = lsmdp(&args(&whole).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let took = started.elapsed();
    let seed = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let delay = took.mul_f64(f64::from(seed % 1000) / 1000.0);
    eprintln!(
        "killing after {:.2} s of {:.2} s (seed {seed})",
        delay.as_secs_f64(),
        took.as_secs_f64()
    );
    let cut = dir.join("cut");
    let mut child = spawn_lsmdp(&args(&cut).iter().map(String::as_str).collect::<Vec<_>>());
    std::thread::sleep(delay);
    let _ = child.kill();
    let _ = child.wait();
    let mut resume = args(&cut);
    resume.push("--resume".into());
    let run = lsmdp(&resume.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert_eq!(records(&cut).len(), 8, "every record once");
    assert_eq!(
        timeless(read_json(&cut.join("summary.json"))),
        timeless(read_json(&whole.join("summary.json")))
    );
    // A resume under another protocol is refused.
    let mut other = args(&cut);
    other.extend(["--resume".into(), "--seed".into(), "9".into()]);
    let refused = lsmdp(&other.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("another protocol"));
}

#[test]
fn bad_input_gets_one_line_and_exit_2() {
    let dir = scratch("recognition-bad");
    let file = dir.join("a-file");
    std::fs::write(&file, "").unwrap();
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let inside = file.join("out");
    for (args, says) in [
        (vec!["--ids", "999"], "unknown scenario 999"),
        (vec!["--video-levels", "5"], "level 5 is outside 0..3"),
        (vec!["--models", "lsmdp,svm"], "unknown model `svm`"),
        (vec!["--targets", "blue"], "unknown target `blue`"),
        (vec!["--observer", "level:0"], "unknown observer"),
        (
            vec!["--video-levels", "3", "--max-observer-level", "3"],
            "needs observer level 4",
        ),
        (vec!["--scenarios", "/nonexistent.csv"], "/nonexistent.csv"),
        (vec!["--out", inside.to_str().unwrap()], "cannot make the output folder"),
    ] {
        let mut all = vec!["eval", "recognition", "--quick"];
        if !args.contains(&"--out") {
            all.extend(["--out", out]);
        }
        all.extend(args.iter().copied());
        let run = lsmdp(&all);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"));
    }
}
