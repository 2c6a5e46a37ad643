//! Scenarios: who pursues which goals, with which grounded social interactions
//! toward the other robot, at which level of reasoning.
//!
//! Two sources: the paper's 180 scenarios (`scenarios/paper-180.csv`, compiled
//! in), and scenario TOML files of this project's own format (see
//! `scenarios/examples/`).

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::Deserialize;
use thiserror::Error;
use toml::Spanned;

use crate::entity::ROBOT_NAMES;
use crate::goal::Goal;
use crate::input_error::InputError;

/// The highest level of nested reasoning the planner supports.
pub const MAX_LEVEL: u8 = 3;

/// Ticks of an episode when a scenario does not say.
pub const DEFAULT_HORIZON: u32 = 40;

/// Reasoning levels (yellow, red) when a scenario does not say: the paper's
/// scenarios carry none, and `lsmdp play` runs them at 2 and 1.
pub const DEFAULT_LEVELS: [u8; 2] = [2, 1];

/// A social interaction type of ICRA 2022's Table I, or none.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum InteractionKind {
    /// No interaction: the term is 0.
    None,
    /// Help the other robot reach its goal.
    Cooperation,
    /// Hinder the other robot.
    Conflict,
    /// Race the other robot for the goal.
    Competition,
    /// Make the other robot do one's own goal.
    Coercion,
    /// Help the other robot in return for help.
    Exchange,
}

/// A name that is none of the interaction types.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("unknown interaction `{0}` (expected cooperation, conflict, competition, coercion, exchange or none)")]
pub struct UnknownInteraction(pub String);

impl InteractionKind {
    /// All six, `None` first: the order of the interaction axis of hypotheses.
    pub const ALL: [InteractionKind; 6] = [
        InteractionKind::None,
        InteractionKind::Cooperation,
        InteractionKind::Conflict,
        InteractionKind::Competition,
        InteractionKind::Coercion,
        InteractionKind::Exchange,
    ];

    /// The type's position in [`InteractionKind::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The type's name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            InteractionKind::None => "none",
            InteractionKind::Cooperation => "cooperation",
            InteractionKind::Conflict => "conflict",
            InteractionKind::Competition => "competition",
            InteractionKind::Coercion => "coercion",
            InteractionKind::Exchange => "exchange",
        }
    }
}

impl FromStr for InteractionKind {
    type Err = UnknownInteraction;

    fn from_str(s: &str) -> Result<InteractionKind, UnknownInteraction> {
        InteractionKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownInteraction(s.to_string()))
    }
}

impl fmt::Display for InteractionKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A grounded interaction `ω = (ξ, g)`: "do `kind` toward the other robot
/// when it pursues `goal`". Written `kind@goal`, e.g. `cooperation@log_fire`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GroundedInteraction {
    /// The interaction type `ξ_ω`.
    pub kind: InteractionKind,
    /// The other robot's goal `g_ω` it is grounded on.
    pub goal: Goal,
}

/// Why a `TYPE@GOAL` text is not a grounded interaction.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum GroundedParseError {
    /// No `@`.
    #[error("expected TYPE@GOAL (e.g. cooperation@log_fire), got `{0}`")]
    Shape(String),
    /// An unknown type.
    #[error(transparent)]
    Kind(#[from] UnknownInteraction),
    /// An unknown goal.
    #[error(transparent)]
    Goal(#[from] crate::goal::UnknownGoal),
}

impl FromStr for GroundedInteraction {
    type Err = GroundedParseError;

    fn from_str(s: &str) -> Result<GroundedInteraction, GroundedParseError> {
        let (kind, goal) = s
            .split_once('@')
            .ok_or_else(|| GroundedParseError::Shape(s.to_string()))?;
        Ok(GroundedInteraction {
            kind: kind.trim().parse()?,
            goal: goal.trim().parse()?,
        })
    }
}

impl fmt::Display for GroundedInteraction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}", self.kind, self.goal)
    }
}

/// What one robot is given.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RobotSpec {
    /// Its physical goals `G_i`: one or two, distinct.
    pub goals: Vec<Goal>,
    /// Its grounded interactions `Ω_ij` toward the other robot.
    pub social: Vec<GroundedInteraction>,
    /// Its level of nested reasoning, 0..=[`MAX_LEVEL`].
    pub level: u8,
}

/// A whole scenario: both robots, and optionally the layout and horizon.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Scenario {
    /// A human-readable name ("paper scenario 77" or the file's `name`).
    pub name: String,
    /// Yellow (robot 0) and red (robot 1).
    pub robots: [RobotSpec; 2],
    /// The layout file, if the scenario names one (else the command's `--layout`).
    pub layout: Option<PathBuf>,
    /// Ticks in an episode.
    pub horizon: u32,
}

/// A scenario number that is not one of the paper's.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("unknown scenario {0}: the paper's scenarios are 1 to 180")]
pub struct UnknownScenario(pub i64);

const PAPER_CSV: &str = include_str!("../../scenarios/paper-180.csv");
const PAPER_ORIGIN: &str = "scenarios/paper-180.csv";

/// The paper's 180 scenarios, in order, at [`DEFAULT_LEVELS`].
pub fn paper_scenarios() -> Vec<Scenario> {
    parse_paper_csv(PAPER_CSV, PAPER_ORIGIN).expect("the shipped paper scenarios are valid")
}

/// The paper's scenario number `id` (1..=180).
pub fn paper_scenario(id: i64) -> Result<Scenario, UnknownScenario> {
    let index = usize::try_from(id - 1).map_err(|_| UnknownScenario(id))?;
    paper_scenarios().into_iter().nth(index).ok_or(UnknownScenario(id))
}

