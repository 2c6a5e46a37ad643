//! `summary.json`, schema `lsmdp-recognition-summary/1`: everything the
//! tables say, computed from the records alone (so `--table-only` and a
//! check can recompute it), beside the paper's numbers.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::protocol::{Model, Protocol, Readout, Robot, TYPES, Tie};
use crate::record::Record;
use crate::score::{self, BreakdownRow, Cell, NoneSlots, Scored, TypeRow};
use crate::stimuli::{Numbered, Truth};

/// The schema name of a summary.
pub const SUMMARY_SCHEMA: &str = "lsmdp-recognition-summary/1";

/// Table 1 of the paper (= the site's "Overall"), per type in [`TYPES`] order:
/// Human, LSMDP, IP, LSTM.
pub const PAPER_TABLE1: [[f64; 4]; 5] = [
    [0.798, 0.761, 0.742, 0.521],
    [0.788, 0.712, 0.717, 0.459],
    [0.683, 0.659, 0.431, 0.278],
    [0.808, 0.784, 0.323, 0.172],
    [0.669, 0.681, 0.446, 0.081],
];

/// The site's per-goal numbers (T, F, S), per type: Human, then LSMDP.
pub const PAPER_PER_GOAL: [[[f64; 3]; 2]; 5] = [
    [[0.821, 0.783, 0.792], [0.772, 0.752, 0.759]],
    [[0.782, 0.813, 0.771], [0.713, 0.692, 0.731]],
    [[0.681, 0.693, 0.675], [0.658, 0.722, 0.597]],
    [[0.827, 0.787, 0.812], [0.804, 0.755, 0.793]],
    [[0.671, 0.651, 0.686], [0.711, 0.632, 0.700]],
];

/// One curve of the paper's Fig. 4 (scenario 77, Yellow's belief about
/// Red), digitized (RECOGNITION.md §6, ±0.03): its video level, goal
/// panel, type, and the posterior at t = 4, 8, 12, … (NaN where the
/// curves overlap and cannot be read).
pub struct PaperCurve {
    /// The video level, 2 or 3.
    pub video_level: u8,
    /// The panel's grounding goal.
    pub goal: &'static str,
    /// The interaction type.
    pub kind: &'static str,
    /// Values every [`PAPER_FIG4_EVERY`] ticks from t = [`PAPER_FIG4_EVERY`].
    pub values: &'static [f64],
}

/// The ticks between two digitized points of [`PAPER_FIG4`].
pub const PAPER_FIG4_EVERY: u32 = 4;

const OVERLAP: f64 = f64::NAN;

/// The paper's Fig. 4 curves that can be read off the figure.
pub const PAPER_FIG4: [PaperCurve; 8] = [
    PaperCurve {
        video_level: 2,
        goal: "water_tree",
        kind: "cooperation",
        values: &[0.27, 0.23, OVERLAP, 0.22, 0.66, 0.74, 0.86],
    },
    PaperCurve {
        video_level: 2,
        goal: "water_tree",
        kind: "competition",
        values: &[0.23, 0.16, 0.52, 0.42, 0.14, 0.10, OVERLAP],
    },
    PaperCurve {
        video_level: 2,
        goal: "log_saw",
        kind: "cooperation",
        values: &[0.27, 0.63, 0.22, 0.05, 0.04, 0.03, 0.10],
    },
    PaperCurve {
        video_level: 2,
        goal: "log_saw",
        kind: "exchange",
        values: &[0.17, 0.08, 0.55, 0.68, 0.78, 0.75, 0.74],
    },
    PaperCurve {
        video_level: 3,
        goal: "water_tree",
        kind: "cooperation",
        values: &[0.24, 0.18, OVERLAP, 0.19, 0.18, 0.34, 0.74, 0.70, 0.33, 0.25, 0.22],
    },
    PaperCurve {
        video_level: 3,
        goal: "water_tree",
        kind: "competition",
        values: &[0.18, 0.20, 0.15, 0.17, 0.16, 0.40, 0.08, 0.12, 0.18, 0.15, 0.19],
    },
    PaperCurve {
        video_level: 3,
        goal: "log_saw",
        kind: "exchange",
        values: &[0.24, 0.20, 0.38, 0.68, 0.78, 0.72, 0.52, 0.36, 0.20, 0.12, 0.18],
    },
    PaperCurve {
        video_level: 3,
        goal: "log_saw",
        kind: "conflict",
        values: &[0.23, 0.17, 0.11, 0.08, 0.11, 0.13, 0.10, 0.18, 0.17, 0.43, 0.45],
    },
];

