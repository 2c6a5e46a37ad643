//! The bus between hosts. iceoryx2 joins the processes of one host; this
//! crate joins hosts over Zenoh, the transport of dora-rs and ROS 2's
//! rmw_zenoh. A solver host (`lsmdp serve solver`) answers batches from any
//! run on the network, of any layout, with a solver of that layout
//! (`solver_host`); a run whose solvers are remote (`lsmdp run --solver`)
//! has a bridge in the solver's place, which opens its layout at each host
//! (`opening`), sends each robot's batches to one host and moves them when
//! a host goes (`remote_solver`). A run whose robots are on robot hosts (`lsmdp serve
//! robot`) has a relay of its topics on each side (`relay`). Messages cross as the same fixed-layout bytes they have
//! in shared memory, in frames that carry the schema version
//! (`bus_schemas::frame`), under keys that keep runs apart (`keys`).

mod host_pool;
pub mod inbox;
pub mod keys;
pub mod opening;
pub mod relay;
pub mod remote_solver;
pub mod session;
pub mod solver_host;

/// What both kinds of solver bridge are told.
pub struct Common {
    /// The bus on this host: the run's, or the solver host's own.
    pub prefix: String,
    /// A Zenoh configuration file (JSON5; TLS, see docs/user-guide.md).
    pub zenoh_config: Option<std::path::PathBuf>,
}

/// Waits for the next round of a bridge's loop (something sent on the bus,
/// or `timeout`): false once it is to end (STOP from its launcher, a
/// signal, or its launcher gone), said on stderr.
pub(crate) fn next_round(
    bus: &bus_schemas::Bus,
    commands: &bus_schemas::Sub<bus_schemas::Command>,
    timeout: std::time::Duration,
) -> Result<bool, Failure> {
    if !bus.wait(timeout) {
        eprintln!("lsmdp-bridge: terminated");
        return Ok(false);
    }
    while let Some(c) = commands.receive().map_err(receive_failed)? {
        if bus.obeys(&c) && c.kind() == Some(bus_schemas::CommandKind::Stop) {
            eprintln!("lsmdp-bridge: stop");
            return Ok(false);
        }
    }
    Ok(true)
}

/// Why a bridge stopped.
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    /// Nothing a restart would mend (no usable solver host): the launcher
    /// ends the run with this reason.
    #[error("{0}")]
    CannotGoOn(String),
    /// Its Zenoh session did not open.
    #[error(transparent)]
    Session(#[from] session::SessionError),
    /// Anything else.
    #[error("{0}")]
    Error(String),
}

impl From<bus_schemas::BusError> for Failure {
    fn from(e: bus_schemas::BusError) -> Failure {
        Failure::Error(e.to_string())
    }
}

/// A port of the bus that cannot be read (its shared memory is damaged).
pub(crate) fn receive_failed(e: iceoryx2::port::ReceiveError) -> Failure {
    Failure::Error(format!("cannot read the bus: {e:?}"))
}

/// Watches the liveliness tokens matching `key`, those alive now included:
/// `seen(key, alive)` for each that appears or goes (a peer's session
/// closing takes its tokens with it). `what` names the watch in errors.
pub(crate) fn watch_tokens(
    session: &zenoh::Session,
    key: impl Into<String>,
    what: &'static str,
    seen: impl Fn(String, bool) + Send + Sync + 'static,
) -> Result<zenoh::pubsub::Subscriber<()>, Failure> {
    use zenoh::Wait;
    session
        .liveliness()
        .declare_subscriber(key.into())
        .history(true)
        .callback(move |s| seen(s.key_expr().to_string(), s.kind() == zenoh::sample::SampleKind::Put))
        .wait()
        .map_err(zenoh_failed(what))
}

/// A Zenoh declaration that failed: what it was for, and why.
pub(crate) fn zenoh_failed(what: &'static str) -> impl Fn(zenoh::Error) -> Failure {
    move |e| Failure::Error(format!("Zenoh: cannot {what}: {e}"))
}

impl From<String> for Failure {
    fn from(why: String) -> Failure {
        Failure::Error(why)
    }
}
