//! The human robot's driver: a terminal UI (ratatui) that draws the grid,
//! both robots, the objects, the tick, what you play for (your goals, which
//! of them are achieved, your interactions toward the other robot), the
//! other robot's live belief about you, and a legend of glyphs and keys; it
//! turns keys into actions. Arrow keys or WASD move, space stays, q quits:
//! the robot then stays for the rest of the episode. Ctrl-C interrupts the
//! whole run, as it would without the screen.

use bus_schemas::process::ProcessError;
use std::time::Duration;

use bus_schemas::LAUNCHER_PID;
use bus_schemas::{Bus, Sub, Telemetry, WorldState};
use ratatui::DefaultTerminal;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout as Split};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Wrap};
use world::entity::{ROBOT_LETTERS, ROBOT_NAMES};
use world::{Action, Cell, Goal, InteractionKind, Landmark, Layout, Object, ResolvedEpisode, RobotSpec, State};

use crate::{Driver, Ports, last_actions, state_of};

/// The robots' colours on the screen, by robot.
const ROBOT_COLOURS: [Color; 2] = [Color::Yellow, Color::Red];

/// How objects are drawn, on the grid and in the legend alike.
const OBJECT_STYLE: Style = Style::new().fg(Color::Cyan);

/// How landmarks are drawn, on the grid and in the legend alike.
const LANDMARK_STYLE: Style = Style::new().fg(Color::Green);

/// A person at the keyboard.
pub struct Human {
    terminal: DefaultTerminal,
    layout: Layout,
    me: usize,
    /// What the scenario gives me: my goals and my interactions toward the other.
    spec: RobotSpec,
    /// By goal index: whether the goal has been achieved in a state seen so
    /// far (latched, as the world's end rule counts it).
    achieved: [bool; 3],
    /// The other robot's telemetry: its belief about me.
    other: Sub<Telemetry>,
    belief: Option<Telemetry>,
    /// The latest world state, its tick and horizon.
    shown: Option<(State, u32, u32)>,
    /// The joint action that led to it.
    last: Option<[Action; 2]>,
    /// The tick waiting for my key.
    awaiting: Option<u32>,
    quit: bool,
}

impl Human {
    /// Robot `me` of `episode`, driven from this terminal.
    pub fn new(bus: &Bus, episode: &ResolvedEpisode, me: usize) -> Result<Human, ProcessError> {
        let other = bus.telemetry_subscriber(1 - me)?;
        let terminal =
            ratatui::try_init().map_err(|e| format!("the human robot needs a terminal (stdin and stdout): {e}"))?;
        eprintln!("lsmdp-agent {me}: human robot at the terminal");
        Ok(Human {
            terminal,
            layout: episode.layout.clone(),
            me,
            spec: episode.scenario.robots[me].clone(),
            achieved: [false; 3],
            other,
            belief: None,
            shown: None,
            last: None,
            awaiting: None,
            quit: false,
        })
    }

    /// Plays `action` for the tick waiting, if one is.
    fn answer(&mut self, ports: &Ports, action: Action) -> Result<(), ProcessError> {
        if let Some(tick) = self.awaiting.take() {
            ports.act(tick, action)?;
        }
        Ok(())
    }

    fn draw(&mut self) -> Result<(), ProcessError> {
        let screen = Screen { human: self };
        let (grid_lines, panel_lines, legend_lines) = (screen.grid(), screen.panel(), legend(self.me));
        let legend_height = legend_lines.len() as u16 + 2;
        self.terminal.draw(|frame| {
            let [top, bottom] =
                Split::vertical([Constraint::Fill(1), Constraint::Length(legend_height)]).areas(frame.area());
            let [grid, panel] =
                Split::horizontal([Constraint::Length(grid_width(&self.layout)), Constraint::Fill(1)]).areas(top);
            let wrapped = |lines| Paragraph::new(lines).wrap(Wrap { trim: false });
            frame.render_widget(
                Paragraph::new(grid_lines).block(Block::bordered().title(" lsmdp ")),
                grid,
            );
            frame.render_widget(wrapped(panel_lines).block(Block::bordered()), panel);
            frame.render_widget(wrapped(legend_lines).block(Block::bordered().title(" legend ")), bottom);
        })?;
        Ok(())
    }
}

impl Drop for Human {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

impl Driver for Human {
    fn take(&mut self, msg: &WorldState, latest: bool, ports: &Ports) -> Result<bool, ProcessError> {
        if msg.tick > 0 {
            ports.no_beliefs(msg.tick - 1, Telemetry::HUMAN)?;
            self.last = Some(last_actions(msg));
        }
        let state = state_of(&self.layout, msg)?;
        for &g in &self.spec.goals {
            self.achieved[g.index()] |= g.is_satisfied(&self.layout, &state);
        }
        self.shown = Some((state, msg.tick, msg.horizon));
        self.awaiting = None;
        if msg.done != 0 {
            self.draw()?;
            return Ok(true);
        }
        if latest {
            if self.quit {
                ports.act(msg.tick, Action::Stay)?;
            } else {
                self.awaiting = Some(msg.tick);
            }
        }
        self.draw()?;
        Ok(false)
    }

