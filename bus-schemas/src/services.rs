//! Service names, their quality of service, and the ports each process opens.
//! Every service is opened here and nowhere else.

use std::fmt;
use std::time::Duration;

use iceoryx2::port::client::Client;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::messages::*;
use crate::names::{self, SOLVE, TABLE, WAKE};
use crate::qos::*;
use crate::shm::{file_prefix, keep_to_owner};

/// The iceoryx2 service flavour of every port: inter-process, one thread per port.
pub type Ipc = ipc::Service;

/// A publisher of `T`, knowing its service's name (which its errors say).
pub struct Pub<T: fmt::Debug + ZeroCopySend + 'static> {
    port: Publisher<Ipc, T, ()>,
    service: String,
}

impl<T: fmt::Debug + ZeroCopySend + 'static> Pub<T> {
    /// The name of the service it publishes on.
    pub fn service(&self) -> &str {
        &self.service
    }
}

impl<T: fmt::Debug + ZeroCopySend + 'static> std::ops::Deref for Pub<T> {
    type Target = Publisher<Ipc, T, ()>;
    fn deref(&self) -> &Self::Target {
        &self.port
    }
}

/// A subscriber to `T`.
pub type Sub<T> = Subscriber<Ipc, T, ()>;

/// A robot's connection to the solver: batches of requests out, results back.
pub type SolveClient = Client<Ipc, [SolveRequestMsg], (), [SolveResultMsg], ()>;

/// A batch the solver has received and not yet answered.
pub type ActiveSolve = iceoryx2::active_request::ActiveRequest<Ipc, [SolveRequestMsg], (), [SolveResultMsg], ()>;

/// Who sent a request: the solver queues and serves by it.
pub type ClientId = iceoryx2::identifiers::UniqueClientId;

/// A batch sent to the solver, waiting for its answer.
pub type PendingSolve = iceoryx2::pending_response::PendingResponse<Ipc, [SolveRequestMsg], (), [SolveResultMsg], ()>;

/// Answers a batch: false when its client has left (or the answer could not
/// be sent); the request, with the shared memory it holds, is dropped either way.
pub fn answer(active: ActiveSolve, answers: &[SolveResultMsg]) -> bool {
    let connected = active.is_connected();
    let sent = active
        .loan_slice_uninit(answers.len())
        .map(|r| r.write_from_slice(answers).send());
    connected && matches!(sent, Ok(Ok(())))
}

/// The solver's end of `solver/solve`.
pub type SolveServer = Server<Ipc, [SolveRequestMsg], (), [SolveResultMsg], ()>;

/// A reader of the solver's tables: the answer is one `[f32]` slice in shared
/// memory, the values of every valid state then their five policy entries
/// (empty when the table does not exist).
pub type TableClient = Client<Ipc, TableRequest, (), [f32], ()>;

/// The solver's end of `solver/table`.
pub type TableServer = Server<Ipc, TableRequest, (), [f32], ()>;

/// The `solver/solve` service itself, from which both ends are made.
type SolveService =
    iceoryx2::service::port_factory::request_response::PortFactory<Ipc, [SolveRequestMsg], (), [SolveResultMsg], ()>;

/// Something on the bus went wrong: which service or port, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BusError {
    /// iceoryx2 refused: what was being done, and iceoryx2's error as it
    /// debug-prints (its errors are enums, most without a message).
    #[error("{what}: {problem}")]
    Refused {
        /// The service, port or step.
        what: String,
        /// iceoryx2's error.
        problem: String,
    },
    /// The run's prefix is not one.
    #[error(transparent)]
    Prefix(#[from] PrefixError),
}

pub(crate) fn fail(what: &str) -> impl Fn(&dyn fmt::Debug) -> BusError + '_ {
    move |e| BusError::Refused {
        what: what.to_string(),
        problem: format!("{e:?}"),
    }
}

