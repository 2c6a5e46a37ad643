//! What `lsmdp topic` and `lsmdp runs` see of a run, as `ros2 topic` does:
//! the services it has, the topics one may subscribe to by name, and the
//! runs alive on this machine with their processes — read from iceoryx2's
//! own lists, without joining any run.

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::names::{self, SOLVE, TABLE, WAKE};
use crate::services::{BusError, Ipc, fail, run_config};
use crate::shm::{is_run_file, owned_file};

/// A published topic of a run, by what it carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Topic {
    /// The world's state each tick.
    WorldState,
    /// The run's header: its layout and record.
    RunHeader,
    /// A robot's actions.
    Action(usize),
    /// A robot's beliefs and solve counts.
    Telemetry(usize),
    /// The ready handshakes.
    Hello,
    /// The launcher's commands.
    Command,
    /// The solver's counters.
    SolverStats,
}

impl Topic {
    /// Every topic of a run.
    pub const ALL: [Topic; 9] = [
        Topic::WorldState,
        Topic::RunHeader,
        Topic::Action(0),
        Topic::Action(1),
        Topic::Telemetry(0),
        Topic::Telemetry(1),
        Topic::Hello,
        Topic::Command,
        Topic::SolverStats,
    ];

    /// The service's name, as `lsmdp topic list` prints it.
    pub fn name(self) -> String {
        match self {
            Topic::WorldState => names::WORLD_STATE.to_string(),
            Topic::RunHeader => names::RUN_HEADER.to_string(),
            Topic::Action(r) => names::action(r),
            Topic::Telemetry(r) => names::telemetry(r),
            Topic::Hello => names::HELLO.to_string(),
            Topic::Command => names::COMMAND.to_string(),
            Topic::SolverStats => names::SOLVER_STATS.to_string(),
        }
    }

    /// The topic named `name`, or the error listing the names there are.
    pub fn parse(name: &str) -> Result<Topic, UnknownTopic> {
        Topic::ALL
            .into_iter()
            .find(|t| t.name() == name)
            .ok_or_else(|| UnknownTopic(name.to_string()))
    }
}

/// A name that is no topic of a run; its message lists the ones there are.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct UnknownTopic(pub String);

impl std::fmt::Display for UnknownTopic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<String> = Topic::ALL.iter().map(|t| t.name()).collect();
        let why = if [SOLVE, TABLE, WAKE].contains(&self.0.as_str()) {
            "carries requests or wake-ups, not messages to echo"
        } else {
            "is no topic of a run"
        };
        write!(f, "`{}` {why}; the topics are {}", self.0, names.join(", "))
    }
}

/// A service that exists under a run's prefix.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ServiceSummary {
    /// Its name.
    pub name: String,
    /// `PublishSubscribe`, `RequestResponse` or `Event`.
    pub pattern: String,
}

/// The services of the run with `prefix`, by name.
pub fn services(prefix: &str) -> Result<Vec<ServiceSummary>, BusError> {
    let config = run_config(prefix)?;
    let mut found = Vec::new();
    Ipc::list(&config, |service| {
        found.push(ServiceSummary {
            name: service.static_details.name().to_string(),
            pattern: service.static_details.messaging_pattern().to_string(),
        });
        CallbackProgression::Continue
    })
    .map_err(|e| fail("cannot list the services")(&e))?;
    found.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(found)
}

/// The node names of a run's own processes (tools that attach, such as a
/// viewer or `topic echo`, join under other names).
pub const RUN_PROCESSES: [&str; 7] = ["launcher", "world", "solver", "bridge", "relay", "agent-0", "agent-1"];

/// A live process of a run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Process {
    /// Its node name (`world`, `solver`, `agent-0`, `launcher`, …).
    pub name: String,
    /// Its process id.
    pub pid: u32,
}

/// The live processes on the bus of the run with `prefix`.
pub fn processes(prefix: &str) -> Result<Vec<Process>, BusError> {
    let config = run_config(prefix)?;
    let mut found = Vec::new();
    Node::<Ipc>::list(&config, |state| {
        if let NodeState::Alive(view) = &state {
            let name = view.details().as_ref().map_or(String::new(), |d| d.name().to_string());
            let pid = view.id().pid::<Ipc>().map_or(0, |p| p.value() as u32);
            found.push(Process { name, pid });
        }
        CallbackProgression::Continue
    })
    .map_err(|e| fail("cannot list the processes")(&e))?;
    found.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(found)
}

/// Whether any of the run's own processes ([`RUN_PROCESSES`]) lives.
pub fn run_is_live(prefix: &str) -> bool {
    processes(prefix).is_ok_and(|found| found.iter().any(|p| RUN_PROCESSES.contains(&p.name.as_str())))
}

/// The prefixes of this user's runs with at least one live process of their own.
pub fn live_runs() -> Vec<String> {
    let entries = std::fs::read_dir("/dev/shm").into_iter().flatten().flatten();
    let mut prefixes: Vec<String> = entries
        .filter(owned_file)
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let prefix = name.split('.').next()?.to_string();
            is_run_file(&name, &prefix).then_some(prefix)
        })
        .collect();
    prefixes.sort();
    prefixes.dedup();
    prefixes.retain(|p| run_is_live(p));
    prefixes
}
