//! Contact forces, the twin of `cpu::{pair_contacts, wall_contacts}` and the gather of
//! `CpuBackend::gather_pass`, with `law::contact` and `walls::wall_gap`: same operations in
//! the same order. No float atomics anywhere.
//!
//! * `pairs` (one thread per owner sphere i; r `spheres`, `nbr`; rw `hist`, `status`; w
//!   `pair_out`): each own slot (partner j > i) once: pairs apart now and before are written
//!   as zero; otherwise n = (x_j - x_i)/d (split positions), delta = r_i + r_j - d, arms
//!   a_i = (r_i - delta/2) n, a_j = -(r_j - delta/2) n, v_r at the current arms and v_r,old at
//!   the last step's arms (history normal and delta), m*, R*; the law updates the history;
//!   `pair_out` = {F on i, dE}, {a_i x F, U}, {a_j x (-F), touching}. delta >
//!   max_overlap_ratio min(r) flags ERR_OVERLAP.
//! * `walls` (one thread per sphere; r `spheres`; rw `wall_hist`, `energy`, `status`; w
//!   `sphere_ft`): walls in index order at t = step dt; the sphere's force/torque from walls,
//!   account += dE/2 (wall's account the other half), elastic = all of the wall springs,
//!   contacts = wall count << 16. `wall_hist` is wall-major on the GPU (w N + i: neighbouring
//!   threads read neighbouring histories; snapshots transpose it to the CPU's sphere-major).
//! * `gather` (one thread per sphere; r `nbr`, `inc`, `pair_out`; rw `sphere_ft`, `energy`,
//!   `status`): adds its own slots in order, then its incoming slots (owners ascending):
//!   +F / -F, its torque, dE/2 into the account, U/2, pair contact count.
//! With `params.prime` = 1 (t = 0) the tangential spring is not advanced and dE is replaced by
//! the springs' initial energy U (so accounts - elastic starts at 0); histories record delta,
//! the force and the normal (the trapezoid of step 1 needs them).

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<uniform> scene: SceneUniform;
@group(0) @binding(2) var<storage, read> spheres: array<Sphere>;
@group(0) @binding(3) var<storage, read> nbr: array<u32>;
@group(0) @binding(4) var<storage, read_write> hist: array<ContactHist>;
@group(0) @binding(5) var<storage, read_write> wall_hist: array<WallHist>;
@group(0) @binding(6) var<storage, read_write> energy: array<SphereEnergy>;
@group(0) @binding(7) var<storage, read_write> sphere_ft: array<ForceTorque>;
@group(0) @binding(8) var<storage, read_write> status: Status;
@group(0) @binding(9) var<storage, read_write> pair_out: array<PairOut>;
@group(0) @binding(10) var<storage, read> inc: array<u32>;
@group(0) @binding(11) var<storage, read> sphere_old: array<SphereOld>;
@group(0) @binding(12) var<uniform> concrete: ConcreteParams;
@group(0) @binding(13) var<storage, read> bond_inc: array<u32>;
@group(0) @binding(14) var<storage, read> bonds: array<Bond>;
@group(0) @binding(15) var<storage, read_write> wear: array<Wear>;

/// `hist`, `wall_hist` and `pair_out` may each exceed one storage binding: every access goes
/// through these accessors (`crate::gpu::window`; one window here, several at run time).
// split-array accessors: begin (generated, crate::gpu::window)
fn hist_get(k: u32) -> ContactHist {
    return hist[k];
}
fn hist_head(k: u32) -> vec4<f32> {
    return hist[k].xi_d;
}
fn hist_set(k: u32, v: ContactHist) {
    hist[k] = v;
}
fn wall_hist_get(k: u32) -> WallHist {
    return wall_hist[k];
}
fn wall_hist_head(k: u32) -> vec4<f32> {
    return wall_hist[k].xi_d;
}
fn wall_hist_set(k: u32, v: WallHist) {
    wall_hist[k] = v;
}
fn pair_out_get(k: u32) -> PairOut {
    return pair_out[k];
}
fn pair_out_head(k: u32) -> vec4<f32> {
    return pair_out[k].f_de;
}
fn pair_out_set(k: u32, v: PairOut) {
    pair_out[k] = v;
}
// split-array accessors: end