/// One process's membership of one run's bus.
pub struct Bus {
    node: Node<Ipc>,
    prefix: String,
    /// The launcher this process was started by, when it was: once that
    /// process is gone, so is the run.
    launcher: Option<u32>,
    /// The run's token from that launcher: only commands carrying it are obeyed.
    token: Option<u64>,
    /// This process's ends of the run's wake-up event (see [`Bus::wait`]).
    wake: Wake,
}

/// The ends of the run's wake-up event: every send notifies it, every wait
/// waits on it, so a process looks at its ports when something was sent
/// instead of polling them.
struct Wake {
    listener: iceoryx2::port::listener::Listener<Ipc>,
    notifier: iceoryx2::port::notifier::Notifier<Ipc>,
}

/// How long a wait lasts at most when nothing wakes it: what a process that
/// does not notify (a test's rogue publisher, a history handed to a late
/// joiner) may wait to be seen, and how late a signal or a dead launcher
/// is noticed.
pub const FALLBACK_POLL: Duration = Duration::from_millis(50);

/// The environment variable in which a launcher (`lsmdp run`, `lsmdp
/// loadtest`) gives the processes it starts its pid: they end with it.
pub const LAUNCHER_PID: &str = "LSMDP_LAUNCHER_PID";

/// The environment variable in which a launcher gives the processes it
/// starts the run's token: they obey only commands that carry it.
pub const RUN_TOKEN: &str = "LSMDP_RUN_TOKEN";

/// A fresh, unguessable run token for a launcher to hand its processes.
pub fn new_run_token() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    h.finish()
}

/// Set by SIGINT, SIGTERM or SIGHUP: the only signals that end a process
/// (besides SIGKILL). Others (SIGCONT after a pause, SIGURG, SIGUSR1, ...) do not.
fn termination_flag() -> &'static std::sync::Arc<std::sync::atomic::AtomicBool> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGPROF, SIGTERM, SIGUSR1, SIGUSR2};
    static FLAG: std::sync::OnceLock<std::sync::Arc<std::sync::atomic::AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        for signal in [SIGINT, SIGTERM, SIGHUP] {
            // Registering fails only for forbidden signals, which these are not.
            let _ = signal_hook::flag::register(signal, std::sync::Arc::clone(&flag));
        }
        // Signals whose default is to end the process but that ask nothing of
        // ours: taken in and dropped.
        let ignored = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        for signal in [SIGUSR1, SIGUSR2, SIGPROF] {
            let _ = signal_hook::flag::register(signal, std::sync::Arc::clone(&ignored));
        }
        flag
    })
}

/// Whether SIGINT, SIGTERM or SIGHUP has arrived since the first `Bus` was joined.
pub fn termination_requested() -> bool {
    termination_flag().load(std::sync::atomic::Ordering::Relaxed)
}

/// A bus prefix that is not 1 to 32 letters, digits, `_` or `-`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("bus prefix `{0}` must be 1 to 32 letters, digits, `_` or `-`")]
pub struct PrefixError(pub String);

/// Checks a run's bus prefix (also the `--prefix` flags' parser): 1 to 32
/// letters, digits, `_` or `-`.
pub fn parse_prefix(prefix: &str) -> Result<String, PrefixError> {
    let valid = !prefix.is_empty()
        && prefix.len() <= 32
        && prefix.bytes().all(|b| b.is_ascii_alphanumeric() || b"_-".contains(&b));
    if !valid {
        return Err(PrefixError(prefix.to_string()));
    }
    Ok(prefix.to_string())
}

/// The iceoryx2 configuration of the run with `prefix`: the defaults, not a
/// config file (every process of a run must agree), under the run's prefix.
pub(crate) fn run_config(prefix: &str) -> Result<Config, BusError> {
    parse_prefix(prefix)?;
    // iceoryx2 warns, with a dump of its service's configuration, of every
    // dead node it cleans up after, which runs killed on purpose leave; its
    // errors stay, and IOX2_LOG_LEVEL still chooses.
    static QUIET: std::sync::Once = std::sync::Once::new();
    QUIET.call_once(|| iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error));
    let mut config = Config::default();
    config.global.prefix = FileName::new(file_prefix(prefix).as_bytes()).map_err(|e| fail("bus prefix")(&e))?;
    Ok(config)
}

