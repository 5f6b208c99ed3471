//! Rigid projection on the water's faces (docs/COUPLING.md §2, §4 and AMENDMENT 1 §3), the twin
//! of `coupling::rigid::{impose, reduce, rigid_velocity, hydro_force}`.
//!
//! * `prepare` (bodies; r `bodies`, `spheres`; w `body_c`; rw `body_x`): the body's excess mass
//!   over water beyond the grid's open sides per axis (`outside_excess`, the twin of
//!   `coupling::rigid::outside_excess`) into `body_x.outside`, the last one into `outside_last`;
//!   the body's motion at tⁿ (X = hi + lo,
//!   U, ω) and the box of fluid cells its spheres' ψ can reach (centre ± (r + δ/2)), which is
//!   where `fraction` may have given it cells; sums zeroed.
//! * `impose` (every face of the three components; r `body_c`, `alpha_p`, `owner`,
//!   `face_mask`; rw `u_x`, `u_y`, `u_z`): on each face the fluid step updates (`face_mask`),
//!   with the half weights a = ½ α_p of the two cells L = t − e_c, R = t for their owners (one
//!   weight when both cells have the same owner), u ← max(0, 1 − Σa) u + Σ a (U + ω × r)_c,
//!   r = x_f − X (nearest image on periodic axes). Ghosts are NOT refilled here: the fluid's
//!   ghost fill runs next.
//! * `reduce` (one workgroup per body; r `alpha_p`, `owner`, `face_mask`, `u_*`, `rho`;
//!   rw `body_c`): over the faces of its box, component by component, weights
//!   w = a_b ρ_f h³ (ρ_f = ½(ρ_L + ρ_R), the fluid's padded mixture density):
//!   M_c = Σ w, B row c = Σ w (r × e_c), J = Σ w (r × e_c)(r × e_c)ᵀ, rhs = [Σ w u_c e_c;
//!   Σ w u_c (r × e_c)]. Each thread sums a fixed strided subset of the faces in order, then a
//!   fixed tree over the workgroup: deterministic, no atomics.
//! * `hydro_force` (bodies; r `body_c`, `bodies`; w `body_ext`, `body_x`): (Ũ, ω̃) = K⁻¹ rhs (Gaussian
//!   elimination with partial pivoting, f32; a pivot ≤ 1e-12 of the trace: no load),
//!   F_h = M (Ũ − Uⁿ)/Δt − M g, T_h = R diag(I) Rᵀ (ω̃ − ωⁿ)/Δt into `body_ext` (inactive
//!   bodies: zero), so the DEM sub-steps hold it without a host round trip; into `body_x` the
//!   DEM velocity that load alone gives over the n_sub = Δt/dt sub-steps (the DEM's f32 half
//!   kicks v ← v + (F/m + g) dt/2, `params.dt`) and ω̃.
//! * `switch_cells` (per fluid cell; r `owner`, `owner_old`, `alpha_p`, `alpha_old`, `rho_p`,
//!   `rho_p_old`; w `cell_sw`): the body a cell's change is booked to (its owner, the old one
//!   where it is empty now) and the change of the bodies' excess mass over water
//!   e = α_p (ρ_p − ρ_w) (the relabelled volume is water: `coupling::rigid::switch_momentum`).
//! * `switch_momentum` (one workgroup per body; r `cell_sw`, `face_mask`, `u_*`, `body_c`; rw
//!   `body_x`): the field momentum the change of the fractions made, Σ ½ Δe u_c h³
//!   over the two cells of each booked face (`face_mask` not 0: the updated faces and the
//!   open sides' boundary faces, `coupling::rigid::switch_face`), each half to the cell's
//!   booked body, over the
//!   faces of the body's box widened by one cell (the old cells lie within it: bodies move
//!   < h/2 per step).
//! * `exchange` (bodies; r `body_c` (moments at the new fractions), `bodies`, `body_x`; rw
//!   `body_c`): the motion `impose` writes, (U, ω) = K⁻¹ (rhs − [switched; 0] − [crossed; 0])
//!   with crossed = (outside − outside_last) ⊙ free_vel (the mass that crossed an open side,
//!   `coupling::rigid::crossed_momentum`), plus the DEM's
//!   velocity change beyond `free_vel` (its contacts) and ω_DEM − ω̃; before the first step, and
//!   for bodies without moments, the DEM's motion `prepare` left. The twin of
//!   `CpuCoupled::exchange`.

