//! Conjugate gradients preconditioned by one V-cycle (`mg.wgsl`), driven without host
//! readbacks: the scalars live in `scal`, reductions are two-stage (per workgroup into
//! `partial`, then one workgroup in a fixed order: deterministic), and once converged
//! (`done`) every update becomes a no-op, so the host may record iterations in batches and
//! read `scal` back only between batches. Twin of `Multigrid::solve`.
//!
//! `b` (the level-0 block of the multigrid right-hand side) is the CG residual r, `x` (the
//! level-0 block of the multigrid solution) is z = M⁻¹ r; `sol` is the pressure unknown.
//! `scal`: 0 rz, 1 dq, 2 rr, 3 bb, 4 α, 5 β, 6 done, 7 iterations, 8 rz_old, 9 mean,
//! 10 relative residual, 11 converged.
//!
//! Passes: `apply_sol`/`apply_d` (q = A sol / A d), `init_r` (r −= q), `dot_*` + `finish_*`
//! (scal slot), `sum_r`/`sum_z` + `finish_mean` + `mean_sub_r`/`mean_sub_z` (singular A:
//! r mean-free over cells with diag > 0; z free of its diag-weighted mean Σ dz / Σ d, the
//! gauge that keeps p ≈ 0 in the light phase, where f32 rounding of p matters most),
//! `rebase`, `check0`, `set_d`, `alpha`, `update_xr`, `check`, `beta`, `update_d`, `total`.

/// Twin of `fluid::gpu::PcgParams`.
struct Pcg {
    cells: u32,
    /// Workgroups along x of a cell dispatch.
    nwg: u32,
    /// Partials written by a reduction (= workgroups of a cell dispatch).
    nparts: u32,
    max_it: u32,
    /// tolerance², relative to ‖b‖².
    tol2: f32,
    _p0: u32,
    _p1: u32,
    _p2: u32,
}

@group(0) @binding(0) var<uniform> lv: Level;
@group(0) @binding(1) var<storage, read> w: array<f32>;
@group(0) @binding(2) var<storage, read> diag: array<f32>;
@group(0) @binding(3) var<storage, read_write> b: array<f32>;
@group(0) @binding(4) var<storage, read_write> x: array<f32>;
@group(0) @binding(5) var<storage, read_write> d: array<f32>;
@group(0) @binding(6) var<storage, read_write> q: array<f32>;
@group(0) @binding(7) var<storage, read_write> sol: array<f32>;
@group(0) @binding(8) var<storage, read_write> partial: array<f32>;
@group(0) @binding(9) var<storage, read_write> scal: array<f32, 16>;
@group(0) @binding(10) var<uniform> pp: Pcg;
@group(0) @binding(11) var<storage, read_write> base: array<f32>;
@group(0) @binding(12) var<storage, read_write> delta: array<f32>;

var<workgroup> red: array<f32, WG_FLUID>;
var<workgroup> red2: array<f32, WG_FLUID>;

// A v in difference form, Σ_faces w (v_c − v_nbr) (+ 2 w v_c on a Dirichlet face): the same
// operator as diag·v − Σ w v_nbr (the CPU's `Level::apply`; `diagonal` sums the same terms),
// but in f32 each term is of the size of the result: for the hydrostatic p of a 1000:1 column
// (|p| ≈ 2000 Pa, neighbours within ρ g h) diag·p − Σ w p_nbr cancels ~1e3-fold and its f32
// rounding alone was 3e-5‖b‖ (docs/FLUID.md, Validation), while neighbour differences are
// exact (Sterbenz) and the products carry only the result's rounding.
fn lap_d(id: u32) -> f32 {
    let c = cell3(id, lv.n);
    let v = d[id];
    var s = 0.0;
    for (var a = 0u; a < 3u; a++) {
        for (var sd = 0u; sd < 2u; sd++) {
            var f = c;
            f[a] = c[a] + sd;
            let wv = w[lv.woff[a] + fidx(a, f, lv.n)];
            if coupled(c, a, sd, lv.n, lv.flags.x) {
                s += wv * (v - d[lidx(nbr(c, a, sd, lv.n), lv.n)]);
            } else if !bit(lv.flags.x, a) && bit(lv.flags.x, 6u + 2u * a + sd) {
                s += 2.0 * wv * v;
            }
        }
    }
    return s;
}

