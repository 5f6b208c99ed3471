//! `cdema plot DIR` and the figures `cdema run` writes ([`plot_dir`]): the paper's figures from
//! the files of a run directory, into `DIR/figures/`, also while the run goes on.
//!
//! | file | figure | read from |
//! |---|---|---|
//! | `fig5_scene.png` (`fig5_scene_NNNNN.png` for frame N) | Fig. 5: water surface, gravel, concrete by γ_f, colour bar ([`super::render`]) | the last complete frame of `frames.pvd` (`.vtp`) and of `fluid.pvd` (`.vti`) |
//! | `fig6_depth.png`, `fig6_depth.svg` | Fig. 6: abrasion-depth contour map over the case's map window, colour bar in mm | `depth.csv` |
//! | `fig7_rate_profile.png/.svg` | Fig. 7: depth / (β V(x₀)) along the centre line (last profile and up to five earlier ones) | `abrasion_rate.csv`, `abrasion_rate_history.csv` |
//! | `fig7_rate_history.png/.svg` | Fig. 7: the centre line's mean and largest rate against time | `abrasion_rate_history.csv` |
//! | `abrasion_history.png/.svg` | abraded volume against time | `series.csv` (`abraded_volume_m3`) |
//!
//! A figure whose input is missing is skipped (and said so in [`Plotted::skipped`]). Reading a
//! directory a run is writing: `.pvd` collections are rewritten atomically and list only
//! finished frames, a frame file without its closing tag is passed over for the one before, and
//! a CSV's last line without its newline is left out ([`Table::parse`]); every figure is
//! written through a temporary file and a rename.
//!
//! The Fig. 7 files are the channel's (`src/output/abrasion_rate.rs` on the `chan` branch):
//! header `t_s,x_m,y_m,depth_m,radius_depth_m,volume_beta_m3,rate_m_per_m3,radius_rate_m_per_m3`,
//! one row per centre-line cell, the history file holding every profile in time order (long
//! format); a rate is `NaN` while nothing has passed x₀. The reader needs only the columns
//! `t_s`, `x_m`, `rate_m_per_m3` (and plots `radius_rate_m_per_m3` when present).

use std::path::{Path, PathBuf};

use super::abrasion::DepthMap;
use super::canvas::Canvas;
use super::figures::{depth_png, Line, LinePlot, Table};
use super::render::{annotate, rasterise, RenderScene};
use super::vtkread::{self, SphereFrame, WaterFrame};
use crate::error::{Error, Result};

/// Folder of the figures inside a run directory.
pub const FIGURES_DIR: &str = "figures";
/// The channel's Fig. 7 files (written by `cdema run` for scenes with concrete and a passage).
pub const RATE_CSV: &str = "abrasion_rate.csv";
pub const RATE_HISTORY_CSV: &str = "abrasion_rate_history.csv";

/// Which renderer draws Fig. 5.
#[derive(Clone, Copy, Default)]
pub enum Renderer<'a> {
    /// The CPU rasteriser ([`rasterise`]).
    #[default]
    Cpu,
    /// The wgpu render pipeline on this context ([`super::render_gpu`]).
    Gpu(&'a crate::gpu::GpuContext),
}

/// What to plot.
#[derive(Clone, Copy, Default)]
pub struct PlotOptions<'a> {
    /// Frame index for Fig. 5 (`None`: the last complete one). With a frame index the picture is
    /// `fig5_scene_NNNNN.png`.
    pub frame: Option<usize>,
    pub renderer: Renderer<'a>,
    /// Fig. 5 of the slab x0 ≤ x ≤ x1 only (m; `None`: the whole scene).
    pub window: Option<[f64; 2]>,
}

/// The files written and the figures skipped (with why).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Plotted {
    pub written: Vec<PathBuf>,
    pub skipped: Vec<String>,
}

fn read(path: &Path) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

