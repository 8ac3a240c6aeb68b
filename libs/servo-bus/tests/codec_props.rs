//! Property tests of the codecs: no input makes a decoder panic, and
//! decoding an encoded message gives the message back.

use proptest::prelude::*;
use uam_servo_bus::CanFrame;
use uam_servo_bus::ak::{self, MitCommand, MitCommandRaw, MitRanges, MitReplyRaw, MitRequest};
use uam_servo_bus::dynamixel::{self, Instruction, Packet, Status, SyncWriteEntry};
use uam_servo_bus::slcan::{self, Bitrate, Message};

fn bytes(max: usize) -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(any::<u8>(), 0..max)
}

/// Bytes biased towards the Dynamixel header and stuffing bytes.
fn dxl_noise(max: usize) -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(
        prop_oneof![any::<u8>(), Just(0xFF), Just(0xFD), Just(0x00), Just(0x55)],
        0..max,
    )
}

fn instruction() -> impl Strategy<Value = Instruction> {
    let sync_write = (
        any::<u16>(),
        0u16..6,
        prop::collection::vec(any::<u8>(), 0..5),
    )
        .prop_flat_map(|(address, length, ids)| {
            let n = ids.len();
            (
                Just(address),
                Just(length),
                Just(ids),
                prop::collection::vec(prop::collection::vec(any::<u8>(), usize::from(length)), n),
            )
        })
        .prop_map(|(address, length, ids, datas)| Instruction::SyncWrite {
            address,
            length,
            entries: ids
                .into_iter()
                .zip(datas)
                .map(|(id, data)| SyncWriteEntry { id, data })
                .collect(),
        });
    prop_oneof![
        Just(Instruction::Ping),
        (any::<u16>(), any::<u16>())
            .prop_map(|(address, length)| Instruction::Read { address, length }),
        (any::<u16>(), dxl_noise(40))
            .prop_map(|(address, data)| Instruction::Write { address, data }),
        (any::<u16>(), any::<u16>(), bytes(10)).prop_map(|(address, length, ids)| {
            Instruction::SyncRead {
                address,
                length,
                ids,
            }
        }),
        sync_write,
        (any::<u8>(), dxl_noise(30))
            .prop_filter("reserved code", |(c, _)| ![1u8, 2, 3, 0x55, 0x82, 0x83]
                .contains(c))
            .prop_map(|(code, params)| Instruction::Other { code, params }),
    ]
}

fn packet() -> impl Strategy<Value = Packet> {
    prop_oneof![
        (any::<u8>(), instruction())
            .prop_map(|(id, instruction)| Packet::Instruction { id, instruction }),
        (any::<u8>(), any::<u8>(), dxl_noise(40))
            .prop_map(|(id, error, params)| Packet::Status(Status { id, error, params })),
    ]
}

fn drain_dxl(d: &mut dynamixel::Decoder) -> Vec<Packet> {
    let mut out = Vec::new();
    loop {
        match d.next_packet() {
            Some(Ok(p)) => out.push(p),
            Some(Err(_)) => {}
            None => {
                if !d.skip_stalled() {
                    return out;
                }
            }
        }
    }
}

fn can_frame() -> impl Strategy<Value = CanFrame> {
    prop_oneof![
        (0u16..=0x7FF, bytes(9)).prop_map(|(id, d)| CanFrame::standard(id, &d).unwrap()),
        (0u32..=0x1FFF_FFFF, bytes(9)).prop_map(|(id, d)| CanFrame::extended(id, &d).unwrap()),
        (0u32..=0x7FF, 0u8..=8).prop_map(|(id, n)| CanFrame::remote(id, false, n).unwrap()),
        (0u32..=0x1FFF_FFFF, 0u8..=8).prop_map(|(id, n)| CanFrame::remote(id, true, n).unwrap()),
    ]
}

fn slcan_message() -> impl Strategy<Value = Message> {
    prop_oneof![
        Just(Message::Open),
        Just(Message::Close),
        Just(Message::Ack),
        Just(Message::Error),
        any::<bool>().prop_map(|extended| Message::TxAck { extended }),
        (0u8..=8).prop_map(|c| Message::Bitrate(Bitrate::from_code(c).unwrap())),
        can_frame().prop_map(Message::Frame),
    ]
}

