//! Incremental Protocol 2.0 decoder: feed it bytes as they arrive, take
//! packets out. It hunts for the header, checks the length and CRC, and on a
//! bad frame skips one byte and searches again, so garbage and corrupted
//! frames cost only themselves.

use super::crc::crc16;
use super::packet::{HEADER, MAX_LENGTH_FIELD, Packet, parse, unstuff_into};
use crate::error::{Error, Result};

/// Stream decoder for Dynamixel Protocol 2.0 packets.
#[derive(Debug, Default, Clone)]
pub struct Decoder {
    buf: Vec<u8>,
    garbage: u64,
}

/// Bytes before the length field is complete: header (4), id, length (2).
const PREFIX: usize = 7;

impl Decoder {
    /// An empty decoder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// Drops everything buffered (for example at the start of a transaction).
    pub fn clear(&mut self) {
        self.garbage += self.buf.len() as u64;
        self.buf.clear();
    }

    /// Number of bytes skipped so far while searching for a header.
    pub fn garbage_bytes(&self) -> u64 {
        self.garbage
    }

    /// Bytes currently buffered.
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    /// The next complete packet, an error for a bad frame, or `None` when
    /// more bytes are needed. Call until it returns `None`.
    pub fn next_packet(&mut self) -> Option<Result<Packet>> {
        let mut body = Vec::new();
        let id = match self.next_frame(&mut body)? {
            Ok(id) => id,
            Err(e) => return Some(Err(e)),
        };
        let (&instruction, params) = body.split_first()?;
        Some(parse(id, instruction, params.to_vec()))
    }

    /// The next complete frame without building a packet: its id, with
    /// its unstuffed instruction byte and parameters in `body` (never
    /// empty; it keeps its capacity, so a steady stream allocates
    /// nothing); an error for a bad frame; `None` when more bytes are
    /// needed. Call until it returns `None`.
    pub fn next_frame(&mut self, body: &mut Vec<u8>) -> Option<Result<u8>> {
        loop {
            if !self.align_to_header() || self.buf.len() < PREFIX {
                return None;
            }
            let len = usize::from(u16::from_le_bytes([self.buf[5], self.buf[6]]));
            if !(3..=MAX_LENGTH_FIELD).contains(&len) {
                self.skip(1);
                return Some(Err(Error::Malformed("bad length field")));
            }
            let total = PREFIX + len;
            if self.buf.len() < total {
                return None;
            }
            let received = u16::from_le_bytes([self.buf[total - 2], self.buf[total - 1]]);
            let computed = crc16(&self.buf[..total - 2]);
            if received != computed {
                // Possibly a false header inside garbage: look again one byte on.
                self.skip(1);
                return Some(Err(Error::Crc { received, computed }));
            }
            let id = self.buf[4];
            let unstuffed = unstuff_into(&self.buf[PREFIX..total - 2], body);
            self.buf.drain(..total);
            if let Err(e) = unstuffed {
                return Some(Err(e));
            }
            if body.is_empty() {
                continue;
            }
            return Some(Ok(id));
        }
    }

    /// If the buffer holds an incomplete frame (which may be a false header
    /// claiming a long length), skips its first byte so that a later real
    /// header can be found. Returns true when a byte was skipped. Use after
    /// a read deadline expires, then call [`Decoder::next_packet`] again.
    pub fn skip_stalled(&mut self) -> bool {
        if self.buf.starts_with(&HEADER) {
            self.skip(1);
            true
        } else {
            false
        }
    }

    fn skip(&mut self, n: usize) {
        let n = n.min(self.buf.len());
        self.buf.drain(..n);
        self.garbage += n as u64;
    }

    /// Discards bytes before the first header (or before a trailing partial
    /// header). Returns true when the buffer now starts with a full header.
    fn align_to_header(&mut self) -> bool {
        if let Some(pos) = self.buf.windows(HEADER.len()).position(|w| w == HEADER) {
            self.skip(pos);
            return true;
        }
        // Keep a trailing prefix of the header, drop the rest.
        let keep = (1..HEADER.len())
            .rev()
            .find(|&k| self.buf.len() >= k && self.buf[self.buf.len() - k..] == HEADER[..k])
            .unwrap_or(0);
        let drop = self.buf.len() - keep;
        self.skip(drop);
        false
    }
}
