//! The episode record: JSON Lines, one header line then one line per tick,
//! written and flushed as the episode runs so a crash loses at most the tick
//! in flight. `lsmdp play` and the world process write the same format.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::end::{EndReason, EndRule};
use crate::goal::Goal;
use crate::scenario::InteractionKind;

/// The version of the record format, in every header.
pub const RECORD_VERSION: u32 = 1;

/// Why a record could not be read, resumed or written: the file (and line)
/// and what is wrong, in one line.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The record file could not be read.
    #[error("{path}: cannot read the record: {error}")]
    Unreadable {
        /// The record's path.
        path: PathBuf,
        /// What reading it said.
        error: std::io::Error,
    },
    /// The record a restarted world is to go on from could not be read.
    #[error("{path}: cannot read the record to resume: {error}")]
    UnreadableToResume {
        /// The record's path.
        path: PathBuf,
        /// What reading it said.
        error: std::io::Error,
    },
    /// A record to be started afresh could not be created.
    #[error("{path}: {error}")]
    Create {
        /// The record's path.
        path: PathBuf,
        /// What creating it said.
        error: std::io::Error,
    },
    /// A line could not be written to the record.
    #[error("{path}: cannot write the record: {error}")]
    Write {
        /// The record's path.
        path: PathBuf,
        /// What writing said.
        error: std::io::Error,
    },
    /// The record to resume has another episode's header.
    #[error("{path}:1: the record is of another episode; not resuming it")]
    OtherEpisode {
        /// The record's path.
        path: PathBuf,
    },
    /// The record to resume could not be opened for appending.
    #[error("{path}: cannot reopen the record: {error}")]
    Reopen {
        /// The record's path.
        path: PathBuf,
        /// What opening it said.
        error: std::io::Error,
    },
    /// A line cut off mid-write could not be cut from the record.
    #[error("{path}: cannot drop a cut-off line: {error}")]
    DropCutLine {
        /// The record's path.
        path: PathBuf,
        /// What truncating it said.
        error: std::io::Error,
    },
    /// The record holds not even a whole header line.
    #[error("{path}: no header line")]
    NoHeader {
        /// The record's path.
        path: PathBuf,
    },
    /// A line that is not a header (line 1) or a tick.
    #[error("{name}:{line}: not a record line: {error}")]
    NotALine {
        /// The record's name in errors.
        name: String,
        /// The 1-based line.
        line: usize,
        /// What parsing it said.
        error: LineFault,
    },
    /// A tick line out of order.
    #[error("{name}:{line}: tick {tick} where {due} was due")]
    OutOfOrder {
        /// The record's name in errors.
        name: String,
        /// The 1-based line.
        line: usize,
        /// The tick the line holds.
        tick: u32,
        /// The tick due on that line.
        due: usize,
    },
    /// A tick line after the line that ended the episode.
    #[error("{name}:{line}: tick {tick} follows the tick the episode ended at")]
    AfterTheEnd {
        /// The record's name in errors.
        name: String,
        /// The 1-based line.
        line: usize,
        /// The tick the line holds.
        tick: usize,
    },
    /// A line of a record to compare that is not JSON.
    #[error("line {line}: not a record line: {error}")]
    NotComparable {
        /// The 1-based line.
        line: usize,
        /// What parsing it said.
        error: LineFault,
    },
    /// The parameters a launcher handed a world process are not [`Parameters`].
    #[error("not record parameters: {0}")]
    NotParameters(serde_json::Error),
}

/// Why a record line is not one, in a reader's words: serde's message
/// without its "at line 1" (a record line is one line of JSON), and what a
/// cut-short or run-on line is.
#[derive(Debug)]
pub struct LineFault(pub serde_json::Error);

