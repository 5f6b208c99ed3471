//! Verlet neighbour lists with a skin, rebuilt on the GPU without host readback.
//!
//! * `check` (per sphere; r `spheres`, `pos_at_build`, rw `status`): flag a rebuild when
//!   |x - x_build|^2 > (skin/2)^2.
//! * `prepare` (1 thread; rw `status`, `args`): step += 1; when flagged: rebuilds += 1, clears
//!   the flag and copies the host-written indirect dispatch sizes `args[3 N_INDIRECT ..]` into
//!   the live slots `args[0 .. 3 N_INDIRECT]`, else writes zero workgroups there, so every
//!   rebuild pass of this step is a no-op.
//! * `build` (per sphere i; r `spheres`, `cell_start`, `sorted`, `nbr`, `hist`; w `nbr_new`,
//!   `hist_new`; rw `status`): i's OWN list — partners j > i of another body with
//!   |x_i - x_j|^2 < (r_i + r_j + skin)^2, cells dz, dy, dx in -1..=1 (z outermost), each
//!   cell's sorted spheres ascending (each pair is listed once, by its lower index). A
//!   partner already in i's old list keeps its history, a new one starts with xi = 0, F = 0,
//!   delta = max(0, r_i + r_j - |x_i - x_j|). More than `nbr_cap` partners keeps the first
//!   cap and flags ERR_NEIGHBOR_OVERFLOW; slots past the count hold NO_PARTNER, zero history.
//! * `copy_back` (per sphere; r `nbr_new`, `hist_new`, `spheres`; w `nbr`, `hist`,
//!   `pos_at_build`).
//! * `incoming` (per sphere j, after `copy_back`; r `spheres`, `cell_start`, `sorted`, `nbr`;
//!   w `inc`; rw `status`): the own slots (owner i < j, slot s) that name j, as i * cap + s,
//!   sorted ascending (the CPU path's owner-order inversion, bit for bit); more than cap flags
//!   ERR_INCOMING_OVERFLOW.
//! Layout: `nbr` holds the counts [0, N), then the partners slot-major (slot s of sphere i
//! at N + s N + i, `common/math.wgsl` `slot_index`), `hist` aligned with the partners (s N + i);
//! `inc` holds the counts, then sphere j's keys i * cap + s at N + j cap + p (owner-major, so
//! ascending keys are owners ascending).

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> spheres: array<Sphere>;
@group(0) @binding(2) var<storage, read_write> status: Status;
@group(0) @binding(3) var<storage, read_write> pos_at_build: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> cell_start: array<u32>;
@group(0) @binding(5) var<storage, read> sorted: array<u32>;
@group(0) @binding(6) var<storage, read_write> nbr: array<u32>;
@group(0) @binding(7) var<storage, read_write> hist: array<ContactHist>;
@group(0) @binding(8) var<storage, read_write> nbr_new: array<u32>;
@group(0) @binding(9) var<storage, read_write> hist_new: array<ContactHist>;
@group(0) @binding(10) var<storage, read_write> args: array<u32>;
@group(0) @binding(11) var<storage, read_write> inc: array<u32>;

/// `hist` and `hist_new` may each exceed one storage binding: every access goes through these
/// accessors (`crate::gpu::window`; one window here, several at run time).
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
fn hist_new_get(k: u32) -> ContactHist {
    return hist_new[k];
}
fn hist_new_head(k: u32) -> vec4<f32> {
    return hist_new[k].xi_d;
}
fn hist_new_set(k: u32, v: ContactHist) {
    hist_new[k] = v;
}
// split-array accessors: end

@compute @workgroup_size(WG)
fn check(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= params.n_spheres) {
        return;
    }
    let half_skin = 0.5 * params.skin;
    let d = spheres[i].pos_r.xyz - pos_at_build[i].xyz;
    if (dot(d, d) > half_skin * half_skin) {
        atomicStore(&status.rebuild_flag, 1u);
    }
}

@compute @workgroup_size(1)
fn prepare() {
    let step = atomicLoad(&status.step);
    atomicStore(&status.step, step + 1u);
    let rebuild = atomicLoad(&status.rebuild_flag) != 0u;
    atomicStore(&status.rebuild_flag, 0u);
    if (rebuild) {
        atomicAdd(&status.rebuilds, 1u);
    }
    for (var k = 0u; k < 3u * N_INDIRECT; k = k + 1u) {
        var v = args[3u * N_INDIRECT + k];
        if (!rebuild && k % 3u == 0u) {
            v = 0u;
        }
        args[k] = v;
    }
}

