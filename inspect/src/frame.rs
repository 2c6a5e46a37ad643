//! One picture of an episode: the grid with its landmarks, objects and
//! robots, the tick and joint action above it (a clash marked), and each
//! social robot's belief about the other below it — goal probabilities as
//! bars, and per grounding goal the interaction distribution as a stacked
//! bar. Frame 0 is the start; frame k the state after tick k − 1.

use world::entity::ROBOT_NAMES;
use world::record::{Belief, Tick};
use world::{Action, Goal, InteractionKind, Landmark, Layout};

use crate::canvas::{Canvas, Ink};
use crate::font;
use crate::recording::Recording;

/// Pixels per cell, before `--scale`.
pub const CELL: usize = 20;
/// Space around everything.
const MARGIN: usize = 4;
/// One line of text and the gap under it.
const LINE: usize = font::HEIGHT + 3;
/// Width of a belief bar at probability 1.
const BAR: usize = 50;
/// Width of one robot's belief column.
const COLUMN: usize = 96;
/// Where the grid's top edge is.
const GRID_TOP: usize = MARGIN + 2 * LINE;

/// Each robot's ink.
pub const ROBOT_INK: [Ink; 2] = [Ink::Yellow, Ink::Red];

/// Each interaction type's ink, in [`InteractionKind::ALL`] order.
const KIND_INK: [Ink; 6] = [
    Ink::KindNone,
    Ink::KindCooperation,
    Ink::KindConflict,
    Ink::KindCompetition,
    Ink::KindCoercion,
    Ink::KindExchange,
];

/// The frame size (before scaling) for `layout`.
pub fn size(layout: &Layout) -> (usize, usize) {
    let grid = grid_size(layout);
    let width = grid.0.max(2 * COLUMN) + 2 * MARGIN;
    let panel = LINE * 9 + 4;
    (width, GRID_TOP + grid.1 + 6 + panel + MARGIN)
}

fn grid_size(layout: &Layout) -> (usize, usize) {
    (usize::from(layout.width()) * CELL, usize::from(layout.height()) * CELL)
}

/// The pixel at the centre of the cell `(x, y)` of a frame of `layout`
/// drawn at `scale` (where a robot on that cell shows its colour).
pub fn cell_centre(layout: &Layout, x: u8, y: u8, scale: usize) -> (usize, usize) {
    let left = grid_left(layout);
    (
        (left + usize::from(x) * CELL + CELL / 2) * scale,
        (GRID_TOP + usize::from(y) * CELL + CELL / 2) * scale,
    )
}

fn grid_left(layout: &Layout) -> usize {
    (size(layout).0 - grid_size(layout).0) / 2
}

/// Frame `k` of `recording` (0 ..= its ticks), unscaled.
pub fn draw(recording: &Recording, k: usize) -> Canvas {
    let layout = &recording.layout;
    let (width, height) = size(layout);
    let mut canvas = Canvas::new(width, height);
    let tick = k.checked_sub(1).map(|t| &recording.ticks[t]);
    let state = tick.map_or(recording.ticks.first().map(|t| t.state), |t| Some(t.next_state));
    caption(&mut canvas, recording, k, tick);
    grid(&mut canvas, layout, state, tick.is_some_and(|t| t.clash));
    let top = GRID_TOP + grid_size(layout).1 + 6;
    for r in 0..2 {
        let x = MARGIN + r * (COLUMN + (width - 2 * MARGIN - 2 * COLUMN));
        let belief = tick.and_then(|t| t.beliefs[r].as_ref());
        belief_column(&mut canvas, x, top, r, recording.header.levels[r], belief);
    }
    legend(&mut canvas, MARGIN, top + 8 * LINE + 2);
    canvas
}

/// Two lines: the scenario and tick, then the joint action and solves.
fn caption(canvas: &mut Canvas, recording: &Recording, k: usize, tick: Option<&Tick>) {
    let header = &recording.header;
    let title = format!("{}  FRAME {k}/{}", header.scenario, header.ticks);
    canvas.text(MARGIN, MARGIN, &title, Ink::Text);
    let Some(t) = tick else {
        canvas.text(MARGIN, MARGIN + LINE, "START", Ink::Text);
        return;
    };
    let head = format!("TICK {}:", t.tick);
    canvas.text(MARGIN, MARGIN + LINE, &head, Ink::Text);
    let mut x = MARGIN + font::text_width(&head) + font::ADVANCE;
    for ((ink, &a), &defaulted) in ROBOT_INK.iter().zip(&t.actions).zip(&t.defaulted) {
        canvas.fill(x, MARGIN + LINE, font::WIDTH, font::HEIGHT, *ink);
        x += font::ADVANCE;
        let action = Action::from_index(a).map_or("?", Action::name);
        let text = format!("{action}{} ", if defaulted { "*" } else { "" });
        canvas.text(x, MARGIN + LINE, &text, Ink::Text);
        x += font::text_width(&text) + font::ADVANCE;
    }
    if t.clash {
        canvas.text(x, MARGIN + LINE, "CLASH", Ink::Clash);
        x += font::text_width("CLASH ") + font::ADVANCE;
    }
    let solves = format!("SOLVES {}+{}", t.solves[0].asked, t.solves[1].asked);
    canvas.text(x, MARGIN + LINE, &solves, Ink::Text);
}

