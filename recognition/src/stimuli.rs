//! The stimuli (RECOGNITION.md §2): scenarios with their ids, the truth a
//! target's slots give, random training scenarios for the LSTM, and the
//! episodes: played by the project's planner with the experiment's end rule,
//! written as the project's ordinary records.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use world::rng::Rng;
use world::{Goal, InteractionKind, RobotSpec, Scenario};

use crate::protocol::Robot;

/// A scenario and its id (the CSV's `id` column).
#[derive(Clone, Debug, PartialEq)]
pub struct Numbered {
    /// Its id.
    pub id: u32,
    /// The scenario.
    pub scenario: Scenario,
}

/// Why the stimuli could not be had: a scenario file that is not one, or
/// an episode record that cannot be read to hash.
#[derive(Debug, thiserror::Error)]
pub enum StimuliError {
    /// The scenarios themselves are malformed (the paper's CSV format).
    #[error(transparent)]
    Scenarios(#[from] world::InputError),
    /// The `id` column cannot be read.
    #[error("{origin}: {error}")]
    Ids {
        /// The scenario file.
        origin: String,
        /// What the CSV reader said.
        error: csv::Error,
    },
    /// Two rows with one id.
    #[error("{origin}:{line}: scenario id {id} appears twice")]
    DuplicateId {
        /// The scenario file.
        origin: String,
        /// The 1-based line of the second row.
        line: usize,
        /// The id.
        id: u32,
    },
    /// A file that cannot be read to hash.
    #[error("{}: {error}", .path.display())]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
}

/// The scenarios of a paper-format CSV with their ids, in file order.
pub fn load_scenarios(text: &str, origin: &str) -> Result<Vec<Numbered>, StimuliError> {
    let scenarios = world::scenario::parse_paper_csv(text, origin)?;
    #[derive(Deserialize)]
    struct Id {
        id: u32,
    }
    let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(text.as_bytes());
    let ids: Vec<u32> = reader
        .deserialize::<Id>()
        .map(|r| r.map(|i| i.id))
        .collect::<Result<_, _>>()
        .map_err(|error| StimuliError::Ids {
            origin: origin.to_string(),
            error,
        })?;
    let mut seen = std::collections::BTreeSet::new();
    for (n, id) in ids.iter().enumerate() {
        if !seen.insert(*id) {
            return Err(StimuliError::DuplicateId {
                origin: origin.to_string(),
                line: n + 2,
                id: *id,
            });
        }
    }
    Ok(ids
        .into_iter()
        .zip(scenarios)
        .map(|(id, scenario)| Numbered { id, scenario })
        .collect())
}

/// One interaction slot of a target, as the CSV gives it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Slot {
    /// The true type (none for an empty Red slot).
    #[serde(rename = "type", with = "kind_name")]
    pub kind: InteractionKind,
    /// The goal of the other robot it is grounded on.
    #[serde(with = "goal_name")]
    pub on: Goal,
}

/// What is true of a target: its goals (sorted, deduplicated) and its slots
/// in CSV order, none kept.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Truth {
    /// Its physical goals.
    #[serde(with = "goal_names")]
    pub goals: Vec<Goal>,
    /// Its grounded interactions.
    pub slots: Vec<Slot>,
}

impl Truth {
    /// The truth of `target` in `scenario`.
    pub fn of(scenario: &Scenario, target: Robot) -> Truth {
        let spec = &scenario.robots[target.index()];
        let mut goals = spec.goals.clone();
        goals.sort_by_key(|g| g.name());
        goals.dedup();
        Truth {
            goals,
            slots: spec
                .social
                .iter()
                .map(|w| Slot {
                    kind: w.kind,
                    on: w.goal,
                })
                .collect(),
        }
    }
}

/// Serde of one goal by name.
mod goal_name {
    use serde::{Deserialize, Deserializer, Serializer};
    use world::Goal;