/// Whether spheres i and j share an intact bond (`Bonded::intact`).
fn bonded(i: u32, j: u32) -> bool {
    let n = params.n_spheres;
    let cap = concrete.bond_cap;
    let count = bond_inc[i];
    for (var s = 0u; s < count; s = s + 1u) {
        let b = bonds[bond_inc[n + i * cap + s] / 2u];
        if (b.ids.z == BOND_INTACT && (b.ids.x == j || b.ids.y == j)) {
            return true;
        }
    }
    return false;
}

/// What one contact evaluation returns (`law::ContactOut`).
struct LawOut {
    /// Force on sphere i, N.
    force: vec3<f32>,
    /// Energy the pair lost this step (both sides), J.
    d_energy: f32,
    /// Elastic energy held by the contact now (both sides), J.
    elastic: f32,
    touching: bool,
}

/// Normal spring force F_s (x) and potential U (y) at overlap delta >= 0.
fn normal_spring(p: PairParams, delta: f32, r_eff: f32) -> vec2<f32> {
    if (p.model == MODEL_HERTZ) {
        let k = (4.0 / 3.0) * p.kn * sqrt(r_eff);
        let sd = sqrt(delta);
        return vec2<f32>(k * delta * sd, 0.4 * k * delta * delta * sd);
    }
    return vec2<f32>(p.kn * delta, 0.5 * p.kn * delta * delta);
}

/// `law::contact`: evaluate one contact, update its history `h`.
fn contact_law(
    p: PairParams,
    delta: f32,
    n: vec3<f32>,
    vr: vec3<f32>,
    vr_old: vec3<f32>,
    m_eff: f32,
    r_eff: f32,
    h: ptr<function, ContactHist>,
    dt: f32,
    prime: bool,
) -> LawOut {
    var out = LawOut(vec3<f32>(0.0), 0.0, 0.0, false);
    let d_old = (*h).xi_d.w;
    let f_old = (*h).force.xyz;
    if (delta <= 0.0) {
        if (d_old <= 0.0) {
            return out;
        }
        // Separation step: the trapezoid closes with F = 0.
        if (!prime) {
            out.d_energy = -0.5 * dot(f_old, vr_old) * dt;
        }
        *h = ContactHist(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0));
        return out;
    }
    let vn = dot(vr, n);
    let vt = vr - vn * n;
    let spring = normal_spring(p, delta, r_eff);
    let fs = spring.x;
    let u_new = spring.y;
    var cn: f32;
    if (p.damping == DAMP_GAMMA) {
        cn = p.damp * m_eff;
    } else if (p.model == MODEL_HERTZ) {
        // Tsuji dashpot c_n = alpha sqrt(m* k_H sqrt(delta)), k_H = (4/3) E* sqrt(R*), alpha = damp.
        let kh = (4.0 / 3.0) * p.kn * sqrt(r_eff);
        cn = p.damp * sqrt(m_eff * kh * sqrt(delta));
    } else {
        cn = 2.0 * p.damp * sqrt(m_eff * p.kn);
    }
    if (!finite1(cn)) {
        cn = 0.0;
    }
    var fn_total = fs + cn * vn;
    if (p.clip != 0u && fn_total < 0.0) {
        fn_total = 0.0;
    }
    var kt = p.kt;
    if (p.model == MODEL_HERTZ) {
        kt = 8.0 * p.kt * sqrt(r_eff * delta);
    }
    let ct = p.tdamp * cn;
    // Tangential spring: rotate into the current tangent plane, keep its length.
    var xi = (*h).xi_d.xyz;
    let l2_old = dot(xi, xi);
    if (l2_old > 0.0) {
        xi = xi - dot(xi, n) * n;
        let l2_new = dot(xi, xi);
        if (l2_new > 0.0) {
            xi = xi * sqrt(l2_old / l2_new);
        }
    }
    if (!prime) {
        xi = xi + vt * dt;
    }
    var ft = -kt * xi - ct * vt;
    let flim = p.friction * max(fn_total, 0.0);
    let ft2 = dot(ft, ft);
    if (ft2 > flim * flim) {
        let ft_mag = sqrt(ft2);
        if (ft_mag > 0.0) {
            ft = ft * (flim / ft_mag);
        } else {
            ft = vec3<f32>(0.0);
        }
        if (kt > 0.0) {
            xi = -(ft + ct * vt) / kt;
        } else {
            xi = vec3<f32>(0.0);
        }
    }
    let force = -fn_total * n + ft;
    if (!prime) {
        out.d_energy = -0.5 * (dot(f_old, vr_old) + dot(force, vr)) * dt;
    }
    out.elastic = u_new + 0.5 * kt * dot(xi, xi);
    out.force = force;
    out.touching = true;
    *h = ContactHist(vec4<f32>(xi, delta), vec4<f32>(force, 0.0), vec4<f32>(n, 0.0));
    return out;
}

