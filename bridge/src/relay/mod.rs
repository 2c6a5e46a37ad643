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
//! The launcher's relay (`offer`) reaches each robot host through a
//! session of its own, and offers there the robots that host is to run (an
//! offer token and a claim queryable answering the robots' settings, as the
//! launcher wrote them). A robot host's relay (`take`) takes the first offer
//! of its schema and writes it where its host reads it; its host then
//! starts the robots. Each side watches the other's liveliness: the
//! launcher's relay tells the world that a lost host's robots are gone, and
//! a robot host's relay ends when the run has been gone for a while.

mod offer;
mod take;

pub use offer::{Offer, launcher};
pub use take::{RobotHostOptions, robot_host};

use std::collections::HashSet;
use std::path::PathBuf;

use bus_schemas::frame::{self, Payload};
use bus_schemas::{
    ActionMsg, Bus, Command, CommandKind, Hello, MAX_HISTORY, Pub, Role, Sub, Telemetry, WorldState, names,
};
use iceoryx2::prelude::ZeroCopySend;
use zenoh::Wait;
use zenoh::qos::CongestionControl;
use zenoh::sample::Locality;

use crate::{Failure, keys};

/// What a relay is told.
pub struct RelayOptions {
    /// The bus on this host: the run's, or a robot host's own for this run.
    pub prefix: String,
    /// A Zenoh configuration file (JSON5; TLS, see docs/user-guide.md).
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

/// Why a frame from another host was not published on this host's bus.
#[derive(Debug, thiserror::Error)]
enum Refused {
    /// Not a frame of the service's messages, or of another schema: the service, and why.
    #[error("{0}: {1}")]
    Frame(String, frame::FrameError),
    /// This host's bus did not take it.
    #[error("{0}")]
    Bus(bus_schemas::BusError),
}

/// A carried service with its type erased: what goes out, what comes in.
trait RelayedService {
    /// Its bus service's name.
    fn service(&self) -> &str;
    /// A frame of what this host's processes published since the last call, if anything.
    fn outgoing(&self) -> Result<Option<Vec<u8>>, Failure>;
    /// Publishes a frame from another host on this host's bus.
    fn incoming(&self, bus: &Bus, bytes: &[u8]) -> Result<(), Refused>;
    /// Hands what it published to subscribers that joined since (a robot
    /// restarted on a robot host gets the world's states so far).
    fn deliver_history(&self);
}

impl<T: Payload + ZeroCopySend + std::fmt::Debug> RelayedService for Link<T> {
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

    fn incoming(&self, bus: &Bus, bytes: &[u8]) -> Result<(), Refused> {
        let items = frame::decode::<T>(bytes, MAX_HISTORY).map_err(|e| Refused::Frame(self.service.clone(), e))?;
        for item in &items {
            bus.send(&self.publisher, *item).map_err(Refused::Bus)?;
        }
        Ok(())
    }

    fn deliver_history(&self) {
        bus_schemas::deliver_history(&self.publisher);
    }
}

/// Every service a relay carries, on this host's bus.
fn links(bus: &Bus) -> Result<Vec<Box<dyn RelayedService>>, Failure> {
    fn link<T: Payload + ZeroCopySend + std::fmt::Debug + 'static>(
        service: String,
        subscriber: Sub<T>,
        publisher: Pub<T>,
        crosses: fn(&T) -> bool,
    ) -> Box<dyn RelayedService> {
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
            names::WORLD_STATE.into(),
            bus.world_state_subscriber()?,
            bus.world_state_publisher()?,
            all,
        ),
        // A robot's hello is what its launcher waits for; solvers and bridges are each host's own.
        link::<Hello>(
            names::HELLO.into(),
            bus.hello_subscriber()?,
            bus.hello_publisher()?,
            |h| Role::from_u32(h.role) == Some(Role::Agent),
        ),
        link::<Command>(
            names::COMMAND.into(),
            bus.command_subscriber()?,
            bus.command_publisher()?,
            all,
        ),
    ];
    for robot in 0..2 {
        links.push(link::<ActionMsg>(
            names::action(robot),
            bus.action_subscriber(robot)?,
            bus.action_publisher(robot)?,
            all,
        ));
        links.push(link::<Telemetry>(
            names::telemetry(robot),
            bus.telemetry_subscriber(robot)?,
            bus.telemetry_publisher(robot)?,
            all,
        ));
    }
    Ok(links)
}

/// The run's topics on Zenoh, both ways, for one host's bus.
struct Relay<'a> {
    bus: &'a Bus,
    run: String,
    links: Vec<Box<dyn RelayedService>>,
    /// The sessions things go out on (the launcher's relay has one per robot host).
    sessions: Vec<zenoh::Session>,
    /// Frames of another schema already refused, by service: one line each.
    refused: HashSet<String>,
}

impl<'a> Relay<'a> {
    /// The relay of `run` on `bus`, its sessions to come.
    fn new(bus: &'a Bus, run: &str) -> Result<Relay<'a>, Failure> {
        Ok(Relay {
            bus,
            run: run.to_string(),
            links: links(bus)?,
            sessions: Vec::new(),
            refused: HashSet::new(),
        })
    }

    /// Sends out what this host's processes published; the commands among them.
    fn send_out(&mut self) -> Result<Vec<Command>, Failure> {
        let mut commands = Vec::new();
        for link in &self.links {
            link.deliver_history();
            let Some(bytes) = link.outgoing()? else { continue };
            if link.service() == names::COMMAND {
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
            Ok(()) if service == names::COMMAND => frame::decode::<Command>(bytes, MAX_HISTORY).unwrap_or_default(),
            Ok(()) => Vec::new(),
            Err(why) => {
                if self.refused.insert(service.to_string()) {
                    eprintln!("lsmdp-bridge: refused a message from another host on {why}");
                }
                Vec::new()
            }
        }
    }

    /// Listens on `session` for the run's topics from other hosts: `post(key, frame)`.
    fn subscribe(
        &self,
        session: &zenoh::Session,
        post: impl Fn(String, Vec<u8>) + Send + Sync + 'static,
    ) -> Result<zenoh::pubsub::Subscriber<()>, Failure> {
        session
            .declare_subscriber(keys::run_topics(&self.run))
            .allowed_origin(Locality::Remote)
            .callback(move |s| post(s.key_expr().to_string(), s.payload().to_bytes().into_owned()))
            .wait()
            .map_err(crate::zenoh_failed("receive the run's messages"))
    }
}

/// Whether `commands` hold the STOP of the launcher holding `token`.
fn holds_stop(commands: &[Command], token: u64) -> bool {
    commands
        .iter()
        .any(|c| c.kind() == Some(CommandKind::Stop) && c.token == token)
}
