//! A robot host's side of a relay (`lsmdp-bridge robot-host`): it listens,
//! takes the first offer of its schema a run makes it, and carries that run
//! to its host's bus.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus_schemas::{Bus, FALLBACK_POLL, Role};
use zenoh::Wait;

use super::{Relay, RelayOptions, holds_stop};
use crate::inbox::{Inbox, Postbox, inbox};
use crate::{Failure, keys, session};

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

/// What Zenoh delivers to a robot host's relay.
enum Event {
    /// A frame of the run's topics, by its key.
    Topic(String, Vec<u8>),
    /// A liveliness token (an offer, a launcher's relay) appeared (true) or went.
    Token(String, bool),
    /// The answer to this host's claim of an offer of `run`: the offer's text, or why not.
    Claimed(String, Result<String, ClaimRefused>),
}

/// Why a claimed offer did not come.
#[derive(Debug, thiserror::Error)]
enum ClaimRefused {
    /// The launcher's relay answered with bytes that are no text.
    #[error("an offer that is not text")]
    NotText,
    /// It refused, in its own words (given to another host, say).
    #[error("{0}")]
    Refused(String),
    /// No answer came: the offer was withdrawn.
    #[error("no answer (the offer was withdrawn)")]
    Withdrawn,
}

/// A robot host's relay for one run: listens and says hello, waits for an
/// offer and takes it (writing it to `taken`), then carries the run on bus
/// `options.prefix` until the run's STOP comes, a signal, the end of its
/// launcher, or the run has been gone for `run_timeout`.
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
    // Listening: its host says it waits for a run.
    let _hello = bus.say_hello(Role::Bridge, 0)?;
    eprintln!(
        "lsmdp-bridge: robot host {} (zenoh id {zid}) listening on {}",
        host.name,
        host.listen.join(", ")
    );
    let Some((run, offerer, token)) = take_offer(&bus, &session, &inbox, &postbox, &host.taken)? else {
        return Ok(());
    };
    let mut relay = Relay::new(&bus, &run)?;
    let post = postbox.clone();
    let _topics = relay.subscribe(&session, move |key, bytes| post.post(Event::Topic(key, bytes)))?;
    let post = postbox.clone();
    let _launchers = crate::watch_tokens(
        &session,
        keys::launcher_relays(&run),
        "watch the run",
        move |key, alive| post.post(Event::Token(key, alive)),
    )?;
    let _serving = session
        .liveliness()
        .declare_token(keys::serving_token(&run, &zid, &offerer))
        .wait()
        .map_err(crate::zenoh_failed("announce that this host serves the run"))?;
    relay.sessions.push(session);
    eprintln!("lsmdp-bridge: serving run {run}");
    let mut launchers: HashSet<String> = HashSet::new();
    let mut gone_since = Some(Instant::now());
    loop {
        if !bus.wait(FALLBACK_POLL) {
            eprintln!("lsmdp-bridge: terminated");
            return Ok(());
        }
        // What this host's processes send: robots' actions, telemetry,
        // hellos, and its host's commands (a robot given up on).
        relay.send_out()?;
        let mut stop = false;
        while let Some(event) = inbox.next() {
            match event {
                Event::Topic(key, bytes) => stop |= holds_stop(&relay.take_in(&key, &bytes), token),
                Event::Token(key, alive) => {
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

/// Waits for an offer of this schema and claims it: the run, the session
/// that offered it and the run's token once taken (the offer written to
/// `taken`), `None` when the relay is to end first.
fn take_offer(
    bus: &Bus,
    session: &zenoh::Session,
    inbox: &Inbox<Event>,
    postbox: &Postbox<Event>,
    taken: &Path,
) -> Result<Option<(String, String, u64)>, Failure> {
    let schema = bus_schemas::announced_schema();
    let zid = session.zid().to_string();
    let post = postbox.clone();
    let _offers = crate::watch_tokens(session, keys::ALL_OFFERS, "watch for runs", move |key, alive| {
        post.post(Event::Token(key, alive))
    })?;
    // Live offers of this schema, and when each may be claimed (again).
    let mut offers: Vec<(String, Instant)> = Vec::new();
    let mut refused = HashSet::new();
    let mut claiming: Option<(String, String)> = None;
    let commands = bus.command_subscriber()?;
    loop {
        if !crate::next_round(bus, &commands, FALLBACK_POLL)? {
            return Ok(None);
        }
        while let Some(event) = inbox.next() {
            match event {
                Event::Token(key, alive) => {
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
                Event::Claimed(run, answer) => {
                    let Some((_, offerer)) = claiming.take() else { continue };
                    let Some((text, token)) = given_offer(&run, answer) else {
                        continue;
                    };
                    write_private(taken, &text)?;
                    return Ok(Some((run, offerer, token)));
                }
                Event::Topic(..) => {}
            }
        }
        let now = Instant::now();
        let Some(at) = offers
            .iter()
            .position(|(_, t)| *t <= now)
            .filter(|_| claiming.is_none())
        else {
            continue;
        };
        // The first offer ready: asked now, and not again for a second.
        offers[at].1 = now + Duration::from_secs(1);
        let Some((run, offerer, _)) = keys::parse_offer(&offers[at].0) else {
            continue;
        };
        claim(session, &run, &offerer, &zid, postbox)?;
        claiming = Some((run, offerer));
    }
}

/// The offer of `run` in a claim's `answer`, and its token; `None`, said
/// on stderr, when it was not given or is not an offer.
fn given_offer(run: &str, answer: Result<String, ClaimRefused>) -> Option<(String, u64)> {
    let text = match answer {
        Ok(text) => text,
        Err(why) => {
            eprintln!("lsmdp-bridge: the offer of run {run} was not given: {why}; asking again in a second");
            return None;
        }
    };
    match serde_json::from_str::<bus_schemas::offer::Offer>(&text) {
        Ok(offer) => Some((text, offer.token)),
        Err(why) => {
            eprintln!("lsmdp-bridge: refused the offer of run {run}: it is not an offer: {why}");
            None
        }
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
                    .map_err(|_| ClaimRefused::NotText),
                Err(e) => Err(ClaimRefused::Refused(
                    e.payload()
                        .try_to_string()
                        .map_or_else(|_| "a refusal".into(), |s| s.into_owned()),
                )),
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
            self.postbox
                .post(Event::Claimed(self.run.clone(), Err(ClaimRefused::Withdrawn)));
        }
    }
}

/// Writes `text` to `path` whole (through a file beside it, renamed) and
/// readable by this user alone: it holds the run's token.
fn write_private(path: &Path, text: &str) -> Result<(), Failure> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let part = path.with_extension("part");
    let _ = std::fs::remove_file(&part); // made anew, so made private
    let written = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(&part)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .and_then(|()| std::fs::rename(&part, path));
    written.map_err(|e| Failure::Error(format!("{}: cannot write the offer taken: {e}", path.display())))
}