@group(0) @binding(0) var<uniform> coupling: CouplingParams;
@group(0) @binding(1) var<storage, read> bodies: array<Body>;
@group(0) @binding(2) var<storage, read> spheres: array<Sphere>;
@group(0) @binding(3) var<storage, read_write> body_c: array<BodyCoupling>;
@group(0) @binding(4) var<storage, read> alpha_p: array<f32>;
@group(0) @binding(5) var<storage, read> owner: array<u32>;
/// Faces the fluid step updates, 0/1, compact per component (x fastest), components in order.
@group(0) @binding(6) var<storage, read> face_mask: array<u32>;
/// Padded face velocities of the fluid (`grid::Field` layout with G ghosts), m/s.
@group(0) @binding(7) var<storage, read_write> u_x: array<f32>;
@group(0) @binding(8) var<storage, read_write> u_y: array<f32>;
@group(0) @binding(9) var<storage, read_write> u_z: array<f32>;
/// Padded cell mixture density of the fluid's last `properties`, kg/m³.
@group(0) @binding(10) var<storage, read> rho: array<f32>;
@group(0) @binding(11) var<storage, read_write> body_ext: array<ForceTorque>;
/// The DEM's parameters (its dt for the free kicks).
@group(0) @binding(12) var<uniform> params: Params;
@group(0) @binding(13) var<storage, read_write> body_x: array<BodyExchange>;
/// `owner`, `alpha_p` and `rho_p` of the last step (copied before this step's `fraction`).
@group(0) @binding(14) var<storage, read> owner_old: array<u32>;
@group(0) @binding(15) var<storage, read> alpha_old: array<f32>;
@group(0) @binding(17) var<storage, read> rho_p_old: array<f32>;
/// This step's owner densities (compact), kg/m³.
@group(0) @binding(18) var<storage, read> rho_p: array<f32>;
/// Per fluid cell (compact): the body its change is booked to (owner, else the old owner;
/// NO_OWNER) and the change of α_p (ρ_p − ρ_w) (f32 bits), kg/m³.
@group(0) @binding(16) var<storage, read_write> cell_sw: array<vec2<u32>>;
/// With `coupling.fluid_part` (CouplingBuffers docs), per face in `face_mask`'s layout: the fluid
/// part as its slip from the face value, σ = u_f − u (NO_PART bits: no part yet; u_f − u_imposed
/// between `impose` and `advance_parts`), m/s. Kept as a slip, not as u_f: the body part
/// (u − (1 − A) u_f)/A = u − (1 − A) σ/A then has no cancellation of two f32 face speeds.
@group(0) @binding(19) var<storage, read_write> u_part: array<f32>;
/// The face value while `parts_out` has put the body part into `u_*`, m/s.
@group(0) @binding(20) var<storage, read_write> u_save: array<f32>;
/// The total body weight A of each listed face (0: not listed).
@group(0) @binding(21) var<storage, read_write> face_a: array<f32>;
/// Cell masks of the free-surface test (ping-pong; `near_a` ends with the cells next to one).
@group(0) @binding(22) var<storage, read_write> near_a: array<u32>;
@group(0) @binding(23) var<storage, read_write> near_b: array<u32>;
/// Padded water fraction φ of the fluid (after its step).
@group(0) @binding(24) var<storage, read> phi: array<f32>;

const N_SUMS: u32 = 24u;

fn unit(c: u32) -> vec3<f32> {
    var e = vec3<f32>(0.0);
    e[c] = 1.0;
    return e;
}

/// Face extents of component c.
fn face_dims(c: u32) -> vec3<u32> {
    return coupling.cells.xyz + vec3<u32>(unit(c));
}

/// Offset of component c's faces in `face_mask`.
fn mask_offset(c: u32) -> u32 {
    var off = 0u;
    for (var a = 0u; a < c; a = a + 1u) {
        let d = face_dims(a);
        off = off + d.x * d.y * d.z;
    }
    return off;
}

/// Padded index of triple t in a field of interior extents d.
fn padded(t: vec3<i32>, d: vec3<u32>) -> u32 {
    let g = i32(coupling.periodic.w);
    let np = vec3<i32>(d) + vec3<i32>(2 * g);
    return u32(((t.z + g) * np.y + (t.y + g)) * np.x + (t.x + g));
}

fn u_get(c: u32, i: u32) -> f32 {
    if (c == 0u) {
        return u_x[i];
    } else if (c == 1u) {
        return u_y[i];
    }
    return u_z[i];
}

/// Face position x_f of face t of component c, m.
fn face_pos(c: u32, t: vec3<i32>) -> vec3<f32> {
    let h = coupling.origin_h.w;
    var x = coupling.origin_h.xyz + (vec3<f32>(t) + 0.5) * h;
    x[c] = coupling.origin_h[c] + f32(t[c]) * h;
    return x;
}

/// r = x − X, the nearest image on periodic axes.
fn arm(x: vec3<f32>, centre: vec3<f32>) -> vec3<f32> {
    var d = x - centre;
    for (var a = 0u; a < 3u; a = a + 1u) {
        if (coupling.periodic[a] != 0u) {
            let len = f32(coupling.cells[a]) * coupling.origin_h.w;
            d[a] = d[a] - len * round(d[a] / len);
        }
    }
    return d;
}

/// (owner, ½ α_p) of cell index ci (NO_OWNER, 0 outside the grid or without owner).
fn half_weight(ci: i32) -> vec2<u32> {
    if (ci < 0) {
        return vec2<u32>(NO_OWNER, 0u);
    }
    let o = owner[u32(ci)];
    if (o == NO_OWNER) {
        return vec2<u32>(NO_OWNER, 0u);
    }
    return vec2<u32>(o, bitcast<u32>(0.5 * alpha_p[u32(ci)]));
}

