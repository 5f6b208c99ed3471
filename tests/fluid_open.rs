//! CPU fluid with open boundaries and LES: inflow (with and without a water depth), outflow
//! (p = 0 on the face, zero-gradient velocity) and the Smagorinsky viscosity, each against an
//! independent reference (analytic solution or conservation law). 2-D cases live in the x–z
//! plane with a 1-cell periodic y axis. Measured figures: docs/FLUID.md.

use cdema::fluid::case::{Boundaries, BoxRegion, FluidSpec};
use cdema::fluid::grid::Side;
use cdema::fluid::CpuFluid;
use cdema::validate::fluid::metrics;

mod common;

/// Plane Poiseuille channel: uniform inflow U at x_min (depth H, the channel height, so every face is wet), outflow
/// at x_max, no-slip walls at z = 0 and z = H; H = 20 cells, L = 6H, ρ = 1, ν = 0.1, U = 1 (Re =
/// UH/ν = 10), started from u = U everywhere and run to t = 3 s (the slowest start-up mode of a
/// fixed-flux channel decays like exp(−80.8 ν t/H²), i.e. by e⁻²⁴).
///
/// References and tolerances:
/// * profile at x = L − H/2 (a column of u faces) against u(z) = 6U (z/H)(1 − z/H): max
///   deviation ≤ 1 % of the centreline 1.5 U. The discrete steady solution of the 3-point
///   Laplacian with the mirrored no-slip ghost is the parabola shifted by the constant (h/2)²
///   and rescaled by 1/(1 + 2h²/H²) to keep the flux, so ≈ 0.25 % is expected at 20 cells.
/// * the same column against that discrete steady solution u_k = A (z_k(H − z_k) + h²/4),
///   A = U/(H²/6 + h²/3) (the flux-preserving constant): max deviation ≤ 1e-3 of 1.5 U.
/// * pressure gradient (least-squares slope of the z-mean pressure for 2H ≤ x ≤ 5.5H) against
///   dp/dx = −12 μ U/H²: within 1.5 % (discrete: −12 μU/H²/(1 + 2h²/H²), 0.5 % low).
/// * flux through the outflow face Σ u h (per unit width) against the prescribed inflow Σ U h
///   over the wet inflow faces: relative difference ≤ 1e-5 (projection to 1e-6 residual), also
///   at t = 0.1 s while the flow is still developing.
/// * the flow is steady: max |Δu|/Δt over the last step < 1e-3 U²/H.
///
/// Measured (2-core machine, release): profile 0.247 % of 1.5U, 3.3e-7 from the discrete
/// solution, dp/dx −1.19409 vs −1.2 (−0.49 %), flux out/in − 1 = 3.9e-7 (−1.7e-8 at 0.1 s);
/// 640 steps in 2.8 s. This test found that the default Δt (0.9 of the viscous bound) grew a
/// 2h-mode at the outlet (profile 17 % off at t = 3 s); `stable_dt` now uses 0.75 with outflow.
#[test]
fn poiseuille_channel_inflow_outflow_matches_analytic_profile_and_pressure_drop() {
    let t0 = std::time::Instant::now();
    let (nz, ratio) = (20usize, 6usize);
    let big_h = 1.0;
    let h = big_h / nz as f64;
    let (u_in, nu, rho) = (1.0, 0.1, 1.0);
    let mut b = Boundaries::all(Side::NoSlip);
    b.y_min = Side::Periodic;
    b.y_max = Side::Periodic;
    b.x_min = Side::Inflow { velocity: [u_in, 0.0, 0.0], depth: big_h };
    b.x_max = Side::Outflow;
    let nx = ratio * nz;
    let mut spec = FluidSpec::new([nx, 1, nz], h, b, 3.0);
    common::fluid::single_phase(&mut spec, rho, nu);
    spec.initial_velocity = [u_in, 0.0, 0.0];
    let mut f = CpuFluid::new(&spec).unwrap();

    let mut early_err = None;
    let mut maxit = 0;
    let mut rate = f64::INFINITY;
    let mut dt_full: f64 = 0.0;
    while f.t < spec.time.end - 1e-12 {
        let prev = f.u[0].data.clone();
        let s = f.step().unwrap();
        maxit = maxit.max(s.solves[0].iterations.max(s.solves[1].iterations));
        // (the last step is cut to the end time; a tiny Δt would divide solver noise)
        if s.dt >= 0.5 * dt_full {
            rate = f.u[0].data.iter().zip(&prev).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / s.dt;
        }
        dt_full = dt_full.max(s.dt);
        if early_err.is_none() && f.t >= 0.1 {
            let p = metrics::poiseuille(&f).unwrap();
            early_err = Some((p.mass, p.inflow));
        }
    }
    // fluxes per unit width (the 1-cell y extent is h wide): Σ_k u_face h; profile at
    // x = L − H/2; pressure gradient over 2H ≤ x ≤ L − H/2 (metrics::poiseuille)
    let p = metrics::poiseuille(&f).unwrap();
    let (mass_err, inflow_err) = (p.mass, p.inflow);
    let (early_mass, early_inflow) = early_err.unwrap();
    let i_prof = (nx - nz / 2) as isize;
    let centre = f.u[0].at(i_prof, 0, nz as isize / 2);
    let (prof_err, disc_err, dpdx, dpdx_exact) = (p.profile, p.discrete, p.dpdx, p.dpdx_exact);
    let dp_err = (dpdx - dpdx_exact) / dpdx_exact;
    println!(
        "Poiseuille {nx}x{nz}, Re {:.0}: {} steps to t = {:.2} s in {:.2} s (max PCG iterations {maxit}, final rate {rate:.1e})",
        u_in * big_h / nu,
        f.step,
        f.t,
        t0.elapsed().as_secs_f64()
    );
    println!(
        "  profile at x = {:.2} H: max |u - 6U z(1-z)| / 1.5U = {:.3} %, centre u {centre:.5} (exact at z = {:.3}: {:.5})",
        (i_prof as f64) * h / big_h,
        prof_err * 100.0,
        (nz / 2) as f64 / nz as f64 + 0.5 / nz as f64,
        {
            let z = (nz / 2) as f64 / nz as f64 + 0.5 / nz as f64;
            6.0 * u_in * z * (1.0 - z)
        }
    );
    println!("  discrete steady profile A (z(H - z) + h^2/4), A = U/(H^2/6 + h^2/3): max deviation / 1.5U {disc_err:.2e}");
    println!("  dp/dx {dpdx:.6} vs -12 mu U / H^2 = {dpdx_exact:.6}: {:+.3} %", dp_err * 100.0);
    println!(
        "  flux out/in - 1: {mass_err:.2e} (t = 0.1 s: {early_mass:.2e}); inflow flux vs prescribed: {inflow_err:.1e} ({early_inflow:.1e})"
    );
    assert!(rate < 1e-3 * u_in * u_in / big_h, "not steady: {rate}");
    assert!(prof_err < 0.01, "profile error {prof_err}");
    assert!(disc_err < 1e-3, "deviation from the discrete steady profile {disc_err}");
    assert!(dp_err.abs() < 0.015, "pressure gradient error {dp_err}");
    assert!(mass_err.abs() < 1e-5 && early_mass.abs() < 1e-5, "mass {mass_err} / {early_mass}");
    assert!(inflow_err.abs() < 1e-12 && early_inflow.abs() < 1e-12, "inflow {inflow_err}");
}

