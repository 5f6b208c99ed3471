//! The coupled water–DEM step on the CPU reference path (docs/COUPLING.md): external loads on
//! the DEM, solid fractions, and the physical set-ups of issue 9 §3 on small grids.

mod common;

use cdema::backend::{Backend, ExternalForces};
use cdema::dem::cpu::CpuBackend;
use cdema::dem::types::ForceTorque;
use cdema::scene::{Material, Scene};
use common::scenes::glass_law;

/// A free sphere (no gravity, no contacts) under a constant external force F and torque T
/// from rest: after n steps v = F t / m and ω = T t / I exactly in exact arithmetic (the KDK
/// kicks are the closed form for a constant load), and the booked work equals the kinetic
/// energy ½ m v² + ½ I ω² of the state. Tolerances: velocities 2.4e-4 relative, the
/// worst-case f32 rounding of 4000 half-kicks (4000 × 2⁻²⁴ × 1) — measured 1.5e-5; work against
/// the state's kinetic energy 1e-5 (the booking is exact per step for a constant load, so only
/// the rounding of v² and of the compensated sum remains).
#[test]
fn constant_external_force_gives_closed_form_velocity_and_booked_work() {
    let mut sc = Scene::empty("ext", [0.0; 3], [1.0; 3]);
    let m = sc.add_material(
        Material { name: "glass".into(), density: 2500.0, youngs_modulus: 0.0, poisson: 0.0 },
        glass_law(),
    );
    sc.add_sphere([0.5; 3], 0.01, m, [0.0; 3], [0.0; 3]);
    sc.time.dt = 1e-4;
    sc.neighbor.skin = 1e-3;
    let mass = sc.bodies[0].mass;
    let inertia = sc.bodies[0].inertia[0];
    let mut b = CpuBackend::new(&sc, 1).unwrap();
    let (f, t) = ([0.3f32, -0.2, 0.1], [2e-6f32, 0.0, -1e-6]);
    b.set_external(&[ForceTorque { force: [f[0], f[1], f[2], 0.0], torque: [t[0], t[1], t[2], 0.0] }]).unwrap();
    let n = 2000u64;
    b.advance(n).unwrap();
    let s = b.snapshot().unwrap();
    let time = n as f64 * sc.time.dt;
    let bd = &s.bodies[0];
    let mut ke = 0.0;
    for c in 0..3 {
        let v = f[c] as f64 * time / mass;
        let w = t[c] as f64 * time / inertia;
        assert!((bd.vel[c] as f64 - v).abs() <= 2.4e-4 * v.abs().max(1e-9), "v[{c}] {} vs {v}", bd.vel[c]);
        assert!((bd.omega[c] as f64 - w).abs() <= 2.4e-4 * w.abs().max(1e-9), "ω[{c}] {} vs {w}", bd.omega[c]);
        let (vs, ws) = (bd.vel[c] as f64, bd.omega[c] as f64);
        ke += 0.5 * mass * vs * vs + 0.5 * inertia * ws * ws;
    }
    let work = b.external_work().unwrap()[0];
    assert!((work - ke).abs() <= 1e-5 * ke, "work {work:e} vs ½mv² + ½Iω² {ke:e}");
    // The wrong number of loads is refused.
    assert!(b.set_external(&[]).is_err());
}

use cdema::coupling::rigid::{self, RigidMotion};
use cdema::coupling::case::PartialFaces;
use cdema::coupling::CpuCoupled;
use std::path::PathBuf;

fn case_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("cases").join(name)
}

