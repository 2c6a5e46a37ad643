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
            let kind = spec.kind.agent().expect("a robot").name();
            args.extend(["--robot".into(), spec.robot.unwrap_or(0).to_string()]);
            args.extend(["--kind".into(), kind.into()]);
            args.extend(["--record".into(), out.join("record.jsonl").display().to_string()]);
            if let Some(plan) = &spec.plan {
                args.extend(["--plan".into(), plan.display().to_string()]);
            }
            args.extend(file.episode.to_args());
            args.extend(file.planner.to_args());
            args.extend(file.pruning.to_args());
        }
    }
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
