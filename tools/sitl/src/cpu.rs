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

/// One process at one moment: its pid and ticks, and when.
#[derive(Debug, Clone, Copy)]
struct Reading {
    at: Instant,
    pid: u32,
    ticks: u64,
    sched: procinfo::Sched,
}

fn read(procs: &[(String, u32)]) -> BTreeMap<String, Reading> {
    procs
        .iter()
        .filter_map(|(name, pid)| {
            let s = procinfo::sample(*pid)?;
            Some((
                name.clone(),
                Reading {
                    at: Instant::now(),
                    pid: *pid,
                    ticks: s.cpu_ticks,
                    sched: s.sched,
                },
            ))
        })
        .collect()
}

/// Measures the window: [`start`](Self::start) once,
/// [`sample`](Self::sample) now and then (a process that exits before the
/// end, as the simulator does when its scenario is over, counts up to its
/// last sample), [`finish`](Self::finish) at the end.
#[derive(Debug, Default)]
pub struct CpuMeter {
    start: Option<(Instant, BTreeMap<String, Reading>)>,
    last: BTreeMap<String, Reading>,
}

impl CpuMeter {
    /// Opens the window over `procs` (name, pid), the launcher included by the caller.
    pub fn start(&mut self, procs: &[(String, u32)]) {
        if self.start.is_none() {
            let r = read(procs);
            self.last = r.clone();
            self.start = Some((Instant::now(), r));
        }
    }

    /// True once the window is open.
    pub fn started(&self) -> bool {
        self.start.is_some()
    }

    /// Takes a reading of `procs` within the window.
    pub fn sample(&mut self, procs: &[(String, u32)]) {
        if self.start.is_some() {
            self.last.extend(read(procs));
        }
    }

    /// Closes the window over `procs`; `None` if it never opened.
    pub fn finish(&mut self, procs: &[(String, u32)]) -> Option<CpuUse> {
        self.sample(procs);
        let (t0, start) = self.start.as_ref()?;
        Some(usage(
            *t0,
            start,
            &self.last,
            Instant::now(),
            procinfo::clock_ticks_per_s(),
        ))
    }
}

fn usage(
    t0: Instant,
    start: &BTreeMap<String, Reading>,
    end: &BTreeMap<String, Reading>,
    t1: Instant,
    ticks_per_s: f64,
) -> CpuUse {
    let mut percent = BTreeMap::new();
    let mut restarted = Vec::new();
    for (name, e) in end {
        let (from, ticks0) = match start.get(name) {
            Some(s) if s.pid == e.pid => (s.at, s.ticks),
            _ => {
                restarted.push(name.clone());
                (t0, 0)
            }
        };
        let secs = e.at.duration_since(from).as_secs_f64();
        let pct = if secs > 0.0 {
            100.0 * e.ticks.saturating_sub(ticks0) as f64 / ticks_per_s / secs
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
    let scheduler = end
        .iter()
        .map(|(name, e)| (name.clone(), e.sched.to_string()))
        .collect();
    CpuUse {
        window_s: t1.duration_since(t0).as_secs_f64(),
        percent,
        stack_percent,
        all_percent,
        restarted,
        scheduler,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn percent_of_one_core_per_process_and_for_the_stack() {
        let t0 = Instant::now();
        let t10 = t0 + Duration::from_secs(10);
        let r = |at: Instant, v: &[(&str, u32, u64)]| -> BTreeMap<String, Reading> {
            v.iter()
                .map(|(n, pid, ticks)| {
                    (
                        n.to_string(),
                        Reading {
                            at,
                            pid: *pid,
                            ticks: *ticks,
                            sched: procinfo::Sched::default(),
                        },
                    )
                })
                .collect()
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
        let mut end = r(
            t10,
            &[
                ("uam-planner", 10, 150),
                ("uam-estimator", 20, 30),
                (LAUNCHER, 13, 110),
            ],
        );
        // The simulator was last seen after 5 s.
        end.extend(r(
            t0 + Duration::from_secs(5),
            &[("uam-simulator", 11, 1250)],
        ));
        let u = usage(t0, &start, &end, t10, 100.0);
        assert!((u.window_s - 10.0).abs() < 1e-9);
        assert!((u.percent["uam-planner"] - 5.0).abs() < 1e-9);
        assert!((u.percent["uam-simulator"] - 50.0).abs() < 1e-9);
        // Restarted: counted from its new start.
        assert!((u.percent["uam-estimator"] - 3.0).abs() < 1e-9);
        assert_eq!(u.restarted, ["uam-estimator"]);
        assert_eq!(u.scheduler["uam-planner"], "SCHED_OTHER");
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