fn load(name: &str) -> Scene {
    cdema::case::load(&case_path(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A coupled case with its partial faces updated by `mode` (`coupling.partial_faces`).
fn load_in(name: &str, mode: PartialFaces) -> Scene {
    let mut sc = load(name);
    sc.coupling.as_mut().unwrap_or_else(|| panic!("{name} is not a coupled case")).partial_faces = mode;
    sc
}

/// Each physical check runs with both partial-face updates (docs/COUPLING.md, "Partial faces"):
/// `$blend` the default blend, `$part` the fluid part (`"fluid_part"`).
macro_rules! both_modes {
    ($check:ident, $blend:ident, $part:ident) => {
        #[test]
        fn $blend() {
            $check(PartialFaces::Blend)
        }
        #[test]
        fn $part() {
            $check(PartialFaces::FluidPart)
        }
    };
}

/// Body 0's centre and velocity.
fn body0(c: &mut CpuCoupled) -> ([f64; 3], [f64; 3]) {
    let s = c.snapshot().unwrap();
    (s.bodies[0].position(), [0, 1, 2].map(|k| s.bodies[0].vel[k] as f64))
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// Archimedes (cases/validation/coupled_archimedes.json): a sphere held at rest (the DEM is
/// not stepped: `impose` writes U = 0 every step) in a closed box of water, d/h = 8. The
/// coupled step measures the load of a FREE body over the step, F_h = ρ_w g V − m_a a, with
/// a = (ρ_w − ρ_s) V g / (ρ_s V + m_a) the acceleration it would take (m_a = C_m ρ_w V,
/// C_m = ½ for a sphere in unbounded potential flow: the flow's response over one step from
/// rest is inviscid). At ρ_s/ρ_w = 1.02 that reaction is 0.66 % of ρ_w g V; the reference is
/// ρ_w g V (1 + C_m (ρ_s − ρ_w)/(ρ_s + C_m ρ_w)) and the tolerance the issue's 1 % (the
/// confinement of the box, 4 d wide, raises C_m by a few per cent of itself: < 0.05 % here).
fn archimedes_held_sphere_feels_rho_w_g_v_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_archimedes.json", mode);
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let rho_w = c.fluid.spec.water.density;
    let r = sc.spheres[0].radius;
    let v = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let rho_s = sc.bodies[0].mass / v;
    let g = 9.81;
    let cm = 0.5;
    let expect = rho_w * g * v * (1.0 + cm * (rho_s - rho_w) / (rho_s + cm * rho_w));
    let snap = c.snapshot().unwrap();
    let mut fz = Vec::new();
    for _ in 0..3 {
        let (dt, _, speed) = c.time_step(&snap);
        c.fraction(&snap);
        let held: Vec<RigidMotion> = snap.bodies.iter().map(RigidMotion::of).collect();
        c.fluid_step(&held, dt, speed).unwrap();
        let m = c.reduce(&held);
        let f = rigid::hydro_force(&snap.bodies, &m, dt, sc.gravity);
        fz.push(f[0].force[2] as f64);
        eprintln!(
            "held sphere: F_z = {:.6e} N, reference {expect:.6e} N (ρ_w g V = {:.6e} N), error {:+.3e}",
            fz.last().unwrap(),
            rho_w * g * v,
            fz.last().unwrap() / expect - 1.0
        );
    }
    for f in fz {
        assert!((f / expect - 1.0).abs() < 0.01, "F_z {f:e} vs {expect:e}");
    }
}
both_modes!(
    archimedes_held_sphere_feels_rho_w_g_v_in,
    archimedes_held_sphere_feels_rho_w_g_v,
    archimedes_held_sphere_feels_rho_w_g_v_fluid_part
);

/// A neutrally buoyant sphere (ρ_s = ρ_w) in still water under a free surface
/// (cases/validation/coupled_neutral.json), 1 s at the automatic steps: it moves less than
/// 0.01 d (the issue's bound; in exact arithmetic it does not move at all, so what it measures
/// is the spurious flow the coupling and the free surface make).
fn neutrally_buoyant_sphere_stays_within_a_hundredth_of_its_diameter_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_neutral.json", mode);
    let d = 2.0 * sc.spheres[0].radius;
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let (x0, _) = body0(&mut c);
    let v0 = c.water_volume();
    c.run_to(1.0).unwrap();
    let (x1, _) = body0(&mut c);
    let drift = dist(x0, x1);
    let dv = (c.water_volume() - v0).abs() / v0;
    eprintln!(
        "neutral sphere: drift {:.3e} d after {} steps to t = {:.3} s; water volume change {dv:.2e}",
        drift / d,
        c.steps(),
        c.time()
    );
    assert!(drift < 0.01 * d, "drift {drift:e} m ≥ 0.01 d");
    // THINC is conservative for a solenoidal field (the coupled step projects the imposed
    // field before the VOF): measured 4.8e-13; bound 1e-9 (the PCG tolerance 1e-6 on ∇·u
    // times the few steps' interface cells).
    assert!(dv < 1e-9, "water volume change {dv:e}");
}
both_modes!(
    neutrally_buoyant_sphere_stays_within_a_hundredth_of_its_diameter_in,
    neutrally_buoyant_sphere_stays_within_a_hundredth_of_its_diameter,
    neutrally_buoyant_sphere_stays_within_a_hundredth_of_its_diameter_fluid_part
);

/// A sphere of 2500 kg/m³ resting on the floor under water (cases/validation/coupled_resting.json),
/// 0.5 s: it stays put (less than 0.01 d; it starts touching the floor, so the contact springs
/// settle it by δ = (m g_eff / k)^(2/3) ≈ 1e-5 d).
fn sphere_resting_on_the_floor_under_water_stays_put_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_resting.json", mode);
    let d = 2.0 * sc.spheres[0].radius;
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let (x0, _) = body0(&mut c);
    c.run_to(0.5).unwrap();
    let (x1, v1) = body0(&mut c);
    eprintln!(
        "resting sphere: moved {:.3e} d, |v| = {:.3e} m/s after {} steps",
        dist(x0, x1) / d,
        dist(v1, [0.0; 3]),
        c.steps()
    );
    assert!(dist(x0, x1) < 0.01 * d);
}
both_modes!(
    sphere_resting_on_the_floor_under_water_stays_put_in,
    sphere_resting_on_the_floor_under_water_stays_put,
    sphere_resting_on_the_floor_under_water_stays_put_fluid_part
);

/// Momentum in a closed periodic box without gravity (cases/validation/coupled_periodic.json,
/// ρ_s = 2ρ_w, d/h = 4): the one-fluid field momentum Σ ρ_f u h³ (the body included as its
/// field) after each step, over 1000 steps, against the issue's 1e-6 of M|U₀|. The coupled step
/// keeps it by construction (docs/COUPLING.md, momentum): the projection (Σ_f (p_R − p_L)
/// telescopes on a periodic grid), the viscous flux form, the predictor's advective term
/// weighted by the fluid's share of the face density (ρ_fl = ρ_w here: the water step's
/// conservative form), and `exchange`, which imposes at the new fractions the rigid motion
/// holding the field's momentum less what the change of the fractions made, plus the DEM's
/// contact change only (its free kicks replayed in f32: 0 here). What is left is the f64
/// rounding and the divergence the PCG leaves (the predictor's u ∇·u term): measured 3.85e-10
/// (before: 1.36e-2).
fn periodic_box_momentum_over_1000_steps_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_periodic.json", mode);
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    // After a step u holds u*: the fluid step keeps the momentum the step's impose left.
    c.step().unwrap();
    let p0 = rigid::field_momentum(&c.fluid);
    let m = sc.bodies[0].mass;
    let scale = m * dist(sc.bodies[0].velocity, [0.0; 3]);
    let mut worst: f64 = 0.0;
    for n in 1..1000 {
        c.step().unwrap();
        let pf = rigid::field_momentum(&c.fluid);
        let err = dist(pf, p0) / scale;
        worst = worst.max(err);
        if n % 250 == 249 {
            let (_, v) = body0(&mut c);
            eprintln!(
                "periodic: step {} field momentum {pf:?} (after step 1 {p0:?}), body v {v:?}, rel. change {err:.3e}",
                n + 1
            );
        }
    }
    eprintln!("periodic: worst relative momentum change over 1000 steps {worst:.3e} (scale M|U0| = {scale:.3e})");
    assert!(worst < 1e-6, "momentum change {worst:e}");
}
both_modes!(
    periodic_box_momentum_over_1000_steps_in,
    periodic_box_momentum_over_1000_steps,
    periodic_box_momentum_over_1000_steps_fluid_part
);

/// The one-fluid momentum with a real air (cases/validation/coupled_stream.json: a periodic
/// box full of water at 1.5 m/s, no gravity, air 1.2 kg/m³; a 2650 kg/m³ sphere released at
/// 0.5 m/s), over 0.15 s: nothing outside the box acts, so Σ ρ_f u h³ is kept up to what the
/// φ hole's mismatch with α_p leaves. Measured relative to the field's momentum after step 1
/// (3.62e-2 kg m/s; the sphere gains 5.6e-4 kg m/s meanwhile): 1.6e-5 with the refill of the
/// hole and the advective share with the bodies counted as water; 4.9e-3 before both, 6.7e-3
/// with the refill alone (docs/COUPLING.md, "The refill of the bodies' φ hole"). Bound 1e-4.
fn real_air_stream_keeps_the_one_fluid_momentum_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_stream.json", mode);
    assert!(sc.fluid.as_ref().unwrap().free_surface(), "the case's air is a real air");
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    c.step().unwrap();
    let p0 = rigid::field_momentum(&c.fluid);
    let mut worst: f64 = 0.0;
    while c.time() < 0.15 - 1e-9 {
        c.step().unwrap();
        worst = worst.max(dist(rigid::field_momentum(&c.fluid), p0) / dist(p0, [0.0; 3]));
    }
    eprintln!("stream, real air ({mode:?}): field momentum {p0:?} after step 1, worst relative change {worst:.2e} over {} steps", c.steps());
    assert!(worst < 1e-4, "the one-fluid momentum changed by {worst:e} of itself");
}
both_modes!(
    real_air_stream_keeps_the_one_fluid_momentum_in,
    real_air_stream_keeps_the_one_fluid_momentum,
    real_air_stream_keeps_the_one_fluid_momentum_fluid_part
);