/// The weights of face t of component c: [(body, a) low cell's owner first, (body, a)]; one
/// entry with both halves when both cells have the same owner.
fn face_weights(c: u32, t: vec3<i32>) -> array<vec2<u32>, 2> {
    let l = half_weight(cell_at(t - vec3<i32>(unit(c))));
    let r = half_weight(cell_at(t));
    if (l.x == r.x) {
        return array<vec2<u32>, 2>(
            vec2<u32>(l.x, bitcast<u32>(bitcast<f32>(l.y) + bitcast<f32>(r.y))),
            vec2<u32>(NO_OWNER, 0u),
        );
    }
    return array<vec2<u32>, 2>(l, r);
}

@compute @workgroup_size(WG)
fn prepare(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let b = linear_index(gid, nwg);
    if (b >= coupling.n_bodies) {
        return;
    }
    let bd = bodies[b];
    var bc: BodyCoupling;
    bc.centre = vec4<f32>(bd.pos_mass.xyz + bd.pos_lo.xyz, 0.0);
    bc.vel = vec4<f32>(bd.vel.xyz, 0.0);
    bc.omega = vec4<f32>(bd.omega.xyz, 0.0);
    let h = coupling.origin_h.w;
    let half_delta = 0.5 * h / f32(coupling.subsamples);
    var lo = vec3<i32>(2147483647);
    var hi = vec3<i32>(-2147483647);
    for (var s = bd.members.x; s < bd.members.x + bd.members.y; s = s + 1u) {
        let sp = spheres[s];
        let x = sp.pos_r.xyz + sp.pos_lo.xyz;
        let reach = sp.pos_r.w + half_delta;
        lo = min(lo, vec3<i32>(floor(((x - reach) - coupling.origin_h.xyz) / h)));
        hi = max(hi, vec3<i32>(floor(((x + reach) - coupling.origin_h.xyz) / h)));
    }
    // Clamp to the grid; a periodic axis keeps at most one period (no face counted twice).
    let n = vec3<i32>(coupling.cells.xyz);
    for (var a = 0u; a < 3u; a = a + 1u) {
        if (coupling.periodic[a] != 0u) {
            if (hi[a] - lo[a] + 1 > n[a]) {
                lo[a] = 0;
                hi[a] = n[a] - 1;
            }
        } else {
            lo[a] = max(lo[a], 0);
            hi[a] = min(hi[a], n[a] - 1);
        }
    }
    let live = bd.members.z == BODY_ACTIVE && bd.members.y > 0u && all(hi >= lo);
    bc.box_lo = vec4<i32>(lo, select(0, 1, live));
    let loaded = bd.members.y > 0u && spheres[bd.members.x].ids.y != coupling.unloaded;
    bc.box_hi = vec4<i32>(hi, select(0, 1, loaded));
    for (var q = 0u; q < N_SUMS; q = q + 1u) {
        bc.sums[q] = 0.0;
    }
    body_c[b] = bc;
    var bx = body_x[b];
    bx.outside_last = bx.outside;
    bx.outside = vec4<f32>(outside_excess(bd), 0.0);
    body_x[b] = bx;
}

const PI: f32 = 3.14159265358979;

/// Volume of the part of a sphere of radius r beyond a plane at signed distance d from its
/// centre, m³ (the twin of `coupling::rigid::cap_volume`).
fn cap_volume(r: f32, d: f32) -> f32 {
    let c = clamp(r - d, 0.0, 2.0 * r);
    return PI * c * c * (3.0 * r - c) / 3.0;
}

/// The body's excess mass over water beyond the grid's open sides (`coupling.open`) per axis, kg:
/// (M − ρ_w V) Σ caps / Σ (4/3)π r³ over its members in order (the twin of
/// `coupling::rigid::outside_excess`); 0 for an inactive body.
fn outside_excess(bd: Body) -> vec3<f32> {
    if (bd.members.z != BODY_ACTIVE) {
        return vec3<f32>(0.0);
    }
    let h = coupling.origin_h.w;
    let lo = coupling.origin_h.xyz;
    let hi = lo + vec3<f32>(coupling.cells.xyz) * h;
    var caps = vec3<f32>(0.0);
    var vol = 0.0;
    for (var s = bd.members.x; s < bd.members.x + bd.members.y; s = s + 1u) {
        let sp = spheres[s];
        let r = sp.pos_r.w;
        vol = vol + 4.0 / 3.0 * PI * r * r * r;
        for (var a = 0u; a < 3u; a = a + 1u) {
            let x = sp.pos_r[a] + sp.pos_lo[a];
            var low = 0.0;
            var high = 0.0;
            if ((coupling.open[a] & 1u) != 0u) {
                low = cap_volume(r, x - lo[a]);
            }
            if ((coupling.open[a] & 2u) != 0u) {
                high = cap_volume(r, hi[a] - x);
            }
            caps[a] = caps[a] + (low + high);
        }
    }
    if (vol <= 0.0) {
        return vec3<f32>(0.0);
    }
    let excess = bd.pos_mass.w - coupling.water_density * bd.ang_mom.w;
    return excess * caps / vol;
}

