//! Every run flag works for a water-only case, as for a DEM one (one driver: `cdema::sim`):
//! `--steps N` runs N fluid steps (past the case's end time if need be), `--until T` ends at T,
//! `--no-frames` writes no frame file, on the CPU and on the GPU (skipped out loud without an
//! adapter; `CDEMA_REQUIRE_GPU=1` makes that a failure). Checked from summary.json, the series
//! rows and the files in the output folder, not from what the driver says it did.
//!
//! The case: the bundled dam break at half its resolution (40 × 20 cells; Δt 19 ms for the
//! first step by the gravity bound √(CFL h / g), then 4–5 ms by the CFL rule), so a GPU run on
//! a software adapter stays at a few seconds.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn cdema(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cdema")).args(args).output().expect("run cdema")
}

fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn gpu_required() -> bool {
    std::env::var("CDEMA_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// The dam break at 40 × 20 cells ending at `end` s, frames every `every` s, written into `dir`.
fn small_dam_break(dir: &Path, end: f64, every: f64) -> PathBuf {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break.json")).unwrap();
    let mut j: serde_json::Value = serde_json::from_str(&text).unwrap();
    j["fluid"]["cells"] = serde_json::json!([40, 1, 20]);
    j["fluid"]["cell_size"] = serde_json::json!(2.0 * 0.0035719);
    j["fluid"]["water_boxes"][0]["max"][1] = serde_json::json!(2.0 * 0.0035719);
    j["fluid"]["time"]["end"] = serde_json::json!(end);
    j["fluid"]["output"]["every"] = serde_json::json!(every);
    let case = dir.join("small_dam_break.json");
    std::fs::write(&case, j.to_string()).unwrap();
    case
}

/// `cdema run CASE --backend B --out OUT ARGS…`: `None` when the GPU is asked for and there is
/// no adapter (skipped out loud), else the output (exit 0 asserted) and summary.json.
fn run(case: &Path, backend: &str, out: &Path, args: &[&str]) -> Option<serde_json::Value> {
    let mut a = vec!["run", case.to_str().unwrap(), "--backend", backend, "--out", out.to_str().unwrap()];
    a.extend_from_slice(args);
    let o = cdema(&a);
    let err = String::from_utf8_lossy(&o.stderr);
    if backend == "gpu" && o.status.code() != Some(0) && !gpu_required() && err.contains("adapter") {
        println!("SKIPPED (gpu): no GPU adapter ({err})");
        return None;
    }
    assert_eq!(o.status.code(), Some(0), "{backend} {args:?}: {err}");
    Some(serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap())
}

/// The rows of fluid_series.csv as numbers (header dropped).
fn series(out: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(out.join("fluid_series.csv")).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("t_s,dt_s,"));
    lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect()
}

/// Files in `out` whose name ends with `ext`.
fn files_ending(out: &Path, ext: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(ext))
        .collect();
    v.sort();
    v
}

/// `--steps 7` on a case that ends within its first step: 7 fluid steps (summary, series rows), a
/// time past the case's end (the end time no longer caps Δt), the last frame at the last
/// step's time.
fn steps_flag(backend: &str) {
    let d = scratch(&format!("flags_steps_{backend}"));
    let case = small_dam_break(&d, 0.005, 1.0);
    let out = d.join("out");
    let Some(s) = run(&case, backend, &out, &["--steps", "7"]) else { return };
    assert_eq!(s["steps"], 7, "{s:#}");
    assert_eq!(s["steps_requested"], 7, "{s:#}");
    let rows = series(&out);
    assert_eq!(rows.len(), 7, "one series row per fluid step");
    assert_eq!(s["series_rows"], 7, "{s:#}");
    let t = s["sim_time_s"].as_f64().unwrap();
    // The row's t is printed with 10 significant digits.
    assert!((rows[6][0] - t).abs() <= 1e-9 * t, "last row t {} vs summary {t}", rows[6][0]);
    // Σ Δt of the rows (printed with 7 digits) is the time reached.
    let sum: f64 = rows.iter().map(|r| r[1]).sum();
    assert!((sum - t).abs() <= 1e-6 * t, "Σ dt {sum} vs {t}");
    assert!(t > 0.005, "ran past the case's end time 0.005 s: t = {t}");
    assert!(s["water"].get("end_time_s").is_none(), "no end time asked for: {s:#}");
    // Frames at t = 0 and at the last step (output.every 1 s is longer than the run).
    assert_eq!(files_ending(&out, ".vti"), ["fluid_00000.vti", "fluid_00001.vti"]);
    assert_eq!(s["frames"], 2, "{s:#}");
    let pvd = std::fs::read_to_string(out.join("fluid.pvd")).unwrap();
    assert!(pvd.contains(&format!("timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"fluid_00001.vti\"")), "{pvd}");
}

