//! One layout's solver at a solver host, and the batches of that layout's
//! runs to it. A lane asks `lsmdp serve solver` for its solver (a *want*
//! file in the host's folder: `<bus>.want`, the solver's layout and memory
//! flags one per line; the host starts `lsmdp-solver` on that bus, or
//! writes `<bus>.refused` with one line), waits for the solver's hello,
//! then carries batches to it on a thread of its own, as iceoryx2 requests,
//! and its answers back. Each remote robot gets its own iceoryx2 client, so
//! the solver's fair queue and busy answers treat it as they treat a local
//! robot; tables stay with the solver, so a run's robots keep their batches
//! on one host (see `remote_solver`). A lane that ends removes its want
//! file, and the host stops its solver.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus_schemas::{Bus, FALLBACK_POLL, MAX_BATCH, PendingSolve, Role, SolveClient, SolveRequestMsg};
use zenoh::Wait;
use zenoh::query::Query;

use crate::inbox::Inbox;
use crate::opening::ShippedLayout;
use crate::{Failure, keys};
use bus_schemas::frame::{self, FrameError};

/// What a lane is told.
pub(super) struct LaneSpec {
    /// Its solver's bus.
    pub prefix: String,
    /// The layout, as a run shipped it (or the host's `--layout`).
    pub layout: ShippedLayout,
    /// Its fingerprint.
    pub fingerprint: u64,
    /// The solver's limit and cache (`lsmdp-solver --memory-mib`, `--cache-mib`).
    pub memory_mib: u64,
    /// Its table cache.
    pub cache_mib: u64,
    /// The host's folder, where it asks for its solver.
    pub folder: PathBuf,
    /// How refusals name the host.
    pub host_name: String,
    /// The host's Zenoh id and session, for the solver's counters.
    pub zid: String,
    /// The host's session.
    pub session: zenoh::Session,
}

/// What the host's loop hands a lane.
pub(super) enum LaneEvent {
    /// A batch of a run of its layout.
    Query(Query),
    /// A run's bridge left: its robots' clients and batches go.
    RunGone(String),
    /// End (the host stops, or makes room for another layout).
    Stop,
}

/// What a lane tells the host's loop.
pub(super) enum LaneNews {
    /// Its solver serves.
    Ready,
    /// Its solver did not start: why, in one line.
    Failed(String),
}

/// A remote robot's client of this host's solver.
struct Local {
    client: SolveClient,
    last_used: Instant,
}

/// A batch on its way through this host.
struct InFlight {
    query: Query,
    /// Its run and client.
    origin: (String, u128),
    batch: Vec<SolveRequestMsg>,
    /// The local request, once the solver took it in.
    pending: Option<PendingSolve>,
    arrived: Instant,
}

/// How long a remote robot's client is kept without a batch (a run's
/// clients go at once when its bridge does).
const IDLE_CLIENT: Duration = Duration::from_secs(600);

/// How long a batch may wait for this host's solver to take it in.
const UNDELIVERED: Duration = Duration::from_secs(30);

/// The most remote robots served at once (the solve service has 32 clients).
const MAX_REMOTE_CLIENTS: usize = 28;

/// Runs the lane of `spec` until [`LaneEvent::Stop`] or a signal, telling
/// `news` when its solver serves or fails; removes its want file at its end.
pub(super) fn run(spec: &LaneSpec, inbox: &Inbox<LaneEvent>, news: impl Fn(LaneNews)) {
    let want = spec.folder.join(format!("{}.want", spec.prefix));
    let refused = spec.folder.join(format!("{}.refused", spec.prefix));
    let shipped = spec.folder.join(format!("{}.toml", spec.prefix));
    if let Err(e) = serve(spec, inbox, &news, &want, &refused, &shipped) {
        news(LaneNews::Failed(e.to_string()));
    }
    for file in [&want, &refused, &shipped] {
        let _ = std::fs::remove_file(file);
    }
}