impl Bus {
    /// Joins the bus of the run with `prefix` (see [`parse_prefix`]) as the process `name`.
    pub fn join(prefix: &str, name: &str) -> Result<Bus, BusError> {
        let config = run_config(prefix)?;
        let node_name = NodeName::new(name).map_err(|e| fail("node name")(&e))?;
        termination_flag();
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            // iceoryx2 would end a wait on any signal (SIGCONT too); ours are above.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| fail("cannot join the bus")(&e))?;
        let wake = Wake::open(&node)?;
        keep_to_owner(prefix);
        let parent = std::os::unix::process::parent_id();
        let launcher = std::env::var(LAUNCHER_PID)
            .ok()
            .and_then(|v| v.parse::<u32>().ok())
            .filter(|&pid| pid == parent);
        let token = std::env::var(RUN_TOKEN).ok().and_then(|v| v.parse().ok());
        Ok(Bus {
            node,
            prefix: prefix.to_string(),
            launcher,
            token,
            wake,
        })
    }

    /// Whether a launcher started this process (and ends it with STOP).
    pub fn supervised(&self) -> bool {
        self.launcher.is_some()
    }

    /// The run's prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// Waits until a process of the run sends something (any message, to
    /// anyone: see [`Bus::send`]) or `timeout` passes, whichever comes
    /// first; false once SIGINT, SIGTERM or SIGHUP has arrived, or the
    /// launcher that started this process has died (no process outlives its
    /// run). A launcher itself outlives its shell.
    pub fn wait(&self, timeout: Duration) -> bool {
        // iceoryx2 hands the timeout to its socket as a timeval: one under a
        // microsecond would be 0 there, which the socket takes as no timeout
        // at all, and the wait would last until some event came.
        let woken = match timeout < MICROSECOND {
            true => self.wake.listener.try_wait(|_| {}),
            false => self.wake.listener.timed_wait(|_| {}, timeout),
        };
        if woken.is_err() {
            std::thread::sleep(timeout); // no event: the wait is a poll
        }
        self.running()
    }

    /// Sleeps for `timeout` whatever is sent (a pause a solver asked for);
    /// false as [`Bus::wait`] is.
    pub fn sleep(&self, timeout: Duration) -> bool {
        std::thread::sleep(timeout);
        self.running()
    }

    /// Whether no termination signal has come and the launcher lives.
    fn running(&self) -> bool {
        !termination_requested()
            && self
                .launcher
                .is_none_or(|pid| std::os::unix::process::parent_id() == pid)
    }

    /// Wakes every process of the run waiting in [`Bus::wait`], after
    /// something was sent that does not go through [`Bus::send`] (a solve
    /// request, an answer). A notification that cannot be delivered (a
    /// process gone) is no error: waits end on their timeout anyway.
    pub fn wake(&self) {
        let _ = self.wake.notifier.notify();
    }

