//! Abrasion outputs (MODEL.md §2): the abrasion-depth map of the concrete bed, its CSV and SVG
//! contour image, and the abraded volume.
//!
//! **Depth (MODEL.md §2, choice).** The map looks down the z axis (the bed faces +z). A
//! *lattice column* is the set of concrete spheres that share a lattice (x, y) position (their
//! initial centres agree within 10⁻⁶ r_c); its footprint is the square of side 2 r_c about that
//! position, the face of the cube its spheres occupy. The depth of a column is the abraded
//! volume of its spheres, Σ γ_f V with a plucked sphere (all bonds broken) counting its whole
//! V = 4/3 π r_c³, over the footprint area (2 r_c)². For a worn top sphere alone that is
//! (π/3) γ_f r_c, continuous in γ_f: at γ_f = 1 every bond of the sphere breaks (MODEL.md §2),
//! so it is plucked and counts V = γ_f V.
//!
//! A map cell reads the mean depth over the part of it the footprints cover, each column
//! weighted by the area it shares with the cell ([`DepthMap::area`]); so Σ depth · area over the
//! cells (= ∫ depth dA) is the abraded volume of the spheres whose footprint lies on the grid,
//! exactly up to rounding, whatever the cell size or the grid's offset. Columns of a case never
//! overlap (`src/case/concrete.rs` refuses regions whose lattices overlap in x–y without sharing
//! their columns); `depth_map` assumes it.
//!
//! **Radius measure (the paper's, literally).** [`DepthMap::radius_depth`]: per column, the
//! initial top (highest initial centre + r_c) minus the current top, read on the column's axis:
//! the highest current centre + (1 − γ_f) r_c over its spheres that are not plucked, or, with
//! all of them plucked, the column's initial bottom (lowest initial centre − r_c). It gives γ_f
//! r_c for a worn top sphere and jumps when a sphere is plucked; cells average it like the depth.
//!
//! Grid: cell (i, j) covers [x0 + i·cell, x0 + (i + 1)·cell] × [y0 + j·cell, …] over
//! `Concrete::map_min ..= map_max` (the last row/column may reach past `map_max` when the
//! extent is not a whole number of cells). `max` is the largest cell depth; `mean` the
//! area-weighted mean over the covered area (abraded volume / covered area; 0 when nothing is
//! covered).

use std::collections::HashMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

use crate::backend::Snapshot;
use crate::error::{Error, Result};
use crate::scene::Scene;

/// An abrasion-depth map. Cell (i, j) is entry `j * nx + i` and has its centre at
/// (x0 + (i + ½) cell, y0 + (j + ½) cell).
#[derive(Clone, Debug, PartialEq)]
pub struct DepthMap {
    pub nx: usize,
    pub ny: usize,
    /// Cell edge, m.
    pub cell: f64,
    /// Lower corner of the grid (not a cell centre), m.
    pub x0: f64,
    pub y0: f64,
    /// Abraded volume per unit area (MODEL.md §2), m, row-major in y (x fastest).
    pub depth: Vec<f64>,
    /// The paper's radius measure (initial minus current top on the column axes), m.
    pub radius_depth: Vec<f64>,
    /// Area of the cell the column footprints cover, m² (cell² inside the bed).
    pub area: Vec<f64>,
    /// m, largest depth (0 for an empty map).
    pub max: f64,
    /// m, area-weighted mean depth over the covered area.
    pub mean: f64,
}

/// Concrete sphere indices of the scene (empty without concrete).
fn concrete_spheres(scene: &Scene) -> Vec<usize> {
    match &scene.concrete {
        None => Vec::new(),
        Some(c) => (0..scene.spheres.len())
            .filter(|&k| scene.spheres[k].material == c.material)
            .collect(),
    }
}

/// One lattice column: its axis and what the depth measures need of its spheres.
#[derive(Clone, Debug)]
struct Column {
    /// Axis (x, y), m: the initial centre of its first sphere.
    xy: [f64; 2],
    /// Σ abraded volume of its spheres, m³.
    volume: f64,
    /// Highest initial top and lowest initial bottom, m.
    top0: f64,
    bottom0: f64,
    /// Highest current top of its spheres that are not plucked (−∞: none), m.
    top1: f64,
}

