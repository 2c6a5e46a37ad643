//! Thread-count independence and warm starts.

use solver::reward::MOVE_COST;
use solver::{Backend, CpuBackend, Opponent, Reward, SolveRequest};
use world::{Goal, Layout};

fn request(
    reward: Reward,
    opponent: Opponent,
    warm_start: Option<solver::TableId>,
    tol: f32,
    states: &[u32],
) -> SolveRequest {
    SolveRequest {
        robot: 0,
        reward: reward.to_f32(),
        move_cost: MOVE_COST,
        opponent,
        warm_start,
        tol,
        max_sweeps: 2000,
        query_states: states.to_vec(),
    }
}

fn all_states(backend: &CpuBackend) -> Vec<u32> {
    backend.model().valid().to_vec()
}

/// Q and policy at the query states, and the sweeps of either kind the solve took.
fn solve(backend: &mut CpuBackend, r: &SolveRequest) -> (Vec<[f32; 5]>, Vec<[f32; 5]>, u32) {
    let id = r.table_id();
    let stats = backend.solve_batch(&[(id, r)]).unwrap();
    let (q, p) = backend.query(id, r, &r.query_states).unwrap();
    (q, p, stats[0].sweeps + stats[0].evaluations)
}

#[test]
fn one_and_two_threads_give_identical_tables() {
    let layout = Layout::builtin("tiny").unwrap();
    let mut results = Vec::new();
    for threads in [1, 2] {
        let mut b = CpuBackend::new(&layout, threads).unwrap();
        let states = all_states(&b);
        // A level-0 table, then a level-1 solve against it.
        let red = request(
            Reward::physical(&[Goal::LogFire, Goal::WaterTree], 1),
            Opponent::Uniform,
            None,
            1e-4,
            &states,
        );
        let red = SolveRequest { robot: 1, ..red };
        solve(&mut b, &red);
        let mix = Opponent::Mixture(vec![(1.0, red.table_id())]);
        let yellow = request(Reward::physical(&[Goal::WaterTree], 0), mix, None, 1e-4, &states);
        results.push(solve(&mut b, &yellow));
    }
    let bits = |r: &(Vec<[f32; 5]>, Vec<[f32; 5]>, u32)| {
        (
            r.0.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>(),
            r.1.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>(),
            r.2,
        )
    };
    assert_eq!(bits(&results[0]), bits(&results[1]));
}

#[test]
fn warm_start_reaches_the_cold_start_values() {
    let layout = Layout::builtin("tiny").unwrap();
    let mut b = CpuBackend::new(&layout, 2).unwrap();
    let states = all_states(&b);
    let target = Reward::physical(&[Goal::WaterTree, Goal::LogSaw], 0);
    let (cold, _, cold_sweeps) = solve(&mut b, &request(target, Opponent::Uniform, None, 1e-6, &states));
    // Start from the table of a different reward.
    let other = request(
        Reward::physical(&[Goal::LogFire], 0),
        Opponent::Uniform,
        None,
        1e-6,
        &states,
    );
    solve(&mut b, &other);
    let (warm, _, _) = solve(
        &mut b,
        &request(target, Opponent::Uniform, Some(other.table_id()), 1e-6, &states),
    );
    let worst = cold
        .iter()
        .flatten()
        .zip(warm.iter().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(worst < 1e-4, "warm and cold differ by {worst}");
    // From its own answer, a warm start converges at once.
    let cold_id = request(target, Opponent::Uniform, None, 1e-6, &states).table_id();
    let (again, _, sweeps) = solve(
        &mut b,
        &request(target, Opponent::Uniform, Some(cold_id), 1e-6, &states),
    );
    assert!(
        sweeps < cold_sweeps / 10,
        "{sweeps} sweeps from the converged table vs {cold_sweeps} cold"
    );
    let worst = cold
        .iter()
        .flatten()
        .zip(again.iter().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(worst < 1e-5, "{worst}");
}
