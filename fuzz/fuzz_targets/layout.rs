//! `world::Layout::from_toml`: a layout accepted is a grid whose start state
//! is valid and whose neighbour table stays on the grid, off the landmarks.

#![no_main]

use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::{check_error, text};
use world::layout::MAX_CELLS;
use world::{Action, Cell, Layout};

fuzz_target!(|data: &[u8]| {
    let Some(text) = text(data) else { return };
    let layout = match Layout::from_toml(text, "layout.toml") {
        Ok(layout) => layout,
        Err(e) => return check_error(&e, "layout.toml", text),
    };
    let cells = layout.cells();
    assert!(layout.width() >= 2 && layout.height() >= 2 && cells <= MAX_CELLS);
    let start = layout.start();
    assert!(
        layout.is_valid(&start),
        "the start state of an accepted layout is invalid"
    );
    assert!(layout.index(&start) < layout.num_states());
    let flat = layout.state_flat(&start);
    let xy = flat.map(i64::from);
    let again = layout.state_from_xy([[xy[0], xy[1]], [xy[2], xy[3]], [xy[4], xy[5]], [xy[6], xy[7]]]);
    assert_eq!(
        again,
        Ok(start),
        "the start state does not round-trip through its coordinates"
    );
    for c in 0..cells {
        let cell = Cell(c as u8);
        for a in Action::ALL {
            if let Some(n) = layout.neighbour(cell, a) {
                assert!(n.index() < cells && layout.landmark_at(n).is_none());
                assert!(a == Action::Stay || layout.adjacent(cell, n));
            }
        }
    }
});
