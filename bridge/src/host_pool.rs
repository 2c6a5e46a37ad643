//! The solver hosts a run's bridge knows, and which of them serves which
//! robot: the bridge's choices, kept apart from Zenoh so unit tests reach them.

use std::collections::HashMap;

use crate::keys::HostToken;

/// A solver host the bridge may send batches to.
pub(crate) struct Host {
    /// The token it announced itself with.
    pub token: HostToken,
    /// This run's robots whose batches it serves.
    pub clients: usize,
    /// Batches waiting at its solver, as its last counters said.
    pub queued: u64,
    /// When it was found: ties go to the first.
    order: u64,
}

/// Why a host that announced itself is not used.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub(crate) enum HostRefusal {
    /// It was built from another bus schema.
    #[error("it speaks bus schema version {theirs}, this build speaks version {ours}")]
    Schema {
        /// Its version.
        theirs: u32,
        /// This build's.
        ours: u32,
    },
}

/// The usable hosts and each robot's host: a robot keeps its host until the
/// host goes or fails it, and a new robot goes to the least busy host.
pub(crate) struct HostPool {
    /// The bus schema a host must speak.
    schema: u32,
    hosts: HashMap<String, Host>,
    /// Each robot's host, by its Zenoh id.
    assigned: HashMap<u128, String>,
    found: u64,
}

impl HostPool {
    /// No hosts yet, for a run of bus `schema`.
    pub fn new(schema: u32) -> HostPool {
        HostPool {
            schema,
            hosts: HashMap::new(),
            assigned: HashMap::new(),
            found: 0,
        }
    }

    /// Whether no host is usable.
    pub fn is_empty(&self) -> bool {
        self.hosts.is_empty()
    }

    /// The host with Zenoh id `zid`, if it is usable.
    pub fn get_mut(&mut self, zid: &str) -> Option<&mut Host> {
        self.hosts.get_mut(zid)
    }

    /// Whether a host that announced itself may be asked to serve this run.
    pub fn admits(&self, token: &HostToken) -> Result<(), HostRefusal> {
        match token.schema == self.schema {
            true => Ok(()),
            false => Err(HostRefusal::Schema {
                theirs: token.schema,
                ours: self.schema,
            }),
        }
    }

    /// Takes a host that serves this run now (its opening answered ready):
    /// `Ok(true)` when it is new, `Ok(false)` when it was known (it keeps its robots).
    pub fn join(&mut self, token: HostToken) -> Result<bool, HostRefusal> {
        self.admits(&token)?;
        if self.hosts.contains_key(&token.zid) {
            return Ok(false);
        }
        let order = self.found;
        self.found += 1;
        self.hosts.insert(
            token.zid.clone(),
            Host {
                token,
                clients: 0,
                queued: 0,
                order,
            },
        );
        Ok(true)
    }

    /// Forgets host `zid`; how many robots it served (they are chosen a
    /// host again at their next batch), or `None` if it was not known.
    pub fn leave(&mut self, zid: &str) -> Option<usize> {
        self.hosts.remove(zid)?;
        let before = self.assigned.len();
        self.assigned.retain(|_, z| z != zid);
        Some(before - self.assigned.len())
    }

    /// The host serving `client`, and whether it was chosen now: the one it
    /// has, or the host with the fewest robots, then the shortest queue,
    /// then the first found; another than `avoid` (the host that last
    /// failed it) when there is one.
    pub fn host_for(&mut self, client: u128, avoid: Option<&str>) -> Option<(&Host, bool)> {
        if let Some(zid) = self.assigned.get(&client) {
            return self.hosts.get(zid).map(|h| (h, false));
        }
        let others = self.hosts.keys().any(|z| Some(z.as_str()) != avoid);
        let host = self
            .hosts
            .values_mut()
            .filter(|h| !others || Some(h.token.zid.as_str()) != avoid)
            .min_by_key(|h| (h.clients, h.queued, h.order))?;
        host.clients += 1;
        self.assigned.insert(client, host.token.zid.clone());
        Some((host, true))
    }

