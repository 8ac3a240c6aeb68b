//! CPU use of a run's processes over its steady window: user + system
//! ticks of `/proc/<pid>/stat` at the window's start and end.
//!
//! The window opens once the stack is up and the sim clock has passed
//! [`STEADY_FROM_S`] (start-up work is not a cost per cycle), and closes
//! when the run ends, before the processes are stopped. A process whose
//! pid changed in between (a restart) counts from its last start, and is
//! listed in [`CpuUse::restarted`].

use std::collections::BTreeMap;
use std::time::Instant;

use uam_record::CpuUse;
use uam_runtime::procinfo;

/// Sim time the steady window opens at, s.
pub const STEADY_FROM_S: f64 = 1.0;

/// The launcher's own name in [`CpuUse::percent`] (it records the run).
pub const LAUNCHER: &str = "uam-sitl";

/// Processes that are not the stack itself.
const NOT_STACK: [&str; 2] = ["uam-simulator", LAUNCHER];

/// One reading: wall time and each process's pid and ticks.
#[derive(Debug, Clone)]
struct Reading {
    at: Instant,
    ticks: BTreeMap<String, (u32, u64)>,
}

fn read(procs: &[(String, u32)]) -> Reading {
    let at = Instant::now();
    let ticks = procs
        .iter()
        .filter_map(|(name, pid)| {
            procinfo::sample(*pid).map(|s| (name.clone(), (*pid, s.cpu_ticks)))
        })
        .collect();
    Reading { at, ticks }
}

/// Measures the window: [`start`](Self::start) once, [`finish`](Self::finish) at the end.
#[derive(Debug, Default)]
pub struct CpuMeter {
    start: Option<Reading>,
}

impl CpuMeter {
    /// Opens the window over `procs` (name, pid), the launcher included by the caller.
    pub fn start(&mut self, procs: &[(String, u32)]) {
        if self.start.is_none() {
            self.start = Some(read(procs));
        }
    }

    /// True once the window is open.
    pub fn started(&self) -> bool {
        self.start.is_some()
    }

    /// Closes the window over `procs`; `None` if it never opened.
    pub fn finish(&self, procs: &[(String, u32)]) -> Option<CpuUse> {
        let start = self.start.as_ref()?;
        let end = read(procs);
        Some(usage(start, &end, procinfo::clock_ticks_per_s()))
    }
}

fn usage(start: &Reading, end: &Reading, ticks_per_s: f64) -> CpuUse {
    let window_s = end.at.duration_since(start.at).as_secs_f64();
    let mut percent = BTreeMap::new();
    let mut restarted = Vec::new();
    for (name, &(pid, t1)) in &end.ticks {
        let t0 = match start.ticks.get(name) {
            Some(&(p0, t0)) if p0 == pid => t0,
            _ => {
                restarted.push(name.clone());
                0
            }
        };
        let pct = if window_s > 0.0 {
            100.0 * t1.saturating_sub(t0) as f64 / ticks_per_s / window_s
        } else {
            0.0
        };
        percent.insert(name.clone(), pct);
    }
    let stack_percent = percent
        .iter()
        .filter(|(n, _)| !NOT_STACK.contains(&n.as_str()))
        .map(|(_, p)| p)
        .sum();
    let all_percent = percent.values().sum();
    CpuUse {
        window_s,
        percent,
        stack_percent,
        all_percent,
        restarted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn percent_of_one_core_per_process_and_for_the_stack() {
        let t0 = Instant::now();
        let r = |at: Instant, v: &[(&str, u32, u64)]| Reading {
            at,
            ticks: v
                .iter()
                .map(|(n, p, t)| (n.to_string(), (*p, *t)))
                .collect(),
        };
        let start = r(
            t0,
            &[
                ("uam-planner", 10, 100),
                ("uam-simulator", 11, 1000),
                ("uam-estimator", 12, 50),
                (LAUNCHER, 13, 10),
            ],
        );
        // 10 s at 100 ticks/s: 1000 ticks are one core.
        let end = r(
            t0 + Duration::from_secs(10),
            &[
                ("uam-planner", 10, 150),
                ("uam-simulator", 11, 1500),
                ("uam-estimator", 20, 30),
                (LAUNCHER, 13, 110),
            ],
        );
        let u = usage(&start, &end, 100.0);
        assert!((u.window_s - 10.0).abs() < 1e-9);
        assert!((u.percent["uam-planner"] - 5.0).abs() < 1e-9);
        assert!((u.percent["uam-simulator"] - 50.0).abs() < 1e-9);
        // Restarted: counted from its new start.
        assert!((u.percent["uam-estimator"] - 3.0).abs() < 1e-9);
        assert_eq!(u.restarted, ["uam-estimator"]);
        assert!((u.stack_percent - 8.0).abs() < 1e-9);
        assert!((u.all_percent - 68.0).abs() < 1e-9);
    }

    #[test]
    fn this_process_is_measured_while_it_works() {
        let me = vec![(LAUNCHER.to_string(), std::process::id())];
        let mut m = CpuMeter::default();
        assert!(m.finish(&me).is_none());
        m.start(&me);
        let t = Instant::now();
        let mut x = 0u64;
        while t.elapsed() < Duration::from_millis(300) {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        let u = m.finish(&me).unwrap();
        // A busy loop on one core: well above zero (the machine may be shared).
        assert!(u.percent[LAUNCHER] > 20.0, "{:?}", u.percent);
    }
}
