//! The experiment's records, schema `lsmdp-recognition/1` (RECOGNITION.md
//! §7): one JSON line per (scenario, video level, target, model) with the
//! whole posterior series, appended and synced line by line so a killed run
//! loses at most the line being written.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::observe::{Reading, Rows};
use crate::protocol::{CHECKPOINTS, GOALS, Model, Robot, TYPES};
use crate::stimuli::Truth;

/// The schema name in every record.
pub const SCHEMA: &str = "lsmdp-recognition/1";

/// Each robot's level in the video.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Levels {
    /// Yellow's.
    pub yellow: u8,
    /// Red's.
    pub red: u8,
}

impl Levels {
    /// The level of `robot`.
    pub fn of(&self, robot: Robot) -> u8 {
        match robot {
            Robot::Yellow => self.yellow,
            Robot::Red => self.red,
        }
    }
}

/// Who answered for the LSMDP.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObserverInfo {
    /// `matched`, `robot` or `level:N`.
    pub mode: String,
    /// Its level.
    pub level: u8,
    /// The seat it watched from.
    pub seat: Robot,
    /// Whether its belief is the other robot's own recorded belief.
    pub same_as_robot_belief: bool,
}

/// The episode a record is about.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRef {
    /// `s077-v2`.
    pub id: String,
    /// Ticks played, T.
    pub steps: u32,
    /// Its clash-draw seed.
    pub seed: u64,
    /// Why it ended.
    pub end: world::EndReason,
    /// Its record, relative to the output folder.
    pub record: String,
    /// The record's SHA-256.
    pub record_sha256: String,
}

/// The posterior series, t = 0..=T.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// `0..=T`.
    pub t: Vec<u32>,
    /// Per grounding goal (or `*` when not grounded), one row of five per tick.
    pub interaction: BTreeMap<String, Vec<[f64; 5]>>,
    /// `P_t(none)`.
    pub p_none: Vec<f64>,
    /// `P_t(g ∈ G̃)` per goal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_marginal: Option<BTreeMap<String, Vec<f64>>>,
    /// `P_t(G̃ = pair)` for tree+fire, tree+saw, fire+saw.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_pair: Option<Vec<[f64; 3]>>,
}

/// The key of an ungrounded model's one row.
pub const UNGROUNDED: &str = "*";

impl Series {
    /// The series of `readings`, one per tick from t = 0.
    pub fn of(readings: &[Reading]) -> Series {
        let grounded = matches!(readings.first().map(|r| &r.interaction), Some(Rows::Grounded(_)));
        let interaction = if grounded {
            GOALS
                .iter()
                .map(|g| (g.name().to_string(), readings.iter().map(|r| r.row(*g)).collect()))
                .collect()
        } else {
            BTreeMap::from([(
                UNGROUNDED.to_string(),
                readings.iter().map(|r| r.row(GOALS[0])).collect(),
            )])
        };
        let goal_marginal = readings.iter().all(|r| r.goal_marginal.is_some()).then(|| {
            GOALS
                .iter()
                .map(|g| {
                    let col = readings.iter().map(|r| r.goal_marginal.expect("checked")[g.index()]);
                    (g.name().to_string(), col.collect())
                })
                .collect()
        });
        let goal_pair = readings.iter().map(|r| r.goal_pair).collect::<Option<Vec<[f64; 3]>>>();
        Series {
            t: (0..readings.len() as u32).collect(),
            interaction,
            p_none: readings.iter().map(|r| r.p_none).collect(),
            goal_marginal,
            goal_pair,
        }
    }

    /// The row a slot on `goal` reads at tick `t`.
    pub fn row(&self, goal: &str, t: u32) -> Option<&[f64; 5]> {
        let rows = self
            .interaction
            .get(goal)
            .or_else(|| self.interaction.get(UNGROUNDED))?;
        rows.get(t as usize)
    }
}

/// The ticks read out: p25, p50, p75 and final.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Readouts {
    /// At 25 %.
    pub p25: u32,
    /// At 50 %.
    pub p50: u32,
    /// At 75 %.
    pub p75: u32,
    /// At T.
    #[serde(rename = "final")]
    pub last: u32,
}

