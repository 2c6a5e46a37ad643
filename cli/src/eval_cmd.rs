//! `lsmdp eval recognition`: the paper's recognition experiment (Table 1) —
//! the flags of RECOGNITION.md §7, a progress bar, and the dry run that
//! times the first few scenarios and estimates the whole.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use agents::args::PlannerArgs;
use indicatif::{ProgressBar, ProgressStyle};
use recognition::experiment::{self, Folder, Progress, Setup};
use recognition::protocol::{
    CHECKPOINTS, GOALS, IpVariant, LstmSettings, Model, ObserverMode, Protocol, Readout, Robot, TYPES, Tie,
};
use recognition::record::RecordFile;
use recognition::stimuli;
use recognition::summary::ScoringChoice;
use solver::reward::{BETA, GAMMA};
use world::Layout;

/// `lsmdp eval` subcommands.
#[derive(clap::Subcommand)]
pub(crate) enum EvalCommand {
    /// Recognition accuracy of the LSMDP, inverse planning and an LSTM (the paper's Table 1).
    Recognition(Box<RecognitionArgs>),
}

/// `lsmdp eval recognition` flags.
#[derive(clap::Args)]
pub(crate) struct RecognitionArgs {
    /// The output folder: records, summary, tables, episodes, plots.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Scenarios in the paper's CSV format [default: the paper's 180, compiled in].
    #[arg(long, value_name = "FILE")]
    scenarios: Option<PathBuf>,
    /// Scenario ids to run, e.g. 77,89 [default: all].
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    ids: Vec<u32>,
    /// The layout: small, tiny, medium, paper or a layout file [default: small; --quick: tiny].
    #[arg(long, value_name = "NAME|FILE")]
    layout: Option<PathBuf>,
    /// Video levels: Yellow at L, Red at max(0, L-1) [default: 2,3; --quick: 2].
    #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = world::episode::parse_level)]
    video_levels: Vec<u8>,
    /// An episode ends when every goal of both robots was achieved once, when the state has not changed for --settle-ticks, or after this many ticks [default: 100; --quick: 30].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    max_steps: Option<u32>,
    /// An episode ends once the state has not changed for K ticks, 0 for never.
    #[arg(long, value_name = "K", default_value_t = world::end::DEFAULT_SETTLE_TICKS)]
    settle_ticks: u32,
    /// Reuse the episodes recorded in this earlier output folder.
    #[arg(long, value_name = "DIR")]
    episodes: Option<PathBuf>,
    /// The base seed; episode seed = splitmix64(N ^ (id << 8) ^ L).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Whose interactions are recognized.
    #[arg(long, value_delimiter = ',', default_value = "red,yellow", value_parser = |s: &str| s.parse::<Robot>())]
    targets: Vec<Robot>,
    /// The models scored.
    #[arg(long, value_delimiter = ',', default_value = "lsmdp,ip,lstm", value_parser = |s: &str| s.parse::<Model>())]
    models: Vec<Model>,
    /// The LSMDP's observer: matched, robot or level:N.
    #[arg(long, default_value = "matched", value_parser = |s: &str| s.parse::<ObserverMode>())]
    observer: ObserverMode,
    /// The highest observer level allowed (no fallback above it).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u8).range(1..=6))]
    max_observer_level: u8,
    /// Inverse planning's competition reward: level1 or shared-goal.
    #[arg(long, default_value = "level1", value_parser = |s: &str| s.parse::<IpVariant>())]
    ip_variant: IpVariant,
    /// How a tie at the top is credited: shared or lowest.
    #[arg(long, default_value = "shared", value_parser = |s: &str| s.parse::<Tie>())]
    tie: Tie,
    /// The readout of the headline table: reveal, final, p25, p50 or p75.
    #[arg(long, default_value = "reveal", value_parser = |s: &str| s.parse::<Readout>())]
    headline: Readout,
    #[command(flatten)]
    planner: PlannerArgs,
    /// Hypotheses whose posterior falls below this are pruned.
    #[arg(long, default_value_t = 1e-3)]
    prune: f64,
    /// Hypotheses kept per belief node at most: a number, or all (48).
    #[arg(long, default_value = "all", value_parser = parse_top_k)]
    top_k: u64,
    /// Folds of the LSTM's split rule; fold (id-1) mod N = 0 of the training scenarios is held out.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=100))]
    lstm_folds: u32,
    /// The LSTM's hidden width.
    #[arg(long, default_value_t = 32, value_parser = clap::value_parser!(u32).range(1..=1024))]
    lstm_hidden: u32,
    /// Training epochs [default: 300; --quick: 30].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    lstm_epochs: Option<u32>,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lstm_lr: f64,
    /// Seeds the LSTM's weights, training scenarios and shuffles.
    #[arg(long, default_value_t = 0)]
    lstm_seed: u64,
    /// Random training scenarios for the LSTM [default: 60; --quick: 6].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    lstm_train_scenarios: Option<u32>,
    /// Train the LSTM again even if its weights are saved in the output folder.
    #[arg(long)]
    retrain: bool,
    /// Scenarios whose belief curves to plot (Fig. 4), e.g. 77.
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    plot: Vec<u32>,
    /// Go on with an interrupted run in --out (records already written are kept).
    #[arg(long)]
    resume: bool,
    /// Episodes worked on at once, each with its own solver.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    jobs: u32,
    /// Re-render summary, tables and plots from the records in --out; run nothing.
    #[arg(long)]
    table_only: bool,
    /// A few scenarios on the tiny world, for CI: ids 77,89 at video level 2, a short LSTM training.
    #[arg(long)]
    quick: bool,
    /// Time the run's first three scenarios, as the run plays them, and print the estimate for the whole run; write nothing in --out.
    #[arg(long)]
    dry_run: bool,
}