/// The scoring choices, which `--table-only` may change without new records.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScoringChoice {
    /// The tie rule.
    pub tie: Tie,
    /// The readout the headline table uses.
    pub headline_readout: Readout,
}

/// The protocol as the summary states it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryProtocol {
    /// What made the records.
    #[serde(flatten)]
    pub protocol: Protocol,
    /// How they were scored.
    #[serde(flatten)]
    pub scoring: ScoringChoice,
    /// The protocol's hash.
    pub hash: String,
}

/// What the paper reports, for comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperNumbers {
    /// Per type: human, lsmdp, ip, lstm.
    pub table1: BTreeMap<String, BTreeMap<String, f64>>,
    /// Per type and goal: human and lsmdp (the site's columns).
    pub per_goal: BTreeMap<String, BTreeMap<String, BTreeMap<String, f64>>>,
}

impl PaperNumbers {
    /// The paper's numbers by name.
    pub fn new() -> PaperNumbers {
        let cols = ["human", "lsmdp", "ip", "lstm"];
        let table1 = TYPES
            .iter()
            .zip(PAPER_TABLE1)
            .map(|(k, row)| {
                let row = cols.iter().zip(row).map(|(c, v)| (c.to_string(), v)).collect();
                (k.name().to_string(), row)
            })
            .collect();
        let per_goal = TYPES
            .iter()
            .zip(PAPER_PER_GOAL)
            .map(|(k, [human, lsmdp])| {
                let by_goal = |v: [f64; 3]| -> BTreeMap<String, f64> {
                    world::Goal::ALL
                        .iter()
                        .zip(v)
                        .map(|(g, x)| (g.name().to_string(), x))
                        .collect()
                };
                let m = BTreeMap::from([
                    ("human".to_string(), by_goal(human)),
                    ("lsmdp".to_string(), by_goal(lsmdp)),
                ]);
                (k.name().to_string(), m)
            })
            .collect();
        PaperNumbers { table1, per_goal }
    }
}

impl Default for PaperNumbers {
    fn default() -> PaperNumbers {
        PaperNumbers::new()
    }
}

/// Totals of what the records cost.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CostTotals {
    /// Records.
    pub records: usize,
    /// Solve requests.
    pub solves: usize,
    /// Of those, cache hits.
    pub cache_hits: usize,
    /// Seconds: each episode's time, once per model that watched it.
    pub wall_s: f64,
}

/// The whole summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// [`SUMMARY_SCHEMA`].
    pub schema: String,
    /// What was run and how it is scored.
    pub protocol: SummaryProtocol,
    /// Every (model, readout, type, goal) cell.
    pub cells: Vec<Cell>,
    /// Per (model, readout, type).
    pub table: Vec<TypeRow>,
    /// Per (video level, target, model, readout, type).
    pub breakdown: Vec<BreakdownRow>,
    /// Per target level present, the types a model-based observer cannot tell apart.
    pub identical_classes: BTreeMap<String, Vec<Vec<String>>>,
    /// The none slots.
    pub none_slots: Vec<NoneSlots>,
    /// Records per model, against those the protocol asks for.
    pub coverage: BTreeMap<String, [usize; 2]>,
    /// The paper's numbers.
    pub paper: PaperNumbers,
    /// The paper's claims, checked against these records at the headline readout.
    #[serde(default)]
    pub claims: Vec<Claim>,
    /// The episodes' lengths and end reasons per video level, beside the
    /// paper's video lengths.
    #[serde(default)]
    pub episodes: Vec<EpisodeLengths>,
    /// What it cost.
    pub cost: CostTotals,
}

