//! The measurements of the water benchmarks, each formula in one place: `cdema validate`
//! ([`super`]) and the tests (`tests/fluid_cpu.rs`, `tests/fluid_open.rs`) call these on a
//! [`CpuFluid`] (on the GPU: the host mirror after `GpuFluid::download`).
//!
//! All 2-D set-ups live in the x–z plane with a 1-cell periodic y axis; gravity along −z.

use crate::fluid::grid::Side;
use crate::fluid::CpuFluid;
use crate::reference;

/// |g|, m/s², of the fluid's case.
fn gravity(f: &CpuFluid) -> f64 {
    f.spec.gravity.iter().map(|x| x * x).sum::<f64>().sqrt()
}

// ---------------------------------------------------------------------------------------------
// Taylor–Green

/// Taylor–Green vortex at t = 0 (MODEL.md §5), U = 1, k = 1 in x–z: u = sin x cos z,
/// w = −cos x sin z (m/s at position `x`, m), for `CpuFluid::set_velocity`.
pub fn taylor_green_initial(c: usize, x: [f64; 3]) -> f64 {
    match c {
        0 => x[0].sin() * x[2].cos(),
        2 => -x[0].cos() * x[2].sin(),
        _ => 0.0,
    }
}

/// L2 error (m/s, root mean square over every u and w face) of `f` against the exact
/// Taylor–Green solution `taylor_green_initial · exp(−2ν t)` at `f.t`, ν = the water's μ/ρ.
pub fn taylor_green_error(f: &CpuFluid) -> f64 {
    let nu = f.spec.water.viscosity / f.spec.water.density;
    let n = f.grid.n;
    let decay = (-2.0 * nu * f.t).exp();
    let (mut e2, mut m) = (0.0, 0usize);
    for c in [0usize, 2] {
        for k in 0..n[2] as isize {
            for i in 0..n[0] as isize {
                let x = f.face_position(c, [i, 0, k]);
                let d = f.u[c].at(i, 0, k) - decay * taylor_green_initial(c, x);
                e2 += d * d;
                m += 1;
            }
        }
    }
    (e2 / m as f64).sqrt()
}

/// Observed order of convergence between errors `e_coarse` and `e_fine` of grids `ratio`
/// times apart: log(e_c/e_f)/log(ratio).
pub fn order(e_coarse: f64, e_fine: f64, ratio: f64) -> f64 {
    (e_coarse / e_fine).ln() / ratio.ln()
}

// ---------------------------------------------------------------------------------------------
// Hydrostatic tank

/// Largest relative error over the columns of the bottom-to-lid pressure difference against
/// ρ_w g D (water depth `depth`, m): the bottom row's pressure extrapolated to z = 0 by
/// +ρ_w g h/2, the top row's to the lid by −ρ_a g h/2 (gauge at the lid).
pub fn hydrostatic_bottom_error(f: &CpuFluid, depth: f64) -> f64 {
    let n = f.grid.n;
    let h = f.grid.h;
    let g = gravity(f);
    let (rw, ra) = (f.spec.water.density, f.spec.air.density);
    let mut worst: f64 = 0.0;
    for i in 0..n[0] {
        let p_bottom = f.pressure(i, 0, 0) + rw * g * h / 2.0;
        let p_top = f.pressure(i, 0, n[2] - 1) - ra * g * h / 2.0;
        let dp = p_bottom - p_top;
        worst = worst.max(((dp - rw * g * depth) / (rw * g * depth)).abs());
    }
    worst
}

/// Largest face speed over every component, m/s.
pub fn max_speed(f: &CpuFluid) -> f64 {
    f.max_speed().iter().fold(0.0f64, |a, &b| a.max(b))
}

// ---------------------------------------------------------------------------------------------
// Dam break (Martin & Moyce 1952)

/// Water height Σφh in the wall column (i = 0, j = 0), m: Martin & Moyce's residual column
/// height.
pub fn wall_height(f: &CpuFluid) -> f64 {
    (0..f.grid.n[2]).map(|k| f.phi.at(0, 0, k as isize)).sum::<f64>() * f.grid.h
}

/// The surge front Z(T) = x/a against T = t √(2g/a) and the column height H(τ) = h/(2a)
/// against τ = t √(g/a) of a dam break with a column of width `a` (m) and height 2a, recorded
/// after every step ([`DamBreak::record`]).
#[derive(Clone, Debug)]
pub struct DamBreak {
    /// Column width a, m.
    pub a: f64,
    /// |g|, m/s².
    pub g: f64,
    /// (T, Z) after each step, from (0, 1).
    pub front: Vec<(f64, f64)>,
    /// (τ, H) after each step, from (0, 1).
    pub height: Vec<(f64, f64)>,
}

