//! The run of an experiment: which episodes to play, playing them with the
//! observers watching alongside (sharing the robots' solver, so the
//! observer's nested solves are mostly cache hits), the LSTM's training
//! episodes and training, and the records appended as units finish, so
//! `--resume` goes on where a killed run stopped without losing or
//! repeating a line.

mod episode;
mod error;
mod folder;
mod lstm_phase;
mod parallel;
mod watch;

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use agents::{PlannerConfig, SolveService};
use world::Layout;
use world::record::Parameters;

pub use episode::{belief_arrays, episode_states, recorded_readings};
pub use error::{ExperimentError, SolverStartError};

use crate::protocol::{self, Model, Protocol, Robot};
use crate::record::{self, Appender, Record, RecordFile};
use crate::stimuli::{self, EpisodeInfo, Numbered};
use crate::summary::{self, ScoringChoice, Summary};

/// Makes a solver for one worker (each job has its own).
pub type SolverFactory<'a> = dyn Fn() -> Result<Box<dyn SolveService>, SolverStartError> + Sync + 'a;

/// What an experiment needs besides its protocol.
pub struct Setup {
    /// What determines the records.
    pub protocol: Protocol,
    /// How they are scored.
    pub scoring: ScoringChoice,
    /// Every scenario of the file (truth checks, training exclusions).
    pub all_scenarios: Vec<Numbered>,
    /// The layout.
    pub layout: Layout,
    /// Planner settings of robots and observers.
    pub config: PlannerConfig,
    /// The planner parameters the episode records carry.
    pub parameters: Parameters,
    /// Units (episodes) worked on at once.
    pub jobs: usize,
    /// A folder of episodes recorded before, to reuse.
    pub episodes_from: Option<PathBuf>,
    /// Train the LSTM again even if weights are saved.
    pub retrain: bool,
    /// Scenario ids worked first (those to be plotted), so a partial run has them.
    pub first: Vec<u32>,
}

/// What the run reports as it goes.
pub trait Progress: Sync {
    /// A phase begins with `total` steps.
    fn phase(&self, name: &str, total: usize);
    /// One step of it finished, with a line to show.
    fn step(&self, line: &str);
    /// A line to show outside the steps (the LSTM's curve).
    fn note(&self, line: &str);
}

/// The files of an output folder.
pub struct Folder {
    /// The folder.
    pub dir: PathBuf,
}

impl Folder {
    /// `recognition.jsonl`.
    pub fn records(&self) -> PathBuf {
        self.dir.join("recognition.jsonl")
    }
    /// `protocol.json`: the protocol the records were made under.
    pub fn protocol(&self) -> PathBuf {
        self.dir.join("protocol.json")
    }
    /// `index.jsonl` of the test episodes.
    pub fn index(&self) -> PathBuf {
        self.dir.join("index.jsonl")
    }
    /// The LSTM's folder: training episodes, weights, curve.
    pub fn lstm(&self) -> PathBuf {
        self.dir.join("lstm")
    }
    /// `summary.json`.
    pub fn summary(&self) -> PathBuf {
        self.dir.join("summary.json")
    }
}

/// One (scenario, video level): an episode and the records made from it.
#[derive(Clone, Debug)]
struct Unit {
    scenario: Numbered,
    video_level: u8,
}

impl Unit {
    fn id(&self) -> String {
        stimuli::episode_id(self.scenario.id, self.video_level)
    }

    fn levels(&self) -> [u8; 2] {
        protocol::robot_levels(self.video_level)
    }

    /// The scenario with the video's levels.
    fn scenario(&self) -> world::Scenario {
        let mut s = self.scenario.scenario.clone();
        for (robot, level) in s.robots.iter_mut().zip(self.levels()) {
            robot.level = level;
        }
        s
    }
}

/// A unit and the (target, model) records it still needs.
type Need = (Unit, Vec<(Robot, Model)>);

/// What a run keeps of its folder as it goes: the records it holds, the
/// episodes indexed, and the two files it appends to.
struct Ledger {
    /// The keys of the records written.
    have: BTreeSet<record::Key>,
    /// `recognition.jsonl`.
    out: Appender,
    /// `index.jsonl`.
    index_out: Appender,
    /// The episodes indexed, by id.
    episodes: BTreeMap<String, EpisodeInfo>,
}

/// The order scenarios are worked in: the `first` ids, then, as Yellow's
/// types come in blocks of 36 ids, one id from each block in turn, so a
/// partial run covers every type.
pub fn scenario_order(ids: &[u32], first: &[u32]) -> Vec<u32> {
    let mut sorted = ids.to_vec();
    sorted.sort_by_key(|&id| (!first.contains(&id), (id.saturating_sub(1)) % 36, id));
    sorted
}

