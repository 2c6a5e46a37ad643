//! `table1.md` and `table1.csv`: our numbers beside the paper's.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::protocol::{Model, Readout, TYPES};
use crate::summary::{PAPER_PER_GOAL, PAPER_TABLE1, Summary, headline};

/// The project's choices where the paper is silent (RECOGNITION.md's [ours]).
const OURS: [&str; 9] = [
    "observer: a non-acting robot one level above the target in the other seat (matched); for Red it is Yellow's own recorded belief",
    "readouts: t_k = max(1, round_half_up(k·T/4)); the headline `reveal` is a slot's mean credit over the four",
    "ties: a top set within 1e-9 shares its credit (a uniform posterior scores 0.200)",
    "episodes follow the project's end rule: when every goal of both robots was achieved once, when the state has not changed for --settle-ticks (5) ticks, else at --max-steps",
    "video levels: Yellow at L, Red at max(0, L−1); level-0 targets and none slots are not scored",
    "per type: the mean of its goal cells with n ≥ 1 (macro); pooled and soft are in summary.json",
    "IP: 18 flat hypotheses (goal pair × type), level-1 column rewards, ungrounded output",
    "LSTM: 23 features per tick, LSTM→linear, trained on random scenarios that are none of the test ones; ungrounded",
    "Human and paper columns are constants from the paper and its site, not rerun",
];

fn f3(x: f64) -> String {
    format!("{x:.3}")
}

fn ours(summary: &Summary, model: Model, readout: Readout, kind: &str) -> (String, usize) {
    match headline(summary, model, readout, kind) {
        Some(r) => (f3(r.macro_acc), r.n),
        None => ("–".into(), 0),
    }
}

fn mean_of(summary: &Summary, model: Model, readout: Readout) -> String {
    let v: Vec<f64> = TYPES
        .iter()
        .filter_map(|k| headline(summary, model, readout, k.name()).map(|r| r.macro_acc))
        .collect();
    if v.len() == TYPES.len() {
        f3(v.iter().sum::<f64>() / v.len() as f64)
    } else {
        "–".into()
    }
}

/// The main table at `readout`, per type.
fn main_table(summary: &Summary, readout: Readout, md: &mut String) {
    let models: Vec<Model> = Model::ALL
        .into_iter()
        .filter(|m| summary.protocol.protocol.models.contains(m))
        .collect();
    let mut head = "| interaction | Human (paper) |".to_string();
    let mut rule = "|---|---|".to_string();
    for m in &models {
        let _ = write!(head, " {} ours | {} paper | n |", m.heading(), m.heading());
        rule.push_str("---|---|---|");
    }
    let _ = writeln!(md, "{head}\n{rule}");
    let column = |m: Model| Model::ALL.iter().position(|x| *x == m).expect("a model") + 1;
    for (t, kind) in TYPES.iter().enumerate() {
        let _ = write!(md, "| {} | {} |", kind.name(), f3(PAPER_TABLE1[t][0]));
        for &m in &models {
            let (v, n) = ours(summary, m, readout, kind.name());
            let _ = write!(md, " {v} | {} | {n} |", f3(PAPER_TABLE1[t][column(m)]));
        }
        md.push('\n');
    }
    let paper_mean = |c: usize| f3(PAPER_TABLE1.iter().map(|r| r[c]).sum::<f64>() / 5.0);
    let _ = write!(md, "| mean | {} |", paper_mean(0));
    for &m in &models {
        let _ = write!(md, " {} | {} | |", mean_of(summary, m, readout), paper_mean(column(m)));
    }
    md.push_str("\n\n");
}