    pub fn serialize<S: Serializer>(g: &Goal, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(g.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Goal, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

/// Serde of a goal list by name.
mod goal_names {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use world::Goal;

    pub fn serialize<S: Serializer>(goals: &[Goal], s: S) -> Result<S::Ok, S::Error> {
        goals.iter().map(|g| g.name()).collect::<Vec<_>>().serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Goal>, D::Error> {
        Vec::<String>::deserialize(d)?
            .iter()
            .map(|g| g.parse().map_err(serde::de::Error::custom))
            .collect()
    }
}

/// Serde of an interaction type by name.
mod kind_name {
    use serde::{Deserialize, Deserializer, Serializer};
    use world::InteractionKind;

    pub fn serialize<S: Serializer>(k: &InteractionKind, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(k.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<InteractionKind, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

/// The first id of the training scenarios, far from any test id.
pub const TRAIN_ID_BASE: u32 = 10_001;

/// `n` random scenarios shaped like the paper's (each robot two goals;
/// Yellow one type on a Red goal; Red two slots, each a type or none, on
/// Yellow's goals), none equal to any of `tests`, ids from
/// [`TRAIN_ID_BASE`], drawn from `seed`.
pub fn training_scenarios(n: u32, seed: u64, tests: &[Numbered]) -> Vec<Numbered> {
    let mut rng = Rng::new(seed ^ 0x7261_6e64_6f6d);
    let pairs = agents::hypothesis::GOAL_PAIRS;
    let types = crate::protocol::TYPES;
    let mut out: Vec<Numbered> = Vec::new();
    while out.len() < n as usize {
        let yellow_goals = pairs[rng.below(3)].to_vec();
        let red_goals = pairs[rng.below(3)].to_vec();
        let yellow_social = vec![world::GroundedInteraction {
            kind: types[rng.below(5)],
            goal: red_goals[rng.below(2)],
        }];
        let first = rng.below(2);
        let red_social = [first, 1 - first]
            .map(|k| world::GroundedInteraction {
                kind: world::InteractionKind::ALL[rng.below(6)],
                goal: yellow_goals[k],
            })
            .to_vec();
        let robots = [
            RobotSpec {
                goals: yellow_goals,
                social: yellow_social,
                level: 0,
            },
            RobotSpec {
                goals: red_goals,
                social: red_social,
                level: 0,
            },
        ];
        let same = |s: &Scenario| {
            (0..2).all(|r| {
                let (a, b) = (&s.robots[r], &robots[r]);
                sorted(&a.goals) == sorted(&b.goals) && sorted(&a.social) == sorted(&b.social)
            })
        };
        let taken = tests.iter().any(|t| same(&t.scenario)) || out.iter().any(|t| same(&t.scenario));
        if taken {
            continue;
        }
        let id = TRAIN_ID_BASE + out.len() as u32;
        out.push(Numbered {
            id,
            scenario: Scenario {
                name: format!("training scenario {id}"),
                robots,
                layout: None,
                horizon: world::scenario::DEFAULT_HORIZON,
            },
        });
    }
    out
}

fn sorted<T: Ord + Clone>(v: &[T]) -> Vec<T> {
    let mut v = v.to_vec();
    v.sort();
    v
}

/// An episode as the index lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeInfo {
    /// `s077-v2`.
    pub id: String,
    /// The scenario id.
    pub scenario: u32,
    /// The video level.
    pub video_level: u8,
    /// The clash-draw seed.
    pub seed: u64,
    /// Ticks played (T).
    pub steps: u32,
    /// Why it ended.
    pub end: world::EndReason,
    /// The record, relative to the output folder.
    pub record: String,
    /// The record's SHA-256.
    pub record_sha256: String,
}

/// The episode id of scenario `id` at video level `level`.
pub fn episode_id(id: u32, level: u8) -> String {
    format!("s{id:03}-v{level}")
}

/// The SHA-256 of the file at `path`.
pub fn file_sha256(path: &Path) -> Result<String, StimuliError> {
    let bytes = std::fs::read(path).map_err(|error| StimuliError::Unreadable {
        path: path.to_path_buf(),
        error,
    })?;
    Ok(crate::protocol::sha256_hex(&bytes))
}