fn serve(
    spec: &LaneSpec,
    inbox: &Inbox<LaneEvent>,
    news: &impl Fn(LaneNews),
    want: &Path,
    refused: &Path,
    shipped: &Path,
) -> Result<(), Failure> {
    let bus = Bus::join(&spec.prefix, "bridge")?;
    let hello = bus.hello_subscriber()?;
    let stats = bus.stats_subscriber()?;
    let stats_out = spec
        .session
        .declare_publisher(keys::host_stats(&spec.zid, spec.fingerprint))
        .wait()
        .map_err(crate::zenoh_failed("publish the solver's counters"))?;
    ask_for_solver(spec, want, shipped)?;
    let schema = bus_schemas::announced_schema();
    let mut lane = Lane {
        bus: &bus,
        name: &spec.host_name,
        schema,
        locals: HashMap::new(),
        flights: Vec::new(),
    };
    let mut ready = false;
    loop {
        let waiting = lane.flights.iter().any(|f| f.pending.is_none());
        let timeout = match waiting || !ready {
            true => Duration::from_millis(20),
            false => FALLBACK_POLL,
        };
        if !bus.wait(timeout) {
            return Ok(());
        }
        while let Some(event) = inbox.next() {
            match event {
                LaneEvent::Query(query) => lane.take(query),
                LaneEvent::RunGone(run) => lane.drop_run(&run),
                LaneEvent::Stop => return Ok(()),
            }
        }
        if !ready {
            while let Some(h) = hello.receive().map_err(crate::receive_failed)? {
                ready |= Role::from_u32(h.role) == Some(Role::Solver);
            }
            if ready {
                news(LaneNews::Ready);
            } else if let Ok(why) = std::fs::read_to_string(refused) {
                news(LaneNews::Failed(why.trim().to_string()));
                return Ok(());
            }
            continue;
        }
        lane.deliver();
        lane.answer();
        while let Some(s) = stats.receive().map_err(crate::receive_failed)? {
            // Counters are advisory (a run's bridge picks the least queued host).
            let _ = stats_out.put(frame::encode(&[*s], schema)).wait();
        }
        let flights = &lane.flights;
        lane.locals.retain(|origin, local| {
            local.last_used.elapsed() < IDLE_CLIENT || flights.iter().any(|f| &f.origin == origin)
        });
    }
}

/// Writes the want file (and the shipped layout's text beside it): written
/// whole, then renamed, so the host never reads half of one.
fn ask_for_solver(spec: &LaneSpec, want: &Path, shipped: &Path) -> Result<(), Failure> {
    let write = |path: &Path, text: &str| -> Result<(), Failure> {
        let partial = path.with_extension("partial");
        std::fs::write(&partial, text)
            .and_then(|()| std::fs::rename(&partial, path))
            .map_err(|e| Failure::Error(format!("{}: cannot write: {e}", path.display())))
    };
    let layout = match &spec.layout {
        ShippedLayout::Builtin(name) => name.clone(),
        ShippedLayout::File { text, .. } => {
            write(shipped, text)?;
            shipped.display().to_string()
        }
    };
    let flags = [
        "--layout".to_string(),
        layout,
        "--memory-mib".into(),
        spec.memory_mib.to_string(),
        "--cache-mib".into(),
        spec.cache_mib.to_string(),
    ];
    write(want, &(flags.join("\n") + "\n"))
}

/// The lane's state between events.
struct Lane<'a> {
    bus: &'a Bus,
    name: &'a str,
    schema: u32,
    locals: HashMap<(String, u128), Local>,
    flights: Vec<InFlight>,
}

