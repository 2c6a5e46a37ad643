//! The run's topics between hosts: a world on the launcher's host, robots
//! on robot hosts (`lsmdp serve robot`). A relay on each side joins its
//! host's bus to the run's keys on Zenoh (`lsmdp/run/<run>/bus/<service>`):
//! what a process of its host publishes goes out, what comes in is
//! published on its host's bus. World states, actions, telemetry, robots'
//! hellos and the launcher's commands cross, in frames of their own bytes.
//!
//! No message goes round: a relay sends out only what its own publishers
//! did not publish (iceoryx2 names every sample's publisher), and Zenoh
//! hands a session none of its own puts back.
//!
//! The launcher's relay reaches each robot host through a session of its
//! own, and offers there the robots that host is to run (an offer token
//! and a claim queryable answering the robots' settings, as the launcher
//! wrote them). A robot host's relay takes the first offer of its schema,
//! writes it where its host reads it, and says hello; its host then starts
//! the robots. Each side watches the other's liveliness: the launcher's
//! relay tells the world that a lost host's robots are gone, and a robot
//! host's relay ends when the run has been gone for a while.

use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use bus_schemas::frame::{self, Payload};
use bus_schemas::{
    ActionMsg, Bus, Command, FALLBACK_POLL, Hello, HostReport, MAX_HISTORY, Pub, Role, Sub, Telemetry, WorldState,
};
use iceoryx2::prelude::ZeroCopySend;
use zenoh::Wait;
use zenoh::qos::CongestionControl;
use zenoh::query::Query;
use zenoh::sample::Locality;

use crate::inbox::{Inbox, Postbox, inbox};
use crate::{Failure, keys, session};

/// One robot host of the launcher's relay, and what to offer it.
pub struct Offer {
    /// Its Zenoh endpoint (`lsmdp serve robot --listen ENDPOINT`).
    pub endpoint: String,
    /// The robots' settings, as the launcher wrote them (JSON, opaque here).
    pub text: String,
    /// How many robots it runs: reports count them.
    pub robots: Vec<usize>,
}

/// What a relay is told.
pub struct RelayOptions {
    /// The bus on this host: the run's, or a robot host's own for this run.
    pub prefix: String,
    /// A Zenoh configuration file (JSON5; TLS, see the README).
    pub zenoh_config: Option<PathBuf>,
}

/// A bus service a relay carries, typed: its ports on this host's bus.
struct Link<T: Payload + ZeroCopySend + std::fmt::Debug> {
    service: String,
    subscriber: Sub<T>,
    publisher: Pub<T>,
    /// Which of its messages cross (hellos: only robots').
    crosses: fn(&T) -> bool,
}

/// A carried service with its type erased: what goes out, what comes in.
trait Carried {
    /// Its bus service's name.
    fn service(&self) -> &str;
    /// A frame of what this host's processes published since the last call, if anything.
    fn outgoing(&self) -> Result<Option<Vec<u8>>, Failure>;
    /// Publishes a frame from another host on this host's bus.
    fn incoming(&self, bus: &Bus, bytes: &[u8]) -> Result<(), String>;
    /// Hands what it published to subscribers that joined since (a robot
    /// restarted on a robot host gets the world's states so far).
    fn deliver_history(&self);
}

impl<T: Payload + ZeroCopySend + std::fmt::Debug> Carried for Link<T> {
    fn service(&self) -> &str {
        &self.service
    }

    fn outgoing(&self) -> Result<Option<Vec<u8>>, Failure> {
        let mine = self.publisher.id();
        let mut items = Vec::new();
        while let Some(sample) = self.subscriber.receive().map_err(crate::receive_failed)? {
            if sample.header().publisher_id() != mine && (self.crosses)(&sample) {
                items.push(*sample);
            }
        }
        Ok((!items.is_empty()).then(|| frame::encode(&items, bus_schemas::announced_schema())))
    }