fn parse_top_k(text: &str) -> Result<u64, world::flag::FlagValueError> {
    match text {
        "all" => Ok(48),
        _ => world::flag::number(text, |n| *n >= 1, "a hypothesis count (1 or more, or all)"),
    }
}

pub(crate) fn run(cmd: EvalCommand) -> anyhow::Result<()> {
    match cmd {
        EvalCommand::Recognition(args) => recognition(*args),
    }
}

/// `list` without repeats, in the order given.
fn distinct<T: PartialEq + Clone>(list: &[T]) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for x in list {
        if !out.contains(x) {
            out.push(x.clone());
        }
    }
    out
}

/// The flags' values, each list without repeats; refuses the values
/// their parsers cannot (a threshold, a learning rate).
fn accept_values(args: &mut RecognitionArgs) -> anyhow::Result<()> {
    args.ids = distinct(&args.ids);
    args.video_levels = distinct(&args.video_levels);
    args.targets = distinct(&args.targets);
    args.models = distinct(&args.models);
    if !(0.0..1.0).contains(&args.prune) {
        return Err(runtime::bad_input(format!(
            "--prune {}: not a threshold in [0, 1)",
            args.prune
        )));
    }
    if !(args.lstm_lr.is_finite() && args.lstm_lr > 0.0) {
        return Err(runtime::bad_input(format!(
            "--lstm-lr {}: not a positive learning rate",
            args.lstm_lr
        )));
    }
    Ok(())
}

/// Every scenario of the scenario file (the paper's 180 by default), its
/// name, and the ids of those to run, each checked to be there (and each
/// `--plot` to be run with the LSMDP).
fn scenarios(args: &RecognitionArgs) -> anyhow::Result<(Vec<stimuli::Numbered>, String, Vec<u32>)> {
    let (text, origin) = match &args.scenarios {
        Some(p) => (
            std::fs::read_to_string(p).map_err(|e| runtime::bad_input(format!("{}: cannot read: {e}", p.display())))?,
            p.display().to_string(),
        ),
        None => (
            include_str!("../../scenarios/paper-180.csv").to_string(),
            "scenarios/paper-180.csv".to_string(),
        ),
    };
    let all_scenarios = stimuli::load_scenarios(&text, &origin).map_err(runtime::bad_input)?;
    let ids: Vec<u32> = match (args.ids.is_empty(), args.quick) {
        (false, _) => args.ids.clone(),
        (true, true) => vec![77, 89],
        (true, false) => all_scenarios.iter().map(|s| s.id).collect(),
    };
    for id in &ids {
        if !all_scenarios.iter().any(|s| s.id == *id) {
            return Err(runtime::bad_input(format!(
                "--ids: unknown scenario {id}: {origin} has no such id"
            )));
        }
    }
    for id in &args.plot {
        if !ids.contains(id) || !args.models.contains(&Model::Lsmdp) {
            return Err(runtime::bad_input(format!(
                "--plot {id}: scenario {id} is not run with the lsmdp model (--ids, --models)"
            )));
        }
    }
    Ok((all_scenarios, origin, ids))
}

/// The planner's flags for the experiment: its cache by default half the
/// memory available (`eval_cache_mib`), one thread a job when jobs run side by side.
fn planner_of(args: &RecognitionArgs) -> agents::args::PlannerArgs {
    let mut planner = args.planner.clone();
    if planner.cache_mib.is_none() {
        planner.cache_mib = Some(eval_cache_mib(args.jobs));
    }
    if args.jobs > 1 && planner.threads == 0 {
        planner.threads = 1;
    }
    planner
}