/// The paper's video lengths in ticks (T = states − 1; RECOGNITION.md §2,
/// read off the site's videos) per video level 0..3: min, median, mean, max.
pub const PAPER_VIDEO_TICKS: [[f64; 4]; 4] = [
    [12.0, 15.0, 15.4, 21.0],
    [9.0, 28.5, 31.8, 94.0],
    [12.0, 30.0, 31.4, 65.0],
    [22.0, 36.0, 37.5, 81.0],
];

/// How long the episodes of one video level ran, and why they ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeLengths {
    /// The video level.
    pub video_level: u8,
    /// Episodes.
    pub n: usize,
    /// Ticks: min, median, mean, max.
    pub ticks: [f64; 4],
    /// Episodes per end reason (`goals_done`, `settled`, `max_ticks`).
    pub ends: BTreeMap<String, usize>,
    /// The paper's videos of this level, the same four figures.
    pub paper_ticks: Option<[f64; 4]>,
}

/// Lengths and end reasons of the distinct episodes behind `records`.
fn episode_lengths(records: &[Record]) -> Vec<EpisodeLengths> {
    let mut by_level: BTreeMap<u8, BTreeMap<&str, (u32, world::EndReason)>> = BTreeMap::new();
    for r in records {
        by_level
            .entry(r.video_level)
            .or_default()
            .insert(&r.episode.id, (r.episode.steps, r.episode.end));
    }
    by_level
        .into_iter()
        .map(|(video_level, episodes)| {
            let mut ticks: Vec<f64> = episodes.values().map(|(t, _)| f64::from(*t)).collect();
            ticks.sort_by(f64::total_cmp);
            let n = ticks.len();
            let median = if n % 2 == 1 {
                ticks[n / 2]
            } else {
                (ticks[n / 2 - 1] + ticks[n / 2]) / 2.0
            };
            let mut ends = BTreeMap::new();
            for (_, end) in episodes.values() {
                *ends.entry(end.name().to_string()).or_default() += 1;
            }
            EpisodeLengths {
                video_level,
                n,
                ticks: [ticks[0], median, ticks.iter().sum::<f64>() / n as f64, ticks[n - 1]],
                ends,
                paper_ticks: PAPER_VIDEO_TICKS.get(usize::from(video_level)).copied(),
            }
        })
        .collect()
}

/// One of the paper's claims about Table 1, and whether ours bears it out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Claim {
    /// A short name.
    pub id: String,
    /// The claim, in words.
    pub claim: String,
    /// Whether it held; `None` when the records cannot say (a model or type missing).
    pub held: Option<bool>,
    /// Our figures behind the verdict.
    pub ours: String,
}

/// The macro accuracy of `model` on type `k` at `readout`, if it has a scored slot.
fn of_type(table: &[TypeRow], model: Model, readout: Readout, k: usize) -> Option<f64> {
    table
        .iter()
        .find(|r| r.model == model && r.readout == readout && r.kind == TYPES[k].name() && r.n > 0)
        .map(|r| r.macro_acc)
}

/// The per-type macro accuracies of `model` at `readout`, in [`TYPES`]
/// order, if every type has a scored slot.
fn per_type(table: &[TypeRow], model: Model, readout: Readout) -> Option<[f64; 5]> {
    let mut out = [0.0; 5];
    for (k, v) in out.iter_mut().enumerate() {
        *v = of_type(table, model, readout, k)?;
    }
    Some(out)
}

/// Pearson's correlation of two equally long series (`None` if one is flat).
pub fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let (va, vb): (f64, f64) = (
        a.iter().map(|x| (x - ma).powi(2)).sum(),
        b.iter().map(|y| (y - mb).powi(2)).sum(),
    );
    (va > 0.0 && vb > 0.0).then(|| cov / (va * vb).sqrt())
}

