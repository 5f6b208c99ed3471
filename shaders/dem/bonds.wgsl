//! Concrete bonds, the twin of `cpu::bond_force` and the bond gather of
//! `CpuBackend::bond_pass`: same operations in the same order, no float atomics.
//!
//! * `forces` (one thread per bond; r `spheres`, `sphere_old`, `wear`, `home`; rw `bonds`,
//!   `status`; w `bond_out`): the stretch from displacements about the spheres' home positions
//!   and the rest separation d0 (a foundation bond: an isotropic spring to the anchor, no
//!   shear spring), the shear spring rotated into the tangent plane and advanced, the tensile
//!   (and optional Mohr-Coulomb) check against f_b = A ((1 - g_a) + (1 - g_b)) s0 / 2 with
//!   g = min(1, gamma_factor sum dE_nm), and first: an end at g = 1 breaks the bond whatever
//!   its load (BREAK_ABRADED, MODEL.md §2); a bond that breaks records mode, place and step
//!   and flags a rebuild (its pair becomes an ordinary contact). Energy: the trapezoid term.
//! * `gather` (one thread per sphere; r `bond_inc`, `bond_out`; rw `sphere_ft`, `energy`,
//!   `wear`): adds its incident bonds in bond order: +F or -F, its torque, the bond work (1/2,
//!   all of a foundation bond's) into `wear.bond`, the elastic energy likewise.

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<uniform> concrete: ConcreteParams;
@group(0) @binding(2) var<storage, read> spheres: array<Sphere>;
@group(0) @binding(3) var<storage, read> sphere_old: array<SphereOld>;
@group(0) @binding(4) var<storage, read_write> bonds: array<Bond>;
@group(0) @binding(5) var<storage, read_write> bond_out: array<BondOut>;
@group(0) @binding(6) var<storage, read_write> wear: array<Wear>;
@group(0) @binding(7) var<storage, read> home: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> status: Status;
@group(0) @binding(9) var<storage, read> bond_inc: array<u32>;
@group(0) @binding(10) var<storage, read_write> sphere_ft: array<ForceTorque>;
@group(0) @binding(11) var<storage, read_write> energy: array<SphereEnergy>;

fn fracture_ratio(w: Wear) -> f32 {
    return clamp(concrete.gamma_factor * (w.abrasion.x - w.abrasion.y), 0.0, 1.0);
}

/// Displacement of sphere i from home: (hi - hi0) + (lo - lo0).
fn disp(i: u32, s: Sphere) -> vec3<f32> {
    return (s.pos_r.xyz - home[2u * i].xyz) + (s.pos_lo.xyz - home[2u * i + 1u].xyz);
}

