//! Coupled cases (water + DEM bodies) through the CLI and the one driver: `cdema run` on the
//! CPU writes the DEM, water and coupling sections of summary.json, the three series and the
//! `.vtp` + `.vti` frames paired per time in coupled.pvd; every run flag works; reruns (and
//! other thread counts) give the same bytes; bad input exits 2 naming the file, the field and
//! the fix; the GPU backend, `compare` and over-limit cases are refused clearly.
//!
//! The small case is the bundled light sphere (ρ_p/ρ_w = 0.3, d/h = 8, 16 × 16 × 40 cells)
//! with frames every 10 ms; a few coupled steps each (~0.2 s per step on one core).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn cdema(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cdema")).args(args).output().expect("run cdema")
}

fn cdema_env(args: &[&str], set: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cdema"));
    c.args(args);
    for (k, v) in set {
        c.env(k, v);
    }
    c.output().expect("run cdema")
}

fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn case_json(name: &str) -> serde_json::Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join(name);
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The light sphere with frames every 10 ms (no surface files), written into `dir`.
fn small_case(dir: &Path) -> PathBuf {
    let mut v = case_json("validation/coupled_light_sphere.json");
    v["name"] = "coupled_small".into();
    v["fluid"]["output"] = serde_json::json!({ "every": 0.01, "vti": true, "surface": false });
    let p = dir.join("coupled_small.json");
    std::fs::write(&p, v.to_string()).unwrap();
    p
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// (header, rows) of a CSV file.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    (head, lines.map(|l| l.split(',').map(String::from).collect()).collect())
}

fn column(path: &Path, name: &str) -> Vec<String> {
    let (head, rows) = csv(path);
    let i = head.iter().position(|h| h == name).unwrap_or_else(|| panic!("{}: no column {name}", path.display()));
    rows.into_iter().map(|r| r[i].clone()).collect()
}

/// `<DataSet>` entries of a `.pvd`: (timestep, part, file) in file order.
fn pvd_entries(path: &Path) -> Vec<(String, String, String)> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let attr = |line: &str, key: &str| -> String {
        let k = format!("{key}=\"");
        let start = line.find(&k).unwrap_or_else(|| panic!("{line}: no {key}")) + k.len();
        line[start..start + line[start..].find('"').unwrap()].to_string()
    };
    text.lines()
        .filter(|l| l.trim_start().starts_with("<DataSet"))
        .map(|l| {
            let part = if l.contains("part=\"") { attr(l, "part") } else { "0".into() };
            (attr(l, "timestep"), part, attr(l, "file"))
        })
        .collect()
}

/// Base64 (RFC 4648, padded) decoded, written here independently of the crate's encoder.
fn b64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => (c - b'A') as u32,
            b'a'..=b'z' => (c - b'a' + 26) as u32,
            b'0'..=b'9' => (c - b'0' + 52) as u32,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("bad base64 character {:?}", c as char),
        }
    };
    let b = s.trim().as_bytes();
    assert_eq!(b.len() % 4, 0);
    let mut out = Vec::new();
    for q in b.chunks(4) {
        let pad = q.iter().filter(|&&c| c == b'=').count();
        let n = q.iter().take(4 - pad).fold(0u32, |a, &c| (a << 6) | val(c)) << (6 * pad);
        out.extend_from_slice(&n.to_be_bytes()[1..4 - pad]);
    }
    out
}

/// The `TimeValue` field data of a VTK XML frame (s): the f64 after the block header.
fn time_value(path: &Path) -> f64 {
    let text = std::fs::read_to_string(path).unwrap();
    let at = text.find("Name=\"TimeValue\"").unwrap_or_else(|| panic!("{}: no TimeValue", path.display()));
    let open = at + text[at..].find('>').unwrap() + 1;
    let bytes = b64_decode(&text[open..open + text[open..].find('<').unwrap()]);
    f64::from_le_bytes(bytes[bytes.len() - 8..].try_into().unwrap())
}

