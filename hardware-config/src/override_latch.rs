//! The override latch file shared by the MAVLink bridge (which sets it) and
//! the operator's `uam override` command (which clears it).
//!
//! With the bench keys `mavlink.request_offboard`/`request_arm` on, a mode
//! change the companion did not ask for (the pilot switching away, PX4's
//! failsafe, a disarm) latches an override: the companion sends no mode or
//! arm command until an operator clears it. The latch is a small file so that
//! it outlives stream gaps and bridge restarts. It lives in the first usable
//! of: `$RUNTIME_DIRECTORY` (systemd's `RuntimeDirectory=`, its first entry),
//! `/run/uam`, the configured `mavlink.override_dir`.

use std::io;
use std::path::{Path, PathBuf};

/// Name of the latch file inside the runtime directory.
pub const OVERRIDE_FILE: &str = "mavlink-bridge.override";
/// The stack's runtime directory when systemd does not name one.
pub const RUN_DIR: &str = "/run/uam";

/// The override latch file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OverrideLatch {
    path: PathBuf,
}

/// Where the latch lives, from `$RUNTIME_DIRECTORY` (`runtime_directory`),
/// [`RUN_DIR`] when it is a directory, or `configured`; `None` when none applies.
pub fn latch_dir(runtime_directory: Option<&str>, configured: Option<&str>) -> Option<PathBuf> {
    if let Some(first) = runtime_directory
        .and_then(|d| d.split(':').next())
        .filter(|d| !d.is_empty())
    {
        return Some(PathBuf::from(first));
    }
    if Path::new(RUN_DIR).is_dir() {
        return Some(PathBuf::from(RUN_DIR));
    }
    configured.filter(|d| !d.is_empty()).map(PathBuf::from)
}

impl OverrideLatch {
    /// The latch in folder `dir`.
    pub fn in_dir(dir: &Path) -> Self {
        Self {
            path: dir.join(OVERRIDE_FILE),
        }
    }

    /// The latch where this process finds it: [`latch_dir`] with the
    /// environment's `RUNTIME_DIRECTORY` and `configured`.
    pub fn locate(configured: Option<&str>) -> Option<Self> {
        let env = std::env::var("RUNTIME_DIRECTORY").ok();
        latch_dir(env.as_deref(), configured).map(|d| Self::in_dir(&d))
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The reason recorded when the override latched, if it is latched.
    /// An unreadable latch file still counts as latched.
    pub fn read(&self) -> Option<String> {
        match std::fs::read_to_string(&self.path) {
            Ok(text) => Some(text.trim().to_string()),
            Err(e) if e.kind() == io::ErrorKind::NotFound => None,
            Err(e) => Some(format!("(latch file unreadable: {e})")),
        }
    }

    /// Latches with `reason` (written to a temporary file, then renamed, so
    /// that a reader never sees half a file).
    pub fn set(&self, reason: &str) -> io::Result<()> {
        if let Some(dir) = self.path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let tmp = self.path.with_extension("override.tmp");
        std::fs::write(&tmp, format!("{reason}\n"))?;
        std::fs::rename(&tmp, &self.path)
    }

    /// Clears the latch; returns whether it was latched.
    pub fn clear(&self) -> io::Result<bool> {
        match std::fs::remove_file(&self.path) {
            Ok(()) => Ok(true),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(false),
            Err(e) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runtime_directory_first_then_run_uam_then_configured() {
        assert_eq!(
            latch_dir(Some("/run/a:/run/b"), Some("/x")),
            Some(PathBuf::from("/run/a"))
        );
        let fallback = latch_dir(None, Some("/x"));
        if Path::new(RUN_DIR).is_dir() {
            assert_eq!(fallback, Some(PathBuf::from(RUN_DIR)));
        } else {
            assert_eq!(fallback, Some(PathBuf::from("/x")));
            assert_eq!(latch_dir(Some(""), None), None);
        }
    }

    #[test]
    fn set_read_clear() {
        let dir = tempfile::tempdir().unwrap();
        let latch = OverrideLatch::in_dir(&dir.path().join("sub"));
        assert_eq!(latch.read(), None);
        assert!(!latch.clear().unwrap());
        latch.set("pilot switched to POSCTL").unwrap();
        assert_eq!(latch.read().as_deref(), Some("pilot switched to POSCTL"));
        assert!(latch.clear().unwrap());
        assert_eq!(latch.read(), None);
    }
}
