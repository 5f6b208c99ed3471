//! The implicit viscous step (`solver.viscous = "implicit"`, src/fluid/viscous.rs) against
//! closed forms: the discrete amplification of a shear wave, the continuous decay rate, the
//! Couette profile under a moving lid, and the explicit step it replaces.

use cdema::fluid::case::{Boundaries, FluidSpec, ViscousScheme};
use cdema::fluid::grid::Side;
use cdema::fluid::CpuFluid;

mod common;

const AMP: f64 = 1e-3;

/// The explicit step's viscous bound 0.9 h²/(2dν) (d = 2 active axes here).
fn explicit_limit(h: f64, nu: f64) -> f64 {
    0.9 * h * h / (4.0 * nu)
}

/// u_x = A sin(k z), A = 1 mm/s (Courant < 0.5 at the largest Δt; the problem is linear), on
/// a periodic n × 1 × n grid of [0, 1]², ν = 0.01, stepped with a fixed Δt.
/// Returns (amplitude / A after `steps` steps, z-eigenvalue λ_h = (4/h²) sin²(kh/2), k).
fn shear_wave(n: usize, dt: f64, steps: usize, scheme: ViscousScheme) -> (f64, f64, f64) {
    let h = 1.0 / n as f64;
    let nu = 0.01;
    let mut spec = FluidSpec::new([n, 1, n], h, Boundaries::all(Side::Periodic), 1e9);
    common::fluid::single_phase(&mut spec, 1.0, nu);
    spec.solver.viscous = scheme;
    spec.time.dt = Some(dt);
    let k = 2.0 * std::f64::consts::PI;
    let mut f = CpuFluid::new(&spec).unwrap();
    f.set_velocity(|c, x| if c == 0 { AMP * (k * x[2]).sin() } else { 0.0 });
    for _ in 0..steps {
        f.step().unwrap();
    }
    // amplitude: projection of u_x on sin(kz) over the cells of one column (x-uniform field)
    let (mut num, mut den) = (0.0, 0.0);
    for kk in 0..n {
        let z = (kk as f64 + 0.5) * h;
        let u = f.cell_velocity(0, 0, kk)[0];
        num += u * (k * z).sin();
        den += (k * z).sin().powi(2);
    }
    let lam = 4.0 / (h * h) * (0.5 * k * h).sin().powi(2);
    (num / den / AMP, nu * lam, k)
}

/// One implicit RK2 step of pure diffusion at z = Δt ν λ_h: stage 1 backward Euler over Δt,
/// stage 2 (½uⁿ + ½u⁽¹⁾) backward Euler over Δt/2 (src/fluid/viscous.rs).
fn amplification(z: f64) -> f64 {
    0.5 * (1.0 + 1.0 / (1.0 + z)) / (1.0 + 0.5 * z)
}

/// The shear wave decays by exactly the scheme's discrete amplification per step (a single
/// Fourier mode: advection is 0, the projection has nothing to do), at 20× the explicit limit;
/// the bound 1e-8 is the CG tolerance 1e-10 accumulated over 40 steps with margin.
#[test]
fn shear_wave_follows_the_discrete_amplification_at_20x_the_explicit_step() {
    let n = 32;
    let dt = 20.0 * explicit_limit(1.0 / n as f64, 0.01);
    let steps = 40;
    let (a, nl, _) = shear_wave(n, dt, steps, ViscousScheme::Implicit);
    let expect = amplification(dt * nl).powi(steps as i32);
    let err = (a - expect).abs() / expect;
    println!("shear wave 32², Δt = {dt:.3e} s (20× explicit), amplitude {a:.10} vs discrete {expect:.10}: {err:.2e}");
    assert!(err < 1e-8, "relative error {err:e}");
}