    /// Publishes one value by copy, and wakes the run.
    pub fn send<T: fmt::Debug + ZeroCopySend + 'static>(&self, publisher: &Pub<T>, value: T) -> Result<(), BusError> {
        publisher
            .port
            .send_copy(value)
            .map_err(|e| fail(&format!("cannot send on {}", publisher.service))(&e))?;
        self.wake();
        Ok(())
    }

    /// Whether to obey `command`: this schema, and from this process's own
    /// launcher (its token) when it was started by one; any other is said
    /// once on stderr and ignored.
    pub fn obeys(&self, command: &Command) -> bool {
        let ours = command.schema == SCHEMA_VERSION && self.token.is_none_or(|t| t == command.token);
        if !ours {
            eprintln!(
                "{}: ignored a command ({}) that is not from this run's launcher",
                self.node.name(),
                command.command
            );
        }
        ours
    }

    /// Whether a live process of this run joined its bus as `name` (the
    /// solver joins as `solver`, the world as `world`).
    pub fn has_live_node(&self, name: &str) -> bool {
        self.live_nodes().iter().any(|n| n == name)
    }

    /// The names of the live processes on this run's bus, this one included.
    pub fn live_nodes(&self) -> Vec<String> {
        use iceoryx2::node::NodeView;
        let mut names = Vec::new();
        let _ = Node::<Ipc>::list(self.node.config(), |state| {
            if let NodeState::Alive(view) = &state {
                names.push(view.details().as_ref().map_or(String::new(), |d| d.name().to_string()));
            }
            CallbackProgression::Continue
        });
        names
    }

    /// Frees what processes that died left on this run's bus.
    pub fn cleanup_dead_nodes(&self) {
        let _ = self.node.try_cleanup_dead_nodes();
    }

    fn pubsub<T: fmt::Debug + ZeroCopySend + 'static>(
        &self,
        name: &str,
        qos: Qos,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>, BusError> {
        let service_name = ServiceName::new(name).map_err(|e| fail(name)(&e))?;
        self.node
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .history_size(qos.history)
            .subscriber_max_buffer_size(qos.buffer)
            .max_publishers(qos.publishers)
            .max_subscribers(16)
            .max_nodes(32)
            .open_or_create()
            .map_err(|e| fail(&format!("cannot open service {name}"))(&e))
    }

    fn publisher<T: fmt::Debug + ZeroCopySend + 'static>(&self, name: &str, qos: Qos) -> Result<Pub<T>, BusError> {
        let port = self
            .pubsub::<T>(name, qos)?
            .publisher_builder()
            .create()
            .map_err(|e| fail(&format!("cannot publish on {name}"))(&e))?;
        Ok(Pub {
            port,
            service: name.to_string(),
        })
    }

    fn subscriber<T: fmt::Debug + ZeroCopySend + 'static>(&self, name: &str, qos: Qos) -> Result<Sub<T>, BusError> {
        self.pubsub::<T>(name, qos)?
            .subscriber_builder()
            .buffer_size(qos.buffer)
            .create()
            .map_err(|e| fail(&format!("cannot subscribe to {name}"))(&e))
    }
}

impl Bus {
    /// The world's state publisher; late joiners get the whole episode so far.
    pub fn world_state_publisher(&self) -> Result<Pub<WorldState>, BusError> {
        self.publisher(names::WORLD_STATE, WORLD_STATE_QOS)
    }

    /// Subscribes to the world's states, history included.
    pub fn world_state_subscriber(&self) -> Result<Sub<WorldState>, BusError> {
        self.subscriber(names::WORLD_STATE, WORLD_STATE_QOS)
    }

    /// The world's publisher of the run's header (a restarted world or a
    /// record player sends it too).
    pub fn run_header_publisher(&self) -> Result<Pub<RunHeader>, BusError> {
        self.publisher(names::RUN_HEADER, RUN_HEADER_QOS)
    }

    /// Subscribes to the run's header; a late joiner gets it at once.
    pub fn run_header_subscriber(&self) -> Result<Sub<RunHeader>, BusError> {
        self.subscriber(names::RUN_HEADER, RUN_HEADER_QOS)
    }

    /// Robot `robot`'s action publisher.
    pub fn action_publisher(&self, robot: usize) -> Result<Pub<ActionMsg>, BusError> {
        self.publisher(&names::action(robot), ACTION_QOS)
    }

    /// The world's subscriber to robot `robot`'s actions.
    pub fn action_subscriber(&self, robot: usize) -> Result<Sub<ActionMsg>, BusError> {
        self.subscriber(&names::action(robot), ACTION_QOS)
    }

    /// Robot `robot`'s telemetry publisher.
    pub fn telemetry_publisher(&self, robot: usize) -> Result<Pub<Telemetry>, BusError> {
        self.publisher(&names::telemetry(robot), TELEMETRY_QOS)
    }

    /// Subscribes to robot `robot`'s telemetry.
    pub fn telemetry_subscriber(&self, robot: usize) -> Result<Sub<Telemetry>, BusError> {
        self.subscriber(&names::telemetry(robot), TELEMETRY_QOS)
    }