/// Group the concrete spheres into lattice columns by their initial (x, y), within `tol`.
/// `r`: the lattice radius r_c (cells of the lookup are 2 r_c wide).
fn columns(
    scene: &Scene,
    initial: &Snapshot,
    now: &Snapshot,
    gamma: &[f64],
    plucked: &[bool],
    r: f64,
) -> Vec<Column> {
    let d = 2.0 * r;
    let tol = 1e-6 * r;
    let key = |x: f64, y: f64| [(x / d).floor() as i64, (y / d).floor() as i64];
    let mut lookup: HashMap<[i64; 2], Vec<usize>> = HashMap::new();
    let mut cols: Vec<Column> = Vec::new();
    let v = 4.0 / 3.0 * PI * r.powi(3);
    for k in concrete_spheres(scene) {
        let p0 = initial.spheres[k].position();
        let kk = key(p0[0], p0[1]);
        let mut found = None;
        'search: for dy in -1..=1 {
            for dx in -1..=1 {
                for &c in lookup.get(&[kk[0] + dx, kk[1] + dy]).into_iter().flatten() {
                    let q = cols[c].xy;
                    if (q[0] - p0[0]).abs() < tol && (q[1] - p0[1]).abs() < tol {
                        found = Some(c);
                        break 'search;
                    }
                }
            }
        }
        let c = found.unwrap_or_else(|| {
            lookup.entry(kk).or_default().push(cols.len());
            cols.push(Column {
                xy: [p0[0], p0[1]],
                volume: 0.0,
                top0: f64::NEG_INFINITY,
                bottom0: f64::INFINITY,
                top1: f64::NEG_INFINITY,
            });
            cols.len() - 1
        });
        let col = &mut cols[c];
        let g = gamma[k].clamp(0.0, 1.0);
        col.volume += if plucked[k] { v } else { g * v };
        col.top0 = col.top0.max(p0[2] + r);
        col.bottom0 = col.bottom0.min(p0[2] - r);
        if !plucked[k] {
            col.top1 = col.top1.max(now.spheres[k].position()[2] + (1.0 - g) * r);
        }
    }
    cols
}

/// Apply `f(cell index, overlap area)` to every cell the square [c − h, c + h]² shares a
/// positive area with.
#[allow(clippy::too_many_arguments)]
fn footprint(
    nx: usize,
    ny: usize,
    x0: f64,
    y0: f64,
    cell: f64,
    c: [f64; 2],
    h: f64,
    mut f: impl FnMut(usize, f64),
) {
    let range = |lo: f64, hi: f64, o: f64, n: usize| {
        let a = ((lo - o) / cell).floor().max(0.0) as usize;
        let b = (((hi - o) / cell).ceil().max(0.0) as usize).min(n);
        a..b
    };
    let overlap = |lo: f64, hi: f64, a: f64, b: f64| (hi.min(b) - lo.max(a)).max(0.0);
    let (xl, xh, yl, yh) = (c[0] - h, c[0] + h, c[1] - h, c[1] + h);
    for j in range(yl, yh, y0, ny) {
        let oy = overlap(yl, yh, y0 + j as f64 * cell, y0 + (j + 1) as f64 * cell);
        for i in range(xl, xh, x0, nx) {
            let a = overlap(xl, xh, x0 + i as f64 * cell, x0 + (i + 1) as f64 * cell) * oy;
            if a > 0.0 {
                f(j * nx + i, a);
            }
        }
    }
}