/// A gravel sphere carried by a stream (cases/validation/coupled_stream.json: periodic box of
/// water at 1.5 m/s, no walls, no gravity, air of its real density; sphere d/h = 4, 2650 kg/m³,
/// released at 0.5 m/s). The only force on it is the water's, and while it is slower than the
/// stream that force points downstream: its speed rises towards the common velocity of the
/// box's momentum, U_f = (M_w U_w + m U_0)/(M_w + m), and never passes it. Measured after the
/// fix of the relabelled cells' fill (docs/COUPLING.md): monotone to 3.5e-4 m/s per step,
/// 1.315 m/s at 0.15 s (0.91 U_f); with the refill of the bodies' φ hole and the advective
/// share counting the bodies as water, 1.3354 m/s (0.92 U_f; the case with air = water gives
/// the same to 4 digits) and no fall (fluid part: 1.3438, falls ≤ 2.7e-4 m/s); before it the sphere fell from 0.94 to 0.88 m/s in 20 ms
/// in the 1.5 m/s stream (a step's fall up to 8.4e-3 m/s), the flaw that drove gravel to twice
/// the water's speed on a channel floor. Bounds: a fall of at most 2e-3 m/s per step (wake
/// unsteadiness and the cut cells' relabelling; a quarter of the flawed step's), never above
/// U_f, and past 0.8 U_f at the end (the drag acts: a sphere without load stays at 0.5 m/s).
fn sphere_in_a_stream_speeds_up_towards_it_and_never_outruns_it_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_stream.json", mode);
    let f = sc.fluid.as_ref().unwrap();
    let box_v: f64 = (0..3).map(|a| f.cells[a] as f64 * f.cell_size).product();
    let m = sc.bodies[0].mass;
    let m_w = f.water.density * (box_v - sc.bodies[0].volume);
    let (u_w, u_0) = (f.initial_velocity[0], sc.bodies[0].velocity[0]);
    let u_f = (m_w * u_w + m * u_0) / (m_w + m);
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let (mut last, mut worst_fall, mut top) = (u_0, 0.0f64, u_0);
    while c.time() < f.time.end - 1e-9 {
        c.step().unwrap();
        let (_, v) = body0(&mut c);
        worst_fall = worst_fall.max(last - v[0]);
        top = top.max(v[0]);
        last = v[0];
    }
    eprintln!(
        "stream: U_f = {u_f:.4} m/s, sphere {last:.4} m/s at t = {:.3} s ({} steps), top {top:.4}, largest fall in a step {worst_fall:.2e} m/s",
        c.time(),
        c.steps()
    );
    assert!(worst_fall < 2e-3, "the sphere slowed by {worst_fall:e} m/s in one step while slower than the stream");
    assert!(top <= u_f, "the sphere outran the stream: {top} > U_f = {u_f}");
    assert!(last > 0.8 * u_f, "the sphere reached only {last} m/s of U_f = {u_f}");
}
both_modes!(
    sphere_in_a_stream_speeds_up_towards_it_and_never_outruns_it_in,
    sphere_in_a_stream_speeds_up_towards_it_and_never_outruns_it,
    sphere_in_a_stream_speeds_up_towards_it_and_never_outruns_it_fluid_part
);

/// A sphere riding a uniform 1 m/s stream out through an outflow side
/// (cases/validation/coupled_outflow.json, `cdema validate --only outflow_crossing`, which runs
/// the GPU too): uniform flow with the body at the stream's speed U is exact, so the sphere
/// must keep U while it enters the last cells and crosses the side, until the outflow removes
/// it. Measured: |u_x/U − 1| ≤ 5.5e-4 (blend) and 8.0e-4 (fluid part), (|u_y| + |u_z|)/U
/// ≤ 1e-5. Before the open sides' boundary faces were booked and the mass beyond the side
/// taken out of the switched momentum (docs/COUPLING.md, "A body crossing an open side"),
/// it left at 1.216 U. Bounds: the benchmark's.
fn sphere_riding_a_stream_out_through_an_outflow_side_keeps_its_speed_in(mode: PartialFaces) {
    use cdema::validate::coupled::{outflow_crossing, CROSSING_BOUND, CROSSING_TRANSVERSE_BOUND};
    let sc = load_in("validation/coupled_outflow.json", mode);
    let c = outflow_crossing(&sc, None, 0).unwrap();
    eprintln!("crossing ({mode:?}): {c:?}");
    assert!(c.removed, "the outflow did not remove the sphere (last at x = {} m)", c.last_x);
    assert!(c.departure <= CROSSING_BOUND, "the sphere's speed left the stream's by {:e} of it", c.departure);
    assert!(c.transverse <= CROSSING_TRANSVERSE_BOUND, "the sphere drifted sideways at {:e} of U", c.transverse);
}
both_modes!(
    sphere_riding_a_stream_out_through_an_outflow_side_keeps_its_speed_in,
    sphere_riding_a_stream_out_through_an_outflow_side_keeps_its_speed,
    sphere_riding_a_stream_out_through_an_outflow_side_keeps_its_speed_fluid_part
);

/// Reduced ten Cate et al. (2002) E1 (cases/validation/settling_sphere_reduced.json: d/h = 4,
/// 1 s): the largest settling speed against the measured u_∞ = 0.038 m/s of the table
/// (src/reference.rs). Measured −5.7 % at t = 1 s (−5.5 % before the momentum-keeping
/// exchange, and then −4.8 % at 1.5 s, where the speed has levelled off); the coarse grid under-resolves the Re ≈ 1.5 boundary layer (the full case,
/// d/h = 16, is the 3 % validation run outside CI). Bound 8 %: the measured error and a margin
/// for f64 rounding differences across machines, far below what a broken coupling gives
/// (no coupling: free fall, 9.81 m/s² × 1 s; no force scaling: u ≈ 0). With the fluid part
/// (`"fluid_part"`): measured +8.3 % at the automatic step (5.48 ms; +8.2 % before the
/// free-surface test left single-phase cases). Its step converges in Δt
/// from above (`fluid_part_settling_speed_converges_as_the_step_falls`), towards about +4 % at
/// this d/h (u(1 s) with Δt down to 0.17 ms, docs/COUPLING.md): the blend's −5.7 % was its too-strong per-step drag cancelling the coarse grid's
/// error. Bound 11 %: the measured error and the same margin as the blend's.
///
/// Released at rest, the sphere speeds up monotonically until the floor's approach slows it.
/// Up to t = 0.95 s (it is then still 5 d above the floor) no step may lower its speed by more
/// than 1e-3 u_∞. Measured: at most 1.4e-5 m/s (3.6e-4 u_∞) in either mode. It fails the fluid
/// part before `FluidSpec::free_surface` (this case's air is its water): the φ hole left where
/// the sphere was released was taken for a free surface, and every cell plane the sphere crossed
/// from t = 0.38 s on cost it up to 8.7e-4 m/s in a step (docs/COUPLING.md, "The φ hole a body
/// leaves behind").
fn ten_cate_e1_reduced_terminal_velocity_in(mode: PartialFaces) {
    let sc = load_in("validation/settling_sphere_reduced.json", mode);
    let u_inf = cdema::reference::ten_cate().into_iter().find(|r| r.case == "E1").unwrap().u_inf;
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let mut u_max: f64 = 0.0;
    let mut hist = Vec::new();
    while c.time() < 1.0 - 1e-9 {
        c.step().unwrap();
        let (_, v) = body0(&mut c);
        u_max = u_max.max(-v[2]);
        hist.push((c.time(), -v[2]));
    }
    let err = u_max / u_inf - 1.0;
    let worst_fall = hist
        .windows(2)
        .filter(|w| w[1].0 <= 0.95)
        .map(|w| w[0].1 - w[1].1)
        .fold(0.0f64, f64::max);
    for (t, u) in hist.iter().step_by(20) {
        eprintln!("ten Cate E1 reduced: t = {t:.3} s, u = {u:.5} m/s");
    }
    eprintln!(
        "ten Cate E1 reduced: u_max = {u_max:.5} m/s vs u_inf = {u_inf} m/s: error {err:+.3e} ({} steps), largest fall in a step to 0.95 s {worst_fall:.2e} m/s",
        c.steps()
    );
    assert!(worst_fall < 1e-3 * u_inf, "the sphere slowed by {worst_fall:e} m/s in one step while speeding up");
    let bound = if mode == PartialFaces::FluidPart { 0.11 } else { 0.08 };
    assert!(err.abs() < bound, "terminal velocity error {err:e}");
}
both_modes!(
    ten_cate_e1_reduced_terminal_velocity_in,
    ten_cate_e1_reduced_terminal_velocity,
    ten_cate_e1_reduced_terminal_velocity_fluid_part
);

