//! Zenoh calls back on its own threads; a bridge's iceoryx2 ports live on
//! its one loop's thread. The inbox carries what Zenoh delivers to that loop
//! and wakes it from [`bus_schemas::Bus::wait`], as any message on the bus
//! would.

use bus_schemas::Bus;

use crate::Failure;
use crossbeam_channel::{Receiver, Sender};

/// The loop's end: what has arrived.
pub struct Inbox<T> {
    events: Receiver<T>,
}

/// Zenoh's end: a clone for each callback.
pub struct Postbox<T> {
    events: Sender<T>,
    doorbell: Sender<()>,
}

impl<T> Clone for Postbox<T> {
    fn clone(&self) -> Self {
        Postbox {
            events: self.events.clone(),
            doorbell: self.doorbell.clone(),
        }
    }
}

impl<T> Postbox<T> {
    /// Hands `event` to the loop and wakes it (a loop that has ended drops it).
    pub fn post(&self, event: T) {
        if self.events.send(event).is_ok() {
            // A ring already pending wakes the loop for this one too.
            let _ = self.doorbell.try_send(());
        }
    }
}

/// An inbox for the loop of the bridge on the run with `prefix`, and its
/// postbox. A thread of its own (its own node, `bridge-wake`) rings the
/// run's wake-up event for each delivery; it ends with the last postbox.
pub fn inbox<T>(prefix: &str) -> Result<(Inbox<T>, Postbox<T>), Failure> {
    let (events, inbox) = crossbeam_channel::unbounded();
    let (doorbell, rings) = crossbeam_channel::bounded::<()>(1);
    let prefix = prefix.to_string();
    let (ready, joined) = crossbeam_channel::bounded(1);
    std::thread::Builder::new()
        .name("bridge-wake".into())
        .spawn(move || {
            let bus = match Bus::join(&prefix, "bridge-wake") {
                Ok(bus) => {
                    let _ = ready.send(Ok(()));
                    bus
                }
                Err(e) => return drop(ready.send(Err(e))),
            };
            while rings.recv().is_ok() {
                bus.wake();
            }
        })
        .map_err(|e| Failure::Error(format!("cannot start the bridge's waker: {e}")))?;
    joined
        .recv()
        .map_err(|_| Failure::Error("the bridge's waker did not start".into()))??;
    Ok((Inbox { events: inbox }, Postbox { events, doorbell }))
}

impl<T> Inbox<T> {
    /// The next event that has arrived, if any.
    pub fn next(&self) -> Option<T> {
        self.events.try_recv().ok()
    }
}
