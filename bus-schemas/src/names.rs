//! The names of a run's services, under its prefix: every process and tool
//! takes them from here.

/// The world's state each tick ([`crate::WorldState`]).
pub const WORLD_STATE: &str = "lsmdp/world/state";
/// The run's header, published once by its world ([`crate::RunHeader`]).
pub const RUN_HEADER: &str = "lsmdp/world/header";
/// Each process's ready handshake ([`crate::Hello`]).
pub const HELLO: &str = "lsmdp/control/hello";
/// The launcher's commands ([`crate::Command`]).
pub const COMMAND: &str = "lsmdp/control/command";
/// The solver's counters ([`crate::SolverStatsMsg`]).
pub const SOLVER_STATS: &str = "lsmdp/solver/stats";
/// The bridges' reports of other hosts ([`crate::HostReport`]).
pub const HOST_REPORTS: &str = "lsmdp/bridge/hosts";
/// Batches of solve requests and their answers (request-response).
pub const SOLVE: &str = "lsmdp/solver/solve";
/// Whole tables, by id (request-response).
pub const TABLE: &str = "lsmdp/solver/table";
/// The run's wake-up event service: one for the whole run, every process
/// a listener and a notifier (a load test has up to 24 clients and 4 rogues).
pub const WAKE: &str = "lsmdp/control/wake";

/// Robot `robot`'s actions ([`crate::ActionMsg`]).
pub fn action(robot: usize) -> String {
    format!("lsmdp/world/action/{robot}")
}

/// Robot `robot`'s beliefs after each tick ([`crate::Telemetry`]).
pub fn telemetry(robot: usize) -> String {
    format!("lsmdp/agent/telemetry/{robot}")
}
