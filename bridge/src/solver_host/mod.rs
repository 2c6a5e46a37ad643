//! A solver host's bridge (`lsmdp serve solver`): runs on other hosts open
//! their layout here (`opening`), and their batches, sent as Zenoh queries,
//! go to this host's solver of that layout. One solver per layout, started
//! on demand on a bus of its own (a `lane` each), within the host's memory
//! (`budget`); `--layout` restricts the host to one layout, whose solver
//! starts at once. Refusals (another layout, no room, a layout it cannot
//! read, a solver that did not start) answer the opening at once, in one line.

mod budget;
mod lane;

use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::thread::JoinHandle;
use std::time::Instant;

pub use budget::Budget;
use bus_schemas::{Bus, FALLBACK_POLL, Role};
use world::Layout;
use zenoh::Wait;
use zenoh::query::Query;

use crate::inbox::{Postbox, inbox};
use crate::opening::{self, Answer, ShippedLayout};
use crate::{Common, Failure, keys, session};
use budget::Held;
use lane::{LaneEvent, LaneNews, LaneSpec};

/// What a solver host's bridge is told.
pub struct HostOptions {
    /// This host's bus and the Zenoh configuration.
    pub common: Common,
    /// The Zenoh endpoints it listens on.
    pub listen: Vec<String>,
    /// How runs' logs name it.
    pub name: String,
    /// The one layout it serves, when restricted (`--layout`).
    pub only: Option<PathBuf>,
    /// The folder where it asks `lsmdp serve solver` for solvers (see `lane`).
    pub folder: PathBuf,
    /// The memory its solvers share.
    pub budget: Budget,
}

/// What Zenoh and the lanes deliver to the loop.
enum Event {
    /// A run opens its layout.
    Open(Query),
    /// A batch from a run.
    Solve(Query),
    /// A run's bridge appeared (true) or left.
    RunBridge(String, bool),
    /// News of the lane of a layout (by its fingerprint).
    Lane(u64, LaneNews),
}

/// A layout's lane, as the host's loop keeps it.
struct LaneHandle {
    postbox: Postbox<LaneEvent>,
    thread: Option<JoinHandle<()>>,
    /// How refusals name its layout.
    origin: String,
    /// Its solver's limit.
    memory_mib: u64,
    ready: bool,
    /// Openings answered once its solver serves.
    waiting: Vec<Query>,
    /// The runs' bridges that opened it (run, bridge's Zenoh id), while they live.
    runs: HashSet<(String, String)>,
    opened: Instant,
}

/// Serves runs from the Zenoh network until STOP, a signal, or the end of
/// the `lsmdp serve solver` that started it.
pub fn serve(options: &HostOptions) -> Result<(), Failure> {
    let only = match &options.only {
        Some(path) => Some(ShippedLayout::from_arg(Some(path)).map_err(|e| Failure::Error(e.to_string()))?),
        None => None,
    };
    let bus = Bus::join(&options.common.prefix, "bridge")?;
    let commands = bus.command_subscriber()?;
    let session = session::open(&options.listen, &[], options.common.zenoh_config.as_deref())?;
    let zid = session.zid().to_string();
    let schema = bus_schemas::announced_schema();
    let (inbox, postbox) = inbox(&options.common.prefix)?;
    let post = postbox.clone();
    let _openings = session
        .declare_queryable(keys::open_queries(&zid))
        .callback(move |q| post.post(Event::Open(q)))
        .wait()
        .map_err(crate::zenoh_failed("answer openings"))?;
    let post = postbox.clone();
    let _batches = session
        .declare_queryable(keys::solve_queries(&zid))
        .callback(move |q| post.post(Event::Solve(q)))
        .wait()
        .map_err(crate::zenoh_failed("answer batches"))?;
    let post = postbox.clone();
    let _bridges = crate::watch_tokens(&session, keys::ALL_RUN_BRIDGES, "watch for runs", move |key, alive| {
        post.post(Event::RunBridge(key, alive))
    })?;
    let _token = session
        .liveliness()
        .declare_token(keys::host_token(&zid, schema, &options.name))
        .wait()
        .map_err(crate::zenoh_failed("announce this host"))?;
    let mut host = Host {
        options,
        schema,
        zid: zid.clone(),
        session: session.clone(),
        postbox,
        only: only.as_ref().map(|(_, layout)| layout.fingerprint()),
        lanes: HashMap::new(),
        refused: HashSet::new(),
        lanes_started: 0,
    };
    if let Some((shipped, layout)) = only {
        host.start_lane(shipped, &layout)?;
    }
    let _hello = bus.say_hello(Role::Bridge, 0)?;
    eprintln!(
        "lsmdp-bridge: solver host {} (zenoh id {zid}) listening on {}",
        options.name,
        options.listen.join(", ")
    );
    let ending = loop {
        match crate::next_round(&bus, &commands, FALLBACK_POLL) {
            Ok(true) => {}
            other => break other.map(drop),
        }
        if let Err(e) = (|| {
            while let Some(event) = inbox.next() {
                host.handle(event)?;
            }
            Ok(())
        })() {
            break Err(e);
        }
    };
    for fingerprint in host.lanes.keys().copied().collect::<Vec<_>>() {
        host.stop_lane(fingerprint);
    }
    ending
}

