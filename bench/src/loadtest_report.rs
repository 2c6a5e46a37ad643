//! What a load test measures: each client's report (`lsmdp-loadclient`
//! prints one), and the summary `lsmdp loadtest` makes of them with the
//! solver's counters — throughput, latency percentiles per kind of request,
//! cache hits, memory, and what was busy or lost.

use std::collections::BTreeMap;

use agents::bus_solver::ExchangeCounts;
use serde::{Deserialize, Serialize};

/// A mix file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Mix {
    levels: Vec<toml::Spanned<i64>>,
}

/// The clients' levels, in turn, from mix-file text (`origin` names it in
/// errors): how `lsmdp loadtest --mix` reads its file, here so the fuzz
/// targets in `fuzz/` run the same code.
pub fn parse_mix(text: &str, origin: &str) -> Result<Vec<u8>, world::InputError> {
    let mix: Mix = toml::from_str(text).map_err(|e| world::InputError::from_toml(origin, text, &e))?;
    if mix.levels.is_empty() {
        return Err(world::InputError::at(
            origin,
            text,
            None,
            "`levels` needs at least one level",
        ));
    }
    mix.levels
        .iter()
        .map(|l| {
            world::episode::parse_level(&l.get_ref().to_string())
                .map_err(|e| world::InputError::at(origin, text, Some(l.span().start), e.to_string()))
        })
        .collect()
}

/// One client's run, as it reports it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ClientReport {
    /// The client's number.
    pub client: u32,
    /// The level of the robot it played.
    pub level: u8,
    /// Its batches and what came of them.
    pub exchanges: ExchangeCounts,
    /// Solve requests answered.
    pub solves: u64,
    /// Of those, answered from the solver's cache.
    pub cached: u64,
    /// Each answered batch's wait, in ms (send to answer, resends included).
    pub latencies_ms: Vec<f64>,
    /// When its last answer came, in seconds from its start.
    pub last_answer_s: f64,
    /// How long it ran, in seconds.
    pub seconds: f64,
}

/// Latency percentiles of a set of batches, in ms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    /// Batches measured.
    pub batches: usize,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Slowest.
    pub max: f64,
}

impl Latency {
    /// The percentiles of `samples` (nearest rank), or `None` if there are none.
    pub fn of(samples: &[f64]) -> Option<Latency> {
        if samples.is_empty() {
            return None;
        }
        let mut sorted = samples.to_vec();
        sorted.sort_by(f64::total_cmp);
        let rank = |q: f64| sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
        Some(Latency {
            batches: sorted.len(),
            p50: rank(0.5),
            p90: rank(0.9),
            p99: rank(0.99),
            max: sorted[sorted.len() - 1],
        })
    }
}

/// One client in the summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClientLine {
    /// The client's number.
    pub client: u32,
    /// The level of the robot it played.
    pub level: u8,
    /// Its batches and what came of them (zeros if it died before reporting).
    pub exchanges: ExchangeCounts,
    /// Its latencies.
    pub latency: Option<Latency>,
    /// When its last answer came, in seconds from its start.
    pub last_answer_s: f64,
    /// Why it did not report, if it did not.
    pub failed: Option<String>,
}

/// The solver's side, from its published counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SolverSide {
    /// State backups done during the test.
    pub backups: u64,
    /// Bytes of tables held at the end.
    pub table_bytes: u64,
    /// Tables evicted for the memory budget.
    pub evicted: u64,
    /// Batches answered busy.
    pub busy: u64,
    /// Batches dropped because their client had left.
    pub abandoned: u64,
}

/// A whole load test.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The CPU of the machine it ran on.
    pub machine: String,
    /// The solver's backend and device.
    pub backend: String,
    /// The layout's file or name.
    pub layout: String,
    /// Clients started.
    pub clients: usize,
    /// Rogue clients beside them (`--rogue`), sending the longest batches
    /// the solver takes until the others end; not in the figures.
    pub rogues: u32,
    /// Seconds from the first client's start to the last one's end.
    pub seconds: f64,
    /// Solve requests answered, in all.
    pub solves: u64,
    /// Solves answered per second.
    pub solves_per_s: f64,
    /// State backups per second, on the solver.
    pub backups_per_s: f64,
    /// Share of solves the cache answered.
    pub cache_hit_rate: f64,
    /// All clients' batches together.
    pub exchanges: ExchangeCounts,
    /// Latency by kind of request: the level of the robot that sent it.
    pub latency: BTreeMap<String, Latency>,
    /// Each client.
    pub per_client: Vec<ClientLine>,
    /// The solver's counters.
    pub solver: SolverSide,
}

