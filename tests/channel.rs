//! The channel case end to end, CI-sized: `cases/channel_short.json` trimmed to a 0.2 m reach
//! (40 × 8 × 16 water cells, 400 bed spheres, a denser gravel feed) and run on the coupled
//! step, against conservation laws and the other backend:
//! * water: inflow − outflow − stored change within a bound (the VOF's own boundary fluxes);
//! * gravel: the net volume through x₀ equals the volume fed minus the gravel still upstream;
//! * abrasion: every concrete sphere's Σ ΔE_nm ≥ 0, and only spheres a gravel grain came within
//!   contact reach of have any; some abrasion happens (the test is not vacuous);
//! * the CLI writes the Fig. 7 files (abrasion_rate*.csv) with their header;
//! * GPU vs CPU on the same trimmed case.

mod common;

use std::path::Path;

use cdema::coupling::CpuCoupled;
use cdema::dem::types::{kahan_value, BODY_ACTIVE};
use cdema::scene::Scene;

use common::scenes::trimmed_channel_json as trimmed_json;

fn trimmed(end: f64) -> Scene {
    cdema::case::parse_str(&trimmed_json(end).to_string(), Path::new("channel_trimmed.json")).unwrap()
}

/// Volume of the active gravel bodies whose centre lies upstream of the plane x = `x0`, m³.
fn gravel_upstream(sc: &Scene, snap: &cdema::backend::Snapshot, gravel: usize, x0: f64) -> f64 {
    snap.bodies
        .iter()
        .zip(&sc.bodies)
        .filter(|(b, init)| {
            b.members[2] == BODY_ACTIVE && sc.spheres[init.first_sphere].material == gravel && b.position()[0] < x0
        })
        .map(|(_, init)| init.volume)
        .sum()
}

