//! Robots other than the social planner, end to end: a scripted robot and a
//! human at a terminal in place of red, with a social yellow robot watching.

use agents::Plan;
use lsmdp_tests::*;
use world::{Action, Goal, Layout, State, step};

const WATER_TO_TREE: &str = "examples/plans/water-to-tree.toml";

/// The state of a record line's `key` (`state` or `next_state`).
fn state(layout: &Layout, line: &serde_json::Value, key: &str) -> State {
    let v: Vec<i64> = line[key]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_i64().unwrap())
        .collect();
    layout
        .state_from_xy([[v[0], v[1]], [v[2], v[3]], [v[4], v[5]], [v[6], v[7]]])
        .unwrap()
}

#[test]
fn a_scripted_robot_plays_its_plan_exactly_and_the_social_robot_reads_it() {
    // Yellow (level 1) after the log for the fire: it keeps out of red's way.
    let dir = scratch("scripted-scenario");
    let scenario = dir.join("scenario.toml");
    let text = "name = \"scripted red\"\n[yellow]\ngoals = [\"log_fire\"]\nlevel = 1\n[red]\ngoals = [\"water_tree\"]\nlevel = 0\n";
    std::fs::write(&scenario, text).unwrap();
    let run = start_run(
        "scripted",
        &[
            "--scenario-file",
            scenario.to_str().unwrap(),
            "--ticks",
            "5",
            "--fixed-length",
            // Every hypothesis kept, so the belief stays graded.
            "--top-k",
            "48",
            "--red",
            "scripted",
            "--red-plan",
            WATER_TO_TREE,
        ],
    );
    let o = run.child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let record = std::fs::read_to_string(run.out.join("record.jsonl")).unwrap();
    let lines = ticks(&record);
    assert_eq!(lines.len(), 5);

    // The plan, resolved here as the robot resolves it: red's actions are
    // exactly these, then stays, and red and the water go where they lead.
    let layout = Layout::builtin("tiny").unwrap();
    let start = state(&layout, &lines[0], "state");
    let plan = Plan::load(&root().join(WATER_TO_TREE), &layout).unwrap();
    let planned = plan.resolve(&layout, &start, 1).unwrap();
    assert!(!planned.is_empty());
    let mut expected = start;
    for (t, line) in lines.iter().enumerate() {
        let action = planned.get(t).copied().unwrap_or(Action::Stay);
        assert_eq!(line["actions"][1], action as u8, "tick {t}");
        assert_eq!(line["clash"], false, "tick {t}");
        let yellow = Action::from_index(line["actions"][0].as_u64().unwrap() as u8).unwrap();
        expected = step(&layout, &expected, [yellow, action]).as_slice()[0].state;
        let got = state(&layout, line, "next_state");
        assert_eq!(
            (got.robots[1], got.objects[0]),
            (expected.robots[1], expected.objects[0]),
            "tick {t}"
        );
        if t + 1 == planned.len() {
            assert!(Goal::WaterTree.is_satisfied(&layout, &got), "tick {t}");
        }
        // Red holds no beliefs.
        assert!(line["beliefs"][1].is_null());
    }

    // Yellow inferred red's goal as it would a social robot's.
    let goals = &lines.last().unwrap()["beliefs"][0]["goals"];
    let p = |g: &str| goals[g].as_f64().unwrap();
    assert!(
        p("water_tree") > 0.99 && p("water_tree") > p("log_fire") && p("water_tree") > p("log_saw"),
        "yellow's belief about red: {goals}"
    );
    let log = std::fs::read_to_string(run.out.join("red.log")).unwrap();
    assert!(log.contains("scripted robot"), "{log}");
}