/// The abrasion-depth map between the `initial` and the `now` snapshot. `gamma`: γ_f per scene
/// sphere (0 for non-concrete ones); `plucked`: per scene sphere, true for concrete spheres that
/// no longer count (all bonds broken). Both have one entry per sphere.
pub fn depth_map(
    scene: &Scene,
    initial: &Snapshot,
    now: &Snapshot,
    gamma: &[f64],
    plucked: &[bool],
) -> DepthMap {
    let n = scene.spheres.len();
    assert_eq!(
        gamma.len(),
        n,
        "depth_map: gamma needs one value per sphere"
    );
    assert_eq!(
        plucked.len(),
        n,
        "depth_map: plucked needs one value per sphere"
    );
    let Some(c) = &scene.concrete else {
        return DepthMap {
            nx: 0,
            ny: 0,
            cell: 0.0,
            x0: 0.0,
            y0: 0.0,
            depth: Vec::new(),
            radius_depth: Vec::new(),
            area: Vec::new(),
            max: 0.0,
            mean: 0.0,
        };
    };
    let cell = c.map_cell;
    let count = |a: f64, b: f64| (((b - a) / cell) * (1.0 - 1e-9)).ceil().max(1.0) as usize;
    let (nx, ny) = (
        count(c.map_min[0], c.map_max[0]),
        count(c.map_min[1], c.map_max[1]),
    );
    let (x0, y0) = (c.map_min[0], c.map_min[1]);
    let cells = nx * ny;
    let r = c.radius;
    let face = (2.0 * r) * (2.0 * r);
    // ∫ over each cell of the depth and of the radius measure, m³, and the covered area, m².
    let mut vol = vec![0.0; cells];
    let mut rad = vec![0.0; cells];
    let mut area = vec![0.0; cells];
    for col in columns(scene, initial, now, gamma, plucked, r) {
        let top1 = if col.top1 == f64::NEG_INFINITY {
            col.bottom0
        } else {
            col.top1
        };
        let (depth, radius_depth) = (col.volume / face, col.top0 - top1);
        footprint(nx, ny, x0, y0, cell, col.xy, r, |q, a| {
            vol[q] += depth * a;
            rad[q] += radius_depth * a;
            area[q] += a;
        });
    }
    let per_area = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(&area)
            .map(|(&x, &a)| if a > 0.0 { x / a } else { 0.0 })
            .collect()
    };
    let (depth, radius_depth) = (per_area(&vol), per_area(&rad));
    let max = depth.iter().copied().fold(0.0, f64::max);
    let covered: f64 = area.iter().sum();
    let mean = if covered > 0.0 {
        vol.iter().sum::<f64>() / covered
    } else {
        0.0
    };
    DepthMap {
        nx,
        ny,
        cell,
        x0,
        y0,
        depth,
        radius_depth,
        area,
        max,
        mean,
    }
}

/// Abraded volume, m³: Σ γ_f V over the concrete spheres still in the bed plus the whole volume
/// V = 4/3 π r³ of every plucked one (= Σ γ_f V over all + Σ (1 − γ_f) V over the plucked).
pub fn abraded_volume(scene: &Scene, gamma: &[f64], plucked: &[bool]) -> f64 {
    let mut v = 0.0;
    for k in concrete_spheres(scene) {
        let vk = 4.0 / 3.0 * PI * scene.spheres[k].radius.powi(3);
        v += if plucked[k] {
            vk
        } else {
            gamma[k].clamp(0.0, 1.0) * vk
        };
    }
    v
}

impl DepthMap {
    /// Centre of cell (i, j), m.
    pub fn center(&self, i: usize, j: usize) -> (f64, f64) {
        (
            self.x0 + (i as f64 + 0.5) * self.cell,
            self.y0 + (j as f64 + 0.5) * self.cell,
        )
    }

