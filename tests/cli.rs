//! The `cdema` binary end to end, on the CPU backend (no GPU needed): `check` of the bundled
//! cases and of invalid ones, a tiny `run` and its files, a run that must stop, an invalid case
//! that must not touch an existing output directory, and `info`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn cdema(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cdema"))
        .args(args)
        .output()
        .expect("cdema starts")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A fresh scratch folder inside target/ for one test.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli").join(name);
    if d.exists() {
        std::fs::remove_dir_all(&d).unwrap();
    }
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn no_panic(o: &Output) {
    let err = text(&o.stderr);
    assert!(!err.contains("panicked"), "panic: {err}");
}

/// Eight glass spheres on a 2×2×2 lattice above a floor, 200 steps.
const TINY: &str = r#"{
  "name": "tiny",
  "domain": { "min": [0, 0, 0], "max": [0.04, 0.04, 0.06] },
  "time": { "dt": "auto", "steps": 200 },
  "materials": [ { "name": "glass", "density": 2500 } ],
  "default_contact": { "model": "linear", "k_n": 1e4, "restitution": 0.5, "friction": 0.3 },
  "generators": [
    { "kind": "lattice", "min": [0.01, 0.01, 0.006], "max": [0.03, 0.03, 0.03], "spacing": 0.02,
      "radius": 0.005, "material": "glass", "velocity": [0, 0, -0.5] }
  ],
  "walls": [ { "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "glass" } ],
  "output": { "frame_every": 50, "series_every": 20 }
}"#;

fn write_case(dir: &Path, name: &str, json: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, json).unwrap();
    p
}

#[test]
fn check_bundled_cases_exit_0() {
    let cases = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    let mut n = 0;
    for e in std::fs::read_dir(&cases).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "json") {
            let o = cdema(&["check", p.to_str().unwrap(), "--backend", "cpu"]);
            no_panic(&o);
            assert_eq!(o.status.code(), Some(0), "{}: {}", p.display(), text(&o.stderr));
            let out = text(&o.stdout);
            // Water-only cases report the fluid part instead of the DEM time step; coupled
            // cases both parts, the coupling and the memory per backend.
            let keys: &[&str] = if out.contains("coupling: on") {
                &["dem: ", "fluid: on", "coupling: on", "time step: DEM dt", "dt_stable", "memory (cpu)", "memory (gpu)"]
            } else if out.contains("fluid: on") {
                &["dem: off", "fluid: on", "memory: "]
            } else {
                &["dem: ", "fluid: off", "time step: ", "dt_stable", "steps: ", "memory: "]
            };
            for k in keys {
                assert!(out.contains(k), "{}: no {k:?} in\n{out}", p.display());
            }
            n += 1;
        }
    }
    assert!(n > 0, "no bundled cases in {}", cases.display());
}

#[test]
fn check_invalid_case_exits_2_naming_file_and_path() {
    let d = scratch("check_invalid");
    let bad_radius = TINY.replace("\"radius\": 0.005", "\"radius\": -0.005");
    let unknown = TINY.replace("\"spacing\": 0.02", "\"spacing\": 0.02, \"spacnig\": 1");
    for (file, json, path) in [
        ("bad_radius.json", bad_radius.as_str(), "generators[0].radius"),
        ("unknown_field.json", unknown.as_str(), "generators[0]"),
        ("truncated.json", &TINY[..TINY.len() / 2], "invalid JSON"),
    ] {
        let p = write_case(&d, file, json);
        let o = cdema(&["check", p.to_str().unwrap()]);
        no_panic(&o);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{file}: {err}");
        assert!(err.starts_with("error: "), "{file}: {err}");
        assert!(err.contains(file), "{file}: file name missing in {err}");
        assert!(err.contains(path), "{file}: {path:?} missing in {err}");
    }
    let o = cdema(&["check", d.join("missing.json").to_str().unwrap()]);
    no_panic(&o);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("missing.json"));
}