/// The paper's claims about Table 1 against `table` at `readout`: LSMDP's
/// mean above IP's; LSMDP at least 0.1 above IP on competition, coercion
/// and exchange; the LSTM lowest; and which model's per-type accuracies
/// follow the human column (Pearson's r, beside the paper's own).
pub fn claims(table: &[TypeRow], readout: Readout) -> Vec<Claim> {
    let models = [Model::Lsmdp, Model::Ip, Model::Lstm].map(|m| per_type(table, m, readout));
    let mean = |v: &[f64; 5]| v.iter().sum::<f64>() / 5.0;
    let human: Vec<f64> = PAPER_TABLE1.iter().map(|row| row[0]).collect();
    let mut out = Vec::new();
    let (lsmdp, ip, lstm) = (models[0], models[1], models[2]);
    let pair = |k: usize| of_type(table, Model::Lsmdp, readout, k).zip(of_type(table, Model::Ip, readout, k));
    out.push(Claim {
        id: "lsmdp_mean_above_ip".into(),
        claim: "LSMDP's mean accuracy is above IP's (paper: 0.719 vs 0.532)".into(),
        held: lsmdp.zip(ip).map(|(l, i)| mean(&l) > mean(&i)),
        ours: match lsmdp.zip(ip) {
            Some((l, i)) => format!("LSMDP {:.3}, IP {:.3}", mean(&l), mean(&i)),
            None => "LSMDP or IP lacks a type".into(),
        },
    });
    for (k, kind) in TYPES.iter().enumerate().filter(|(k, _)| *k >= 2) {
        let paper = PAPER_TABLE1[k];
        out.push(Claim {
            id: format!("lsmdp_ip_gap_{}", kind.name()),
            claim: format!(
                "on {}, LSMDP is at least 0.1 above IP (paper: {:.3} vs {:.3})",
                kind.name(),
                paper[1],
                paper[2]
            ),
            held: pair(k).map(|(l, i)| l >= i + 0.1),
            ours: match pair(k) {
                Some((l, i)) => format!("LSMDP {l:.3}, IP {i:.3}"),
                None => format!("LSMDP or IP has no {} slot", kind.name()),
            },
        });
    }
    out.push(Claim {
        id: "lstm_lowest".into(),
        claim: "the LSTM's mean is the lowest of the three (paper: 0.302)".into(),
        held: match (lsmdp, ip, lstm) {
            (Some(l), Some(i), Some(c)) => Some(mean(&c) < mean(&l).min(mean(&i))),
            _ => None,
        },
        ours: match lstm {
            Some(c) => format!("LSTM {:.3}", mean(&c)),
            None => "no LSTM row for every type".into(),
        },
    });
    let r = models.map(|m| m.and_then(|v| pearson(&v, &human)));
    let paper_r = [1, 2, 3].map(|c| pearson(&PAPER_TABLE1.map(|row| row[c]), &human));
    let show = |x: Option<f64>| x.map_or("–".to_string(), |x| format!("{x:.2}"));
    out.push(Claim {
        id: "human_correlation".into(),
        claim: format!(
            "LSMDP's per-type accuracies follow the human column more closely than IP's and the LSTM's \
             (Pearson r, paper: LSMDP {}, IP {}, LSTM {})",
            show(paper_r[0]),
            show(paper_r[1]),
            show(paper_r[2])
        ),
        held: match r {
            [Some(l), i, c] => Some(i.is_none_or(|i| l > i) && c.is_none_or(|c| l > c)),
            _ => None,
        },
        ours: format!("LSMDP {}, IP {}, LSTM {}", show(r[0]), show(r[1]), show(r[2])),
    });
    out
}

