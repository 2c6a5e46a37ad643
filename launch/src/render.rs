//! Drawing worlds in the terminal.

use std::fmt::Write;

use world::entity::STATE_ENTITY_NAMES;
use world::{Cell, Landmark, Layout, State};

/// One character per entity: landmarks in capitals, objects in lower case,
/// robots by their colour.
fn symbol(layout: &Layout, state: &State, cell: Cell) -> char {
    if let Some(l) = layout.landmark_at(cell) {
        return match l {
            Landmark::Tree => 'T',
            Landmark::Saw => 'S',
            Landmark::Fire => 'F',
        };
    }
    match state.entities().iter().position(|&c| c == cell) {
        Some(0) => 'Y',
        Some(1) => 'R',
        Some(2) => 'w',
        Some(3) => 'l',
        _ => '.',
    }
}

/// The grid with column numbers on top, row numbers on the left, and a legend.
pub fn grid(layout: &Layout, state: &State) -> String {
    let mut out = String::from("    ");
    for x in 0..layout.width() {
        let _ = write!(out, "{x:>2}");
    }
    out.push('\n');
    for y in 0..layout.height() {
        let _ = write!(out, "{y:>3} ");
        for x in 0..layout.width() {
            let cell = layout.cell(x.into(), y.into()).expect("on the grid");
            let _ = write!(out, " {}", symbol(layout, state, cell));
        }
        out.push('\n');
    }
    out.push_str("\nT tree  S saw  F fire  w water can  l log  Y yellow (robot 0)  R red (robot 1)\n");
    let _ = writeln!(
        out,
        "{}x{} grid, state {} (index {})",
        layout.width(),
        layout.height(),
        coordinates(layout, state),
        layout.index(state)
    );
    out
}

/// `yellow [x, y], red [x, y], water [x, y], log [x, y]`.
pub fn coordinates(layout: &Layout, state: &State) -> String {
    let xy = layout.state_xy(state);
    let parts: Vec<String> = (0..4)
        .map(|i| format!("{} [{}, {}]", STATE_ENTITY_NAMES[i], xy[i][0], xy[i][1]))
        .collect();
    parts.join(", ")
}
