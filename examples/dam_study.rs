//! Dam-break (Martin & Moyce 1952) sensitivity study: not a check, a measurement tool. Prints, per variant, the front error against the experiment for several front
//! definitions. Variants come from `CDEMA_DAM_STUDY`, a `;`-separated list of
//! `key=value,key=value` sets (keys: `per_a`, `bed` = no_slip|free_slip, `beta`, `cfl`,
//! `limiter` = van_leer|minmod|none, `rho_air`, `walls` = no_slip|free_slip). Run with
//! `CDEMA_DAM_STUDY="per_a=16;beta=5" cargo run --release --example dam_study`.


use cdema::fluid::case::{Boundaries, BoxRegion, FluidSpec, Limiter};
use cdema::fluid::grid::Side;
use cdema::fluid::CpuFluid;

const A: f64 = 0.05715;

fn side(s: &str) -> Side {
    match s {
        "free_slip" => Side::FreeSlip,
        _ => Side::NoSlip,
    }
}

fn spec(kv: &[(String, String)]) -> (FluidSpec, String) {
    let get = |k: &str| kv.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone());
    let per_a: usize = get("per_a").and_then(|v| v.parse().ok()).unwrap_or(16);
    let h = A / per_a as f64;
    let mut b = Boundaries::all(side(&get("walls").unwrap_or_default()));
    b.y_min = Side::Periodic;
    b.y_max = Side::Periodic;
    if let Some(bed) = get("bed") {
        b.z_min = side(&bed);
    }
    let t_end = 3.0 / (2.0 * 9.81 / A).sqrt();
    let mut s = FluidSpec::new([5 * per_a, 1, 5 * per_a / 2], h, b, t_end);
    s.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [A, h, 2.0 * A] }];
    if let Some(v) = get("beta") {
        s.advection.thinc_beta = v.parse().unwrap();
    }
    if let Some(v) = get("cfl") {
        s.time.cfl = v.parse().unwrap();
    }
    if let Some(v) = get("limiter") {
        s.advection.limiter = match v.as_str() {
            "minmod" => Limiter::Minmod,
            "none" => Limiter::None,
            _ => Limiter::VanLeer,
        };
    }
    if let Some(v) = get("rho_air") {
        s.air.density = v.parse().unwrap();
    }
    let name = kv.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(",");
    (s, if name.is_empty() { "baseline".into() } else { name })
}

/// Front definitions, all in units of a:
/// 0 bottom-row φ = ½ crossing (the test's); 1 furthest φ = ½ crossing over all rows;
/// 2..=4 furthest column whose water height Σφh exceeds 0.01a, 0.05a, 0.1a (interpolated);
/// 5 furthest bottom cell with φ > 0.01 (its right face).
const DEFS: [&str; 6] = ["row0 phi=.5", "any row phi=.5", "H>0.01a", "H>0.05a", "H>0.1a", "row0 phi>.01"];

fn fronts(f: &CpuFluid) -> [f64; 7] {
    let n = f.grid.n;
    let h = f.grid.h;
    let cross = |k: usize| -> Option<f64> {
        let mut last = None;
        for i in 0..n[0] - 1 {
            let (a, b) = (f.phi.at(i as isize, 0, k as isize), f.phi.at(i as isize + 1, 0, k as isize));
            if a >= 0.5 && b < 0.5 {
                last = Some((i as f64 + 0.5 + (a - 0.5) / (a - b)) * h);
                if k == 0 {
                    break; // the test's definition: first crossing from the wall
                }
            }
        }
        last
    };
    let mut out = [0.0; 7];
    out[0] = cross(0).unwrap_or(n[0] as f64 * h);
    out[1] = (0..n[2]).filter_map(cross).fold(0.0, f64::max);
    let col: Vec<f64> =
        (0..n[0]).map(|i| (0..n[2]).map(|k| f.phi.at(i as isize, 0, k as isize)).sum::<f64>() * h).collect();
    for (d, eps) in [(2, 0.01), (3, 0.05), (4, 0.1)] {
        let th = eps * A;
        let mut x = 0.0;
        for i in 0..n[0] {
            if col[i] > th {
                x = if i + 1 < n[0] {
                    // interpolate between centres i and i+1
                    (i as f64 + 0.5 + (col[i] - th) / (col[i] - col[i + 1]).max(1e-300)).min(i as f64 + 1.5) * h
                } else {
                    n[0] as f64 * h
                };
            }
        }
        out[d] = x;
    }
    out[5] = (0..n[0]).filter(|&i| f.phi.at(i as isize, 0, 0) > 0.01).map(|i| (i + 1) as f64 * h).fold(0.0, f64::max);
    let mut out = out.map(|x| x / A);
    // residual column: water height Σφh in the wall column (i = 0), in units of the initial 2a
    out[6] = col[0] / (2.0 * A);
    out
}

fn interp(hist: &[(f64, [f64; 7])], tt: f64, d: usize) -> f64 {
    let Some(k) = hist.iter().position(|&(t, _)| t >= tt) else { return f64::NAN };
    if k == 0 {
        return hist[0].1[d];
    }
    let (ta, za) = (hist[k - 1].0, hist[k - 1].1[d]);
    let (tb, zb) = (hist[k].0, hist[k].1[d]);
    za + (zb - za) * (tt - ta) / (tb - ta)
}

