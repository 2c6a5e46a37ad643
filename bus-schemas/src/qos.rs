//! The quality of service of each publish-subscribe service of a run.

use crate::messages::MAX_HISTORY;

/// How a publish-subscribe service keeps and buffers samples. A restarted
/// process adds a publisher before the dead one is cleaned up, and tests add
/// rogue publishers, so every service allows several.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Samples a late subscriber gets on joining.
    pub history: usize,
    /// Samples a subscriber holds before the oldest go.
    pub buffer: usize,
    /// Publishers the service allows at once.
    pub publishers: usize,
}

pub(crate) const WORLD_STATE_QOS: Qos = Qos {
    history: MAX_HISTORY,
    buffer: MAX_HISTORY,
    publishers: 4,
};
/// One sample, kept for every late joiner.
pub(crate) const RUN_HEADER_QOS: Qos = Qos {
    history: 1,
    buffer: 1,
    publishers: 4,
};
pub(crate) const HELLO_QOS: Qos = Qos {
    history: 64,
    buffer: 64,
    publishers: 32,
};
pub(crate) const COMMAND_QOS: Qos = Qos {
    history: 0,
    buffer: 16,
    publishers: 4,
};
pub(crate) const SOLVER_STATS_QOS: Qos = Qos {
    history: 1,
    buffer: 16,
    publishers: 4,
};
pub(crate) const HOST_REPORTS_QOS: Qos = Qos {
    history: 16,
    buffer: 16,
    publishers: 4,
};
pub(crate) const ACTION_QOS: Qos = Qos {
    history: 0,
    buffer: 64,
    publishers: 8,
};
pub(crate) const TELEMETRY_QOS: Qos = Qos {
    history: 1,
    buffer: 64,
    publishers: 8,
};