proptest! {
    #[test]
    fn dxl_decoder_never_panics(chunks in prop::collection::vec(dxl_noise(64), 0..8)) {
        let mut d = dynamixel::Decoder::new();
        for c in &chunks {
            d.push(c);
            drain_dxl(&mut d);
        }
    }

    #[test]
    fn dxl_roundtrip(p in packet()) {
        let wire = p.encode().unwrap();
        let mut d = dynamixel::Decoder::new();
        d.push(&wire);
        prop_assert_eq!(d.next_packet().unwrap().unwrap(), p);
        prop_assert!(d.next_packet().is_none());
    }

    #[test]
    fn dxl_packet_found_after_garbage(garbage in dxl_noise(64), p in packet(), split in 0usize..100) {
        let mut stream = garbage;
        stream.extend_from_slice(&p.encode().unwrap());
        let split = split.min(stream.len());
        let mut d = dynamixel::Decoder::new();
        d.push(&stream[..split]);
        let mut got = Vec::new();
        while let Some(r) = d.next_packet() {
            if let Ok(x) = r { got.push(x); }
        }
        d.push(&stream[split..]);
        got.extend(drain_dxl(&mut d));
        prop_assert_eq!(got.last(), Some(&p));
    }

    #[test]
    fn slcan_decoder_never_panics(chunks in prop::collection::vec(bytes(64), 0..8)) {
        let mut d = slcan::Decoder::new();
        for c in &chunks {
            d.push(c);
            while d.next_message().is_some() {}
        }
    }

    #[test]
    fn slcan_roundtrip(msgs in prop::collection::vec(slcan_message(), 1..6)) {
        let mut wire = Vec::new();
        for m in &msgs { m.encode_into(&mut wire); }
        let mut d = slcan::Decoder::new();
        d.push(&wire);
        let got: Vec<Message> = std::iter::from_fn(|| d.next_message()).map(|r| r.unwrap()).collect();
        prop_assert_eq!(got, msgs);
    }

    #[test]
    fn slcan_recovers_after_garbage(garbage in bytes(64), f in can_frame()) {
        let mut stream = garbage;
        stream.push(b'\r');
        Message::Frame(f).encode_into(&mut stream);
        let mut d = slcan::Decoder::new();
        d.push(&stream);
        let last = std::iter::from_fn(|| d.next_message()).last().unwrap();
        prop_assert_eq!(last.unwrap(), Message::Frame(f));
    }

    #[test]
    fn ak_decoders_never_panic(d in bytes(12)) {
        let _ = ak::decode_request(&d);
        let _ = MitReplyRaw::unpack(&d);
        let _ = MitCommandRaw::unpack(&d);
    }

    #[test]
    fn ak_command_raw_roundtrip(p: u16, v in 0u16..4096, kp in 0u16..4096, kd in 0u16..4096, t in 0u16..4096) {
        let raw = MitCommandRaw { p, v, kp, kd, t };
        match ak::decode_request(&raw.pack()).unwrap() {
            MitRequest::Command(back) => prop_assert_eq!(back, raw),
            // Only the three code words equal to a special frame decode as one.
            MitRequest::Special(_) => prop_assert!(p == 0xFFFF && v == 0xFFF && kp == 0xFFF && kd == 0xFFF && (0xFFC..=0xFFE).contains(&t)),
        }
    }

    #[test]
    fn ak_command_physical_roundtrip(p in -12.5f64..=12.5, v in -50f64..=50.0, kp in 0f64..=500.0, kd in 0f64..=5.0, t in -18f64..=18.0) {
        let r = MitRanges::AK80_9;
        let c = MitCommand { p_rad: p, v_radps: v, kp, kd, t_nm: t };
        let MitRequest::Command(raw) = ak::decode_request(&c.encode(&r).unwrap()).unwrap() else {
            return Err(TestCaseError::fail("decoded as special"));
        };
        let back = raw.to_command(&r);
        let half = |range: f64, bits: u32| range / f64::from((1u32 << bits) - 1) / 2.0 + 1e-9;
        prop_assert!((back.p_rad - p).abs() <= half(25.0, 16));
        prop_assert!((back.v_radps - v).abs() <= half(100.0, 12));
        prop_assert!((back.kp - kp).abs() <= half(500.0, 12));
        // kd may be lowered by one code to avoid a special frame.
        prop_assert!((back.kd - kd).abs() <= 3.0 * half(5.0, 12));
        prop_assert!((back.t_nm - t).abs() <= half(36.0, 12));
    }

    #[test]
    fn ak_reply_roundtrip(id: u8, p: u16, v in 0u16..4096, i in 0u16..4096, extra in prop::option::of((any::<u8>(), prop::option::of(any::<u8>())))) {
        let (temperature, error) = match extra { Some((t, e)) => (Some(t), e), None => (None, None) };
        let raw = MitReplyRaw { motor_id: id, p, v, i, temperature, error };
        prop_assert_eq!(MitReplyRaw::unpack(&raw.pack()).unwrap(), raw);
    }
}
