//! GPU momentum right-hand side (`momentum.wgsl`, `MomentumKernel`, through `fluid::gpu::harness::Kernels`) against the CPU reference
//! (`CpuFluid::momentum_rhs`): a 2-D dam break (40 × 1 × 20, y periodic) and a 3-D one
//! (16 × 8 × 8, all walls, every limiter), after CPU steps so that every term is active;
//! determinism (same bytes twice), the RK stage combination (`stage`) and the host/WGSL
//! layouts of `MomentumParams`, `StageParams`, `SpeedParams`, `DivParams`, `CorrectParams`,
//! `FillUParams`; the velocity ghost fill (`fillu.wgsl`) against `grid::fill_velocity`; the max-speed
//! reduction (`speed.wgsl`) against `CpuFluid::max_speed`; the projection right-hand side
//! (`divergence.wgsl`) and the face correction (`correct.wgsl`) against the CPU formulas. GPU tests print `SKIPPED: no GPU adapter
//! (...)` without an adapter; `CDEMA_REQUIRE_GPU=1` makes that fail.

// Face loops index the CPU field, the GPU readback and per-component constants with one `c`.
#![allow(clippy::needless_range_loop)]

use std::mem::{offset_of, size_of};

use cdema::fluid::case::{Boundaries, BoxRegion, FluidSpec, Limiter};
use cdema::fluid::gpu::correct::CorrectParams;
use cdema::fluid::gpu::divergence::DivParams;
use cdema::fluid::gpu::fillu::FillUParams;
use cdema::fluid::gpu::harness::Kernels;
use cdema::fluid::gpu::momentum::{MomentumParams, StageParams};
use cdema::fluid::gpu::speed::SpeedParams;
use cdema::fluid::grid::Side;
use cdema::fluid::CpuFluid;
use cdema::gpu::GpuContext;

mod common;
use common::gpu::context;

#[test]
fn momentum_params_layout_matches_wgsl() {
    let src = cdema::shaders::assemble("fluid/momentum.wgsl").unwrap();
    let module = naga::front::wgsl::parse_str(&src).unwrap();
    let mut lay = naga::proc::Layouter::default();
    lay.update(module.to_ctx()).unwrap();
    let (h, ty) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("Momentum")).unwrap();
    let naga::TypeInner::Struct { members, .. } = &ty.inner else { panic!("Momentum") };
    assert_eq!(lay[h].size as usize, size_of::<MomentumParams>());
    for (f, off) in [
        ("n", offset_of!(MomentumParams, n)),
        ("fd", offset_of!(MomentumParams, fd)),
        ("axes", offset_of!(MomentumParams, axes)),
        ("par", offset_of!(MomentumParams, par)),
        ("phase", offset_of!(MomentumParams, phase)),
    ] {
        let m = members.iter().find(|m| m.name.as_deref() == Some(f)).expect(f);
        assert_eq!(m.offset as usize, off, "Momentum.{f}");
    }
    let (h, _) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("Stage")).unwrap();
    assert_eq!(lay[h].size as usize, size_of::<StageParams>());
    let src = cdema::shaders::assemble("fluid/speed.wgsl").unwrap();
    let module = naga::front::wgsl::parse_str(&src).unwrap();
    let mut lay = naga::proc::Layouter::default();
    lay.update(module.to_ctx()).unwrap();
    let (h, ty) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("Speed")).unwrap();
    let naga::TypeInner::Struct { members, .. } = &ty.inner else { panic!("Speed") };
    assert_eq!(lay[h].size as usize, size_of::<SpeedParams>());
    for (f, off) in [("n", offset_of!(SpeedParams, n)), ("fd", offset_of!(SpeedParams, fd))] {
        let m = members.iter().find(|m| m.name.as_deref() == Some(f)).expect(f);
        assert_eq!(m.offset as usize, off, "Speed.{f}");
    }
    let src = cdema::shaders::assemble("fluid/divergence.wgsl").unwrap();
    let module = naga::front::wgsl::parse_str(&src).unwrap();
    let mut lay = naga::proc::Layouter::default();
    lay.update(module.to_ctx()).unwrap();
    let (h, ty) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("Div")).unwrap();
    let naga::TypeInner::Struct { members, .. } = &ty.inner else { panic!("Div") };
    assert_eq!(lay[h].size as usize, size_of::<DivParams>());
    for (f, off) in
        [("n", offset_of!(DivParams, n)), ("axes", offset_of!(DivParams, axes)), ("par", offset_of!(DivParams, par))]
    {
        let m = members.iter().find(|m| m.name.as_deref() == Some(f)).expect(f);
        assert_eq!(m.offset as usize, off, "Div.{f}");
    }
    let src = cdema::shaders::assemble("fluid/correct.wgsl").unwrap();
    let module = naga::front::wgsl::parse_str(&src).unwrap();
    let mut lay = naga::proc::Layouter::default();
    lay.update(module.to_ctx()).unwrap();
    let (h, ty) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("Correct")).unwrap();
    let naga::TypeInner::Struct { members, .. } = &ty.inner else { panic!("Correct") };
    assert_eq!(lay[h].size as usize, size_of::<CorrectParams>());
    for (f, off) in [
        ("n", offset_of!(CorrectParams, n)),
        ("fd", offset_of!(CorrectParams, fd)),
        ("par", offset_of!(CorrectParams, par)),
    ] {
        let m = members.iter().find(|m| m.name.as_deref() == Some(f)).expect(f);
        assert_eq!(m.offset as usize, off, "Correct.{f}");
    }
    let src = cdema::shaders::assemble("fluid/fillu.wgsl").unwrap();
    let module = naga::front::wgsl::parse_str(&src).unwrap();
    let mut lay = naga::proc::Layouter::default();
    lay.update(module.to_ctx()).unwrap();
    let (h, ty) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("FillU")).unwrap();
    let naga::TypeInner::Struct { members, .. } = &ty.inner else { panic!("FillU") };
    assert_eq!(lay[h].size as usize, size_of::<FillUParams>());
    for (f, off) in [
        ("np", offset_of!(FillUParams, np)),
        ("n", offset_of!(FillUParams, n)),
        ("sides", offset_of!(FillUParams, sides)),
        ("vel", offset_of!(FillUParams, vel)),
        ("par", offset_of!(FillUParams, par)),
    ] {
        let m = members.iter().find(|m| m.name.as_deref() == Some(f)).expect(f);
        assert_eq!(m.offset as usize, off, "FillU.{f}");
    }
}

