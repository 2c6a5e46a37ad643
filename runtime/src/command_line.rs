//! The command line of every process a launcher starts, built from the
//! launch file's typed values in this one place.

use std::path::Path;

use crate::launch_file::{Kind, LaunchFile, ProcessSpec};

/// The command line of a process of `file`.
pub(crate) fn arguments(
    file: &LaunchFile,
    spec: &ProcessSpec,
    prefix: &str,
    out: &Path,
    episode: &world::ResolvedEpisode,
    parameters: &world::record::Parameters,
) -> Vec<String> {
    let mut args = vec!["--prefix".to_string(), prefix.to_string()];
    match spec.kind {
        Kind::Solver if spec.host.is_some() => {
            args.insert(0, "run".into());
            args.extend(["--solver".into(), spec.host.clone().unwrap_or_default()]);
            if let Some(layout) = &episode.layout_path {
                args.extend(["--layout".into(), layout.display().to_string()]);
            }
            args.extend(zenoh_config_flag(file.zenoh_config.as_deref()));
        }
        Kind::Solver => {
            if let Some(layout) = &episode.layout_path {
                args.extend(["--layout".into(), layout.display().to_string()]);
            }
            args.extend(file.planner.solver_args());
        }
        Kind::World => {
            args.extend(file.episode.to_args());
            args.extend([
                "--out".into(),
                out.join("record.jsonl").display().to_string(),
                "--deadline-ms".into(),
                format!("{},{}", file.robot_deadline_ms(0), file.robot_deadline_ms(1)),
                "--parameters".into(),
                parameters_json(parameters),
            ]);
        }
        Kind::Relay => unreachable!("the relay's arguments are its offers"),
        Kind::Social | Kind::Scripted | Kind::Human => {
            args.extend(["--record".into(), out.join("record.jsonl").display().to_string()]);
            args.extend(robot_arguments(file, spec, &file.episode, spec.plan.as_deref()));
            return args;
        }
    }
    args.extend(spec.args.iter().cloned());
    args
}

/// The flags of robot process `spec` of `file` wherever it runs, without
/// the bus prefix or a record: `episode` and `plan` name the files as the
/// robot's host has them (here, or shipped to a robot host).
pub(crate) fn robot_arguments(
    file: &LaunchFile,
    spec: &ProcessSpec,
    episode: &world::EpisodeArgs,
    plan: Option<&Path>,
) -> Vec<String> {
    let kind = spec.kind.agent().map_or("social", |k| k.name());
    let mut args = vec![
        "--robot".to_string(),
        spec.robot.unwrap_or(0).to_string(),
        "--kind".into(),
        kind.into(),
    ];
    if let Some(plan) = plan {
        args.extend(["--plan".into(), plan.display().to_string()]);
    }
    args.extend(episode.to_args());
    args.extend(file.planner.to_args());
    args.extend(file.pruning.to_args());
    args.extend(spec.args.iter().cloned());
    args
}

/// `--zenoh-config FILE` for a bridge, when the run names one.
pub fn zenoh_config_flag(config: Option<&Path>) -> Vec<String> {
    config
        .iter()
        .flat_map(|c| ["--zenoh-config".to_string(), c.display().to_string()])
        .collect()
}

fn parameters_json(parameters: &world::record::Parameters) -> String {
    serde_json::to_string(parameters).expect("parameters serialise")
}
