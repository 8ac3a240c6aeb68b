//! The CAN transport trait shared by SocketCAN and SLCAN.

use std::time::Duration;

use crate::can::CanFrame;
use crate::error::Result;

/// Error counts a CAN transport keeps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CanCounters {
    /// Frames sent.
    pub sent: u64,
    /// Frames received.
    pub received: u64,
    /// Lines or frames that could not be decoded (SLCAN garbage, CAN error frames).
    pub malformed: u64,
    /// Commands the adapter rejected (SLCAN BEL).
    pub adapter_errors: u64,
}

/// Sends and receives classic CAN frames.
pub trait CanTransport: Send {
    /// Queues one frame for transmission.
    fn send(&mut self, frame: &CanFrame) -> Result<()>;
    /// The next received frame, or `None` when `timeout` passes first.
    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>>;
    /// Drops frames received but not yet read.
    fn discard_input(&mut self) -> Result<()>;
    /// Counters since the transport was opened.
    fn counters(&self) -> CanCounters;
}

impl<T: CanTransport + ?Sized> CanTransport for Box<T> {
    fn send(&mut self, frame: &CanFrame) -> Result<()> {
        (**self).send(frame)
    }
    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>> {
        (**self).recv(timeout)
    }
    fn discard_input(&mut self) -> Result<()> {
        (**self).discard_input()
    }
    fn counters(&self) -> CanCounters {
        (**self).counters()
    }
}
