//! Momentum right-hand side of the fluid step; twin of `CpuFluid::rhs` (and of
//! `update_properties` for ρ, μ).
//!
//! * `properties` (padded cells; r `phi`, w `rho`, `mu`): ρ = φρ_w + (1−φ)ρ_a, μ likewise,
//!   φ clamped to [0, 1], ghosts included (φ's ghosts are filled).
//! * `properties_mixture` (padded cells; r `phi`, `alpha_p`, `rho_p`, w `rho`, `mu`): the coupled
//!   step's mixture, twin of `CpuFluid::mixture`: α = clamp(α_p, 0, 1), water = clamp(φ, 0, 1 − α),
//!   ρ = α ρ_p + water ρ_w + (1 − α − water) ρ_a, μ of the non-solid part's water fraction
//!   water/(1 − α) (μ_w where 1 − α ≤ 1e-9). `properties` is the water-only path (unchanged bits).
//! * `rhs` (faces of component c = `mp.n.w`; r `u0`, `u1`, `u2`, `rho`, `mu`, `mask`, w `f`):
//!   F = −(Σ_d (a₊q₊ − a₋q₋) − u_c Σ_d (a₊ − a₋))/h + Σ_d (μ₊(u₊ − u) − μ₋(u − u₋))/(ρ_f h²) + g_c
//!   on the faces `mask` marks (updated faces), 0 on the others; MUSCL face values q with the
//!   limiter `mp.par.z` (0 van Leer, 1 minmod, 2 central), upwinded by the interpolated
//!   advecting velocity a. Same loop order as the CPU (d = 0, 1, 2 over the active axes).
//! * `properties_mixture` also writes `rho_fl` = s ρ_w + (1 − s) ρ_a, s = min(φ + α, 1): the
//!   density with the bodies' volume counted as water.
//! * `rhs_mixture` (as `rhs`, plus r `rho_fl`): the coupled step's, the advective term ×
//!   ρ_fl,f/ρ_f of the two cells (twin of `CpuFluid::rhs` with particles).
//! * `stage` (faces of component c; r `us` (= u_c), `base`, `f`, `mask`, w `pred`): the RK
//!   combination pred = s_a·base + s_b·(u_c + Δt F) on the updated faces (stage 1: s = (0, 1),
//!   base unused; stage 2: s = (½, ½), base = uⁿ); the other faces copy u_c (stage 1) or base
//!   (stage 2), as the CPU step leaves them. Ghosts are for the caller's fill.
//! Invariant: `u0..u2` ghosts are filled before `rhs`; `properties` ran since φ changed.

/// Twin of `fluid::gpu_momentum::MomentumParams`.
struct Momentum {
    /// Cells per axis, .w = the face component c.
    n: vec4<u32>,
    /// Face extents of component c (cells + 1 along c), .w = face count.
    fd: vec4<u32>,
    /// 1 where the axis is active (not a 1-cell periodic axis), .w = padded cell count.
    axes: vec4<u32>,
    /// h (m), g_c (m/s²), limiter code, _.
    par: vec4<f32>,
    /// ρ_w, ρ_a (kg/m³), μ_w, μ_a (Pa s).
    phase: vec4<f32>,
}

@group(0) @binding(0) var<uniform> mp: Momentum;
@group(0) @binding(1) var<storage, read> u0: array<f32>;
@group(0) @binding(2) var<storage, read> u1: array<f32>;
@group(0) @binding(3) var<storage, read> u2: array<f32>;
@group(0) @binding(4) var<storage, read_write> rho: array<f32>;
@group(0) @binding(5) var<storage, read_write> mu: array<f32>;
@group(0) @binding(6) var<storage, read> mask: array<u32>;
@group(0) @binding(7) var<storage, read_write> f: array<f32>;
@group(0) @binding(8) var<storage, read> phi: array<f32>;
@group(0) @binding(9) var<uniform> st: Stage;
@group(0) @binding(10) var<storage, read> us: array<f32>;
@group(0) @binding(11) var<storage, read> base: array<f32>;
@group(0) @binding(12) var<storage, read_write> pred: array<f32>;
@group(0) @binding(13) var<storage, read> alpha_p: array<f32>;
@group(0) @binding(14) var<storage, read> rho_p: array<f32>;
/// The fluid's density for the advective term's share (coupled sets; `properties_mixture`
/// writes it, `rhs_mixture` reads it), kg/m³.
@group(0) @binding(15) var<storage, read_write> rho_fl: array<f32>;

/// Twin of `fluid::gpu_momentum::StageParams`.
struct Stage {
    /// Δt (s), s_a, s_b, _.
    c: vec4<f32>,
}