impl std::fmt::Display for LineFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let column = self.0.column();
        let text = self.0.to_string();
        let what = text
            .strip_suffix(&format!(" at line {} column {column}", self.0.line()))
            .unwrap_or(&text);
        let what = &crate::input_error::plain_expected(what);
        match self.0.classify() {
            serde_json::error::Category::Eof => write!(f, "the line ends before its JSON does (cut short?)"),
            serde_json::error::Category::Syntax if what == "trailing characters" => {
                write!(f, "text after its JSON object, at column {column}")
            }
            serde_json::error::Category::Syntax => write!(f, "not JSON at column {column}: {what}"),
            serde_json::error::Category::Data | serde_json::error::Category::Io => {
                write!(f, "{what} (column {column})")
            }
        }
    }
}

impl std::error::Error for LineFault {}

/// The first line: what was run, with which parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Always `"header"`.
    pub kind: String,
    /// [`RECORD_VERSION`].
    pub record_version: u32,
    /// The program that wrote it and its version.
    pub writer: String,
    /// The scenario's name.
    pub scenario: String,
    /// Where the layout came from.
    pub layout: String,
    /// Reasoning levels, yellow then red.
    pub levels: [u8; 2],
    /// Each robot's goals.
    pub goals: [Vec<String>; 2],
    /// Each robot's grounded interactions, `TYPE@GOAL`.
    pub social: [Vec<String>; 2],
    /// Ticks asked for: the cap.
    pub ticks: u32,
    /// When the episode ends before the cap (records written before the
    /// rule were of fixed length).
    #[serde(default = "EndRule::fixed")]
    pub end_rule: EndRule,
    /// The seed of the clash draws.
    pub seed: u64,
    /// Planner and model parameters.
    pub parameters: Parameters,
}

/// The numbers that shape the plans.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Parameters {
    /// Discount γ.
    pub gamma: f32,
    /// Boltzmann β of modelled robots.
    pub beta: f32,
    /// Cost of a move.
    pub move_cost: f32,
    /// Value-iteration tolerance.
    pub tol: f32,
    /// Value-iteration sweep cap.
    pub max_sweeps: u32,
    /// Pruning threshold on posteriors.
    pub prune_threshold: f64,
    /// Hypotheses kept per node at most.
    pub top_k: u64,
    /// The solver backend.
    pub backend: String,
}

/// One tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tick {
    /// Tick number, from 0.
    pub tick: u32,
    /// The state the robots acted in, `x0,y0,x1,y1,xw,yw,xl,yl`.
    pub state: [u8; 8],
    /// The joint action, yellow then red.
    pub actions: [u8; 2],
    /// Whether the world used a default (stay) for a robot that did not answer.
    pub defaulted: [bool; 2],
    /// The state after the tick.
    pub next_state: [u8; 8],
    /// Whether the moves clashed (the world drew one side).
    pub clash: bool,
    /// Each robot's belief about the other after this tick (none at level 0).
    pub beliefs: [Option<Belief>; 2],
    /// Each robot's solve requests this tick.
    pub solves: [Solves; 2],
    /// On the episode's last tick only: why it ended there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<EndReason>,
}

impl Tick {
    /// The line of `tick`, played on `layout` with `actions` (those
    /// `defaulted` imposed by the world) as `outcome`, with each robot's
    /// belief and solves after it: the one way `play` and the world write it.
    pub fn played(
        tick: u32,
        layout: &crate::Layout,
        actions: [crate::Action; 2],
        defaulted: [bool; 2],
        outcome: &crate::TickOutcome,
        beliefs: [Option<Belief>; 2],
        solves: [Solves; 2],
    ) -> Tick {
        Tick {
            tick,
            state: layout.state_flat(&outcome.before),
            actions: actions.map(|a| a as u8),
            defaulted,
            next_state: layout.state_flat(&outcome.outcome.state),
            clash: outcome.clash,
            beliefs,
            solves,
            end: None,
        }
    }

    /// The line with `end`: set on the episode's last tick.
    pub fn ending(self, end: Option<EndReason>) -> Tick {
        Tick { end, ..self }
    }
}

