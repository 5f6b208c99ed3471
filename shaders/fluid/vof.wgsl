//! One dimensionally split THINC sweep of the water fraction along one axis; twin of
//! `fluid::vof::advect` (see there for the scheme and references).
//!
//! * `indicator` (padded cells; r `phi`, w `phic`): φ_c = 1 where φ > ½, at the step's start.
//! * `flux` (faces of the axis; r `phi`, `uf`, w `flux`): THINC volume fraction through each face.
//! * `update` (cells; r `flux`, `uf`, `phic`, `solid`, rw `phi`): φ −= F₊ − F₋, += φ_c (C₊ − C₋),
//!   clamped to [0, 1]; blocked cells keep φ.
//! * `boundary` (one workgroup; r `flux`, `solid`, w `bflux[2a]`, `bflux[2a + 1]`): the water
//!   the sweep moves in and out through the axis' two sides (in cell volumes), the twin of
//!   `fluid::vof::count_boundary`; thread l sums faces l, l + WG, … in order, then a tree (a
//!   fixed order: the same bits every run, no float atomics). Recorded for non-periodic axes.
//! Invariant: `phi` ghosts are filled (`fill.wgsl`) before `flux`.

/// Twin of `fluid::gpu::VofParams`.
struct Vof {
    /// Cells per axis, .w = the sweep's axis.
    n: vec4<u32>,
    /// Padded cell extents.
    np: vec4<u32>,
    /// Padded extents of the axis' face-velocity field.
    fnp: vec4<u32>,
    /// Face extents of the axis (cells + 1 along it), .w = face count.
    fd: vec4<u32>,
    /// h (m), THINC β, _, _.
    par: vec4<f32>,
}

/// Twin of `fluid::gpu::StepParams`.
struct Step {
    dt: f32,
    _p0: f32,
    _p1: f32,
    _p2: f32,
}

@group(0) @binding(0) var<uniform> vp: Vof;
@group(0) @binding(1) var<uniform> st: Step;
@group(0) @binding(2) var<storage, read_write> phi: array<f32>;
@group(0) @binding(3) var<storage, read_write> phic: array<f32>;
@group(0) @binding(4) var<storage, read> uf: array<f32>;
@group(0) @binding(5) var<storage, read_write> flux: array<f32>;
@group(0) @binding(6) var<storage, read> solid: array<f32>;
@group(0) @binding(7) var<storage, read_write> bflux: array<f32, 8>;

var<workgroup> b_in: array<f32, WG_FLUID>;
var<workgroup> b_out: array<f32, WG_FLUID>;

fn cid(t: vec3<u32>) -> u32 {
    let g = G_FLUID;
    return ((t.z + g) * vp.np.y + (t.y + g)) * vp.np.x + (t.x + g);
}

fn uid(t: vec3<u32>) -> u32 {
    let g = G_FLUID;
    return ((t.z + g) * vp.fnp.y + (t.y + g)) * vp.fnp.x + (t.x + g);
}

fn stride(a: u32) -> u32 {
    if a == 0u {
        return 1u;
    }
    if a == 1u {
        return vp.np.x;
    }
    return vp.np.x * vp.np.y;
}

fn lncosh(x: f32) -> f32 {
    let a = abs(x);
    return a + log(1.0 + exp(-2.0 * a)) - 0.6931471805599453;
}

fn thinc(up: f32, a: f32, down: f32, c: f32, beta: f32) -> f32 {
    if c <= 0.0 {
        return 0.0;
    }
    let gamma = down - up;
    if a < THINC_EPS || a > 1.0 - THINC_EPS || abs(gamma) < THINC_GAMMA_EPS {
        return a * c;
    }
    let g = sign(gamma);
    let e = exp(2.0 * beta * (a - 0.5) / g);
    let th = clamp((cosh(beta) - e) / sinh(beta), -1.0 + 1e-7, 1.0 - 1e-7);
    let t = atanh(th);
    let f = 0.5 * c + g / (2.0 * beta) * (lncosh(beta - t) - lncosh(beta * (1.0 - c) - t));
    return clamp(f, max(a - (1.0 - c), 0.0), min(a, c));
}