    /// The ready handshake, sent once by each process.
    pub fn hello_publisher(&self) -> Result<Pub<Hello>, BusError> {
        self.publisher(names::HELLO, HELLO_QOS)
    }

    /// The launcher's view of the handshakes.
    pub fn hello_subscriber(&self) -> Result<Sub<Hello>, BusError> {
        self.subscriber(names::HELLO, HELLO_QOS)
    }

    /// The launcher's commands.
    pub fn command_publisher(&self) -> Result<Pub<Command>, BusError> {
        self.publisher(names::COMMAND, COMMAND_QOS)
    }

    /// A process's subscriber to the launcher's commands.
    pub fn command_subscriber(&self) -> Result<Sub<Command>, BusError> {
        self.subscriber(names::COMMAND, COMMAND_QOS)
    }

    /// The solver's counters.
    pub fn stats_publisher(&self) -> Result<Pub<SolverStatsMsg>, BusError> {
        self.publisher(names::SOLVER_STATS, SOLVER_STATS_QOS)
    }

    /// Watches the solver's counters.
    pub fn stats_subscriber(&self) -> Result<Sub<SolverStatsMsg>, BusError> {
        self.subscriber(names::SOLVER_STATS, SOLVER_STATS_QOS)
    }

    /// A run's bridge's reports of the remote solver hosts it uses.
    pub fn host_report_publisher(&self) -> Result<Pub<HostReport>, BusError> {
        self.publisher(names::HOST_REPORTS, HOST_REPORTS_QOS)
    }

    /// The launcher's view of those reports.
    pub fn host_report_subscriber(&self) -> Result<Sub<HostReport>, BusError> {
        self.subscriber(names::HOST_REPORTS, HOST_REPORTS_QOS)
    }

    fn solve_service(&self) -> Result<SolveService, BusError> {
        let name = ServiceName::new(SOLVE).map_err(|e| fail(SOLVE)(&e))?;
        self.node
            .service_builder(&name)
            .request_response::<[SolveRequestMsg], [SolveResultMsg]>()
            .max_clients(32)
            .max_servers(4)
            .max_nodes(64)
            .max_active_requests_per_client(2)
            .max_response_buffer_size(2)
            .open_or_create()
            .map_err(|e| fail(&format!("cannot open service {SOLVE}"))(&e))
    }

    /// A robot's client of the solver.
    pub fn solve_client(&self) -> Result<SolveClient, BusError> {
        self.solve_service()?
            .client_builder()
            .initial_max_slice_len(MAX_BATCH)
            .create()
            .inspect(|_| self.wake()) // the solver connects to it on waking
            .map_err(|e| fail("cannot create a solver client")(&e))
    }

    /// The solver's server.
    pub fn solve_server(&self) -> Result<SolveServer, BusError> {
        self.solve_service()?
            .server_builder()
            .initial_max_slice_len(MAX_BATCH)
            .create()
            .map_err(|e| fail("cannot create the solver server")(&e))
    }

    fn table_service(
        &self,
    ) -> Result<
        iceoryx2::service::port_factory::request_response::PortFactory<Ipc, TableRequest, (), [f32], ()>,
        BusError,
    > {
        let name = ServiceName::new(TABLE).map_err(|e| fail(TABLE)(&e))?;
        self.node
            .service_builder(&name)
            .request_response::<TableRequest, [f32]>()
            .max_clients(32)
            .max_servers(4)
            .max_nodes(64)
            .open_or_create()
            .map_err(|e| fail(&format!("cannot open service {TABLE}"))(&e))
    }

    /// A reader of the solver's tables.
    pub fn table_client(&self) -> Result<TableClient, BusError> {
        self.table_service()?
            .client_builder()
            .create()
            .inspect(|_| self.wake()) // the solver connects to it on waking
            .map_err(|e| fail("cannot create a table client")(&e))
    }