    /// Depth of cell (i, j), m.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.depth[j * self.nx + i]
    }

    /// ∫ depth dA over the map, m³ (Σ depth · covered area): the abraded volume.
    pub fn integral(&self) -> f64 {
        self.depth.iter().zip(&self.area).map(|(d, a)| d * a).sum()
    }

    /// CSV with header `x_m,y_m,depth_m,radius_depth_m,area_m2`, one row per cell centre (x
    /// fastest): the depth, the paper's radius measure and the covered area of the cell, values
    /// in the shortest form that reads back to the same f64.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("x_m,y_m,depth_m,radius_depth_m,area_m2\n");
        for j in 0..self.ny {
            for i in 0..self.nx {
                let (x, y) = self.center(i, j);
                let q = j * self.nx + i;
                let _ = writeln!(
                    s,
                    "{x},{y},{},{},{}",
                    self.depth[q], self.radius_depth[q], self.area[q]
                );
            }
        }
        s
    }

    /// Read back [`Self::to_csv`]'s text (`cdema plot`): the grid from the cell centres (x
    /// fastest; the cell edge from two neighbouring centres, or from the covered area of a 1 × 1
    /// map), `max` and `mean` recomputed as [`depth_map`] does. A last line without its newline
    /// (a file being rewritten) or with a wrong field count is left out; `None` when the header
    /// is not the writer's or no row reads.
    pub fn from_csv(text: &str) -> Option<DepthMap> {
        let mut lines = text.split_inclusive('\n');
        if lines.next()?.trim_end() != "x_m,y_m,depth_m,radius_depth_m,area_m2" {
            return None;
        }
        let mut rows: Vec<[f64; 5]> = Vec::new();
        for l in lines {
            let Some(l) = l.strip_suffix('\n') else { break };
            let v: Vec<f64> = l
                .trim_end()
                .split(',')
                .filter_map(|x| x.parse().ok())
                .collect();
            let Ok(r) = <[f64; 5]>::try_from(v) else {
                break;
            };
            rows.push(r);
        }
        let first = rows.first()?;
        let nx = rows.iter().take_while(|r| r[1] == first[1]).count();
        if nx == 0 || !rows.len().is_multiple_of(nx) {
            return None;
        }
        let ny = rows.len() / nx;
        let cell = if nx > 1 {
            rows[1][0] - rows[0][0]
        } else if ny > 1 {
            rows[nx][1] - rows[0][1]
        } else {
            first[4].sqrt()
        };
        if !(cell > 0.0) {
            return None;
        }
        let col = |k: usize| rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
        let (depth, radius_depth, area) = (col(2), col(3), col(4));
        let max = depth.iter().copied().fold(0.0, f64::max);
        let covered: f64 = area.iter().sum();
        let vol: f64 = depth.iter().zip(&area).map(|(d, a)| d * a).sum();
        Some(DepthMap {
            nx,
            ny,
            cell,
            x0: first[0] - 0.5 * cell,
            y0: first[1] - 0.5 * cell,
            depth,
            radius_depth,
            area,
            max,
            mean: if covered > 0.0 { vol / covered } else { 0.0 },
        })
    }

    pub fn write_csv(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_csv()).map_err(|e| Error::io(path, e))
    }

    pub fn write_svg(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_svg()).map_err(|e| Error::io(path, e))
    }

    /// Contour-map image: one filled `<rect class="cell">` per cell (colour = depth), iso-lines
    /// (marching squares over the cell centres) at 8 levels vmax·m/9, m = 1..8, axes in metres
    /// with ticks and labels, and a colour bar with its scale in mm.
    pub fn to_svg(&self) -> String {
        let (wx, wy) = (self.nx as f64 * self.cell, self.ny as f64 * self.cell);
        let (ml, mt, mb) = (80.0, 30.0, 60.0);
        let s = if wx > 0.0 && wy > 0.0 {
            (640.0 / wx).min(420.0 / wy)
        } else {
            1.0
        };
        let (pw, ph) = (wx * s, wy * s);
        let bar_x = ml + pw + 30.0;
        let width = bar_x + 100.0;
        let height = mt + ph.max(160.0) + mb;
        let px = |x: f64| ml + (x - self.x0) * s;
        let py = |y: f64| mt + ph - (y - self.y0) * s;
        let vmax = if self.max > 0.0 { self.max } else { 1e-3 };
        let mut o = String::new();
        let _ = writeln!(o, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
        let _ = writeln!(
            o,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.1} {height:.1}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(
            o,
            r#"<rect x="0" y="0" width="{width:.1}" height="{height:.1}" fill="white"/>"#
        );
        let _ = writeln!(
            o,
            r#"<text x="{:.1}" y="18" text-anchor="middle">abrasion depth: max {:.3} mm, mean {:.3} mm</text>"#,
            ml + pw / 2.0,
            self.max * 1e3,
            self.mean * 1e3
        );
        // Cells.
        let _ = writeln!(o, r#"<g id="cells" shape-rendering="crispEdges">"#);
        for j in 0..self.ny {
            for i in 0..self.nx {
                let x = self.x0 + i as f64 * self.cell;
                let y = self.y0 + (j as f64 + 1.0) * self.cell;
                let _ = writeln!(
                    o,
                    r#"<rect class="cell" x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="{}"/>"#,
                    px(x),
                    py(y),
                    self.cell * s + 0.05,
                    self.cell * s + 0.05,
                    colour(self.at(i, j) / vmax)
                );
            }
        }
        let _ = writeln!(o, "</g>");
        // Iso-lines.
        let _ = writeln!(
            o,
            r##"<g id="isolines" fill="none" stroke="#202020" stroke-width="0.8">"##
        );
        if self.max > 0.0 {
            for m in 1..=8 {
                let level = vmax * m as f64 / 9.0;
                let segs = self.isoline(level);
                if segs.is_empty() {
                    continue;
                }
                let mut d = String::new();
                for ((x1, y1), (x2, y2)) in segs {
                    let _ = write!(
                        d,
                        "M{:.2} {:.2}L{:.2} {:.2}",
                        px(x1),
                        py(y1),
                        px(x2),
                        py(y2)
                    );
                }
                let _ = writeln!(
                    o,
                    r#"<path class="iso" data-level-mm="{:.4}" d="{d}"/>"#,
                    level * 1e3
                );
            }
        }
        let _ = writeln!(o, "</g>");
        // Axes.
        let _ = writeln!(o, r#"<g id="axes" stroke="black" stroke-width="1">"#);
        let _ = writeln!(
            o,
            r#"<rect x="{ml:.2}" y="{mt:.2}" width="{pw:.2}" height="{ph:.2}" fill="none"/>"#
        );
        for (t, label) in ticks(self.x0, self.x0 + wx) {
            let x = px(t);
            let _ = writeln!(
                o,
                r#"<line x1="{x:.2}" y1="{:.2}" x2="{x:.2}" y2="{:.2}"/>"#,
                mt + ph,
                mt + ph + 5.0
            );
            let _ = writeln!(
                o,
                r#"<text x="{x:.2}" y="{:.2}" text-anchor="middle" stroke="none">{label}</text>"#,
                mt + ph + 19.0
            );
        }
        for (t, label) in ticks(self.y0, self.y0 + wy) {
            let y = py(t);
            let _ = writeln!(
                o,
                r#"<line x1="{:.2}" y1="{y:.2}" x2="{ml:.2}" y2="{y:.2}"/>"#,
                ml - 5.0
            );
            let _ = writeln!(
                o,
                r#"<text x="{:.2}" y="{:.2}" text-anchor="end" stroke="none">{label}</text>"#,
                ml - 8.0,
                y + 4.0
            );
        }
        let _ = writeln!(
            o,
            r#"<text x="{:.2}" y="{:.2}" text-anchor="middle" stroke="none">x (m)</text>"#,
            ml + pw / 2.0,
            mt + ph + 42.0
        );
        let _ = writeln!(
            o,
            r#"<text x="20" y="{:.2}" text-anchor="middle" stroke="none" transform="rotate(-90 20 {:.2})">y (m)</text>"#,
            mt + ph / 2.0,
            mt + ph / 2.0
        );
        let _ = writeln!(o, "</g>");
        // Colour bar, scale in mm.
        let bh = ph.max(160.0);
        let steps = 64;
        let _ = writeln!(o, r#"<g id="colourbar">"#);
        for k in 0..steps {
            let f0 = k as f64 / steps as f64;
            let y = mt + bh * (1.0 - f0 - 1.0 / steps as f64);
            let _ = writeln!(
                o,
                r#"<rect class="bar" x="{bar_x:.2}" y="{y:.2}" width="18" height="{:.2}" fill="{}"/>"#,
                bh / steps as f64 + 0.05,
                colour(f0 + 0.5 / steps as f64)
            );
        }
        let _ = writeln!(
            o,
            r#"<rect x="{bar_x:.2}" y="{mt:.2}" width="18" height="{bh:.2}" fill="none" stroke="black"/>"#
        );
        for (t, label) in ticks(0.0, vmax * 1e3) {
            let y = mt + bh * (1.0 - t / (vmax * 1e3));
            let _ = writeln!(
                o,
                r#"<line x1="{:.2}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="black"/>"#,
                bar_x + 18.0,
                bar_x + 23.0
            );
            let _ = writeln!(
                o,
                r#"<text x="{:.2}" y="{:.2}">{label}</text>"#,
                bar_x + 26.0,
                y + 4.0
            );
        }
        let _ = writeln!(
            o,
            r#"<text x="{:.2}" y="{:.2}">depth (mm)</text>"#,
            bar_x - 10.0,
            mt + bh + 22.0
        );
        let _ = writeln!(o, "</g>");
        let _ = writeln!(o, "</svg>");
        o
    }

    /// Marching squares over the cell centres: the segments (world m) of the iso-line at
    /// `level`. Saddles are resolved by the mean of the four corners.
    pub fn isoline(&self, level: f64) -> Vec<((f64, f64), (f64, f64))> {
        let mut out = Vec::new();
        if self.nx < 2 || self.ny < 2 {
            return out;
        }
        for j in 0..self.ny - 1 {
            for i in 0..self.nx - 1 {
                // Corners 0 (i, j), 1 (i+1, j), 2 (i+1, j+1), 3 (i, j+1).
                let v = [
                    self.at(i, j),
                    self.at(i + 1, j),
                    self.at(i + 1, j + 1),
                    self.at(i, j + 1),
                ];
                let p = [
                    self.center(i, j),
                    self.center(i + 1, j),
                    self.center(i + 1, j + 1),
                    self.center(i, j + 1),
                ];
                let above = v.map(|x| x > level);
                // Edge e joins corners e and e+1.
                let cross = |e: usize| {
                    let (a, b) = (e, (e + 1) % 4);
                    let t = (level - v[a]) / (v[b] - v[a]);
                    (
                        p[a].0 + t * (p[b].0 - p[a].0),
                        p[a].1 + t * (p[b].1 - p[a].1),
                    )
                };
                let edges: Vec<usize> =
                    (0..4).filter(|&e| above[e] != above[(e + 1) % 4]).collect();
                match edges.len() {
                    2 => out.push((cross(edges[0]), cross(edges[1]))),
                    4 => {
                        // Cut off the corners whose state differs from the centre's; corner c
                        // lies between edges c−1 and c.
                        let centre = (v[0] + v[1] + v[2] + v[3]) / 4.0 > level;
                        for (c, &ab) in above.iter().enumerate() {
                            if ab != centre {
                                out.push((cross((c + 3) % 4), cross(c)));
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
        out
    }
}

/// Colour of a fraction f in [0, 1]: white → yellow → orange → red → dark purple (the depth
/// map's scale, in the SVG and the PNG).
pub fn colour_rgb(f: f64) -> [u8; 3] {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [255.0, 255.0, 255.0]),
        (0.25, [250.0, 228.0, 110.0]),
        (0.5, [240.0, 150.0, 50.0]),
        (0.75, [196.0, 40.0, 30.0]),
        (1.0, [80.0, 10.0, 64.0]),
    ];
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut k = 0;
    while k + 2 < STOPS.len() && f > STOPS[k + 1].0 {
        k += 1;
    }
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let t = (f - a.0) / (b.0 - a.0);
    [0, 1, 2].map(|i| (a.1[i] + t * (b.1[i] - a.1[i])).round() as u8)
}

/// [`colour_rgb`] as an SVG colour `#rrggbb`.
fn colour(f: f64) -> String {
    let c = colour_rgb(f);
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// "Nice" ticks (1, 2, 5 × 10ⁿ, about 5 of them) in [lo, hi] with labels.
pub fn ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    let range = hi - lo;
    if !(range > 0.0 && range.is_finite()) {
        return vec![(lo, format!("{lo}"))];
    }
    let raw = range / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let decimals = (-(step.log10().floor())).max(0.0) as usize;
    let mut out = Vec::new();
    let mut k = (lo / step - 1e-9).ceil();
    while k * step <= hi + 1e-9 * step {
        let t = k * step;
        let t = if t.abs() < 1e-12 * step { 0.0 } else { t };
        out.push((t, format!("{t:.decimals$}")));
        k += 1.0;
    }
    out
}
