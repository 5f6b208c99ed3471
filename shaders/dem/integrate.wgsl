//! Rigid-body integration (KDK leapfrog), the twin of `CpuBackend::{kick_drift,
//! update_members, gather_kick}` with the same operations in the same order.
//!
//! * `admit` (one thread per body, scenes with feed bodies only; r `spheres`, `offsets`,
//!   `cell_start`, `sorted`, rw `bodies`, `status`): a pending body due at this step enters if
//!   its spot is free (`spot_free`, the twin of `dem::entry`, on the spheres the previous step
//!   left, the candidates from the last rebuild's grid) and flags a rebuild.
//! * `kick_drift` (one thread per active body; r `body_ft`, `body_ext`, rw `bodies`): v += (F/m + g) dt/2,
//!   w += I_w^-1 T dt/2, (x_hi, x_lo) += v dt (two-sum), q <- normalize(quat_exp(w dt) * q).
//! * `update_members` (one thread per sphere; r `bodies`, `offsets`, rw `spheres`): world centre
//!   (X_hi, X_lo) + R o as a split position, velocity V + w x (R o), w, vel_m.w = body mass,
//!   ids.z = active, ids.w = insertion step while pending (radius, body and material kept).
//! * `gather_kick` (one thread per body; r `sphere_ft`, `spheres`, w `body_ft`, rw `bodies`,
//!   `status`): F = sum of member forces, T = sum (tau + (x_s - X) x F_s) in member order,
//!   stored into `body_ft`; unless priming, the external work of the step booked into
//!   `ext_work`, the second half kick and the finiteness check (ERR_NONFINITE, flagged with the
//!   body's first sphere); a body that leaves through an outflow plane clears its members'
//!   `ids.z` at once (w `spheres`).
//! External loads (`body_ext`, `ExternalForces::set_external`; zero unless set): both half kicks
//! use F = body_ft + body_ext (`body_ft` keeps the contact and bond sums only, as on the CPU);
//! their work (F·v + T·ω) dt at the half-step v, ω goes into a compensated account per body.
//! Invariant: members of a body are contiguous, [members.x, members.x + members.y).

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> bodies: array<Body>;
@group(0) @binding(2) var<storage, read_write> body_ft: array<ForceTorque>;
@group(0) @binding(3) var<storage, read> offsets: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> spheres: array<Sphere>;
@group(0) @binding(5) var<storage, read> sphere_ft: array<ForceTorque>;
@group(0) @binding(6) var<storage, read_write> status: Status;
@group(0) @binding(7) var<uniform> scene: SceneUniform;
@group(0) @binding(8) var<storage, read_write> passage: array<u32>;
@group(0) @binding(9) var<storage, read_write> sphere_old: array<SphereOld>;
/// External force and torque per body (N, N·m about the centre of mass), held over steps.
@group(0) @binding(10) var<storage, read> body_ext: array<ForceTorque>;
/// Work of `body_ext` per body since t = 0: compensated sum (s, c), J; value s − c.
@group(0) @binding(11) var<storage, read_write> ext_work: array<vec2<f32>>;
/// The contact grid of the last rebuild (`bin.wgsl`), for `admit`'s candidates.
@group(0) @binding(12) var<storage, read> cell_start: array<u32>;
@group(0) @binding(13) var<storage, read> sorted: array<u32>;

/// q v q^-1 for a unit quaternion, in glam's operation order.
fn quat_rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let b = q.xyz;
    let b2 = dot(b, b);
    return (v * (q.w * q.w - b2) + b * (dot(v, b) * 2.0)) + cross(b, v) * (q.w * 2.0);
}

fn quat_conj(q: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(-q.xyz, q.w);
}

/// Hamilton product l * r, in glam's operation order.
fn quat_mul(l: vec4<f32>, r: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(
        (l.w * r.x + l.x * r.w) + (l.y * r.z - l.z * r.y),
        (l.w * r.y - l.x * r.z) + (l.y * r.w + l.z * r.x),
        (l.w * r.z + l.x * r.y) + (l.z * r.w - l.y * r.x),
        (l.w * r.w - l.x * r.x) + (-(l.y * r.y) - l.z * r.z),
    );
}

