// Value iteration (docs/design.md §7) on the GPU, one valid state per thread, in
// the CPU backend's order of operations and with its schedule (modified
// policy iteration, `solver::backend::evaluations_between_sweeps`): Jacobi
// sweeps over U = R̂ + γV, plain sweeps (every action; the greedy one is
// recorded) with evaluation sweeps (the recorded action only) between,
// stopping at the first plain sweep whose residual is below the tolerance. A
// submission holds several plain sweeps, each with a residual slot; every
// dispatch first checks whether the plain sweep before it already converged
// and, if so, does nothing, so the sweep counts are the CPU's.
//
// Tables larger than a binding are processed slice by slice: `valid`,
// `values`, `psi` and `out` then hold one slice's positions, and `u` a window
// of the dense states from `params.u_base` that holds all their successors.

struct Params {
    cells: u32,
    count: u32,
    row: u32,
    robot: u32,
    move_cost: f32,
    gamma: f32,
    // 1: the other robot acts uniformly; 0: `psi` holds its distribution.
    uniform: u32,
    // The residual slot a plain sweep writes.
    slot: u32,
    tol: f32,
    weight: f32,
    beta: f32,
    // Always 0, but unknown to the compiler: see `keep`.
    opaque_zero: u32,
    // The dense state `u[0]` holds: U is bound as a window (see `Slice`).
    u_base: u32,
    // 1 + the residual slot whose convergence ends this dispatch's work (0: none).
    check: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> neighbours: array<i32>;
@group(0) @binding(2) var<storage, read> valid: array<u32>;
@group(0) @binding(3) var<storage, read_write> u: array<f32>;
@group(0) @binding(4) var<storage, read_write> values: array<f32>;
@group(0) @binding(5) var<storage, read_write> psi: array<f32>;
@group(0) @binding(6) var<storage, read_write> residual: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> out: array<f32>;
// The greedy action of the last plain sweep, per state.
@group(0) @binding(8) var<storage, read_write> actions: array<u32>;

fn thread(id: vec3<u32>) -> u32 {
    return id.x + id.y * params.row;
}

// Whether the plain sweep before this dispatch already converged.
fn converged() -> bool {
    return params.check > 0u && bitcast<f32>(atomicLoad(&residual[params.check - 1u])) < params.tol;
}

fn u_at(s: u32) -> f32 {
    return u[s - params.u_base];
}

fn psi_at(pos: u32, a: u32) -> f32 {
    if params.uniform == 1u {
        return 0.2;
    }
    return psi[pos * 5u + a];
}

// Σ_j ψ_j exactly, as (mass, mass_err), as `solver::bellman::opponent_mass`.
fn opponent_mass(pos: u32) -> vec2<f32> {
    var mass = 0.0;
    var mass_err = 0.0;
    for (var aj = 0u; aj < 5u; aj++) {
        let sum = two_sum(mass, psi_at(pos, aj));
        mass = sum.x;
        mass_err = mass_err + sum.y;
    }
    return vec2<f32>(mass, mass_err);
}

// Q(s, ai) of the planning robot, as `solver::bellman::q_value`: the same
// f32 operations in the same order (r · Σψ formed exactly, plus the small
// differences Σ ψ_j (m_j − r)).
fn q_action(pos: u32, ai: u32, mass: vec2<f32>) -> f32 {
    let s = valid[pos];
    let r = expected(s, ai, 0u).x;
    var small = 0.0;
    for (var aj = 0u; aj < 5u; aj++) {
        let p = psi_at(pos, aj);
        let m = expected(s, ai, aj);
        small = small + (keep(p * (m.x - r)) + keep(p * m.y));
    }
    let t = two_product(r, mass.x);
    let last = two_sum(t.x, -select(params.move_cost, 0.0, ai == 0u));
    return last.x + (last.y + (t.y + (keep(r * mass.y) + small)));
}

// Q(s, ·), as `solver::bellman::q_values`.
fn q_values(pos: u32) -> array<f32, 5> {
    let mass = opponent_mass(pos);
    var q: array<f32, 5>;
    for (var ai = 0u; ai < 5u; ai++) {
        q[ai] = q_action(pos, ai, mass);
    }
    return q;
}

// The mean U after the planning robot's `ai` and the other's `aj`, exactly,
// as (m, m_err).
fn expected(s: u32, ai: u32, aj: u32) -> vec2<f32> {
    var pair: vec2<u32>;
    if params.robot == 0u {
        pair = successors(s, params.cells, ai, aj);
    } else {
        pair = successors(s, params.cells, aj, ai);
    }
    if pair.x == pair.y {
        return vec2<f32>(u_at(pair.x), 0.0);
    }
    let sum = two_sum(u_at(pair.x), u_at(pair.y));
    return vec2<f32>(0.5 * sum.x, 0.5 * sum.y);
}

// x, as a value the shader compiler cannot see into. WGSL lets a compiler
// simplify (a + b) - a to b, or fuse a * b + c into one rounding; either breaks
// the error-free transformations and the bit-for-bit match with the CPU. An
// xor with a uniform zero stops both and costs one integer operation.
fn keep(x: f32) -> f32 {
    return bitcast<f32>(bitcast<u32>(x) ^ params.opaque_zero);
}

// (s, e) with s + e = a + b exactly (Knuth's TwoSum).
fn two_sum(a: f32, b: f32) -> vec2<f32> {
    let s = keep(a + b);
    let b_virtual = keep(s - a);
    let a_virtual = keep(s - b_virtual);
    return vec2<f32>(s, (a - a_virtual) + (b - b_virtual));
}

// a = hi + lo, at most 12 significant bits in each.
fn split(a: f32) -> vec2<f32> {
    let hi = bitcast<f32>(bitcast<u32>(a) & 0xfffff000u);
    return vec2<f32>(hi, a - hi);
}

// (p, e) with p + e = a · b exactly (Dekker's TwoProduct).
fn two_product(a: f32, b: f32) -> vec2<f32> {
    let p = keep(a * b);
    let x = split(a);
    let y = split(b);
    return vec2<f32>(p, ((x.x * y.x - p) + x.x * y.y + x.y * y.x) + x.y * y.y);
}

// exp(x) for x <= 0, as `solver::bellman::exp_nonpositive` (constants by bits).
fn exp_nonpositive(x: f32) -> f32 {
    if x < -80.0 {
        return 0.0;
    }
    let k = round(x * bitcast<f32>(0x3fb8aa3bu));
    let r = (x - k * 0.693359375) - keep(k * bitcast<f32>(0xb95e8083u));
    var p = bitcast<f32>(0x39506968u);
    p = keep(p * r) + bitcast<f32>(0x3ab743ceu);
    p = keep(p * r) + bitcast<f32>(0x3c088908u);
    p = keep(p * r) + bitcast<f32>(0x3d2aa9c1u);
    p = keep(p * r) + bitcast<f32>(0x3e2aaaaau);
    p = keep(p * r) + 0.5;
    let e = keep(keep(p * (r * r)) + r) + 1.0;
    return e * bitcast<f32>(u32(i32(k) + 127) << 23u);
}

fn max_q(q: array<f32, 5>) -> f32 {
    var m = q[0];
    for (var a = 1u; a < 5u; a++) {
        m = max(m, q[a]);
    }
    return m;
}

// U = R̂ + γV at every valid state (`out` holds R̂ by position).
@compute @workgroup_size(64)
fn fill_u(@builtin(global_invocation_id) id: vec3<u32>) {
    let pos = thread(id);
    if pos >= params.count || converged() {
        return;
    }
    u[valid[pos] - params.u_base] = out[pos] + keep(params.gamma * values[pos]);
}

// The greedy action of q, the lowest index among ties (`solver::bellman::argmax`).
fn argmax(q: array<f32, 5>) -> u32 {
    var best = 0u;
    for (var a = 1u; a < 5u; a++) {
        if q[a] > q[best] {
            best = a;
        }
    }
    return best;
}

// One plain Jacobi sweep: V = Q at the greedy action, which is recorded; the
// residual is max|ΔV| (non-negative floats order as their bits).
@compute @workgroup_size(64)
fn sweep(@builtin(global_invocation_id) id: vec3<u32>) {
    let pos = thread(id);
    if pos >= params.count {
        return;
    }
    if converged() {
        // Carry the converged residual on, so later slots read as converged too.
        if pos == 0u {
            atomicMax(&residual[params.slot], atomicLoad(&residual[params.check - 1u]));
        }
        return;
    }
    let q = q_values(pos);
    let best = argmax(q);
    let v = q[best];
    let old = values[pos];
    values[pos] = v;
    actions[pos] = best;
    atomicMax(&residual[params.slot], bitcast<u32>(abs(v - old)));
}

// One evaluation sweep: V = Q at the recorded action.
@compute @workgroup_size(64)
fn evaluate(@builtin(global_invocation_id) id: vec3<u32>) {
    let pos = thread(id);
    if pos >= params.count || converged() {
        return;
    }
    values[pos] = q_action(pos, actions[pos], opponent_mass(pos));
}

// psi += weight · policy (policy in `out`), one mixture term at a time, in order.
@compute @workgroup_size(64)
fn mix(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = thread(id);
    if i >= params.count * 5u {
        return;
    }
    psi[i] = psi[i] + keep(params.weight * out[i]);
}

// The Boltzmann policy of the current U, into `out` (five per state).
@compute @workgroup_size(64)
fn policy(@builtin(global_invocation_id) id: vec3<u32>) {
    let pos = thread(id);
    if pos >= params.count {
        return;
    }
    let q = q_values(pos);
    let top = max_q(q);
    var e: array<f32, 5>;
    var total = 0.0;
    for (var a = 0u; a < 5u; a++) {
        e[a] = exp_nonpositive(keep(params.beta * (q[a] - top)));
        total = total + e[a];
    }
    for (var a = 0u; a < 5u; a++) {
        out[pos * 5u + a] = e[a] / total;
    }
}
