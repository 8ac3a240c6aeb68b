//! Processes of the stack from `/proc`: which pid runs `uam-<service>` for a
//! given IPC prefix, and its CPU time and resident memory.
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
}
