//! Particle solid fraction per fluid cell (docs/COUPLING.md §1), the twin of
//! `coupling::fraction`: one thread per fluid cell (compact index (k ny + j) nx + i).
//!
//! * `fraction` (cells; r `spheres`, `bodies`, `wear`, `cell_start`, `sorted`; w `alpha_p`,
//!   `owner`, `rho_p`): s³ sub-points at the centres of the cell's s × s × s sub-lattice
//!   (k = a + s (b + s c), a along x fastest); at each the value is the MAX over spheres of
//!   ψ = clamp((r − |y − x_s|)/δ + ½, 0, 1), δ = h/s (ties: the lowest sphere index), and that
//!   sphere's body owns the sub-point. alpha_p = (Σ_k values, k ascending) / s³; owner = the body
//!   with the largest summed value (each body's sum in k order; ties: the lowest body index),
//!   NO_OWNER when alpha_p = 0; rho_p = the owner's mass / union volume (0 without owner).
//!   r is the sphere radius, (1 − γ_f) r for a concrete sphere; spheres of inactive bodies
//!   (`ids.z` = 0) are not seen.
//! * `pad` (padded cells; r `alpha_p`, `rho_p`; w `alpha_pad`, `rho_pad`): the same fields in
//!   the fluid's padded cell layout (G ghost layers: periodic axes wrap, other axes repeat the
//!   nearest interior cell), what the fluid's mixture properties read; the twin of
//!   `fluid::cpu::ParticleCells::from_compact`.
//! Candidates come from the DEM's contact-grid bins (`cell_start`/`sorted`, valid since the last
//! rebuild: every sphere is within skin/2 of where it was binned): the DEM cells overlapping the
//! fluid cell widened by `coupling.search` = r_max + skin. Only spheres within r + δ/2 of the cell
//! box are kept. A periodic fluid axis adds the images x ± L (the max over images is the nearest
//! image's value, as on the CPU). The result does not depend on the lookup: the max with its tie rule is
//! order-free, and more than MAX_CAND candidates (or MAX_OWN owners) fall back to a rescan.
//! No atomics: each thread writes its own cell.

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<uniform> coupling: CouplingParams;
@group(0) @binding(2) var<uniform> concrete: ConcreteParams;
@group(0) @binding(3) var<storage, read> spheres: array<Sphere>;
@group(0) @binding(4) var<storage, read> bodies: array<Body>;
@group(0) @binding(5) var<storage, read> wear: array<Wear>;
@group(0) @binding(6) var<storage, read> cell_start: array<u32>;
@group(0) @binding(7) var<storage, read> sorted: array<u32>;
/// Particle solid fraction per fluid cell, 0..1.
@group(0) @binding(8) var<storage, read_write> alpha_p: array<f32>;
/// Body owning the cell (NO_OWNER when alpha_p = 0).
@group(0) @binding(9) var<storage, read_write> owner: array<u32>;
/// Density of the owner body, kg/m³ (0 without owner).
@group(0) @binding(10) var<storage, read_write> rho_p: array<f32>;

/// alpha_p and rho_p in the fluid's padded cell layout.
@group(0) @binding(11) var<storage, read_write> alpha_pad: array<f32>;
@group(0) @binding(12) var<storage, read_write> rho_pad: array<f32>;

/// Candidate spheres of the cell kept in registers (more: rescan the bins per sub-point).
const MAX_CAND: u32 = 32u;
/// Distinct owner bodies summed in registers (more: recount per body).
const MAX_OWN: u32 = 8u;

var<private> cand: array<u32, MAX_CAND>;
var<private> cand_r: array<f32, MAX_CAND>;
/// Periodic image of each candidate: the shift added to its centre, m.
var<private> cand_sh: array<vec3<f32>, MAX_CAND>;
var<private> n_cand: u32;
var<private> own_body: array<u32, MAX_OWN>;
var<private> own_sum: array<f32, MAX_OWN>;
var<private> n_own: u32;

/// The radius the water sees: 0 for an inactive body's sphere, (1 − γ_f) r for concrete.
fn seen_radius(s: u32) -> f32 {
    let sp = spheres[s];
    if (sp.ids.z == 0u) {
        return 0.0;
    }
    if (sp.ids.y == concrete.material) {
        let w = wear[s];
        let gamma = clamp(concrete.gamma_factor * (w.abrasion.x - w.abrasion.y), 0.0, 1.0);
        return (1.0 - gamma) * sp.pos_r.w;
    }
    return sp.pos_r.w;
}

/// ψ of sphere s (seen radius r, centre shifted by the periodic image sh) at sub-point y.
fn psi(s: u32, r: f32, sh: vec3<f32>, y: vec3<f32>, delta: f32) -> f32 {
    let sp = spheres[s];
    let d = length(((y - sp.pos_r.xyz) - sp.pos_lo.xyz) - sh);
    return clamp((r - d) / delta + 0.5, 0.0, 1.0);
}