@compute @workgroup_size(WG)
fn impose(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let ft = face_of(gid, nwg);
    if (ft.w == 3) {
        return;
    }
    let c = u32(ft.w);
    let t = ft.xyz;
    let d = face_dims(c);
    let f = face_index(c, t);
    if (face_mask[mask_offset(c) + f] != FACE_UPDATED) {
        return;
    }
    let w = face_weights(c, t);
    if (bitcast<f32>(w[0].y) <= 0.0 && bitcast<f32>(w[1].y) <= 0.0) {
        return;
    }
    let x = face_pos(c, t);
    let id = padded(t, d);
    var keep = 1.0;
    var add = 0.0;
    for (var n = 0u; n < 2u; n = n + 1u) {
        let b = w[n].x;
        let a = bitcast<f32>(w[n].y);
        if (b == NO_OWNER || a <= 0.0 || b >= coupling.n_bodies) {
            continue;
        }
        let m = body_c[b];
        let v = m.vel.xyz + cross(m.omega.xyz, arm(x, m.centre.xyz));
        keep = keep - a;
        add = add + a * v[c];
    }
    var own = u_get(c, id);
    if (coupling.fluid_part != 0u) {
        // The fluid part u + σ (the face value where there is none yet); until `advance_parts`
        // the buffer keeps u_f less the imposed value.
        let q = mask_offset(c) + f;
        var sigma = 0.0;
        if (bitcast<u32>(u_part[q]) != NO_PART) {
            sigma = u_part[q];
        }
        own = own + sigma;
        u_part[q] = own - (max(keep, 0.0) * own + add);
    }
    let v = max(keep, 0.0) * own + add;
    if (c == 0u) {
        u_x[id] = v;
    } else if (c == 1u) {
        u_y[id] = v;
    } else {
        u_z[id] = v;
    }
}

var<workgroup> part: array<f32, 1536>; // N_SUMS × WG

@compute @workgroup_size(WG)
fn reduce(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let b = wid.x + wid.y * nwg.x;
    let valid = b < coupling.n_bodies;
    var acc: array<f32, 24>;
    for (var q = 0u; q < N_SUMS; q = q + 1u) {
        acc[q] = 0.0;
    }
    var bc: BodyCoupling;
    if (valid) {
        bc = body_c[b];
    }
    if (valid && bc.box_lo.w != 0) {
        let h = coupling.origin_h.w;
        let h3 = h * h * h;
        let n = vec3<i32>(coupling.cells.xyz);
        for (var c = 0u; c < 3u; c = c + 1u) {
            let d = face_dims(c);
            let e = vec3<i32>(unit(c));
            // Faces of the box: cells lo..hi and the faces between them and beyond hi.
            var lo = bc.box_lo.xyz;
            var hi = bc.box_hi.xyz + e;
            if (coupling.periodic[c] == 0u) {
                hi[c] = min(hi[c], n[c]);
            } else if (hi[c] - lo[c] + 1 > n[c]) {
                hi[c] = lo[c] + n[c] - 1;
            }
            let ext = vec3<u32>(hi - lo + vec3<i32>(1));
            let count = ext.x * ext.y * ext.z;
            let off = mask_offset(c);
            for (var f = lid; f < count; f = f + WG) {
                let tb = lo + vec3<i32>(vec3<u32>(f % ext.x, (f / ext.x) % ext.y, f / (ext.x * ext.y)));
                // The face's own index: wrapped into 0..n on periodic axes.
                var t = tb;
                for (var a = 0u; a < 3u; a = a + 1u) {
                    if (coupling.periodic[a] != 0u) {
                        t[a] = ((tb[a] % n[a]) + n[a]) % n[a];
                    }
                }
                let fi = face_index(c, t);
                if (face_mask[off + fi] != FACE_UPDATED) {
                    continue;
                }
                let w = face_weights(c, t);
                var a = 0.0;
                for (var k = 0u; k < 2u; k = k + 1u) {
                    if (w[k].x == b) {
                        a = a + bitcast<f32>(w[k].y);
                    }
                }
                if (a <= 0.0) {
                    continue;
                }
                let cp = coupling.cells.xyz;
                let rho_f = 0.5 * (rho[padded(t, cp)] + rho[padded(t - e, cp)]);
                let wt = a * rho_f * h3;
                let uc = u_get(c, padded(t, d));
                let rxe = cross(arm(face_pos(c, t), bc.centre.xyz), unit(c));
                acc[c] = acc[c] + wt;
                for (var j = 0u; j < 3u; j = j + 1u) {
                    acc[3u + 3u * c + j] = acc[3u + 3u * c + j] + wt * rxe[j];
                    acc[21u + j] = acc[21u + j] + wt * uc * rxe[j];
                }
                acc[12u] = acc[12u] + wt * rxe.x * rxe.x;
                acc[13u] = acc[13u] + wt * rxe.x * rxe.y;
                acc[14u] = acc[14u] + wt * rxe.x * rxe.z;
                acc[15u] = acc[15u] + wt * rxe.y * rxe.y;
                acc[16u] = acc[16u] + wt * rxe.y * rxe.z;
                acc[17u] = acc[17u] + wt * rxe.z * rxe.z;
                acc[18u + c] = acc[18u + c] + wt * uc;
            }
        }
    }
    for (var q = 0u; q < N_SUMS; q = q + 1u) {
        part[q * WG + lid] = acc[q];
    }
    workgroupBarrier();
    for (var stride = WG / 2u; stride > 0u; stride = stride / 2u) {
        if (lid < stride) {
            for (var q = 0u; q < N_SUMS; q = q + 1u) {
                part[q * WG + lid] = part[q * WG + lid] + part[q * WG + lid + stride];
            }
        }
        workgroupBarrier();
    }
    if (lid == 0u && valid) {
        for (var q = 0u; q < N_SUMS; q = q + 1u) {
            bc.sums[q] = part[q * WG];
        }
        body_c[b] = bc;
    }
}