    /// Takes `client` off its host: it is chosen again at its next batch.
    pub fn unassign(&mut self, client: u128) {
        if let Some(zid) = self.assigned.remove(&client)
            && let Some(host) = self.hosts.get_mut(&zid)
        {
            host.clients = host.clients.saturating_sub(1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn token(zid: &str, schema: u32) -> HostToken {
        HostToken {
            zid: zid.into(),
            schema,
            name: format!("host-{zid}"),
        }
    }

    fn pool(zids: &[&str]) -> HostPool {
        let mut pool = HostPool::new(5);
        for zid in zids {
            assert_eq!(pool.join(token(zid, 5)), Ok(true));
        }
        pool
    }

    fn host_of(pool: &mut HostPool, client: u128, avoid: Option<&str>) -> Option<String> {
        pool.host_for(client, avoid).map(|(h, _)| h.token.zid.clone())
    }

    #[test]
    fn hosts_of_another_schema_are_refused_and_a_known_one_is_kept() {
        let mut pool = pool(&["a"]);
        let old = pool.join(token("b", 4)).unwrap_err();
        assert_eq!(old, HostRefusal::Schema { theirs: 4, ours: 5 });
        assert_eq!(
            old.to_string(),
            "it speaks bus schema version 4, this build speaks version 5"
        );
        assert_eq!(pool.admits(&token("c", 5)), Ok(()));
        assert_eq!(host_of(&mut pool, 1, None).as_deref(), Some("a"));
        assert_eq!(pool.join(token("a", 5)), Ok(false), "announced again");
        assert_eq!(pool.get_mut("a").unwrap().clients, 1, "it keeps its robot");
        assert!(pool.get_mut("b").is_none() && pool.get_mut("c").is_none());
    }

    #[test]
    fn new_robots_go_to_the_least_busy_host_and_stay_there() {
        let mut pool = pool(&["a", "b"]);
        assert_eq!(
            host_of(&mut pool, 1, None).as_deref(),
            Some("a"),
            "a tie goes to the first found"
        );
        assert_eq!(host_of(&mut pool, 2, None).as_deref(), Some("b"), "fewest robots");
        pool.get_mut("a").unwrap().queued = 3;
        assert_eq!(
            host_of(&mut pool, 3, None).as_deref(),
            Some("b"),
            "then the shorter queue"
        );
        assert!(!pool.host_for(1, None).unwrap().1, "a robot keeps its host");
        assert_eq!(
            host_of(&mut pool, 1, Some("a")).as_deref(),
            Some("a"),
            "until it is unassigned"
        );
    }

    #[test]
    fn a_robot_failed_by_its_host_goes_to_another_if_there_is_one() {
        let mut pool = pool(&["a", "b"]);
        assert_eq!(host_of(&mut pool, 1, None).as_deref(), Some("a"));
        pool.unassign(1);
        assert_eq!(host_of(&mut pool, 1, Some("a")).as_deref(), Some("b"));
        assert_eq!(pool.get_mut("a").unwrap().clients, 0);
        let mut alone = self::pool(&["a"]);
        assert_eq!(
            host_of(&mut alone, 1, Some("a")).as_deref(),
            Some("a"),
            "the only host is asked again"
        );
    }

    #[test]
    fn the_robots_of_a_host_that_goes_are_chosen_again() {
        let mut pool = pool(&["a", "b"]);
        for client in 1..=4 {
            host_of(&mut pool, client, None);
        }
        assert_eq!(pool.leave("a"), Some(2));
        assert_eq!(pool.leave("a"), None, "gone already");
        for client in 1..=4 {
            assert_eq!(host_of(&mut pool, client, None).as_deref(), Some("b"));
        }
        assert_eq!(pool.get_mut("b").unwrap().clients, 4);
        assert_eq!(pool.leave("b"), Some(4));
        assert!(pool.is_empty() && host_of(&mut pool, 1, None).is_none());
    }
}
