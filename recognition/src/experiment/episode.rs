//! Episodes: played to the end rule and written as the project's ordinary
//! records, or read back from the index (checked against its hash), and
//! what a record gives back: its states and the robots' recorded beliefs.

use std::path::Path;

use agents::play::play_tick;
use agents::{SocialRobot, SolveService};
use world::record::{Belief, Header, RecordWriter, Tick, WholeRecord};
use world::{EndWatch, Episode, Goal, InteractionKind, Layout, ResolvedEpisode};

use super::{ExperimentError, Folder, Setup, Unit};
use crate::observe::Reading;
use crate::protocol::{self, Robot};
use crate::stimuli::{self, EpisodeInfo};

/// What watches each tick of an episode as it is played: the solver, the
/// dense state acted in, and the tick's record line.
pub(super) type Watch<'a> = dyn FnMut(&mut dyn SolveService, u32, &Tick) -> Result<(), ExperimentError> + 'a;

/// Plays `unit`'s episode with the protocol's seed into
/// `dir/episodes/<id>.jsonl`, its index entry naming the record relative to `dir`.
pub(super) fn play_fresh(
    setup: &Setup,
    dir: &Path,
    unit: &Unit,
    solver: &mut dyn SolveService,
    watch: &mut Watch,
) -> Result<(EpisodeInfo, Vec<Tick>), ExperimentError> {
    let seed = protocol::episode_seed(setup.protocol.seed, unit.scenario.id, unit.video_level);
    let path = dir.join("episodes").join(format!("{}.jsonl", unit.id()));
    let (info, ticks) = play_episode(setup, unit, seed, &path, solver, watch)?;
    let info = EpisodeInfo {
        record: format!("episodes/{}.jsonl", unit.id()),
        ..info
    };
    Ok((info, ticks))
}

/// Plays one episode of `unit` to the end rule (`world::end`), writing its
/// record at `path`.
fn play_episode(
    setup: &Setup,
    unit: &Unit,
    seed: u64,
    path: &Path,
    solver: &mut dyn SolveService,
    watch: &mut Watch,
) -> Result<(EpisodeInfo, Vec<Tick>), ExperimentError> {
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
    let cannot_write = |error| ExperimentError::Write {
        path: path.to_path_buf(),
        error,
    };
    let mut writer = RecordWriter::create(path, &header).map_err(cannot_write)?;
    let mut robots = [0, 1].map(|r| SocialRobot::new(r, scenario.robots[r].clone(), setup.config));
    let mut episode = Episode::new(&setup.layout, seed);
    let mut watch_end = EndWatch::new(resolved.end, &scenario, &setup.layout, &episode.state(), resolved.ticks);
    let mut ticks = Vec::new();
    let end = loop {
        let before = episode.state();
        let state = setup.layout.index(&before);
        let played = play_tick(&mut robots, solver, &mut episode)?;
        watch(solver, state, &played.tick)?;
        let ended = watch_end.see(&setup.layout, &before, &episode.state());
        let tick = played.tick.ending(ended);
        writer.tick(&tick).map_err(cannot_write)?;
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
        record_sha256: stimuli::file_sha256(path).map_err(ExperimentError::Hash)?,
    };
    Ok((info, ticks))
}

/// The record of an episode from the index, checked against its hash, and
/// its states `s_0..s_T` on `layout`.
pub(super) fn read_states(
    folder: &Folder,
    info: &EpisodeInfo,
    layout: &Layout,
) -> Result<(Vec<Tick>, Vec<world::State>), ExperimentError> {
    let ticks = read_episode(folder, info)?;
    let states = episode_states(layout, &ticks)?;
    Ok((ticks, states))
}

/// The record of an episode from the index, checked against its hash.
fn read_episode(folder: &Folder, info: &EpisodeInfo) -> Result<Vec<Tick>, ExperimentError> {
    let path = folder.dir.join(&info.record);
    let sha = stimuli::file_sha256(&path).map_err(ExperimentError::EpisodeUnreadable)?;
    if sha != info.record_sha256 {
        return Err(ExperimentError::EpisodeChanged { path });
    }
    let whole = WholeRecord::read(&path).map_err(|e| ExperimentError::EpisodeRecord(e.to_string()))?;
    if whole.ticks.len() != info.steps as usize {
        return Err(ExperimentError::EpisodeLength {
            path,
            ticks: whole.ticks.len(),
            steps: info.steps,
        });
    }
    Ok(whole.ticks)
}

/// `s_0..s_T` of a record.
pub fn episode_states(layout: &Layout, ticks: &[Tick]) -> Result<Vec<world::State>, ExperimentError> {
    let state = |flat: &[u8; 8]| {
        let xy = [0, 1, 2, 3].map(|i| [i64::from(flat[2 * i]), i64::from(flat[2 * i + 1])]);
        layout
            .state_from_xy(xy)
            .map_err(|error| ExperimentError::StateOffLayout { error })
    };
    let mut states = ticks.iter().map(|t| state(&t.state)).collect::<Result<Vec<_>, _>>()?;
    match ticks.last() {
        Some(t) => states.push(state(&t.next_state)?),
        None => states.push(layout.start()),
    }
    Ok(states)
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
