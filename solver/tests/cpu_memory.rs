//! The CPU backend within a host-memory limit: a batch runs in groups that
//! fit beside the tables held, the caching [`Solver`] makes room by evicting
//! tables the batch does not use, and a solve that cannot fit even then is
//! refused with one line naming the sizes, leaving the backend as it was.
//!
//! On the tiny world a solve needs 1.0 MiB (its scratch and its table; 1.4
//! against a mixture), a table holds 0.4, and the layout's data 0.2.

mod common;

use common::request;
use solver::{Backend, CpuBackend, Opponent, SolveError, SolveRequest, Solver, TableId};
use world::{Goal, Layout};

/// A backend on the tiny world that may hold `mib` MiB.
fn backend(mib: f64) -> CpuBackend {
    let mut cpu = CpuBackend::new(&Layout::builtin("tiny").unwrap(), 2).unwrap();
    cpu.set_memory_limit(Some((mib * f64::from(1 << 20)) as u64));
    cpu
}

#[test]
fn a_full_memory_evicts_unused_tables_then_refuses_in_one_line() {
    let mut solver = Solver::new(backend(1.4), usize::MAX);
    solver
        .solve_batch(&[request(Goal::WaterTree, Opponent::Uniform)])
        .unwrap();
    // The second does not fit beside the first: the first goes.
    let second = request(Goal::LogFire, Opponent::Uniform);
    solver.solve_batch(std::slice::from_ref(&second)).unwrap();
    assert_eq!(solver.stats().evicted, 1);
    // A mixture needs its input table held: nothing can go, so it is refused.
    let mixed = request(Goal::LogSaw, Opponent::Mixture(vec![(1.0, second.table_id())]));
    let refused = solver.solve_batch(&[mixed]).unwrap_err();
    let SolveError::OutOfMemory(_) = &refused else {
        panic!("{refused:?}")
    };
    let line = refused.to_string();
    assert_eq!(
        line,
        "out of memory: a solve needs 1.37 MiB of host memory; 0.59 MiB are held by 1 tables \
         and the layout: 1.96 MiB, over the 1.40 MiB limit (--memory-mib)"
    );
    // A smaller batch then runs, and the table is still held.
    solver.solve_batch(std::slice::from_ref(&second)).unwrap();
    assert_eq!(solver.stats().cached, 1);
    solver.solve_batch(&[request(Goal::LogSaw, Opponent::Uniform)]).unwrap();
}

#[test]
fn a_batch_runs_in_groups_that_fit_and_fails_whole() {
    // Room for two solves at a time beside the layout's data, not three.
    let mut cpu = backend(3.3);
    let goals = [Goal::WaterTree, Goal::LogFire, Goal::LogSaw];
    let batch: Vec<SolveRequest> = goals.map(|g| request(g, Opponent::Uniform)).to_vec();
    let jobs: Vec<(TableId, &SolveRequest)> = batch.iter().map(|r| (r.table_id(), r)).collect();
    let stats = cpu.solve_batch(&jobs).unwrap();
    assert_eq!(stats.len(), 3);
    // The same solves, one at a time, give the same tables.
    let mut alone = CpuBackend::new(&Layout::builtin("tiny").unwrap(), 2).unwrap();
    for (id, r) in &jobs {
        alone.solve_batch(&[(*id, r)]).unwrap();
        assert_eq!(alone.read_table(*id).unwrap(), cpu.read_table(*id).unwrap());
    }
    // A batch whose second group cannot fit fails whole: the first group's
    // tables are not kept.
    let mut cpu = backend(1.7);
    cpu.solve_batch(&[jobs[0]]).unwrap();
    let mixed = request(Goal::LogSaw, Opponent::Mixture(vec![(1.0, jobs[0].0)]));
    let refused = cpu.solve_batch(&[jobs[1], (mixed.table_id(), &mixed)]).unwrap_err();
    assert!(matches!(refused, SolveError::OutOfMemory(_)), "{refused:?}");
    assert_eq!(cpu.table_bytes(jobs[1].0), None);
    assert!(cpu.table_bytes(jobs[0].0).is_some());
}

#[test]
fn a_solve_larger_than_the_limit_is_refused_and_nothing_is_kept() {
    let mut solver = Solver::new(backend(0.5), usize::MAX);
    let refused = solver
        .solve_batch(&[request(Goal::WaterTree, Opponent::Uniform)])
        .unwrap_err();
    assert!(
        refused.to_string().contains(
            "a solve needs 1.04 MiB of host memory; 0.20 MiB are held by 0 tables and the layout: 1.24 MiB, \
             over the 0.50 MiB limit"
        ),
        "{refused}"
    );
    assert_eq!(solver.table_bytes(), 0);
}
