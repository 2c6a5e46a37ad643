//! The scheduler of a phase's work: items handed out to worker threads,
//! each with a solver of its own, their results taken in on the caller's
//! thread as they finish.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

use agents::SolveService;

use super::{ExperimentError, SolverFactory};

/// Runs `work` over `items` on `jobs` threads, each with its own solver, and
/// hands every result to `done` on this thread, in the order they finish.
/// Stops at the first error.
pub(super) fn for_each_parallel<I: Sync, R: Send>(
    jobs: usize,
    items: &[I],
    solvers: &SolverFactory,
    work: impl Fn(&mut dyn SolveService, &I) -> Result<R, ExperimentError> + Sync,
    mut done: impl FnMut(R) -> Result<(), ExperimentError>,
) -> Result<(), ExperimentError> {
    if items.is_empty() {
        return Ok(());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.clamp(1, items.len()))
        .build()
        .map_err(|error| ExperimentError::Jobs { jobs, error })?;
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let (send, receive) = mpsc::channel::<Result<R, ExperimentError>>();
    let mut result = Ok(());
    pool.in_place_scope(|scope| {
        for _ in 0..pool.current_num_threads() {
            let send = send.clone();
            let (next, failed, work) = (&next, &failed, &work);
            scope.spawn(move |_| {
                let mut solver = match solvers() {
                    Ok(s) => s,
                    Err(e) => {
                        let _ = send.send(Err(ExperimentError::StartSolver(e)));
                        return;
                    }
                };
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= items.len() || failed.load(Ordering::SeqCst) {
                        return;
                    }
                    let r = work(solver.as_mut(), &items[i]);
                    if r.is_err() {
                        failed.store(true, Ordering::SeqCst);
                    }
                    if send.send(r).is_err() {
                        return;
                    }
                }
            });
        }
        drop(send);
        for r in receive.iter() {
            if let Err(e) = r.and_then(&mut done) {
                failed.store(true, Ordering::SeqCst);
                if result.is_ok() {
                    result = Err(e);
                }
            }
        }
    });
    result
}
