//! `lsmdp play`: a whole episode with both robots in this one process, using
//! the same libraries the world, robot and solver processes use.

use std::path::PathBuf;
use std::time::Instant;

use agents::args::{PlannerArgs, PruneArgs};
use agents::play::{PlayedTick, play_tick};
use agents::{Marginals, SocialRobot, SolveService};
use solver::{Backend, SolveError, SolveRequest, SolveResult};
use world::entity::ROBOT_NAMES;
use world::record::{Header, RecordWriter, Solves, Tick};
use world::{EndWatch, Episode, EpisodeArgs, Goal, InteractionKind};

use runtime::cold_start::ColdStart;
use runtime::console::emit;

/// `lsmdp play` flags.
#[derive(clap::Args)]
pub(crate) struct PlayArgs {
    #[command(flatten)]
    episode: EpisodeArgs,
    /// Where to write the JSON Lines record [default: a fresh
    /// `lsmdp-play.jsonl`, `lsmdp-play-2.jsonl`, ...].
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Replace the record already at --out (without it, an existing record is refused).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    planner: PlannerArgs,
    #[command(flatten)]
    prune: PruneArgs,
    #[cfg(feature = "view")]
    #[command(flatten)]
    record_format: crate::record_cmd::RecordFormatArg,
}

pub(crate) fn run(args: PlayArgs) -> anyhow::Result<()> {
    let episode_spec = args.episode.resolve().map_err(runtime::bad_input)?;
    let out = match &args.out {
        Some(file) => file.clone(),
        None => crate::app::fresh_path("lsmdp-play", ".jsonl"),
    };
    crate::app::refuse_to_replace(std::slice::from_ref(&out), args.force)?;
    let (scenario, layout, ticks) = (&episode_spec.scenario, &episode_spec.layout, episode_spec.ticks);
    let config = args.planner.config(Some(&args.prune));
    let mut solver = args.planner.local_solver(layout)?;
    let mut robots = [0, 1].map(|r| SocialRobot::new(r, scenario.robots[r].clone(), config));
    let header = Header::new(&episode_spec, config.record_parameters(solver.backend().name()));
    #[cfg(feature = "view")]
    let jsonl = args.record_format.working_copy(&out)?;
    #[cfg(not(feature = "view"))]
    let jsonl = out.clone();
    if let Some(dir) = jsonl.parent().filter(|d| !d.as_os_str().is_empty()) {
        runtime::console::output_folder(dir)?;
    }
    // The path is the user's choice: one that takes no file is bad input.
    let mut record = RecordWriter::create(&jsonl, &header)
        .map_err(|e| runtime::bad_input(format!("{}: cannot write the record: {e}", jsonl.display())))?;
    emit(&format!(
        "{} on {}x{} ({}), levels {},{}, at most {} ticks, {}\n",
        scenario.name,
        layout.width(),
        layout.height(),
        episode_spec.layout_origin,
        scenario.robots[0].level,
        scenario.robots[1].level,
        ticks,
        solver.backend().describe()
    ))?;

    let mut episode = Episode::new(layout, episode_spec.seed);
    let mut end = EndWatch::new(episode_spec.end, scenario, layout, &episode.state(), ticks);
    let mut solves = Solves::default();
    let started = Instant::now();
    let mut cold = Some(ColdStart::new(
        robots.iter().map(|r| r.solves_next_plan() as u64).sum(),
        runtime::cold_start::on_terminal(),
    ));
    if let Some(c) = &cold {
        emit(&c.opening())?;
    }
    while end.ended().is_none() {
        let tick_start = Instant::now();
        let played = match cold.take() {
            Some(cold) => {
                let mut counted = Counted {
                    solver: &mut solver,
                    cold,
                    answered: 0,
                };
                let played = play_tick(&mut robots, &mut counted, &mut episode);
                counted.cold.finish();
                played
            }
            None => play_tick(&mut robots, &mut solver, &mut episode),
        };
        let PlayedTick { tick, beliefs, .. } = played?;
        let (before, after) = (episode.layout().state_from_flat(tick.state)?, episode.state());
        let tick = tick.ending(end.see(layout, &before, &after));
        record
            .tick(&tick)
            .map_err(|e| anyhow::anyhow!("{}: cannot write the record: {e}", jsonl.display()))?;
        emit(&progress_line(&tick, &beliefs, tick_start.elapsed().as_secs_f64()))?;
        solves = solves + tick.solves[0] + tick.solves[1];
    }
    drop(record);
    #[cfg(feature = "view")]
    let out = args.record_format.finish(&jsonl)?;
    #[cfg(not(feature = "view"))]
    let out = jsonl;
    emit(&runtime::terminal::episode_summary(
        &end,
        scenario,
        solves,
        started.elapsed().as_secs_f64(),
        &out,
    ))?;
    Ok(())
}

/// The solver during the first tick, telling its display of each batch answered.
struct Counted<'a> {
    solver: &'a mut dyn SolveService,
    cold: ColdStart,
    answered: u64,
}

impl SolveService for Counted<'_> {
    fn solve_batch(&mut self, requests: &[SolveRequest]) -> Result<Vec<SolveResult>, SolveError> {
        let results = self.solver.solve_batch(requests)?;
        self.answered += requests.len() as u64;
        if let Some(line) = self.cold.answered(Some(self.answered)) {
            // A line that cannot be written now is no reason to stop solving.
            let _ = emit(&line);
        }
        Ok(results)
    }
}

/// `tick 3  yellow up    red left  | yellow thinks red: ... | solves ...`.
fn progress_line(tick: &Tick, beliefs: &[Option<Marginals>; 2], seconds: f64) -> String {
    let mut line = runtime::terminal::tick_head(tick.tick, tick.actions, tick.defaulted);
    for (r, belief) in beliefs.iter().enumerate() {
        let (name, about) = (ROBOT_NAMES[r], ROBOT_NAMES[1 - r]);
        match belief {
            None => line.push_str(&format!(" | {name} (level 0)")),
            Some(m) => line.push_str(&format!(" | {name} on {about}: {}", top_beliefs(m))),
        }
    }
    let solves = &tick.solves;
    line.push_str(&format!(
        " | solves {}+{} ({} cached) | {seconds:.2} s\n",
        solves[0].asked,
        solves[1].asked,
        solves[0].cached + solves[1].cached
    ));
    line
}

/// The top goal pair and the top interaction of a belief, in a few words.
fn top_beliefs(m: &Marginals) -> String {
    let mut goals: Vec<(f64, Goal)> = Goal::ALL.iter().map(|&g| (m.goals[g.index()], g)).collect();
    goals.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (p, kind, on) = Goal::ALL
        .iter()
        .flat_map(|&g| {
            InteractionKind::ALL
                .iter()
                .map(move |&k| (m.interactions[g.index()][k.index()], k, g))
        })
        .filter(|(_, k, _)| *k != InteractionKind::None)
        .fold((f64::MIN, InteractionKind::None, Goal::WaterTree), |best, x| {
            if x.0 > best.0 { x } else { best }
        });
    format!(
        "{} {:.2} {} {:.2}, {kind}@{on} {p:.2}",
        goals[0].1, goals[0].0, goals[1].1, goals[1].0
    )
}
