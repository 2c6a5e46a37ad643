//! The wgpu backend's tables equal the CPU backend's bit for bit, on lavapipe
//! or a real GPU: cold and warm solves, uniform and mixed opponents, levels 0,
//! 1 and 2, tiny and small worlds, stopping at the planner's tolerance (equal
//! residuals stop both after the same plain sweep), with the same modified
//! policy iteration (the same evaluation sweeps between). Both backends do the same f32
//! operations in the same order (`solver::bellman`), so any difference is a
//! bug: a kernel out of step with the Rust, or a shader compiler rewriting
//! arithmetic that `vi.wgsl`'s `keep` should have fenced off.

use solver::DeviceBudget;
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

fn request(robot: u8, reward: Reward, opponent: Opponent, warm_start: Option<TableId>, tol: f32) -> SolveRequest {
    SolveRequest {
        robot,
        reward: reward.to_f32(),
        move_cost: MOVE_COST,
        opponent,
        warm_start,
        tol,
        max_sweeps: 200,
        query_states: Vec::new(),
    }
}

/// Solves `r` on both backends and compares the tables and answers.
fn both(cpu: &mut CpuBackend, gpu: &mut WgpuBackend, r: &SolveRequest, label: &str) -> TableId {
    let id = r.table_id();
    let a = cpu.solve_batch(&[(id, r)]).unwrap()[0];
    let b = gpu.solve_batch(&[(id, r)]).unwrap()[0];
    assert_eq!(
        (a.sweeps, a.evaluations, a.residual.to_bits()),
        (b.sweeps, b.evaluations, b.residual.to_bits()),
        "{label}: sweeps, evaluations and residual"
    );
    assert!(
        a.sweeps > 1 && a.sweeps < r.max_sweeps && a.evaluations > 0,
        "{label}: converged in {} sweeps and {} evaluations",
        a.sweeps,
        a.evaluations
    );
    let (va, pa) = cpu.read_table(id).unwrap();
    let (vb, pb) = gpu.read_table(id).unwrap();
    same_bits(&format!("{label}: values"), &va, &vb);
    same_bits(&format!("{label}: policies"), &pa, &pb);
    // Q and policy at a few states, as a robot asks for them.
    let states: Vec<u32> = cpu.model().valid().iter().step_by(997).copied().collect();
    let (qa, ya) = cpu.query(id, r, &states).unwrap();
    let (qb, yb) = gpu.query(id, r, &states).unwrap();
    same_bits(&format!("{label}: query Q"), qa.as_flattened(), qb.as_flattened());
    same_bits(&format!("{label}: query policy"), ya.as_flattened(), yb.as_flattened());
    id
}

/// Asserts two tables are equal bit for bit, saying how far apart they are if not.
fn same_bits(label: &str, cpu: &[f32], gpu: &[f32]) {
    assert_eq!(cpu.len(), gpu.len(), "{label}: lengths");
    let differ = cpu.iter().zip(gpu).filter(|(x, y)| x.to_bits() != y.to_bits()).count();
    let worst = cpu.iter().zip(gpu).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
    assert!(
        differ == 0,
        "{label}: {differ} of {} entries differ, by up to {worst:e}",
        cpu.len()
    );
}

