//! The chained GPU fluid step (`GpuFluid`, `fluid::gpu::step`) against the CPU reference
//! (`CpuFluid::step`) on small cases: a 2-D dam break (y periodic), a 3-D box with an
//! open-channel inflow (velocity + depth), an outflow side and a solid block; determinism of the
//! GPU step (same bytes twice); the device statistics (water volume, max |∇·u|) against the
//! host formulas on the same fields; the host/WGSL layouts of `WeightParams` and
//! `StatsParams`; the adapter-limit check. GPU tests print `SKIPPED: no GPU adapter (...)`
//! without an adapter; `CDEMA_REQUIRE_GPU=1` makes that fail.

#![allow(clippy::needless_range_loop)]

use std::mem::{offset_of, size_of};

use cdema::fluid::case::{Boundaries, BoxRegion, FluidSpec};
use cdema::fluid::gpu::smagorinsky::SmagParams;
use cdema::fluid::gpu::stats::StatsParams;
use cdema::fluid::gpu::weights::WeightParams;
use cdema::fluid::gpu::harness::Kernels;
use cdema::fluid::gpu::{check_limits, GpuFluid};
use cdema::fluid::grid::Side;
use cdema::fluid::{fluid_diff, CpuFluid, FluidDiff};
use cdema::gpu::GpuContext;

mod common;
use common::gpu::context;

fn layout(file: &str, ty_name: &str, size: usize, fields: &[(&str, usize)]) {
    let src = cdema::shaders::assemble(&format!("fluid/{file}")).unwrap();
    let module = naga::front::wgsl::parse_str(&src).unwrap();
    let mut lay = naga::proc::Layouter::default();
    lay.update(module.to_ctx()).unwrap();
    let (h, ty) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some(ty_name)).unwrap();
    let naga::TypeInner::Struct { members, .. } = &ty.inner else { panic!("{ty_name}") };
    assert_eq!(lay[h].size as usize, size, "{ty_name} size");
    for (f, off) in fields {
        let m = members.iter().find(|m| m.name.as_deref() == Some(*f)).expect(f);
        assert_eq!(m.offset as usize, *off, "{ty_name}.{f}");
    }
}

#[test]
fn weight_and_stats_params_layout_matches_wgsl() {
    layout(
        "weights.wgsl",
        "Weights",
        size_of::<WeightParams>(),
        &[("n", offset_of!(WeightParams, n)), ("fd", offset_of!(WeightParams, fd)), ("flags", offset_of!(WeightParams, flags))],
    );
    layout(
        "stats.wgsl",
        "Stats",
        size_of::<StatsParams>(),
        &[("n", offset_of!(StatsParams, n)), ("axes", offset_of!(StatsParams, axes)), ("par", offset_of!(StatsParams, par))],
    );
    layout(
        "smagorinsky.wgsl",
        "Smag",
        size_of::<SmagParams>(),
        &[("n", offset_of!(SmagParams, n)), ("par", offset_of!(SmagParams, par)), ("phase", offset_of!(SmagParams, phase))],
    );
}

/// 2-D Martin & Moyce column (a = 8 cells) in a 40 × 1 × 20 tank, no-slip walls.
fn dam_2d() -> FluidSpec {
    let a: f64 = 0.05715;
    let h = a / 8.0;
    let mut b = Boundaries::all(Side::NoSlip);
    b.y_min = Side::Periodic;
    b.y_max = Side::Periodic;
    let mut spec = FluidSpec::new([40, 1, 20], h, b, 1.0);
    spec.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [a, h, 2.0 * a] }];
    spec
}

/// 3-D 16 × 6 × 8 channel: inflow at x_min (0.4 m/s below 3 cells of depth), outflow at
/// x_max, free-slip lid, no-slip elsewhere, a 2 × 6 × 2 solid sill, water 3 cells deep.
fn channel_3d() -> FluidSpec {
    let h = 0.01;
    let mut b = Boundaries::all(Side::NoSlip);
    b.x_min = Side::Inflow { velocity: [0.4, 0.0, 0.0], depth: 3.0 * h };
    b.x_max = Side::Outflow;
    b.z_max = Side::FreeSlip;
    let mut spec = FluidSpec::new([16, 6, 8], h, b, 1.0);
    spec.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [16.0 * h, 6.0 * h, 3.0 * h] }];
    spec.solids = vec![BoxRegion { min: [8.0 * h, 0.0, 0.0], max: [10.0 * h, 6.0 * h, 2.0 * h] }];
    spec
}

