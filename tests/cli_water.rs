//! Water-only cases through the CLI: `run` on the bundled dam break writes VTK image-data
//! frames and a summary (no DEM pass), `check` reports the parts, and a case mixing water with
//! spheres is refused with a clear error (the coupling does not exist yet).

use std::path::PathBuf;
use std::process::Command;

fn cdema(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cdema")).args(args).output().expect("run cdema")
}

fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn dam_break_runs_water_only_and_writes_frames() {
    let out = scratch("cli_dam_break");
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break.json");
    let o = cdema(&["run", case, "--backend", "cpu", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("dem: off"), "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["parts"]["fluid"], true);
    assert_eq!(s["parts"]["dem"], false);
    assert!(s["water_volume_m3"]["relative_error"].as_f64().unwrap() < 1e-4);
    let vti = std::fs::read_dir(&out).unwrap().filter(|e| {
        e.as_ref().unwrap().path().extension().is_some_and(|x| x == "vti")
    });
    let vti: Vec<String> = vti.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(vti.len() >= 2, "VTK image-data frames");
    let pvd = std::fs::read_to_string(out.join("fluid.pvd")).unwrap();
    for f in &vti {
        assert!(pvd.contains(&format!("file=\"{f}\"")), "fluid.pvd lists {f}");
    }
    let c = cdema(&["check", case]);
    assert_eq!(c.status.code(), Some(0));
    let text = String::from_utf8_lossy(&c.stdout);
    assert!(text.contains("fluid: on") && text.contains("dem: off") && text.contains("time step: adaptive"), "{text}");
}

/// Water with DEM parts is a coupled case (docs/CASE_FORMAT.md, "Coupled cases"): its DEM part
/// must then be a whole DEM case, and a missing part is named.
#[test]
fn water_with_an_incomplete_dem_part_is_refused_clearly() {
    let d = scratch("cli_water_mixed");
    let case = d.join("mixed.json");
    std::fs::write(
        &case,
        r#"{ "name": "mixed", "fluid": { "cells": [4,1,4], "cell_size": 0.1, "time": {"end": 0.1},
             "boundaries": {"x_min":{"kind":"no_slip"},"x_max":{"kind":"no_slip"},
               "y_min":{"kind":"periodic"},"y_max":{"kind":"periodic"},
               "z_min":{"kind":"no_slip"},"z_max":{"kind":"free_slip"}} },
             "spheres": [] }"#,
    )
    .unwrap();
    let o = cdema(&["check", case.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("mixed.json") && err.contains("domain") && err.contains("missing field"), "{err}");
}

fn gpu_required() -> bool {
    std::env::var("CDEMA_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// `run --backend gpu` on the bundled dam break: the whole fluid step on the GPU, frames,
/// summary with the solver statistics; the volume kept to 1e-4 (f32 state).
#[test]
fn dam_break_runs_on_the_gpu_backend() {
    let out = scratch("cli_dam_break_gpu");
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break.json");
    let o = cdema(&["run", case, "--backend", "gpu", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    if o.status.code() != Some(0) && !gpu_required() && err.contains("adapter") {
        println!("SKIPPED: no GPU adapter ({err})");
        return;
    }
    assert_eq!(o.status.code(), Some(0), "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    println!("{}", serde_json::to_string_pretty(&s).unwrap());
    assert_eq!(s["backend"], "gpu");
    assert!(s["water_volume_m3"]["relative_error"].as_f64().unwrap() < 1e-4);
    assert!(s["max_cfl"].as_f64().unwrap() <= 0.5 + 1e-9);
    assert_eq!(s["pressure_solver"]["unconverged_solves"], 0);
    let series = std::fs::read_to_string(out.join("fluid_series.csv")).unwrap();
    assert!(series.starts_with("t_s,dt_s,iter1,res1,iter2,res2,volume_m3,max_speed_m_s,max_div_1_s,cfl"));
    let vti = std::fs::read_dir(&out).unwrap().filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "vti"));
    assert!(vti.count() >= 2, "VTK image-data frames");
}

/// `compare` on the bundled dam break (60 steps, the GPU replaying the CPU's Δt): water
/// volume, displaced water, water-weighted velocity and pressure within the command's
/// tolerances (exit 0), the table printed.
#[test]
fn compare_runs_on_a_water_case() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break.json");
    let o = cdema(&["compare", case, "--steps", "60"]);
    let text = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    if o.status.code() != Some(0) && !gpu_required() && err.contains("adapter") {
        println!("SKIPPED: no GPU adapter ({err})");
        return;
    }
    println!("{text}");
    assert_eq!(o.status.code(), Some(0), "{text}{err}");
    assert!(text.contains("water displaced") && text.contains("compare: ok"), "{text}");
}

/// A grid over the adapter's buffer limits on `--backend gpu`: exit 2, the message names the
/// case file, `fluid.cells` and the fix; nothing is simulated. The grid is sized from this
/// adapter's limit (a 2^k × 2^k × 2^k/2 box whose padded face-velocity buffer exceeds it).
#[test]
fn water_grid_over_gpu_limits_is_refused() {
    let ctx = match cdema::gpu::GpuContext::new() {
        Ok(c) => c,
        Err(e) => {
            assert!(!gpu_required(), "CDEMA_REQUIRE_GPU=1 but no GPU adapter: {e}");
            println!("SKIPPED: no GPU adapter ({e})");
            return;
        }
    };
    let l = ctx.device.limits();
    let limit = l.max_storage_buffer_binding_size.min(l.max_buffer_size);
    let mut n = 64u64;
    while 4 * n * n * n / 2 <= limit {
        n *= 2;
    }
    if n * n * n / 2 >= 1 << 28 {
        println!("SKIPPED: this adapter's limit ({limit} bytes) is above what the case cell cap can exceed");
        return;
    }
    drop(ctx);
    let d = scratch("cli_water_huge");
    let case = d.join("huge.json");
    std::fs::write(
        &case,
        format!(
            r#"{{ "name": "huge", "fluid": {{ "cells": [{n},{n},{}], "cell_size": 0.001, "time": {{"end": 0.1}},
             "boundaries": {{"x_min":{{"kind":"no_slip"}},"x_max":{{"kind":"no_slip"}},
               "y_min":{{"kind":"no_slip"}},"y_max":{{"kind":"no_slip"}},
               "z_min":{{"kind":"no_slip"}},"z_max":{{"kind":"free_slip"}}}} }} }}"#,
            n / 2
        ),
    )
    .unwrap();
    let o = cdema(&["run", case.to_str().unwrap(), "--backend", "gpu", "--out", d.join("out").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("huge.json") && err.contains("fluid.cells") && err.contains("--backend cpu"), "{err}");
}

