//! `lsmdp record play` followed by `lsmdp view --live`, through the real
//! binaries on private prefixes: the viewer learns the layout from the
//! run's header (no `--layout`), and shows every tick as the record has it,
//! whether it joined at the start or after more ticks than the bus keeps.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::Child;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use lsmdp_tests::*;

/// A process started by the test, its stdout's lines, and Ctrl-C at the end.
struct Started {
    child: Child,
    lines: Receiver<String>,
}

impl Started {
    fn spawn(args: &[&str]) -> Started {
        let mut child = spawn_lsmdp(args);
        let stdout = child.stdout.take().unwrap();
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        Started { child, lines }
    }

    /// The first line of stdout containing `needle`, within a minute.
    fn line_with(&mut self, needle: &str) -> String {
        let started = Instant::now();
        let mut seen = Vec::new();
        loop {
            let left = Duration::from_secs(60).saturating_sub(started.elapsed());
            match self.lines.recv_timeout(left) {
                Ok(line) if line.contains(needle) => return line,
                Ok(line) => seen.push(line),
                Err(e) => panic!(
                    "no line with `{needle}` from lsmdp ({e:?} after {:.1} s; it said {seen:?}): {}",
                    started.elapsed().as_secs_f64(),
                    self.stderr()
                ),
            }
        }
    }

    fn stderr(&mut self) -> String {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let mut err = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        err
    }

    /// Ctrl-C, then whether it ended with success.
    fn interrupt(mut self) -> bool {
        kill(self.child.id(), "-INT");
        self.child.wait().is_ok_and(|s| s.success())
    }
}

impl Drop for Started {
    fn drop(&mut self) {
        stop_gently(&mut self.child);
    }
}

/// GET `path` from the viewer at `url`; the body.
fn get(url: &str, path: &str) -> String {
    let address = url.trim_start_matches("http://").trim_end_matches('/');
    let mut stream = std::net::TcpStream::connect(address).expect("the viewer listens");
    write!(stream, "GET {path} HTTP/1.0\r\nHost: {address}\r\n\r\n").unwrap();
    let mut response = String::new();
    stream.read_to_string(&mut response).unwrap();
    response
        .split_once("\r\n\r\n")
        .map(|(_, body)| body.to_string())
        .expect("an HTTP response")
}

/// The viewer's episode once it has ended, or the last one seen after a minute.
fn ended_episode(url: &str) -> Result<serde_json::Value, serde_json::Value> {
    let started = Instant::now();
    loop {
        let episode: serde_json::Value = serde_json::from_str(&get(url, "/episode")).expect("JSON");
        if !episode["ending"].is_null() {
            return Ok(episode);
        }
        if started.elapsed() > Duration::from_secs(60) {
            return Err(episode);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Plays `record` on a fresh private prefix at `rate`; once `published` is
/// true waits for the last tick first; then `lsmdp view --live` without
/// `--layout` must show every tick of the record and its end.
fn played_and_viewed(name: &str, record: &Path, rate: &str, published: bool) {
    let prefix = prefix(name);
    let text = std::fs::read_to_string(record).unwrap();
    let expected = ticks(&text);
    let mut player = Started::spawn(&[
        "record",
        "play",
        record.to_str().unwrap(),
        "--prefix",
        &prefix,
        "--rate",
        rate,
        "--hold",
        "120",
    ]);
    let first = player.line_with("on bus prefix");
    assert!(first.contains(&prefix), "the first line names the prefix: {first}");
    if published {
        player.line_with("ticks published");
    }
    let mut viewer = Started::spawn(&["view", "--live", &prefix, "--port", "0"]);
    let line = viewer.line_with("http://");
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap()
        .to_string();
    let episode = ended_episode(&url).unwrap_or_else(|last| {
        let shown = last["ticks"].as_array().map_or(0, Vec::len);
        panic!("the viewer never ended ({shown} ticks shown): {}", viewer.stderr())
    });
    assert_eq!(
        (&episode["meta"]["width"], &episode["meta"]["height"]),
        (&serde_json::json!(4), &serde_json::json!(4)),
        "the tiny layout, from the run's header"
    );
    let title = episode["meta"]["title"].as_str().unwrap();
    assert!(title.starts_with("paper scenario 77"), "the record's header: {title}");
    let shown = episode["ticks"].as_array().unwrap();
    assert_eq!(shown.len(), expected.len(), "every tick");
    for (k, (shown, recorded)) in shown.iter().zip(&expected).enumerate() {
        assert_eq!(shown, recorded, "tick {k}");
    }
    let reason = expected.last().unwrap()["end"].clone();
    assert_eq!(
        episode["ending"],
        serde_json::json!({"event": "episode-ended", "reason": reason}),
        "the episode's end, with the record's reason"
    );
    assert!(viewer.interrupt(), "view --live ends cleanly on Ctrl-C");
    assert!(player.interrupt(), "record play ends cleanly on Ctrl-C");
}

#[test]
fn a_played_record_reaches_a_live_viewer_tick_for_tick_without_layout() {
    let dir = scratch("playback");
    let record = dir.join("short.jsonl");
    play_record(
        &dir,
        "short.jsonl",
        &[
            "--layout",
            "tiny",
            "--levels",
            "1,1",
            "--ticks",
            "12",
            "--backend",
            "cpu",
        ],
    );
    // Slow enough that the viewer joins with most ticks still to come.
    played_and_viewed("playview", &record, "4", false);
}

#[test]
fn a_viewer_that_joins_after_more_ticks_than_the_bus_keeps_still_gets_every_tick() {
    let dir = scratch("latejoin");
    let record = dir.join("long.jsonl");
    let ticks = (bus_schemas::MAX_HISTORY + 76).to_string();
    play_record(
        &dir,
        "long.jsonl",
        &[
            "--layout",
            "tiny",
            "--levels",
            "1,0",
            "--ticks",
            &ticks,
            "--fixed-length",
            "--backend",
            "cpu",
        ],
    );
    played_and_viewed("latejoin", &record, "200", true);
}

#[test]
fn a_bad_record_a_bad_rate_or_a_prefix_in_use_is_refused_in_one_line() {
    let dir = scratch("playbad");
    let bad = dir.join("bad.jsonl");
    std::fs::write(&bad, "{\"kind\":\"header\"}\n").unwrap();
    let missing = dir.join("missing.jsonl");
    let good = "cli/tests/data/tiny-record.jsonl";
    for (args, expected) in [
        (
            vec!["record", "play", bad.to_str().unwrap()],
            "bad.jsonl:1: not a record header",
        ),
        (
            vec!["record", "play", missing.to_str().unwrap()],
            "missing.jsonl: cannot read the record",
        ),
        (vec!["record", "play", good, "--rate", "0"], "a rate from 0.1 to 200"),
    ] {
        assert_refused(&lsmdp(&args), expected, &format!("{args:?}"));
    }
    let prefix = prefix("playbusy");
    let mut first = Started::spawn(&["record", "play", good, "--prefix", &prefix, "--hold", "60"]);
    first.line_with("on bus prefix");
    let second = lsmdp(&["record", "play", good, "--prefix", &prefix]);
    assert_refused(&second, "is in use by a live run", "a second player on the prefix");
    assert!(first.interrupt(), "record play ends cleanly on Ctrl-C");
}
