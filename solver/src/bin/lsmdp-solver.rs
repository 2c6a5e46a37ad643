//! `lsmdp-solver`: the one solver process every robot shares. A
//! request-response server on `lsmdp/solver/solve` over the library's
//! [`Solver`]: tables stay here, cached by content hash, evicted over a budget.

use bus_schemas::process::ProcessError;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use bus_schemas::{
    ActiveSolve, Bus, ClientId, CommandKind, FALLBACK_POLL, MAX_BATCH, MAX_QUERY, Role, SCHEMA_VERSION, SolveResultMsg,
    SolverStatsMsg,
};
use clap::Parser;
use solver::queue::{FairQueue, Queued, Round, next_round};
use solver::request::{DecodeError, decode};
use solver::{
    Backend, BackendChoice, BackendOptions, DeviceBudget, SolveError, SolveRequest, SolveResult, Solver, TableId,
    open_backend,
};
use world::Layout;

/// The shared value-iteration server.
#[derive(Parser)]
#[command(name = "lsmdp-solver", version)]
struct Args {
    /// The run's bus prefix.
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: String,
    /// The layout file [default: the built-in small world].
    #[arg(long, value_name = "FILE")]
    layout: Option<std::path::PathBuf>,
    /// Solver threads (0: one per core).
    #[arg(long, default_value_t = 0, value_parser = solver::parse_threads)]
    threads: usize,
    /// Solved tables kept for warm starts and repeats, in MiB; the least recently used beyond it are dropped.
    #[arg(long, value_name = "MIB", default_value_t = 2048, value_parser = solver::parse_mib)]
    cache_mib: u64,
    /// auto (a real GPU if there is one, else the CPU), cpu or wgpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// Batches that may wait; beyond, a client is answered busy at once.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..))]
    queue_capacity: u32,
    /// Host memory the CPU backend may hold (tables, a batch's scratch, the layout's data), in MiB [default: what the machine has available].
    #[arg(long, value_name = "MIB", value_parser = solver::parse_mib)]
    memory_mib: Option<u64>,
    /// Device memory the wgpu backend may hold, in MiB [default: whatever the adapter can allocate].
    #[arg(long, value_name = "MIB", value_parser = solver::parse_mib)]
    gpu_memory_mib: Option<u64>,
    /// How long one round of solves may hold the solver, in ms: a solve still running then pauses (after its current sweep) and goes on in a later round, after the other clients' batches.
    #[arg(long, value_name = "MS", default_value_t = 250, value_parser = clap::value_parser!(u64).range(1..=3_600_000))]
    round_budget_ms: u64,
}

fn main() -> ExitCode {
    let args = match bus_schemas::process::parse_args::<Args>("lsmdp-solver") {
        Ok(a) => a,
        Err(code) => return code,
    };
    match serve(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => e.exit("lsmdp-solver"),
    }
}

fn serve(args: &Args) -> Result<(), ProcessError> {
    let layout = match &args.layout {
        Some(p) => Layout::load(p)?,
        None => Layout::default_small(),
    };
    let bus = Bus::join(&args.prefix, "solver")?;
    let server = bus.solve_server()?;
    let tables = bus.table_server()?;
    let stats_publisher = bus.stats_publisher()?;
    let commands = bus.command_subscriber()?;
    let mut solver = open_solver(args, &layout)?;
    let _hello = bus.say_hello_serving(Role::Solver, 0, &solver.backend().describe())?;
    eprintln!(
        "lsmdp-solver: serving {}x{} on {}, table cache {} MiB",
        layout.width(),
        layout.height(),
        solver.backend().describe(),
        args.cache_mib
    );
    let mut queue: FairQueue<ClientId, Waiting> = FairQueue::new(args.queue_capacity as usize);
    let mut counts = Counts::default();
    let budget = Duration::from_millis(args.round_budget_ms);
    // Paused solves waiting: go on at once; else wait for a request.
    while bus.wait(if queue.is_empty() {
        FALLBACK_POLL
    } else {
        Duration::ZERO
    }) {
        while let Some(c) = commands.receive()? {
            if bus.obeys(&c) && c.kind() == Some(CommandKind::Stop) {
                eprintln!("lsmdp-solver: stop");
                return Ok(());
            }
        }
        answer_table_reads(&bus, &tables, &solver)?;
        take_arrivals(&bus, &server, &mut queue, &mut counts)?;
        // Then a round of batches, one client at a time, solved together.
        let Round {
            batches: mut round,
            gone,
        } = next_round(&mut queue, MAX_ROUND);
        for waiting in gone {
            // Its client left while it waited, or a paused batch found the queue full.
            solver.abandon(&waiting.unanswered());
            counts.abandoned += u64::from(!waiting.active.is_connected());
        }
        if round.is_empty() {
            continue;
        }
        let started = Instant::now();
        serve_round(&mut solver, &mut round, started + budget);
        // A client that died during the round shows as gone once its node is cleaned up.
        if started.elapsed() > Duration::from_millis(100) {
            bus.cleanup_dead_nodes();
        }
        // The answers go out here; the stats sent after them wake their clients.
        for mut waiting in round {
            let Some(answers) = waiting.answered() else {
                // Paused: behind the other clients' batches, to go on next turn.
                waiting.resumed = true;
                let origin = waiting.active.origin();
                if let Err(waiting) = queue.push(origin, waiting) {
                    solver.abandon(&waiting.unanswered());
                }
                continue;
            };
            counts.errors += answers.iter().filter(|a| a.status != SolveResultMsg::OK).count() as u64;
            reply(waiting.active, &answers, &mut counts);
            counts.batches += 1;
        }
        counts.last_batch_ms = started.elapsed().as_secs_f64() * 1e3;
        bus.send(&stats_publisher, stats_message(&solver, &counts, queue.len()))?;
    }
    eprintln!("lsmdp-solver: terminated by signal");
    Ok(())
}

