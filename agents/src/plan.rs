//! A scripted robot's plan file, and its resolution into actions.
//!
//! A plan is a TOML list of steps, played in order, after which the robot
//! stays:
//!
//! ```toml
//! [[step]]
//! actions = ["up", "up", "stay"]   # these actions, one per tick
//! [[step]]
//! walk_to = [3, 1]                 # the shortest walk to cell x = 3, y = 1
//! [[step]]
//! push = "water_tree"              # push the goal's object to its landmark
//! ```
//!
//! The plan is resolved once, at the state the episode starts from, as if the
//! other robot stood still: each step is the shortest run of moves, by the
//! world's own rules, that gets it done (a walk pushes nothing). So a plan's
//! actions are known before the episode starts and the record shows exactly
//! them.

use std::collections::{HashMap, VecDeque};
use std::path::Path;

use serde::Deserialize;
use toml::Spanned;
use world::{Action, Cell, Goal, InputError, Layout, State, step};

/// A parsed plan: its steps, each with where it is in the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    origin: String,
    text: String,
    steps: Vec<(usize, Step)>,
}

/// One step of a plan.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Step {
    /// Exactly these actions.
    Actions(Vec<Action>),
    /// Walk to this cell by a shortest path (pushing nothing).
    WalkTo(Cell),
    /// Push the goal's object until it is next to the goal's landmark.
    Push(Goal),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    step: Vec<Spanned<StepFile>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StepFile {
    actions: Option<Vec<Spanned<String>>>,
    walk_to: Option<Spanned<Vec<i64>>>,
    push: Option<Spanned<String>>,
}

impl Plan {
    /// Reads and checks a plan file against `layout`.
    pub fn load(path: &Path, layout: &Layout) -> Result<Plan, InputError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| InputError::unreadable(&origin, &e))?;
        Plan::parse(&origin, &text, layout)
    }

    /// Parses plan text (`origin` names it in errors).
    pub fn parse(origin: &str, text: &str, layout: &Layout) -> Result<Plan, InputError> {
        let file: PlanFile = toml::from_str(text).map_err(|e| InputError::from_toml(origin, text, &e))?;
        let at = |offset: usize, problem: String| InputError::at(origin, text, Some(offset), problem);
        let mut steps = Vec::new();
        for spanned in &file.step {
            let start = spanned.span().start;
            let raw = spanned.get_ref();
            let given = [raw.actions.is_some(), raw.walk_to.is_some(), raw.push.is_some()];
            if given.iter().filter(|&&g| g).count() != 1 {
                return Err(at(
                    start,
                    "a step has exactly one of `actions`, `walk_to` or `push`".into(),
                ));
            }
            let step = if let Some(actions) = &raw.actions {
                let parsed = actions
                    .iter()
                    .map(|a| {
                        Action::ALL
                            .into_iter()
                            .find(|x| x.name() == a.get_ref())
                            .ok_or_else(|| {
                                at(
                                    a.span().start,
                                    format!("unknown action `{}` (stay, up, down, left, right)", a.get_ref()),
                                )
                            })
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                Step::Actions(parsed)
            } else if let Some(target) = &raw.walk_to {
                let cell = match target.get_ref().as_slice() {
                    &[x, y] => layout.cell(x, y).ok_or_else(|| {
                        at(
                            target.span().start,
                            format!("cell [{x}, {y}] is off the {}x{} grid", layout.width(), layout.height()),
                        )
                    })?,
                    _ => return Err(at(target.span().start, "`walk_to` is [x, y], two integers".into())),
                };
                if let Some(landmark) = layout.landmark_at(cell) {
                    return Err(at(
                        target.span().start,
                        format!("cell {} is the {}", xy(layout, cell), landmark.name()),
                    ));
                }
                Step::WalkTo(cell)
            } else {
                let name = raw.push.as_ref().expect("one of the three");
                let goal = name
                    .get_ref()
                    .parse::<Goal>()
                    .map_err(|e| at(name.span().start, e.to_string()))?;
                Step::Push(goal)
            };
            steps.push((start, step));
        }
        Ok(Plan {
            origin: origin.to_string(),
            text: text.to_string(),
            steps,
        })
    }

    /// The steps, in order.
    pub fn steps(&self) -> impl Iterator<Item = &Step> {
        self.steps.iter().map(|(_, s)| s)
    }

    /// Robot `me`'s actions from `start`, one per tick, the other robot
    /// standing still; an error names the step that cannot be done.
    pub fn resolve(&self, layout: &Layout, start: &State, me: usize) -> Result<Vec<Action>, InputError> {
        let mut state = *start;
        let mut actions = Vec::new();
        for (offset, step) in &self.steps {
            let fail = |problem: String| InputError::at(&self.origin, &self.text, Some(*offset), problem);
            let moves = match step {
                Step::Actions(list) => list.clone(),
                Step::WalkTo(cell) => walk(layout, &state, me, *cell).ok_or_else(|| {
                    fail(format!(
                        "cell {} cannot be reached from {} without pushing",
                        xy(layout, *cell),
                        xy(layout, state.robots[me])
                    ))
                })?,
                Step::Push(goal) => push(layout, &state, me, *goal).ok_or_else(|| {
                    fail(format!(
                        "{} cannot be done from here, the other robot standing still",
                        goal.name()
                    ))
                })?,
            };
            for a in moves {
                state = solo_step(layout, &state, me, a);
                actions.push(a);
            }
        }
        Ok(actions)
    }
}

/// A cell as a plan file writes it.
fn xy(layout: &Layout, cell: Cell) -> String {
    let (x, y) = layout.xy(cell);
    format!("[{x}, {y}]")
}

/// The state after robot `me` takes `action` and the other stays.
fn solo_step(layout: &Layout, state: &State, me: usize, action: Action) -> State {
    let mut joint = [Action::Stay; 2];
    joint[me] = action;
    step(layout, state, joint).as_slice()[0].state
}

/// A shortest walk of robot `me` to `target`, pushing nothing.
fn walk(layout: &Layout, state: &State, me: usize, target: Cell) -> Option<Vec<Action>> {
    shortest(layout, state, me, false, |s| s.robots[me] == target)
}

/// The fewest moves of robot `me` that get `goal` done, pushing what it must.
fn push(layout: &Layout, state: &State, me: usize, goal: Goal) -> Option<Vec<Action>> {
    shortest(layout, state, me, true, |s| goal.is_satisfied(layout, s))
}

/// Breadth-first search over the states robot `me` can bring about alone
/// (by the world's own rules, the other robot standing still) for the
/// nearest one that is `done`; with `pushes` false, only moves that push
/// nothing. Actions are tried in their index order, so ties go the same way
/// every time.
fn shortest(
    layout: &Layout,
    start: &State,
    me: usize,
    pushes: bool,
    done: impl Fn(&State) -> bool,
) -> Option<Vec<Action>> {
    let mut came: HashMap<State, (State, Action)> = HashMap::new();
    let mut queue = VecDeque::from([*start]);
    while let Some(state) = queue.pop_front() {
        if done(&state) {
            let mut path = Vec::new();
            let mut at = state;
            while at != *start {
                let (prev, a) = came[&at];
                path.push(a);
                at = prev;
            }
            path.reverse();
            return Some(path);
        }
        for &a in &Action::ALL[1..] {
            let next = solo_step(layout, &state, me, a);
            let pushed = next.objects != state.objects;
            if next == state || next == *start || (pushed && !pushes) || came.contains_key(&next) {
                continue;
            }
            came.insert(next, (state, a));
            queue.push_back(next);
        }
    }
    None
}
