//! Codec tests against packets built by hand, field by field, from the
//! layouts in the NatNet SDK's PacketClient.cpp and NatNetClient.py.

use super::codec::*;
use proptest::prelude::*;
use std::net::Ipv4Addr;

/// Little-endian byte builder for hand-made packets.
#[derive(Default, Clone)]
struct B(Vec<u8>);

impl B {
    fn i16(mut self, v: i16) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u16(mut self, v: u16) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn i32(mut self, v: i32) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(mut self, v: u32) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(mut self, v: u64) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f32s(mut self, v: &[f32]) -> Self {
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    fn f64(mut self, v: f64) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn raw(mut self, v: &[u8]) -> Self {
        self.0.extend_from_slice(v);
        self
    }
    fn cstr(self, s: &str) -> Self {
        self.raw(s.as_bytes()).raw(&[0])
    }
    fn len(&self) -> usize {
        self.0.len()
    }
    /// Header (id, payload length) + this payload.
    fn packet(self, id: u16) -> Vec<u8> {
        let n = self.0.len() as u16;
        B::default().u16(id).u16(n).raw(&self.0).0
    }
}

const ALL: [Version; 4] = [Version::V3_0, Version::V3_1, Version::V4_0, Version::V4_1];

#[test]
fn keepalive_and_requests_are_four_bytes() {
    assert_eq!(encode_empty(NAT_KEEPALIVE), vec![10, 0, 0, 0]);
    assert_eq!(encode_empty(NAT_REQUEST_MODELDEF), vec![4, 0, 0, 0]);
    assert_eq!(encode_empty(NAT_UNRECOGNIZED_REQUEST), vec![100, 0, 0, 0]);
    assert_eq!(empty_packet(NAT_KEEPALIVE), [10, 0, 0, 0]);
    assert_eq!(
        decode(&[10, 0, 0, 0], Version::V4_1),
        Ok(Message::KeepAlive)
    );
    assert_eq!(
        decode(&[100, 0, 0, 0], Version::V3_1),
        Ok(Message::UnrecognizedRequest)
    );
    assert_eq!(
        decode(&[4, 0, 0, 0], Version::V3_1),
        Ok(Message::RequestModelDef)
    );
}

#[test]
fn connect_is_sender_plus_connection_options_plus_spare() {
    let c = ConnectRequest {
        app_name: "Ping".into(),
        app_version: [1, 2, 3, 4],
        natnet_version: [4, 1, 0, 0],
        subscribed_data_only: false,
        bitstream_version: [0; 4],
    };
    let mut name = b"Ping".to_vec();
    name.resize(256, 0);
    let want = B::default()
        .raw(&name)
        .raw(&[1, 2, 3, 4])
        .raw(&[4, 1, 0, 0])
        .raw(&[0])
        .raw(&[0, 0, 0, 0])
        .raw(&[0, 0, 0, 0]);
    assert_eq!(want.len(), 273);
    let want = want.packet(NAT_CONNECT);
    assert_eq!(&want[..4], &[0, 0, 0x11, 0x01]);
    assert_eq!(encode_connect(&c), want);
    assert_eq!(decode(&want, Version::default()), Ok(Message::Connect(c)));
    // PacketClient 3.x sends NAT_CONNECT without payload.
    assert_eq!(
        decode(&[0, 0, 0, 0], Version::default()),
        Ok(Message::Connect(ConnectRequest::default()))
    );
    // The Python SDK's 271-byte form: "Ping", bitstream version at 265.
    let mut py = vec![0u8; 271];
    py[..4].copy_from_slice(b"Ping");
    py[265..269].copy_from_slice(&[4, 1, 0, 0]);
    let Ok(Message::Connect(c)) = decode(&B(py).packet(NAT_CONNECT), Version::default()) else {
        panic!("python connect did not decode");
    };
    assert_eq!(c.app_name, "Ping");
    assert_eq!(c.bitstream_version, [4, 1, 0, 0]);
}

fn server_info_payload() -> B {
    let mut name = b"Motive".to_vec();
    name.resize(256, 0);
    B::default()
        .raw(&name)
        .raw(&[3, 1, 0, 2]) // app version
        .raw(&[4, 1, 0, 0]) // NatNet version
        .u64(10_000_000) // clock Hz
        .u16(1511) // data port
        .raw(&[1]) // multicast
        .raw(&[239, 255, 42, 99])
}

#[test]
fn server_info_round_trips_byte_for_byte() {
    let payload = server_info_payload();
    assert_eq!(payload.len(), 279);
    let bytes = payload.packet(NAT_SERVERINFO);
    let info = ServerInfo {
        app_name: "Motive".into(),
        app_version: [3, 1, 0, 2],
        natnet_version: Version::V4_1,
        connection: Some(ServerConnection {
            clock_frequency_hz: 10_000_000,
            data_port: 1511,
            multicast: true,
            multicast_group: Ipv4Addr::new(239, 255, 42, 99),
        }),
    };
    assert_eq!(
        decode(&bytes, Version::default()),
        Ok(Message::ServerInfo(info.clone()))
    );
    assert_eq!(encode_server_info(&info), bytes);
    // A pre-3.0 server sends sSender only.
    let short = B(server_info_payload().0[..264].to_vec()).packet(NAT_SERVERINFO);
    let Ok(Message::ServerInfo(s)) = decode(&short, Version::default()) else {
        panic!("short server info did not decode");
    };
    assert_eq!(s.connection, None);
    assert_eq!(s.natnet_version, Version::V4_1);
}

/// A rigid-body description body: 2 markers; names from 4.0 on.
fn rb_desc(v: Version, name: &str, id: i32) -> B {
    let b = B::default()
        .cstr(name)
        .i32(id)
        .i32(-1)
        .f32s(&[0.5, -0.25, 1.0])
        .i32(2)
        .f32s(&[0.01, 0.02, 0.03, -0.01, -0.02, -0.03])
        .i32(0)
        .i32(7);
    if v >= Version::V4_0 {
        b.cstr("M1").cstr("M2")
    } else {
        b
    }
}

fn rb_desc_value(v: Version, name: &str, id: i32) -> RigidBodyDescription {
    let names = if v >= Version::V4_0 {
        ["M1", "M2"]
    } else {
        ["", ""]
    };
    RigidBodyDescription {
        name: name.into(),
        id,
        parent_id: -1,
        offset_m: [0.5, -0.25, 1.0],
        markers: vec![
            RigidBodyMarker {
                offset_m: [0.01, 0.02, 0.03],
                active_label: 0,
                name: names[0].into(),
            },
            RigidBodyMarker {
                offset_m: [-0.01, -0.02, -0.03],
                active_label: 7,
                name: names[1].into(),
            },
        ],
    }
}

/// Appends one description: type, (4.1) byte count, body.
fn desc(out: B, v: Version, kind: i32, body: B) -> B {
    let out = out.i32(kind);
    let out = if v >= Version::V4_1 {
        out.i32(body.len() as i32)
    } else {
        out
    };
    out.raw(&body.0)
}

/// Model definitions with one of every description type around two rigid
/// bodies.
fn model_defs(v: Version) -> Vec<u8> {
    let n = if v >= Version::V4_1 { 9 } else { 8 };
    let mut out = B::default().i32(n);
    out = desc(
        out,
        v,
        0,
        B::default().cstr("all").i32(2).cstr("a").cstr("b"),
    );
    out = desc(out, v, 1, rb_desc(v, "drone", 3));
    let skel = B::default()
        .cstr("skel")
        .i32(9)
        .i32(1)
        .raw(&rb_desc(v, "hip", 1).0);
    out = desc(out, v, 2, skel);
    let plate = B::default()
        .i32(5)
        .cstr("FP-1")
        .f32s(&[0.4, 0.6])
        .f32s(&[0.0; 3])
        .f32s(&[0.0; 144])
        .f32s(&[0.0; 12])
        .i32(1)
        .i32(2)
        .i32(2)
        .cstr("Fx")
        .cstr("Fy");
    out = desc(out, v, 3, plate);
    let device = B::default()
        .i32(6)
        .cstr("daq")
        .cstr("SN1")
        .i32(1)
        .i32(2)
        .i32(1)
        .cstr("ai0");
    out = desc(out, v, 4, device);
    let camera = B::default()
        .cstr("cam")
        .f32s(&[1.0, 2.0, 3.0])
        .f32s(&[0.0, 0.0, 0.0, 1.0]);
    out = desc(out, v, 5, camera);
    out = desc(out, v, 1, rb_desc(v, "arm", 4));
    out = desc(out, v, 0, B::default().cstr("empty").i32(0));
    if v >= Version::V4_1 {
        let asset = B::default()
            .cstr("asset")
            .i32(1)
            .i32(2)
            .i32(1)
            .raw(&rb_desc(v, "seg", 1).0)
            .i32(1)
            .cstr("mk")
            .i32(3)
            .f32s(&[0.0; 3])
            .f32s(&[0.014])
            .i16(0);
        out = desc(out, v, 6, asset);
    }
    out.packet(NAT_MODELDEF)
}

#[test]
fn model_defs_decode_rigid_bodies_and_skip_the_rest_in_every_version() {
    for v in ALL {
        let bytes = model_defs(v);
        let Ok(Message::ModelDef(d)) = decode(&bytes, v) else {
            panic!("{v}: {:?}", decode(&bytes, v));
        };
        assert_eq!(
            d.rigid_bodies,
            vec![rb_desc_value(v, "drone", 3), rb_desc_value(v, "arm", 4)],
            "{v}"
        );
        let others = if v >= Version::V4_1 { 7 } else { 6 };
        assert_eq!(d.skipped, others, "{v}");
    }
}

#[test]
fn model_defs_of_another_version_do_not_decode_as_this_one() {
    // 4.1 byte counts read as 3.x fields must not pass silently.
    assert!(decode(&model_defs(Version::V4_1), Version::V3_1).is_err());
    assert!(decode(&model_defs(Version::V3_1), Version::V4_1).is_err());
}

#[test]
fn model_defs_4_1_skip_unknown_description_types_by_their_byte_count() {
    let v = Version::V4_1;
    let mut out = B::default().i32(2);
    out = desc(out, v, 42, B::default().raw(&[1, 2, 3, 4, 5]));
    out = desc(out, v, 1, rb_desc(v, "drone", 3));
    let Ok(Message::ModelDef(d)) = decode(&out.clone().packet(NAT_MODELDEF), v) else {
        panic!("unknown type not skipped");
    };
    assert_eq!(d.rigid_bodies, vec![rb_desc_value(v, "drone", 3)]);
    assert_eq!(d.skipped, 1);
    // Before 4.1 an unknown type cannot be skipped.
    let out = B::default().i32(1).i32(42).raw(&[1, 2, 3, 4]);
    assert_eq!(
        decode(&out.packet(NAT_MODELDEF), Version::V4_0),
        Err(DecodeError::UnknownDescription(42))
    );
}

#[test]
fn model_defs_encode_byte_for_byte() {
    for v in ALL {
        let mut out = B::default().i32(1);
        out = desc(out, v, 1, rb_desc(v, "drone", 3));
        let want = out.packet(NAT_MODELDEF);
        assert_eq!(
            encode_model_defs(&[rb_desc_value(v, "drone", 3)], v),
            Ok(want),
            "{v}"
        );
    }
}

/// One rigid body in a frame: id, position, quaternion, error, params.
fn rb(id: i32, p: [f32; 3], q: [f32; 4], err: f32, params: i16) -> B {
    B::default()
        .i32(id)
        .f32s(&p)
        .f32s(&q)
        .f32s(&[err])
        .i16(params)
}

/// Appends a frame section: count, (4.1) byte count, items.
fn section(out: B, v: Version, count: i32, items: B) -> B {
    let out = out.i32(count);
    let out = if v >= Version::V4_1 {
        out.i32(items.len() as i32)
    } else {
        out
    };
    out.raw(&items.0)
}

fn suffix(out: B, v: Version, params: i16) -> B {
    let out = out
        .u32(0x0102_0304) // timecode
        .u32(5) // subframe
        .f64(12.5) // timestamp
        .u64(1_000_000) // mid-exposure
        .u64(3_000_000) // data received
        .u64(6_000_000); // transmit
    let out = if v >= Version::V4_1 {
        out.u32(3600).u32(42)
    } else {
        out
    };
    out.i16(params).i32(0)
}

const Q: [f32; 4] = [0.0, 0.0, 0.707_106_77, 0.707_106_77];

/// A frame with something in every section.
fn full_frame(v: Version) -> Vec<u8> {
    let mut out = B::default().i32(1234);
    out = section(
        out,
        v,
        1,
        B::default().cstr("drone").i32(1).f32s(&[1.0, 2.0, 3.0]),
    );
    out = section(out, v, 1, B::default().f32s(&[4.0, 5.0, 6.0]));
    let bodies = B::default()
        .raw(&rb(3, [1.5, -2.25, 0.125], Q, 0.0005, 1).0)
        .raw(&rb(4, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], 0.0, 0).0);
    out = section(out, v, 2, bodies);
    let skel = B::default()
        .i32(9)
        .i32(1)
        .raw(&rb(1, [0.1, 0.2, 0.3], Q, 0.001, 1).0);
    out = section(out, v, 1, skel);
    if v >= Version::V4_1 {
        let asset = B::default()
            .i32(2)
            .i32(1)
            .raw(&rb(1, [0.1, 0.2, 0.3], Q, 0.001, 1).0)
            .i32(1)
            .i32(3)
            .f32s(&[0.0; 3])
            .f32s(&[0.014])
            .i16(0)
            .f32s(&[0.0001]);
        out = section(out, v, 1, asset);
    }
    let labeled = B::default()
        .i32(0x0003_0001)
        .f32s(&[1.0, 2.0, 3.0])
        .f32s(&[0.014])
        .i16(0x0a)
        .f32s(&[0.0002]);
    out = section(out, v, 1, labeled);
    let plate = B::default().i32(5).i32(1).i32(2).f32s(&[1.0, 2.0]);
    out = section(out, v, 1, plate);
    let device = B::default().i32(6).i32(2).i32(1).f32s(&[3.0]).i32(0);
    out = section(out, v, 1, device);
    suffix(out, v, 0x02).packet(NAT_FRAMEOFDATA)
}

