//! SocketCAN (Linux kernel CAN sockets) through the `socketcan` crate.

use std::io::ErrorKind;
use std::time::{Duration, Instant};

use socketcan::{CanSocket, EmbeddedFrame, ExtendedId, Frame, Id, Socket, StandardId};

use super::can::{CanCounters, CanTransport};
use crate::can::CanFrame;
use crate::error::{Error, Result};

/// A raw CAN socket bound to one interface (`can0`, `vcan0`, …).
#[derive(Debug)]
pub struct SocketCanTransport {
    socket: CanSocket,
    counters: CanCounters,
}

impl SocketCanTransport {
    /// Opens and binds a socket on `iface`.
    pub fn open(iface: &str) -> Result<Self> {
        let socket = CanSocket::open(iface)?;
        Ok(Self {
            socket,
            counters: CanCounters::default(),
        })
    }
}

fn to_socketcan(f: &CanFrame) -> Result<socketcan::CanFrame> {
    let id: Id = if f.is_extended() {
        ExtendedId::new(f.id()).map(Id::Extended)
    } else {
        u16::try_from(f.id())
            .ok()
            .and_then(StandardId::new)
            .map(Id::Standard)
    }
    .ok_or(Error::Encode("CAN id out of range"))?;
    let frame = if f.is_remote() {
        socketcan::CanFrame::new_remote(id, f.len())
    } else {
        socketcan::CanFrame::new(id, f.data())
    };
    frame.ok_or(Error::Encode("CAN frame not representable"))
}

fn from_socketcan(f: &socketcan::CanFrame) -> Option<CanFrame> {
    if f.is_error_frame() {
        return None;
    }
    if f.is_remote_frame() {
        CanFrame::remote(f.raw_id(), f.is_extended(), f.dlc() as u8).ok()
    } else {
        CanFrame::new(f.raw_id(), f.is_extended(), false, f.data()).ok()
    }
}

impl CanTransport for SocketCanTransport {
    fn send(&mut self, frame: &CanFrame) -> Result<()> {
        self.socket.write_frame(&to_socketcan(frame)?)?;
        self.counters.sent += 1;
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.socket.read_frame_timeout(left) {
                Ok(f) => match from_socketcan(&f) {
                    Some(frame) => {
                        self.counters.received += 1;
                        return Ok(Some(frame));
                    }
                    // An error frame: count it and keep waiting.
                    None => self.counters.malformed += 1,
                },
                Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::WouldBlock => {
                    return Ok(None);
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
        }
    }

    fn discard_input(&mut self) -> Result<()> {
        while let Ok(Some(_)) = self.recv(Duration::ZERO) {}
        Ok(())
    }

    fn counters(&self) -> CanCounters {
        self.counters
    }
}
