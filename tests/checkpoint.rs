//! Checkpoints and resume (issue 10 §3): a run stopped after N steps and resumed to 2N writes
//! the same bytes in every output file (series, frames, breaks, depth map, pvd lists) and the
//! same summary.json (less its wall-time fields) as the 2N-step run that was never stopped
//! (the DEM and coupled cases write tracks.csv too: its sample clock is in the checkpoint),
//! on the CPU and the GPU, for a DEM case (concrete wear, a feed, a passage plane: bonds, wear
//! and Kahan accounts, contact histories, pending bodies), a water case (two phases: VOF,
//! pressure warm starts, adaptive Δt) and a coupled case. The reference is the other run of
//! the same code: any state a checkpoint forgot shows up as a differing byte.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use cdema::scene::Scene;
use cdema::sim::{self, Backends, Length, Resume, RunOptions};
use serde_json::{json, Value};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cdema_ckpt_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small DEM case: a bonded concrete slab (r_c = 5 mm) hit by a gravel sphere at once and
/// by a feed of spheres and pairs from t = 0, a passage plane; rows every 10 steps, frames
/// every 50, checkpoints every `every` s.
fn dem_case(every: f64) -> Value {
    json!({
        "name": "ckpt_dem", "units": "SI",
        "domain": { "min": [0, 0, 0], "max": [0.08, 0.06, 0.06] },
        "gravity": [0, 0, -9.81],
        "time": { "dt": "auto", "steps_per_contact": 20, "steps": 400 },
        "materials": [
            { "name": "concrete", "density": 2300 },
            { "name": "gravel", "density": 2650 },
            { "name": "steel", "density": 7800, "rigid": true }
        ],
        "default_contact": { "model": "linear", "k_n": 2e4, "restitution": 0.5, "friction": 0.5 },
        "templates": [ { "name": "round", "kind": "sphere" }, { "name": "pair", "kind": "two" } ],
        "concrete": {
            "material": "concrete", "radius": 0.005, "youngs_modulus": 3e7,
            "softening_note": "softened 1000x so that a test of a few hundred steps sees impacts (dt ~ 7 us)",
            "regions": [ { "min": [0, 0, 0], "max": [0.08, 0.06, 0.01], "anchor_faces": ["z-"] } ],
            "map_cell": 0.01
        },
        "beta": 4800,
        "spheres": [
            { "position": [0.04, 0.03, 0.0155], "radius": 0.005, "material": "gravel", "velocity": [0.5, 0.0, -2.0] }
        ],
        "feeds": [ {
            "name": "f", "region": { "min": [0.01, 0.01, 0.02], "max": [0.07, 0.05, 0.05] },
            "rate": 1e-3, "start": 0.0, "end": 0.003, "velocity": [0.3, 0.0, -3.0],
            "templates": [["round", 1], ["pair", 1]], "size": 0.008, "material": "gravel", "seed": 3
        } ],
        "passages": [ { "name": "x0", "point": [0.04, 0, 0], "normal": [1, 0, 0] } ],
        "walls": [
            { "kind": "plane", "point": [0, 0, 0], "normal": [1, 0, 0], "material": "steel" },
            { "kind": "plane", "point": [0.08, 0, 0], "normal": [-1, 0, 0], "material": "steel" },
            { "kind": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "steel" },
            { "kind": "plane", "point": [0, 0.06, 0], "normal": [0, -1, 0], "material": "steel" }
        ],
        "neighbor": { "skin": 0.001, "capacity": 48 },
        "output": { "frame_every": 50, "series_every": 10, "checkpoint_every": every, "tracks": 1e-4 }
    })
}

