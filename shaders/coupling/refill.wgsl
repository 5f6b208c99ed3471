//! The refill of the bodies' φ hole (docs/COUPLING.md, "The refill of the bodies' φ hole"), the
//! twin of `coupling::refill::refill`: after `fraction` and `prepare`, in a case with a free
//! surface, per body the water hidden in its cells (φ > 1 − α_p) moves into the air its hole
//! left in its cut cells and next to them (φ < 1 − α_p).
//!
//! * `reach_cells` (per cell; r `owner`; w `reach`): the cell's owner, else the owner of the
//!   first owned cell among its 26 neighbours (z, then y, then x from −1 to 1; periodic axes
//!   wrap), else NO_OWNER.
//! * `shut_cells` (per cell; r `reach`, `solid`, `phi`; w `shut`): for a cell in a body's
//!   reach, 1 when a cell within REFILL_AIR_REACH (each axis) is real air (in no reach, not a
//!   static solid, φ < REFILL_AIR_PHI): such a cell gets no water.
//! * `body_sums` (one workgroup per body; r `body_c` (its box), `reach`, `shut`, `alpha_p`,
//!   `solid`, `phi`; w `body_fill`): over the open cells of the body's reach in its box widened
//!   by one cell, the hidden water Σ max(0, φ − free) and the air of the cells not shut,
//!   Σ max(0, free − φ), free = 1 − α_p. Each thread sums a fixed strided subset in order,
//!   then a fixed tree: deterministic, no atomics.
//! * `apply` (per cell; r `reach`, `shut`, `alpha_p`, `solid`, `body_fill`; rw `phi`): with
//!   T = min(hidden, air) of the cell's body, a cell with φ > free loses (φ − free) T/hidden,
//!   one not shut with φ < free gains (free − φ) T/air. The fluid's ghost fill of φ runs next.

@group(0) @binding(0) var<uniform> coupling: CouplingParams;
@group(0) @binding(1) var<storage, read> body_c: array<BodyCoupling>;
@group(0) @binding(2) var<storage, read> alpha_p: array<f32>;
@group(0) @binding(3) var<storage, read> owner: array<u32>;
/// Static solid fraction α_s of the fluid per cell (compact); ≥ ½: a solid cell.
@group(0) @binding(4) var<storage, read> solid: array<f32>;
/// Padded water fraction φ of the fluid (the whole cell's).
@group(0) @binding(5) var<storage, read_write> phi: array<f32>;
/// Per cell (compact): the body whose reach it is in, NO_OWNER where none.
@group(0) @binding(6) var<storage, read_write> reach: array<u32>;
/// Per cell (compact): 1 when real air is within REFILL_AIR_REACH (cells in a reach only).
@group(0) @binding(7) var<storage, read_write> shut: array<u32>;
/// Per body: the hidden water and the open air of its reach, in cell volumes.
@group(0) @binding(8) var<storage, read_write> body_fill: array<BodyRefill>;

/// Padded index of cell t (interior, no wrap) in the fluid's cell layout.
fn padded_cell(t: vec3<i32>) -> u32 {
    let g = i32(coupling.periodic.w);
    let np = vec3<i32>(coupling.cells.xyz) + vec3<i32>(2 * g);
    return u32(((t.z + g) * np.y + (t.y + g)) * np.x + (t.x + g));
}

/// The cell triple of compact cell i.
fn triple(i: u32) -> vec3<i32> {
    let n = coupling.cells.xyz;
    return vec3<i32>(vec3<u32>(i % n.x, (i / n.x) % n.y, i / (n.x * n.y)));
}

fn phi_of(ci: u32) -> f32 {
    return phi[padded_cell(triple(ci))];
}

@compute @workgroup_size(WG)
fn reach_cells(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let ci = linear_index(gid, nwg);
    if (ci >= coupling.cells.w) {
        return;
    }
    var r = owner[ci];
    if (r == NO_OWNER) {
        let t = triple(ci);
        for (var dk = -1; dk <= 1 && r == NO_OWNER; dk = dk + 1) {
            for (var dj = -1; dj <= 1 && r == NO_OWNER; dj = dj + 1) {
                for (var di = -1; di <= 1 && r == NO_OWNER; di = di + 1) {
                    let q = cell_at(t + vec3<i32>(di, dj, dk));
                    if (q >= 0) {
                        r = owner[u32(q)];
                    }
                }
            }
        }
    }
    reach[ci] = r;
}

/// Whether compact cell q is real air (module doc).
fn real_air(q: u32) -> bool {
    return reach[q] == NO_OWNER && solid[q] < 0.5 && phi_of(q) < REFILL_AIR_PHI;
}

@compute @workgroup_size(WG)
fn shut_cells(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let ci = linear_index(gid, nwg);
    if (ci >= coupling.cells.w) {
        return;
    }
    var hit = false;
    if (reach[ci] != NO_OWNER) {
        let t = triple(ci);
        let r = i32(REFILL_AIR_REACH);
        for (var dk = -r; dk <= r && !hit; dk = dk + 1) {
            for (var dj = -r; dj <= r && !hit; dj = dj + 1) {
                for (var di = -r; di <= r && !hit; di = di + 1) {
                    let q = cell_at(t + vec3<i32>(di, dj, dk));
                    hit = q >= 0 && real_air(u32(q));
                }
            }
        }
    }
    shut[ci] = select(0u, 1u, hit);
}

var<workgroup> part2: array<vec2<f32>, WG>;

@compute @workgroup_size(WG)
fn body_sums(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let b = wid.x + wid.y * nwg.x;
    let valid = b < coupling.n_bodies;
    var acc = vec2<f32>(0.0);
    var bc: BodyCoupling;
    if (valid) {
        bc = body_c[b];
    }
    if (valid && bc.box_lo.w != 0) {
        // Cells lo − 1 ..= hi + 1 (the reach); one period at most on periodic axes.
        let bx = widened_box(bc, vec3<i32>(0));
        let count = box_count(bx);
        for (var f = lid; f < count; f = f + WG) {
            let q = cell_at(box_triple(bx, f));
            if (q < 0) {
                continue;
            }
            let ci = u32(q);
            if (reach[ci] != b || solid[ci] >= 0.5) {
                continue;
            }
            let free = 1.0 - alpha_p[ci];
            let p = phi_of(ci);
            acc.x = acc.x + max(p - free, 0.0);
            if (shut[ci] == 0u) {
                acc.y = acc.y + max(free - p, 0.0);
            }
        }
    }
    part2[lid] = acc;
    workgroupBarrier();
    for (var stride = WG / 2u; stride > 0u; stride = stride / 2u) {
        if (lid < stride) {
            part2[lid] = part2[lid] + part2[lid + stride];
        }
        workgroupBarrier();
    }
    if (lid == 0u && valid) {
        body_fill[b] = BodyRefill(part2[0].x, part2[0].y);
    }
}

@compute @workgroup_size(WG)
fn apply(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let ci = linear_index(gid, nwg);
    if (ci >= coupling.cells.w) {
        return;
    }
    let b = reach[ci];
    if (b == NO_OWNER || solid[ci] >= 0.5) {
        return;
    }
    let fill = body_fill[b];
    let moved = min(fill.hidden, fill.air);
    if (moved <= 0.0) {
        return;
    }
    let free = 1.0 - alpha_p[ci];
    let pi = padded_cell(triple(ci));
    let p = phi[pi];
    if (p > free) {
        phi[pi] = p - (p - free) * (moved / fill.hidden);
    } else if (p < free && shut[ci] == 0u) {
        phi[pi] = p + (free - p) * (moved / fill.air);
    }
}
