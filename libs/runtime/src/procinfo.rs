//! Processes of the stack from `/proc`: which pid runs `uam-<service>` for a
//! given IPC prefix, and its CPU time, resident memory and scheduling.
//!
//! A process belongs to service `s` when its `argv[0]` ends in `uam-<s>`
//! (or its `comm`, which the kernel cuts to 15 bytes, is a prefix-cut of
//! it), and to the stack with prefix `P` when its command line carries
//! `--ipc-prefix P` / `--ipc-prefix=P` or, failing that, its environment
//! `UAM_IPC_PREFIX=P` (no prefix at all means the default stack, `""`).

use std::path::Path;

/// CPU time and memory of a process at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcSample {
    /// User + system CPU time, clock ticks.
    pub cpu_ticks: u64,
    /// Resident set size, KiB.
    pub rss_kib: u64,
    /// Scheduling policy, real-time priority and CPUs of its main thread.
    pub sched: Sched,
}

/// A thread's scheduling: `policy` and `rt_priority` of `/proc/<pid>/stat`
/// (the kernel's `SCHED_*` number, and 1 to 99 under a real-time policy),
/// and the CPUs it may run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sched {
    /// `SCHED_OTHER` 0, `SCHED_FIFO` 1, `SCHED_RR` 2, `SCHED_BATCH` 3,
    /// `SCHED_IDLE` 5, `SCHED_DEADLINE` 6.
    pub policy: u32,
    /// Real-time priority (0 under a normal policy).
    pub rt_priority: u32,
    /// The CPUs it may run on, bit `n` for CPU `n` (the first 64); 0 when
    /// unknown or when it may run on every CPU of the computer.
    pub cpus: u64,
}

impl std::fmt::Display for Sched {
    /// `SCHED_FIFO 10`, `SCHED_OTHER`, ...
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = match self.policy {
            0 => "SCHED_OTHER",
            1 => "SCHED_FIFO",
            2 => "SCHED_RR",
            3 => "SCHED_BATCH",
            5 => "SCHED_IDLE",
            6 => "SCHED_DEADLINE",
            n => return write!(f, "policy {n}"),
        };
        if self.rt_priority > 0 {
            write!(f, "{name} {}", self.rt_priority)?;
        } else {
            f.write_str(name)?;
        }
        if self.cpus != 0 {
            let list: Vec<String> = (0..64)
                .filter(|c| self.cpus & (1 << c) != 0)
                .map(|c: u32| c.to_string())
                .collect();
            let s = if list.len() == 1 { "" } else { "s" };
            write!(f, " on CPU{s} {}", list.join(","))?;
        }
        Ok(())
    }
}

/// The CPUs `pid` may run on as a [`Sched::cpus`] mask: 0 when it may run
/// on all of this computer's CPUs, or when that cannot be read.
fn cpu_mask(pid: u32) -> u64 {
    use nix::sched::{CpuSet, sched_getaffinity};
    let Ok(set) = sched_getaffinity(nix::unistd::Pid::from_raw(pid as i32)) else {
        return 0;
    };
    let n = match nix::unistd::sysconf(nix::unistd::SysconfVar::_NPROCESSORS_CONF) {
        Ok(Some(n)) if n > 0 => n as usize,
        _ => return 0,
    };
    let on: Vec<usize> = (0..CpuSet::count())
        .filter(|&c| set.is_set(c).unwrap_or(false))
        .collect();
    if on.len() >= n || on.iter().any(|&c| c >= 64) {
        return 0;
    }
    on.iter().fold(0, |m, &c| m | (1u64 << c))
}

/// Clock ticks per second of `/proc/<pid>/stat` times.
pub fn clock_ticks_per_s() -> f64 {
    match nix::unistd::sysconf(nix::unistd::SysconfVar::CLK_TCK) {
        Ok(Some(t)) if t > 0 => t as f64,
        _ => 100.0,
    }
}

fn split_nul(bytes: &[u8]) -> Vec<String> {
    bytes
        .split(|b| *b == 0)
        .filter(|s| !s.is_empty())
        .map(|s| String::from_utf8_lossy(s).into_owned())
        .collect()
}

/// The IPC prefix in a command line and environment (see the module doc).
pub fn prefix_of(argv: &[String], env: &[String]) -> String {
    for (i, a) in argv.iter().enumerate() {
        if a == "--ipc-prefix" {
            return argv.get(i + 1).cloned().unwrap_or_default();
        }
        if let Some(v) = a.strip_prefix("--ipc-prefix=") {
            return v.to_string();
        }
    }
    env.iter()
        .find_map(|e| e.strip_prefix("UAM_IPC_PREFIX="))
        .unwrap_or("")
        .to_string()
}

/// True when a process with `argv` and `comm` runs binary `exe`.
pub fn runs(argv: &[String], comm: &str, exe: &str) -> bool {
    let argv0 = argv.first().map(String::as_str).unwrap_or("");
    let base = argv0.rsplit('/').next().unwrap_or("");
    if !argv0.is_empty() {
        return base == exe;
    }
    let cut = &exe[..exe.len().min(15)];
    comm == cut
}

/// The pids running `uam-<service>` in the stack with prefix `prefix`.
pub fn find_pids(service: &str, prefix: &str) -> Vec<u32> {
    let exe = format!("uam-{service}");
    let mut out = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in dir.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let base = e.path();
        let argv = split_nul(&std::fs::read(base.join("cmdline")).unwrap_or_default());
        let comm = std::fs::read_to_string(base.join("comm")).unwrap_or_default();
        if !runs(&argv, comm.trim_end(), &exe) {
            continue;
        }
        let env = split_nul(&std::fs::read(base.join("environ")).unwrap_or_default());
        if prefix_of(&argv, &env) == prefix {
            out.push(pid);
        }
    }
    out.sort_unstable();
    out
}