/// Reduced ten Cate et al. (2002) E3: the reduced E1 (d/h = 4) with E3's fluid from the table
/// (962 kg/m³, 0.113 Pa s: the same sphere at Re ≈ 11.6, u_∞ = 0.091 m/s), to t = 1.3 s. Its
/// sphere speeds up for longer than E1's (u = 0.080 m/s at 0.5 s, 0.085 at 1 s with the blend)
/// and peaks 2 d above the floor. Measured u_max: −6.05 % (blend, at t = 1.17 s) and +7.70 %
/// (fluid part, 1.06 s), close to E1's −5.7 and +8.3 % at this d/h: the coarse grid's error
/// does not grow with Re over 1.5 to 11.6. Finer grids (`cargo bench --bench settling` with
/// `CDEMA_SETTLING_RUN=E3`, docs/COUPLING.md): −1.1 / −3.1 % (blend) at d/h = 6 / 8, and
/// +3.2 / +0.8 / −0.04 / −1.0 % (fluid part) at d/h = 6 / 8 / 12 / 16. Bounds 8 % and 10 %: the
/// measured errors and a margin for rounding
/// differences across machines; no coupling or no force scaling misses them by far.
fn ten_cate_e3_reduced_terminal_velocity_in(mode: PartialFaces) {
    let mut sc = load_in("validation/settling_sphere_reduced.json", mode);
    let e3 = cdema::reference::ten_cate().into_iter().find(|r| r.case == "E3").unwrap();
    let fl = sc.fluid.as_mut().unwrap();
    for phase in [&mut fl.water, &mut fl.air] {
        (phase.density, phase.viscosity) = (e3.rho_f, e3.mu_f);
    }
    fl.time.end = 1.3;
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let (mut u_max, mut t_max) = (0.0f64, 0.0);
    while c.time() < 1.3 - 1e-9 {
        c.step().unwrap();
        let u = -body0(&mut c).1[2];
        if u > u_max {
            (u_max, t_max) = (u, c.time());
        }
    }
    let err = u_max / e3.u_inf - 1.0;
    eprintln!(
        "ten Cate E3 reduced ({mode:?}): u_max = {u_max:.5} m/s at t = {t_max:.3} s vs u_inf = {} m/s: error {err:+.3e} ({} steps)",
        e3.u_inf,
        c.steps()
    );
    let bound = if mode == PartialFaces::FluidPart { 0.10 } else { 0.08 };
    assert!(err.abs() < bound, "terminal velocity error {err:e}");
}
both_modes!(
    ten_cate_e3_reduced_terminal_velocity_in,
    ten_cate_e3_reduced_terminal_velocity,
    ten_cate_e3_reduced_terminal_velocity_fluid_part
);

/// The reduced E1 with a real air (1.2 kg/m³, 1.8e-5 Pa s) in a box still full of water
/// settles as the single-phase case does: with no air in the box, the air's properties cannot
/// matter. Here the VOF moves the sphere's φ hole (single-phase cases do not advect φ), and
/// without the refill of the hole (src/coupling/refill.rs) its lag behind the body left an air
/// shell in the cut cells that made the body light: measured u(0.7 s) 0.01926 (blend) and
/// 0.01911 m/s (fluid part), against 0.03513 and 0.04054 single-phase (docs/COUPLING.md, "The
/// refill of the bodies' φ hole"). With the refill after `fraction` and after the VOF, and the
/// advective term's share counting the bodies' volume as water: the speeds at t = 0.1, 0.2, …,
/// 0.7 s (the sphere is then still 6 d above the floor) are within 0.17 % (blend) and 0.19 %
/// (fluid part) of the single-phase ones (the refill alone: 0.18 % and 0.26 %). Bound 1 %.
fn real_air_in_a_box_full_of_water_changes_no_settling_speed_in(mode: PartialFaces) {
    let one = load_in("validation/settling_sphere_reduced.json", mode);
    let mut air = one.clone();
    let fl = air.fluid.as_mut().unwrap();
    (fl.air.density, fl.air.viscosity) = (1.2, 1.8e-5);
    assert!(!one.fluid.as_ref().unwrap().free_surface() && fl.free_surface());
    let history = |sc: &Scene| {
        let mut c = CpuCoupled::new(sc, 0).unwrap();
        let mut h = vec![(0.0, 0.0)];
        while c.time() < 0.7 + 1e-9 {
            c.step().unwrap();
            h.push((c.time(), -body0(&mut c).1[2]));
        }
        h
    };
    let at = |h: &[(f64, f64)], t: f64| {
        let k = h.partition_point(|p| p.0 < t).max(1);
        let ((t0, u0), (t1, u1)) = (h[k - 1], h[k]);
        u0 + (u1 - u0) * (t - t0) / (t1 - t0)
    };
    let (h1, ha) = (history(&one), history(&air));
    let mut worst: f64 = 0.0;
    for t in (1..=7).map(|k| 0.1 * k as f64) {
        let (u1, ua) = (at(&h1, t), at(&ha, t));
        eprintln!("real air vs one phase ({mode:?}): t = {t:.1} s, u = {ua:.5} vs {u1:.5} m/s ({:+.2e})", ua / u1 - 1.0);
        worst = worst.max((ua / u1 - 1.0).abs());
    }
    assert!(worst < 0.01, "a real air in a box full of water changed the settling speed by {worst:e}");
}
both_modes!(
    real_air_in_a_box_full_of_water_changes_no_settling_speed_in,
    real_air_in_a_box_full_of_water_changes_no_settling_speed,
    real_air_in_a_box_full_of_water_changes_no_settling_speed_fluid_part
);

