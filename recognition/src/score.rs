//! Scoring (RECOGNITION.md §3): credits of one reading, cells of
//! (model, readout, type, goal) with Wilson intervals, the per-type table
//! (macro over goal cells, pooled, soft), the (video level, target)
//! breakdown, the none slots, and the hypotheses a level cannot tell apart.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use solver::{Reward, TermInputs, interaction_term};
use world::{Goal, InteractionKind};

use crate::protocol::{Model, Readout, TYPES, Tie, type_index};
use crate::record::Record;

/// Values within this of the top count as tied.
pub const TIE_EPSILON: f64 = 1e-9;

/// z of a two-sided 95 % interval.
pub const WILSON_Z: f64 = 1.959964;

/// The top set `A = {ξ : q(ξ) ≥ max q − 1e-9}`.
pub fn top_set(q: &[f64; 5]) -> Vec<usize> {
    let top = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (0..5).filter(|&i| q[i] >= top - TIE_EPSILON).collect()
}

/// The credit of reading `q` for the true type `truth` (an index in [`TYPES`]).
pub fn credit(q: &[f64; 5], truth: usize, tie: Tie) -> f64 {
    let a = top_set(q);
    match tie {
        Tie::Shared => {
            if a.contains(&truth) {
                1.0 / a.len() as f64
            } else {
                0.0
            }
        }
        Tie::Lowest => f64::from(u8::from(a[0] == truth)),
    }
}

/// How a reading's credit is shared out over predicted types (for confusion
/// matrices): `1/|A|` to each type of the top set.
pub fn prediction(q: &[f64; 5], tie: Tie) -> [f64; 5] {
    let a = top_set(q);
    let mut p = [0.0; 5];
    match tie {
        Tie::Shared => a.iter().for_each(|&i| p[i] = 1.0 / a.len() as f64),
        Tie::Lowest => p[a[0]] = 1.0,
    }
    p
}

/// The Wilson score interval of `successes` (may be fractional) out of `n`.
pub fn wilson(successes: f64, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let n = n as f64;
    let p = successes / n;
    let z2 = WILSON_Z * WILSON_Z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = WILSON_Z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / (1.0 + z2 / n);
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// One scored slot of a record at one readout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scored {
    /// The model.
    pub model: Model,
    /// The readout.
    pub readout: Readout,
    /// The video level.
    pub video_level: u8,
    /// The target.
    pub target: crate::protocol::Robot,
    /// The true type's index.
    pub truth: usize,
    /// The grounding goal.
    pub goal: Goal,
    /// Its credit under the tie rule.
    pub credit: f64,
    /// `q(ξ*)`.
    pub soft: f64,
    /// The credit shared out over predicted types.
    pub predicted: [f64; 5],
}

/// Every scored slot of `record` at every readout. A slot is scored when
/// its type is not none and the target's level is at least 1.
pub fn scored_slots(record: &Record, tie: Tie) -> Vec<Scored> {
    let mut out = Vec::new();
    if record.levels.of(record.target) == 0 {
        return out;
    }
    for slot in &record.truth.slots {
        let Some(truth) = type_index(slot.kind) else { continue };
        let rows: Vec<[f64; 5]> = record
            .readouts
            .ticks()
            .iter()
            .map(|&t| {
                *record
                    .series
                    .row(slot.on.name(), t)
                    .expect("checked records have every tick")
            })
            .collect();
        // (credit, soft, predicted) at p25, p50, p75 and final; reveal is their mean.
        let mut per: Vec<(f64, f64, [f64; 5])> = rows
            .iter()
            .map(|q| (credit(q, truth, tie), q[truth], prediction(q, tie)))
            .collect();
        per.push(per.iter().fold((0.0, 0.0, [0.0; 5]), |(c, s, p), x| {
            (
                c + x.0 / 4.0,
                s + x.1 / 4.0,
                std::array::from_fn(|i| p[i] + x.2[i] / 4.0),
            )
        }));
        let readouts = [
            Readout::P25,
            Readout::P50,
            Readout::P75,
            Readout::Final,
            Readout::Reveal,
        ];
        for (readout, (credit, soft, predicted)) in readouts.into_iter().zip(per) {
            out.push(Scored {
                model: record.model,
                readout,
                video_level: record.video_level,
                target: record.target,
                truth,
                goal: slot.on,
                credit,
                soft,
                predicted,
            });
        }
    }
    out
}