/// [`lap_d`] of `sol`.
fn lap_sol(id: u32) -> f32 {
    let c = cell3(id, lv.n);
    let v = sol[id];
    var s = 0.0;
    for (var a = 0u; a < 3u; a++) {
        for (var sd = 0u; sd < 2u; sd++) {
            var f = c;
            f[a] = c[a] + sd;
            let wv = w[lv.woff[a] + fidx(a, f, lv.n)];
            if coupled(c, a, sd, lv.n, lv.flags.x) {
                s += wv * (v - sol[lidx(nbr(c, a, sd, lv.n), lv.n)]);
            } else if !bit(lv.flags.x, a) && bit(lv.flags.x, 6u + 2u * a + sd) {
                s += 2.0 * wv * v;
            }
        }
    }
    return s;
}

@compute @workgroup_size(WG_FLUID)
fn apply_d(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = lin(gid, nw.x);
    if id < pp.cells && scal[6] == 0.0 {
        q[id] = lap_d(id);
    }
}

@compute @workgroup_size(WG_FLUID)
fn apply_sol(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = lin(gid, nw.x);
    if id < pp.cells {
        q[id] = lap_sol(id);
    }
}

@compute @workgroup_size(WG_FLUID)
fn init_r(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = lin(gid, nw.x);
    if id < pp.cells {
        b[id] = b[id] - q[id];
    }
}

/// After `init_r` (r = b − A p₀ with `sol` = p₀): base = p₀, sol = 0, so CG iterates on the
/// increment δ (same iterates p₀ + δ as CG from p₀; in f32 δ keeps the digits that p₀ + δ,
/// |p₀| ≈ ρ g D, would round off).
@compute @workgroup_size(WG_FLUID)
fn rebase(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = lin(gid, nw.x);
    if id < pp.cells {
        base[id] = sol[id];
        sol[id] = 0.0;
    }
}

/// After the solve: delta = δ, sol = p₀ + δ (rounded: the next warm start; the face correction
/// reads base and delta and so applies ∇p₀ + ∇δ unrounded).
@compute @workgroup_size(WG_FLUID)
fn total(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = lin(gid, nw.x);
    if id < pp.cells {
        delta[id] = sol[id];
        sol[id] = base[id] + sol[id];
    }
}

/// Workgroup tree sum of `v` (and `v2`) into partial[wg] (and partial[nparts + wg]).
fn reduce(lid: u32, wgid: u32, v: f32, v2: f32) {
    red[lid] = v;
    red2[lid] = v2;
    workgroupBarrier();
    for (var s = WG_FLUID / 2u; s > 0u; s = s / 2u) {
        if lid < s {
            red[lid] += red[lid + s];
            red2[lid] += red2[lid + s];
        }
        workgroupBarrier();
    }
    if lid == 0u {
        partial[wgid] = red[0];
        partial[pp.nparts + wgid] = red2[0];
    }
}

fn wg_index(wid: vec3<u32>, nw: vec3<u32>) -> u32 {
    return wid.x + wid.y * nw.x;
}

@compute @workgroup_size(WG_FLUID)
fn dot_dq(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>, @builtin(local_invocation_index) li: u32,
          @builtin(workgroup_id) wid: vec3<u32>) {
    let id = lin(gid, nw.x);
    var v = 0.0;
    if id < pp.cells {
        v = d[id] * q[id];
    }
    reduce(li, wg_index(wid, nw), v, 0.0);
}

@compute @workgroup_size(WG_FLUID)
fn dot_rr(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>, @builtin(local_invocation_index) li: u32,
          @builtin(workgroup_id) wid: vec3<u32>) {
    let id = lin(gid, nw.x);
    var v = 0.0;
    if id < pp.cells {
        v = b[id] * b[id];
    }
    reduce(li, wg_index(wid, nw), v, 0.0);
}

@compute @workgroup_size(WG_FLUID)
fn dot_rz(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>, @builtin(local_invocation_index) li: u32,
          @builtin(workgroup_id) wid: vec3<u32>) {
    let id = lin(gid, nw.x);
    var v = 0.0;
    if id < pp.cells {
        v = b[id] * x[id];
    }
    reduce(li, wg_index(wid, nw), v, 0.0);
}

@compute @workgroup_size(WG_FLUID)
fn sum_r(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>, @builtin(local_invocation_index) li: u32,
         @builtin(workgroup_id) wid: vec3<u32>) {
    let id = lin(gid, nw.x);
    var v = 0.0;
    var m = 0.0;
    if id < pp.cells && diag[id] > 0.0 {
        v = b[id];
        m = 1.0;
    }
    reduce(li, wg_index(wid, nw), v, m);
}

@compute @workgroup_size(WG_FLUID)
fn sum_z(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>, @builtin(local_invocation_index) li: u32,
         @builtin(workgroup_id) wid: vec3<u32>) {
    let id = lin(gid, nw.x);
    var v = 0.0;
    var m = 0.0;
    if id < pp.cells && diag[id] > 0.0 {
        v = diag[id] * x[id];
        m = diag[id];
    }
    reduce(li, wg_index(wid, nw), v, m);
}