fn write_svg(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("svg.tmp");
    std::fs::write(&tmp, text).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// Write the figures of run directory `dir` into `dir/figures/` (module doc). An error is an
/// I/O error on the figures folder or a failing GPU renderer; a missing or unreadable input only
/// skips its figure.
pub fn plot_dir(dir: &Path, opts: &PlotOptions) -> Result<Plotted> {
    if !dir.is_dir() {
        return Err(Error::io(dir, std::io::Error::new(std::io::ErrorKind::NotFound, "no such run directory")));
    }
    let out = dir.join(FIGURES_DIR);
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    let mut p = Plotted::default();
    scene_figure(dir, &out, opts, &mut p)?;
    depth_figure(dir, &out, &mut p)?;
    rate_figures(dir, &out, &mut p)?;
    abrasion_history(dir, &out, &mut p)?;
    Ok(p)
}

/// The complete frames a collection lists, last first: (time, path).
fn frames_of(pvd: &Path, ext: &str) -> Vec<(f64, PathBuf)> {
    let mut v: Vec<(f64, PathBuf)> = vtkread::pvd_entries(pvd)
        .unwrap_or_default()
        .into_iter()
        .filter(|(_, f)| f.extension().is_some_and(|e| e == ext))
        .collect();
    v.reverse();
    v
}

/// Frame `index` (or the last complete one) of `pvd`, parsed by `parse`.
fn pick<T>(pvd: &Path, ext: &str, index: Option<usize>, parse: impl Fn(&str) -> Option<T>) -> Option<(f64, T)> {
    let frames = frames_of(pvd, ext);
    match index {
        Some(k) => {
            let n = frames.len();
            let (t, f) = frames.get(n.checked_sub(k + 1)?)?;
            Some((*t, parse(&read(f)?)?))
        }
        None => frames.iter().find_map(|(t, f)| Some((*t, parse(&read(f)?)?))),
    }
}

/// The sphere and water frames of Fig. 5 (`index`, or the last complete of each; the water's
/// frame is the one of the spheres' time when both exist).
pub fn scene_frames(dir: &Path, index: Option<usize>) -> (Option<SphereFrame>, Option<WaterFrame>) {
    let spheres = pick(&dir.join(crate::sim::PVD_FILE), "vtp", index, vtkread::sphere_frame);
    let fluid_pvd = dir.join(crate::sim::FLUID_PVD_FILE);
    let water = match &spheres {
        Some((t, _)) if index.is_none() => frames_of(&fluid_pvd, "vti")
            .iter()
            .filter(|(tw, _)| tw <= t)
            .find_map(|(tw, f)| Some((*tw, vtkread::water_frame(&read(f)?)?))),
        _ => pick(&fluid_pvd, "vti", index, vtkread::water_frame),
    };
    (spheres.map(|s| s.1), water.map(|w| w.1))
}

/// Fig. 5 of `scene` on `renderer`, annotated.
pub fn render_scene(scene: &RenderScene, renderer: Renderer) -> Result<Canvas> {
    let view = match renderer {
        Renderer::Cpu => rasterise(scene),
        Renderer::Gpu(ctx) => super::render_gpu::render(&ctx.device, &ctx.queue, scene)?,
    };
    Ok(annotate(scene, &view))
}

fn scene_figure(dir: &Path, out: &Path, opts: &PlotOptions, p: &mut Plotted) -> Result<()> {
    let (spheres, water) = scene_frames(dir, opts.frame);
    if spheres.is_none() && water.is_none() {
        p.skipped.push("fig5: no complete frame in frames.pvd or fluid.pvd".into());
        return Ok(());
    }
    let scene = RenderScene::build_in(spheres.as_ref(), water.as_ref(), opts.window);
    let pic = render_scene(&scene, opts.renderer)?;
    let path = match opts.frame {
        Some(k) => out.join(format!("fig5_scene_{k:05}.png")),
        None => out.join("fig5_scene.png"),
    };
    pic.write_png(&path)?;
    p.written.push(path);
    Ok(())
}

fn depth_figure(dir: &Path, out: &Path, p: &mut Plotted) -> Result<()> {
    let Some(map) = read(&dir.join(crate::sim::DEPTH_CSV)).and_then(|t| DepthMap::from_csv(&t)) else {
        p.skipped.push("fig6: no depth.csv (a case without concrete)".into());
        return Ok(());
    };
    let png = out.join("fig6_depth.png");
    depth_png(&map).write_png(&png)?;
    let svg = out.join("fig6_depth.svg");
    write_svg(&svg, &map.to_svg())?;
    p.written.extend([png, svg]);
    Ok(())
}

fn write_plot(out: &Path, stem: &str, plot: &LinePlot, p: &mut Plotted) -> Result<()> {
    let png = out.join(format!("{stem}.png"));
    plot.to_canvas().write_png(&png)?;
    let svg = out.join(format!("{stem}.svg"));
    write_svg(&svg, &plot.to_svg())?;
    p.written.extend([png, svg]);
    Ok(())
}

/// The profiles of a rate table, grouped by time in file order: (t, rows).
fn profiles(t: &Table) -> Vec<(f64, Vec<&Vec<f64>>)> {
    let Some(ct) = t.column("t_s") else { return Vec::new() };
    let mut out: Vec<(f64, Vec<&Vec<f64>>)> = Vec::new();
    for r in &t.rows {
        match out.last_mut() {
            Some((time, rows)) if *time == r[ct] => rows.push(r),
            _ => out.push((r[ct], vec![r])),
        }
    }
    out
}

fn rate_figures(dir: &Path, out: &Path, p: &mut Plotted) -> Result<()> {
    let last = read(&dir.join(RATE_CSV)).and_then(|s| Table::parse(&s));
    let hist = read(&dir.join(RATE_HISTORY_CSV)).and_then(|s| Table::parse(&s));
    let cols = |t: &Table| Some((t.column("t_s")?, t.column("x_m")?, t.column("rate_m_per_m3")?));
    let profile_source = last.as_ref().filter(|t| cols(t).is_some() && !t.rows.is_empty()).or(hist.as_ref());
    match profile_source.and_then(|t| Some((t, cols(t)?))) {
        Some((t, (_, _, cr)))
            if !t.rows.is_empty()
                && !profiles(t).last().is_some_and(|(_, rows)| rows.iter().any(|r| r[cr].is_finite())) =>
        {
            p.skipped.push(format!("fig7 profile: no finite rate in {RATE_CSV} yet (nothing has passed x₀)"));
        }
        Some((t, (_, cx, cr))) if !t.rows.is_empty() => {
            let groups = profiles(t);
            let (t_last, rows) = groups.last().expect("rows");
            let mut lines = vec![Line {
                name: format!("t = {t_last:.3} s"),
                points: rows.iter().map(|r| (r[cx], r[cr])).collect(),
            }];
            if let Some(cq) = t.column("radius_rate_m_per_m3") {
                lines.push(Line {
                    name: "radius measure".into(),
                    points: rows.iter().map(|r| (r[cx], r[cq])).collect(),
                });
            }
            if let Some(h) = &hist {
                if let Some((_, hx, hr)) = cols(h) {
                    let earlier: Vec<_> = profiles(h).into_iter().filter(|(th, _)| th < t_last).collect();
                    for (th, rows) in earlier.iter().rev().take(4).rev() {
                        lines.push(Line {
                            name: format!("t = {th:.3} s"),
                            points: rows.iter().map(|r| (r[hx], r[hr])).collect(),
                        });
                    }
                }
            }
            let vb = t.column("volume_beta_m3").map(|c| rows[0][c]);
            let plot = LinePlot {
                title: match vb {
                    Some(v) => format!("abrasion rate per sediment volume, centre line (βV = {v:.3e} m³)"),
                    None => "abrasion rate per sediment volume, centre line".into(),
                },
                x_label: "x (m)".into(),
                y_label: "depth / (β V) (m/m³)".into(),
                lines,
            };
            write_plot(out, "fig7_rate_profile", &plot, p)?;
        }
        _ => p.skipped.push(format!("fig7 profile: no {RATE_CSV} with t_s, x_m, rate_m_per_m3 rows")),
    }
    match hist.as_ref().and_then(|h| Some((h, cols(h)?))) {
        Some((h, (_, _, cr))) if !h.rows.is_empty() => {
            let mut mean = Vec::new();
            let mut max = Vec::new();
            for (t, rows) in profiles(h) {
                let v: Vec<f64> = rows.iter().map(|r| r[cr]).filter(|x| x.is_finite()).collect();
                if v.is_empty() {
                    continue;
                }
                mean.push((t, v.iter().sum::<f64>() / v.len() as f64));
                max.push((t, v.iter().copied().fold(f64::NEG_INFINITY, f64::max)));
            }
            if mean.is_empty() {
                p.skipped
                    .push(format!("fig7 history: no finite rate in {RATE_HISTORY_CSV} yet (nothing has passed x₀)"));
                return Ok(());
            }
            let plot = LinePlot {
                title: "abrasion rate per sediment volume on the centre line, history".into(),
                x_label: "t (s)".into(),
                y_label: "depth / (β V) (m/m³)".into(),
                lines: vec![
                    Line { name: "mean over x".into(), points: mean },
                    Line { name: "max over x".into(), points: max },
                ],
            };
            write_plot(out, "fig7_rate_history", &plot, p)?;
        }
        _ => p.skipped.push(format!("fig7 history: no {RATE_HISTORY_CSV} rows")),
    }
    Ok(())
}

fn abrasion_history(dir: &Path, out: &Path, p: &mut Plotted) -> Result<()> {
    let table = read(&dir.join(crate::sim::SERIES_FILE)).and_then(|s| Table::parse(&s));
    let Some((t, ct, cv)) = table.as_ref().and_then(|t| Some((t, t.column("t_s")?, t.column("abraded_volume_m3")?)))
    else {
        p.skipped.push("abrasion history: no abraded_volume_m3 column in series.csv".into());
        return Ok(());
    };
    let plot = LinePlot {
        title: "abraded concrete volume".into(),
        x_label: "t (s)".into(),
        y_label: "abraded volume (m³)".into(),
        lines: vec![Line { name: "abraded volume".into(), points: t.points(ct, cv) }],
    };
    write_plot(out, "abrasion_history", &plot, p)
}
