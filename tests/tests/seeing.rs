//! Seeing runs, through the real `lsmdp` binary: `render` GIFs checked
//! pixel by pixel, the web viewer in a real headless Chromium (a record,
//! and a live `lsmdp run --view`), MCAP read back by the independent Python
//! `mcap` reader, and `topic echo`/`list`/`hz` and `runs` on a live run.
//!
//! Chromium and the Python reader are tools of the machine: `.ci/run`
//! installs both and sets `LSMDP_REQUIRE_TOOLS=1`, which turns their
//! absence into a failure; elsewhere a test without them says so and skips.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use inspect::canvas::Ink;
use inspect::frame;
use lsmdp_tests::*;
use world::Layout;

const TINY: &str = "scenarios/layouts/tiny.toml";

/// A tool the test needs, found when `PROGRAM PROBE…` succeeds, or `None`
/// (with the reason printed) to skip.
fn tool(env: &str, default: &str, probe: &[&str]) -> Option<PathBuf> {
    let path = std::env::var_os(env).map_or_else(|| PathBuf::from(default), PathBuf::from);
    let found = Command::new(&path)
        .args(probe)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if found {
        return Some(path);
    }
    let what = format!("`{} {}`", path.display(), probe.join(" "));
    assert!(
        std::env::var("LSMDP_REQUIRE_TOOLS").as_deref() != Ok("1"),
        "{what} fails (set {env}); LSMDP_REQUIRE_TOOLS=1 makes that a failure, not a skip"
    );
    eprintln!("skipped: {what} fails (set {env})");
    None
}

fn chromium() -> Option<PathBuf> {
    tool("LSMDP_CHROMIUM", "chromium", &["--version"])
}

