//! Drawing worlds in the terminal.

use std::fmt::Write;

use world::entity::{ROBOT_LETTERS, ROBOT_NAMES, STATE_ENTITY_NAMES};
use world::{Cell, Layout, Object, State};

/// One character per entity: landmarks in capitals, objects in lower case,
/// robots by their colour.
fn symbol(layout: &Layout, state: &State, cell: Cell) -> char {
    if let Some(l) = layout.landmark_at(cell) {
        return l.letter();
    }
    match state.entities().iter().position(|&c| c == cell) {
        Some(r @ (0 | 1)) => ROBOT_LETTERS[r],
        Some(o @ (2 | 3)) => Object::ALL[o - 2].letter(),
        _ => '.',
    }
}

/// The head of a tick's progress line, shared by `play` and `run`:
/// `tick   3  yellow up     red left (no answer: stays)`.
pub fn tick_head(tick: u32, actions: [u8; 2], defaulted: [bool; 2]) -> String {
    let mut line = format!("tick {tick:>3}");
    for ((name, &a), &d) in ROBOT_NAMES.iter().zip(&actions).zip(&defaulted) {
        let action = world::Action::from_index(a).map_or("?", |a| a.name());
        let default = if d { " (no answer: stays)" } else { "" };
        let _ = write!(line, "  {name} {action:<5}{default}");
    }
    line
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

/// The one line that closes `lsmdp play` and `lsmdp run`: the ticks, why the
/// episode ended, the goals achieved and by whom, the solves and the cache's
/// share of them, the wall time and where the record is.
pub fn episode_summary(
    end: &world::EndWatch,
    scenario: &world::Scenario,
    solves: world::record::Solves,
    seconds: f64,
    record: &std::path::Path,
) -> String {
    format!(
        "done: {}; solves {} ({} cached); {seconds:.1} s; record in {}\n",
        end.describe(scenario),
        solves.asked,
        solves.cached,
        record.display()
    )
}
