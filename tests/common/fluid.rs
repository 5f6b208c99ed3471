//! The closed-box Poisson problem of the pressure-solver scaling tests (CPU and GPU), and the
//! single-phase fluid of the analytic water tests.

use cdema::fluid::case::{BoxRegion, FluidSpec, Phase};
use cdema::fluid::mg::Multigrid;

/// Single-phase fluid of density `rho` and kinematic viscosity `nu` filling the grid, no gravity.
pub fn single_phase(spec: &mut FluidSpec, rho: f64, nu: f64) {
    let ph = Phase { density: rho, viscosity: nu * rho };
    spec.water = ph;
    spec.air = ph;
    spec.gravity = [0.0; 3];
    let n = spec.cells;
    let h = spec.cell_size;
    spec.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [n[0] as f64 * h, n[1] as f64 * h, n[2] as f64 * h] }];
}

/// Closed box of n³ cells with a smooth right-hand side; face weights 1 (`ratio` = 1) or 1/ρ_f
/// with water (ρ = 1000) below a tilted plane and air (ρ = 1000/ratio) above (scaled by 1000).
/// Returns the hierarchy (weights set), the fine weights per axis and b.
pub fn mg_problem(n: usize, ratio: f64) -> (Multigrid, [Vec<f64>; 3], Vec<f64>) {
    let dims = [n, n, n];
    let mut mg = Multigrid::new(dims, [false; 3], [[false; 2]; 3], 2);
    let w = [0, 1, 2].map(|a| {
        let mut d = dims;
        d[a] += 1;
        let mut w = vec![0.0; d[0] * d[1] * d[2]];
        for k in 0..d[2] {
            for j in 0..d[1] {
                for i in 0..d[0] {
                    let t = [i, j, k];
                    if t[a] > 0 && t[a] < n {
                        let rho = |c: [usize; 3]| {
                            let (x, z) = ((c[0] as f64 + 0.5) / n as f64, (c[2] as f64 + 0.5) / n as f64);
                            if z < 0.4 + 0.2 * x { 1000.0 } else { 1000.0 / ratio }
                        };
                        let mut m = t;
                        m[a] -= 1;
                        w[(k * d[1] + j) * d[0] + i] = 2.0 / (rho(t) + rho(m)) * 1000.0;
                    }
                }
            }
        }
        w
    });
    mg.set_weights(w.clone());
    let mut b = vec![0.0; n * n * n];
    let h = 1.0 / n as f64;
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let (x, y, z) = ((i as f64 + 0.5) * h, (j as f64 + 0.5) * h, (k as f64 + 0.5) * h);
                let pi = std::f64::consts::PI;
                b[(k * n + j) * n + i] = (pi * x).cos() * (2.0 * pi * y).cos() * (pi * z).cos() * h * h
                    + (x - 0.3) * h * h;
            }
        }
    }
    (mg, w, b)
}