#[test]
fn frames_decode_in_every_version() {
    for v in ALL {
        let bytes = full_frame(v);
        let Ok(Message::FrameOfData(f)) = decode(&bytes, v) else {
            panic!("{v}: {:?}", decode(&bytes, v));
        };
        assert_eq!(f.frame_number, 1234, "{v}");
        assert_eq!(
            f.rigid_bodies,
            vec![
                RigidBodyData {
                    id: 3,
                    position_m: [1.5, -2.25, 0.125],
                    quat_xyzw: Q,
                    mean_error_m: 0.0005,
                    params: 1,
                },
                RigidBodyData {
                    id: 4,
                    position_m: [0.0; 3],
                    quat_xyzw: [0.0, 0.0, 0.0, 1.0],
                    mean_error_m: 0.0,
                    params: 0,
                },
            ],
            "{v}"
        );
        assert!(f.rigid_bodies[0].tracked());
        assert!(!f.rigid_bodies[1].tracked());
        let skipped = if v >= Version::V4_1 { 7 } else { 6 };
        assert_eq!(f.skipped_items, skipped, "{v}");
        assert_eq!(f.timecode, 0x0102_0304);
        assert_eq!(f.timecode_sub, 5);
        assert_eq!(f.timestamp_s, 12.5);
        assert_eq!(f.camera_mid_exposure, 1_000_000);
        assert_eq!(f.camera_data_received, 3_000_000);
        assert_eq!(f.transmit, 6_000_000);
        let precision = (v >= Version::V4_1).then_some((3600, 42));
        assert_eq!(f.precision_timestamp, precision, "{v}");
        assert_eq!(f.params, FRAME_MODELS_CHANGED);
        // (6e6 - 1e6) ticks at 10 MHz = 0.5 s.
        assert_eq!(f.system_latency_s(10_000_000), Some(0.5));
    }
}

