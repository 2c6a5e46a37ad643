//! `world::scenario::Scenario::from_toml`: a scenario accepted has one or two
//! distinct goals per robot, levels in range and a positive horizon.

#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::{check_error, text};
use world::scenario::{MAX_LEVEL, Scenario};

fuzz_target!(|data: &[u8]| {
    let Some(text) = text(data) else { return };
    let dir = Path::new("scenarios/examples");
    let scenario = match Scenario::from_toml(text, "scenario.toml", dir) {
        Ok(s) => s,
        Err(e) => return check_error(&e, "scenario.toml", text),
    };
    assert!(scenario.horizon >= 1);
    for robot in &scenario.robots {
        assert!((1..=2).contains(&robot.goals.len()));
        assert!(robot.goals.first() != robot.goals.get(1), "a goal twice");
        assert!(robot.level <= MAX_LEVEL);
    }
    if let Some(layout) = &scenario.layout {
        assert!(
            layout.is_absolute() || layout.starts_with(dir),
            "a layout path not anchored at the file"
        );
    }
});