/// q v q⁻¹ for a unit quaternion (as `integrate.wgsl`'s).
fn quat_rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let b = q.xyz;
    let b2 = dot(b, b);
    return (v * (q.w * q.w - b2) + b * (dot(v, b) * 2.0)) + cross(b, v) * (q.w * 2.0);
}

/// The rigid motion [U; ω] of the moments `s` with the linear rows' right-hand side less
/// `shift`, then less `shift2` (Gaussian elimination with partial pivoting, f32). `.ok` false when a pivot falls
/// to 1e-12 of the trace (no or too few faces).
struct Solved {
    x: array<f32, 6>,
    ok: bool,
}

fn solve_moments(s: array<f32, 24>, shift: vec3<f32>, shift2: vec3<f32>) -> Solved {
    var out: Solved;
    out.ok = false;
    // K = [[diag(M), B], [Bᵀ, J]] from the sums; rhs.
    var k: array<array<f32, 6>, 6>;
    var r: array<f32, 6>;
    for (var i = 0u; i < 6u; i = i + 1u) {
        for (var j = 0u; j < 6u; j = j + 1u) {
            k[i][j] = 0.0;
        }
    }
    for (var c = 0u; c < 3u; c = c + 1u) {
        k[c][c] = s[c];
        for (var j = 0u; j < 3u; j = j + 1u) {
            k[c][3u + j] = s[3u + 3u * c + j];
            k[3u + j][c] = s[3u + 3u * c + j];
        }
        r[c] = (s[18u + c] - shift[c]) - shift2[c];
        r[3u + c] = s[21u + c];
    }
    k[3][3] = s[12];
    k[3][4] = s[13];
    k[4][3] = s[13];
    k[3][5] = s[14];
    k[5][3] = s[14];
    k[4][4] = s[15];
    k[4][5] = s[16];
    k[5][4] = s[16];
    k[5][5] = s[17];
    var trace = 0.0;
    for (var i = 0u; i < 6u; i = i + 1u) {
        trace = trace + abs(k[i][i]);
    }
    if (!(trace > 0.0)) {
        return out;
    }
    for (var col = 0u; col < 6u; col = col + 1u) {
        var piv = col;
        for (var row = col + 1u; row < 6u; row = row + 1u) {
            if (abs(k[row][col]) > abs(k[piv][col])) {
                piv = row;
            }
        }
        if (abs(k[piv][col]) <= 1e-12 * trace) {
            return out;
        }
        let kr = k[col];
        k[col] = k[piv];
        k[piv] = kr;
        let rr = r[col];
        r[col] = r[piv];
        r[piv] = rr;
        for (var row = col + 1u; row < 6u; row = row + 1u) {
            let f = k[row][col] / k[col][col];
            if (f != 0.0) {
                for (var j = col; j < 6u; j = j + 1u) {
                    k[row][j] = k[row][j] - f * k[col][j];
                }
                r[row] = r[row] - f * r[col];
            }
        }
    }
    for (var ii = 0; ii < 6; ii = ii + 1) {
        let row = u32(5 - ii);
        var acc = 0.0;
        for (var j = row + 1u; j < 6u; j = j + 1u) {
            acc = acc + k[row][j] * out.x[j];
        }
        out.x[row] = (r[row] - acc) / k[row][row];
    }
    out.ok = true;
    return out;
}

/// The DEM velocity of `bd` after n_sub steps under the load `force` and gravity alone: the
/// DEM's half kicks (`integrate.wgsl` `half_kick` with no contact force), 2 n_sub of them.
fn free_velocity(bd: Body, force: vec3<f32>) -> vec3<f32> {
    let half = 0.5 * params.dt;
    let m = bd.pos_mass.w;
    let n_sub = u32(round(coupling.gravity_dt.w / params.dt));
    var v = bd.vel.xyz;
    for (var s = 0u; s < 2u * n_sub; s = s + 1u) {
        v = v + (force / m + params.gravity.xyz) * half;
    }
    return v;
}