/// `walls::wall_gap`: overlap (x, <= 0 when apart) and unit normal from the sphere centre
/// towards the wall (yzw) of a sphere (centre c, radius r) with wall w at time t.
fn wall_gap(w: WallGpu, c_hi: vec3<f32>, c_lo: vec3<f32>, r: f32, t: f32) -> vec4<f32> {
    let shift = w.vel.xyz * t;
    if (w.kind == WALL_PLANE) {
        let nrm = w.b.xyz;
        let dist = dot((c_hi - (w.a.xyz + shift)) + c_lo, nrm);
        return vec4<f32>(r - dist, -nrm);
    }
    if (w.kind == WALL_RECT) {
        let center = w.a.xyz + shift;
        let hu = w.b.xyz;
        let hv = w.c.xyz;
        let q = (c_hi - center) + c_lo;
        let lu = length(hu);
        let lv = length(hv);
        let eu = hu / lu;
        let ev = hv / lv;
        let u = clamp(dot(q, eu), -lu, lu);
        let v = clamp(dot(q, ev), -lv, lv);
        let dvec = q - (u * eu + v * ev);
        let dist = length(dvec);
        if (dist > 0.0) {
            return vec4<f32>(r - dist, -dvec / dist);
        }
        // Centre exactly on the patch: push along the patch normal.
        return vec4<f32>(r - dist, -cross(eu, ev));
    }
    if (w.kind == WALL_BOX) {
        // Box-relative coordinates: c - min; the box spans [0, max - min].
        let ext = w.b.xyz - w.a.xyz;
        let cr = (c_hi - (w.a.xyz + shift)) + c_lo;
        let p = clamp(cr, vec3<f32>(0.0), ext);
        let dvec = cr - p;
        let dist = length(dvec);
        if (dist > 0.0) {
            return vec4<f32>(r - dist, -dvec / dist);
        }
        // Centre inside the box: leave through the nearest face.
        let dlo = cr;
        let dhi = ext - cr;
        var best = dlo.x;
        var n = vec3<f32>(1.0, 0.0, 0.0);
        if (dhi.x < best) {
            best = dhi.x;
            n = vec3<f32>(-1.0, 0.0, 0.0);
        }
        if (dlo.y < best) {
            best = dlo.y;
            n = vec3<f32>(0.0, 1.0, 0.0);
        }
        if (dhi.y < best) {
            best = dhi.y;
            n = vec3<f32>(0.0, -1.0, 0.0);
        }
        if (dlo.z < best) {
            best = dlo.z;
            n = vec3<f32>(0.0, 0.0, 1.0);
        }
        if (dhi.z < best) {
            best = dhi.z;
            n = vec3<f32>(0.0, 0.0, -1.0);
        }
        return vec4<f32>(r + best, n);
    }
    return vec4<f32>(-1.0, 0.0, 0.0, 1.0);
}

