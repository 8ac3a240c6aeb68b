//! A child process that is killed and reaped when dropped, also when the
//! test panics.

use std::io::{self, Read};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use crate::wait_for;

/// A child process that never outlives the test that started it: dropping
/// the guard kills (SIGKILL) and reaps it unless it has already exited.
#[derive(Debug)]
pub struct ChildGuard {
    child: Child,
    status: Option<ExitStatus>,
}

impl From<Child> for ChildGuard {
    fn from(child: Child) -> Self {
        ChildGuard {
            child,
            status: None,
        }
    }
}

impl ChildGuard {
    /// Spawns `cmd`.
    pub fn spawn(cmd: &mut Command) -> io::Result<Self> {
        Ok(cmd.spawn()?.into())
    }

    /// The process id.
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// The child itself (for its pipes).
    pub fn child_mut(&mut self) -> &mut Child {
        &mut self.child
    }

    /// The exit status if the child has exited, without waiting.
    pub fn try_status(&mut self) -> io::Result<Option<ExitStatus>> {
        if self.status.is_none() {
            self.status = self.child.try_wait()?;
        }
        Ok(self.status)
    }

    /// Whether the child is still running.
    pub fn alive(&mut self) -> bool {
        matches!(self.try_status(), Ok(None))
    }

    /// Waits for the child to exit, however long that takes.
    pub fn wait(&mut self) -> io::Result<ExitStatus> {
        if let Some(s) = self.status {
            return Ok(s);
        }
        let s = self.child.wait()?;
        self.status = Some(s);
        Ok(s)
    }

    /// Waits up to `timeout` for the child to exit.
    pub fn wait_timeout(&mut self, timeout: Duration) -> io::Result<Option<ExitStatus>> {
        let mut err = None;
        let status = wait_for(timeout, || match self.try_status() {
            Ok(s) => s,
            Err(e) => {
                err = Some(e);
                Some(ExitStatus::default())
            }
        });
        match err {
            Some(e) => Err(e),
            None => Ok(status),
        }
    }

    /// Waits up to `timeout` for the child to exit by itself, then reads
    /// what it left in its piped stdout and stderr (empty when not piped).
    pub fn wait_output(&mut self, timeout: Duration) -> io::Result<Option<Output>> {
        let Some(status) = self.wait_timeout(timeout)? else {
            return Ok(None);
        };
        let mut stdout = Vec::new();
        if let Some(mut o) = self.child.stdout.take() {
            o.read_to_end(&mut stdout)?;
        }
        let mut stderr = Vec::new();
        if let Some(mut e) = self.child.stderr.take() {
            e.read_to_end(&mut stderr)?;
        }
        Ok(Some(Output {
            status,
            stdout,
            stderr,
        }))
    }

    /// Sends `signal` to the child.
    pub fn signal(&self, signal: Signal) -> io::Result<()> {
        let pid = i32::try_from(self.child.id()).map_err(io::Error::other)?;
        kill(Pid::from_raw(pid), signal)?;
        Ok(())
    }

    /// Sends SIGTERM and waits up to `timeout` for the exit status; `None`
    /// when the signal could not be sent or the child did not exit in time.
    pub fn terminate(&mut self, timeout: Duration) -> Option<ExitStatus> {
        if let Ok(Some(s)) = self.try_status() {
            return Some(s);
        }
        self.signal(Signal::SIGTERM).ok()?;
        self.wait_timeout(timeout).ok().flatten()
    }

    /// Kills the child now (SIGKILL) and reaps it; its status if it had
    /// already exited.
    pub fn kill(&mut self) -> io::Result<ExitStatus> {
        if let Some(s) = self.try_status()? {
            return Ok(s);
        }
        self.child.kill()?;
        self.wait()
    }
}

/// Spawns this test executable again, running only the test `entry`
/// (exactly, one thread, output not captured) in child mode: the
/// environment holds `UAM_TEST_CHILD=mode`, `UAM_IPC_PREFIX=prefix` and
/// `env`, and no systemd notify socket or watchdog. Its stdout goes nowhere,
/// its stderr to the test's.
pub fn spawn_test_child(
    entry: &str,
    mode: &str,
    prefix: &str,
    env: &[(&str, &str)],
) -> io::Result<ChildGuard> {
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args(["--exact", entry, "--nocapture", "--test-threads=1"])
        .env("UAM_TEST_CHILD", mode)
        .env("UAM_IPC_PREFIX", prefix)
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    for (k, v) in env {
        cmd.env(k, v);
    }
    ChildGuard::spawn(&mut cmd)
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if self.status.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sleeper() -> ChildGuard {
        ChildGuard::spawn(Command::new("sleep").arg("30")).unwrap()
    }

    #[test]
    fn dropping_the_guard_kills_the_child() {
        let pid = sleeper().id();
        // Reaped by the drop: the pid no longer names a process of ours.
        let alive = kill(Pid::from_raw(pid as i32), None).is_ok()
            && std::fs::read_to_string(format!("/proc/{pid}/stat"))
                .is_ok_and(|s| !s.contains(") Z "));
        assert!(!alive, "pid {pid} still runs");
    }

    #[test]
    fn terminate_returns_the_status_of_a_child_ended_by_sigterm() {
        use std::os::unix::process::ExitStatusExt;
        let mut c = sleeper();
        assert!(c.alive());
        let s = c.terminate(Duration::from_secs(5)).expect("exited");
        assert_eq!(s.signal(), Some(Signal::SIGTERM as i32));
        assert!(!c.alive());
        assert_eq!(c.kill().unwrap(), s, "kill after exit reports the exit");
    }

    #[test]
    fn wait_output_collects_the_piped_output_of_a_finished_child() {
        let mut c = ChildGuard::spawn(
            Command::new("sh")
                .args(["-c", "echo out; echo err >&2; exit 3"])
                .stdout(Stdio::piped())
                .stderr(Stdio::piped()),
        )
        .unwrap();
        let o = c
            .wait_output(Duration::from_secs(5))
            .unwrap()
            .expect("exited");
        assert_eq!(o.status.code(), Some(3));
        assert_eq!(o.stdout, b"out\n");
        assert_eq!(o.stderr, b"err\n");
    }

    #[test]
    fn wait_timeout_gives_none_while_the_child_runs() {
        let mut c = sleeper();
        assert_eq!(c.wait_timeout(Duration::from_millis(20)).unwrap(), None);
    }
}