/// `cpu::quat_exp`: rotation by |r| about r/|r|; Taylor series to O(theta^6) below
/// theta = 0.1 rad (no sin/cos per body and step), exact (glam's `from_scaled_axis`) above.
fn quat_exp(r: vec3<f32>) -> vec4<f32> {
    let t2 = dot(r, r);
    if (t2 < 1e-2) {
        // sin(theta/2)/theta = 1/2 - theta^2/48 + theta^4/3840; cos(theta/2) = 1 - theta^2/8 + theta^4/384
        let s = 0.5 - t2 * (1.0 / 48.0) + t2 * t2 * (1.0 / 3840.0);
        let c = 1.0 - t2 * 0.125 + t2 * t2 * (1.0 / 384.0);
        return vec4<f32>(r * s, c);
    }
    let angle = sqrt(t2);
    let axis = r / angle;
    let h = angle * 0.5;
    return vec4<f32>(axis * sin(h), cos(h));
}

/// I_w^-1 t with I_w^-1 = R diag(1/I) R^T, t / I when isotropic (a zero principal moment
/// gives zero response).
fn inv_inertia_world(q: vec4<f32>, inertia: vec3<f32>, t: vec3<f32>) -> vec3<f32> {
    if (inertia.x == inertia.y && inertia.y == inertia.z) {
        if (inertia.x > 0.0) {
            return t / inertia.x;
        }
        return vec3<f32>(0.0);
    }
    let tb = quat_rotate(quat_conj(q), t);
    let inv = vec3<f32>(
        select(0.0, 1.0 / inertia.x, inertia.x > 0.0),
        select(0.0, 1.0 / inertia.y, inertia.y > 0.0),
        select(0.0, 1.0 / inertia.z, inertia.z > 0.0),
    );
    return quat_rotate(q, tb * inv);
}

/// Half kick of one body with force f and torque t: v += (f/m + g) dt/2, L += t dt/2.
fn half_kick(b: ptr<function, Body>, f: vec3<f32>, t: vec3<f32>) {
    let half = 0.5 * params.dt;
    let m = (*b).pos_mass.w;
    let v = (*b).vel.xyz + (f / m + params.gravity.xyz) * half;
    let l = (*b).ang_mom.xyz + t * (0.5 * params.dt);
    (*b).vel = vec4<f32>(v, (*b).vel.w);
    (*b).ang_mom = vec4<f32>(l, (*b).ang_mom.w);
}

fn rot_f32(q: vec4<f32>, x: vec3<f32>) -> vec3<f32> {
    let v = q.xyz;
    let vx = cross(v, x);
    return x + 2.0 * q.w * vx + 2.0 * cross(v, vx);
}

fn rot_inv_f32(q: vec4<f32>, x: vec3<f32>) -> vec3<f32> {
    let v = q.xyz;
    let vx = cross(v, x);
    return x - 2.0 * q.w * vx + 2.0 * cross(v, vx);
}

/// `clump::rotate_free`: free rotation of an asymmetric body by dt with world angular momentum
/// l (the symplectic splitting 3, 2, 1, 2, 3 into exact rotations about the principal axes).
/// Writes the new orientation into `q`, returns the world angular velocity.
fn rotate_free(q: ptr<function, vec4<f32>>, l_world: vec3<f32>, inertia: vec3<f32>, dt: f32) -> vec3<f32> {
    var qq = *q;
    var l = rot_inv_f32(qq, l_world);
    let h = 0.5 * dt;
    let axes = array<u32, 5>(2u, 1u, 0u, 1u, 2u);
    let taus = array<f32, 5>(h, h, dt, h, h);
    for (var n = 0u; n < 5u; n = n + 1u) {
        let k = axes[n];
        let theta = taus[n] * l[k] / inertia[k];
        let c = cos(0.5 * theta);
        let s = sin(0.5 * theta);
        let i = (k + 1u) % 3u;
        let j = (k + 2u) % 3u;
        let cc = c * c - s * s;
        let ss = 2.0 * s * c;
        let li = l[i];
        let lj = l[j];
        l[i] = cc * li + ss * lj;
        l[j] = -ss * li + cc * lj;
        let v = qq.xyz;
        let w = qq.w;
        var p = vec3<f32>(0.0);
        p[k] = s;
        let vxp = cross(v, p);
        qq = vec4<f32>(
            w * p.x + c * v.x + vxp.x,
            w * p.y + c * v.y + vxp.y,
            w * p.z + c * v.z + vxp.z,
            c * w - v[k] * s,
        );
    }
    let nrm = 1.0 / sqrt(qq.x * qq.x + qq.y * qq.y + qq.z * qq.z + qq.w * qq.w);
    qq = qq * nrm;
    *q = qq;
    return rot_f32(qq, l / inertia);
}