/// The host's state between events.
struct Host<'a> {
    options: &'a HostOptions,
    schema: u32,
    zid: String,
    session: zenoh::Session,
    postbox: Postbox<Event>,
    /// The fingerprint of the one layout it serves, when restricted.
    only: Option<u64>,
    lanes: HashMap<u64, LaneHandle>,
    /// The runs' bridges already refused for their schema (said once each).
    refused: HashSet<String>,
    /// Lanes started so far: each solver's bus is named by its number.
    lanes_started: u32,
}

impl Host<'_> {
    fn handle(&mut self, event: Event) -> Result<(), Failure> {
        match event {
            Event::Open(query) => self.open(query),
            Event::Solve(query) => self.route(query),
            Event::RunBridge(key, alive) => self.check_run(&key, alive),
            Event::Lane(fingerprint, LaneNews::Ready) => {
                if let Some(lane) = self.lanes.get_mut(&fingerprint) {
                    lane.ready = true;
                    eprintln!("lsmdp-bridge: the solver for layout {} serves", lane.origin);
                    for query in lane.waiting.drain(..) {
                        reply(&query, Answer::Ready);
                    }
                }
            }
            Event::Lane(fingerprint, LaneNews::Failed(why)) => {
                let Some(mut lane) = self.lanes.remove(&fingerprint) else {
                    return Ok(());
                };
                let line = format!("its solver for layout {} did not start: {why}", lane.origin);
                eprintln!("lsmdp-bridge: {line}");
                for query in lane.waiting.drain(..) {
                    let _ = query.reply_err(line.clone()).wait();
                }
                if let Some(thread) = lane.thread.take() {
                    let _ = thread.join();
                }
                if self.only == Some(fingerprint) {
                    return Err(Failure::CannotGoOn(format!("{line}; it serves that layout only")));
                }
            }
        }
        Ok(())
    }

    /// A run opens its layout: taken (answered once its solver serves), or refused.
    fn open(&mut self, query: Query) {
        let key = query.key_expr().to_string();
        let Some((run, bridge)) = keys::parse_open(&key) else {
            let _ = query.reply_err(format!("`{key}` is not an opening key")).wait();
            return;
        };
        let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
        let taken = self.take_run(&payload);
        match taken.and_then(|f| self.lanes.get_mut(&f).ok_or_else(|| "its solver stopped".to_string())) {
            Ok(lane) => {
                lane.runs.insert((run.clone(), bridge));
                lane.opened = Instant::now();
                eprintln!("lsmdp-bridge: run {run} opens layout {}", lane.origin);
                reply(&query, Answer::Accepted);
                match lane.ready {
                    true => reply(&query, Answer::Ready),
                    false => lane.waiting.push(query),
                }
            }
            Err(why) => {
                eprintln!("lsmdp-bridge: refused run {run}: {why}");
                let _ = query.reply_err(why).wait();
            }
        }
    }

    /// The lane of the layout `payload` ships, started if this host has
    /// none; why not, in one line.
    fn take_run(&mut self, payload: &[u8]) -> Result<u64, String> {
        let shipped = ShippedLayout::decode(payload).map_err(|e| format!("this run's layout: {e}"))?;
        let layout = shipped
            .layout()
            .map_err(|e| format!("it cannot read this run's layout: {e}"))?;
        let fingerprint = layout.fingerprint();
        if let Some(only) = self.only.filter(|&f| f != fingerprint) {
            let served = self.lanes.get(&only).map_or("", |l| l.origin.as_str());
            return Err(format!(
                "it serves only the layout {served}; this run's layout {} is another ({})",
                shipped.origin(),
                opening::describe(&layout)
            ));
        }
        if !self.lanes.contains_key(&fingerprint) {
            self.start_lane(shipped, &layout).map_err(|e| e.to_string())?;
        }
        Ok(fingerprint)
    }

    /// Starts the lane of `layout`, stopping solvers no run uses if it needs their room.
    fn start_lane(&mut self, shipped: ShippedLayout, layout: &Layout) -> Result<(), Failure> {
        let budget = self.options.budget;
        let memory_mib = budget.need_mib(layout.num_states());
        let held: Vec<Held> = self
            .lanes
            .iter()
            .map(|(&fingerprint, l)| Held {
                fingerprint,
                mib: l.memory_mib,
                idle: l.runs.is_empty() && self.only != Some(fingerprint),
                opened: l.opened,
            })
            .collect();
        let origin = format!("{} ({})", shipped.origin(), opening::describe(layout));
        let room = budget
            .admit(memory_mib, &held)
            .map_err(|e| Failure::Error(format!("layout {origin}: {e}")))?;
        for fingerprint in room {
            eprintln!(
                "lsmdp-bridge: stopping the solver for layout {}, which no run uses, to make room",
                self.lanes[&fingerprint].origin
            );
            self.stop_lane(fingerprint);
        }
        let prefix = format!("lsmdp_{}_s{}", std::process::id(), self.lanes_started);
        self.lanes_started += 1;
        let fingerprint = layout.fingerprint();
        let spec = LaneSpec {
            prefix: prefix.clone(),
            layout: shipped,
            fingerprint,
            memory_mib,
            cache_mib: budget.cache_mib,
            folder: self.options.folder.clone(),
            host_name: self.options.name.clone(),
            zid: self.zid.clone(),
            session: self.session.clone(),
        };
        let (lane_inbox, lane_postbox) = inbox(&prefix)?;
        let news = self.postbox.clone();
        let thread = std::thread::Builder::new()
            .name(format!("lane-{prefix}"))
            .spawn(move || lane::run(&spec, &lane_inbox, |n| news.post(Event::Lane(fingerprint, n))))
            .map_err(|e| Failure::Error(format!("cannot start the lane of layout {origin}: {e}")))?;
        eprintln!("lsmdp-bridge: starting a solver for layout {origin} on bus {prefix} ({memory_mib} MiB at most)");
        self.lanes.insert(
            fingerprint,
            LaneHandle {
                postbox: lane_postbox,
                thread: Some(thread),
                origin,
                memory_mib,
                ready: false,
                waiting: Vec::new(),
                runs: HashSet::new(),
                opened: Instant::now(),
            },
        );
        Ok(())
    }

    /// Ends the lane of `fingerprint` (its solver stops with it).
    fn stop_lane(&mut self, fingerprint: u64) {
        let Some(mut lane) = self.lanes.remove(&fingerprint) else {
            return;
        };
        lane.postbox.post(LaneEvent::Stop);
        if let Some(thread) = lane.thread.take() {
            let _ = thread.join();
        }
    }

    /// A batch, to the lane of the layout its key names.
    fn route(&mut self, query: Query) {
        let key = query.key_expr().to_string();
        match keys::parse_solve(&key).and_then(|k| self.lanes.get(&k.fingerprint)) {
            Some(lane) => lane.postbox.post(LaneEvent::Query(query)),
            None => {
                let why = format!(
                    "solver host {}: no solver here for the layout of `{key}` (its run did not open it)",
                    self.options.name
                );
                let _ = query.reply_err(why).wait();
            }
        }
    }

    /// A run's bridge as its token announces it: one of another schema is
    /// refused, in one line; one that goes takes its robots' clients with it.
    fn check_run(&mut self, key: &str, alive: bool) {
        let Some((run, zid, schema)) = keys::parse_run_bridge(key) else {
            return;
        };
        if !alive {
            for lane in self.lanes.values_mut() {
                lane.runs.remove(&(run.clone(), zid.clone()));
                lane.postbox.post(LaneEvent::RunGone(run.clone()));
            }
            return;
        }
        if schema != self.schema && self.refused.insert(run.clone()) {
            eprintln!(
                "lsmdp-bridge: refused the bridge of run {run} (zenoh id {zid}): it speaks bus schema version {schema}, this build speaks version {}",
                self.schema
            );
        }
    }
}

/// Answers an opening (a reply the run's bridge may not wait for any more is no error).
fn reply(query: &Query, answer: Answer) {
    let _ = query.reply(query.key_expr().clone(), answer.encode()).wait();
}
