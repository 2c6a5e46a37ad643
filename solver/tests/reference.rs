//! Value iteration against a brute-force reference: explicit Bellman
//! iteration in f64 over an enumerated list of states, using `world::step`
//! for every joint action, on the tiny world.

use std::collections::HashMap;

use solver::reward::{BETA, GAMMA, MOVE_COST};
use solver::{Backend, CpuBackend, Opponent, Reward, SolveRequest};
use world::{Action, DistanceTables, Goal, Layout, State, step};

/// The reference: states, and f64 Jacobi sweeps written straight from docs/design.md §7.
struct Reference {
    layout: Layout,
    states: Vec<State>,
    index: HashMap<State, usize>,
    distances: DistanceTables,
}

impl Reference {
    fn new(layout: &Layout) -> Reference {
        let states: Vec<State> = (0..layout.num_states())
            .map(|i| layout.state(i))
            .filter(|s| layout.is_valid(s))
            .collect();
        let index = states.iter().enumerate().map(|(i, s)| (*s, i)).collect();
        Reference {
            layout: layout.clone(),
            states,
            index,
            distances: DistanceTables::new(layout),
        }
    }

    fn reward(&self, w: &Reward, s: &State) -> f64 {
        let mut r = 0.0;
        for k in 0..2 {
            for g in Goal::ALL {
                r += w.coeffs[k * 3 + g.index()] * f64::from(self.distances.base_reward(s, g, k));
            }
        }
        r
    }

    /// Q of robot `me` at every state after `sweeps` sweeps from zero, given
    /// the other robot's action distribution at each state.
    fn q(&self, me: usize, w: &Reward, other: &dyn Fn(usize) -> [f64; 5], sweeps: usize) -> Vec<[f64; 5]> {
        let mut v = vec![0.0f64; self.states.len()];
        let mut q = vec![[0.0f64; 5]; self.states.len()];
        for _ in 0..=sweeps {
            for (i, s) in self.states.iter().enumerate() {
                let psi = other(i);
                for a_me in Action::ALL {
                    let mut total = if a_me == Action::Stay {
                        0.0
                    } else {
                        -f64::from(MOVE_COST)
                    };
                    for a_other in Action::ALL {
                        let actions = if me == 0 { [a_me, a_other] } else { [a_other, a_me] };
                        for o in step(&self.layout, s, actions).as_slice() {
                            let next = self.index[&o.state];
                            total += psi[a_other.index()]
                                * f64::from(o.p)
                                * (self.reward(w, &o.state) + f64::from(GAMMA) * v[next]);
                        }
                    }
                    q[i][a_me.index()] = total;
                }
            }
            v = q.iter().map(|qs| qs.iter().copied().fold(f64::MIN, f64::max)).collect();
        }
        q
    }
}

fn boltzmann(q: &[f64; 5]) -> [f64; 5] {
    let top = q.iter().copied().fold(f64::MIN, f64::max);
    let e = q.map(|x| (f64::from(BETA) * (x - top)).exp());
    let total: f64 = e.iter().sum();
    e.map(|x| x / total)
}

const SWEEPS: u32 = 60;

fn request(robot: u8, reward: &Reward, opponent: Opponent, states: Vec<u32>) -> SolveRequest {
    SolveRequest {
        robot,
        reward: reward.to_f32(),
        move_cost: MOVE_COST,
        opponent,
        warm_start: None,
        tol: 0.0,
        max_sweeps: SWEEPS,
        query_states: states,
    }
}

/// Every Q within 1e-6 of the table's value scale (its largest |Q|): tables
/// are f32, which hold values near 30 no closer than about 2e-6 absolute.
fn assert_close(label: &str, got: &[[f32; 5]], want: &[[f64; 5]]) {
    let scale = want.iter().flatten().fold(1.0f64, |m, x| m.max(x.abs()));
    let worst = got
        .iter()
        .flatten()
        .zip(want.iter().flatten())
        .map(|(g, w)| (f64::from(*g) - w).abs())
        .fold(0.0f64, f64::max);
    assert!(
        worst <= 1e-6 * scale,
        "{label}: worst error {worst:e} at value scale {scale}"
    );
}

#[test]
fn level_0_matches_brute_force() {
    let layout = Layout::builtin("tiny").unwrap();
    let reference = Reference::new(&layout);
    let all: Vec<u32> = reference.states.iter().map(|s| layout.index(s)).collect();
    let mut backend = CpuBackend::new(&layout, 2).unwrap();
    for (robot, goals) in [(0u8, vec![Goal::WaterTree, Goal::LogSaw]), (1, vec![Goal::LogFire])] {
        let w = Reward::physical(&goals, robot as usize);
        let want = reference.q(robot as usize, &w, &|_| [0.2; 5], SWEEPS as usize);
        let r = request(robot, &w, Opponent::Uniform, all.clone());
        let id = r.table_id();
        backend.solve_batch(&[(id, &r)]).unwrap();
        let (q, _) = backend.query(id, &r, &all).unwrap();
        assert_close(&format!("level 0, robot {robot}"), &q, &want);
    }
}

#[test]
fn level_1_against_a_mixture_matches_brute_force() {
    let layout = Layout::builtin("tiny").unwrap();
    let reference = Reference::new(&layout);
    let all: Vec<u32> = reference.states.iter().map(|s| layout.index(s)).collect();
    let mut backend = CpuBackend::new(&layout, 2).unwrap();

    // Red's level-0 policies for two goal pairs. Their Q matches the reference
    // (as above); the reference then mixes the backend's own policy tables, so
    // this test measures the level-1 solve alone and not the f32 rounding of
    // its inputs, which β = 5 amplifies.
    let pairs = [[Goal::WaterTree, Goal::LogFire], [Goal::LogFire, Goal::LogSaw]];
    let weights = [0.7f32, 0.3];
    let mut parts = Vec::new();
    let mut reference_policies = Vec::new();
    for pair in &pairs {
        let w = Reward::physical(pair, 1);
        let r = request(1, &w, Opponent::Uniform, all.clone());
        let id = r.table_id();
        backend.solve_batch(&[(id, &r)]).unwrap();
        parts.push(id);
        let (q, policy) = backend.query(id, &r, &all).unwrap();
        let want = reference.q(1, &w, &|_| [0.2; 5], SWEEPS as usize);
        assert_close("level 0, robot 1", &q, &want);
        for (got, want) in policy.iter().zip(&want) {
            let want = boltzmann(want);
            for a in 0..5 {
                assert!((f64::from(got[a]) - want[a]).abs() < 1e-4, "policy {got:?} vs {want:?}");
            }
        }
        reference_policies.push(policy.iter().map(|p| p.map(f64::from)).collect::<Vec<_>>());
    }
    let mixture = |i: usize| -> [f64; 5] {
        std::array::from_fn(|a| {
            (0..2)
                .map(|h| f64::from(weights[h]) * reference_policies[h][i][a])
                .sum()
        })
    };

    // Yellow at level 1 with a social term: cooperate with red's log_fire.
    let w = Reward::physical(&[Goal::WaterTree], 0) + Reward::base(Goal::LogFire, 1) * 0.5;
    let opponent = Opponent::Mixture(weights.iter().copied().zip(parts).collect());
    let r = request(0, &w, opponent, all.clone());
    let id = r.table_id();
    backend.solve_batch(&[(id, &r)]).unwrap();
    let (q, _) = backend.query(id, &r, &all).unwrap();
    let want = reference.q(0, &w, &mixture, SWEEPS as usize);
    assert_close("level 1, robot 0", &q, &want);
}