/// The units of `scenarios` in [`scenario_order`], each scenario's levels together.
fn unit_order(scenarios: &[Numbered], levels: &[u8], first: &[u32]) -> Vec<Unit> {
    let ids: Vec<u32> = scenarios.iter().map(|s| s.id).collect();
    scenario_order(&ids, first)
        .into_iter()
        .filter_map(|id| scenarios.iter().find(|s| s.id == id))
        .flat_map(|s| {
            levels.iter().map(move |&video_level| Unit {
                scenario: s.clone(),
                video_level,
            })
        })
        .collect()
}

/// Checks the protocol before anything runs: every observer level it needs is allowed.
pub fn check(protocol: &Protocol) -> Result<(), ExperimentError> {
    if protocol.models.contains(&Model::Lsmdp) {
        for &l in &protocol.video_levels {
            for &t in &protocol.targets {
                protocol::observer_level(
                    protocol.observer,
                    t,
                    protocol::robot_levels(l),
                    protocol.max_observer_level,
                )
                .map_err(|error| ExperimentError::VideoLevel { video_level: l, error })?;
            }
        }
    }
    Ok(())
}

/// Runs (or with `resume`, goes on with) the experiment into `folder`, then
/// writes the summary, tables and plots.
pub fn run(
    setup: &Setup,
    folder: &Folder,
    resume: bool,
    solvers: &SolverFactory,
    progress: &dyn Progress,
) -> Result<Summary, ExperimentError> {
    check(&setup.protocol)?;
    std::fs::create_dir_all(folder.dir.join("episodes")).map_err(|error| ExperimentError::MakeFolder {
        dir: folder.dir.clone(),
        error,
    })?;
    let existing = RecordFile::read(&folder.records())?;
    folder::claim(setup, folder, resume, &existing, progress)?;
    let have = existing.records.iter().map(Record::key).collect();
    let out = Appender::open(&folder.records(), existing.whole_bytes)?;
    let (index, index_bytes) = record::read_lines::<EpisodeInfo>(&folder.index())?;
    let mut ledger = Ledger {
        have,
        out,
        index_out: Appender::open(&folder.index(), index_bytes)?,
        episodes: index.into_iter().map(|e| (e.id.clone(), e)).collect(),
    };
    if let Some(from) = &setup.episodes_from {
        folder::borrow_episodes(from, &mut ledger.episodes, &mut ledger.index_out)?;
    }

    let selected = selected_scenarios(setup)?;
    let units = unit_order(&selected, &setup.protocol.video_levels, &setup.first);

    // Phase 1: episodes with the LSMDP and IP observers.
    watch::episodes_phase(setup, folder, &units, &mut ledger, solvers, progress)?;

    // Phase 2: the LSTM.
    if setup.protocol.models.contains(&Model::Lstm) {
        let need: Vec<Need> = units
            .iter()
            .map(|u| (u.clone(), missing(setup, u, &[Model::Lstm], &ledger.have)))
            .filter(|(_, n)| !n.is_empty())
            .collect();
        if !need.is_empty() {
            lstm_phase::lstm_phase(setup, folder, &need, &mut ledger, solvers, progress)?;
        }
    }
    finish(setup, folder)
}

/// The protocol's scenarios, in its order.
fn selected_scenarios(setup: &Setup) -> Result<Vec<Numbered>, ExperimentError> {
    setup
        .protocol
        .scenario_ids
        .iter()
        .map(|id| {
            setup
                .all_scenarios
                .iter()
                .find(|s| s.id == *id)
                .cloned()
                .ok_or_else(|| ExperimentError::UnknownScenario {
                    id: *id,
                    scenarios: setup.protocol.scenarios.clone(),
                })
        })
        .collect()
}

/// The (target, model) records of `unit` among `models` that `have` lacks.
fn missing(setup: &Setup, unit: &Unit, models: &[Model], have: &BTreeSet<record::Key>) -> Vec<(Robot, Model)> {
    setup
        .protocol
        .targets
        .iter()
        .flat_map(|&t| models.iter().map(move |&m| (t, m)))
        .filter(|&(t, m)| !have.contains(&(unit.scenario.id, unit.video_level, t, m)))
        .collect()
}

/// Reads the records back, checks their truth, and writes the summary and tables.
pub fn finish(setup: &Setup, folder: &Folder) -> Result<Summary, ExperimentError> {
    let records = RecordFile::read(&folder.records())?.records;
    summary::check_truth(&records, &setup.all_scenarios).map_err(|error| ExperimentError::Truth {
        path: folder.records(),
        error,
    })?;
    let summary = summary::summarize(&records, &setup.protocol, &setup.scoring);
    let json = serde_json::to_string_pretty(&summary).expect("a summary serializes");
    let path = folder.summary();
    std::fs::write(&path, json + "\n").map_err(|error| ExperimentError::Write { path, error })?;
    crate::report::write(&summary, &folder.dir)?;
    Ok(summary)
}
