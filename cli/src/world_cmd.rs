//! `lsmdp world show|step|distance`: the gridworld by hand.

use clap::Subcommand;
use serde::Serialize;
use world::entity::STATE_ENTITY_NAMES;
use world::{Action, DistanceTables, Goal, Layout, State, step};

use crate::app::{flag, parse_xy};
use runtime::console::emit;
use runtime::terminal;
use world::layout::LayoutArg;

#[derive(Subcommand)]
pub(crate) enum WorldCommand {
    /// Draw the grid: landmarks, objects, robots, coordinates.
    Show {
        #[command(flatten)]
        layout: LayoutArg,
        /// The state to draw, x0,y0,x1,y1,xw,yw,xl,yl (robot 0, robot 1, water can, log)
        /// [default: the layout's start].
        #[arg(long, value_name = "S", allow_hyphen_values = true)]
        state: Option<String>,
    },
    /// Print the possible next states of one tick.
    Step {
        #[command(flatten)]
        layout: LayoutArg,
        /// The state, x0,y0,x1,y1,xw,yw,xl,yl (robot 0, robot 1, water can, log).
        #[arg(long, value_name = "S", allow_hyphen_values = true)]
        state: String,
        /// The two robots' actions, each 0 stay, 1 up, 2 down, 3 left, 4 right.
        #[arg(long, value_name = "A0,A1", value_parser = parse_actions, allow_hyphen_values = true)]
        actions: [Action; 2],
        /// Print one JSON line instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Print the push distance D_g: the fewest steps one robot needs to bring a
    /// goal's object to its landmark, or `unreachable`.
    Distance {
        #[command(flatten)]
        layout: LayoutArg,
        /// The goal: water_tree, log_fire or log_saw.
        #[arg(long)]
        goal: Goal,
        /// The robot's cell.
        #[arg(long, value_name = "X,Y", value_parser = parse_xy, allow_hyphen_values = true)]
        robot: [i64; 2],
        /// The goal object's cell.
        #[arg(long, value_name = "X,Y", value_parser = parse_xy, allow_hyphen_values = true)]
        object: [i64; 2],
    },
}

pub(crate) fn run(cmd: WorldCommand) -> anyhow::Result<()> {
    match cmd {
        WorldCommand::Show { layout, state } => {
            let layout = layout.load()?;
            let state = match state {
                Some(s) => flag("--state", layout.parse_state(&s))?,
                None => layout.start(),
            };
            Ok(emit(&terminal::grid(&layout, &state))?)
        }
        WorldCommand::Step {
            layout,
            state,
            actions,
            json,
        } => {
            let layout = layout.load()?;
            let state = flag("--state", layout.parse_state(&state))?;
            print_step(&layout, &state, actions, json)
        }
        WorldCommand::Distance {
            layout,
            goal,
            robot,
            object,
        } => {
            let layout = layout.load()?;
            let robot = checked_cell(&layout, "--robot", robot)?;
            let object = checked_cell(&layout, "--object", object)?;
            if robot == object {
                return Err(runtime::bad_input("--robot and --object are the same cell"));
            }
            let text = match DistanceTables::new(&layout).distance(goal, robot, object) {
                Some(d) => format!("{d}\n"),
                None => "unreachable\n".to_string(),
            };
            Ok(emit(&text)?)
        }
    }
}

/// The `--json` shape of `world step`: one line, outcomes in order.
#[derive(Serialize)]
struct StepJson {
    outcomes: Vec<OutcomeJson>,
}

#[derive(Serialize)]
struct OutcomeJson {
    p: f32,
    state: [u8; 8],
    moved: [bool; 2],
}

fn print_step(layout: &Layout, state: &State, actions: [Action; 2], json: bool) -> anyhow::Result<()> {
    let outcomes = step(layout, state, actions);
    if json {
        let outcomes = outcomes
            .as_slice()
            .iter()
            .map(|o| OutcomeJson {
                p: o.p,
                state: layout.state_flat(&o.state),
                moved: o.moved,
            })
            .collect();
        return Ok(emit(&format!("{}\n", serde_json::to_string(&StepJson { outcomes })?))?);
    }
    let mut out = format!(
        "from {}, yellow {}, red {}:\n",
        terminal::coordinates(layout, state),
        actions[0],
        actions[1]
    );
    for o in outcomes.as_slice() {
        let moved: Vec<&str> = (0..2).filter(|&r| o.moved[r]).map(|r| STATE_ENTITY_NAMES[r]).collect();
        let moved = if moved.is_empty() {
            "nobody".to_string()
        } else {
            moved.join(" and ")
        };
        let to = terminal::coordinates(layout, &o.state);
        out.push_str(&format!("  p={:<4} {to}  ({moved} moved)\n", o.p));
    }
    Ok(emit(&out)?)
}

/// A free cell of the layout from `X,Y`, or an error naming the flag.
fn checked_cell(layout: &Layout, name: &str, [x, y]: [i64; 2]) -> anyhow::Result<world::Cell> {
    let cell = layout.cell(x, y).ok_or_else(|| {
        runtime::bad_input(format!(
            "{name}: [{x}, {y}] is off the {}x{} grid",
            layout.width(),
            layout.height()
        ))
    })?;
    match layout.landmark_at(cell) {
        Some(l) => Err(runtime::bad_input(format!("{name}: [{x}, {y}] is the {l}, a wall"))),
        None => Ok(cell),
    }
}

/// Parses `A0,A1`, each 0..4.
fn parse_actions(text: &str) -> Result<[Action; 2], ActionsFlagError> {
    let parsed: Vec<Result<Action, ActionsFlagError>> = text
        .split(',')
        .map(|s| {
            let n: i64 = s
                .trim()
                .parse()
                .map_err(|_| ActionsFlagError::NoNumber(s.to_string()))?;
            u8::try_from(n)
                .ok()
                .and_then(Action::from_index)
                .ok_or(ActionsFlagError::OutOfRange(n))
        })
        .collect();
    match parsed.as_slice() {
        [a0, a1] => Ok([a0.clone()?, a1.clone()?]),
        _ => Err(ActionsFlagError::NotTwo(text.to_string())),
    }
}

/// A `--actions` value that is not two action numbers.
#[derive(Clone, Debug, thiserror::Error)]
enum ActionsFlagError {
    /// A part that is no number.
    #[error("`{0}` is not an action number")]
    NoNumber(String),
    /// A number that is no action.
    #[error("action {0} is outside 0..4 (0 stay, 1 up, 2 down, 3 left, 4 right)")]
    OutOfRange(i64),
    /// Not two parts.
    #[error("expected two actions A0,A1, got `{0}`")]
    NotTwo(String),
}
