//! A run's bridge to remote solver hosts (`lsmdp run --solver`): to the
//! run's robots it is the solver (`lsmdp/solver/solve` on their bus); each
//! batch goes on as a Zenoh query to one solver host, and its answer comes
//! back as the solver's would, busy answers included.
//!
//! Before a host is used, the bridge opens the run's layout there
//! (`opening`): the host answers once its solver of that layout serves, or
//! refuses in one line; when every host named has refused, the bridge ends
//! at once with that line.
//!
//! Which host: a robot's tables stay with the solver that solved them, and
//! its next batches name them (warm starts, opponents' mixtures), so each
//! robot keeps to one host. A robot's first batch goes to the host serving
//! the fewest of this run's robots, the least queued of those (by the
//! counters each host publishes), then the first found. When a host goes
//! (its Zenoh session closes or its lease runs out), the batches it held are
//! sent again to the next host chosen so; that host lacks the robot's
//! tables, and the robot rebuilds them as it does after a solver restart.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use bus_schemas::{
    ActiveSolve, Bus, FALLBACK_POLL, HostEvent, HostReport, MAX_BATCH, Pub, Role, SolveRequestMsg, SolveResultMsg,
    SolveServer, SolverStatsMsg,
};
use zenoh::Wait;
use zenoh::query::{ConsolidationMode, Reply};

use crate::host_pool::HostPool;
use crate::inbox::{Postbox, inbox};
use crate::keys::{self, HostToken};
use crate::opening::{Answer, ShippedLayout};
use crate::{Common, Failure, session};
use bus_schemas::frame::{self, FrameError};

/// What a run's bridge is told.
pub struct RunOptions {
    /// The run's bus and the Zenoh configuration.
    pub common: Common,
    /// The run's layout, as it is shipped to hosts.
    pub layout: ShippedLayout,
    /// Its fingerprint.
    pub fingerprint: u64,
    /// The solver hosts' Zenoh endpoints.
    pub connect: Vec<String>,
    /// How long the run may be without a usable solver host (at the start
    /// and after the last one goes) before the bridge gives up.
    pub host_timeout: Duration,
}

/// Why a host's reply to a batch is not the batch's answers.
#[derive(Debug, thiserror::Error)]
enum ReplyProblem {
    /// The host refused it, in its own words.
    #[error("{0}")]
    Refused(String),
    /// Answers of another schema version.
    #[error("its answer: {0}")]
    Schema(FrameError),
    /// Bytes that are not a frame of answers.
    #[error("its answer is not a frame of answers: {0}")]
    Malformed(String),
    /// Not one answer per request.
    #[error("{got} answers for a batch of {asked}")]
    Count {
        /// The answers that came.
        got: usize,
        /// The requests of the batch.
        asked: usize,
    },
}

/// What Zenoh delivers to the loop.
enum Event {
    /// A solver host's token appeared (true) or went.
    Host(String, bool),
    /// A reply to query `id`: an answer frame, or a host's refusal.
    Reply(u64, Result<Vec<u8>, ReplyProblem>),
    /// Query `id` is over (after its replies, if any).
    Ended(u64),
    /// A host's counters, by the key they came on.
    Stats(String, Vec<u8>),
    /// Host `zid`'s answer to this run's opening, or its refusal.
    Opened(String, Result<Answer, String>),
    /// The opening at host `zid` is over (after its answers, if any).
    OpenEnded(String),
}

/// Where a host that announced itself stands with this run.
enum Phase {
    /// Its opening is out; `accepted` once the host took the run.
    Opening { accepted: bool },
    /// It serves the run (it is in the pool).
    Serving,
    /// It refused the run.
    Refused,
    /// Its opening ended unanswered (a timeout, the host going): asked again then.
    Again(Instant),
}

/// A robot's batch between the run's bus and a host.
struct Batch {
    active: ActiveSolve,
    client: u128,
    requests: Vec<SolveRequestMsg>,
    /// The host and query it went out as.
    sent: Option<(String, u64)>,
    /// Not sent again before this.
    not_before: Instant,
    /// Refusals and losses so far.
    failures: u32,
    /// The host that last refused it: its robot goes to another if one is up.
    avoid: Option<String>,
}

/// A batch that hosts refused or lost this many times is refused to its robot.
const MAX_FAILURES: u32 = 8;

