//! Launch files: every shipped example loads and its plans resolve, and each
//! rule about robot kinds is enforced with one line.

use std::path::Path;

use agents::Plan;
use runtime::launch_file::{HUMAN_DEADLINE_MS, Kind, LaunchFile};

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