/// Padded extents of the field of component `d` (d = 3: cells).
fn np(d: u32) -> vec3<u32> {
    var e = mp.n.xyz + vec3<u32>(2u * G_FLUID);
    if d < 3u {
        e[d] = e[d] + 1u;
    }
    return e;
}

fn pid(d: u32, t: vec3<u32>) -> u32 {
    let e = np(d);
    let g = G_FLUID;
    return ((t.z + g) * e.y + (t.y + g)) * e.x + (t.x + g);
}

fn stride(d: u32, a: u32) -> u32 {
    let e = np(d);
    if a == 0u {
        return 1u;
    }
    if a == 1u {
        return e.x;
    }
    return e.x * e.y;
}

fn ld(d: u32, i: u32) -> f32 {
    if d == 0u {
        return u0[i];
    }
    if d == 1u {
        return u1[i];
    }
    return u2[i];
}

fn limit(a: f32, b: f32) -> f32 {
    let lim = u32(mp.par.z);
    if lim == 2u {
        return 0.5 * (a + b);
    }
    if a * b <= 0.0 {
        return 0.0;
    }
    if lim == 1u {
        return select(b, a, abs(a) < abs(b));
    }
    return 2.0 * a * b / (a + b);
}

fn recon(up: f32, a: f32, dn: f32) -> f32 {
    return a + 0.5 * limit(a - up, dn - a);
}

@compute @workgroup_size(WG_FLUID)
fn properties(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    if id >= mp.axes.w {
        return;
    }
    let s = clamp(phi[id], 0.0, 1.0);
    rho[id] = s * mp.phase.x + (1.0 - s) * mp.phase.y;
    mu[id] = s * mp.phase.z + (1.0 - s) * mp.phase.w;
}

@compute @workgroup_size(WG_FLUID)
fn properties_mixture(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    if id >= mp.axes.w {
        return;
    }
    let a = clamp(alpha_p[id], 0.0, 1.0);
    let free = 1.0 - a;
    let water = clamp(phi[id], 0.0, free);
    rho[id] = a * rho_p[id] + water * mp.phase.x + (free - water) * mp.phase.y;
    var fw = 1.0;
    if free > 1e-9 {
        fw = clamp(water / free, 0.0, 1.0);
    }
    mu[id] = fw * mp.phase.z + (1.0 - fw) * mp.phase.w;
    // ρ_fl: the bodies' volume counted as water (`CpuFluid::rhs`'s cell_fluid)
    let s = clamp(phi[id] + a, 0.0, 1.0);
    rho_fl[id] = s * mp.phase.x + (1.0 - s) * mp.phase.y;
}

@compute @workgroup_size(WG_FLUID)
fn rhs(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    if id >= mp.fd.w {
        return;
    }
    let c = mp.n.w;
    let t = vec3<u32>(id % mp.fd.x, (id / mp.fd.x) % mp.fd.y, id / (mp.fd.x * mp.fd.y));
    let p = pid(c, t);
    if mask[id] == 0u {
        f[p] = 0.0;
        return;
    }
    let h = mp.par.x;
    let uc = ld(c, p);
    let ca = pid(3u, t);
    let cb = ca - stride(3u, c);
    var adv = 0.0;
    var dv = 0.0;
    var visc = 0.0;
    for (var d = 0u; d < 3u; d = d + 1u) {
        if mp.axes[d] == 0u {
            continue;
        }
        let sd = stride(c, d);
        var am: f32;
        var ap: f32;
        if d == c {
            am = 0.5 * (ld(c, p - sd) + uc);
            ap = 0.5 * (uc + ld(c, p + sd));
        } else {
            let q = pid(d, t);
            let sc = stride(d, c);
            let sdd = stride(d, d);
            am = 0.5 * (ld(d, q) + ld(d, q - sc));
            ap = 0.5 * (ld(d, q + sdd) + ld(d, q + sdd - sc));
        }
        let um2 = ld(c, p - 2u * sd);
        let um1 = ld(c, p - sd);
        let up1 = ld(c, p + sd);
        let up2 = ld(c, p + 2u * sd);
        var qp: f32;
        var qm: f32;
        if ap >= 0.0 {
            qp = recon(um1, uc, up1);
        } else {
            qp = recon(up2, up1, uc);
        }
        if am >= 0.0 {
            qm = recon(um2, um1, uc);
        } else {
            qm = recon(up1, uc, um1);
        }
        adv = adv + (ap * qp - am * qm);
        dv = dv + (ap - am);
        var mum: f32;
        var mup: f32;
        if d == c {
            mum = mu[cb];
            mup = mu[ca];
        } else {
            let s = stride(3u, d);
            mum = 0.25 * (mu[ca] + mu[cb] + mu[ca - s] + mu[cb - s]);
            mup = 0.25 * (mu[ca] + mu[cb] + mu[ca + s] + mu[cb + s]);
        }
        visc = visc + (mup * (up1 - uc) - mum * (uc - um1));
    }
    let rf = 0.5 * (rho[ca] + rho[cb]);
    f[p] = -(adv - uc * dv) / h + visc / (rf * h * h) + mp.par.y;
}