@compute @workgroup_size(WG_FLUID)
fn indicator(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    if id < vp.np.x * vp.np.y * vp.np.z {
        phic[id] = select(0.0, 1.0, phi[id] > 0.5);
    }
}

@compute @workgroup_size(WG_FLUID)
fn flux_faces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    if id >= vp.fd.w {
        return;
    }
    let t = vec3<u32>(id % vp.fd.x, (id / vp.fd.x) % vp.fd.y, id / (vp.fd.x * vp.fd.y));
    let cfl = uf[uid(t)] * st.dt / vp.par.x;
    let sd = stride(vp.n.w);
    let pc = cid(t);
    var f = 0.0;
    if cfl > 0.0 {
        let l = pc - sd;
        f = thinc(phi[l - sd], phi[l], phi[pc], cfl, vp.par.y);
    } else if cfl < 0.0 {
        f = -thinc(phi[pc + sd], phi[pc], phi[pc - sd], -cfl, vp.par.y);
    }
    flux[id] = f;
}

@compute @workgroup_size(WG_FLUID)
fn update(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    let nc = vp.n.x * vp.n.y * vp.n.z;
    if id >= nc || solid[id] >= 0.5 {
        return;
    }
    let t = vec3<u32>(id % vp.n.x, (id / vp.n.x) % vp.n.y, id / (vp.n.x * vp.n.y));
    let a = vp.n.w;
    var tp = t;
    tp[a] = t[a] + 1u;
    let fm = flux[(t.z * vp.fd.y + t.y) * vp.fd.x + t.x];
    let fpl = flux[(tp.z * vp.fd.y + tp.y) * vp.fd.x + tp.x];
    let cm = uf[uid(t)] * st.dt / vp.par.x;
    let cp = uf[uid(tp)] * st.dt / vp.par.x;
    let i = cid(t);
    let v = phi[i] - (fpl - fm) + phic[i] * (cp - cm);
    phi[i] = clamp(v, 0.0, 1.0);
}

@compute @workgroup_size(WG_FLUID)
fn boundary(@builtin(local_invocation_index) li: u32) {
    let a = vp.n.w;
    let ea = (a + 1u) % 3u;
    let eb = (a + 2u) % 3u;
    let na = vp.n[ea];
    let per = na * vp.n[eb];
    var s_in = 0.0;
    var s_out = 0.0;
    for (var q = li; q < 2u * per; q = q + WG_FLUID) {
        let r = q % per;
        var t = vec3<u32>(0u);
        t[ea] = r % na;
        t[eb] = r / na;
        var cell = t;
        // side 0 lets in what is positive, side n[a] lets out what is positive
        let far = q >= per;
        if far {
            t[a] = vp.n[a];
            cell[a] = vp.n[a] - 1u;
        }
        if solid[(cell.z * vp.n.y + cell.y) * vp.n.x + cell.x] >= 0.5 {
            continue;
        }
        let f = flux[(t.z * vp.fd.y + t.y) * vp.fd.x + t.x];
        let into = select(f, -f, far);
        if into > 0.0 {
            s_in = s_in + into;
        } else {
            s_out = s_out - into;
        }
    }
    b_in[li] = s_in;
    b_out[li] = s_out;
    workgroupBarrier();
    for (var k = WG_FLUID / 2u; k > 0u; k = k / 2u) {
        if li < k {
            b_in[li] = b_in[li] + b_in[li + k];
            b_out[li] = b_out[li] + b_out[li + k];
        }
        workgroupBarrier();
    }
    if li == 0u {
        bflux[2u * a] = b_in[0];
        bflux[2u * a + 1u] = b_out[0];
    }
}