@compute @workgroup_size(WG)
fn hydro_force(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let b = linear_index(gid, nwg);
    if (b >= coupling.n_bodies) {
        return;
    }
    let bd = bodies[b];
    let bc = body_c[b];
    var force = vec3<f32>(0.0);
    var torque = vec3<f32>(0.0);
    var omega = bd.omega.xyz;
    var sol: Solved;
    sol.ok = false;
    // box_hi.w = 0: a body of the unloaded material (`prepare`; the CPU's `drop_unloaded`)
    if (bd.members.z == BODY_ACTIVE && bc.box_lo.w != 0 && bc.box_hi.w != 0) {
        sol = solve_moments(bc.sums, vec3<f32>(0.0), vec3<f32>(0.0));
    }
    if (sol.ok) {
        let dt = coupling.gravity_dt.w;
        let mass = bd.pos_mass.w;
        let uu = vec3<f32>(sol.x[0], sol.x[1], sol.x[2]);
        let ww = vec3<f32>(sol.x[3], sol.x[4], sol.x[5]);
        // Uⁿ, ωⁿ: the DEM body's (`exchange` may have written another motion into `body_c`).
        force = mass * (uu - bd.vel.xyz) / dt - mass * coupling.gravity_dt.xyz;
        let dw = (ww - bd.omega.xyz) / dt;
        let q = bd.quat;
        torque = quat_rotate(q, bd.inertia.xyz * quat_rotate(vec4<f32>(-q.xyz, q.w), dw));
        omega = ww;
    }
    body_ext[b] = ForceTorque(vec4<f32>(force, 0.0), vec4<f32>(torque, 0.0));
    var bx = body_x[b];
    bx.free_vel = vec4<f32>(free_velocity(bd, force), 1.0);
    bx.field_omega = vec4<f32>(omega, 0.0);
    body_x[b] = bx;
}

@compute @workgroup_size(WG)
fn switch_cells(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= coupling.cells.w) {
        return;
    }
    let n = coupling.cells.xyz;
    var o = owner[i];
    if (o == NO_OWNER) {
        o = owner_old[i];
    }
    let rw = coupling.water_density;
    var e_new = 0.0;
    if (alpha_p[i] > 0.0) {
        e_new = alpha_p[i] * (rho_p[i] - rw);
    }
    var e_old = 0.0;
    if (alpha_old[i] > 0.0) {
        e_old = alpha_old[i] * (rho_p_old[i] - rw);
    }
    cell_sw[i] = vec2<u32>(o, bitcast<u32>(e_new - e_old));
}

var<workgroup> part3: array<f32, 192>; // 3 × WG

@compute @workgroup_size(WG)
fn switch_momentum(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let b = wid.x + wid.y * nwg.x;
    let valid = b < coupling.n_bodies;
    var acc = vec3<f32>(0.0);
    var bc: BodyCoupling;
    if (valid) {
        bc = body_c[b];
    }
    if (valid && bc.box_lo.w != 0) {
        let h = coupling.origin_h.w;
        let h3 = h * h * h;
        let n = vec3<i32>(coupling.cells.xyz);
        for (var c = 0u; c < 3u; c = c + 1u) {
            let d = face_dims(c);
            let e = vec3<i32>(unit(c));
            // Cells lo − 1 ..= hi + 1 and their faces; one period at most on periodic axes.
            let bx = widened_box(bc, e);
            let count = box_count(bx);
            let off = mask_offset(c);
            for (var f = lid; f < count; f = f + WG) {
                let tb = box_triple(bx, f);
                var t = tb;
                for (var a = 0u; a < 3u; a = a + 1u) {
                    if (coupling.periodic[a] != 0u) {
                        t[a] = ((tb[a] % n[a]) + n[a]) % n[a];
                    }
                }
                let fi = face_index(c, t);
                if (face_mask[off + fi] == 0u) {
                    continue;
                }
                let uc = u_get(c, padded(t, d)) * h3;
                for (var side = 0u; side < 2u; side = side + 1u) {
                    let tc = t - e * i32(1u - side);
                    let ci = cell_at(tc);
                    if (ci < 0) {
                        continue;
                    }
                    let sw = cell_sw[u32(ci)];
                    if (sw.x != b) {
                        continue;
                    }
                    let dq = bitcast<f32>(sw.y);
                    if (dq != 0.0) {
                        acc[c] = acc[c] + 0.5 * dq * uc;
                    }
                }
            }
        }
    }
    for (var q = 0u; q < 3u; q = q + 1u) {
        part3[q * WG + lid] = acc[q];
    }
    workgroupBarrier();
    for (var stride = WG / 2u; stride > 0u; stride = stride / 2u) {
        if (lid < stride) {
            for (var q = 0u; q < 3u; q = q + 1u) {
                part3[q * WG + lid] = part3[q * WG + lid] + part3[q * WG + lid + stride];
            }
        }
        workgroupBarrier();
    }
    if (lid == 0u && valid) {
        var bx = body_x[b];
        bx.switched = vec4<f32>(part3[0], part3[WG], part3[2u * WG], 0.0);
        body_x[b] = bx;
    }
}