/// The solver of `layout` on the backend and within the limits `args` ask for.
fn open_solver(args: &Args, layout: &Layout) -> Result<Solver<Box<dyn Backend>>, SolveError> {
    let options = BackendOptions {
        threads: args.threads,
        memory_bytes: args.memory_mib.map(|m| m << 20),
        device: DeviceBudget {
            binding_bytes: None,
            memory_bytes: args.gpu_memory_mib.map(|m| m << 20),
        },
    };
    let cache = usize::try_from(args.cache_mib << 20).unwrap_or(usize::MAX);
    Ok(Solver::new(open_backend(args.backend, layout, options)?, cache))
}

/// Answers every read of a whole table (`lsmdp-agent` rebuilding, tools):
/// its values then its policy, or nothing when it is not held.
fn answer_table_reads(
    bus: &Bus,
    tables: &bus_schemas::TableServer,
    solver: &Solver<Box<dyn Backend>>,
) -> Result<(), ProcessError> {
    while let Some(active) = tables.receive()? {
        let id = TableId(active.payload().table);
        let (values, policy) = solver.backend().read_table(id).unwrap_or_default();
        let Ok(response) = active.loan_slice_uninit(values.len() + policy.len()) else {
            continue; // the reader left
        };
        let _ = response
            .write_from_fn(|i| {
                if i < values.len() {
                    values[i]
                } else {
                    policy[i - values.len()]
                }
            })
            .send();
        bus.wake();
    }
    Ok(())
}

/// Everything that arrived joins the queue, or is told to come back (busy).
fn take_arrivals(
    bus: &Bus,
    server: &bus_schemas::SolveServer,
    queue: &mut FairQueue<ClientId, Waiting>,
    counts: &mut Counts,
) -> Result<(), ProcessError> {
    while let Some(active) = server.receive()? {
        if let Err(waiting) = queue.push(active.origin(), Waiting::new(active)) {
            // Come back in about half a round: the queue will have moved.
            let retry = ((counts.last_batch_ms / 2.0) as u32).clamp(1, 100);
            let mut busy = empty(SolveResultMsg::BUSY, 0);
            busy.retry_after_ms = retry;
            counts.busy += 1;
            let answers = vec![busy; waiting.answers.len().max(1)];
            reply(waiting.active, &answers, counts);
            bus.wake();
        }
    }
    Ok(())
}

/// The solver's counters after a round, for its stats topic.
fn stats_message(solver: &Solver<Box<dyn Backend>>, counts: &Counts, queued: usize) -> SolverStatsMsg {
    let s = solver.stats();
    SolverStatsMsg {
        schema: SCHEMA_VERSION,
        reserved: 0,
        batches: counts.batches,
        requests: s.requests,
        cached: s.cached,
        errors: counts.errors,
        sweeps: s.sweeps,
        evicted: s.evicted,
        table_bytes: solver.table_bytes() as u64,
        last_batch_ms: counts.last_batch_ms,
        backups: solver.backend().backups(),
        busy: counts.busy,
        abandoned: counts.abandoned,
        queued: queued as u64,
    }
}

/// The most requests one round solves together (a round takes one batch per
/// client in turn until it has this many).
const MAX_ROUND: usize = 4 * MAX_BATCH;

/// What the solver counts beyond the library's [`Solver`] stats.
#[derive(Default)]
struct Counts {
    batches: u64,
    errors: u64,
    busy: u64,
    abandoned: u64,
    last_batch_ms: f64,
}

/// Answers one batch; a client that left is counted, not an error.
fn reply(active: ActiveSolve, answers: &[SolveResultMsg], counts: &mut Counts) {
    if !bus_schemas::answer(active, answers) {
        counts.abandoned += 1;
    }
}

