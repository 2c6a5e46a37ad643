//! `world::scenario::parse_paper_csv`: every row accepted is a scenario of
//! the paper's shape (one social term for yellow, two for red, one or two
//! distinct goals each, the default levels and horizon).

#![no_main]

use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::text;
use world::scenario::{DEFAULT_HORIZON, DEFAULT_LEVELS, parse_paper_csv};

fuzz_target!(|data: &[u8]| {
    let Some(text) = text(data) else { return };
    let scenarios = match parse_paper_csv(text, "paper.csv") {
        Ok(s) => s,
        Err(e) => {
            // csv counts its own lines (quoted fields may span several): the
            // line is not checked against the text here, only the origin.
            assert_eq!(e.origin, "paper.csv");
            let _ = e.to_string();
            return;
        }
    };
    for s in &scenarios {
        assert_eq!(s.horizon, DEFAULT_HORIZON);
        assert!(s.layout.is_none());
        assert_eq!([s.robots[0].social.len(), s.robots[1].social.len()], [1, 2]);
        for (r, robot) in s.robots.iter().enumerate() {
            assert!((1..=2).contains(&robot.goals.len()));
            assert!(robot.goals.first() != robot.goals.get(1));
            assert_eq!(robot.level, DEFAULT_LEVELS[r]);
        }
    }
});