    fn incoming(&self, bus: &Bus, bytes: &[u8]) -> Result<(), String> {
        let items = frame::decode::<T>(bytes, MAX_HISTORY).map_err(|e| format!("{}: {e}", self.service))?;
        for item in &items {
            bus.send(&self.publisher, *item, &self.service)
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    fn deliver_history(&self) {
        bus_schemas::deliver_history(&self.publisher);
    }
}

/// The launcher's commands' service: relays watch it for the run's STOP.
const COMMANDS: &str = "lsmdp/control/command";

/// Every service a relay carries, on this host's bus.
fn links(bus: &Bus) -> Result<Vec<Box<dyn Carried>>, Failure> {
    fn link<T: Payload + ZeroCopySend + std::fmt::Debug + 'static>(
        service: String,
        subscriber: Sub<T>,
        publisher: Pub<T>,
        crosses: fn(&T) -> bool,
    ) -> Box<dyn Carried> {
        Box::new(Link {
            service,
            subscriber,
            publisher,
            crosses,
        })
    }
    fn all<T>(_: &T) -> bool {
        true
    }
    let mut links = vec![
        link::<WorldState>(
            "lsmdp/world/state".into(),
            bus.world_state_subscriber()?,
            bus.world_state_publisher()?,
            all,
        ),
        // A robot's hello is what its launcher waits for; solvers and bridges are each host's own.
        link::<Hello>(
            "lsmdp/control/hello".into(),
            bus.hello_subscriber()?,
            bus.hello_publisher()?,
            |h| Role::from_u32(h.role) == Some(Role::Agent),
        ),
        link::<Command>(
            COMMANDS.into(),
            bus.command_subscriber()?,
            bus.command_publisher()?,
            all,
        ),
    ];
    for robot in 0..2 {
        links.push(link::<ActionMsg>(
            format!("lsmdp/world/action/{robot}"),
            bus.action_subscriber(robot)?,
            bus.action_publisher(robot)?,
            all,
        ));
        links.push(link::<Telemetry>(
            format!("lsmdp/agent/telemetry/{robot}"),
            bus.telemetry_subscriber(robot)?,
            bus.telemetry_publisher(robot)?,
            all,
        ));
    }
    Ok(links)
}

/// What Zenoh delivers to a relay's loop.
enum Event {
    /// A frame of a run's topic, by its key.
    Topic(String, Vec<u8>),
    /// A liveliness token appeared (true) or went, on session `usize`.
    Token(usize, String, bool),
    /// A robot host claims the offer of session `usize`.
    Claim(usize, Query),
    /// A reply to this robot host's claim: the offer's text, or why not.
    Claimed(String, Result<String, String>),
}

/// The run's topics on Zenoh, both ways, for one host's bus.
struct Relay<'a> {
    bus: &'a Bus,
    run: String,
    links: Vec<Box<dyn Carried>>,
    /// The sessions things go out on (the launcher's relay has one per robot host).
    sessions: Vec<zenoh::Session>,
    /// Frames of another schema already refused, by service: one line each.
    refused: HashSet<String>,
}

impl Relay<'_> {
    /// Sends out what this host's processes published; the commands among them.
    fn send_out(&mut self) -> Result<Vec<Command>, Failure> {
        let mut commands = Vec::new();
        for link in &self.links {
            link.deliver_history();
            let Some(bytes) = link.outgoing()? else { continue };
            if link.service() == COMMANDS {
                commands.extend(frame::decode::<Command>(&bytes, MAX_HISTORY).unwrap_or_default());
            }
            let key = keys::run_topic(&self.run, link.service());
            for session in &self.sessions {
                session
                    .put(&key, bytes.clone())
                    .congestion_control(CongestionControl::Block)
                    .wait()
                    .map_err(crate::zenoh_failed("send the run's messages"))?;
            }
        }
        Ok(commands)
    }

    /// Publishes a frame from another host on this host's bus; the commands it held.
    fn take_in(&mut self, key: &str, bytes: &[u8]) -> Vec<Command> {
        let Some(service) = keys::topic_service(&self.run, key) else {
            return Vec::new();
        };
        let Some(link) = self.links.iter().find(|l| l.service() == service) else {
            return Vec::new();
        };
        match link.incoming(self.bus, bytes) {
            Ok(()) if service == COMMANDS => frame::decode::<Command>(bytes, MAX_HISTORY).unwrap_or_default(),
            Ok(()) => Vec::new(),
            Err(why) => {
                if self.refused.insert(service.to_string()) {
                    eprintln!("lsmdp-bridge: refused a message from another host on {why}");
                }
                Vec::new()
            }
        }
    }

    /// Listens on `session` (number `index`) for the run's topics from other hosts.
    fn subscribe(
        &self,
        session: &zenoh::Session,
        postbox: &Postbox<Event>,
    ) -> Result<zenoh::pubsub::Subscriber<()>, Failure> {
        let post = postbox.clone();
        session
            .declare_subscriber(keys::run_topics(&self.run))
            .allowed_origin(Locality::Remote)
            .callback(move |s| {
                post.post(Event::Topic(
                    s.key_expr().to_string(),
                    s.payload().to_bytes().into_owned(),
                ))
            })
            .wait()
            .map_err(crate::zenoh_failed("receive the run's messages"))
    }
}

