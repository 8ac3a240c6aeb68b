//! SLCAN over a serial port: a USB-CAN adapter speaking the Lawicel protocol.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use super::can::{CanCounters, CanTransport};
use super::serial::{SerialConfig, SerialLink};
use crate::can::CanFrame;
use crate::error::{Error, Result};
use crate::slcan::{Bitrate, Decoder, Message};

/// How long the adapter gets to acknowledge a setup command.
const SETUP_TIMEOUT: Duration = Duration::from_millis(200);

/// A CAN transport over an SLCAN adapter.
#[derive(Debug)]
pub struct SlcanTransport {
    link: SerialLink,
    decoder: Decoder,
    frames: VecDeque<CanFrame>,
    counters: CanCounters,
    scratch: Vec<u8>,
}

impl SlcanTransport {
    /// Opens the serial port, then closes the channel, sets the bitrate and opens it.
    pub fn open(serial: &SerialConfig, bitrate: Bitrate) -> Result<Self> {
        Self::new(SerialLink::open(serial)?, bitrate)
    }

    /// Sets up an adapter on an open link: `C\r` (reply ignored: it fails
    /// when already closed), `Sn\r` and `O\r`, each of which must be acknowledged.
    pub fn new(link: SerialLink, bitrate: Bitrate) -> Result<Self> {
        let mut t = Self {
            link,
            decoder: Decoder::new(),
            frames: VecDeque::new(),
            counters: CanCounters::default(),
            scratch: Vec::with_capacity(32),
        };
        t.link.discard_input()?;
        t.command(Message::Close)?;
        // Rejected when already closed: expected, not counted.
        let _ = t.await_ack();
        t.counters.adapter_errors = 0;
        t.command(Message::Bitrate(bitrate))?;
        t.await_ack()?;
        t.command(Message::Open)?;
        t.await_ack()?;
        Ok(t)
    }

    /// Closes the CAN channel (`C\r`).
    pub fn close(&mut self) -> Result<()> {
        self.command(Message::Close)?;
        self.await_ack()
    }

    fn command(&mut self, m: Message) -> Result<()> {
        self.scratch.clear();
        m.encode_into(&mut self.scratch);
        self.link.write_all(&self.scratch)
    }

    fn await_ack(&mut self) -> Result<()> {
        let deadline = Instant::now() + SETUP_TIMEOUT;
        loop {
            while let Some(m) = self.decoder.next_message() {
                match m {
                    Ok(Message::Ack) => return Ok(()),
                    Ok(Message::Error) => {
                        self.counters.adapter_errors += 1;
                        return Err(Error::AdapterRejected);
                    }
                    Ok(Message::Frame(f)) => self.frames.push_back(f),
                    Ok(_) => {}
                    Err(_) => self.counters.malformed += 1,
                }
            }
            if !self.fill(deadline)? {
                return Err(Error::Timeout(SETUP_TIMEOUT));
            }
        }
    }

    /// Reads once; false when the deadline passed.
    fn fill(&mut self, deadline: Instant) -> Result<bool> {
        let mut buf = [0u8; 256];
        let n = self.link.read_until(&mut buf, deadline)?;
        self.decoder.push(&buf[..n]);
        Ok(n > 0)
    }
}

impl CanTransport for SlcanTransport {
    fn send(&mut self, frame: &CanFrame) -> Result<()> {
        self.command(Message::Frame(*frame))?;
        self.counters.sent += 1;
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(f) = self.frames.pop_front() {
                self.counters.received += 1;
                return Ok(Some(f));
            }
            while let Some(m) = self.decoder.next_message() {
                match m {
                    Ok(Message::Frame(f)) => self.frames.push_back(f),
                    Ok(Message::Error) => self.counters.adapter_errors += 1,
                    Ok(_) => {}
                    Err(_) => self.counters.malformed += 1,
                }
            }
            if !self.frames.is_empty() {
                continue;
            }
            if !self.fill(deadline)? {
                return Ok(None);
            }
        }
    }

    fn discard_input(&mut self) -> Result<()> {
        // Count the errors in what has been decoded already.
        while let Some(m) = self.decoder.next_message() {
            match m {
                Ok(Message::Error) => self.counters.adapter_errors += 1,
                Err(_) => self.counters.malformed += 1,
                Ok(_) => {}
            }
        }
        self.frames.clear();
        // Late answers to an earlier request may already sit in the kernel
        // buffer; they must not pass for answers to the next one.
        self.link.discard_input()?;
        self.decoder.clear();
        Ok(())
    }

    fn counters(&self) -> CanCounters {
        self.counters
    }
}