/// Why records cannot be summarized: one that does not match the
/// scenario file the summary reads their truth against.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SummaryError {
    /// A record of a scenario the file does not have.
    #[error("a record of scenario {scenario}, which the scenario file lacks")]
    UnknownScenario {
        /// The record's scenario id.
        scenario: u32,
    },
    /// A record whose truth is not its scenario's.
    #[error(
        "the record of scenario {scenario} ({}, {}) holds a truth the scenario file does not give",
        .target.name(),
        .model.name()
    )]
    Truth {
        /// The record's scenario id.
        scenario: u32,
        /// Its target.
        target: Robot,
        /// Its model.
        model: Model,
    },
}

/// Checks every record's truth against its scenario.
pub fn check_truth(records: &[Record], scenarios: &[Numbered]) -> Result<(), SummaryError> {
    for r in records {
        let scenario = scenarios
            .iter()
            .find(|s| s.id == r.scenario)
            .ok_or(SummaryError::UnknownScenario { scenario: r.scenario })?;
        if r.truth != Truth::of(&scenario.scenario, r.target) {
            return Err(SummaryError::Truth {
                scenario: r.scenario,
                target: r.target,
                model: r.model,
            });
        }
    }
    Ok(())
}

/// The summary of `records` under `protocol` and `scoring`.
pub fn summarize(records: &[Record], protocol: &Protocol, scoring: &ScoringChoice) -> Summary {
    let scored: Vec<Scored> = records
        .iter()
        .flat_map(|r| score::scored_slots(r, scoring.tie))
        .collect();
    let mut levels: Vec<u8> = records.iter().map(|r| r.levels.of(r.target)).collect();
    levels.sort();
    levels.dedup();
    let identical_classes = levels
        .iter()
        .map(|&l| {
            let classes = score::identical_classes(l)
                .into_iter()
                .map(|c| c.iter().map(|k| k.name().to_string()).collect())
                .collect();
            (l.to_string(), classes)
        })
        .collect();
    let wanted = protocol.scenario_ids.len() * protocol.video_levels.len() * protocol.targets.len();
    let coverage = protocol
        .models
        .iter()
        .map(|m| {
            let have = records.iter().filter(|r| r.model == *m).count();
            (m.name().to_string(), [have, wanted])
        })
        .collect();
    // Every record of an episode carries the episode's time: count it once per (episode, model).
    let mut cost = CostTotals::default();
    let mut walls: BTreeMap<(String, Model), f64> = BTreeMap::new();
    for r in records {
        if let Some(c) = r.cost {
            cost.records += 1;
            cost.solves += c.solves;
            cost.cache_hits += c.cache_hits;
            let w = walls.entry((r.episode.id.clone(), r.model)).or_default();
            *w = w.max(c.wall_s);
        }
    }
    cost.wall_s = walls.values().sum();
    let table = score::type_rows(scored.iter());
    Summary {
        schema: SUMMARY_SCHEMA.to_string(),
        protocol: SummaryProtocol {
            protocol: protocol.clone(),
            scoring: scoring.clone(),
            hash: protocol.hash(),
        },
        cells: score::cells(&scored),
        claims: claims(&table, scoring.headline_readout),
        episodes: episode_lengths(records),
        table,
        breakdown: score::breakdown(&scored),
        identical_classes,
        none_slots: score::none_slots(records),
        coverage,
        paper: PaperNumbers::new(),
        cost,
    }
}

/// Whether two summaries agree: equal but for numbers within `tolerance`.
pub fn agree(a: &serde_json::Value, b: &serde_json::Value, tolerance: f64) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => (x - y).abs() <= tolerance,
            _ => x == y,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| agree(x, y, tolerance))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| agree(v, w, tolerance)))
        }
        _ => a == b,
    }
}

/// The headline row of `model` for type `kind` in `summary`.
pub fn headline<'a>(summary: &'a Summary, model: Model, readout: Readout, kind: &str) -> Option<&'a TypeRow> {
    summary
        .table
        .iter()
        .find(|r| r.model == model && r.readout == readout && r.kind == kind)
}
