//! A record opened to be looked at: its header, its complete ticks and the
//! layout it was played on. A record cut off by a kill still opens, up to its
//! last complete tick, and says so; one from a newer format, or a file that
//! is no record, is refused with the file and line.

use std::path::{Path, PathBuf};

use std::collections::BTreeMap;

use world::entity::ROBOT_NAMES;
use world::record::{Belief, Header, RECORD_VERSION, RecordError, Tick, WholeRecord};
use world::{Goal, InputError, InteractionKind, Layout, StateError};

use crate::mcap_record::McapRecordError;

/// What the built-in default layout is called in a record's header.
const BUILTIN_SMALL: &str = "built-in small";

/// Why a file is no record this build can show: the file, the line where
/// known, and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// An MCAP file that is not one of ours.
    #[error(transparent)]
    Mcap(#[from] McapRecordError),
    /// Neither text nor MCAP.
    #[error("{path}: not a record (not UTF-8 text, not MCAP)")]
    NotText {
        /// The file's path.
        path: PathBuf,
    },
    /// An empty file.
    #[error("{name}: empty; not a record")]
    Empty {
        /// The record's name in errors.
        name: String,
    },
    /// A first line that is not JSON.
    #[error("{name}:1: not a record (not a JSON line: {error})")]
    NotJson {
        /// The record's name in errors.
        name: String,
        /// What parsing it said.
        error: serde_json::Error,
    },
    /// A header of a newer record format.
    #[error(
        "{name}:1: record format version {version} is newer than this build's ({})",
        RECORD_VERSION
    )]
    Newer {
        /// The record's name in errors.
        name: String,
        /// The header's format version.
        version: u64,
    },
    /// A first line that is JSON but no header.
    #[error("{name}:1: not a record header (no record_version)")]
    NoVersion {
        /// The record's name in errors.
        name: String,
    },
    /// A file that cannot be read, or lines that are not a record's.
    #[error(transparent)]
    Lines(#[from] RecordError),
    /// Not even the header line is whole.
    #[error("{name}:1: no whole header line")]
    NoWholeHeader {
        /// The record's name in errors.
        name: String,
    },
    /// More ticks than the header planned.
    #[error("{name}:{line}: tick {planned} is past the header's {planned} ticks")]
    PastTheHeader {
        /// The record's name in errors.
        name: String,
        /// The 1-based line of the first tick too many.
        line: usize,
        /// The ticks the header planned.
        planned: usize,
    },
    /// A belief that cannot be drawn.
    #[error("{name}:{line}: {robot}'s belief: {fault}")]
    Belief {
        /// The record's name in errors.
        name: String,
        /// The 1-based line.
        line: usize,
        /// The robot whose belief it is.
        robot: &'static str,
        /// What is wrong with it.
        fault: &'static str,
    },
    /// An action index that is none of the five.
    #[error("{name}:{line}: {robot}'s action {action} is none of 0..=4 (stay, up, down, left, right)")]
    Action {
        /// The record's name in errors.
        name: String,
        /// The 1-based line.
        line: usize,
        /// The robot whose action it is.
        robot: &'static str,
        /// The index written.
        action: u8,
    },
    /// The layout given with `--layout` could not be loaded.
    #[error("--layout: {0}")]
    Layout(InputError),
    /// The layout the header names could not be loaded.
    #[error("{record}: the record's layout: {error} (give it with --layout)")]
    HeaderLayout {
        /// The record's path.
        record: PathBuf,
        /// What loading the layout said.
        error: InputError,
    },
    /// A layout given for the record that is not the one its header names.
    #[error(
        "{}: played on layout {header} ({header_size}); --layout {} is another ({given_size})",
        .path.display(), .given.display()
    )]
    OtherLayout {
        /// The record's path.
        path: PathBuf,
        /// The layout its header names.
        header: String,
        /// That layout's width x height.
        header_size: String,
        /// The layout given.
        given: PathBuf,
        /// Its width x height.
        given_size: String,
    },
    /// A state that does not fit the layout.
    #[error("{path}:{line}: {error} on its layout")]
    OffLayout {
        /// The record's path.
        path: PathBuf,
        /// The 1-based line.
        line: usize,
        /// Why the state does not fit.
        error: StateError,
    },
}