/// Open-channel inlet into a dry tank: water (1000 kg/m³) and air (1.2 kg/m³) under gravity,
/// 100 × 40 cells of h = 1 cm (1 m × 0.4 m), inflow U = 0.5 m/s with depth d = 0.052 m at x_min
/// (a no-slip wall above d), no-slip bed and far wall, outflow (atmosphere, p = 0) at the top
/// for the displaced air. Run to t = 0.6 s, before the water reaches the far wall.
///
/// Reference (conservation): the water volume grows at U · d_eff · width, where d_eff is what
/// the boundary prescribes: a face is wet when its cell-centre height is below d, so d_eff =
/// (number of wet faces) · h = 5 h = 0.05 m here, not d = 0.052 m (using d would be off by
/// 4 %, far outside the tolerance). Tolerance: |V(t) − V(0) − U d_eff h t| / (U d_eff h t) ≤ 1e-6
/// at every step (the VOF flux out of the φ = 1 inflow ghosts is exactly U Δt per wet face; the
/// only error is Σ φ_c ∇·u Δt at the projection tolerance 1e-6). Also asserted: the front has
/// advanced ≥ 0.3 m (not a trivial run), φ < 1e-3 in the far-wall column and the top row.
///
/// Measured: worst 8.1e-10 over 205 steps, front at 0.65 m, φ ≤ 2e-95 at the far wall; 4.7 s.
/// This test found that `stable_dt` ignored the inflow velocity (the first step from rest ran at
/// Courant 1.13, φ clamped by 0.13, 11 % of the inflow lost); fixed in `CpuFluid::stable_dt`.
#[test]
fn open_channel_inlet_fills_tank_at_u_times_wet_depth() {
    let t0 = std::time::Instant::now();
    let (nx, nz, h) = (100usize, 40usize, 0.01);
    let (u_in, depth) = (0.5, 0.052);
    let mut b = Boundaries::all(Side::NoSlip);
    b.y_min = Side::Periodic;
    b.y_max = Side::Periodic;
    b.x_min = Side::Inflow { velocity: [u_in, 0.0, 0.0], depth };
    b.z_max = Side::Outflow;
    let spec = FluidSpec::new([nx, 1, nz], h, b, 0.6);
    let mut f = CpuFluid::new(&spec).unwrap();
    let wet = (0..nz).filter(|&k| (k as f64 + 0.5) * h < depth).count();
    let d_eff = wet as f64 * h;
    let q = u_in * d_eff * h; // m³/s through the 1-cell (h wide) channel
    let v0 = f.water_volume();
    let (mut worst, mut maxit, mut clamp): (f64, u32, f64) = (0.0, 0, 0.0);
    while f.t < spec.time.end - 1e-12 {
        let s = f.step().unwrap();
        maxit = maxit.max(s.solves[0].iterations.max(s.solves[1].iterations));
        clamp = clamp.max(s.vof_clamp);
        let expected = q * f.t;
        worst = worst.max(((f.water_volume() - v0) - expected).abs() / expected);
    }
    let dv = f.water_volume() - v0;
    let front = (0..nx)
        .rev()
        .find(|&i| (0..nz).any(|k| f.phi.at(i as isize, 0, k as isize) >= 0.5))
        .map_or(0.0, |i| (i + 1) as f64 * h);
    let far: f64 = (0..nz).map(|k| f.phi.at(nx as isize - 1, 0, k as isize)).fold(0.0, f64::max);
    let top: f64 = (0..nx).map(|i| f.phi.at(i as isize, 0, nz as isize - 1)).fold(0.0, f64::max);
    println!(
        "open-channel inlet {nx}x{nz}: {} steps to t = {:.2} s in {:.2} s (max PCG iterations {maxit}, max clamp {clamp:.1e})",
        f.step,
        f.t,
        t0.elapsed().as_secs_f64()
    );
    println!(
        "  wet faces {wet} (d_eff {d_eff} m, d {depth} m): V - V0 = {dv:.6e} m^3 vs U d_eff h t = {:.6e}; worst rel. error over all steps {worst:.2e} (U d h t would be off by {:.2} %)",
        q * f.t,
        (depth / d_eff - 1.0) * 100.0
    );
    println!("  front at {front:.2} m, max phi in the far-wall column {far:.1e}, in the top row {top:.1e}");
    assert!(worst < 1e-6, "volume growth error {worst}");
    assert!(front >= 0.3, "front only at {front} m");
    assert!(far < 1e-3 && top < 1e-3, "water reached the far wall ({far}) or the top ({top})");
}

