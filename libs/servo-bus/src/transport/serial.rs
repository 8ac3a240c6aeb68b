//! A serial port opened through the `serialport` crate (raw termios), with
//! deadline-based reads for request/reply buses.

use std::io::{ErrorKind, Read, Write};
use std::time::{Duration, Instant};

use std::os::fd::{AsRawFd, BorrowedFd};

use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::time::TimeSpec;
use serialport::{ClearBuffer, SerialPort, TTYPort};

use crate::error::{Error, Result};

/// How to open a serial port.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialConfig {
    /// Device path, e.g. `/dev/ttyUSB0` or a pseudo-terminal `/dev/pts/7`.
    pub path: String,
    /// Baud rate (default 1 000 000).
    pub baud: u32,
    /// Longest single blocking read or write (default 2 ms); reads are
    /// further bounded by each transaction's deadline.
    pub io_timeout: Duration,
    /// Open with exclusive access (TIOCEXCL + an exclusive flock; default
    /// true): a second opener gets [`Error::Busy`](crate::Error::Busy). The
    /// flock is released by the kernel when the holder dies, so it also
    /// refuses a second opener running as root (TIOCEXCL does not). A
    /// non-root process killed without closing a pty whose other side
    /// stays open leaves TIOCEXCL set on it; a clean exit clears it.
    pub exclusive: bool,
}

impl SerialConfig {
    /// 1 Mbaud, 2 ms I/O timeout, exclusive.
    pub fn new(path: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            baud: 1_000_000,
            io_timeout: Duration::from_millis(2),
            exclusive: true,
        }
    }
}

/// The serialport crate reports both a TIOCEXCL refusal (EBUSY) and a
/// held flock as `NoDevice`; on an existing path that means another
/// process holds the port.
fn busy_or(e: serialport::Error, cfg: &SerialConfig) -> Error {
    if cfg.exclusive
        && e.kind() == serialport::ErrorKind::NoDevice
        && std::path::Path::new(&cfg.path).exists()
    {
        Error::Busy(cfg.path.clone())
    } else {
        Error::Serial(e)
    }
}

/// An open serial port.
pub struct SerialLink {
    port: TTYPort,
    io_timeout: Duration,
}

impl std::fmt::Debug for SerialLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialLink")
            .field("port", &self.port.name())
            .finish()
    }
}

impl SerialLink {
    /// Opens the port: 8N1, no flow control, raw mode.
    pub fn open(cfg: &SerialConfig) -> Result<Self> {
        let port = serialport::new(cfg.path.as_str(), cfg.baud)
            .timeout(cfg.io_timeout)
            .exclusive(cfg.exclusive)
            .open_native()
            .map_err(|e| busy_or(e, cfg))?;
        Ok(Self::from_port(port, cfg.io_timeout))
    }

    /// Wraps an already open port.
    pub fn from_port(port: TTYPort, io_timeout: Duration) -> Self {
        Self { port, io_timeout }
    }

    /// Writes all bytes.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        self.port
            .set_timeout(self.io_timeout.max(Duration::from_millis(20)))?;
        self.port.write_all(bytes)?;
        Ok(())
    }

    /// Reads what is available, waiting at most until `deadline`.
    /// Returns 0 when the deadline passed with nothing received. The wait
    /// is a `ppoll` on the port: a deadline that passes is not an error
    /// value (which would allocate), so a steady bus cycle allocates
    /// nothing even when a servo is late.
    pub fn read_until(&mut self, buf: &mut [u8], deadline: Instant) -> Result<usize> {
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(0);
            }
            let wait = TimeSpec::from_duration(deadline - now);
            // SAFETY: the fd is the port's, open for as long as `self`.
            let fd = unsafe { BorrowedFd::borrow_raw(self.port.as_raw_fd()) };
            let mut fds = [PollFd::new(fd, PollFlags::POLLIN)];
            match ppoll(&mut fds, Some(wait), None) {
                Ok(0) => continue,
                Ok(_) => {}
                Err(nix::errno::Errno::EINTR) => continue,
                Err(e) => return Err(std::io::Error::from(e).into()),
            }
            match self.port.read(buf) {
                Ok(n) => return Ok(n),
                Err(e) if e.kind() == ErrorKind::TimedOut => continue,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(e.into()),
            }
        }
    }

    /// Discards bytes received but not yet read.
    pub fn discard_input(&mut self) -> Result<()> {
        self.port.clear(ClearBuffer::Input)?;
        Ok(())
    }
}