/// `--until 0.05` on a case that ends at 0.162 s: the run ends at 0.05 s exactly (its last Δt
/// lands on it), the summary's steps are the series rows, the end time is reported.
fn until_flag(backend: &str) {
    let d = scratch(&format!("flags_until_{backend}"));
    let case = small_dam_break(&d, 0.162, 0.01);
    let out = d.join("out");
    let Some(s) = run(&case, backend, &out, &["--until", "0.05"]) else { return };
    let t = s["sim_time_s"].as_f64().unwrap();
    assert!((t - 0.05).abs() <= 1e-12, "sim time {t}");
    assert_eq!(s["water"]["end_time_s"], 0.05, "{s:#}");
    let rows = series(&out);
    assert_eq!(s["steps"].as_u64().unwrap(), rows.len() as u64, "{s:#}");
    assert!(s.get("steps_requested").is_none(), "{s:#}");
    // Frames: t = 0, the first steps at or past 0.01, 0.02, … s (one frame per step at most),
    // and the end: at least three.
    let vti = files_ending(&out, ".vti");
    assert!(vti.len() >= 3, "{vti:?}");
    let pvd = std::fs::read_to_string(out.join("fluid.pvd")).unwrap();
    let last = pvd.lines().rfind(|l| l.contains("<DataSet ")).unwrap().to_string();
    assert!(last.contains(&format!("timestep=\"{t:e}\"")), "the last frame is the end state: {last}");
    assert_eq!(s["frames"].as_u64().unwrap(), vti.len() as u64);
}

/// `--no-frames`: no `.vti`, no surface file, no fluid.pvd; series and summary as usual.
fn no_frames_flag(backend: &str) {
    let d = scratch(&format!("flags_no_frames_{backend}"));
    let case = small_dam_break(&d, 0.03, 0.002);
    let out = d.join("out");
    let Some(s) = run(&case, backend, &out, &["--no-frames"]) else { return };
    assert_eq!(s["frames"], 0, "{s:#}");
    assert!(files_ending(&out, ".vti").is_empty() && files_ending(&out, ".csv") == ["fluid_series.csv"]);
    assert!(!out.join("fluid.pvd").exists());
    assert_eq!(s["steps"].as_u64().unwrap(), series(&out).len() as u64);
    assert!((s["sim_time_s"].as_f64().unwrap() - 0.03).abs() <= 1e-12, "{s:#}");
    assert!(s["steps"].as_u64().unwrap() >= 3, "{s:#}");
    assert_eq!(s["status"], "ok");
}

#[test]
fn water_steps_flag_cpu() {
    steps_flag("cpu");
}

#[test]
fn water_until_flag_cpu() {
    until_flag("cpu");
}

#[test]
fn water_no_frames_flag_cpu() {
    no_frames_flag("cpu");
}

#[test]
fn water_steps_flag_gpu() {
    steps_flag("gpu");
}

#[test]
fn water_until_flag_gpu() {
    until_flag("gpu");
}

#[test]
fn water_no_frames_flag_gpu() {
    no_frames_flag("gpu");
}

/// `--steps` changes no bits: the 4 rows of `--steps 4` (to t ≈ 0.033 s) are, byte for byte,
/// the first 4 rows of `--until 0.1` (the end-time cap only shortens a Δt within 2 Δt of the
/// end, long after step 4 here).
#[test]
fn water_steps_are_the_first_steps_of_a_longer_run_cpu() {
    let d = scratch("flags_steps_until_cpu");
    let case = small_dam_break(&d, 0.162, 1.0);
    let (a, b) = (d.join("steps"), d.join("until"));
    let Some(sa) = run(&case, "cpu", &a, &["--steps", "4", "--no-frames"]) else { return };
    let Some(sb) = run(&case, "cpu", &b, &["--until", "0.1", "--no-frames"]) else { return };
    assert!(sb["steps"].as_u64().unwrap() >= 6, "{sb:#}");
    assert!(sa["sim_time_s"].as_f64().unwrap() < 0.1 - 2.0 * 0.02, "{sa:#}");
    let lines = |out: &Path| std::fs::read_to_string(out.join("fluid_series.csv")).unwrap();
    let (la, lb) = (lines(&a), lines(&b));
    let (la, lb): (Vec<&str>, Vec<&str>) = (la.lines().collect(), lb.lines().collect());
    assert_eq!(la.len(), 5);
    assert_eq!(la[..], lb[..5]);
}