/// Advance `spec` `steps` CPU steps, then compare F on both backends. Returns
/// (max |ΔF| / max |F − g|, max |F − g|) over all updated faces.
fn compare(ctx: &GpuContext, spec: &FluidSpec, steps: usize) -> (f64, f64) {
    let mut f = CpuFluid::new(spec).unwrap();
    for _ in 0..steps {
        f.step().unwrap();
    }
    let cpu = f.momentum_rhs();
    let gm = Kernels::new(ctx, &f).unwrap();
    let g1 = gm.rhs(ctx, &f.phi, &f.u).unwrap();
    let g2 = gm.rhs(ctx, &f.phi, &f.u).unwrap();
    assert!(g1 == g2, "GPU momentum rhs is not deterministic");
    let (mut diff, mut range) = (0.0f64, 0.0f64);
    for c in 0..3 {
        assert_eq!(cpu[c].data.len(), g1[c].len());
        for (x, &y) in cpu[c].data.iter().zip(&g1[c]) {
            diff = diff.max((x - y as f64).abs());
            if *x != 0.0 {
                range = range.max((x - spec.gravity[c]).abs());
            }
        }
    }
    (diff / range, range)
}

fn dam_spec(n: [usize; 3], per_a: usize, periodic_y: bool) -> FluidSpec {
    let a: f64 = 0.05715;
    let h = a / per_a as f64;
    let mut b = Boundaries::all(Side::NoSlip);
    if periodic_y {
        b.y_min = Side::Periodic;
        b.y_max = Side::Periodic;
    }
    let mut spec = FluidSpec::new(n, h, b, 1.0);
    let ymax = if periodic_y { h } else { n[1] as f64 * h };
    spec.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [a, ymax, 2.0 * a] }];
    spec
}

/// 2-D dam break 40 × 1 × 20 after 30 CPU steps: F within 1e-4 of the non-gravity range.
#[test]
fn gpu_momentum_matches_cpu_on_2d_dam_break() {
    let Some(ctx) = context() else { return };
    let spec = dam_spec([40, 1, 20], 8, true);
    let (rel, range) = compare(&ctx, &spec, 30);
    println!("2-D dam break 40x1x20, 30 steps: max |F_gpu - F_cpu| / max |F - g| = {rel:.2e} (max |F - g| {range:.3e} m/s^2)");
    assert!(range > 1.0, "the flow should be moving: {range}");
    assert!(rel < 1e-4, "{rel}");
}

