//! What a run offers a robot host (`lsmdp serve robot`): the robots it is to
//! run there, the files they read, the run's token and solver. The launcher
//! writes it, its relay sends it over Zenoh, and the robot host's relay and
//! the robot host read it: one typed contract for all three.

use serde::{Deserialize, Serialize};

/// What a run offers one robot host: all it needs to run its robots.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Offer {
    /// The robot host's Zenoh endpoint, as the launch file names it.
    pub endpoint: String,
    /// The run's bus prefix on the launcher's host (its Zenoh keys' scope).
    pub run: String,
    /// The run's token: the robots obey its launcher's commands only.
    pub token: u64,
    /// The robots it runs.
    pub robots: Vec<OfferedRobot>,
    /// The solver hosts of the run's robots, or none: a solver of its own.
    pub solver_hosts: Vec<String>,
    /// That solver's flags, when it runs one.
    pub solver_args: Vec<String>,
    /// The files the command lines name, by the names they use.
    pub files: Vec<ShippedFile>,
}

/// One robot of an offer.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OfferedRobot {
    /// Its name in logs.
    pub name: String,
    /// What plays it.
    pub kind: OfferedKind,
    /// 0 or 1.
    pub robot: u8,
    /// Its restart policy, which the robot host carries out.
    pub restart: Restart,
    /// Restarts allowed with `on-failure`.
    pub max_restarts: u32,
    /// Its `lsmdp-agent` flags, without the bus prefix (the robot host's).
    pub args: Vec<String>,
}

/// The robots a robot host runs: a human plays at the launcher's terminal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OfferedKind {
    /// The social robot.
    Social,
    /// A scripted robot, playing a shipped plan.
    Scripted,
}

/// A process's restart policy: launch files and offers say it alike.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// A failure is final.
    #[default]
    Never,
    /// Restart after a failure, up to `max_restarts` times.
    OnFailure,
}

/// A file a robot or solver reads (a layout, a scenario, a plan), sent with the offer.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShippedFile {
    /// The name the command lines use for it.
    pub name: String,
    /// Its text.
    pub text: String,
}

impl Offer {
    /// The robots it offers, by number.
    pub fn robot_numbers(&self) -> Vec<usize> {
        self.robots.iter().map(|r| usize::from(r.robot)).collect()
    }
}
