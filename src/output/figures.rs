//! The 2-D figures as PNG (through [`super::canvas`]) and SVG: the abrasion-depth contour map
//! (the paper's Fig. 6, [`depth_png`]; its SVG is [`DepthMap::to_svg`]), line plots
//! ([`LinePlot`]: Fig. 7's rate profile and history, the abrasion history of series.csv), the
//! colour scales and colour bars, and the CSV table reader `cdema plot` uses on files a run may
//! still be writing ([`Table::parse`]).

use std::fmt::Write as _;

use super::abrasion::{colour_rgb, ticks, DepthMap};
use super::canvas::{Align, Canvas, Rgb, BLACK, WHITE};

/// γ_f colour scale (the concrete spheres of Fig. 5): viridis (van der Walt & Smith's matplotlib
/// map) through five of its published stops; γ_f = 0 is [`GAMMA_0`], γ_f = 1 is [`GAMMA_1`].
pub const GAMMA_STOPS: [Rgb; 5] = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
pub const GAMMA_0: Rgb = GAMMA_STOPS[0];
pub const GAMMA_1: Rgb = GAMMA_STOPS[4];

/// Colour of γ_f in [0, 1] (clamped; non-finite reads as 0), linear between the stops.
pub fn gamma_colour(g: f64) -> Rgb {
    let g = if g.is_finite() { g.clamp(0.0, 1.0) } else { 0.0 };
    let x = g * 4.0;
    let k = (x.floor() as usize).min(3);
    let t = x - k as f64;
    let (a, b) = (GAMMA_STOPS[k], GAMMA_STOPS[k + 1]);
    [0, 1, 2].map(|i| (a[i] as f64 + t * (b[i] as f64 - a[i] as f64)).round() as u8)
}

/// A vertical colour bar: `height` rows from `top`, row r painted with `map(1 − r/(height − 1))`
/// (so the top row is exactly `map(1)`, the bottom row `map(0)`), framed, ticks of [lo, hi] on
/// its right with labels, `label` above it.
#[allow(clippy::too_many_arguments)]
pub fn colour_bar(
    c: &mut Canvas,
    x: f64,
    top: f64,
    width: f64,
    height: usize,
    lo: f64,
    hi: f64,
    label: &str,
    map: impl Fn(f64) -> Rgb,
) {
    let h = height.max(2);
    for r in 0..h {
        let f = 1.0 - r as f64 / (h - 1) as f64;
        c.fill_rect(x, top + r as f64, x + width, top + r as f64 + 1.0, map(f));
    }
    c.stroke_rect(x - 1.0, top - 1.0, x + width + 1.0, top + h as f64 + 1.0, BLACK);
    let span = (hi - lo).max(f64::MIN_POSITIVE);
    for (t, text) in ticks(lo, hi) {
        let y = top + (h - 1) as f64 * (1.0 - (t - lo) / span) + 0.5;
        c.line(x + width + 1.0, y, x + width + 5.0, y, 1.0, BLACK);
        c.text(x + width + 8.0, y, &text, 1, Align::Start, BLACK);
    }
    c.text(x + width / 2.0, top - 12.0, label, 1, Align::Middle, BLACK);
}

