//! How long the bus's two transactions keep the wire busy, from the baud
//! rate (or CAN bitrate) and the sizes of the packets this crate sends and
//! the servos answer, and how many goal writes per second that leaves room
//! for.
//!
//! - **Dynamixel Protocol 2.0** (8N1: 10 bits per byte at `baud`): a goal
//!   write is one Sync Write of 4 bytes per servo, `14 + 5·n` bytes, with
//!   no answer; a state read is one Sync Read (`14 + n` bytes) and one
//!   status packet of 8 bytes of data per servo (19 bytes each). The sizes
//!   are those of [`Packet::encode`] itself. The servos' return delay
//!   (control-table address 9) is not counted: set it to 0 on the servos,
//!   as the driver assumes.
//! - **AK motors in MIT mode over CAN**: a goal write is one command frame
//!   of 8 data bytes per motor, and each motor answers with a 6-byte reply;
//!   a standard frame of `d` data bytes takes at most `47 + 8·d` bits plus
//!   one stuff bit per 4 bits of its first `34 + 8·d` (135 bits for 8
//!   bytes, 115 for 6). A state read is the replies of the last write, or
//!   a write of the held goals when there was none.
//! - **Through an SLCAN adapter** the same frames also cross the serial
//!   line as text (`t` lines of 22 and 18 bytes, and the `z` acks), and
//!   the two times add up.
//!
//! [`BusTiming::min_write_spacing`] keeps goal writes and the periodic
//! state reads together within [`BUS_SHARE`] of the bus's time, so that
//! retries, servo checks and timing jitter still fit.

use std::time::Duration;

use crate::can::CanFrame;
use crate::dynamixel::{BROADCAST_ID, Instruction, Packet, Status, SyncWriteEntry, table};
use crate::slcan::Message;

/// The share of the bus's time that goal writes and state reads may take
/// together (the rest is kept for retries, checks and jitter).
pub const BUS_SHARE: f64 = 0.5;

/// The most goal writes per second the driver sends, whatever the bus
/// allows: the fastest reference stream (the planner at a 1 kHz mocap).
pub const MAX_WRITE_HZ: f64 = 1000.0;

/// Time on the wire of one goal write and one state read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusTiming {
    /// One write of every joint's goal.
    pub write: Duration,
    /// One read of every joint's state.
    pub read: Duration,
}

/// Bits of a standard CAN data frame of `data` bytes, worst-case stuffing.
pub fn can_frame_bits(data: usize) -> u32 {
    let d = data.min(8) as u32;
    let stuffed = 34 + 8 * d;
    47 + 8 * d + (stuffed - 1) / 4
}

fn serial_time(bytes: usize, baud: u32) -> Duration {
    Duration::from_secs_f64(bytes as f64 * 10.0 / f64::from(baud.max(1)))
}

fn can_time(bits: u32, bitrate: u32) -> Duration {
    Duration::from_secs_f64(f64::from(bits) / f64::from(bitrate.max(1)))
}

fn encoded_len(p: &Packet) -> usize {
    p.encode().map(|b| b.len()).unwrap_or(0)
}

impl BusTiming {
    /// A Dynamixel Protocol 2.0 bus of `joints` servos at `baud`.
    pub fn dynamixel(joints: usize, baud: u32) -> Self {
        let ids: Vec<u8> = (1..=joints.min(252) as u8).collect();
        let write = Packet::Instruction {
            id: BROADCAST_ID,
            instruction: Instruction::SyncWrite {
                address: table::GOAL_POSITION,
                length: 4,
                entries: ids
                    .iter()
                    .map(|&id| SyncWriteEntry {
                        id,
                        data: vec![0; 4],
                    })
                    .collect(),
            },
        };
        let request = Packet::Instruction {
            id: BROADCAST_ID,
            instruction: Instruction::SyncRead {
                address: table::STATE_ADDRESS,
                length: table::STATE_LENGTH,
                ids: ids.clone(),
            },
        };
        let status = Packet::Status(Status {
            id: 1,
            error: 0,
            params: vec![0; usize::from(table::STATE_LENGTH)],
        });
        let read_bytes = encoded_len(&request) + joints * encoded_len(&status);
        BusTiming {
            write: serial_time(encoded_len(&write), baud),
            read: serial_time(read_bytes, baud),
        }
    }

    /// The same bus with a gripper servo at `baud`: its goal adds one entry
    /// to the Sync Write (5 bytes), and each cycle reads it with one Read
    /// of 126..136 (a 14-byte request and a 21-byte status packet).
    pub fn with_gripper(self, baud: u32) -> Self {
        let entry = SyncWriteEntry {
            id: 1,
            data: vec![0; 4],
        };
        let one = |entries: Vec<SyncWriteEntry>| {
            encoded_len(&Packet::Instruction {
                id: BROADCAST_ID,
                instruction: Instruction::SyncWrite {
                    address: table::GOAL_POSITION,
                    length: 4,
                    entries,
                },
            })
        };
        let extra_write = one(vec![entry.clone(), entry.clone()]) - one(vec![entry]);
        let request = Packet::Instruction {
            id: 1,
            instruction: Instruction::Read {
                address: table::GRIPPER_STATE_ADDRESS,
                length: table::GRIPPER_STATE_LENGTH,
            },
        };
        let status = Packet::Status(Status {
            id: 1,
            error: 0,
            params: vec![0; usize::from(table::GRIPPER_STATE_LENGTH)],
        });
        let read = encoded_len(&request) + encoded_len(&status);
        BusTiming {
            write: self.write + serial_time(extra_write, baud),
            read: self.read + serial_time(read, baud),
        }
    }

