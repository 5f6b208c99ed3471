//! `cdema compare` on DEM cases: field-by-field differences between two snapshots of the same
//! scene (the CPU and the GPU after the same steps), against tolerances.

use std::fmt;

use crate::backend::Snapshot;
use crate::dem::energy::{energy_scale, totals, wall_accounts};
use crate::dem::types::kahan_value;
use crate::scene::Scene;

// Tolerances of `cdema compare` (tuning record, `tests/gpu_vs_cpu_pour.rs`, lavapipe vs the
// CPU path, 1000-sphere pour): the two backends start bit-identical and differ by one-ulp
// rounding (fused multiply-adds, sqrt) that collisions amplify, about ×500 per 1000 steps once
// the pour is in contact: after 1000 steps max |Δx| = 7e-6 r_min, max |Δv| = 6e-6 v_max,
// max |Δω| = 1e-4 of the ω scale; after 2000 steps 3.8e-3 r_min, 6.6e-3 v_max (RMS 3.7e-4)
// and 1.1e-2 of the ω scale, one contact of 48 differs (a pair a rounding away from
// touching), and the energy accounts agree to 7e-6 of the contact work. The bounds below
// hold 2000 steps of that pour with margins of 2 (contacts), 2.6 (x), 4.5 (ω) and 7.6 (v);
// longer runs of chaotic scenes are compared by their energies.

/// Position tolerance, as a fraction of the smallest radius.
pub const POS_TOL_REL_RMIN: f64 = 1e-2;
/// Velocity tolerance, as a fraction of the largest speed (a sphere mid-collision changes
/// speed by O(1) of v_max within ~20 steps, so a rounding-level shift of its contact time shows
/// up here first).
pub const VEL_TOL_REL_VMAX: f64 = 5e-2;
/// Angular-velocity tolerance, as a fraction of max(largest |ω|, largest speed / smallest
/// radius): stick–slip switches amplify rounding in ω more than in v.
pub const OMEGA_TOL_REL: f64 = 5e-2;
/// Energy tolerance: per-sphere and per-wall accounts as a fraction of the total contact work,
/// system energies as a fraction of max(energy scale, |contact work|).
pub const ENERGY_TOL_REL: f64 = 1e-2;
/// Total contact count: allowed difference as a fraction of the larger total, at least
/// `CONTACT_TOTAL_TOL_MIN` (pairs a rounding away from touching).
pub const CONTACT_TOTAL_TOL_REL: f64 = 0.01;
pub const CONTACT_TOTAL_TOL_MIN: f64 = 2.0;

/// One compared quantity.
#[derive(Clone, Debug)]
pub struct CompareRow {
    pub field: String,
    /// Unit of the differences ("m", "m/s", …).
    pub unit: &'static str,
    /// Largest absolute difference (vector fields: Euclidean norm per sphere).
    pub max_abs: f64,
    /// Root mean square of the differences.
    pub rms: f64,
    /// Allowed `max_abs`; `None` for rows shown for information only.
    pub tol: Option<f64>,
    /// How the tolerance was derived, e.g. "1e-3·r_min".
    pub tol_rule: String,
}

impl CompareRow {
    pub fn pass(&self) -> bool {
        match self.tol {
            Some(t) => self.max_abs <= t,
            None => true,
        }
    }
}

/// Field-by-field differences between two snapshots of the same scene.
#[derive(Clone, Debug, Default)]
pub struct CompareReport {
    pub rows: Vec<CompareRow>,
}

impl CompareReport {
    /// True when every row is within its tolerance.
    pub fn pass(&self) -> bool {
        self.rows.iter().all(CompareRow::pass)
    }
    pub fn row(&self, field: &str) -> Option<&CompareRow> {
        self.rows.iter().find(|r| r.field == field)
    }
}

impl fmt::Display for CompareReport {
    /// A table: field, max |Δ|, RMS Δ, tolerance and its rule, verdict.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:<28} {:>11} {:>11} {:>11}  {:<30} result",
            "field", "max |Δ|", "rms Δ", "tolerance", "rule"
        )?;
        for r in &self.rows {
            let tol = match r.tol {
                Some(t) => format!("{t:.3e}"),
                None => "-".into(),
            };
            let verdict = match (r.tol, r.pass()) {
                (None, _) => "info",
                (_, true) => "ok",
                (_, false) => "FAIL",
            };
            writeln!(
                f,
                "{:<28} {:>11.3e} {:>11.3e} {:>11}  {:<30} {verdict}",
                format!("{} [{}]", r.field, r.unit),
                r.max_abs,
                r.rms,
                tol,
                r.tol_rule
            )?;
        }
        Ok(())
    }
}