/// The trimmed channel on the CPU to 0.15 s, stepped here so that every coupled step's state is
/// seen:
/// * **Water balance.** What the VOF moved in and out through the grid's sides (the THINC
///   fluxes of the boundary faces, `CpuFluid::boundary_flux`) against the change of Σ φ h³.
///   They differ only by the VOF's divergence correction Σ φ_c ∇·u Δt and its clamps; φ moves
///   with the projected (imposed) field, |∇·u| ≤ 1e-4 1/s after a solve to 1e-6, so over the
///   run that is below 1e-4 × 0.15 s × the stored volume ≈ 1e-5 of it; measured 2.8e-10 of the
///   inflow (200 steps). Bound: 1e-7 of the inflow (a side left out of the count would be
///   ~0.8 of it).
/// * **Gravel through x₀.** Volume fed − net volume through x₀ = volume of the gravel still
///   upstream (nothing is removed upstream of x₀; the outflow is downstream): a count of the
///   same bodies' f64 volumes, so 1e-12 relative.
/// * **Abrasion.** Each concrete sphere's Σ ΔE_nm (its abrasion account) ≥ −1e-12 J (a
///   spring–dashpot pair's Σ f·Δv Δt is stored plus dissipated energy, never negative; the
///   slack is f32 rounding of the compensated account); a sphere with an account above 1e-12 J
///   must have had a gravel sphere within contact reach at one of the steps' states: centre
///   distance ≤ r_c + r_g + v_max Δt + skin (a grain moves at most v_max Δt between two
///   states); at least one sphere is abraded.
#[test]
fn trimmed_channel_balances_water_gravel_and_abrasion() {
    let t0 = std::time::Instant::now();
    let sc = trimmed(0.15);
    let gravel = sc.materials.iter().position(|m| m.name == "gravel").unwrap();
    let concrete = sc.concrete.as_ref().unwrap().material;
    let x0 = sc.passages[0].point[0];
    let mut c = CpuCoupled::new(&sc, 1).unwrap();
    let v0 = c.water_volume();
    let n = sc.spheres.len();
    let mut touched = vec![false; n];
    let mut steps = 0;
    let mut vmax: f64 = 0.0;
    loop {
        let snap = c.snapshot().unwrap();
        let dt = if steps == 0 { 0.0 } else { c.stats().dt };
        let reach_slack = vmax * dt + sc.neighbor.skin;
        let grains: Vec<_> = snap.spheres.iter().filter(|s| s.ids[2] != 0 && s.ids[1] as usize == gravel).collect();
        for g in &grains {
            let v = (0..3).map(|k| (g.vel_m[k] as f64).powi(2)).sum::<f64>().sqrt();
            vmax = vmax.max(v);
        }
        for (i, s) in snap.spheres.iter().enumerate().filter(|(_, s)| s.ids[1] as usize == concrete) {
            if touched[i] {
                continue;
            }
            let x = s.position();
            touched[i] = grains.iter().any(|g| {
                let y = g.position();
                let d = (0..3).map(|k| (x[k] - y[k]).powi(2)).sum::<f64>().sqrt();
                d <= s.pos_r[3] as f64 + g.pos_r[3] as f64 + reach_slack
            });
        }
        if c.time() >= 0.15 - 1e-12 {
            break;
        }
        c.step().unwrap();
        steps += 1;
    }
    let snap = c.snapshot().unwrap();
    // water
    let bf = c.fluid.boundary_flux;
    let stored = c.water_volume() - v0;
    let residual = bf.inward - bf.outward - stored;
    println!(
        "{steps} coupled steps to t = {:.3} s in {:.1} s: water in {:.6e} m³, out {:.6e} m³, stored change {:.6e} m³, residual {:.2e} ({:.2e} of the inflow)",
        c.time(),
        t0.elapsed().as_secs_f64(),
        bf.inward,
        bf.outward,
        stored,
        residual,
        residual.abs() / bf.inward
    );
    assert!(bf.inward > 0.1 * v0, "no water came in ({:e} m³)", bf.inward);
    assert!(bf.outward > 0.0, "no water went out");
    assert!(residual.abs() < 1e-7 * bf.inward, "water balance off by {residual:e} m³");
    // gravel
    let fl = cdema::dem::flow::flow(&sc, &snap);
    let through = fl.passages[0].net_m3;
    let upstream = gravel_upstream(&sc, &snap, gravel, x0);
    println!(
        "gravel: fed {:.4e} m³ ({} grains), net through x0 {through:.4e} m³ ({} forward, {} back), upstream {upstream:.4e} m³, removed {:.4e} m³",
        fl.inserted_m3, fl.bodies_inserted, fl.passages[0].forward_bodies, fl.passages[0].backward_bodies, fl.removed_m3
    );
    assert!(fl.passages[0].forward_bodies > 0, "no grain passed x0: the check would be empty");
    assert!(
        (fl.inserted_m3 - through - upstream).abs() <= 1e-12 * fl.inserted_m3,
        "fed {:e} − through {through:e} ≠ upstream {upstream:e}",
        fl.inserted_m3
    );
    // abrasion
    let mut abraded = 0;
    for (i, s) in snap.spheres.iter().enumerate().filter(|(_, s)| s.ids[1] as usize == concrete) {
        let e = kahan_value(snap.wear[i].abrasion);
        assert!(e >= -1e-12, "concrete sphere {i}: negative abrasion energy {e:e} J");
        if e > 1e-12 {
            abraded += 1;
            assert!(
                touched[i],
                "concrete sphere {i} at {:?} abraded ({e:e} J) but no grain came near it",
                s.position()
            );
        }
    }
    let touched_n = touched.iter().filter(|&&t| t).count();
    println!(
        "abrasion: {abraded} bed spheres abraded, {touched_n} within reach of a grain (max grain speed {vmax:.2} m/s)"
    );
    assert!(abraded > 0, "no abrasion: the check would be empty");
}

