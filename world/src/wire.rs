//! What the world process takes from the bus messages it receives: each
//! function turns a fixed-layout payload into a checked value. They live here
//! rather than in `lsmdp-world` so the fuzz targets (`fuzz/`) can call exactly
//! the code the process runs; the rest of this crate knows nothing of the bus.

use bus_schemas::{ActionMsg, SCHEMA_VERSION, Telemetry};

use crate::Action;
use crate::record::Belief;

/// Why the world refuses an action message: said on stderr with the robot
/// whose service it came on, and the message dropped.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RefusedAction {
    /// A message of another bus schema.
    #[error("bus schema {schema} (this world speaks {})", SCHEMA_VERSION)]
    Schema {
        /// The schema the message carries.
        schema: u32,
    },
    /// A message that names another robot than its service's.
    #[error("it claims to be from robot {robot}")]
    Robot {
        /// The robot it names.
        robot: u32,
    },
    /// An action number that is no action.
    #[error("action {action} is outside 0..4")]
    Action {
        /// The number sent.
        action: u32,
    },
    /// An action for a tick already played.
    #[error("tick {tick} is from the past (now {now})")]
    Past {
        /// The message's tick.
        tick: u32,
        /// The tick being played.
        now: u32,
    },
    /// An action for a tick not yet played, or after the episode's end.
    #[error("tick {tick} is not the one being played ({now})")]
    NotPlayed {
        /// The message's tick.
        tick: u32,
        /// The tick being played.
        now: u32,
    },
    /// A robot's second action for one tick.
    #[error("a second action for tick {tick}")]
    Second {
        /// The tick being played.
        tick: u32,
    },
}

/// An action message for robot `robot` at `tick`, or why it is refused (the
/// world's check of what arrives on a robot's action service).
pub fn check_action(m: &ActionMsg, robot: usize, tick: u32, done: bool, have: bool) -> Result<Action, RefusedAction> {
    if m.schema != SCHEMA_VERSION {
        return Err(RefusedAction::Schema { schema: m.schema });
    }
    if m.robot as usize != robot {
        return Err(RefusedAction::Robot { robot: m.robot });
    }
    let action = u8::try_from(m.action)
        .ok()
        .and_then(Action::from_index)
        .ok_or(RefusedAction::Action { action: m.action })?;
    if m.tick < tick {
        return Err(RefusedAction::Past {
            tick: m.tick,
            now: tick,
        });
    }
    if m.tick > tick || done {
        return Err(RefusedAction::NotPlayed {
            tick: m.tick,
            now: tick,
        });
    }
    if have {
        return Err(RefusedAction::Second { tick });
    }
    Ok(action)
}

/// Whether the world takes telemetry `t`, arriving on robot `robot`'s
/// service while it plays `tick`, as that robot's belief after the tick before.
pub fn accepts_telemetry(t: &Telemetry, robot: usize, tick: u32) -> bool {
    // `checked_add`: a tick of u32::MAX is refused, not an overflow.
    t.schema == SCHEMA_VERSION && t.robot as usize == robot && t.tick.checked_add(1) == Some(tick)
}

/// The belief a robot's telemetry carries, for the record, if it holds one
/// that a record can hold: a probability that is not a finite number (NaN
/// would be written `null`, a line `--resume` could not read back) is said
/// once on stderr and the belief left out.
pub fn belief(t: Telemetry) -> Option<Belief> {
    if t.has_belief == 0 {
        return None;
    }
    if !t
        .goals
        .iter()
        .chain(t.interactions.as_flattened())
        .all(|p| p.is_finite())
    {
        eprintln!(
            "lsmdp-world: robot {}'s belief after tick {} is not all finite numbers; recorded without it",
            t.robot, t.tick
        );
        return None;
    }
    Some(Belief::from_marginals(t.goals, t.interactions, t.held as usize))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn telemetry(tick: u32) -> Telemetry {
        Telemetry {
            schema: SCHEMA_VERSION,
            robot: 1,
            tick,
            kind: Telemetry::SOCIAL,
            level: 1,
            has_belief: 1,
            held: 48,
            solves_asked: 0,
            solves_cached: 0,
            reserved: 0,
            goals: [0.5; 3],
            interactions: [[1.0 / 6.0; 6]; 3],
        }
    }

    #[test]
    fn a_belief_that_is_not_all_finite_is_left_out_of_the_record() {
        assert!(belief(telemetry(4)).is_some());
        let mut t = telemetry(4);
        t.interactions[2][3] = f64::NAN;
        assert!(belief(t).is_none());
        t = telemetry(4);
        t.goals[0] = f64::INFINITY;
        assert!(belief(t).is_none());
    }

    #[test]
    fn telemetry_of_the_tick_before_is_taken() {
        assert!(accepts_telemetry(&telemetry(4), 1, 5));
        assert!(!accepts_telemetry(&telemetry(5), 1, 5));
        assert!(!accepts_telemetry(&telemetry(4), 0, 5));
    }

    /// The `telemetry` fuzz target's finding: `t.tick + 1` overflowed on a
    /// message of tick u32::MAX, a panic of the world in debug builds (the
    /// ones the tests run).
    #[test]
    fn telemetry_of_the_last_tick_number_is_refused_without_overflow() {
        assert!(!accepts_telemetry(&telemetry(u32::MAX), 1, 0));
        assert!(!accepts_telemetry(&telemetry(u32::MAX), 1, u32::MAX));
    }
}