/// A fixed `time.dt` that the accelerating dam break outgrows: on each backend the run stops
/// with exit 3 and a message naming `time.dt` and the Courant number; the series written so far
/// and a `failed` summary stay in the output folder.
#[test]
fn unstable_fixed_dt_stops_the_water_run_on_both_backends() {
    let d = scratch("cli_water_fixed_dt");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break.json")).unwrap();
    let text = text.replace(r#""time": { "end": 0.162, "cfl": 0.5 }"#, r#""time": { "end": 0.162, "dt": 0.005 }"#);
    assert!(text.contains(r#""dt": 0.005"#));
    let case = d.join("fixed_dt.json");
    std::fs::write(&case, text).unwrap();
    for backend in ["cpu", "gpu"] {
        let out = d.join(backend);
        let o = cdema(&["run", case.to_str().unwrap(), "--backend", backend, "--out", out.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        if backend == "gpu" && o.status.code() != Some(3) && !gpu_required() && err.contains("adapter") {
            println!("SKIPPED (gpu): no GPU adapter ({err})");
            continue;
        }
        println!("{backend}: {err}");
        assert_eq!(o.status.code(), Some(3), "{backend}: {err}");
        assert!(err.contains("time.dt") && err.contains("Courant"), "{backend}: {err}");
        let series = std::fs::read_to_string(out.join("fluid_series.csv")).unwrap();
        assert!(series.lines().count() > 2, "{backend}: series kept");
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["status"], "failed");
    }
}

/// `cdema` with extra environment.
fn cdema_env(args: &[&str], set: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cdema"));
    c.args(args);
    for (k, v) in set {
        c.env(k, v);
    }
    c.output().expect("run cdema")
}

/// The dam break as a JSON value, to vary.
fn dam_break_json() -> serde_json::Value {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break.json");
    serde_json::from_str(&std::fs::read_to_string(case).unwrap()).unwrap()
}

/// The issue's case: 1024 × 512 × 480 cells. On a 24 GiB machine (the limit set to 24 GiB, so
/// the test does not depend on this machine) `check` warns with both numbers and exits 0, and
/// `run` refuses with exit 2 before allocating or writing anything. The estimate is over
/// 24 GiB whatever the exact per-cell count (at least the 16 f64 per cell the old line printed,
/// 30 GiB), so the refusal cannot depend on the estimate's details.
#[test]
fn water_grid_over_the_memory_is_refused() {
    let d = scratch("cli_water_memory");
    let mut j = dam_break_json();
    j["fluid"]["cells"] = serde_json::json!([1024, 512, 480]);
    j["fluid"]["boundaries"]["y_min"] = serde_json::json!({"kind": "no_slip"});
    j["fluid"]["boundaries"]["y_max"] = serde_json::json!({"kind": "no_slip"});
    let case = d.join("big.json");
    std::fs::write(&case, j.to_string()).unwrap();
    let case = case.to_str().unwrap();
    let gib24 = (24u64 << 30).to_string();
    let env = [("CDEMA_MEMORY_LIMIT_BYTES", gib24.as_str())];
    let c = cdema_env(&["check", case, "--backend", "cpu"], &env);
    let out = String::from_utf8_lossy(&c.stdout);
    assert_eq!(c.status.code(), Some(0), "{out}{}", String::from_utf8_lossy(&c.stderr));
    assert!(out.contains("warning: memory: the water grid"), "{out}");
    assert!(out.contains("24.00 GiB available"), "{out}");
    let dir = d.join("out");
    let o = cdema_env(&["run", case, "--backend", "cpu", "--out", dir.to_str().unwrap()], &env);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("({gib24} bytes) available")), "{err}");
    let need: u64 = err.split("GiB (").nth(1).and_then(|s| s.split(' ').next()).and_then(|s| s.parse().ok()).unwrap();
    assert!(need > 30 << 30, "estimate {need} bytes below the 16 f64 per cell of the grid fields alone: {err}");
    assert!(!dir.exists(), "a refused run writes nothing");
}

/// The same refusal from the machine's own memory (/proc/meminfo, no override): the largest
/// grid a case may have (2^28 cells) needs about 90 GiB. Linux only (elsewhere the check is
/// skipped with a notice); skipped out loud on a machine with that much memory available
/// (the run would start).
#[cfg(target_os = "linux")]
#[test]
fn water_grid_over_the_machines_memory_is_refused() {
    let d = scratch("cli_water_memory_machine");
    let mut j = dam_break_json();
    j["fluid"]["cells"] = serde_json::json!([1024, 512, 512]);
    j["fluid"]["boundaries"]["y_min"] = serde_json::json!({"kind": "no_slip"});
    j["fluid"]["boundaries"]["y_max"] = serde_json::json!({"kind": "no_slip"});
    let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap();
    let (_, available) = cdema::memory::parse_meminfo(&meminfo).unwrap();
    if available > 80 << 30 {
        eprintln!("SKIPPED: {available} bytes available, the 2^28-cell grid may fit");
        return;
    }
    let case = d.join("huge.json");
    std::fs::write(&case, j.to_string()).unwrap();
    let dir = d.join("out");
    let mut c = Command::new(env!("CARGO_BIN_EXE_cdema"));
    c.args(["run", case.to_str().unwrap(), "--backend", "cpu", "--out", dir.to_str().unwrap()]);
    let o = c.env_remove("CDEMA_MEMORY_LIMIT_BYTES").output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("installed (/proc/meminfo)"), "{err}");
    assert!(!dir.exists());
}

/// `--force` passes the memory gate: the dam break under a 1000-byte limit runs to the end.
/// Also the last state is a frame when `output.every` is longer than the run: frames at t = 0
/// and at the end time, both in fluid.pvd, the last at the summary's final time.
#[test]
fn forced_run_and_the_last_water_frame() {
    let d = scratch("cli_water_force");
    let mut j = dam_break_json();
    j["fluid"]["time"]["end"] = serde_json::json!(0.02);
    j["fluid"]["output"]["every"] = serde_json::json!(1.0);
    let case = d.join("short.json");
    std::fs::write(&case, j.to_string()).unwrap();
    let case = case.to_str().unwrap();
    let env = [("CDEMA_MEMORY_LIMIT_BYTES", "1000")];
    let dir = d.join("out");
    let o = cdema_env(&["run", case, "--backend", "cpu", "--out", dir.to_str().unwrap()], &env);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    let o = cdema_env(&["run", case, "--backend", "cpu", "--out", dir.to_str().unwrap(), "--force"], &env);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("warning: --force"), "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let t_end = s["sim_time_s"].as_f64().unwrap();
    assert!((t_end - 0.02).abs() < 1e-12, "{s:#}");
    assert_eq!(s["frames"], 2, "{s:#}");
    let pvd = std::fs::read_to_string(dir.join("fluid.pvd")).unwrap();
    let sets: Vec<&str> = pvd.lines().filter(|l| l.contains("<DataSet ")).collect();
    assert_eq!(sets.len(), 2, "{pvd}");
    assert!(sets[0].contains("timestep=\"0e0\"") && sets[0].contains("fluid_00000.vti"), "{pvd}");
    assert!(sets[1].contains(&format!("timestep=\"{t_end:e}\"")) && sets[1].contains("fluid_00001.vti"), "{pvd}");
    assert!(dir.join("fluid_00001.vti").exists() && dir.join("surface_00001.csv").exists());
}

/// `run --until T` on a water-only case ends at T (the validation cavity: 60 s by its case,
/// 0.05 s here, a few dozen steps), and `--steps`, which has no meaning for an adaptive Δt,
/// is refused as bad input naming the flag (exit 2) instead of being ignored.
#[test]
fn water_run_honours_until_and_refuses_steps() {
    let out = scratch("cli_water_until");
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/validation/cavity_re100.json");
    let o = cdema(&["run", case, "--backend", "cpu", "--until", "0.05", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let t = s["sim_time_s"].as_f64().unwrap();
    assert!((t - 0.05).abs() < 1e-12, "sim time {t}");
    let o = cdema(&["run", case, "--backend", "cpu", "--steps", "3", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--steps") && err.contains("--until"), "{err}");
}

/// A water-only case may carry a free-text `description` (the validation cases say there what
/// `cdema validate` does with them); one that is not a string is bad input naming the field.
#[test]
fn water_case_description_must_be_text() {
    let d = scratch("cli_water_description");
    let case = d.join("described.json");
    let text = r#"{ "name": "described", "description": DESC, "fluid": { "cells": [4,1,4], "cell_size": 0.1, "time": {"end": 0.1},
             "boundaries": {"x_min":{"kind":"no_slip"},"x_max":{"kind":"no_slip"},
               "y_min":{"kind":"periodic"},"y_max":{"kind":"periodic"},
               "z_min":{"kind":"no_slip"},"z_max":{"kind":"free_slip"}} } }"#;
    std::fs::write(&case, text.replace("DESC", "\"a 4x4 box\"")).unwrap();
    let o = cdema(&["check", case.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(&case, text.replace("DESC", "3")).unwrap();
    let o = cdema(&["check", case.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("described.json: description: must be a string"), "{err}");
}
