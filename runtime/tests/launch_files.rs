//! Launch files: every shipped example loads and its plans resolve, and each
//! rule about robot kinds is enforced with one line.

use std::path::Path;

use agents::Plan;
use runtime::launch_file::{HUMAN_DEADLINE_MS, Kind, LaunchFile, Override};

fn examples() -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_example_loads_and_its_plans_resolve() {
    let files = examples();
    let mut kinds = Vec::new();
    for path in &files {
        let file = LaunchFile::load(path).unwrap_or_else(|e| panic!("{e}"));
        let episode = file.episode.resolve().unwrap();
        let start = episode.layout.start();
        for p in &file.processes {
            if let Some(plan) = &p.plan {
                let plan = Plan::load(plan, &episode.layout).unwrap();
                let robot = usize::from(p.robot.unwrap());
                let actions = plan
                    .resolve(&episode.layout, &start, robot)
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert!(!actions.is_empty(), "{}", path.display());
            }
        }
        let mut robots: Vec<(u8, Kind)> = file
            .processes
            .iter()
            .filter(|p| p.kind.agent().is_some())
            .map(|p| (p.robot.unwrap(), p.kind))
            .collect();
        robots.sort_by_key(|r| r.0);
        kinds.push([robots[0].1, robots[1].1]);
    }
    // One example for each mix the user guide names.
    for mix in [
        [Kind::Social, Kind::Social],
        [Kind::Social, Kind::Scripted],
        [Kind::Social, Kind::Human],
        [Kind::Scripted, Kind::Human],
    ] {
        assert!(kinds.contains(&mix), "no example of {mix:?} in {files:?}");
    }
}

