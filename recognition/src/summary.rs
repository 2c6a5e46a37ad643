//! `summary.json`, schema `lsmdp-recognition-summary/1`: everything the
//! tables say, computed from the records alone (so `--table-only` and a
//! check can recompute it), beside the paper's numbers.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::protocol::{Model, Protocol, Readout, TYPES, Tie};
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
    /// What it cost.
    pub cost: CostTotals,
}

/// Checks every record's truth against its scenario.
pub fn check_truth(records: &[Record], scenarios: &[Numbered]) -> Result<(), String> {
    for r in records {
        let scenario = scenarios
            .iter()
            .find(|s| s.id == r.scenario)
            .ok_or_else(|| format!("a record of scenario {}, which the scenario file lacks", r.scenario))?;
        if r.truth != Truth::of(&scenario.scenario, r.target) {
            return Err(format!(
                "the record of scenario {} ({}, {}) holds a truth the scenario file does not give",
                r.scenario,
                r.target.name(),
                r.model.name()
            ));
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
    Summary {
        schema: SUMMARY_SCHEMA.to_string(),
        protocol: SummaryProtocol {
            protocol: protocol.clone(),
            scoring: scoring.clone(),
            hash: protocol.hash(),
        },
        cells: score::cells(&scored),
        table: score::type_rows(scored.iter()),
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
