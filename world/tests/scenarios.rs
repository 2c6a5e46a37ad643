//! The paper's 180 scenarios and the project's scenario files.

use std::path::Path;

use world::scenario::{DEFAULT_HORIZON, paper_scenario, paper_scenarios};
use world::{Goal, GroundedInteraction, InteractionKind, Scenario};

#[test]
fn all_180_paper_scenarios_load() {
    let all = paper_scenarios();
    assert_eq!(all.len(), 180);
    for s in &all {
        assert_eq!(s.robots[0].social.len(), 1, "{}", s.name);
        assert_eq!(s.robots[1].social.len(), 2, "{}", s.name);
        assert_eq!([s.robots[0].level, s.robots[1].level], [2, 1]);
    }
    // Yellow's 5 types x red's 6 x 6 slots.
    let mut combos: Vec<_> = all
        .iter()
        .map(|s| {
            (
                s.robots[0].social[0].kind,
                s.robots[1].social[0].kind,
                s.robots[1].social[1].kind,
            )
        })
        .collect();
    combos.sort();
    combos.dedup();
    assert_eq!(combos.len(), 180);
}

#[test]
fn scenario_77_as_published() {
    let s = paper_scenario(77).unwrap();
    assert_eq!(s.name, "paper scenario 77");
    assert_eq!(s.robots[0].goals, vec![Goal::WaterTree, Goal::LogSaw]);
    assert_eq!(
        s.robots[0].social,
        vec![GroundedInteraction {
            kind: InteractionKind::Competition,
            goal: Goal::WaterTree
        }]
    );
    assert_eq!(s.robots[1].goals, vec![Goal::WaterTree, Goal::LogFire]);
    let red: Vec<String> = s.robots[1].social.iter().map(|g| g.to_string()).collect();
    assert_eq!(red, ["cooperation@water_tree", "exchange@log_saw"]);
    assert_eq!(s.horizon, DEFAULT_HORIZON);
}

#[test]
fn repeated_goals_count_once() {
    assert_eq!(paper_scenario(19).unwrap().robots[1].goals, vec![Goal::WaterTree]);
    assert_eq!(paper_scenario(89).unwrap().robots[0].goals, vec![Goal::WaterTree]);
}

#[test]
fn unknown_scenario_numbers() {
    for id in [0, 181, -3] {
        let err = paper_scenario(id).unwrap_err().to_string();
        assert_eq!(
            err,
            format!("unknown scenario {id}: the paper's scenarios are 1 to 180")
        );
    }
}

#[test]
fn bad_csv_row_names_its_line() {
    let header = "id,yellow_social,yellow_social_on,red_social_1,red_social_1_on,red_social_2,red_social_2_on,yellow_goal_1,yellow_goal_2,red_goal_1,red_goal_2\n";
    let good =
        "1,cooperation,log_fire,cooperation,log_saw,cooperation,water_tree,log_saw,water_tree,log_fire,water_tree\n";
    let bad = "2,kindness,log_fire,cooperation,log_saw,cooperation,water_tree,log_saw,water_tree,log_fire,water_tree\n";
    let err = world::scenario::parse_paper_csv(&format!("{header}{good}{bad}"), "x.csv").unwrap_err();
    assert_eq!(err.line, Some(3));
    assert!(
        err.to_string().starts_with("x.csv:3: unknown interaction `kindness`"),
        "{err}"
    );
}

#[test]
fn shipped_example_scenario_loads() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/examples/help-at-the-fire.toml");
    let s = Scenario::load(&path).unwrap();
    assert_eq!(s.robots[0].level, 2);
    assert_eq!(s.robots[1].social[0].to_string(), "competition@water_tree");
    let layout = world::Layout::load(s.layout.as_ref().unwrap()).unwrap();
    assert_eq!(layout.width(), 5);
}

const GOOD: &str = r#"name = "test"
layout = "../layouts/small.toml"
horizon = 12
[yellow]
goals = ["water_tree", "log_saw"]
social = ["cooperation@log_fire"]
level = 2
[red]
goals = ["log_fire"]
social = []
level = 0
"#;

fn error_for(from: &str, to: &str) -> String {
    let text = GOOD.replace(from, to);
    assert_ne!(text, GOOD, "`{from}` is not in the scenario");
    let err = Scenario::from_toml(&text, "s.toml", Path::new(""))
        .unwrap_err()
        .to_string();
    assert!(!err.contains('\n'), "not one line: {err}");
    err
}

#[test]
fn good_scenario_file_parses() {
    let s = Scenario::from_toml(GOOD, "s.toml", Path::new("dir")).unwrap();
    assert_eq!(s.horizon, 12);
    assert_eq!(s.layout.as_deref(), Some(Path::new("dir/../layouts/small.toml")));
    assert_eq!(s.robots[1].goals, vec![Goal::LogFire]);
}

#[test]
fn bad_scenario_files() {
    assert_eq!(
        error_for("\"log_saw\"]", "\"log_sow\"]"),
        "s.toml:5: yellow.goals: unknown goal `log_sow` (expected water_tree, log_fire or log_saw)"
    );
    assert!(
        error_for("cooperation@", "kindness@").starts_with("s.toml:6: yellow.social: unknown interaction `kindness`")
    );
    assert!(error_for("\"cooperation@log_fire\"", "\"cooperation\"").contains("expected TYPE@GOAL"));
    assert_eq!(
        error_for("level = 0", "level = 4"),
        "s.toml:11: red.level 4 is outside 0..3"
    );
    assert!(error_for("horizon = 12", "horizon = 0").starts_with("s.toml:3: horizon 0"));
    assert!(error_for("goals = [\"log_fire\"]", "goals = []").contains("one or two distinct goals, got 0"));
    assert!(error_for("level = 2", "level = 2\nmood = 1").contains("unknown field `mood`"));
    assert!(error_for("[red]", "[blue]").contains("blue"));
}