/// Amplitude of the sin(k z) mode of u_x: A = (2/n) Σ_k u_k sin(k z_k).
fn mode_amplitude(f: &CpuFluid, kw: f64) -> f64 {
    let n = f.grid.n[2];
    let h = f.grid.h;
    (0..n).map(|k| f.u[0].at(0, 0, k as isize) * (kw * (k as f64 + 0.5) * h).sin()).sum::<f64>() * 2.0 / n as f64
}

/// Initial dA/dt of a periodic shear wave u_x = A sin(k z), 1 × 1 × 64 cells (x, y 1-cell
/// periodic, z periodic over one wavelength L = 1 m), single phase, no gravity, measured as
/// (A(t) − A(0))/t after 10 fixed steps of Δt = 1e-4 s (relative change of A ≤ 1e-4, so the
/// curvature of A(t) adds ≤ 1e-4 of the rate).
///
/// Reference: ∂u/∂t = ∂_z((ν + ν_t) ∂_z u) with ν_t = (C_s h)² |S|, |S| = √(2 S:S) = |∂_z u|
/// (S_xz = S_zx = ½ ∂_z u). Projecting on sin(k z) (Galerkin, (2/L)∫ · sin(kz) dz) and
/// integrating by parts over the period:
///   dA/dt = −ν k² A − (C_s h)² k³ A|A| (2/L)∫|cos kz|³ dz = −ν k² A − (8/(3π)) (C_s h)² k³ A|A|,
/// since the mean of |cos|³ is 4/(3π). Advection vanishes (u_x depends on z only, w = 0).
/// Cases: (a) ν = 1e-3 m²/s, no LES; (b) ν = 0, C_s = 0.2, A = 1; (c) as (b) with A = 2 (the
/// LES rate per unit A doubles: the term is quadratic in A, unlike a constant viscosity);
/// (d) ν = 1e-3 and C_s = 0.2 together. Tolerance 1 % of each reference rate (the 64-cell
/// discretisation: central differences and the 4-cell average of ν_t to the edges, O((kh)²) ≈ 1 %
/// of which a fraction shows; |cos| averaged over neighbours near its zeros).
///
/// Measured: (a) −0.082 %, (b) and (c) −0.361 %, ratio 2.0000, (d) −0.096 %; 0.01 s.
#[test]
fn smagorinsky_shear_wave_initial_decay_matches_galerkin_rate() {
    let t0 = std::time::Instant::now();
    let n = 64usize;
    let len = 1.0;
    let h = len / n as f64;
    let kw = 2.0 * std::f64::consts::PI / len;
    let measure = |nu: f64, cs: Option<f64>, amp: f64| {
        let mut spec = FluidSpec::new([1, 1, n], h, Boundaries::all(Side::Periodic), 1.0);
        common::fluid::single_phase(&mut spec, 1.0, nu);
        spec.smagorinsky = cs;
        spec.time.dt = Some(1e-4);
        let mut f = CpuFluid::new(&spec).unwrap();
        f.set_velocity(|c, x| if c == 0 { amp * (kw * x[2]).sin() } else { 0.0 });
        let a0 = mode_amplitude(&f, kw);
        for _ in 0..10 {
            f.step().unwrap();
        }
        let a1 = mode_amplitude(&f, kw);
        let rate = (a1 - a0) / f.t;
        let c = cs.unwrap_or(0.0);
        let exact = -nu * kw * kw * a0
            - 8.0 / (3.0 * std::f64::consts::PI) * (c * h).powi(2) * kw.powi(3) * a0 * a0.abs();
        (rate, exact, a0)
    };
    let cases = [
        ("(a) nu = 1e-3, no LES", 1e-3, None, 1.0),
        ("(b) nu = 0, C_s = 0.2, A = 1", 0.0, Some(0.2), 1.0),
        ("(c) nu = 0, C_s = 0.2, A = 2", 0.0, Some(0.2), 2.0),
        ("(d) nu = 1e-3, C_s = 0.2, A = 1", 1e-3, Some(0.2), 1.0),
    ];
    let mut worst: f64 = 0.0;
    let mut per_a = Vec::new();
    for (name, nu, cs, amp) in cases {
        let (rate, exact, a0) = measure(nu, cs, amp);
        let e = (rate - exact) / exact;
        println!("  {name}: dA/dt {rate:.6e} vs Galerkin {exact:.6e}: {:+.3} % (A0 {a0:.6})", e * 100.0);
        worst = worst.max(e.abs());
        per_a.push(rate / a0);
    }
    let growth = per_a[2] / per_a[1];
    println!(
        "shear wave {n} cells: worst {:.3} %, LES rate per unit A at A = 2 over A = 1: {growth:.4} (exact 2); {:.2} s",
        worst * 100.0,
        t0.elapsed().as_secs_f64()
    );
    assert!(worst < 0.01, "rate error {worst}");
    assert!((growth - 2.0).abs() < 0.01, "LES rate per unit A ratio {growth}");
}