/// The depth map's contour picture as PNG pixels: cells coloured by depth (the SVG's scale,
/// [`colour_rgb`] of depth / max), the same 8 iso-lines at max·m/9, axes in m with ticks, a
/// colour bar in mm, the title with max and mean in mm. The plot area fits 640 × 420 px as in
/// the SVG; a window narrower than 160 px in y is stretched in y to 160 px (said in the title).
pub fn depth_png(map: &DepthMap) -> Canvas {
    let (wx, wy) = (map.nx as f64 * map.cell, map.ny as f64 * map.cell);
    let (ml, mt, mb) = (80.0, 30.0, 60.0);
    let s = if wx > 0.0 && wy > 0.0 { (640.0 / wx).min(420.0 / wy) } else { 1.0 };
    // A long narrow window (a channel reach) is stretched in y to at least 160 px.
    let sy = if wy > 0.0 { s.max((160.0 / wy).min(420.0 / wy)) } else { s };
    let (pw, ph) = ((wx * s).max(1.0), (wy * sy).max(1.0));
    let bar_x = ml + pw + 30.0;
    let width = (bar_x + 110.0).ceil() as usize;
    let bh = ph.max(160.0);
    let height = (mt + bh + mb).ceil() as usize;
    let mut c = Canvas::new(width, height, WHITE);
    let px = |x: f64| ml + (x - map.x0) * s;
    let py = |y: f64| mt + ph - (y - map.y0) * sy;
    let vmax = if map.max > 0.0 { map.max } else { 1e-3 };
    let mut title = format!("abrasion depth: max {:.3} mm, mean {:.3} mm", map.max * 1e3, map.mean * 1e3);
    if sy > 1.01 * s {
        title.push_str(&format!(" (y stretched {:.1}×)", sy / s));
    }
    c.text(ml + pw / 2.0, 14.0, &title, 1, Align::Middle, BLACK);
    for j in 0..map.ny {
        for i in 0..map.nx {
            let x = map.x0 + i as f64 * map.cell;
            let y = map.y0 + j as f64 * map.cell;
            c.fill_rect(px(x), py(y + map.cell), px(x + map.cell), py(y), colour_rgb(map.at(i, j) / vmax));
        }
    }
    if map.max > 0.0 {
        for m in 1..=8 {
            for ((x1, y1), (x2, y2)) in map.isoline(vmax * m as f64 / 9.0) {
                c.line(px(x1), py(y1), px(x2), py(y2), 1.0, [32, 32, 32]);
            }
        }
    }
    c.stroke_rect(ml - 1.0, mt - 1.0, ml + pw + 1.0, mt + ph + 1.0, BLACK);
    for (t, label) in ticks(map.x0, map.x0 + wx) {
        let x = px(t);
        c.line(x, mt + ph + 1.0, x, mt + ph + 5.0, 1.0, BLACK);
        c.text(x, mt + ph + 14.0, &label, 1, Align::Middle, BLACK);
    }
    for (t, label) in ticks(map.y0, map.y0 + wy) {
        let y = py(t);
        c.line(ml - 5.0, y, ml - 1.0, y, 1.0, BLACK);
        c.text(ml - 8.0, y, &label, 1, Align::End, BLACK);
    }
    c.text(ml + pw / 2.0, mt + ph + 34.0, "x (m)", 1, Align::Middle, BLACK);
    c.text_up(20.0, mt + ph / 2.0, "y (m)", 1, BLACK);
    colour_bar(&mut c, bar_x, mt, 18.0, bh as usize, 0.0, vmax * 1e3, "depth (mm)", colour_rgb);
    c
}

/// Colours of the lines of a [`LinePlot`], in order (then repeated).
const LINE_COLOURS: [Rgb; 6] =
    [[31, 119, 180], [214, 39, 40], [44, 160, 44], [255, 127, 14], [148, 103, 189], [90, 90, 90]];

/// One line of a plot: a name for the legend and its points (x, y) in drawing order; non-finite
/// points break the line.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// A line plot with axes, ticks, labels and a legend, drawn to PNG pixels or SVG text from the
/// same layout: plot area 500 × 320 px at (80, 30), legend on the right.
#[derive(Clone, Debug, PartialEq)]
pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub lines: Vec<Line>,
}

/// Plot layout, px.
const PL: f64 = 80.0;
const PT: f64 = 30.0;
const PW: f64 = 500.0;
const PH: f64 = 320.0;
const PLOT_W: usize = 760;
const PLOT_H: usize = 400;