/// Levels 0, 1 and 2 on world `name`, the wgpu backend binding at most
/// `binding_bytes` at once; returns how many slices it ran in.
fn parity_on(name: &str, tol: f32, binding_bytes: Option<u64>) -> usize {
    let Some(gpu) = gpu() else { return 0 };
    let layout = Layout::builtin(name).unwrap();
    let mut cpu = CpuBackend::new(&layout, 2).unwrap();
    let budget = DeviceBudget {
        binding_bytes,
        memory_bytes: None,
    };
    let mut wgpu = WgpuBackend::new(&layout, gpu, budget).unwrap();
    // Level 0: red's two goal pairs against a uniform yellow.
    let pairs = [[Goal::WaterTree, Goal::LogFire], [Goal::LogFire, Goal::LogSaw]];
    let red: Vec<TableId> = pairs
        .iter()
        .map(|p| {
            both(
                &mut cpu,
                &mut wgpu,
                &request(1, Reward::physical(p, 1), Opponent::Uniform, None, tol),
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
        &request(0, reward, mixture.clone(), None, tol),
        "level 1",
    );
    // Level 2: red against a mixture of yellow's level-1 table, warm-started.
    let level2 = Opponent::Mixture(vec![(1.0, level1)]);
    let warm = request(
        1,
        Reward::physical(&pairs[0], 1) + Reward::base(Goal::WaterTree, 0) * 0.5,
        level2,
        Some(red[0]),
        tol,
    );
    both(&mut cpu, &mut wgpu, &warm, "level 2, warm start");
    wgpu.slices()
}

#[test]
fn wgpu_tables_equal_cpu_tables_on_the_tiny_world() {
    assert_eq!(parity_on("tiny", 1e-4, None), 1);
}

#[test]
fn tables_split_across_many_bindings_equal_cpu_tables() {
    // 192 KiB bindings cut the tiny world's tables into slices, each with its
    // own window of U: the paper world's case on lavapipe, made small.
    let slices = parity_on("tiny", 1e-4, Some(192 << 10));
    assert!(slices > 4 || gpu().is_none(), "{slices} slices");
}

#[test]
fn wgpu_tables_equal_cpu_tables_on_the_small_world() {
    // A looser tolerance than the planner's keeps the test short on lavapipe.
    parity_on("small", 0.1, None);
}

#[test]
fn a_batch_of_solves_run_together_equals_the_cpu() {
    let Some(gpu) = gpu() else { return };
    let layout = Layout::builtin("tiny").unwrap();
    let mut cpu = CpuBackend::new(&layout, 2).unwrap();
    let mut wgpu = WgpuBackend::new(&layout, gpu, DeviceBudget::default()).unwrap();
    let first = request(1, Reward::physical(&[Goal::LogFire], 1), Opponent::Uniform, None, 1e-4);
    let id = both(&mut cpu, &mut wgpu, &first, "the table the batch reads");
    // Independent solves of different lengths in one batch: cold, warm, mixed.
    let batch = [
        request(
            0,
            Reward::physical(&[Goal::WaterTree], 0),
            Opponent::Uniform,
            None,
            1e-4,
        ),
        request(
            1,
            Reward::physical(&[Goal::LogSaw], 1),
            Opponent::Uniform,
            Some(id),
            1e-2,
        ),
        request(
            0,
            Reward::physical(&[Goal::LogSaw], 0),
            Opponent::Mixture(vec![(1.0, id)]),
            None,
            1e-3,
        ),
        // Stopped by the sweep cap, across submissions: no evaluations after the last.
        SolveRequest {
            max_sweeps: 6,
            ..request(
                1,
                Reward::physical(&[Goal::WaterTree], 1),
                Opponent::Uniform,
                None,
                1e-6,
            )
        },
    ];
    let jobs: Vec<(TableId, &SolveRequest)> = batch.iter().map(|r| (r.table_id(), r)).collect();
    let a = cpu.solve_batch(&jobs).unwrap();
    let b = wgpu.solve_batch(&jobs).unwrap();
    assert_eq!(a, b, "sweeps, evaluations and residuals");
    assert_eq!((a[3].sweeps, a[3].evaluations), (6, 5 * 16), "{:?}", a[3]);
    for (k, (id, _)) in jobs.iter().enumerate() {
        let (va, pa) = cpu.read_table(*id).unwrap();
        let (vb, pb) = wgpu.read_table(*id).unwrap();
        same_bits(&format!("batch job {k}: values"), &va, &vb);
        same_bits(&format!("batch job {k}: policies"), &pa, &pb);
    }
}
