//! Cell helpers shared by the coupling kernels that walk a body's cells (`rigid.wgsl`,
//! `refill.wgsl`; they declare the `coupling` uniform): the compact index of a cell triple and
//! a body's cell box widened by one cell.

/// Compact index of cell triple t (periodic axes wrap; -1 past a non-periodic side).
fn cell_at(t: vec3<i32>) -> i32 {
    var w = t;
    let n = vec3<i32>(coupling.cells.xyz);
    for (var a = 0u; a < 3u; a = a + 1u) {
        if (coupling.periodic[a] != 0u) {
            w[a] = ((t[a] % n[a]) + n[a]) % n[a];
        }
        if (w[a] < 0 || w[a] >= n[a]) {
            return -1;
        }
    }
    return (w.z * n.y + w.y) * n.x + w.x;
}

/// A box of triples: its lowest triple and its extents.
struct TripleBox {
    lo: vec3<i32>,
    ext: vec3<u32>,
}

/// The body's cell box (`prepare`) widened by one cell on each side, for cells (`e` = 0) or for
/// the faces of component c (`e` = e_c: one more face along c). Non-periodic axes are clipped
/// to the grid, periodic ones to one period (triples may then lie outside it: `cell_at` wraps).
fn widened_box(bc: BodyCoupling, e: vec3<i32>) -> TripleBox {
    let n = vec3<i32>(coupling.cells.xyz);
    var lo = bc.box_lo.xyz - vec3<i32>(1);
    var hi = bc.box_hi.xyz + vec3<i32>(1) + e;
    for (var a = 0u; a < 3u; a = a + 1u) {
        if (coupling.periodic[a] == 0u) {
            lo[a] = max(lo[a], 0);
            hi[a] = min(hi[a], n[a] - 1 + e[a]);
        } else if (hi[a] - lo[a] + 1 > n[a]) {
            hi[a] = lo[a] + n[a] - 1;
        }
    }
    return TripleBox(lo, vec3<u32>(max(hi - lo + vec3<i32>(1), vec3<i32>(0))));
}

/// Number of triples in `bx`.
fn box_count(bx: TripleBox) -> u32 {
    return bx.ext.x * bx.ext.y * bx.ext.z;
}

/// Triple `f` of `bx` (x fastest).
fn box_triple(bx: TripleBox, f: u32) -> vec3<i32> {
    let e = bx.ext;
    return bx.lo + vec3<i32>(vec3<u32>(f % e.x, (f / e.x) % e.y, f / (e.x * e.y)));
}