/// The axis range of the values `v` (padded ends; a single value gets ±1 or ±10 %).
fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        v.filter(|x| x.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    if lo > hi {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * hi.abs().max(lo.abs()) {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    (lo, hi)
}

/// Power of ten that brings `(lo, hi)` into labels of a few digits: 0 for magnitudes in
/// [10⁻², 10⁴), else the exponent of the larger end.
fn exponent(lo: f64, hi: f64) -> i32 {
    let m = lo.abs().max(hi.abs());
    if m == 0.0 || (1e-2..1e4).contains(&m) {
        0
    } else {
        m.log10().floor() as i32
    }
}

/// An axis: its range, the exponent of its labels and its label with that exponent.
struct Axis {
    lo: f64,
    hi: f64,
    exp: i32,
    label: String,
}

impl Axis {
    fn new(v: impl Iterator<Item = f64>, label: &str) -> Axis {
        let (lo, hi) = range(v);
        let exp = exponent(lo, hi);
        let label = if exp == 0 { label.to_string() } else { format!("{label} ×1e{exp}") };
        Axis { lo, hi, exp, label }
    }
    /// Ticks in the scaled units, with the value they stand for.
    fn ticks(&self) -> Vec<(f64, String)> {
        let k = 10f64.powi(self.exp);
        ticks(self.lo / k, self.hi / k).into_iter().map(|(t, s)| (t * k, s)).collect()
    }
    fn frac(&self, v: f64) -> f64 {
        (v - self.lo) / (self.hi - self.lo)
    }
}

impl LinePlot {
    fn axes(&self) -> (Axis, Axis) {
        let pts = || self.lines.iter().flat_map(|l| l.points.iter());
        (Axis::new(pts().map(|p| p.0), &self.x_label), Axis::new(pts().map(|p| p.1), &self.y_label))
    }

    /// The segments of line `l` in pixels (a non-finite point breaks the line).
    fn segments(l: &Line, ax: &Axis, ay: &Axis) -> Vec<((f64, f64), (f64, f64))> {
        let to = |p: &(f64, f64)| (PL + ax.frac(p.0) * PW, PT + PH - ay.frac(p.1) * PH);
        l.points
            .windows(2)
            .filter(|w| w.iter().all(|p| p.0.is_finite() && p.1.is_finite()))
            .map(|w| (to(&w[0]), to(&w[1])))
            .collect()
    }

    pub fn to_canvas(&self) -> Canvas {
        let (ax, ay) = self.axes();
        let mut c = Canvas::new(PLOT_W, PLOT_H, WHITE);
        c.text(PL + PW / 2.0, 14.0, &self.title, 1, Align::Middle, BLACK);
        for (t, label) in ax.ticks() {
            let x = PL + ax.frac(t) * PW;
            c.line(x, PT + PH, x, PT + PH + 5.0, 1.0, BLACK);
            c.text(x, PT + PH + 14.0, &label, 1, Align::Middle, BLACK);
        }
        for (t, label) in ay.ticks() {
            let y = PT + PH - ay.frac(t) * PH;
            c.line(PL - 5.0, y, PL, y, 1.0, BLACK);
            c.line(PL, y, PL + PW, y, 1.0, [225, 225, 225]);
            c.text(PL - 8.0, y, &label, 1, Align::End, BLACK);
        }
        for (k, l) in self.lines.iter().enumerate() {
            let col = LINE_COLOURS[k % LINE_COLOURS.len()];
            for ((x1, y1), (x2, y2)) in Self::segments(l, &ax, &ay) {
                c.line(x1, y1, x2, y2, 2.0, col);
            }
            if l.points.len() == 1 {
                let (x, y) = (PL + ax.frac(l.points[0].0) * PW, PT + PH - ay.frac(l.points[0].1) * PH);
                c.fill_rect(x - 2.0, y - 2.0, x + 2.0, y + 2.0, col);
            }
            let ly = PT + 10.0 + 16.0 * k as f64;
            c.line(PL + PW + 15.0, ly, PL + PW + 35.0, ly, 2.0, col);
            c.text(PL + PW + 40.0, ly, &l.name, 1, Align::Start, BLACK);
        }
        c.stroke_rect(PL - 1.0, PT - 1.0, PL + PW + 1.0, PT + PH + 1.0, BLACK);
        c.text(PL + PW / 2.0, PT + PH + 34.0, &ax.label, 1, Align::Middle, BLACK);
        c.text_up(16.0, PT + PH / 2.0, &ay.label, 1, BLACK);
        c
    }

    pub fn to_svg(&self) -> String {
        let (ax, ay) = self.axes();
        let esc = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
        let mut o = String::new();
        let _ = writeln!(o, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
        let _ = writeln!(
            o,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{PLOT_W}" height="{PLOT_H}" viewBox="0 0 {PLOT_W} {PLOT_H}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(o, r#"<rect x="0" y="0" width="{PLOT_W}" height="{PLOT_H}" fill="white"/>"#);
        let _ =
            writeln!(o, r#"<text x="{:.1}" y="18" text-anchor="middle">{}</text>"#, PL + PW / 2.0, esc(&self.title));
        let _ = writeln!(o, r#"<g id="axes" stroke="black" stroke-width="1">"#);
        for (t, label) in ax.ticks() {
            let x = PL + ax.frac(t) * PW;
            let _ = writeln!(o, r#"<line x1="{x:.2}" y1="{:.2}" x2="{x:.2}" y2="{:.2}"/>"#, PT + PH, PT + PH + 5.0);
            let _ = writeln!(
                o,
                r#"<text x="{x:.2}" y="{:.2}" text-anchor="middle" stroke="none">{label}</text>"#,
                PT + PH + 19.0
            );
        }
        for (t, label) in ay.ticks() {
            let y = PT + PH - ay.frac(t) * PH;
            let _ =
                writeln!(o, r##"<line x1="{PL:.2}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="#e1e1e1"/>"##, PL + PW);
            let _ = writeln!(o, r#"<line x1="{:.2}" y1="{y:.2}" x2="{PL:.2}" y2="{y:.2}"/>"#, PL - 5.0);
            let _ = writeln!(
                o,
                r#"<text x="{:.2}" y="{:.2}" text-anchor="end" stroke="none">{label}</text>"#,
                PL - 8.0,
                y + 4.0
            );
        }
        let _ = writeln!(o, r#"<rect x="{PL:.2}" y="{PT:.2}" width="{PW:.2}" height="{PH:.2}" fill="none"/>"#);
        let _ = writeln!(
            o,
            r#"<text x="{:.2}" y="{:.2}" text-anchor="middle" stroke="none">{}</text>"#,
            PL + PW / 2.0,
            PT + PH + 40.0,
            esc(&ax.label)
        );
        let (yl, ym) = (18.0, PT + PH / 2.0);
        let _ = writeln!(
            o,
            r#"<text x="{yl}" y="{ym:.2}" text-anchor="middle" stroke="none" transform="rotate(-90 {yl} {ym:.2})">{}</text>"#,
            esc(&ay.label)
        );
        let _ = writeln!(o, "</g>");
        for (k, l) in self.lines.iter().enumerate() {
            let col = LINE_COLOURS[k % LINE_COLOURS.len()];
            let hex = format!("#{:02x}{:02x}{:02x}", col[0], col[1], col[2]);
            let mut d = String::new();
            for ((x1, y1), (x2, y2)) in Self::segments(l, &ax, &ay) {
                let _ = write!(d, "M{x1:.2} {y1:.2}L{x2:.2} {y2:.2}");
            }
            let _ = writeln!(
                o,
                r#"<path class="line" data-name="{}" d="{d}" fill="none" stroke="{hex}" stroke-width="2"/>"#,
                esc(&l.name)
            );
            let ly = PT + 10.0 + 16.0 * k as f64;
            let _ = writeln!(
                o,
                r#"<line x1="{:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{hex}" stroke-width="2"/><text x="{:.1}" y="{:.1}">{}</text>"#,
                PL + PW + 15.0,
                PL + PW + 35.0,
                PL + PW + 40.0,
                ly + 4.0,
                esc(&l.name)
            );
        }
        let _ = writeln!(o, "</svg>");
        o
    }
}

/// A CSV table of numbers with a header line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    /// Parse `text`: the header, then every row that is whole — a last line without its newline
    /// (the writer is mid-line), a row with another field count or a field that is not a number
    /// ends the table there. `None` without a header line.
    pub fn parse(text: &str) -> Option<Table> {
        let mut lines = text.split_inclusive('\n');
        let header: Vec<String> =
            lines.next()?.strip_suffix('\n')?.trim_end().split(',').map(|s| s.trim().to_string()).collect();
        let mut rows = Vec::new();
        for l in lines {
            let Some(l) = l.strip_suffix('\n') else { break };
            let v: Option<Vec<f64>> = l.trim_end().split(',').map(|x| x.trim().parse().ok()).collect();
            match v {
                Some(v) if v.len() == header.len() => rows.push(v),
                _ => break,
            }
        }
        Some(Table { header, rows })
    }

    /// Index of the column named `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// Points (column `x`, column `y`) of every row.
    pub fn points(&self, x: usize, y: usize) -> Vec<(f64, f64)> {
        self.rows.iter().map(|r| (r[x], r[y])).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_scale_ends_are_the_stops() {
        assert_eq!(gamma_colour(0.0), GAMMA_0);
        assert_eq!(gamma_colour(1.0), GAMMA_1);
        assert_eq!(gamma_colour(0.5), GAMMA_STOPS[2]);
        assert_eq!(gamma_colour(-3.0), GAMMA_0);
        assert_eq!(gamma_colour(f64::NAN), GAMMA_0);
    }

    #[test]
    fn table_stops_at_a_partial_last_line() {
        let t = Table::parse("t_s,a\n0,1\n1e-3,2\n2e-3,").unwrap();
        assert_eq!(t.rows, vec![vec![0.0, 1.0], vec![1e-3, 2.0]]);
        let t = Table::parse("t_s,a\n0,1\n1e-3,2\n2e-3,3").unwrap();
        assert_eq!(t.rows.len(), 2, "no newline: the writer may not be done with the line");
        assert_eq!(Table::parse("t_s,a").map(|t| t.rows.len()), None);
    }

    #[test]
    fn exponent_keeps_labels_short() {
        assert_eq!(exponent(0.0, 3.5), 0);
        assert_eq!(exponent(0.0, 2.4e-9), -9);
        assert_eq!(exponent(-1e5, 0.0), 5);
    }
}
