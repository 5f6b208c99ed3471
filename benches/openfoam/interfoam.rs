//! interFoam (OpenFOAM) on the bench's 2-D dam break, for the speed-against-error table: the
//! case is built from the dictionaries in `benches/openfoam/damBreak2d/` (see its README; the
//! `*.template` files get the resolution's numbers) in a fresh temporary folder, meshed
//! (`blockMesh`), filled (`setFields`) and run serially (`interFoam`, wall time of that process
//! alone). The front comes from the alpha.water probes at the bottom-row cell centres, every
//! step, by the same definition as cdema's ([`cdema::fluid::front_of_row`]); the water volume
//! from the per-step volume integral.
//!
//! interFoam is found on `PATH`. The Debian/Ubuntu package (`apt-get install openfoam`) needs
//! only `WM_PROJECT_DIR` (set here to `/usr/share/openfoam` when unset and that folder exists);
//! other installations are used from a shell that sourced their `etc/bashrc`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The dictionaries (in the repository).
const CASE_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/openfoam/damBreak2d");

/// One interFoam run.
pub struct Run {
    /// `Build  :` line of the log, e.g. `OPENFOAM=1912 patch=200626`.
    pub build: String,
    /// Time steps (`Time = ` lines of the log).
    pub steps: usize,
    /// Wall time of the interFoam process, s (mesh generation and setFields excluded).
    pub wall_s: f64,
    /// (t s, front m) after every step, with (0, a) first.
    pub fronts: Vec<(f64, f64)>,
    /// |V_end − V0| / V0, V0 = 2 a² × thickness (the N × 2N filled cells, exactly).
    pub volume_change: f64,
}

/// The interFoam executable on `PATH`, if any.
pub fn find() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join("interFoam")).find(|p| p.is_file())
}

/// Why the rows are skipped, for the notice.
pub const NOT_INSTALLED: &str = "interFoam rows skipped: interFoam is not on PATH (Debian/Ubuntu: \
     apt-get install openfoam; other installations: source their etc/bashrc first)";

fn command(exe: &str, case: &Path) -> Command {
    let mut c = Command::new(exe);
    c.current_dir(case);
    if std::env::var_os("WM_PROJECT_DIR").is_none() && Path::new("/usr/share/openfoam/etc").is_dir() {
        c.env("WM_PROJECT_DIR", "/usr/share/openfoam");
    }
    c
}

/// Run `exe` in `case`; its stdout, or an error with the log's tail.
fn run_tool(exe: &str, case: &Path) -> Result<String, String> {
    let o = command(exe, case).output().map_err(|e| format!("{exe}: {e}"))?;
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    if !o.status.success() {
        let all = format!("{out}{}", String::from_utf8_lossy(&o.stderr));
        let tail: Vec<&str> = all.lines().rev().take(12).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        return Err(format!("{exe} failed ({}):\n{}", o.status, tail.join("\n")));
    }
    Ok(out)
}

/// Copy the dictionaries into `dst`, filling the templates with `subs`.
fn write_case(src: &Path, dst: &Path, subs: &[(&str, String)]) -> Result<(), String> {
    std::fs::create_dir_all(dst).map_err(|e| format!("{}: {e}", dst.display()))?;
    for e in std::fs::read_dir(src).map_err(|e| format!("{}: {e}", src.display()))? {
        let e = e.map_err(|e| e.to_string())?;
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        if p.is_dir() {
            write_case(&p, &dst.join(&name), subs)?;
        } else if let Some(stem) = name.strip_suffix(".template") {
            let mut s = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            for (k, v) in subs {
                s = s.replace(k, v);
            }
            if let Some(k) = unfilled(&s) {
                return Err(format!("{}: placeholder {k} not filled", p.display()));
            }
            std::fs::write(dst.join(stem), s).map_err(|e| e.to_string())?;
        } else if name != "README.md" {
            std::fs::copy(&p, dst.join(&name)).map_err(|e| format!("{}: {e}", p.display()))?;
        }
    }
    Ok(())
}