fn main() {
    let list = std::env::var("CDEMA_DAM_STUDY").unwrap_or_default();
    let mm: Vec<(f64, f64)> = cdema::reference::martin_moyce_front().into_iter().filter(|&(t, _)| t <= 3.0).collect();
    let full = std::env::var("CDEMA_DAM_FULL").is_ok();
    for var in list.split(';') {
        let kv: Vec<(String, String)> = var
            .split(',')
            .filter(|s| s.contains('='))
            .map(|s| {
                let (a, b) = s.split_once('=').unwrap();
                (a.trim().to_string(), b.trim().to_string())
            })
            .collect();
        let (s, name) = spec(&kv);
        let tscale = (2.0 * 9.81 / A).sqrt();
        let mut f = CpuFluid::new(&s).unwrap();
        let v0 = f.water_volume();
        let mut hist = vec![(0.0, fronts(&f))];
        let t0 = std::time::Instant::now();
        while f.t < s.time.end - 1e-12 {
            f.step().unwrap();
            hist.push((f.t * tscale, fronts(&f)));
        }
        let dv = (f.water_volume() - v0).abs() / v0;
        println!(
            "== {name}: {}x{} cells, {} steps, {:.1} s, volume change {dv:.1e}",
            s.cells[0],
            s.cells[2],
            f.step,
            t0.elapsed().as_secs_f64()
        );
        let defs: Vec<usize> = if full { (0..6).collect() } else { vec![0] };
        print!("  {:>5} {:>5}", "T", "Z_MM");
        for &d in &defs {
            print!(" | {:>14}", DEFS[d]);
        }
        println!();
        let mut worst = [(0.0f64, 0.0f64); 6];
        for &(tt, z) in &mm {
            print!("  {tt:5.2} {z:5.2}");
            for &d in &defs {
                let zs = interp(&hist, tt, d);
                let e = (zs - z) / z;
                print!(" | {zs:5.2} {:+6.1} %", e * 100.0);
                if tt < 2.3 {
                    worst[d].0 = worst[d].0.max(e.abs());
                } else {
                    worst[d].1 = worst[d].1.max(e.abs());
                }
            }
            println!();
        }
        for &d in &defs {
            println!(
                "  {:>14}: max |err| T<2.3 {:5.1} %, 2.3<=T<=3 {:5.1} %",
                DEFS[d],
                worst[d].0 * 100.0,
                worst[d].1 * 100.0
            );
        }
        // best uniform time shift of the experiment (least squares over T in [0.8, 3]) for def 0
        let mut best = (f64::INFINITY, 0.0);
        for k in -60..=60 {
            let dt = k as f64 * 0.01;
            let mut e2 = 0.0;
            for &(tt, z) in mm.iter().filter(|&&(t, _)| t >= 0.8) {
                let ts = tt - dt;
                if ts <= 0.0 {
                    continue;
                }
                let zs = interp(&hist, ts, 0);
                if zs.is_nan() {
                    e2 = f64::INFINITY;
                }
                e2 += ((zs - z) / z).powi(2);
            }
            if e2 < best.0 {
                best = (e2, dt);
            }
        }
        let dt = best.1;
        let emax = mm
            .iter()
            .filter(|&&(t, _)| t - dt > 0.0)
            .map(|&(tt, z)| ((interp(&hist, tt - dt, 0) - z) / z).abs())
            .filter(|e| !e.is_nan())
            .fold(0.0, f64::max);
        println!(
            "  best-fit delay of the sim (T_sim = T_MM - {dt:+.2}) over T >= 0.8: max |err| {:.1} % (all points)",
            emax * 100.0
        );
        // front speed dZ/dT (def 0) against Ritter's 2
        let mut vmax: f64 = 0.0;
        let mut t = 0.5;
        while t + 0.25 <= 3.0 {
            let v = (interp(&hist, t + 0.25, 0) - interp(&hist, t, 0)) / 0.25;
            vmax = vmax.max(v);
            t += 0.25;
        }
        // residual column height against Martin & Moyce's n² = 2 height series (H = h/(2a) against
        // τ = t sqrt(g/a) = T/√2), as transcribed in a public plotting script (secondary source)
        let mm_h = [(0.56, 0.94), (0.77, 0.89), (0.93, 0.83), (1.08, 0.78), (1.28, 0.72), (1.46, 0.67), (1.66, 0.61), (1.84, 0.56), (2.00, 0.50)];
        let hs: Vec<String> = mm_h
            .iter()
            .map(|&(tau, hm)| {
                let hsim = interp(&hist, tau * 2f64.sqrt(), 6);
                format!("tau {tau:.2}: {hsim:.3} vs {hm:.2} ({:+.1} %)", (hsim - hm) / hm * 100.0)
            })
            .collect();
        println!("  residual column H = h/2a: {}", hs.join("; "));
        // the same two series with the simulation delayed by ΔT = 0.175 (the constant Lethe's
        // dam-break post-processing adds to its simulated T)
        let d = 0.175;
        let hmax = mm_h
            .iter()
            .map(|&(tau, hm)| ((interp(&hist, tau * 2f64.sqrt() - d, 6) - hm) / hm).abs())
            .fold(0.0, f64::max);
        let zmax = mm
            .iter()
            .map(|&(tt, z)| ((interp(&hist, tt - d, 0) - z) / z).abs())
            .fold(0.0, f64::max);
        let h0 = mm_h
            .iter()
            .map(|&(tau, hm)| ((interp(&hist, tau * 2f64.sqrt(), 6) - hm) / hm).abs())
            .fold(0.0, f64::max);
        println!(
            "  max |err| unshifted: H {:.1} %; sim delayed by dT = {d}: front {:.1} %, H {:.1} %",
            h0 * 100.0,
            zmax * 100.0,
            hmax * 100.0
        );
        let zsim: Vec<String> = [0.25, 0.5, 0.75, 1.0].iter().map(|&t| format!("{:.3}", interp(&hist, t, 0))).collect();
        println!("  max dZ/dT over 0.25-wide windows (Ritter bound 2): {vmax:.2}; Z at T=0.25,0.5,0.75,1: {}", zsim.join(", "));
    }
}
