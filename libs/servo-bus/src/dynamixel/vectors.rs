//! Byte vectors from the ROBOTIS Protocol 2.0 e-manual.

use super::*;

fn enc(p: &Packet) -> Vec<u8> {
    p.encode().unwrap()
}

fn dec(bytes: &[u8]) -> Packet {
    let mut d = Decoder::new();
    d.push(bytes);
    let p = d.next_packet().unwrap().unwrap();
    assert!(d.next_packet().is_none());
    p
}

fn inst(id: u8, instruction: Instruction) -> Packet {
    Packet::Instruction { id, instruction }
}

#[test]
fn ping_id_1() {
    let wire = [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E];
    assert_eq!(enc(&inst(1, Instruction::Ping)), wire);
    assert_eq!(dec(&wire), inst(1, Instruction::Ping));
}

#[test]
fn ping_status_model_1030_fw_38() {
    let wire = [
        0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0x06, 0x04, 0x26, 0x65, 0x5D,
    ];
    let st = Packet::Status(Status {
        id: 1,
        error: 0,
        params: vec![0x06, 0x04, 0x26],
    });
    assert_eq!(enc(&st), wire);
    assert_eq!(dec(&wire), st);
}

#[test]
fn read_present_position() {
    let wire = [
        0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00, 0x1D, 0x15,
    ];
    let p = inst(
        1,
        Instruction::Read {
            address: 132,
            length: 4,
        },
    );
    assert_eq!(enc(&p), wire);
    assert_eq!(dec(&wire), p);
}

#[test]
fn read_status_166() {
    let wire = [
        0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00, 0x55, 0x00, 0xA6, 0x00, 0x00, 0x00, 0x8C, 0xC0,
    ];
    let st = Packet::Status(Status {
        id: 1,
        error: 0,
        params: 166i32.to_le_bytes().to_vec(),
    });
    assert_eq!(enc(&st), wire);
    assert_eq!(dec(&wire), st);
}

#[test]
fn write_goal_position_512() {
    let wire = [
        0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x09, 0x00, 0x03, 0x74, 0x00, 0x00, 0x02, 0x00, 0x00, 0xCA,
        0x89,
    ];
    let p = inst(
        1,
        Instruction::Write {
            address: 116,
            data: 512i32.to_le_bytes().to_vec(),
        },
    );
    assert_eq!(enc(&p), wire);
    assert_eq!(dec(&wire), p);
}

#[test]
fn write_status() {
    let wire = [
        0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x04, 0x00, 0x55, 0x00, 0xA1, 0x0C,
    ];
    let st = Packet::Status(Status {
        id: 1,
        error: 0,
        params: vec![],
    });
    assert_eq!(enc(&st), wire);
}

#[test]
fn sync_read_ids_1_2() {
    let wire = [
        0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x09, 0x00, 0x82, 0x84, 0x00, 0x04, 0x00, 0x01, 0x02, 0xCE,
        0xFA,
    ];
    let p = inst(
        BROADCAST_ID,
        Instruction::SyncRead {
            address: 132,
            length: 4,
            ids: vec![1, 2],
        },
    );
    assert_eq!(enc(&p), wire);
    assert_eq!(dec(&wire), p);
}

#[test]
fn sync_read_status_id_2() {
    let wire = [
        0xFF, 0xFF, 0xFD, 0x00, 0x02, 0x08, 0x00, 0x55, 0x00, 0x1F, 0x08, 0x00, 0x00, 0xBA, 0xBE,
    ];
    let st = Packet::Status(Status {
        id: 2,
        error: 0,
        params: 2079i32.to_le_bytes().to_vec(),
    });
    assert_eq!(enc(&st), wire);
}