/// `entry::holds_back`: sphere j may hold back body `body` (its label `ids.x`), due at step
/// `entry`: j is active, or pending and due before it (an earlier step, or the same step and a
/// lower body index).
fn holds_back(j: Sphere, body: u32, entry: u32) -> bool {
    return j.ids.z != 0u || (j.ids.w != 0u && (j.ids.w < entry || (j.ids.w == entry && j.ids.x < body)));
}

/// `entry::dist2`: squared separation of two split positions.
fn dist2(a_hi: vec3<f32>, a_lo: vec3<f32>, b_hi: vec3<f32>, b_lo: vec3<f32>) -> f32 {
    let d = (a_hi - b_hi) + (a_lo - b_lo);
    return d.x * d.x + d.y * d.y + d.z * d.z;
}

/// Whether sphere j overlaps a member of body b (bounding sphere of radius `reach` about the
/// centre first, with 1 % to spare).
fn overlaps_members(sj: Sphere, b: Body, reach: f32) -> bool {
    let near = 1.01 * (reach + sj.pos_r.w);
    if (dist2(b.pos_mass.xyz, b.pos_lo.xyz, sj.pos_r.xyz, sj.pos_lo.xyz) >= near * near) {
        return false;
    }
    for (var i = b.members.x; i < b.members.x + b.members.y; i = i + 1u) {
        let si = spheres[i];
        let rr = si.pos_r.w + sj.pos_r.w;
        if (dist2(si.pos_r.xyz, si.pos_lo.xyz, sj.pos_r.xyz, sj.pos_lo.xyz) < rr * rr) {
            return true;
        }
    }
    return false;
}

/// `entry::spot_free`: no member of pending body b overlaps a sphere that holds it back, in
/// the `spheres` array as the previous step left it. The candidates come from the contact
/// grid of the last rebuild: every sphere is within skin/2 of where it was binned, so one that
/// reaches a member (within reach + r_max of the centre) lies in the cells within
/// 1.01 reach + cell edge (≥ reach + r_max + skin) of it; the exact test decides, as on the CPU.
fn spot_free(b: Body) -> bool {
    var reach = 0.0;
    for (var i = b.members.x; i < b.members.x + b.members.y; i = i + 1u) {
        let o = offsets[i].xyz;
        reach = max(reach, sqrt(o.x * o.x + o.y * o.y + o.z * o.z) + spheres[i].pos_r.w);
    }
    let label = spheres[b.members.x].ids.x;
    let rho = 1.01 * reach + params.grid_origin.w;
    let c0 = cell_coords(b.pos_mass.xyz - vec3<f32>(rho));
    let c1 = cell_coords(b.pos_mass.xyz + vec3<f32>(rho));
    for (var z = c0.z; z <= c1.z; z = z + 1) {
        for (var y = c0.y; y <= c1.y; y = y + 1) {
            for (var x = c0.x; x <= c1.x; x = x + 1) {
                let c = cell_index(vec3<i32>(x, y, z));
                for (var t = cell_start[c]; t < cell_start[c + 1u]; t = t + 1u) {
                    let sj = spheres[sorted[t]];
                    if (holds_back(sj, label, b.members.w) && overlaps_members(sj, b, reach)) {
                        return false;
                    }
                }
            }
        }
    }
    return true;
}