/// Per type and goal: Human (paper), LSMDP ours with n and Wilson, LSMDP paper.
fn per_goal_table(summary: &Summary, readout: Readout, md: &mut String) {
    let _ = writeln!(
        md,
        "| interaction | goal | Human (paper) | LSMDP ours | n | Wilson 95% | LSMDP paper |\n|---|---|---|---|---|---|---|"
    );
    for (t, kind) in TYPES.iter().enumerate() {
        for (g, goal) in world::Goal::ALL.iter().enumerate() {
            let cell = summary.cells.iter().find(|c| {
                c.model == Model::Lsmdp && c.readout == readout && c.kind == kind.name() && c.goal == goal.name()
            });
            let (v, n, w) = match cell {
                Some(c) => (
                    f3(c.acc),
                    c.n.to_string(),
                    format!("{}–{}", f3(c.wilson95[0]), f3(c.wilson95[1])),
                ),
                None => ("–".into(), "0".into(), "–".into()),
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {v} | {n} | {w} | {} |",
                kind.name(),
                goal.name(),
                f3(PAPER_PER_GOAL[t][0][g]),
                f3(PAPER_PER_GOAL[t][1][g])
            );
        }
    }
    md.push('\n');
}

/// Why the tables could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A table's file cannot be written.
    #[error("{}: cannot write: {error}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
}

/// Renders `table1.md` and `table1.csv` into `dir`.
pub fn write(summary: &Summary, dir: &Path) -> Result<(), ReportError> {
    let headline_readout = summary.protocol.scoring.headline_readout;
    let mut md = String::new();
    heading(summary, &mut md);
    main_table(summary, headline_readout, &mut md);
    let _ = writeln!(
        md,
        "## Per grounding goal (LSMDP, readout `{}`)\n",
        headline_readout.name()
    );
    per_goal_table(summary, headline_readout, &mut md);
    if headline_readout != Readout::Final {
        let _ = writeln!(md, "## At the final tick\n");
        main_table(summary, Readout::Final, &mut md);
        per_goal_table(summary, Readout::Final, &mut md);
    }
    breakdown_table(summary, headline_readout, &mut md);
    claims_and_episodes(summary, headline_readout, &mut md);
    notes(summary, &mut md);
    let path = dir.join("table1.md");
    std::fs::write(&path, md).map_err(|error| ReportError::Write { path, error })?;
    write_csv(summary, dir)
}

/// The title, what was run, and the records' coverage.
fn heading(summary: &Summary, md: &mut String) {
    let p = &summary.protocol;
    let headline_readout = p.scoring.headline_readout;
    let _ = writeln!(md, "# Recognition accuracy (Table 1), ours beside the paper's\n");
    let _ = writeln!(
        md,
        "Readout `{}`, ties `{}`, chance 0.200. Layout {}; video levels {:?}; targets {}; observer {}; \
         IP variant {}; {} scenarios; protocol {}.\n",
        headline_readout.name(),
        serde_json::to_value(p.scoring.tie)
            .expect("a tie rule")
            .as_str()
            .unwrap_or("?"),
        p.protocol.layout,
        p.protocol.video_levels,
        p.protocol
            .targets
            .iter()
            .map(|t| t.name())
            .collect::<Vec<_>>()
            .join(", "),
        p.protocol.observer,
        serde_json::to_value(p.protocol.ip_variant)
            .expect("a variant")
            .as_str()
            .unwrap_or("?"),
        p.protocol.scenario_ids.len(),
        &p.hash[..12]
    );
    let coverage: Vec<String> = summary
        .coverage
        .iter()
        .map(|(m, [have, want])| format!("{m} {have}/{want}"))
        .collect();
    let _ = writeln!(md, "Records: {}.\n", coverage.join(", "));
}

