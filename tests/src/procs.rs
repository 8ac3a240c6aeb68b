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

/// A running `uam sitl` and what it printed after its start.
pub struct RunningSitl {
    /// The launcher.
    pub child: ChildGuard,
    /// Its IPC prefix, from its first line.
    pub prefix: String,
    /// Its further stdout lines.
    pub lines: std::sync::mpsc::Receiver<String>,
}

/// Starts `uam sitl --speed SPEED --out OUT` and returns once it says every
/// process is ready, with the IPC prefix it named (panics after `timeout`).
pub fn start_sitl(uam: &Path, speed: f64, out: &Path, timeout: std::time::Duration) -> RunningSitl {
    use std::io::BufRead;
    use std::process::{Command, Stdio};
    let mut child = ChildGuard::spawn(
        Command::new(uam)
            .args(["sitl", "--speed", &speed.to_string(), "--out"])
            .arg(out)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
    )
    .expect("start uam sitl");
    let stdout = child.child_mut().stdout.take().expect("piped stdout");
    let (tx, lines) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut prefix = None;
    loop {
        let line = lines
            .recv_timeout(timeout)
            .expect("uam sitl names its IPC prefix and says when it is ready");
        if let Some(p) = line.split("IPC prefix ").nth(1) {
            prefix = Some(p.trim().to_string());
        }
        if line.contains("processes ready") {
            break;
        }
    }
    RunningSitl {
        child,
        prefix: prefix.expect("an IPC prefix line before the ready line"),
        lines,
    }
}
