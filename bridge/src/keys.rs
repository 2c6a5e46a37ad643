//! The Zenoh key expressions of lsmdp, in one place. A solver host's keys
//! are under `lsmdp/solver/<its zenoh id>` (a batch's key names the layout
//! its run opened there, the run and the robot), a robot host's token under
//! `lsmdp/robothost/<its zenoh id>`, and a run's keys (its relayed topics,
//! offers, claims) under `lsmdp/run/<its prefix>`: two runs on one Zenoh
//! network never meet, and a query reaches the one host it names.

/// A solver host's liveliness token: its schema version and its name. A
/// host serves runs of any layout (each run opens its layout there: [`open`]).
pub fn host_token(zid: &str, schema: u32, name: &str) -> String {
    format!("lsmdp/host/{zid}/{schema}/{}", key_chunk(name))
}

/// Every solver host's token, of any schema (the chunks after the schema are
/// this schema's: a host of another is still seen, and refused by version).
pub const ALL_HOSTS: &str = "lsmdp/host/*/*/**";

/// A solver host, as its token announces it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostToken {
    /// Its Zenoh id.
    pub zid: String,
    /// Its bus schema version.
    pub schema: u32,
    /// Its name (`--name`, by default the machine's): the token's last chunk.
    pub name: String,
}

impl HostToken {
    /// The token of a key from [`ALL_HOSTS`], if it is one.
    pub fn parse(key: &str) -> Option<HostToken> {
        let rest = key.strip_prefix("lsmdp/host/")?;
        let (zid, rest) = rest.split_once('/')?;
        let (schema, rest) = rest.split_once('/')?;
        let schema = schema.parse().ok()?;
        let name = rest.rsplit('/').next()?;
        Some(HostToken {
            zid: zid.to_string(),
            schema,
            name: name.to_string(),
        })
    }

    /// How logs and reports name it.
    pub fn describe(&self) -> String {
        format!("{} (zenoh id {})", self.name, self.zid)
    }
}

/// Where the bridge `bridge` of `run` opens its layout at the host `zid`
/// (the query ships the layout; the host answers once its solver for that
/// layout is up, or refuses).
pub fn open(zid: &str, run: &str, bridge: &str) -> String {
    format!("lsmdp/solver/{zid}/open/{run}/{bridge}")
}

/// What the host `zid` answers: openings from any run's bridge.
pub fn open_queries(zid: &str) -> String {
    format!("lsmdp/solver/{zid}/open/*/*")
}

/// The run and bridge of a key from [`open_queries`].
pub fn parse_open(key: &str) -> Option<(String, String)> {
    let mut chunks = key.rsplit('/');
    let bridge = chunks.next()?;
    let run = chunks.next()?;
    bus_schemas::parse_prefix(run).ok()?;
    Some((run.to_string(), bridge.to_string()))
}

/// The key a run's batches for `client` on the layout `fingerprint` go to at the host `zid`.
pub fn solve(zid: &str, fingerprint: u64, run: &str, client: u128) -> String {
    format!("lsmdp/solver/{zid}/solve/{fingerprint:016x}/{run}/{client:032x}")
}

/// What the host `zid` answers: batches from any run, any client, any layout.
pub fn solve_queries(zid: &str) -> String {
    format!("lsmdp/solver/{zid}/solve/*/*/*")
}

/// A batch's address, as its key from [`solve_queries`] names it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SolveKey {
    /// The fingerprint of the layout its run opened.
    pub fingerprint: u64,
    /// The run's prefix.
    pub run: String,
    /// The robot's client on the run's bus.
    pub client: u128,
}

/// The layout, run and client of a key from [`solve_queries`].
pub fn parse_solve(key: &str) -> Option<SolveKey> {
    let mut chunks = key.rsplit('/');
    let client = u128::from_str_radix(chunks.next()?, 16).ok()?;
    let run = chunks.next()?;
    bus_schemas::parse_prefix(run).ok()?;
    let fingerprint = u64::from_str_radix(chunks.next()?, 16).ok()?;
    Some(SolveKey {
        fingerprint,
        run: run.to_string(),
        client,
    })
}

