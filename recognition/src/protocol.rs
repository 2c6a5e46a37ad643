//! What an experiment is: the canonical orders, the choices of RECOGNITION.md
//! as values, and the protocol that determines every record (its hash
//! guards `--resume` against mixing two experiments in one folder).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use world::{Goal, InteractionKind};

/// The five interaction types in the canonical order of Table 1.
pub const TYPES: [InteractionKind; 5] = [
    InteractionKind::Cooperation,
    InteractionKind::Conflict,
    InteractionKind::Competition,
    InteractionKind::Coercion,
    InteractionKind::Exchange,
];

/// A type's position in [`TYPES`] (`None` for none).
pub fn type_index(kind: InteractionKind) -> Option<usize> {
    TYPES.iter().position(|&k| k == kind)
}

/// The grounding goals in canonical order (water_tree, log_fire, log_saw).
pub const GOALS: [Goal; 3] = Goal::ALL;

/// The readout fractions of an episode: 25, 50, 75 and 100 % of its ticks.
pub const CHECKPOINTS: [f64; 4] = [0.25, 0.5, 0.75, 1.0];

/// One of the two robots, as a target or a seat.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Robot {
    /// Robot 0.
    Yellow,
    /// Robot 1.
    Red,
}

impl Robot {
    /// Both, yellow first.
    pub const BOTH: [Robot; 2] = [Robot::Yellow, Robot::Red];

    /// The robot's index in states and records.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The other robot.
    pub fn other(self) -> Robot {
        match self {
            Robot::Yellow => Robot::Red,
            Robot::Red => Robot::Yellow,
        }
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        world::entity::ROBOT_NAMES[self.index()]
    }
}

/// A model whose recognition is scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// The LSMDP's own belief model, as an observer (RECOGNITION.md §3).
    Lsmdp,
    /// Flat Bayesian inverse planning (§4).
    Ip,
    /// The LSTM sequence classifier (§4).
    Lstm,
}

impl Model {
    /// All three, in report order.
    pub const ALL: [Model; 3] = [Model::Lsmdp, Model::Ip, Model::Lstm];

    /// Its name in flags and files.
    pub fn name(self) -> &'static str {
        match self {
            Model::Lsmdp => "lsmdp",
            Model::Ip => "ip",
            Model::Lstm => "lstm",
        }
    }

    /// Its column heading in tables.
    pub fn heading(self) -> &'static str {
        match self {
            Model::Lsmdp => "LSMDP",
            Model::Ip => "IP",
            Model::Lstm => "LSTM",
        }
    }
}

/// Which belief answers for the LSMDP (RECOGNITION.md §3, O5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObserverMode {
    /// A non-acting robot in the other seat, one level above the target.
    Matched,
    /// The other robot's own recorded belief.
    Robot,
    /// A non-acting robot of this level in the other seat.
    Level(u8),
}

/// How a tie at the top of a posterior is credited (§3, O7).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Tie {
    /// `[ξ* ∈ A] / |A|`.
    Shared,
    /// 1 iff the lowest canonical index in `A` is `ξ*`.
    Lowest,
}

/// When a slot is read (§3, O1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Readout {
    /// At 25 % of the episode.
    P25,
    /// At 50 %.
    P50,
    /// At 75 %.
    P75,
    /// At the last tick.
    Final,
    /// The mean credit over the four.
    Reveal,
}

impl Readout {
    /// All five, in report order.
    pub const ALL: [Readout; 5] = [
        Readout::Reveal,
        Readout::P25,
        Readout::P50,
        Readout::P75,
        Readout::Final,
    ];

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Readout::P25 => "p25",
            Readout::P50 => "p50",
            Readout::P75 => "p75",
            Readout::Final => "final",
            Readout::Reveal => "reveal",
        }
    }
}

/// Which competition reward flat inverse planning uses (§4, O3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IpVariant {
    /// The level-1 column of the interaction table.
    Level1,
    /// Competition hinders only on the goals both robots pursue (invented, never headline).
    SharedGoal,
}

/// Why a protocol's value was refused: a name that is none of a choice's
/// options (a flag's value, or a `protocol.json` read back), or an observer
/// level the protocol does not allow.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    /// A value that names none of a choice's options.
    #[error("unknown {what} `{text}` (expected {options})")]
    Unknown {
        /// What was being chosen (`target`, `model`, ...).
        what: &'static str,
        /// The value given.
        text: String,
        /// The options, as the message lists them.
        options: &'static str,
    },
    /// A target whose observer would be above `--max-observer-level`.
    #[error(
        "target {} at level {target_level} needs observer level {level}, above --max-observer-level {max}",
        .target.name()
    )]
    ObserverTooHigh {
        /// The target.
        target: Robot,
        /// The target's level in the video.
        target_level: u8,
        /// The observer level it needs.
        level: u8,
        /// The highest level allowed.
        max: u8,
    },
}

/// A flag value that names none of a choice's options.
fn unknown(what: &'static str, text: &str, options: &'static str) -> ProtocolError {
    ProtocolError::Unknown {
        what,
        text: text.to_string(),
        options,
    }
}

macro_rules! named {
    ($ty:ty, $what:literal, [$($name:literal => $value:expr),+ $(,)?]) => {
        impl FromStr for $ty {
            type Err = ProtocolError;
            fn from_str(text: &str) -> Result<$ty, ProtocolError> {
                match text {
                    $($name => Ok($value),)+
                    _ => Err(unknown($what, text, concat!($($name, " "),+).trim_end())),
                }
            }
        }
    };
}