/// The page at `url` after its script ran, as headless Chromium serialises it.
fn dump_dom(chromium: &Path, url: &str) -> String {
    // A profile of its own: Chromium refuses a profile another instance holds.
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let profile = std::env::temp_dir().join(format!("lsmdp-chromium-{}-{call}", std::process::id()));
    let o = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--virtual-time-budget=4000",
            &format!("--user-data-dir={}", profile.display()),
            "--dump-dom",
            url,
        ])
        .output()
        .expect("chromium runs");
    let _ = std::fs::remove_dir_all(&profile);
    assert!(o.status.success(), "chromium: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The `data-NAME` attribute of the viewer's status element.
fn status(dom: &str, name: &str) -> String {
    let element = dom
        .split("<div id=\"status\"")
        .nth(1)
        .and_then(|rest| rest.split('>').next())
        .unwrap_or_else(|| panic!("no status element in the page:\n{dom}"));
    let key = format!("data-{name}=\"");
    element
        .split(&key)
        .nth(1)
        .and_then(|v| v.split('"').next())
        .unwrap_or_else(|| panic!("no {key} in {element}"))
        .to_string()
}

/// A viewer process and the URL it printed.
struct Served {
    child: Child,
    url: String,
}

impl Drop for Served {
    fn drop(&mut self) {
        stop_gently(&mut self.child);
    }
}

/// Starts `lsmdp ARGS` and waits for the line naming its viewer's URL.
fn serve(args: &[&str]) -> Served {
    let mut child = spawn_lsmdp(args);
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let started = Instant::now();
    loop {
        let Ok(line) = rx.recv_timeout(Duration::from_secs(60).saturating_sub(started.elapsed())) else {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!(
                "no viewer URL from lsmdp {args:?}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        };
        if let Some(url) = line.split_whitespace().find(|w| w.starts_with("http://")) {
            return Served {
                child,
                url: url.to_string(),
            };
        }
    }
}

/// The state shown at frame `k`: the start, then the state after each tick.
fn frame_state(ticks: &[serde_json::Value], k: usize) -> Vec<u64> {
    let v = if k == 0 {
        &ticks[0]["state"]
    } else {
        &ticks[k - 1]["next_state"]
    };
    v.as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect()
}

fn play_tiny(dir: &Path, name: &str, ticks: &str) -> (PathBuf, String) {
    let record = play_record(dir, name, &["--layout", TINY, "--ticks", ticks, "--fixed-length"]);
    (dir.join(name), record)
}

#[test]
fn render_draws_the_start_and_every_tick_with_the_robots_on_their_cells() {
    let dir = scratch("render");
    let (path, record) = play_tiny(&dir, "tiny.jsonl", "6");
    let ticks = ticks(&record);
    let gif_path = dir.join("tiny.gif");
    let frames_dir = dir.join("frames");
    let o = lsmdp(&[
        "render",
        path.to_str().unwrap(),
        "-o",
        gif_path.to_str().unwrap(),
        "--frames",
        frames_dir.to_str().unwrap(),
        "--scale",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let layout = Layout::load(Path::new(&root().join(TINY))).unwrap();
    let (w, h) = frame::size(&layout);
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::Indexed);
    let mut decoder = options.read_info(std::fs::File::open(&gif_path).unwrap()).unwrap();
    assert_eq!((decoder.width() as usize, decoder.height() as usize), (2 * w, 2 * h));
    let mut k = 0;
    while let Some(f) = decoder.read_next_frame().unwrap() {
        let state = frame_state(&ticks, k);
        for (r, ink) in [Ink::Yellow, Ink::Red].into_iter().enumerate() {
            let (x, y) = frame::cell_centre(&layout, state[2 * r] as u8, state[2 * r + 1] as u8, 2);
            assert_eq!(
                f.buffer[y * f.width as usize + x],
                ink as u8,
                "frame {k}: robot {r} is not drawn at ({}, {})",
                state[2 * r],
                state[2 * r + 1]
            );
        }
        k += 1;
    }
    assert_eq!(k, ticks.len() + 1, "one frame per tick plus the start");
    let pngs = std::fs::read_dir(&frames_dir).unwrap().count();
    assert_eq!(pngs, ticks.len() + 1);

    // A record cut off mid-line (a killed run) renders up to its last whole tick, saying so.
    let cut = dir.join("cut.jsonl");
    std::fs::write(&cut, &record[..record.len() - 20]).unwrap();
    let cut_gif = dir.join("cut.gif");
    let o = lsmdp(&["render", cut.to_str().unwrap(), "-o", cut_gif.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("cut short at tick 5 of 6"), "{err}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("6 frames"));
}

#[test]
fn bad_records_get_one_line_naming_the_file_and_line() {
    let dir = scratch("badrecords");
    let (_, record) = play_tiny(&dir, "tiny.jsonl", "2");
    let newer = record.replacen("\"record_version\":1", "\"record_version\":9", 1);
    let not_json = format!("{}\nnot json\n", record.lines().next().unwrap());
    let cases = [
        (
            "newer.jsonl",
            newer.as_str(),
            "newer.jsonl:1: record format version 9 is newer",
        ),
        ("text.jsonl", "hello\n", "text.jsonl:1: not a record"),
        ("broken.jsonl", not_json.as_str(), "broken.jsonl:2: not a record line"),
        ("empty.jsonl", "", "empty.jsonl: empty"),
    ];
    for (name, text, expected) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let gif_path = dir.join("x.gif");
        for args in [
            vec!["render", path.to_str().unwrap(), "-o", gif_path.to_str().unwrap()],
            vec!["view", path.to_str().unwrap(), "--port", "0"],
            vec![
                "record",
                "convert",
                path.to_str().unwrap(),
                "-o",
                gif_path.to_str().unwrap(),
            ],
        ] {
            assert_refused(&lsmdp(&args), expected, &format!("{args:?}"));
        }
    }
    // A cut-off or foreign MCAP file.
    let good = dir.join("tiny.jsonl");
    let mcap = dir.join("tiny.mcap");
    assert!(
        lsmdp(&[
            "record",
            "convert",
            good.to_str().unwrap(),
            "-o",
            mcap.to_str().unwrap()
        ])
        .status
        .success()
    );
    let bytes = std::fs::read(&mcap).unwrap();
    for (name, cut) in [("cut.mcap", bytes.len() / 2), ("stub.mcap", 12)] {
        let path = dir.join(name);
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let o = lsmdp(&[
            "render",
            path.to_str().unwrap(),
            "-o",
            dir.join("y.gif").to_str().unwrap(),
        ]);
        assert_refused(&o, &format!("{name}: not an lsmdp MCAP record"), name);
    }
    // A port in use gets one line.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    assert_refused(
        &lsmdp(&["view", good.to_str().unwrap(), "--port", &port]),
        "in use",
        "a port in use",
    );
}

#[test]
fn mcap_converts_both_ways_without_loss_and_the_python_reader_agrees() {
    let dir = scratch("mcap");
    let jsonl = dir.join("tiny.jsonl");
    let o = lsmdp(&[
        "play",
        "--layout",
        TINY,
        "--ticks",
        "5",
        "--fixed-length",
        "--out",
        jsonl.to_str().unwrap(),
        "--record-format",
        "both",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mcap = dir.join("tiny.mcap");
    assert!(mcap.exists(), "play --record-format both writes the MCAP twin");
    let back = dir.join("back.jsonl");
    let o = lsmdp(&[
        "record",
        "convert",
        mcap.to_str().unwrap(),
        "-o",
        back.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(&back).unwrap(),
        std::fs::read_to_string(&jsonl).unwrap(),
        "JSONL → MCAP → JSONL gives the same lines"
    );
    // The viewer and render read MCAP too.
    let gif_path = dir.join("from-mcap.gif");
    let o = lsmdp(&["render", mcap.to_str().unwrap(), "-o", gif_path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let Some(python) = tool("LSMDP_PYTHON", "python3", &["-c", "import mcap"]) else {
        return;
    };
    let o = Command::new(python)
        .arg(root().join("scripts/check_mcap.py"))
        .args([&mcap, &jsonl])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "the mcap package disagrees: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn the_viewer_in_a_real_browser_shows_tick_k_of_a_record() {
    let Some(chromium) = chromium() else { return };
    let dir = scratch("viewer");
    let (path, record) = play_tiny(&dir, "tiny.jsonl", "6");
    let ticks = ticks(&record);
    let mut served = serve(&["view", path.to_str().unwrap(), "--port", "0"]);
    for k in [0, 3, 6] {
        let dom = dump_dom(&chromium, &format!("{}?frame={k}", served.url));
        assert_eq!(status(&dom, "ready"), "1", "the page did not finish drawing");
        assert_eq!(status(&dom, "frame"), k.to_string());
        let state = frame_state(&ticks, k);
        assert_eq!(
            status(&dom, "yellow"),
            format!("{},{}", state[0], state[1]),
            "frame {k}"
        );
        assert_eq!(status(&dom, "red"), format!("{},{}", state[2], state[3]), "frame {k}");
        assert_eq!(
            status(&dom, "canvas-yellow"),
            "245,200,20",
            "frame {k}: the canvas at yellow's cell"
        );
        assert_eq!(
            status(&dom, "canvas-red"),
            "215,30,45",
            "frame {k}: the canvas at red's cell"
        );
        if k > 0 {
            let belief = &ticks[k - 1]["beliefs"][0]["goals"]["water_tree"];
            if let Some(p) = belief.as_f64() {
                assert!(
                    dom.contains(&format!(">{p:.3}<")),
                    "frame {k}: yellow's belief {p:.3} is not shown"
                );
            }
        }
    }
    kill(served.child.id(), "-INT");
    assert!(served.child.wait().unwrap().success(), "Ctrl-C ends the viewer cleanly");
}

/// Loads the live page at `url` (frame `k`, or the newest); Chromium keeps
/// the page until its event stream ends with the episode, so the DOM is
/// what the ticks streamed during the run made of it. Returns the frame
/// shown, the robots' cells there, and how many ticks were streamed.
fn live_frame(chromium: &Path, url: &str, k: Option<usize>) -> (usize, String, String, u32) {
    let asked = k.map_or("last".to_string(), |k| k.to_string());
    let dom = dump_dom(chromium, &format!("{url}?frame={asked}"));
    let shown: usize = status(&dom, "frame").parse().unwrap();
    let streamed = status(&dom, "streamed").parse().unwrap();
    (shown, status(&dom, "yellow"), status(&dom, "red"), streamed)
}

#[test]
fn the_live_viewer_in_a_real_browser_follows_a_run() {
    let Some(chromium) = chromium() else { return };
    let dir = scratch("liveview");
    let out = dir.join("run");
    let prefix = prefix("liveview");
    // The small world (the default), slow enough that both pages load mid-run.
    let mut run = serve(&[
        "run",
        "--ticks",
        "40",
        "--fixed-length",
        "--prefix",
        &prefix,
        "--out",
        out.to_str().unwrap(),
        "--view",
        "--view-port",
        "0",
        "--record-format",
        "both",
    ]);
    // During the run: `run --view`'s page at frame 3, and the newest frame
    // of `view --live` attached to the run; both loaded before tick 0 ends.
    let mut attached = serve(&["view", "--live", &prefix, "--port", "0"]);
    let pages = [(run.url.clone(), Some(3)), (attached.url.clone(), None)].map(|(url, k)| {
        let chromium = chromium.clone();
        std::thread::spawn(move || live_frame(&chromium, &url, k))
    });
    let [during, attached_frame] = pages.map(|p| p.join().unwrap());
    assert!(run.child.wait().unwrap().success(), "the run failed");
    kill(attached.child.id(), "-INT");
    assert!(
        attached.child.wait().unwrap().success(),
        "view --live ends cleanly on Ctrl-C"
    );

    let record = std::fs::read_to_string(out.join("record.jsonl")).unwrap();
    assert!(out.join("record.mcap").exists(), "--record-format both");
    let ticks = ticks(&record);
    assert_eq!(during.0, 3, "run --view: the frame asked for");
    assert_eq!(attached_frame.0, 40, "view --live: the newest frame, the end");
    for (what, (k, yellow, red, streamed)) in [("run --view", during), ("view --live", attached_frame)] {
        let state = frame_state(&ticks, k);
        assert_eq!(yellow, format!("{},{}", state[0], state[1]), "{what}: frame {k}");
        assert_eq!(red, format!("{},{}", state[2], state[3]), "{what}: frame {k}");
        assert!(streamed > 0, "{what}: no tick came by the event stream");
    }
}

#[test]
fn topic_echo_prints_a_live_runs_states_in_order() {
    let mut run = start_run("echo", &["--ticks", "12", "--fixed-length"]);
    let world = run
        .watcher
        .pid_of(bus_schemas::Role::World, 0, Duration::from_secs(120));
    run.watcher.until_tick(1, Duration::from_secs(120));
    // Held still while the tools that list it look (the tiny world's ticks
    // are quicker than a busy machine's `lsmdp runs`), then let go.
    kill(world, "-STOP");
    let list = lsmdp(&["topic", "list", &run.prefix]);
    let runs = lsmdp(&["runs"]);
    let list_json = lsmdp(&["topic", "list", &run.prefix, "--json"]);
    let runs_json = lsmdp(&["runs", "--json"]);
    kill(world, "-CONT"); // before any assertion: a stopped world would outlive the test
    let listed = String::from_utf8_lossy(&list.stdout);
    assert!(list.status.success(), "{}", String::from_utf8_lossy(&list.stderr));
    for service in ["lsmdp/world/state", "lsmdp/solver/solve", "lsmdp/agent/telemetry/0"] {
        assert!(listed.contains(service), "topic list lacks {service}:\n{listed}");
    }
    let runs = String::from_utf8_lossy(&runs.stdout);
    let ours = runs
        .lines()
        .find(|l| l.starts_with(&run.prefix))
        .unwrap_or_else(|| panic!("{runs}"));
    assert!(ours.contains("world") && ours.contains("tick"), "{ours}");
    // The same as JSON: one document each, with stable keys.
    let parse = |o: &std::process::Output, what: &str| -> serde_json::Value {
        assert!(o.status.success(), "{what}: {}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{what} is not JSON ({e})"))
    };
    let services = parse(&list_json, "topic list --json");
    let services = services.as_array().expect("topic list --json is an array");
    for service in ["lsmdp/world/state", "lsmdp/solver/solve", "lsmdp/agent/telemetry/0"] {
        let found = services
            .iter()
            .find(|s| s["name"].as_str().is_some_and(|n| n.ends_with(service)))
            .unwrap_or_else(|| panic!("topic list --json lacks {service}: {services:?}"));
        assert!(found["pattern"].is_string(), "{found}");
    }
    let runs_json = parse(&runs_json, "runs --json");
    let ours = runs_json
        .as_array()
        .expect("runs --json is an array")
        .iter()
        .find(|r| r["prefix"] == run.prefix.as_str())
        .unwrap_or_else(|| panic!("runs --json lacks {}: {runs_json}", run.prefix));
    // The stopped world hands no history to `runs`' subscriber, so its tick
    // may not be known: both null, or both numbers.
    match (ours["tick"].as_u64(), ours["horizon"].as_u64()) {
        (Some(tick), Some(horizon)) => assert!(horizon == 12 && tick <= 12, "{ours}"),
        _ => assert!(ours["tick"].is_null() && ours["horizon"].is_null(), "{ours}"),
    }
    let processes = ours["processes"].as_array().expect("processes");
    assert!(
        processes.iter().any(|p| p["name"] == "world" && p["pid"] == world),
        "the world (pid {world}) is not among {ours}"
    );
    let hz = spawn_lsmdp(&["topic", "hz", &run.prefix, "lsmdp/world/state", "--window", "0.5"]);
    // JSON by default: one object a line.
    let echo = lsmdp(&["topic", "echo", &run.prefix, "lsmdp/world/state"]);
    assert!(echo.status.success(), "{}", String::from_utf8_lossy(&echo.stderr));
    let hz = hz.wait_with_output().unwrap();
    assert!(
        String::from_utf8_lossy(&hz.stdout).contains("messages"),
        "hz printed no rate"
    );
    assert!(run.child.wait().unwrap().success());
    let record = std::fs::read_to_string(run.out.join("record.jsonl")).unwrap();
    let ticks = ticks(&record);
    let echoed: Vec<serde_json::Value> = String::from_utf8_lossy(&echo.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let numbers: Vec<u64> = echoed.iter().map(|m| m["tick"].as_u64().unwrap()).collect();
    assert_eq!(numbers, (0..=12).collect::<Vec<u64>>(), "every state, in order");
    for (k, m) in echoed.iter().enumerate() {
        let state: Vec<u64> = m["state"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap())
            .collect();
        assert_eq!(state, frame_state(&ticks, k), "state {k}");
    }
    for (args, expected) in [
        (vec!["topic", "echo", &run.prefix, "lsmdp/nothing"], "is no topic"),
        (vec!["topic", "echo", "nobody_here", "lsmdp/world/state"], "no live run"),
    ] {
        assert_refused(&lsmdp(&args), expected, &format!("{args:?}"));
    }
}