/// A client's batch waiting for its answers: decoded once, answered request
/// by request as its solves finish (a round's deadline may pause some).
struct Waiting {
    active: ActiveSolve,
    /// The batch as the library's requests, or why it cannot be.
    requests: Result<Vec<SolveRequest>, DecodeError>,
    answers: Vec<Option<SolveResultMsg>>,
    /// Whether a round's deadline has paused some of its solves.
    resumed: bool,
}

impl Waiting {
    fn new(active: ActiveSolve) -> Waiting {
        let requests = decode(active.payload());
        let answers = vec![None; active.payload().len()];
        Waiting {
            active,
            requests,
            answers,
            resumed: false,
        }
    }

    /// The requests not answered yet, in order.
    fn unanswered(&self) -> Vec<SolveRequest> {
        let Ok(requests) = &self.requests else {
            return Vec::new();
        };
        requests
            .iter()
            .zip(&self.answers)
            .filter(|(_, a)| a.is_none())
            .map(|(r, _)| r.clone())
            .collect()
    }

    /// Fills the unanswered slots in order, `None` leaving one open.
    fn fill(&mut self, answers: impl IntoIterator<Item = Option<SolveResultMsg>>) {
        let mut answers = answers.into_iter();
        for slot in self.answers.iter_mut().filter(|a| a.is_none()) {
            *slot = answers.next().flatten();
        }
    }

    /// Every answer, once there is one for each request.
    fn answered(&self) -> Option<Vec<SolveResultMsg>> {
        self.answers.iter().copied().collect()
    }
}

impl Queued for Waiting {
    type Client = ClientId;
    fn client(&self) -> ClientId {
        self.active.origin()
    }
    fn connected(&self) -> bool {
        self.active.is_connected()
    }
    fn pending(&self) -> usize {
        self.answers.iter().filter(|a| a.is_none()).count()
    }
    fn resumed(&self) -> bool {
        self.resumed
    }
}

/// Answers what it can of a round of batches by `until`: solved as one
/// batch (a backend shares work across it), or batch by batch when that
/// fails, so one client's bad request is refused to it alone. A solve still
/// running at `until` leaves its slot open, to go on in a later round.
fn serve_round(solver: &mut Solver<Box<dyn Backend>>, round: &mut [Waiting], until: Instant) {
    let pending: Vec<Vec<SolveRequest>> = round.iter().map(Waiting::unanswered).collect();
    if round.iter().all(|w| w.requests.is_ok()) {
        let all: Vec<SolveRequest> = pending.concat();
        if let Ok(results) = solver.solve_until(&all, Some(until)) {
            let mut results = results.into_iter().map(|r| r.as_ref().map(encode));
            for (waiting, batch) in round.iter_mut().zip(&pending) {
                waiting.fill(results.by_ref().take(batch.len()));
            }
            return;
        }
    }
    for (waiting, requests) in round.iter_mut().zip(pending) {
        if let Err(e) = &waiting.requests {
            eprintln!("lsmdp-solver: refused a malformed batch: {e}");
            let refused = refusal(&SolveError::Invalid(e.to_string()));
            waiting.answers.fill(Some(refused));
            continue;
        }
        match solver.solve_until(&requests, Some(until)) {
            Ok(results) => waiting.fill(results.iter().map(|r| r.as_ref().map(encode))),
            Err(e) => {
                eprintln!("lsmdp-solver: refused a batch of {}: {e}", requests.len());
                solver.abandon(&requests);
                waiting.fill(vec![Some(refusal(&e)); requests.len()]);
            }
        }
    }
}

fn encode(r: &SolveResult) -> SolveResultMsg {
    let mut msg = empty(SolveResultMsg::OK, r.table.0);
    msg.sweeps = r.sweeps;
    msg.residual = r.residual;
    msg.cached = u32::from(r.cached);
    msg.query_len = r.q.len() as u32;
    for (i, (q, p)) in r.q.iter().zip(&r.policy).enumerate() {
        msg.q[i] = *q;
        msg.policy[i] = *p;
    }
    msg
}

fn refusal(e: &SolveError) -> SolveResultMsg {
    match e {
        SolveError::UnknownTable(id) => empty(SolveResultMsg::UNKNOWN_TABLE, *id),
        SolveError::OutOfMemory(_) => empty(SolveResultMsg::OUT_OF_MEMORY, 0),
        _ => empty(SolveResultMsg::INVALID, 0),
    }
}

fn empty(status: u32, table: u64) -> SolveResultMsg {
    SolveResultMsg {
        schema: SCHEMA_VERSION,
        status,
        table,
        sweeps: 0,
        residual: 0.0,
        cached: 0,
        query_len: 0,
        q: [[0.0; 5]; MAX_QUERY],
        policy: [[0.0; 5]; MAX_QUERY],
        retry_after_ms: 0,
        reserved: 0,
    }
}
