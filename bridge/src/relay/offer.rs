//! The launcher's side of a relay (`lsmdp-bridge relay`): a Zenoh session
//! to each robot host, the offer of its robots there, and the run carried
//! to all of them.

use std::collections::{HashMap, HashSet};
use std::time::{Duration, Instant};

use bus_schemas::{Bus, Command, CommandKind, FALLBACK_POLL, HostEvent, HostReport, Role};
use zenoh::Wait;
use zenoh::query::Query;

use super::{Relay, RelayOptions, holds_stop};
use crate::inbox::{Postbox, inbox};
use crate::{Failure, keys, session};

/// One robot host of the launcher's relay, and what to offer it.
pub struct Offer {
    /// Its Zenoh endpoint (`lsmdp serve robot --listen ENDPOINT`).
    pub endpoint: String,
    /// The robots' settings, as the launcher wrote them (JSON, opaque here).
    pub text: String,
    /// The robots it is to run (0 yellow, 1 red).
    pub robots: Vec<usize>,
}

/// What Zenoh delivers to the launcher's relay, by the session (index) it came on.
enum Event {
    /// A frame of the run's topics, by its key.
    Topic(String, Vec<u8>),
    /// A liveliness token appeared (true) or went.
    Token(usize, String, bool),
    /// A robot host claims the offer.
    Claim(usize, Query),
}

/// A robot host of the launcher's relay, as it goes.
struct Reached {
    offer: Offer,
    /// Its session's Zenoh id: its offer and claim keys, and a serving host's token, name it.
    zid: String,
    /// The offer token, until a robot host serves it.
    offered: Option<zenoh::liveliness::LivelinessToken>,
    /// The robot host serving it: Zenoh id and how reports name it.
    served_by: Option<(String, String)>,
    /// Robot hosts' names by Zenoh id, from their tokens.
    names: HashMap<String, String>,
    /// Whether a robot host has shown itself there, or been reported missing.
    heard: bool,
    /// Other runs (or other offers of this one) its robot host was seen serving: reported once each.
    busy: HashSet<String>,
}

impl Reached {
    fn describe(&self, zid: &str) -> String {
        format!("{} (zenoh id {zid})", self.names.get(zid).map_or("?", String::as_str))
    }
}

/// How long the launcher's relay keeps carrying after a signal, for its
/// launcher's STOP to reach the robot hosts (Ctrl-C reaches both at once).
const SIGNAL_GRACE: Duration = Duration::from_secs(3);

/// How long a robot host may be silent before the launcher hears that none
/// answers (one between runs starts its next relay within a second or two).
const SILENCE: Duration = Duration::from_secs(10);

