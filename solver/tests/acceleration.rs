//! Modified policy iteration reaches plain value iteration's fixed point:
//! on the tiny and small worlds, at levels 0, 1 and 2, a solve to `tol`
//! (plain sweeps with evaluation sweeps between, from the cold start
//! `R̂/(1−γ)`) is within `γ·tol/(1−γ)` of the fixed point at every state, the
//! bound a final plain sweep with `max|ΔV| < tol` guarantees. The fixed
//! point is plain value iteration run from zero until its values no longer
//! move in f32 (`tol = 0`: plain sweeps only). Each level's two solves face
//! the same opponent: the fixed-point tables of the level below.

use solver::reward::{GAMMA, MOVE_COST};
use solver::{Backend, CpuBackend, Opponent, Reward, SolveRequest, TableId};
use world::{Goal, Layout};

const TOL: f32 = 1e-4;

fn request(robot: u8, reward: Reward, opponent: &Opponent, tol: f32, max_sweeps: u32) -> SolveRequest {
    SolveRequest {
        robot,
        reward: reward.to_f32(),
        move_cost: MOVE_COST,
        opponent: opponent.clone(),
        warm_start: None,
        tol,
        max_sweeps,
        query_states: Vec::new(),
    }
}

/// Solves `(robot, reward)` against `opponent` both ways, checks the bound,
/// and returns the fixed point's table for the level above.
fn both_ways(cpu: &mut CpuBackend, robot: u8, reward: Reward, opponent: &Opponent, label: &str) -> TableId {
    let fast = request(robot, reward, opponent, TOL, 200);
    // 0.95^500 of a value scale of 40 is below f32's resolution there.
    let plain = request(robot, reward, opponent, 0.0, 500);
    let (fast_id, plain_id) = (fast.table_id(), plain.table_id());
    let stats = cpu.solve_batch(&[(fast_id, &fast), (plain_id, &plain)]).unwrap();
    assert!(stats[0].residual < TOL, "{label}: {:?}", stats[0]);
    assert!(stats[0].evaluations > 0, "{label}: no evaluation sweeps ran");
    assert_eq!(stats[1].evaluations, 0, "{label}: a plain solve evaluated");
    assert!(
        stats[0].sweeps * 10 < stats[1].sweeps,
        "{label}: {} plain sweeps accelerated, {} plain",
        stats[0].sweeps,
        stats[1].sweeps
    );
    let (fast_values, _) = cpu.read_table(fast_id).unwrap();
    let (fixed_point, _) = cpu.read_table(plain_id).unwrap();
    // The bound, and f32 rounding at values of a few tens.
    let bound = f64::from(GAMMA * TOL / (1.0 - GAMMA)) + 1e-5;
    let worst = fast_values
        .iter()
        .zip(&fixed_point)
        .map(|(a, b)| f64::from((a - b).abs()))
        .fold(0.0, f64::max);
    assert!(
        worst <= bound,
        "{label}: {worst:e} from the fixed point, bound {bound:e}"
    );
    plain_id
}

fn levels_0_to_2(world: &str) {
    let layout = Layout::builtin(world).unwrap();
    let mut cpu = CpuBackend::new(&layout, 2).unwrap();
    let pairs = [[Goal::WaterTree, Goal::LogFire], [Goal::LogFire, Goal::LogSaw]];
    // Level 0: red's two goal pairs against a uniform yellow.
    let red: Vec<TableId> = pairs
        .iter()
        .map(|p| both_ways(&mut cpu, 1, Reward::physical(p, 1), &Opponent::Uniform, "level 0"))
        .collect();
    // Level 1: yellow against their mixture, with a social term.
    let reward = Reward::physical(&[Goal::WaterTree, Goal::LogSaw], 0) - Reward::base(Goal::LogFire, 1) * 0.4;
    let mixture = Opponent::Mixture(vec![(0.7, red[0]), (0.3, red[1])]);
    let level1 = both_ways(&mut cpu, 0, reward, &mixture, "level 1");
    // Level 2: red against yellow's level-1 policy, cooperating on its water.
    let reward = Reward::physical(&pairs[0], 1) + Reward::base(Goal::WaterTree, 0) * 0.5;
    both_ways(&mut cpu, 1, reward, &Opponent::Mixture(vec![(1.0, level1)]), "level 2");
}

#[test]
fn accelerated_solves_reach_the_fixed_point_on_the_tiny_world() {
    levels_0_to_2("tiny");
}

#[test]
fn accelerated_solves_reach_the_fixed_point_on_the_small_world() {
    levels_0_to_2("small");
}
