//! Scoring exactly as RECOGNITION.md §3 says: the tie rules, the readout
//! ticks, Wilson intervals, and what a level cannot tell apart.

use recognition::observe::UNIFORM;
use recognition::protocol::Tie;
use recognition::record::Readouts;
use recognition::score::{credit, identical_classes, top_set, wilson};
use world::InteractionKind::{Coercion, Competition, Conflict, Cooperation, Exchange, None};

#[test]
fn a_uniform_posterior_scores_chance_when_ties_share() {
    for truth in 0..5 {
        assert_eq!(credit(&UNIFORM, truth, Tie::Shared), 0.2);
        assert_eq!(credit(&UNIFORM, truth, Tie::Lowest), if truth == 0 { 1.0 } else { 0.0 });
    }
}

#[test]
fn ties_within_1e9_share_and_lowest_takes_the_first() {
    // Conflict and competition tied (as at level 1), a hair apart.
    let q = [0.1, 0.35, 0.35 - 5e-10, 0.1, 0.1 + 5e-10];
    assert_eq!(top_set(&q), vec![1, 2]);
    assert_eq!(credit(&q, 1, Tie::Shared), 0.5);
    assert_eq!(credit(&q, 2, Tie::Shared), 0.5);
    assert_eq!(credit(&q, 0, Tie::Shared), 0.0);
    assert_eq!(credit(&q, 1, Tie::Lowest), 1.0);
    assert_eq!(credit(&q, 2, Tie::Lowest), 0.0);
    // The soft credit is q(ξ*) itself.
    assert_eq!(q[2], 0.35 - 5e-10);
    // Apart by more than 1e-9: no tie.
    let q = [0.1, 0.35, 0.35 - 2e-9, 0.1, 0.1 + 2e-9];
    assert_eq!(top_set(&q), vec![1]);
    assert_eq!(credit(&q, 2, Tie::Shared), 0.0);
    // Three tied.
    let q = [0.3, 0.3, 0.3, 0.05, 0.05];
    assert_eq!(credit(&q, 2, Tie::Shared), 1.0 / 3.0);
    assert_eq!(credit(&q, 0, Tie::Lowest), 1.0);
}

#[test]
fn readout_ticks_are_quarters_rounded_half_up() {
    assert_eq!(Readouts::of(28).ticks(), [7, 14, 21, 28]);
    assert_eq!(Readouts::of(44).ticks(), [11, 22, 33, 44]);
    assert_eq!(Readouts::of(27).ticks(), [7, 14, 20, 27]);
    assert_eq!(Readouts::of(2).ticks(), [1, 1, 2, 2]);
    assert_eq!(Readouts::of(1).ticks(), [1, 1, 1, 1]);
}

#[test]
fn wilson_intervals_match_the_formula() {
    let [lo, hi] = wilson(8.0, 10);
    assert!((lo - 0.4902).abs() < 1e-4 && (hi - 0.9433).abs() < 1e-4, "{lo} {hi}");
    assert_eq!(wilson(0.0, 0), [0.0, 1.0]);
    let [lo, hi] = wilson(0.0, 5);
    assert_eq!(lo, 0.0);
    assert!(hi > 0.4 && hi < 0.5);
}

#[test]
fn level_one_cannot_tell_conflict_from_competition_nor_exchange_from_none() {
    assert_eq!(
        identical_classes(1),
        vec![vec![Conflict, Competition], vec![Exchange, None]]
    );
    assert!(identical_classes(2).is_empty(), "{:?}", identical_classes(2));
    assert!(identical_classes(3).is_empty());
    assert_eq!(
        identical_classes(0),
        vec![vec![Cooperation, Conflict, Competition, Coercion, Exchange, None]]
    );
}

#[test]
fn the_papers_claims_are_checked_against_the_table() {
    use recognition::protocol::{Model, Readout, TYPES};
    use recognition::score::TypeRow;
    use recognition::summary::{claims, pearson};
    assert!((pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]).unwrap() - 1.0).abs() < 1e-12);
    assert!((pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
    assert_eq!(pearson(&[1.0, 1.0], &[1.0, 2.0]), Option::None);
    let rows = |model: Model, acc: [f64; 5]| -> Vec<TypeRow> {
        TYPES
            .iter()
            .zip(acc)
            .map(|(k, a)| TypeRow {
                model,
                readout: Readout::Reveal,
                kind: k.name().to_string(),
                n: 10,
                macro_acc: a,
                pooled: a,
                soft_macro: a,
            })
            .collect()
    };
    // The paper's own columns bear out every claim.
    let mut table = rows(Model::Lsmdp, [0.761, 0.712, 0.659, 0.784, 0.681]);
    table.extend(rows(Model::Ip, [0.742, 0.717, 0.431, 0.323, 0.446]));
    table.extend(rows(Model::Lstm, [0.521, 0.459, 0.278, 0.172, 0.081]));
    let found = claims(&table, Readout::Reveal);
    assert_eq!(found.len(), 6);
    assert!(found.iter().all(|c| c.held == Some(true)), "{found:#?}");
    // IP as good as LSMDP on exchange breaks that claim alone.
    let mut table = rows(Model::Lsmdp, [0.761, 0.712, 0.659, 0.784, 0.681]);
    table.extend(rows(Model::Ip, [0.742, 0.717, 0.431, 0.323, 0.681]));
    let found = claims(&table, Readout::Reveal);
    let held: Vec<_> = found.iter().map(|c| (c.id.as_str(), c.held)).collect();
    assert!(held.contains(&("lsmdp_ip_gap_exchange", Some(false))), "{held:?}");
    assert!(held.contains(&("lsmdp_ip_gap_coercion", Some(true))), "{held:?}");
    // No LSTM rows: that claim cannot be judged.
    assert!(held.contains(&("lstm_lowest", Option::None)), "{held:?}");
}