impl Readouts {
    /// `t_k = max(1, round_half_up(k·T/4))`, k = 1..4.
    pub fn of(steps: u32) -> Readouts {
        let at = |f: f64| ((f * f64::from(steps) + 0.5).floor() as u32).max(1);
        Readouts {
            p25: at(CHECKPOINTS[0]),
            p50: at(CHECKPOINTS[1]),
            p75: at(CHECKPOINTS[2]),
            last: at(CHECKPOINTS[3]),
        }
    }

    /// The four, in order.
    pub fn ticks(&self) -> [u32; 4] {
        [self.p25, self.p50, self.p75, self.last]
    }
}

/// What a record cost to make.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cost {
    /// Solve requests made.
    pub solves: usize,
    /// Of those, answered from the cache.
    pub cache_hits: usize,
    /// Seconds taken.
    pub wall_s: f64,
}

impl Cost {
    /// Nothing solved, no time: a record read off another record.
    pub const NONE: Cost = Cost {
        solves: 0,
        cache_hits: 0,
        wall_s: 0.0,
    };
}

/// One record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    /// [`SCHEMA`].
    pub schema: String,
    /// The scenario id.
    pub scenario: u32,
    /// The video level L.
    pub video_level: u8,
    /// Both robots' levels.
    pub levels: Levels,
    /// Whose interactions are read.
    pub target: Robot,
    /// The other robot.
    pub other: Robot,
    /// The model.
    pub model: Model,
    /// The LSMDP's observer (none for the baselines).
    pub observer: Option<ObserverInfo>,
    /// Whether each goal has its own row.
    pub grounded_output: bool,
    /// The episode.
    pub episode: EpisodeRef,
    /// The target's truth.
    pub truth: Truth,
    /// [`TYPES`] by name.
    pub types: Vec<String>,
    /// [`GOALS`] by name.
    pub goals: Vec<String>,
    /// The posterior series.
    pub series: Series,
    /// The readout ticks.
    pub readouts: Readouts,
    /// What it cost.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost: Option<Cost>,
}

/// What identifies a record: (scenario, video level, target, model).
pub type Key = (u32, u8, Robot, Model);

impl Record {
    /// Its key.
    pub fn key(&self) -> Key {
        (self.scenario, self.video_level, self.target, self.model)
    }

    /// Checks what a record promises: the schema, the orders, one row of
    /// five finite non-negative numbers summing to 1 ± 1e-6 per tick 0..=T,
    /// and the readout ticks of T.
    pub fn check(&self) -> Result<(), RecordProblem> {
        if self.schema != SCHEMA {
            return Err(RecordProblem::Schema(self.schema.clone()));
        }
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        if self.types != names(&TYPES.map(|k| k.name())) || self.goals != names(&GOALS.map(|g| g.name())) {
            return Err(RecordProblem::Order);
        }
        if self.levels.yellow != crate::protocol::robot_levels(self.video_level)[0]
            || self.levels.red != crate::protocol::robot_levels(self.video_level)[1]
        {
            return Err(RecordProblem::Levels {
                levels: self.levels,
                video_level: self.video_level,
            });
        }
        if self.other != self.target.other() {
            return Err(RecordProblem::Other);
        }
        let keys: Vec<&str> = self.series.interaction.keys().map(String::as_str).collect();
        let expected: Vec<&str> = if self.grounded_output {
            let mut goals: Vec<&str> = GOALS.iter().map(|g| g.name()).collect();
            goals.sort();
            goals
        } else {
            vec![UNGROUNDED]
        };
        if keys != expected {
            let owned = |v: Vec<&str>| v.into_iter().map(String::from).collect();
            return Err(RecordProblem::Rows {
                keys: owned(keys),
                expected: owned(expected),
            });
        }
        let len = self.episode.steps as usize + 1;
        if !self.series.t.iter().copied().eq(0..len as u32) {
            return Err(RecordProblem::Ticks);
        }
        let lengths_ok = self
            .series
            .goal_marginal
            .as_ref()
            .is_none_or(|m| m.values().all(|v| v.len() == len))
            && self.series.goal_pair.as_ref().is_none_or(|v| v.len() == len);
        if !lengths_ok {
            return Err(RecordProblem::GoalSeries { len });
        }
        if self.series.t.len() != len || self.series.p_none.len() != len {
            return Err(RecordProblem::SeriesLength {
                ticks: self.series.t.len(),
                steps: self.episode.steps,
            });
        }
        for (goal, rows) in &self.series.interaction {
            if rows.len() != len {
                return Err(RecordProblem::RowLength {
                    goal: goal.clone(),
                    ticks: rows.len(),
                    len,
                });
            }
            for (t, row) in rows.iter().enumerate() {
                let sum: f64 = row.iter().sum();
                if row.iter().any(|x| !x.is_finite() || *x < 0.0) || (sum - 1.0).abs() > 1e-6 {
                    return Err(RecordProblem::NotDistribution {
                        goal: goal.clone(),
                        t,
                        row: *row,
                    });
                }
            }
        }
        if self.readouts != Readouts::of(self.episode.steps) {
            return Err(RecordProblem::Readouts);
        }
        Ok(())
    }
}