/// The dam break at 40 × 1 × 20 cells (two phases), frames every 0.01 s.
fn water_case(every: f64) -> Value {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/dam_break.json")).unwrap();
    let mut j: Value = serde_json::from_str(&text).unwrap();
    j["fluid"]["cells"] = json!([40, 1, 20]);
    j["fluid"]["cell_size"] = json!(2.0 * 0.0035719);
    j["fluid"]["water_boxes"][0]["max"][1] = json!(2.0 * 0.0035719);
    j["fluid"]["output"]["every"] = json!(0.01);
    j["output"] = json!({ "checkpoint_every": every });
    j
}

/// The coupled impact (a sphere thrown along a wall through water) on 12 × 8 × 8 cells of
/// 5 mm with a free surface (default air), frames every 2 ms.
fn coupled_case(every: f64) -> Value {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/validation/coupled_impact.json")).unwrap();
    let mut j: Value = serde_json::from_str(&text).unwrap();
    let f = &mut j["fluid"];
    f["cells"] = json!([12, 8, 8]);
    f["cell_size"] = json!(0.005);
    f["water_boxes"] = json!([{ "min": [0, 0, 0], "max": [0.06, 0.04, 0.03] }]);
    f.as_object_mut().unwrap().remove("air");
    f["output"] = json!({ "every": 0.002, "vti": true, "surface": true });
    j["output"] = json!({ "checkpoint_every": every, "tracks": "step" });
    j
}

/// The trimmed channel (open grid: inflow and outflow sides, a bonded bed, a gravel feed),
/// with its water in and out in coupled_series.csv: what the VOF moved through the sides
/// since t = 0 must carry over a resume.
fn open_coupled_case(every: f64) -> Value {
    let mut j = common::scenes::trimmed_channel_json(0.1);
    j["output"] = json!({ "checkpoint_every": every });
    j
}

/// A sphere riding a stream out through an outflow side (cases/validation/coupled_outflow.json)
/// released 7 mm before the side: the stop at step 3 falls while it crosses the side, where the
/// next exchange reads its excess mass beyond the side at the last step (checkpoint format 5).
fn crossing_case(every: f64) -> Value {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/validation/coupled_outflow.json")).unwrap();
    let mut j: Value = serde_json::from_str(&text).unwrap();
    j["spheres"][0]["position"][0] = json!(0.093);
    j["output"] = json!({ "checkpoint_every": every, "tracks": "step" });
    j
}

/// `case` written as `dir/case.json` and loaded.
fn scene(dir: &Path, case: &Value) -> Scene {
    let path = dir.join("case.json");
    std::fs::write(&path, serde_json::to_string_pretty(case).unwrap()).unwrap();
    cdema::case::load(&path).unwrap()
}

/// Run `scene` for `steps` into `out` (stopping as interrupted at `stop_at`, resuming from
/// `resume`).
fn run(
    scene: &Scene,
    gpu: Option<&cdema::gpu::GpuContext>,
    out: &Path,
    steps: u64,
    stop_at: Option<u64>,
    resume: Option<Resume>,
) -> cdema::Result<sim::RunReport> {
    let opts = RunOptions {
        out_dir: Some(out.to_path_buf()),
        length: Length::Steps(steps),
        progress: false,
        write_frames: true,
        checkpoint_every: scene.output.checkpoint_every,
        stop_at_step: stop_at,
        resume,
        ..Default::default()
    };
    sim::run(scene, Backends { gpu, threads: 2 }, &opts)
}

/// The newest valid checkpoint of run directory `out`.
fn newest(out: &Path) -> Resume {
    let (file, payload, _) = cdema::checkpoint::newest(&sim::checkpoint_dir(out)).unwrap();
    Resume { file, payload }
}

/// Every file under `dir` except the checkpoints, by relative path.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
            if rel == cdema::checkpoint::CHECKPOINT_DIR {
                continue;
            }
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    let mut m = BTreeMap::new();
    walk(dir, dir, &mut m);
    m
}