/// The launcher's relay: carries the run on bus `options.prefix` to the
/// robot hosts of `offers`, until STOP (carried to them first), a signal
/// (after the launcher's STOP, or a few seconds) or the end of its launcher.
/// `token` is the run's: the commands it sends (a lost host's robots are
/// gone) carry it.
pub fn launcher(options: &RelayOptions, offers: Vec<Offer>, token: u64) -> Result<(), Failure> {
    let bus = Bus::join(&options.prefix, "relay")?;
    let reports = bus.host_report_publisher()?;
    let orders = bus.command_publisher()?;
    let (inbox, postbox) = inbox::<Event>(&options.prefix)?;
    let schema = bus_schemas::announced_schema();
    let mut relay = Relay::new(&bus, &options.prefix)?;
    let mut reached = Vec::new();
    // Declarations live as long as the loop.
    let mut kept: Vec<Box<dyn std::any::Any>> = Vec::new();
    for (index, offer) in offers.into_iter().enumerate() {
        reached.push(reach(options, &mut relay, index, offer, &postbox, schema, &mut kept)?);
    }
    let sessions: HashSet<String> = reached.iter().map(|r| r.zid.clone()).collect();
    let _hello = bus.say_hello(Role::Bridge, 0)?;
    let started = Instant::now();
    let mut signalled: Option<Instant> = None;
    loop {
        if signalled.is_none() && !bus.wait(FALLBACK_POLL) {
            signalled = Some(Instant::now());
        }
        if let Some(since) = signalled {
            if since.elapsed() > SIGNAL_GRACE {
                // Not the run's end: a launcher that lives restarts its relay.
                return Err(Failure::Error(
                    "terminated by a signal, and no stop came from the launcher".into(),
                ));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        if holds_stop(&relay.send_out()?, token) {
            eprintln!("lsmdp-bridge: stop (carried to the robot hosts)");
            flush(&relay.sessions);
            return Ok(());
        }
        while let Some(event) = inbox.next() {
            match event {
                Event::Topic(key, bytes) => drop(relay.take_in(&key, &bytes)),
                Event::Claim(index, query) => answer_claim(&reached[index], &relay.run, &query),
                Event::Token(index, key, alive) => {
                    let run = RunSide {
                        run: &relay.run,
                        sessions: &sessions,
                        schema,
                        token,
                        bus: &bus,
                        orders: &orders,
                        reports: &reports,
                    };
                    run.heard_token(&mut reached[index], &key, alive)?;
                }
            }
        }
        for r in reached.iter_mut().filter(|r| !r.heard && started.elapsed() > SILENCE) {
            r.heard = true;
            eprintln!(
                "lsmdp-bridge: no robot host answers at {} yet (is `lsmdp serve robot --listen {}` running there?); still trying",
                r.offer.endpoint, r.offer.endpoint
            );
            let waiting = HostReport::new(HostEvent::RobotsWaiting, &r.offer.endpoint, r.offer.robots.len() as u32);
            let _ = bus.send(&reports, waiting);
        }
    }
}

/// Opens the session to the robot host of `offer` (number `index`):
/// subscribes it to the run's topics, announces the run there, answers its
/// claims, offers the robots, and watches for robot hosts; what must live
/// as long as the relay goes into `kept`.
fn reach(
    options: &RelayOptions,
    relay: &mut Relay,
    index: usize,
    offer: Offer,
    postbox: &Postbox<Event>,
    schema: u32,
    kept: &mut Vec<Box<dyn std::any::Any>>,
) -> Result<Reached, Failure> {
    let session = session::open(
        &[],
        std::slice::from_ref(&offer.endpoint),
        options.zenoh_config.as_deref(),
    )?;
    let zid = session.zid().to_string();
    let post = postbox.clone();
    kept.push(Box::new(
        relay.subscribe(&session, move |key, bytes| post.post(Event::Topic(key, bytes)))?,
    ));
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
    for key in [keys::ALL_ROBOT_HOSTS, keys::ALL_SERVING] {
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
    Ok(Reached {
        offer,
        zid,
        offered: Some(offered),
        served_by: None,
        names: HashMap::new(),
        heard: false,
        busy: HashSet::new(),
    })
}

/// What the launcher's relay knows of its run, for what robot hosts' tokens say.
struct RunSide<'a> {
    run: &'a str,
    /// The Zenoh ids of this relay's own sessions, one per robot host.
    sessions: &'a HashSet<String>,
    schema: u32,
    token: u64,
    bus: &'a Bus,
    orders: &'a bus_schemas::Pub<Command>,
    reports: &'a bus_schemas::Pub<HostReport>,
}

impl RunSide<'_> {
    /// Tells the launcher what happened to a robot host, with its robots.
    fn report(&self, event: HostEvent, name: &str, robots: usize) {
        let _ = self.bus.send(self.reports, HostReport::new(event, name, robots as u32));
    }

    /// Takes in a liveliness token `key` (`alive`, or gone) seen by the
    /// session of `r`: a robot host announcing itself, or one serving some
    /// run's robots; says to the launcher what that means for this run.
    fn heard_token(&self, r: &mut Reached, key: &str, alive: bool) -> Result<(), Failure> {
        if let Some((zid, theirs, name)) = keys::parse_robot_host(key) {
            r.heard = true;
            if alive && theirs != self.schema {
                let line = format!(
                    "refused robot host {name} (zenoh id {zid}): it speaks bus schema version {theirs}, this build speaks version {}",
                    self.schema
                );
                eprintln!("lsmdp-bridge: {line}");
                self.report(HostEvent::RobotsRefused, &format!("{name} (zenoh id {zid})"), 0);
            }
            r.names.insert(zid, name);
            return Ok(());
        }
        let Some((run, zid, offerer)) = keys::parse_serving(key) else {
            return Ok(());
        };
        if run != self.run {
            if alive && r.served_by.is_none() && r.busy.insert(run.clone()) {
                let name = format!("{} at {}", r.describe(&zid), r.offer.endpoint);
                eprintln!("lsmdp-bridge: robot host {name} serves run {run}; this run's robots wait for it");
                self.report(HostEvent::RobotsBusy, &name, r.offer.robots.len());
            }
            return Ok(());
        }
        // Served for an offer of another of this relay's sessions: the
        // host this one reaches too (a relay restarted finds its
        // predecessor's offer served, which is its own).
        if offerer != r.zid && self.sessions.contains(&offerer) {
            // It serves one offer, so these robots would never start.
            if alive && r.served_by.is_none() && r.busy.insert(offerer) {
                let name = format!("{} at {}", r.describe(&zid), r.offer.endpoint);
                eprintln!(
                    "lsmdp-bridge: refused robot host {name}: it took this run's robots offered at another endpoint (name each robot host by one endpoint)"
                );
                self.report(HostEvent::RobotsRefused, &name, r.offer.robots.len());
            }
            return Ok(());
        }
        let name = r.describe(&zid);
        match (alive, &r.served_by) {
            (true, None) => {
                eprintln!(
                    "lsmdp-bridge: robot host {name} at {} runs robots {:?}",
                    r.offer.endpoint, r.offer.robots
                );
                r.offered = None;
                r.served_by = Some((zid, name.clone()));
                self.report(HostEvent::RobotsJoined, &name, r.offer.robots.len());
            }
            (false, Some((serving, _))) if *serving == zid => {
                eprintln!(
                    "lsmdp-bridge: robot host {name} is gone; robots {:?} stay for the rest of the episode",
                    r.offer.robots
                );
                for &robot in &r.offer.robots {
                    self.bus
                        .send(self.orders, Command::new(CommandKind::Gone(robot), self.token))?;
                }
                self.report(HostEvent::RobotsLost, &name, r.offer.robots.len());
            }
            _ => {}
        }
        Ok(())
    }
}

/// Answers a robot host's claim of the offer of `r`: its text, unless
/// another robot host serves it.
fn answer_claim(r: &Reached, run: &str, query: &Query) {
    let claimer = query
        .payload()
        .and_then(|p| p.try_to_string().ok())
        .map(|s| s.into_owned())
        .unwrap_or_default();
    let _ = match &r.served_by {
        Some((zid, name)) if *zid != claimer => query
            .reply_err(format!(
                "robot host {name} (zenoh id {zid}) already serves these robots of run {run}"
            ))
            .wait(),
        _ => query.reply(query.key_expr().clone(), r.offer.text.clone()).wait(),
    };
}

/// Lets what was put on `sessions` leave before they close.
fn flush(sessions: &[zenoh::Session]) {
    std::thread::sleep(Duration::from_millis(200));
    for s in sessions {
        let _ = s.close().wait();
    }
}
