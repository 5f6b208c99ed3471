//! Face correction of the pressure projection; twin of the correction loop in
//! `CpuFluid::project`.
//!
//! * `correct` (faces of component a = `cp.n.w`; r `wf` (fine weights of a), `p`, rw `uf`):
//!   u_f −= (τ/h) w_f Δp on faces with w_f ≠ 0, Δp = p_R − p_L (periodic axes wrap; on a
//!   boundary face with w_f ≠ 0, an outflow, Δp = ±2 p of the cell inside: p = 0 on the face).
//!   τ = `cp.par.y`.
//!   p = p0 + p: the solver's initial guess and increment (`GpuProjection::split_solution`),
//!   Δp = Δp0 + Δp, so the gradient of the unrounded p₀ + δ is applied (p0 = 0: the plain p).
//! Invariant: afterwards the caller refills the velocity ghosts.

/// Twin of `fluid::gpu_correct::CorrectParams`.
struct Correct {
    /// Cells per axis, .w = the face component a.
    n: vec4<u32>,
    /// Face extents of component a, .w = face count.
    fd: vec4<u32>,
    /// h (m), τ (s), 1 when axis a is periodic, _.
    par: vec4<f32>,
}

@group(0) @binding(0) var<uniform> cp: Correct;
@group(0) @binding(1) var<storage, read> wf: array<f32>;
@group(0) @binding(2) var<storage, read> p: array<f32>;
@group(0) @binding(4) var<storage, read> p0: array<f32>;
@group(0) @binding(3) var<storage, read_write> uf: array<f32>;

fn cell(t: vec3<u32>) -> u32 {
    return (t.z * cp.n.y + t.y) * cp.n.x + t.x;
}

@compute @workgroup_size(WG_FLUID)
fn correct(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    if id >= cp.fd.w {
        return;
    }
    let w = wf[id];
    if w == 0.0 {
        return;
    }
    let a = cp.n.w;
    let na = cp.n[a];
    let t = vec3<u32>(id % cp.fd.x, (id / cp.fd.x) % cp.fd.y, id / (cp.fd.x * cp.fd.y));
    let f = t[a];
    var tl = t;
    var tr = t;
    var dp: f32;
    if cp.par.z != 0.0 {
        let r = select(f, 0u, f == na);
        tr[a] = r;
        tl[a] = select(r - 1u, na - 1u, r == 0u);
        dp = (p0[cell(tr)] - p0[cell(tl)]) + (p[cell(tr)] - p[cell(tl)]);
    } else if f == 0u {
        dp = 2.0 * (p0[cell(t)] + p[cell(t)]);
    } else if f == na {
        tl[a] = na - 1u;
        dp = -2.0 * (p0[cell(tl)] + p[cell(tl)]);
    } else {
        tl[a] = f - 1u;
        dp = (p0[cell(t)] - p0[cell(tl)]) + (p[cell(t)] - p[cell(tl)]);
    }
    let e = cp.n.xyz + vec3<u32>(2u * G_FLUID);
    var ef = e;
    ef[a] = ef[a] + 1u;
    let g = G_FLUID;
    let q = ((t.z + g) * ef.y + (t.y + g)) * ef.x + (t.x + g);
    uf[q] = uf[q] - cp.par.y / cp.par.x * w * dp;
}