/// Parses `/proc/<pid>/stat` text into user + system ticks.
pub fn parse_stat_ticks(stat: &str) -> Option<u64> {
    // The command name is in parentheses and may contain spaces or ')'.
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // After the name: state(0) ppid(1) ... utime(11) stime(12).
    let utime: u64 = f.get(11)?.parse().ok()?;
    let stime: u64 = f.get(12)?.parse().ok()?;
    Some(utime + stime)
}

/// Parses `/proc/<pid>/stat` text into the scheduling policy and priority.
pub fn parse_stat_sched(stat: &str) -> Option<Sched> {
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // Fields 40 (rt_priority) and 41 (policy) of proc(5); the state is 3.
    Some(Sched {
        rt_priority: f.get(37)?.parse().ok()?,
        policy: f.get(38)?.parse().ok()?,
        cpus: 0,
    })
}

/// Parses `VmRSS` (KiB) out of `/proc/<pid>/status` text.
pub fn parse_status_rss_kib(status: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// CPU ticks and RSS of `pid`, if it still exists.
pub fn sample(pid: u32) -> Option<ProcSample> {
    let base = Path::new("/proc").join(pid.to_string());
    let stat = std::fs::read_to_string(base.join("stat")).ok()?;
    let status = std::fs::read_to_string(base.join("status")).ok()?;
    Some(ProcSample {
        cpu_ticks: parse_stat_ticks(&stat)?,
        rss_kib: parse_status_rss_kib(&status).unwrap_or(0),
        sched: Sched {
            cpus: cpu_mask(pid),
            ..parse_stat_sched(&stat).unwrap_or_default()
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &[&str]) -> Vec<String> {
        s.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn prefix_from_args_or_env() {
        assert_eq!(
            prefix_of(&v(&["uam-planner", "--ipc-prefix", "t1"]), &[]),
            "t1"
        );
        assert_eq!(prefix_of(&v(&["x", "--ipc-prefix=t2"]), &[]), "t2");
        assert_eq!(
            prefix_of(&v(&["x"]), &v(&["A=1", "UAM_IPC_PREFIX=t3"])),
            "t3"
        );
        assert_eq!(prefix_of(&v(&["x"]), &v(&["A=1"])), "");
    }

    #[test]
    fn binary_names_match_exactly() {
        let exe = "uam-mavlink-bridge";
        assert!(runs(&v(&["/usr/bin/uam-mavlink-bridge"]), "", exe));
        assert!(!runs(&v(&["/usr/bin/uam-mavlink-bridge2"]), "", exe));
        assert!(runs(&[], "uam-mavlink-bri", exe));
        assert!(!runs(&v(&["uam"]), "uam", exe));
    }

    #[test]
    fn stat_and_status_parse() {
        let stat = "1234 (uam (x) y) S 1 2 3 4 5 6 7 8 9 10 250 50 0 0 20 0";
        assert_eq!(parse_stat_ticks(stat), Some(300));
        let status = "Name:\tx\nVmPeak:\t 100 kB\nVmRSS:\t  2048 kB\n";
        assert_eq!(parse_status_rss_kib(status), Some(2048));
        let me = sample(std::process::id()).unwrap();
        assert!(me.rss_kib > 0);
        assert!(clock_ticks_per_s() > 0.0);
    }

    #[test]
    fn scheduling_parses_from_stat() {
        // `chrt -f 7 cat /proc/self/stat`.
        let fifo = "5295 (c a) R 5293 5293 1354 0 -1 4194560 175 0 1 0 0 0 0 0 -8 0 1 0 15726 \
                    3133440 365 18446744073709551615 94646533447680 94646533467561 \
                    140732653207200 0 0 0 0 0 0 0 0 0 17 0 7 1 0 0 0 94646533483568 \
                    94646533485184 94647337512960 140732653214362 140732653214382 \
                    140732653214382 140732653215723 0";
        let s = parse_stat_sched(fifo).unwrap();
        assert_eq!(
            s,
            Sched {
                policy: 1,
                rt_priority: 7,
                cpus: 0
            }
        );
        assert_eq!(s.to_string(), "SCHED_FIFO 7");
        let on = |cpus| Sched { cpus, ..s }.to_string();
        assert_eq!(on(0b10), "SCHED_FIFO 7 on CPU 1");
        assert_eq!(on(0b101), "SCHED_FIFO 7 on CPUs 0,2");
        assert_eq!(Sched::default().to_string(), "SCHED_OTHER");
        assert_eq!(parse_stat_sched("1 (x) S 1 2 3"), None);
        // The main thread, as the kernel reports it.
        let pid = std::process::id();
        // SAFETY: reads the policy of this process's main thread.
        let policy = unsafe { libc::sched_getscheduler(pid as i32) };
        assert_eq!(sample(pid).unwrap().sched.policy as i32, policy);
    }

    #[test]
    fn a_process_kept_on_one_cpu_shows_it() {
        let n = std::thread::available_parallelism().map_or(1, |n| n.get());
        if n < 2 {
            return;
        }
        // A child started from a thread kept on CPU 1 inherits it.
        let child = std::thread::spawn(|| {
            crate::set_affinity(&[1]).unwrap();
            std::process::Command::new("sleep")
                .arg("5")
                .spawn()
                .unwrap()
        })
        .join()
        .unwrap();
        let child = Guard(child);
        let s = sample(child.0.id()).unwrap().sched;
        assert_eq!(s.cpus, 0b10);
        assert_eq!(s.to_string(), "SCHED_OTHER on CPU 1");
    }

    /// Kills the child when the test ends, also on failure.
    struct Guard(std::process::Child);
    impl Drop for Guard {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}