fn diff_stats(d: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut max, mut sq, mut n) = (0.0f64, 0.0f64, 0usize);
    for x in d {
        // NaN differences count as infinitely large.
        let x = if x.is_nan() { f64::INFINITY } else { x.abs() };
        max = max.max(x);
        sq += x * x;
        n += 1;
    }
    (max, if n > 0 { (sq / n as f64).sqrt() } else { 0.0 })
}

fn norm3_diff(a: &[f32; 4], b: &[f32; 4]) -> f64 {
    (0..3).map(|k| (a[k] as f64 - b[k] as f64).powi(2)).sum::<f64>().sqrt()
}

fn norm3(a: &[f32; 4]) -> f64 {
    (0..3).map(|k| (a[k] as f64).powi(2)).sum::<f64>().sqrt()
}

fn total_contacts(c: u32) -> u32 {
    (c & 0xffff) + (c >> 16)
}

/// Compare two snapshots of `scene` (typically CPU `a` and GPU `b` after the same steps).
pub fn compare_snapshots(scene: &Scene, a: &Snapshot, b: &Snapshot) -> CompareReport {
    let mut rows = Vec::new();
    let mut push = |field: &str, unit: &'static str, (max_abs, rms): (f64, f64), tol: Option<f64>, rule: String| {
        rows.push(CompareRow { field: field.into(), unit, max_abs, rms, tol, tol_rule: rule });
    };
    let step_d = a.step.abs_diff(b.step) as f64;
    push("step", "steps", (step_d, step_d), Some(0.0), "equal".into());
    let shape_ok = a.spheres.len() == b.spheres.len()
        && a.energy.len() == b.energy.len()
        && a.bodies.len() == b.bodies.len()
        && a.wall_hist.len() == b.wall_hist.len();
    if !shape_ok {
        let d = a.spheres.len().abs_diff(b.spheres.len()) as f64;
        push("array lengths", "items", (d.max(1.0), d.max(1.0)), Some(0.0), "equal".into());
        return CompareReport { rows };
    }

    let r_min = scene.min_radius();
    let r_min = if r_min.is_finite() && r_min > 0.0 { r_min } else { 1.0 };
    let v_max = a.spheres.iter().chain(&b.spheres).map(|s| norm3(&s.vel_m)).fold(0.0, f64::max);
    let w_max = a.spheres.iter().chain(&b.spheres).map(|s| norm3(&s.omega)).fold(0.0, f64::max);
    let ea = totals(scene, a);
    let eb = totals(scene, b);
    let work = ea.contact_work.abs().max(eb.contact_work.abs());
    let e_scale = energy_scale(scene, a).max(work);

    let pairs = || a.spheres.iter().zip(&b.spheres);
    push(
        "position",
        "m",
        diff_stats(pairs().map(|(x, y)| {
            let (a, b) = (x.position(), y.position());
            (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
        })),
        Some(POS_TOL_REL_RMIN * r_min),
        format!("{POS_TOL_REL_RMIN:e}·r_min"),
    );
    push(
        "velocity",
        "m/s",
        diff_stats(pairs().map(|(x, y)| norm3_diff(&x.vel_m, &y.vel_m))),
        Some(VEL_TOL_REL_VMAX * v_max),
        format!("{VEL_TOL_REL_VMAX:e}·v_max"),
    );
    push(
        "angular velocity",
        "rad/s",
        diff_stats(pairs().map(|(x, y)| norm3_diff(&x.omega, &y.omega))),
        Some(OMEGA_TOL_REL * w_max.max(v_max / r_min)),
        format!("{OMEGA_TOL_REL:e}·max(ω_max, v_max/r_min)"),
    );
    let epairs = || a.energy.iter().zip(&b.energy);
    push(
        "sphere energy account",
        "J",
        diff_stats(epairs().map(|(x, y)| kahan_value(x.acc) - kahan_value(y.acc))),
        Some(ENERGY_TOL_REL * work),
        format!("{ENERGY_TOL_REL:e}·|contact work|"),
    );
    push(
        "sphere elastic share",
        "J",
        diff_stats(epairs().map(|(x, y)| x.elastic as f64 - y.elastic as f64)),
        Some(ENERGY_TOL_REL * work),
        format!("{ENERGY_TOL_REL:e}·|contact work|"),
    );
    let wa = wall_accounts(scene, a);
    let wb = wall_accounts(scene, b);
    if !wa.is_empty() {
        push(
            "wall energy account",
            "J",
            diff_stats(wa.iter().zip(&wb).map(|(x, y)| x - y)),
            Some(ENERGY_TOL_REL * work),
            format!("{ENERGY_TOL_REL:e}·|contact work|"),
        );
    }
    push(
        "contacts per sphere",
        "count",
        diff_stats(epairs().map(|(x, y)| total_contacts(x.contacts) as f64 - total_contacts(y.contacts) as f64)),
        None,
        "shown only".into(),
    );
    let cd = ea.contacts.abs_diff(eb.contacts) as f64;
    push(
        "contacts total",
        "count",
        (cd, cd),
        Some((CONTACT_TOTAL_TOL_REL * ea.contacts.max(eb.contacts) as f64).floor().max(CONTACT_TOTAL_TOL_MIN)),
        format!("max({CONTACT_TOTAL_TOL_REL:e}·total, {CONTACT_TOTAL_TOL_MIN})"),
    );
    let sys = [
        ("kinetic energy", ea.kinetic, eb.kinetic),
        ("potential energy", ea.potential, eb.potential),
        ("elastic energy", ea.elastic, eb.elastic),
        ("dissipated energy", ea.dissipated, eb.dissipated),
        ("contact work", ea.contact_work, eb.contact_work),
    ];
    for (name, x, y) in sys {
        let d = (x - y).abs();
        push(name, "J", diff_stats(std::iter::once(d)), Some(ENERGY_TOL_REL * e_scale), format!("{ENERGY_TOL_REL:e}·max(scale, |work|)"));
    }
    CompareReport { rows }
}


