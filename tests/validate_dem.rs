//! `cdema validate --quick` on the DEM benchmarks (`cdema::validate::dem`), on the CPU and, when
//! an adapter exists, the GPU (`CDEMA_REQUIRE_GPU=1` turns a missing adapter into a failure):
//! every metric must be within its tolerance (each benchmark states its reference and why the
//! tolerance is what it is), and validation.md / validation.json are written.

mod common;

use std::path::Path;

use cdema::gpu::GpuContext;
use cdema::validate::{self, Backends, Options};

fn run_dem(backends: Backends, gpu: Option<&GpuContext>, tag: &str) {
    let names: Vec<String> = validate::dem::benchmarks().iter().map(|b| b.name.to_string()).collect();
    let out = std::env::temp_dir().join(format!("cdema_validate_dem_{tag}_{}", std::process::id()));
    let opts = Options {
        cases: Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation"),
        out: out.clone(),
        quick: true,
        threads: 2,
        gpu,
        backends,
        filter: names.clone(),
    };
    let report = validate::run(&opts, |_| {}).expect("validate runs");
    print!("{}", report.table());
    report.write(&out).expect("writes the report");
    assert!(out.join("validation.md").is_file() && out.join("validation.json").is_file());
    for n in &names {
        assert!(report.rows.iter().any(|r| &r.benchmark == n), "{n}: no row");
    }
    let bad: Vec<String> = report
        .rows
        .iter()
        .filter(|r| !r.pass)
        .map(|r| {
            format!(
                "{} {} on {}: {} vs {} ({}) {:?}",
                r.benchmark, r.metric, r.backend, r.value, r.reference, r.tolerance, r.error
            )
        })
        .collect();
    assert!(bad.is_empty(), "failed metrics:\n{}", bad.join("\n"));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn dem_benchmarks_quick_cpu() {
    run_dem(Backends::Cpu, None, "cpu");
}

#[test]
fn dem_benchmarks_quick_gpu() {
    let Some(ctx) = common::gpu::context() else {
        return;
    };
    run_dem(Backends::Gpu, Some(&ctx), "gpu");
}
