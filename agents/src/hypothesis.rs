//! Hypotheses about the other robot: `h = (G̃_j, ξ̃, ĝ)`.

use world::{Goal, InteractionKind};

/// The three goal pairs a robot can pursue, the goal axis of hypotheses.
pub const GOAL_PAIRS: [[Goal; 2]; 3] = [
    [Goal::WaterTree, Goal::LogFire],
    [Goal::WaterTree, Goal::LogSaw],
    [Goal::LogFire, Goal::LogSaw],
];

/// One hypothesis about the other robot j: its goal pair, its interaction
/// type toward me, and the goal of mine that interaction is grounded on
/// ("j competes with me when I go for the tree"); `on` is `None` exactly when
/// `kind` is `none`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Hypothesis {
    /// `G̃_j`.
    pub goals: [Goal; 2],
    /// `ξ̃_ji`.
    pub kind: InteractionKind,
    /// `ĝ`.
    pub on: Option<Goal>,
}

impl Hypothesis {
    /// All 48: 3 goal pairs × (none + 5 types × 3 grounding goals), in a fixed order.
    pub fn all() -> Vec<Hypothesis> {
        let mut all = Vec::with_capacity(48);
        for goals in GOAL_PAIRS {
            all.push(Hypothesis {
                goals,
                kind: InteractionKind::None,
                on: None,
            });
            for kind in &InteractionKind::ALL[1..] {
                for on in Goal::ALL {
                    all.push(Hypothesis {
                        goals,
                        kind: *kind,
                        on: Some(on),
                    });
                }
            }
        }
        all
    }

    /// Whether j pursues `goal` under this hypothesis: `[goal ∈ G̃_h]`.
    pub fn pursues(&self, goal: Goal) -> bool {
        self.goals.contains(&goal)
    }
}
