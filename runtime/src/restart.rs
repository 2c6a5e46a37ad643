//! The restart policy, the one rule for what a process's exit means. The
//! launcher and the robot host both keep their processes by it: each asks
//! [`decide`] and then does what its own place in the run requires (the
//! launcher tells the world a robot is gone; the robot host tells the run).

use crate::launch_file::Restart;

/// How a process ended, as far as the policy cares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// Status 0: it finished, or left when asked to.
    Success,
    /// `bus_schemas::process::CANNOT_GO_ON`: it says a restart would fail the same way.
    CannotGoOn,
    /// Any other status, or a signal.
    Failure,
}

impl Exit {
    /// The exit of `status`.
    pub fn of(status: std::process::ExitStatus) -> Exit {
        match status.code() {
            _ if status.success() => Exit::Success,
            Some(code) if code == i32::from(bus_schemas::process::CANNOT_GO_ON) => Exit::CannotGoOn,
            _ => Exit::Failure,
        }
    }
}

/// What to do about a process that exited.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decision {
    /// Nothing to restart: it finished.
    Finished,
    /// Start it again; this is restart `attempt` of the `allowed`.
    Restart {
        /// 1 for the first restart.
        attempt: u32,
        /// The process's `max_restarts`.
        allowed: u32,
    },
    /// It failed and stays down: no restarts are allowed or left, or it
    /// cannot go on.
    GiveUp,
}

/// The policy's decision for a process with `policy` and `max_restarts`,
/// restarted `restarts` times so far, that ended with `exit`.
pub fn decide(policy: Restart, max_restarts: u32, restarts: u32, exit: Exit) -> Decision {
    match exit {
        Exit::Success => Decision::Finished,
        Exit::CannotGoOn => Decision::GiveUp,
        Exit::Failure if policy == Restart::OnFailure && restarts < max_restarts => Decision::Restart {
            attempt: restarts + 1,
            allowed: max_restarts,
        },
        Exit::Failure => Decision::GiveUp,
    }
}

#[cfg(test)]
mod tests {
    use std::os::unix::process::ExitStatusExt;
    use std::process::ExitStatus;

    use super::*;

    #[test]
    fn statuses_map_to_exits() {
        assert_eq!(Exit::of(ExitStatus::from_raw(0)), Exit::Success);
        assert_eq!(Exit::of(ExitStatus::from_raw(1 << 8)), Exit::Failure);
        let cannot = i32::from(bus_schemas::process::CANNOT_GO_ON) << 8;
        assert_eq!(Exit::of(ExitStatus::from_raw(cannot)), Exit::CannotGoOn);
        assert_eq!(Exit::of(ExitStatus::from_raw(9)), Exit::Failure, "killed by SIGKILL");
    }

    #[test]
    fn on_failure_restarts_until_the_allowance_is_spent() {
        let mut restarts = 0;
        let mut decisions = Vec::new();
        loop {
            let d = decide(Restart::OnFailure, 3, restarts, Exit::Failure);
            decisions.push(d);
            match d {
                Decision::Restart { attempt, .. } => restarts = attempt,
                _ => break,
            }
        }
        let restart = |attempt| Decision::Restart { attempt, allowed: 3 };
        assert_eq!(decisions, [restart(1), restart(2), restart(3), Decision::GiveUp]);
    }

    #[test]
    fn never_gives_up_at_once_and_success_is_never_restarted() {
        assert_eq!(decide(Restart::Never, 3, 0, Exit::Failure), Decision::GiveUp);
        assert_eq!(decide(Restart::OnFailure, 0, 0, Exit::Failure), Decision::GiveUp);
        for policy in [Restart::Never, Restart::OnFailure] {
            assert_eq!(decide(policy, 3, 0, Exit::Success), Decision::Finished);
            assert_eq!(decide(policy, 3, 0, Exit::CannotGoOn), Decision::GiveUp, "{policy:?}");
        }
    }
}
