//! Removal of torn iceoryx2 shared-memory objects.
//!
//! iceoryx2 0.10 creates a shared-memory object with `shm_open` and sizes
//! it with `ftruncate` right after. A process killed between the two (a
//! SIGKILL, the watchdog, a power cut of the process) leaves an object of
//! size zero. Every later open of it, by a service that opens the topic, by
//! the dead-node cleanup that runs when a node is created, or by a listing
//! of services, waits for it to grow, forever: the open retries on
//! `MappingSizeIsZero` without its timeout. One torn object therefore
//! hangs every process of the machine that touches it, including a unit
//! that systemd restarts.
//!
//! [`sweep_torn_shm`] removes such objects before a node is created. A
//! zero-size object is never valid (it cannot be mapped), and one older
//! than [`TORN_AGE`] is not being created: creation sizes it within
//! microseconds. With the object gone, iceoryx2 treats the service as
//! corrupted and its own cleanup removes the rest.

use std::path::Path;
use std::time::{Duration, SystemTime};

/// How old a zero-size object must be before it counts as torn.
pub const TORN_AGE: Duration = Duration::from_secs(1);

/// Where POSIX shared memory lives on Linux.
const SHM_DIR: &str = "/dev/shm";

/// Removes the torn (zero-size, older than [`TORN_AGE`]) iceoryx2
/// shared-memory objects whose names start with iceoryx2's configured
/// prefix. Returns how many were removed; objects it cannot remove
/// (another user's) are left alone.
pub fn sweep_torn_shm() -> usize {
    let prefix = iceoryx2::config::Config::global_config()
        .global
        .prefix
        .to_string();
    sweep_dir(Path::new(SHM_DIR), &prefix, SystemTime::now())
}

fn sweep_dir(dir: &Path, prefix: &str, now: SystemTime) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name();
        if !name.to_string_lossy().starts_with(prefix) {
            continue;
        }
        let Ok(meta) = e.metadata() else { continue };
        let old = meta
            .modified()
            .ok()
            .and_then(|m| now.duration_since(m).ok())
            .is_some_and(|age| age >= TORN_AGE);
        if meta.is_file() && meta.len() == 0 && old && std::fs::remove_file(e.path()).is_ok() {
            tracing::warn!(
                object = %name.to_string_lossy(),
                "removed a torn iceoryx2 shared-memory object (zero size, left by a killed process)"
            );
            removed += 1;
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_old_zero_size_objects_with_the_prefix_are_removed() {
        let dir = std::env::temp_dir().join(format!("uam-shm-sweep-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let torn = dir.join("iox2_torn.dynamic");
        let sized = dir.join("iox2_sized.dynamic");
        let other = dir.join("other_empty");
        std::fs::write(&torn, b"").unwrap();
        std::fs::write(&sized, b"0123").unwrap();
        std::fs::write(&other, b"").unwrap();
        let later = SystemTime::now() + Duration::from_secs(5);

        // Just created: not torn yet.
        assert_eq!(sweep_dir(&dir, "iox2_", SystemTime::now()), 0);
        assert!(torn.exists());

        assert_eq!(sweep_dir(&dir, "iox2_", later), 1);
        assert!(!torn.exists());
        assert!(sized.exists());
        assert!(other.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