/// Max |a − b| over the interior faces / cells, and max |b|.
fn diff(a: &[f64], b: &[f64]) -> (f64, f64) {
    let d = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let m = b.iter().map(|x| x.abs()).fold(0.0, f64::max);
    (d, m)
}

/// Run `steps` steps on both backends; return (max |Δu| / max |u|, max |Δφ|, max |Δp| / max |p|,
/// time difference).
/// The GPU takes its own Δt (from its max-speed readback), so this also checks that rule.
fn compare(ctx: &GpuContext, spec: &FluidSpec, steps: usize, name: &str) -> (f64, f64, f64) {
    compare_full(ctx, spec, steps, name, false).0
}

/// As [`compare`], plus the water-weighted norms of `cdema::fluid::fluid_diff`; with `replay`
/// the GPU takes the CPU's Δt sequence.
fn compare_full(
    ctx: &GpuContext,
    spec: &FluidSpec,
    steps: usize,
    name: &str,
    replay: bool,
) -> ((f64, f64, f64), FluidDiff) {
    let mut cpu = CpuFluid::new(spec).unwrap();
    let mut g = GpuFluid::new(ctx, spec).unwrap();
    let mut its = [(0u32, 0u32); 2];
    for _ in 0..steps {
        let sc = cpu.step().unwrap();
        let sg = if replay { g.step_dt(ctx, sc.dt) } else { g.step(ctx) }.unwrap();
        for s in 0..2 {
            its[s].0 += sc.solves[s].iterations;
            its[s].1 += sg.solves[s].iterations;
        }
    }
    g.download(ctx).unwrap();
    let h = &g.host;
    let mut du: f64 = 0.0;
    let mut um: f64 = 0.0;
    for c in 0..3 {
        let (d, m) = diff(&h.u[c].data, &cpu.u[c].data);
        du = du.max(d);
        um = um.max(m);
    }
    let (dphi, _) = diff(&h.phi.data, &cpu.phi.data);
    let (dp, pm) = diff(&h.p, &cpu.p);
    println!(
        "{name}, {steps} steps (t = {:.4e} s GPU, {:.4e} s CPU): max|du|/max|u| {:.2e} (max|u| {um:.3e} m/s), \
         max|dphi| {dphi:.2e}, max|dp|/max|p| {:.2e}; PCG iterations stage 1 GPU {} / CPU {}, stage 2 {} / {}",
        g.t,
        cpu.t,
        du / um,
        dp / pm,
        its[0].1,
        its[0].0,
        its[1].1,
        its[1].0
    );
    // device statistics against the host formulas on the downloaded fields
    let (v_host, d_host) = (h.water_volume(), h.max_divergence());
    println!(
        "  device stats: volume {:.9e} m^3 (host on the same phi {:.9e}), max|div u| {:.3e} 1/s (host {:.3e}); \
         CPU volume {:.9e}",
        g.volume,
        v_host,
        g.max_divergence,
        d_host,
        cpu.water_volume()
    );
    assert!((g.volume - v_host).abs() <= 1e-6 * v_host, "device volume {} vs host {}", g.volume, v_host);
    let dd = (g.max_divergence - d_host).abs();
    assert!(dd <= 1e-3 * d_host + 1e-6 * um / h.grid.h, "device max div {} vs host {}", g.max_divergence, d_host);
    assert!((g.t - cpu.t).abs() <= 1e-5 * cpu.t, "time {} vs {}", g.t, cpu.t);
    let fd = fluid_diff(h, &cpu);
    println!(
        "  water-weighted: displaced {:.2e}, velocity L2 {:.2e}, pressure L2 {:.2e}, volume {:.2e}",
        fd.phi_l1, fd.u_water_l2, fd.p_l2, fd.volume
    );
    ((du / um, dphi, dp / pm), fd)
}

/// 2-D dam break after 40 steps: u within 1e-3 of max|u|, φ within 5e-4, p within 1e-4 of
/// max|p| (f32 against f64 over a free-surface flow). Measured: 9.9e-5, 1.1e-4, 1.2e-5.
#[test]
fn gpu_step_matches_cpu_on_2d_dam_break() {
    let Some(ctx) = context() else { return };
    let (du, dphi, dp) = compare(&ctx, &dam_2d(), 40, "2-D dam break 40x1x20");
    assert!(du < 1e-3, "u {du}");
    assert!(dphi < 5e-4, "phi {dphi}");
    assert!(dp < 1e-4, "p {dp}");
}