/// A placeholder left in a filled template: `@` + capitals or digits + `@`.
fn unfilled(s: &str) -> Option<&str> {
    s.match_indices('@').map(|(i, _)| i).find_map(|i| {
        let rest = &s[i + 1..];
        let len = rest.find(|c: char| !(c.is_ascii_uppercase() || c.is_ascii_digit()))?;
        (len > 0 && rest[len..].starts_with('@')).then(|| &s[i..i + len + 2])
    })
}

/// Rows of an OpenFOAM function-object file: the numbers of each line not starting with `#`.
fn table(path: &Path) -> Result<Vec<Vec<f64>>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            l.split_whitespace().map(|x| x.parse::<f64>().map_err(|_| format!("{}: {x:?}", path.display()))).collect()
        })
        .collect()
}

/// The Martin & Moyce column (a wide, 2a high) in a 5a × 2.5a tank at `per_a` cells per a,
/// to `t_end` s.
pub fn run(per_a: usize, a: f64, t_end: f64) -> Result<Run, String> {
    let dx = a / per_a as f64;
    let (nx, nz) = (5 * per_a, 5 * per_a / 2);
    let probes: Vec<String> =
        (0..nx).map(|i| format!("            ({:?} {:?} {:?})", (i as f64 + 0.5) * dx, dx / 2.0, dx / 2.0)).collect();
    let subs = [
        ("@L@", format!("{:?}", nx as f64 * dx)),
        ("@H@", format!("{:?}", nz as f64 * dx)),
        ("@T@", format!("{dx:?}")),
        ("@NX@", nx.to_string()),
        ("@NZ@", nz.to_string()),
        ("@A@", format!("{a:?}")),
        ("@A2@", format!("{:?}", 2.0 * a)),
        ("@END@", format!("{t_end:?}")),
        ("@PROBES@", probes.join("\n")),
    ];
    let case = std::env::temp_dir().join(format!("cdema-bench-interfoam-{}-N{per_a}", std::process::id()));
    let _ = std::fs::remove_dir_all(&case);
    write_case(Path::new(CASE_DIR), &case, &subs)?;
    let result = (|| {
        run_tool("blockMesh", &case)?;
        run_tool("setFields", &case)?;
        let t0 = Instant::now();
        let log = run_tool("interFoam", &case)?;
        let wall_s = t0.elapsed().as_secs_f64();
        let build = log
            .lines()
            .find_map(|l| l.strip_prefix("Build").map(|r| r.trim_start_matches([' ', ':']).trim().to_string()))
            .unwrap_or_else(|| "unknown build".into());
        let steps = log.lines().filter(|l| l.starts_with("Time = ")).count();
        let mut fronts = vec![(0.0, a)];
        for r in table(&case.join("postProcessing/bottomRow/0/alpha.water"))? {
            if r.len() != nx + 1 {
                return Err(format!("probe row of {} values, expected {}", r.len() - 1, nx));
            }
            fronts.push((r[0], cdema::fluid::front_of_row(&r[1..], dx)));
        }
        let vol = table(&case.join("postProcessing/waterVolume/0/volFieldValue.dat"))?;
        let v_end = vol.last().and_then(|r| r.get(1).copied()).ok_or("empty water-volume file")?;
        let v0 = 2.0 * a * a * dx;
        Ok(Run { build, steps, wall_s, fronts, volume_change: (v_end - v0).abs() / v0 })
    })();
    if std::env::var("CDEMA_BENCH_KEEP").as_deref() == Ok("1") {
        println!("(interFoam case kept in {})", case.display());
    } else {
        let _ = std::fs::remove_dir_all(&case);
    }
    result
}

/// Front at time `t` (linear between the per-step samples around it).
pub fn front_at(fronts: &[(f64, f64)], t: f64) -> f64 {
    match fronts.iter().position(|&(ts, _)| ts >= t) {
        Some(0) => fronts[0].1,
        Some(k) => {
            let ((t0, x0), (t1, x1)) = (fronts[k - 1], fronts[k]);
            x0 + (x1 - x0) * (t - t0) / (t1 - t0)
        }
        None => fronts.last().map_or(f64::NAN, |f| f.1),
    }
}

