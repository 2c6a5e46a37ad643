// Writes the 25 joint actions' successor pairs of each listed state: the entry
// point that checks the WGSL dynamics against the Rust ones.

struct Params {
    cells: u32,
    count: u32,
    // Threads per row of the 2-D dispatch (dispatches above 65535 groups).
    row: u32,
    pad: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> neighbours: array<i32>;
@group(0) @binding(2) var<storage, read> states: array<u32>;
@group(0) @binding(3) var<storage, read_write> out: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x + id.y * params.row;
    if i >= params.count {
        return;
    }
    let s = states[i];
    for (var a0 = 0u; a0 < 5u; a0++) {
        for (var a1 = 0u; a1 < 5u; a1++) {
            let pair = successors(s, params.cells, a0, a1);
            let k = (i * 25u + a0 * 5u + a1) * 2u;
            out[k] = pair.x;
            out[k + 1u] = pair.y;
        }
    }
}