/// An episode record read for rendering, viewing or converting.
#[derive(Clone, Debug)]
pub struct Recording {
    /// The file it was read from.
    pub path: PathBuf,
    /// The header line.
    pub header: Header,
    /// Every complete tick, from tick 0.
    pub ticks: Vec<Tick>,
    /// The layout the episode was played on.
    pub layout: Layout,
    /// Why the record is shorter than its header says (a run that was
    /// killed, or one still being written), when it is.
    pub cut_short: Option<String>,
}

/// A record's lines without its layout: enough to convert it.
#[derive(Clone, Debug)]
pub struct RecordLines {
    /// The header line.
    pub header: Header,
    /// Every complete tick, from tick 0.
    pub ticks: Vec<Tick>,
    /// Why the record is shorter than its header says, when it is.
    pub cut_short: Option<String>,
}

impl RecordLines {
    /// Reads the record at `path`: JSON Lines, or MCAP written by
    /// [`crate::mcap_record`].
    pub fn read(path: &Path) -> Result<RecordLines, RecordingError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|error| RecordError::Unreadable {
            path: path.to_path_buf(),
            error,
        })?;
        let text = if bytes.starts_with(crate::mcap_record::MAGIC) {
            crate::mcap_record::to_jsonl(&bytes, &name)?
        } else {
            String::from_utf8(bytes).map_err(|_| RecordingError::NotText {
                path: path.to_path_buf(),
            })?
        };
        RecordLines::parse(&text, &name)
    }

    /// Parses record `text`; `name` names it in errors.
    pub fn parse(text: &str, name: &str) -> Result<RecordLines, RecordingError> {
        check_version(text, name)?;
        let whole =
            WholeRecord::parse(text, name)?.ok_or_else(|| RecordingError::NoWholeHeader { name: name.to_string() })?;
        let planned = whole.header.ticks as usize;
        if whole.ticks.len() > planned {
            return Err(RecordingError::PastTheHeader {
                name: name.to_string(),
                line: planned + 2,
                planned,
            });
        }
        for (k, tick) in whole.ticks.iter().enumerate() {
            for (&robot, &action) in ROBOT_NAMES.iter().zip(&tick.actions) {
                if world::Action::from_index(action).is_none() {
                    return Err(RecordingError::Action {
                        name: name.to_string(),
                        line: k + 2,
                        robot,
                        action,
                    });
                }
            }
            for (&robot, belief) in ROBOT_NAMES.iter().zip(&tick.beliefs) {
                if let Some(fault) = belief.as_ref().and_then(belief_fault) {
                    return Err(RecordingError::Belief {
                        name: name.to_string(),
                        line: k + 2,
                        robot,
                        fault,
                    });
                }
            }
        }
        let cut_line = whole.bytes < text.len();
        // An episode the end rule ended before its cap is whole.
        let ended = whole.ticks.last().is_some_and(|t| t.end.is_some());
        let cut_short = (cut_line || (!ended && whole.ticks.len() < planned)).then(|| {
            let line = whole.ticks.len() + 2;
            format!(
                "{name}:{line}: cut short at tick {} of {planned}{}",
                whole.ticks.len(),
                if cut_line {
                    " (this last line is incomplete)"
                } else {
                    ""
                }
            )
        });
        Ok(RecordLines {
            header: whole.header,
            ticks: whole.ticks,
            cut_short,
        })
    }

    /// The record as JSON Lines, one header line then one line per tick.
    pub fn to_jsonl(&self) -> String {
        let mut text = serde_json::to_string(&self.header).expect("a header serialises") + "\n";
        for tick in &self.ticks {
            text.push_str(&serde_json::to_string(tick).expect("a tick serialises"));
            text.push('\n');
        }
        text
    }
}