/// The refill of the bodies' φ hole alone (src/coupling/refill.rs), on the light sphere of
/// coupled_light_sphere.json moved across its free surface (d/h = 8) with a hole lagging the
/// body by (0.3, −0.2, −0.45) h under water (`common::scenes::lagged_phi`): the water volume is
/// kept to rounding, no cell outside the body's reach changes, no cell within reach of real air
/// gains water (the air above the surface stays air), the water moved is min(hidden, air) of
/// the hole before, and a second refill finds nothing left to move.
#[test]
fn refill_keeps_the_water_and_fills_the_hole_under_water_only() {
    use cdema::coupling::fraction::NO_OWNER;
    use cdema::coupling::refill;
    let sc = common::scenes::sphere_across_the_surface();
    let mut c = CpuCoupled::new(&sc, 1).unwrap();
    let (g, frac) = (c.fluid.grid.clone(), c.fraction_cells().clone());
    let h3 = g.h.powi(3);
    let before = common::scenes::lagged_phi(&mut c, [0.3 * g.h, -0.2 * g.h, -0.45 * g.h], 0.06);
    c.fluid.set_phi_cells(&before);
    let st = c.refill();
    let after = c.fluid.phi.interior();
    let reach = refill::reach(&g, &frac.owner, 1);
    let shut = refill::shut(&g, &reach, &before);
    let (mut hidden, mut air, mut shut_air, mut shut_gains, mut outside_changes) = (0.0, 0.0, 0.0, 0, 0);
    for ci in 0..g.cells() {
        let free = 1.0 - frac.alpha[ci];
        if reach[ci] == NO_OWNER {
            outside_changes += usize::from(after[ci] != before[ci]);
            continue;
        }
        hidden += (before[ci] - free).max(0.0);
        if shut[ci] {
            shut_air += (free - before[ci]).max(0.0);
            shut_gains += usize::from(after[ci] > before[ci]);
        } else {
            air += (free - before[ci]).max(0.0);
        }
    }
    let sum = |p: &[f64]| p.iter().sum::<f64>();
    let kept = (sum(&after) - sum(&before)).abs() / sum(&before);
    let again = c.refill();
    eprintln!(
        "refill: hidden {hidden:.4}, open air {air:.4}, shut air {shut_air:.4} cells; moved {:.4} cells; water kept to {kept:.1e}; a second refill moved {:.1e} cells",
        st.moved / h3,
        again.moved / h3
    );
    assert!(hidden > 0.5 && air > 0.5, "the lagged hole should hide water and leave air: {hidden}, {air}");
    assert!(shut_air > 1.0, "the sphere should reach the air above the surface: {shut_air}");
    assert!(kept < 1e-12, "water volume changed by {kept:e}");
    assert_eq!(outside_changes, 0, "cells outside the body's reach changed");
    assert_eq!(shut_gains, 0, "cells next to real air gained water");
    assert!((st.moved / h3 - hidden.min(air)).abs() < 1e-9, "moved {} cells, not min(hidden, air)", st.moved / h3);
    assert!(again.moved < 1e-9 * h3, "a second refill moved {} cells", again.moved / h3);
    assert!(after.iter().all(|&p| (0.0..=1.0).contains(&p)), "φ left [0, 1]");
}

/// Doubling the DEM sub-steps (DEM Δt halved, the fluid Δt the same) changes the settling
/// velocity of the reduced E1 at t = 0.3 s by under 0.5 % (the issue's bound). Measured 1.5e-3
/// (DEM steps 33450 → 66900). For a held load without contacts KDK is exact in exact
/// arithmetic, so the difference is the f32 DEM state fed back through the coupling; it was not
/// isolated further (docs/COUPLING.md).
fn doubling_dem_substeps_changes_settling_velocity_by_under_half_a_percent_in(mode: PartialFaces) {
    let mut sc = load_in("validation/settling_sphere_reduced.json", mode);
    let end = 0.3;
    sc.fluid.as_mut().unwrap().time.end = end;
    let run = |sc: &Scene| {
        let mut c = CpuCoupled::new(sc, 0).unwrap();
        c.run_to(end).unwrap();
        let (_, v) = body0(&mut c);
        (v[2], c.snapshot().unwrap().step, c.time())
    };
    let (v1, n1, t1) = run(&sc);
    sc.time.dt *= 0.5;
    let (v2, n2, t2) = run(&sc);
    let rel = (v2 / v1 - 1.0).abs();
    eprintln!("DEM steps {n1} → {n2}: v_z {v1:.6e} → {v2:.6e} m/s (t {t1:.6} / {t2:.6} s), change {rel:.3e}");
    // The fluid Δt is a whole number of DEM steps, so the count doubles within one step per
    // fluid step.
    assert!(n2 as f64 > 1.8 * n1 as f64, "DEM steps did not double: {n1} → {n2}");
    assert!(rel < 5e-3, "settling velocity changed by {rel:e}");
}
both_modes!(
    doubling_dem_substeps_changes_settling_velocity_by_under_half_a_percent_in,
    doubling_dem_substeps_changes_settling_velocity_by_under_half_a_percent,
    doubling_dem_substeps_changes_settling_velocity_by_under_half_a_percent_fluid_part
);

/// With the fluid part (`"fluid_part"`) the coupled step converges as Δt falls: the reduced E1
/// to t = 0.3 s with the fluid step capped at 2.74 and 1.37 ms (`fluid.time.max_dt`; the
/// automatic step is 5.48 ms). Measured 0.03581 and 0.03538 m/s (−1.2 %; `cdema run` of the
/// case at 5.48, 2.74 and 1.37 ms: 0.03645, 0.03580, 0.03538 m/s, −1.8 % then −1.2 %). The
/// blend's per-step exchange of the partial faces loses a constant 7 % per halving instead
/// (0.03091, 0.02871, 0.02675 m/s, docs/COUPLING.md). Bound 2 %: above the measured change,
/// below a third of the blend's.
#[test]
fn fluid_part_settling_speed_converges_as_the_step_falls() {
    let mut sc = load_in("validation/settling_sphere_reduced.json", PartialFaces::FluidPart);
    let end = 0.3;
    sc.fluid.as_mut().unwrap().time.end = end;
    let speed = |max_dt: f64| {
        let mut s = sc.clone();
        s.fluid.as_mut().unwrap().time.max_dt = Some(max_dt);
        let mut c = CpuCoupled::new(&s, 0).unwrap();
        c.run_to(end).unwrap();
        (-body0(&mut c).1[2], c.steps())
    };
    let ((u1, n1), (u2, n2)) = (speed(2.74e-3), speed(1.37e-3));
    let rel = u2 / u1 - 1.0;
    eprintln!("fluid part: u(0.3 s) = {u1:.5} m/s ({n1} steps), {u2:.5} m/s ({n2} steps): change {rel:+.3e}");
    assert!(n2 as f64 > 1.8 * n1 as f64, "the step did not halve: {n1} → {n2} steps");
    assert!(rel.abs() < 0.02, "settling speed changed by {rel:e} when Δt halved");
}

/// A light sphere (ρ_p/ρ_w = 0.3) released under water rises through the free surface
/// (cases/validation/coupled_light_sphere.json), at the automatic steps: the run is stable,
/// the sphere reaches the surface, and the water volume Σ φ h³ is kept to 1e-9 relative
/// (measured 1.6e-11: THINC on the projected field; the residual is the PCG tolerance on ∇·u
/// and the clamp of φ into [0, 1]).
fn light_sphere_rises_through_the_surface_keeping_the_water_volume_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_light_sphere.json", mode);
    let r = sc.spheres[0].radius;
    let surface = sc.fluid.as_ref().unwrap().water_boxes[0].max[2];
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let v0 = c.water_volume();
    let (x0, _) = body0(&mut c);
    let e0 = cdema::dem::energy::totals(&sc, &c.snapshot().unwrap());
    let mut top: f64 = x0[2];
    while c.time() < sc.fluid.as_ref().unwrap().time.end - 1e-9 {
        c.step().unwrap();
        top = top.max(body0(&mut c).0[2]);
    }
    // DEM energy balance with the hydrodynamic work booked (docs/COUPLING.md step 6):
    // E_mech + dissipated − W_hydro stays E_mech(0). Measured 2.2e-5 of |W|; bound 1e-4: the work is booked
    // from f32 half-step velocities per DEM step (tens of thousands of steps).
    let e1 = cdema::dem::energy::totals(&sc, &c.snapshot().unwrap());
    let w = c.hydro_work().unwrap()[0];
    let imbalance = e1.mechanical() + e1.dissipated - w - e0.mechanical();
    eprintln!(
        "light sphere: hydro work {w:.6e} J, energy imbalance {imbalance:.3e} J ({:.2e} of the work)",
        imbalance / w.abs()
    );
    assert!(w.abs() > 0.0 && imbalance.abs() < 1e-4 * w.abs(), "imbalance {imbalance:e} J for work {w:e} J");
    let dv = (c.water_volume() - v0).abs() / v0;
    eprintln!("light sphere: start z {:.4} m, highest {:.4} m (surface {surface} m − r = {:.4}), water volume change {dv:.2e}, {} steps", x0[2], top, surface - r, c.steps());
    assert!(top > surface - r, "the sphere did not reach the surface (highest centre {top} m)");
    assert!(dv < 1e-9, "water volume change {dv:e}");
}
both_modes!(
    light_sphere_rises_through_the_surface_keeping_the_water_volume_in,
    light_sphere_rises_through_the_surface_keeping_the_water_volume,
    light_sphere_rises_through_the_surface_keeping_the_water_volume_fluid_part
);