named!(Robot, "target", ["yellow" => Robot::Yellow, "red" => Robot::Red]);
named!(Model, "model", ["lsmdp" => Model::Lsmdp, "ip" => Model::Ip, "lstm" => Model::Lstm]);
named!(Tie, "tie rule", ["shared" => Tie::Shared, "lowest" => Tie::Lowest]);
named!(IpVariant, "IP variant", ["level1" => IpVariant::Level1, "shared-goal" => IpVariant::SharedGoal]);
named!(Readout, "readout", [
    "reveal" => Readout::Reveal, "final" => Readout::Final,
    "p25" => Readout::P25, "p50" => Readout::P50, "p75" => Readout::P75,
]);

impl FromStr for ObserverMode {
    type Err = ProtocolError;
    fn from_str(text: &str) -> Result<ObserverMode, ProtocolError> {
        match text {
            "matched" => Ok(ObserverMode::Matched),
            "robot" => Ok(ObserverMode::Robot),
            _ => text
                .strip_prefix("level:")
                .and_then(|n| n.parse::<u8>().ok())
                .filter(|&n| n >= 1)
                .map(ObserverMode::Level)
                .ok_or_else(|| unknown("observer", text, "matched, robot or level:N with N >= 1")),
        }
    }
}

impl fmt::Display for ObserverMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ObserverMode::Matched => f.write_str("matched"),
            ObserverMode::Robot => f.write_str("robot"),
            ObserverMode::Level(n) => write!(f, "level:{n}"),
        }
    }
}

impl Serialize for ObserverMode {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for ObserverMode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<ObserverMode, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

/// The LSTM's training settings (§4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LstmSettings {
    /// Width of the hidden state.
    pub hidden: usize,
    /// Passes over the training set.
    pub epochs: usize,
    /// Adam's learning rate.
    pub lr: f64,
    /// Seeds the initial weights, the training scenarios and the shuffling.
    pub seed: u64,
    /// Folds of the split rule; fold `(id − 1) mod folds = 0` is held out.
    pub folds: u32,
    /// Random training scenarios (none of them one of the test scenarios).
    pub train_scenarios: u32,
}

/// Everything that determines the records of a run. Two runs with equal
/// protocols write the same records; `--resume` refuses a folder written
/// under another.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    /// Where the scenarios came from.
    pub scenarios: String,
    /// The scenario ids run.
    pub scenario_ids: Vec<u32>,
    /// Video levels: Yellow at L, Red at max(0, L − 1).
    pub video_levels: Vec<u8>,
    /// Whose interactions are recognized.
    pub targets: Vec<Robot>,
    /// The models scored.
    pub models: Vec<Model>,
    /// The LSMDP's observer.
    pub observer: ObserverMode,
    /// The highest observer level allowed.
    pub max_observer_level: u8,
    /// The inverse-planning variant.
    pub ip_variant: IpVariant,
    /// An episode ends by this tick if no early end came first.
    pub max_steps: u32,
    /// The early ends of the episodes (`world::end`); protocols written
    /// before the rule ended episodes only when their goals were done.
    #[serde(default = "goals_done_only")]
    pub end_rule: world::EndRule,
    /// The base seed of the episodes' clash draws.
    pub seed: u64,
    /// The layout the episodes are played on.
    pub layout: String,
    /// Boltzmann β of modelled robots (the solver's constant).
    pub beta: f32,
    /// Discount γ (the solver's constant).
    pub gamma: f32,
    /// Value-iteration tolerance.
    pub tol: f32,
    /// Value-iteration sweep cap.
    pub max_sweeps: u32,
    /// Hypotheses below this posterior are pruned.
    pub prune: f64,
    /// Hypotheses kept per node at most (48 = all).
    pub top_k: u64,
    /// The LSTM's settings.
    pub lstm: LstmSettings,
    /// [`TYPES`] by name.
    pub types: Vec<String>,
    /// [`GOALS`] by name.
    pub goals: Vec<String>,
    /// [`CHECKPOINTS`].
    pub checkpoints: Vec<f64>,
}

fn goals_done_only() -> world::EndRule {
    world::EndRule {
        goals_done: true,
        settle_ticks: 0,
    }
}

impl Protocol {
    /// The hex SHA-256 of the protocol's JSON.
    pub fn hash(&self) -> String {
        sha256_hex(&serde_json::to_vec(self).expect("a protocol serializes"))
    }
}

/// The hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// The level each robot plays at in a level-`video_level` video.
pub fn robot_levels(video_level: u8) -> [u8; 2] {
    [video_level, video_level.saturating_sub(1)]
}

/// The clash-draw seed of scenario `id`'s level-`level` episode.
pub fn episode_seed(base: u64, id: u32, level: u8) -> u64 {
    world::rng::splitmix64(base ^ (u64::from(id) << 8) ^ u64::from(level))
}

/// The level-`level` observer a target at `target_level` needs in matched
/// mode, or an error above `max`.
pub fn observer_level(mode: ObserverMode, target: Robot, levels: [u8; 2], max: u8) -> Result<u8, ProtocolError> {
    let level = match mode {
        ObserverMode::Matched => levels[target.index()] + 1,
        ObserverMode::Robot => levels[target.other().index()],
        ObserverMode::Level(n) => n,
    };
    if level > max {
        return Err(ProtocolError::ObserverTooHigh {
            target,
            target_level: levels[target.index()],
            level,
            max,
        });
    }
    Ok(level)
}
