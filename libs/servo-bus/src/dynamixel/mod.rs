//! Dynamixel Protocol 2.0: CRC, packets, stream decoder and the X-series
//! control table.

pub mod crc;
pub mod decoder;
pub mod packet;
pub mod table;

pub use decoder::Decoder;
pub use packet::{BROADCAST_ID, Instruction, Packet, Status, SyncWriteEntry};

#[cfg(test)]
mod vectors;