@compute @workgroup_size(WG)
fn exchange(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let b = linear_index(gid, nwg);
    if (b >= coupling.n_bodies) {
        return;
    }
    let bd = bodies[b];
    var bc = body_c[b];
    let bx = body_x[b];
    // box_hi.w = 0: a body of the unloaded material keeps its DEM motion (no load to book)
    if (bd.members.z != BODY_ACTIVE || bc.box_lo.w == 0 || bc.box_hi.w == 0 || bx.free_vel.w == 0.0) {
        return;
    }
    // The switched momentum, and what it booked for mass that crossed the grid's open sides
    // (`coupling::rigid::crossed_momentum`), in the CPU's two subtractions.
    let crossed = (bx.outside.xyz - bx.outside_last.xyz) * bx.free_vel.xyz;
    let sol = solve_moments(bc.sums, bx.switched.xyz, crossed);
    if (!sol.ok) {
        return;
    }
    bc.vel = vec4<f32>(vec3<f32>(sol.x[0], sol.x[1], sol.x[2]) + (bd.vel.xyz - bx.free_vel.xyz), 0.0);
    bc.omega = vec4<f32>(vec3<f32>(sol.x[3], sol.x[4], sol.x[5]) + (bd.omega.xyz - bx.field_omega.xyz), 0.0);
    body_c[b] = bc;
}

// The fluid parts of the partial faces (`coupling.partial_faces = "fluid_part"`), the twins of
// `coupling::rigid::{impose_parts, advance_fluid_part, reduce_parts, SurfaceMask}`.

/// Component c, compact index f within it and the face triple t of face thread `gid`
/// (c = 3: past the last face).
fn face_of(gid: vec3<u32>, nwg: vec3<u32>) -> vec4<i32> {
    var f = linear_index(gid, nwg);
    var c = 0u;
    loop {
        if (c == 3u) {
            return vec4<i32>(0, 0, 0, 3);
        }
        let d = face_dims(c);
        if (f < d.x * d.y * d.z) {
            break;
        }
        f = f - d.x * d.y * d.z;
        c = c + 1u;
    }
    let d = face_dims(c);
    return vec4<i32>(vec3<i32>(vec3<u32>(f % d.x, (f / d.x) % d.y, f / (d.x * d.y))), i32(c));
}

/// Compact index within component c of face t.
fn face_index(c: u32, t: vec3<i32>) -> u32 {
    let d = face_dims(c);
    return u32((t.z * i32(d.y) + t.y) * i32(d.x) + t.x);
}

/// `face_a` (faces; r `alpha_p`, `owner`, `face_mask`): the total body weight A = Σ a_b of each
/// face the coupling visits (updated by the fluid, some weight), 0 elsewhere.
@compute @workgroup_size(WG)
fn face_weight(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let ft = face_of(gid, nwg);
    if (ft.w == 3) {
        return;
    }
    let c = u32(ft.w);
    let t = ft.xyz;
    let q = mask_offset(c) + face_index(c, t);
    var total = 0.0;
    if (face_mask[q] == FACE_UPDATED) {
        let w = face_weights(c, t);
        for (var n = 0u; n < 2u; n = n + 1u) {
            let a = bitcast<f32>(w[n].y);
            if (w[n].x != NO_OWNER && a > 0.0 && w[n].x < coupling.n_bodies) {
                total = total + a;
            }
        }
    }
    face_a[q] = total;
}

/// `parts_out` (faces; r `face_a`, `u_part`; rw `u_*`; w `u_save`): before a `reduce`, each
/// listed face's value saved and replaced by its bodies' part (u − (1 − A) u_f)/A
/// = u − (1 − A) σ/A, which
/// `reduce` then weighs with a_b ρ_f h³ (`coupling::rigid::reduce_parts`; a face without a part
/// yet is all its own value).
@compute @workgroup_size(WG)
fn parts_out(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let ft = face_of(gid, nwg);
    if (ft.w == 3) {
        return;
    }
    let c = u32(ft.w);
    let q = mask_offset(c) + face_index(c, ft.xyz);
    let a = face_a[q];
    if (a <= 0.0) {
        return;
    }
    let id = padded(ft.xyz, face_dims(c));
    let u = u_get(c, id);
    u_save[q] = u;
    var sigma = 0.0;
    if (bitcast<u32>(u_part[q]) != NO_PART) {
        sigma = u_part[q];
    }
    u_put(c, id, u - max(1.0 - a, 0.0) * sigma / a);
}

/// `parts_back` (faces; r `face_a`, `u_save`; w `u_*`): the face values `parts_out` saved.
@compute @workgroup_size(WG)
fn parts_back(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let ft = face_of(gid, nwg);
    if (ft.w == 3) {
        return;
    }
    let c = u32(ft.w);
    let q = mask_offset(c) + face_index(c, ft.xyz);
    if (face_a[q] <= 0.0) {
        return;
    }
    u_put(c, padded(ft.xyz, face_dims(c)), u_save[q]);
}

fn u_put(c: u32, i: u32, v: f32) {
    if (c == 0u) {
        u_x[i] = v;
    } else if (c == 1u) {
        u_y[i] = v;
    } else {
        u_z[i] = v;
    }
}

/// The cell triple of cell thread `gid` (x = -1: past the last cell).
fn cell_of(gid: vec3<u32>, nwg: vec3<u32>) -> vec3<i32> {
    let i = linear_index(gid, nwg);
    let n = coupling.cells.xyz;
    if (i >= coupling.cells.w) {
        return vec3<i32>(-1, 0, 0);
    }
    return vec3<i32>(vec3<u32>(i % n.x, (i / n.x) % n.y, i / (n.x * n.y)));
}

