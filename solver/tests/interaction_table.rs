//! Every row of the interaction table (docs/design.md §5), at level 1 and at
//! level 2, each its own case. Inputs are distinct coefficient vectors, so a
//! term that used the wrong input, sign or factor shows in the result.

use solver::{Reward, TermInputs, interaction_term};
use world::Goal;
use world::InteractionKind::{self, Coercion, Competition, Conflict, Cooperation, Exchange, None};

const ALL: [InteractionKind; 6] = [None, Cooperation, Conflict, Competition, Coercion, Exchange];

fn inputs(shares_goal: bool) -> TermInputs {
    TermInputs {
        // r̃_j: red's log_fire.
        other_grounded: Reward::base(Goal::LogFire, 1),
        // S_j^h: some of yellow's and red's other rewards.
        other_social: Reward::base(Goal::WaterTree, 0) * 0.25 - Reward::base(Goal::LogSaw, 1) * 0.5,
        // r_i: yellow's water_tree and log_saw.
        own_physical: Reward::physical(&[Goal::WaterTree, Goal::LogSaw], 0),
        shares_goal,
    }
}

fn r_tilde() -> Reward {
    inputs(false).other_grounded
}

fn big_r() -> Reward {
    let t = inputs(false);
    t.other_grounded + t.other_social
}

fn r_i() -> Reward {
    inputs(false).own_physical
}

/// `X_level(mine, theirs)` equals `want` for each of `theirs`, sharing the goal or not.
fn check(level: u8, mine: InteractionKind, theirs: &[InteractionKind], shares: bool, want: Reward) {
    for &t in theirs {
        let got = interaction_term(level, mine, t, &inputs(shares));
        assert_eq!(got, want, "level {level}: {mine} toward {t} (shares goal: {shares})");
    }
}

// Level > 1.

#[test]
fn level_2_cooperation_any() {
    check(2, Cooperation, &ALL, false, big_r());
}

#[test]
fn level_2_conflict_any() {
    check(2, Conflict, &ALL, true, -big_r());
}

#[test]
fn level_2_competition_against_cooperation_or_exchange() {
    check(2, Competition, &[Cooperation, Exchange], false, big_r());
}

#[test]
fn level_2_competition_against_conflict_competition_or_none() {
    check(2, Competition, &[Conflict, Competition, None], true, -big_r());
}

#[test]
fn level_2_competition_against_coercion() {
    check(2, Competition, &[Coercion], true, big_r());
    check(2, Competition, &[Coercion], false, -big_r());
}

#[test]
fn level_2_coercion_against_cooperation_or_exchange() {
    check(2, Coercion, &[Cooperation, Exchange], false, big_r() + r_i());
}

#[test]
fn level_2_coercion_against_conflict_coercion_or_none() {
    check(2, Coercion, &[Conflict, Coercion, None], true, -big_r() + r_i());
}

#[test]
fn level_2_coercion_against_competition() {
    check(2, Coercion, &[Competition], true, big_r() + r_i());
    check(2, Coercion, &[Competition], false, -big_r() + r_i());
}

#[test]
fn level_2_exchange_against_exchange() {
    check(2, Exchange, &[Exchange], false, r_tilde() * 0.5 + big_r());
}

#[test]
fn level_2_exchange_against_other() {
    check(
        2,
        Exchange,
        &[None, Cooperation, Conflict, Competition, Coercion],
        true,
        Reward::ZERO,
    );
}

#[test]
fn level_2_none_any() {
    check(2, None, &ALL, true, Reward::ZERO);
}

// Level 1: the other robot is level 0, so only r̃_j and r_i appear.

#[test]
fn level_1_cooperation_any() {
    check(1, Cooperation, &ALL, false, r_tilde());
}

#[test]
fn level_1_conflict_any() {
    check(1, Conflict, &ALL, true, -r_tilde());
}

#[test]
fn level_1_competition_against_cooperation_or_exchange() {
    check(1, Competition, &[Cooperation, Exchange], false, -r_tilde());
}

#[test]
fn level_1_competition_against_conflict_competition_or_none() {
    check(1, Competition, &[Conflict, Competition, None], true, -r_tilde());
}

#[test]
fn level_1_competition_against_coercion() {
    check(1, Competition, &[Coercion], true, -r_tilde());
    check(1, Competition, &[Coercion], false, -r_tilde());
}

#[test]
fn level_1_coercion_against_cooperation_or_exchange() {
    check(1, Coercion, &[Cooperation, Exchange], false, r_i());
}

#[test]
fn level_1_coercion_against_conflict_coercion_or_none() {
    check(1, Coercion, &[Conflict, Coercion, None], true, r_i());
}

#[test]
fn level_1_coercion_against_competition() {
    check(1, Coercion, &[Competition], true, r_i());
    check(1, Coercion, &[Competition], false, r_i());
}

#[test]
fn level_1_exchange_against_exchange() {
    check(1, Exchange, &[Exchange], false, Reward::ZERO);
}

#[test]
fn level_1_exchange_against_other() {
    check(
        1,
        Exchange,
        &[None, Cooperation, Conflict, Competition, Coercion],
        true,
        Reward::ZERO,
    );
}

#[test]
fn level_1_none_any() {
    check(1, None, &ALL, true, Reward::ZERO);
}

#[test]
fn level_3_is_the_level_2_column() {
    for mine in ALL {
        for theirs in ALL {
            for shares in [false, true] {
                let i = inputs(shares);
                assert_eq!(
                    interaction_term(3, mine, theirs, &i),
                    interaction_term(2, mine, theirs, &i)
                );
            }
        }
    }
}

#[test]
fn linear_combination_weights_terms_by_grounded_posterior() {
    use solver::{WeightedHypothesis, linear_combination};
    use world::GroundedInteraction;
    let h = |p, goals, kind, social| WeightedHypothesis { p, goals, kind, social };
    let hypotheses = [
        // Pursues log_fire: counts.
        h(
            0.6,
            [Goal::WaterTree, Goal::LogFire],
            Cooperation,
            Reward::base(Goal::WaterTree, 0),
        ),
        // Does not pursue log_fire: left out.
        h(0.4, [Goal::WaterTree, Goal::LogSaw], Cooperation, Reward::ZERO),
    ];
    let omega = [
        GroundedInteraction {
            kind: Conflict,
            goal: Goal::LogFire,
        },
        GroundedInteraction {
            kind: None,
            goal: Goal::WaterTree,
        },
    ];
    let got = linear_combination(2, 0, &[Goal::WaterTree], &omega, &hypotheses);
    let want = -(Reward::base(Goal::LogFire, 1) + Reward::base(Goal::WaterTree, 0)) * 0.6;
    assert_eq!(got, want);
}
