//! The host memory a solver host's solvers share (`lsmdp serve solver
//! --memory-mib`): each layout's solver is started with a limit of its own
//! (`lsmdp-solver --memory-mib`), and a layout whose solver would take the
//! limits over the host's is refused, after the solvers no run uses are
//! stopped to make room. Kept apart from Zenoh so unit tests reach it.

/// Bytes a solver holds per state of its layout's dense index, beside its
/// table cache: the layout's data (the valid states, padded, and their move
/// codes: 12) and one solve's scratch and table (41), as `solver::cpu`
/// counts them, every state taken as valid (an upper bound).
const BYTES_PER_STATE: u64 = 53;

/// The host's limit and each solver's table cache, in MiB.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    /// What all solvers together may hold (`None`: no limit).
    pub limit_mib: Option<u64>,
    /// Each solver's table cache (`lsmdp-solver --cache-mib`).
    pub cache_mib: u64,
}

/// A solver the host holds, as the budget sees it.
#[derive(Clone, Copy, Debug)]
pub struct Held {
    /// Its layout's fingerprint.
    pub fingerprint: u64,
    /// Its limit, in MiB.
    pub mib: u64,
    /// Whether no run uses it now (it may be stopped to make room).
    pub idle: bool,
    /// When a run last opened it: the least recent idle one goes first.
    pub opened: std::time::Instant,
}

/// A layout whose solver does not fit beside the others.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "its solver would hold up to {need_mib} MiB beside the {held_mib} MiB of the solvers it keeps for other runs, over the host's {limit_mib} MiB (lsmdp serve solver --memory-mib)"
)]
pub struct OverBudget {
    /// The new solver's limit.
    pub need_mib: u64,
    /// What the solvers that stay hold.
    pub held_mib: u64,
    /// The host's limit.
    pub limit_mib: u64,
}

impl Budget {
    /// The limit of a solver of a layout of `states` dense states.
    pub fn need_mib(&self, states: u32) -> u64 {
        self.cache_mib + (BYTES_PER_STATE * u64::from(states)).div_ceil(1 << 20)
    }

    /// Whether a solver limited to `need_mib` fits beside `held`: the idle
    /// solvers to stop first for it (least recently opened first, only as
    /// many as needed), or why it does not fit (and then none is stopped).
    pub fn admit(&self, need_mib: u64, held: &[Held]) -> Result<Vec<u64>, OverBudget> {
        let Some(limit_mib) = self.limit_mib else {
            return Ok(Vec::new());
        };
        let mut total: u64 = held.iter().map(|h| h.mib).sum();
        let mut idle: Vec<&Held> = held.iter().filter(|h| h.idle).collect();
        idle.sort_by_key(|h| h.opened);
        let mut stopped = Vec::new();
        for h in idle {
            if total + need_mib <= limit_mib {
                break;
            }
            total -= h.mib;
            stopped.push(h.fingerprint);
        }
        match total + need_mib <= limit_mib {
            true => Ok(stopped),
            false => Err(OverBudget {
                need_mib,
                held_mib: total,
                limit_mib,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn held(fingerprint: u64, mib: u64, idle: bool, opened: Instant) -> Held {
        Held {
            fingerprint,
            mib,
            idle,
            opened,
        }
    }

    #[test]
    fn a_layout_that_fits_is_admitted_stopping_only_the_idle_solvers_it_needs_room_of() {
        let budget = Budget {
            limit_mib: Some(1000),
            cache_mib: 100,
        };
        let t = Instant::now();
        let later = t + Duration::from_secs(1);
        let solvers = [held(1, 400, true, later), held(2, 300, true, t), held(3, 200, false, t)];
        assert_eq!(budget.admit(100, &solvers), Ok(vec![]), "room enough");
        assert_eq!(
            budget.admit(300, &solvers),
            Ok(vec![2]),
            "the idle one opened least recently goes"
        );
        assert_eq!(budget.admit(700, &solvers), Ok(vec![2, 1]));
        let over = budget.admit(900, &solvers).unwrap_err();
        assert_eq!(
            over.to_string(),
            "its solver would hold up to 900 MiB beside the 200 MiB of the solvers it keeps for other runs, over the host's 1000 MiB (lsmdp serve solver --memory-mib)"
        );
        let unlimited = Budget {
            limit_mib: None,
            ..budget
        };
        assert_eq!(unlimited.admit(1 << 30, &solvers), Ok(vec![]));
    }

    #[test]
    fn a_solver_needs_its_cache_and_its_layouts_states() {
        let budget = Budget {
            limit_mib: None,
            cache_mib: 2048,
        };
        // The paper world's 10^8 dense states: about 5 GiB beside the cache.
        assert_eq!(budget.need_mib(100_000_000), 2048 + 5055);
        assert_eq!(budget.need_mib(65_536), 2048 + 4, "the tiny world");
    }
}