/// A robot host of the launcher's relay, as it goes.
struct Reached {
    offer: Offer,
    /// The offer token, until a robot host serves it.
    offered: Option<zenoh::liveliness::LivelinessToken>,
    /// The robot host serving it: Zenoh id and name.
    served_by: Option<(String, String)>,
    /// Robot hosts' names by Zenoh id, from their tokens.
    names: HashMap<String, String>,
}

/// The launcher's relay: carries the run on bus `options.prefix` to the
/// robot hosts of `offers`, until STOP (carried to them first), a signal
/// or the end of its launcher. `token` is the run's: the commands it sends
/// (a lost host's robots are gone) carry it.
pub fn launcher(options: &RelayOptions, offers: Vec<Offer>, token: u64) -> Result<(), Failure> {
    let bus = Bus::join(&options.prefix, "relay")?;
    let reports = bus.host_report_publisher()?;
    let orders = bus.command_publisher()?;
    let (inbox, postbox) = inbox::<Event>(&options.prefix)?;
    let schema = bus_schemas::announced_schema();
    let mut relay = Relay {
        bus: &bus,
        run: options.prefix.clone(),
        links: links(&bus)?,
        sessions: Vec::new(),
        refused: HashSet::new(),
    };
    let mut reached = Vec::new();
    // Declarations live as long as the loop.
    let mut kept: Vec<Box<dyn std::any::Any>> = Vec::new();
    for (index, offer) in offers.into_iter().enumerate() {
        let session = session::open(
            &[],
            std::slice::from_ref(&offer.endpoint),
            options.zenoh_config.as_deref(),
        )?;
        let zid = session.zid().to_string();
        kept.push(Box::new(relay.subscribe(&session, &postbox)?));
        kept.push(Box::new(
            session
                .liveliness()
                .declare_token(keys::launcher_relay_token(&relay.run, &zid))
                .wait()
                .map_err(crate::zenoh_failed("announce this run"))?,
        ));
        // Claims are answered before the offer is seen.
        let post = postbox.clone();
        kept.push(Box::new(
            session
                .declare_queryable(keys::claim(&relay.run, &zid))
                .callback(move |q| post.post(Event::Claim(index, q)))
                .wait()
                .map_err(crate::zenoh_failed("answer robot hosts"))?,
        ));
        let offered = session
            .liveliness()
            .declare_token(keys::offer_token(&relay.run, &zid, schema))
            .wait()
            .map_err(crate::zenoh_failed("offer the run's robots"))?;
        for key in [keys::ALL_ROBOT_HOSTS.to_string(), keys::serving(&relay.run)] {
            let post = postbox.clone();
            kept.push(Box::new(crate::watch_tokens(
                &session,
                key,
                "watch for robot hosts",
                move |key, alive| post.post(Event::Token(index, key, alive)),
            )?));
        }
        eprintln!(
            "lsmdp-bridge: offering robots {:?} to the robot host at {}",
            offer.robots, offer.endpoint
        );
        relay.sessions.push(session);
        reached.push(Reached {
            offer,
            offered: Some(offered),
            served_by: None,
            names: HashMap::new(),
        });
    }
    let _hello = bus.say_hello(Role::Bridge, 0)?;
    let report = |event: u32, name: &str, robots: usize| {
        let _ = bus.send(
            &reports,
            HostReport::new(event, name, robots as u32),
            "lsmdp/bridge/hosts",
        );
    };
    loop {
        if !bus.wait(FALLBACK_POLL) {
            eprintln!("lsmdp-bridge: terminated");
            return Ok(());
        }
        let commands = relay.send_out()?;
        if commands.iter().any(|c| c.command == Command::STOP && c.token == token) {
            eprintln!("lsmdp-bridge: stop (carried to the robot hosts)");
            flush(&relay.sessions);
            return Ok(());
        }
        while let Some(event) = inbox.next() {
            match event {
                Event::Topic(key, bytes) => drop(relay.take_in(&key, &bytes)),
                Event::Claim(index, query) => {
                    let r = &reached[index];
                    let claimer = query
                        .payload()
                        .and_then(|p| p.try_to_string().ok())
                        .map(|s| s.into_owned())
                        .unwrap_or_default();
                    match &r.served_by {
                        Some((zid, name)) if *zid != claimer => {
                            let _ = query
                                .reply_err(format!(
                                    "robot host {name} (zenoh id {zid}) already serves these robots of run {}",
                                    relay.run
                                ))
                                .wait();
                        }
                        _ => {
                            let _ = query.reply(query.key_expr().clone(), r.offer.text.clone()).wait();
                        }
                    }
                }
                Event::Token(index, key, alive) => {
                    let r = &mut reached[index];
                    if let Some((zid, theirs, name)) = keys::parse_robot_host(&key) {
                        if alive && theirs != schema {
                            let line = format!(
                                "refused robot host {name} (zenoh id {zid}): it speaks bus schema version {theirs}, this build speaks version {schema}"
                            );
                            eprintln!("lsmdp-bridge: {line}");
                            report(HostReport::ROBOTS_REFUSED, &format!("{name} (zenoh id {zid})"), 0);
                        }
                        r.names.insert(zid, name);
                        continue;
                    }
                    let Some(zid) = keys::parse_serving(&key) else { continue };
                    let name = format!("{} (zenoh id {zid})", r.names.get(&zid).map_or("?", String::as_str));
                    match (alive, &r.served_by) {
                        (true, None) => {
                            eprintln!(
                                "lsmdp-bridge: robot host {name} at {} runs robots {:?}",
                                r.offer.endpoint, r.offer.robots
                            );
                            r.offered = None;
                            r.served_by = Some((zid, name.clone()));
                            report(HostReport::ROBOTS_JOINED, &name, r.offer.robots.len());
                        }
                        (false, Some((serving, _))) if *serving == zid => {
                            eprintln!(
                                "lsmdp-bridge: robot host {name} is gone; robots {:?} stay for the rest of the episode",
                                r.offer.robots
                            );
                            for &robot in &r.offer.robots {
                                bus.send(
                                    &orders,
                                    Command::new(Command::gone(robot), token),
                                    "lsmdp/control/command",
                                )?;
                            }
                            report(HostReport::ROBOTS_LOST, &name, r.offer.robots.len());
                        }
                        _ => {}
                    }
                }
                Event::Claimed(..) => {}
            }
        }
    }
}

