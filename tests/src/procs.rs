//! Finding the workspace's binaries; the child-process guard, IPC prefix
//! and polling helpers come from `uam-test-support`.

use std::fmt;
use std::path::{Path, PathBuf};

pub use uam_test_support::{ChildGuard, unique_prefix, wait_for};

/// The service binaries, as systemd runs them.
pub const SERVICES: [&str; 6] = [
    "uam-recorder",
    "uam-mocap",
    "uam-estimator",
    "uam-planner",
    "uam-arm-driver",
    "uam-mavlink-bridge",
];

/// Every binary the install script installs.
pub const BINARIES: [&str; 7] = [
    "uam-recorder",
    "uam-mocap",
    "uam-estimator",
    "uam-planner",
    "uam-arm-driver",
    "uam-mavlink-bridge",
    "uam",
];

/// The root of the repository (the workspace).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

/// The folder cargo puts the workspace's binaries in for the running test's
/// profile (`target/<profile>/`): the parent of the `deps` folder the test
/// executable runs from.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    let mut dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    if dir.file_name().is_some_and(|n| n == "deps") {
        dir.pop();
    }
    dir
}

/// A workspace binary that has not been built.
#[derive(Debug, Clone)]
pub struct MissingBinary {
    /// Where it was looked for.
    pub path: PathBuf,
}

impl fmt::Display for MissingBinary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} does not exist: build the workspace first (`cargo build --workspace`; \
             `cargo test --workspace` builds a binary only when its crate has tests/)",
            self.path.display()
        )
    }
}

impl std::error::Error for MissingBinary {}

/// The path of the workspace binary `name` next to the running test.
pub fn find_bin(name: &str) -> Result<PathBuf, MissingBinary> {
    let path = bin_dir().join(name);
    if path.is_file() {
        Ok(path)
    } else {
        Err(MissingBinary { path })
    }
}