#[test]
fn frames_decode_in_place_as_decode_does() {
    let mut f = FrameOfData::default();
    for v in ALL {
        let bytes = full_frame(v);
        let Ok(Message::FrameOfData(want)) = decode(&bytes, v) else {
            panic!("{v}: {:?}", decode(&bytes, v));
        };
        let (id, payload) = split_packet(&bytes).unwrap();
        assert_eq!(id, NAT_FRAMEOFDATA);
        // Into a frame holding other values: every field is replaced, the
        // rigid bodies' storage is kept.
        f.timecode = 99;
        f.precision_timestamp = Some((1, 2));
        let storage = f.rigid_bodies.as_ptr();
        decode_frame_into(payload, v, &mut f).unwrap();
        assert_eq!(f, want, "{v}");
        if v != ALL[0] {
            assert_eq!(f.rigid_bodies.as_ptr(), storage, "{v}");
        }
    }
    assert_eq!(
        decode_frame_into(&[], Version([2, 9, 0, 0]), &mut f),
        Err(DecodeError::UnsupportedVersion(Version([2, 9, 0, 0])))
    );
}

#[test]
fn frame_4_0_takes_precision_timestamps_when_present() {
    // NatNetClient.py 4.0 reads them on 4.0 too.
    let v = Version::V4_0;
    let mut out = B::default().i32(1);
    for _ in 0..2 {
        out = section(out, v, 0, B::default());
    }
    out = section(out, v, 1, rb(3, [1.0, 2.0, 3.0], Q, 0.0, 1));
    for _ in 0..4 {
        out = section(out, v, 0, B::default());
    }
    let out = out
        .u32(0)
        .u32(0)
        .f64(1.0)
        .u64(1)
        .u64(2)
        .u64(3)
        .u32(7)
        .u32(8)
        .i16(0)
        .i32(0);
    let Ok(Message::FrameOfData(f)) = decode(&out.packet(NAT_FRAMEOFDATA), v) else {
        panic!("4.0 frame with precision timestamps did not decode");
    };
    assert_eq!(f.precision_timestamp, Some((7, 8)));
    assert_eq!(f.rigid_bodies.len(), 1);
}

