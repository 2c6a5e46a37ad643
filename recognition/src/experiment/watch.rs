//! Phase 1, the watched episodes: each unit played (or replayed from its
//! record) with the LSMDP and IP observers it still needs watching every
//! tick, and their records made from what they read.

use std::collections::BTreeMap;
use std::time::Instant;

use agents::SolveService;
use world::Action;
use world::record::Tick;

use super::episode::{self, recorded_readings};
use super::parallel::for_each_parallel;
use super::{ExperimentError, Folder, Ledger, Need, Progress, Setup, SolverFactory, Unit, missing};
use crate::observe::{IpObserver, LsmdpObserver, Observer, Reading};
use crate::protocol::{self, GOALS, Model, ObserverMode, Protocol, Robot, TYPES};
use crate::record::{self, Cost, EpisodeRef, Levels, ObserverInfo, Readouts, Record, Series};
use crate::stimuli::{EpisodeInfo, Truth};

/// Plays every unit of `units` that lacks an LSMDP or IP record the
/// protocol asks for (or, when the LSTM is asked for, an episode), `jobs`
/// at once, appending records and index lines to `ledger` as each finishes.
pub(super) fn episodes_phase(
    setup: &Setup,
    folder: &Folder,
    units: &[Unit],
    ledger: &mut Ledger,
    solvers: &SolverFactory,
    progress: &dyn Progress,
) -> Result<(), ExperimentError> {
    let watched: Vec<Model> = [Model::Lsmdp, Model::Ip]
        .into_iter()
        .filter(|m| setup.protocol.models.contains(m))
        .collect();
    let todo: Vec<Need> = units
        .iter()
        .filter_map(|u| {
            let need = missing(setup, u, &watched, &ledger.have);
            let unplayed = !ledger.episodes.contains_key(&u.id());
            (!need.is_empty() || (unplayed && setup.protocol.models.contains(&Model::Lstm))).then(|| (u.clone(), need))
        })
        .collect();
    progress.phase("episodes", todo.len());
    let known = ledger.episodes.clone();
    for_each_parallel(
        setup.jobs,
        &todo,
        solvers,
        |solver, (unit, need)| play_unit(setup, folder, &known, solver, unit, need),
        |(info, records)| {
            if !ledger.episodes.contains_key(&info.id) {
                ledger.index_out.append(std::slice::from_ref(&info))?;
            }
            ledger.out.append(&records)?;
            for r in &records {
                ledger.have.insert(r.key());
            }
            progress.step(&format!(
                "{}: T {} ({}), {} records, {}",
                info.id,
                info.steps,
                info.end.name(),
                records.len(),
                cost_line(&records)
            ));
            ledger.episodes.insert(info.id.clone(), info);
            Ok(())
        },
    )
}

/// The solves, cache share and longest wall time of a unit's records.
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

/// Plays (or replays) one unit's episode with the observers it needs and
/// makes their records.
fn play_unit(
    setup: &Setup,
    folder: &Folder,
    known: &BTreeMap<String, EpisodeInfo>,
    solver: &mut dyn SolveService,
    unit: &Unit,
    need: &[(Robot, Model)],
) -> Result<(EpisodeInfo, Vec<Record>), ExperimentError> {
    let started = Instant::now();
    let mut watchers = Watchers::new(setup, unit.levels(), need)?;
    let (info, ticks) = match known.get(&unit.id()) {
        Some(info) => {
            let (ticks, states) = episode::read_states(folder, info, &setup.layout)?;
            for (tick, state) in ticks.iter().zip(&states) {
                watchers.see(solver, setup.layout.index(state), tick)?;
            }
            (info.clone(), ticks)
        }
        None => episode::play_fresh(setup, &folder.dir, unit, solver, &mut |solver, state, tick| {
            watchers.see(solver, state, tick)
        })?,
    };
    let wall_s = started.elapsed().as_secs_f64();
    let records = watchers.records(setup, unit, &info, &ticks, wall_s);
    Ok((info, records))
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

fn lsmdp_source(protocol: &Protocol, target: Robot, levels: [u8; 2]) -> Result<LsmdpSource, ExperimentError> {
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

/// One needed record's target, model, source, and index among the
/// observers run where one is.
type Source = (Robot, Model, LsmdpSource, Option<usize>);

/// The observers of one unit and what they have read so far, one reading
/// per tick from t = 0.
struct Watchers {
    sources: Vec<Source>,
    observers: Vec<Box<dyn Observer>>,
    readings: Vec<Vec<Reading>>,
}

impl Watchers {
    /// The sources of the records `need` asks for at `levels`, with an
    /// observer for each one that must be run, and its first reading.
    fn new(setup: &Setup, levels: [u8; 2], need: &[(Robot, Model)]) -> Result<Watchers, ExperimentError> {
        let mut sources = Vec::new();
        let mut observers: Vec<Box<dyn Observer>> = Vec::new();
        for &(target, model) in need {
            let source = match model {
                Model::Lsmdp => lsmdp_source(&setup.protocol, target, levels)?,
                _ => LsmdpSource::Uniform(0),
            };
            let observer: Option<Box<dyn Observer>> = match (model, &source) {
                (Model::Lsmdp, LsmdpSource::Run(level)) => {
                    Some(Box::new(LsmdpObserver::new(target, *level, setup.config)))
                }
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
        let readings = observers.iter().map(|o| vec![o.reading()]).collect();
        Ok(Watchers {
            sources,
            observers,
            readings,
        })
    }

    /// Every observer sees one tick: the state acted in, then the joint action.
    fn see(&mut self, solver: &mut dyn SolveService, state: u32, tick: &Tick) -> Result<(), ExperimentError> {
        let actions = tick.actions.map(|a| Action::from_index(a).unwrap_or(Action::Stay));
        for (o, r) in self.observers.iter_mut().zip(self.readings.iter_mut()) {
            o.before(solver, state)?;
            o.after(actions, tick.defaulted);
            r.push(o.reading());
        }
        Ok(())
    }

    /// The records of the unit's episode (`info`, `ticks`), one per source,
    /// those of run observers costing what they solved in `wall_s`.
    fn records(&self, setup: &Setup, unit: &Unit, info: &EpisodeInfo, ticks: &[Tick], wall_s: f64) -> Vec<Record> {
        let mut records = Vec::new();
        for &(target, model, ref source, observer) in &self.sources {
            let (series, cost) = match (observer, source) {
                (Some(i), _) => {
                    let (solves, cache_hits) = self.observers[i].cost();
                    (
                        self.readings[i].clone(),
                        Cost {
                            solves,
                            cache_hits,
                            wall_s,
                        },
                    )
                }
                (None, LsmdpSource::Recorded(_)) => (recorded_readings(ticks, target.other()), Cost::NONE),
                (None, _) => (vec![Reading::uniform(); ticks.len() + 1], Cost::NONE),
            };
            let observer_info = (model == Model::Lsmdp).then(|| ObserverInfo {
                mode: setup.protocol.observer.to_string(),
                level: source.level(),
                seat: target.other(),
                same_as_robot_belief: matches!(source, LsmdpSource::Recorded(_)),
            });
            records.push(make_record(unit, info, target, model, observer_info, &series, cost));
        }
        records
    }
}

/// The record of `target` by `model` on `unit`'s episode `info`.
pub(super) fn make_record(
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
