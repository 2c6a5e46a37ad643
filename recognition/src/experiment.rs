//! The run of an experiment: which episodes to play, playing them with the
//! observers watching alongside (sharing the robots' solver, so the
//! observer's nested solves are mostly cache hits), the LSTM's training
//! episodes and training, and the records appended as units finish, so
//! `--resume` goes on where a killed run stopped without losing or
//! repeating a line.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use agents::play::play_tick;
use agents::{PlannerConfig, SocialRobot, SolveService};
use world::record::{Belief, Header, Parameters, RecordWriter, Tick, WholeRecord};
use world::{Action, EndWatch, Episode, Goal, InteractionKind, Layout, ResolvedEpisode};

use crate::lstm::{self, Classifier, Example, Paths};
use crate::observe::{IpObserver, LsmdpObserver, Observer, Reading};
use crate::protocol::{self, GOALS, Model, ObserverMode, Protocol, Robot, TYPES};
use crate::record::{self, Appender, Cost, EpisodeRef, Levels, ObserverInfo, Readouts, Record, RecordFile, Series};
use crate::stimuli::{self, EpisodeInfo, Numbered, Truth};
use crate::summary::{self, ScoringChoice, Summary};

/// Makes a solver for one worker (each job has its own).
pub type SolverFactory<'a> = dyn Fn() -> Result<Box<dyn SolveService>, String> + Sync + 'a;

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
pub fn check(protocol: &Protocol) -> Result<(), String> {
    if protocol.models.contains(&Model::Lsmdp) {
        for &l in &protocol.video_levels {
            for &t in &protocol.targets {
                protocol::observer_level(
                    protocol.observer,
                    t,
                    protocol::robot_levels(l),
                    protocol.max_observer_level,
                )
                .map_err(|e| format!("--video-levels {l}: {e}"))?;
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
) -> Result<Summary, String> {
    check(&setup.protocol)?;
    std::fs::create_dir_all(folder.dir.join("episodes"))
        .map_err(|e| format!("{}: cannot make the output folder: {e}", folder.dir.display()))?;
    let existing = RecordFile::read(&folder.records())?;
    claim_folder(setup, folder, resume, &existing, progress)?;
    let mut have: BTreeSet<record::Key> = existing.records.iter().map(Record::key).collect();
    let mut out = Appender::open(&folder.records(), existing.whole_bytes)?;
    let (index, index_bytes) = record::read_lines::<EpisodeInfo>(&folder.index())?;
    let mut index_out = Appender::open(&folder.index(), index_bytes)?;
    let mut episodes: BTreeMap<String, EpisodeInfo> = index.into_iter().map(|e| (e.id.clone(), e)).collect();
    if let Some(from) = &setup.episodes_from {
        borrow_episodes(from, &mut episodes, &mut index_out)?;
    }

    let selected = selected_scenarios(setup)?;
    let units = unit_order(&selected, &setup.protocol.video_levels, &setup.first);

    // Phase 1: episodes with the LSMDP and IP observers.
    let watched: Vec<Model> = [Model::Lsmdp, Model::Ip]
        .into_iter()
        .filter(|m| setup.protocol.models.contains(m))
        .collect();
    let missing = |u: &Unit, models: &[Model], have: &BTreeSet<record::Key>| missing(setup, u, models, have);
    let todo: Vec<(Unit, Vec<(Robot, Model)>)> = units
        .iter()
        .filter_map(|u| {
            let need = missing(u, &watched, &have);
            let unplayed = !episodes.contains_key(&u.id());
            (!need.is_empty() || (unplayed && setup.protocol.models.contains(&Model::Lstm))).then(|| (u.clone(), need))
        })
        .collect();
    progress.phase("episodes", todo.len());
    let known = episodes.clone();
    for_each_parallel(
        setup.jobs,
        &todo,
        solvers,
        |solver, (unit, need)| play_unit(setup, folder, &known, solver, unit, need),
        |(info, records)| {
            if !episodes.contains_key(&info.id) {
                index_out.append(std::slice::from_ref(&info))?;
            }
            out.append(&records)?;
            for r in &records {
                have.insert(r.key());
            }
            progress.step(&format!(
                "{}: T {} ({}), {} records, {}",
                info.id,
                info.steps,
                info.end.name(),
                records.len(),
                cost_line(&records)
            ));
            episodes.insert(info.id.clone(), info);
            Ok(())
        },
    )?;

    // Phase 2: the LSTM.
    if setup.protocol.models.contains(&Model::Lstm) {
        let need: Vec<(Unit, Vec<(Robot, Model)>)> = units
            .iter()
            .map(|u| (u.clone(), missing(u, &[Model::Lstm], &have)))
            .filter(|(_, n)| !n.is_empty())
            .collect();
        if !need.is_empty() {
            lstm_phase(setup, folder, &need, &episodes, &mut out, solvers, progress)?;
        }
    }
    finish(setup, folder)
}

/// The protocol's scenarios, in its order.
fn selected_scenarios(setup: &Setup) -> Result<Vec<Numbered>, String> {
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
                .ok_or_else(|| format!("unknown scenario {id}: {} has no such id", setup.protocol.scenarios))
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

/// Writes this run's protocol into `folder`, or, resuming, checks the one
/// there is this run's: a folder holds one experiment.
fn claim_folder(
    setup: &Setup,
    folder: &Folder,
    resume: bool,
    existing: &RecordFile,
    progress: &dyn Progress,
) -> Result<(), String> {
    let protocol_text = serde_json::to_string_pretty(&setup.protocol).expect("a protocol serializes");
    match std::fs::read_to_string(folder.protocol()) {
        Ok(old) if resume => {
            let old: Protocol = serde_json::from_str(&old)
                .map_err(|e| format!("{}: not a protocol: {e}", folder.protocol().display()))?;
            if old.hash() != setup.protocol.hash() {
                return Err(format!(
                    "{}: the records there were made under another protocol (hash {}, this run's {}); not resuming",
                    folder.dir.display(),
                    old.hash(),
                    setup.protocol.hash()
                ));
            }
        }
        Ok(_) => {
            return Err(format!(
                "{} already holds an experiment; pass --resume to go on with it, or another --out",
                folder.dir.display()
            ));
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if !existing.records.is_empty() || folder.index().exists() {
                return Err(format!(
                    "{}: no protocol.json, so no experiment to resume (its records, if any, cannot be told apart)",
                    folder.dir.display()
                ));
            }
            if resume {
                progress.note(&format!("{}: nothing to resume there; starting", folder.dir.display()));
            }
            std::fs::write(folder.protocol(), protocol_text)
                .map_err(|e| format!("{}: cannot write: {e}", folder.protocol().display()))?;
        }
        Err(e) => return Err(format!("{}: cannot read: {e}", folder.protocol().display())),
    }
    Ok(())
}

/// Takes into the index the episodes recorded in `from` (`--episodes`)
/// that it does not hold, so their records are made from them.
fn borrow_episodes(
    from: &Path,
    episodes: &mut BTreeMap<String, EpisodeInfo>,
    index_out: &mut Appender,
) -> Result<(), String> {
    let (theirs, _) = record::read_lines::<EpisodeInfo>(&from.join("index.jsonl"))?;
    if theirs.is_empty() {
        return Err(format!(
            "--episodes {}: no index.jsonl of recorded episodes there",
            from.display()
        ));
    }
    for mut info in theirs {
        if !episodes.contains_key(&info.id) {
            info.record = from.join(&info.record).display().to_string();
            index_out.append(std::slice::from_ref(&info))?;
            episodes.insert(info.id.clone(), info);
        }
    }
    Ok(())
}

/// Phase 2: the LSTM, trained once (or read back), reads every episode of
/// `need` for its targets.
fn lstm_phase(
    setup: &Setup,
    folder: &Folder,
    need: &[(Unit, Vec<(Robot, Model)>)],
    episodes: &BTreeMap<String, EpisodeInfo>,
    out: &mut Appender,
    solvers: &SolverFactory,
    progress: &dyn Progress,
) -> Result<(), String> {
    let model = lstm_model(setup, folder, solvers, progress)?;
    let paths = Paths::new(&setup.layout);
    progress.phase("lstm records", need.len());
    for (unit, targets) in need {
        let info = &episodes[&unit.id()];
        let ticks = read_episode(folder, info)?;
        let states = episode_states(&setup.layout, &ticks)?;
        let started = Instant::now();
        let mut records = Vec::new();
        for &(target, _) in targets {
            let steps: Vec<[f32; lstm::FEATURES]> = states
                .iter()
                .map(|s| lstm::features(&setup.layout, &paths, s, target.index()))
                .collect();
            let readings: Vec<Reading> = model
                .predict(&steps)?
                .into_iter()
                .map(|q| Reading {
                    interaction: crate::observe::Rows::Ungrounded(q),
                    p_none: 0.0,
                    goal_marginal: None,
                    goal_pair: None,
                })
                .collect();
            let cost = Cost {
                solves: 0,
                cache_hits: 0,
                wall_s: started.elapsed().as_secs_f64(),
            };
            records.push(make_record(unit, info, target, Model::Lstm, None, &readings, cost));
        }
        out.append(&records)?;
        progress.step(&format!("{}: {} lstm records", info.id, records.len()));
    }
    Ok(())
}

/// Reads the records back, checks their truth, and writes the summary and tables.
pub fn finish(setup: &Setup, folder: &Folder) -> Result<Summary, String> {
    let records = RecordFile::read(&folder.records())?.records;
    summary::check_truth(&records, &setup.all_scenarios).map_err(|e| format!("{}: {e}", folder.records().display()))?;
    let summary = summary::summarize(&records, &setup.protocol, &setup.scoring);
    let json = serde_json::to_string_pretty(&summary).expect("a summary serializes");
    std::fs::write(folder.summary(), json + "\n")
        .map_err(|e| format!("{}: cannot write: {e}", folder.summary().display()))?;
    crate::report::write(&summary, &folder.dir)?;
    Ok(summary)
}

fn cost_line(records: &[Record]) -> String {
    let (solves, hits, wall) = records
        .iter()
        .filter_map(|r| r.cost)
        .fold((0, 0, 0.0f64), |(s, h, w), c| {
            (s + c.solves, h + c.cache_hits, w.max(c.wall_s))
        });
    let share = if solves > 0 {
        100.0 * hits as f64 / solves as f64
    } else {
        0.0
    };
    format!("{solves} solves ({share:.0}% cached), {wall:.1} s")
}

/// Runs `work` over `items` on `jobs` threads, each with its own solver, and
/// hands every result to `done` on this thread, in the order they finish.
/// Stops at the first error.
fn for_each_parallel<I: Sync, R: Send>(
    jobs: usize,
    items: &[I],
    solvers: &SolverFactory,
    work: impl Fn(&mut dyn SolveService, &I) -> Result<R, String> + Sync,
    mut done: impl FnMut(R) -> Result<(), String>,
) -> Result<(), String> {
    if items.is_empty() {
        return Ok(());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.clamp(1, items.len()))
        .build()
        .map_err(|e| format!("cannot start {jobs} jobs: {e}"))?;
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let (send, receive) = mpsc::channel::<Result<R, String>>();
    let mut result = Ok(());
    pool.in_place_scope(|scope| {
        for _ in 0..pool.current_num_threads() {
            let send = send.clone();
            let (next, failed, work) = (&next, &failed, &work);
            scope.spawn(move |_| {
                let mut solver = match solvers() {
                    Ok(s) => s,
                    Err(e) => {
                        let _ = send.send(Err(e));
                        return;
                    }
                };
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    if i >= items.len() || failed.load(std::sync::atomic::Ordering::SeqCst) {
                        return;
                    }
                    let r = work(solver.as_mut(), &items[i]);
                    if r.is_err() {
                        failed.store(true, std::sync::atomic::Ordering::SeqCst);
                    }
                    if send.send(r).is_err() {
                        return;
                    }
                }
            });
        }
        drop(send);
        for r in receive.iter() {
            if let Err(e) = r.and_then(&mut done) {
                failed.store(true, std::sync::atomic::Ordering::SeqCst);
                if result.is_ok() {
                    result = Err(e);
                }
            }
        }
    });
    result
}

/// The record of an episode from the index, checked against its hash.
fn read_episode(folder: &Folder, info: &EpisodeInfo) -> Result<Vec<Tick>, String> {
    let path = folder.dir.join(&info.record);
    let sha = stimuli::file_sha256(&path)?;
    if sha != info.record_sha256 {
        return Err(format!(
            "{}: the episode record changed since it was indexed",
            path.display()
        ));
    }
    let whole = WholeRecord::read(&path)?;
    if whole.ticks.len() != info.steps as usize {
        return Err(format!(
            "{}: {} ticks where the index says {}",
            path.display(),
            whole.ticks.len(),
            info.steps
        ));
    }
    Ok(whole.ticks)
}

/// `s_0..s_T` of a record.
pub fn episode_states(layout: &Layout, ticks: &[Tick]) -> Result<Vec<world::State>, String> {
    let state = |flat: &[u8; 8]| {
        let xy = [0, 1, 2, 3].map(|i| [i64::from(flat[2 * i]), i64::from(flat[2 * i + 1])]);
        layout
            .state_from_xy(xy)
            .map_err(|e| format!("a recorded state does not fit the layout: {e}"))
    };
    let mut states = ticks.iter().map(|t| state(&t.state)).collect::<Result<Vec<_>, _>>()?;
    match ticks.last() {
        Some(t) => states.push(state(&t.next_state)?),
        None => states.push(layout.start()),
    }
    Ok(states)
}

/// Which observer answers for the LSMDP about `target`.
enum LsmdpSource {
    /// A belief that says nothing (a level-0 observer, or a level-0 robot's).
    Uniform(u8),
    /// The other robot's own recorded belief.
    Recorded(u8),
    /// A non-acting observer, run alongside.
    Run(u8),
}

impl LsmdpSource {
    fn level(&self) -> u8 {
        match *self {
            LsmdpSource::Uniform(l) | LsmdpSource::Recorded(l) | LsmdpSource::Run(l) => l,
        }
    }
}

fn lsmdp_source(protocol: &Protocol, target: Robot, levels: [u8; 2]) -> Result<LsmdpSource, String> {
    let level = protocol::observer_level(protocol.observer, target, levels, protocol.max_observer_level)?;
    let other_level = levels[target.other().index()];
    Ok(
        if protocol.observer == ObserverMode::Robot && other_level == 0 || level == 0 {
            LsmdpSource::Uniform(level)
        } else if level == other_level {
            LsmdpSource::Recorded(level)
        } else {
            LsmdpSource::Run(level)
        },
    )
}

/// Plays (or replays) one unit's episode with the observers it needs and
/// makes their records.
fn play_unit(
    setup: &Setup,
    folder: &Folder,
    known: &BTreeMap<String, EpisodeInfo>,
    solver: &mut dyn SolveService,
    unit: &Unit,
    need: &[(Robot, Model)],
) -> Result<(EpisodeInfo, Vec<Record>), String> {
    let started = Instant::now();
    let levels = unit.levels();
    let mut sources = Vec::new();
    let mut observers: Vec<Box<dyn Observer>> = Vec::new();
    for &(target, model) in need {
        let source = match model {
            Model::Lsmdp => lsmdp_source(&setup.protocol, target, levels)?,
            _ => LsmdpSource::Uniform(0),
        };
        let observer: Option<Box<dyn Observer>> = match (model, &source) {
            (Model::Lsmdp, LsmdpSource::Run(level)) => Some(Box::new(LsmdpObserver::new(target, *level, setup.config))),
            (Model::Ip, _) => Some(Box::new(IpObserver::new(
                target,
                setup.protocol.ip_variant,
                setup.config.tol,
                setup.config.max_sweeps,
            ))),
            _ => None,
        };
        sources.push((target, model, source, observer.is_some().then_some(observers.len())));
        if let Some(o) = observer {
            observers.push(o);
        }
    }
    let mut readings: Vec<Vec<Reading>> = observers.iter().map(|o| vec![o.reading()]).collect();
    let watch = |observers: &mut Vec<Box<dyn Observer>>,
                 readings: &mut Vec<Vec<Reading>>,
                 solver: &mut dyn SolveService,
                 state: u32,
                 actions: [Action; 2],
                 defaulted: [bool; 2]|
     -> Result<(), String> {
        for (o, r) in observers.iter_mut().zip(readings.iter_mut()) {
            o.before(solver, state).map_err(|e| e.to_string())?;
            o.after(actions, defaulted);
            r.push(o.reading());
        }
        Ok(())
    };
    let (info, ticks) = match known.get(&unit.id()) {
        Some(info) => {
            let ticks = read_episode(folder, info)?;
            let states = episode_states(&setup.layout, &ticks)?;
            for (tick, state) in ticks.iter().zip(&states) {
                let actions = tick.actions.map(|a| Action::from_index(a).unwrap_or(Action::Stay));
                let index = setup.layout.index(state);
                watch(&mut observers, &mut readings, solver, index, actions, tick.defaulted)?;
            }
            (info.clone(), ticks)
        }
        None => {
            let seed = protocol::episode_seed(setup.protocol.seed, unit.scenario.id, unit.video_level);
            let path = folder.dir.join("episodes").join(format!("{}.jsonl", unit.id()));
            let (info, ticks) = play_episode(setup, unit, seed, &path, solver, &mut |solver, state, tick| {
                let actions = tick.actions.map(|a| Action::from_index(a).unwrap_or(Action::Stay));
                watch(&mut observers, &mut readings, solver, state, actions, tick.defaulted)
            })?;
            (
                EpisodeInfo {
                    record: format!("episodes/{}.jsonl", unit.id()),
                    ..info
                },
                ticks,
            )
        }
    };
    let wall_s = started.elapsed().as_secs_f64();
    let mut records = Vec::new();
    for (target, model, source, observer) in sources {
        let (series, cost) = match (observer, &source) {
            (Some(i), _) => {
                let (solves, cache_hits) = observers[i].cost();
                (
                    readings[i].clone(),
                    Cost {
                        solves,
                        cache_hits,
                        wall_s,
                    },
                )
            }
            (None, LsmdpSource::Recorded(_)) => (recorded_readings(&ticks, target.other()), Cost::NONE),
            (None, _) => (vec![Reading::uniform(); ticks.len() + 1], Cost::NONE),
        };
        let observer_info = (model == Model::Lsmdp).then(|| ObserverInfo {
            mode: setup.protocol.observer.to_string(),
            level: source.level(),
            seat: target.other(),
            same_as_robot_belief: matches!(source, LsmdpSource::Recorded(_)),
        });
        records.push(make_record(unit, &info, target, model, observer_info, &series, cost));
    }
    Ok((info, records))
}

/// Readings of `seat`'s own recorded belief, t = 0..=T.
pub fn recorded_readings(ticks: &[Tick], seat: Robot) -> Vec<Reading> {
    std::iter::once(Reading::uniform())
        .chain(ticks.iter().map(|t| match &t.beliefs[seat.index()] {
            Some(b) => {
                let (goals, rows) = belief_arrays(b);
                Reading::of_marginals(goals, &rows, None)
            }
            None => Reading::uniform(),
        }))
        .collect()
}

/// A recorded belief's marginals as arrays in canonical order.
pub fn belief_arrays(b: &Belief) -> ([f64; 3], [[f64; 6]; 3]) {
    let goals = Goal::ALL.map(|g| b.goals.get(g.name()).copied().unwrap_or(0.0));
    let rows = Goal::ALL.map(|g| {
        InteractionKind::ALL.map(|k| {
            b.interactions
                .get(g.name())
                .and_then(|row| row.get(k.name()))
                .copied()
                .unwrap_or(0.0)
        })
    });
    (goals, rows)
}

fn make_record(
    unit: &Unit,
    info: &EpisodeInfo,
    target: Robot,
    model: Model,
    observer: Option<ObserverInfo>,
    readings: &[Reading],
    cost: Cost,
) -> Record {
    let levels = unit.levels();
    Record {
        schema: record::SCHEMA.to_string(),
        scenario: unit.scenario.id,
        video_level: unit.video_level,
        levels: Levels {
            yellow: levels[0],
            red: levels[1],
        },
        target,
        other: target.other(),
        model,
        observer,
        grounded_output: model == Model::Lsmdp,
        episode: EpisodeRef {
            id: info.id.clone(),
            steps: info.steps,
            seed: info.seed,
            end: info.end,
            record: info.record.clone(),
            record_sha256: info.record_sha256.clone(),
        },
        truth: Truth::of(&unit.scenario.scenario, target),
        types: TYPES.iter().map(|k| k.name().to_string()).collect(),
        goals: GOALS.iter().map(|g| g.name().to_string()).collect(),
        series: Series::of(readings),
        readouts: Readouts::of(info.steps),
        cost: Some(cost),
    }
}

/// What watches each tick of an episode as it is played: the solver, the
/// dense state acted in, and the tick's record line.
type Watch<'a> = dyn FnMut(&mut dyn SolveService, u32, &Tick) -> Result<(), String> + 'a;

/// Plays one episode of `unit` to the end rule (`world::end`), writing its
/// record at `path`.
fn play_episode(
    setup: &Setup,
    unit: &Unit,
    seed: u64,
    path: &Path,
    solver: &mut dyn SolveService,
    watch: &mut Watch,
) -> Result<(EpisodeInfo, Vec<Tick>), String> {
    let scenario = unit.scenario();
    let resolved = ResolvedEpisode {
        scenario: scenario.clone(),
        layout: setup.layout.clone(),
        layout_origin: setup.protocol.layout.clone(),
        layout_path: None,
        ticks: setup.protocol.max_steps,
        end: setup.protocol.end_rule,
        seed,
    };
    let header = Header::new(&resolved, setup.parameters.clone());
    let mut writer =
        RecordWriter::create(path, &header).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    let mut robots = [0, 1].map(|r| SocialRobot::new(r, scenario.robots[r].clone(), setup.config));
    let mut episode = Episode::new(&setup.layout, seed);
    let mut watch_end = EndWatch::new(resolved.end, &scenario, &setup.layout, &episode.state(), resolved.ticks);
    let mut ticks = Vec::new();
    let end = loop {
        let before = episode.state();
        let state = setup.layout.index(&before);
        let played = play_tick(&mut robots, solver, &mut episode).map_err(|e| e.to_string())?;
        watch(solver, state, &played.tick)?;
        let ended = watch_end.see(&setup.layout, &before, &episode.state());
        let tick = played.tick.ending(ended);
        writer
            .tick(&tick)
            .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        ticks.push(tick);
        if let Some(end) = ended {
            break end;
        }
    };
    drop(writer);
    let info = EpisodeInfo {
        id: unit.id(),
        scenario: unit.scenario.id,
        video_level: unit.video_level,
        seed,
        steps: ticks.len() as u32,
        end,
        record: path.display().to_string(),
        record_sha256: stimuli::file_sha256(path)?,
    };
    Ok((info, ticks))
}

/// The trained LSTM: loaded from the folder, or trained on episodes of
/// random scenarios (played, or reused from an earlier run) and saved.
fn lstm_model(
    setup: &Setup,
    folder: &Folder,
    solvers: &SolverFactory,
    progress: &dyn Progress,
) -> Result<Classifier, String> {
    let settings = &setup.protocol.lstm;
    let dir = folder.lstm();
    let weights = dir.join("weights.safetensors");
    if weights.exists() && !setup.retrain {
        progress.note(&format!("LSTM: weights from {}", weights.display()));
        return Classifier::load(&weights, settings.hidden);
    }
    std::fs::create_dir_all(dir.join("episodes")).map_err(|e| format!("{}: {e}", dir.display()))?;
    let training = stimuli::training_scenarios(settings.train_scenarios, settings.seed, &setup.all_scenarios);
    let units = unit_order(&training, &setup.protocol.video_levels, &[]);
    let index_path = dir.join("index.jsonl");
    let (index, bytes) = record::read_lines::<EpisodeInfo>(&index_path)?;
    let mut index_out = Appender::open(&index_path, bytes)?;
    let mut episodes: BTreeMap<String, EpisodeInfo> = index.into_iter().map(|e| (e.id.clone(), e)).collect();
    let todo: Vec<Unit> = units
        .iter()
        .filter(|u| !episodes.contains_key(&u.id()))
        .cloned()
        .collect();
    progress.phase("lstm training episodes", todo.len());
    for_each_parallel(
        setup.jobs,
        &todo,
        solvers,
        |solver, unit| {
            let seed = protocol::episode_seed(setup.protocol.seed, unit.scenario.id, unit.video_level);
            let path = dir.join("episodes").join(format!("{}.jsonl", unit.id()));
            let (info, _) = play_episode(setup, unit, seed, &path, solver, &mut |_, _, _| Ok(()))?;
            Ok(EpisodeInfo {
                record: format!("episodes/{}.jsonl", unit.id()),
                ..info
            })
        },
        |info| {
            index_out.append(std::slice::from_ref(&info))?;
            progress.step(&format!("{}: T {}", info.id, info.steps));
            episodes.insert(info.id.clone(), info);
            Ok(())
        },
    )?;
    let lstm_folder = Folder { dir: dir.clone() };
    let paths = Paths::new(&setup.layout);
    let mut examples = Vec::new();
    for unit in &units {
        let info = &episodes[&unit.id()];
        let ticks = read_episode(&lstm_folder, info)?;
        let states = episode_states(&setup.layout, &ticks)?;
        for &target in &setup.protocol.targets {
            if unit.levels()[target.index()] == 0 {
                continue;
            }
            let steps: Vec<[f32; lstm::FEATURES]> = states
                .iter()
                .map(|s| lstm::features(&setup.layout, &paths, s, target.index()))
                .collect();
            for slot in Truth::of(&unit.scenario.scenario, target).slots {
                let Some(label) = protocol::type_index(slot.kind) else {
                    continue;
                };
                for t in Readouts::of(info.steps).ticks() {
                    examples.push(Example {
                        scenario: unit.scenario.id - stimuli::TRAIN_ID_BASE + 1,
                        steps: steps[..=t as usize].to_vec(),
                        label: label as u32,
                    });
                }
            }
        }
    }
    progress.note(&format!(
        "LSTM: {} sequences from {} training episodes; fold 0 of {} held out",
        examples.len(),
        units.len(),
        settings.folds
    ));
    let every = (settings.epochs / 10).max(1);
    let mut curve = Vec::new();
    let model = lstm::train(&examples, settings, every, &mut |r| {
        progress.note(&format!(
            "LSTM epoch {:>4}: loss {:.4}, train accuracy {:.3}, held-out accuracy {:.3}",
            r.epoch, r.loss, r.train_accuracy, r.held_out_accuracy
        ));
        curve.push(serde_json::json!({
            "epoch": r.epoch, "loss": r.loss,
            "train_accuracy": r.train_accuracy, "held_out_accuracy": r.held_out_accuracy,
        }));
    })?;
    model.save(&weights)?;
    let curve_path = dir.join("curve.jsonl");
    let text: String = curve.iter().map(|v| format!("{v}\n")).collect();
    std::fs::write(&curve_path, text).map_err(|e| format!("{}: {e}", curve_path.display()))?;
    Ok(model)
}