/// A belief's marginals, by name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Belief {
    /// `P(g ∈ G̃)` per goal.
    pub goals: BTreeMap<String, f64>,
    /// Per grounding goal, the distribution over interaction types.
    pub interactions: BTreeMap<String, BTreeMap<String, f64>>,
    /// Hypotheses still held.
    pub held: usize,
}

impl Belief {
    /// Names the marginals' entries (goals in [`Goal::ALL`] order, types in
    /// [`InteractionKind::ALL`] order).
    pub fn from_marginals(goals: [f64; 3], interactions: [[f64; 6]; 3], held: usize) -> Belief {
        let goal_map = Goal::ALL
            .iter()
            .map(|g| (g.name().to_string(), goals[g.index()]))
            .collect();
        let interactions = Goal::ALL
            .iter()
            .map(|g| {
                let row = InteractionKind::ALL
                    .iter()
                    .map(|k| (k.name().to_string(), interactions[g.index()][k.index()]))
                    .collect();
                (g.name().to_string(), row)
            })
            .collect();
        Belief {
            goals: goal_map,
            interactions,
            held,
        }
    }
}

/// Solve counts of one robot in one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Solves {
    /// Requests made.
    pub asked: usize,
    /// Of those, answered from the solver's cache.
    pub cached: usize,
}

impl std::ops::Add for Solves {
    type Output = Solves;
    fn add(self, other: Solves) -> Solves {
        Solves {
            asked: self.asked + other.asked,
            cached: self.cached + other.cached,
        }
    }
}

/// Writes a record line by line, flushing each.
pub struct RecordWriter {
    out: BufWriter<File>,
}

impl RecordWriter {
    /// Creates (or truncates) `path` and writes the header.
    pub fn create(path: &Path, header: &Header) -> std::io::Result<RecordWriter> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let mut writer = RecordWriter {
            out: BufWriter::new(File::create(path)?),
        };
        writer.line(header)?;
        Ok(writer)
    }

    /// Reopens the record a world that died was writing, to go on from it:
    /// its header must be `header`; every complete tick line is kept and
    /// returned, a line cut off mid-write is dropped, and later ticks are
    /// appended. A record that does not exist yet, or holds no whole line, is
    /// created.
    pub fn resume(path: &Path, header: &Header) -> Result<(RecordWriter, Vec<Tick>), RecordError> {
        let at = || path.to_path_buf();
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(error) => return Err(RecordError::UnreadableToResume { path: at(), error }),
        };
        let Some(found) = WholeRecord::parse(&text, &path.display().to_string())? else {
            let writer =
                RecordWriter::create(path, header).map_err(|error| RecordError::Create { path: at(), error })?;
            return Ok((writer, Vec::new()));
        };
        if &found.header != header {
            return Err(RecordError::OtherEpisode { path: at() });
        }
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|error| RecordError::Reopen { path: at(), error })?;
        file.set_len(found.bytes as u64)
            .map_err(|error| RecordError::DropCutLine { path: at(), error })?;
        Ok((
            RecordWriter {
                out: BufWriter::new(file),
            },
            found.ticks,
        ))
    }

    /// Appends one tick and flushes it to the file.
    pub fn tick(&mut self, tick: &Tick) -> std::io::Result<()> {
        self.line(tick)
    }

    fn line<T: Serialize>(&mut self, value: &T) -> std::io::Result<()> {
        serde_json::to_writer(&mut self.out, value)?;
        self.out.write_all(b"\n")?;
        self.out.flush()
    }
}

