//! A pseudo-terminal pair in raw mode: a serial device for tests.

use std::fs::File;
use std::io;
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};

use nix::sys::termios::{SetArg, cfmakeraw, tcgetattr, tcsetattr};

/// A pseudo-terminal: the test holds the master end as a file; the code
/// under test opens [`Pty::path`] (the slave) like any serial device.
#[derive(Debug)]
pub struct Pty {
    /// The master end: what is written here arrives at the slave.
    pub master: File,
    /// The slave end, held open so that the device survives its users
    /// closing and reopening it.
    pub slave: OwnedFd,
    /// The slave's device path (e.g. `/dev/pts/7`).
    pub path: PathBuf,
}

impl Pty {
    /// Opens a pair with the slave in raw mode (no echo, no line editing, no
    /// byte translation), as a serial line is.
    pub fn open() -> io::Result<Self> {
        let pair = nix::pty::openpty(None, None)?;
        let mut t = tcgetattr(pair.slave.as_fd())?;
        cfmakeraw(&mut t);
        tcsetattr(pair.slave.as_fd(), SetArg::TCSANOW, &t)?;
        let path = nix::unistd::ttyname(pair.slave.as_fd())?;
        Ok(Pty {
            master: File::from(pair.master),
            slave: pair.slave,
            path,
        })
    }

    /// Makes `link` a symbolic link to the slave, replacing what was there,
    /// as udev names a plugged adapter.
    pub fn link_as(&self, link: &Path) -> io::Result<()> {
        match std::fs::remove_file(link) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
        std::os::unix::fs::symlink(&self.path, link)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};

    #[test]
    fn bytes_written_to_the_master_arrive_unchanged_at_the_slave() {
        let mut pty = Pty::open().unwrap();
        let mut slave = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&pty.path)
            .unwrap();
        // Bytes a cooked terminal would translate or swallow.
        let bytes = b"\r\n\x03\x7f\xfd";
        pty.master.write_all(bytes).unwrap();
        let mut got = [0u8; 5];
        slave.read_exact(&mut got).unwrap();
        assert_eq!(&got, bytes);
    }

    #[test]
    fn link_as_points_a_path_at_the_slave() {
        let pty = Pty::open().unwrap();
        let dir = std::env::temp_dir().join(crate::unique_prefix("pty-link"));
        std::fs::create_dir_all(&dir).unwrap();
        let link = dir.join("ttyTEST");
        pty.link_as(&link).unwrap();
        pty.link_as(&link).unwrap();
        assert_eq!(std::fs::read_link(&link).unwrap(), pty.path);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