/// Feed entry (`dem::entry`), before `kick_drift`: a pending body due at this step enters if
/// its spot is free (and flags a rebuild); else it waits, its state untouched. Each thread
/// writes only its own body's state word; the tests read `spheres`, which no thread writes.
@compute @workgroup_size(WG)
fn admit(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let k = linear_index(gid, nwg);
    if (k >= params.n_bodies) {
        return;
    }
    let m = bodies[k].members;
    // `status.step` counts completed steps; this is step + 1, as on the CPU path.
    if (m.z != BODY_PENDING || atomicLoad(&status.step) + 1u < m.w) {
        return;
    }
    if (spot_free(bodies[k])) {
        // Enters now with its initial state; the lists take it in at this step's rebuild.
        bodies[k].members.z = BODY_ACTIVE;
        atomicStore(&status.rebuild_flag, 1u);
    }
}

@compute @workgroup_size(WG)
fn kick_drift(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let k = linear_index(gid, nwg);
    if (k >= params.n_bodies) {
        return;
    }
    var b = bodies[k];
    // Pending bodies enter in `admit`, before this pass.
    if (b.members.z != BODY_ACTIVE) {
        return;
    }
    let ft = body_ft[k];
    let ext = body_ext[k];
    half_kick(&b, ft.force.xyz + ext.force.xyz, ft.torque.xyz + ext.torque.xyz);
    let dt = params.dt;
    let x_hi = b.pos_mass.xyz;
    let x_lo = b.pos_lo.xyz;
    // Split position: (hi, lo) += v dt by an exact two-sum per axis (`types::split_add`).
    let dx = b.vel.xyz * dt;
    for (var c = 0; c < 3; c = c + 1) {
        let hl = two_sum(b.pos_mass[c], b.pos_lo[c] + dx[c]);
        b.pos_mass[c] = hl.x;
        b.pos_lo[c] = hl.y;
    }
    // `cpu::rotate`: exact for isotropic bodies, the free-body splitting otherwise.
    let inertia = b.inertia.xyz;
    let l = b.ang_mom.xyz;
    let q_old = b.quat;
    let w_old = inv_inertia_world(q_old, inertia, l);
    // Members' motion at the old orientation (the energy trapezoid's old term).
    for (var s = b.members.x; s < b.members.x + b.members.y; s = s + 1u) {
        let o = offsets[s].xyz;
        var vo = b.vel.xyz;
        if (!all(o == vec3<f32>(0.0))) {
            vo = b.vel.xyz + cross(w_old, quat_rotate(q_old, o));
        }
        sphere_old[s] = SphereOld(vec4<f32>(vo, 0.0), vec4<f32>(w_old, 0.0));
    }
    if (inertia.x == inertia.y && inertia.y == inertia.z) {
        var w = vec3<f32>(0.0);
        if (inertia.x > 0.0) {
            w = l / inertia.x;
        }
        let q = quat_mul(quat_exp(w * dt), b.quat);
        // glam's Vec4::normalize: q / sqrt((x^2 + z^2) + (y^2 + w^2)).
        b.quat = q / sqrt((q.x * q.x + q.z * q.z) + (q.y * q.y + q.w * q.w));
        b.omega = vec4<f32>(w, b.omega.w);
    } else {
        var q = b.quat;
        let w = rotate_free(&q, l, inertia, dt);
        b.quat = q;
        b.omega = vec4<f32>(w, b.omega.w);
    }
    bodies[k] = b;
    // Passage planes: crossings of the centre, by direction.
    let np = scene.n_passage;
    for (var p = 0u; p < np; p = p + 1u) {
        let pl = scene.planes[MAX_PLANES + p];
        let s0 = dot((x_hi - pl.point.xyz) + x_lo, pl.normal.xyz);
        let s1 = dot((b.pos_mass.xyz - pl.point.xyz) + b.pos_lo.xyz, pl.normal.xyz);
        let base = 2u * (k * np + p);
        if (s0 < 0.0 && s1 >= 0.0) {
            passage[base] = passage[base] + 1u;
        } else if (s0 >= 0.0 && s1 < 0.0) {
            passage[base + 1u] = passage[base + 1u] + 1u;
        }
    }
}