/// The grid, landmarks, objects and robots of `state` (`x0,y0,…`).
fn grid(canvas: &mut Canvas, layout: &Layout, state: Option<[u8; 8]>, clash: bool) {
    let left = grid_left(layout);
    let origin = |x: u8, y: u8| (left + usize::from(x) * CELL, GRID_TOP + usize::from(y) * CELL);
    for y in 0..layout.height() {
        for x in 0..layout.width() {
            let (px, py) = origin(x, y);
            canvas.outline(px, py, CELL + 1, CELL + 1, Ink::Grid);
            let cell = layout.cell(x.into(), y.into()).expect("on the grid");
            if let Some(l) = layout.landmark_at(cell) {
                landmark(canvas, px, py, l);
            }
        }
    }
    let Some(s) = state else { return };
    let at = |i: usize| origin(s[2 * i], s[2 * i + 1]);
    let (wx, wy) = at(2);
    canvas.disc(wx + CELL / 2, wy + CELL / 2, 5, Ink::Water);
    canvas.fill(wx + CELL / 2 - 1, wy + 3, 3, 3, Ink::Water);
    let (lx, ly) = at(3);
    canvas.fill(lx + 4, ly + CELL / 2 - 3, CELL - 8, 7, Ink::Log);
    for (r, ink) in ROBOT_INK.iter().enumerate() {
        let (x, y) = at(r);
        if clash {
            canvas.outline(x + 1, y + 1, CELL - 1, CELL - 1, Ink::Clash);
        }
        canvas.disc(x + CELL / 2, y + CELL / 2, 7, *ink);
    }
}

fn landmark(canvas: &mut Canvas, px: usize, py: usize, l: Landmark) {
    let ink = match l {
        Landmark::Tree => Ink::Tree,
        Landmark::Saw => Ink::Saw,
        Landmark::Fire => Ink::Fire,
    };
    canvas.fill(px + 2, py + 2, CELL - 3, CELL - 3, ink);
    let letter = l.letter().to_string();
    canvas.text(px + CELL / 2 - 1, py + CELL / 2 - 2, &letter, Ink::Paper);
}

/// The goals' initials, `water_tree` → `WT`.
fn goal_initials(goal: Goal) -> String {
    goal.name().split('_').filter_map(|w| w.chars().next()).collect()
}

/// One robot's belief about the other: a title, a bar per goal, a stacked
/// bar of interactions per goal.
fn belief_column(canvas: &mut Canvas, x: usize, y: usize, r: usize, level: u8, belief: Option<&Belief>) {
    canvas.fill(x, y, font::WIDTH, font::HEIGHT, ROBOT_INK[r]);
    let title = match belief {
        Some(b) => format!("ON {} ({} HELD)", ROBOT_NAMES[1 - r], b.held),
        None if level == 0 => "LEVEL 0: NO BELIEF".to_string(),
        None => format!("ON {}: NONE YET", ROBOT_NAMES[1 - r]),
    };
    canvas.text(x + font::ADVANCE, y, &title, Ink::Text);
    let Some(b) = belief else { return };
    let bar_x = x + 3 * font::ADVANCE;
    for (i, g) in Goal::ALL.iter().enumerate() {
        let row = y + LINE * (i + 1);
        let p = b.goals.get(g.name()).copied().unwrap_or(0.0);
        canvas.text(x, row, &goal_initials(*g), Ink::Text);
        canvas.fill(bar_x, row, BAR, font::HEIGHT, Ink::Track);
        canvas.fill(bar_x, row, filled(p, BAR), font::HEIGHT, ROBOT_INK[r]);
        canvas.text(bar_x + BAR + 3, row, &format!("{p:.2}"), Ink::Text);
    }
    canvas.text(x, y + LINE * 4, "INTERACTION ON", Ink::Text);
    for (i, g) in Goal::ALL.iter().enumerate() {
        let row = y + LINE * (i + 5);
        canvas.text(x, row, &goal_initials(*g), Ink::Text);
        canvas.fill(bar_x, row, BAR, font::HEIGHT, Ink::Track);
        let Some(dist) = b.interactions.get(g.name()) else {
            continue;
        };
        let mut at = 0.0;
        for (kind, ink) in InteractionKind::ALL.iter().zip(KIND_INK) {
            let p = dist.get(kind.name()).copied().unwrap_or(0.0);
            let (from, to) = (filled(at, BAR), filled(at + p, BAR));
            canvas.fill(bar_x + from, row, to.saturating_sub(from), font::HEIGHT, ink);
            at += p;
        }
    }
}

/// Pixels of a bar `width` long at probability `p`.
fn filled(p: f64, width: usize) -> usize {
    ((p.clamp(0.0, 1.0) * width as f64).round() as usize).min(width)
}

/// The interaction colours, named.
fn legend(canvas: &mut Canvas, x: usize, y: usize) {
    let mut at = x;
    for (kind, ink) in InteractionKind::ALL.iter().zip(KIND_INK) {
        canvas.fill(at, y, font::WIDTH, font::HEIGHT, ink);
        let name: String = kind.name().chars().take(4).collect();
        canvas.text(at + font::ADVANCE, y, &name, Ink::Text);
        at += font::ADVANCE + font::text_width(&name) + 2 * font::ADVANCE;
    }
}