/// One reference point against the simulation: (time, simulated, reference, relative error).
pub type Compared = (f64, f64, f64, f64);

/// What [`DamBreak::errors`] finds.
#[derive(Clone, Debug)]
pub struct DamErrors {
    /// Front at Martin & Moyce's times T ≤ 3.
    pub front: Vec<Compared>,
    /// Largest |relative front error| for T < 2.3 and for 2.3 ≤ T ≤ 3.
    pub front_early: f64,
    pub front_late: f64,
    /// Column height at Martin & Moyce's times τ ≤ 2.
    pub height: Vec<Compared>,
    /// Largest |relative column-height error|.
    pub height_max: f64,
    /// Largest front speed dZ/dT over windows of ΔT = 0.25 in T ∈ [0.25, 3] (Ritter's
    /// frictionless front: 2).
    pub speed: f64,
}

/// Where the dam-break acceptance splits the front: T < 2.3 (the dry-bed tip leads, 18 %) and
/// 2.3 ≤ T ≤ 3 (5 %); see tests/fluid_cpu.rs and docs/FLUID.md.
pub const DAM_FRONT_SPLIT_T: f64 = 2.3;

impl DamBreak {
    pub fn new(a: f64, g: f64) -> DamBreak {
        DamBreak { a, g, front: vec![(0.0, 1.0)], height: vec![(0.0, 1.0)] }
    }

    /// The end time (s) that reaches T = 3, the last front time compared.
    pub fn t_end(a: f64, g: f64) -> f64 {
        3.0 / (2.0 * g / a).sqrt()
    }

    /// Append the state of `f` at `f.t`.
    pub fn record(&mut self, f: &CpuFluid) {
        let a = self.a;
        self.front.push((f.t * (2.0 * self.g / a).sqrt(), crate::fluid::surge_front(f) / a));
        self.height.push((f.t * (self.g / a).sqrt(), wall_height(f) / (2.0 * a)));
    }

    /// Compare with Martin & Moyce (front for T ≤ 3, height for τ ≤ 2) and take Ritter's
    /// speed; `None` when the record stops before T = 3.
    pub fn errors(&self) -> Option<DamErrors> {
        if self.front.last()?.0 < 3.0 || self.height.last()?.0 < 2.0 {
            return None;
        }
        let mut e = DamErrors {
            front: Vec::new(),
            front_early: 0.0,
            front_late: 0.0,
            height: Vec::new(),
            height_max: 0.0,
            speed: 0.0,
        };
        for (tt, z) in reference::martin_moyce_front().into_iter().filter(|&(t, _)| t <= 3.0) {
            let zs = interpolate(&self.front, tt);
            let rel = (zs - z) / z;
            e.front.push((tt, zs, z, rel));
            if tt >= DAM_FRONT_SPLIT_T {
                e.front_late = e.front_late.max(rel.abs());
            } else {
                e.front_early = e.front_early.max(rel.abs());
            }
        }
        for (tau, hm) in reference::martin_moyce_height() {
            let hs = interpolate(&self.height, tau);
            let rel = (hs - hm) / hm;
            e.height.push((tau, hs, hm, rel));
            e.height_max = e.height_max.max(rel.abs());
        }
        let mut t = 0.25;
        while t + 0.25 <= 3.0 {
            e.speed = e.speed.max((interpolate(&self.front, t + 0.25) - interpolate(&self.front, t)) / 0.25);
            t += 0.25;
        }
        Some(e)
    }
}

/// Linear interpolation of the series `h` (increasing times) at `t` (inside its range).
fn interpolate(h: &[(f64, f64)], t: f64) -> f64 {
    let k = h.iter().position(|&(s, _)| s >= t).unwrap_or(h.len() - 1).max(1);
    let (ta, za) = h[k - 1];
    let (tb, zb) = h[k];
    za + (zb - za) * (t - ta) / (tb - ta)
}

// ---------------------------------------------------------------------------------------------
// Lid-driven cavity (Ghia et al. 1982)

/// The lid speed U (m/s, along x) of a cavity with a moving z_max side.
pub fn lid_speed(f: &CpuFluid) -> Option<f64> {
    match f.spec.boundaries.z_max {
        Side::Moving { velocity } => Some(velocity[0]),
        _ => None,
    }
}

