//! The world's dynamics in WGSL agree with `world::successor_indices` on every
//! valid state of the tiny and small worlds. Needs a wgpu adapter (lavapipe
//! will do): with `LSMDP_REQUIRE_GPU=1`, as `.ci/run` sets, a missing adapter
//! fails the test instead of skipping it.

use solver::gpu::{Gpu, dispatch_size, successors};
use world::{Layout, successor_indices};

fn gpu() -> Option<Gpu> {
    match Gpu::open() {
        Ok(gpu) => Some(gpu),
        Err(e) if std::env::var("LSMDP_REQUIRE_GPU").as_deref() == Ok("1") => {
            panic!("LSMDP_REQUIRE_GPU=1 and {e}")
        }
        Err(e) => {
            eprintln!("skipped: {e} (LSMDP_REQUIRE_GPU=1 makes this a failure)");
            None
        }
    }
}

fn check_every_state(name: &str) {
    let Some(gpu) = gpu() else { return };
    let layout = Layout::builtin(name).unwrap();
    let states: Vec<u32> = (0..layout.num_states())
        .filter(|&s| layout.is_valid(&layout.state(s)))
        .collect();
    let on_gpu = successors(&gpu, &layout, &states).unwrap();
    assert_eq!(on_gpu.len(), states.len());
    for (&s, got) in states.iter().zip(&on_gpu) {
        let want = successor_indices(&layout, s);
        assert_eq!(
            *got,
            want,
            "{name}: state {:?} on {}",
            layout.state_xy(&layout.state(s)),
            gpu.describe()
        );
    }
}

#[test]
fn wgsl_dynamics_match_rust_on_every_tiny_state() {
    check_every_state("tiny");
}

#[test]
fn wgsl_dynamics_match_rust_on_every_small_state() {
    check_every_state("small");
}

#[test]
fn large_dispatches_use_the_second_dimension() {
    assert_eq!(dispatch_size(64 * 10, 65535), (10, 1, 640));
    assert_eq!(dispatch_size(64 * 70_000, 65535), (65535, 2, 65535 * 64));
    assert_eq!(dispatch_size(0, 65535), (1, 1, 64));
}
