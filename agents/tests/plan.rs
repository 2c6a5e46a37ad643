//! Plan files: what they say, how they resolve, and one line for each mistake.

use agents::Plan;
use agents::plan::Step;
use world::{Action, Goal, Layout};

fn tiny() -> Layout {
    Layout::builtin("tiny").unwrap()
}

fn refused(text: &str) -> String {
    Plan::parse("plan.toml", text, &tiny()).unwrap_err().to_string()
}

#[test]
fn steps_parse_in_order() {
    let text =
        "[[step]]\nactions = [\"up\", \"stay\"]\n\n[[step]]\nwalk_to = [2, 3]\n\n[[step]]\npush = \"log_fire\"\n";
    let plan = Plan::parse("plan.toml", text, &tiny()).unwrap();
    let layout = tiny();
    let steps: Vec<&Step> = plan.steps().collect();
    assert_eq!(
        steps,
        [
            &Step::Actions(vec![Action::Up, Action::Stay]),
            &Step::WalkTo(layout.cell(2, 3).unwrap()),
            &Step::Push(Goal::LogFire),
        ]
    );
}

#[test]
fn plans_resolve_by_the_worlds_shortest_paths() {
    // Tiny world: yellow [0,0], red [3,3], water [1,2], log [2,2]; tree [1,0].
    let layout = tiny();
    let start = layout.state(3994);
    let plan = Plan::parse("p", "[[step]]\npush = \"water_tree\"\n", &layout).unwrap();
    let actions = plan.resolve(&layout, &start, 1).unwrap();
    assert_eq!(actions, [Action::Left, Action::Left, Action::Up]);
    // Walks go around objects: red to [1, 3] passes below the log.
    let plan = Plan::parse("p", "[[step]]\nwalk_to = [1, 3]\n", &layout).unwrap();
    let walk = plan.resolve(&layout, &start, 1).unwrap();
    assert_eq!(walk, [Action::Left, Action::Left]);
    // Steps follow on from where the last one left the world.
    let text = "[[step]]\nactions = [\"up\"]\n[[step]]\nwalk_to = [3, 3]\n";
    let plan = Plan::parse("p", text, &layout).unwrap();
    assert_eq!(plan.resolve(&layout, &start, 1).unwrap(), [Action::Up, Action::Down]);
}

#[test]
fn bad_plans_get_one_line_naming_the_line() {
    assert_eq!(
        refused("[[step]]\nactions = [\"up\"]\n\n[[step]]\nactions = [\"jump\"]\n"),
        "plan.toml:5: unknown action `jump` (stay, up, down, left, right)"
    );
    assert_eq!(
        refused("[[step]]\nwalk_to = [7, 1]\n"),
        "plan.toml:2: cell [7, 1] is off the 4x4 grid"
    );
    assert_eq!(
        refused("[[step]]\nwalk_to = [1, 0]\n"),
        "plan.toml:2: cell [1, 0] is the tree"
    );
    assert_eq!(
        refused("[[step]]\npush = \"log_sow\"\n"),
        "plan.toml:2: unknown goal `log_sow` (expected water_tree, log_fire or log_saw)"
    );
    assert!(
        refused("[[step]]\nfly = 3\n").starts_with("plan.toml:2: unknown field `fly`"),
        "{}",
        refused("[[step]]\nfly = 3\n")
    );
    assert_eq!(
        refused("[[step]]\npush = \"log_saw\"\nwalk_to = [0, 1]\n"),
        "plan.toml:1: a step has exactly one of `actions`, `walk_to` or `push`"
    );
    assert_eq!(
        refused("[[step]]\nwalk_to = [1]\n"),
        "plan.toml:2: `walk_to` is [x, y], two integers"
    );
    // A walk into a walled-off cell is refused when resolved, naming its step.
    let layout = tiny();
    let text = "[[step]]\nactions = [\"up\"]\n[[step]]\nwalk_to = [0, 0]\n";
    let plan = Plan::parse("plan.toml", text, &layout).unwrap();
    let e = plan.resolve(&layout, &layout.state(3994), 1).unwrap_err().to_string();
    assert_eq!(
        e,
        "plan.toml:3: cell [0, 0] cannot be reached from [3, 2] without pushing"
    );
}
