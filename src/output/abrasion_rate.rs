//! The paper's Fig. 7 (MODEL.md §2): the abrasion rate per unit sediment volume passed,
//! depth / (β × V(x₀)), along the channel centre line, and its history.
//!
//! * **Depth**: the abrasion-depth map of [`super::abrasion`] (already × β: β multiplies the
//!   abrasion), both measures (the volume depth and the paper's radius measure).
//! * **Volume passed**: V(x₀) = the net gravel volume through the case's first passage plane
//!   (`passages[0]`, e.g. x = 10 m in `cases/channel.json`), forward minus backward crossings,
//!   m³ of solid; × β it is the paper's "converted sediment volume passed" (91 m³ after 25 s).
//! * **Centre line**: the map rows whose y-range holds the centre y_c of the concrete's y
//!   extent (`Concrete::map_min`/`map_max`); when y_c lies on the edge between two rows (within
//!   1e-9 of a cell), both rows, weighted by the area the concrete covers in each cell. Column
//!   cells the concrete does not cover are left out.
//! * **Rate** = depth / (β V), in m of depth per m³ of converted sediment (1/m²); undefined
//!   (NaN in the CSV, `null` in summary.json) while no net volume has passed.
//!
//! Files (`cdema run`, scenes with concrete and at least one passage): [`RATE_CSV`] (the
//! profile at the last stop) and [`RATE_HISTORY_CSV`] (the profile at every frame stop and
//! the end, long format), both with the header [`RATE_HEADER`]; series.csv columns
//! [`SERIES_COLUMNS`] (the centre line's mean depth and mean rate at every row); the
//! `abrasion_rate` section of summary.json ([`RateSummary`]).

use std::fmt::Write as _;
use std::path::Path;

use super::abrasion::DepthMap;
use crate::error::{Error, Result};

/// The profile at the last stop.
pub const RATE_CSV: &str = "abrasion_rate.csv";
/// The profile at every frame stop and the end.
pub const RATE_HISTORY_CSV: &str = "abrasion_rate_history.csv";
/// Header of both CSV files: time, x of the cell centre, the centre line's y, the volume
/// depth, the radius-measure depth, V(x₀) × β, and the two rates.
pub const RATE_HEADER: &str = "t_s,x_m,y_m,depth_m,radius_depth_m,volume_beta_m3,rate_m_per_m3,radius_rate_m_per_m3";
/// series.csv columns: the centre line's mean depth (m) and mean depth / (β V) (m/m³).
pub const SERIES_COLUMNS: [&str; 2] = ["centre_depth_mean_m", "centre_rate_m_per_m3"];

/// Depth and rate along the centre line at one time.
#[derive(Clone, Debug, PartialEq)]
pub struct RateProfile {
    /// Simulated time, s.
    pub t: f64,
    /// y of the centre line, m.
    pub y: f64,
    /// V(x₀) × β, m³.
    pub volume_beta_m3: f64,
    /// Per covered map column along x: (x of the cell centre m, depth m, radius depth m).
    pub cells: Vec<(f64, f64, f64)>,
}

impl RateProfile {
    /// depth / (β V) for `depth` (m), or `None` while no net volume has passed.
    pub fn rate(&self, depth: f64) -> Option<f64> {
        (self.volume_beta_m3 > 0.0).then(|| depth / self.volume_beta_m3)
    }
    /// Mean depth over the centre line's cells, m (0 without cells).
    pub fn mean_depth(&self) -> f64 {
        if self.cells.is_empty() {
            return 0.0;
        }
        self.cells.iter().map(|c| c.1).sum::<f64>() / self.cells.len() as f64
    }
    /// Largest depth on the centre line, m.
    pub fn max_depth(&self) -> f64 {
        self.cells.iter().map(|c| c.1).fold(0.0, f64::max)
    }
    /// CSV rows (no header) of this profile: [`RATE_HEADER`]'s columns, shortest round-trip
    /// floats, `NaN` for an undefined rate.
    pub fn csv_rows(&self, out: &mut String) {
        let r = |d: f64| self.rate(d).unwrap_or(f64::NAN);
        for &(x, d, rd) in &self.cells {
            let _ = writeln!(out, "{},{x},{},{d},{rd},{},{},{}", self.t, self.y, self.volume_beta_m3, r(d), r(rd));
        }
    }
    /// The summary section for this profile.
    pub fn summary(&self, passage: &str) -> RateSummary {
        RateSummary {
            passage: passage.to_string(),
            centre_y_m: self.y,
            volume_beta_m3: self.volume_beta_m3,
            cells: self.cells.len() as u64,
            mean_depth_m: self.mean_depth(),
            max_depth_m: self.max_depth(),
            mean_rate_m_per_m3: self.rate(self.mean_depth()),
            max_rate_m_per_m3: self.rate(self.max_depth()),
        }
    }
}

/// The `abrasion_rate` section of summary.json (the last stop's profile).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RateSummary {
    /// The passage plane that counts V(x₀).
    pub passage: String,
    /// y of the centre line, m.
    pub centre_y_m: f64,
    /// V(x₀) × β, m³.
    pub volume_beta_m3: f64,
    /// Map cells along the centre line that the concrete covers.
    pub cells: u64,
    /// Mean and largest depth along the centre line, m.
    pub mean_depth_m: f64,
    pub max_depth_m: f64,
    /// mean_depth / (β V) and max_depth / (β V), m/m³; `null` while no net volume has passed.
    pub mean_rate_m_per_m3: Option<f64>,
    pub max_rate_m_per_m3: Option<f64>,
}