/// The protocol the flags ask for (its hash names the run's records).
fn protocol_of(
    args: &RecognitionArgs,
    origin: String,
    ids: Vec<u32>,
    layout_name: &std::path::Path,
    planner: &agents::args::PlannerArgs,
) -> Protocol {
    let video_levels = match (args.video_levels.is_empty(), args.quick) {
        (false, _) => args.video_levels.clone(),
        (true, true) => vec![2],
        (true, false) => vec![2, 3],
    };
    Protocol {
        scenarios: origin,
        scenario_ids: ids,
        video_levels,
        targets: args.targets.clone(),
        models: args.models.clone(),
        observer: args.observer,
        max_observer_level: args.max_observer_level,
        ip_variant: args.ip_variant,
        max_steps: args.max_steps.unwrap_or(if args.quick { 30 } else { 100 }),
        end_rule: world::EndRule {
            goals_done: true,
            settle_ticks: args.settle_ticks,
        },
        seed: args.seed,
        layout: layout_name.display().to_string(),
        beta: BETA,
        gamma: GAMMA,
        tol: planner.tol,
        max_sweeps: planner.max_sweeps,
        prune: args.prune,
        top_k: args.top_k,
        lstm: LstmSettings {
            hidden: args.lstm_hidden as usize,
            epochs: args.lstm_epochs.unwrap_or(if args.quick { 30 } else { 300 }) as usize,
            lr: args.lstm_lr,
            seed: args.lstm_seed,
            folds: args.lstm_folds,
            train_scenarios: args.lstm_train_scenarios.unwrap_or(if args.quick { 6 } else { 60 }),
        },
        types: TYPES.iter().map(|k| k.name().to_string()).collect(),
        goals: GOALS.iter().map(|g| g.name().to_string()).collect(),
        checkpoints: CHECKPOINTS.to_vec(),
    }
}

fn recognition(mut args: RecognitionArgs) -> anyhow::Result<()> {
    accept_values(&mut args)?;
    let (all_scenarios, origin, ids) = scenarios(&args)?;
    let layout_name = args
        .layout
        .clone()
        .unwrap_or_else(|| PathBuf::from(if args.quick { "tiny" } else { "small" }));
    let layout = Layout::load(&layout_name)?;
    let planner = planner_of(&args);
    let config = agents::PlannerConfig {
        tol: planner.tol,
        max_sweeps: planner.max_sweeps,
        prune_threshold: args.prune,
        top_k: usize::try_from(args.top_k).unwrap_or(usize::MAX),
    };
    let protocol = protocol_of(&args, origin, ids, &layout_name, &planner);
    experiment::check(&protocol).map_err(runtime::bad_input)?;
    let backend = solver::select::resolve(planner.backend);
    let setup = Setup {
        parameters: config.record_parameters(backend),
        protocol,
        scoring: ScoringChoice {
            tie: args.tie,
            headline_readout: args.headline,
        },
        all_scenarios,
        layout: layout.clone(),
        config,
        jobs: args.jobs as usize,
        episodes_from: args.episodes.clone(),
        retrain: args.retrain,
        first: args.plot.clone(),
    };
    let solvers = move || -> Result<Box<dyn agents::SolveService>, experiment::SolverStartError> {
        let solver = planner.local_solver(&layout)?;
        Ok(Box::new(solver))
    };
    let folder = Folder { dir: args.out.clone() };
    if args.dry_run {
        return dry_run(&setup, &solvers);
    }
    let summary = if args.table_only {
        if !folder.records().exists() {
            return Err(runtime::bad_input(format!(
                "{}: no recognition.jsonl to re-render",
                folder.dir.display()
            )));
        }
        // The records' own protocol; only the scoring choices come from the flags.
        let path = folder.protocol();
        let text = std::fs::read_to_string(&path)
            .map_err(|e| runtime::bad_input(format!("{}: cannot read: {e}", path.display())))?;
        let protocol: Protocol = serde_json::from_str(&text)
            .map_err(|e| runtime::bad_input(format!("{}: not a protocol: {e}", path.display())))?;
        experiment::finish(&Setup { protocol, ..setup }, &folder).map_err(experiment_error)?
    } else {
        let p = &setup.protocol;
        runtime::console::emit(&format!(
            "lsmdp eval recognition: {} at video levels {}, models {}, on {}, at most {} ticks an episode; into {}{}\n",
            runtime::console::counted(p.scenario_ids.len(), "scenario"),
            p.video_levels.iter().map(u8::to_string).collect::<Vec<_>>().join(","),
            p.models.iter().map(|m| m.name()).collect::<Vec<_>>().join(","),
            p.layout,
            p.max_steps,
            folder.dir.display(),
            if args.resume { " (resuming)" } else { "" }
        ))?;
        let progress = Bar::default();
        let summary = experiment::run(&setup, &folder, args.resume, &solvers, &progress);
        progress.close();
        summary.map_err(experiment_error)?
    };
    plots(&folder, &summary, &args.plot)?;
    runtime::console::emit(&format!(
        "{}\nwritten: {}, summary.json, table1.md, table1.csv\n",
        std::fs::read_to_string(folder.dir.join("table1.md"))?
            .lines()
            .take(14)
            .collect::<Vec<_>>()
            .join("\n"),
        folder.records().display()
    ))?;
    Ok(())
}

