//! Phase timings of one run: the wall time of each named phase and the process's peak resident
//! memory when it ended, for `luc check --timings` and the scaling benchmarks.
//!
//! The peak is Linux's `VmHWM` (`/proc/self/status`), the figure `/usr/bin/time -v` reports as
//! "Maximum resident set size"; elsewhere it is `None`. It never decreases, so a phase's growth
//! over the previous row is the memory that phase added to the high-water mark.

use serde::Serialize;
use std::time::Instant;

/// One finished phase.
#[derive(Clone, Debug, Serialize)]
pub struct Phase {
    pub name: String,
    pub seconds: f64,
    /// The process's peak resident memory at the end of the phase, in bytes.
    pub peak_bytes: Option<u64>,
    /// The parts that ran side by side within the phase (on separate threads), each with its
    /// own wall time; the phase's time is that of the longest thread, not their sum.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<(String, f64)>,
}

/// Runs `f` and returns its value with `name` and its wall time, for [`Phases::mark_parts`].
pub fn timed<T>(name: &str, f: impl FnOnce() -> T) -> (T, (String, f64)) {
    let t0 = Instant::now();
    let v = f();
    (v, (name.to_string(), t0.elapsed().as_secs_f64()))
}

/// A recorder of consecutive phases: each [`Phases::mark`] closes the phase that began at the
/// previous mark (or at [`Phases::new`]).
#[derive(Clone, Debug)]
pub struct Phases {
    start: Instant,
    last: Instant,
    rows: Vec<Phase>,
}

impl Default for Phases {
    fn default() -> Self {
        Phases::new()
    }
}

impl Phases {
    pub fn new() -> Phases {
        let now = Instant::now();
        Phases {
            start: now,
            last: now,
            rows: Vec::new(),
        }
    }

    /// Ends the current phase under `name` and starts the next.
    pub fn mark(&mut self, name: impl Into<String>) {
        self.mark_parts(name, Vec::new());
    }

    /// Ends the current phase under `name`, whose `parts` ran side by side (see [`timed`]).
    pub fn mark_parts(&mut self, name: impl Into<String>, parts: Vec<(String, f64)>) {
        let now = Instant::now();
        self.rows.push(Phase {
            name: name.into(),
            seconds: now.duration_since(self.last).as_secs_f64(),
            peak_bytes: peak_resident_bytes(),
            parts,
        });
        self.last = now;
    }

    /// Runs `f` and ends the current phase under `name` (phases are contiguous: the phase also
    /// holds whatever ran since the previous mark).
    pub fn time<T>(&mut self, name: &str, f: impl FnOnce() -> T) -> T {
        let out = f();
        self.mark(name);
        out
    }

    pub fn rows(&self) -> &[Phase] {
        &self.rows
    }

    /// Seconds since the recorder was created.
    pub fn total_seconds(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// The table: phase, seconds, share of the total, peak memory and its growth in the phase.
    pub fn markdown(&self) -> String {
        let total = self.total_seconds();
        let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
        let mut out = String::from("| phase | seconds | share | peak MiB | peak growth MiB |\n");
        out.push_str("|---|---|---|---|---|\n");
        let mut prev: Option<u64> = None;
        for p in &self.rows {
            let (peak, growth) = match p.peak_bytes {
                Some(b) => (
                    format!("{:.1}", mib(b)),
                    format!("{:.1}", mib(b - prev.unwrap_or(0).min(b))),
                ),
                None => ("—".into(), "—".into()),
            };
            prev = p.peak_bytes.or(prev);
            out.push_str(&format!(
                "| {} | {:.3} | {:.1} % | {peak} | {growth} |\n",
                p.name,
                p.seconds,
                if total > 0.0 {
                    100.0 * p.seconds / total
                } else {
                    0.0
                }
            ));
            for (part, seconds) in &p.parts {
                out.push_str(&format!("| ↳ {part} (concurrent) | {seconds:.3} | | | |\n"));
            }
        }
        let peak = self
            .rows
            .last()
            .and_then(|p| p.peak_bytes)
            .map_or("—".into(), |b| format!("{:.1}", mib(b)));
        out.push_str(&format!("| **total** | {total:.3} | 100 % | {peak} | |\n"));
        out
    }
}

/// The process's peak resident memory (`VmHWM`) in bytes, where the system reports it.
pub fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_are_recorded_in_order_and_the_table_names_them() {
        let mut p = Phases::new();
        let v = p.time("first", || (0..1000u64).sum::<u64>());
        assert_eq!(v, 499_500);
        p.mark("second");
        let ((a, b), (pa, pb)) = {
            let (a, pa) = timed("left", || 1);
            let (b, pb) = timed("right", || 2);
            ((a, b), (pa, pb))
        };
        assert_eq!((a, b), (1, 2));
        p.mark_parts("both", vec![pa, pb]);
        let names: Vec<&str> = p.rows().iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["first", "second", "both"]);
        assert!(p.rows().iter().all(|r| r.seconds >= 0.0));
        let md = p.markdown();
        assert!(md.contains("| first |") && md.contains("| second |") && md.contains("**total**"));
        assert!(md.contains("| ↳ left (concurrent) |") && md.contains("| ↳ right (concurrent) |"));
        if cfg!(target_os = "linux") {
            assert!(peak_resident_bytes().is_some_and(|b| b > 0));
        }
    }
}
