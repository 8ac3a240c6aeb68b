//! SLCAN (Lawicel serial-line CAN) messages and a stream decoder.
//!
//! Host → adapter: `O\r` open, `C\r` close, `S0\r`..`S8\r` bitrate,
//! `tIIIL<data>\r` standard and `TIIIIIIIIL<data>\r` extended data frames,
//! `rIIIL\r` / `RIIIIIIIIL\r` remote frames. Adapter → host: `\r` ack,
//! `\x07` (BEL) error, `z\r` / `Z\r` transmit acks, and received frames in
//! the same `t`/`T`/`r`/`R` form (optionally followed by a 4-digit timestamp,
//! which the decoder accepts and ignores). Hex digits are upper case on
//! encode and either case on decode.

use crate::can::CanFrame;
use crate::error::{Error, Result};

/// Carriage return, the SLCAN terminator and acknowledgement.
pub const CR: u8 = b'\r';
/// BEL, the SLCAN error reply.
pub const BEL: u8 = 0x07;
/// Longest line accepted: `T` + 8 id + 1 len + 16 data + 4 timestamp.
pub const MAX_LINE: usize = 30;

/// The standard bitrate codes `S0`..`S8`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bitrate {
    /// S0: 10 kbit/s.
    K10,
    /// S1: 20 kbit/s.
    K20,
    /// S2: 50 kbit/s.
    K50,
    /// S3: 100 kbit/s.
    K100,
    /// S4: 125 kbit/s.
    K125,
    /// S5: 250 kbit/s.
    K250,
    /// S6: 500 kbit/s.
    K500,
    /// S7: 800 kbit/s.
    K800,
    /// S8: 1 Mbit/s.
    M1,
}

const BITRATES: [(Bitrate, u32); 9] = [
    (Bitrate::K10, 10_000),
    (Bitrate::K20, 20_000),
    (Bitrate::K50, 50_000),
    (Bitrate::K100, 100_000),
    (Bitrate::K125, 125_000),
    (Bitrate::K250, 250_000),
    (Bitrate::K500, 500_000),
    (Bitrate::K800, 800_000),
    (Bitrate::M1, 1_000_000),
];

impl Bitrate {
    /// The digit after `S`.
    pub fn code(self) -> u8 {
        BITRATES.iter().position(|(b, _)| *b == self).unwrap_or(8) as u8
    }

    /// From the digit after `S` (0..=8).
    pub fn from_code(code: u8) -> Option<Self> {
        BITRATES.get(usize::from(code)).map(|(b, _)| *b)
    }

    /// Bits per second.
    pub fn bps(self) -> u32 {
        BITRATES[usize::from(self.code())].1
    }

    /// The code for an exact bitrate in bit/s.
    pub fn from_bps(bps: u32) -> Option<Self> {
        BITRATES.iter().find(|(_, r)| *r == bps).map(|(b, _)| *b)
    }
}

/// One SLCAN message, in either direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    /// `O\r`: open the channel.
    Open,
    /// `C\r`: close the channel.
    Close,
    /// `Sn\r`: set the bitrate (channel closed).
    Bitrate(Bitrate),
    /// A CAN frame (`t`, `T`, `r`, `R`).
    Frame(CanFrame),
    /// `\r`: command accepted.
    Ack,
    /// `z\r` (standard) or `Z\r` (extended): frame queued for transmission.
    TxAck {
        /// True for `Z`.
        extended: bool,
    },
    /// BEL: command rejected.
    Error,
}

const HEX: &[u8; 16] = b"0123456789ABCDEF";

fn push_hex(out: &mut Vec<u8>, value: u32, digits: u32) {
    for k in (0..digits).rev() {
        out.push(HEX[((value >> (4 * k)) & 0xF) as usize]);
    }
}

impl Message {
    /// Appends the wire form to `out`.
    pub fn encode_into(&self, out: &mut Vec<u8>) {
        match self {
            Message::Open => out.extend_from_slice(b"O\r"),
            Message::Close => out.extend_from_slice(b"C\r"),
            Message::Bitrate(b) => {
                out.push(b'S');
                out.push(b'0' + b.code());
                out.push(CR);
            }
            Message::Ack => out.push(CR),
            Message::Error => out.push(BEL),
            Message::TxAck { extended } => {
                out.push(if *extended { b'Z' } else { b'z' });
                out.push(CR);
            }
            Message::Frame(f) => {
                let (tag, digits) = match (f.is_extended(), f.is_remote()) {
                    (false, false) => (b't', 3),
                    (true, false) => (b'T', 8),
                    (false, true) => (b'r', 3),
                    (true, true) => (b'R', 8),
                };
                out.push(tag);
                push_hex(out, f.id(), digits);
                out.push(b'0' + f.len() as u8);
                for &b in f.data() {
                    push_hex(out, u32::from(b), 2);
                }
                out.push(CR);
            }
        }
    }

