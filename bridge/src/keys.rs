//! The Zenoh key expressions of lsmdp, in one place. A solver host's keys
//! are under `lsmdp/solver/<its zenoh id>`, and a run's under
//! `lsmdp/run/<its prefix>`: two runs on one Zenoh network never meet, and
//! a query reaches the one host it names.

/// A solver host's liveliness token: its schema version, the fingerprint of
/// the layout it serves ([`world::Layout::fingerprint`]), and its name.
pub fn host_token(zid: &str, schema: u32, fingerprint: u64, name: &str) -> String {
    format!("lsmdp/host/{zid}/{schema}/{fingerprint:016x}/{}", key_chunk(name))
}

/// Every solver host's token.
pub const ALL_HOSTS: &str = "lsmdp/host/*/*/*/*";

/// A solver host, as its token announces it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostToken {
    /// Its Zenoh id.
    pub zid: String,
    /// Its bus schema version.
    pub schema: u32,
    /// Its layout's fingerprint.
    pub fingerprint: u64,
    /// Its name (`--name`, by default the machine's).
    pub name: String,
}

impl HostToken {
    /// The token of a key from [`ALL_HOSTS`], if it is one.
    pub fn parse(key: &str) -> Option<HostToken> {
        let rest = key.strip_prefix("lsmdp/host/")?;
        let [zid, schema, fingerprint, name] = rest.split('/').collect::<Vec<_>>().try_into().ok()?;
        Some(HostToken {
            zid: zid.to_string(),
            schema: schema.parse().ok()?,
            fingerprint: u64::from_str_radix(fingerprint, 16).ok()?,
            name: name.to_string(),
        })
    }

    /// How logs and reports name it.
    pub fn describe(&self) -> String {
        format!("{} (zenoh id {})", self.name, self.zid)
    }
}

/// The key a run's batches for `client` go to at the host `zid`.
pub fn solve(zid: &str, run: &str, client: u128) -> String {
    format!("lsmdp/solver/{zid}/solve/{run}/{client:032x}")
}

/// What the host `zid` answers: batches from any run, any client.
pub fn solve_queries(zid: &str) -> String {
    format!("lsmdp/solver/{zid}/solve/*/*")
}

/// The run and client of a key from [`solve_queries`].
pub fn parse_solve(key: &str) -> Option<(String, u128)> {
    let mut chunks = key.rsplit('/');
    let client = u128::from_str_radix(chunks.next()?, 16).ok()?;
    let run = chunks.next()?;
    bus_schemas::parse_prefix(run).ok()?;
    Some((run.to_string(), client))
}

/// Where the host `zid` puts its solver's counters after every round.
pub fn host_stats(zid: &str) -> String {
    format!("lsmdp/solver/{zid}/stats")
}

/// Every host's counters.
pub const ALL_HOST_STATS: &str = "lsmdp/solver/*/stats";

/// The Zenoh id of the host whose counters came on `key` (from [`ALL_HOST_STATS`]).
pub fn host_of_stats(key: &str) -> Option<&str> {
    key.strip_prefix("lsmdp/solver/")?.strip_suffix("/stats")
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
    let [lsmdp, run_word, run, bridge, zid, schema] = key.split('/').collect::<Vec<_>>().try_into().ok()?;
    (lsmdp == "lsmdp" && run_word == "run" && bridge == "bridge").then_some(())?;
    Some((run.to_string(), zid.to_string(), schema.parse().ok()?))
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
        let token = host_token("1f2e", 4, 0xabc, "gpu 1/a*");
        assert_eq!(token, "lsmdp/host/1f2e/4/0000000000000abc/gpu_1_a_");
        let parsed = HostToken::parse(&token).unwrap();
        assert_eq!(
            (parsed.zid.as_str(), parsed.schema, parsed.fingerprint),
            ("1f2e", 4, 0xabc)
        );
        assert_eq!(parse_solve(&solve("1f2e", "run_1", 77)), Some(("run_1".into(), 77)));
        assert_eq!(parse_solve("lsmdp/solver/1f2e/solve/bad.prefix/4d"), None);
        assert_eq!(
            parse_run_bridge(&run_bridge_token("run_1", "9a", 3)),
            Some(("run_1".into(), "9a".into(), 3))
        );
        assert_eq!(HostToken::parse("lsmdp/host/1f2e/x/00/n"), None);
        assert_eq!(host_of_stats(&host_stats("1f2e")), Some("1f2e"));
    }
}