/// Against the continuous decay exp(−ν k² t) to t = 1 s: the error falls at first order in Δt
/// (backward Euler per stage) until the O(h²) space error; at the explicit limit the implicit
/// and explicit steps agree to the first-order time error.
#[test]
fn shear_wave_decay_converges_to_the_continuous_rate_at_first_order() {
    let n = 64;
    let h = 1.0 / n as f64;
    let lim = explicit_limit(h, 0.01);
    let t_end = 1.0;
    let mut errs = Vec::new();
    for mult in [32.0, 16.0, 8.0] {
        let steps = (t_end / (mult * lim)).round() as usize;
        let dt = t_end / steps as f64;
        let (a, nl, k) = shear_wave(n, dt, steps, ViscousScheme::Implicit);
        let exact = (-0.01 * k * k * t_end).exp();
        let space_exact = (-nl * t_end).exp();
        let err = (a - space_exact).abs() / space_exact;
        println!(
            "Δt = {dt:.3e} ({mult}× explicit, {steps} steps): amplitude {a:.6}, continuous {exact:.6}, \
             exact in time {space_exact:.6}, time error {err:.3e}"
        );
        errs.push(err);
    }
    for w in errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        println!("order {order:.2}");
        // first order: halving Δt halves the error (0.8–1.2 allows the O(Δt²) remainder)
        assert!((0.8..1.2).contains(&order), "order {order}, errors {errs:?}");
    }
    let steps = (t_end / lim).ceil() as usize;
    let dt = t_end / steps as f64;
    let (ai, _, _) = shear_wave(n, dt, steps, ViscousScheme::Implicit);
    let (ae, nl, _) = shear_wave(n, dt, steps, ViscousScheme::Explicit);
    let diff = (ai - ae).abs() / ae;
    // both are first order from the exact exp(−νλt) in opposite directions: |ΔA|/A ≤ z·νλt
    let bound = dt * nl * nl * t_end;
    println!("at the explicit limit: implicit {ai:.8}, explicit {ae:.8}, relative {diff:.3e} (bound {bound:.3e})");
    assert!(diff < bound, "implicit and explicit differ by {diff:e}");
}

/// Couette flow: no-slip floor, a lid moving at U = 1 cm/s (Courant 0.14), periodic x: from
/// rest the implicit step at 50× the explicit limit reaches the linear profile u = U z / L
/// (exact on the grid: the ghost rule 2U − u and the 3-point Laplacian are exact for a linear
/// profile) to 1e-8 U (the CG tolerance 1e-10 with margin).
#[test]
fn couette_under_a_moving_lid_reaches_the_linear_profile() {
    let n = 16;
    let h = 1.0 / n as f64;
    let nu = 0.05;
    let mut b = Boundaries::all(Side::Periodic);
    b.z_min = Side::NoSlip;
    b.z_max = Side::Moving { velocity: [0.01, 0.0, 0.0] };
    let mut spec = FluidSpec::new([n, 1, n], h, b, 1e9);
    common::fluid::single_phase(&mut spec, 1.0, nu);
    spec.solver.viscous = ViscousScheme::Implicit;
    let dt = 50.0 * explicit_limit(h, nu);
    spec.time.dt = Some(dt);
    let mut f = CpuFluid::new(&spec).unwrap();
    // slowest mode: rate νπ²/L² = 0.49/s, the step's amplification G(0.43) = 0.70: 120 s
    // (137 steps) leave G^137 ≈ 1e-21 of it
    let steps = (120.0 / dt).ceil() as usize;
    let mut worst_cg = 0;
    for _ in 0..steps {
        let s = f.step().unwrap();
        assert!(s.viscous.iter().all(|v| v.converged), "{s:?}");
        worst_cg = worst_cg.max(s.viscous[0].iterations.max(s.viscous[1].iterations));
    }
    let mut err: f64 = 0.0;
    for kk in 0..n {
        let z = (kk as f64 + 0.5) * h;
        err = err.max((f.cell_velocity(3, 0, kk)[0] / 0.01 - z).abs());
    }
    println!("Couette 16², Δt = {dt:.3e} s (50× explicit), {steps} steps: max |u/U − z/L| {err:.2e}, CG ≤ {worst_cg} iterations");
    assert!(err < 1e-8, "profile error {err:e}");
}