@compute @workgroup_size(WG)
fn build(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    let n = params.n_spheres;
    if (i >= n) {
        return;
    }
    let cap = params.nbr_cap;
    let skin = params.skin;
    let si = spheres[i];
    let xi = si.pos_r.xyz;
    let li = si.pos_lo.xyz;
    let ri = si.pos_r.w;
    let body_i = si.ids.x;
    let cc = cell_coords(xi);
    let old_count = min(nbr[i], cap);
    var count = 0u;
    // Spheres of bodies not (or no longer) in the scene have no partners.
    let n_scan = select(0, 27, si.ids.z != 0u);
    for (var k = 0; k < n_scan; k = k + 1) {
                let cell = neighbour_cell(cc, k);
                if (cell < 0) {
                    continue;
                }
                let c = u32(cell);
                let s1 = cell_start[c + 1u];
                for (var s = cell_start[c]; s < s1; s = s + 1u) {
                    let j = sorted[s];
                    if (j <= i) {
                        continue;
                    }
                    let sj = spheres[j];
                    if (sj.ids.x == body_i || sj.ids.z == 0u) {
                        continue;
                    }
                    let d = separation(xi, li, sj.pos_r.xyz, sj.pos_lo.xyz);
                    let cut = ri + sj.pos_r.w + skin;
                    let d2 = dot(d, d);
                    if (d2 >= cut * cut) {
                        continue;
                    }
                    if (count < cap) {
                        var h = ContactHist(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0));
                        var found = false;
                        for (var k = 0u; k < old_count; k = k + 1u) {
                            if (nbr[n + slot_index(i, k, n)] == j) {
                                h = hist_get(slot_index(i, k, n));
                                found = true;
                                break;
                            }
                        }
                        if (!found) {
                            h.xi_d.w = max(ri + sj.pos_r.w - sqrt(d2), 0.0);
                        }
                        nbr_new[n + slot_index(i, count, n)] = j;
                        hist_new_set(slot_index(i, count, n), h);
                    }
                    count = count + 1u;
                }
    }
    atomicMax(&status.max_neighbors, count);
    if (count > cap) {
        flag_error(ERR_NEIGHBOR_OVERFLOW, i);
    }
    let kept = min(count, cap);
    nbr_new[i] = kept;
    for (var k = kept; k < cap; k = k + 1u) {
        nbr_new[n + slot_index(i, k, n)] = NO_PARTNER;
        hist_new_set(slot_index(i, k, n), ContactHist(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0)));
    }
}

@compute @workgroup_size(WG)
fn copy_back(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    let n = params.n_spheres;
    if (i >= n) {
        return;
    }
    let cap = params.nbr_cap;
    nbr[i] = nbr_new[i];
    for (var k = 0u; k < cap; k = k + 1u) {
        nbr[n + slot_index(i, k, n)] = nbr_new[n + slot_index(i, k, n)];
        hist_set(slot_index(i, k, n), hist_new_get(slot_index(i, k, n)));
    }
    pos_at_build[i] = spheres[i].pos_r;
}

@compute @workgroup_size(WG)
fn incoming(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let j = linear_index(gid, nwg);
    let n = params.n_spheres;
    if (j >= n) {
        return;
    }
    let cap = params.nbr_cap;
    let cc = cell_coords(spheres[j].pos_r.xyz);
    let base = n + j * cap;
    var count = 0u;
    for (var k = 0; k < 27; k = k + 1) {
                let cell = neighbour_cell(cc, k);
                if (cell < 0) {
                    continue;
                }
                let c = u32(cell);
                let s1 = cell_start[c + 1u];
                for (var s = cell_start[c]; s < s1; s = s + 1u) {
                    let i = sorted[s];
                    if (i >= j) {
                        continue;
                    }
                    let own = nbr[i];
                    for (var k = 0u; k < own; k = k + 1u) {
                        if (nbr[n + slot_index(i, k, n)] == j) {
                            if (count < cap) {
                                // Insertion into the ascending list.
                                let key = i * cap + k;
                                var p = count;
                                while (p > 0u && inc[base + p - 1u] > key) {
                                    inc[base + p] = inc[base + p - 1u];
                                    p = p - 1u;
                                }
                                inc[base + p] = key;
                            }
                            count = count + 1u;
                            break;
                        }
                    }
                }
    }
    if (count > cap) {
        flag_error(ERR_INCOMING_OVERFLOW, j);
    }
    inc[j] = min(count, cap);
}
