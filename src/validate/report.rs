//! The validation table: printed, `validation.md` and `validation.json`.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::error::{Error, Result};

/// One metric of one benchmark on one backend.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub benchmark: String,
    /// The benchmark's one-line description with its reference.
    pub title: String,
    pub metric: String,
    /// NaN (JSON null) when the run failed.
    pub value: f64,
    pub reference: f64,
    pub tolerance: String,
    pub pass: bool,
    /// Wall time of the benchmark's run on this backend (all its metrics), s.
    pub wall_s: f64,
    /// `cpu` or `gpu`.
    pub backend: String,
    /// Why the run failed, when it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Everything one `cdema validate` measured.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub rows: Vec<Row>,
    /// `--quick` (reduced forms).
    pub quick: bool,
    /// Wall time of the whole validation, s.
    pub wall_s: f64,
    /// The GPU adapter the gpu rows ran on.
    pub adapter: Option<String>,
    /// CPU threads of the cpu rows.
    pub threads: usize,
}

/// Numbers as the table prints them: 4 significant digits.
pub fn num(x: f64) -> String {
    if !x.is_finite() {
        return "-".into();
    }
    let a = x.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{x:.3e}")
    } else {
        let digits = if a == 0.0 { 0 } else { (3 - a.log10().floor() as i32).max(0) as usize };
        format!("{x:.digits$}")
    }
}

const HEADER: [&str; 8] = ["benchmark", "metric", "value", "reference", "tolerance", "pass", "wall time [s]", "backend"];

impl Row {
    fn cells(&self) -> [String; 8] {
        [
            self.benchmark.clone(),
            self.metric.clone(),
            num(self.value),
            num(self.reference),
            self.tolerance.clone(),
            if self.pass { "pass".into() } else { "FAIL".into() },
            format!("{:.2}", self.wall_s),
            self.backend.clone(),
        ]
    }
}

impl Report {
    /// Rows that failed.
    pub fn failures(&self) -> usize {
        self.rows.iter().filter(|r| !r.pass).count()
    }

    /// Plain-text table, columns aligned (what the terminal shows).
    pub fn table(&self) -> String {
        table(&self.rows, true)
    }

    /// `validation.md`: what ran, where, the table, and the errors of failed runs.
    pub fn to_markdown(&self) -> String {
        let mut s = String::from("# cdema validation\n\n");
        let _ = writeln!(
            s,
            "{} run, {} rows, {} failed; wall time {:.1} s; CPU threads {}; GPU adapter: {}.\n",
            if self.quick { "Quick (`--quick`, reduced forms)" } else { "Full" },
            self.rows.len(),
            self.failures(),
            self.wall_s,
            self.threads,
            self.adapter.as_deref().unwrap_or("none (CPU only)")
        );
        let _ = writeln!(s, "| {} |", HEADER.join(" | "));
        let _ = writeln!(s, "|{}", "---|".repeat(HEADER.len()));
        for r in &self.rows {
            let cells = r.cells().map(|c| c.replace('|', "\\|"));
            let _ = writeln!(s, "| {} |", cells.join(" | "));
        }
        let mut titles: Vec<(&str, &str)> = self.rows.iter().map(|r| (r.benchmark.as_str(), r.title.as_str())).collect();
        titles.dedup();
        s.push_str("\n## Benchmarks\n\n");
        for (name, title) in titles {
            let _ = writeln!(s, "* `{name}`: {title}");
        }
        let errors: Vec<&Row> = self.rows.iter().filter(|r| r.error.is_some()).collect();
        if !errors.is_empty() {
            s.push_str("\n## Runs that failed\n\n");
            for r in errors {
                let _ = writeln!(s, "* `{}` on {}: {}", r.benchmark, r.backend, r.error.as_deref().unwrap_or(""));
            }
        }
        s
    }

    /// `validation.json` (NaN values as null).
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self).map_err(|e| Error::Other(e.to_string()))
    }

    /// Write `validation.md` and `validation.json` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let md = dir.join("validation.md");
        std::fs::write(&md, self.to_markdown()).map_err(|e| Error::io(&md, e))?;
        let js = dir.join("validation.json");
        std::fs::write(&js, self.to_json()? + "\n").map_err(|e| Error::io(&js, e))?;
        Ok(())
    }
}

/// Aligned text table of `rows`, with the header when asked.
pub fn table(rows: &[Row], header: bool) -> String {
    let cells: Vec<[String; 8]> = rows.iter().map(Row::cells).collect();
    let mut width = HEADER.map(|h| h.chars().count());
    for c in &cells {
        for (w, x) in width.iter_mut().zip(c) {
            *w = (*w).max(x.chars().count());
        }
    }
    let line = |c: &[String]| {
        let mut s = String::new();
        for (i, (x, w)) in c.iter().zip(width).enumerate() {
            let pad = w - x.chars().count();
            // text left, numbers right
            if (2..=3).contains(&i) || i == 6 {
                s.push_str(&" ".repeat(pad));
                s.push_str(x);
            } else {
                s.push_str(x);
                s.push_str(&" ".repeat(pad));
            }
            s.push_str("  ");
        }
        s.trim_end().to_string() + "\n"
    };
    let mut s = String::new();
    if header {
        s.push_str(&line(&HEADER.map(String::from)));
    }
    for c in &cells {
        s.push_str(&line(c));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(pass: bool, value: f64) -> Row {
        Row {
            benchmark: "b".into(),
            title: "t".into(),
            metric: "m [m]".into(),
            value,
            reference: 1.0,
            tolerance: "±1 %".into(),
            pass,
            wall_s: 0.5,
            backend: "cpu".into(),
            error: None,
        }
    }

    #[test]
    fn report_counts_failures_and_writes_nan_as_null() {
        let r = Report { rows: vec![row(true, 1.0), row(false, f64::NAN)], quick: true, wall_s: 1.0, adapter: None, threads: 2 };
        assert_eq!(r.failures(), 1);
        let js: serde_json::Value = serde_json::from_str(&r.to_json().unwrap()).unwrap();
        assert!(js["rows"][1]["value"].is_null());
        assert!(r.to_markdown().contains("| b | m [m] | 1.000 | 1.000 | ±1 % | pass | 0.50 | cpu |"));
        assert!(r.table().lines().count() == 3);
    }

    #[test]
    fn numbers_keep_four_significant_digits() {
        assert_eq!(num(274.1e-6), "2.741e-4");
        assert_eq!(num(10.7), "10.70");
        assert_eq!(num(0.5), "0.5000");
        assert_eq!(num(f64::NAN), "-");
    }
}