@compute @workgroup_size(WG)
fn pairs(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let i = linear_index(gid, nwg);
    let n_sph = params.n_spheres;
    if (i >= n_sph) {
        return;
    }
    let dt = params.dt;
    let prime = params.prime != 0u;
    let si = spheres[i];
    let xi = si.pos_r.xyz;
    let li = si.pos_lo.xyz;
    let ri = si.pos_r.w;
    let vi = si.vel_m.xyz;
    let mi = si.vel_m.w;
    let wi = si.omega.xyz;
    let row = si.ids.y * MAX_MATERIALS;
    var overlap = false;
    let count = nbr[i];
    let zero = PairOut(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0));
    let concrete_i = si.ids.y == concrete.material;
    let feed = concrete.concrete_feed != 0u;
    for (var s = 0u; s < count; s = s + 1u) {
        let slot = slot_index(i, s, n_sph);
        let j = nbr[n_sph + slot];
        // The reach test needs the partner's centre, radius and material and the history's
        // delta (its head): ~40 % of a settled bed's listed pairs are out of reach with no
        // history and load nothing more. The partner's motion and the full history come after.
        let pj = spheres[j].pos_r;
        let lj = spheres[j].pos_lo.xyz;
        let mat_j = spheres[j].ids.y;
        let concrete_j = mat_j == concrete.material;
        if (concrete_i && concrete_j && bonded(i, j)) {
            // Bonded neighbours interact through the bond only.
            pair_out_set(slot, zero);
            continue;
        }
        let d = separation(xi, li, pj.xyz, lj);
        let rj = pj.w;
        let cut = ri + rj;
        let d2 = dot(d, d);
        if (d2 >= cut * cut && hist_head(slot).w <= 0.0) {
            pair_out_set(slot, zero);
            continue;
        }
        // Which sides' abrasion accounts this contact feeds (bit 1: owner, bit 2: partner).
        let flags = 2.0 * f32(concrete_i && (!concrete_j || feed)) + 4.0 * f32(concrete_j && (!concrete_i || feed));
        var h = hist_get(slot);
        let dist = sqrt(d2);
        if (dist <= 0.0) {
            pair_out_set(slot, zero);
            continue;
        }
        let nrm = d / dist;
        let delta = cut - dist;
        let ai = (ri - 0.5 * delta) * nrm;
        let aj = -(rj - 0.5 * delta) * nrm;
        let vj = spheres[j].vel_m;
        let wj = spheres[j].omega.xyz;
        let vr = (vi + cross(wi, ai)) - (vj.xyz + cross(wj, aj));
        let d_old = h.xi_d.w;
        var vr_old = vec3<f32>(0.0);
        if (d_old > 0.0) {
            let n_old = h.normal.xyz;
            let oi = sphere_old[i];
            let oj = sphere_old[j];
            vr_old = (oi.vel.xyz + cross(oi.omega.xyz, (ri - 0.5 * d_old) * n_old))
                - (oj.vel.xyz + cross(oj.omega.xyz, -(rj - 0.5 * d_old) * n_old));
        }
        let mj = vj.w;
        let m_eff = mi * mj / (mi + mj);
        let r_eff = ri * rj / (ri + rj);
        let out = contact_law(scene.pairs[row + mat_j], delta, nrm, vr, vr_old, m_eff, r_eff, &h, dt, prime);
        hist_set(slot, h);
        var de = out.d_energy;
        if (prime) {
            de = out.elastic;
        }
        if (out.touching) {
            let ti = cross(ai, out.force);
            let tj = cross(aj, -out.force);
            pair_out_set(slot, PairOut(vec4<f32>(out.force, de), vec4<f32>(ti, out.elastic), vec4<f32>(tj, 1.0 + flags)));
            if (delta > params.max_overlap_ratio * min(ri, rj)) {
                overlap = true;
            }
        } else {
            pair_out_set(slot, PairOut(vec4<f32>(0.0, 0.0, 0.0, de), vec4<f32>(0.0), vec4<f32>(0.0, 0.0, 0.0, flags)));
        }
    }
    if (overlap) {
        flag_error(ERR_OVERLAP, i);
    }
}

