// The world's dynamics (docs/design.md §2) on the GPU: the same rules as
// `world::dynamics` (solo_move, clash, successor_indices), written once more
// in WGSL and cross-checked against it on every state of the tiny world.
//
// A state index is ((r0*C + r1)*C + w)*C + l; `neighbours[cell * 5 + a]` is
// the cell one action away, or -1 off the grid or into a landmark.

// A robot's move checked alone against the state at the start of the tick.
struct SoloMove {
    ok: bool,
    to: u32,
    // The object pushed (0 water, 1 log), or -1.
    pushed: i32,
    // The cell it is pushed into.
    push_to: u32,
    // What the move adds to the state index (wrapping).
    delta: u32,
}

fn no_move() -> SoloMove {
    return SoloMove(false, 0u, -1, 0u, 0u);
}

// Cells of a state: robot 0, robot 1, water, log.
fn decode(s: u32, c: u32) -> array<u32, 4> {
    return array<u32, 4>(s / (c * c * c), (s / (c * c)) % c, (s / c) % c, s % c);
}

fn solo_move(e: array<u32, 4>, c: u32, robot: u32, action: u32) -> SoloMove {
    if action == 0u {
        return no_move();
    }
    var cells = e;
    let weight = array<u32, 4>(c * c * c, c * c, c, 1u);
    let next = neighbours[cells[robot] * 5u + action];
    if next < 0 {
        return no_move();
    }
    let to = u32(next);
    if to == cells[1u - robot] {
        return no_move();
    }
    var delta = (to - cells[robot]) * weight[robot];
    var pushed = -1;
    var push_to = 0u;
    if to == cells[2] || to == cells[3] {
        let object = select(1u, 0u, to == cells[2]);
        let beyond = neighbours[to * 5u + action];
        if beyond < 0 {
            return no_move();
        }
        let b = u32(beyond);
        if b == cells[0] || b == cells[1] || b == cells[2u + (1u - object)] {
            return no_move();
        }
        pushed = i32(object);
        push_to = b;
        delta = delta + (b - to) * weight[2u + object];
    }
    return SoloMove(true, to, pushed, push_to, delta);
}

// Both robots into one cell, both pushing one object, an object pushed into
// the cell the other robot enters, or both objects into one cell.
fn clash(a: SoloMove, b: SoloMove) -> bool {
    let both_push = a.pushed >= 0 && b.pushed >= 0;
    let same_object = both_push && (a.pushed == b.pushed || a.push_to == b.push_to);
    let a_into_b = a.pushed >= 0 && a.push_to == b.to;
    let b_into_a = b.pushed >= 0 && b.push_to == a.to;
    return a.to == b.to || same_object || a_into_b || b_into_a;
}

// The successors of joint action (a0, a1) from `s`: the one outcome twice, or
// robot 0's move alone then robot 1's.
fn successors(s: u32, c: u32, a0: u32, a1: u32) -> vec2<u32> {
    let e = decode(s, c);
    let m0 = solo_move(e, c, 0u, a0);
    let m1 = solo_move(e, c, 1u, a1);
    if m0.ok && m1.ok && clash(m0, m1) {
        return vec2<u32>(s + m0.delta, s + m1.delta);
    }
    let d = select(0u, m0.delta, m0.ok) + select(0u, m1.delta, m1.ok);
    return vec2<u32>(s + d, s + d);
}
