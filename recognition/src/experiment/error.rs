//! The error of an experiment's run, and which of its kinds are the input's
//! fault (bad input) and which are failures of the run itself.

use std::path::PathBuf;

use solver::SolveError;

use crate::lstm::LstmError;
use crate::protocol::ProtocolError;
use crate::record::RecordError;
use crate::report::ReportError;
use crate::stimuli::StimuliError;
use crate::summary::SummaryError;

/// Why a worker's solver could not be made: whatever the
/// [`SolverFactory`](super::SolverFactory)'s solver says.
pub type SolverStartError = Box<dyn std::error::Error + Send + Sync>;

/// Why an experiment could not be run, resumed or finished. Each kind says
/// in one line what, and where: the file, the line, the scenario.
/// [`ExperimentError::is_bad_input`] tells the input's fault from a failure.
///
/// Lower errors stand in the message, not in the source chain: the command
/// line prints the chain, which would say them twice.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A video level whose observer the protocol does not allow.
    #[error("--video-levels {video_level}: {error}")]
    VideoLevel {
        /// The video level.
        video_level: u8,
        /// Why its observer is refused.
        error: ProtocolError,
    },
    /// A protocol value refused as the run goes.
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    /// The output folder cannot be made (an `--out` inside a file, say).
    #[error("{}: cannot make the output folder: {error}", .dir.display())]
    MakeFolder {
        /// The folder.
        dir: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A file of records or of the episode index: it cannot be read, it is
    /// not what it should be, or an append to it failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A scenario id the protocol names that the scenario file lacks.
    #[error("unknown scenario {id}: {scenarios} has no such id")]
    UnknownScenario {
        /// The id.
        id: u32,
        /// Where the scenarios came from.
        scenarios: String,
    },
    /// The folder's `protocol.json` cannot be read.
    #[error("{}: cannot read: {error}", .path.display())]
    ReadProtocol {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The folder's `protocol.json` is not a protocol.
    #[error("{}: not a protocol: {error}", .path.display())]
    NotAProtocol {
        /// The file.
        path: PathBuf,
        /// What the JSON reader said.
        error: serde_json::Error,
    },
    /// A resume into a folder of another protocol's records.
    #[error(
        "{}: the records there were made under another protocol (hash {theirs}, this run's {ours}); not resuming",
        .dir.display()
    )]
    OtherProtocol {
        /// The folder.
        dir: PathBuf,
        /// The hash of the folder's protocol.
        theirs: String,
        /// The hash of this run's.
        ours: String,
    },
    /// A fresh run into a folder that holds an experiment.
    #[error(
        "{} already holds an experiment; pass --resume to go on with it, or another --out",
        .dir.display()
    )]
    Occupied {
        /// The folder.
        dir: PathBuf,
    },
    /// A folder with records or an index but no protocol to tell them by.
    #[error(
        "{}: no protocol.json, so no experiment to resume (its records, if any, cannot be told apart)",
        .dir.display()
    )]
    Unclaimed {
        /// The folder.
        dir: PathBuf,
    },
    /// An `--episodes` folder without an index of episodes.
    #[error("--episodes {}: no index.jsonl of recorded episodes there", .from.display())]
    NoEpisodes {
        /// The folder.
        from: PathBuf,
    },
    /// An indexed episode's record that cannot be read to check its hash.
    #[error(transparent)]
    EpisodeUnreadable(StimuliError),
    /// An indexed episode's record that is not the one indexed.
    #[error("{}: the episode record changed since it was indexed", .path.display())]
    EpisodeChanged {
        /// The record.
        path: PathBuf,
    },
    /// An indexed episode's record that is not a whole record
    /// (`world::record`'s message).
    #[error("{0}")]
    EpisodeRecord(String),
    /// An indexed episode's record of another length than the index's.
    #[error("{}: {ticks} ticks where the index says {steps}", .path.display())]
    EpisodeLength {
        /// The record.
        path: PathBuf,
        /// Its ticks.
        ticks: usize,
        /// The index's T.
        steps: u32,
    },
    /// A recorded state that is not one of the layout's.
    #[error("a recorded state does not fit the layout: {error}")]
    StateOffLayout {
        /// Why.
        error: world::state::StateError,
    },
    /// Records whose truth is not the scenario file's.
    #[error("{}: {error}", .path.display())]
    Truth {
        /// The records' file.
        path: PathBuf,
        /// Which record, and how.
        error: SummaryError,
    },
    /// The LSTM's weights, training or saving.
    #[error(transparent)]
    Lstm(#[from] LstmError),
    /// A file of the run cannot be written.
    #[error("{}: cannot write: {error}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A file or folder of the LSTM's cannot be made.
    #[error("{}: {error}", .path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// An episode's record just written cannot be read back to hash.
    #[error(transparent)]
    Hash(StimuliError),
    /// The tables cannot be written.
    #[error(transparent)]
    Report(#[from] ReportError),
    /// The worker threads cannot be started.
    #[error("cannot start {jobs} jobs: {error}")]
    Jobs {
        /// The jobs asked for.
        jobs: usize,
        /// Why.
        error: rayon::ThreadPoolBuildError,
    },
    /// A worker's solver cannot be made.
    #[error("{0}")]
    StartSolver(SolverStartError),
    /// A solve failed while an episode was played or watched.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

impl ExperimentError {
    /// Whether the run was refused for its input — a protocol that cannot
    /// be run, a scenario the file lacks, a folder whose files do not match
    /// the protocol or cannot be read, an output folder that cannot be made —
    /// rather than failing at its work (a write, a solver, the threads).
    /// The command line exits 2 for the first and 1 for the second.
    pub fn is_bad_input(&self) -> bool {
        match self {
            ExperimentError::Record(e) => e.is_bad_input(),
            ExperimentError::Lstm(e) => e.is_bad_input(),
            ExperimentError::VideoLevel { .. }
            | ExperimentError::Protocol(_)
            | ExperimentError::MakeFolder { .. }
            | ExperimentError::UnknownScenario { .. }
            | ExperimentError::ReadProtocol { .. }
            | ExperimentError::NotAProtocol { .. }
            | ExperimentError::OtherProtocol { .. }
            | ExperimentError::Occupied { .. }
            | ExperimentError::Unclaimed { .. }
            | ExperimentError::NoEpisodes { .. }
            | ExperimentError::EpisodeUnreadable(_)
            | ExperimentError::EpisodeChanged { .. }
            | ExperimentError::EpisodeRecord(_)
            | ExperimentError::EpisodeLength { .. }
            | ExperimentError::StateOffLayout { .. }
            | ExperimentError::Truth { .. } => true,
            ExperimentError::Write { .. }
            | ExperimentError::Io { .. }
            | ExperimentError::Hash(_)
            | ExperimentError::Report(_)
            | ExperimentError::Jobs { .. }
            | ExperimentError::StartSolver(_)
            | ExperimentError::Solve(_) => false,
        }
    }
}