/// One row of `paper-180.csv`; its README describes the columns.
#[derive(Deserialize)]
struct PaperRow {
    id: u32,
    yellow_social: String,
    yellow_social_on: String,
    red_social_1: String,
    red_social_1_on: String,
    red_social_2: String,
    red_social_2_on: String,
    yellow_goal_1: String,
    yellow_goal_2: String,
    red_goal_1: String,
    red_goal_2: String,
}

/// Parses scenario rows in the paper CSV's columns.
pub fn parse_paper_csv(text: &str, origin: &str) -> Result<Vec<Scenario>, InputError> {
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let mut scenarios = Vec::new();
    for row in reader.deserialize::<PaperRow>() {
        let row = row.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize);
            InputError {
                origin: origin.to_string(),
                line,
                problem: e.to_string(),
            }
        })?;
        let line = scenarios.len() + 2;
        let bad = |problem: String| InputError {
            origin: origin.to_string(),
            line: Some(line),
            problem,
        };
        let grounded = |kind: &str, goal: &str| -> Result<GroundedInteraction, InputError> {
            format!("{kind}@{goal}")
                .parse()
                .map_err(|e: GroundedParseError| bad(e.to_string()))
        };
        let goals = |a: &str, b: &str| -> Result<Vec<Goal>, InputError> {
            let parsed = [a, b].map(|g| g.parse::<Goal>());
            let mut goals = Vec::new();
            for g in parsed {
                let g = g.map_err(|e| bad(e.to_string()))?;
                if !goals.contains(&g) {
                    goals.push(g);
                }
            }
            Ok(goals)
        };
        let yellow = RobotSpec {
            goals: goals(&row.yellow_goal_1, &row.yellow_goal_2)?,
            social: vec![grounded(&row.yellow_social, &row.yellow_social_on)?],
            level: DEFAULT_LEVELS[0],
        };
        let red = RobotSpec {
            goals: goals(&row.red_goal_1, &row.red_goal_2)?,
            social: vec![
                grounded(&row.red_social_1, &row.red_social_1_on)?,
                grounded(&row.red_social_2, &row.red_social_2_on)?,
            ],
            level: DEFAULT_LEVELS[1],
        };
        scenarios.push(Scenario {
            name: format!("paper scenario {}", row.id),
            robots: [yellow, red],
            layout: None,
            horizon: DEFAULT_HORIZON,
        });
    }
    Ok(scenarios)
}

impl Scenario {
    /// Reads a scenario file; a relative `layout` in it is taken relative to the file.
    pub fn load(path: &Path) -> Result<Scenario, InputError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| InputError::unreadable(&origin, &e))?;
        let dir = path.parent().unwrap_or(Path::new(""));
        Scenario::from_toml(&text, &origin, dir)
    }

    /// Parses scenario TOML; `origin` names it in errors, `dir` anchors a relative layout path.
    pub fn from_toml(text: &str, origin: &str, dir: &Path) -> Result<Scenario, InputError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| InputError::from_toml(origin, text, &e))?;
        let err =
            |span: std::ops::Range<usize>, problem: String| InputError::at(origin, text, Some(span.start), problem);

        let horizon = match &file.horizon {
            None => DEFAULT_HORIZON,
            Some(h) => match u32::try_from(*h.get_ref()) {
                Ok(t) if t >= 1 => t,
                _ => {
                    return Err(err(
                        h.span(),
                        format!("horizon {} must be a positive number of ticks", h.get_ref()),
                    ));
                }
            },
        };
        let robot = |r: usize, f: &RobotFile| -> Result<RobotSpec, InputError> {
            let who = ROBOT_NAMES[r];
            let mut goals = Vec::new();
            for g in f.goals.get_ref() {
                let goal = g
                    .get_ref()
                    .parse::<Goal>()
                    .map_err(|e| err(g.span(), format!("{who}.goals: {e}")))?;
                if !goals.contains(&goal) {
                    goals.push(goal);
                }
            }
            if goals.is_empty() || goals.len() > 2 {
                return Err(err(
                    f.goals.span(),
                    format!(
                        "{who}.goals: a robot pursues one or two distinct goals, got {}",
                        goals.len()
                    ),
                ));
            }
            let mut social = Vec::new();
            for s in f.social.iter().flatten() {
                let grounded = s
                    .get_ref()
                    .parse()
                    .map_err(|e| err(s.span(), format!("{who}.social: {e}")))?;
                social.push(grounded);
            }
            let level = match &f.level {
                None => DEFAULT_LEVELS[r],
                Some(l) => match u8::try_from(*l.get_ref()) {
                    Ok(level) if level <= MAX_LEVEL => level,
                    _ => {
                        return Err(err(
                            l.span(),
                            format!("{who}.level {} is outside 0..{MAX_LEVEL}", l.get_ref()),
                        ));
                    }
                },
            };
            Ok(RobotSpec { goals, social, level })
        };
        Ok(Scenario {
            name: file.name.unwrap_or_else(|| origin.to_string()),
            robots: [robot(0, &file.yellow)?, robot(1, &file.red)?],
            layout: file.layout.map(|l| crate::Layout::anchored(dir, Path::new(&l))),
            horizon,
        })
    }
}

/// A scenario file as written; see `scenarios/examples/`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: Option<String>,
    layout: Option<String>,
    horizon: Option<Spanned<i64>>,
    yellow: RobotFile,
    red: RobotFile,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    goals: Spanned<Vec<Spanned<String>>>,
    social: Option<Vec<Spanned<String>>>,
    level: Option<Spanned<i64>>,
}
