use super::*;

fn decode_all(bytes: &[u8]) -> Vec<Result<Message>> {
    let mut d = Decoder::new();
    d.push(bytes);
    std::iter::from_fn(|| d.next_message()).collect()
}

#[test]
fn commands() {
    assert_eq!(Message::Open.encode(), b"O\r");
    assert_eq!(Message::Close.encode(), b"C\r");
    assert_eq!(Message::Bitrate(Bitrate::M1).encode(), b"S8\r");
    assert_eq!(Message::Bitrate(Bitrate::K10).encode(), b"S0\r");
    assert_eq!(Message::Ack.encode(), b"\r");
    assert_eq!(Message::Error.encode(), b"\x07");
    assert_eq!(Bitrate::from_bps(500_000), Some(Bitrate::K500));
    assert_eq!(Bitrate::K125.code(), 4);
    assert_eq!(Bitrate::M1.bps(), 1_000_000);
}

#[test]
fn standard_frame_string() {
    let f = CanFrame::standard(0x123, &[0x11, 0x22, 0x33]).unwrap();
    assert_eq!(Message::Frame(f).encode(), b"t1233112233\r");
    let g = CanFrame::standard(0x001, &[0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC]).unwrap();
    assert_eq!(Message::Frame(g).encode(), b"t0018FFFFFFFFFFFFFFFC\r");
}

#[test]
fn extended_and_remote_strings() {
    let f = CanFrame::extended(0x12AB_CDEF, &[0xAA, 0x55]).unwrap();
    assert_eq!(Message::Frame(f).encode(), b"T12ABCDEF2AA55\r");
    let r = CanFrame::remote(0x7FF, false, 4).unwrap();
    assert_eq!(Message::Frame(r).encode(), b"r7FF4\r");
    let e = CanFrame::standard(0x100, &[]).unwrap();
    assert_eq!(Message::Frame(e).encode(), b"t1000\r");
}

#[test]
fn decode_lower_case_and_timestamp() {
    let got = decode_all(b"t1233aabbcc\rt12320102ABCD\rz\rZ\r\r\x07");
    let f1 = CanFrame::standard(0x123, &[0xAA, 0xBB, 0xCC]).unwrap();
    let f2 = CanFrame::standard(0x123, &[0x01, 0x02]).unwrap();
    let want = [
        Message::Frame(f1),
        Message::Frame(f2),
        Message::TxAck { extended: false },
        Message::TxAck { extended: true },
        Message::Ack,
        Message::Error,
    ];
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g.as_ref().unwrap(), &w);
    }
}

#[test]
fn garbage_lines_are_errors_and_decoding_continues() {
    let mut bytes = b"xyz\rt12G\rt1239\rT1234\r".to_vec();
    bytes.extend_from_slice(&[b'#'; 100]);
    bytes.extend_from_slice(b"\rt0012ABCD\r");
    let got = decode_all(&bytes);
    assert_eq!(got.len(), 6);
    assert!(got[..5].iter().all(|r| r.is_err()));
    let f = CanFrame::standard(1, &[0xAB, 0xCD]).unwrap();
    assert_eq!(got[5].as_ref().unwrap(), &Message::Frame(f));
}

#[test]
fn out_of_range_ids_and_bitrates() {
    assert!(parse_line(b"t8001AA").is_err()); // 0x800 > 11 bits
    assert!(parse_line(b"T2000000000").is_err()); // > 29 bits
    assert!(parse_line(b"S9").is_err());
    assert!(parse_line(b"S").is_err());
}

#[test]
fn bel_cuts_a_partial_line() {
    let got = decode_all(b"t12\x07t0010\r");
    assert!(got[0].is_err());
    assert_eq!(got[1].as_ref().unwrap(), &Message::Error);
    assert_eq!(
        got[2].as_ref().unwrap(),
        &Message::Frame(CanFrame::standard(1, &[]).unwrap())
    );
}