#[test]
fn run_tiny_case_writes_outputs() {
    let d = scratch("run_tiny");
    let case = write_case(&d, "tiny.json", TINY);
    let out = d.join("out");
    let o = cdema(&["run", case.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap(), "--threads", "2"]);
    no_panic(&o);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("steps      200"), "{stdout}");
    assert!(stdout.contains(out.to_str().unwrap()), "{stdout}");

    // series.csv: header, rows at 0, 20, …, 200.
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let mut lines = series.lines();
    assert_eq!(
        lines.next(),
        Some("t_s,step,kinetic_j,potential_j,elastic_j,dissipated_j,contact_work_j,walls_j,balance_error_j,contacts")
    );
    let rows: Vec<Vec<f64>> =
        lines.map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 11);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), 10);
        assert_eq!(r[1], (20 * k) as f64);
        assert!(r.iter().all(|x| x.is_finite()));
    }
    assert_eq!(rows[0][8], 0.0, "balance error at step 0");

    // summary.json.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for k in [
        "case", "backend", "adapter", "status", "steps", "dt_s", "sim_time_s", "wall_time_s",
        "steps_per_s", "sphere_steps_per_s", "energy_j", "counts", "timings_s", "time_step",
    ] {
        assert!(s.get(k).is_some(), "summary.json lacks {k}: {s:#}");
    }
    assert_eq!(s["status"], "ok");
    assert!(s.get("error").is_none());
    assert_eq!(s["backend"], "cpu");
    assert_eq!(s["case"]["name"], "tiny");
    assert!(s["case"]["path"].as_str().unwrap().ends_with("tiny.json"));
    assert_eq!(s["steps"], 200);
    for k in [
        "kinetic", "potential", "elastic", "dissipated", "contact_work", "walls", "initial_total",
        "balance_error", "balance_relative",
    ] {
        assert!(s["energy_j"][k].is_f64(), "energy_j.{k}: {s:#}");
    }
    for k in ["spheres", "bodies", "walls", "contacts_final", "contacts_max", "rebuilds", "max_neighbors"] {
        assert!(s["counts"][k].is_u64(), "counts.{k}: {s:#}");
    }
    assert_eq!(s["counts"]["spheres"], 8);
    assert_eq!(s["counts"]["walls"], 1);
    assert!(s["timings_s"].is_object());
    for k in ["dt_s", "auto", "contact_time_min_s", "dt_stable_s", "steps_per_contact"] {
        assert!(s["time_step"].get(k).is_some(), "time_step.{k}: {s:#}");
    }
    // The spheres fall onto the floor: some contact happened, with the wall.
    assert!(s["counts"]["contacts_max"].as_u64().unwrap() > 0, "{s:#}");

    // Frames at 0, 50, …, 200 and the collection listing them.
    let pvd = std::fs::read_to_string(out.join("frames.pvd")).unwrap();
    for k in 0..5 {
        let name = format!("frames/frame_{k:05}.vtp");
        assert!(pvd.contains(&format!("file=\"{name}\"")), "{pvd}");
        let vtp = std::fs::read_to_string(out.join(&name)).unwrap();
        assert!(vtp.contains("NumberOfPoints=\"8\""));
        assert!(vtp.trim_end().ends_with("</VTKFile>"));
    }
    assert_eq!(pvd.matches("<DataSet ").count(), 5);
    assert!(!out.join("frames/frame_00005.vtp").exists());

    // --no-frames and --until: no frames, steps from the time.
    let out2 = d.join("out2");
    let dt = s["dt_s"].as_f64().unwrap();
    let until = format!("{:e}", 30.0 * dt);
    let o = cdema(&[
        "run", case.to_str().unwrap(), "--backend", "cpu", "--out", out2.to_str().unwrap(),
        "--no-frames", "--until", &until,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let s2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out2.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s2["steps"], 30);
    assert!(!out2.join("frames").exists() && !out2.join("frames.pvd").exists());
    // Rows at 0, 20 and the last step.
    assert_eq!(std::fs::read_to_string(out2.join("series.csv")).unwrap().lines().count(), 4);
}