/// 3-D channel with inflow, outflow and a solid sill after 20 steps: the same tolerances.
/// Measured: 4.7e-4, 8.7e-5, 1.3e-5.
#[test]
fn gpu_step_matches_cpu_on_3d_inflow_outflow_channel() {
    let Some(ctx) = context() else { return };
    let (du, dphi, dp) = compare(&ctx, &channel_3d(), 20, "3-D channel 16x6x8 (inflow, outflow, sill)");
    assert!(du < 1e-3, "u {du}");
    assert!(dphi < 5e-4, "phi {dphi}");
    assert!(dp < 1e-4, "p {dp}");
}

/// Updated-face masks re-derived on the device from `solid` (`weights.masks`) equal the host's
/// `Grid::updated_mask` exactly (integers): the 2-D dam break (periodic y, no solid) and the
/// 3-D channel with its sill; then the sill moves 4 cells downstream, the new α_s is written
/// into `solid` on the device (what a coupling pass does) and the masks follow the host's for
/// the moved sill.
#[test]
fn gpu_face_masks_from_solid_equal_host_masks() {
    let Some(ctx) = context() else { return };
    for spec in [dam_2d(), channel_3d()] {
        let mut f = CpuFluid::new(&spec).unwrap();
        let k = Kernels::new(&ctx, &f).unwrap();
        let want = [0, 1, 2].map(|c| f.grid.updated_mask(c));
        assert_eq!(k.masks(&ctx).unwrap(), want, "{:?}", f.grid.n);
        if spec.solids.is_empty() {
            continue;
        }
        let n = f.grid.n;
        let old = f.grid.solid.clone();
        for z in 0..n[2] {
            for y in 0..n[1] {
                for x in 0..n[0] {
                    let c = f.grid.cell_index(x, y, z);
                    f.grid.solid[c] = if x >= 4 { old[f.grid.cell_index(x - 4, y, z)] } else { 0.0 };
                }
            }
        }
        ctx.queue.write_buffer(&k.buffers.solid, 0, bytemuck::cast_slice(&f.grid.solid));
        let moved = [0, 1, 2].map(|c| f.grid.updated_mask(c));
        assert_ne!(moved, want, "the sill should have moved");
        assert_eq!(k.masks(&ctx).unwrap(), moved, "masks after the sill moved");
        println!("{n:?}: masks equal the host's, before and after moving the sill");
    }
}

/// Smagorinsky LES (C_s = 0.2) on the GPU against the CPU, on the 2-D dam break and the 3-D
/// inflow/outflow channel (μ's inflow ghosts take the air viscosity). After one step the
/// kernels agree pointwise (u within 1e-4 of max|u|, φ 1e-6, p 1e-4; measured 2.9e-5, 7e-16,
/// 7.7e-6 on the dam break, 4.3e-6, 6e-8, 1.9e-7 on the channel). Over 40 / 20 steps pointwise maxima are set by single air faces
/// next to the interface whose f32/f64 rounding the eddy viscosity amplifies (2.6e-3 at 10
/// steps, 1.1e-3 at 20 on the channel), so the longer runs are held to the water-weighted
/// norms: displaced water, velocity and pressure L2 within 1e-3.
#[test]
fn gpu_step_with_smagorinsky_matches_cpu() {
    let Some(ctx) = context() else { return };
    let mut dam = dam_2d();
    dam.smagorinsky = Some(0.2);
    let mut ch = channel_3d();
    ch.smagorinsky = Some(0.2);
    for (spec, name) in [(&dam, "2-D dam break 40x1x20, C_s = 0.2"), (&ch, "3-D channel 16x6x8, C_s = 0.2")] {
        let (du, dphi, dp) = compare(&ctx, spec, 1, name);
        assert!(du < 1e-4 && dphi < 1e-6 && dp < 1e-4, "{name}, 1 step: u {du}, phi {dphi}, p {dp}");
    }
    for (spec, steps, name) in [(&dam, 40, "2-D dam break 40x1x20, C_s = 0.2"), (&ch, 20, "3-D channel 16x6x8, C_s = 0.2")] {
        let (_, fd) = compare_full(&ctx, spec, steps, name, true);
        assert!(fd.phi_l1 < 1e-3 && fd.u_water_l2 < 1e-3 && fd.p_l2 < 1e-3, "{name}: {fd:?}");
    }
}