/// Why a client of the load test gave no report.
#[derive(Debug, thiserror::Error)]
pub enum ClientFailure {
    /// It ended with a report that is not one (the read or parse error).
    #[error("an unreadable report: {0}")]
    UnreadableReport(String),
    /// It failed or was killed: how, and the log that says why.
    #[error("{how}; see {}", log.display())]
    Exited {
        /// Its exit, as `runtime::process::describe` says it.
        how: String,
        /// Its log file.
        log: std::path::PathBuf,
    },
}

impl Summary {
    /// Puts the clients' reports (`Err`: why one did not report) together.
    pub fn new(
        machine: String,
        backend: String,
        layout: String,
        reports: Vec<(u32, u8, Result<ClientReport, ClientFailure>)>,
        rogues: u32,
        solver: SolverSide,
    ) -> Summary {
        let mut exchanges = ExchangeCounts::default();
        let mut by_kind: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        let (mut solves, mut cached, mut seconds) = (0, 0, 0.0f64);
        let mut per_client = Vec::new();
        for (client, level, report) in &reports {
            let line = match report {
                Ok(r) => {
                    let e = r.exchanges;
                    exchanges.sent += e.sent;
                    exchanges.answered += e.answered;
                    exchanges.busy += e.busy;
                    exchanges.errors += e.errors;
                    exchanges.unanswered += e.unanswered;
                    solves += r.solves;
                    cached += r.cached;
                    seconds = seconds.max(r.seconds);
                    by_kind
                        .entry(format!("level {}", r.level))
                        .or_default()
                        .extend(&r.latencies_ms);
                    ClientLine {
                        client: *client,
                        level: *level,
                        exchanges: e,
                        latency: Latency::of(&r.latencies_ms),
                        last_answer_s: r.last_answer_s,
                        failed: None,
                    }
                }
                Err(why) => ClientLine {
                    client: *client,
                    level: *level,
                    exchanges: ExchangeCounts::default(),
                    latency: None,
                    last_answer_s: 0.0,
                    failed: Some(why.to_string()),
                },
            };
            per_client.push(line);
        }
        let per_s = |n: f64| if seconds > 0.0 { n / seconds } else { 0.0 };
        Summary {
            machine,
            backend,
            layout,
            clients: reports.len(),
            rogues,
            seconds,
            solves,
            solves_per_s: per_s(solves as f64),
            backups_per_s: per_s(solver.backups as f64),
            cache_hit_rate: if solves > 0 { cached as f64 / solves as f64 } else { 0.0 },
            exchanges,
            latency: by_kind
                .into_iter()
                .filter_map(|(kind, samples)| Latency::of(&samples).map(|l| (kind, l)))
                .collect(),
            per_client,
            solver,
        }
    }

    /// The report for a terminal.
    pub fn render(&self) -> String {
        let e = self.exchanges;
        let mut out = format!(
            "load test: {} clients{} for {:.1} s on {}, solver {}, on {}\n\
             throughput: {:.1} solves/s, {:.3e} state backups/s; cache hits {:.1}%\n\
             batches: {} sent = {} answered + {} busy + {} errors + {} unanswered\n\
             solver: {:.1} MiB of tables, {} evicted, {} busy answers, {} batches of clients that left\n\
             latency per batch, ms:\n",
            self.clients,
            match self.rogues {
                0 => String::new(),
                n => format!(" beside {n} rogue (batches of 64 solves of 10,000 sweeps)"),
            },
            self.seconds,
            self.layout,
            self.backend,
            self.machine,
            self.solves_per_s,
            self.backups_per_s,
            100.0 * self.cache_hit_rate,
            e.sent,
            e.answered,
            e.busy,
            e.errors,
            e.unanswered,
            self.solver.table_bytes as f64 / f64::from(1 << 20),
            self.solver.evicted,
            self.solver.busy,
            self.solver.abandoned,
        );
        for (kind, l) in &self.latency {
            out.push_str(&format!(
                "  {kind:<8} {:>6} batches  p50 {:>8.1}  p90 {:>8.1}  p99 {:>8.1}  max {:>8.1}\n",
                l.batches, l.p50, l.p90, l.p99, l.max
            ));
        }
        for c in &self.per_client {
            match (&c.failed, &c.latency) {
                (Some(why), _) => out.push_str(&format!("  client {} (level {}): {why}\n", c.client, c.level)),
                (None, Some(l)) => out.push_str(&format!(
                    "  client {} (level {}): {} batches, p99 {:.1} ms\n",
                    c.client, c.level, l.batches, l.p99
                )),
                (None, None) => out.push_str(&format!("  client {} (level {}): no answers\n", c.client, c.level)),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let samples: Vec<f64> = (1..=100).map(f64::from).collect();
        let l = Latency::of(&samples).unwrap();
        assert_eq!((l.batches, l.p50, l.p90, l.p99, l.max), (100, 50.0, 90.0, 99.0, 100.0));
        assert_eq!(Latency::of(&[7.0]).unwrap().p99, 7.0);
        assert!(Latency::of(&[]).is_none());
    }
}
