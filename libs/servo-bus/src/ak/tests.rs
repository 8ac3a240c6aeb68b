use super::*;

const R: MitRanges = MitRanges::AK80_9;

#[test]
fn special_frames() {
    assert_eq!(
        MitSpecial::Enter.encode(),
        [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC]
    );
    assert_eq!(MitSpecial::Exit.encode()[7], 0xFD);
    assert_eq!(MitSpecial::Zero.encode()[7], 0xFE);
    for s in [MitSpecial::Enter, MitSpecial::Exit, MitSpecial::Zero] {
        assert_eq!(decode_request(&s.encode()).unwrap(), MitRequest::Special(s));
    }
}

#[test]
fn command_at_lower_limits_is_all_zero() {
    let c = MitCommand {
        p_rad: -12.5,
        v_radps: -50.0,
        kp: 0.0,
        kd: 0.0,
        t_nm: -18.0,
    };
    assert_eq!(c.encode(&R).unwrap(), [0; 8]);
}

#[test]
fn command_beyond_limits_is_clamped() {
    let c = MitCommand {
        p_rad: -100.0,
        v_radps: -1e9,
        kp: -3.0,
        kd: -1.0,
        t_nm: -19.0,
    };
    assert_eq!(c.encode(&R).unwrap(), [0; 8]);
    let hi = MitCommand {
        p_rad: 13.0,
        v_radps: 51.0,
        kp: 600.0,
        kd: 5.0,
        t_nm: 0.0,
    };
    let raw = hi.to_raw(&R).unwrap();
    assert_eq!(
        (raw.p, raw.v, raw.kp, raw.kd),
        (0xFFFF, 0xFFF, 0xFFF, 0xFFF)
    );
    // t = 0 N·m in ±18: (18)(4095)/36 = 2047.5, rounds to 2048.
    assert_eq!(raw.t, 2048);
    assert_eq!(raw.pack(), [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xF8, 0x00]);
}

#[test]
fn command_at_upper_limits_never_reads_as_special() {
    let c = MitCommand {
        p_rad: 12.5,
        v_radps: 50.0,
        kp: 500.0,
        kd: 5.0,
        t_nm: 17.974, // code 0xFFC
    };
    let raw = c.to_raw(&R).unwrap();
    assert_eq!(raw.t, 0xFFC);
    assert_eq!(raw.kd, 0xFFE);
    assert!(matches!(
        decode_request(&raw.pack()).unwrap(),
        MitRequest::Command(_)
    ));
}

#[test]
fn known_bit_layout() {
    let raw = MitCommandRaw {
        p: 0x1234,
        v: 0x567,
        kp: 0x89A,
        kd: 0xBCD,
        t: 0xEF0,
    };
    let d = raw.pack();
    assert_eq!(d, [0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC, 0xDE, 0xF0]);
    assert_eq!(MitCommandRaw::unpack(&d).unwrap(), raw);
}

#[test]
fn unpack_limits_to_physical() {
    let lo = MitCommandRaw {
        p: 0,
        v: 0,
        kp: 0,
        kd: 0,
        t: 0,
    }
    .to_command(&R);
    assert_eq!(
        (lo.p_rad, lo.v_radps, lo.kp, lo.kd, lo.t_nm),
        (-12.5, -50.0, 0.0, 0.0, -18.0)
    );
    let hi = MitCommandRaw {
        p: 0xFFFF,
        v: 0xFFF,
        kp: 0xFFF,
        kd: 0xFFF,
        t: 0xFFF,
    }
    .to_command(&R);
    for (got, want) in [
        (hi.p_rad, 12.5),
        (hi.v_radps, 50.0),
        (hi.kp, 500.0),
        (hi.kd, 5.0),
        (hi.t_nm, 18.0),
    ] {
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }
}

#[test]
fn reply_at_limits() {
    let lo = MitReplyRaw::unpack(&[3, 0, 0, 0, 0, 0])
        .unwrap()
        .to_reply(&R);
    assert_eq!(lo.motor_id, 3);
    assert_eq!(
        (lo.position_rad, lo.velocity_radps, lo.current),
        (-12.5, -50.0, -18.0)
    );
    let hi = MitReplyRaw::unpack(&[4, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF])
        .unwrap()
        .to_reply(&R);
    assert!((hi.position_rad - 12.5).abs() < 1e-12);
    assert!((hi.velocity_radps - 50.0).abs() < 1e-12);
    assert!((hi.current - 18.0).abs() < 1e-12);
    let mid = MitReply {
        motor_id: 1,
        position_rad: 0.0,
        velocity_radps: 0.0,
        current: 0.0,
    }
    .to_raw(&R);
    assert_eq!(mid.pack(), vec![1, 0x80, 0x00, 0x80, 0x08, 0x00]);
}

#[test]
fn reply_with_temperature_and_error() {
    let d = [2, 0x80, 0x00, 0x7F, 0xF7, 0xFF, 40, 0];
    let r = MitReplyRaw::unpack(&d).unwrap();
    assert_eq!((r.temperature, r.error), (Some(40), Some(0)));
    assert_eq!(r.pack(), d.to_vec());
    assert!(MitReplyRaw::unpack(&d[..5]).is_err());
}

#[test]
fn non_finite_rejected_and_ranges_validated() {
    let c = MitCommand {
        p_rad: f64::NAN,
        v_radps: 0.0,
        kp: 1.0,
        kd: 0.1,
        t_nm: 0.0,
    };
    assert!(matches!(c.to_raw(&R), Err(Error::NonFinite(_))));
    assert!(R.validate().is_ok());
    let mut bad = R;
    bad.kd = Range::new(1.0, 1.0);
    assert!(bad.validate().is_err());
}

#[test]
fn quantisation_error_is_half_a_step() {
    let step = 25.0 / 65535.0;
    for i in 0..1000 {
        let x = -12.5 + 25.0 * f64::from(i) / 999.0;
        let u = float_to_uint(x, R.p, 16);
        assert!((uint_to_float(u, R.p, 16) - x).abs() <= step / 2.0 + 1e-12);
    }
}