/// The eddy viscosity alone: a periodic shear wave u_x = A sin(kz) (single phase, ν = 0,
/// C_s = 0.2, A = 10 m/s, 64 cells), 200 steps on both backends (the GPU replays the CPU's Δt).
/// The decay u(t) − u(0) comes only from μ_t, so it is compared: max |Δu_gpu − Δu_cpu| within
/// 3e-3 of max |Δu_cpu| (measured 9.7e-4: the f32 state of a 10 m/s wave rounds at 1e-6 m/s
/// per step against a 3.7e-2 m/s decay; any error in the model's formula would be O(1)).
#[test]
fn gpu_smagorinsky_decay_of_a_shear_wave_matches_cpu() {
    let Some(ctx) = context() else { return };
    let n = 64usize;
    let h = 1.0 / n as f64;
    let kw = 2.0 * std::f64::consts::PI;
    let mut spec = FluidSpec::new([1, 1, n], h, Boundaries::all(Side::Periodic), 1.0);
    let ph = cdema::fluid::case::Phase { density: 1.0, viscosity: 0.0 };
    spec.water = ph;
    spec.air = ph;
    spec.gravity = [0.0; 3];
    spec.smagorinsky = Some(0.2);
    let wave = |c: usize, x: [f64; 3]| if c == 0 { 10.0 * (kw * x[2]).sin() } else { 0.0 };
    let mut cpu = CpuFluid::new(&spec).unwrap();
    cpu.set_velocity(wave);
    let u0 = cpu.u[0].data.clone();
    let mut g = GpuFluid::new(&ctx, &spec).unwrap();
    g.host.set_velocity(wave);
    g.upload(&ctx);
    for _ in 0..200 {
        let dt = cpu.step().unwrap().dt;
        g.step_dt(&ctx, dt).unwrap();
    }
    g.download(&ctx).unwrap();
    let (mut d, mut m): (f64, f64) = (0.0, 0.0);
    for i in 0..u0.len() {
        let (dc, dg) = (cpu.u[0].data[i] - u0[i], g.host.u[0].data[i] - u0[i]);
        d = d.max((dg - dc).abs());
        m = m.max(dc.abs());
    }
    println!("shear wave, C_s = 0.2, 200 steps to t = {:.4e} s: max |du_cpu| {m:.4e} m/s, max |du_gpu - du_cpu| / max |du_cpu| {:.2e}", cpu.t, d / m);
    assert!(m > 1e-3, "the wave did not decay ({m})");
    assert!(d < 3e-3 * m, "decay differs: {}", d / m);
}

/// The energy-explosion guard on the GPU path (speeds from the device readback): a first
/// normal step, then 100 m/s uploaded into the dam break: the next step stops with the
/// blow-up error naming the bound.
#[test]
fn gpu_speed_beyond_the_energy_bound_stops_the_step() {
    let Some(ctx) = context() else { return };
    let mut g = GpuFluid::new(&ctx, &dam_2d()).unwrap();
    g.step(&ctx).unwrap();
    g.download(&ctx).unwrap();
    g.host.set_velocity(|c, _| if c == 0 { 100.0 } else { 0.0 });
    g.upload(&ctx);
    let e = g.step(&ctx).unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    assert_eq!(e.exit_code(), 3);
    assert!(msg.contains("energy bound"), "{msg}");
}

