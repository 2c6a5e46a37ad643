//! The `lsmdp` binary as a user runs it: outputs, and one clear line with
//! exit code 2 for every bad input.

mod common;

use common::{lsmdp, rejected, rejected_with, stdout, temp};

const TINY: &str = "scenarios/layouts/tiny.toml";

#[test]
fn show_draws_the_paper_world() {
    let out = stdout(&["world", "show", "--layout", "scenarios/layouts/paper.toml"]);
    let rows: Vec<&str> = out.lines().collect();
    assert_eq!(rows[0].trim(), "0 1 2 3 4 5 6 7 8 9");
    assert_eq!(rows[2], "  1  . . . . . T . . . .");
    assert_eq!(rows[3], "  2  . S . . . . . . F .");
    assert_eq!(rows[6], "  5  . . w . . . . l . .");
    assert_eq!(rows[9], "  8  . Y . . . . . . R .");
}

#[test]
fn show_defaults_to_the_small_world_and_takes_a_state() {
    let out = stdout(&["world", "show", "--state", "1,1,2,1,3,3,1,3"]);
    assert!(out.contains("5x5 grid"), "{out}");
    let rows: Vec<&str> = out.lines().collect();
    assert_eq!(rows[2], "  1  S Y R . F");
    assert_eq!(rows[4], "  3  . l . w .");
}