#[test]
fn frames_encode_byte_for_byte() {
    for v in ALL {
        let mut out = B::default().i32(77);
        out = section(out, v, 0, B::default());
        out = section(out, v, 0, B::default());
        out = section(out, v, 1, rb(3, [1.5, -2.25, 0.125], Q, 0.0005, 1));
        out = section(out, v, 0, B::default()); // skeletons
        if v >= Version::V4_1 {
            out = section(out, v, 0, B::default()); // assets
        }
        for _ in 0..3 {
            out = section(out, v, 0, B::default());
        }
        let want = suffix(out, v, 0).packet(NAT_FRAMEOFDATA);
        let f = FrameOfData {
            frame_number: 77,
            rigid_bodies: vec![RigidBodyData {
                id: 3,
                position_m: [1.5, -2.25, 0.125],
                quat_xyzw: Q,
                mean_error_m: 0.0005,
                params: 1,
            }],
            skipped_items: 0,
            timecode: 0x0102_0304,
            timecode_sub: 5,
            timestamp_s: 12.5,
            camera_mid_exposure: 1_000_000,
            camera_data_received: 3_000_000,
            transmit: 6_000_000,
            precision_timestamp: Some((3600, 42)),
            params: 0,
        };
        assert_eq!(encode_frame(&f, v), Ok(want.clone()), "{v}");
        let Ok(Message::FrameOfData(back)) = decode(&want, v) else {
            panic!("{v}");
        };
        let mut expect = f.clone();
        if v < Version::V4_1 {
            expect.precision_timestamp = None;
        }
        assert_eq!(back, expect, "{v}");
    }
}

