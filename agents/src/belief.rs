//! One node of the nested belief model: a posterior over hypotheses about one
//! robot, its Bayesian update (docs/design.md §9), pruning, and its marginals.

use world::{Goal, InteractionKind};

use crate::hypothesis::{GOAL_PAIRS, Hypothesis};

/// Added to every likelihood so no hypothesis is ruled out by one action.
pub const LIKELIHOOD_FLOOR: f64 = 1e-6;

/// docs/design.md §9 on any posterior: `P(h) ∝ P(h) · (likelihood(h) + 1e-6)`.
/// Belief nodes use it, and so does any observer with hypotheses of its own.
pub fn bayes_update(probs: &mut [f64], likelihoods: impl Iterator<Item = f64>) {
    for (p, l) in probs.iter_mut().zip(likelihoods) {
        *p *= l + LIKELIHOOD_FLOOR;
    }
    normalise(probs);
}

fn normalise(probs: &mut [f64]) {
    let total: f64 = probs.iter().sum();
    probs.iter_mut().for_each(|p| *p /= total);
}

/// A posterior over the hypotheses still held (pruned ones are gone for good).
#[derive(Clone, Debug, PartialEq)]
pub struct BeliefNode {
    hypotheses: Vec<Hypothesis>,
    probs: Vec<f64>,
}

/// What a belief says, summed up for records and telemetry.
#[derive(Clone, Debug, PartialEq)]
pub struct Marginals {
    /// `P(g ∈ G̃_j)` per goal, in [`Goal::ALL`] order.
    pub goals: [f64; 3],
    /// `P(G̃_j = pair)` per goal pair, in [`GOAL_PAIRS`] order.
    pub goal_pairs: [f64; 3],
    /// Per grounding goal `g` (in [`Goal::ALL`] order), a distribution over
    /// the six interaction types (in [`InteractionKind::ALL`] order): the
    /// posterior of "j does type x on g" for the five types, and of "none"
    /// (whose grounding is void), renormalised.
    pub interactions: [[f64; 6]; 3],
    /// Hypotheses still held.
    pub held: usize,
}

impl BeliefNode {
    /// The uniform prior over all 48 hypotheses.
    pub fn uniform() -> BeliefNode {
        let hypotheses = Hypothesis::all();
        let p = 1.0 / hypotheses.len() as f64;
        BeliefNode {
            probs: vec![p; hypotheses.len()],
            hypotheses,
        }
    }

    /// The hypotheses held, in a fixed order.
    pub fn hypotheses(&self) -> &[Hypothesis] {
        &self.hypotheses
    }

    /// Their probabilities, in the same order; they sum to 1.
    pub fn probs(&self) -> &[f64] {
        &self.probs
    }

    /// `P_t(h) ∝ P_{t−1}(h) · (ψ^h(a|s) + 1e-6)`, with `likelihoods[i]` the
    /// probability hypothesis `i` gave the action the robot took.
    pub fn update(&mut self, likelihoods: &[f64]) {
        bayes_update(&mut self.probs, likelihoods.iter().copied());
    }

    /// Drops hypotheses below `threshold` and keeps at most `top_k` of the
    /// rest, plus any tied with the `top_k`-th (so the result never depends on
    /// the order of ties). The most likely hypotheses always stay. Returns
    /// which of the previous hypotheses were kept.
    pub fn prune(&mut self, threshold: f64, top_k: usize) -> Vec<bool> {
        let top = self.probs.iter().copied().fold(0.0, f64::max);
        let mut sorted = self.probs.clone();
        sorted.sort_by(|a, b| b.total_cmp(a));
        let kth = sorted[top_k.clamp(1, sorted.len()) - 1];
        let cut = threshold.min(top).max(kth);
        let keep: Vec<bool> = self.probs.iter().map(|&p| p >= cut).collect();
        let mut k = keep.iter();
        self.hypotheses.retain(|_| *k.next().expect("aligned"));
        let mut k = keep.iter();
        self.probs.retain(|_| *k.next().expect("aligned"));
        self.normalise();
        keep
    }

    fn normalise(&mut self) {
        normalise(&mut self.probs);
    }

    /// The goal and interaction marginals.
    pub fn marginals(&self) -> Marginals {
        let mut goals = [0.0; 3];
        let mut goal_pairs = [0.0; 3];
        let mut joint = [[0.0; 6]; 3];
        let mut none = 0.0;
        for (h, &p) in self.hypotheses.iter().zip(&self.probs) {
            if let Some(i) = GOAL_PAIRS.iter().position(|pair| *pair == h.goals) {
                goal_pairs[i] += p;
            }
            for g in Goal::ALL.into_iter().filter(|&g| h.pursues(g)) {
                goals[g.index()] += p;
            }
            match h.on {
                Some(on) => joint[on.index()][h.kind.index()] += p,
                None => none += p,
            }
        }
        let interactions = joint.map(|mut row| {
            row[InteractionKind::None.index()] = none;
            let total: f64 = row.iter().sum();
            if total > 0.0 {
                row.iter_mut().for_each(|x| *x /= total);
            }
            row
        });
        Marginals {
            goals,
            goal_pairs,
            interactions,
            held: self.hypotheses.len(),
        }
    }
}