/// Every output file of a run but summary.json (which holds wall times), with its bytes.
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut m = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().unwrap() != "summary.json" {
                m.insert(p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    m
}

fn run_ok(args: &[&str]) -> String {
    let o = cdema(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(0), "{args:?}: {err}{}", String::from_utf8_lossy(&o.stdout));
    err
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// `run --steps 8` on the CPU: three summary sections that agree with each other and with the
/// series files; a row per coupled step; the water volume and the DEM energy balance (net of
/// the hydrodynamic work) kept; coupled.pvd pairs a `.vtp` and a `.vti` of the same time, the
/// same times as frames.pvd and fluid.pvd, files that exist, at states the series reached.
#[test]
fn coupled_run_writes_three_sections_and_paired_frames() {
    let d = scratch("cli_coupled_run");
    let case = small_case(&d);
    let out = d.join("out");
    let err =
        run_ok(&["run", case.to_str().unwrap(), "--backend", "cpu", "--steps", "8", "--out", out.to_str().unwrap()]);
    assert!(err.contains("coupled:") && err.contains("8 coupled steps"), "{err}");
    let s = summary(&out);
    assert_eq!(s["status"], "ok");
    assert_eq!(s["backend"], "cpu");
    assert_eq!(s["parts"]["dem"], true);
    assert_eq!(s["parts"]["fluid"], true);
    assert_eq!(s["steps"], 8);
    // The three sections: the DEM's (top level), the water's and the coupling's.
    assert!(s["energy_j"].is_object() && s["counts"].is_object(), "DEM section: {s}");
    assert!(s["water"].is_object() && s["coupling"].is_object(), "{s}");
    let c = &s["coupling"];
    assert_eq!(c["steps"], 8);
    assert_eq!(c["bodies"], 1);
    assert_eq!(c["subsamples"], 4);
    assert!((f(&c["cells_per_diameter_min"]) - 8.0).abs() < 1e-9, "{c}");
    // A row per coupled step (and t = 0 for the DEM and coupling series).
    let n_sub: Vec<u64> = column(&out.join("coupled_series.csv"), "n_sub").iter().map(|x| x.parse().unwrap()).collect();
    assert_eq!(n_sub.len(), 9);
    assert_eq!(column(&out.join("series.csv"), "step").len(), 9);
    assert_eq!(column(&out.join("fluid_series.csv"), "dt_s").len(), 8);
    // The sub-step count of the summary is the sum over the steps of the series; each coupled
    // Δt is n_sub DEM steps (the DEM keeps its own dt).
    let total: u64 = n_sub.iter().sum();
    assert_eq!(c["dem_substeps"]["total"], total);
    assert_eq!(c["dem_substeps"]["max"], *n_sub[1..].iter().max().unwrap());
    let dt_dem = f(&s["dt_s"]);
    let dts: Vec<f64> = column(&out.join("coupled_series.csv"), "dt_s").iter().map(|x| x.parse().unwrap()).collect();
    for (dt, n) in dts.iter().zip(&n_sub).skip(1) {
        // n_sub · dt in f64 (rounding only).
        assert!((dt - *n as f64 * dt_dem).abs() <= 1e-12 * dt, "Δt {dt} vs {n} × {dt_dem}");
    }
    let t_end = f(&s["sim_time_s"]);
    let t_sum: f64 = dts.iter().sum();
    assert!((t_sum - t_end).abs() <= 1e-12 * t_end, "Σ Δt {t_sum} vs t {t_end}");
    // Water volume: THINC keeps Σ φ h³ to rounding with the projected impose (docs/COUPLING.md
    // measured 2.7e-11 for this sphere through the surface over 0.4 s); 1e-9 leaves room.
    let w = f(&c["water_volume_m3"]["relative_error"]);
    assert!(w < 1e-9, "water volume {w:e}");
    assert_eq!(c["water_volume_m3"], s["water"]["volume_m3"]);
    // DEM energy balance net of the hydrodynamic work: the work booked per DEM step is exact
    // for a held load under kick–drift–kick, so what is left is the f32 state's rounding
    // (measured 2.1e-6 of the energy scale after 20 steps); 1e-4 of the scale.
    let e = &s["energy_j"];
    let work = f(&e["external_work"]);
    assert_eq!(f(&c["hydro_work_j"]), work);
    assert!(work > 0.0, "buoyancy does positive work on a rising light sphere: {work}");
    assert!(f(&e["balance_relative"]).abs() < 1e-4, "{e}");
    let last_work: f64 = column(&out.join("series.csv"), "external_work_j").last().unwrap().parse().unwrap();
    assert_eq!(last_work, work);
    // Frames: coupled.pvd pairs one sphere frame and one water frame per time.
    let pairs = pvd_entries(&out.join("coupled.pvd"));
    let frames = s["frames"].as_u64().unwrap() as usize;
    assert!(frames >= 3, "frames at t = 0, past 10 ms multiples and the end: {frames}");
    assert_eq!(pairs.len(), 2 * frames);
    let dem = pvd_entries(&out.join("frames.pvd"));
    let water = pvd_entries(&out.join("fluid.pvd"));
    assert_eq!(dem.len(), frames);
    assert_eq!(water.len(), frames);
    let times: Vec<String> = column(&out.join("coupled_series.csv"), "t_s");
    for (k, pair) in pairs.chunks(2).enumerate() {
        let (t0, p0, f0) = &pair[0];
        let (t1, p1, f1) = &pair[1];
        assert_eq!(t0, t1, "one time per pair");
        assert_eq!((p0.as_str(), p1.as_str()), ("0", "1"));
        assert!(f0.ends_with(".vtp") && f1.ends_with(".vti"), "{f0} {f1}");
        assert_eq!((&dem[k].0, &dem[k].2), (t0, f0), "frames.pvd has the same time and file");
        assert_eq!((&water[k].0, &water[k].2), (t0, f1), "fluid.pvd has the same time and file");
        assert!(out.join(f0).is_file() && out.join(f1).is_file(), "{f0} {f1}");
        assert!(times.contains(t0), "frame time {t0} is a state the series reached");
        // Both frames record the time of their entry (field data `TimeValue`, f64).
        let t: f64 = t0.parse().unwrap();
        assert_eq!(time_value(&out.join(f0)), t, "{f0}");
        assert_eq!(time_value(&out.join(f1)), t, "{f1}");
    }
    assert_eq!(&pairs.last().unwrap().0, times.last().unwrap(), "the last state is a frame");
}

/// The same coupled run twice (two threads) and once on one thread: the same bytes in every
/// series and frame (fixed reduction order, no float atomics).
#[test]
fn coupled_reruns_and_thread_counts_give_identical_outputs() {
    let d = scratch("cli_coupled_rerun");
    let case = small_case(&d);
    let mut runs = Vec::new();
    for (name, threads) in [("a", "2"), ("b", "2"), ("c", "1")] {
        let out = d.join(name);
        run_ok(&[
            "run",
            case.to_str().unwrap(),
            "--backend",
            "cpu",
            "--steps",
            "5",
            "--threads",
            threads,
            "--out",
            out.to_str().unwrap(),
        ]);
        runs.push(outputs(&out));
    }
    assert!(runs[0].len() >= 9, "series, pvds and frames: {:?}", runs[0].keys().collect::<Vec<_>>());
    for (k, r) in runs.iter().enumerate().skip(1) {
        assert_eq!(runs[0].keys().collect::<Vec<_>>(), r.keys().collect::<Vec<_>>(), "run {k}: the same files");
        for (name, bytes) in &runs[0] {
            assert!(&r[name] == bytes, "run {k}: {name} differs");
        }
    }
}

/// `--until`, `--no-frames` and `--threads` on a coupled case: the run ends at T exactly (the
/// last coupled step is shortened to whole DEM steps: within one DEM step), writes series but
/// no frames, and says what it ran.
#[test]
fn coupled_run_honours_until_and_no_frames() {
    let d = scratch("cli_coupled_flags");
    let case = small_case(&d);
    let out = d.join("until");
    let err = run_ok(&[
        "run",
        case.to_str().unwrap(),
        "--backend",
        "cpu",
        "--until",
        "0.02",
        "--no-frames",
        "--threads",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(err.contains("until t = 2.000e-2 s") && err.contains("1 threads"), "{err}");
    let s = summary(&out);
    let t = f(&s["sim_time_s"]);
    let dt_dem = f(&s["dt_s"]);
    // The last coupled step takes ceil((T − t)/dt_DEM) DEM steps: it ends in [T, T + dt_DEM).
    assert!((0.02..0.02 + dt_dem).contains(&t), "t = {t}, DEM dt {dt_dem}");
    assert_eq!(f(&s["water"]["end_time_s"]), 0.02);
    assert_eq!(s["frames"], 0);
    assert!(!out.join("frames").exists() && !out.join("coupled.pvd").exists() && !out.join("fluid_00000.vti").exists());
    assert_eq!(column(&out.join("coupled_series.csv"), "step").len() as u64, s["steps"].as_u64().unwrap() + 1);
}

/// A coupled case on `--backend gpu` runs the GPU coupled step (exit 0, backend "gpu", the
/// coupled outputs) and ends where the CPU run does: the same coupled steps (Δt, n_sub), the
/// body's centre within 1e-7 of the sphere's diameter and its velocity within 1e-4 of its
/// speed (the GPU twin's measured difference is ~1e-6 of |v|, tests/coupling_gpu.rs: the f32
/// fluid step; the series are written with 16 digits). `compare` on it passes; `check` reports
/// the parts, the memory per backend and the coupling. Skipped without an adapter unless
/// CDEMA_REQUIRE_GPU=1.
#[test]
fn coupled_case_on_the_gpu_compare_and_check() {
    let d = scratch("cli_coupled_gpu");
    let case = small_case(&d);
    let run = |backend: &str, out: &str| {
        cdema(&[
            "run",
            case.to_str().unwrap(),
            "--backend",
            backend,
            "--steps",
            "3",
            "--out",
            d.join(out).to_str().unwrap(),
        ])
    };
    let o = run("gpu", "g");
    let err = String::from_utf8_lossy(&o.stderr);
    if o.status.code() != Some(0) && !gpu_required() && err.contains("adapter") {
        println!("SKIPPED: no GPU adapter ({err})");
        return;
    }
    assert_eq!(o.status.code(), Some(0), "{err}");
    let o = run("cpu", "c");
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let (g, c) = (d.join("g"), d.join("c"));
    assert_eq!(summary(&g)["backend"], "gpu");
    assert_eq!(summary(&g)["coupling"]["steps"], 3);
    for f in ["coupled.pvd", "fluid_00000.vti", "coupled_series.csv", "fluid_series.csv", "series.csv"] {
        assert!(g.join(f).exists(), "{f}");
    }
    let col = |dir: &Path, name: &str| -> Vec<f64> {
        column(&dir.join("coupled_series.csv"), name).iter().map(|x| x.parse().unwrap()).collect()
    };
    for name in ["t_s", "dt_s", "n_sub"] {
        assert_eq!(col(&g, name), col(&c, name), "{name}");
    }
    let r = case_json("validation/coupled_light_sphere.json")["spheres"][0]["radius"].as_f64().unwrap();
    let last = |dir: &Path, name: &str| *col(dir, name).last().unwrap();
    let speed = ["b0_vx_m_s", "b0_vy_m_s", "b0_vz_m_s"].map(|n| last(&c, n)).iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(speed > 1e-3, "the light sphere rises ({speed:e} m/s)");
    for k in ["x", "y", "z"] {
        let (x, v) = (format!("b0_{k}_m"), format!("b0_v{k}_m_s"));
        assert!((last(&g, &x) - last(&c, &x)).abs() < 1e-7 * 2.0 * r, "{x}");
        assert!((last(&g, &v) - last(&c, &v)).abs() < 1e-4 * speed, "{v}");
    }
    let o = cdema(&["compare", case.to_str().unwrap(), "--steps", "2"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{text}{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("compare: ok") && text.contains("water volume (relative)"), "{text}");
    let o = cdema(&["check", case.to_str().unwrap(), "--backend", "cpu"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{text}{}", String::from_utf8_lossy(&o.stderr));
    for want in [
        "dem: 1 spheres, 1 bodies",
        "fluid: on, 16×16×40",
        "coupling: on",
        "memory (cpu)",
        "memory (gpu)",
        "memory check",
    ] {
        assert!(text.contains(want), "{want}: {text}");
    }
}

/// Bad input at the CLI, each exit 2 naming the file, the field and the fix, before anything
/// runs: a body outside the water grid; cells coarser than the smallest sphere, and the
/// opt-out `coupling.allow_coarse_cells` lets the same case run.
#[test]
fn bad_coupled_cases_exit_2_naming_file_field_and_fix() {
    let d = scratch("cli_coupled_bad");
    let base = case_json("validation/coupled_resting.json");
    let write = |name: &str, v: &serde_json::Value| {
        let p = d.join(name);
        std::fs::write(&p, v.to_string()).unwrap();
        p
    };
    // The water grid 6 cells high does not hold the sphere.
    let mut v = base.clone();
    v["fluid"]["cells"] = serde_json::json!([16, 16, 6]);
    let p = write("outside.json", &v);
    let o = cdema(&["run", p.to_str().unwrap(), "--backend", "cpu", "--out", d.join("o1").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("outside.json") && err.contains("fluid.cells") && err.contains("enlarge fluid.cells"),
        "{err}"
    );
    assert!(!d.join("o1").exists(), "refused before writing");
    // Cells of 25 mm against a sphere of smaller diameter.
    let mut v = base.clone();
    v["fluid"]["cell_size"] = serde_json::json!(0.025);
    v["fluid"]["cells"] = serde_json::json!([2, 2, 2]);
    let p = write("coarse.json", &v);
    let o = cdema(&[
        "run",
        p.to_str().unwrap(),
        "--backend",
        "cpu",
        "--steps",
        "1",
        "--out",
        d.join("o2").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("coarse.json") && err.contains("fluid.cell_size") && err.contains("coupling.allow_coarse_cells"),
        "{err}"
    );
    // The opt-out: the same case runs (one coupled step), and check says it is on.
    v["coupling"]["allow_coarse_cells"] = serde_json::json!(true);
    let p = write("coarse_ok.json", &v);
    run_ok(&["run", p.to_str().unwrap(), "--backend", "cpu", "--steps", "1", "--out", d.join("o3").to_str().unwrap()]);
    assert_eq!(summary(&d.join("o3"))["coupling"]["steps"], 1);
    let o = cdema(&["check", p.to_str().unwrap(), "--backend", "cpu"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("(coupling.allow_coarse_cells)"));
    // A typo in the coupling section.
    let mut v = base.clone();
    v["coupling"] = serde_json::json!({ "subsample": 2 });
    let p = write("typo.json", &v);
    let o = cdema(&["check", p.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("typo.json") && err.contains("coupling") && err.contains("subsamples"), "{err}");
}

/// The memory gate of `run` counts the coupled step (water grid, DEM state, coupling arrays):
/// under a 100 kB limit the small case is refused with exit 2 before anything is written, and
/// `check` prints the same estimate as a warning.
#[test]
fn coupled_case_over_the_memory_is_refused() {
    let d = scratch("cli_coupled_memory");
    let case = small_case(&d);
    let lim = [("CDEMA_MEMORY_LIMIT_BYTES", "100000")];
    let o =
        cdema_env(&["run", case.to_str().unwrap(), "--backend", "cpu", "--out", d.join("o").to_str().unwrap()], &lim);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("coupled_small.json") && err.contains("coupled step") && err.contains("--force"), "{err}");
    assert!(!d.join("o").exists());
    let o = cdema_env(&["check", case.to_str().unwrap(), "--backend", "cpu"], &lim);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0));
    assert!(text.contains("warning: memory") && text.contains("coupled step"), "{text}");
}

fn gpu_required() -> bool {
    std::env::var("CDEMA_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// A coupled case whose water grid is over the adapter's buffer limits, on `--backend gpu`:
/// exit 2 naming the case file, the buffer and the fix, nothing allocated or written. The grid
/// is sized from this adapter's limit (n × n × n/2 cells whose padded face-velocity buffer
/// exceeds it), the sphere inside it and finer cells than the sphere.
#[test]
fn coupled_case_over_gpu_limits_is_refused() {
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
    drop(ctx);
    let mut n = 64u64;
    while 4 * n * n * n / 2 <= limit {
        n *= 2;
    }
    if n * n * n / 2 >= 1 << 28 {
        println!("SKIPPED: this adapter's limit ({limit} bytes) is above what the case cell cap can exceed");
        return;
    }
    let d = scratch("cli_coupled_huge");
    let mut v = case_json("validation/coupled_resting.json");
    // 1 mm cells: the resting sphere (inside the first 16 × 16 × 16 cells of 2.5 mm) stays
    // inside the larger grid from the same origin.
    v["fluid"]["cell_size"] = serde_json::json!(0.001);
    v["fluid"]["cells"] = serde_json::json!([n, n, n / 2]);
    v["fluid"]["water_boxes"] = serde_json::json!([]);
    let p = d.join("huge.json");
    std::fs::write(&p, v.to_string()).unwrap();
    let o = cdema(&["run", p.to_str().unwrap(), "--backend", "gpu", "--out", d.join("o").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("huge.json") && err.contains("buffer") && err.contains("--backend cpu"), "{err}");
    assert!(!d.join("o").exists());
}

/// The bundled gravel case runs through the driver (three coupled steps): 38 clumps, no
/// per-body columns in coupled_series.csv beyond 16 bodies, the water volume kept, both frames.
#[test]
fn bundled_gravel_in_water_starts() {
    let d = scratch("cli_coupled_gravel");
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/gravel_in_water.json");
    let out = d.join("out");
    run_ok(&["run", case, "--backend", "cpu", "--steps", "3", "--out", out.to_str().unwrap()]);
    let s = summary(&out);
    assert_eq!(s["coupling"]["bodies"], 38);
    assert_eq!(s["coupling"]["steps"], 3);
    let (head, rows) = csv(&out.join("coupled_series.csv"));
    // t, step, dt, n_sub, volume, work, speed, water in, water out
    assert_eq!(head.len(), 9, "no per-body columns for 38 bodies: {head:?}");
    assert_eq!(rows.len(), 4);
    // Water volume: see coupled_run_writes_three_sections_and_paired_frames.
    assert!(f(&s["coupling"]["water_volume_m3"]["relative_error"]) < 1e-9, "{}", s["coupling"]);
    let pairs = pvd_entries(&out.join("coupled.pvd"));
    assert_eq!(pairs.len(), 2 * s["frames"].as_u64().unwrap() as usize);
}