/// The dictionaries of the 3-D dam break (in the repository).
const DAM3D_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/openfoam/dam3d");

/// One interFoam run of the 3-D dam break.
pub struct Run3d {
    /// `Build  :` line of the log.
    pub build: String,
    /// Time steps (`Time = ` lines of the log).
    pub steps: usize,
    /// Wall time of the interFoam process (or of `mpirun`), s.
    pub wall_s: f64,
}

/// `@ALPHA@` of `dam3d/0/alpha.water.template`: the cell count and the covered fraction of
/// each of the 64 × 32 × 32 cells by the water block [0, 0.05715] × [0, W] × [0, 0.1143]
/// (1-D overlaps multiplied, x fastest; the rule of cdema's `water_boxes`).
fn dam3d_alpha() -> String {
    let (nx, ny, nz) = (64usize, 32usize, 32usize);
    let h = 0.2857 / 64.0;
    let (wx, wy, wz) = (0.05715, ny as f64 * h, 0.1143);
    let ov = |lo: f64, b: f64| ((lo + h).min(b) - lo.max(0.0)).max(0.0) / h;
    let fx: Vec<f64> = (0..nx).map(|i| ov(i as f64 * h, wx)).collect();
    let fy: Vec<f64> = (0..ny).map(|j| ov(j as f64 * h, wy)).collect();
    let fz: Vec<f64> = (0..nz).map(|k| ov(k as f64 * h, wz)).collect();
    let mut s = format!("{}\n(\n", nx * ny * nz);
    for &z in &fz {
        for &y in &fy {
            for &x in &fx {
                let v = x * y * z;
                if v == 0.0 || v == 1.0 {
                    s.push_str(&format!("{}\n", v as u32));
                } else {
                    s.push_str(&format!("{v:?}\n"));
                }
            }
        }
    }
    s.push(')');
    s
}

/// interFoam on the 3-D dam break of `cases/dam_break_3d.json` to `t_end` s, on `ranks` MPI
/// ranks (2: `decomposePar`, then `mpirun -np 2 interFoam -parallel`).
pub fn run_dam3d(ranks: usize, t_end: f64) -> Result<Run3d, String> {
    let subs = [("@END@", format!("{t_end:?}")), ("@ALPHA@", dam3d_alpha())];
    let case = std::env::temp_dir().join(format!("cdema-bench-interfoam3d-{}-np{ranks}", std::process::id()));
    let _ = std::fs::remove_dir_all(&case);
    write_case(Path::new(DAM3D_DIR), &case, &subs)?;
    let result = (|| {
        run_tool("blockMesh", &case)?;
        let t0;
        let log = if ranks > 1 {
            run_tool("decomposePar", &case)?;
            t0 = Instant::now();
            let np = ranks.to_string();
            let o = command("mpirun", &case)
                .args(["--allow-run-as-root", "--oversubscribe", "-np", &np, "interFoam", "-parallel"])
                .output()
                .map_err(|e| format!("mpirun: {e}"))?;
            if !o.status.success() {
                return Err(format!("mpirun interFoam failed ({}): {}", o.status, String::from_utf8_lossy(&o.stderr)));
            }
            String::from_utf8_lossy(&o.stdout).into_owned()
        } else {
            t0 = Instant::now();
            run_tool("interFoam", &case)?
        };
        let wall_s = t0.elapsed().as_secs_f64();
        let build = log
            .lines()
            .find_map(|l| l.strip_prefix("Build").map(|r| r.trim_start_matches([' ', ':']).trim().to_string()))
            .unwrap_or_else(|| "unknown build".into());
        let steps = log.lines().filter(|l| l.starts_with("Time = ")).count();
        Ok(Run3d { build, steps, wall_s })
    })();
    if std::env::var("CDEMA_BENCH_KEEP").as_deref() == Ok("1") {
        println!("(interFoam case kept in {})", case.display());
    } else {
        let _ = std::fs::remove_dir_all(&case);
    }
    result
}
