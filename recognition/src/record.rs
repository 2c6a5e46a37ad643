//! The experiment's records, schema `lsmdp-recognition/1` (RECOGNITION.md
//! §7): one JSON line per (scenario, video level, target, model) with the
//! whole posterior series, appended and synced line by line so a killed run
//! loses at most the line being written.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;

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
    pub fn check(&self) -> Result<(), String> {
        if self.schema != SCHEMA {
            return Err(format!("schema `{}`, expected `{SCHEMA}`", self.schema));
        }
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        if self.types != names(&TYPES.map(|k| k.name())) || self.goals != names(&GOALS.map(|g| g.name())) {
            return Err("types or goals not in the canonical order".into());
        }
        if self.levels.yellow != crate::protocol::robot_levels(self.video_level)[0]
            || self.levels.red != crate::protocol::robot_levels(self.video_level)[1]
        {
            return Err(format!(
                "levels {:?} do not follow from video level {}",
                self.levels, self.video_level
            ));
        }
        if self.other != self.target.other() {
            return Err("`other` is the target itself".into());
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
            return Err(format!("interaction rows {keys:?}, expected {expected:?}"));
        }
        let len = self.episode.steps as usize + 1;
        if !self.series.t.iter().copied().eq(0..len as u32) {
            return Err("series ticks are not 0..=T".into());
        }
        let lengths_ok = self
            .series
            .goal_marginal
            .as_ref()
            .is_none_or(|m| m.values().all(|v| v.len() == len))
            && self.series.goal_pair.as_ref().is_none_or(|v| v.len() == len);
        if !lengths_ok {
            return Err(format!("goal series not of {len} ticks"));
        }
        if self.series.t.len() != len || self.series.p_none.len() != len {
            return Err(format!(
                "series of {} ticks for an episode of {}",
                self.series.t.len(),
                self.episode.steps
            ));
        }
        for (goal, rows) in &self.series.interaction {
            if rows.len() != len {
                return Err(format!("row `{goal}` has {} ticks, expected {len}", rows.len()));
            }
            for (t, row) in rows.iter().enumerate() {
                let sum: f64 = row.iter().sum();
                if row.iter().any(|x| !x.is_finite() || *x < 0.0) || (sum - 1.0).abs() > 1e-6 {
                    return Err(format!("row `{goal}` at t = {t} is not a distribution: {row:?}"));
                }
            }
        }
        if self.readouts != Readouts::of(self.episode.steps) {
            return Err("readout ticks do not follow from the episode's length".into());
        }
        Ok(())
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
    pub fn read(path: &Path) -> Result<RecordFile, String> {
        let (records, whole_bytes) = read_lines::<Record>(path)?;
        let mut seen = BTreeSet::new();
        for (n, record) in records.iter().enumerate() {
            let at = format!("{}:{}", path.display(), n + 1);
            record.check().map_err(|e| format!("{at}: {e}"))?;
            if !seen.insert(record.key()) {
                return Err(format!("{at}: a second record of the same key"));
            }
        }
        Ok(RecordFile { records, whole_bytes })
    }
}

/// Appends lines to a JSONL file, each batch written at once and synced.
pub struct Appender {
    file: File,
    name: String,
}

impl Appender {
    /// Opens `path` for appending, first cutting it to `keep` bytes (dropping
    /// a line a kill cut off).
    pub fn open(path: &Path, keep: u64) -> Result<Appender, String> {
        let name = path.display().to_string();
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| format!("{name}: cannot open for appending: {e}"))?;
        file.set_len(keep).map_err(|e| format!("{name}: {e}"))?;
        Ok(Appender { file, name })
    }

    /// Writes `lines` (each one JSON value) in one write, then syncs.
    pub fn append<T: Serialize>(&mut self, lines: &[T]) -> Result<(), String> {
        let mut bytes = Vec::new();
        for line in lines {
            serde_json::to_writer(&mut bytes, line).map_err(|e| format!("{}: {e}", self.name))?;
            bytes.push(b'\n');
        }
        self.file
            .write_all(&bytes)
            .and_then(|()| self.file.sync_data())
            .map_err(|e| format!("{}: cannot write: {e}", self.name))
    }
}

/// The whole lines of a JSONL file of `T` (absent: none), with their bytes.
pub fn read_lines<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<(Vec<T>, u64), String> {
    let name = path.display();
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((Vec::new(), 0)),
        Err(e) => return Err(format!("{name}: cannot read: {e}")),
    };
    let mut out = Vec::new();
    let mut bytes = 0u64;
    for (n, line) in text.split_inclusive('\n').enumerate() {
        if !line.ends_with('\n') {
            break;
        }
        out.push(serde_json::from_str(line).map_err(|e| format!("{name}:{}: not a record of this kind: {e}", n + 1))?);
        bytes += line.len() as u64;
    }
    Ok((out, bytes))
}
