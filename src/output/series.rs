//! `series.csv`: one row per output step, written (and flushed) as the run goes, so a run that
//! stops early keeps every row it reached.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::dem::energy::Energies;
use crate::error::{Error, Result};

/// Column names, in order. Energies in J, time in s; `balance_error_j` = E_total(t) − E_total(0)
/// with E_total = kinetic + potential + elastic + dissipated.
pub const HEADER: &str = "t_s,step,kinetic_j,potential_j,elastic_j,dissipated_j,contact_work_j,\
walls_j,balance_error_j,contacts";

pub struct SeriesWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl SeriesWriter {
    /// Create (or truncate) the file and write the header: [`HEADER`], then `extra` columns
    /// (gravel flow, [`crate::dem::flow::columns`]).
    pub fn create(path: &Path, extra: &[String]) -> Result<Self> {
        let f = File::create(path).map_err(|e| Error::io(path, e))?;
        let mut w = SeriesWriter { path: path.to_path_buf(), out: BufWriter::new(f) };
        let mut h = HEADER.to_string();
        for c in extra {
            h.push(',');
            h.push_str(c);
        }
        w.line(&h)?;
        Ok(w)
    }

    /// Open an existing series file to append rows to (a resumed run: the driver cut it to
    /// its length at the checkpoint first).
    pub fn append(path: &Path) -> Result<Self> {
        let f = std::fs::OpenOptions::new().append(true).open(path).map_err(|e| Error::io(path, e))?;
        Ok(SeriesWriter { path: path.to_path_buf(), out: BufWriter::new(f) })
    }

    fn line(&mut self, s: &str) -> Result<()> {
        writeln!(self.out, "{s}")
            .and_then(|_| self.out.flush())
            .map_err(|e| Error::io(&self.path, e))
    }

    /// Append one row (`extra` in the order of the extra columns).
    pub fn row(&mut self, t: f64, step: u64, e: &Energies, balance_error: f64, extra: &[f64]) -> Result<()> {
        let mut s = format_row(t, step, e, balance_error);
        for x in extra {
            s.push_str(&format!(",{:e}", x + 0.0));
        }
        self.line(&s)
    }
}

/// One CSV row (no newline). Floats in `{:e}`: shortest form that reads back to the same f64
/// (`+ 0.0` writes the −0 of empty sums as 0).
pub fn format_row(t: f64, step: u64, e: &Energies, balance_error: f64) -> String {
    let z = |x: f64| x + 0.0;
    let e = Energies {
        kinetic: z(e.kinetic),
        potential: z(e.potential),
        elastic: z(e.elastic),
        dissipated: z(e.dissipated),
        contact_work: z(e.contact_work),
        walls: z(e.walls),
        bonds: z(e.bonds),
        contacts: e.contacts,
        inflow: z(e.inflow),
        outflow: z(e.outflow),
    };
    let balance_error = z(balance_error);
    format!(
        "{t:e},{step},{:e},{:e},{:e},{:e},{:e},{:e},{balance_error:e},{}",
        e.kinetic, e.potential, e.elastic, e.dissipated, e.contact_work, e.walls, e.contacts
    )
}
