//! Fine-level face weights 1/ρ_f of the pressure projection from the cell densities; twin of
//! `CpuFluid::set_weights`.
//!
//! * `weights` (faces of component a = `wp.n.w`, compact x fastest; r `rho` (padded, ghosts
//!   filled), `solid`; w `wf`): interior faces 2/(ρ_L + ρ_R) between two open cells, 0 next
//!   to a blocked cell (α_s ≥ ½); periodic axes wrap (face n is face 0) and are 0 on a
//!   one-cell periodic axis; boundary faces 1/ρ of the cell inside on an open outflow side,
//!   0 on every other side kind (walls, lids, inflow: prescribed normal velocity).
//! * `masks` (faces of component a; r `solid`; w `mask`): 1 on the faces the momentum step
//!   updates (interior, not a periodic copy, between two open cells), else 0; twin of
//!   `Grid::updated_mask`. For solids that move: rerun after `solid` changes (static solids
//!   use the host's mask, equal to this).
//! Invariant: afterwards the caller copies `wf` into the multigrid level-0 weights and
//! rebuilds the coarse levels and diagonals.

/// Twin of `fluid::gpu::weights::WeightParams`.
struct Weights {
    /// Cells per axis, .w = the face component a.
    n: vec4<u32>,
    /// Face extents of component a, .w = face count.
    fd: vec4<u32>,
    /// Bit a: axis a periodic; bit 3: low side of a is outflow; bit 4: high side outflow.
    flags: vec4<u32>,
}

@group(0) @binding(0) var<uniform> wp: Weights;
@group(0) @binding(1) var<storage, read> rho: array<f32>;
@group(0) @binding(2) var<storage, read> solid: array<f32>;
@group(0) @binding(3) var<storage, read_write> wf: array<f32>;
@group(0) @binding(4) var<storage, read_write> mask: array<u32>;

fn periodic(a: u32) -> bool {
    return (wp.flags.x & (1u << a)) != 0u;
}

/// Blocked cell at signed triple `t` (periodic axes wrap; outside a non-periodic side: open).
fn blocked(t: vec3<i32>) -> bool {
    var c = vec3<u32>(0u);
    for (var a = 0u; a < 3u; a = a + 1u) {
        let n = i32(wp.n[a]);
        var x = t[a];
        if x < 0 || x >= n {
            if !periodic(a) {
                return false;
            }
            x = ((x % n) + n) % n;
        }
        c[a] = u32(x);
    }
    return solid[(c.z * wp.n.y + c.y) * wp.n.x + c.x] >= 0.5;
}

/// Padded cell index of signed triple `t`.
fn cid(t: vec3<i32>) -> u32 {
    let g = i32(G_FLUID);
    let e = vec3<i32>(wp.n.xyz) + vec3<i32>(2 * g);
    return u32(((t.z + g) * e.y + (t.y + g)) * e.x + (t.x + g));
}

@compute @workgroup_size(WG_FLUID)
fn weights(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    if id >= wp.fd.w {
        return;
    }
    let a = wp.n.w;
    let na = i32(wp.n[a]);
    let t = vec3<i32>(vec3<u32>(id % wp.fd.x, (id / wp.fd.x) % wp.fd.y, id / (wp.fd.x * wp.fd.y)));
    let f = t[a];
    var tm = t;
    tm[a] = f - 1;
    var v = 0.0;
    if periodic(a) {
        if na > 1 && !blocked(t) && !blocked(tm) {
            var t0 = t;
            if f == na {
                t0[a] = 0;
            }
            var t1 = t0;
            t1[a] = t0[a] - 1;
            v = 2.0 / (rho[cid(t0)] + rho[cid(t1)]);
        }
    } else if f == 0 || f == na {
        var tc = t;
        var bit = 8u;
        if f == na {
            tc[a] = na - 1;
            bit = 16u;
        }
        if (wp.flags.x & bit) != 0u && !blocked(tc) {
            v = 1.0 / rho[cid(tc)];
        }
    } else if !blocked(t) && !blocked(tm) {
        v = 2.0 / (rho[cid(t)] + rho[cid(tm)]);
    }
    wf[id] = v;
}

@compute @workgroup_size(WG_FLUID)
fn masks(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    if id >= wp.fd.w {
        return;
    }
    let a = wp.n.w;
    let na = i32(wp.n[a]);
    let t = vec3<i32>(vec3<u32>(id % wp.fd.x, (id / wp.fd.x) % wp.fd.y, id / (wp.fd.x * wp.fd.y)));
    var lo = 1;
    if periodic(a) {
        lo = 0;
    }
    var tm = t;
    tm[a] = t[a] - 1;
    var m = 0u;
    if t[a] >= lo && t[a] <= na - 1 && !blocked(t) && !blocked(tm) {
        m = 1u;
    }
    mask[id] = m;
}