#[test]
fn step_json_is_one_line_in_outcome_order() {
    let out = stdout(&[
        "world",
        "step",
        "--state",
        "1,4,3,4,1,2,3,2",
        "--actions",
        "4,3",
        "--json",
    ]);
    assert_eq!(
        out,
        "{\"outcomes\":[{\"p\":0.5,\"state\":[2,4,3,4,1,2,3,2],\"moved\":[true,false]},\
         {\"p\":0.5,\"state\":[1,4,2,4,1,2,3,2],\"moved\":[false,true]}]}\n"
    );
    let out = stdout(&[
        "world",
        "step",
        "--state",
        "0,4,4,4,1,2,3,2",
        "--actions",
        "1,0",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["outcomes"][0]["p"], 1.0);
    assert_eq!(v["outcomes"][0]["state"], serde_json::json!([0, 3, 4, 4, 1, 2, 3, 2]));
}

#[test]
fn distance_prints_steps_or_unreachable() {
    let args = |robot, object| {
        [
            "world", "distance", "--goal", "log_fire", "--robot", robot, "--object", object,
        ]
    };
    assert_eq!(stdout(&args("3,3", "3,2")), "1\n");
    assert_eq!(stdout(&args("3,4", "4,4")), "unreachable\n");
}

#[test]
fn scenarios_list_and_show() {
    let list = stdout(&["scenarios", "list"]);
    assert_eq!(list.lines().count(), 181);
    let show = stdout(&["scenarios", "show", "77"]);
    assert!(
        show.contains("competition toward red when red pursues water_tree"),
        "{show}"
    );
    let file = stdout(&[
        "scenarios",
        "show",
        "--file",
        "scenarios/examples/help-at-the-fire.toml",
    ]);
    assert!(file.starts_with("help at the fire"), "{file}");
}

#[test]
fn bad_states() {
    let step = |s| rejected(&["world", "step", "--state", s, "--actions", "0,0"]);
    assert!(step("1,2,3").contains("--state: expected eight integers"));
    assert!(step("0,4,4,4,1,2,3,x").contains("--state: expected eight integers"));
    assert!(step("9,9,4,4,1,2,3,2").contains("--state: yellow at [9, 9] is off the 5x5 grid"));
    assert!(step("2,0,4,4,1,2,3,2").contains("--state: yellow at [2, 0] is on the tree"));
    assert!(step("1,2,4,4,1,2,3,2").contains("--state: yellow and water are both at [1, 2]"));
    assert!(rejected(&["world", "show", "--state", "0,0"]).contains("--state"));
}

#[test]
fn bad_actions() {
    let step = |a| rejected(&["world", "step", "--state", "0,4,4,4,1,2,3,2", "--actions", a]);
    assert!(step("7,1").contains("action 7 is outside 0..4"));
    assert!(step("-1,1").contains("action -1 is outside 0..4"));
    assert!(step("1").contains("expected two actions"));
    assert!(step("up,1").contains("not an action number"));
}

#[test]
fn bad_goals_cells_and_scenarios() {
    let dist = |g, r, o| rejected(&["world", "distance", "--goal", g, "--robot", r, "--object", o]);
    assert!(dist("log_sow", "1,1", "2,2").contains("unknown goal `log_sow`"));
    assert!(dist("log_fire", "1,1", "2,0").contains("--object: [2, 0] is the tree"));
    assert!(dist("log_fire", "7,1", "2,2").contains("--robot: [7, 1] is off the 5x5 grid"));
    assert!(dist("log_fire", "1", "2,2").contains("expected X,Y"));
    assert!(rejected(&["scenarios", "show", "181"]).contains("unknown scenario 181"));
    assert!(rejected(&["scenarios", "show", "0"]).contains("unknown scenario 0"));
    assert!(rejected(&["scenarios", "show", "x"]).contains("invalid value 'x'"));
    assert!(rejected(&["world", "frob"]).contains("unrecognized subcommand 'frob'"));
}

#[test]
fn bad_layout_files() {
    let good =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/layouts/small.toml")).unwrap();
    let cases = [
        (
            "off.toml",
            good.replace("fire = [4, 1]", "fire = [5, 1]"),
            "landmarks.fire [5, 1] is off the 5x5 grid",
        ),
        (
            "twice.toml",
            good.replace("log   = [3, 2]", "log   = [1, 2]"),
            "objects.log [1, 2] is in the same cell as objects.water",
        ),
        (
            "missing.toml",
            good.replace("red    = [4, 4]\n", ""),
            "missing field `red`",
        ),
        (
            "unknown.toml",
            good.replace("log   = [3, 2]", "log   = [3, 2]\nrock = [0, 0]"),
            "unknown field `rock`",
        ),
        ("syntax.toml", good.replace("width = 5", "width = = 5"), "syntax.toml:"),
    ];
    for (name, text, expected) in cases {
        let path = common::temp(name);
        std::fs::write(&path, text).unwrap();
        let err = rejected(&["world", "show", "--layout", path.to_str().unwrap()]);
        assert!(err.contains(name) && err.contains(expected), "{name}: {err}");
    }
    assert!(rejected(&["world", "show", "--layout", "no/such.toml"]).contains("no/such.toml: cannot read"));
    // A bare name is taken for a built-in one: the error lists them.
    rejected_with(
        &["world", "show", "--layout", "Tiny"],
        "Tiny: no such layout file, nor a built-in layout (those are paper, medium, small, tiny)",
    );
}

#[test]
fn run_refuses_bad_values_before_anything_starts() {
    let out = temp("never-started");
    let dir = out.to_str().unwrap();
    rejected_with(&["run", "--prefix", "a.b", "--out", dir], "bus prefix `a.b`");
    rejected_with(&["run", "--prefix", &"p".repeat(33), "--out", dir], "1 to 32");
    rejected_with(&["run", "--deadline-ms", "0", "--out", dir], "--deadline-ms");
    rejected_with(&["run", "--max-sweeps", "4294967295", "--out", dir], "from 1 to 10000");
    rejected_with(&["run", "--threads", "100000", "--out", dir], "this machine has");
    // A negative number is the flag's value, refused by the flag's own rule.
    rejected_with(
        &["run", "--ticks", "-5", "--out", dir],
        "'--ticks <T>': it takes a whole number 1 or more",
    );
    rejected_with(
        &["run", "--seed", "-1", "--out", dir],
        "`-1` is not a seed (a whole number from 0",
    );
    rejected_with(&["run", "--tol", "-1", "--out", dir], "`-1` is not a tolerance");
    // A list starting with one, and an unsigned flag's, in words rather than Rust's parse error.
    rejected_with(
        &["run", "--levels", "-1,2", "--out", dir],
        "'--levels <LY,LR>': level -1 is outside 0..3",
    );
    rejected_with(
        &["run", "--deadline-ms", "-3", "--out", dir],
        "'--deadline-ms <DEADLINE_MS>': it takes a whole number, not a negative one",
    );
    assert!(!out.exists(), "a refused run made its folder");
}

/// Each class of error has its exit code, set where the error is made: bad
/// input 2, a failure of work whose input was accepted 1 (here a load test
/// attached to a bus prefix where no solver serves). Interrupted runs (130)
/// are `tests/e2e.rs`'s.
#[test]
fn each_error_class_exits_with_its_code() {
    rejected_with(&["scenarios", "show", "181"], "unknown scenario 181");
    let prefix = format!("lsmdp_exitclass_{}", std::process::id());
    let out = lsmdp(&["loadtest", "--attach", &prefix, "--duration", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    assert!(err.contains("no solver is serving on bus prefix"), "{err}");
}

/// A record is never replaced by accident: a record already at `--out` is
/// refused with one line (exit 2) and left as it was; `--force` replaces it.
#[test]
fn an_existing_record_is_refused_unless_forced() {
    let read = |p: &std::path::Path| std::fs::read_to_string(p).unwrap();
    let play = temp("kept-play.jsonl");
    std::fs::write(&play, "kept\n").unwrap();
    let path = play.to_str().unwrap();
    let tiny = ["--layout", "scenarios/layouts/tiny.toml", "--ticks", "2"];
    let play_args = |extra: &'static str| {
        let mut args = vec!["play", "--out", path];
        args.extend(tiny);
        args.extend(extra.split_whitespace());
        args
    };
    rejected_with(
        &play_args(""),
        "kept-play.jsonl: a record is already there (pass --force",
    );
    assert_eq!(read(&play), "kept\n");
    stdout(&play_args("--force"));
    assert!(read(&play).starts_with('{'), "--force replaced it with a record");

    let run = temp("kept-run");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("record.mcap"), "kept\n").unwrap();
    let dir = run.to_str().unwrap();
    rejected_with(
        &["run", "--out", dir, "--layout", "scenarios/layouts/tiny.toml"],
        "record.mcap: a record is already there",
    );
    rejected_with(
        &["launch", "examples/default.toml", "--out", dir],
        "a record is already there",
    );
    assert_eq!(read(&run.join("record.mcap")), "kept\n");
    assert!(!run.join("yellow.log").exists(), "a refused run started its processes");
}

/// A whole-number flag given a word, and output folders that cannot be
/// made: each one line naming the flag or the path, exit 2.
#[test]
fn bad_flag_values_and_folders_are_named() {
    rejected_with(
        &["loadtest", "--requests", "ten"],
        "'--requests <REQUESTS>': it takes a whole number",
    );
    let file = temp("a-file");
    std::fs::write(&file, "").unwrap();
    let inside = file.join("run");
    let inside = inside.to_str().unwrap();
    for command in ["run", "soak"] {
        rejected_with(
            &[command, "--out", inside, "--layout", "tiny"],
            "a-file/run: cannot create the output folder: a file, not a folder, is on its path",
        );
    }
    let record = file.join("x.jsonl");
    rejected_with(
        &["play", "--out", record.to_str().unwrap(), "--layout", "tiny"],
        "a-file: cannot create the output folder: a file, not a folder, is on its path",
    );
    // A human robot's screen needs this terminal: said before anything starts.
    let out = temp("human-without-terminal");
    rejected_with(
        &[
            "run",
            "--red",
            "human",
            "--layout",
            "tiny",
            "--out",
            out.to_str().unwrap(),
        ],
        "red is a human robot, whose screen needs this terminal",
    );
    assert!(!out.exists());
}

/// `lsmdp soak --help` gives the soak's own defaults, not `lsmdp run`'s.
#[test]
fn soak_help_gives_its_own_defaults() {
    let help = stdout(&["soak", "--help"]);
    for default in ["[default: the built-in tiny world]", "[default: 1,0]", "[default: 20]"] {
        assert!(help.contains(default), "{default}: {help}");
    }
    assert!(!help.contains("small world"), "{help}");
}

/// A record with a broken line, or drawn on another layout than its own,
/// says so in words, not in serde's.
#[test]
fn record_problems_are_said_plainly() {
    let record = temp("plain.jsonl");
    let path = record.to_str().unwrap();
    stdout(&["play", "--layout", TINY, "--ticks", "2", "--out", path, "--force"]);
    let text = std::fs::read_to_string(&record).unwrap();
    let gif = temp("plain.gif");
    let gif = gif.to_str().unwrap();
    rejected_with(
        &["render", path, "--layout", "small", "--out", gif],
        "played on layout ",
    );
    rejected_with(
        &["render", path, "--layout", "small", "--out", gif],
        "(4x4); --layout small is another (5x5)",
    );
    let broken = temp("broken.jsonl");
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[1].push('x');
    std::fs::write(&broken, lines.join("\n") + "\n").unwrap();
    let err = rejected(&["render", broken.to_str().unwrap(), "--out", gif]);
    assert!(
        err.contains("broken.jsonl:2: not a record line: text after its JSON object, at column"),
        "{err}"
    );
    assert!(!err.contains("line 1 column"), "{err}");
    let wrong = temp("wrong.jsonl");
    std::fs::write(&wrong, text.replacen("\"tick\":0", "\"tick\":\"zero\"", 1)).unwrap();
    rejected_with(
        &["render", wrong.to_str().unwrap(), "--out", gif],
        "wrong.jsonl:2: not a record line: invalid type: string \"zero\", expected a whole number (column",
    );
    let action = temp("action.jsonl");
    let mcap = temp("action.mcap");
    let mcap = mcap.to_str().unwrap();
    let line: serde_json::Value = serde_json::from_str(text.lines().nth(1).unwrap()).unwrap();
    let bad = text.replacen(&format!("\"actions\":{}", line["actions"]), "\"actions\":[9,4]", 1);
    assert_ne!(bad, text);
    std::fs::write(&action, bad).unwrap();
    for command in [
        vec!["render", action.to_str().unwrap(), "--out", gif],
        vec!["record", "convert", action.to_str().unwrap(), "--out", mcap],
    ] {
        rejected_with(
            &command,
            "action.jsonl:2: yellow's action 9 is none of 0..=4 (stay, up, down, left, right)",
        );
    }
}

/// A plan that cannot be read names where it was asked for: the launch file
/// and its process, or the flag.
#[test]
fn a_missing_plan_names_the_launch_file_or_the_flag() {
    // Copied away from examples/, its plan (relative to the file) is not beside it.
    let file = temp("scripted-red.toml");
    std::fs::copy("../examples/scripted-red.toml", &file).unwrap();
    let out = temp("missing-plan");
    let err = rejected(&["launch", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(
        err.contains("scripted-red.toml: process red: ") && err.contains("plans/water-to-tree.toml: cannot read"),
        "{err}"
    );
    rejected_with(
        &[
            "run",
            "--red",
            "scripted",
            "--red-plan",
            "no/such-plan.toml",
            "--out",
            out.to_str().unwrap(),
        ],
        "--red-plan: no/such-plan.toml: cannot read",
    );
    assert!(!out.exists(), "a refused run made its folder");
}

/// A live view of a prefix where no run is says at once that it waits, and
/// then, in one line, that there is none.
#[test]
fn a_live_view_of_no_run_says_it_waits_then_that_there_is_none() {
    let prefix = format!("lsmdp_no_view_{}", std::process::id());
    let out = lsmdp(&["view", "--live", &prefix, "--port", "0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(
        err.trim(),
        format!("lsmdp: error: no live run on bus prefix {prefix} (`lsmdp runs` lists them)")
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        format!("lsmdp view: no run on bus prefix {prefix} yet; waiting up to 5 s for one to start\n")
    );
}

/// A viewer port in use names the flag that chose it.
#[test]
fn a_viewer_port_in_use_names_its_flag() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let out = temp("view-port-taken");
    rejected_with(
        &[
            "run",
            "--view",
            "--view-port",
            &port,
            "--layout",
            TINY,
            "--out",
            out.to_str().unwrap(),
        ],
        "the port is in use; choose another with --view-port",
    );
    let record = temp("view-port.jsonl");
    stdout(&[
        "play",
        "--layout",
        TINY,
        "--ticks",
        "1",
        "--out",
        record.to_str().unwrap(),
        "--force",
    ]);
    rejected_with(
        &["view", record.to_str().unwrap(), "--port", &port],
        "the port is in use; choose another with --port",
    );
}

#[test]
fn cleaning_a_run_that_left_nothing_says_so() {
    let prefix = format!("lsmdp_no_run_{}", std::process::id());
    rejected_with(
        &["clean", &prefix],
        &format!("no run has files under bus prefix {prefix}"),
    );
}

/// `lsmdp launch FILE --set KEY=VALUE` is checked as the file's own value
/// would be: a bad one is one line naming the `--set`, exit 2, before any
/// process starts.
#[test]
fn launch_refuses_bad_overrides_naming_them() {
    let out = temp("never-launched");
    let dir = out.to_str().unwrap();
    let launch = |set: &'static str| ["launch", "examples/default.toml", "--set", set, "--out", dir];
    rejected_with(
        &launch("episode.tiks=3"),
        "--set episode.tiks=3: unknown field `tiks`, expected one of",
    );
    rejected_with(
        &launch("episode.ticks=many"),
        "--set episode.ticks=many: invalid type: string \"many\", expected a whole number",
    );
    rejected_with(
        &launch("episode.ticks=0"),
        "--set episode.ticks=0: episode.ticks must be at least 1",
    );
    rejected_with(
        &launch("process.blue.kind=human"),
        "--set process.blue.kind=human: no one [[process]] is named `blue`",
    );
    rejected_with(
        &launch("episode.ticks"),
        "invalid value 'episode.ticks' for '--set <KEY=VALUE>': write KEY=VALUE",
    );
    assert!(!out.exists(), "a refused launch made its folder");
}