#[test]
fn invalid_case_leaves_out_dir_untouched() {
    let d = scratch("invalid_keeps_out");
    let out = d.join("out");
    std::fs::create_dir_all(out.join("frames")).unwrap();
    let files = [
        ("series.csv", "old series"),
        ("summary.json", "{\"old\": true}"),
        ("frames.pvd", "old pvd"),
        ("frames/frame_00000.vtp", "old frame"),
        ("notes.txt", "mine"),
    ];
    for (f, c) in files {
        std::fs::write(out.join(f), c).unwrap();
    }
    let bad = write_case(&d, "bad.json", &TINY.replace("\"density\": 2500", "\"density\": -1"));
    let o = cdema(&["run", bad.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap()]);
    no_panic(&o);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("bad.json"));
    for (f, c) in files {
        assert_eq!(std::fs::read_to_string(out.join(f)).unwrap(), c, "{f} changed");
    }
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 4 + 1);

    // A missing output directory is not created for an invalid case.
    let fresh = d.join("fresh");
    let o = cdema(&["run", bad.to_str().unwrap(), "--backend", "cpu", "--out", fresh.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!fresh.exists());
}

/// A fixed step far above the stability limit: the run stops with exit 3 and a failed summary,
/// keeping the rows it wrote.
#[test]
fn unstable_run_stops_with_failed_summary() {
    let d = scratch("blowup");
    let json = TINY
        .replace("\"dt\": \"auto\", \"steps\": 200", "\"dt\": 2e-3, \"steps\": 2000, \"allow_unstable\": true")
        .replace("\"restitution\": 0.5", "\"restitution\": 1.0");
    let case = write_case(&d, "unstable.json", &json);
    let out = d.join("out");
    let o = cdema(&["run", case.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap()]);
    no_panic(&o);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("error: blow-up at step"), "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains("blow-up"), "{s:#}");
    assert!(s["steps"].as_u64().unwrap() < 2000);
    let rows = std::fs::read_to_string(out.join("series.csv")).unwrap().lines().count();
    assert!(rows >= 2, "series rows kept");
}

/// The driver's own check: with a row every step and a tight `blowup.energy_growth`, an
/// unstable step is caught by the energy balance (before any overlap limit), naming a sphere.
#[test]
fn energy_growth_stops_run() {
    let d = scratch("energy_growth");
    // dt = 8 × dt_stable of this case (1.48e-4 s): the floor contact gains energy every step.
    let json = TINY
        .replace("\"dt\": \"auto\", \"steps\": 200", "\"dt\": 1.2e-3, \"steps\": 400, \"allow_unstable\": true")
        .replace("\"restitution\": 0.5", "\"restitution\": 1.0")
        .replace("\"series_every\": 20", "\"series_every\": 1")
        .replace("\"output\"", "\"blowup\": { \"energy_growth\": 1e-3 },\n  \"output\"");
    let case = write_case(&d, "growth.json", &json);
    let out = d.join("out");
    let o = cdema(&["run", case.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap()]);
    no_panic(&o);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains(", sphere ") && err.contains("energy grew by"), "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "failed");
    let stopped = s["failed_at_step"].as_u64().unwrap();
    assert_eq!(s["steps"].as_u64().unwrap(), stopped, "the check ran on a snapshot it had");
    // The row of the step that failed is in the series, with its balance error.
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let last: Vec<f64> = series.lines().last().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    assert_eq!(last[1], stopped as f64);
    assert!(last[8] > 0.0);
}

#[test]
fn usage_errors_exit_2() {
    let o = cdema(&["run", "x.json", "--steps", "5", "--until", "1"]);
    assert_eq!(o.status.code(), Some(2));
    let o = cdema(&["run", "x.json", "--until", "-1"]);
    assert_eq!(o.status.code(), Some(2));
    let o = cdema(&["run", "x.json", "--backend", "tpu"]);
    assert_eq!(o.status.code(), Some(2));
    no_panic(&o);
}

#[test]
fn info_exits_0() {
    let o = cdema(&["info"]);
    no_panic(&o);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(!text(&o.stdout).trim().is_empty());
}

/// `compare` on the tiny case: CPU and GPU agree within the printed tolerances (any adapter,
/// llvmpipe included). Skips out loud without one; `CDEMA_REQUIRE_GPU=1` makes that a failure.
#[test]
fn compare_tiny_case_passes() {
    if let Err(e) = cdema::gpu::GpuContext::new() {
        assert!(std::env::var("CDEMA_REQUIRE_GPU").map_or(true, |v| v != "1"), "no adapter: {e}");
        eprintln!("SKIPPED: no adapter ({e})");
        return;
    }
    let d = scratch("compare");
    let case = write_case(&d, "tiny.json", TINY);
    let o = cdema(&["compare", case.to_str().unwrap(), "--steps", "200"]);
    no_panic(&o);
    let out = text(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{out}\n{}", text(&o.stderr));
    for k in ["position [m]", "velocity [m/s]", "sphere energy account [J]", "contacts total", "compare: ok"] {
        assert!(out.contains(k), "no {k:?} in\n{out}");
    }

    // And a run on the GPU path writes the same files.
    let out_dir = d.join("out_gpu");
    let o = cdema(&["run", case.to_str().unwrap(), "--backend", "gpu", "--out", out_dir.to_str().unwrap()]);
    no_panic(&o);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["backend"], "gpu");
    assert_eq!(s["status"], "ok");
    assert_eq!(s["steps"], 200);
    assert!(out_dir.join("frames.pvd").exists() && out_dir.join("series.csv").exists());
}

/// `cdema` with extra environment (`set`) and variables removed (`unset`).
fn cdema_env(args: &[&str], set: &[(&str, &str)], unset: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cdema"));
    c.args(args);
    for (k, v) in set {
        c.env(k, v);
    }
    for k in unset {
        c.env_remove(k);
    }
    c.output().expect("cdema starts")
}

/// (timestep, file) of every `<DataSet>` of a `.pvd` collection.
fn pvd_entries(pvd: &str) -> Vec<(f64, String)> {
    pvd.lines()
        .filter(|l| l.contains("<DataSet "))
        .map(|l| {
            let attr = |k: &str| {
                let s = &l[l.find(&format!("{k}=\"")).unwrap() + k.len() + 2..];
                s[..s.find('"').unwrap()].to_string()
            };
            (attr("timestep").parse().unwrap(), attr("file"))
        })
        .collect()
}

/// The last state is a frame whatever `frame_every` is: with `frame_every` over the step count
/// the frames are step 0 and the last step (before, only step 0 was written), and with a step
/// count that is not a multiple, the frames are 0, 50, 100 and the last step 130. Times in the
/// collection are step × dt (the summary's dt; same formula as the driver, so exact to print
/// precision).
#[test]
fn last_state_is_always_a_frame() {
    let d = scratch("last_frame");
    let case = write_case(&d, "tiny.json", &TINY.replace("\"frame_every\": 50", "\"frame_every\": 1000"));
    let out = d.join("out");
    let o = cdema(&["run", case.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let dt = s["dt_s"].as_f64().unwrap();
    let e = pvd_entries(&std::fs::read_to_string(out.join("frames.pvd")).unwrap());
    let files: Vec<&str> = e.iter().map(|(_, f)| f.as_str()).collect();
    assert_eq!(files, ["frames/frame_00000.vtp", "frames/frame_00001.vtp"], "{e:?}");
    assert_eq!(e[0].0, 0.0);
    // {:e} prints the shortest round-trip form: the same f64 as 200 × dt.
    assert_eq!(e[1].0, 200.0 * dt, "{e:?}");
    assert!(out.join("frames/frame_00001.vtp").exists());
    assert_eq!(s["counts"]["frames"], 2, "{s:#}");

    let out2 = d.join("out2");
    let case2 = write_case(&d, "tiny50.json", TINY);
    let o = cdema(&["run", case2.to_str().unwrap(), "--backend", "cpu", "--out", out2.to_str().unwrap(), "--steps", "130"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let e = pvd_entries(&std::fs::read_to_string(out2.join("frames.pvd")).unwrap());
    let times: Vec<f64> = e.iter().map(|(t, _)| *t).collect();
    assert_eq!(times, [0.0, 50.0 * dt, 100.0 * dt, 130.0 * dt], "{e:?}");
}

/// Memory: a case over the available memory (lowered with CDEMA_MEMORY_LIMIT_BYTES) makes
/// `check` warn (exit 0) and `run` refuse with exit 2 before writing anything, both numbers in
/// the message; `--force` runs it. Under a generous limit `run` needs no `--force`.
#[test]
fn run_refuses_a_case_over_the_memory_unless_forced() {
    let d = scratch("memory_gate");
    let case = write_case(&d, "tiny.json", TINY);
    let case = case.to_str().unwrap();
    let low = [("CDEMA_MEMORY_LIMIT_BYTES", "1000")];
    let c = cdema_env(&["check", case, "--backend", "cpu"], &low, &[]);
    assert_eq!(c.status.code(), Some(0), "{}", text(&c.stderr));
    let out = text(&c.stdout);
    assert!(out.contains("warning: memory:") && out.contains("1000 B available"), "{out}");
    assert!(out.contains("refuses this case (exit 2) unless --force"), "{out}");

    let dir = d.join("out");
    let o = cdema_env(&["run", case, "--backend", "cpu", "--out", dir.to_str().unwrap()], &low, &[]);
    no_panic(&o);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("the DEM state buffers needs about"), "{err}");
    assert!(err.contains("(1000 bytes) available"), "{err}");
    assert!(err.contains("--force"), "{err}");
    assert!(!dir.exists(), "a refused run writes nothing");

    let o = cdema_env(&["run", case, "--backend", "cpu", "--out", dir.to_str().unwrap(), "--force"], &low, &[]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("warning: --force"), "{err}");
    assert!(dir.join("summary.json").exists());

    let high = [("CDEMA_MEMORY_LIMIT_BYTES", "1000000000")];
    let c = cdema_env(&["check", case, "--backend", "cpu"], &high, &[]);
    assert!(text(&c.stdout).contains("memory check: ok"), "{}", text(&c.stdout));
    let dir2 = d.join("out2");
    let o = cdema_env(&["run", case, "--backend", "cpu", "--out", dir2.to_str().unwrap()], &high, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));

    let bad = [("CDEMA_MEMORY_LIMIT_BYTES", "24G")];
    let o = cdema_env(&["check", case, "--backend", "cpu"], &bad, &[]);
    assert_ne!(o.status.code(), Some(0));
    assert!(text(&o.stderr).contains("CDEMA_MEMORY_LIMIT_BYTES=\"24G\""), "{}", text(&o.stderr));
}

/// A headless shell (no XDG_RUNTIME_DIR, no Wayland): `info`, `check` and `run` (auto backend,
/// so the adapter is probed) print no `XDG_RUNTIME_DIR is invalid` line. Mesa's device-select
/// Vulkan layer printed it twice per command before `quiet_headless_probe`.
#[test]
fn headless_commands_print_no_xdg_runtime_dir_error() {
    let d = scratch("headless");
    let case = write_case(&d, "tiny.json", TINY);
    let case = case.to_str().unwrap();
    let water = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break.json");
    let out = d.join("out");
    let unset = ["XDG_RUNTIME_DIR", "WAYLAND_DISPLAY", "WAYLAND_SOCKET", "NODEVICE_SELECT", "MESA_VK_DEVICE_SELECT"];
    for args in [
        vec!["info"],
        vec!["check", case],
        vec!["check", water],
        vec!["run", case, "--steps", "10", "--out", out.to_str().unwrap()],
    ] {
        let o = cdema_env(&args, &[], &unset);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {err}");
        assert!(!err.contains("XDG_RUNTIME_DIR"), "{args:?} printed:\n{err}");
    }
}