/// What [`Record::check`] finds wrong with a record: the promise of the
/// schema it breaks.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RecordProblem {
    /// Another schema's record.
    #[error("schema `{0}`, expected `{SCHEMA}`")]
    Schema(String),
    /// Types or goals listed in another order.
    #[error("types or goals not in the canonical order")]
    Order,
    /// Levels that are not the video level's.
    #[error("levels {levels:?} do not follow from video level {video_level}")]
    Levels {
        /// The levels recorded.
        levels: Levels,
        /// The video level recorded.
        video_level: u8,
    },
    /// `other` names the target.
    #[error("`other` is the target itself")]
    Other,
    /// Rows of other goals than the record's grounding promises.
    #[error("interaction rows {keys:?}, expected {expected:?}")]
    Rows {
        /// The rows recorded.
        keys: Vec<String>,
        /// The rows expected.
        expected: Vec<String>,
    },
    /// A tick list other than `0..=T`.
    #[error("series ticks are not 0..=T")]
    Ticks,
    /// Goal series of another length than the episode's.
    #[error("goal series not of {len} ticks")]
    GoalSeries {
        /// The length expected, T + 1.
        len: usize,
    },
    /// A series of another length than the episode's.
    #[error("series of {ticks} ticks for an episode of {steps}")]
    SeriesLength {
        /// The series' ticks.
        ticks: usize,
        /// The episode's T.
        steps: u32,
    },
    /// A row of another length than the episode's.
    #[error("row `{goal}` has {ticks} ticks, expected {len}")]
    RowLength {
        /// The row's goal.
        goal: String,
        /// Its ticks.
        ticks: usize,
        /// The length expected, T + 1.
        len: usize,
    },
    /// A row that is not a probability distribution.
    #[error("row `{goal}` at t = {t} is not a distribution: {row:?}")]
    NotDistribution {
        /// The row's goal.
        goal: String,
        /// The tick.
        t: usize,
        /// The row.
        row: [f64; 5],
    },
    /// Readout ticks that are not the episode's.
    #[error("readout ticks do not follow from the episode's length")]
    Readouts,
}

/// Why a file of JSON lines (records, an index) could not be read or
/// appended to. [`RecordError::is_bad_input`] tells a file that is not what
/// it should be from a write that failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file exists but cannot be read.
    #[error("{}: cannot read: {error}", .path.display())]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A whole line that is not a value of the file's kind.
    #[error("{}:{line}: not a record of this kind: {error}", .path.display())]
    NotOfKind {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: usize,
        /// What the JSON reader said.
        error: serde_json::Error,
    },
    /// A record that breaks a promise of the schema.
    #[error("{}:{line}: {problem}", .path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: usize,
        /// What is wrong.
        problem: RecordProblem,
    },
    /// A second record of a key the file has already.
    #[error("{}:{line}: a second record of the same key", .path.display())]
    Repeated {
        /// The file.
        path: PathBuf,
        /// The 1-based line of the second.
        line: usize,
    },
    /// The file cannot be opened to append to.
    #[error("{}: cannot open for appending: {error}", .path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A cut-off last line cannot be dropped.
    #[error("{}: {error}", .path.display())]
    Truncate {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A line cannot be written as JSON.
    #[error("{}: {error}", .path.display())]
    Serialize {
        /// The file.
        path: PathBuf,
        /// What the JSON writer said.
        error: serde_json::Error,
    },
    /// Lines cannot be written or synced.
    #[error("{}: cannot write: {error}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
}