    /// AK motors on a CAN bus at `bitrate` (SocketCAN).
    pub fn ak_can(joints: usize, bitrate: u32) -> Self {
        let bits = joints as u32 * (can_frame_bits(8) + can_frame_bits(6));
        let t = can_time(bits, bitrate);
        BusTiming { write: t, read: t }
    }

    /// AK motors behind an SLCAN adapter whose serial line runs at `baud`,
    /// on a CAN bus at `bitrate`.
    pub fn ak_slcan(joints: usize, baud: u32, bitrate: u32) -> Self {
        let line = |data: usize| -> usize {
            CanFrame::standard(1, &[0; 8][..data])
                .map(|f| Message::Frame(f).encode().len())
                .unwrap_or(0)
        };
        let ack = Message::TxAck { extended: false }.encode().len();
        let serial = serial_time(joints * (line(8) + ack + line(6)), baud);
        let can = Self::ak_can(joints, bitrate).write;
        BusTiming {
            write: serial + can,
            read: serial + can,
        }
    }

    /// The shortest time between two goal writes when the states are read
    /// at `read_hz`: writes and reads together keep within [`BUS_SHARE`] of
    /// the bus, and writes go out at most at [`MAX_WRITE_HZ`]. `None` when
    /// the reads alone take that share: the bus is too slow for `read_hz`.
    pub fn min_write_spacing(&self, read_hz: f64) -> Option<Duration> {
        let left = BUS_SHARE - read_hz * self.read.as_secs_f64();
        let write = self.write.as_secs_f64();
        if !(left > 0.0 && left.is_finite()) {
            return None;
        }
        let hz = (left / write.max(1e-9)).min(MAX_WRITE_HZ);
        Some(Duration::from_secs_f64(1.0 / hz))
    }

    /// The share of the bus's time taken by writes at `write_hz` and reads
    /// at `read_hz`.
    pub fn load(&self, write_hz: f64, read_hz: f64) -> f64 {
        write_hz * self.write.as_secs_f64() + read_hz * self.read.as_secs_f64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn us(d: Duration) -> f64 {
        d.as_secs_f64() * 1e6
    }

    #[test]
    fn dynamixel_packet_sizes_are_those_of_the_protocol() {
        // 1 Mbaud, 10 bits a byte: 1 byte = 10 µs.
        let t = BusTiming::dynamixel(4, 1_000_000);
        // Sync Write: 14 + 5·4 bytes.
        assert!((us(t.write) - 340.0).abs() < 1e-6, "{:?}", t.write);
        // Sync Read 14 + 4 bytes, four 19-byte status packets.
        assert!((us(t.read) - 940.0).abs() < 1e-6, "{:?}", t.read);
        // Slower line, longer times, in proportion.
        let slow = BusTiming::dynamixel(4, 57_600);
        assert!((slow.write.as_secs_f64() / t.write.as_secs_f64() - 1e6 / 57_600.0).abs() < 1e-6);
    }

    #[test]
    fn can_frames_count_their_worst_case_stuff_bits() {
        assert_eq!(can_frame_bits(8), 135);
        assert_eq!(can_frame_bits(6), 115);
        assert_eq!(can_frame_bits(0), 55);
        let t = BusTiming::ak_can(4, 1_000_000);
        assert!((us(t.write) - 1000.0).abs() < 1e-6, "{:?}", t.write);
        // SLCAN adds the serial text: 4 · (22 + 2 + 18) bytes at 1 Mbaud.
        let s = BusTiming::ak_slcan(4, 1_000_000, 1_000_000);
        assert!(
            (us(s.write) - 1000.0 - 1680.0).abs() < 1e-6,
            "{:?}",
            s.write
        );
    }

    #[test]
    fn write_spacing_leaves_room_for_the_reads() {
        let t = BusTiming::dynamixel(4, 500_000);
        // Reads at 100 Hz take 18.8 %; writes may take the rest of half the bus.
        let s = t.min_write_spacing(100.0).unwrap();
        let hz = 1.0 / s.as_secs_f64();
        // (to the nanosecond of the spacing)
        assert!((hz - (0.5 - 0.188) / 680e-6).abs() < 1e-3, "{hz}");
        assert!((t.load(hz, 100.0) - BUS_SHARE).abs() < 1e-6);
        // A fast bus is capped at MAX_WRITE_HZ: 4 servos at 1 Mbaud would allow 1194 Hz.
        let fast = BusTiming::dynamixel(4, 1_000_000);
        assert_eq!(
            fast.min_write_spacing(100.0),
            Some(Duration::from_millis(1))
        );
        // A bus too slow for its reads has no spacing at all.
        let slow = BusTiming::dynamixel(4, 9_600);
        assert_eq!(slow.min_write_spacing(100.0), None);
    }
}
