//! The GPU twin of the coupled step (docs/COUPLING.md), kernel by kernel, against closed forms
//! and the CPU reference. Skipped out loud without an adapter (`CDEMA_REQUIRE_GPU=1` fails
//! instead; see `tests/common/gpu.rs`). Scenes are tiny: lavapipe is ~20× slower than native.

mod common;

use cdema::backend::{Backend, ExternalForces};
use cdema::dem::clump::{recentre, Template};
use cdema::dem::cpu::CpuBackend;
use cdema::dem::gpu::GpuBackend;
use cdema::dem::types::*;
use cdema::scene::{Material, Scene};

/// A free sphere (r = 5 mm) and a 3-sphere clump far apart, no gravity, no walls: only the
/// external loads move them.
fn free_bodies() -> Scene {
    let mut sc = Scene::empty("ext", [0.0; 3], [0.2, 0.2, 0.2]);
    let m = sc.add_material(
        Material { name: "gravel".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        common::scenes::glass_law(),
    );
    sc.add_sphere([0.05, 0.05, 0.05], 5e-3, m, [0.0; 3], [0.0; 3]);
    let t = recentre(&Template::new(
        vec![([0.0, 0.0, 0.0], 5e-3), ([6e-3, 0.0, 0.0], 4e-3), ([0.0, 5e-3, 2e-3], 3.5e-3)],
        1e-4,
    ));
    common::scenes::add_clump(&mut sc, &t, [0.14, 0.14, 0.14], unit_quat([0.1, 0.2, 0.3, 0.9]), [0.0; 3], [0.0; 3], m);
    sc.time.dt = 1e-5;
    sc.neighbor.skin = 1e-3;
    sc
}

fn unit_quat(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}

/// Loads per body: a force and a torque of a few times the weight scale, not along an axis.
fn loads() -> Vec<ForceTorque> {
    vec![
        ForceTorque { force: [0.03, -0.02, 0.05, 0.0], torque: [2e-5, 1e-5, -3e-5, 0.0] },
        ForceTorque { force: [-0.04, 0.01, 0.02, 0.0], torque: [-1e-5, 4e-5, 2e-5, 0.0] },
    ]
}

fn gpu_dem(scene: &Scene) -> Option<GpuBackend> {
    let ctx = common::gpu::context()?;
    Some(GpuBackend::new(&ctx, scene).expect("GPU backend"))
}

/// Constant external force and torque from t = 0 on a free sphere and a clump: KDK leapfrog
/// gives v = F t / m and L = T t exactly in exact arithmetic (two half kicks of F dt/2 per
/// step), x − x0 = F t² / (2m); the booked external work equals the kinetic energy gained
/// (Σ F·v_{n+½} Δt = F² t² / 2m translationally; rotation: the free-body splitting keeps
/// ½ ω·L to its own accuracy, so the energy check is looser).
#[test]
fn gpu_external_force_and_torque_closed_form() {
    let sc = free_bodies();
    let Some(mut gpu) = gpu_dem(&sc) else { return };
    let ext = loads();
    gpu.set_external(&ext).unwrap();
    let n = 400u64;
    let x0: Vec<[f64; 3]> = sc.bodies.iter().map(|b| b.position).collect();
    gpu.advance(n).unwrap();
    let snap = gpu.snapshot().unwrap();
    let work = gpu.external_work().unwrap();
    let t = n as f64 * sc.time.dt;
    for (k, (b, e)) in snap.bodies.iter().zip(&ext).enumerate() {
        let m = b.pos_mass[3] as f64;
        let x = b.position();
        let mut ke = 0.0;
        for c in 0..3 {
            let f = e.force[c] as f64;
            // f32 state: 400 additions of F dt / 2m each round by ≤ ½ ulp of v: 400 · 6e-8
            // relative at most, 2.4e-5; bound 1e-4 relative to |F| t / m.
            let v_ref = f * t / m;
            let scale = 0.06 * t / m;
            assert!((b.vel[c] as f64 - v_ref).abs() < 1e-4 * scale, "body {k} v[{c}] {} vs {v_ref}", b.vel[c]);
            // Positions in split f32 (hi + lo two-sum): the same 1e-4 of the displacement scale.
            let dx_ref = f * t * t / (2.0 * m);
            assert!(
                ((x[c] - x0[k][c]) - dx_ref).abs() < 1e-4 * 0.06 * t * t / (2.0 * m),
                "body {k} x[{c}] moved {} vs {dx_ref}",
                x[c] - x0[k][c]
            );
            let l_ref = e.torque[c] as f64 * t;
            assert!(
                (b.ang_mom[c] as f64 - l_ref).abs() < 1e-4 * 5e-5 * t,
                "body {k} L[{c}] {} vs {l_ref}",
                b.ang_mom[c]
            );
            ke += 0.5 * m * (b.vel[c] as f64).powi(2) + 0.5 * b.omega[c] as f64 * b.ang_mom[c] as f64;
        }
        // Work–energy: booked work vs kinetic energy gained from rest. Translation is exact in
        // exact arithmetic; the splitting's energy error for the clump's rotation is O(ω² dt²)
        // (ω dt ≤ 1e-3 here). Bound 1e-3 relative.
        assert!((work[k] - ke).abs() < 1e-3 * ke, "body {k}: external work {} vs kinetic energy {ke}", work[k]);
        println!("body {k}: v = {:?}, L = {:?}, W = {:.6e}, KE = {ke:.6e}", &b.vel[..3], &b.ang_mom[..3], work[k]);
    }
}

/// The same loads on both backends, changed once mid-run (held until the next call): the
/// bodies' state and the booked work agree. Both do the same f32 operations in the same order;
/// the GPU may fuse multiply-adds and rounds sin/cos/sqrt of the clump's rotation its own way.
/// Measured on lavapipe (llvmpipe, LLVM 15.0.6): identical bits (all four differences 0). Bounds 1e-6 relative for velocities and
/// angular momenta and 1e-5 for the work (a few ulps grown over 300 steps, 100× margin), 1e-9 m
/// for positions (the split position carries ~1e-10 m at 0.14 m).
#[test]
fn gpu_external_loads_match_cpu() {
    let sc = free_bodies();
    let Some(mut gpu) = gpu_dem(&sc) else { return };
    let mut cpu = CpuBackend::new(&sc, 1).unwrap();
    let mut ext = loads();
    for (phase, steps) in [(0, 200u64), (1, 100)] {
        if phase == 1 {
            ext.reverse();
            ext[0].torque[2] *= -3.0;
        }
        gpu.set_external(&ext).unwrap();
        cpu.set_external(&ext).unwrap();
        gpu.advance(steps).unwrap();
        cpu.advance(steps).unwrap();
    }
    let (g, c) = (gpu.snapshot().unwrap(), cpu.snapshot().unwrap());
    let (wg, wc) = (gpu.external_work().unwrap(), cpu.external_work().unwrap());
    let rel = |a: f32, b: f32, scale: f32| ((a - b).abs() / scale.max(1e-30)) as f64;
    let (mut dv, mut dl, mut dx, mut dw) = (0f64, 0f64, 0f64, 0f64);
    for (k, (bg, bc)) in g.bodies.iter().zip(&c.bodies).enumerate() {
        let vs = bc.vel[..3].iter().fold(0f32, |m, x| m.max(x.abs()));
        let ls = bc.ang_mom[..3].iter().fold(0f32, |m, x| m.max(x.abs()));
        for i in 0..3 {
            dv = dv.max(rel(bg.vel[i], bc.vel[i], vs));
            dl = dl.max(rel(bg.ang_mom[i], bc.ang_mom[i], ls));
            dx = dx.max((bg.position()[i] - bc.position()[i]).abs());
        }
        dw = dw.max((wg[k] - wc[k]).abs() / wc[k].abs());
    }
    println!("GPU vs CPU after 300 steps: v {dv:.2e}, L {dl:.2e} (relative), x {dx:.2e} m, work {dw:.2e} (relative)");
    assert!(dv < 1e-6 && dl < 1e-6, "velocities {dv:.2e} / angular momenta {dl:.2e} differ");
    assert!(dx < 1e-9, "positions differ by {dx:.2e} m");
    assert!(dw < 1e-5, "external work differs by {dw:.2e}");
}

// ---- fraction -------------------------------------------------------------------------------

use cdema::coupling::fraction::{fraction, Fraction, SolidSphere};
use cdema::coupling::gpu::{CouplingBuffers, CouplingParams, FractionKernel, FractionPass};
use cdema::fluid::grid::{Grid, Side};

fn fluid_grid(n: [usize; 3], h: f64, origin: [f64; 3]) -> Grid {
    Grid { n, h, origin, sides: [[Side::NoSlip; 2]; 3], solid: vec![0.0; n[0] * n[1] * n[2]] }
}

/// The GPU fraction of the DEM state of `gpu` (after its priming pass or its last step) on `grid`.
fn gpu_fraction(ctx: &cdema::gpu::GpuContext, gpu: &GpuBackend, sc: &Scene, grid: &Grid, s: u32) -> Fraction {
    let cb = CouplingBuffers::new(&ctx.device, grid, CouplingParams::new(grid, sc, s), false);
    let k = FractionKernel::new(&ctx.device, &gpu.buffers, &cb).expect("fraction kernel");
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    {
        let mut p = enc.begin_compute_pass(&Default::default());
        k.dispatch(&mut p, FractionPass::Fraction);
    }
    ctx.queue.submit([enc.finish()]);
    let n = grid.cells();
    let rd = |b: &wgpu::Buffer| cdema::gpu::util::read_pod::<u32>(&ctx.device, &ctx.queue, b, n).unwrap();
    let f32s = |v: Vec<u32>| v.into_iter().map(|x| f32::from_bits(x) as f64).collect::<Vec<f64>>();
    Fraction { alpha: f32s(rd(&cb.alpha_p)), owner: rd(&cb.owner), rho_p: f32s(rd(&cb.rho_p)) }
}

/// The CPU reference on the same DEM state: spheres at their split positions summed in f64,
/// body density = mass / union volume (what the GPU reads from `bodies`).
fn cpu_fraction(gpu: &mut GpuBackend, grid: &Grid, s: u32) -> Fraction {
    let snap = gpu.snapshot().unwrap();
    let spheres: Vec<SolidSphere> = snap
        .spheres
        .iter()
        .map(|sp| SolidSphere { centre: sp.position(), radius: sp.pos_r[3] as f64, body: sp.ids[0] })
        .collect();
    let dens: Vec<f64> = snap.bodies.iter().map(|b| (b.pos_mass[3] / b.ang_mom[3]) as f64).collect();
    fraction(grid, &spheres, &dens, s)
}

/// One sphere at a generic offset: the GPU α_p sums to 4/3 π r³ with the CPU's accuracy
/// (second order in δ = h/s, s = 4; the CPU's measured errors are +3.48e-3, +9.87e-4, +2.40e-4
/// at d/h = 4, 8, 16) and equals the CPU per cell to f32 rounding of the sub-point distances.
#[test]
fn gpu_fraction_one_sphere_volume_and_cpu() {
    let Some(ctx) = common::gpu::context() else { return };
    let h = 1.0 / 32.0;
    let mut errs = Vec::new();
    for (dh, bound) in [(4.0, 7e-3), (8.0, 2e-3), (16.0, 5e-4)] {
        let r = 0.5 * dh * h;
        let n = dh as usize + 6;
        let c = [3.0 * h + r + 0.123 * h, 3.0 * h + r + 0.377 * h, 3.0 * h + r + 0.71 * h];
        let mut sc = Scene::empty("frac1", [0.0; 3], [n as f64 * h; 3]);
        let m = sc.add_material(
            Material { name: "g".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
            common::scenes::glass_law(),
        );
        sc.add_sphere(c, r, m, [0.0; 3], [0.0; 3]);
        sc.neighbor.skin = 0.1 * r;
        let grid = fluid_grid([n; 3], h, [0.0; 3]);
        let mut dem = GpuBackend::new(&ctx, &sc).unwrap();
        let g = gpu_fraction(&ctx, &dem, &sc, &grid, 4);
        let cpu = cpu_fraction(&mut dem, &grid, 4);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        let err = (g.volume(h) - exact) / exact;
        let dmax = g.alpha.iter().zip(&cpu.alpha).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        println!(
            "d/h = {dh}: GPU volume error {err:+.3e} (CPU {:+.3e}), max |α_gpu − α_cpu| = {dmax:.2e}",
            (cpu.volume(h) - exact) / exact
        );
        assert!(err.abs() < bound, "d/h = {dh}: volume error {err:e} over {bound:e}");
        // f32 sub-point distances: |Δψ| ≤ ~ulp(x)/δ ≈ 1e-7 · 0.5 m / 2e-3 m per sub-point; bound 1e-5.
        assert!(dmax < 1e-5, "d/h = {dh}: α differs from the CPU by {dmax:e}");
        assert_eq!(g.owner, cpu.owner, "d/h = {dh}: owners differ");
        errs.push(err.abs());
    }
    assert!(errs[2] < errs[0], "no convergence: {errs:?}");
}

/// Several spheres of different bodies plus a clump, touching and overlapping: α_p, owner and
/// ρ_p per cell equal the CPU's (α to f32 rounding; owners exactly except where two bodies'
/// summed values differ by less than that rounding, none here).
#[test]
fn gpu_fraction_spheres_and_clump_match_cpu() {
    let Some(ctx) = common::gpu::context() else { return };
    let h = 2e-3;
    let n = [20, 18, 16];
    let mut sc = Scene::empty("frac", [0.0; 3], [n[0] as f64 * h, n[1] as f64 * h, n[2] as f64 * h]);
    let m = sc.add_material(
        Material { name: "g".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        common::scenes::glass_law(),
    );
    let light = sc.add_material(
        Material { name: "l".into(), density: 1100.0, youngs_modulus: 0.0, poisson: 0.0 },
        common::scenes::glass_law(),
    );
    sc.add_sphere([0.0113, 0.0121, 0.0102], 5e-3, m, [0.0; 3], [0.0; 3]);
    sc.add_sphere([0.0201, 0.0130, 0.0141], 4e-3, light, [0.0; 3], [0.0; 3]);
    sc.add_sphere([0.0305, 0.0072, 0.0083], 3.3e-3, m, [0.0; 3], [0.0; 3]);
    let t = recentre(&Template::new(
        vec![([0.0, 0.0, 0.0], 4e-3), ([5e-3, 0.0, 0.0], 3e-3), ([0.0, 4e-3, 1.5e-3], 2.5e-3)],
        1e-4,
    ));
    common::scenes::add_clump(
        &mut sc,
        &t,
        [0.026, 0.025, 0.021],
        unit_quat([0.3, -0.2, 0.1, 0.9]),
        [0.0; 3],
        [0.0; 3],
        light,
    );
    sc.neighbor.skin = 5e-4;
    let grid = fluid_grid(n, h, [0.0; 3]);
    let mut dem = GpuBackend::new(&ctx, &sc).unwrap();
    for s in [4, 3] {
        let g = gpu_fraction(&ctx, &dem, &sc, &grid, s);
        let c = cpu_fraction(&mut dem, &grid, s);
        let dmax = g.alpha.iter().zip(&c.alpha).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let drho = g.rho_p.iter().zip(&c.rho_p).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let owners_off = g.owner.iter().zip(&c.owner).filter(|(a, b)| a != b).count();
        let bodies: std::collections::BTreeSet<u32> = g.owner.iter().copied().filter(|&o| o != u32::MAX).collect();
        println!(
            "s = {s}: {} cells with particles, owners {bodies:?}, max |Δα| {dmax:.2e}, max |Δρ_p| {drho:.2e}, owners differing {owners_off}",
            g.alpha.iter().filter(|&&a| a > 0.0).count()
        );
        assert_eq!(bodies.len(), 4, "every body owns cells");
        assert!(dmax < 1e-5, "α differs by {dmax:e}");
        assert_eq!(owners_off, 0, "owners differ in {owners_off} cells");
        // ρ_p = mass / volume in f32 on both sides (the same f32 quotient): equal.
        assert!(drho == 0.0, "ρ_p differs by {drho:e}");
    }
}

/// The rescans: 60 small spheres of 60 bodies crowded around a few cells overflow both the
/// candidate registers (32) and the owner registers (8), and a periodic x axis wraps a sphere
/// across the box; the result is still the CPU's (α to f32 rounding, owners exactly).
#[test]
fn gpu_fraction_overflow_and_periodic_match_cpu() {
    let Some(ctx) = common::gpu::context() else { return };
    let h = 2e-3;
    let n = [10, 8, 8];
    let mut sc = Scene::empty("crowd", [0.0; 3], [n[0] as f64 * h, n[1] as f64 * h, n[2] as f64 * h]);
    let m = sc.add_material(
        Material { name: "g".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        common::scenes::glass_law(),
    );
    let mut seed = 7u64;
    for _ in 0..60 {
        let p = [0, 1, 2].map(|_| 0.008 + 0.003 * common::scenes::rng(&mut seed));
        sc.add_sphere(p, 5e-4 + 4e-4 * common::scenes::rng(&mut seed), m, [0.0; 3], [0.0; 3]);
    }
    sc.add_sphere([0.0008, 0.004, 0.006], 2.5e-3, m, [0.0; 3], [0.0; 3]);
    sc.neighbor.skin = 2e-4;
    sc.neighbor.capacity = 64;
    // The crowd overlaps: this scene is never stepped, only its priming contact pass runs.
    sc.blowup.max_overlap_ratio = 1e9;
    let mut grid = fluid_grid(n, h, [0.0; 3]);
    grid.sides[0] = [Side::Periodic; 2];
    let mut dem = GpuBackend::new(&ctx, &sc).unwrap();
    let g = gpu_fraction(&ctx, &dem, &sc, &grid, 4);
    let c = cpu_fraction(&mut dem, &grid, 4);
    // The crowd is dense enough to overflow the GPU's 32 candidate registers: the CPU's bins
    // (bounding boxes, a slight superset of the GPU's sphere–box test) hold up to 53 spheres.
    let snap = dem.snapshot().unwrap();
    let sol: Vec<SolidSphere> = snap
        .spheres
        .iter()
        .map(|sp| SolidSphere { centre: sp.position(), radius: sp.pos_r[3] as f64, body: sp.ids[0] })
        .collect();
    let most = cdema::coupling::fraction::bins(&grid, &sol, h / 4.0).iter().map(|b| b.len()).max().unwrap();
    assert!(most > 32, "no cell overflows the candidate registers (most {most})");
    let dmax = g.alpha.iter().zip(&c.alpha).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let owners_off = g.owner.iter().zip(&c.owner).filter(|(a, b)| a != b).count();
    let wrapped = (0..n[1] * n[2]).filter(|&jk| g.alpha[jk * n[0] + n[0] - 1] > 0.0).count();
    println!("crowd + periodic: most candidates in a cell {most}, max |Δα| {dmax:.2e}, owners differing {owners_off}, wrapped cells at x = L: {wrapped}");
    assert!(wrapped > 0, "the periodic image is not seen");
    assert!(dmax < 1e-5, "α differs by {dmax:e}");
    assert_eq!(owners_off, 0);
}

// ---- rigid projection -----------------------------------------------------------------------

use cdema::coupling::gpu::{BodyCoupling, FluidRefs, RigidKernel, RigidPass};
use cdema::coupling::rigid::{self, RigidMotion};
use cdema::fluid::case::{Boundaries, FluidSpec};
use cdema::fluid::cpu::CpuFluid;

/// Two spheres and a clump, moving and spinning, in a box of 14 × 12 × 10 cells; the first
/// sphere sits at x = `x0` (near 0: across a periodic x boundary).
fn rigid_scene(h: f64, n: [usize; 3], x0: f64) -> Scene {
    let mut sc = Scene::empty("rigid", [0.0; 3], [n[0] as f64 * h, n[1] as f64 * h, n[2] as f64 * h]);
    sc.gravity = [0.0, 0.0, -9.81];
    let m = sc.add_material(
        Material { name: "g".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        common::scenes::glass_law(),
    );
    sc.add_sphere([x0, 0.0093, 0.0102], 3.6e-3, m, [0.12, -0.05, 0.08], [3.0, -1.0, 2.0]);
    sc.add_sphere([0.0182, 0.0071, 0.0064], 2.9e-3, m, [-0.02, 0.1, -0.15], [0.0, 4.0, -1.5]);
    let t = recentre(&Template::new(
        vec![([0.0, 0.0, 0.0], 3e-3), ([4e-3, 0.0, 0.0], 2.4e-3), ([0.0, 3.2e-3, 1.2e-3], 2e-3)],
        1e-4,
    ));
    common::scenes::add_clump(
        &mut sc,
        &t,
        [0.0171, 0.0158, 0.0121],
        unit_quat([0.3, -0.2, 0.1, 0.9]),
        [0.05, 0.07, -0.03],
        [-2.0, 1.0, 5.0],
        m,
    );
    sc.neighbor.skin = 4e-4;
    sc
}

/// A padded f64 field rounded to f32 (so both backends start from the same values), as f32s.
fn to_f32(f: &mut cdema::fluid::grid::Field) -> Vec<f32> {
    f.data
        .iter_mut()
        .map(|x| {
            let y = *x as f32;
            *x = y as f64;
            y
        })
        .collect()
}

struct RigidRun {
    u: [Vec<f32>; 3],
    body_c: Vec<BodyCoupling>,
    ext: Vec<ForceTorque>,
}

/// fraction → prepare → impose → reduce → hydro_force on the GPU from the CPU fluid's `u`, `rho`.
fn gpu_rigid(ctx: &cdema::gpu::GpuContext, dem: &GpuBackend, sc: &Scene, fl: &mut CpuFluid, dt: f64) -> RigidRun {
    let dev = &ctx.device;
    let mk = |label: &str, v: &[f32]| {
        cdema::gpu::util::buffer_init(dev, label, bytemuck::cast_slice(v), cdema::gpu::util::STORAGE)
    };
    let u: Vec<wgpu::Buffer> = (0..3).map(|c| mk("u", &to_f32(&mut fl.u[c]))).collect();
    let rho = mk("rho", &to_f32(&mut fl.rho));
    let mut cb = CouplingBuffers::new(dev, &fl.grid, CouplingParams::new(&fl.grid, sc, 4), false);
    cb.set_dt(&ctx.queue, dt);
    let fk = FractionKernel::new(dev, &dem.buffers, &cb).unwrap();
    let rk = RigidKernel::new(dev, &dem.buffers, &cb, FluidRefs { u: [&u[0], &u[1], &u[2]], rho: &rho, phi: &rho, solid: &rho }).unwrap();
    let mut enc = dev.create_command_encoder(&Default::default());
    {
        let mut p = enc.begin_compute_pass(&Default::default());
        fk.dispatch(&mut p, FractionPass::Fraction);
        for which in [RigidPass::Prepare, RigidPass::Impose, RigidPass::Reduce, RigidPass::HydroForce] {
            rk.dispatch(&mut p, which);
        }
    }
    ctx.queue.submit([enc.finish()]);
    let rd = |b: &wgpu::Buffer, n: usize| cdema::gpu::util::read_pod::<f32>(dev, &ctx.queue, b, n).unwrap();
    let nb = sc.bodies.len();
    RigidRun {
        u: [0, 1, 2].map(|c| rd(&u[c], fl.u[c].data.len())),
        body_c: cdema::gpu::util::read_pod(dev, &ctx.queue, &cb.body_c, nb).unwrap(),
        ext: cdema::gpu::util::read_pod(dev, &ctx.queue, &dem.buffers.body_ext, nb).unwrap(),
    }
}

/// impose, reduce and hydro_force against `coupling::rigid` on the same DEM state and the same
/// (random, f32-rounded) face velocities and densities. The CPU works in f64 from its own f64
/// fraction, the GPU in f32: the bounds are f32 rounding of the sums (~1e-6 relative of each
/// group's scale; a body has a few hundred faces) with a 10× margin, and for the load the
/// 6×6 f32 solve (condition ~ (h/r)² · 10) as well: 1e-4 of M |Ũ| / Δt. Twice: a closed
/// no-slip box, and periodic in x with a sphere across the boundary (images, wrapped faces).
#[test]
fn gpu_rigid_projection_matches_cpu() {
    let Some(ctx) = common::gpu::context() else { return };
    for periodic in [false, true] {
        rigid_projection_case(&ctx, periodic);
    }
}

fn rigid_projection_case(ctx: &cdema::gpu::GpuContext, periodic: bool) {
    println!("periodic x: {periodic}");
    let (h, n) = (2e-3, [14, 12, 10]);
    let sc = rigid_scene(h, n, if periodic { 0.0012 } else { 0.0081 });
    let mut dem = GpuBackend::new(ctx, &sc).unwrap();
    let mut b = Boundaries::all(Side::NoSlip);
    if periodic {
        b.x_min = Side::Periodic;
        b.x_max = Side::Periodic;
    }
    let mut fl = CpuFluid::new(&FluidSpec::new(n, h, b, 1.0)).unwrap();
    let mut seed = 3u64;
    for c in 0..3 {
        for x in fl.u[c].data.iter_mut() {
            *x = 0.3 * (common::scenes::rng(&mut seed) - 0.5);
        }
    }
    for x in fl.rho.data.iter_mut() {
        *x = 800.0 + 2000.0 * common::scenes::rng(&mut seed);
    }
    let dt = 1e-3;
    let fl0 = (fl.u.clone(), fl.rho.clone());
    let g = gpu_rigid(ctx, &dem, &sc, &mut fl, dt);
    // Determinism: the same inputs give the same bits (no atomics, fixed reduction order).
    let (mut fl2, u0) = (CpuFluid::new(&fl.spec).unwrap(), fl0);
    (fl2.u, fl2.rho) = u0;
    let g2 = gpu_rigid(ctx, &dem, &sc, &mut fl2, dt);
    assert!(
        bytemuck::cast_slice::<BodyCoupling, u8>(&g.body_c) == bytemuck::cast_slice::<BodyCoupling, u8>(&g2.body_c)
            && g.u == g2.u
            && bytemuck::cast_slice::<ForceTorque, u8>(&g.ext) == bytemuck::cast_slice::<ForceTorque, u8>(&g2.ext),
        "two GPU runs differ"
    );
    let snap = dem.snapshot().unwrap();
    let frac = cpu_fraction(&mut dem, &fl.grid, 4);
    let motions: Vec<RigidMotion> = snap.bodies.iter().map(RigidMotion::of).collect();
    let faces = rigid::BodyFaces::new(&fl, &frac, 1);
    rigid::impose(&mut fl, &faces, &motions);
    let moments = rigid::reduce(&fl, &faces, &motions);
    let ext = rigid::hydro_force(&snap.bodies, &moments, dt, sc.gravity);
    // impose: every face the fluid step updates (ghosts are the fluid fill's job).
    let mut du = 0f64;
    for c in 0..3 {
        let d = fl.grid.face_dims(c);
        for k in 0..d[2] as isize {
            for j in 0..d[1] as isize {
                for i in 0..d[0] as isize {
                    if !fl.grid.face_updated(c, [i, j, k]) {
                        continue;
                    }
                    let id = fl.u[c].id(i, j, k);
                    du = du.max((g.u[c][id] as f64 - fl.u[c].data[id]).abs());
                }
            }
        }
    }
    // Velocity scale 0.3 m/s: f32 rounding 2e-8, α_p differences (≤ 2e-6) × |V − u| ≤ 1e-6.
    println!("impose: max |u_gpu − u_cpu| = {du:.2e} m/s");
    assert!(du < 1e-5, "impose differs by {du:e} m/s");
    for (b, (gc, mc)) in g.body_c.iter().zip(&moments).enumerate() {
        let gm = gc.moments();
        let mut worst = 0f64;
        // K entries relative to √(K_ii K_jj) (the scale of the entry in a rigid-motion basis).
        for i in 0..6 {
            for j in 0..6 {
                let s = (mc.k[i][i] * mc.k[j][j]).sqrt().max(1e-30);
                worst = worst.max((gm.k[i][j] - mc.k[i][j]).abs() / s);
            }
        }
        // rhs relative to (velocity scale 0.3 m/s) × M (translation) and × √(M J) (rotation).
        let rhs_scale = 0.3 * mc.k[0][0];
        let rot_scale = 0.3 * (mc.k[0][0] * mc.k[3][3]).sqrt();
        let drt = (0..3).map(|i| (gm.rhs[i] - mc.rhs[i]).abs()).fold(0.0, f64::max) / rhs_scale;
        let drr = (3..6).map(|i| (gm.rhs[i] - mc.rhs[i]).abs()).fold(0.0, f64::max) / rot_scale;
        let m = snap.bodies[b].pos_mass[3] as f64;
        let (uu, _) = rigid::rigid_velocity(mc).unwrap();
        let f_scale = m * uu.iter().map(|x| x * x).sum::<f64>().sqrt() / dt;
        let df = (0..3).map(|i| (g.ext[b].force[i] - ext[b].force[i]).abs() as f64).fold(0.0, f64::max) / f_scale;
        let t_scale = ext[b].torque[..3].iter().map(|x| (*x as f64).abs()).fold(0.0, f64::max);
        let dtq = (0..3).map(|i| (g.ext[b].torque[i] - ext[b].torque[i]).abs() as f64).fold(0.0, f64::max) / t_scale;
        println!(
            "body {b}: K {worst:.2e}, rhs {drt:.2e} / {drr:.2e}, F_h {df:.2e}, T_h {dtq:.2e} (relative); F_h gpu {:?} cpu {:?}",
            &g.ext[b].force[..3],
            &ext[b].force[..3]
        );
        assert!(mc.k[0][0] > 0.0, "body {b} has no faces");
        assert!(worst < 1e-5 && drt < 1e-5 && drr < 1e-5, "body {b}: moments differ");
        assert!(df < 1e-4 && dtq < 1e-3, "body {b}: load differs");
    }
}

/// Closed form: a field that already moves rigidly with every body (each face set to the
/// rigid velocity of the body owning its low cell, or its high cell) is a fixed point of
/// impose, and its rigid motion is the body's own: F_h = −M g, T_h = 0 (to f32 rounding of a
/// 6×6 solve: 1e-4 of M |U| / Δt and of I |ω| / Δt).
#[test]
fn gpu_rigid_field_gives_weight_only() {
    let Some(ctx) = common::gpu::context() else { return };
    let (h, n) = (2e-3, [14, 12, 10]);
    let sc = rigid_scene(h, n, 0.0081);
    let mut dem = GpuBackend::new(&ctx, &sc).unwrap();
    let mut fl = CpuFluid::new(&FluidSpec::new(n, h, Boundaries::all(Side::NoSlip), 1.0)).unwrap();
    let snap = dem.snapshot().unwrap();
    let frac = cpu_fraction(&mut dem, &fl.grid, 4);
    let motions: Vec<RigidMotion> = snap.bodies.iter().map(RigidMotion::of).collect();
    let grid = fl.grid.clone();
    for c in 0..3 {
        let d = grid.face_dims(c);
        for k in 0..d[2] as isize {
            for j in 0..d[1] as isize {
                for i in 0..d[0] as isize {
                    let t = [i, j, k];
                    let w = rigid::face_weights(&grid, &frac, c, t);
                    let Some(&(b, _)) = w.iter().find(|e| e.0 != u32::MAX) else { continue };
                    let m = &motions[b as usize];
                    let mut x = grid.center(i, j, k);
                    x[c] -= 0.5 * h;
                    let r = [0, 1, 2].map(|a| x[a] - m.position[a]);
                    let v = [
                        m.velocity[0] + m.omega[1] * r[2] - m.omega[2] * r[1],
                        m.velocity[1] + m.omega[2] * r[0] - m.omega[0] * r[2],
                        m.velocity[2] + m.omega[0] * r[1] - m.omega[1] * r[0],
                    ];
                    let id = fl.u[c].id(i, j, k);
                    fl.u[c].data[id] = v[c];
                }
            }
        }
    }
    for x in fl.rho.data.iter_mut() {
        *x = 1500.0;
    }
    let dt = 1e-3;
    let g = gpu_rigid(&ctx, &dem, &sc, &mut fl, dt);
    for (b, bd) in snap.bodies.iter().enumerate() {
        let m = bd.pos_mass[3] as f64;
        let vs = bd.vel[..3].iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
        let ws = bd.omega[..3].iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
        let imax = bd.inertia[..3].iter().fold(0f32, |a, x| a.max(*x)) as f64;
        let df =
            (0..3).map(|c| (g.ext[b].force[c] as f64 + m * sc.gravity[c]).abs()).fold(0.0, f64::max) / (m * vs / dt);
        let dtq = (0..3).map(|c| (g.ext[b].torque[c] as f64).abs()).fold(0.0, f64::max) / (imax * ws / dt);
        println!("body {b}: |F_h + M g| / (M|U|/Δt) = {df:.2e}, |T_h| / (I|ω|/Δt) = {dtq:.2e}");
        assert!(df < 1e-4 && dtq < 1e-4, "body {b}: a rigid field gives a load beyond the weight");
    }
}

// ---- the chain ------------------------------------------------------------------------------

use cdema::coupling::gpu::GpuCoupling;
use cdema::coupling::CpuCoupled;
use cdema::fluid::cpu::ParticleCells;

/// The coupled step with every coupling pass and the DEM on the GPU (`GpuCoupling` + the GPU
/// DEM holding `body_ext` over its sub-steps) and the fluid step on the CPU reference between
/// them (u, ρ travel through host copies: this isolates the coupling kernels from the f32 fluid
/// step, which `gpu_coupled_*` below add), for a
/// settling sphere (cases/validation/coupled_resting.json lifted off the floor, 16³ cells), 6
/// steps, against `CpuCoupled` on the same case. Differences come from the f32 coupling kernels
/// (α_p ~1e-6, moments ~1e-6, the f32 6×6 solve) and the GPU DEM's f32 ulps; the sphere's
/// velocity (0.16 m/s after 6 steps) must agree to 1e-4 of its size and its position to 1e-7 d.
/// Measured on lavapipe: |Δv| 4.7e-10 of |v|, |Δx| 7.2e-11 d (the f32 kernels' differences are
/// ~1e-7 of F_h, and F_h Δt / M is a fraction of v).
#[test]
fn gpu_coupling_chain_settling_sphere_matches_cpu_coupled() {
    let Some(ctx) = common::gpu::context() else { return };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation/coupled_resting.json");
    let mut sc = cdema::case::load(&path).unwrap();
    let lift = 0.012;
    sc.bodies[0].position[2] += lift;
    let d = 2.0 * sc.spheres[0].radius;
    let mut cpu = CpuCoupled::new(&sc, 1).unwrap();
    // The hybrid: a CpuCoupled for its fluid (and time-step rule), the GPU for the rest.
    let mut host = CpuCoupled::new(&sc, 1).unwrap();
    let mut dem = GpuBackend::new(&ctx, &sc).unwrap();
    let grid = host.fluid.grid.clone();
    let dev = &ctx.device;
    let mk = |label: &str, n: usize| {
        cdema::gpu::util::buffer(dev, label, 4 * n as u64, cdema::gpu::util::STORAGE | wgpu::BufferUsages::COPY_DST)
    };
    let u: Vec<wgpu::Buffer> = (0..3).map(|c| mk("u", host.fluid.u[c].data.len())).collect();
    let rho = mk("rho", host.fluid.rho.data.len());
    let subsamples = sc.coupling.as_ref().unwrap().subsamples;
    let mut gc =
        GpuCoupling::new(dev, &dem.buffers, &grid, &sc, subsamples, FluidRefs { u: [&u[0], &u[1], &u[2]], rho: &rho, phi: &rho, solid: &rho })
            .unwrap();
    let upload = |fl: &CpuFluid| {
        for (buf, f) in u.iter().zip(&fl.u) {
            let v: Vec<f32> = f.data.iter().map(|&x| x as f32).collect();
            ctx.queue.write_buffer(buf, 0, bytemuck::cast_slice(&v));
        }
        let r: Vec<f32> = fl.rho.data.iter().map(|&x| x as f32).collect();
        ctx.queue.write_buffer(&rho, 0, bytemuck::cast_slice(&r));
    };
    let run = |record: &dyn Fn(&mut wgpu::ComputePass<'_>)| {
        let mut enc = dev.create_command_encoder(&Default::default());
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            record(&mut p);
        }
        ctx.queue.submit([enc.finish()]);
    };
    let rd = |b: &wgpu::Buffer, n: usize| cdema::gpu::util::read_pod::<f32>(dev, &ctx.queue, b, n).unwrap();
    for step in 0..6 {
        let snap = dem.snapshot().unwrap();
        let (dt, n_sub, speed) = host.time_step(&snap);
        gc.buffers.set_dt(&ctx.queue, dt);
        // 1 on the GPU: keep owner, α_p and ρ_p of the last step, fraction.
        upload(&host.fluid);
        let mut enc = dev.create_command_encoder(&Default::default());
        gc.record_keep(&mut enc);
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            gc.record_fraction(&mut p);
        }
        ctx.queue.submit([enc.finish()]);
        let n = grid.cells();
        let alpha: Vec<f64> = rd(&gc.buffers.alpha_p, n).into_iter().map(f64::from).collect();
        let rho_p: Vec<f64> = rd(&gc.buffers.rho_p, n).into_iter().map(f64::from).collect();
        // The GPU's padded copy is the CPU's `from_compact` of the same cells, bit for bit.
        let np = host.fluid.rho.data.len();
        let padded = ParticleCells {
            alpha: rd(&gc.buffers.alpha_pad, np).into_iter().map(f64::from).collect(),
            rho_p: rd(&gc.buffers.rho_pad, np).into_iter().map(f64::from).collect(),
        };
        assert_eq!(padded, ParticleCells::from_compact(&grid, &alpha, &rho_p), "step {step}: padded α_p, ρ_p");
        host.fluid.set_particles(Some(padded));
        // 2 on the GPU with the properties of the new fractions (the CPU's, uploaded):
        // prepare, reduce, switch_momentum, exchange, impose (one phase: no refill).
        assert!(!gc.refills());
        host.fluid.refresh_properties();
        upload(&host.fluid);
        run(&|p| {
            gc.record_prepare(p);
            gc.record_impose(p)
        });
        for (buf, f) in u.iter().zip(host.fluid.u.iter_mut()) {
            let v = rd(buf, f.data.len());
            for (x, y) in f.data.iter_mut().zip(v) {
                *x = y as f64;
            }
        }
        cdema::fluid::grid::fill_velocity(&grid, &mut host.fluid.u);
        // 2b–3 on the CPU: projection of the imposed field, VOF, flow.
        host.fluid.project_velocity(dt);
        let clamp = host.fluid.advect_vof(dt);
        host.fluid.step_flow(dt, speed, clamp).unwrap();
        // 4–5 on the GPU: reduce, hydro_force into body_ext, n_sub DEM steps.
        upload(&host.fluid);
        run(&|p| gc.record_after_fluid(p));
        dem.advance(n_sub).unwrap();
        let cst = cpu.step().unwrap().clone();
        assert_eq!((cst.n_sub, cst.dt), (n_sub, dt), "step {step}: the time step rule differs");
    }
    let (g, c) = (dem.snapshot().unwrap(), cpu.snapshot().unwrap());
    let (bg, bc) = (&g.bodies[0], &c.bodies[0]);
    let vs = bc.vel[..3].iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
    let dv = (0..3).map(|k| (bg.vel[k] - bc.vel[k]).abs() as f64).fold(0.0, f64::max);
    let dx = (0..3).map(|k| (bg.position()[k] - bc.position()[k]).abs()).fold(0.0, f64::max);
    let x0 = sc.bodies[0].position;
    println!(
        "after 6 coupled steps: CPU v = {:?}, moved {:.3e} d; GPU chain |Δv| = {dv:.2e} m/s ({:.2e} of |v|), |Δx| = {:.2e} d",
        &bc.vel[..3],
        (bc.position()[2] - x0[2]).abs() / d,
        dv / vs,
        dx / d
    );
    assert!(vs > 1e-3, "the sphere does not settle ({vs:e} m/s)");
    assert!(dv < 1e-4 * vs, "velocity differs by {dv:e} m/s");
    assert!(dx < 1e-7 * d, "position differs by {dx:e} m");
}

// ---- the whole coupled step on the GPU ------------------------------------------------------

use cdema::coupling::gpu::GpuCoupled;

/// GpuCoupled and CpuCoupled on `sc` for `steps` coupled steps: the same (Δt, n_sub) each step
/// (asserted), then per body the largest |Δv| relative to the body's speed and |Δx| relative to
/// the smallest sphere diameter, and the relative water volume difference.
fn coupled_pair(ctx: cdema::gpu::GpuContext, sc: &Scene, steps: usize) -> (Vec<(f64, f64, f64)>, f64, GpuCoupled) {
    let mut cpu = CpuCoupled::new(sc, 1).unwrap();
    let mut gpu = GpuCoupled::new(ctx, sc).unwrap();
    let dv0 = (gpu.water_volume() - cpu.water_volume()).abs() / cpu.water_volume();
    println!("t = 0: water volume CPU {:.9e}, GPU {:.9e} ({dv0:.2e})", cpu.water_volume(), gpu.water_volume());
    for step in 0..steps {
        let c = cpu.step().unwrap().clone();
        let g = gpu.step().unwrap().clone();
        assert_eq!((g.n_sub, g.dt), (c.n_sub, c.dt), "step {step}: the time step rule differs");
    }
    let (g, c) = (gpu.snapshot().unwrap(), cpu.snapshot().unwrap());
    let d = sc.spheres.iter().map(|s| 2.0 * s.radius).fold(f64::INFINITY, f64::min);
    let per_body = g
        .bodies
        .iter()
        .zip(&c.bodies)
        .map(|(bg, bc)| {
            let vs = bc.vel[..3].iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
            let dv = (0..3).map(|k| (bg.vel[k] - bc.vel[k]).abs() as f64).fold(0.0, f64::max);
            let dx = (0..3).map(|k| (bg.position()[k] - bc.position()[k]).abs()).fold(0.0, f64::max);
            (vs, dv / vs, dx / d)
        })
        .collect();
    let dvol = (gpu.water_volume() - cpu.water_volume()).abs() / cpu.water_volume();
    (per_body, dvol, gpu)
}

/// The settling sphere of the chain test (coupled_resting.json lifted 12 mm off the floor, 16³
/// cells, one phase), 10 coupled steps fully on the GPU (DEM, coupling, fluid with particles)
/// against CpuCoupled. The differences are now those of the f32 fluid step against the CPU's
/// f64 one: the PCG stops at the same relative tolerance on f32 residuals (pressure to ~1e-6
/// relative), the mixture ρ in f32 (1e-7), so u* and F_h differ by ~1e-7 of their size, and
/// F_h Δt / M is a fraction of v. Measured on lavapipe: |Δv| 1.4e-9 of |v|, |Δx| 3.7e-10 d,
/// water volume 4.8e-8 (f32 Σ φ h³ over 4096 cells vs f64). Bounds: velocity 1e-6 of |v| and
/// position 1e-7 d (~100× the measured: other adapters' f32 rounding), water volume 1e-6
/// (~10 f32 ulps of the sum).
#[test]
fn gpu_coupled_settling_sphere_matches_cpu_coupled() {
    let Some(ctx) = common::gpu::context() else { return };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation/coupled_resting.json");
    let mut sc = cdema::case::load(&path).unwrap();
    sc.bodies[0].position[2] += 0.012;
    let (b, dvol, _) = coupled_pair(ctx, &sc, 10);
    let (vs, dv, dx) = b[0];
    println!("settling sphere, 10 coupled steps: |v| = {vs:.4e} m/s, GPU vs CPU |Δv| {dv:.2e} of |v|, |Δx| {dx:.2e} d, water volume {dvol:.2e}");
    assert!(vs > 1e-3, "the sphere does not settle ({vs:e} m/s)");
    assert!(dv < 1e-6, "velocity differs by {dv:e} of |v|");
    assert!(dx < 1e-7, "position differs by {dx:e} d");
    assert!(dvol < 1e-6, "water volume differs by {dvol:e}");
}

/// Three clumps (2000 kg/m³) sinking in the two-phase column of coupled_light_sphere.json
/// (16×16×40 cells, free surface: the VOF and the air part of the mixture take part), 8
/// coupled steps on both backends. Besides the settling sphere's sources, the f32 VOF (THINC
/// fluxes) moves the surface and the air–water mixture differently at ~1e-7, and the clumps'
/// rotation enters through ω × r in impose and the f32 6×6 solves; the refill of the bodies'
/// φ hole runs on both. Measured on lavapipe: |Δv| ≤ 5.8e-7 of |v|, |Δx| ≤ 6.9e-7 d, water
/// volume 1.3e-7. Bounds: 2e-5 of |v|, 1e-5 d
/// (~20× the measured), water volume 1e-6 (~10 f32 ulps of the sum).
/// Then a GPU rerun of the same case gives the same bits (no float atomics in any pass).
#[test]
fn gpu_coupled_clumps_match_cpu_coupled_and_rerun_bits() {
    let Some(ctx) = common::gpu::context() else { return };
    let sc = sinking_clumps();
    clumps_match_and_rerun(ctx, &sc, [2e-5, 1e-5]);
}

/// The three clumps of `gpu_coupled_clumps_match_cpu_coupled_and_rerun_bits` in the two-phase
/// column of coupled_light_sphere.json.
fn sinking_clumps() -> Scene {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation/coupled_light_sphere.json");
    let mut sc = cdema::case::load(&path).unwrap();
    sc.bodies.clear();
    sc.spheres.clear();
    let m = 0;
    sc.materials[m].density = 2000.0;
    let t = recentre(&Template::new(
        vec![([0.0, 0.0, 0.0], 4e-3), ([5e-3, 0.0, 0.0], 3.5e-3), ([0.0, 4e-3, 2e-3], 3e-3)],
        1e-4,
    ));
    let q = [unit_quat([0.1, 0.2, 0.3, 0.9]), unit_quat([0.5, -0.2, 0.1, 0.8]), unit_quat([-0.3, 0.4, 0.2, 0.7])];
    for (k, x) in [[0.012, 0.012, 0.03], [0.026, 0.014, 0.038], [0.018, 0.027, 0.046]].iter().enumerate() {
        common::scenes::add_clump(&mut sc, &t, *x, q[k], [0.0; 3], [0.0, 0.0, 2.0 * k as f64], m);
    }
    sc
}

/// `sc` on both backends for 8 coupled steps, each body within `bound` = [|Δv| of |v|, |Δx| in
/// d] and the water volume within 1e-6; then a GPU rerun gives the same bits.
fn clumps_match_and_rerun(ctx: cdema::gpu::GpuContext, sc: &Scene, bound: [f64; 2]) {
    let (b, dvol, gpu1) = coupled_pair(common::gpu::context().unwrap(), sc, 8);
    for (k, (vs, dv, dx)) in b.iter().enumerate() {
        println!("clump {k}, 8 coupled steps: |v| = {vs:.4e} m/s, GPU vs CPU |Δv| {dv:.2e} of |v|, |Δx| {dx:.2e} d");
        assert!(*vs > 1e-3, "clump {k} does not sink ({vs:e} m/s)");
        assert!(*dv < bound[0], "clump {k}: velocity differs by {dv:e} of |v|");
        assert!(*dx < bound[1], "clump {k}: position differs by {dx:e} d");
    }
    println!("water volume GPU vs CPU {dvol:.2e}");
    assert!(dvol < 1e-6, "water volume differs by {dvol:e}");
    let mut gpu1 = gpu1;
    let mut gpu2 = GpuCoupled::new(ctx, sc).unwrap();
    gpu2.run_to(gpu1.time()).unwrap();
    assert_eq!(gpu2.steps(), gpu1.steps());
    let (s1, s2) = (gpu1.snapshot().unwrap(), gpu2.snapshot().unwrap());
    assert_eq!(bytemuck::cast_slice::<_, u8>(&s1.bodies), bytemuck::cast_slice::<_, u8>(&s2.bodies), "bodies' bits");
    gpu1.download().unwrap();
    gpu2.download().unwrap();
    for c in 0..3 {
        assert_eq!(gpu1.fluid.host.u[c].data, gpu2.fluid.host.u[c].data, "u{c} bits");
    }
    assert_eq!(gpu1.fluid.host.phi.data, gpu2.fluid.host.phi.data, "φ bits");
    assert_eq!(gpu1.water_volume().to_bits(), gpu2.water_volume().to_bits());
}

/// The refill of the bodies' φ hole (`shaders/coupling/refill.wgsl`) against the CPU's
/// (`coupling::refill`) on the state of `refill_keeps_the_water_and_fills_the_hole_under_water_only`
/// (tests/coupling_cpu.rs): the light sphere across the free surface, its hole lagging it by
/// (0.3, −0.2, −0.45) h under water. The GPU runs `prepare` and the refill on its own fractions
/// (f32 α_p, |Δα| ≤ 1.7e-6 of the CPU's) and φ uploaded from the same lagged field. Measured
/// on lavapipe (7.69 cell volumes moved): max |Δφ| 1.7e-6 per cell (the α_p rounding), Σ|Δφ|
/// 4.8e-6 of the water moved, water volume 7.8e-11 apart. Bounds: 1e-5 per cell, 1e-3 of the
/// water moved, water volume 1e-6.
#[test]
fn gpu_refill_matches_cpu() {
    let Some(ctx) = common::gpu::context() else { return };
    let sc = common::scenes::sphere_across_the_surface();
    let mut cpu = CpuCoupled::new(&sc, 1).unwrap();
    let mut gpu = GpuCoupled::new(ctx, &sc).unwrap();
    assert!(gpu.coupling.refills(), "a case with a free surface runs the refill");
    let h = cpu.fluid.grid.h;
    let lagged = common::scenes::lagged_phi(&mut cpu, [0.3 * h, -0.2 * h, -0.45 * h], 0.06);
    cpu.fluid.set_phi_cells(&lagged);
    let moved = cpu.refill().moved / h.powi(3);
    let want = cpu.fluid.phi.interior();
    gpu.fluid.host.set_phi_cells(&lagged);
    gpu.fluid.upload(&gpu.ctx);
    let mut enc = gpu.ctx.device.create_command_encoder(&Default::default());
    {
        let mut p = enc.begin_compute_pass(&Default::default());
        gpu.coupling.record_prepare(&mut p);
        gpu.fluid.record_fill_phi(&mut p);
    }
    gpu.ctx.queue.submit([enc.finish()]);
    gpu.download().unwrap();
    let got = gpu.fluid.host.phi.interior();
    let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let total: f64 = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).sum();
    let (vg, vc) = (got.iter().sum::<f64>(), want.iter().sum::<f64>());
    let dvol = (vg - vc).abs() / vc;
    eprintln!(
        "refill GPU vs CPU: moved {moved:.4} cells (CPU), max |Δφ| {worst:.2e}, Σ|Δφ| {:.2e} of it, water volume {dvol:.2e}",
        total / moved
    );
    assert!(moved > 1.0, "the lagged hole should make the refill move water ({moved} cells)");
    assert!(worst < 1e-5, "φ differs by {worst:e} in a cell");
    assert!(total < 1e-3 * moved, "φ differs by {total:e} cells in all");
    assert!(dvol < 1e-6, "water volume differs by {dvol:e}");
}

/// The mixture entry point at α_p = 0 is the water-only `properties` bit for bit (0·ρ_p plus
/// φ ρ_w plus (1 − φ) ρ_a, and μ of φ/1, are the same f32 operations): a fluid set built for a coupled
/// step with its particle cells on but zero steps the dam break (two phases, VOF) to the same
/// bits as the water-only set, which runs the unchanged `properties` pass.
#[test]
fn gpu_mixture_without_particles_is_the_water_step_bit_for_bit() {
    let Some(ctx) = common::gpu::context() else { return };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation/dam_break_martin_moyce.json");
    let sc = cdema::case::load(&path).unwrap();
    let spec = sc.fluid.as_ref().unwrap();
    let mut water = cdema::fluid::gpu::GpuFluid::new(&ctx, spec).unwrap();
    let mut mixed = cdema::fluid::gpu::GpuFluid::new_coupled(&ctx, spec).unwrap();
    assert!(!water.particles() && mixed.particles());
    for _ in 0..5 {
        let dt = water.host.stable_dt_for(water.max_speed);
        water.step_dt(&ctx, dt).unwrap();
        mixed.step_dt(&ctx, dt).unwrap();
    }
    water.download(&ctx).unwrap();
    mixed.download(&ctx).unwrap();
    for c in 0..3 {
        assert_eq!(water.host.u[c].data, mixed.host.u[c].data, "u{c}");
    }
    assert_eq!(water.host.phi.data, mixed.host.phi.data, "φ");
    assert_eq!(water.host.p, mixed.host.p, "p");
}

/// The hard cases of issue 9 on the GPU against the CPU: the clump thrown at the wall
/// (cases/validation/coupled_clump_impact.json) for its first 10 coupled steps, before it reaches
/// the wall, and the bed of 200 clumps under the 3 m/s flow (coupled_bed_flow.json) for its
/// first 10 steps (contacts act there from the start: the bed is packed and swept). Same
/// sources of difference as the clumps above (f32 fluid step and 6×6 solves), plus, in the bed,
/// contacts between f32 states that differ at 1e-7, which the stiff springs amplify, and
/// members at d/h ≈ 1.8, whose 6×6 moments are ill-conditioned (the rotation block ~ r² of a
/// few faces): the f32 solve of `exchange` puts its error into the imposed motion each step.
/// Measured on lavapipe: impact |Δv| 1.6e-8 of |v|, |Δx| 3.2e-9 d, water volume 8.0e-8; bed
/// worst body |Δv| 1.1e-5 of max(|v|, 0.1 m/s), |Δx| 8.8e-7 d, water volume 5.5e-8 (56 s for
/// the bed's 10 steps, 2 contended cores; 6.0e-4 and 3.6e-4 d before the fix of the relabelled
/// cells' fill, whose anti-drag amplified the f32 differences). Bounds: the impact 2e-5 of |v|, 1e-5 d, water volume 1e-6 (as the clumps
/// test); the bed 5e-3 of max(|v|, 0.1 m/s) and 5e-3 d (~10× the measured: contacts amplify it
/// step by step), water volume 1e-6. A broken coupling or contact is O(1) here.
#[test]
fn gpu_coupled_hard_cases_match_cpu_coupled() {
    let Some(ctx) = common::gpu::context() else { return };
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation");
    let sc = cdema::case::load(&root.join("coupled_clump_impact.json")).unwrap();
    let t0 = std::time::Instant::now();
    let (b, dvol, _) = coupled_pair(ctx, &sc, 10);
    let (vs, dv, dx) = b[0];
    println!(
        "clump impact, 10 coupled steps ({:.1} s): |v| = {vs:.4e} m/s, GPU vs CPU |Δv| {dv:.2e} of |v|, |Δx| {dx:.2e} d, \
         water volume {dvol:.2e}",
        t0.elapsed().as_secs_f64()
    );
    assert!(vs > 1.0, "the clump is not moving ({vs} m/s)");
    assert!(dv < 2e-5 && dx < 1e-5 && dvol < 1e-6, "clump impact: |Δv| {dv:e}, |Δx| {dx:e} d, volume {dvol:e}");
    let sc = cdema::case::load(&root.join("coupled_bed_flow.json")).unwrap();
    let t0 = std::time::Instant::now();
    let (b, dvol, _) = coupled_pair(common::gpu::context().unwrap(), &sc, 10);
    // Relative to the faster of the body's speed and 0.1 m/s: clumps deep in the bed barely move.
    let worst = b.iter().fold((0.0f64, 0.0f64), |w, &(vs, dv, dx)| (w.0.max(dv * vs / vs.max(0.1)), w.1.max(dx)));
    let vmax = b.iter().map(|x| x.0).fold(0.0, f64::max);
    println!(
        "bed of 200 clumps, 10 coupled steps ({:.1} s): largest |v| {vmax:.3} m/s, GPU vs CPU worst |Δv| {:.2e} of \
         max(|v|, 0.1 m/s), |Δx| {:.2e} d, water volume {dvol:.2e}",
        t0.elapsed().as_secs_f64(),
        worst.0,
        worst.1
    );
    assert!(vmax > 1.0, "the flow does not sweep the bed ({vmax} m/s)");
    assert!(
        worst.0 < 5e-3 && worst.1 < 5e-3 && dvol < 1e-6,
        "bed: |Δv| {:e}, |Δx| {:e} d, volume {dvol:e}",
        worst.0,
        worst.1
    );
}

/// The sphere carried by a periodic stream (cases/validation/coupled_stream.json, the CPU's
/// `sphere_in_a_stream_speeds_up_towards_it_and_never_outruns_it`) on the GPU against the CPU
/// for its first 30 coupled steps, where the relabelled cells' fill decides whether the sphere
/// speeds up (the fill of water: 0.5 → ~1.2 m/s) or slows (the old mixture-density booking).
/// Same sources of difference as the clump impact (f32 fluid step and 6×6 solves). Measured
/// on lavapipe: |Δv| 8.5e-9 of |v| (1.17 m/s), |Δx| 1.1e-8 d, water volume 2.0e-7 (7 s; before
/// the refill of the bodies' φ hole 1.0e-7 of |v| and 2.4e-7 d); bounds
/// as the clump impact's, 2e-5 of |v| and 1e-5 d, water volume 1e-6.
#[test]
fn gpu_sphere_in_a_stream_matches_cpu_coupled() {
    let Some(ctx) = common::gpu::context() else { return };
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation");
    let sc = cdema::case::load(&root.join("coupled_stream.json")).unwrap();
    let t0 = std::time::Instant::now();
    let (b, dvol, _) = coupled_pair(ctx, &sc, 30);
    let (vs, dv, dx) = b[0];
    println!(
        "stream, 30 coupled steps ({:.1} s): |v| = {vs:.4} m/s, GPU vs CPU |Δv| {dv:.2e} of |v|, |Δx| {dx:.2e} d, water volume {dvol:.2e}",
        t0.elapsed().as_secs_f64()
    );
    assert!(vs > 1.0, "the stream does not carry the sphere ({vs} m/s)");
    assert!(dv < 2e-5 && dx < 1e-5 && dvol < 1e-6, "stream: |Δv| {dv:e}, |Δx| {dx:e} d, volume {dvol:e}");
}

/// The field momentum Σ ρ_f u h³ of a GpuCoupled's fluid (u and ρ read back, in f64).
fn gpu_field_momentum(g: &mut GpuCoupled) -> [f64; 3] {
    g.download().unwrap();
    let n = g.fluid.host.rho.data.len();
    let rho = cdema::gpu::util::read_pod::<f32>(&g.ctx.device, &g.ctx.queue, &g.fluid.buffers.rho, n).unwrap();
    let saved = std::mem::replace(&mut g.fluid.host.rho.data, rho.into_iter().map(f64::from).collect());
    let p = cdema::coupling::rigid::field_momentum(&g.fluid.host);
    g.fluid.host.rho.data = saved;
    p
}

/// Momentum on the GPU (the CPU's `periodic_box_momentum_over_1000_steps`,
/// cases/validation/coupled_periodic.json: 16³ periodic, no gravity, ρ_s = 2ρ_w, d/h = 4): the
/// field momentum after each tenth step against that after step 1, relative to M|U₀|, over
/// 200 steps (`CDEMA_GPU_MOMENTUM_STEPS` for more; lavapipe ~0.3–0.5 s per step on 2 contended
/// cores), and the body's velocity against CpuCoupled's after the same steps. The GPU step keeps
/// the momentum by the CPU's construction (exchange at the new fractions, the fluid's share of
/// the advective term, the DEM's free kicks replayed: on the GPU too bit for bit equal to the
/// DEM's); what is left is f32: the reduce's sums, the f32 6×6 solve, the imposed motion's
/// rounding and the f32 fluid step, a random walk of ~1e-9 to 1e-8 of the body's momentum per
/// step. Measured on lavapipe: 2.5e-7 over 200 steps (91 s), 4.3e-7 over 1000 (530 s; 8.1e-7
/// in a run before the advective share skipped near-1 factors); |Δv| against the CPU 3.3e-8 of
/// |v| after 200 steps, 2.6e-6 after 1000 (the body slows). Bounds: the 1e-6; the
/// velocity 1e-5 of |v| (the f32 step against the f64 one over up to 1000 steps).
#[test]
fn gpu_periodic_box_momentum_matches_cpu() {
    let Some(ctx) = common::gpu::context() else { return };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation/coupled_periodic.json");
    let sc = cdema::case::load(&path).unwrap();
    let mut g = GpuCoupled::new(ctx, &sc).unwrap();
    let mut c = CpuCoupled::new(&sc, 1).unwrap();
    g.step().unwrap();
    c.step().unwrap();
    let p0 = gpu_field_momentum(&mut g);
    let scale = sc.bodies[0].mass * (0..3).map(|k| sc.bodies[0].velocity[k].powi(2)).sum::<f64>().sqrt();
    let t0 = std::time::Instant::now();
    let steps: usize = std::env::var("CDEMA_GPU_MOMENTUM_STEPS").ok().and_then(|s| s.parse().ok()).unwrap_or(200);
    let mut worst: f64 = 0.0;
    for n in 1..steps {
        g.step().unwrap();
        c.step().unwrap();
        if n % 10 == 9 || n + 1 == steps {
            let p = gpu_field_momentum(&mut g);
            let err = (0..3).map(|k| (p[k] - p0[k]).powi(2)).sum::<f64>().sqrt() / scale;
            worst = worst.max(err);
            if n % 100 == 99 {
                println!("GPU periodic: step {} rel. change {err:.3e}", n + 1);
            }
        }
    }
    let (vg, vc) = (g.snapshot().unwrap().bodies[0].vel, c.snapshot().unwrap().bodies[0].vel);
    let vs = (0..3).map(|k| (vc[k] as f64).powi(2)).sum::<f64>().sqrt();
    let dv = (0..3).map(|k| (vg[k] as f64 - vc[k] as f64).powi(2)).sum::<f64>().sqrt() / vs;
    println!(
        "GPU periodic: worst relative momentum change over {steps} steps {worst:.3e} ({:.1} s); body |v| {vs:.4e} m/s, \
         GPU vs CPU |Δv| {dv:.2e} of |v|",
        t0.elapsed().as_secs_f64()
    );
    assert!(worst < 1e-6, "momentum change {worst:e}");
    assert!(dv < 1e-5, "GPU vs CPU velocity {dv:e} of |v|");
}

/// `GpuCoupled::step` reads back only the bodies (for the time step), not the whole DEM
/// snapshot nor the loads: a run that also takes a full snapshot before and reads the loads after
/// every step gives the same bits (bodies, u, φ) after 6 steps of the periodic case, and the loads
/// read back are those `hydro_force` wrote (finite, not all zero).
#[test]
fn gpu_coupled_step_reads_back_only_the_bodies() {
    let Some(ctx) = common::gpu::context() else { return };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation/coupled_periodic.json");
    let sc = cdema::case::load(&path).unwrap();
    let mut a = GpuCoupled::new(ctx, &sc).unwrap();
    let mut b = GpuCoupled::new(common::gpu::context().unwrap(), &sc).unwrap();
    for _ in 0..6 {
        a.step().unwrap();
        assert!(a.stats().hydro.is_empty());
        b.snapshot().unwrap();
        b.step().unwrap();
        let loads = b.hydro_loads().unwrap();
        assert_eq!(loads.len(), sc.bodies.len());
        assert!(
            loads.iter().all(|l| l.force.iter().all(|x| x.is_finite())) && loads.iter().any(|l| l.force != [0.0; 4])
        );
    }
    let (sa, sb) = (a.snapshot().unwrap(), b.snapshot().unwrap());
    assert_eq!(bytemuck::cast_slice::<_, u8>(&sa.bodies), bytemuck::cast_slice::<_, u8>(&sb.bodies), "bodies' bits");
    a.download().unwrap();
    b.download().unwrap();
    for c in 0..3 {
        assert_eq!(a.fluid.host.u[c].data, b.fluid.host.u[c].data, "u{c} bits");
    }
    assert_eq!(a.fluid.host.phi.data, b.fluid.host.phi.data, "φ bits");
}

use cdema::coupling::case::PartialFaces;

/// `sc` with its partial faces keeping a fluid part (`coupling.partial_faces = "fluid_part"`).
fn with_fluid_part(mut sc: Scene) -> Scene {
    sc.coupling.as_mut().unwrap().partial_faces = PartialFaces::FluidPart;
    sc
}

/// The fluid part on the GPU against the CPU (`rigid.wgsl`'s `face_weight`, `parts_out`,
/// `parts_back`, the free-surface test and `advance_parts` against `coupling::rigid`'s
/// `map_fluid_part`, `impose_parts`, `SurfaceMask`, `advance_fluid_part`, `reduce_parts`):
/// * the settling sphere of `gpu_coupled_settling_sphere_matches_cpu_coupled`, 10 steps (no
///   free surface: every part advances); measured on lavapipe: |Δv| 9.3e-9 of |v|, |Δx|
///   1.5e-9 d; bounds as the blend's, 1e-6 and 1e-7 d;
/// * the sinking clumps in the two-phase column, 8 steps (the free-surface test runs over the
///   two-phase column), then a GPU rerun with the same bits; measured: |Δv| ≤ 6.1e-7 of |v|,
///   |Δx| ≤ 4.5e-8 d; bounds as the blend's, 2e-5 and 1e-5 d;
/// * the sphere in the periodic stream, 30 steps (parts kept across a moving body's
///   relabelled faces); measured: |Δv| 9.2e-9 of |v|, |Δx| 2.4e-7 d. Before the refill of the
///   bodies' φ hole it was 1.26e-5 and 4.5e-6 d, growing by about 1e-6 of |v| per step after
///   the first 15: the parts carried the two backends' different f32 φ holes (air in the cut
///   cells) from step to step. Bounds as the blend's, 2e-5 of |v| and 1e-5 d; a broken part
///   (its increment, weight or skin friction) is O(1e-2) or more.
#[test]
fn gpu_fluid_part_matches_cpu_coupled() {
    let Some(ctx) = common::gpu::context() else { return };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation/coupled_resting.json");
    let mut sc = with_fluid_part(cdema::case::load(&path).unwrap());
    sc.bodies[0].position[2] += 0.012;
    let (b, dvol, _) = coupled_pair(ctx, &sc, 10);
    let (vs, dv, dx) = b[0];
    println!("fluid part, settling sphere, 10 coupled steps: |v| = {vs:.4e} m/s, GPU vs CPU |Δv| {dv:.2e} of |v|, |Δx| {dx:.2e} d, water volume {dvol:.2e}");
    assert!(vs > 1e-3 && dv < 1e-6 && dx < 1e-7 && dvol < 1e-6, "settling sphere: |v| {vs:e}, |Δv| {dv:e}, |Δx| {dx:e} d, volume {dvol:e}");
    clumps_match_and_rerun(common::gpu::context().unwrap(), &with_fluid_part(sinking_clumps()), [2e-5, 1e-5]);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation");
    let sc = with_fluid_part(cdema::case::load(&root.join("coupled_stream.json")).unwrap());
    let (b, dvol, _) = coupled_pair(common::gpu::context().unwrap(), &sc, 30);
    let (vs, dv, dx) = b[0];
    println!("fluid part, stream, 30 coupled steps: |v| = {vs:.4} m/s, GPU vs CPU |Δv| {dv:.2e} of |v|, |Δx| {dx:.2e} d, water volume {dvol:.2e}");
    assert!(vs > 1.0 && dv < 2e-5 && dx < 1e-5 && dvol < 1e-6, "stream: |v| {vs}, |Δv| {dv:e}, |Δx| {dx:e} d, volume {dvol:e}");
}

/// The held array of `cdema validate --only stokes_array` (cases/validation/stokes_array.json:
/// one sphere d = 4 mm held in a 16 mm periodic box, the mean flux driven; d/h = 4) on the GPU
/// (`GpuCoupled::held_step`, the drive through a read-back of u_z) against the CPU, both
/// partial-face updates: the drive's mean force over the first 2 windows of 30 steps within
/// 1e-4 of the CPU's in each (f32 fields against f64). The steady state takes 515 steps
/// (fluid part, 104 s on lavapipe) and 927 (blend, 208 s): `cdema validate --backend gpu --only stokes_array` runs it.
/// A held sphere that the GPU let move, a drive that missed the device's field or a fluid
/// part the drive did not carry (the CPU's parts before `shift_fluid_parts`: 9.2e-3 apart in
/// the first window, 7.4e-3 in the steady K) is far off. Measured on lavapipe: within 1.5e-6
/// (blend) and 5e-6 (fluid part).
#[test]
fn gpu_held_array_drive_matches_cpu() {
    use cdema::validate::coupled::HeldArray;
    let Some(ctx) = common::gpu::context() else { return };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation/stokes_array.json");
    let base = cdema::case::load(&path).unwrap();
    for mode in [PartialFaces::Blend, PartialFaces::FluidPart] {
        let mut sc = base.clone();
        sc.coupling.as_mut().unwrap().partial_faces = mode;
        let mut cpu = HeldArray::new(&sc, None, 1).unwrap();
        let mut gpu = HeldArray::new(&sc, Some(&ctx), 1).unwrap();
        for w in 0..2 {
            let (fc, fg) = (cpu.mean_force(30).unwrap(), gpu.mean_force(30).unwrap());
            let rel = fg / fc - 1.0;
            println!("held array {mode:?}, window {w} (30 steps): mean force GPU {fg:.6e} N, CPU {fc:.6e} N, GPU/CPU − 1 = {rel:+.2e}");
            assert!(fc > 0.0 && rel.abs() < 1e-4, "{mode:?}, window {w}: GPU {fg:e} N against the CPU's {fc:e} N");
        }
    }
}