/// 3-D dam break 16 × 8 × 8 (walls everywhere, all three axes active) after 10 CPU
/// steps, each limiter.
#[test]
fn gpu_momentum_matches_cpu_in_3d_every_limiter() {
    let Some(ctx) = context() else { return };
    for lim in [Limiter::VanLeer, Limiter::Minmod, Limiter::None] {
        let mut spec = dam_spec([16, 8, 8], 4, false);
        spec.water_boxes[0].max[1] = 0.5 * 8.0 * spec.cell_size;
        spec.advection.limiter = lim;
        let (rel, range) = compare(&ctx, &spec, 10);
        println!("3-D dam break 16x8x8, 10 steps, {lim:?}: max |dF| / max |F - g| = {rel:.2e} (max |F - g| {range:.3e})");
        assert!(range > 0.1, "{range}");
        assert!(rel < 1e-4, "{lim:?}: {rel}");
    }
}

/// RK stage combination on the GPU (`stage`) against u + Δt F (stage 1) and
/// ½uⁿ + ½(u + Δt F) (stage 2) from the CPU F, on the interior faces of the 2-D dam break
/// after 30 steps (uⁿ: the velocity one step earlier).
#[test]
fn gpu_predictor_stages_match_cpu() {
    let Some(ctx) = context() else { return };
    let spec = dam_spec([40, 1, 20], 8, true);
    let mut f = CpuFluid::new(&spec).unwrap();
    for _ in 0..29 {
        f.step().unwrap();
    }
    let base = f.u.clone();
    f.step().unwrap();
    let dt = f.stable_dt();
    let fc = f.momentum_rhs();
    let gm = Kernels::new(&ctx, &f).unwrap();
    for stage in [1, 2] {
        let b = if stage == 2 { Some(&base) } else { None };
        let g1 = gm.predict(&ctx, &f.phi, &f.u, b, dt).unwrap();
        let g2 = gm.predict(&ctx, &f.phi, &f.u, b, dt).unwrap();
        assert!(g1 == g2, "GPU predictor is not deterministic");
        let (mut diff, mut range) = (0.0f64, 0.0f64);
        for c in 0..3 {
            let d = f.grid.face_dims(c);
            let u = &f.u[c];
            for k in 0..d[2] as isize {
                for j in 0..d[1] as isize {
                    for i in 0..d[0] as isize {
                        let p = u.id(i, j, k);
                        let upd = f.grid.face_updated(c, [i, j, k]);
                        let v = u.data[p] + dt * fc[c].data[p];
                        let want = match (stage, upd) {
                            (1, true) => v,
                            (1, false) => u.data[p],
                            (_, true) => 0.5 * base[c].data[p] + 0.5 * v,
                            (_, false) => base[c].data[p],
                        };
                        diff = diff.max((want - g1[c][p] as f64).abs());
                        range = range.max(want.abs());
                    }
                }
            }
        }
        println!("predictor stage {stage}, dt {dt:.3e} s: max |du| / max |u| = {:.2e} (max |u| {range:.3e} m/s)", diff / range);
        assert!(range > 0.05, "{range}");
        assert!(diff / range < 1e-5, "stage {stage}: {}", diff / range);
    }
}

/// Max-speed reduction (`speed.wgsl`) on the velocity buffers of the harness: exactly the
/// f32 rounding of the CPU's max |u_c| (rounding is monotone, so the max commutes with it), on
/// the 2-D and the 3-D dam break, twice.
#[test]
fn gpu_max_speed_equals_cpu_rounded() {
    let Some(ctx) = context() else { return };
    for (spec, steps) in [(dam_spec([40, 1, 20], 8, true), 30), (dam_spec([16, 8, 8], 4, false), 10)] {
        let mut f = CpuFluid::new(&spec).unwrap();
        for _ in 0..steps {
            f.step().unwrap();
        }
        let gm = Kernels::new(&ctx, &f).unwrap();
        gm.upload_u(&ctx, &f.u);
        let a = gm.max_speed(&ctx).unwrap();
        let b = gm.max_speed(&ctx).unwrap();
        let cpu = f.max_speed();
        println!("{:?}: max speed CPU {cpu:?}, GPU {a:?}", spec.cells);
        assert_eq!(a, b);
        for c in 0..3 {
            assert_eq!(a[c], cpu[c] as f32 as f64, "component {c}");
        }
        assert!(cpu[0] > 0.1 && cpu[2] > 0.1, "{cpu:?}");
    }
}

