//! Every file parser against mangled versions of a valid file (bytes
//! replaced, inserted and deleted at random): an answer or an error, never a
//! panic.

use std::path::Path;

use agents::Plan;
use proptest::prelude::*;
use proptest::sample::Index;
use runtime::launch_file::LaunchFile;
use world::Layout;
use world::record::{WholeRecord, comparable};
use world::scenario::{Scenario, parse_paper_csv};

const LAYOUT: &str = include_str!("../../scenarios/layouts/small.toml");
const SCENARIO: &str = include_str!("../../scenarios/examples/help-at-the-fire.toml");
const LAUNCH: &str = include_str!("../../examples/default.toml");
const RECORD: &str = include_str!("data/tiny-record.jsonl");
const PLAN: &str =
    "[[step]]\nactions = [\"up\", \"stay\"]\n\n[[step]]\nwalk_to = [2, 3]\n\n[[step]]\npush = \"log_fire\"\n";

/// The first lines of the paper's scenario table.
fn paper_csv() -> String {
    include_str!("../../scenarios/paper-180.csv")
        .lines()
        .take(6)
        .collect::<Vec<_>>()
        .join("\n")
}

/// `base` with up to eight random byte edits.
fn mangled(base: String) -> impl Strategy<Value = String> {
    proptest::collection::vec((any::<Index>(), 0u8..3, any::<u8>()), 0..8).prop_map(move |edits| {
        let mut bytes = base.clone().into_bytes();
        for (at, op, byte) in edits {
            match op {
                0 if !bytes.is_empty() => {
                    let k = at.index(bytes.len());
                    bytes[k] = byte;
                }
                1 => bytes.insert(at.index(bytes.len() + 1), byte),
                _ if !bytes.is_empty() => {
                    bytes.remove(at.index(bytes.len()));
                }
                _ => {}
            }
        }
        String::from_utf8_lossy(&bytes).into_owned()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn layouts(text in mangled(LAYOUT.into())) {
        let _ = Layout::from_toml(&text, "layout.toml");
    }

    #[test]
    fn scenarios(text in mangled(SCENARIO.into())) {
        let _ = Scenario::from_toml(&text, "scenario.toml", Path::new("scenarios/examples"));
    }

    #[test]
    fn plans(text in mangled(PLAN.into())) {
        let _ = Plan::parse("plan.toml", &text, &Layout::builtin("tiny").unwrap());
    }

    #[test]
    fn paper_tables(text in mangled(paper_csv())) {
        let _ = parse_paper_csv(&text, "paper.csv");
    }

    #[test]
    fn records(text in mangled(RECORD.into())) {
        let _ = WholeRecord::parse(&text, "record.jsonl");
        let _ = comparable(&text);
    }

    #[test]
    fn launch_files(text in mangled(LAUNCH.into())) {
        let path = std::env::temp_dir().join(format!("lsmdp-mangled-{}.toml", std::process::id()));
        std::fs::write(&path, &text).unwrap();
        if let Ok(file) = LaunchFile::load(&path) {
            let _ = file.check();
        }
    }
}