/// One workgroup: strided sums of the partials in a fixed order, then a tree.
fn finish(li: u32) -> vec2<f32> {
    var s = 0.0;
    var s2 = 0.0;
    for (var k = li; k < pp.nparts; k += WG_FLUID) {
        s += partial[k];
        s2 += partial[pp.nparts + k];
    }
    red[li] = s;
    red2[li] = s2;
    workgroupBarrier();
    for (var st = WG_FLUID / 2u; st > 0u; st = st / 2u) {
        if li < st {
            red[li] += red[li + st];
            red2[li] += red2[li + st];
        }
        workgroupBarrier();
    }
    return vec2<f32>(red[0], red2[0]);
}

@compute @workgroup_size(WG_FLUID)
fn finish_rz(@builtin(local_invocation_index) li: u32) {
    let v = finish(li);
    if li == 0u {
        scal[0] = v.x;
    }
}

@compute @workgroup_size(WG_FLUID)
fn finish_dq(@builtin(local_invocation_index) li: u32) {
    let v = finish(li);
    if li == 0u {
        scal[1] = v.x;
    }
}

@compute @workgroup_size(WG_FLUID)
fn finish_rr(@builtin(local_invocation_index) li: u32) {
    let v = finish(li);
    if li == 0u {
        scal[2] = v.x;
    }
}

@compute @workgroup_size(WG_FLUID)
fn finish_bb(@builtin(local_invocation_index) li: u32) {
    let v = finish(li);
    if li == 0u {
        scal[3] = v.x;
    }
}

@compute @workgroup_size(WG_FLUID)
fn finish_mean(@builtin(local_invocation_index) li: u32) {
    let v = finish(li);
    if li == 0u {
        scal[9] = select(0.0, v.x / v.y, v.y > 0.0);
    }
}

@compute @workgroup_size(WG_FLUID)
fn mean_sub_r(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = lin(gid, nw.x);
    if id < pp.cells {
        b[id] = select(0.0, b[id] - scal[9], diag[id] > 0.0);
    }
}

@compute @workgroup_size(WG_FLUID)
fn mean_sub_z(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = lin(gid, nw.x);
    if id < pp.cells {
        x[id] = select(0.0, x[id] - scal[9], diag[id] > 0.0);
    }
}

@compute @workgroup_size(1)
fn check0() {
    let bb = scal[3];
    let rr = scal[2];
    scal[7] = 0.0;
    scal[10] = select(0.0, sqrt(rr / bb), bb > 0.0);
    let ok = bb == 0.0 || rr <= pp.tol2 * bb;
    scal[6] = select(0.0, 1.0, ok);
    scal[11] = scal[6];
}

@compute @workgroup_size(WG_FLUID)
fn set_d(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = lin(gid, nw.x);
    if id < pp.cells {
        d[id] = x[id];
    }
}

@compute @workgroup_size(1)
fn alpha() {
    if scal[6] != 0.0 {
        scal[4] = 0.0;
        return;
    }
    scal[7] = scal[7] + 1.0;
    let dq = scal[1];
    if dq <= 0.0 {
        scal[4] = 0.0;
        scal[6] = 1.0;
        return;
    }
    scal[4] = scal[8] / dq;
}

@compute @workgroup_size(WG_FLUID)
fn update_xr(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = lin(gid, nw.x);
    let al = scal[4];
    if id < pp.cells && al != 0.0 {
        sol[id] += al * d[id];
        b[id] -= al * q[id];
    }
}

@compute @workgroup_size(1)
fn check() {
    if scal[6] != 0.0 {
        return;
    }
    let rr = scal[2];
    let bb = scal[3];
    scal[10] = sqrt(rr / bb);
    if rr <= pp.tol2 * bb {
        scal[6] = 1.0;
        scal[11] = 1.0;
    } else if u32(scal[7]) >= pp.max_it {
        scal[6] = 1.0;
    }
}

@compute @workgroup_size(1)
fn beta() {
    if scal[6] != 0.0 {
        scal[5] = 0.0;
        return;
    }
    scal[5] = scal[0] / scal[8];
    scal[8] = scal[0];
}

@compute @workgroup_size(WG_FLUID)
fn update_d(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = lin(gid, nw.x);
    if id < pp.cells && scal[6] == 0.0 {
        d[id] = x[id] + scal[5] * d[id];
    }
}

/// After `set_d` and `dot_rz`/`finish_rz`: rz_old = rz.
@compute @workgroup_size(1)
fn start() {
    scal[8] = scal[0];
}
