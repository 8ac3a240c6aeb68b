//! Dynamixel Protocol 2.0 packets: typed instructions and status packets,
//! encoding with byte stuffing and CRC, and parsing of one complete frame.
//!
//! Wire layout: `FF FF FD 00 | id | len_l len_h | instruction | params… | crc_l crc_h`,
//! where `len` counts the instruction, the (stuffed) parameters and the CRC.
//! Inside the instruction and parameter bytes every `FF FF FD` is followed
//! by an extra `FD` on the wire.

use super::crc::crc16;
use crate::error::{Error, Result};

/// The packet header including the reserved byte.
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];
/// The broadcast id: every servo executes, none answers (except ping/sync read).
pub const BROADCAST_ID: u8 = 0xFE;
/// Largest accepted length field (instruction + stuffed params + CRC).
pub const MAX_LENGTH_FIELD: usize = 1024;

/// Instruction codes.
pub mod code {
    /// Ping.
    pub const PING: u8 = 0x01;
    /// Read.
    pub const READ: u8 = 0x02;
    /// Write.
    pub const WRITE: u8 = 0x03;
    /// Status packet (a reply).
    pub const STATUS: u8 = 0x55;
    /// Sync Read.
    pub const SYNC_READ: u8 = 0x82;
    /// Sync Write.
    pub const SYNC_WRITE: u8 = 0x83;
}

/// Bits of a status packet's error byte.
pub mod status_error {
    /// Hardware alert flag: the servo has a hardware error (see address 70).
    pub const ALERT: u8 = 0x80;
    /// Mask of the instruction error number (1 result fail … 7 access error).
    pub const CODE_MASK: u8 = 0x7F;
}

/// One servo's data in a Sync Write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SyncWriteEntry {
    /// Servo id.
    pub id: u8,
    /// Exactly `length` bytes to write at `address`.
    pub data: Vec<u8>,
}

/// An instruction (host → servo).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Instruction {
    /// Ping: the servo answers with model number and firmware version.
    Ping,
    /// Read `length` bytes at `address`.
    Read {
        /// Control table address.
        address: u16,
        /// Number of bytes.
        length: u16,
    },
    /// Write `data` at `address`.
    Write {
        /// Control table address.
        address: u16,
        /// Bytes to write.
        data: Vec<u8>,
    },
    /// Sync Read: each listed servo answers with `length` bytes at `address`, in order.
    SyncRead {
        /// Control table address.
        address: u16,
        /// Number of bytes per servo.
        length: u16,
        /// Servos to answer.
        ids: Vec<u8>,
    },
    /// Sync Write: each listed servo writes its `length` bytes at `address`.
    SyncWrite {
        /// Control table address.
        address: u16,
        /// Number of bytes per servo.
        length: u16,
        /// Per-servo data, each exactly `length` bytes.
        entries: Vec<SyncWriteEntry>,
    },
    /// Any other instruction code (reboot, bulk read, …) with its raw parameters.
    Other {
        /// Instruction code (not one of the codes above, not 0x55).
        code: u8,
        /// Raw (unstuffed) parameters.
        params: Vec<u8>,
    },
}

/// A status packet (servo → host).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Status {
    /// Id of the answering servo.
    pub id: u8,
    /// Error byte (see [`status_error`]); 0 when all is well.
    pub error: u8,
    /// Returned data.
    pub params: Vec<u8>,
}

impl Status {
    /// True when the error byte reports an instruction error (alert bit ignored).
    pub fn has_instruction_error(&self) -> bool {
        self.error & status_error::CODE_MASK != 0
    }
}

/// Any Protocol 2.0 packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Packet {
    /// An instruction to servo `id` (or [`BROADCAST_ID`]).
    Instruction {
        /// Target id.
        id: u8,
        /// The instruction.
        instruction: Instruction,
    },
    /// A servo's reply.
    Status(Status),
}

impl Packet {
    /// Encodes the packet into a fresh byte vector.
    pub fn encode(&self) -> Result<Vec<u8>> {
        let mut out = Vec::with_capacity(16);
        self.encode_into(&mut out)?;
        Ok(out)
    }

    /// Appends the encoded packet to `out`.
    ///
    /// Fails when a Sync Write entry's data length differs from `length`,
    /// when an `Other` instruction uses a reserved code, or when the packet
    /// exceeds [`MAX_LENGTH_FIELD`].
    pub fn encode_into(&self, out: &mut Vec<u8>) -> Result<()> {
        let (id, inst, params) = self.raw_parts()?;
        encode_raw(id, inst, &params, out)
    }

    fn raw_parts(&self) -> Result<(u8, u8, Vec<u8>)> {
        Ok(match self {
            Packet::Status(s) => {
                let mut p = Vec::with_capacity(1 + s.params.len());
                p.push(s.error);
                p.extend_from_slice(&s.params);
                (s.id, code::STATUS, p)
            }
            Packet::Instruction { id, instruction } => {
                let (c, p) = instruction_params(instruction)?;
                (*id, c, p)
            }
        })
    }
}