/// What a robot host's relay is told besides [`RelayOptions`].
pub struct RobotHostOptions {
    /// The Zenoh endpoints it listens on.
    pub listen: Vec<String>,
    /// How runs' logs name it.
    pub name: String,
    /// Where it writes the offer it took, for its host to start the robots.
    pub taken: PathBuf,
    /// How long the run may be gone (its launcher's relay) before this relay ends.
    pub run_timeout: Duration,
}

/// A robot host's relay for one run: waits for an offer, takes it (writing
/// it to `taken`), says hello, and carries the run on bus `options.prefix`
/// until the run's STOP comes, a signal, the end of its launcher, or the
/// run has been gone for `run_timeout`.
pub fn robot_host(options: &RelayOptions, host: &RobotHostOptions) -> Result<(), Failure> {
    let bus = Bus::join(&options.prefix, "relay")?;
    let session = session::open(&host.listen, &[], options.zenoh_config.as_deref())?;
    let zid = session.zid().to_string();
    let schema = bus_schemas::announced_schema();
    let (inbox, postbox) = inbox::<Event>(&options.prefix)?;
    let _token = session
        .liveliness()
        .declare_token(keys::robot_host_token(&zid, schema, &host.name))
        .wait()
        .map_err(crate::zenoh_failed("announce this robot host"))?;
    eprintln!(
        "lsmdp-bridge: robot host {} (zenoh id {zid}) listening on {}",
        host.name,
        host.listen.join(", ")
    );
    let (run, token) = take_offer(&bus, &session, &inbox, &postbox, host)?;
    let Some(token) = token else { return Ok(()) };
    let mut relay = Relay {
        bus: &bus,
        run: run.clone(),
        links: links(&bus)?,
        sessions: Vec::new(),
        refused: HashSet::new(),
    };
    let _topics = relay.subscribe(&session, &postbox)?;
    let post = postbox.clone();
    let _launchers = crate::watch_tokens(
        &session,
        keys::launcher_relays(&run),
        "watch the run",
        move |key, alive| post.post(Event::Token(0, key, alive)),
    )?;
    let _serving = session
        .liveliness()
        .declare_token(keys::serving_token(&run, &zid))
        .wait()
        .map_err(crate::zenoh_failed("announce that this host serves the run"))?;
    relay.sessions.push(session);
    let _hello = bus.say_hello(Role::Bridge, 0)?;
    eprintln!("lsmdp-bridge: serving run {run}");
    let mut launchers: HashSet<String> = HashSet::new();
    let mut gone_since = Some(Instant::now());
    loop {
        if !bus.wait(FALLBACK_POLL) {
            eprintln!("lsmdp-bridge: terminated");
            return Ok(());
        }
        // What this host's processes send: robots' actions, telemetry, hellos, and the commands of its host.
        relay.send_out()?;
        let mut stop = false;
        while let Some(event) = inbox.next() {
            match event {
                Event::Topic(key, bytes) => {
                    let commands = relay.take_in(&key, &bytes);
                    stop |= commands.iter().any(|c| c.command == Command::STOP && c.token == token);
                }
                Event::Token(_, key, alive) => {
                    match alive {
                        true => launchers.insert(key),
                        false => launchers.remove(&key),
                    };
                    gone_since = match (launchers.is_empty(), gone_since) {
                        (true, None) => Some(Instant::now()),
                        (true, since) => since,
                        (false, _) => None,
                    };
                }
                Event::Claim(_, query) => drop(query.reply_err("a robot host offers nothing").wait()),
                Event::Claimed(..) => {}
            }
        }
        if stop {
            eprintln!("lsmdp-bridge: the run's stop");
            // Its robots take the stop from this host's bus before the relay leaves.
            std::thread::sleep(Duration::from_millis(200));
            return Ok(());
        }
        if gone_since.is_some_and(|t| t.elapsed() > host.run_timeout) {
            return Err(Failure::CannotGoOn(format!(
                "run {run} is gone: its launcher's relay has been away for {} s",
                host.run_timeout.as_secs()
            )));
        }
    }
}

