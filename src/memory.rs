//! Host memory: what the machine has, and the check `cdema check` (warns) and `cdema run`
//! (refuses, exit 2, unless `--force`) make against a case's estimate before allocating.
//!
//! The machine's memory is `MemAvailable` and `MemTotal` of `/proc/meminfo` (Linux). Elsewhere
//! the check is unavailable and skipped with a notice. [`LIMIT_ENV`] overrides the available
//! memory (bytes), for tests and for operators who want a cap below the machine's. Container
//! (cgroup) limits are not read.

use std::fmt;

use crate::error::{Error, Result};

/// `CDEMA_MEMORY_LIMIT_BYTES`: the available memory to check against, in bytes, instead of
/// `/proc/meminfo`'s (a whole number; a test and operations override).
pub const LIMIT_ENV: &str = "CDEMA_MEMORY_LIMIT_BYTES";

/// The memory a case is checked against.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostMemory {
    /// Bytes a new allocation can take without swapping (`MemAvailable`, or the override).
    pub available: u64,
    /// Installed memory, bytes (`MemTotal`; `None` with the override).
    pub total: Option<u64>,
    /// Where the numbers come from (`/proc/meminfo` or the variable).
    pub source: &'static str,
}

impl fmt::Display for HostMemory {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.total {
            Some(t) => {
                write!(f, "{} available, {} installed ({})", human_bytes(self.available), human_bytes(t), self.source)
            }
            None => write!(f, "{} available ({})", human_bytes(self.available), self.source),
        }
    }
}

/// `MemTotal` and `MemAvailable` of a `/proc/meminfo` text, in bytes (the file says kB =
/// KiB). `None` when either line is missing or unreadable.
pub fn parse_meminfo(text: &str) -> Option<(u64, u64)> {
    let field = |name: &str| {
        text.lines().find_map(|l| {
            let rest = l.strip_prefix(name)?.strip_prefix(':')?;
            let mut it = rest.split_whitespace();
            let v: u64 = it.next()?.parse().ok()?;
            match it.next() {
                Some("kB") => v.checked_mul(1024),
                None => Some(v),
                Some(_) => None,
            }
        })
    };
    Some((field("MemTotal")?, field("MemAvailable")?))
}

/// The memory to check against: [`LIMIT_ENV`] when set, else `/proc/meminfo` on Linux.
/// `Ok(None)`: unavailable here (the reason for the notice is in [`unavailable_reason`]).
/// An override that is not a whole number of bytes is an error naming the variable.
pub fn host_memory() -> Result<Option<HostMemory>> {
    if let Some(v) = std::env::var_os(LIMIT_ENV) {
        let s = v.to_string_lossy();
        let n: u64 = s.trim().parse().map_err(|_| {
            Error::Other(format!("{LIMIT_ENV}={s:?}: expected a whole number of bytes (e.g. 25769803776 for 24 GiB)"))
        })?;
        return Ok(Some(HostMemory { available: n, total: None, source: LIMIT_ENV }));
    }
    if !cfg!(target_os = "linux") {
        return Ok(None);
    }
    Ok(std::fs::read_to_string("/proc/meminfo")
        .ok()
        .as_deref()
        .and_then(parse_meminfo)
        .map(|(total, available)| HostMemory { available, total: Some(total), source: "/proc/meminfo" }))
}

/// Why [`host_memory`] gave nothing, for the notice.
pub fn unavailable_reason() -> &'static str {
    if cfg!(target_os = "linux") {
        "/proc/meminfo is unreadable"
    } else {
        "the memory check reads /proc/meminfo (Linux only)"
    }
}

/// The estimate against the machine: `Ok(())` when it fits (or the machine's memory is
/// unknown), else [`Error::Memory`] with both numbers.
pub fn check(what: &str, need: u64, have: Option<&HostMemory>) -> Result<()> {
    match have {
        Some(h) if need > h.available => Err(Error::Memory {
            what: what.to_string(),
            need,
            available: h.available,
            total: h.total,
            source: h.source.to_string(),
        }),
        _ => Ok(()),
    }
}

/// `1.50 MiB`.
pub fn human_bytes(b: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{v:.2} {}", UNITS[u])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meminfo_is_read_in_kib() {
        // The head of a real /proc/meminfo (Debian 12, 24 GiB machine).
        let text = "MemTotal:       24683536 kB\nMemFree:        16722320 kB\nMemAvailable:   23759728 kB\n";
        assert_eq!(parse_meminfo(text), Some((24683536 * 1024, 23759728 * 1024)));
        assert_eq!(parse_meminfo("MemTotal: 1 kB\n"), None, "MemAvailable missing");
        assert_eq!(parse_meminfo("MemTotalX: 1 kB\nMemAvailable: 1 kB\n"), None, "prefix is not the field");
    }

    #[test]
    fn check_refuses_only_above_the_available_memory() {
        let h = HostMemory { available: 1000, total: Some(2000), source: "test" };
        assert!(check("x", 1000, Some(&h)).is_ok());
        let e = check("x", 1001, Some(&h)).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(check("x", u64::MAX, None).is_ok(), "unknown memory: no refusal");
    }
}