#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::Backend;
    use crate::dem::cpu::CpuBackend;
    use crate::sim::dem::tests::scene;

    fn snapshot_after(scene: &Scene, threads: usize, steps: u64) -> Snapshot {
        let mut b = CpuBackend::new(scene, threads).unwrap();
        b.advance(steps).unwrap();
        b.snapshot().unwrap()
    }

    /// Same backend, thread counts 1 and 2: bit-identical (lib.rs "Determinism"), so every
    /// difference is zero and the comparison passes.
    #[test]
    fn compare_identical_runs_pass() {
        let scene = scene();
        let a = snapshot_after(&scene, 1, 300);
        let b = snapshot_after(&scene, 2, 300);
        let r = compare_snapshots(&scene, &a, &b);
        assert!(r.pass(), "{r}");
        for row in &r.rows {
            assert_eq!(row.max_abs, 0.0, "{r}");
        }
        assert!(r.row("contacts total").is_some());
        assert!(format!("{r}").contains("position [m]"));
    }

    #[test]
    fn compare_catches_each_field() {
        let scene = scene();
        let a = snapshot_after(&scene, 1, 300);
        let r_min = scene.min_radius() as f32;

        let mut b = a.clone();
        b.spheres[3].pos_r[1] += 2.0 * POS_TOL_REL_RMIN as f32 * r_min;
        let r = compare_snapshots(&scene, &a, &b);
        assert!(!r.pass() && !r.row("position").unwrap().pass(), "{r}");

        let mut b = a.clone();
        b.spheres[5].vel_m[2] = f32::NAN;
        let r = compare_snapshots(&scene, &a, &b);
        assert!(!r.row("velocity").unwrap().pass(), "NaN must fail: {r}");

        let mut b = a.clone();
        let work: f64 = totals(&scene, &a).contact_work;
        assert!(work > 0.0);
        b.energy[0].acc[0] += (0.05 * work) as f32;
        let r = compare_snapshots(&scene, &a, &b);
        assert!(!r.row("sphere energy account").unwrap().pass(), "{r}");

        let mut b = a.clone();
        b.step += 1;
        assert!(!compare_snapshots(&scene, &a, &b).pass());

        let mut b = a.clone();
        b.spheres.pop();
        assert!(!compare_snapshots(&scene, &a, &b).pass());
    }
}