/// Same case twice on the GPU: identical bytes of u, φ, p and the same step sizes; and the same
/// bytes again with the convergence check every iteration or every 7 (the host's batching of
/// PCG iterations, including the first batch recorded with the start from the last solve's
/// count, changes only the number of round trips: a converged solve turns the rest into
/// no-ops).
#[test]
fn gpu_step_is_deterministic() {
    let Some(ctx) = context() else { return };
    let run = |check_every: u32| {
        let mut spec = dam_2d();
        spec.solver.check_every = check_every;
        let mut g = GpuFluid::new(&ctx, &spec).unwrap();
        let mut dts = Vec::new();
        for _ in 0..20 {
            dts.push(g.step(&ctx).unwrap().dt.to_bits());
        }
        g.download(&ctx).unwrap();
        let h = &g.host;
        let mut bits: Vec<u64> = h.phi.data.iter().map(|x| x.to_bits()).collect();
        for c in 0..3 {
            bits.extend(h.u[c].data.iter().map(|x| x.to_bits()));
        }
        bits.extend(h.p.iter().map(|x| x.to_bits()));
        (dts, bits)
    };
    let (a, b) = (run(4), run(4));
    assert_eq!(a.0, b.0, "step sizes differ");
    assert!(a.1 == b.1, "fields differ between two identical GPU runs");
    for k in [1, 7] {
        let c = run(k);
        assert!(c.0 == a.0 && c.1 == a.1, "check_every = {k} changed the result");
    }
}

/// A grid whose buffers exceed the device limits is refused before allocating, naming
/// `fluid.cells` and the fix (device-free: the limits are passed in).
#[test]
fn fluid_grid_over_the_adapter_limits_is_refused() {
    let mut spec = dam_2d();
    spec.cells = [1024, 1024, 512];
    let limits = wgpu::Limits::default();
    let e = check_limits(&spec, &limits).unwrap_err().to_string();
    println!("{e}");
    assert!(e.contains("fluid.cells") && e.contains("--backend cpu") && e.contains("bytes"), "{e}");
    assert!(check_limits(&dam_2d(), &limits).is_ok());
}

/// The 1000:1 hydrostatic tank (32², water 0.2031 m under air, closed no-slip box) for 10 steps
/// of the CPU's Δt (0.25 s): the GPU's f32 pressure solves must leave the column at rest.
/// The pressure's gauge (the constant of the closed box) is where this failed: with a
/// mean-free p the air sat at ≈ −1000 Pa, whose f32 rounding (3e-5 Pa) costs 1/ρ_air = 1000×
/// more divergence than in the water: the f32 p had a true residual of 3e-3‖b‖ (recurrence
/// 1e-6), max |u| was 1.5e-4 m/s after the first step (3.5e-4 after 10, up to 53
/// iterations) and later solves hit the iteration cap. With the diagonal-weighted gauge
/// (p ≈ 0 in the air): 7.9e-6 m/s after 10 steps; with A·v in difference form and CG on the
/// increment over the warm start (the correction applying Δp₀ + Δδ): 3.3e-6 m/s, every solve
/// converged in ≤ 14 iterations (CPU f64: 1e-7 m/s). Bound 2e-5 m/s: a fifth of the
/// validation's 1e-4 over 1 s, 6× the measured value (run-to-run identical, so the margin
/// covers adapters' f32 differences; what remains is the f32 momentum floor ε g Δt at the
/// surface, docs/FLUID.md Validation). Iterations ≤ 60: the CPU needs ≤ 22, the cap (500) is
/// what stagnation looked like.
#[test]
fn gpu_hydrostatic_tank_1000_to_1_stays_at_rest() {
    let Some(ctx) = context() else { return };
    let n = 32;
    let h = 0.4 / n as f64;
    let mut b = Boundaries::all(Side::NoSlip);
    b.y_min = Side::Periodic;
    b.y_max = Side::Periodic;
    let mut spec = FluidSpec::new([n, 1, n], h, b, 1.0);
    spec.air = cdema::fluid::case::Phase { density: 1.0, viscosity: 1.8e-5 };
    spec.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [0.4, h, 0.2031] }];
    let mut cpu = CpuFluid::new(&spec).unwrap();
    let mut g = GpuFluid::new(&ctx, &spec).unwrap();
    let mut maxit = 0;
    for _ in 0..10 {
        let sc = cpu.step().unwrap();
        let sg = g.step_dt(&ctx, sc.dt).unwrap();
        for s in sg.solves {
            assert!(s.converged, "GPU solve not converged: {s:?}");
            maxit = maxit.max(s.iterations);
        }
    }
    let vg = g.max_speed.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let vc = cpu.max_speed().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    println!("tank 32², 10 steps: GPU max |u| {vg:.2e} m/s, CPU {vc:.2e} m/s, GPU max PCG iterations {maxit}");
    assert!(vg <= 2e-5, "GPU spurious velocity {vg} m/s (CPU {vc})");
    assert!(maxit <= 60, "GPU PCG iterations {maxit}");
}
