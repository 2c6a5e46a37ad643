//! Phase 2, the LSTM: trained once on episodes of random training
//! scenarios (played, or reused from an earlier run) and saved, or read
//! back; then its records of every test episode it still lacks.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use super::episode::{self, play_fresh};
use super::parallel::for_each_parallel;
use super::watch::make_record;
use super::{ExperimentError, Folder, Ledger, Need, Progress, Setup, SolverFactory, Unit, unit_order};
use crate::lstm::{self, Classifier, Example, Paths};
use crate::observe::Reading;
use crate::protocol::{self, LstmSettings, Model};
use crate::record::{self, Appender, Cost, Readouts};
use crate::stimuli::{self, EpisodeInfo, Truth};

/// Phase 2: the LSTM, trained once (or read back), reads every episode of
/// `need` for its targets.
pub(super) fn lstm_phase(
    setup: &Setup,
    folder: &Folder,
    need: &[Need],
    ledger: &mut Ledger,
    solvers: &SolverFactory,
    progress: &dyn Progress,
) -> Result<(), ExperimentError> {
    let model = lstm_model(setup, folder, solvers, progress)?;
    let paths = Paths::new(&setup.layout);
    progress.phase("lstm records", need.len());
    for (unit, targets) in need {
        let info = &ledger.episodes[&unit.id()];
        let (_, states) = episode::read_states(folder, info, &setup.layout)?;
        let started = Instant::now();
        let mut records = Vec::new();
        for &(target, _) in targets {
            let steps = feature_rows(setup, &paths, &states, target);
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
        ledger.out.append(&records)?;
        progress.step(&format!("{}: {} lstm records", info.id, records.len()));
    }
    Ok(())
}

/// The LSTM's features of each of `states`, `target` first.
fn feature_rows(
    setup: &Setup,
    paths: &Paths,
    states: &[world::State],
    target: protocol::Robot,
) -> Vec<[f32; lstm::FEATURES]> {
    states
        .iter()
        .map(|s| lstm::features(&setup.layout, paths, s, target.index()))
        .collect()
}

/// The trained LSTM: loaded from the folder, or trained on episodes of
/// random scenarios (played, or reused from an earlier run) and saved.
fn lstm_model(
    setup: &Setup,
    folder: &Folder,
    solvers: &SolverFactory,
    progress: &dyn Progress,
) -> Result<Classifier, ExperimentError> {
    let settings = &setup.protocol.lstm;
    let dir = folder.lstm();
    let weights = dir.join("weights.safetensors");
    if weights.exists() && !setup.retrain {
        progress.note(&format!("LSTM: weights from {}", weights.display()));
        return Ok(Classifier::load(&weights, settings.hidden)?);
    }
    std::fs::create_dir_all(dir.join("episodes")).map_err(|error| ExperimentError::Io {
        path: dir.clone(),
        error,
    })?;
    let training = stimuli::training_scenarios(settings.train_scenarios, settings.seed, &setup.all_scenarios);
    let units = unit_order(&training, &setup.protocol.video_levels, &[]);
    let episodes = training_episodes(setup, &dir, &units, solvers, progress)?;
    let examples = training_examples(setup, &Folder { dir: dir.clone() }, &units, &episodes)?;
    progress.note(&format!(
        "LSTM: {} sequences from {} training episodes; fold 0 of {} held out",
        examples.len(),
        units.len(),
        settings.folds
    ));
    let (model, curve) = train(&examples, settings, progress)?;
    model.save(&weights)?;
    let curve_path = dir.join("curve.jsonl");
    let text: String = curve.iter().map(|v| format!("{v}\n")).collect();
    std::fs::write(&curve_path, text).map_err(|error| ExperimentError::Io {
        path: curve_path,
        error,
    })?;
    Ok(model)
}

/// The training episodes of `units` in `dir`: those its index lists, and
/// the others played (`jobs` at once) and indexed.
fn training_episodes(
    setup: &Setup,
    dir: &Path,
    units: &[Unit],
    solvers: &SolverFactory,
    progress: &dyn Progress,
) -> Result<BTreeMap<String, EpisodeInfo>, ExperimentError> {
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
        |solver, unit| Ok(play_fresh(setup, dir, unit, solver, &mut |_, _, _| Ok(()))?.0),
        |info| {
            index_out.append(std::slice::from_ref(&info))?;
            progress.step(&format!("{}: T {}", info.id, info.steps));
            episodes.insert(info.id.clone(), info);
            Ok(())
        },
    )?;
    Ok(episodes)
}

/// The training sequences: for every unit and scored target (level above
/// 0), each of its true slots' type at each readout tick's prefix.
fn training_examples(
    setup: &Setup,
    lstm_folder: &Folder,
    units: &[Unit],
    episodes: &BTreeMap<String, EpisodeInfo>,
) -> Result<Vec<Example>, ExperimentError> {
    let paths = Paths::new(&setup.layout);
    let mut examples = Vec::new();
    for unit in units {
        let info = &episodes[&unit.id()];
        let (_, states) = episode::read_states(lstm_folder, info, &setup.layout)?;
        for &target in &setup.protocol.targets {
            if unit.levels()[target.index()] == 0 {
                continue;
            }
            let steps = feature_rows(setup, &paths, &states, target);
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
    Ok(examples)
}

/// Trains the LSTM on `examples`, noting its curve every tenth of the
/// epochs; the curve's lines come back with it.
fn train(
    examples: &[Example],
    settings: &LstmSettings,
    progress: &dyn Progress,
) -> Result<(Classifier, Vec<serde_json::Value>), ExperimentError> {
    let every = (settings.epochs / 10).max(1);
    let mut curve = Vec::new();
    let model = lstm::train(examples, settings, every, &mut |r| {
        progress.note(&format!(
            "LSTM epoch {:>4}: loss {:.4}, train accuracy {:.3}, held-out accuracy {:.3}",
            r.epoch, r.loss, r.train_accuracy, r.held_out_accuracy
        ));
        curve.push(serde_json::json!({
            "epoch": r.epoch, "loss": r.loss,
            "train_accuracy": r.train_accuracy, "held_out_accuracy": r.held_out_accuracy,
        }));
    })?;
    Ok((model, curve))
}