#[test]
fn a_bad_plan_file_is_refused_before_anything_starts() {
    let dir = scratch("bad-plan");
    let plan = dir.join("bad.toml");
    std::fs::write(&plan, "[[step]]\npush = \"water_tree\"\n\n[[step]]\nwalk_to = [9, 9]\n").unwrap();
    let out = dir.join("run");
    let o = lsmdp(&[
        "run",
        "--layout",
        "scenarios/layouts/tiny.toml",
        "--red",
        "scripted",
        "--red-plan",
        plan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        err.trim(),
        format!(
            "lsmdp: error: --red-plan: {}:5: cell [9, 9] is off the 4x4 grid",
            plan.display()
        )
    );
    assert!(!out.join("record.jsonl").exists());
    // A plan for a robot that is not scripted, and no plan for one that is.
    let o = lsmdp(&["run", "--red", "scripted"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--red-plan"));
}

/// A tmux server of the test's own, killed when the test ends.
struct Tmux {
    socket: String,
}

impl Tmux {
    fn run(&self, args: &[&str]) -> String {
        let o = std::process::Command::new("tmux")
            .args(["-L", &self.socket])
            .args(args)
            .output()
            .expect("tmux runs (the human-robot test drives a real terminal through it)");
        assert!(
            o.status.success(),
            "tmux {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).into_owned()
    }

    /// Waits until the screen shows every one of `texts`.
    fn until_screen(&self, texts: &[&str]) -> String {
        let started = std::time::Instant::now();
        loop {
            let screen = self.run(&["capture-pane", "-p", "-t", "human"]);
            if texts.iter().all(|t| screen.contains(t)) {
                return screen;
            }
            assert!(
                started.elapsed() < std::time::Duration::from_secs(120),
                "the screen never showed {texts:?}:\n{screen}"
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = std::process::Command::new("tmux")
            .args(["-L", &self.socket, "kill-server"])
            .output();
    }
}

/// Starts `lsmdp run ... --red human` in a tmux terminal of its own; returns
/// the terminal, the run's folder, and the file its exit code will be in.
fn human_run(name: &str) -> (Tmux, std::path::PathBuf, std::path::PathBuf) {
    let dir = scratch(name);
    let prefix = prefix(name);
    let out = dir.join("run");
    let exit = dir.join("exit");
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    std::fs::set_permissions(&xdg, std::os::unix::fs::PermissionsExt::from_mode(0o700)).unwrap();
    let line = format!(
        "cd '{}' && XDG_RUNTIME_DIR='{}' '{}' run --layout scenarios/layouts/tiny.toml --levels 1,0 --ticks 5 --fixed-length \
         --red human --prefix {prefix} --out '{}'; echo $? > '{}'",
        root().display(),
        xdg.display(),
        binary("lsmdp").display(),
        out.display(),
        exit.display()
    );
    let tmux = Tmux {
        socket: format!("lsmdp-test-{}-{name}", std::process::id()),
    };
    tmux.run(&["new-session", "-d", "-s", "human", "-x", "100", "-y", "30", &line]);
    (tmux, out, exit)
}

/// Waits for the run's exit code.
fn exit_code(exit: &std::path::Path) -> String {
    let started = std::time::Instant::now();
    while !exit.exists() {
        assert!(
            started.elapsed() < std::time::Duration::from_secs(120),
            "the run did not end"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(100));
    std::fs::read_to_string(exit).unwrap().trim().to_string()
}

#[test]
fn a_human_at_a_terminal_plays_red_with_the_keys() {
    let (tmux, out, exit) = human_run("human");
    // Each key once the screen asks for that tick's move: arrows and WASD,
    // then q, after which red stays by itself.
    let mut last = String::new();
    for (tick, key) in ["Left", "a", "w", "Up", "q"].iter().enumerate() {
        let screen = tmux.until_screen(&[&format!("tick {tick} of 5"), "your move"]);
        if tick == 0 {
            // Who you are, what you play for (scenario 77's red: its goals and
            // its interactions toward yellow), and the legend.
            for shown in [
                "You are red (R)",
                " S  .  .  R ",
                "Your goals: water_tree (not yet), log_fire (not yet)",
                "Toward yellow: cooperation@water_tree, exchange@log_saw",
                "(TYPE@GOAL: act TYPE toward yellow when it goes for GOAL)",
                "Y yellow  R red  (you reversed)   w water  l log  (walk into one to push it)",
                "T tree  S saw  F fire  (walls, as is the edge)   . floor",
                "keys: arrows/WASD move, space stays, q quits (you stay), Ctrl-C stops the run",
            ] {
                assert!(screen.contains(shown), "no `{shown}` on the screen:\n{screen}");
            }
        }
        last = screen;
        tmux.run(&["send-keys", "-t", "human", key]);
    }
    assert_eq!(exit_code(&exit), "0");
    let record = std::fs::read_to_string(out.join("record.jsonl")).unwrap();
    let lines = ticks(&record);
    let red: Vec<u64> = lines.iter().map(|l| l["actions"][1].as_u64().unwrap()).collect();
    let (left, up, stay) = (Action::Left as u64, Action::Up as u64, Action::Stay as u64);
    assert_eq!(red, [left, left, up, up, stay]);
    // At tick 4 the screen said which of red's goals a state so far achieved:
    // red's ups push the water next to the tree.
    let layout = Layout::builtin("tiny").unwrap();
    let so_far = |g: Goal| {
        lines[..5]
            .iter()
            .any(|l| g.is_satisfied(&layout, &state(&layout, l, "state")))
    };
    assert!(so_far(Goal::WaterTree) && !so_far(Goal::LogFire), "{record}");
    let goals = "Your goals: water_tree (achieved), log_fire (not yet)";
    assert!(last.contains(goals), "no `{goals}` at tick 4:\n{last}");
    for l in &lines {
        assert_eq!(l["defaulted"][1], false, "{l}");
    }
    // The launcher's lines went to a file while the human had the terminal:
    // a line per tick (`tick   3  yellow ...`) among the others.
    let progress = std::fs::read_to_string(out.join("progress.log")).unwrap();
    let per_tick = |l: &&str| {
        let mut words = l.split_whitespace();
        words.next() == Some("tick") && words.next().is_some_and(|t| t.parse::<u32>().is_ok())
    };
    assert_eq!(progress.lines().filter(per_tick).count(), 5, "{progress}");
}

#[test]
fn ctrl_c_on_the_human_screen_stops_the_whole_run() {
    let (tmux, out, exit) = human_run("human-ctrl-c");
    tmux.until_screen(&["tick 0 of 5", "your move"]);
    tmux.run(&["send-keys", "-t", "human", "C-c"]);
    assert_eq!(exit_code(&exit), "130");
    let progress = std::fs::read_to_string(out.join("progress.log")).unwrap();
    assert!(progress.contains("interrupted; stopping every process"), "{progress}");
}