#[test]
fn latency_needs_a_mid_exposure_time_and_a_clock() {
    let f = FrameOfData {
        camera_mid_exposure: 0,
        transmit: 5,
        ..FrameOfData::default()
    };
    assert_eq!(f.system_latency_s(1_000), None);
    let f = FrameOfData {
        camera_mid_exposure: 1_000_000,
        transmit: 1_004_000,
        ..FrameOfData::default()
    };
    assert_eq!(f.system_latency_s(0), None);
    assert_eq!(f.system_latency_s(1_000_000), Some(0.004));
    let f = FrameOfData {
        camera_mid_exposure: 10,
        transmit: 5,
        ..FrameOfData::default()
    };
    assert_eq!(f.system_latency_s(1_000), None);
}

#[test]
fn every_truncation_of_a_frame_or_model_defs_is_an_error() {
    for v in ALL {
        for bytes in [full_frame(v), model_defs(v)] {
            for cut in 0..bytes.len() - 4 {
                // Cut the payload and fix the header's count, so that the
                // decoder meets the end inside a section.
                let mut p = bytes[..4 + cut].to_vec();
                p[2..4].copy_from_slice(&(cut as u16).to_le_bytes());
                let r = decode(&p, v);
                // A frame cut inside the optional end-of-data tag is fine.
                let tail_ok = bytes[1] == 0 && bytes[0] == 7 && cut + 4 >= bytes.len() - 4;
                if !tail_ok {
                    assert!(r.is_err(), "{v} cut {cut}: {r:?}");
                }
            }
        }
    }
}