/// A cell: one model, readout, type and goal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The model.
    pub model: Model,
    /// The readout.
    pub readout: Readout,
    /// The true type.
    #[serde(rename = "type")]
    pub kind: String,
    /// The grounding goal.
    pub goal: String,
    /// Scored slots.
    pub n: usize,
    /// Mean credit.
    pub acc: f64,
    /// Mean `q(ξ*)`.
    pub soft: f64,
    /// Wilson 95 % interval of `acc` (indicative: slots of one episode are dependent).
    pub wilson95: [f64; 2],
}

/// A row of the per-type table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TypeRow {
    /// The model.
    pub model: Model,
    /// The readout.
    pub readout: Readout,
    /// The type.
    #[serde(rename = "type")]
    pub kind: String,
    /// Scored slots.
    pub n: usize,
    /// Mean of the goal cells' accuracies, over cells with n ≥ 1 (the headline).
    #[serde(rename = "macro")]
    pub macro_acc: f64,
    /// Credit over all slots.
    pub pooled: f64,
    /// Mean of the goal cells' soft accuracies.
    pub soft_macro: f64,
}

/// A row of the (video level, target) breakdown.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BreakdownRow {
    /// The video level.
    pub video_level: u8,
    /// The target.
    pub target: crate::protocol::Robot,
    /// The per-type fields.
    #[serde(flatten)]
    pub row: TypeRow,
}

#[derive(Default)]
struct Sums {
    n: usize,
    credit: f64,
    soft: f64,
}

fn cells_of<'a>(scored: impl Iterator<Item = &'a Scored>) -> BTreeMap<(Model, Readout, usize, Goal), Sums> {
    let mut cells: BTreeMap<(Model, Readout, usize, Goal), Sums> = BTreeMap::new();
    for s in scored {
        let c = cells.entry((s.model, s.readout, s.truth, s.goal)).or_default();
        c.n += 1;
        c.credit += s.credit;
        c.soft += s.soft;
    }
    cells
}

/// The cells of `scored`, sorted by model, readout, type and goal names.
pub fn cells(scored: &[Scored]) -> Vec<Cell> {
    let mut out: Vec<Cell> = cells_of(scored.iter())
        .into_iter()
        .map(|((model, readout, t, goal), s)| Cell {
            model,
            readout,
            kind: TYPES[t].name().to_string(),
            goal: goal.name().to_string(),
            n: s.n,
            acc: s.credit / s.n as f64,
            soft: s.soft / s.n as f64,
            wilson95: wilson(s.credit, s.n),
        })
        .collect();
    out.sort_by(|a, b| {
        (a.model.name(), a.readout.name(), &a.kind, &a.goal).cmp(&(b.model.name(), b.readout.name(), &b.kind, &b.goal))
    });
    out
}

/// The per-type rows of `scored`, sorted by model, readout and type names.
pub fn type_rows<'a>(scored: impl Iterator<Item = &'a Scored> + Clone) -> Vec<TypeRow> {
    let cells = cells_of(scored);
    let mut rows: BTreeMap<(Model, Readout, usize), Vec<&Sums>> = BTreeMap::new();
    for ((model, readout, t, _), s) in &cells {
        rows.entry((*model, *readout, *t)).or_default().push(s);
    }
    let mut out: Vec<TypeRow> = rows
        .into_iter()
        .map(|((model, readout, t), goal_cells)| {
            let k = goal_cells.len() as f64;
            let n: usize = goal_cells.iter().map(|s| s.n).sum();
            TypeRow {
                model,
                readout,
                kind: TYPES[t].name().to_string(),
                n,
                macro_acc: goal_cells.iter().map(|s| s.credit / s.n as f64).sum::<f64>() / k,
                pooled: goal_cells.iter().map(|s| s.credit).sum::<f64>() / n as f64,
                soft_macro: goal_cells.iter().map(|s| s.soft / s.n as f64).sum::<f64>() / k,
            }
        })
        .collect();
    out.sort_by(|a, b| (a.model.name(), a.readout.name(), &a.kind).cmp(&(b.model.name(), b.readout.name(), &b.kind)));
    out
}