@compute @workgroup_size(WG)
fn update_members(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let s = linear_index(gid, nwg);
    if (s >= params.n_spheres) {
        return;
    }
    var sp = spheres[s];
    let b = bodies[sp.ids.x];
    let o = offsets[s].xyz;
    let w = b.omega.xyz;
    if (all(o == vec3<f32>(0.0))) {
        // A centred member: the same bits as the general branch, without the rotation.
        sp.pos_r = vec4<f32>(b.pos_mass.xyz, sp.pos_r.w);
        sp.pos_lo = vec4<f32>(b.pos_lo.xyz, 0.0);
        sp.vel_m = vec4<f32>(b.vel.xyz, b.pos_mass.w);
    } else {
        let r = quat_rotate(b.quat, o);
        var hi = vec3<f32>(0.0);
        var lo = vec3<f32>(0.0);
        for (var c = 0; c < 3; c = c + 1) {
            let hl = two_sum(b.pos_mass[c], r[c]);
            hi[c] = hl.x;
            lo[c] = hl.y + b.pos_lo[c];
        }
        sp.pos_r = vec4<f32>(hi, sp.pos_r.w);
        sp.pos_lo = vec4<f32>(lo, 0.0);
        sp.vel_m = vec4<f32>(b.vel.xyz + cross(w, r), b.pos_mass.w);
    }
    sp.omega = vec4<f32>(w, sp.omega.w);
    sp.ids.z = select(0u, 1u, b.members.z == BODY_ACTIVE);
    sp.ids.w = select(0u, b.members.w, b.members.z == BODY_PENDING);
    spheres[s] = sp;
}

@compute @workgroup_size(WG)
fn gather_kick(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let k = linear_index(gid, nwg);
    if (k >= params.n_bodies) {
        return;
    }
    var b = bodies[k];
    if (b.members.z != BODY_ACTIVE) {
        return;
    }
    let x = b.pos_mass.xyz;
    let xl = b.pos_lo.xyz;
    var f = vec3<f32>(0.0);
    var t = vec3<f32>(0.0);
    let first = b.members.x;
    for (var s = first; s < first + b.members.y; s = s + 1u) {
        let fs = sphere_ft[s].force.xyz;
        let arm = (spheres[s].pos_r.xyz - x) + (spheres[s].pos_lo.xyz - xl);
        f = f + fs;
        t = t + (sphere_ft[s].torque.xyz + cross(arm, fs));
    }
    body_ft[k] = ForceTorque(vec4<f32>(f, 0.0), vec4<f32>(t, 0.0));
    if (params.prime != 0u) {
        return;
    }
    // v, ω are the half-step values here: F·Δx and T·Δθ of the step (`cpu::gather_kick`).
    let ext = body_ext[k];
    let work = (dot(ext.force.xyz, b.vel.xyz) + dot(ext.torque.xyz, b.omega.xyz)) * params.dt;
    ext_work[k] = kahan_add(ext_work[k], work);
    half_kick(&b, f + ext.force.xyz, t + ext.torque.xyz);
    let w = inv_inertia_world(b.quat, b.inertia.xyz, b.ang_mom.xyz);
    b.omega = vec4<f32>(w, b.omega.w);
    for (var p = 0u; p < scene.n_outflow; p = p + 1u) {
        let pl = scene.planes[p];
        if (dot((x - pl.point.xyz) + xl, pl.normal.xyz) > 0.0) {
            b.members.z = BODY_REMOVED;
            atomicStore(&status.rebuild_flag, 1u);
            // Out of the next step's entry tests at once, as on the CPU (`dem::entry`).
            for (var s = first; s < first + b.members.y; s = s + 1u) {
                spheres[s].ids.z = 0u;
            }
            break;
        }
    }
    bodies[k] = b;
    if (!(finite3(x) && finite3(b.vel.xyz) && finite3(w))) {
        flag_error(ERR_NONFINITE, first);
    }
}