@compute @workgroup_size(WG)
fn forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = linear_index(gid, nwg);
    if (k >= concrete.n_bonds) {
        return;
    }
    var bd = bonds[k];
    let foundation = bd.ids.y == NO_PARTNER;
    bond_out[k] = BondOut(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0, 0.0, 0.0, select(0.0, 1.0, foundation)));
    if (bd.ids.z != BOND_INTACT) {
        return;
    }
    let prime = params.prime != 0u;
    let a = bd.ids.x;
    let sa = spheres[a];
    let ua = disp(a, sa);
    var d0 = vec3<f32>(0.0);
    var e = -ua;
    var vb = vec3<f32>(0.0);
    var wb = vec3<f32>(0.0);
    var ob_vel = vec3<f32>(0.0);
    var ob_omega = vec3<f32>(0.0);
    var gb = 0.0;
    let ga = fracture_ratio(wear[a]);
    if (foundation) {
        gb = ga;
    } else {
        let j = bd.ids.y;
        let sb = spheres[j];
        let ob = sphere_old[j];
        d0 = bd.anchor.xyz;
        e = disp(j, sb) - ua;
        vb = sb.vel_m.xyz;
        wb = sb.omega.xyz;
        ob_vel = ob.vel.xyz;
        ob_omega = ob.omega.xyz;
        gb = fracture_ratio(wear[j]);
    }
    let d_vec = d0 + e;
    let dist = length(d_vec);
    var n = vec3<f32>(0.0, 0.0, 1.0);
    if (dist > 0.0) {
        n = d_vec / dist;
    }
    let l0 = bd.anchor.w;
    var stretch = dist;
    if (!foundation) {
        stretch = (dot(e, e) + 2.0 * dot(d0, e)) / (dist + l0);
    }
    let arm_a = 0.5 * dist * n;
    let arm_b = -0.5 * dist * n;
    let vr = (sa.vel_m.xyz + cross(sa.omega.xyz, arm_a)) - (vb + cross(wb, arm_b));
    let oa = sphere_old[a];
    let n_old = bd.normal.xyz;
    let d_old = bd.normal.w;
    let vr_old = (oa.vel.xyz + cross(oa.omega.xyz, 0.5 * d_old * n_old))
        - (ob_vel + cross(ob_omega, -0.5 * d_old * n_old));
    let f_old = bd.force.xyz;
    var xi = bd.xi.xyz;
    let l2 = dot(xi, xi);
    if (l2 > 0.0) {
        xi = xi - dot(xi, n) * n;
        let l2n = dot(xi, xi);
        if (l2n > 0.0) {
            xi = xi * sqrt(l2 / l2n);
        }
    }
    if (!prime) {
        let vt = vr - dot(vr, n) * n;
        xi = xi + vt * params.dt;
    }
    if (foundation) {
        xi = vec3<f32>(0.0);
    }
    let fn_tension = concrete.kn * stretch;
    let fs = -concrete.ks * xi;
    let fb = concrete.area * 0.5 * ((1.0 - ga) + (1.0 - gb)) * concrete.sigma0;
    let shear_limit = concrete.cohesion * concrete.area + concrete.shear_mu * max(-fn_tension, 0.0);
    var mode = BREAK_NONE;
    if (ga >= 1.0 || gb >= 1.0) {
        mode = BREAK_ABRADED;
    } else if (fn_tension > fb) {
        mode = BREAK_TENSION;
    } else if (concrete.shear_on != 0u && length(fs) > shear_limit) {
        mode = BREAK_SHEAR;
    }
    var force = vec3<f32>(0.0);
    var elastic = 0.0;
    if (mode == BREAK_NONE) {
        force = fn_tension * n + fs;
        elastic = 0.5 * concrete.kn * stretch * stretch + 0.5 * concrete.ks * dot(xi, xi);
    }
    var de = -0.5 * (dot(f_old, vr_old) + dot(force, vr)) * params.dt;
    if (prime) {
        de = elastic;
    }
    let ta = cross(arm_a, force);
    let tb = cross(arm_b, -force);
    bond_out[k] = BondOut(vec4<f32>(force, de), vec4<f32>(ta, elastic), vec4<f32>(tb, select(0.0, 1.0, foundation)));
    bd.xi = vec4<f32>(xi, stretch);
    bd.force = vec4<f32>(force, 0.0);
    bd.normal = vec4<f32>(n, dist);
    if (mode != BREAK_NONE) {
        bd.ids.z = 0u;
        bd.ids.w = mode;
        bd.broken = vec4<f32>(sa.pos_r.xyz, f32(atomicLoad(&status.step)));
        atomicStore(&status.rebuild_flag, 1u);
    }
    bonds[k] = bd;
}

@compute @workgroup_size(WG)
fn gather(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    let n = params.n_spheres;
    if (i >= n) {
        return;
    }
    let count = bond_inc[i];
    if (count == 0u) {
        return;
    }
    let cap = concrete.bond_cap;
    var f = sphere_ft[i].force.xyz;
    var t = sphere_ft[i].torque.xyz;
    var acc = wear[i].bond;
    var el = energy[i].elastic;
    for (var s = 0u; s < count; s = s + 1u) {
        let e = bond_inc[n + i * cap + s];
        let o = bond_out[e / 2u];
        var share = 0.5;
        if (o.tb.w != 0.0) {
            share = 1.0;
        }
        if (e % 2u == 0u) {
            f = f + o.f_de.xyz;
            t = t + o.ta_el.xyz;
        } else {
            f = f - o.f_de.xyz;
            t = t + o.tb.xyz;
        }
        acc = kahan_add(acc, share * o.f_de.w);
        el = el + share * o.ta_el.w;
    }
    sphere_ft[i] = ForceTorque(vec4<f32>(f, 0.0), vec4<f32>(t, 0.0));
    wear[i].bond = acc;
    energy[i].elastic = el;
}