/// How long a host may take over one batch.
const SOLVE_TIMEOUT: Duration = Duration::from_secs(24 * 3600);

/// How long a host may take to start its solver of the run's layout.
const OPEN_TIMEOUT: Duration = Duration::from_secs(120);

/// How long the run waits, once a host serves it, for the others that took
/// it to start their solvers, before it starts without them.
const SPREAD_GRACE: Duration = Duration::from_secs(5);

/// Carries the run's batches to solver hosts until STOP, a signal, the end
/// of its launcher, or no usable host for `host_timeout`.
pub fn bridge(options: &RunOptions) -> Result<(), Failure> {
    let bus = Bus::join(&options.common.prefix, "bridge")?;
    let commands = bus.command_subscriber()?;
    let server = bus.solve_server()?;
    let stats_out = bus.stats_publisher()?;
    let reports = bus.host_report_publisher()?;
    let session = session::open(&[], &options.connect, options.common.zenoh_config.as_deref())?;
    let zid = session.zid().to_string();
    let schema = bus_schemas::announced_schema();
    let (inbox, postbox) = inbox(&options.common.prefix)?;
    let _token = session
        .liveliness()
        .declare_token(keys::run_bridge_token(&options.common.prefix, &zid, schema))
        .wait()
        .map_err(crate::zenoh_failed("announce this run"))?;
    let post = postbox.clone();
    let _hosts = crate::watch_tokens(
        &session,
        keys::ALL_HOSTS,
        "watch for solver hosts",
        move |key, alive| post.post(Event::Host(key, alive)),
    )?;
    let post = postbox.clone();
    let _stats = session
        .declare_subscriber(keys::layout_stats(options.fingerprint))
        .callback(move |s| {
            post.post(Event::Stats(
                s.key_expr().to_string(),
                s.payload().to_bytes().into_owned(),
            ))
        })
        .wait()
        .map_err(crate::zenoh_failed("watch the hosts' counters"))?;
    let mut run = Run {
        bus: &bus,
        options,
        schema,
        session: &session,
        zid,
        postbox,
        reports,
        stats_out,
        hosts: HostPool::new(schema),
        announced: HashMap::new(),
        batches: Vec::new(),
        next_id: 0,
        refused: Vec::new(),
        without_host: Instant::now(),
    };
    let (mut hello, mut serving_since) = (None, None);
    loop {
        let timeout = match run.batches.iter().any(|b| b.sent.is_none()) {
            true => Duration::from_millis(20),
            false => FALLBACK_POLL,
        };
        if !crate::next_round(&bus, &commands, timeout)? {
            return Ok(());
        }
        while let Some(event) = inbox.next() {
            run.handle(event)?;
        }
        run.open_again();
        if run.hosts.is_empty() {
            if run.starting() {
                run.without_host = Instant::now();
            } else if run.without_host.elapsed() > options.host_timeout {
                return Err(Failure::CannotGoOn(run.no_host()));
            }
        } else if hello.is_none() {
            // Ready once a host can serve, and the others that took the run
            // serve too (or had their while): the launcher starts the world
            // then, and the robots' first batches spread over the hosts.
            let since = *serving_since.get_or_insert_with(Instant::now);
            if !run.starting() || since.elapsed() > SPREAD_GRACE {
                hello = Some(bus.say_hello(Role::Solver, 0)?);
            }
        }
        run.take_batches(&server)?;
        run.dispatch();
    }
}

/// The run's bridge between events.
struct Run<'a> {
    bus: &'a Bus,
    options: &'a RunOptions,
    schema: u32,
    session: &'a zenoh::Session,
    /// This bridge's Zenoh id, which its openings name.
    zid: String,
    postbox: Postbox<Event>,
    reports: Pub<HostReport>,
    stats_out: Pub<SolverStatsMsg>,
    /// The usable hosts, and which serves each robot.
    hosts: HostPool,
    /// Every host whose token is alive, and where it stands with this run.
    announced: HashMap<String, (HostToken, Phase)>,
    batches: Vec<Batch>,
    next_id: u64,
    /// Why hosts were refused, for the message if none is usable.
    refused: Vec<String>,
    /// Since when no host is usable.
    without_host: Instant,
}