/// The step chooses Δt without the viscous limit with the implicit scheme (and with it
/// otherwise), and threads do not change the bits.
#[test]
fn implicit_dt_has_no_viscous_limit_and_threads_keep_the_bits() {
    let n = 24;
    let h = 1.0 / n as f64;
    let mut spec = FluidSpec::new([n, 1, n], h, Boundaries::all(Side::Periodic), 1e9);
    common::fluid::single_phase(&mut spec, 1.0, 0.5);
    spec.initial_velocity = [0.1, 0.0, 0.0];
    let lim = explicit_limit(h, 0.5);
    assert!((spec.adaptive_dt([0.1, 0.0, 0.0]) - lim).abs() < 1e-15 * lim);
    spec.solver.viscous = ViscousScheme::Implicit;
    let cfl = spec.time.cfl * h / 0.1;
    assert!((spec.adaptive_dt([0.1, 0.0, 0.0]) - cfl).abs() < 1e-15 * cfl, "Δt {}", spec.adaptive_dt([0.1, 0.0, 0.0]));
    let run = |threads: usize| {
        let mut f = CpuFluid::new(&spec).unwrap();
        f.set_threads(threads);
        let k = 2.0 * std::f64::consts::PI;
        f.set_velocity(|c, x| if c == 0 { 0.1 + (k * x[2]).sin() * (k * x[0]).cos() } else { 0.0 });
        for _ in 0..5 {
            f.step().unwrap();
        }
        f.u.iter().flat_map(|c| c.data.iter().map(|x| x.to_bits())).collect::<Vec<u64>>()
    };
    assert_eq!(run(1), run(2));
}

/// A 3-D closed no-slip box with a Gaussian blob of w (the walls' ghost rules in every
/// direction, the projection at work): to the same time, the implicit and explicit steps
/// differ by the first-order time error, which falls ~10× when Δt does (measured 2.07e-2 and
/// 2.23e-3 at 0.5 and 0.05 of the explicit limit, ratio 9.3; bound: ratio > 6).
#[test]
fn closed_box_blob_implicit_converges_to_explicit_at_first_order() {
    let n = 16;
    let h = 1.0 / n as f64;
    let nu = 0.05;
    let run = |scheme, frac: f64, steps: usize| {
        let mut spec = FluidSpec::new([n, n, n], h, Boundaries::all(Side::NoSlip), 1e9);
        common::fluid::single_phase(&mut spec, 1.0, nu);
        spec.solver.viscous = scheme;
        spec.time.dt = Some(frac * 0.9 * h * h / (6.0 * nu));
        let mut f = CpuFluid::new(&spec).unwrap();
        f.set_velocity(|c, x| {
            let r2 = (x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2) + (x[2] - 0.5).powi(2);
            if c == 2 { AMP * (-r2 / 0.02).exp() } else { 0.0 }
        });
        for _ in 0..steps {
            let s = f.step().unwrap();
            assert!(s.viscous.iter().all(|v| v.converged) || scheme == ViscousScheme::Explicit, "{s:?}");
        }
        f.cell_velocity(8, 8, 8)[2]
    };
    let d_big = (run(ViscousScheme::Implicit, 0.5, 10) / run(ViscousScheme::Explicit, 0.5, 10) - 1.0).abs();
    let d_small = (run(ViscousScheme::Implicit, 0.05, 100) / run(ViscousScheme::Explicit, 0.05, 100) - 1.0).abs();
    println!("3-D blob, centre w implicit/explicit − 1: {d_big:.3e} at 0.5× the explicit limit, {d_small:.3e} at 0.05×");
    assert!(d_big / d_small > 6.0, "{d_big:e} → {d_small:e}");
}

/// The GPU fluid step has no implicit viscous solve: a case asking for it on the GPU is refused
/// naming the file, the field and the fix (checked without a device).
#[test]
fn implicit_viscosity_on_the_gpu_is_refused_with_the_field_and_the_fix() {
    let mut spec = FluidSpec::new([8, 1, 8], 0.1, Boundaries::all(Side::Periodic), 1.0);
    let file = std::path::Path::new("cases/x.json");
    assert!(cdema::fluid::gpu::check_supported(&spec, file).is_ok());
    spec.solver.viscous = ViscousScheme::Implicit;
    let e = cdema::fluid::gpu::check_supported(&spec, file).unwrap_err();
    let m = e.to_string();
    assert!(m.contains("cases/x.json") && m.contains("fluid.solver.viscous") && m.contains("--backend cpu"), "{m}");
    assert_eq!(e.exit_code(), 2);
}