@compute @workgroup_size(WG)
fn walls(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let i = linear_index(gid, nwg);
    if (i >= params.n_spheres) {
        return;
    }
    let nw = params.n_walls;
    let dt = params.dt;
    let prime = params.prime != 0u;
    let si = spheres[i];
    let xi = si.pos_r.xyz;
    let li = si.pos_lo.xyz;
    let ri = si.pos_r.w;
    let vi = si.vel_m.xyz;
    let mi = si.vel_m.w;
    let wi = si.omega.xyz;
    let row = si.ids.y * MAX_MATERIALS;
    var f = vec3<f32>(0.0);
    var t = vec3<f32>(0.0);
    var acc = energy[i].acc;
    var elastic = 0.0;
    var n_wall = 0u;
    var overlap = false;
    let t_wall = f32(atomicLoad(&status.step)) * dt;
    let n_walls = select(0u, nw, si.ids.z != 0u);
    for (var w = 0u; w < n_walls; w = w + 1u) {
        let wall = scene.walls[w];
        let gap = wall_gap(wall, xi, li, ri, t_wall);
        let delta = gap.x;
        let nrm = gap.yzw;
        let at = w * params.n_spheres + i;
        // Apart with no history (most (sphere, wall) entries): only the head's delta is read.
        if (delta <= 0.0 && wall_hist_head(at).w <= 0.0) {
            continue;
        }
        var wh = wall_hist_get(at);
        var h = ContactHist(wh.xi_d, wh.force, wh.normal);
        let ai = (ri - 0.5 * delta) * nrm;
        let vw = wall.vel.xyz;
        let vr = (vi + cross(wi, ai)) - vw;
        var vr_old = vec3<f32>(0.0);
        if (h.xi_d.w > 0.0) {
            let oi = sphere_old[i];
            vr_old = (oi.vel.xyz + cross(oi.omega.xyz, (ri - 0.5 * h.xi_d.w) * h.normal.xyz)) - vw;
        }
        let out = contact_law(scene.pairs[row + wall.material], delta, nrm, vr, vr_old, mi, ri, &h, dt, prime);
        wh.xi_d = h.xi_d;
        wh.force = h.force;
        wh.normal = h.normal;
        var de = 0.5 * out.d_energy;
        if (prime) {
            de = 0.5 * out.elastic;
        }
        acc = kahan_add(acc, de);
        wh.energy = vec4<f32>(kahan_add(wh.energy.xy, de), wh.energy.zw);
        wall_hist_set(at, wh);
        if (out.touching) {
            f = f + out.force;
            t = t + cross(ai, out.force);
            elastic = elastic + out.elastic;
            n_wall = n_wall + 1u;
            if (delta > params.max_overlap_ratio * ri) {
                overlap = true;
            }
        }
    }
    sphere_ft[i] = ForceTorque(vec4<f32>(f, 0.0), vec4<f32>(t, 0.0));
    energy[i] = SphereEnergy(acc, elastic, n_wall << 16u);
    if (overlap) {
        flag_error(ERR_OVERLAP, i);
    }
}

@compute @workgroup_size(WG)
fn gather(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let i = linear_index(gid, nwg);
    let n_sph = params.n_spheres;
    if (i >= n_sph) {
        return;
    }
    let cap = params.nbr_cap;
    var f = sphere_ft[i].force.xyz;
    var t = sphere_ft[i].torque.xyz;
    var e = energy[i];
    var acc = e.acc;
    var elastic = e.elastic;
    var abr = wear[i].abrasion;
    var n_pair = 0u;
    // Own slots (this sphere is the owner: abrasion bit 2), then incoming ones (bit 4).
    let own = nbr[i];
    let n_in = inc[i];
    for (var k = 0u; k < own + n_in; k = k + 1u) {
        var po: PairOut;
        var sign = 1.0;
        var bit = 2u;
        if (k < own) {
            po = pair_out_get(slot_index(i, k, n_sph));
        } else {
            let key = inc[n_sph + i * cap + (k - own)];
            po = pair_out_get(slot_index(key / cap, key % cap, n_sph));
            sign = -1.0;
            bit = 4u;
        }
        let flags = u32(po.tj_on.w);
        if (flags != 0u || po.f_de.w != 0.0) {
            f = f + sign * po.f_de.xyz;
            if (sign > 0.0) {
                t = t + po.ti_el.xyz;
            } else {
                t = t + po.tj_on.xyz;
            }
            acc = kahan_add(acc, 0.5 * po.f_de.w);
            if ((flags & bit) != 0u) {
                abr = kahan_add(abr, 0.5 * po.f_de.w);
            }
            elastic = elastic + 0.5 * po.ti_el.w;
            n_pair = n_pair + (flags & 1u);
        }
    }
    sphere_ft[i] = ForceTorque(vec4<f32>(f, 0.0), vec4<f32>(t, 0.0));
    energy[i] = SphereEnergy(acc, elastic, e.contacts | n_pair);
    wear[i].abrasion = abr;
    atomicMax(&status.max_contacts, n_pair + (e.contacts >> 16u));
}