    fn idle(&mut self, ports: &Ports) -> Result<bool, ProcessError> {
        let mut changed = false;
        while let Some(t) = self.other.receive()? {
            self.belief = (t.has_belief != 0).then_some(*t);
            changed = true;
        }
        while event::poll(Duration::ZERO)? {
            let Event::Key(key) = event::read()? else {
                changed = true; // a resize, say: draw again
                continue;
            };
            if key.kind != KeyEventKind::Press {
                continue;
            }
            let action = match key.code {
                KeyCode::Up | KeyCode::Char('w') => Action::Up,
                KeyCode::Down | KeyCode::Char('s') => Action::Down,
                KeyCode::Left | KeyCode::Char('a') => Action::Left,
                KeyCode::Right | KeyCode::Char('d') => Action::Right,
                KeyCode::Char(' ') => Action::Stay,
                KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => {
                    // The screen is raw, so Ctrl-C is a key here: pass it on.
                    return interrupt_launcher();
                }
                KeyCode::Char('q') => {
                    // Quitting: stay now and for every tick to come.
                    self.quit = true;
                    Action::Stay
                }
                _ => continue,
            };
            self.answer(ports, action)?;
            changed = true;
        }
        if changed {
            self.draw()?;
        }
        Ok(false)
    }
}

/// What Ctrl-C does at a terminal: interrupts the launcher that started this
/// robot (it then stops every process, this one included); a robot started
/// by hand just leaves.
fn interrupt_launcher() -> Result<bool, ProcessError> {
    let Some(pid) = std::env::var_os(LAUNCHER_PID) else {
        return Ok(true);
    };
    let status = std::process::Command::new("kill").arg("-INT").arg(&pid).status()?;
    if !status.success() {
        return Err(format!("could not interrupt the launcher (pid {})", pid.to_string_lossy()).into());
    }
    Ok(false)
}

/// Columns the grid takes: three per cell and the border.
fn grid_width(layout: &Layout) -> u16 {
    u16::from(layout.width()) * 3 + 2
}

/// What the screen says, from the driver's state.
struct Screen<'a> {
    human: &'a Human,
}