/// An experiment's error in its exit class: bad input (exit 2) where the
/// input is at fault, otherwise a failure (exit 1).
fn experiment_error(e: experiment::ExperimentError) -> anyhow::Error {
    if e.is_bad_input() {
        runtime::bad_input(e)
    } else {
        anyhow::Error::new(e)
    }
}

/// The belief curves of the chosen scenarios and a confusion matrix per model.
fn plots(folder: &Folder, summary: &recognition::summary::Summary, ids: &[u32]) -> anyhow::Result<()> {
    let dir = folder.dir.join("plots");
    std::fs::create_dir_all(&dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    let records = RecordFile::read(&folder.records())
        .map_err(|e| anyhow::anyhow!(e))?
        .records;
    for id in ids {
        let mine: Vec<_> = records
            .iter()
            .filter(|r| r.scenario == *id && r.model == Model::Lsmdp)
            .collect();
        if mine.is_empty() {
            anyhow::bail!(
                "--plot {id}: no LSMDP record of scenario {id} in {}",
                folder.records().display()
            );
        }
        for r in mine {
            let stem = dir.join(format!(
                "fig4-s{:03}-v{}-{}",
                r.scenario,
                r.video_level,
                r.target.name()
            ));
            recognition::plot::belief_curves(r, &stem).map_err(|e| anyhow::anyhow!(e))?;
        }
    }
    let readout = summary.protocol.scoring.headline_readout;
    let scored: Vec<_> = records
        .iter()
        .flat_map(|r| recognition::score::scored_slots(r, summary.protocol.scoring.tie))
        .collect();
    for &model in &summary.protocol.protocol.models {
        let matrix = recognition::score::confusion(&scored, model, readout);
        let stem = dir.join(format!("confusion-{}", model.name()));
        recognition::plot::confusion(&matrix, model, readout.name(), &stem).map_err(|e| anyhow::anyhow!(e))?;
    }
    Ok(())
}

/// Plays the first scenario at every video level in a scratch folder and
/// prints what the whole run would take.
/// Scenarios a dry run plays, the first ones of the run's order.
const DRY_RUN_SCENARIOS: usize = 3;

/// Plays the run's first few scenarios, at every level, with one solver as
/// the run does (later scenarios find the tables of tick 0 and of
/// trajectories that begin alike in its cache, so they cost less than the
/// first), and estimates the whole run: the first scenario's time, then
/// the mean of the others' for each one after it.
fn dry_run(setup: &Setup, solvers: &experiment::SolverFactory) -> anyhow::Result<()> {
    let p = &setup.protocol;
    let sample: Vec<u32> = experiment::scenario_order(&p.scenario_ids, &setup.first)
        .into_iter()
        .take(DRY_RUN_SCENARIOS)
        .collect();
    let scratch = std::env::temp_dir().join(format!("lsmdp-dry-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    let mut trial_protocol = Protocol {
        scenario_ids: sample.clone(),
        ..p.clone()
    };
    trial_protocol.models.retain(|m| *m != Model::Lstm);
    let trial = Setup {
        protocol: trial_protocol,
        scoring: setup.scoring.clone(),
        all_scenarios: setup.all_scenarios.clone(),
        layout: setup.layout.clone(),
        config: setup.config,
        parameters: setup.parameters.clone(),
        jobs: 1,
        episodes_from: None,
        retrain: false,
        first: setup.first.clone(),
    };
    let folder = Folder { dir: scratch.clone() };
    let outcome = experiment::run(&trial, &folder, false, solvers, &Quiet);
    let records = outcome.and_then(|_| RecordFile::read(&folder.records()).map_err(Into::into));
    let _ = std::fs::remove_dir_all(&scratch);
    let records = records.map_err(|e| anyhow::anyhow!(e))?.records;
    // Each unit's wall time is on every record made from it.
    let mut per_scenario: BTreeMap<u32, BTreeMap<u8, f64>> = BTreeMap::new();
    for r in &records {
        if let Some(c) = r.cost {
            let t = per_scenario
                .entry(r.scenario)
                .or_default()
                .entry(r.video_level)
                .or_default();
            *t = t.max(c.wall_s);
        }
    }
    let mut seconds = Vec::new();
    for id in &sample {
        let levels = per_scenario.get(id).cloned().unwrap_or_default();
        let total: f64 = levels.values().sum();
        let each: Vec<String> = levels.iter().map(|(l, t)| format!("level {l} {t:.1} s")).collect();
        runtime::console::emit(&format!("scenario {id}: {} ({})\n", hms(total), each.join(", ")))?;
        seconds.push(total);
    }
    let first = seconds.first().copied().unwrap_or(0.0);
    let later = if seconds.len() > 1 {
        seconds[1..].iter().sum::<f64>() / (seconds.len() - 1) as f64
    } else {
        first
    };
    let n = p.scenario_ids.len();
    let episodes = (first + later * n.saturating_sub(1) as f64) / setup.jobs as f64;
    let training = if p.models.contains(&Model::Lstm) {
        later * f64::from(p.lstm.train_scenarios) / setup.jobs as f64
    } else {
        0.0
    };
    runtime::console::emit(&format!(
        "estimate: {n} scenarios x {} levels with {} job(s): episodes and observers about {} \
         (the first scenario {}, each later one {}), LSTM training episodes at most {} \
         (they need no observers), plus {} epochs of training\n",
        p.video_levels.len(),
        setup.jobs,
        hms(episodes),
        hms(first),
        hms(later),
        hms(training),
        p.lstm.epochs
    ))?;
    Ok(())
}

/// The table cache of each job's solver when `--cache-mib` is not given:
/// the whole run shares one solver per job, and the tables of tick 0 (the
/// same in every scenario with the same goal sets) and of episodes that
/// begin alike are worth keeping from one scenario to the next, so half the
/// memory available, split between the jobs, at most 12 GiB each.
fn eval_cache_mib(jobs: u32) -> u64 {
    let available = solver::cpu::available_memory().unwrap_or(4 << 30) >> 20;
    (available / 2 / u64::from(jobs.max(1))).clamp(256, 12 << 10)
}

fn hms(seconds: f64) -> String {
    let s = seconds.round() as u64;
    format!("{}h{:02}m{:02}s", s / 3600, s / 60 % 60, s % 60)
}

/// A progress bar on stderr with an estimate of the time left; where stderr
/// is not a terminal, one line per step with the same figures.
#[derive(Default)]
struct Bar {
    bar: std::sync::Mutex<Option<(ProgressBar, String)>>,
}

impl Bar {
    fn close(&self) {
        if let Some((bar, _)) = self.bar.lock().expect("not poisoned").take() {
            bar.finish_and_clear();
        }
    }
}

impl Progress for Bar {
    fn phase(&self, name: &str, total: usize) {
        self.close();
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template("{msg} {wide_bar} {pos}/{len} [{elapsed_precise}, eta {eta_precise}]")
                .expect("a valid template"),
        );
        bar.set_message(name.to_string());
        bar.enable_steady_tick(Duration::from_millis(500));
        if bar.is_hidden() {
            // No bar to watch: say at once what the silence until the first step is.
            eprintln!("{name}: {total} to do; a line as each one finishes");
        }
        *self.bar.lock().expect("not poisoned") = Some((bar, name.to_string()));
    }

    fn step(&self, line: &str) {
        if let Some((bar, name)) = self.bar.lock().expect("not poisoned").as_ref() {
            bar.inc(1);
            if bar.is_hidden() {
                // The time left at the mean pace so far (indicatif's own estimate
                // is of the last few steps, and wild after one).
                let (done, total) = (bar.position(), bar.length().unwrap_or(0));
                let left = bar.elapsed().as_secs_f64() / done.max(1) as f64 * total.saturating_sub(done) as f64;
                eprintln!("{name} {done}/{total} [eta {}] {line}", hms(left));
            } else {
                bar.println(line);
            }
        }
    }

    fn note(&self, line: &str) {
        match self.bar.lock().expect("not poisoned").as_ref() {
            Some((bar, _)) if !bar.is_hidden() => bar.println(line),
            _ => eprintln!("{line}"),
        }
    }
}

/// Progress that says nothing (the dry run's trial).
struct Quiet;

impl Progress for Quiet {
    fn phase(&self, _: &str, _: usize) {}
    fn step(&self, _: &str) {}
    fn note(&self, _: &str) {}
}