#[test]
fn sync_write_goal_150_170() {
    let wire = [
        0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x11, 0x00, 0x83, 0x74, 0x00, 0x04, 0x00, 0x01, 0x96, 0x00,
        0x00, 0x00, 0x02, 0xAA, 0x00, 0x00, 0x00, 0x82, 0x87,
    ];
    let p = inst(
        BROADCAST_ID,
        Instruction::SyncWrite {
            address: 116,
            length: 4,
            entries: vec![
                SyncWriteEntry {
                    id: 1,
                    data: 150i32.to_le_bytes().to_vec(),
                },
                SyncWriteEntry {
                    id: 2,
                    data: 170i32.to_le_bytes().to_vec(),
                },
            ],
        },
    );
    assert_eq!(enc(&p), wire);
    assert_eq!(dec(&wire), p);
}

#[test]
fn byte_stuffing() {
    // Parameters containing FF FF FD get an extra FD on the wire.
    let p = inst(
        1,
        Instruction::Write {
            address: 0xFFFF,
            data: vec![0xFD, 0x00, 0xFF, 0xFF, 0xFD],
        },
    );
    let wire = enc(&p);
    // instruction 03, params FF FF FD [FD] 00 FF FF FD [FD]
    assert_eq!(
        &wire[7..wire.len() - 2],
        &[0x03, 0xFF, 0xFF, 0xFD, 0xFD, 0x00, 0xFF, 0xFF, 0xFD, 0xFD]
    );
    // length counts the stuffed bytes: 1 + 9 + 2
    assert_eq!(u16::from_le_bytes([wire[5], wire[6]]), 12);
    assert_eq!(dec(&wire), p);
}

#[test]
fn unstuffed_sequence_is_rejected() {
    // A body with FF FF FD not followed by FD, with a valid CRC.
    let mut wire = Vec::new();
    wire.extend_from_slice(&[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00]);
    wire.extend_from_slice(&[0x03, 0x10, 0x00, 0xFF, 0xFF, 0xFD]);
    let crc = crc::crc16(&wire);
    wire.extend_from_slice(&crc.to_le_bytes());
    let mut d = Decoder::new();
    d.push(&wire);
    assert!(matches!(
        d.next_packet(),
        Some(Err(crate::Error::Malformed(_)))
    ));
}

#[test]
fn resynchronises_after_garbage_and_crc_error() {
    let good = enc(&inst(1, Instruction::Ping));
    let mut bad = good.clone();
    bad[8] ^= 0x01;
    let mut stream = vec![0x00, 0xFF, 0x13, 0xFF, 0xFF, 0xFD];
    stream.extend_from_slice(&bad);
    stream.extend_from_slice(&[0xFD, 0xFF, 0xFF]);
    stream.extend_from_slice(&good);
    let mut d = Decoder::new();
    let mut ok = 0;
    let mut crc = 0;
    // Feed byte by byte to exercise partial frames.
    for b in stream {
        d.push(&[b]);
        while let Some(r) = d.next_packet() {
            match r {
                Ok(p) => {
                    assert_eq!(p, inst(1, Instruction::Ping));
                    ok += 1;
                }
                Err(crate::Error::Crc { .. }) => crc += 1,
                Err(e) => panic!("unexpected {e}"),
            }
        }
    }
    assert_eq!((ok, crc), (1, 1));
    assert!(d.garbage_bytes() >= 6);
}

#[test]
fn stalled_false_header_is_skipped() {
    let good = enc(&inst(3, Instruction::Ping));
    // A false header claiming 1000 bytes, then a real packet.
    let mut stream = vec![0xFF, 0xFF, 0xFD, 0x00, 0x07, 0xE8, 0x03];
    stream.extend_from_slice(&good);
    let mut d = Decoder::new();
    d.push(&stream);
    assert!(d.next_packet().is_none());
    assert!(d.skip_stalled());
    assert_eq!(
        d.next_packet().unwrap().unwrap(),
        inst(3, Instruction::Ping)
    );
}

#[test]
fn sync_write_length_mismatch_is_an_error() {
    let p = inst(
        BROADCAST_ID,
        Instruction::SyncWrite {
            address: 116,
            length: 4,
            entries: vec![SyncWriteEntry {
                id: 1,
                data: vec![1, 2],
            }],
        },
    );
    assert!(p.encode().is_err());
}