/// Same case, same backend: the same bits (two runs of 10 steps of the neutral case).
fn coupled_reruns_give_identical_bits_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_light_sphere.json", mode);
    let run = || {
        let mut c = CpuCoupled::new(&sc, 0).unwrap();
        for _ in 0..10 {
            c.step().unwrap();
        }
        let s = c.snapshot().unwrap();
        let u: Vec<u64> = c.fluid.u.iter().flat_map(|f| f.data.iter().map(|x| x.to_bits())).collect();
        let phi: Vec<u64> = c.fluid.phi.data.iter().map(|x| x.to_bits()).collect();
        (bytemuck::cast_slice::<_, u8>(&s.bodies).to_vec(), u, phi)
    };
    assert!(run() == run(), "two runs differ");
}
both_modes!(
    coupled_reruns_give_identical_bits_in,
    coupled_reruns_give_identical_bits,
    coupled_reruns_give_identical_bits_fluid_part
);

/// Bad input, each an error naming the file, the field and the fix (CLI exit 2): a body
/// outside the water grid; cells coarser than the smallest sphere (and the opt-out).
#[test]
fn bad_coupled_cases_name_the_field_and_the_fix() {
    let text = std::fs::read_to_string(case_path("validation/coupled_resting.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let p = std::path::Path::new("bad.json");
    // a body outside the water grid
    let mut out = v.clone();
    out["fluid"]["cells"] = serde_json::json!([16, 16, 6]);
    let e = cdema::case::parse_str(&out.to_string(), p).unwrap_err();
    let msg = e.to_string();
    assert_eq!(e.exit_code(), 2);
    assert!(msg.contains("bad.json") && msg.contains("fluid.cells") && msg.contains("outside the water grid"), "{msg}");
    // cells coarser than the sphere
    v["fluid"]["cell_size"] = serde_json::json!(0.025);
    v["fluid"]["cells"] = serde_json::json!([2, 2, 2]);
    let e = cdema::case::parse_str(&v.to_string(), p).unwrap_err();
    let msg = e.to_string();
    assert_eq!(e.exit_code(), 2);
    assert!(msg.contains("fluid.cell_size") && msg.contains("allow_coarse_cells"), "{msg}");
    v["coupling"]["allow_coarse_cells"] = serde_json::json!(true);
    assert!(cdema::case::parse_str(&v.to_string(), p).is_ok());
    // the partial-face update: an unknown one and a negative skin friction
    let mut w = v.clone();
    w["coupling"]["partial_faces"] = serde_json::json!("cut_cell");
    let msg = cdema::case::parse_str(&w.to_string(), p).unwrap_err().to_string();
    assert!(msg.contains("coupling") && msg.contains("blend") && msg.contains("fluid_part"), "{msg}");
    w["coupling"]["partial_faces"] = serde_json::json!("fluid_part");
    w["coupling"]["skin_friction"] = serde_json::json!(-1.0);
    let e = cdema::case::parse_str(&w.to_string(), p).unwrap_err();
    let msg = e.to_string();
    assert_eq!(e.exit_code(), 2);
    assert!(msg.contains("coupling.skin_friction") && msg.contains("k ≥ 0"), "{msg}");
    w["coupling"]["skin_friction"] = serde_json::json!(2.0);
    assert!(cdema::case::parse_str(&w.to_string(), p).is_ok());
    // unknown coupling field
    v["coupling"]["subsample"] = serde_json::json!(2);
    let msg = cdema::case::parse_str(&v.to_string(), p).unwrap_err().to_string();
    assert!(msg.contains("coupling"), "{msg}");
}

/// The CLI: `cdema check` and a short `cdema run` of a coupled case succeed (run writes
/// coupled_series.csv), and a body outside the water grid is exit 2 naming the field.
#[test]
fn cli_runs_a_coupled_case_and_refuses_a_bad_one() {
    let exe = env!("CARGO_BIN_EXE_cdema");
    let case = case_path("validation/coupled_resting.json");
    let out = std::env::temp_dir().join(format!("cdema_coupled_cli_{}", std::process::id()));
    let ok = std::process::Command::new(exe).arg("check").arg(&case).output().unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    assert!(String::from_utf8_lossy(&ok.stdout).contains("coupling: on"));
    let run = std::process::Command::new(exe)
        .args(["run", "--backend", "cpu", "--until", "0.02", "--out"])
        .arg(&out)
        .arg(&case)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let csv = std::fs::read_to_string(out.join("coupled_series.csv")).unwrap();
    // The driver's coupled_series.csv (sim::coupled): a row at t = 0 and per coupled step.
    assert!(csv.lines().count() >= 3 && csv.starts_with("t_s,step,dt_s,n_sub,water_volume_m3,") && csv.contains(",b0_x_m,"), "{csv}");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&case).unwrap()).unwrap();
    v["fluid"]["cells"] = serde_json::json!([16, 16, 6]);
    let bad = out.join("bad.json");
    std::fs::write(&bad, v.to_string()).unwrap();
    let r = std::process::Command::new(exe).arg("run").arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.json") && err.contains("fluid.cells"), "{err}");
    let _ = std::fs::remove_dir_all(&out);
}

/// A sphere thrown at 5 m/s at a wall under water (cases/validation/coupled_impact.json; the
/// issue's hard case names a clump, this is its one-sphere form), at the automatic steps: the
/// run is stable, the sphere does not go through the wall (centre overlap below 0.1 r: the
/// Hertz contact at the impact speed the case's dt is set for, 5 m/s, gives ≈ 0.03 r) and it
/// rebounds (vx < 0 after the contact).
fn sphere_hitting_a_wall_at_5_m_s_under_water_is_stable_and_rebounds_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_impact.json", mode);
    let r = sc.spheres[0].radius;
    let wall = sc.domain_max[0];
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let (mut x_max, mut v_min): (f64, f64) = (0.0, 0.0);
    while c.time() < sc.fluid.as_ref().unwrap().time.end - 1e-9 {
        c.step().unwrap();
        let (x, v) = body0(&mut c);
        x_max = x_max.max(x[0]);
        v_min = v_min.min(v[0]);
    }
    eprintln!(
        "impact: deepest centre {:.3e} r into the wall's reach, slowest vx {v_min:.3e} m/s, {} steps",
        (x_max - (wall - r)) / r,
        c.steps()
    );
    assert!(x_max < wall - 0.9 * r, "the sphere went {x_max} m into the wall at {wall} m");
    assert!(v_min < 0.0, "no rebound");
}
both_modes!(
    sphere_hitting_a_wall_at_5_m_s_under_water_is_stable_and_rebounds_in,
    sphere_hitting_a_wall_at_5_m_s_under_water_is_stable_and_rebounds,
    sphere_hitting_a_wall_at_5_m_s_under_water_is_stable_and_rebounds_fluid_part
);