fn instruction_params(inst: &Instruction) -> Result<(u8, Vec<u8>)> {
    let mut p = Vec::new();
    let c = match inst {
        Instruction::Ping => code::PING,
        Instruction::Read { address, length } => {
            p.extend_from_slice(&address.to_le_bytes());
            p.extend_from_slice(&length.to_le_bytes());
            code::READ
        }
        Instruction::Write { address, data } => {
            p.extend_from_slice(&address.to_le_bytes());
            p.extend_from_slice(data);
            code::WRITE
        }
        Instruction::SyncRead {
            address,
            length,
            ids,
        } => {
            p.extend_from_slice(&address.to_le_bytes());
            p.extend_from_slice(&length.to_le_bytes());
            p.extend_from_slice(ids);
            code::SYNC_READ
        }
        Instruction::SyncWrite {
            address,
            length,
            entries,
        } => {
            p.extend_from_slice(&address.to_le_bytes());
            p.extend_from_slice(&length.to_le_bytes());
            for e in entries {
                if e.data.len() != usize::from(*length) {
                    return Err(Error::Encode("sync write entry length differs"));
                }
                p.push(e.id);
                p.extend_from_slice(&e.data);
            }
            code::SYNC_WRITE
        }
        Instruction::Other { code: c, params } => {
            if matches!(
                *c,
                code::PING
                    | code::READ
                    | code::WRITE
                    | code::STATUS
                    | code::SYNC_READ
                    | code::SYNC_WRITE
            ) {
                return Err(Error::Encode("reserved instruction code in Other"));
            }
            p.extend_from_slice(params);
            *c
        }
    };
    Ok((c, p))
}

/// Encodes a packet from its raw parts (stuffing and CRC applied here).
pub fn encode_raw(id: u8, instruction: u8, params: &[u8], out: &mut Vec<u8>) -> Result<()> {
    let start = out.len();
    out.extend_from_slice(&HEADER);
    out.push(id);
    out.extend_from_slice(&[0, 0]); // length, patched below
    let body_start = out.len();
    out.push(instruction);
    for &b in params {
        out.push(b);
        let n = out.len();
        if n - body_start >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] {
            out.push(0xFD);
        }
    }
    let len = out.len() - body_start + 2;
    if len > MAX_LENGTH_FIELD {
        out.truncate(start);
        return Err(Error::Encode("packet too long"));
    }
    let len16 = len as u16;
    out[start + 5..start + 7].copy_from_slice(&len16.to_le_bytes());
    let crc = crc16(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(())
}

/// Removes byte stuffing from the instruction/parameter bytes of a frame.
pub fn unstuff(body: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::with_capacity(body.len());
    unstuff_into(body, &mut out)?;
    Ok(out)
}

/// [`unstuff`] into `out` (cleared first), which keeps its capacity from
/// frame to frame.
pub fn unstuff_into(body: &[u8], out: &mut Vec<u8>) -> Result<()> {
    out.clear();
    let mut i = 0;
    while i < body.len() {
        let b = body[i];
        out.push(b);
        i += 1;
        let n = out.len();
        if b == 0xFD && n >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] {
            if body.get(i) != Some(&0xFD) {
                return Err(Error::Malformed("unstuffed FF FF FD in body"));
            }
            i += 1;
        }
    }
    Ok(())
}

/// Parses one complete, CRC-checked frame's id, instruction byte and
/// unstuffed parameters into a typed packet.
pub fn parse(id: u8, instruction: u8, params: Vec<u8>) -> Result<Packet> {
    let addr = |p: &[u8]| u16::from_le_bytes([p[0], p[1]]);
    let inst = match instruction {
        code::STATUS => {
            let Some((&error, rest)) = params.split_first() else {
                return Err(Error::Malformed("status without error byte"));
            };
            return Ok(Packet::Status(Status {
                id,
                error,
                params: rest.to_vec(),
            }));
        }
        code::PING => {
            if !params.is_empty() {
                return Err(Error::Malformed("ping with parameters"));
            }
            Instruction::Ping
        }
        code::READ => {
            if params.len() != 4 {
                return Err(Error::Malformed("read needs 4 parameter bytes"));
            }
            Instruction::Read {
                address: addr(&params),
                length: addr(&params[2..]),
            }
        }
        code::WRITE => {
            if params.len() < 2 {
                return Err(Error::Malformed("write without address"));
            }
            Instruction::Write {
                address: addr(&params),
                data: params[2..].to_vec(),
            }
        }
        code::SYNC_READ => {
            if params.len() < 4 {
                return Err(Error::Malformed("sync read without address/length"));
            }
            Instruction::SyncRead {
                address: addr(&params),
                length: addr(&params[2..]),
                ids: params[4..].to_vec(),
            }
        }
        code::SYNC_WRITE => {
            if params.len() < 4 {
                return Err(Error::Malformed("sync write without address/length"));
            }
            let length = addr(&params[2..]);
            let stride = usize::from(length) + 1;
            let rest = &params[4..];
            if !rest.len().is_multiple_of(stride) {
                return Err(Error::Malformed(
                    "sync write data not a multiple of length+1",
                ));
            }
            let entries = rest
                .chunks_exact(stride)
                .map(|c| SyncWriteEntry {
                    id: c[0],
                    data: c[1..].to_vec(),
                })
                .collect();
            Instruction::SyncWrite {
                address: addr(&params),
                length,
                entries,
            }
        }
        other => Instruction::Other {
            code: other,
            params,
        },
    };
    Ok(Packet::Instruction {
        id,
        instruction: inst,
    })
}