    /// The wire form.
    pub fn encode(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(MAX_LINE);
        self.encode_into(&mut v);
        v
    }
}

fn hex_val(c: u8) -> Option<u32> {
    (c as char).to_digit(16)
}

fn parse_hex(s: &[u8]) -> Option<u32> {
    s.iter()
        .try_fold(0u32, |acc, &c| Some((acc << 4) | hex_val(c)?))
}

/// Parses one line (without its terminating CR).
pub fn parse_line(line: &[u8]) -> Result<Message> {
    let Some((&tag, rest)) = line.split_first() else {
        return Ok(Message::Ack);
    };
    match (tag, rest) {
        (b'O', []) => Ok(Message::Open),
        (b'C', []) => Ok(Message::Close),
        (b'z', []) => Ok(Message::TxAck { extended: false }),
        (b'Z', []) => Ok(Message::TxAck { extended: true }),
        (b'S', [d]) => d
            .checked_sub(b'0')
            .and_then(Bitrate::from_code)
            .map(Message::Bitrate)
            .ok_or(Error::Malformed("SLCAN bitrate code out of range")),
        (b't' | b'T' | b'r' | b'R', _) => parse_frame(tag, rest).map(Message::Frame),
        _ => Err(Error::Malformed("unknown SLCAN command")),
    }
}

fn parse_frame(tag: u8, rest: &[u8]) -> Result<CanFrame> {
    let extended = tag == b'T' || tag == b'R';
    let remote = tag == b'r' || tag == b'R';
    let digits = if extended { 8 } else { 3 };
    if rest.len() < digits + 1 {
        return Err(Error::Malformed("SLCAN frame too short"));
    }
    let id = parse_hex(&rest[..digits]).ok_or(Error::Malformed("SLCAN id not hex"))?;
    let len = usize::from(rest[digits].wrapping_sub(b'0'));
    if len > 8 {
        return Err(Error::Malformed("SLCAN length not 0..8"));
    }
    let body = &rest[digits + 1..];
    let data_chars = if remote { 0 } else { 2 * len };
    // Accept an optional 4-digit timestamp after the data.
    if body.len() != data_chars && body.len() != data_chars + 4 {
        return Err(Error::Malformed("SLCAN data length mismatch"));
    }
    if !body.iter().all(u8::is_ascii_hexdigit) {
        return Err(Error::Malformed("SLCAN data not hex"));
    }
    let mut data = [0u8; 8];
    for (i, byte) in data
        .iter_mut()
        .enumerate()
        .take(if remote { 0 } else { len })
    {
        // Both digits are hex: checked above.
        *byte = parse_hex(&body[2 * i..2 * i + 2]).unwrap_or(0) as u8;
    }
    if remote {
        CanFrame::remote(id, extended, len as u8)
    } else {
        CanFrame::new(id, extended, false, &data[..len])
    }
    .map_err(|_| Error::Malformed("SLCAN id out of range"))
}

/// Stream decoder: feed bytes, take messages. A line longer than
/// [`MAX_LINE`] or an unknown command yields an error and is skipped up to
/// its terminator; decoding continues with the next line.
#[derive(Debug, Default)]
pub struct Decoder {
    line: Vec<u8>,
    overflow: bool,
    pending: std::collections::VecDeque<Result<Message>>,
    malformed: u64,
}

impl Decoder {
    /// An empty decoder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        for &b in bytes {
            match b {
                CR => {
                    if self.overflow {
                        self.overflow = false;
                        self.fail(Error::Malformed("SLCAN line too long"));
                    } else {
                        let r = parse_line(&self.line);
                        if r.is_err() {
                            self.malformed += 1;
                        }
                        self.pending.push_back(r);
                    }
                    self.line.clear();
                }
                BEL => {
                    if !self.line.is_empty() || self.overflow {
                        self.overflow = false;
                        self.line.clear();
                        self.fail(Error::Malformed("SLCAN line cut by BEL"));
                    }
                    self.pending.push_back(Ok(Message::Error));
                }
                _ if self.overflow => {}
                _ if self.line.len() >= MAX_LINE => {
                    self.overflow = true;
                    self.line.clear();
                }
                _ => self.line.push(b),
            }
        }
    }

    fn fail(&mut self, e: Error) {
        self.malformed += 1;
        self.pending.push_back(Err(e));
    }

    /// The next decoded message or error, `None` when more bytes are needed.
    pub fn next_message(&mut self) -> Option<Result<Message>> {
        self.pending.pop_front()
    }

    /// Drops buffered bytes and undelivered messages.
    pub fn clear(&mut self) {
        self.line.clear();
        self.overflow = false;
        self.pending.clear();
    }

    /// Malformed lines seen so far.
    pub fn malformed(&self) -> u64 {
        self.malformed
    }
}

#[cfg(test)]
mod tests;