/// Draining tank (Torricelli): water/air, gravity, 40 × 64 cells of h = 12.5 mm (0.5 m wide,
/// 0.8 m tall), water 0.6 m deep on a one-cell solid plate with a central slot of b = 4 h =
/// 0.05 m; outflow (p = 0) below the plate (only the slot's faces are open) and at the top (air
/// enters there), no-slip side walls. Level H(t) = h + (water volume in the rows above the
/// plate)/W, the head above the exit plane z = 0.
///
/// Reference: quasi-steady Torricelli, W dH/dt = −C_d b √(2 g H), so √H falls linearly in time
/// whatever the discharge coefficient C_d (b/W = 0.1; the unsteady term is O(b/W)²).
/// Measured over 0.95 H0 ≥ H ≥ 0.4 H0: rms deviation of √H from its least-squares line, asserted
/// ≤ 0.1 % of √H0 (a constant outflow rate, H linear in t, would leave ≈ 0.5 %), and
/// C_d = −2 W (d√H/dt)/(b √(2g)) within [0.55, 1.05] (0.611 for a sharp slot with a free vena
/// contracta, up to 1 for a loss-free nozzle; p = 0 on the slot face lets no contraction form
/// below it). Also: no clamping of φ beyond 1e-6.
///
/// Measured: rms 0.004 % of √H0 (958 samples), d√H/dt = −0.1544 m^½/s, C_d = 0.697, no
/// clamping; 1047 steps in 8.3 s.
#[test]
fn draining_tank_level_follows_torricelli() {
    let t0 = std::time::Instant::now();
    let (nx, nz, h) = (40usize, 64usize, 0.0125);
    let (w, d0, slot) = (nx as f64 * h, 0.6, 4usize);
    let mut b = Boundaries::all(Side::NoSlip);
    b.y_min = Side::Periodic;
    b.y_max = Side::Periodic;
    b.z_min = Side::Outflow;
    b.z_max = Side::Outflow;
    let mut spec = FluidSpec::new([nx, 1, nz], h, b, 2.5);
    let s0 = (nx - slot) / 2;
    spec.solids = vec![
        BoxRegion { min: [0.0, 0.0, 0.0], max: [s0 as f64 * h, h, h] },
        BoxRegion { min: [(s0 + slot) as f64 * h, 0.0, 0.0], max: [w, h, h] },
    ];
    spec.water_boxes = vec![BoxRegion { min: [0.0, 0.0, h], max: [w, h, d0] }];
    let mut f = CpuFluid::new(&spec).unwrap();
    // level above the exit plane: plate top h + (water above the plate)/W; slot b = 4h
    let tank = metrics::DrainTank::of(&f).unwrap();
    assert!((tank.plate_top - h).abs() < 1e-12 && (tank.slot - slot as f64 * h).abs() < 1e-12 && tank.width == w);
    let level = |f: &CpuFluid| tank.level(f);
    let h0 = level(&f);
    let (mut ts, mut rs) = (Vec::new(), Vec::new());
    let mut clamp: f64 = 0.0;
    while f.t < spec.time.end - 1e-12 {
        let s = f.step().unwrap();
        clamp = clamp.max(s.vof_clamp);
        let hl = level(&f);
        if hl <= 0.95 * h0 && hl >= 0.4 * h0 {
            ts.push(f.t);
            rs.push(hl.sqrt());
        }
        if hl < 0.4 * h0 {
            break;
        }
    }
    let fit = metrics::line_fit(&ts, &rs);
    let (k, rms) = (fit.slope, fit.rms);
    let cd = tank.discharge_coefficient(k, 9.81);
    println!(
        "draining tank {nx}x{nz}: {} steps to t = {:.3} s in {:.2} s, H0 {h0:.4} m -> {:.4} m, {} samples, max clamp {clamp:.1e}",
        f.step,
        f.t,
        t0.elapsed().as_secs_f64(),
        level(&f),
        ts.len()
    );
    println!("  d sqrt(H)/dt {k:.5} m^0.5/s, rms deviation from the line {:.3} % of sqrt(H0), C_d {cd:.3}", rms / h0.sqrt() * 100.0);
    assert!(ts.len() > 20 && level(&f) < 0.4 * h0, "did not drain to 0.4 H0");
    assert!(rms / h0.sqrt() < 1e-3, "sqrt(H) not linear in t: rms {rms}");
    assert!((0.55..=1.05).contains(&cd), "C_d {cd}");
    assert!(clamp < 1e-6, "clamp {clamp}");
}