/// The deepest overlap of a member sphere into a plane wall (the floor among them) and of two
/// spheres of different bodies, each relative to the (smaller) sphere radius.
fn overlaps(sc: &Scene, snap: &cdema::backend::Snapshot) -> (f64, f64) {
    use cdema::scene::WallShape;
    let live: Vec<_> =
        snap.spheres.iter().filter(|s| s.ids[2] != 0).map(|s| (s.position(), s.pos_r[3] as f64, s.ids[0])).collect();
    let (mut wall, mut pair) = (0.0f64, 0.0f64);
    for (i, &(x, r, b)) in live.iter().enumerate() {
        for w in &sc.walls {
            if let WallShape::Plane { point, normal } = w.shape {
                let d: f64 = (0..3).map(|k| (x[k] - point[k]) * normal[k]).sum();
                wall = wall.max((r - d) / r);
            }
        }
        for &(y, s, c) in &live[i + 1..] {
            if c != b {
                pair = pair.max((r + s - dist(x, y)) / r.min(s));
            }
        }
    }
    (wall, pair)
}

/// A clump (template `two`: two spheres r = 8.4 mm at centre distance r, volume-equivalent
/// d = 20 mm, 2500 kg/m³, random orientation) thrown at 5 m/s at the x_max wall of a box of
/// water under air (cases/validation/coupled_clump_impact.json), the issue's hard case, 30 ms at
/// the automatic steps. Asserted: a finite state every step; the deepest member overlap into
/// any wall below 0.1 r (undamped Hertz with the whole clump's mass on one member,
/// δ_max = (15 m v²/(16 E* √r))^(2/5), E* = E/(2(1 − ν²)): 0.14 r at 5 m/s, 0.054 r at the
/// 1.51 m/s it arrives at after the water's drag and the impulsive start's added mass; measured
/// 0.037 r with the damping); an impact and a rebound (vx > 0.5 m/s before the contact and
/// vx < 0 after it; measured −0.16 m/s, the clump also spins up to 79 rad/s: it meets the wall
/// with one member first); the water volume Σ φ h³ kept to 1e-9 (THINC on the projected field,
/// as for the light sphere; measured 7.3e-12).
fn clump_hitting_a_wall_at_5_m_s_under_water_is_stable_and_rebounds_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_clump_impact.json", mode);
    assert!(sc.bodies.len() == 1 && sc.bodies[0].sphere_count == 2, "the case is one two-sphere clump");
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let v0 = c.water_volume();
    let (mut wall_max, mut v_min, mut v_arrive, mut w_max): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
    while c.time() < sc.fluid.as_ref().unwrap().time.end - 1e-9 {
        c.step().unwrap();
        let s = c.snapshot().unwrap();
        let (wall, _) = overlaps(&sc, &s);
        let b = &s.bodies[0];
        assert!(b.vel.iter().chain(&b.omega).all(|x| x.is_finite()), "non-finite body state at step {}", c.steps());
        if wall <= 0.0 && v_min >= 0.0 {
            v_arrive = b.vel[0] as f64;
        }
        wall_max = wall_max.max(wall);
        v_min = v_min.min(b.vel[0] as f64);
        w_max = w_max.max((0..3).map(|k| (b.omega[k] as f64).powi(2)).sum::<f64>().sqrt());
    }
    let dv = (c.water_volume() - v0).abs() / v0;
    eprintln!(
        "clump impact: arrives at vx {v_arrive:.3} m/s, deepest member overlap {wall_max:.3e} r, slowest vx {v_min:.3e} m/s, \
         largest |ω| {w_max:.3e} rad/s, water volume change {dv:.2e}, {} steps",
        c.steps()
    );
    assert!(wall_max < 0.1, "member overlap {wall_max} r");
    assert!(v_arrive > 0.5 && v_min < 0.0, "no impact and rebound (arrived at {v_arrive} m/s, slowest vx {v_min} m/s)");
    assert!(dv < 1e-9, "water volume change {dv:e}");
}
both_modes!(
    clump_hitting_a_wall_at_5_m_s_under_water_is_stable_and_rebounds_in,
    clump_hitting_a_wall_at_5_m_s_under_water_is_stable_and_rebounds,
    clump_hitting_a_wall_at_5_m_s_under_water_is_stable_and_rebounds_fluid_part
);

/// 200 clumps (templates two, three, four, d = 10 mm, 2650 kg/m³) packed on the floor under
/// water moving at 3 m/s (cases/validation/coupled_bed_flow.json: x periodic for the water,
/// air above, member d/h ≥ 1.8), 40 coupled steps (16 ms) at the automatic steps; the top
/// clumps are swept along (measured: up to 2.03 m/s). Asserted every step, each bound with its
/// reason:
/// * no blow-up: finite bodies, and the water's largest face speed at most 1.25 × the largest
///   after the first step (no energy enters but the bed's fall, g t ≈ 0.2 m/s over the run;
///   measured 3.49 m/s after the first step, at most 3.60);
/// * no body faster than the fastest water after step 1 plus g t (the drag cannot drive a body
///   past the water; measured 2.03 m/s against 3.65);
/// * no sphere through the floor and every overlap (sphere–wall, spheres of different bodies)
///   below 0.25 r: the linear spring at the case's impact speed 3 m/s gives δ_max = v √(m*/k_n)
///   = 0.16 r between the smallest clumps and 0.22 r against a wall (measured 8.3e-3 r at the
///   walls, 8.5e-3 r between bodies: the bed is hit by water, not thrown);
/// * the water volume Σ φ h³ kept to 1e-9 (THINC on the projected field; measured 8.1e-12).
fn bed_of_200_clumps_under_a_3_m_s_flow_is_stable_in(mode: PartialFaces) {
    let sc = load_in("validation/coupled_bed_flow.json", mode);
    assert_eq!(sc.bodies.len(), 200);
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let v0 = c.water_volume();
    let t0 = std::time::Instant::now();
    let (mut wall_max, mut pair_max, mut vb_max, mut uf_max, mut uf1) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for _ in 0..40 {
        c.step().unwrap();
        let s = c.snapshot().unwrap();
        assert!(s.bodies.iter().all(|b| b.vel.iter().chain(&b.omega).all(|x| x.is_finite())), "non-finite body");
        let (wall, pair) = overlaps(&sc, &s);
        wall_max = wall_max.max(wall);
        pair_max = pair_max.max(pair);
        for b in &s.bodies {
            vb_max = vb_max.max((0..3).map(|k| (b.vel[k] as f64).powi(2)).sum::<f64>().sqrt());
        }
        let uf = c.fluid.max_speed().into_iter().fold(0.0, f64::max);
        if c.steps() == 1 {
            uf1 = uf;
        }
        uf_max = uf_max.max(uf);
    }
    let dv = (c.water_volume() - v0).abs() / v0;
    let g_t = 9.81 * c.time();
    eprintln!(
        "bed of 200 clumps: {} steps to t = {:.4e} s ({:.1} s wall): largest water speed {uf_max:.3} m/s (after step 1 \
         {uf1:.3}), largest body speed {vb_max:.3} m/s, overlap wall {wall_max:.2e} r, pair {pair_max:.2e} r, water \
         volume change {dv:.2e}",
        c.steps(),
        c.time(),
        t0.elapsed().as_secs_f64()
    );
    assert!(uf_max <= 1.25 * uf1, "water speed grew to {uf_max} m/s from {uf1} m/s");
    assert!(vb_max <= uf1 + g_t, "a body at {vb_max} m/s, faster than the water {uf1} m/s + g t");
    assert!(wall_max < 0.25 && pair_max < 0.25, "overlap wall {wall_max} r, pair {pair_max} r");
    assert!(dv < 1e-9, "water volume change {dv:e}");
}
both_modes!(
    bed_of_200_clumps_under_a_3_m_s_flow_is_stable_in,
    bed_of_200_clumps_under_a_3_m_s_flow_is_stable,
    bed_of_200_clumps_under_a_3_m_s_flow_is_stable_fluid_part
);

