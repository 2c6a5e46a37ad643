//! Solves paused at a round's deadline and resumed later end exactly where
//! solves never paused end, on both backends; while paused they hold their
//! inputs from eviction, and abandoning one frees it.

use std::time::Instant;

use solver::DeviceBudget;
use solver::gpu::{Gpu, WgpuBackend};
use solver::reward::MOVE_COST;
use solver::{Backend, CpuBackend, Opponent, Reward, SolveRequest, Solver};
use world::{Goal, Layout};

/// Red's level-0 solve for the fire, and yellow's level-1 solve against
/// it, asking for Q and policy at a few valid states.
fn requests() -> (SolveRequest, SolveRequest) {
    let valid = solver::bellman::Model::new(&layout()).valid().to_vec();
    let red = SolveRequest {
        robot: 1,
        reward: Reward::physical(&[Goal::LogFire], 1).to_f32(),
        move_cost: MOVE_COST,
        opponent: Opponent::Uniform,
        warm_start: None,
        tol: 1e-4,
        max_sweeps: 500,
        query_states: vec![valid[0], valid[7], valid[100]],
    };
    let yellow = SolveRequest {
        robot: 0,
        reward: Reward::physical(&[Goal::WaterTree], 0).to_f32(),
        opponent: Opponent::Mixture(vec![(1.0, red.table_id())]),
        ..red.clone()
    };
    (red, yellow)
}

fn layout() -> Layout {
    Layout::builtin("tiny").unwrap()
}

/// Asks `r` again and again with a deadline already past, so the solve
/// pauses after every cycle; returns its stats and how many calls it took.
fn solve_in_slices(backend: &mut dyn Backend, r: &SolveRequest) -> (solver::backend::SolveStats, usize) {
    let id = r.table_id();
    for calls in 1.. {
        if let Some(stats) = backend.solve_until(&[(id, r)], Some(Instant::now())).unwrap()[0] {
            return (stats, calls);
        }
    }
    unreachable!()
}

/// Solves red then yellow whole on `whole` and in slices on `sliced`, and
/// compares the tables and stats bit for bit.
fn sliced_equals_whole(whole: &mut dyn Backend, sliced: &mut dyn Backend, label: &str) {
    let (red, yellow) = requests();
    for r in [&red, &yellow] {
        let id = r.table_id();
        let a = whole.solve_batch(&[(id, r)]).unwrap()[0];
        let (b, calls) = solve_in_slices(sliced, r);
        assert!(
            calls > 2,
            "{label}: a solve of {} sweeps paused only {calls} times",
            a.sweeps
        );
        assert_eq!(
            (a.sweeps, a.evaluations, a.residual.to_bits()),
            (b.sweeps, b.evaluations, b.residual.to_bits()),
            "{label}: stats"
        );
        let bits = |(v, p): (Vec<f32>, Vec<f32>)| v.iter().chain(&p).map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(
            bits(whole.read_table(id).unwrap()) == bits(sliced.read_table(id).unwrap()),
            "{label}: tables differ"
        );
    }
}

#[test]
fn a_cpu_solve_paused_after_every_cycle_ends_bit_for_bit_where_a_whole_one_does() {
    let mut whole = CpuBackend::new(&layout(), 2).unwrap();
    let mut sliced = CpuBackend::new(&layout(), 1).unwrap();
    sliced_equals_whole(&mut whole, &mut sliced, "cpu");
}

#[test]
fn a_wgpu_solve_paused_after_every_submission_ends_bit_for_bit_where_a_cpu_one_does() {
    let gpu = match Gpu::open() {
        Ok(gpu) => gpu,
        Err(e) if std::env::var("LSMDP_REQUIRE_GPU").as_deref() == Ok("1") => panic!("LSMDP_REQUIRE_GPU=1 and {e}"),
        Err(e) => return eprintln!("skipped: {e} (LSMDP_REQUIRE_GPU=1 makes this a failure)"),
    };
    let mut cpu = CpuBackend::new(&layout(), 2).unwrap();
    let mut sliced = WgpuBackend::new(&layout(), gpu, DeviceBudget::default()).unwrap();
    sliced_equals_whole(&mut cpu, &mut sliced, "wgpu");
}

#[test]
fn a_paused_solve_keeps_its_inputs_through_other_batches_and_abandoning_frees_it() {
    let (red, yellow) = requests();
    let unrelated = SolveRequest {
        reward: Reward::physical(&[Goal::WaterTree], 1).to_f32(),
        ..red.clone()
    };
    let mut reference = Solver::new(CpuBackend::new(&layout(), 2).unwrap(), usize::MAX);
    reference.solve_batch(std::slice::from_ref(&red)).unwrap();
    let expected = reference.solve_batch(std::slice::from_ref(&yellow)).unwrap();

    // A cache of no bytes: every table a batch does not use is evicted after it.
    let mut solver = Solver::new(CpuBackend::new(&layout(), 2).unwrap(), 0);
    solver.solve_batch(std::slice::from_ref(&red)).unwrap();
    let before_pause = solver.backend().memory_in_use();
    assert_eq!(
        solver
            .solve_until(std::slice::from_ref(&yellow), Some(Instant::now()))
            .unwrap(),
        [None]
    );
    assert!(
        solver.backend().memory_in_use() > before_pause,
        "a paused solve holds its scratch"
    );
    // Another client's batch in between: red's table, which yellow reads, stays.
    solver.solve_batch(std::slice::from_ref(&unrelated)).unwrap();
    let answer = loop {
        if let Some(a) = solver
            .solve_until(std::slice::from_ref(&yellow), Some(Instant::now()))
            .unwrap()[0]
            .take()
        {
            break a;
        }
    };
    let bits = |r: &solver::SolveResult| {
        let floats =
            r.q.as_flattened()
                .iter()
                .chain(r.policy.as_flattened())
                .map(|x| x.to_bits());
        (r.table, r.sweeps, r.residual.to_bits(), floats.collect::<Vec<_>>())
    };
    assert_eq!(bits(&answer), bits(&expected[0]));

    // Abandoned while paused: the memory is given back.
    let other = SolveRequest {
        move_cost: MOVE_COST * 2.0,
        ..yellow.clone()
    };
    assert_eq!(
        solver
            .solve_until(std::slice::from_ref(&other), Some(Instant::now()))
            .unwrap(),
        [None]
    );
    let paused = solver.backend().memory_in_use();
    solver.abandon(std::slice::from_ref(&other));
    let after = solver.backend().memory_in_use();
    assert!(after < paused, "abandoning kept {paused} bytes held (now {after})");
    // Asked again, it starts over and ends as a whole solve does.
    let again = solver.solve_batch(std::slice::from_ref(&other)).unwrap();
    let whole = reference.solve_batch(std::slice::from_ref(&other)).unwrap();
    assert_eq!(bits(&again[0]), bits(&whole[0]));
}