/// Largest |sim − Ghia| (in lid speeds) over both centreline tables of Ghia et al. (1982)
/// Re = 100: u/U along the vertical centreline x = L/2 and w/U along the horizontal one
/// z = L/2, L = the cavity's x extent; the lid point itself (z = L) is the lid speed. `None`
/// without a moving lid.
pub fn ghia_error(f: &CpuFluid) -> Option<f64> {
    let u_lid = lid_speed(f)?;
    let l = f.grid.n[0] as f64 * f.grid.h;
    let o = f.grid.origin;
    let mut worst: f64 = 0.0;
    for reference::GhiaPoint { section, coord: s, value: v } in reference::ghia_re100() {
        let sim = if section == "u_vertical" {
            if s >= 1.0 {
                u_lid
            } else {
                f.sample(0, [o[0] + 0.5 * l, o[1], o[2] + s * l])
            }
        } else {
            f.sample(2, [o[0] + s * l, o[1], o[2] + 0.5 * l])
        };
        worst = worst.max((sim / u_lid - v).abs());
    }
    Some(worst)
}

/// Steady-state monitor: the largest change of u and w over a step divided by its Δt, 1/s
/// times m/s (for U = L = 1: 1/s).
#[derive(Clone, Debug)]
pub struct SteadyRate {
    prev: [Vec<f64>; 2],
}

impl SteadyRate {
    /// Start from the current velocity of `f`.
    pub fn new(f: &CpuFluid) -> SteadyRate {
        SteadyRate { prev: [f.u[0].data.clone(), f.u[2].data.clone()] }
    }

    /// max |Δu|/Δt since the last call (or `new`) over a time `dt` (s); remembers `f`'s velocity.
    pub fn update(&mut self, f: &CpuFluid, dt: f64) -> f64 {
        let mut m: f64 = 0.0;
        for (p, c) in self.prev.iter_mut().zip([0, 2]) {
            for (a, b) in f.u[c].data.iter().zip(p.iter()) {
                m = m.max((a - b).abs());
            }
            p.copy_from_slice(&f.u[c].data);
        }
        m / dt
    }
}

// ---------------------------------------------------------------------------------------------
// Poiseuille channel

/// Flux per unit width (m²/s) through the x faces of column `i` (0 = the inflow face,
/// n_x = the outflow face): Σ_k u h.
pub fn x_flux(f: &CpuFluid, i: isize) -> f64 {
    let h = f.grid.h;
    (0..f.grid.n[2] as isize).map(|k| f.u[0].at(i, 0, k) * h).sum()
}

/// The plane Poiseuille channel of height H = n_z h between no-slip walls at z = 0 and H, a
/// uniform inflow U at x_min and an outflow at x_max, measured on the developed flow.
#[derive(Clone, Debug)]
pub struct Poiseuille {
    /// Max |u − 6U (z/H)(1 − z/H)| / 1.5U over the u faces of the column at x = L − H/2.
    pub profile: f64,
    /// The same column against the discrete steady solution of the 3-point Laplacian with the
    /// mirrored no-slip ghost, A (z(H − z) + h²/4) with A = U/(H²/6 + h²/3): max |Δ| / 1.5U.
    pub discrete: f64,
    /// Least-squares slope of the z-mean pressure over 2H ≤ x ≤ L − H/2, Pa/m, and the
    /// analytic −12 μ U/H².
    pub dpdx: f64,
    pub dpdx_exact: f64,
    /// Outflow flux over inflow flux − 1.
    pub mass: f64,
    /// Inflow flux over the prescribed U × (wet faces × h) − 1.
    pub inflow: f64,
}

/// The inflow speed U (m/s, along x) at x_min.
pub fn inflow_speed(f: &CpuFluid) -> Option<f64> {
    match f.spec.boundaries.x_min {
        Side::Inflow { velocity, .. } => Some(velocity[0]),
        _ => None,
    }
}