/// ρ_fl of padded cell `i`: s ρ_w + (1 − s) ρ_a with s = min(φ + α_p, 1), the density with
/// the bodies' volume counted as water (written by `properties_mixture`).
fn fluid_density(i: u32) -> f32 {
    return rho_fl[i];
}

/// `rhs` of a coupled step (twin of `CpuFluid::rhs` with particle cells): the advective term
/// weighted by the fluid's share ρ_fl,f/ρ_f of the face density, ρ_fl = s ρ_w + (1 − s) ρ_a,
/// s = min(φ + α_p, 1) (docs/COUPLING.md, momentum); the rest as `rhs`. `rhs` itself is the water-only path,
/// kept as it was (a copy, not a shared function, so its compiled code and bits stay).
@compute @workgroup_size(WG_FLUID)
fn rhs_mixture(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    if id >= mp.fd.w {
        return;
    }
    let c = mp.n.w;
    let t = vec3<u32>(id % mp.fd.x, (id / mp.fd.x) % mp.fd.y, id / (mp.fd.x * mp.fd.y));
    let p = pid(c, t);
    if mask[id] == 0u {
        f[p] = 0.0;
        return;
    }
    let h = mp.par.x;
    let uc = ld(c, p);
    let ca = pid(3u, t);
    let cb = ca - stride(3u, c);
    var adv = 0.0;
    var dv = 0.0;
    var visc = 0.0;
    for (var d = 0u; d < 3u; d = d + 1u) {
        if mp.axes[d] == 0u {
            continue;
        }
        let sd = stride(c, d);
        var am: f32;
        var ap: f32;
        if d == c {
            am = 0.5 * (ld(c, p - sd) + uc);
            ap = 0.5 * (uc + ld(c, p + sd));
        } else {
            let q = pid(d, t);
            let sc = stride(d, c);
            let sdd = stride(d, d);
            am = 0.5 * (ld(d, q) + ld(d, q - sc));
            ap = 0.5 * (ld(d, q + sdd) + ld(d, q + sdd - sc));
        }
        let um2 = ld(c, p - 2u * sd);
        let um1 = ld(c, p - sd);
        let up1 = ld(c, p + sd);
        let up2 = ld(c, p + 2u * sd);
        var qp: f32;
        var qm: f32;
        if ap >= 0.0 {
            qp = recon(um1, uc, up1);
        } else {
            qp = recon(up2, up1, uc);
        }
        if am >= 0.0 {
            qm = recon(um2, um1, uc);
        } else {
            qm = recon(up1, uc, um1);
        }
        adv = adv + (ap * qp - am * qm);
        dv = dv + (ap - am);
        var mum: f32;
        var mup: f32;
        if d == c {
            mum = mu[cb];
            mup = mu[ca];
        } else {
            let s = stride(3u, d);
            mum = 0.25 * (mu[ca] + mu[cb] + mu[ca - s] + mu[cb - s]);
            mup = 0.25 * (mu[ca] + mu[cb] + mu[ca + s] + mu[cb + s]);
        }
        visc = visc + (mup * (up1 - uc) - mum * (uc - um1));
    }
    let rf = 0.5 * (rho[ca] + rho[cb]);
    let fl = 0.5 * (fluid_density(ca) + fluid_density(cb));
    var a = adv - uc * dv;
    // A factor within 1e-6 of 1 (no particle in the two cells: fl and rf then differ by the
    // rounding of two formulas, and WGSL's division is not exact) is skipped, so that such a
    // face is `rhs`'s bit for bit. `CpuFluid::rhs` skips the same.
    if (abs(rf - fl) > SHARE_SKIP * rf) {
        a = a * (fl / rf);
    }
    f[p] = -a / h + visc / (rf * h * h) + mp.par.y;
}

@compute @workgroup_size(WG_FLUID)
fn stage(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let id = gid.x + gid.y * nw.x * WG_FLUID;
    if id >= mp.fd.w {
        return;
    }
    let t = vec3<u32>(id % mp.fd.x, (id / mp.fd.x) % mp.fd.y, id / (mp.fd.x * mp.fd.y));
    let p = pid(mp.n.w, t);
    if mask[id] == 0u {
        pred[p] = select(base[p], us[p], st.c.y == 0.0);
        return;
    }
    let v = us[p] + st.c.x * f[p];
    if st.c.y == 0.0 {
        pred[p] = st.c.z * v;
    } else {
        pred[p] = st.c.y * base[p] + st.c.z * v;
    }
}