/// Projection right-hand side (`divergence.wgsl`) on the velocity buffers of the harness
/// against the CPU formula −(h/τ) Σ_a (u_a(+) − u_a(−)) (0 in blocked cells), both stages, on
/// the 2-D dam break (after 30 steps) and on the 3-D one with a solid block (after 10 steps).
#[test]
fn gpu_divergence_matches_cpu() {
    let Some(ctx) = context() else { return };
    let mut s3 = dam_spec([16, 8, 8], 4, false);
    let h3 = s3.cell_size;
    s3.solids = vec![BoxRegion { min: [10.0 * h3, 0.0, 0.0], max: [12.0 * h3, 8.0 * h3, 2.0 * h3] }];
    for (spec, steps) in [(dam_spec([40, 1, 20], 8, true), 30), (s3, 10)] {
        let mut f = CpuFluid::new(&spec).unwrap();
        for _ in 0..steps {
            f.step().unwrap();
        }
        let dt = f.stable_dt();
        let g = &f.grid;
        let n = g.n;
        let gm = Kernels::new(&ctx, &f).unwrap();
        gm.upload_u(&ctx, &f.u);
        for (stage, tau) in [(0, dt), (1, 0.5 * dt)] {
            let a = gm.divergence(&ctx, dt, stage).unwrap();
            let b = gm.divergence(&ctx, dt, stage).unwrap();
            assert!(a == b, "GPU divergence is not deterministic");
            let (mut diff, mut range, mut blocked) = (0.0f64, 0.0f64, 0usize);
            for k in 0..n[2] {
                for j in 0..n[1] {
                    for i in 0..n[0] {
                        let c = g.cell_index(i, j, k);
                        let mut want = 0.0;
                        if g.solid[c] >= 0.5 {
                            blocked += 1;
                            assert_eq!(a[c], 0.0);
                        } else {
                            let mut out = 0.0;
                            for (ax, u) in f.u.iter().enumerate() {
                                if n[ax] == 1 && g.periodic(ax) {
                                    continue;
                                }
                                let id = u.id(i as isize, j as isize, k as isize);
                                out += u.data[id + u.stride(ax)] - u.data[id];
                            }
                            want = -(g.h / tau) * out;
                        }
                        diff = diff.max((want - a[c] as f64).abs());
                        // scale: the face velocities' own size, h/τ · max|u|
                        let t = (i as isize, j as isize, k as isize);
                        let umax = f.u.iter().map(|u| u.at(t.0, t.1, t.2).abs()).fold(0.0, f64::max);
                        range = range.max(g.h / tau * umax);
                    }
                }
            }
            let rel = diff / range;
            println!("{n:?} stage {stage}: max |b_gpu - b_cpu| / (h/tau max|u|) = {rel:.2e} ({blocked} blocked cells)");
            assert!(range > 0.0);
            assert!(diff / range < 1e-6, "{}", diff / range);
        }
    }
}

/// Face correction (`correct.wgsl`) against the CPU formula u_f −= (τ/h) w_f Δp with the fine
/// weights and pressure the CPU step left, both stages; 2-D dam break (y periodic) after 30
/// steps and a 3-D one with an outflow side at x_max after 10 steps.
#[test]
fn gpu_correction_matches_cpu() {
    let Some(ctx) = context() else { return };
    let mut s3 = dam_spec([16, 8, 8], 4, false);
    s3.boundaries.x_max = Side::Outflow;
    for (spec, steps) in [(dam_spec([40, 1, 20], 8, true), 30), (s3, 10)] {
        let mut f = CpuFluid::new(&spec).unwrap();
        for _ in 0..steps {
            f.step().unwrap();
        }
        let dt = f.stable_dt();
        let g = &f.grid;
        let n = g.n;
        let w = f.multigrid().levels[0].w.clone();
        let pf: Vec<f32> = f.p.iter().map(|&x| x as f32).collect();
        let gm = Kernels::new(&ctx, &f).unwrap();
        gm.set_pressure(&ctx, &pf);
        gm.set_weights(&ctx, &w).unwrap();
        for (stage, tau) in [(0, dt), (1, 0.5 * dt)] {
            let mut runs = Vec::new();
            for _ in 0..2 {
                gm.upload_u(&ctx, &f.u);
                gm.correct(&ctx, dt, stage).unwrap();
                runs.push(gm.read_u(&ctx).unwrap());
            }
            assert!(runs[0] == runs[1], "GPU correction is not deterministic");
            let (mut diff, mut range, mut corr) = (0.0f64, 0.0f64, 0.0f64);
            for a in 0..3 {
                let d = g.face_dims(a);
                let na = n[a];
                for k in 0..d[2] {
                    for j in 0..d[1] {
                        for i in 0..d[0] {
                            let t = [i, j, k];
                            let wf = w[a][(k * d[1] + j) * d[0] + i];
                            let cell = |x: usize| {
                                let mut q = t;
                                q[a] = x;
                                (q[2] * n[1] + q[1]) * n[0] + q[0]
                            };
                            let fa = t[a];
                            let dp = if wf == 0.0 {
                                0.0
                            } else if g.periodic(a) {
                                let r = if fa == na { 0 } else { fa };
                                let l = if r == 0 { na - 1 } else { r - 1 };
                                f.p[cell(r)] - f.p[cell(l)]
                            } else if fa == 0 {
                                2.0 * f.p[cell(0)]
                            } else if fa == na {
                                -2.0 * f.p[cell(na - 1)]
                            } else {
                                f.p[cell(fa)] - f.p[cell(fa - 1)]
                            };
                            let id = f.u[a].id(i as isize, j as isize, k as isize);
                            let du = tau / g.h * wf * dp;
                            let want = f.u[a].data[id] - du;
                            diff = diff.max((want - runs[0][a][id] as f64).abs());
                            range = range.max(want.abs());
                            corr = corr.max(du.abs());
                        }
                    }
                }
            }
            let rel = diff / range;
            println!("{n:?} stage {stage}: max |u_gpu - u_cpu| / max |u| = {rel:.2e} (max |u| {range:.3e}, max correction {corr:.3e} m/s)");
            assert!(corr > 1e-3, "{corr}");
            assert!(rel < 1e-5, "{rel}");
        }
    }
}