/// `cdema run` on the trimmed channel (3 coupled steps) writes the Fig. 7 files with their
/// header, the series columns and the summary section, and the water balance in the coupling
/// section.
#[test]
fn trimmed_channel_cli_writes_fig7_files() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("channel_cli");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("channel_trimmed.json");
    std::fs::write(&case, trimmed_json(0.1).to_string()).unwrap();
    let out = dir.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cdema"))
        .args(["run", case.to_str().unwrap(), "--backend", "cpu", "--steps", "3", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["abrasion_rate.csv", "abrasion_rate_history.csv"] {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(cdema::output::abrasion_rate::RATE_HEADER), "{f}");
        // 20 bed columns along x on the 1 cm map, every one covered.
        let rows: Vec<_> = lines.collect();
        assert!(rows.len() >= 20 && rows.len() % 20 == 0, "{f}: {} rows", rows.len());
    }
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let head = series.lines().next().unwrap();
    for c in cdema::output::abrasion_rate::SERIES_COLUMNS {
        assert!(head.split(',').any(|h| h == c), "series.csv lacks {c}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = &s["abrasion_rate"];
    assert_eq!(r["passage"], "x0");
    assert!((r["centre_y_m"].as_f64().unwrap() - 0.02).abs() < 1e-12);
    let wb = &s["coupling"]["water_balance"];
    assert!(wb["inflow_m3"].as_f64().unwrap() > 0.0, "{wb}");
}

/// GPU vs CPU on the trimmed channel to t = 0.035 s (the first grains enter at 0.02 s; bed, inflow,
/// outflow, tilted gravity): the same (Δt, n_sub) every step, gravel positions and velocities,
/// the water volume and the abrasion energy of the bed. The f32 fluid step differs from the
/// CPU's f64 one by ~1e-7 of its fields (tests/coupling_gpu.rs), the DEM by f32 rounding
/// through its contacts; bounds: grain positions 1e-5 of the smallest grain diameter and
/// velocities 1e-4 of the fastest grain's speed (≈ 20× what the clump test measures, the feed
/// adds impacts), water volume 1e-6 (10 f32 ulps of the sum); the water in and out through the
/// sides within 1e-5 of the CPU's (f32 fluxes of fields 1e-7 apart, summed per step in f32 and
/// over the steps in f64) and the GPU's own balance in − out − stored within 1e-5 of the inflow
/// (the f32 volume sum's rounding, ~1e-7 of the stored volume). Measured on lavapipe
/// (2026-12-17: 37 steps, 2 grains in): |Δx| 7.3e-7 d, |Δv| 1.8e-5 of 0.72 m/s, water volume
/// 1.7e-8, water in 2.3e-8 and out 6.7e-7 apart, GPU balance residual 3.1e-7 of the inflow,
/// every step the same (Δt, n_sub). No grain has touched the bed by then (ΣΔE = 0 on both): the abrasion
/// itself is checked on the CPU (above).
///
///
/// This test found THINC's sharp interface taking sides from rounding noise in the bed's
/// pore cells (every one partly filled, lattice cells with the same φ): after one step the
/// backends' water fractions were 6.6e-2 apart, all in the bed; `vof::THINC_GAMMA_EPS` (donor
/// flux where the neighbours differ by < 1e-4) brought the VOF of that step to the input's
/// 5.7e-4 (Σ|Δφ| in cells).
#[test]
fn trimmed_channel_gpu_matches_cpu() {
    let Some(ctx) = common::gpu::context() else { return };
    let sc = trimmed(0.1);
    let gravel = sc.materials.iter().position(|m| m.name == "gravel").unwrap();
    let mut cpu = CpuCoupled::new(&sc, 1).unwrap();
    let mut gpu = cdema::coupling::gpu::GpuCoupled::new(ctx, &sc).unwrap();
    let v0 = gpu.water_volume();
    // To t = 0.035 s: the first grains enter at 0.02 s.
    let mut step = 0;
    while cpu.time() < 0.035 {
        step += 1;
        let c = cpu.step().unwrap().clone();
        let g = gpu.step().unwrap().clone();
        assert_eq!((g.n_sub, g.dt), (c.n_sub, c.dt), "step {step}: the time step rule differs");
    }
    let (sg, scp) = (gpu.snapshot().unwrap(), cpu.snapshot().unwrap());
    let d_min =
        sc.spheres.iter().filter(|s| s.material == gravel).map(|s| 2.0 * s.radius).fold(f64::INFINITY, f64::min);
    let (mut dx, mut dv, mut vmax, mut grains) = (0.0f64, 0.0f64, 0.0f64, 0);
    for (k, (bg, bc)) in sg.bodies.iter().zip(&scp.bodies).enumerate() {
        if sc.spheres[sc.bodies[k].first_sphere].material != gravel {
            continue;
        }
        assert_eq!(bg.members[2], bc.members[2], "grain {k}: state differs");
        if bc.members[2] != BODY_ACTIVE {
            continue;
        }
        grains += 1;
        vmax = vmax.max((0..3).map(|c| (bc.vel[c] as f64).powi(2)).sum::<f64>().sqrt());
        dx = dx.max((0..3).map(|c| (bg.position()[c] - bc.position()[c]).abs()).fold(0.0, f64::max));
        dv = dv.max((0..3).map(|c| (bg.vel[c] - bc.vel[c]).abs() as f64).fold(0.0, f64::max));
    }
    let dvol = (gpu.water_volume() - cpu.water_volume()).abs() / cpu.water_volume();
    let e = |s: &cdema::backend::Snapshot| s.wear.iter().map(|w| kahan_value(w.abrasion)).sum::<f64>();
    let (eg, ec) = (e(&sg), e(&scp));
    println!(
        "{step} coupled steps to t = {:.4} s, {grains} grains active: GPU vs CPU |Δx| {:.2e} d, |Δv| {:.2e} of {vmax:.3} m/s, water volume {dvol:.2e}, bed ΣΔE GPU {eg:.4e} J CPU {ec:.4e} J",
        cpu.time(),
        dx / d_min,
        dv / vmax.max(1e-9)
    );
    // water in and out through the sides: the GPU's count against the CPU's, and its own balance
    let (bc, bg) = (cpu.fluid.boundary_flux, gpu.fluid.host.boundary_flux);
    let rel = |g: f64, c: f64| (g - c).abs() / c;
    let (d_in, d_out) = (rel(bg.inward, bc.inward), rel(bg.outward, bc.outward));
    let residual = (bg.inward - bg.outward - (gpu.water_volume() - v0)).abs() / bg.inward;
    println!(
        "water in GPU {:.6e} CPU {:.6e} m³ ({d_in:.2e}), out GPU {:.6e} CPU {:.6e} m³ ({d_out:.2e}); \
         GPU balance residual {residual:.2e} of the inflow",
        bg.inward, bc.inward, bg.outward, bc.outward
    );
    assert!(bc.inward > 0.0 && bc.outward > 0.0, "water must cross both open sides: {bc:?}");
    assert!(d_in < 1e-5 && d_out < 1e-5, "GPU boundary fluxes {bg:?} against the CPU's {bc:?}");
    assert!(residual < 1e-5, "GPU water balance off by {residual:e} of the inflow");
    assert!(grains > 0, "no grain entered: the comparison would be empty");
    assert!(dx < 1e-5 * d_min, "grain positions differ by {dx:e} m");
    assert!(dv < 1e-4 * vmax, "grain velocities differ by {dv:e} m/s");
    assert!(dvol < 1e-6, "water volume differs by {dvol:e}");
    assert!((eg - ec).abs() <= 1e-3 * ec.abs().max(1e-12), "bed abrasion energy GPU {eg:e} vs CPU {ec:e}");
}