/// The held array's steady drag at d/h = 4 with the fluid part converges as Δt falls
/// (`fluid.time.max_dt` 8e-5, 4e-5 and 2e-5 s; the automatic step is about 1.5e-4 s). The
/// fluid part's steady state balances the face force against R u_f/(1 + R Δt/A): its
/// backward-Euler skin friction saturates at large R Δt, so a smaller step gives more drag,
/// with ever smaller gains (docs/COUPLING.md, "The array's drag against Δt"). Measured:
/// K = 1.1805, 1.2470, 1.2922 (−22.9, −18.5, −15.6 % against Hasimoto's 1.5304), differences
/// 0.066 and 0.045, ratio 0.68. Bounds: K rises with each halving, the second gain is under
/// 0.8 of the first (a step that does not converge, like the blend's, gains as much or more:
/// −12.3, −3.0, +6.7 %), and K stays under Hasimoto's value (its Δt → 0 limit is about −9 %).
#[test]
fn periodic_array_drag_of_the_fluid_part_converges_as_the_step_falls() {
    use cdema::validate::coupled::held_array_drag;
    let base = load_in("validation/stokes_array.json", PartialFaces::FluidPart);
    let k: Vec<(f64, f64)> = [8e-5, 4e-5, 2e-5]
        .iter()
        .map(|&dt| {
            let mut sc = base.clone();
            sc.fluid.as_mut().unwrap().time.max_dt = Some(dt);
            let d = held_array_drag(&sc, None, 2).unwrap();
            eprintln!("stokes array, fluid part, max_dt = {dt:e} s: K = {:.4} vs Hasimoto {:.4} ({} steps)", d.k, d.k_ref, d.steps);
            (d.k, d.k_ref)
        })
        .collect();
    let (g1, g2) = (k[1].0 - k[0].0, k[2].0 - k[1].0);
    eprintln!("stokes array, fluid part: gains {g1:.4} then {g2:.4} (ratio {:.2})", g2 / g1);
    assert!(g1 > 0.0 && g2 > 0.0, "K did not rise as Δt fell: {k:?}");
    assert!(g2 < 0.8 * g1, "K does not converge in Δt: gains {g1} then {g2}");
    assert!(k.iter().all(|&(kk, kr)| kk < kr), "K above Hasimoto's value: {k:?}");
}

/// Stokes drag of a periodic simple cubic array (cases/validation/stokes_array.json: one
/// sphere d = 4 mm held in a 16 mm periodic box, c = 0.0082, Re = 0.004, the mean flux held;
/// [`cdema::validate::coupled::held_array_drag`]) against Hasimoto's (1959) closed form, at
/// d/h = 4 and 6. The partial faces leave the water slipping through the body's rim, so the
/// drag is low, and the error falls at least at first order in h (measured: blend −22.7 % and
/// −13.1 %, order 1.36; fluid part −29.5 % and −18.1 %, order 1.21). Bounds: the measured errors with a
/// margin ([`cdema::validate::coupled::drag_bound`]) and an order of at least 1
/// ([`cdema::validate::coupled::DRAG_ORDER`]); a broken drive or drag (no sphere: K = 0; the
/// sphere not held: K = 0) fails both.
fn periodic_array_drag_converges_to_hasimoto_in(mode: PartialFaces) {
    use cdema::validate::coupled::{drag_bound, held_array_drag, refined, DRAG_ORDER};
    let base = load_in("validation/stokes_array.json", mode);
    let mut errors = Vec::new();
    for f in [1.0, 1.5] {
        let sc = refined(&base, f).unwrap();
        let d = held_array_drag(&sc, None, 2).unwrap();
        eprintln!(
            "stokes array {mode:?}: d/h = {:.0}, c = {:.4}, Re = {:.1e}, K = {:.4} vs Hasimoto {:.4}: {:+.2} % ({} steps)",
            d.d_over_h,
            d.concentration,
            d.reynolds,
            d.k,
            d.k_ref,
            100.0 * d.error(),
            d.steps
        );
        assert!(d.error().abs() <= drag_bound(mode, d.d_over_h), "d/h = {}: K {} vs {}", d.d_over_h, d.k, d.k_ref);
        errors.push(d.error().abs());
    }
    let order = (errors[0] / errors[1]).ln() / 1.5f64.ln();
    eprintln!("stokes array {mode:?}: order {order:.2}");
    assert!(order >= DRAG_ORDER, "order {order}");
}
both_modes!(
    periodic_array_drag_converges_to_hasimoto_in,
    periodic_array_drag_converges_to_hasimoto,
    periodic_array_drag_converges_to_hasimoto_fluid_part
);

/// The array benchmark refuses a set-up it cannot judge, naming the field: gravity on, a drive
/// along two axes, a side that is not periodic.
#[test]
fn periodic_array_drag_names_a_bad_set_up() {
    use cdema::validate::coupled::held_array_drag;
    let base = load("validation/stokes_array.json");
    let mut g = base.clone();
    g.gravity = [0.0, 0.0, -9.81];
    g.fluid.as_mut().unwrap().gravity = g.gravity;
    let e = held_array_drag(&g, None, 1).unwrap_err().to_string();
    assert!(e.contains("gravity") && e.contains("[0, 0, 0]"), "{e}");
    let mut two = base.clone();
    two.fluid.as_mut().unwrap().initial_velocity = [1e-3, 0.0, 1e-3];
    let e = held_array_drag(&two, None, 1).unwrap_err().to_string();
    assert!(e.contains("fluid.initial_velocity") && e.contains("one axis"), "{e}");
    let mut wall = base;
    wall.fluid.as_mut().unwrap().boundaries.z_min = cdema::fluid::grid::Side::NoSlip;
    let e = held_array_drag(&wall, None, 1).unwrap_err().to_string();
    assert!(e.contains("fluid.boundaries") && e.contains("periodic"), "{e}");
}