/// Measure the channel in `f` (`None` without an inflow at x_min).
pub fn poiseuille(f: &CpuFluid) -> Option<Poiseuille> {
    let Side::Inflow { velocity, depth } = f.spec.boundaries.x_min else { return None };
    let u_in = velocity[0];
    let [nx, _, nz] = f.grid.n;
    let h = f.grid.h;
    let big_h = nz as f64 * h;
    let len = nx as f64 * h;
    let mu = f.spec.water.viscosity;
    let q_expected: f64 = (0..nz).filter(|&k| (k as f64 + 0.5) * h < depth).map(|_| u_in * h).sum();
    let (q_in, q_out) = (x_flux(f, 0), x_flux(f, nx as isize));
    let i_prof = (nx - nz / 2) as isize;
    let umax = 1.5 * u_in;
    let a_disc = u_in / (big_h * big_h / 6.0 + h * h / 3.0);
    let (mut profile, mut discrete): (f64, f64) = (0.0, 0.0);
    for k in 0..nz as isize {
        let zm = (k as f64 + 0.5) * h;
        let z = zm / big_h;
        let exact = 6.0 * u_in * z * (1.0 - z);
        let disc = a_disc * (zm * (big_h - zm) + h * h / 4.0);
        let sim = f.u[0].at(i_prof, 0, k);
        profile = profile.max((sim - exact).abs() / umax);
        discrete = discrete.max((sim - disc).abs() / umax);
    }
    let (mut xs, mut ps) = (Vec::new(), Vec::new());
    for i in 0..nx {
        let x = (i as f64 + 0.5) * h;
        if x >= 2.0 * big_h && x <= len - 0.5 * big_h {
            xs.push(x);
            ps.push((0..nz).map(|k| f.pressure(i, 0, k)).sum::<f64>() / nz as f64);
        }
    }
    Some(Poiseuille {
        profile,
        discrete,
        dpdx: line_fit(&xs, &ps).slope,
        dpdx_exact: -12.0 * mu * u_in / (big_h * big_h),
        mass: (q_out - q_in) / q_in,
        inflow: (q_in - q_expected) / q_expected,
    })
}

/// Least-squares line y = mean_y + slope (x − mean_x) and the rms deviation from it.
#[derive(Clone, Copy, Debug)]
pub struct LineFit {
    pub slope: f64,
    pub rms: f64,
}

/// Least-squares fit of `y` over `x` (at least two distinct x).
pub fn line_fit(x: &[f64], y: &[f64]) -> LineFit {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let slope = sxy / sxx;
    let rms = (x.iter().zip(y).map(|(a, b)| (b - (my + slope * (a - mx))).powi(2)).sum::<f64>() / n).sqrt();
    LineFit { slope, rms }
}

// ---------------------------------------------------------------------------------------------
// Draining tank (Torricelli)

/// A tank draining through slots in a plate on its floor: the plate is the case's solids
/// (boxes from z = 0 up to the plate top), the slot the open width between them.
#[derive(Clone, Copy, Debug)]
pub struct DrainTank {
    /// Tank width W along x and depth along y, m.
    pub width: f64,
    pub depth_y: f64,
    /// Plate top (the cells above it hold the water counted in the level), m.
    pub plate_top: f64,
    /// Open slot width b (W minus the plate boxes' x extents), m.
    pub slot: f64,
}

impl DrainTank {
    /// From the case of `f`; `None` without solids.
    pub fn of(f: &CpuFluid) -> Option<DrainTank> {
        let s = &f.spec;
        let lo = s.origin;
        let hi = [0, 1, 2].map(|a| lo[a] + s.cells[a] as f64 * s.cell_size);
        let top = s.solids.iter().map(|b| b.max[2].min(hi[2])).fold(f64::NAN, f64::max);
        if !top.is_finite() {
            return None;
        }
        let blocked: f64 = s.solids.iter().map(|b| b.max[0].min(hi[0]) - b.min[0].max(lo[0])).sum();
        let width = hi[0] - lo[0];
        Some(DrainTank { width, depth_y: hi[1] - lo[1], plate_top: top - lo[2], slot: width - blocked })
    }

    /// Level H(t) = plate top + (water volume in the rows above the plate)/(W × depth), m: the
    /// head above the exit plane z = 0.
    pub fn level(&self, f: &CpuFluid) -> f64 {
        let n = f.grid.n;
        let h = f.grid.h;
        let k0 = (self.plate_top / h).round() as usize;
        let mut v = 0.0;
        for k in k0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    v += f.phi.at(i as isize, j as isize, k as isize);
                }
            }
        }
        self.plate_top + v * h.powi(3) / (self.width * self.depth_y)
    }

    /// Discharge coefficient from the slope of √H against t (m^½/s): quasi-steady Torricelli
    /// W dH/dt = −C_d b √(2gH) gives C_d = −2 W (d√H/dt)/(b √(2g)).
    pub fn discharge_coefficient(&self, slope: f64, g: f64) -> f64 {
        -2.0 * self.width * slope / (self.slot * (2.0 * g).sqrt())
    }
}