/// Lower and upper corner of fluid cell ijk, m.
fn cell_lo(ijk: vec3<u32>) -> vec3<f32> {
    return coupling.origin_h.xyz + vec3<f32>(ijk) * coupling.origin_h.w;
}

/// Whether sphere s of seen radius r reaches (ψ > 0) into the box [lo, hi].
fn reaches(s: u32, r: f32, sh: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>, delta: f32) -> bool {
    if (r <= 0.0) {
        return false;
    }
    let sp = spheres[s];
    let x = (sp.pos_r.xyz + sp.pos_lo.xyz) + sh;
    let q = max(max(lo - x, x - hi), vec3<f32>(0.0));
    let reach = r + 0.5 * delta;
    return dot(q, q) < reach * reach;
}

/// DEM grid cell range [c0, c1] (inclusive, clamped) covering the box widened by the search,
/// for the spheres whose image shifted by sh reaches it.
fn dem_range(lo: vec3<f32>, hi: vec3<f32>, sh: vec3<f32>) -> array<vec3<i32>, 2> {
    let w = vec3<f32>(coupling.search);
    return array<vec3<i32>, 2>(cell_coords((lo - sh) - w), cell_coords((hi - sh) + w));
}

/// Periodic images: 3^(periodic axes) shifts in {−L, 0, L} per periodic axis.
fn n_images() -> u32 {
    var n = 1u;
    for (var a = 0u; a < 3u; a = a + 1u) {
        if (coupling.periodic[a] != 0u) {
            n = n * 3u;
        }
    }
    return n;
}

/// The m-th image shift, m.
fn image_shift(m: u32) -> vec3<f32> {
    var sh = vec3<f32>(0.0);
    var q = m;
    for (var a = 0u; a < 3u; a = a + 1u) {
        if (coupling.periodic[a] != 0u) {
            sh[a] = (f32(q % 3u) - 1.0) * f32(coupling.cells[a]) * coupling.origin_h.w;
            q = q / 3u;
        }
    }
    return sh;
}

/// (value, sphere) with value larger, or equal and sphere index lower.
fn better(v: f32, s: u32, best_v: f32, best_s: u32) -> bool {
    return v > best_v || (v == best_v && v > 0.0 && s < best_s);
}

/// Value and winning sphere at sub-point y (NO_PARTNER when no sphere reaches it).
fn best_at(y: vec3<f32>, delta: f32, overflow: bool, lo: vec3<f32>, hi: vec3<f32>) -> vec2<u32> {
    var best_v = 0.0;
    var best_s = NO_PARTNER;
    if (!overflow) {
        for (var n = 0u; n < n_cand; n = n + 1u) {
            let v = psi(cand[n], cand_r[n], cand_sh[n], y, delta);
            if (better(v, cand[n], best_v, best_s)) {
                best_v = v;
                best_s = cand[n];
            }
        }
        return vec2<u32>(bitcast<u32>(best_v), best_s);
    }
    for (var m = 0u; m < n_images(); m = m + 1u) {
    let sh = image_shift(m);
    let range = dem_range(lo, hi, sh);
    for (var cz = range[0].z; cz <= range[1].z; cz = cz + 1) {
        for (var cy = range[0].y; cy <= range[1].y; cy = cy + 1) {
            for (var cx = range[0].x; cx <= range[1].x; cx = cx + 1) {
                let c = cell_index(vec3<i32>(cx, cy, cz));
                for (var t = cell_start[c]; t < cell_start[c + 1u]; t = t + 1u) {
                    let s = sorted[t];
                    let r = seen_radius(s);
                    if (r <= 0.0) {
                        continue;
                    }
                    let v = psi(s, r, sh, y, delta);
                    if (better(v, s, best_v, best_s)) {
                        best_v = v;
                        best_s = s;
                    }
                }
            }
        }
    }
    }
    return vec2<u32>(bitcast<u32>(best_v), best_s);
}

/// Sub-point k of the cell with lower corner lo.
fn sub_point(lo: vec3<f32>, k: u32, s: u32, delta: f32) -> vec3<f32> {
    let abc = vec3<u32>(k % s, (k / s) % s, k / (s * s));
    return lo + (vec3<f32>(abc) + 0.5) * delta;
}

/// Add value v to body b's running sum; false when the register list is full.
fn add_own(b: u32, v: f32) -> bool {
    for (var n = 0u; n < n_own; n = n + 1u) {
        if (own_body[n] == b) {
            own_sum[n] = own_sum[n] + v;
            return true;
        }
    }
    if (n_own == MAX_OWN) {
        return false;
    }
    own_body[n_own] = b;
    own_sum[n_own] = v;
    n_own = n_own + 1u;
    return true;
}