#[test]
fn length_beyond_datagram_and_short_headers_are_errors() {
    let mut p = full_frame(Version::V4_1);
    let n = p.len() - 4;
    p[2..4].copy_from_slice(&((n + 1) as u16).to_le_bytes());
    assert_eq!(
        decode(&p, Version::V4_1),
        Err(DecodeError::LengthBeyondDatagram {
            declared: n + 1,
            available: n
        })
    );
    assert!(matches!(
        decode(&[7, 0, 0], Version::V4_1),
        Err(DecodeError::Truncated { .. })
    ));
    assert!(decode(&[], Version::V4_1).is_err());
}

#[test]
fn garbage_is_an_error_and_the_next_packet_decodes() {
    assert_eq!(
        decode(&[0xde, 0xad, 0, 0], Version::V4_1),
        Err(DecodeError::UnknownMessage(0xadde))
    );
    // A frame whose rigid-body count is huge.
    let v = Version::V3_1;
    let mut out = B::default().i32(1);
    out = section(out, v, 0, B::default());
    out = section(out, v, 0, B::default());
    let out = out.i32(i32::MAX);
    assert!(matches!(
        decode(&out.packet(NAT_FRAMEOFDATA), v),
        Err(DecodeError::BadCount { .. })
    ));
    let out = B::default().i32(-5);
    assert!(matches!(
        decode(&out.packet(NAT_MODELDEF), v),
        Err(DecodeError::BadCount { .. })
    ));
    // Decoding is stateless: a good packet after garbage decodes.
    assert!(matches!(
        decode(&full_frame(v), v),
        Ok(Message::FrameOfData(_))
    ));
}

#[test]
fn versions_before_3_are_refused() {
    let old = Version([2, 10, 0, 0]);
    assert_eq!(
        decode(&full_frame(Version::V3_1), old),
        Err(DecodeError::UnsupportedVersion(old))
    );
    assert_eq!(
        encode_frame(&FrameOfData::default(), old),
        Err(EncodeError::UnsupportedVersion(old))
    );
}

#[test]
fn message_strings_and_responses() {
    let p = B::default().cstr("hello").packet(NAT_MESSAGESTRING);
    assert_eq!(
        decode(&p, Version::V4_1),
        Ok(Message::MessageString("hello".into()))
    );
    assert_eq!(encode_message_string("hello"), Ok(p));
    let p = B::default().i32(0).packet(NAT_RESPONSE);
    assert_eq!(
        decode(&p, Version::V4_1),
        Ok(Message::Response(vec![0, 0, 0, 0]))
    );
}

proptest! {
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        for v in ALL {
            let _ = decode(&bytes, v);
        }
    }

    #[test]
    fn random_payloads_behind_valid_headers_never_panic(
        id in prop_oneof![Just(NAT_FRAMEOFDATA), Just(NAT_MODELDEF), Just(NAT_SERVERINFO), Just(NAT_CONNECT)],
        payload in proptest::collection::vec(any::<u8>(), 0..600),
    ) {
        let p = B(payload).packet(id);
        for v in ALL {
            let _ = decode(&p, v);
        }
    }

    #[test]
    fn mutated_frames_never_panic(pos in 0usize..400, byte in any::<u8>()) {
        for v in ALL {
            let mut p = full_frame(v);
            let i = pos % p.len();
            p[i] = byte;
            let _ = decode(&p, v);
        }
    }
}