/// Whether cell t + d e_a (wrapped; false past a side) has a body / is set in `near_a` /
/// `near_b` (`src` 0, 1, 2).
fn set_at(src: u32, t: vec3<i32>, a: u32, d: i32) -> bool {
    var u = t;
    u[a] = u[a] + d;
    let ci = cell_at(u);
    if (ci < 0) {
        return false;
    }
    if (src == 0u) {
        return alpha_p[u32(ci)] > 0.0;
    } else if (src == 1u) {
        return near_a[u32(ci)] != 0u;
    }
    return near_b[u32(ci)] != 0u;
}

/// 1 when a cell within r of t along axis a is set in `src` (as `set_at`), else 0.
fn any_near(src: u32, t: vec3<i32>, a: u32, r: i32) -> u32 {
    var hit = false;
    for (var d = -r; d <= r; d = d + 1) {
        hit = hit || set_at(src, t, a, d);
    }
    return select(0u, 1u, hit);
}

/// Body margin of the free-surface test, cells (`rigid::SurfaceMask`), and its reach.
const BODY_MARGIN: i32 = 2;
const SURFACE_REACH: i32 = 3;

/// The free-surface test in seven cell passes (`rigid::SurfaceMask`): cells with a body within
/// BODY_MARGIN (`solid_x` → `near_a`, `solid_y` → `near_b`, `solid_z` → `near_a`), real air
/// (`air`: φ < ½ and none of those → `near_b`), and the cells with real air within
/// SURFACE_REACH (`near_x` → `near_a`, `near_y` → `near_b`, `near_z` → `near_a`).
@compute @workgroup_size(WG)
fn solid_x(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = cell_of(gid, nwg);
    if (t.x >= 0) { near_a[u32(cell_at(t))] = any_near(0u, t, 0u, BODY_MARGIN); }
}

@compute @workgroup_size(WG)
fn solid_y(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = cell_of(gid, nwg);
    if (t.x >= 0) { near_b[u32(cell_at(t))] = any_near(1u, t, 1u, BODY_MARGIN); }
}

@compute @workgroup_size(WG)
fn solid_z(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = cell_of(gid, nwg);
    if (t.x >= 0) { near_a[u32(cell_at(t))] = any_near(2u, t, 2u, BODY_MARGIN); }
}

@compute @workgroup_size(WG)
fn air(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = cell_of(gid, nwg);
    if (t.x < 0) {
        return;
    }
    let ci = u32(cell_at(t));
    let lean = phi[padded(t, coupling.cells.xyz)] < 0.5;
    near_b[ci] = select(0u, 1u, lean && near_a[ci] == 0u);
}

@compute @workgroup_size(WG)
fn near_x(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = cell_of(gid, nwg);
    if (t.x >= 0) { near_a[u32(cell_at(t))] = any_near(2u, t, 0u, SURFACE_REACH); }
}

@compute @workgroup_size(WG)
fn near_y(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = cell_of(gid, nwg);
    if (t.x >= 0) { near_b[u32(cell_at(t))] = any_near(1u, t, 1u, SURFACE_REACH); }
}

@compute @workgroup_size(WG)
fn near_z(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = cell_of(gid, nwg);
    if (t.x >= 0) { near_a[u32(cell_at(t))] = any_near(2u, t, 2u, SURFACE_REACH); }
}

/// `advance_parts` (faces; r `face_a`, `u_*`, `rho`, `near_a`; rw `u_part`): after the fluid
/// step, each listed face's fluid part takes the step's increment with the water's weight,
/// σ = u_f − u* = (u_f − u_imposed) + (ρ_w/ρ_f − 1) g_c Δt, then the skin friction towards the
/// body part, σ ← σ/(1 + r/A) with r = Δt k ν/h² (1/(1 − A)² − 1); next to a free surface
/// σ = 0 (u_f = u*). A face not listed loses its part (NO_PART).
@compute @workgroup_size(WG)
fn advance_parts(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let ft = face_of(gid, nwg);
    if (ft.w == 3) {
        return;
    }
    let c = u32(ft.w);
    let t = ft.xyz;
    let q = mask_offset(c) + face_index(c, t);
    let a = face_a[q];
    if (a <= 0.0) {
        u_part[q] = bitcast<f32>(NO_PART);
        return;
    }
    let e = vec3<i32>(unit(c));
    let cl = cell_at(t - e);
    let cr = cell_at(t);
    if ((cl >= 0 && near_a[u32(cl)] != 0u) || (cr >= 0 && near_a[u32(cr)] != 0u)) {
        u_part[q] = 0.0;
        return;
    }
    let cp = coupling.cells.xyz;
    let rho_f = 0.5 * (rho[padded(t, cp)] + rho[padded(t - e, cp)]);
    let dt = coupling.gravity_dt.w;
    var sigma = u_part[q] + (coupling.water_density / rho_f - 1.0) * (coupling.gravity_dt[c] * dt);
    let rate = dt * coupling.skin_rate;
    if (rate > 0.0 && a < 1.0) {
        let r = rate * (1.0 / ((1.0 - a) * (1.0 - a)) - 1.0);
        sigma = sigma / (1.0 + r / a);
    }
    u_part[q] = sigma;
}
