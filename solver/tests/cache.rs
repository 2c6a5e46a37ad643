//! The solver front: content-addressed cache, batch de-duplication, unknown
//! tables, and eviction under a memory budget.

use solver::reward::MOVE_COST;
use solver::{CpuBackend, Opponent, Reward, SolveError, SolveRequest, Solver, TableId};
use world::{Goal, Layout};

fn request(goal: Goal, opponent: Opponent, state: u32) -> SolveRequest {
    SolveRequest {
        robot: 0,
        reward: Reward::base(goal, 0).to_f32(),
        move_cost: MOVE_COST,
        opponent,
        warm_start: None,
        tol: 1e-3,
        max_sweeps: 100,
        query_states: vec![state],
    }
}

fn setup(budget: usize) -> (Solver<CpuBackend>, u32) {
    let layout = Layout::builtin("tiny").unwrap();
    let start = layout.index(&layout.start());
    (Solver::new(CpuBackend::new(&layout, 1).unwrap(), budget), start)
}

#[test]
fn repeats_are_answered_from_the_cache() {
    let (mut solver, s) = setup(usize::MAX);
    let r = request(Goal::WaterTree, Opponent::Uniform, s);
    let first = solver.solve_batch(std::slice::from_ref(&r)).unwrap();
    let again = solver.solve_batch(&[r.clone(), r.clone()]).unwrap();
    assert!(!first[0].cached);
    assert!(
        again
            .iter()
            .all(|a| a.cached && a.table == first[0].table && a.q == first[0].q)
    );
    // Two equal requests in one batch: solved once.
    let r2 = request(Goal::LogFire, Opponent::Uniform, s);
    let both = solver.solve_batch(&[r2.clone(), r2]).unwrap();
    assert_eq!((both[0].cached, both[1].cached), (false, true));
    let stats = solver.stats();
    assert_eq!((stats.requests, stats.cached), (5, 3));
}

#[test]
fn unknown_tables_are_refused() {
    let (mut solver, s) = setup(usize::MAX);
    let r = request(Goal::WaterTree, Opponent::Mixture(vec![(1.0, TableId(42))]), s);
    assert_eq!(solver.solve_batch(&[r]), Err(SolveError::UnknownTable(42)));
}

#[test]
fn a_warm_start_no_longer_held_is_a_cold_start() {
    let (mut solver, s) = setup(usize::MAX);
    let cold = request(Goal::WaterTree, Opponent::Uniform, s);
    let mut warm = cold.clone();
    warm.warm_start = Some(TableId(7));
    let answer = solver.solve_batch(&[warm]).unwrap().remove(0);
    assert_eq!(answer.table, cold.table_id());
    assert!(!answer.cached);
    // The cold request is now answered from the cache.
    assert!(solver.solve_batch(&[cold]).unwrap()[0].cached);
}

#[test]
fn invalid_requests_are_refused() {
    let (mut solver, s) = setup(usize::MAX);
    let mut r = request(Goal::WaterTree, Opponent::Uniform, s);
    r.robot = 2;
    assert!(matches!(solver.solve_batch(&[r]), Err(SolveError::Invalid(_))));
    let mut r = request(Goal::WaterTree, Opponent::Uniform, 0);
    r.query_states = vec![0]; // all four entities in cell 0
    assert!(matches!(solver.solve_batch(&[r]), Err(SolveError::Invalid(_))));
}

#[test]
fn least_recently_used_tables_are_evicted_over_budget() {
    let (mut solver, s) = setup(0);
    let a = request(Goal::WaterTree, Opponent::Uniform, s);
    let b = request(Goal::LogSaw, Opponent::Uniform, s);
    let first = solver.solve_batch(std::slice::from_ref(&a)).unwrap();
    // The batch in flight keeps its tables; the next batch evicts them.
    solver.solve_batch(std::slice::from_ref(&b)).unwrap();
    assert_eq!(solver.stats().evicted, 1);
    let mixture = request(Goal::LogFire, Opponent::Mixture(vec![(1.0, first[0].table)]), s);
    assert_eq!(
        solver.solve_batch(&[mixture]),
        Err(SolveError::UnknownTable(first[0].table.0))
    );
}