/// Waits for an offer of this schema and claims it: the run and its token
/// once taken, `(_, None)` when the relay is to end first.
fn take_offer(
    bus: &Bus,
    session: &zenoh::Session,
    inbox: &Inbox<Event>,
    postbox: &Postbox<Event>,
    host: &RobotHostOptions,
) -> Result<(String, Option<u64>), Failure> {
    let schema = bus_schemas::announced_schema();
    let zid = session.zid().to_string();
    let post = postbox.clone();
    let _offers = crate::watch_tokens(session, keys::ALL_OFFERS, "watch for runs", move |key, alive| {
        post.post(Event::Token(0, key, alive))
    })?;
    // Live offers of this schema, and when each may be claimed (again).
    let mut offers: Vec<(String, Instant)> = Vec::new();
    let mut refused = HashSet::new();
    let mut claiming = false;
    let commands = bus.command_subscriber()?;
    loop {
        if !crate::next_round(bus, &commands, FALLBACK_POLL)? {
            return Ok((String::new(), None));
        }
        while let Some(event) = inbox.next() {
            match event {
                Event::Token(_, key, alive) => {
                    let Some((run, offerer, theirs)) = keys::parse_offer(&key) else {
                        continue;
                    };
                    offers.retain(|(k, _)| *k != key);
                    if !alive {
                        continue;
                    }
                    if theirs == schema {
                        offers.push((key, Instant::now()));
                    } else if refused.insert(key) {
                        eprintln!(
                            "lsmdp-bridge: refused the offer of run {run} (zenoh id {offerer}): it speaks bus schema version {theirs}, this build speaks version {schema}"
                        );
                    }
                }
                Event::Claimed(run, Ok(text)) => {
                    let token = serde_json::from_str::<serde_json::Value>(&text)
                        .ok()
                        .and_then(|v| v.get("token").and_then(serde_json::Value::as_u64));
                    let Some(token) = token else {
                        eprintln!("lsmdp-bridge: refused the offer of run {run}: it names no run token");
                        claiming = false;
                        continue;
                    };
                    write_private(&host.taken, &text)?;
                    return Ok((run, Some(token)));
                }
                Event::Claimed(run, Err(why)) => {
                    eprintln!("lsmdp-bridge: the offer of run {run} was not given: {why}; asking again in a second");
                    claiming = false;
                }
                Event::Claim(_, query) => drop(query.reply_err("a robot host offers nothing").wait()),
                Event::Topic(..) => {}
            }
        }
        let now = Instant::now();
        let Some(at) = offers.iter().position(|(_, t)| *t <= now).filter(|_| !claiming) else {
            continue;
        };
        // The first offer ready: asked now, and not again for a second.
        offers[at].1 = now + Duration::from_secs(1);
        let Some((run, offerer, _)) = keys::parse_offer(&offers[at].0) else {
            continue;
        };
        claiming = true;
        claim(session, &run, &offerer, &zid, postbox)?;
    }
}

