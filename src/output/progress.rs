//! The progress line on stderr, only when stderr is a terminal, redrawn at most
//! [`MIN_INTERVAL`] apart: `\r step 1200/5000  t=0.012 s  wall 0:03  8.3e3 steps/s  ETA 0:01`
//! for a run of a number of steps, `\r step 120  t=0.0120/0.1620 s  wall 0:03  8.3e3 steps/s
//! ETA 0:01` for a run to a simulated time (the ETA from the simulated time per wall second so
//! far). Every kind of run (DEM, water, coupled) draws it; `wall` is the wall time since this
//! leg of the run started (a resumed run counts from its resume).

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// Shortest time between two redraws (~4 per second).
pub const MIN_INTERVAL: Duration = Duration::from_millis(250);

/// What the run goes to: a number of steps, or a simulated time (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal {
    Steps(u64),
    Time(f64),
}

pub struct Progress {
    enabled: bool,
    goal: Goal,
    start: Instant,
    last: Option<Instant>,
    drawn: bool,
}

impl Progress {
    /// A progress line towards `goal`; silent unless `wanted` and stderr is a terminal.
    pub fn new(goal: Goal, wanted: bool) -> Self {
        Progress {
            enabled: wanted && std::io::stderr().is_terminal(),
            goal,
            start: Instant::now(),
            last: None,
            drawn: false,
        }
    }

    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// Redraw for `step` at simulated time `t` (s) when the last redraw is old enough.
    pub fn update(&mut self, step: u64, t: f64) {
        if !self.enabled {
            return;
        }
        let now = Instant::now();
        if self.last.is_some_and(|l| now - l < MIN_INTERVAL) {
            return;
        }
        self.last = Some(now);
        let elapsed = (now - self.start).as_secs_f64();
        let line = match self.goal {
            Goal::Steps(total) => format_line(step, total, t, elapsed),
            Goal::Time(end) => format_time_line(step, t, end, elapsed),
        };
        let mut err = std::io::stderr().lock();
        let _ = write!(err, "\r{line}\x1b[K");
        let _ = err.flush();
        self.drawn = true;
    }

    /// End the line (call before printing anything else).
    pub fn finish(&mut self) {
        if self.enabled && self.drawn {
            let _ = writeln!(std::io::stderr());
            self.drawn = false;
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

/// `h:mm:ss` or `m:ss`.
pub fn format_duration(s: f64) -> String {
    if !s.is_finite() || s < 0.0 {
        return "?".into();
    }
    let s = s.round() as u64;
    let (h, m, sec) = (s / 3600, s / 60 % 60, s % 60);
    if h > 0 {
        format!("{h}:{m:02}:{sec:02}")
    } else {
        format!("{m}:{sec:02}")
    }
}

/// The line without `\r`: ` step 1200/5000  t=0.012 s  wall 0:03  8.3e3 steps/s  ETA 0:01`.
pub fn format_line(step: u64, total: u64, t: f64, elapsed_s: f64) -> String {
    let rate = if elapsed_s > 0.0 { step as f64 / elapsed_s } else { 0.0 };
    let eta = if rate > 0.0 { format_duration(total.saturating_sub(step) as f64 / rate) } else { "?".into() };
    let wall = format_duration(elapsed_s);
    format!(" step {step}/{total}  t={t:.4} s  wall {wall}  {rate:.1e} steps/s  ETA {eta}")
}

/// The line of a run to simulated time `end` (s), without `\r`:
/// ` step 120  t=0.0120/0.1620 s  wall 0:10  8.3e2 steps/s  ETA 0:12`.
pub fn format_time_line(step: u64, t: f64, end: f64, elapsed_s: f64) -> String {
    let rate = if elapsed_s > 0.0 { step as f64 / elapsed_s } else { 0.0 };
    let sim_rate = if elapsed_s > 0.0 { t / elapsed_s } else { 0.0 };
    let eta = if sim_rate > 0.0 { format_duration((end - t).max(0.0) / sim_rate) } else { "?".into() };
    let wall = format_duration(elapsed_s);
    format!(" step {step}  t={t:.4}/{end:.4} s  wall {wall}  {rate:.1e} steps/s  ETA {eta}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_format() {
        assert_eq!(format_duration(61.4), "1:01");
        assert_eq!(format_duration(3725.0), "1:02:05");
        let l = format_line(1200, 5000, 0.012, 0.1446);
        assert_eq!(l, " step 1200/5000  t=0.0120 s  wall 0:00  8.3e3 steps/s  ETA 0:00");
        // 0.04 s of 0.16 s simulated in 10 s: 30 s to go.
        let l = format_time_line(120, 0.04, 0.16, 10.0);
        assert_eq!(l, " step 120  t=0.0400/0.1600 s  wall 0:10  1.2e1 steps/s  ETA 0:30");
    }
}