/// The breakdown by (video level, target).
pub fn breakdown(scored: &[Scored]) -> Vec<BreakdownRow> {
    let mut groups: Vec<(u8, crate::protocol::Robot)> = scored.iter().map(|s| (s.video_level, s.target)).collect();
    groups.sort();
    groups.dedup();
    let mut out: Vec<BreakdownRow> = groups
        .into_iter()
        .flat_map(|(video_level, target)| {
            type_rows(
                scored
                    .iter()
                    .filter(move |s| s.video_level == video_level && s.target == target),
            )
            .into_iter()
            .map(move |row| BreakdownRow {
                video_level,
                target,
                row,
            })
        })
        .collect();
    out.sort_by(|a, b| {
        (
            a.video_level,
            a.target.name(),
            a.row.model.name(),
            a.row.readout.name(),
            &a.row.kind,
        )
            .cmp(&(
                b.video_level,
                b.target.name(),
                b.row.model.name(),
                b.row.readout.name(),
                &b.row.kind,
            ))
    });
    out
}

/// A confusion matrix: rows the true type, columns the predicted share.
pub fn confusion(scored: &[Scored], model: Model, readout: Readout) -> [[f64; 5]; 5] {
    let mut m = [[0.0; 5]; 5];
    for s in scored.iter().filter(|s| s.model == model && s.readout == readout) {
        for (j, p) in s.predicted.iter().enumerate() {
            m[s.truth][j] += p;
        }
    }
    m
}

/// Interaction types (none included) whose social terms are equal at a
/// target level, in every context, so their hypotheses have the same reward
/// and the same solve: a model-based observer cannot tell them apart.
/// Classes of two or more, in canonical order.
pub fn identical_classes(level: u8) -> Vec<Vec<InteractionKind>> {
    // Contexts: random-looking rewards for r̃_j, S_j and r_i, shared or not.
    let reward = |seed: f64| Reward {
        coeffs: std::array::from_fn(|i| ((i as f64 + 1.0) * seed).sin()),
    };
    let contexts: Vec<TermInputs> = (0..4)
        .flat_map(|k| {
            [false, true].map(|shares_goal| TermInputs {
                other_grounded: reward(1.3 + k as f64),
                other_social: reward(2.7 + k as f64),
                own_physical: reward(0.9 + k as f64),
                shares_goal,
            })
        })
        .collect();
    let kinds: Vec<InteractionKind> = TYPES.into_iter().chain([InteractionKind::None]).collect();
    let signature = |mine: InteractionKind| -> Vec<Reward> {
        contexts
            .iter()
            .flat_map(|t| InteractionKind::ALL.map(|theirs| interaction_term(level, mine, theirs, t)))
            .collect()
    };
    let mut classes: Vec<Vec<InteractionKind>> = Vec::new();
    for &k in &kinds {
        match classes.iter_mut().find(|c| signature(c[0]) == signature(k)) {
            Some(c) => c.push(k),
            None => classes.push(vec![k]),
        }
    }
    classes.retain(|c| c.len() > 1);
    classes
}

/// The none slots of one model: how peaked its answer is where there is nothing to find.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoneSlots {
    /// The model.
    pub model: Model,
    /// None slots of targets at level ≥ 1.
    pub n: usize,
    /// Mean over them of `max_ξ q(ξ)` at the final tick (0.2 is flat).
    pub mean_max_final: f64,
}

/// The none-slot statistic per model.
pub fn none_slots(records: &[Record]) -> Vec<NoneSlots> {
    let mut sums: BTreeMap<Model, (usize, f64)> = BTreeMap::new();
    for r in records.iter().filter(|r| r.levels.of(r.target) >= 1) {
        for slot in r.truth.slots.iter().filter(|s| s.kind == InteractionKind::None) {
            let q = r
                .series
                .row(slot.on.name(), r.readouts.last)
                .expect("checked records have every tick");
            let e = sums.entry(r.model).or_default();
            e.0 += 1;
            e.1 += q.iter().copied().fold(0.0, f64::max);
        }
    }
    sums.into_iter()
        .map(|(model, (n, total))| NoneSlots {
            model,
            n,
            mean_max_final: total / n as f64,
        })
        .collect()
}
