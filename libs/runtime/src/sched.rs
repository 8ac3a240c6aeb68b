//! Where and how the control path runs: CPU affinity (`runtime.cpus`) and
//! real-time scheduling (`runtime.rt_priority`).
//!
//! The services of the control path (estimator, planner, arm driver,
//! MAVLink bridge, mocap) call [`control_path`] right after
//! [`Runtime::new`](crate::Runtime::new); the recorder, the Zenoh bridge and
//! the tools do not, so that their bursts of work never hold a core the
//! control path waits for. Both settings are inherited by the threads a
//! process starts afterwards.

use nix::sched::{CpuSet, sched_setaffinity};
use nix::unistd::Pid;
use uam_config::RuntimeWait;

use crate::RuntimeError;

/// Puts the calling thread, and the threads it starts afterwards, under
/// `SCHED_FIFO` at `priority` (`runtime.rt_priority`); 0 leaves the
/// scheduler alone. See [`uam_config::RuntimeWait`].
pub fn set_realtime(priority: u8) -> Result<(), RuntimeError> {
    if priority == 0 {
        return Ok(());
    }
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: pid 0 is the calling thread; `param` outlives the call.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(RuntimeError::RealTime {
            priority,
            source: nix::Error::last(),
        })
    }
}

/// The last CPU number this computer has configured.
fn last_cpu() -> usize {
    match nix::unistd::sysconf(nix::unistd::SysconfVar::_NPROCESSORS_CONF) {
        Ok(Some(n)) if n > 0 => n as usize - 1,
        _ => 0,
    }
}

/// Lets the calling thread, and the threads it starts afterwards, run only
/// on `cpus` (`runtime.cpus`); an empty list leaves the affinity alone.
pub fn set_affinity(cpus: &[u16]) -> Result<(), RuntimeError> {
    if cpus.is_empty() {
        return Ok(());
    }
    let refused = |source| RuntimeError::Affinity {
        cpus: cpus.to_vec(),
        last: last_cpu(),
        source,
    };
    let mut set = CpuSet::new();
    for &c in cpus {
        set.set(usize::from(c)).map_err(refused)?;
    }
    sched_setaffinity(Pid::from_raw(0), &set).map_err(refused)
}

/// The calling thread's CPU affinity, set by [`AffinityGuard::set`] and
/// given back when the guard drops: for a process that runs a stack inside
/// its own thread (the SITL launcher inside a benchmark) and goes on
/// afterwards.
#[derive(Debug)]
#[must_use = "the affinity is given back when the guard drops"]
pub struct AffinityGuard {
    before: Option<CpuSet>,
}

impl AffinityGuard {
    /// [`set_affinity`]`(cpus)`, remembering the affinity it replaces.
    pub fn set(cpus: &[u16]) -> Result<Self, RuntimeError> {
        if cpus.is_empty() {
            return Ok(AffinityGuard { before: None });
        }
        let before = nix::sched::sched_getaffinity(Pid::from_raw(0)).ok();
        set_affinity(cpus)?;
        Ok(AffinityGuard { before })
    }
}

impl Drop for AffinityGuard {
    fn drop(&mut self) {
        if let Some(set) = &self.before {
            let _ = sched_setaffinity(Pid::from_raw(0), set);
        }
    }
}

/// The CPUs of this computer that are not in `cpus`: where the rest of
/// the processes go when the control path has CPUs of its own (in SITL, the
/// simulator and the launcher). Empty when `cpus` is empty or names them
/// all.
pub fn other_cpus(cpus: &[u16]) -> Vec<u16> {
    if cpus.is_empty() {
        return Vec::new();
    }
    (0..=last_cpu() as u16)
        .filter(|c| !cpus.contains(c))
        .collect()
}

/// Applies `runtime.cpus` and `runtime.rt_priority` to the calling thread:
/// what a service of the control path does right after
/// [`Runtime::new`](crate::Runtime::new).
pub fn control_path(rt: &RuntimeWait) -> Result<(), RuntimeError> {
    set_affinity(&rt.cpus)?;
    set_realtime(rt.rt_priority)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_other_cpus_are_the_complement() {
        let last = last_cpu() as u16;
        assert!(other_cpus(&[]).is_empty());
        let all: Vec<u16> = (0..=last).collect();
        assert!(other_cpus(&all).is_empty());
        if last >= 1 {
            assert_eq!(other_cpus(&[0]), (1..=last).collect::<Vec<_>>());
            assert!(!other_cpus(&[last]).contains(&last));
        }
    }
}
