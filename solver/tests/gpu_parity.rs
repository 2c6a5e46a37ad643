//! The wgpu backend's tables equal the CPU backend's, on lavapipe or a real
//! GPU: cold and warm solves, uniform and mixed opponents, tiny and small
//! worlds, 60 sweeps each. Values within 1e-5 of the value scale (the CPU
//! accumulates each backup in f64, the GPU in f32), policies within what that
//! allows through the Boltzmann policy (β/4 times as much).

use solver::gpu::{Gpu, WgpuBackend};
use solver::reward::MOVE_COST;
use solver::{Backend, CpuBackend, Opponent, Reward, SolveRequest, TableId};
use world::{Goal, Layout};

fn gpu() -> Option<Gpu> {
    match Gpu::open() {
        Ok(gpu) => Some(gpu),
        Err(e) if std::env::var("LSMDP_REQUIRE_GPU").as_deref() == Ok("1") => panic!("LSMDP_REQUIRE_GPU=1 and {e}"),
        Err(e) => {
            eprintln!("skipped: {e} (LSMDP_REQUIRE_GPU=1 makes this a failure)");
            None
        }
    }
}

fn request(robot: u8, reward: Reward, opponent: Opponent, warm_start: Option<TableId>) -> SolveRequest {
    SolveRequest {
        robot,
        reward: reward.to_f32(),
        move_cost: MOVE_COST,
        opponent,
        warm_start,
        // A fixed number of sweeps: stopping at a tolerance, a residual right at
        // it may stop one backend a sweep before the other.
        tol: 0.0,
        max_sweeps: 60,
        query_states: Vec::new(),
    }
}

/// Solves `r` on both backends and compares the tables.
fn both(cpu: &mut CpuBackend, gpu: &mut WgpuBackend, r: &SolveRequest, label: &str) -> TableId {
    let id = r.table_id();
    let a = cpu.solve_batch(&[(id, r)]).unwrap()[0];
    let b = gpu.solve_batch(&[(id, r)]).unwrap()[0];
    assert_eq!((a.sweeps, b.sweeps), (60, 60), "{label}: sweeps");
    let (va, pa) = cpu.read_table(id).unwrap();
    let (vb, pb) = gpu.read_table(id).unwrap();
    let scale = va.iter().fold(1.0f32, |m, v| m.max(v.abs()));
    let worst = va.iter().zip(&vb).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
    assert!(
        worst <= 1e-5 * scale,
        "{label}: values differ by {worst} at scale {scale}"
    );
    let worst = pa.iter().zip(&pb).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
    // ψ ∝ exp(βQ): a difference dQ in Q moves ψ by at most β·dQ/4.
    let bound = solver::reward::BETA / 4.0 * 1e-5 * scale;
    assert!(worst <= bound, "{label}: policies differ by {worst} (bound {bound})");
    // Q and policy at a few states, as a robot asks for them.
    let states: Vec<u32> = cpu.model().valid().iter().step_by(997).copied().collect();
    let (qa, _) = cpu.query(id, r, &states).unwrap();
    let (qb, _) = gpu.query(id, r, &states).unwrap();
    for (x, y) in qa.iter().flatten().zip(qb.iter().flatten()) {
        assert!((x - y).abs() <= 1e-5 * scale, "{label}: query Q {x} vs {y}");
    }
    id
}

fn parity_on(name: &str) {
    let Some(gpu) = gpu() else { return };
    let layout = Layout::builtin(name).unwrap();
    let mut cpu = CpuBackend::new(&layout, 2).unwrap();
    let mut wgpu = WgpuBackend::new(&layout, gpu).unwrap();
    // Level 0: red's two goal pairs against a uniform yellow.
    let pairs = [[Goal::WaterTree, Goal::LogFire], [Goal::LogFire, Goal::LogSaw]];
    let red: Vec<TableId> = pairs
        .iter()
        .map(|p| {
            both(
                &mut cpu,
                &mut wgpu,
                &request(1, Reward::physical(p, 1), Opponent::Uniform, None),
                "level 0",
            )
        })
        .collect();
    // Level 1: yellow against the mixture, with a social term.
    let mixture = Opponent::Mixture(vec![(0.7, red[0]), (0.3, red[1])]);
    let reward = Reward::physical(&[Goal::WaterTree, Goal::LogSaw], 0) - Reward::base(Goal::LogFire, 1) * 0.4;
    let level1 = both(
        &mut cpu,
        &mut wgpu,
        &request(0, reward, mixture.clone(), None),
        "level 1",
    );
    // Level 2: red against a mixture of yellow's level-1 table, warm-started.
    let level2 = Opponent::Mixture(vec![(1.0, level1)]);
    let warm = request(
        1,
        Reward::physical(&pairs[0], 1) + Reward::base(Goal::WaterTree, 0) * 0.5,
        level2,
        Some(red[0]),
    );
    both(&mut cpu, &mut wgpu, &warm, "level 2, warm start");
}

#[test]
fn wgpu_tables_equal_cpu_tables_on_the_tiny_world() {
    parity_on("tiny");
}

#[test]
fn wgpu_tables_equal_cpu_tables_on_the_small_world() {
    parity_on("small");
}