/// summary.json less what measures wall time (and so differs between any two runs).
fn summary_sans_wall(bytes: &[u8]) -> Value {
    let mut v: Value = serde_json::from_slice(bytes).unwrap();
    fn strip(v: &mut Value) {
        if let Some(o) = v.as_object_mut() {
            for k in ["wall_time_s", "steps_per_s", "sphere_steps_per_s", "timings_s", "cell_steps_per_s"] {
                o.remove(k);
            }
            for (_, x) in o.iter_mut() {
                strip(x);
            }
        }
    }
    strip(&mut v);
    v
}

/// The two run directories hold the same files with the same bytes (summary.json: less its
/// wall-time fields).
fn assert_same_outputs(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>(), "the same files");
    for (name, x) in &fa {
        let y = &fb[name];
        if name == "summary.json" {
            assert_eq!(summary_sans_wall(x), summary_sans_wall(y), "summary.json");
        } else {
            assert!(x == y, "{name} differs ({} vs {} bytes)", x.len(), y.len());
        }
    }
}

/// 2N steps in one go against N steps, interrupted, resumed to 2N (and, when `damage`, the
/// newest checkpoint damaged first: the resume falls back to the older, periodic one and
/// rewrites the rows and frames after it).
fn stop_and_resume(name: &str, case: &Value, n: u64, gpu: Option<&cdema::gpu::GpuContext>, damage: bool) {
    let dir = tmp(name);
    let sc = scene(&dir, case);
    let (a, b) = (dir.join("whole"), dir.join("resumed"));
    let whole = run(&sc, gpu, &a, 2 * n, None, None).unwrap();
    assert_eq!(whole.summary.status, "ok");
    let err = run(&sc, gpu, &b, 2 * n, Some(n), None).unwrap_err();
    assert!(matches!(err, cdema::Error::Interrupted { .. }), "{err}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "interrupted");
    assert_eq!(s["steps"], n);
    let list = cdema::checkpoint::list(&sim::checkpoint_dir(&b)).unwrap();
    assert_eq!(list[0].0, n, "the interruption's checkpoint is the newest");
    if damage {
        assert!(list.len() == 2 && list[1].0 < n, "a periodic checkpoint before step {n}: {list:?}");
        let mut bytes = std::fs::read(&list[0].1).unwrap();
        let k = bytes.len() / 2;
        bytes[k] ^= 0x40;
        std::fs::write(&list[0].1, bytes).unwrap();
    }
    let r = newest(&b);
    if damage {
        assert!(r.file == list[1].1, "fell back to the older checkpoint");
    }
    let resumed = run(&sc, gpu, &b, 2 * n, None, Some(r)).unwrap();
    assert_eq!(resumed.summary.status, "ok");
    assert_eq!(resumed.summary.steps, 2 * n);
    assert_same_outputs(&a, &b);
    if case["output"].get("tracks").is_some() {
        // tracks.csv is among the files compared: rows on both sides of the stop
        let rows = std::fs::read_to_string(a.join("tracks.csv")).unwrap().lines().count();
        assert!(rows > 2, "tracks.csv has {rows} lines");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dem_cpu_resume_is_bit_exact() {
    // Checkpoints every 1 ms ≈ 140 steps of the auto Δt (≈ 7 µs): one before the stop at 200.
    stop_and_resume("dem_cpu", &dem_case(1e-3), 200, None, false);
}

#[test]
fn dem_cpu_resume_falls_back_past_a_damaged_checkpoint() {
    stop_and_resume("dem_cpu_damaged", &dem_case(1e-3), 200, None, true);
}

#[test]
fn water_cpu_resume_is_bit_exact() {
    stop_and_resume("water_cpu", &water_case(0.004), 12, None, false);
}

#[test]
fn coupled_cpu_resume_is_bit_exact() {
    stop_and_resume("coupled_cpu", &coupled_case(0.001), 4, None, false);
}

/// The same with `coupling.partial_faces = "fluid_part"`: the fluid parts of the partial faces
/// are state, written after the exchange state (checkpoint format 4).
#[test]
fn coupled_cpu_fluid_part_resume_is_bit_exact() {
    let mut case = coupled_case(0.001);
    case["coupling"]["partial_faces"] = json!("fluid_part");
    stop_and_resume("coupled_cpu_fluid_part", &case, 4, None, false);
}

#[test]
fn open_coupled_cpu_resume_is_bit_exact() {
    stop_and_resume("open_coupled_cpu", &open_coupled_case(0.002), 4, None, false);
}

#[test]
fn crossing_cpu_resume_is_bit_exact() {
    stop_and_resume("crossing_cpu", &crossing_case(0.002), 3, None, false);
}

#[test]
fn dem_gpu_resume_is_bit_exact() {
    let Some(ctx) = common::gpu::context() else { return };
    stop_and_resume("dem_gpu", &dem_case(1e-3), 200, Some(&ctx), false);
}

#[test]
fn water_gpu_resume_is_bit_exact() {
    let Some(ctx) = common::gpu::context() else { return };
    stop_and_resume("water_gpu", &water_case(0.004), 12, Some(&ctx), false);
}

#[test]
fn coupled_gpu_resume_is_bit_exact() {
    let Some(ctx) = common::gpu::context() else { return };
    stop_and_resume("coupled_gpu", &coupled_case(0.001), 4, Some(&ctx), false);
}

/// The GPU's fluid parts (`u_part`) carry over a resume too.
#[test]
fn coupled_gpu_fluid_part_resume_is_bit_exact() {
    let Some(ctx) = common::gpu::context() else { return };
    let mut case = coupled_case(0.001);
    case["coupling"]["partial_faces"] = json!("fluid_part");
    stop_and_resume("coupled_gpu_fluid_part", &case, 4, Some(&ctx), false);
}

#[test]
fn crossing_gpu_resume_is_bit_exact() {
    let Some(ctx) = common::gpu::context() else { return };
    stop_and_resume("crossing_gpu", &crossing_case(0.002), 3, Some(&ctx), false);
}

#[test]
fn open_coupled_gpu_resume_is_bit_exact() {
    let Some(ctx) = common::gpu::context() else { return };
    stop_and_resume("open_coupled_gpu", &open_coupled_case(0.002), 4, Some(&ctx), false);
}

/// A checkpoint of another case (here: the same case with another restitution) is refused
/// with an error naming the checkpoint file and the fix, exit code 2; so is one of another
/// backend.
#[test]
fn another_case_or_backend_is_refused() {
    let dir = tmp("refused");
    let sc = scene(&dir, &dem_case(1e-3));
    let out = dir.join("run");
    run(&sc, None, &out, 100, Some(50), None).unwrap_err();
    let mut other = dem_case(1e-3);
    other["default_contact"]["restitution"] = json!(0.6);
    let sc2 = scene(&dir, &other);
    let e = run(&sc2, None, &out, 100, None, Some(newest(&out))).unwrap_err();
    let m = e.to_string();
    assert_eq!(e.exit_code(), 2, "{m}");
    assert!(m.contains("checkpoint_000000000050.cdk: checkpoint.case: written for another case"), "{m}");
    assert!(m.contains("resume with the case file"), "{m}");
    // The same case, written by another cdema version (the header's version string changed
    // and the file's hash made to match: a well-formed checkpoint of another version).
    let sc = scene(&dir, &dem_case(1e-3));
    let file = newest(&out).file;
    let mut bytes = std::fs::read(&file).unwrap();
    let v = env!("CARGO_PKG_VERSION").as_bytes();
    let at = 20 + 8 + "header".len() + 8;
    assert_eq!(&bytes[at..at + v.len()], v, "the version string's place in the payload");
    bytes[at + v.len() - 1] ^= 1;
    let n = bytes.len();
    let h = cdema::checkpoint::fnv1a(&bytes[20..n - 8]);
    bytes[n - 8..].copy_from_slice(&h.to_le_bytes());
    std::fs::write(&file, &bytes).unwrap();
    let e = run(&sc, None, &out, 100, None, Some(newest(&out))).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains("checkpoint.crate_version: written by cdema"), "{e}");
    bytes[at + v.len() - 1] ^= 1;
    let h = cdema::checkpoint::fnv1a(&bytes[20..n - 8]);
    bytes[n - 8..].copy_from_slice(&h.to_le_bytes());
    std::fs::write(&file, &bytes).unwrap();
    // The same case on another backend.
    if let Some(ctx) = common::gpu::context() {
        let sc = scene(&dir, &dem_case(1e-3));
        let e = run(&sc, Some(&ctx), &out, 100, None, Some(newest(&out))).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("checkpoint.backend: written on the cpu backend"), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `cdema run`, SIGTERM while it runs: it finishes the step, writes a checkpoint and
/// summary.json with status "interrupted" and exits 143 (128 + 15); `cdema run --resume DIR`
/// (case, backend and length from the checkpoint) then ends with the files of the run that was
/// never stopped, wherever the signal fell.
#[test]
fn sigterm_checkpoints_and_resume_continues() {
    let dir = tmp("sigterm");
    let case = dir.join("case.json");
    std::fs::write(&case, dem_case(0.02).to_string()).unwrap();
    let exe = env!("CARGO_BIN_EXE_cdema");
    let (a, b) = (dir.join("whole"), dir.join("stopped"));
    let base = ["--backend", "cpu", "--threads", "1", "--steps", "20000"];
    let run_to = |out: &Path| {
        let mut c = std::process::Command::new(exe);
        c.arg("run").arg(&case).args(base).arg("--out").arg(out);
        c
    };
    let whole = run_to(&a).output().unwrap();
    assert_eq!(whole.status.code(), Some(0), "{}", String::from_utf8_lossy(&whole.stderr));
    let child = run_to(&b).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    // Signal once it is stepping (series.csv has rows past its header).
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(b.join("series.csv")).map_or(0, |s| s.lines().count()) < 3 {
        assert!(t0.elapsed().as_secs() < 30, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = std::process::Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(143), "{err}");
    assert!(err.contains("interrupted: by SIGTERM after step"), "{err}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "interrupted");
    let stopped_at = s["steps"].as_u64().unwrap();
    assert!(stopped_at > 0 && stopped_at < 20000, "{s}");
    assert!(s["checkpoint"].as_str().unwrap().ends_with(&cdema::checkpoint::file_name(stopped_at)), "{s}");
    // The thread count is not the checkpoint's (any count gives the same bits); the same one
    // keeps summary.json's `adapter` line equal.
    let resumed = std::process::Command::new(exe).args(["run", "--threads", "1", "--resume"]).arg(&b).output().unwrap();
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert_eq!(resumed.status.code(), Some(0), "{err}");
    assert!(
        err.contains(&format!(
            "resuming from {}",
            b.join("checkpoints").join(cdema::checkpoint::file_name(stopped_at)).display()
        )),
        "{err}"
    );
    assert_same_outputs(&a, &b);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `output.checkpoint_every` must be a positive time; a water-only case's `output` holds only
/// it.
#[test]
fn checkpoint_every_is_checked() {
    let dir = tmp("case_field");
    let path = dir.join("case.json");
    let mut c = dem_case(-1.0);
    std::fs::write(&path, c.to_string()).unwrap();
    let m = cdema::case::load(&path).unwrap_err().to_string();
    assert!(m.contains("output.checkpoint_every: -1.0 is not a time"), "{m}");
    c["output"]["checkpoint_every"] = json!(0.5);
    std::fs::write(&path, c.to_string()).unwrap();
    assert_eq!(cdema::case::load(&path).unwrap().output.checkpoint_every, Some(0.5));
    let mut w = water_case(0.01);
    w["output"]["frame_every"] = json!(3);
    std::fs::write(&path, w.to_string()).unwrap();
    let e = cdema::case::load(&path).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    let m = e.to_string();
    assert!(m.contains("output.frame_every: a water-only case's `output` holds only `checkpoint_every`"), "{m}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// What [`LoseDevice`] does to the device.
#[derive(Clone, Copy, PartialEq)]
enum Sabotage {
    /// `wgpu::Device::destroy`: fires the device-lost callback like a lost device.
    Destroy,
    /// A copy from a buffer without COPY_SRC, outside any error scope: an uncaptured error,
    /// the path an out-of-memory error outside the steps' validation scopes takes.
    Uncaptured,
}

/// A stepper that sabotages its GPU device once `after` steps are done.
struct LoseDevice<'a> {
    inner: Box<dyn sim::Stepper + 'a>,
    ctx: &'a cdema::gpu::GpuContext,
    after: u64,
    how: Sabotage,
}

impl sim::Stepper for LoseDevice<'_> {
    fn parts(&self) -> cdema::output::summary::Parts {
        self.inner.parts()
    }
    fn backend(&self) -> &'static str {
        self.inner.backend()
    }
    fn adapter(&self) -> String {
        self.inner.adapter()
    }
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }
    fn cadence(&self) -> sim::Cadence {
        self.inner.cadence()
    }
    fn end(&self) -> sim::End {
        self.inner.end()
    }
    fn clock(&self) -> sim::Clock {
        self.inner.clock()
    }
    fn open(&mut self, dir: Option<&Path>, frames: bool, append: bool) -> cdema::Result<()> {
        self.inner.open(dir, frames, append)
    }
    fn appended_files(&self) -> Vec<&'static str> {
        self.inner.appended_files()
    }
    fn steps_to(&self, t: f64) -> Option<u64> {
        self.inner.steps_to(t)
    }
    fn advance(&mut self, steps: u64) -> cdema::Result<()> {
        if self.inner.clock().step >= self.after {
            match self.how {
                Sabotage::Destroy => self.ctx.device.destroy(),
                Sabotage::Uncaptured => {
                    let d = &self.ctx.device;
                    let mk = |usage| {
                        d.create_buffer(&wgpu::BufferDescriptor {
                            label: Some("sabotage"),
                            size: 16,
                            usage,
                            mapped_at_creation: false,
                        })
                    };
                    let (src, dst) = (mk(wgpu::BufferUsages::MAP_READ), mk(wgpu::BufferUsages::COPY_DST));
                    let mut enc = d.create_command_encoder(&Default::default());
                    enc.copy_buffer_to_buffer(&src, 0, &dst, 0, 16);
                    self.ctx.queue.submit([enc.finish()]);
                }
            }
        }
        self.inner.advance(steps)
    }
    fn observe(&mut self) -> cdema::Result<()> {
        self.inner.observe()
    }
    fn series_row(&mut self) -> cdema::Result<()> {
        self.inner.series_row()
    }
    fn frame(&mut self, dir: &Path, index: usize) -> cdema::Result<()> {
        self.inner.frame(dir, index)
    }
    fn state_files(&mut self, dir: &Path) -> cdema::Result<()> {
        self.inner.state_files(dir)
    }
    fn check(&mut self) -> cdema::Result<()> {
        self.inner.check()
    }
    fn finish(&mut self) -> cdema::Result<()> {
        self.inner.finish()
    }
    fn summary(&self, s: &mut cdema::output::summary::Summary) {
        self.inner.summary(s)
    }
    fn save(&mut self, e: &mut cdema::checkpoint::Enc) -> cdema::Result<()> {
        self.inner.save(e)
    }
    fn load(&mut self, d: &mut cdema::checkpoint::Dec) -> cdema::Result<()> {
        self.inner.load(d)
    }
}

/// A GPU device lost mid-run stops the run: the error and summary.json ("failed") name the
/// loss and the last checkpoint, which is whole and resumes on a new device to the same files
/// as a run that never lost its device.
#[test]
fn gpu_device_loss_stops_the_run_naming_it() {
    let Some(ctx) = common::gpu::context() else { return };
    let dir = tmp("device_lost");
    let sc = scene(&dir, &dem_case(1e-3));
    let out = dir.join("lost");
    let opts = RunOptions {
        out_dir: Some(out.clone()),
        length: Length::Steps(400),
        write_frames: true,
        checkpoint_every: sc.output.checkpoint_every,
        device_lost: Some(ctx.watch_errors()),
        ..Default::default()
    };
    let inner = sim::stepper(&sc, Backends { gpu: Some(&ctx), threads: 1 }, opts.length).unwrap();
    // The first checkpoint is at step 143 (1 ms of 7.04 µs steps); lose the device after it.
    let mut st = LoseDevice { inner, ctx: &ctx, after: 200, how: Sabotage::Destroy };
    let e = sim::drive(&sc, &mut st, &opts).unwrap_err();
    let m = e.to_string();
    println!("the run's error: {m}");
    assert!(m.contains("device lost") && m.contains("checkpoint_000000000143.cdk"), "{m}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains("device lost"), "{s}");
    // The checkpoint resumes on a fresh device to the files of an undisturbed run.
    let ctx2 = common::gpu::context().unwrap();
    let whole = dir.join("whole");
    run(&sc, Some(&ctx2), &whole, 400, None, None).unwrap();
    run(&sc, Some(&ctx2), &out, 400, None, Some(newest(&out))).unwrap();
    assert_same_outputs(&whole, &out);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Watching for a stop request (what `cdema run` does: the driver then advances in chunks of
/// about 0.25 s of work) changes no bits of a GPU run against one advanced stop to stop.
#[test]
fn watching_for_signals_changes_no_gpu_bits() {
    let Some(ctx) = common::gpu::context() else { return };
    let dir = tmp("watch");
    let mut case = dem_case(1.0);
    // Stops 200 steps apart, so the watched run splits them (chunks of 16, 64, … steps).
    case["output"] = json!({ "frame_every": 200, "series_every": 200 });
    let sc = scene(&dir, &case);
    let (a, b) = (dir.join("plain"), dir.join("watched"));
    let go = |out: &Path, stop| {
        let opts = RunOptions {
            out_dir: Some(out.to_path_buf()),
            length: Length::Steps(400),
            write_frames: true,
            stop,
            ..Default::default()
        };
        sim::run(&sc, Backends { gpu: Some(&ctx), threads: 1 }, &opts).unwrap()
    };
    go(&a, None);
    go(&b, Some(std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0))));
    assert_same_outputs(&a, &b);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An error the device reports outside any error scope (out of memory, say) stops the run the
/// same way, naming it.
#[test]
fn gpu_uncaptured_error_stops_the_run_naming_it() {
    let Some(ctx) = common::gpu::context() else { return };
    let dir = tmp("uncaptured");
    let sc = scene(&dir, &dem_case(1e-3));
    let out = dir.join("run");
    let opts = RunOptions {
        out_dir: Some(out.clone()),
        length: Length::Steps(400),
        checkpoint_every: sc.output.checkpoint_every,
        device_lost: Some(ctx.watch_errors()),
        ..Default::default()
    };
    let inner = sim::stepper(&sc, Backends { gpu: Some(&ctx), threads: 1 }, opts.length).unwrap();
    let mut st = LoseDevice { inner, ctx: &ctx, after: 200, how: Sabotage::Uncaptured };
    let m = sim::drive(&sc, &mut st, &opts).unwrap_err().to_string();
    println!("the run's error: {m}");
    assert!(m.contains("the GPU failed (GPU error:") && m.contains("COPY_SRC"), "{m}");
    assert!(m.contains("after step 200") && m.contains("checkpoint_000000000143.cdk"), "{m}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "failed");
    assert_eq!(s["steps"], 200, "the state after the failed steps is not taken");
    std::fs::remove_dir_all(&dir).unwrap();
}
