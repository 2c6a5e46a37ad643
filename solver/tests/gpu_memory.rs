//! The wgpu backend within a device-memory limit: a solve that would exceed
//! it is refused with one line, and the caching [`Solver`] makes room by
//! evicting the tables the batch does not use.

mod common;

use common::request;
use solver::DeviceBudget;
use solver::gpu::{Gpu, WgpuBackend};
use solver::{Opponent, SolveError, Solver};
use world::{Goal, Layout};

/// A solver on the tiny world whose backend may hold `mib` MiB.
fn solver(mib: f64) -> Option<Solver<WgpuBackend>> {
    let gpu = match Gpu::open() {
        Ok(gpu) => gpu,
        Err(e) if std::env::var("LSMDP_REQUIRE_GPU").as_deref() == Ok("1") => panic!("LSMDP_REQUIRE_GPU=1 and {e}"),
        Err(e) => {
            eprintln!("skipped: {e} (LSMDP_REQUIRE_GPU=1 makes this a failure)");
            return None;
        }
    };
    let budget = DeviceBudget {
        binding_bytes: None,
        memory_bytes: Some((mib * f64::from(1 << 20)) as u64),
    };
    let backend = WgpuBackend::new(&Layout::builtin("tiny").unwrap(), gpu, budget).unwrap();
    Some(Solver::new(backend, usize::MAX))
}

#[test]
fn a_full_device_evicts_unused_tables_then_refuses_in_one_line() {
    // A tiny-world solve needs 0.8 MiB (1.1 against a mixture); a table holds 0.4.
    let Some(mut solver) = solver(1.2) else { return };
    let first = request(Goal::WaterTree, Opponent::Uniform);
    solver.solve_batch(std::slice::from_ref(&first)).unwrap();
    // The second does not fit beside the first: the first goes.
    solver
        .solve_batch(&[request(Goal::LogFire, Opponent::Uniform)])
        .unwrap();
    assert_eq!(solver.stats().evicted, 1);
    assert!(solver.backend().memory_in_use() < 1 << 20);
    // A mixture needs its input table held: nothing can go, so it is refused.
    let mixed = request(
        Goal::LogSaw,
        Opponent::Mixture(vec![(1.0, request(Goal::LogFire, Opponent::Uniform).table_id())]),
    );
    let refused = solver.solve_batch(&[mixed]).unwrap_err();
    let SolveError::OutOfMemory(_) = &refused else {
        panic!("{refused:?}")
    };
    let line = refused.to_string();
    assert!(
        line.starts_with(
            "out of memory: a solve needs 1.10 MiB of device memory; 0.46 MiB are held by 1 tables and the layout: \
             1.56 MiB, over the 1.20 MiB limit (--gpu-memory-mib)"
        ),
        "{line}"
    );
    assert!(!line.contains('\n'));
    // The solver still works, and still holds the table.
    solver
        .solve_batch(&[request(Goal::LogFire, Opponent::Uniform)])
        .unwrap();
    assert_eq!(solver.stats().cached, 1);
}

#[test]
fn a_solve_larger_than_the_device_is_refused_and_nothing_is_kept() {
    let Some(mut solver) = solver(0.5) else { return };
    let refused = solver
        .solve_batch(&[request(Goal::WaterTree, Opponent::Uniform)])
        .unwrap_err();
    assert!(
        refused.to_string().contains(
            "a solve needs 0.77 MiB of device memory; 0.07 MiB are held by 0 tables and the layout: 0.84 MiB, \
             over the 0.50 MiB limit"
        ),
        "{refused}"
    );
    assert_eq!(solver.table_bytes(), 0);
}
