//! `cdema validate --quick` on the water benchmarks through the library (`validate::run`): every
//! metric passes its tolerance (each benchmark's references and tolerances are documented in
//! `src/validate/fluid.rs`). CPU: all water benchmarks' quick forms (≈ 10 s on 2 cores);
//! GPU (when an adapter exists; `CDEMA_REQUIRE_GPU=1` fails without one): a small subset,
//! since CI runs the full `cdema validate --quick` itself and lavapipe is slow.

use std::path::{Path, PathBuf};

use cdema::validate::{self, Backends, Options, Report};

mod common;

const WATER: [&str; 6] = ["cavity_re100", "taylor_green", "hydrostatic_tank", "poiseuille", "torricelli", "dam_break_martin_moyce"];

fn out_dir(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("cdema_validate_fluid_{tag}_{}", std::process::id()))
}

fn run(names: &[&str], backends: Backends, gpu: Option<&cdema::gpu::GpuContext>, tag: &str) -> Report {
    let out = out_dir(tag);
    let opts = Options {
        cases: Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation"),
        out: out.clone(),
        quick: true,
        threads: 2,
        gpu,
        backends,
        filter: names.iter().map(|s| s.to_string()).collect(),
    };
    let report = validate::run(&opts, |_| {}).unwrap();
    print!("{}", report.table());
    println!("wall time {:.1} s", report.wall_s);
    let _ = std::fs::remove_dir_all(&out);
    report
}

/// Every benchmark named ran on the backend and produced at least one metric, and none failed.
fn assert_all_pass(report: &Report, names: &[&str], backend: &str) {
    for name in names {
        let rows: Vec<_> = report.rows.iter().filter(|r| r.benchmark == *name && r.backend == backend).collect();
        assert!(!rows.is_empty(), "{name} did not run on {backend}");
        for r in rows {
            assert!(r.pass, "{name} on {backend}: {} = {} against {} ({}) {:?}", r.metric, r.value, r.reference, r.tolerance, r.error);
        }
    }
    assert_eq!(report.failures(), 0);
}

#[test]
fn water_benchmarks_pass_quick_on_the_cpu() {
    let report = run(&WATER, Backends::Cpu, None, "cpu");
    assert_all_pass(&report, &WATER, "cpu");
    assert!(report.rows.iter().all(|r| r.backend == "cpu"));
}

/// Taylor–Green (order under refinement) and the dam break (Martin & Moyce at 8 cells per a)
/// on the GPU step: ≈ 10 s on lavapipe.
#[test]
fn water_benchmarks_pass_quick_on_the_gpu() {
    let Some(ctx) = common::gpu::context() else { return };
    let names = ["taylor_green", "dam_break_martin_moyce"];
    let report = run(&names, Backends::Gpu, Some(&ctx), "gpu");
    assert_all_pass(&report, &names, "gpu");
}