impl Header {
    /// The header of `episode`, planned with `parameters`.
    pub fn new(episode: &crate::ResolvedEpisode, parameters: Parameters) -> Header {
        let robots = &episode.scenario.robots;
        Header {
            kind: "header".into(),
            record_version: RECORD_VERSION,
            writer: format!("lsmdp {}", env!("CARGO_PKG_VERSION")),
            scenario: episode.scenario.name.clone(),
            layout: episode.layout_origin.clone(),
            levels: [robots[0].level, robots[1].level],
            goals: robots
                .each_ref()
                .map(|r| r.goals.iter().map(|g| g.to_string()).collect()),
            social: robots
                .each_ref()
                .map(|r| r.social.iter().map(|g| g.to_string()).collect()),
            ticks: episode.ticks,
            end_rule: episode.end,
            seed: episode.seed,
            parameters,
        }
    }
}

/// The whole lines of a record that may still be being written (or was cut
/// off by a kill): its header and its complete ticks.
pub struct WholeRecord {
    /// The first line.
    pub header: Header,
    /// Every complete tick line, in order from tick 0.
    pub ticks: Vec<Tick>,
    /// The bytes those lines take: where a cut-off line begins.
    pub bytes: usize,
}

impl WholeRecord {
    /// Reads the record at `path`.
    pub fn read(path: &Path) -> Result<WholeRecord, RecordError> {
        let text = std::fs::read_to_string(path).map_err(|error| RecordError::Unreadable {
            path: path.to_path_buf(),
            error,
        })?;
        WholeRecord::parse(&text, &path.display().to_string())?.ok_or_else(|| RecordError::NoHeader {
            path: path.to_path_buf(),
        })
    }

    /// The whole lines of `text` (`None` when it has not even a whole
    /// header); `name` names it in errors, with the line.
    pub fn parse(text: &str, name: &str) -> Result<Option<WholeRecord>, RecordError> {
        let mut lines = text.split_inclusive('\n').filter(|l| l.ends_with('\n'));
        let Some(first) = lines.next() else {
            return Ok(None);
        };
        let bad = |line: usize, error: serde_json::Error| RecordError::NotALine {
            name: name.to_string(),
            line,
            error: LineFault(error),
        };
        let header: Header = serde_json::from_str(first).map_err(|e| bad(1, e))?;
        let mut record = WholeRecord {
            header,
            ticks: Vec::new(),
            bytes: first.len(),
        };
        for (k, line) in lines.enumerate() {
            let tick: Tick = serde_json::from_str(line).map_err(|e| bad(k + 2, e))?;
            if tick.tick as usize != k {
                return Err(RecordError::OutOfOrder {
                    name: name.to_string(),
                    line: k + 2,
                    tick: tick.tick,
                    due: k,
                });
            }
            if record.ticks.last().is_some_and(|t: &Tick| t.end.is_some()) {
                return Err(RecordError::AfterTheEnd {
                    name: name.to_string(),
                    line: k + 2,
                    tick: k,
                });
            }
            record.ticks.push(tick);
            record.bytes += line.len();
        }
        Ok(Some(record))
    }
}

/// A record's lines, parsed, with the solver-cache hit counts taken out: which
/// robot's request reaches a shared solver first (and so is the one not
/// answered from its cache) depends on timing between processes. Everything
/// else — header, states, actions, beliefs, solves asked — is deterministic,
/// so two runs of one episode compare equal on these.
pub fn comparable(record: &str) -> Result<Vec<serde_json::Value>, RecordError> {
    record
        .lines()
        .enumerate()
        .map(|(n, l)| {
            let mut v: serde_json::Value = serde_json::from_str(l).map_err(|error| RecordError::NotComparable {
                line: n + 1,
                error: LineFault(error),
            })?;
            if let Some(solves) = v.get_mut("solves").and_then(|s| s.as_array_mut()) {
                for s in solves {
                    s.as_object_mut().map(|o| o.remove("cached"));
                }
            }
            Ok(v)
        })
        .collect()
}

/// Parses [`Parameters`] from the JSON a launcher hands a world process.
pub fn parse_parameters(text: &str) -> Result<Parameters, RecordError> {
    serde_json::from_str(text).map_err(RecordError::NotParameters)
}
