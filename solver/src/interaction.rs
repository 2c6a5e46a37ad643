//! The interaction table `X_l` (docs/design.md §5; ICRA 2022 Table I).
//!
//! `ξ_ij` is robot i's interaction type toward j (`mine`), `ξ̃_ji` i's estimate
//! of j's type toward i (`theirs`). The terms are rewards (coefficient
//! vectors), so the whole table is one `match` that reads like the table.

use world::InteractionKind;

use crate::reward::Reward;

/// `n` of the exchange row: how much of j's plain goal reward i adds on top.
pub const EXCHANGE_N: f64 = 0.5;

/// What a grounded term `X_l(ξ_ω, ξ̃, ω, h)` is built from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TermInputs {
    /// `r̃_j = b(·, g_ω, j)`: j's base reward for the grounding goal.
    pub other_grounded: Reward,
    /// `S_j^h`: j's own level-(l−1) social term under the hypothesis (zero at l = 1).
    pub other_social: Reward,
    /// `r_i = r(·, G_i)`: i's own physical reward.
    pub own_physical: Reward,
    /// "i shares j's goal": `g_ω ∈ G_i`.
    pub shares_goal: bool,
}

/// `X_l(ξ_ij = mine, ξ̃_ji = theirs)` at level `level`; zero at level 0, which
/// has no social term.
///
/// `R̃_j = r̃_j + S_j^h` (j's level-(l−1) reward without its action cost).
/// One choice the table leaves open: in the coercion row against competition,
/// "+R̃_j if i shares j's goal, else −R̃_j + r_i" is read as
/// "(±R̃_j) + r_i", keeping `r_i` in both cases as every other coercion row does.
pub fn interaction_term(level: u8, mine: InteractionKind, theirs: InteractionKind, t: &TermInputs) -> Reward {
    use InteractionKind::{Coercion, Competition, Conflict, Cooperation, Exchange, None};
    let r_j = t.other_grounded;
    let big_r_j = t.other_grounded + t.other_social;
    let r_i = t.own_physical;
    let if_shared = |shared: Reward, not: Reward| if t.shares_goal { shared } else { not };
    match level {
        0 => Reward::ZERO,
        1 => match mine {
            Cooperation => r_j,
            Conflict => -r_j,
            Competition => -r_j,
            Coercion => r_i,
            Exchange | None => Reward::ZERO,
        },
        _ => match (mine, theirs) {
            (Cooperation, _) => big_r_j,
            (Conflict, _) => -big_r_j,
            (Competition, Cooperation | Exchange) => big_r_j,
            (Competition, Conflict | Competition | None) => -big_r_j,
            (Competition, Coercion) => if_shared(big_r_j, -big_r_j),
            (Coercion, Cooperation | Exchange) => big_r_j + r_i,
            (Coercion, Conflict | Coercion | None) => -big_r_j + r_i,
            (Coercion, Competition) => if_shared(big_r_j, -big_r_j) + r_i,
            (Exchange, Exchange) => r_j * EXCHANGE_N + big_r_j,
            (Exchange, _) => Reward::ZERO,
            (None, _) => Reward::ZERO,
        },
    }
}

/// One hypothesis about the other robot j, as the linear combination needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WeightedHypothesis {
    /// Its posterior `P(h)`.
    pub p: f64,
    /// `G̃_h`: j's goals under it.
    pub goals: [world::Goal; 2],
    /// `ξ̃_h`: j's interaction type toward i under it.
    pub kind: InteractionKind,
    /// `S_j^h`: j's level-(l−1) social term under it (zero at l = 1).
    pub social: Reward,
}

/// The social part of robot `me`'s level-`level` reward (docs/design.md §5):
///
/// `R_Ω = Σ_{ω∈Ω} Σ_h P(h) · [g_ω ∈ G̃_h] · X_l(ξ_ω, ξ̃_h, ω, h)`
///
/// with `r̃_j = b(·, g_ω, j)`, `R̃_j = r̃_j + S_j^h`, `r_i = r(·, G_i)` and
/// "i shares j's goal" = `g_ω ∈ G_i`.
pub fn linear_combination(
    level: u8,
    me: usize,
    my_goals: &[world::Goal],
    omega: &[world::GroundedInteraction],
    hypotheses: &[WeightedHypothesis],
) -> Reward {
    let other = 1 - me;
    let own_physical = Reward::physical(my_goals, me);
    let mut total = Reward::ZERO;
    for w in omega.iter().filter(|w| w.kind != InteractionKind::None) {
        for h in hypotheses.iter().filter(|h| h.goals.contains(&w.goal)) {
            let inputs = TermInputs {
                other_grounded: Reward::base(w.goal, other),
                other_social: h.social,
                own_physical,
                shares_goal: my_goals.contains(&w.goal),
            };
            total = total + interaction_term(level, w.kind, h.kind, &inputs) * h.p;
        }
    }
    total
}