impl Lane<'_> {
    /// A query from a run: a batch to carry, or a refusal.
    fn take(&mut self, query: Query) {
        let key = query.key_expr().to_string();
        let Some(solve) = keys::parse_solve(&key) else {
            let _ = query.reply_err(format!("`{key}` is not a solve key")).wait();
            return;
        };
        let origin = (solve.run, solve.client);
        let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
        match frame::decode::<SolveRequestMsg>(&payload, MAX_BATCH) {
            Ok(batch) if !batch.is_empty() => self.flights.push(InFlight {
                query,
                origin,
                batch,
                pending: None,
                arrived: Instant::now(),
            }),
            Ok(_) => drop(query.reply_err("an empty batch").wait()),
            Err(e) => {
                let line = format!("refused a batch of run {} from its bridge: {e}", origin.0);
                // A run of another schema is refused when it opens; a batch that
                // still comes is said here.
                if !matches!(e, FrameError::Schema(_)) {
                    eprintln!("lsmdp-bridge: {line}");
                }
                let _ = query.reply_err(format!("solver host {}: {line}", self.name)).wait();
            }
        }
    }

    /// The run's bridge is gone (the run ended, or its bridge restarts): its
    /// robots' clients and batches here go with it. Its tables stay in the
    /// solver's cache, where any run may use them again.
    fn drop_run(&mut self, run: &str) {
        self.locals.retain(|origin, _| origin.0 != run);
        self.flights.retain(|f| f.origin.0 != run);
    }

    /// Hands batches not yet taken in to this host's solver.
    fn deliver(&mut self) {
        let bus = self.bus;
        let mut refusals = Vec::new();
        let busy_origins: Vec<(String, u128)> = self
            .flights
            .iter()
            .filter(|f| f.pending.is_some())
            .map(|f| f.origin.clone())
            .collect();
        for (i, flight) in self.flights.iter_mut().enumerate().filter(|(_, f)| f.pending.is_none()) {
            if flight.arrived.elapsed() > UNDELIVERED {
                refusals.push((
                    i,
                    format!("no solver has served this host for {} s", UNDELIVERED.as_secs()),
                ));
                continue;
            }
            if self.locals.len() >= MAX_REMOTE_CLIENTS && !self.locals.contains_key(&flight.origin) {
                // Full: the client idle longest makes room, unless every one has a batch here.
                let idle = self
                    .locals
                    .iter()
                    .filter(|(o, _)| !busy_origins.contains(o))
                    .min_by_key(|(_, l)| l.last_used);
                match idle.map(|(o, _)| o.clone()) {
                    Some(origin) => drop(self.locals.remove(&origin)),
                    None => {
                        refusals.push((i, format!("serves {MAX_REMOTE_CLIENTS} robots already")));
                        continue;
                    }
                }
            }
            let local = match self.locals.entry(flight.origin.clone()) {
                std::collections::hash_map::Entry::Occupied(o) => o.into_mut(),
                std::collections::hash_map::Entry::Vacant(v) => match bus.solve_client() {
                    Ok(client) => v.insert(Local {
                        client,
                        last_used: Instant::now(),
                    }),
                    Err(e) => {
                        refusals.push((i, e.to_string()));
                        continue;
                    }
                },
            };
            local.last_used = Instant::now();
            let sent = local
                .client
                .loan_slice_uninit(flight.batch.len())
                .map_err(|e| format!("{e:?}"))
                .and_then(|r| r.write_from_slice(&flight.batch).send().map_err(|e| format!("{e:?}")));
            match sent {
                // Not taken in: the solver connects to a new client when it wakes; try again.
                Ok(pending) if pending.number_of_server_connections() == 0 => {}
                Ok(pending) => flight.pending = Some(pending),
                // The robot's two batches in flight are the most a client has.
                Err(e) => refusals.push((i, format!("cannot pass the batch on: {e}"))),
            }
            bus.wake();
        }
        for (i, why) in refusals.into_iter().rev() {
            let flight = self.flights.swap_remove(i);
            let _ = flight
                .query
                .reply_err(format!("solver host {}: {why}", self.name))
                .wait();
        }
    }

    /// Sends back every answer the solver has given.
    fn answer(&mut self) {
        let (name, schema) = (self.name, self.schema);
        self.flights.retain(|flight| {
            let Some(pending) = &flight.pending else { return true };
            // Checked before receiving: the solver answers, then lets go.
            let gone = !pending.is_connected();
            match pending.receive() {
                Ok(Some(response)) => {
                    let bytes = frame::encode(response.payload(), schema);
                    let _ = flight.query.reply(flight.query.key_expr().clone(), bytes).wait();
                    false
                }
                Ok(None) if !gone => true,
                _ => {
                    let why = format!("solver host {name}: its solver dropped the batch (it is gone)");
                    let _ = flight.query.reply_err(why).wait();
                    false
                }
            }
        });
    }
}
