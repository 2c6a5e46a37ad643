//! A solver host's bridge (`lsmdp serve solver`): batches that runs on other
//! hosts send as Zenoh queries are carried to the solver on this host as
//! iceoryx2 requests, and its answers back. Each remote robot gets its own
//! iceoryx2 client, so the solver's fair queue and busy answers treat it as
//! they treat a local robot; tables stay with the solver, so a run's robots
//! keep their batches on one host (see `remote_solver`).

use std::collections::{HashMap, HashSet};
use std::time::{Duration, Instant};

use bus_schemas::{Bus, FALLBACK_POLL, MAX_BATCH, PendingSolve, Role, SolveClient, SolveRequestMsg};
use zenoh::Wait;
use zenoh::query::Query;

use crate::inbox::inbox;
use crate::{Common, Failure, keys, session};
use bus_schemas::frame::{self, FrameError};

/// What a solver host's bridge is told.
pub struct HostOptions {
    /// The bus of this host's solver, its layout and the Zenoh configuration.
    pub common: Common,
    /// The Zenoh endpoints it listens on.
    pub listen: Vec<String>,
    /// How runs' logs name it.
    pub name: String,
}

/// What Zenoh delivers to the loop.
enum Event {
    /// A batch from a run.
    Query(Query),
    /// A run's bridge appeared (true) or left.
    RunBridge(String, bool),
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

/// Serves batches from the Zenoh network until STOP, a signal, or the end
/// of the `lsmdp serve solver` that started it.
pub fn serve(options: &HostOptions) -> Result<(), Failure> {
    let bus = Bus::join(&options.common.prefix, "bridge")?;
    let commands = bus.command_subscriber()?;
    let stats = bus.stats_subscriber()?;
    let session = session::open(&options.listen, &[], options.common.zenoh_config.as_deref())?;
    let zid = session.zid().to_string();
    let schema = bus_schemas::announced_schema();
    let (inbox, postbox) = inbox(&options.common.prefix)?;
    let post = postbox.clone();
    let _queryable = session
        .declare_queryable(keys::solve_queries(&zid))
        .callback(move |q| post.post(Event::Query(q)))
        .wait()
        .map_err(crate::zenoh_failed("answer batches"))?;
    let post = postbox;
    let _bridges = crate::watch_tokens(&session, keys::ALL_RUN_BRIDGES, "watch for runs", move |key, alive| {
        post.post(Event::RunBridge(key, alive))
    })?;
    let stats_out = session
        .declare_publisher(keys::host_stats(&zid))
        .wait()
        .map_err(crate::zenoh_failed("publish the solver's counters"))?;
    let _token = session
        .liveliness()
        .declare_token(keys::host_token(
            &zid,
            schema,
            options.common.fingerprint,
            &options.name,
        ))
        .wait()
        .map_err(crate::zenoh_failed("announce this host"))?;
    let _hello = bus.say_hello(Role::Bridge, 0)?;
    eprintln!(
        "lsmdp-bridge: solver host {} (zenoh id {zid}) listening on {}",
        options.name,
        options.listen.join(", ")
    );
    let mut host = Host {
        bus: &bus,
        name: &options.name,
        schema,
        locals: HashMap::new(),
        flights: Vec::new(),
        refused: HashSet::new(),
    };
    loop {
        let waiting = host.flights.iter().any(|f| f.pending.is_none());
        let timeout = if waiting {
            Duration::from_millis(20)
        } else {
            FALLBACK_POLL
        };
        if !crate::next_round(&bus, &commands, timeout)? {
            return Ok(());
        }
        while let Some(event) = inbox.next() {
            match event {
                Event::Query(query) => host.take(query),
                Event::RunBridge(key, alive) => host.check_run(&key, alive),
            }
        }
        host.deliver();
        host.answer();
        while let Some(s) = stats.receive().map_err(crate::receive_failed)? {
            // Counters are advisory (a run's bridge picks the least queued host).
            let _ = stats_out.put(frame::encode(&[*s], schema)).wait();
        }
        let flights = &host.flights;
        host.locals.retain(|origin, local| {
            local.last_used.elapsed() < IDLE_CLIENT || flights.iter().any(|f| &f.origin == origin)
        });
    }
}

/// The host's state between events.
struct Host<'a> {
    bus: &'a Bus,
    name: &'a str,
    schema: u32,
    locals: HashMap<(String, u128), Local>,
    flights: Vec<InFlight>,
    /// The runs' bridges already refused (said once each).
    refused: HashSet<String>,
}

impl Host<'_> {
    /// A query from a run: a batch to carry, or a refusal.
    fn take(&mut self, query: Query) {
        let key = query.key_expr().to_string();
        let Some(origin) = keys::parse_solve(&key) else {
            let _ = query.reply_err(format!("`{key}` is not a solve key")).wait();
            return;
        };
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
                // A run of another schema is said once; anything else each time.
                if !matches!(e, FrameError::Schema(_)) || self.refused.insert(origin.0.clone()) {
                    eprintln!("lsmdp-bridge: {line}");
                }
                let _ = query.reply_err(format!("solver host {}: {line}", self.name)).wait();
            }
        }
    }

    /// A run's bridge as its token announces it: one of another schema is refused, in one line.
    fn check_run(&mut self, key: &str, alive: bool) {
        let Some((run, zid, schema)) = keys::parse_run_bridge(key) else {
            return;
        };
        if !alive {
            // The run's bridge is gone (the run ended, or its bridge restarts):
            // its robots' clients and batches here go with it. Its tables stay
            // in the solver's cache, where any run may use them again.
            self.locals.retain(|origin, _| origin.0 != run);
            self.flights.retain(|f| f.origin.0 != run);
            return;
        }
        if schema != self.schema && self.refused.insert(run.clone()) {
            eprintln!(
                "lsmdp-bridge: refused the bridge of run {run} (zenoh id {zid}): it speaks bus schema version {schema}, this build speaks version {}",
                self.schema
            );
        }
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
