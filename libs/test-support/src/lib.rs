//! Helpers shared by the stack's tests, so that each test suite does not
//! carry its own copy:
//!
//! - [`unique_prefix`]: an IPC prefix no other test uses, so that parallel
//!   tests never share a stack;
//! - [`ChildGuard`]: a child process that never outlives its test, and
//!   [`spawn_test_child`] to run the test executable itself as one;
//! - [`wait_for`]: polling with a timeout;
//! - [`TestRng`]: a seeded random generator with the few draws tests use;
//! - [`Pty`]: a pseudo-terminal pair in raw mode, a serial device for tests;
//! - [`CountingAlloc`] and [`count_allocations`]: the no-allocation tests
//!   of the services' steady-state steps;
//! - [`signing_key_file`]: a fresh MAVLink 2 signing key in a mode-0600
//!   file, for the tests that talk to a signed bridge or autopilot.
//!
//! Only `[dev-dependencies]` (and the system-test crate) may name this
//! crate; a layout test holds that rule.

mod alloc;
mod child;
mod pty;
mod rng;

pub use alloc::{CountingAlloc, count_allocations, counter_works};
pub use child::{ChildGuard, spawn_test_child};
pub use pty::Pty;
pub use rng::TestRng;

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// An IPC prefix no other test (in this or another process) uses:
/// `t<pid>-<name>-<n>`, with `n` counting up within the process.
pub fn unique_prefix(name: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "t{}-{}-{}",
        std::process::id(),
        name,
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// Polls `f` every millisecond until it returns `Some` or `timeout` passes
/// (`f` runs at least once).
pub fn wait_for<T>(timeout: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let start = Instant::now();
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if start.elapsed() >= timeout {
            return None;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Writes a fresh random 32-byte MAVLink 2 signing key to `dir/name` with
/// mode 0600 (as the bridge requires) and returns its path and the key.
pub fn signing_key_file(dir: &std::path::Path, name: &str) -> (std::path::PathBuf, [u8; 32]) {
    use rand::Rng;
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let key: [u8; 32] = rand::rng().random();
    let path = dir.join(name);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(&path)
        .expect("create the signing key file");
    f.write_all(&key).expect("write the signing key");
    (path, key)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_prefixes_with_the_same_name_differ_and_name_the_process() {
        let a = unique_prefix("x");
        let b = unique_prefix("x");
        assert_ne!(a, b);
        assert!(a.starts_with(&format!("t{}-x-", std::process::id())), "{a}");
    }

    #[test]
    fn wait_for_returns_the_first_value_or_none_after_the_timeout() {
        let mut n = 0;
        assert_eq!(
            wait_for(Duration::from_secs(1), || {
                n += 1;
                (n == 3).then_some(n)
            }),
            Some(3)
        );
        let t0 = Instant::now();
        assert_eq!(wait_for(Duration::from_millis(20), || None::<()>), None);
        assert!(t0.elapsed() >= Duration::from_millis(20));
    }
}
