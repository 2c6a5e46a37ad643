//! The stimuli: the paper's scenarios with their ids and truth, and the
//! training scenarios of the LSTM, which are none of them.

use recognition::protocol::{Robot, type_index};
use recognition::stimuli::{Truth, load_scenarios, training_scenarios};

const PAPER: &str = include_str!("../../scenarios/paper-180.csv");

#[test]
fn scored_slots_per_type_and_goal_are_those_of_recognition_md() {
    let all = load_scenarios(PAPER, "paper-180.csv").unwrap();
    assert_eq!(all.len(), 180);
    assert_eq!(all[76].id, 77);
    // §2's table: per type (T, F, S), both targets at one video level.
    let mut counts = [[0usize; 3]; 5];
    for s in &all {
        for target in Robot::BOTH {
            for slot in Truth::of(&s.scenario, target).slots {
                if let Some(t) = type_index(slot.kind) {
                    counts[t][slot.on.index()] += 1;
                }
            }
        }
    }
    // Goal::ALL is water_tree (T), log_fire (F), log_saw (S).
    assert_eq!(
        counts,
        [[40, 30, 26], [37, 21, 38], [43, 27, 26], [32, 34, 30], [39, 32, 25]]
    );
    let s77 = Truth::of(&all[76].scenario, Robot::Red);
    assert_eq!(
        serde_json::to_string(&s77).unwrap(),
        r#"{"goals":["log_fire","water_tree"],"slots":[{"type":"cooperation","on":"water_tree"},{"type":"exchange","on":"log_saw"}]}"#
    );
}

#[test]
fn training_scenarios_are_none_of_the_test_scenarios() {
    let all = load_scenarios(PAPER, "paper-180.csv").unwrap();
    let train = training_scenarios(200, 7, &all);
    assert_eq!(train.len(), 200);
    let shape = |s: &world::Scenario| {
        s.robots.clone().map(|mut r| {
            r.goals.sort();
            r.social.sort();
            (r.goals, r.social)
        })
    };
    for t in &train {
        for s in &all {
            assert_ne!(
                shape(&t.scenario),
                shape(&s.scenario),
                "training scenario {} is paper scenario {}",
                t.id,
                s.id
            );
        }
    }
    assert_eq!(training_scenarios(20, 7, &all), train[..20].to_vec(), "seeded");
}

#[test]
fn a_csv_with_a_repeated_id_is_refused() {
    let mut lines: Vec<&str> = PAPER.lines().take(3).collect();
    let second = lines[2].replacen("2,", "1,", 1);
    lines[2] = &second;
    let err = load_scenarios(&lines.join("\n"), "x.csv").unwrap_err().to_string();
    assert!(err.contains("x.csv:3") && err.contains("twice"), "{err}");
}