impl RecordError {
    /// Whether the file is at fault (it cannot be read, or is not what it
    /// should be: bad input) rather than a write that failed (a failure).
    pub fn is_bad_input(&self) -> bool {
        match self {
            RecordError::Unreadable { .. }
            | RecordError::NotOfKind { .. }
            | RecordError::Invalid { .. }
            | RecordError::Repeated { .. } => true,
            RecordError::Open { .. }
            | RecordError::Truncate { .. }
            | RecordError::Serialize { .. }
            | RecordError::Write { .. } => false,
        }
    }
}

/// The records of a file, checked; a last line cut off by a kill is
/// dropped and reported as the byte length of the whole lines.
pub struct RecordFile {
    /// The records, in file order.
    pub records: Vec<Record>,
    /// Bytes of the whole lines.
    pub whole_bytes: u64,
}

impl RecordFile {
    /// Reads `path` (an absent file has no records).
    pub fn read(path: &Path) -> Result<RecordFile, RecordError> {
        let (records, whole_bytes) = read_lines::<Record>(path)?;
        let mut seen = BTreeSet::new();
        for (n, record) in records.iter().enumerate() {
            record.check().map_err(|problem| RecordError::Invalid {
                path: path.to_path_buf(),
                line: n + 1,
                problem,
            })?;
            if !seen.insert(record.key()) {
                return Err(RecordError::Repeated {
                    path: path.to_path_buf(),
                    line: n + 1,
                });
            }
        }
        Ok(RecordFile { records, whole_bytes })
    }
}

/// Appends lines to a JSONL file, each batch written at once and synced.
pub struct Appender {
    file: File,
    path: PathBuf,
}

impl Appender {
    /// Opens `path` for appending, first cutting it to `keep` bytes (dropping
    /// a line a kill cut off).
    pub fn open(path: &Path, keep: u64) -> Result<Appender, RecordError> {
        let path = path.to_path_buf();
        let file = match OpenOptions::new().create(true).append(true).open(&path) {
            Ok(file) => file,
            Err(error) => return Err(RecordError::Open { path, error }),
        };
        if let Err(error) = file.set_len(keep) {
            return Err(RecordError::Truncate { path, error });
        }
        Ok(Appender { file, path })
    }

    /// Writes `lines` (each one JSON value) in one write, then syncs.
    pub fn append<T: Serialize>(&mut self, lines: &[T]) -> Result<(), RecordError> {
        let mut bytes = Vec::new();
        for line in lines {
            serde_json::to_writer(&mut bytes, line).map_err(|error| RecordError::Serialize {
                path: self.path.clone(),
                error,
            })?;
            bytes.push(b'\n');
        }
        self.file
            .write_all(&bytes)
            .and_then(|()| self.file.sync_data())
            .map_err(|error| RecordError::Write {
                path: self.path.clone(),
                error,
            })
    }
}

/// The whole lines of a JSONL file of `T` (absent: none), with their bytes.
pub fn read_lines<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<(Vec<T>, u64), RecordError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((Vec::new(), 0)),
        Err(error) => {
            return Err(RecordError::Unreadable {
                path: path.to_path_buf(),
                error,
            });
        }
    };
    let mut out = Vec::new();
    let mut bytes = 0u64;
    for (n, line) in text.split_inclusive('\n').enumerate() {
        if !line.ends_with('\n') {
            break;
        }
        out.push(serde_json::from_str(line).map_err(|error| RecordError::NotOfKind {
            path: path.to_path_buf(),
            line: n + 1,
            error,
        })?);
        bytes += line.len() as u64;
    }
    Ok((out, bytes))
}