/// Asks the run's relay for the offer of its session `offerer`; the answer
/// comes to the loop as [`Event::Claimed`].
fn claim(
    session: &zenoh::Session,
    run: &str,
    offerer: &str,
    zid: &str,
    postbox: &Postbox<Event>,
) -> Result<(), Failure> {
    let post = postbox.clone();
    let asked = run.to_string();
    let unanswered = Unanswered {
        run: run.to_string(),
        postbox: postbox.clone(),
        answered: std::sync::atomic::AtomicBool::new(false),
    };
    session
        .get(keys::claim(run, offerer))
        .payload(zid.to_string())
        .timeout(Duration::from_secs(10))
        .callback(move |reply| {
            unanswered.answered.store(true, std::sync::atomic::Ordering::Relaxed);
            let answer = match reply.result() {
                Ok(sample) => sample
                    .payload()
                    .try_to_string()
                    .map(|s| s.into_owned())
                    .map_err(|_| "an offer that is not text".to_string()),
                Err(e) => Err(e
                    .payload()
                    .try_to_string()
                    .map_or_else(|_| "a refusal".into(), |s| s.into_owned())),
            };
            post.post(Event::Claimed(asked.clone(), answer));
        })
        .wait()
        .map_err(crate::zenoh_failed("claim an offer"))
}

/// Posts that a claim went unanswered when Zenoh drops its query's
/// callback without a reply (no such offer any more, or no answer in time).
struct Unanswered {
    run: String,
    postbox: Postbox<Event>,
    answered: std::sync::atomic::AtomicBool,
}

impl Drop for Unanswered {
    fn drop(&mut self) {
        if !self.answered.load(std::sync::atomic::Ordering::Relaxed) {
            let why = "no answer (the offer was withdrawn)".to_string();
            self.postbox.post(Event::Claimed(self.run.clone(), Err(why)));
        }
    }
}

/// Writes `text` to `path`, readable by this user alone (it holds the run's token).
fn write_private(path: &std::path::Path, text: &str) -> Result<(), Failure> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let written = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()));
    written.map_err(|e| Failure::Error(format!("{}: cannot write the offer taken: {e}", path.display())))
}

/// Lets what was put on `sessions` leave before they close.
fn flush(sessions: &[zenoh::Session]) {
    std::thread::sleep(Duration::from_millis(200));
    for s in sessions {
        let _ = s.close().wait();
    }
}