/// Map rows of the centre line at `y_c` (m) with their weights (1, or ½ each on a row edge).
fn centre_rows(map: &DepthMap, y_c: f64) -> Vec<usize> {
    if map.ny == 0 || map.cell <= 0.0 {
        return Vec::new();
    }
    let s = (y_c - map.y0) / map.cell;
    let j = s.floor();
    let on_edge = (s - s.round()).abs() < 1e-9;
    let rows: Vec<isize> = if on_edge { vec![s.round() as isize - 1, s.round() as isize] } else { vec![j as isize] };
    rows.into_iter().filter(|&j| j >= 0 && (j as usize) < map.ny).map(|j| j as usize).collect()
}

/// The profile of `map` along the centre line y = `y_c` (m) at time `t` (s), with `volume_m3`
/// the net gravel volume through x₀ (m³, not × β) and `beta` the acceleration factor β: per map
/// column the area-weighted mean depth over the centre rows' cells (cells with no concrete
/// left out).
pub fn centre_profile(map: &DepthMap, y_c: f64, volume_m3: f64, beta: f64, t: f64) -> RateProfile {
    let rows = centre_rows(map, y_c);
    let mut cells = Vec::new();
    for i in 0..map.nx {
        let (mut a, mut d, mut rd) = (0.0, 0.0, 0.0);
        for &j in &rows {
            let q = j * map.nx + i;
            a += map.area[q];
            d += map.depth[q] * map.area[q];
            rd += map.radius_depth[q] * map.area[q];
        }
        if a > 0.0 {
            cells.push((map.center(i, 0).0, d / a, rd / a));
        }
    }
    RateProfile { t, y: y_c, volume_beta_m3: volume_m3 * beta, cells }
}

/// The profile CSV: [`RATE_HEADER`] and `profiles`' rows, in order.
pub fn to_csv(profiles: &[RateProfile]) -> String {
    let mut s = format!("{RATE_HEADER}\n");
    for p in profiles {
        p.csv_rows(&mut s);
    }
    s
}

/// Write [`to_csv`] of `profiles` to `path`.
pub fn write_csv(path: &Path, profiles: &[RateProfile]) -> Result<()> {
    std::fs::write(path, to_csv(profiles)).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 × 4 map of 1 cm cells from (0, 0), depth = 1e-3 (i + 1) · (j + 1) m, full cover
    /// except cell (2, 1).
    fn map() -> DepthMap {
        let (nx, ny) = (4, 4);
        let mut depth = Vec::new();
        let mut area = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                depth.push(1e-3 * (i + 1) as f64 * (j + 1) as f64);
                area.push(if (i, j) == (2, 1) { 0.0 } else { 1e-4 });
            }
        }
        DepthMap {
            nx,
            ny,
            cell: 0.01,
            x0: 0.0,
            y0: 0.0,
            radius_depth: depth.iter().map(|d| 2.0 * d).collect(),
            depth,
            area,
            max: 0.016,
            mean: 0.0,
        }
    }

    /// y_c = 2 cm lies on the edge of rows 1 and 2: both rows, area-weighted; the cell (2, 1)
    /// without concrete drops out of its column's mean; rate = depth / (β V).
    #[test]
    fn centre_line_on_a_row_edge_averages_both_rows() {
        let m = map();
        let p = centre_profile(&m, 0.02, 2e-6, 4800.0, 1.5);
        assert_eq!(p.cells.len(), 4);
        // column 0: rows 1, 2 → (2 + 3) · 1e-3 / 2
        assert!((p.cells[0].1 - 2.5e-3).abs() < 1e-15);
        // column 2: only row 2 covered → 3 · 3 · 1e-3
        assert!((p.cells[2].1 - 9e-3).abs() < 1e-15);
        assert!((p.cells[2].2 - 18e-3).abs() < 1e-15);
        assert!((p.cells[1].0 - 0.015).abs() < 1e-15);
        let vb = 2e-6 * 4800.0;
        assert!((p.rate(p.cells[0].1).unwrap() - 2.5e-3 / vb).abs() < 1e-12);
        let s = p.summary("x0");
        assert_eq!(s.cells, 4);
        // column 3: (4 · 2 + 4 · 3) · 1e-3 / 2
        assert!((s.max_depth_m - 1.0e-2).abs() < 1e-15);
    }

    /// Inside a row: that row only; no volume passed: rate undefined (NaN in the CSV).
    #[test]
    fn centre_line_inside_a_row_and_no_volume() {
        let m = map();
        let p = centre_profile(&m, 0.035, 0.0, 4800.0, 0.0);
        assert!((p.cells[3].1 - 16e-3).abs() < 1e-15);
        assert_eq!(p.rate(1.0), None);
        assert_eq!(p.summary("x0").mean_rate_m_per_m3, None);
        let csv = to_csv(&[p]);
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some(RATE_HEADER));
        let row: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(row.len(), RATE_HEADER.split(',').count());
        assert_eq!(row[6], "NaN");
    }
}
