//! Four sphere–sphere contacts at once (CPU path, issue 11): the pair geometry of
//! `cpu::pair_contacts` and the linear law of [`super::law::contact`] with each f32 operation
//! done on four pairs in one SSE register ([`Vec4`] lanes), branches turned into per-lane
//! selects. Every lane performs the IEEE operations of the scalar code in the same order (no
//! fused multiply–add, dot products (x + y) + z, `sqrt` and `/` correctly rounded), so a lane
//! gives the bits of the scalar evaluation; `tests` checks that bit for bit, edge cases included.
//!
//! Only linear-model pairs run here (`MODEL_LINEAR`, either damping); Hertz pairs and bonded
//! concrete neighbours take the scalar path.

use glam::{BVec4A, Vec4};

use super::types::{ContactHist, PairOut, PairParams, Sphere, SphereOld, DAMP_GAMMA};

/// Four lanes of a 3-vector (x, y, z columns).
#[derive(Clone, Copy)]
struct V {
    x: Vec4,
    y: Vec4,
    z: Vec4,
}

impl V {
    const ZERO: V = V { x: Vec4::ZERO, y: Vec4::ZERO, z: Vec4::ZERO };
    #[inline(always)]
    fn add(self, o: V) -> V {
        V { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
    #[inline(always)]
    fn sub(self, o: V) -> V {
        V { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
    #[inline(always)]
    fn neg(self) -> V {
        V { x: -self.x, y: -self.y, z: -self.z }
    }
    /// s · v (per component s × v_c).
    #[inline(always)]
    fn scale(self, s: Vec4) -> V {
        V { x: s * self.x, y: s * self.y, z: s * self.z }
    }
    /// v / s (per component).
    #[inline(always)]
    fn div(self, s: Vec4) -> V {
        V { x: self.x / s, y: self.y / s, z: self.z / s }
    }
    /// (x x' + y y') + z z', the order of glam's `dot`.
    #[inline(always)]
    fn dot(self, o: V) -> Vec4 {
        (self.x * o.x + self.y * o.y) + self.z * o.z
    }
    /// glam's `cross`: (y z' − y' z, z x' − z' x, x y' − x' y).
    #[inline(always)]
    fn cross(self, o: V) -> V {
        V { x: self.y * o.z - o.y * self.z, y: self.z * o.x - o.z * self.x, z: self.x * o.y - o.x * self.y }
    }
    #[inline(always)]
    fn select(m: BVec4A, a: V, b: V) -> V {
        V { x: Vec4::select(m, a.x, b.x), y: Vec4::select(m, a.y, b.y), z: Vec4::select(m, a.z, b.z) }
    }
}

/// Per-lane square root (correctly rounded, as `f32::sqrt`).
#[inline(always)]
fn sqrt4(v: Vec4) -> Vec4 {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        // SAFETY: SSE2 is enabled for this target (cfg above).
        unsafe { Vec4::from(std::arch::x86_64::_mm_sqrt_ps(v.into())) }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        Vec4::new(v.x.sqrt(), v.y.sqrt(), v.z.sqrt(), v.w.sqrt())
    }
}

/// 4 × 4 transpose: lane l of column c is `r[l]`'s component c (its own inverse).
#[inline(always)]
fn transpose(r: [Vec4; 4]) -> [Vec4; 4] {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        use std::arch::x86_64::{_mm_movehl_ps, _mm_movelh_ps, _mm_unpackhi_ps, _mm_unpacklo_ps};
        // SAFETY: SSE2 is enabled for this target (cfg above); register-only shuffles.
        unsafe {
            let t0 = _mm_unpacklo_ps(r[0].into(), r[1].into());
            let t1 = _mm_unpacklo_ps(r[2].into(), r[3].into());
            let t2 = _mm_unpackhi_ps(r[0].into(), r[1].into());
            let t3 = _mm_unpackhi_ps(r[2].into(), r[3].into());
            [
                Vec4::from(_mm_movelh_ps(t0, t1)),
                Vec4::from(_mm_movehl_ps(t1, t0)),
                Vec4::from(_mm_movelh_ps(t2, t3)),
                Vec4::from(_mm_movehl_ps(t3, t2)),
            ]
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        let c = |k: usize| Vec4::new(r[0][k], r[1][k], r[2][k], r[3][k]);
        [c(0), c(1), c(2), c(3)]
    }
}

/// xyz columns and w of the same [f32; 4] field of four items.
#[inline(always)]
fn load(a: &[f32; 4], b: &[f32; 4], c: &[f32; 4], d: &[f32; 4]) -> (V, Vec4) {
    let [x, y, z, w] =
        transpose([Vec4::from_array(*a), Vec4::from_array(*b), Vec4::from_array(*c), Vec4::from_array(*d)]);
    (V { x, y, z }, w)
}

/// The four rows of columns (x, y, z, w).
#[inline(always)]
fn store(x: Vec4, y: Vec4, z: Vec4, w: Vec4) -> [[f32; 4]; 4] {
    transpose([x, y, z, w]).map(|v| v.to_array())
}

/// k_n, k_t, damp, tdamp and friction of four pair laws (one load when all four are the same).
#[inline(always)]
fn params(pp: &[&PairParams; 4]) -> [Vec4; 5] {
    if pp.iter().all(|p| std::ptr::eq(*p, pp[0])) {
        let p = pp[0];
        return [p.kn, p.kt, p.damp, p.tdamp, p.friction].map(Vec4::splat);
    }
    let row = |p: &PairParams| Vec4::new(p.kn, p.kt, p.damp, p.tdamp);
    let [kn, kt, damp, tdamp] = transpose([row(pp[0]), row(pp[1]), row(pp[2]), row(pp[3])]);
    [kn, kt, damp, tdamp, Vec4::new(pp[0].friction, pp[1].friction, pp[2].friction, pp[3].friction)]
}

/// Four pairs: lane l is owner `i[l]`, partner `j[l]`, history slot `k[l]`, result place
/// `o[l]`, abrasion flags `flags[l]` (as in `cpu::pair_contacts`), law `pp[l]`.
pub struct Quad<'a> {
    pub k: [usize; 4],
    pub o: [usize; 4],
    pub i: [usize; 4],
    pub j: [usize; 4],
    pub flags: [f32; 4],
    pub pp: [&'a PairParams; 4],
}

/// Mask of lanes whose overlap exceeds `max_overlap_ratio` of the smaller radius (bit l).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn pairs4(
    q: &Quad<'_>,
    spheres: &[Sphere],
    olds: &[SphereOld],
    hist: &mut [ContactHist],
    out: &mut [PairOut],
    dt: f32,
    max_overlap_ratio: f32,
    prime: bool,
) -> u32 {
    let [i0, i1, i2, i3] = q.i;
    let [j0, j1, j2, j3] = q.j;
    let [k0, k1, k2, k3] = q.k;
    let (si0, si1, si2, si3) = (&spheres[i0], &spheres[i1], &spheres[i2], &spheres[i3]);
    let (sj0, sj1, sj2, sj3) = (&spheres[j0], &spheres[j1], &spheres[j2], &spheres[j3]);
    let (xi, ri) = load(&si0.pos_r, &si1.pos_r, &si2.pos_r, &si3.pos_r);
    let (xj, rj) = load(&sj0.pos_r, &sj1.pos_r, &sj2.pos_r, &sj3.pos_r);
    let (li, _) = load(&si0.pos_lo, &si1.pos_lo, &si2.pos_lo, &si3.pos_lo);
    let (lj, _) = load(&sj0.pos_lo, &sj1.pos_lo, &sj2.pos_lo, &sj3.pos_lo);
    let (h0, h1, h2, h3) = (&hist[k0], &hist[k1], &hist[k2], &hist[k3]);
    let (hxi, d_old) = load(&h0.xi_d, &h1.xi_d, &h2.xi_d, &h3.xi_d);
    let (f_old, h_fw) = load(&h0.force, &h1.force, &h2.force, &h3.force);
    let (n_old, h_nw) = load(&h0.normal, &h1.normal, &h2.normal, &h3.normal);
    let zero = Vec4::ZERO;
    let half = Vec4::splat(0.5);
    // Geometry (cpu::pair_contacts).
    let d = xj.sub(xi).add(lj.sub(li));
    let cut = ri + rj;
    let d2 = d.dot(d);
    let far = d2.cmpge(cut * cut) & d_old.cmple(zero);
    let dist = sqrt4(d2);
    // Lanes that keep their history and give a zero result: out of reach, or coincident centres.
    let idle = far | dist.cmple(zero);
    let nrm = d.div(dist);
    let delta = cut - dist;
    let ai = nrm.scale(ri - half * delta);
    let aj = nrm.scale(-(rj - half * delta));
    let (vi, mi) = load(&si0.vel_m, &si1.vel_m, &si2.vel_m, &si3.vel_m);
    let (vj, mj) = load(&sj0.vel_m, &sj1.vel_m, &sj2.vel_m, &sj3.vel_m);
    let (wi, _) = load(&si0.omega, &si1.omega, &si2.omega, &si3.omega);
    let (wj, _) = load(&sj0.omega, &sj1.omega, &sj2.omega, &sj3.omega);
    let vr = vi.add(wi.cross(ai)).sub(vj.add(wj.cross(aj)));
    let had = d_old.cmpgt(zero);
    let (oi0, oi1, oi2, oi3) = (&olds[i0], &olds[i1], &olds[i2], &olds[i3]);
    let (oj0, oj1, oj2, oj3) = (&olds[j0], &olds[j1], &olds[j2], &olds[j3]);
    let (ovi, _) = load(&oi0.vel, &oi1.vel, &oi2.vel, &oi3.vel);
    let (owi, _) = load(&oi0.omega, &oi1.omega, &oi2.omega, &oi3.omega);
    let (ovj, _) = load(&oj0.vel, &oj1.vel, &oj2.vel, &oj3.vel);
    let (owj, _) = load(&oj0.omega, &oj1.omega, &oj2.omega, &oj3.omega);
    let vr_old_c =
        ovi.add(owi.cross(n_old.scale(ri - half * d_old))).sub(ovj.add(owj.cross(n_old.scale(-(rj - half * d_old)))));
    let vr_old = V::select(had, vr_old_c, V::ZERO);
    let m_eff = mi * mj / (mi + mj);
    // Law (law::contact, linear model), per-lane parameters.
    let [kn, kt, damp, tdamp, friction] = params(&q.pp);
    let uniform = q.pp.iter().all(|p| std::ptr::eq(*p, q.pp[0]));
    let flag_of = |f: fn(&PairParams) -> bool| {
        if uniform {
            BVec4A::splat(f(q.pp[0]))
        } else {
            BVec4A::new(f(q.pp[0]), f(q.pp[1]), f(q.pp[2]), f(q.pp[3]))
        }
    };
    let gamma = flag_of(|p| p.damping == DAMP_GAMMA);
    let clip = flag_of(|p| p.clip != 0);
    let apart = delta.cmple(zero);
    // Apart and no history (`d_old <= 0`, false for NaN like the scalar test): nothing, the
    // history stays; apart otherwise: separation step.
    let quiet = apart & d_old.cmple(zero);
    let dtv = Vec4::splat(dt);
    let sep_de = if prime { zero } else { Vec4::splat(-0.5) * f_old.dot(vr_old) * dtv };
    let vn = vr.dot(nrm);
    let vt = vr.sub(nrm.scale(vn));
    let fs = kn * delta;
    let u_new = half * kn * delta * delta;
    let cn = Vec4::select(gamma, damp * m_eff, Vec4::splat(2.0) * damp * sqrt4(m_eff * kn));
    let cn = Vec4::select(cn.is_finite_mask(), cn, zero);
    let fn_raw = fs + cn * vn;
    let fn_total = Vec4::select(clip & fn_raw.cmplt(zero), zero, fn_raw);
    let ct = tdamp * cn;
    let hx = hxi;
    let l2_old = hx.dot(hx);
    let proj = hx.sub(nrm.scale(hx.dot(nrm)));
    let l2_new = proj.dot(proj);
    let resc = proj.scale(sqrt4(l2_old / l2_new));
    let rot = V::select(l2_new.cmpgt(zero), resc, proj);
    let mut xi_t = V::select(l2_old.cmpgt(zero), rot, hx);
    if !prime {
        xi_t = xi_t.add(vt.scale(dtv));
    }
    let ft_el = xi_t.scale(-kt).sub(vt.scale(ct));
    // f32::max(x, 0) is 0 for NaN x, like this select.
    let flim = friction * Vec4::select(fn_total.cmpgt(zero), fn_total, zero);
    let ft2 = ft_el.dot(ft_el);
    let slip = ft2.cmpgt(flim * flim);
    let ft_mag = sqrt4(ft2);
    let ft_s = V::select(ft_mag.cmpgt(zero), ft_el.scale(flim / ft_mag), V::ZERO);
    let xi_s = V::select(kt.cmpgt(zero), ft_s.add(vt.scale(ct)).neg().div(kt), V::ZERO);
    let ft = V::select(slip, ft_s, ft_el);
    let xi_n = V::select(slip, xi_s, xi_t);
    let force = nrm.scale(-fn_total).add(ft);
    let de_c = if prime { zero } else { Vec4::splat(-0.5) * (f_old.dot(vr_old) + force.dot(vr)) * dtv };
    let elastic = u_new + half * kt * xi_n.dot(xi_n);
    // Results (cpu::pair_contacts): touching lanes, separating lanes, the rest.
    let touch = !(idle | apart);
    let sep = !idle & apart & !quiet;
    let de = if prime { elastic } else { de_c };
    let ti = ai.cross(force);
    let tj = aj.cross(force.neg());
    let flags = Vec4::from_array(q.flags);
    let pick = |m: BVec4A, v: Vec4| Vec4::select(m, v, zero);
    let f_de = store(pick(touch, force.x), pick(touch, force.y), pick(touch, force.z), {
        let s = Vec4::select(sep, sep_de, zero);
        Vec4::select(touch, de, s)
    });
    let ti_el = store(pick(touch, ti.x), pick(touch, ti.y), pick(touch, ti.z), pick(touch, elastic));
    let on = Vec4::select(touch, Vec4::ONE + flags, Vec4::select(idle, zero, flags));
    let tj_on = store(pick(touch, tj.x), pick(touch, tj.y), pick(touch, tj.z), on);
    // Histories: new state when touching, cleared on separation, kept otherwise.
    let keep = !(touch | sep);
    let keep_or = |new: Vec4, old: Vec4| Vec4::select(keep, old, pick(touch, new));
    let h_xi = store(keep_or(xi_n.x, hxi.x), keep_or(xi_n.y, hxi.y), keep_or(xi_n.z, hxi.z), keep_or(delta, d_old));
    let h_f =
        store(keep_or(force.x, f_old.x), keep_or(force.y, f_old.y), keep_or(force.z, f_old.z), keep_or(zero, h_fw));
    let h_n = store(keep_or(nrm.x, n_old.x), keep_or(nrm.y, n_old.y), keep_or(nrm.z, n_old.z), keep_or(zero, h_nw));
    for l in 0..4 {
        hist[q.k[l]] = ContactHist { xi_d: h_xi[l], force: h_f[l], normal: h_n[l] };
        out[q.o[l]] = PairOut { f_de: f_de[l], ti_el: ti_el[l], tj_on: tj_on[l] };
    }
    let over = touch & delta.cmpgt(Vec4::splat(max_overlap_ratio) * ri.min(rj));
    over.bitmask()
}
