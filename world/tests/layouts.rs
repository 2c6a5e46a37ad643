//! Layout files: the shipped worlds, and one clear error per kind of bad file.

use std::path::Path;

use world::{DistanceTables, Goal, Layout};

#[test]
fn shipped_layouts_load_from_their_files() {
    for (name, size) in [("paper", 10), ("medium", 7), ("small", 5), ("tiny", 4)] {
        let path = format!("{}/../scenarios/layouts/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let l = Layout::load(std::path::Path::new(&path)).unwrap();
        assert_eq!((l.width(), l.height()), (size, size));
        assert_eq!(Some(l), Layout::builtin(name));
    }
}

#[test]
fn paper_layout_is_design_md() {
    let l = Layout::builtin("paper").unwrap();
    let xy = |c| {
        let (x, y) = l.xy(c);
        [x, y]
    };
    assert_eq!(l.landmark(world::Landmark::Tree), l.cell(5, 1).unwrap());
    assert_eq!(l.landmark(world::Landmark::Saw), l.cell(1, 2).unwrap());
    assert_eq!(l.landmark(world::Landmark::Fire), l.cell(8, 2).unwrap());
    assert_eq!(l.state_xy(&l.start()), [[1, 8], [8, 8], [2, 5], [7, 5]]);
    assert_eq!(xy(l.start().robots[0]), [1, 8]);
    assert_eq!(l.num_states(), 100_000_000);
}

#[test]
fn every_goal_is_reachable_from_every_shipped_start() {
    for name in ["paper", "medium", "small", "tiny"] {
        let l = Layout::builtin(name).unwrap();
        let d = DistanceTables::new(&l);
        let s = l.start();
        for g in Goal::ALL {
            for k in 0..2 {
                let dist = d.distance(g, s.robots[k], s.objects[g.object().index()]);
                assert!(matches!(dist, Some(x) if x > 0), "{name}: {g} for robot {k}: {dist:?}");
            }
        }
    }
}

const GOOD: &str = "width = 5
height = 5
[landmarks]
tree = [2, 0]
saw = [0, 1]
fire = [4, 1]
[objects]
water = [1, 2]
log = [3, 2]
[robots]
yellow = [0, 4]
red = [4, 4]
";

/// The error for `GOOD` with `from` replaced by `to`.
fn error_for(from: &str, to: &str) -> String {
    let text = GOOD.replace(from, to);
    assert_ne!(text, GOOD, "`{from}` is not in the layout");
    let err = Layout::from_toml(&text, "bad.toml").unwrap_err().to_string();
    assert!(!err.contains('\n'), "not one line: {err}");
    assert!(err.starts_with("bad.toml:"), "does not name the file: {err}");
    err
}

#[test]
fn good_layout_parses() {
    assert!(Layout::from_toml(GOOD, "good.toml").is_ok());
}

#[test]
fn entity_off_the_grid() {
    assert_eq!(
        error_for("tree = [2, 0]", "tree = [2, 5]"),
        "bad.toml:4: landmarks.tree [2, 5] is off the 5x5 grid"
    );
    assert_eq!(
        error_for("red = [4, 4]", "red = [-1, 4]"),
        "bad.toml:12: robots.red [-1, 4] is off the 5x5 grid"
    );
}

#[test]
fn two_entities_in_one_cell() {
    assert_eq!(
        error_for("log = [3, 2]", "log = [2, 0]"),
        "bad.toml:9: objects.log [2, 0] is in the same cell as landmarks.tree"
    );
}

#[test]
fn missing_entity() {
    let err = error_for("saw = [0, 1]\n", "");
    assert!(err.contains("missing field `saw`"), "{err}");
}

#[test]
fn unknown_entity() {
    let err = error_for("log = [3, 2]", "log = [3, 2]\nrock = [3, 3]");
    assert!(
        err.starts_with("bad.toml:10:") && err.contains("unknown field `rock`"),
        "{err}"
    );
}

#[test]
fn unknown_top_level_key() {
    let err = error_for("height = 5", "height = 5\ndepth = 3");
    assert!(err.contains("unknown field `depth`"), "{err}");
}

#[test]
fn malformed_toml_and_cells() {
    // An unclosed array is noticed on the next line.
    let err = error_for("water = [1, 2]", "water = [1, 2");
    assert!(err.starts_with("bad.toml:9:") && err.contains("expected `,`"), "{err}");
    let err = error_for("water = [1, 2]", "water = [1, 2, 3]");
    assert_eq!(err, "bad.toml:8: objects.water must be [x, y], got 3 numbers");
    let err = error_for("water = [1, 2]", "water = \"left\"");
    assert!(err.starts_with("bad.toml:8:"), "{err}");
}

#[test]
fn grid_too_small_or_too_large() {
    assert!(error_for("width = 5", "width = 1").contains("width and height must be at least 2"));
    assert!(error_for("width = 5\nheight = 5", "width = 16\nheight = 16").contains("at most 255"));
}

#[test]
fn missing_file_names_it() {
    let err = Layout::load(std::path::Path::new("no/such/layout.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.starts_with("no/such/layout.toml: cannot read:"), "{err}");
}

#[test]
fn a_layout_named_in_a_file_is_the_file_beside_it_or_else_a_built_in_name() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/layouts");
    assert_eq!(Layout::anchored(&dir, Path::new("tiny")), Path::new("tiny"));
    assert_eq!(Layout::anchored(&dir, Path::new("tiny.toml")), dir.join("tiny.toml"));
    assert_eq!(Layout::anchored(&dir, Path::new("nowhere")), dir.join("nowhere"));
    assert!(Layout::load(&Layout::anchored(&dir, Path::new("tiny"))).is_ok());
}

#[test]
fn fingerprints_tell_layouts_apart_but_not_their_start() {
    let names = ["paper", "medium", "small", "tiny"];
    let prints: Vec<u64> = names
        .iter()
        .map(|n| Layout::builtin(n).unwrap().fingerprint())
        .collect();
    for i in 0..prints.len() {
        for j in i + 1..prints.len() {
            assert_ne!(prints[i], prints[j], "{} and {}", names[i], names[j]);
        }
    }
    let tiny = include_str!("../../scenarios/layouts/tiny.toml");
    let moved_start = tiny.replace("yellow = [0, 0]", "yellow = [0, 1]");
    let moved_tree = tiny.replace("tree = [1, 0]", "tree = [2, 0]");
    let print = |text: &str| Layout::from_toml(text, "t.toml").unwrap().fingerprint();
    assert_eq!(
        print(&moved_start),
        prints[3],
        "the start is not part of a solver's tables"
    );
    assert_ne!(print(&moved_tree), prints[3]);
}

#[test]
fn a_layout_goes_through_its_entity_cells_and_back_and_a_bad_one_does_not() {
    for name in ["paper", "medium", "small", "tiny"] {
        let layout = Layout::builtin(name).unwrap();
        let back = Layout::from_entity_cells(layout.width(), layout.height(), layout.entity_cells());
        assert_eq!(back.as_ref(), Some(&layout), "{name}");
    }
    let tiny = Layout::builtin("tiny").unwrap().entity_cells();
    let mut twice = tiny;
    twice[6] = twice[5];
    let mut off = tiny;
    off[0] = 16;
    for (w, h, cells, why) in [
        (4, 4, twice, "two in one cell"),
        (4, 4, off, "off the grid"),
        (1, 16, tiny, "1 wide"),
        (16, 16, tiny, "256 cells"),
    ] {
        assert_eq!(Layout::from_entity_cells(w, h, cells), None, "{why}");
    }
}
