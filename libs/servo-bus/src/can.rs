//! A classic CAN 2.0 frame, independent of the transport that carries it.

use crate::error::{Error, Result};

/// Largest standard (11-bit) identifier.
pub const MAX_STANDARD_ID: u32 = 0x7FF;
/// Largest extended (29-bit) identifier.
pub const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;

/// A classic CAN frame with up to 8 data bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: u32,
    extended: bool,
    remote: bool,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// A standard-id (11-bit) data frame.
    pub fn standard(id: u16, data: &[u8]) -> Result<Self> {
        Self::new(u32::from(id), false, false, data)
    }

    /// An extended-id (29-bit) data frame.
    pub fn extended(id: u32, data: &[u8]) -> Result<Self> {
        Self::new(id, true, false, data)
    }

    /// A remote (RTR) frame asking for `len` bytes.
    pub fn remote(id: u32, extended: bool, len: u8) -> Result<Self> {
        if len > 8 {
            return Err(Error::Encode("CAN frame longer than 8 bytes"));
        }
        let mut f = Self::new(id, extended, true, &[])?;
        f.len = len;
        Ok(f)
    }

    /// Any frame; checks the id range and data length.
    pub fn new(id: u32, extended: bool, remote: bool, data: &[u8]) -> Result<Self> {
        let max = if extended {
            MAX_EXTENDED_ID
        } else {
            MAX_STANDARD_ID
        };
        if id > max {
            return Err(Error::Encode("CAN id out of range"));
        }
        if data.len() > 8 {
            return Err(Error::Encode("CAN frame longer than 8 bytes"));
        }
        let mut buf = [0u8; 8];
        buf[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            extended,
            remote,
            len: data.len() as u8,
            data: buf,
        })
    }

    /// The identifier (11 or 29 bits).
    pub fn id(&self) -> u32 {
        self.id
    }

    /// True for a 29-bit identifier.
    pub fn is_extended(&self) -> bool {
        self.extended
    }

    /// True for a remote (RTR) frame.
    pub fn is_remote(&self) -> bool {
        self.remote
    }

    /// Data length code (0..=8).
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// True when the frame carries no data bytes.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The data bytes (empty for a remote frame).
    pub fn data(&self) -> &[u8] {
        if self.remote {
            &[]
        } else {
            &self.data[..usize::from(self.len)]
        }
    }
}