/// Velocity ghost fill (`fillu.wgsl`) against `grid::fill_velocity` from the same input with
/// scrambled ghosts: the 2-D dam break after 30 steps (no-slip, y periodic) and a 3-D box
/// with every side kind (inflow with depth at x_min, outflow at x_max, free-slip y_min,
/// moving y_max and z_max, no-slip z_min) and a smooth velocity field.
#[test]
fn gpu_velocity_fill_matches_cpu() {
    let Some(ctx) = context() else { return };
    let mut f2 = CpuFluid::new(&dam_spec([40, 1, 20], 8, true)).unwrap();
    for _ in 0..30 {
        f2.step().unwrap();
    }
    let h = 0.01;
    let b = Boundaries {
        // depth off the cell-centre and face heights (a tie there is decided by rounding)
        x_min: Side::Inflow { velocity: [0.3, 0.1, 0.05], depth: 0.042 },
        x_max: Side::Outflow,
        y_min: Side::FreeSlip,
        y_max: Side::Moving { velocity: [0.2, 0.0, -0.1] },
        z_min: Side::NoSlip,
        z_max: Side::Moving { velocity: [0.5, 0.25, 0.0] },
    };
    let s3 = FluidSpec::new([10, 7, 9], h, b, 1.0);
    let mut f3 = CpuFluid::new(&s3).unwrap();
    f3.set_velocity(|c, x| (c as f64 + 1.0) * (3.0 * x[0] + 7.0 * x[1] * x[1] - 5.0 * x[2]).sin());
    for f in [&f2, &f3] {
        let g = &f.grid;
        let mut input = f.u.clone();
        for c in 0..3 {
            let d = g.face_dims(c);
            let u = &mut input[c];
            let gh = cdema::fluid::grid::G as isize;
            for k in -gh..d[2] as isize + gh {
                for j in -gh..d[1] as isize + gh {
                    for i in -gh..d[0] as isize + gh {
                        let ghost = [i, j, k].iter().zip(&d).any(|(&x, &m)| x < 0 || x >= m as isize);
                        if ghost {
                            let id = u.id(i, j, k);
                            u.data[id] = 1000.0 + (i * 7 + j * 3 + k) as f64;
                        }
                    }
                }
            }
        }
        let mut want = input.clone();
        cdema::fluid::grid::fill_velocity(g, &mut want);
        let gm = Kernels::new(&ctx, f).unwrap();
        let mut runs = Vec::new();
        for _ in 0..2 {
            gm.upload_u(&ctx, &input);
            gm.fill_velocity(&ctx).unwrap();
            runs.push(gm.read_u(&ctx).unwrap());
        }
        assert!(runs[0] == runs[1], "GPU velocity fill is not deterministic");
        let (mut diff, mut range) = (0.0f64, 0.0f64);
        for c in 0..3 {
            for (x, &y) in want[c].data.iter().zip(&runs[0][c]) {
                diff = diff.max((x - y as f64).abs());
                range = range.max(x.abs());
            }
        }
        println!("{:?}: max |u_gpu - u_cpu| over all padded faces = {:.2e} (max |u| {range:.3e})", g.n, diff);
        assert!(range < 100.0, "ghosts left unfilled: {range}");
        assert!(diff <= 1e-6 * range, "{diff}");
    }
}
