//! `cdema validate` end to end on the CPU: the table, validation.md / validation.json and the
//! exit code — 0 when every metric is within its tolerance, 1 when one is not (a Chung & Ooi
//! impact resolved with too few steps per contact misses Hertz theory), 1 with a clear message
//! for a missing case directory — and `--list`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn cdema(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cdema")).args(args).output().expect("cdema starts")
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_validate").join(name);
    if d.exists() {
        std::fs::remove_dir_all(&d).unwrap();
    }
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cases() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation")
}

#[test]
fn passing_benchmark_writes_the_table_and_exits_0() {
    let out = scratch("pass");
    let o = cdema(&[
        "validate", "--quick", "--only", "chung_ooi_1", "--cases", cases().to_str().unwrap(), "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    for col in ["benchmark", "metric", "value", "reference", "tolerance", "pass", "wall time", "backend"] {
        assert!(stdout.lines().next().unwrap_or("").contains(col), "header lacks {col}: {stdout}");
    }
    assert!(stdout.contains("glass δ_max [m]"), "{stdout}");
    assert!(stdout.trim_end().ends_with("validate: 6 passed, 0 failed"), "{stdout}");
    let md = std::fs::read_to_string(out.join("validation.md")).unwrap();
    assert!(md.contains("| chung_ooi_1 | glass δ_max [m] |") && md.contains("0 failed"), "{md}");
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("validation.json")).unwrap()).unwrap();
    assert_eq!(js["rows"].as_array().unwrap().len(), 6);
    assert!(js["rows"].as_array().unwrap().iter().all(|r| r["pass"] == true && r["backend"] == "cpu"));
}

/// The same impacts at 8 steps per contact (the stability limit needs 7): the peak overlap and force miss Hertz theory by more
/// than the 0.5 % tolerance, so the run must report FAIL and exit 1.
#[test]
fn failing_metric_exits_1() {
    let d = scratch("fail");
    let mut case: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cases().join("chung_ooi_1.json")).unwrap()).unwrap();
    case["time"]["steps_per_contact"] = serde_json::json!(8);
    std::fs::write(d.join("chung_ooi_1.json"), case.to_string()).unwrap();
    let out = d.join("out");
    let o = cdema(&["validate", "--only", "chung_ooi_1", "--cases", d.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("FAIL"), "{stdout}");
    let md = std::fs::read_to_string(out.join("validation.md")).unwrap();
    assert!(md.contains("| FAIL |") && !md.contains("(run failed)"), "{md}");
    assert!(md.contains("| chung_ooi_1 | glass F_max [N] |"), "{md}");
}

#[test]
fn missing_case_directory_is_a_clear_error() {
    let d = scratch("missing");
    let o = cdema(&["validate", "--cases", d.join("nowhere").to_str().unwrap(), "--out", d.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("nowhere: no such directory") && err.contains("--cases"), "{err}");
}

#[test]
fn list_names_every_benchmark() {
    let o = cdema(&["validate", "--list"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0));
    for b in cdema::validate::benchmarks() {
        assert!(stdout.contains(b.name) && stdout.contains(b.case), "{} missing: {stdout}", b.name);
    }
}