    /// The solver's table server; answers grow as tables need.
    pub fn table_server(&self) -> Result<TableServer, BusError> {
        self.table_service()?
            .server_builder()
            .initial_max_slice_len(1 << 16)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| fail("cannot create the table server")(&e))
    }

    /// Announces this process as ready, with this build's schema version
    /// (or, for tests of the refusal, the version in `LSMDP_TEST_SCHEMA_VERSION`).
    /// Keep the returned publisher for the process's life: it holds the hello.
    pub fn say_hello(&self, role: Role, robot: usize) -> Result<Pub<Hello>, BusError> {
        self.say_hello_serving(role, robot, "")
    }

    /// [`Bus::say_hello`], saying what it serves on (`detail`, cut to 64
    /// bytes): a solver names its backend, so its launcher need not read its log.
    pub fn say_hello_serving(&self, role: Role, robot: usize, detail: &str) -> Result<Pub<Hello>, BusError> {
        let (detail, detail_len) = fixed_text(detail);
        let hello = Hello {
            magic: HELLO_MAGIC,
            schema: announced_schema(),
            role: role as u32,
            robot: robot as u32,
            pid: std::process::id(),
            detail_len,
            detail,
        };
        let publisher = self.hello_publisher()?;
        self.send(&publisher, hello)?;
        Ok(publisher)
    }
}

/// Hands a publisher's history to subscribers that joined since it last
/// sent (iceoryx2 otherwise delivers it only with the next sample).
pub fn deliver_history<T: fmt::Debug + ZeroCopySend + 'static>(publisher: &Pub<T>) {
    use iceoryx2::port::update_connections::UpdateConnections;
    // A failed connection is retried on the next call.
    let _ = publisher.update_connections();
}

/// The shortest timeout iceoryx2's event socket can wait for.
const MICROSECOND: Duration = Duration::from_micros(1);

impl Wake {
    fn open(node: &Node<Ipc>) -> Result<Wake, BusError> {
        let name = ServiceName::new(WAKE).map_err(|e| fail(WAKE)(&e))?;
        let service = node
            .service_builder(&name)
            .event()
            .max_listeners(64)
            .max_notifiers(64)
            .max_nodes(64)
            .open_or_create()
            .map_err(|e| fail(&format!("cannot open service {WAKE}"))(&e))?;
        Ok(Wake {
            listener: service
                .listener_builder()
                .create()
                .map_err(|e| fail(&format!("cannot listen on {WAKE}"))(&e))?,
            notifier: service
                .notifier_builder()
                .create()
                .map_err(|e| fail(&format!("cannot notify on {WAKE}"))(&e))?,
        })
    }
}

/// The schema version this process announces: this build's, or, for tests
/// of the refusal, the version in `LSMDP_TEST_SCHEMA_VERSION`.
pub fn announced_schema() -> u32 {
    std::env::var("LSMDP_TEST_SCHEMA_VERSION")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(SCHEMA_VERSION)
}

/// The refusal of a process that speaks another schema, or `None` if it is ours.
pub fn check_schema(who: &str, schema: u32) -> Option<String> {
    (schema != SCHEMA_VERSION)
        .then(|| format!("{who} speaks bus schema version {schema}, this build speaks version {SCHEMA_VERSION}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wait shorter than a microsecond (what is left of a deadline that
    /// has all but passed) ends, as a zero wait does, instead of blocking
    /// until some event comes.
    #[test]
    fn a_wait_under_a_microsecond_ends() {
        let prefix = format!("t{}_wait_", std::process::id());
        let (done, ended) = std::sync::mpsc::channel();
        let waiting = prefix.clone();
        std::thread::spawn(move || {
            let bus = Bus::join(&waiting, "waiter").unwrap();
            for nanos in [1, 500, 999] {
                bus.wait(Duration::from_nanos(nanos));
            }
            let _ = done.send(());
        });
        // Liveness, not timing: nothing here sends an event, so a wait that blocks never ends.
        let result = ended.recv_timeout(Duration::from_secs(30));
        Bus::remove_leftovers(&prefix);
        assert!(result.is_ok(), "a wait of under a microsecond blocked");
    }
}