/// Where the host `zid` puts the counters of its solver for the layout
/// `fingerprint` after every round.
pub fn host_stats(zid: &str, fingerprint: u64) -> String {
    format!("lsmdp/solver/{zid}/stats/{fingerprint:016x}")
}

/// Every host's counters for the layout `fingerprint`.
pub fn layout_stats(fingerprint: u64) -> String {
    format!("lsmdp/solver/*/stats/{fingerprint:016x}")
}

/// The Zenoh id of the host whose counters came on `key` (from [`layout_stats`]).
pub fn host_of_stats(key: &str) -> Option<&str> {
    key.strip_prefix("lsmdp/solver/")?
        .split_once("/stats/")
        .map(|(zid, _)| zid)
}

/// A run's bridge's liveliness token, with its schema version: solver hosts
/// see it and refuse one of another version.
pub fn run_bridge_token(run: &str, zid: &str, schema: u32) -> String {
    format!("lsmdp/run/{run}/bridge/{zid}/{schema}")
}

/// Every run's bridges' tokens.
pub const ALL_RUN_BRIDGES: &str = "lsmdp/run/*/bridge/*/*";

/// The run, Zenoh id and schema of a key from [`ALL_RUN_BRIDGES`].
pub fn parse_run_bridge(key: &str) -> Option<(String, String, u32)> {
    let (run, [zid, schema]) = run_key(key, "bridge")?;
    Some((run, zid.to_string(), schema.parse().ok()?))
}

/// The run and the `N` chunks after `word` of a key `lsmdp/run/<run>/<word>/…`.
fn run_key<'k, const N: usize>(key: &'k str, word: &str) -> Option<(String, [&'k str; N])> {
    let rest = key.strip_prefix("lsmdp/run/")?;
    let (run, rest) = rest.split_once('/')?;
    let chunks = rest.strip_prefix(word)?.strip_prefix('/')?;
    Some((run.to_string(), chunks.split('/').collect::<Vec<_>>().try_into().ok()?))
}

/// Where relays carry the run's bus service `service` (`lsmdp/world/state`, …).
pub fn run_topic(run: &str, service: &str) -> String {
    format!("lsmdp/run/{run}/bus/{service}")
}

/// Every bus service a run's relays carry.
pub fn run_topics(run: &str) -> String {
    format!("lsmdp/run/{run}/bus/**")
}

/// The bus service of a key from [`run_topics`].
pub fn topic_service<'k>(run: &str, key: &'k str) -> Option<&'k str> {
    key.strip_prefix("lsmdp/run/")?.strip_prefix(run)?.strip_prefix("/bus/")
}

/// The liveliness token of a run's relay on the launcher's host, one for
/// each robot host it reaches (a session each): robot hosts serving the run
/// end when none is left.
pub fn launcher_relay_token(run: &str, zid: &str) -> String {
    format!("lsmdp/run/{run}/relay/{zid}")
}

/// The tokens of a run's relays on the launcher's host.
pub fn launcher_relays(run: &str) -> String {
    format!("lsmdp/run/{run}/relay/*")
}

/// A run's offer of robots to the robot host its session `zid` reaches,
/// with its schema version: held until a robot host serves them.
pub fn offer_token(run: &str, zid: &str, schema: u32) -> String {
    format!("lsmdp/run/{run}/offer/{zid}/{schema}")
}

/// Every run's offers.
pub const ALL_OFFERS: &str = "lsmdp/run/*/offer/*/*";

/// The run, Zenoh id and schema of a key from [`ALL_OFFERS`].
pub fn parse_offer(key: &str) -> Option<(String, String, u32)> {
    let (run, [zid, schema]) = run_key(key, "offer")?;
    Some((run, zid.to_string(), schema.parse().ok()?))
}

/// Where a robot host claims the offer of session `zid` of `run`.
pub fn claim(run: &str, zid: &str) -> String {
    format!("lsmdp/run/{run}/claim/{zid}")
}

/// A robot host's liveliness token: its schema version and name.
pub fn robot_host_token(zid: &str, schema: u32, name: &str) -> String {
    format!("lsmdp/robothost/{zid}/{schema}/{}", key_chunk(name))
}