/// Macro accuracy by video level, target and model, at `headline_readout`.
fn breakdown_table(summary: &Summary, headline_readout: Readout, md: &mut String) {
    let _ = writeln!(
        md,
        "## By video level and target (readout `{}`, macro)\n",
        headline_readout.name()
    );
    let _ = writeln!(
        md,
        "| video level | target | model | {} |",
        TYPES.map(|k| k.name()).join(" | ")
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    let mut groups: Vec<(u8, String, Model)> = summary
        .breakdown
        .iter()
        .filter(|b| b.row.readout == headline_readout)
        .map(|b| (b.video_level, b.target.name().to_string(), b.row.model))
        .collect();
    groups.dedup();
    for (level, target, model) in groups {
        let cells: Vec<String> = TYPES
            .iter()
            .map(|k| {
                summary
                    .breakdown
                    .iter()
                    .find(|b| {
                        b.video_level == level
                            && b.target.name() == target
                            && b.row.model == model
                            && b.row.readout == headline_readout
                            && b.row.kind == k.name()
                    })
                    .map_or("–".to_string(), |b| {
                        format!("{} (n {})", f3(b.row.macro_acc), b.row.n)
                    })
            })
            .collect();
        let _ = writeln!(md, "| {level} | {target} | {} | {} |", model.name(), cells.join(" | "));
    }
}

/// The paper's claims judged, and the episodes' lengths beside its videos'.
fn claims_and_episodes(summary: &Summary, headline_readout: Readout, md: &mut String) {
    let _ = writeln!(md, "\n## The paper's claims (readout `{}`)\n", headline_readout.name());
    for c in &summary.claims {
        let verdict = match c.held {
            Some(true) => "held",
            Some(false) => "not held",
            None => "cannot say",
        };
        let _ = writeln!(md, "- **{verdict}**: {} — ours: {}", c.claim, c.ours);
    }
    let _ = writeln!(
        md,
        "\n## Episode lengths (ticks: min / median / mean / max)\n\n\
         | video level | episodes | ours | paper's videos | goals_done | settled | max_ticks |\n\
         |---|---|---|---|---|---|---|"
    );
    let four = |v: &[f64; 4]| format!("{:.0} / {:.1} / {:.1} / {:.0}", v[0], v[1], v[2], v[3]);
    for e in &summary.episodes {
        let count = |k: &str| e.ends.get(k).copied().unwrap_or(0);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            e.video_level,
            e.n,
            four(&e.ticks),
            e.paper_ticks.as_ref().map_or("–".to_string(), four),
            count("goals_done"),
            count("settled"),
            count("max_ticks")
        );
    }
}

/// What an observer cannot tell apart, the none slots, and the project's choices.
fn notes(summary: &Summary, md: &mut String) {
    let _ = writeln!(md, "\n## What a model-based observer cannot tell apart\n");
    for (level, classes) in &summary.identical_classes {
        let text: Vec<String> = classes.iter().map(|c| c.join(" = ")).collect();
        let text = if text.is_empty() {
            "none".to_string()
        } else {
            text.join("; ")
        };
        let _ = writeln!(
            md,
            "- target level {level}: {text} (equal rewards, equal policies: tied all episode)"
        );
    }
    let _ = writeln!(md, "\n## None slots (nothing to find; 0.200 is flat)\n");
    if summary.none_slots.is_empty() {
        let _ = writeln!(md, "- no none slot of a target at level 1 or more in these records");
    }
    for s in &summary.none_slots {
        let _ = writeln!(
            md,
            "- {}: mean max q at the final tick {} over {} slots",
            s.model.name(),
            f3(s.mean_max_final),
            s.n
        );
    }
    let _ = writeln!(md, "\n## The project's choices ([ours] in RECOGNITION.md)\n");
    for line in OURS {
        let _ = writeln!(md, "- {line}");
    }
}

/// `table1.csv`: every row of the table, with the paper's figure.
fn write_csv(summary: &Summary, dir: &Path) -> Result<(), ReportError> {
    let mut csv = String::from("model,readout,type,n,macro,pooled,soft_macro,paper\n");
    for r in &summary.table {
        let t = TYPES.iter().position(|k| k.name() == r.kind).expect("a type");
        let c = Model::ALL.iter().position(|m| *m == r.model).expect("a model") + 1;
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.6},{:.6},{:.6},{}",
            r.model.name(),
            r.readout.name(),
            r.kind,
            r.n,
            r.macro_acc,
            r.pooled,
            r.soft_macro,
            PAPER_TABLE1[t][c]
        );
    }
    let path = dir.join("table1.csv");
    std::fs::write(&path, csv).map_err(|error| ReportError::Write { path, error })
}