@compute @workgroup_size(WG)
fn fraction(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let c = linear_index(gid, nwg);
    if (c >= coupling.cells.w) {
        return;
    }
    let nx = coupling.cells.x;
    let ny = coupling.cells.y;
    let ijk = vec3<u32>(c % nx, (c / nx) % ny, c / (nx * ny));
    let s = coupling.subsamples;
    let delta = coupling.origin_h.w / f32(s);
    let lo = cell_lo(ijk);
    let hi = cell_lo(ijk + vec3<u32>(1u));
    // Candidates: every sphere (periodic image) of the covered bins that reaches the cell.
    n_cand = 0u;
    var overflow = false;
    for (var m = 0u; m < n_images(); m = m + 1u) {
    let sh = image_shift(m);
    let range = dem_range(lo, hi, sh);
    for (var cz = range[0].z; cz <= range[1].z; cz = cz + 1) {
        for (var cy = range[0].y; cy <= range[1].y; cy = cy + 1) {
            for (var cx = range[0].x; cx <= range[1].x; cx = cx + 1) {
                let dc = cell_index(vec3<i32>(cx, cy, cz));
                for (var t = cell_start[dc]; t < cell_start[dc + 1u]; t = t + 1u) {
                    let sp = sorted[t];
                    let r = seen_radius(sp);
                    if (!reaches(sp, r, sh, lo, hi, delta)) {
                        continue;
                    }
                    if (n_cand == MAX_CAND) {
                        overflow = true;
                    } else {
                        cand[n_cand] = sp;
                        cand_r[n_cand] = r;
                        cand_sh[n_cand] = sh;
                        n_cand = n_cand + 1u;
                    }
                }
            }
        }
    }
    }
    let n_sub = s * s * s;
    var sum = 0.0;
    n_own = 0u;
    var own_overflow = false;
    if (n_cand > 0u) {
        for (var k = 0u; k < n_sub; k = k + 1u) {
            let b = best_at(sub_point(lo, k, s, delta), delta, overflow, lo, hi);
            let v = bitcast<f32>(b.x);
            if (b.y == NO_PARTNER) {
                continue;
            }
            sum = sum + v;
            if (!own_overflow && !add_own(spheres[b.y].ids.x, v)) {
                own_overflow = true;
            }
        }
    }
    var best_body = NO_OWNER;
    var best_sum = 0.0;
    if (!own_overflow) {
        for (var n = 0u; n < n_own; n = n + 1u) {
            if (own_sum[n] > best_sum || (own_sum[n] == best_sum && own_body[n] < best_body)) {
                best_sum = own_sum[n];
                best_body = own_body[n];
            }
        }
    } else {
        // More owners than registers: each winner body's sum recounted from its first
        // sub-point on (the same k order, so the same bits as the register sums).
        for (var k = 0u; k < n_sub; k = k + 1u) {
            let wk = best_at(sub_point(lo, k, s, delta), delta, overflow, lo, hi);
            if (wk.y == NO_PARTNER) {
                continue;
            }
            let body = spheres[wk.y].ids.x;
            var seen = false;
            for (var j = 0u; j < k && !seen; j = j + 1u) {
                let wj = best_at(sub_point(lo, j, s, delta), delta, overflow, lo, hi);
                seen = wj.y != NO_PARTNER && spheres[wj.y].ids.x == body;
            }
            if (seen) {
                continue;
            }
            var bs = 0.0;
            for (var j = k; j < n_sub; j = j + 1u) {
                let wj = best_at(sub_point(lo, j, s, delta), delta, overflow, lo, hi);
                if (wj.y != NO_PARTNER && spheres[wj.y].ids.x == body) {
                    bs = bs + bitcast<f32>(wj.x);
                }
            }
            if (bs > best_sum || (bs == best_sum && body < best_body)) {
                best_sum = bs;
                best_body = body;
            }
        }
    }
    let alpha = sum / f32(n_sub);
    alpha_p[c] = alpha;
    if (alpha > 0.0 && best_body != NO_OWNER) {
        owner[c] = best_body;
        let bd = bodies[best_body];
        rho_p[c] = bd.pos_mass.w / bd.ang_mom.w;
    } else {
        owner[c] = NO_OWNER;
        rho_p[c] = 0.0;
    }
}

@compute @workgroup_size(WG)
fn pad(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let id = linear_index(gid, nwg);
    let g = i32(coupling.periodic.w);
    let n = vec3<i32>(coupling.cells.xyz);
    let np = n + vec3<i32>(2 * g);
    if (id >= u32(np.x * np.y * np.z)) {
        return;
    }
    let pi = vec3<i32>(i32(id) % np.x, (i32(id) / np.x) % np.y, i32(id) / (np.x * np.y));
    var c = pi - vec3<i32>(g);
    for (var a = 0u; a < 3u; a = a + 1u) {
        if (coupling.periodic[a] != 0u) {
            c[a] = ((c[a] % n[a]) + n[a]) % n[a];
        } else {
            c[a] = clamp(c[a], 0, n[a] - 1);
        }
    }
    let ci = u32((c.z * n.y + c.y) * n.x + c.x);
    alpha_pad[id] = alpha_p[ci];
    rho_pad[id] = rho_p[ci];
}