fn refused(processes: &str) -> String {
    let base = "[[process]]\nname = \"solver\"\nkind = \"solver\"\n[[process]]\nname = \"world\"\nkind = \"world\"\n";
    let dir = std::env::temp_dir().join(format!("lsmdp-launch-files-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("f{}.toml", processes.len()));
    std::fs::write(&path, format!("{base}{processes}")).unwrap();
    LaunchFile::load(&path).unwrap_err().problem
}

#[test]
fn robot_kinds_are_checked() {
    let social =
        |name: &str, robot: u8| format!("[[process]]\nname = \"{name}\"\nkind = \"social\"\nrobot = {robot}\n");
    assert_eq!(
        refused(&format!(
            "{}[[process]]\nname = \"r\"\nkind = \"scripted\"\nrobot = 1\n",
            social("y", 0)
        )),
        "process r: a scripted robot, and only one, has a plan"
    );
    assert_eq!(
        refused(&format!(
            "{}[[process]]\nname = \"r\"\nkind = \"social\"\nrobot = 1\nplan = \"p.toml\"\n",
            social("y", 0)
        )),
        "process r: a scripted robot, and only one, has a plan"
    );
    assert_eq!(
        refused(
            "[[process]]\nname = \"y\"\nkind = \"human\"\nrobot = 0\n[[process]]\nname = \"r\"\nkind = \"human\"\nrobot = 1\n"
        ),
        "one terminal holds one human robot at most"
    );
    assert_eq!(
        refused(&format!("{}{}", social("y", 0), social("r", 0))),
        "a run needs exactly one robot 0 process, found 2"
    );
}

#[test]
fn a_human_gets_an_hour_unless_told_otherwise() {
    let human = examples()
        .into_iter()
        .find(|p| p.ends_with("human-vs-scripted.toml"))
        .unwrap();
    let file = LaunchFile::load(&human).unwrap();
    assert_eq!(file.robot_deadline_ms(1), HUMAN_DEADLINE_MS);
    assert_eq!(file.robot_deadline_ms(0), file.deadline_ms);
    let mut file = file;
    file.processes
        .iter_mut()
        .find(|p| p.kind == Kind::Human)
        .unwrap()
        .deadline_ms = Some(5);
    assert_eq!(file.robot_deadline_ms(1), 5);
}

#[test]
fn solvers_on_other_hosts_are_checked() {
    let remote = examples()
        .into_iter()
        .find(|p| p.ends_with("remote-solvers.toml"))
        .unwrap();
    let file = LaunchFile::load(&remote).unwrap();
    assert_eq!(file.solver_hosts(), ["tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447"]);
    let robots = "[[process]]\nname = \"y\"\nkind = \"social\"\nrobot = 0\n[[process]]\nname = \"r\"\nkind = \"social\"\nrobot = 1\n";
    let load = |extra: &str| {
        let dir = std::env::temp_dir().join(format!("lsmdp-launch-hosts-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("h{}.toml", extra.len()));
        std::fs::write(&path, format!("{robots}{extra}")).unwrap();
        LaunchFile::load(&path).map_err(|e| e.problem)
    };
    let solver = |name: &str, host: Option<&str>| {
        let host = host.map_or(String::new(), |h| format!("host = \"{h}\"\n"));
        format!("[[process]]\nname = \"{name}\"\nkind = \"solver\"\n{host}")
    };
    let world = "[[process]]\nname = \"world\"\nkind = \"world\"\n";
    let two = format!(
        "{}{}{world}",
        solver("a", Some("tcp/h1:7447")),
        solver("b", Some("tcp/h2:7447"))
    );
    assert_eq!(load(&two).unwrap().solver_hosts().len(), 2);
    let mixed = format!("{}{}{world}", solver("a", None), solver("b", Some("tcp/h2:7447")));
    assert!(load(&mixed).unwrap_err().contains("not both"));
    let bad = format!("{}{world}", solver("a", Some("h1:7447")));
    assert!(load(&bad).unwrap_err().contains("process a: host `h1:7447`"));
    let with_backend = format!("[planner]\nbackend = \"cpu\"\n{two}");
    let refused = load(&with_backend).unwrap_err();
    assert!(refused.contains("are the solver host's"), "{refused}");
    let port_zero = format!("{}{world}", solver("a", Some("tcp/h1:0")));
    assert!(load(&port_zero).unwrap_err().contains("1 to 65535"));
    let world_elsewhere = format!(
        "{}[[process]]\nname = \"world\"\nkind = \"world\"\nhost = \"tcp/h:7447\"\n",
        solver("a", None)
    );
    assert!(
        load(&world_elsewhere)
            .unwrap_err()
            .contains("the world runs beside its launcher")
    );
    // Robots on robot hosts: grouped by host; a human stays at the terminal.
    let robot = |name: &str, kind: &str, r: u8, host: &str| {
        let plan = if kind == "scripted" { "plan = \"p.toml\"\n" } else { "" };
        format!("[[process]]\nname = \"{name}\"\nkind = \"{kind}\"\nrobot = {r}\n{plan}host = \"{host}\"\n")
    };
    let file = |robots: String| {
        let dir = std::env::temp_dir().join(format!("lsmdp-launch-robot-hosts-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("r{}.toml", robots.len()));
        std::fs::write(&path, format!("{}{world}{robots}", solver("s", None))).unwrap();
        LaunchFile::load(&path).map_err(|e| e.problem)
    };
    let both = file(robot("y", "social", 0, "tcp/b:7448") + &robot("r", "scripted", 1, "tcp/b:7448")).unwrap();
    let hosts = both.robot_hosts();
    assert_eq!(hosts.len(), 1);
    assert_eq!((hosts[0].0.as_str(), hosts[0].1.len()), ("tcp/b:7448", 2));
    let human = file(robot("y", "social", 0, "tcp/b:7448") + &robot("r", "human", 1, "tcp/c:7448")).unwrap_err();
    assert!(
        human.contains("process r: a human robot plays at the launcher's terminal"),
        "{human}"
    );
    let bad = file(robot("y", "social", 0, "b:7448") + &robot("r", "social", 1, "tcp/c:7448")).unwrap_err();
    assert!(bad.contains("process y: host `b:7448`"), "{bad}");
}

/// `lsmdp launch --set`s, parsed as the flag parses them.
fn overrides(texts: &[&str]) -> Vec<Override> {
    texts.iter().map(|t| Override::parse(t).unwrap()).collect()
}

fn example(name: &str) -> std::path::PathBuf {
    examples().into_iter().find(|p| p.ends_with(name)).unwrap()
}

#[test]
fn an_override_that_changes_nothing_gives_the_file_as_loaded() {
    for path in examples() {
        let file = LaunchFile::load(&path).unwrap();
        let same = format!("episode.seed={}", file.episode.seed);
        let with = LaunchFile::load_with(&path, &overrides(&[&same])).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(with, file, "{}", path.display());
    }
}

#[test]
fn overrides_replace_the_files_values_and_a_later_one_wins() {
    let path = example("default.toml");
    let set = overrides(&[
        "episode.ticks=20",
        "episode.layout=tiny",
        "episode.levels=[1, 0]",
        "episode.ticks=7",
        "planner.tol=1e-3",
        "process.red.kind=scripted",
        "process.red.plan=examples/plans/water-to-tree.toml",
        "process.yellow.deadline_ms=5000",
    ]);
    let file = LaunchFile::load_with(&path, &set).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(file.episode.ticks, Some(7));
    assert_eq!(file.episode.layout.as_deref(), Some(Path::new("tiny")));
    assert_eq!(file.episode.levels, Some([1, 0]));
    assert_eq!(file.planner.tol, 1e-3);
    let red = file.processes.iter().find(|p| p.name == "red").unwrap();
    assert_eq!(red.kind, Kind::Scripted);
    // A path typed on the command line is the current folder's, not the file's.
    assert_eq!(
        red.plan.as_deref(),
        Some(Path::new("examples/plans/water-to-tree.toml"))
    );
    assert_eq!(file.robot_deadline_ms(0), 5000);
    // The file's own paths stay anchored at its folder.
    let scripted = LaunchFile::load_with(&example("scripted-red.toml"), &overrides(&["episode.ticks=3"])).unwrap();
    let plan = scripted.processes.iter().find_map(|p| p.plan.clone()).unwrap();
    assert!(
        plan.ends_with("examples/plans/water-to-tree.toml") && plan.exists(),
        "{}",
        plan.display()
    );
}

#[test]
fn bad_overrides_are_refused_naming_the_set() {
    let path = example("default.toml");
    let refused = |texts: &[&str]| LaunchFile::load_with(&path, &overrides(texts)).unwrap_err().to_string();
    let cases: [(&[&str], &str); 8] = [
        (&["episode.tiks=3"], "--set episode.tiks=3: unknown field `tiks`"),
        (&["speed=3"], "--set speed=3: unknown field `speed`"),
        (
            &["episode.ticks=many"],
            "--set episode.ticks=many: invalid type: string \"many\"",
        ),
        (&["episode.ticks=-5"], "--set episode.ticks=-5: "),
        (
            &["episode.ticks=0"],
            "--set episode.ticks=0: episode.ticks must be at least 1",
        ),
        (&["planner.tol=-1"], "--set planner.tol=-1: "),
        (
            &["deadline_ms.x=1"],
            "--set deadline_ms.x=1: `deadline_ms` is a value, not a table",
        ),
        (
            &["process.blue.kind=social"],
            "--set process.blue.kind=social: no one [[process]] is named `blue` (the file's are named solver, world, yellow, red)",
        ),
    ];
    for (texts, expected) in cases {
        let err = refused(texts);
        assert!(err.starts_with(expected), "{texts:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{texts:?}: {err}");
    }
    // The check sees all the overrides: a scripted robot without its plan is
    // refused, and the override that made it so is named, not a later one.
    assert_eq!(
        refused(&["process.red.kind=scripted", "episode.ticks=5"]),
        "--set process.red.kind=scripted: process red: a scripted robot, and only one, has a plan"
    );
    // A later override can mend what an earlier one broke.
    assert!(LaunchFile::load_with(&path, &overrides(&["episode.ticks=0", "episode.ticks=2"])).is_ok());
    for (text, expected) in [
        ("episode.ticks", "write KEY=VALUE"),
        ("episode..ticks=2", "`episode..ticks` is not a key"),
        ("=2", "`` is not a key"),
        ("episode.ticks =2", "`episode.ticks ` is not a key"),
    ] {
        let err = Override::parse(text).unwrap_err().to_string();
        assert!(err.starts_with(expected), "{text}: {err}");
    }
}