impl Recording {
    /// Reads the record at `path`; its layout is `layout` when given, else
    /// the one its header names. Every state must fit that layout.
    pub fn open(path: &Path, layout: Option<&Path>) -> Result<Recording, RecordingError> {
        let lines = RecordLines::read(path)?;
        let layout = match layout {
            Some(given) => {
                let layout = Layout::load(given).map_err(RecordingError::Layout)?;
                // Where the header's own layout can be found, one given must be it.
                if let Ok(named) = header_layout(&lines.header, path)
                    && named.fingerprint() != layout.fingerprint()
                {
                    let size = |l: &Layout| format!("{}x{}", l.width(), l.height());
                    return Err(RecordingError::OtherLayout {
                        path: path.to_path_buf(),
                        header: lines.header.layout.clone(),
                        header_size: size(&named),
                        given: given.to_path_buf(),
                        given_size: size(&layout),
                    });
                }
                layout
            }
            None => header_layout(&lines.header, path)?,
        };
        for (k, tick) in lines.ticks.iter().enumerate() {
            for flat in [tick.state, tick.next_state] {
                layout
                    .state_from_flat(flat)
                    .map_err(|error| RecordingError::OffLayout {
                        path: path.to_path_buf(),
                        line: k + 2,
                        error,
                    })?;
            }
        }
        Ok(Recording {
            path: path.to_path_buf(),
            header: lines.header,
            ticks: lines.ticks,
            layout,
            cut_short: lines.cut_short,
        })
    }
}

/// What is wrong with a belief to be drawn, if anything: every goal and,
/// per goal, every interaction type, each a probability.
fn belief_fault(belief: &Belief) -> Option<&'static str> {
    let probability = |p: f64| p.is_finite() && (-1e-9..=1.0 + 1e-9).contains(&p);
    let types = |row: &BTreeMap<String, f64>| {
        row.len() == InteractionKind::ALL.len()
            && InteractionKind::ALL
                .iter()
                .all(|k| row.get(k.name()).is_some_and(|&p| probability(p)))
    };
    let goals_ok = belief.goals.len() == Goal::ALL.len()
        && Goal::ALL
            .iter()
            .all(|g| belief.goals.get(g.name()).is_some_and(|&p| probability(p)));
    let interactions_ok = belief.interactions.len() == Goal::ALL.len()
        && Goal::ALL
            .iter()
            .all(|g| belief.interactions.get(g.name()).is_some_and(types));
    match (goals_ok, interactions_ok) {
        (false, _) => Some("its goals are not one probability for each of water_tree, log_fire, log_saw"),
        (_, false) => Some("its interactions are not a probability for each type on each goal"),
        _ => None,
    }
}

/// Refuses a record of a newer format before its lines are read as ours.
fn check_version(text: &str, name: &str) -> Result<(), RecordingError> {
    let name = name.to_string();
    let Some(first) = text.lines().next() else {
        return Err(RecordingError::Empty { name });
    };
    let value: serde_json::Value = match serde_json::from_str(first) {
        Ok(value) => value,
        Err(error) => return Err(RecordingError::NotJson { name, error }),
    };
    match value.get("record_version").and_then(serde_json::Value::as_u64) {
        Some(version) if version > u64::from(RECORD_VERSION) => Err(RecordingError::Newer { name, version }),
        Some(_) => Ok(()),
        None => Err(RecordingError::NoVersion { name }),
    }
}

/// The layout a header names: the built-in small world, a built-in layout by
/// name, or a file (as given, or beside the record).
fn header_layout(header: &Header, record: &Path) -> Result<Layout, RecordingError> {
    if header.layout.starts_with(BUILTIN_SMALL) {
        return Ok(Layout::default_small());
    }
    let named = Path::new(&header.layout);
    if !named.is_file()
        && let Some(layout) = Layout::builtin(&header.layout)
    {
        return Ok(layout);
    }
    let beside = record.parent().map(|d| d.join(named));
    let path = match beside.filter(|p| !named.is_absolute() && p.exists() && !named.exists()) {
        Some(p) => p,
        None => named.to_path_buf(),
    };
    Layout::load(&path).map_err(|error| RecordingError::HeaderLayout {
        record: record.to_path_buf(),
        error,
    })
}