impl Run<'_> {
    fn handle(&mut self, event: Event) -> Result<(), Failure> {
        match event {
            Event::Host(key, alive) => {
                if let Some(token) = HostToken::parse(&key) {
                    match alive {
                        true => self.host_up(token)?,
                        false => self.host_down(&token),
                    }
                }
            }
            Event::Opened(zid, answer) => self.opened(&zid, answer)?,
            Event::OpenEnded(zid) => {
                if let Some((_, phase)) = self.announced.get_mut(&zid)
                    && matches!(phase, Phase::Opening { .. })
                {
                    *phase = Phase::Again(Instant::now() + Duration::from_secs(1));
                }
            }
            Event::Reply(id, reply) => self.reply(id, reply),
            Event::Ended(id) => {
                // Over without an answer taken: lost (its host went, or timed out).
                if let Some(b) = self
                    .batches
                    .iter_mut()
                    .find(|b| b.sent.as_ref().is_some_and(|s| s.1 == id))
                {
                    b.sent = None;
                    b.failures += 1;
                    b.not_before = Instant::now() + Duration::from_millis(100);
                }
            }
            Event::Stats(key, bytes) => {
                let zid = keys::host_of_stats(&key).unwrap_or_default();
                let stats = frame::decode::<SolverStatsMsg>(&bytes, 1)
                    .ok()
                    .and_then(|s| s.first().copied());
                if let (Some(host), Some(stats)) = (self.hosts.get_mut(zid), stats) {
                    host.queued = stats.queued;
                    if host.clients > 0 {
                        self.bus.send(&self.stats_out, stats)?;
                    }
                }
            }
        }
        Ok(())
    }

    /// A host announced itself: its opening goes out, unless it cannot serve this run.
    fn host_up(&mut self, token: HostToken) -> Result<(), Failure> {
        if self.announced.contains_key(&token.zid) {
            return Ok(()); // announced again: it keeps its robots
        }
        let zid = token.zid.clone();
        self.announced
            .insert(zid.clone(), (token.clone(), Phase::Opening { accepted: false }));
        match self.hosts.admits(&token) {
            Ok(()) => {
                self.open(&token);
                Ok(())
            }
            Err(why) => self.refuse(&zid, format!("refused solver host {}: {why}", token.describe())),
        }
    }

    /// Sends this run's opening to `token`'s host.
    fn open(&mut self, token: &HostToken) {
        let zid = token.zid.clone();
        let (post, ended) = (
            self.postbox.clone(),
            OnEnd(Some(Event::OpenEnded(zid.clone())), self.postbox.clone()),
        );
        let sent = self
            .session
            .get(keys::open(&zid, &self.options.common.prefix, &self.zid))
            .payload(self.options.layout.encode())
            .consolidation(ConsolidationMode::None)
            .timeout(OPEN_TIMEOUT)
            .callback(move |reply: Reply| {
                let _keep = &ended; // dropped, and so posted, when the query ends
                let answer = match reply.result() {
                    Ok(sample) => Answer::decode(&sample.payload().to_bytes())
                        .ok_or_else(|| "its answer to this run's opening is not one".to_string()),
                    Err(e) => Err(e
                        .payload()
                        .try_to_string()
                        .map_or_else(|_| "a refusal".into(), |s| s.into_owned())),
                };
                post.post(Event::Opened(zid.clone(), answer));
            })
            .wait();
        if let Err(e) = sent {
            eprintln!("lsmdp-bridge: cannot open this run at host {}: {e}", token.describe());
            if let Some((_, phase)) = self.announced.get_mut(&token.zid) {
                *phase = Phase::Again(Instant::now() + Duration::from_secs(1));
            }
        }
    }

    /// Sends the openings that ended unanswered again, once their time comes.
    fn open_again(&mut self) {
        let now = Instant::now();
        let due: Vec<HostToken> = self
            .announced
            .values_mut()
            .filter(|(_, phase)| matches!(phase, Phase::Again(at) if *at <= now))
            .map(|(token, phase)| {
                *phase = Phase::Opening { accepted: false };
                token.clone()
            })
            .collect();
        for token in due {
            self.open(&token);
        }
    }

    /// Host `zid`'s answer to this run's opening.
    fn opened(&mut self, zid: &str, answer: Result<Answer, String>) -> Result<(), Failure> {
        let Some((token, phase)) = self.announced.get_mut(zid) else {
            return Ok(()); // gone since
        };
        let token = token.clone();
        match answer {
            Ok(Answer::Accepted) => {
                *phase = Phase::Opening { accepted: true };
                self.report(HostEvent::Joined, &token, 0);
            }
            Ok(Answer::Ready) => {
                *phase = Phase::Serving;
                match self.hosts.join(token.clone()) {
                    Ok(true) => eprintln!("lsmdp-bridge: solver host {} joined", token.describe()),
                    Ok(false) => {}
                    Err(why) => {
                        return self.refuse(zid, format!("refused solver host {}: {why}", token.describe()));
                    }
                }
            }
            Err(why) => {
                return self.refuse(zid, format!("solver host {} refused this run: {why}", token.describe()));
            }
        }
        Ok(())
    }

    /// Host `zid` and this run refused each other (`line` says which, and
    /// why): said in one line; the bridge cannot go on once every host named
    /// was refused and none serves.
    fn refuse(&mut self, zid: &str, line: String) -> Result<(), Failure> {
        let Some((token, phase)) = self.announced.get_mut(zid) else {
            return Ok(());
        };
        *phase = Phase::Refused;
        let token = token.clone();
        let refusals = self
            .announced
            .values()
            .filter(|(_, p)| matches!(p, Phase::Refused))
            .count();
        let pending = self.announced.values().any(|(_, p)| !matches!(p, Phase::Refused));
        if self.hosts.is_empty() && !pending && refusals >= self.options.connect.len() {
            return Err(Failure::CannotGoOn(line));
        }
        eprintln!("lsmdp-bridge: {line}");
        self.report(HostEvent::Refused, &token, 0);
        self.refused.push(line);
        Ok(())
    }

    /// Whether a host has taken this run and is starting its solver for it.
    fn starting(&self) -> bool {
        self.announced
            .values()
            .any(|(_, p)| matches!(p, Phase::Opening { accepted: true }))
    }

    fn host_down(&mut self, token: &HostToken) {
        self.announced.remove(&token.zid);
        let Some(moved) = self.hosts.leave(&token.zid) else {
            return;
        };
        for b in self
            .batches
            .iter_mut()
            .filter(|b| b.sent.as_ref().is_some_and(|s| s.0 == token.zid))
        {
            b.sent = None;
        }
        let whither = if self.hosts.is_empty() {
            "no other host is up"
        } else {
            "they go to the others"
        };
        eprintln!(
            "lsmdp-bridge: solver host {} is gone; it served {moved} of this run's robots, {whither}",
            token.describe()
        );
        self.report(HostEvent::Lost, token, moved as u32);
        if self.hosts.is_empty() {
            self.without_host = Instant::now();
        }
    }

    /// Takes the batches the run's robots sent since the last round, and
    /// drops those whose robot left (or gave up on one and sent it again).
    fn take_batches(&mut self, server: &SolveServer) -> Result<(), Failure> {
        while let Some(active) = server.receive().map_err(crate::receive_failed)? {
            let requests = active.payload().to_vec();
            self.batches.push(Batch {
                client: active.origin().value(),
                active,
                requests,
                sent: None,
                not_before: Instant::now(),
                failures: 0,
                avoid: None,
            });
        }
        self.batches.retain(|b| b.active.is_connected());
        Ok(())
    }

    fn report(&self, event: HostEvent, token: &HostToken, clients: u32) {
        let report = HostReport::new(event, &token.describe(), clients);
        let _ = self.bus.send(&self.reports, report);
    }

    /// An answer (or a refusal) from a host for query `id`.
    fn reply(&mut self, id: u64, reply: Result<Vec<u8>, ReplyProblem>) {
        let Some(i) = self
            .batches
            .iter()
            .position(|b| b.sent.as_ref().is_some_and(|s| s.1 == id))
        else {
            return; // its robot left, or its host was given up on
        };
        let answers = reply.and_then(|bytes| {
            let answers = frame::decode::<SolveResultMsg>(&bytes, MAX_BATCH).map_err(|e| match e {
                FrameError::Schema(_) => ReplyProblem::Schema(e),
                FrameError::Malformed(why) => ReplyProblem::Malformed(why),
            })?;
            match answers.len() == self.batches[i].requests.len() {
                true => Ok(answers),
                false => Err(ReplyProblem::Count {
                    got: answers.len(),
                    asked: self.batches[i].requests.len(),
                }),
            }
        });
        match answers {
            Ok(answers) => {
                let batch = self.batches.swap_remove(i);
                bus_schemas::answer(batch.active, &answers);
                self.bus.wake();
            }
            Err(why) => {
                let batch = &mut self.batches[i];
                let host = batch.sent.take().map(|s| s.0).unwrap_or_default();
                eprintln!("lsmdp-bridge: host {host} did not solve a batch: {why}");
                batch.failures += 1;
                batch.not_before = Instant::now() + Duration::from_millis(200);
                // Its robot tries another host next, if there is one.
                batch.avoid = Some(host.clone());
                let client = batch.client;
                self.hosts.unassign(client);
            }
        }
    }

    /// Sends every batch not out yet to its robot's host.
    fn dispatch(&mut self) {
        let now = Instant::now();
        let mut refused = Vec::new();
        for i in 0..self.batches.len() {
            let b = &self.batches[i];
            if b.sent.is_some() || b.not_before > now {
                continue;
            }
            if b.failures >= MAX_FAILURES {
                refused.push(i);
                continue;
            }
            let (client, avoid) = (self.batches[i].client, self.batches[i].avoid.clone());
            let Some(zid) = self.host_for(client, avoid.as_deref()) else {
                continue; // no host: the batch waits (see `host_timeout`)
            };
            let id = self.next_id;
            self.next_id += 1;
            let b = &self.batches[i];
            let key = keys::solve(&zid, self.options.fingerprint, &self.options.common.prefix, b.client);
            let (post, ended) = (
                self.postbox.clone(),
                OnEnd(Some(Event::Ended(id)), self.postbox.clone()),
            );
            let sent = self
                .session
                .get(key)
                .payload(frame::encode(&b.requests, self.schema))
                .consolidation(ConsolidationMode::None)
                .timeout(SOLVE_TIMEOUT)
                .callback(move |reply: Reply| {
                    let _keep = &ended; // dropped, and so posted, when the query ends
                    let reply = match reply.result() {
                        Ok(sample) => Ok(sample.payload().to_bytes().into_owned()),
                        Err(e) => Err(ReplyProblem::Refused(
                            e.payload()
                                .try_to_string()
                                .map_or_else(|_| "a refusal".into(), |s| s.into_owned()),
                        )),
                    };
                    post.post(Event::Reply(id, reply));
                })
                .wait();
            let b = &mut self.batches[i];
            match sent {
                Ok(()) => b.sent = Some((zid, id)),
                Err(e) => {
                    eprintln!("lsmdp-bridge: cannot send a batch to host {zid}: {e}");
                    b.failures += 1;
                    b.not_before = now + Duration::from_millis(200);
                }
            }
        }
        for i in refused.into_iter().rev() {
            let batch = self.batches.swap_remove(i);
            eprintln!("lsmdp-bridge: refused a batch to its robot: the hosts failed it {MAX_FAILURES} times");
            let answer = SolveResultMsg {
                schema: bus_schemas::SCHEMA_VERSION,
                status: SolveResultMsg::INVALID,
                ..bytemuck::Zeroable::zeroed()
            };
            bus_schemas::answer(batch.active, &vec![answer; batch.requests.len()]);
        }
    }

    /// The host serving `client`, chosen now if it has none (another than
    /// `avoid`, the host that last failed it, when there is one).
    fn host_for(&mut self, client: u128, avoid: Option<&str>) -> Option<String> {
        let (host, chosen_now) = self.hosts.host_for(client, avoid)?;
        if chosen_now {
            eprintln!(
                "lsmdp-bridge: a robot's batches go to solver host {}",
                host.token.describe()
            );
        }
        Some(host.token.zid.clone())
    }

    /// Why the bridge gives up: no usable host for `host_timeout`.
    fn no_host(&self) -> String {
        let mut why = format!(
            "no usable solver host at {} for {} s",
            self.options.connect.join(", "),
            self.options.host_timeout.as_secs()
        );
        if let Some(last) = self.refused.last() {
            why.push_str(&format!(" ({last})"));
        }
        why
    }
}

/// Posts its event ([`Event::Ended`], [`Event::OpenEnded`]) when dropped:
/// Zenoh drops a query's callback when the query is over.
struct OnEnd(Option<Event>, Postbox<Event>);

impl Drop for OnEnd {
    fn drop(&mut self) {
        if let Some(event) = self.0.take() {
            self.1.post(event);
        }
    }
}