impl Screen<'_> {
    /// The grid: landmarks, objects and robots, me highlighted.
    fn grid(&self) -> Vec<Line<'static>> {
        let h = self.human;
        let Some((state, _, _)) = &h.shown else {
            return vec![Line::from("waiting for the world")];
        };
        (0..h.layout.height())
            .map(|y| {
                let spans = (0..h.layout.width()).map(|x| {
                    let cell = h.layout.cell(i64::from(x), i64::from(y)).expect("on the grid");
                    cell_span(&h.layout, state, cell, h.me)
                });
                Line::from(spans.collect::<Vec<_>>())
            })
            .collect()
    }

    /// The side panel: who I am and what I play for, the tick, what to do,
    /// the other's belief.
    fn panel(&self) -> Vec<Line<'static>> {
        let h = self.human;
        let (name, letter, colour) = (ROBOT_NAMES[h.me], ROBOT_LETTERS[h.me], ROBOT_COLOURS[h.me]);
        let other = ROBOT_NAMES[1 - h.me];
        let bold = Style::default().add_modifier(Modifier::BOLD);
        let mut lines = vec![Line::from(vec![
            Span::raw("You are "),
            Span::styled(format!("{name} ({letter})"), bold.fg(colour)),
        ])];
        lines.push(self.goals());
        lines.extend(self.interactions());
        lines.push(Line::from(""));
        if let Some((_, tick, horizon)) = h.shown {
            lines.push(Line::from(format!("tick {tick} of {horizon}")));
        }
        if let Some(last) = h.last {
            lines.push(Line::from(format!(
                "last tick: you {}, {other} {}",
                last[h.me],
                last[1 - h.me]
            )));
        }
        lines.push(match (h.quit, h.awaiting) {
            (true, _) => Line::from("you quit: you stay until the episode ends"),
            (false, Some(_)) => Line::styled("your move", bold),
            (false, None) => Line::from("waiting for the world"),
        });
        lines.push(Line::from(""));
        match &h.belief {
            None => lines.push(Line::from(format!("{other} holds no belief about you"))),
            Some(t) => {
                lines.push(Line::from(format!("{other} believes your goals are:")));
                for g in Goal::ALL {
                    let p = t.goals[g.index()];
                    let bar = "#".repeat((p * 20.0).round() as usize);
                    lines.push(Line::from(format!("  {:<10} {p:4.2} {bar}", g.name())));
                }
                lines.push(Line::from(format!("what {other} thinks you do when it goes for:")));
                for g in Goal::ALL {
                    let row = &t.interactions[g.index()];
                    let (k, p) = InteractionKind::ALL.iter().zip(row).fold(
                        (InteractionKind::None, f64::MIN),
                        |best, (k, &p)| {
                            if p > best.1 { (*k, p) } else { best }
                        },
                    );
                    let low = row.iter().copied().fold(f64::MAX, f64::min);
                    let guess = if p - low < 1e-3 {
                        "unsure".to_string()
                    } else {
                        format!("{} ({p:.2})", k.name())
                    };
                    lines.push(Line::from(format!("  {:<10} {guess}", g.name())));
                }
            }
        }
        lines
    }

    /// My goals as the scenario gives them, each marked achieved or not yet.
    fn goals(&self) -> Line<'static> {
        let h = self.human;
        let mut spans = vec![Span::raw("Your goals: ")];
        for (i, &g) in h.spec.goals.iter().enumerate() {
            if i > 0 {
                spans.push(Span::raw(", "));
            }
            spans.push(Span::styled(g.name(), Style::default().add_modifier(Modifier::BOLD)));
            spans.push(if h.achieved[g.index()] {
                Span::styled(" (achieved)", Style::default().fg(Color::Green))
            } else {
                Span::raw(" (not yet)")
            });
        }
        Line::from(spans)
    }

    /// My grounded interactions toward the other robot, as `TYPE@GOAL`, and
    /// how to read them.
    fn interactions(&self) -> Vec<Line<'static>> {
        let h = self.human;
        let other = ROBOT_NAMES[1 - h.me];
        if h.spec.social.is_empty() {
            return vec![Line::from(format!("Toward {other}: no interactions"))];
        }
        let social: Vec<String> = h.spec.social.iter().map(ToString::to_string).collect();
        vec![
            Line::from(format!("Toward {other}: {}", social.join(", "))),
            Line::styled(
                format!("  (TYPE@GOAL: act TYPE toward {other} when it goes for GOAL)"),
                Style::default().add_modifier(Modifier::DIM),
            ),
        ]
    }
}

/// The legend: what each glyph of the grid is, and the keys.
fn legend(me: usize) -> Vec<Line<'static>> {
    let mut movable: Vec<Span<'static>> = Vec::new();
    for r in 0..2 {
        movable.push(Span::styled(ROBOT_LETTERS[r].to_string(), robot_style(r, me)));
        movable.push(Span::raw(format!(" {}  ", ROBOT_NAMES[r])));
    }
    movable.push(Span::raw("(you reversed)   "));
    for o in Object::ALL {
        movable.push(Span::styled(o.letter().to_string(), OBJECT_STYLE));
        movable.push(Span::raw(format!(" {}  ", o.name())));
    }
    movable.push(Span::raw("(walk into one to push it)"));
    let mut landmarks: Vec<Span<'static>> = Vec::new();
    for l in Landmark::ALL {
        landmarks.push(Span::styled(l.letter().to_string(), LANDMARK_STYLE));
        landmarks.push(Span::raw(format!(" {}  ", l.name())));
    }
    landmarks.push(Span::raw("(walls, as is the edge)   . floor"));
    vec![
        Line::from(movable),
        Line::from(landmarks),
        Line::from("keys: arrows/WASD move, space stays, q quits (you stay), Ctrl-C stops the run"),
    ]
}

/// How robot `r` is drawn, on the grid and in the legend alike: its colour,
/// reversed when it is me.
fn robot_style(r: usize, me: usize) -> Style {
    let style = Style::default().fg(ROBOT_COLOURS[r]).add_modifier(Modifier::BOLD);
    if r == me {
        style.add_modifier(Modifier::REVERSED)
    } else {
        style
    }
}

/// One cell, three columns wide.
fn cell_span(layout: &Layout, state: &State, cell: Cell, me: usize) -> Span<'static> {
    if let Some(r) = state.robots.iter().position(|&c| c == cell) {
        return Span::styled(format!(" {} ", ROBOT_LETTERS[r]), robot_style(r, me));
    }
    if let Some(o) = state.object_at(cell) {
        let letter = world::Object::ALL[o].letter();
        return Span::styled(format!(" {letter} "), OBJECT_STYLE);
    }
    match layout.landmark_at(cell) {
        Some(l) => Span::styled(format!(" {} ", l.letter()), LANDMARK_STYLE),
        None => Span::raw(" . "),
    }
}
