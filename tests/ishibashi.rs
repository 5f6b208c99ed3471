//! Ishibashi's relation on a bonded block (issue 12 §4), both backends: gravel spheres hit a
//! concrete block (`cases/validation/ishibashi_impact.json`) normally at 1 and 3 m/s and
//! obliquely at 60° and 75° in gross sliding; the concrete's abraded volume β C_w Σ ΔE_nm must
//! equal β C_w × ½ × the closed-form energy loss (½ m* v_n² (1 − e²) plus the friction work),
//! within 1 %, and the block must keep < 0.2 % of the impact energy (the closed form treats it
//! as not taking any). The reference and its derivation are in `cdema::validate::dem`
//! (`ishibashi.rs`); the older `ishibashi_abraded_volume_matches_dissipated_power` in
//! tests/concrete.rs stays: it checks the depth-map integral and a 16-impact stream.

mod common;

use std::path::Path;

use cdema::gpu::GpuContext;
use cdema::validate::{self, Backends, Options};

fn ishibashi(backends: Backends, gpu: Option<&GpuContext>, tag: &str) {
    let out = std::env::temp_dir().join(format!("cdema_ishibashi_{tag}_{}", std::process::id()));
    let opts = Options {
        cases: Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation"),
        out: out.clone(),
        quick: false,
        threads: 2,
        gpu,
        backends,
        filter: vec!["ishibashi_impact".into()],
    };
    let report = validate::run(&opts, |_| {}).expect("validate runs");
    print!("{}", report.table());
    // Four impacts, the total and the block's share.
    assert_eq!(report.rows.len(), 6, "rows: {:?}", report.rows);
    for r in &report.rows {
        assert!(
            r.pass,
            "{} on {}: {} vs {} ({}) {:?}",
            r.metric, r.backend, r.value, r.reference, r.tolerance, r.error
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn ishibashi_impacts_on_a_bonded_block_cpu() {
    ishibashi(Backends::Cpu, None, "cpu");
}

#[test]
fn ishibashi_impacts_on_a_bonded_block_gpu() {
    let Some(ctx) = common::gpu::context() else {
        return;
    };
    ishibashi(Backends::Gpu, Some(&ctx), "gpu");
}