/// Every robot host's token.
pub const ALL_ROBOT_HOSTS: &str = "lsmdp/robothost/*/*/*";

/// The Zenoh id, schema and name of a key from [`ALL_ROBOT_HOSTS`].
pub fn parse_robot_host(key: &str) -> Option<(String, u32, String)> {
    let [zid, schema, name] = key
        .strip_prefix("lsmdp/robothost/")?
        .split('/')
        .collect::<Vec<_>>()
        .try_into()
        .ok()?;
    Some((zid.to_string(), schema.parse().ok()?, name.to_string()))
}

/// The token of the robot host `zid` while it serves the offer that `run`'s
/// session `offerer` made it.
pub fn serving_token(run: &str, zid: &str, offerer: &str) -> String {
    format!("lsmdp/run/{run}/robots/{zid}/{offerer}")
}

/// Every robot host's serving tokens, of every run.
pub const ALL_SERVING: &str = "lsmdp/run/*/robots/*/*";

/// The run, robot host and offering session of a key from [`ALL_SERVING`].
pub fn parse_serving(key: &str) -> Option<(String, String, String)> {
    let (run, [zid, offerer]) = run_key(key, "robots")?;
    Some((run, zid.to_string(), offerer.to_string()))
}

/// `name` as one chunk of a key: no `/`, no wildcards, never empty.
fn key_chunk(name: &str) -> String {
    let chunk: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.:".contains(c) {
                c
            } else {
                '_'
            }
        })
        .take(48)
        .collect();
    if chunk.is_empty() { "_".into() } else { chunk }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_read_back_as_they_were_made() {
        let token = host_token("1f2e", 4, "gpu 1/a*");
        assert_eq!(token, "lsmdp/host/1f2e/4/gpu_1_a_");
        let parsed = HostToken::parse(&token).unwrap();
        assert_eq!(
            (parsed.zid.as_str(), parsed.schema, parsed.name.as_str()),
            ("1f2e", 4, "gpu_1_a_")
        );
        // A host of an older schema (its token had the layout's fingerprint) is still read, for its version.
        let older = HostToken::parse("lsmdp/host/1f2e/3/0000000000000abc/gpu").unwrap();
        assert_eq!((older.schema, older.name.as_str()), (3, "gpu"));
        let key = parse_solve(&solve("1f2e", 0xabc, "run_1", 77)).unwrap();
        assert_eq!((key.fingerprint, key.run.as_str(), key.client), (0xabc, "run_1", 77));
        assert_eq!(parse_solve("lsmdp/solver/1f2e/solve/0abc/bad.prefix/4d"), None);
        assert_eq!(parse_solve("lsmdp/solver/1f2e/solve/zz/run_1/4d"), None);
        assert_eq!(
            parse_open(&open("1f2e", "run_1", "9a")),
            Some(("run_1".into(), "9a".into()))
        );
        assert_eq!(
            parse_run_bridge(&run_bridge_token("run_1", "9a", 3)),
            Some(("run_1".into(), "9a".into(), 3))
        );
        assert_eq!(HostToken::parse("lsmdp/host/1f2e/x/n"), None);
        assert_eq!(host_of_stats(&host_stats("1f2e", 0xabc)), Some("1f2e"));
        assert_eq!(
            topic_service("run_1", &run_topic("run_1", "lsmdp/world/state")),
            Some("lsmdp/world/state")
        );
        assert_eq!(topic_service("run_1", &run_topic("run_12", "lsmdp/world/state")), None);
        assert_eq!(
            parse_offer(&offer_token("run_1", "9a", 4)),
            Some(("run_1".into(), "9a".into(), 4))
        );
        assert_eq!(parse_offer(&run_bridge_token("run_1", "9a", 4)), None);
        assert_eq!(
            parse_robot_host(&robot_host_token("9a", 4, "lab pc")),
            Some(("9a".into(), 4, "lab_pc".into()))
        );
        assert_eq!(
            parse_serving(&serving_token("run_1", "9a", "7b")),
            Some(("run_1".into(), "9a".into(), "7b".into()))
        );
    }
}
