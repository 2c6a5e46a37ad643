//! `agents::Plan::parse` against the tiny and small layouts, and the
//! resolution of an accepted plan: every `walk_to` is a free cell of the grid,
//! and a resolved plan holds at least its explicit actions.

#![no_main]

use std::sync::LazyLock;

use agents::Plan;
use agents::plan::Step;
use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::{check_error, text};
use world::Layout;

static LAYOUTS: LazyLock<[Layout; 2]> =
    LazyLock::new(|| [Layout::builtin("tiny").unwrap(), Layout::builtin("small").unwrap()]);

fuzz_target!(|data: &[u8]| {
    let Some(text) = text(data) else { return };
    for layout in LAYOUTS.iter() {
        let plan = match Plan::parse("plan.toml", text, layout) {
            Ok(plan) => plan,
            Err(e) => {
                check_error(&e, "plan.toml", text);
                continue;
            }
        };
        let mut explicit = 0;
        for step in plan.steps() {
            match step {
                Step::WalkTo(cell) => {
                    assert!(cell.index() < layout.cells() && layout.landmark_at(*cell).is_none())
                }
                Step::Actions(list) => explicit += list.len(),
                Step::Push(_) => {}
            }
        }
        for me in 0..2 {
            match plan.resolve(layout, &layout.start(), me) {
                Ok(actions) => assert!(actions.len() >= explicit),
                Err(e) => check_error(&e, "plan.toml", text),
            }
        }
    }
});
