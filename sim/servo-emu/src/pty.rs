//! A pseudo-terminal pair in raw mode, the clock of the servo models, and
//! the background thread an emulator runs on.

use std::os::fd::{AsFd, OwnedFd};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Instant;

use nix::fcntl::{FcntlArg, FdFlag, OFlag, fcntl};
use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::termios::{SetArg, cfmakeraw, tcgetattr, tcsetattr};

use crate::error::{Error, Result};

/// A pseudo-terminal: the emulator owns the master; clients open
/// [`Pty::path`] (the slave) like any serial device.
#[derive(Debug)]
pub struct Pty {
    master: OwnedFd,
    // Held open so that the pty survives clients closing and reopening it.
    _slave: OwnedFd,
    path: String,
}

impl Pty {
    /// Opens a pair, puts the slave in raw mode (cfmakeraw) and the master
    /// in non-blocking mode.
    pub fn open() -> Result<Self> {
        let pair = nix::pty::openpty(None, None)?;
        // Not inherited by child processes (a driver under test): a child
        // holding the master would keep the "device" alive after the
        // emulator is gone.
        for fd in [&pair.master, &pair.slave] {
            fcntl(fd.as_fd(), FcntlArg::F_SETFD(FdFlag::FD_CLOEXEC))?;
        }
        let mut t = tcgetattr(pair.slave.as_fd())?;
        cfmakeraw(&mut t);
        tcsetattr(pair.slave.as_fd(), SetArg::TCSANOW, &t)?;
        let flags = OFlag::from_bits_truncate(fcntl(pair.master.as_fd(), FcntlArg::F_GETFL)?);
        fcntl(
            pair.master.as_fd(),
            FcntlArg::F_SETFL(flags | OFlag::O_NONBLOCK),
        )?;
        let path = nix::unistd::ttyname(pair.slave.as_fd())?
            .to_str()
            .ok_or(Error::Config("pty path is not UTF-8".into()))?
            .to_owned();
        Ok(Self {
            master: pair.master,
            _slave: pair.slave,
            path,
        })
    }

    /// The slave device path (e.g. `/dev/pts/7`).
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Waits up to `timeout_ms` for input and reads it; 0 on timeout.
    pub fn read(&self, buf: &mut [u8], timeout_ms: u16) -> Result<usize> {
        let mut fds = [PollFd::new(self.master.as_fd(), PollFlags::POLLIN)];
        if poll(&mut fds, PollTimeout::from(timeout_ms))? == 0 {
            return Ok(0);
        }
        match nix::unistd::read(self.master.as_fd(), buf) {
            Ok(n) => Ok(n),
            Err(nix::errno::Errno::EAGAIN | nix::errno::Errno::EINTR) => Ok(0),
            // No slave open at the moment (cannot happen while we hold one).
            Err(nix::errno::Errno::EIO) => Ok(0),
            Err(e) => Err(e.into()),
        }
    }

    /// Writes as much as the pty accepts; bytes that do not fit (nobody
    /// reading) are dropped, as on a wire.
    pub fn write(&self, mut bytes: &[u8]) -> Result<()> {
        while !bytes.is_empty() {
            match nix::unistd::write(self.master.as_fd(), bytes) {
                Ok(n) => bytes = &bytes[n..],
                Err(nix::errno::Errno::EINTR) => {}
                Err(nix::errno::Errno::EAGAIN | nix::errno::Errno::EIO) => return Ok(()),
                Err(e) => return Err(e.into()),
            }
        }
        Ok(())
    }
}

/// How an emulator's servos advance in time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Clock {
    /// The emulator thread advances the model by elapsed wall time × `speed`.
    Wall {
        /// Simulated seconds per wall second.
        speed: f64,
    },
    /// The model advances only when the owner calls `step(dt)`.
    External,
}

impl Default for Clock {
    fn default() -> Self {
        Clock::Wall { speed: 1.0 }
    }
}

/// Locks a mutex, recovering the data if a holder panicked.
pub(crate) fn lock<S>(m: &Mutex<S>) -> MutexGuard<'_, S> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Measures the simulated time to advance under a wall clock.
pub(crate) struct Ticker {
    clock: Clock,
    last: Instant,
}

impl Ticker {
    pub(crate) fn new(clock: Clock) -> Self {
        Self {
            clock,
            last: Instant::now(),
        }
    }

    /// Simulated seconds since the last call (wall time × speed), or
    /// `None` for an external clock (the owner steps the models).
    pub(crate) fn elapsed_s(&mut self) -> Option<f64> {
        let Clock::Wall { speed } = self.clock else {
            return None;
        };
        let now = Instant::now();
        let dt = (now - self.last).as_secs_f64() * speed;
        self.last = now;
        Some(dt)
    }
}

/// A running emulator thread serving one pty (or CAN interface).
#[derive(Debug)]
pub(crate) struct Runner<S> {
    pub(crate) path: String,
    pub(crate) shared: Arc<Mutex<S>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl<S: Send + 'static> Runner<S> {
    /// Runs `body` on a thread until it returns false or stop is requested;
    /// `body` should block for at most a few milliseconds per call.
    pub(crate) fn spawn_loop<F>(path: String, state: S, mut body: F) -> Result<Self>
    where
        F: FnMut(&Mutex<S>) -> bool + Send + 'static,
    {
        let shared = Arc::new(Mutex::new(state));
        let stop = Arc::new(AtomicBool::new(false));
        let (sh, st) = (shared.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("servo-emulator".into())
            .spawn(move || while !st.load(Ordering::Relaxed) && body(&sh) {})?;
        Ok(Self {
            path,
            shared,
            stop,
            thread: Some(thread),
        })
    }

    pub(crate) fn state(&self) -> MutexGuard<'_, S> {
        lock(&self.shared)
    }

    pub(crate) fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl<S> Drop for Runner<S> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
