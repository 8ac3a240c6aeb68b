//! The shipped files load; bad values, unknown keys and non-finite numbers
//! are rejected with errors that name the file and the key.

use uam_config::{Airframe, BusKind, ConfigError, Mission, PlannerMode, Scenario};

fn bad(sets: &[&str]) -> ConfigError {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match Airframe::paper_with(&sets) {
        Ok(_) => panic!("{sets:?} was accepted"),
        Err(e) => e,
    }
}

#[test]
fn shipped_files_load_with_the_papers_values() {
    let a = Airframe::paper();
    assert_eq!(a.joint_count(), 4);
    assert_eq!(a.arm.joints[0].d_m, 0.077);
    assert_eq!(a.arm.joints[3].a_m, 0.126);
    assert_eq!(a.planner.k1, [1.1, 1.1, 1.1, 0.0, 0.5, 2.0]);
    assert_eq!(a.planner.mode, PlannerMode::Paper);
    assert_eq!(a.arm.bus.kind, BusKind::Dynamixel);
    let ids: Vec<u8> = a.arm.joints.iter().map(|j| j.servo_id()).collect();
    assert_eq!(ids, [1, 2, 3, 4]);
    let (lo, hi) = a.xi_bounds();
    assert_eq!(lo, [-0.5, -0.5, -0.2, -0.4, 0.0, -0.45, -0.3, -0.15]);
    assert_eq!(hi, [0.5, 0.5, 0.2, 0.4, 0.0, 0.45, 0.3, 0.15]);
    let s = Scenario::paper(Some(&a)).unwrap();
    assert_eq!(s.sim.target.start_s, 10.0);
    assert_eq!(s.mission.phases.grasp_tolerance_m, 0.02);
}

#[test]
fn broken_rules_name_file_key_and_rule() {
    let cases: &[(&[&str], &str, &str)] = &[
        (
            &["runtime.rt_priority=100"],
            "runtime.rt_priority",
            "must be in [0, 99]",
        ),
        (
            &["runtime.cpus=[1, 1]"],
            "runtime.cpus",
            "must be distinct CPU numbers",
        ),
        (&["runtime.cpus=[4096]"], "runtime.cpus", "below 1024"),
        (
            &["arm.joints[2].limit_rad=[1.0, 0.5]"],
            "arm.joints[2].limit_rad",
            "lower 1 > upper 0.5",
        ),
        (
            &["arm.joints[1].velocity_radps=[0.1, 0.5]"],
            "arm.joints[1].velocity_radps",
            "must contain 0",
        ),
        (
            &["arm.joints[0].direction=2"],
            "arm.joints[0].direction",
            "must be 1 or -1",
        ),
        (
            &["arm.joints[3].scale=0.0"],
            "arm.joints[3].scale",
            "must be > 0",
        ),
        (
            &["arm.joints[3].servo_id=1"],
            "arm.joints[3].servo_id",
            "also the id of arm.joints[0]",
        ),
        (
            &["arm.joints[2].mass_kg=-0.1"],
            "arm.joints[2].mass_kg",
            "must be >= 0",
        ),
        (
            &["arm.bus.zero_tick=5000"],
            "arm.bus.zero_tick",
            "must be < ticks_per_rev",
        ),
        (
            &["arm.bus.rate_hz=0"],
            "arm.bus.rate_hz",
            "must be in (0, 1000]",
        ),
        (
            &["body.velocity_mps[2]=[0.3, 0.2]"],
            "body.velocity_mps[2] (z)",
            "lower 0.3 > upper 0.2",
        ),
        (
            &["planner.hard_limit_gain=1.5"],
            "planner.hard_limit_gain",
            "must be in (0, 1]",
        ),
        (&["planner.k2=-1"], "planner.k2", "must be >= 0"),
        (&["mavlink.url=udp:nowhere"], "mavlink.url", "is not udpin:"),
        (
            &["mavlink.setpoint_rate_hz=2"],
            "mavlink.setpoint_rate_hz",
            "must be >= 10",
        ),
        (
            &["mavlink.odometry_rate_hz=20"],
            "mavlink.odometry_rate_hz",
            "must be >= 30",
        ),
        (
            &["mavlink.component_id=0"],
            "mavlink.component_id",
            "must be 1..=255",
        ),
        (
            &["timeouts.no_reference_ms=50"],
            "timeouts.no_reference_ms",
            "must be > timeouts.reference_ms",
        ),
        (&["estimator.gate_m=0"], "estimator.gate_m", "must be > 0"),
        (
            &["estimator.target_accel_noise_mps2=-0.1"],
            "estimator.target_accel_noise_mps2",
            "must be > 0",
        ),
        (
            &["arm.bus.ak.kp=900"],
            "arm.bus.ak.kp",
            "must be in [0, kp_max",
        ),
    ];
    assert!(cases.len() >= 8);
    for (sets, key, rule) in cases {
        let e = bad(sets);
        let msg = e.to_string();
        assert_eq!(e.key(), Some(*key), "{sets:?}: {msg}");
        assert!(msg.starts_with("airframes/paper-uam.toml: "), "{msg}");
        assert!(msg.contains(rule), "{sets:?}: `{msg}` lacks `{rule}`");
    }
}

#[test]
fn wrong_types_and_bad_enums_name_the_key() {
    let e = bad(&["arm.bus.kind=\"profibus\""]);
    assert_eq!(e.key(), Some("arm.bus.kind"), "{e}");
    assert!(e.to_string().contains("profibus"), "{e}");
    let e = bad(&["planner.mode=\"fastest\""]);
    assert_eq!(e.key(), Some("planner.mode"), "{e}");
    let e = bad(&["arm.bus.baud=\"fast\""]);
    assert_eq!(e.key(), Some("arm.bus.baud"), "{e}");
    let e = bad(&["mavlink.system_id=300"]);
    assert_eq!(e.key(), Some("mavlink.system_id"), "{e}");
}

#[test]
fn unknown_keys_are_rejected() {
    let e = bad(&["arm.bus.buad=57600"]);
    assert_eq!(e.key(), Some("arm.bus.buad"), "{e}");
    assert!(e.to_string().contains("unknown field `buad`"), "{e}");
    let text = uam_config::PAPER_AIRFRAME_TOML.replace("[planner]", "[planner]\nturbo = true");
    let e = Airframe::from_toml(&text, "x.toml", &[]).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("x.toml: planner.turbo: unknown field `turbo`"),
        "{e}"
    );
}

#[test]
fn non_finite_numbers_are_rejected() {
    for v in ["nan", "inf", "-inf"] {
        let e = bad(&[&format!("planner.k3={v}")]);
        assert_eq!(e.key(), Some("planner.k3"), "{e}");
        assert!(e.to_string().contains("must be finite"), "{e}");
    }
    let e = bad(&["arm.joints[1].limit_rad=[-1.0, nan]"]);
    assert_eq!(e.key(), Some("arm.joints[1].limit_rad[1]"), "{e}");
}

#[test]
fn overrides_apply_and_malformed_ones_are_errors() {
    let a = Airframe::paper_with(&[
        "planner.mode=hard-limits".into(),
        "arm.joints[1].limit_rad=[-1.0, 1.0]".into(),
        "mavlink.url=udpout:127.0.0.1:40000".into(),
        "arm.bus.kind=ak-slcan".into(),
    ])
    .unwrap();
    assert_eq!(a.planner.mode, PlannerMode::HardLimits);
    assert_eq!(a.arm.joints[1].limit_rad, [-1.0, 1.0]);
    assert_eq!(a.mavlink.url, "udpout:127.0.0.1:40000");
    assert_eq!(a.arm.bus.kind, BusKind::AkSlcan);
    for spec in [
        "no-equals",
        "arm.joints[9].mass_kg=1",
        "arm..bus=1",
        "name.x=1",
    ] {
        let e = Airframe::paper_with(&[spec.into()]).unwrap_err();
        assert!(matches!(e, ConfigError::Override { .. }), "{spec}: {e}");
    }
}

#[test]
fn syntax_errors_name_the_file_and_line() {
    let e = Airframe::from_toml("name = \n", "broken.toml", &[]).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("broken.toml: not valid TOML"), "{msg}");
    assert!(msg.contains("line 1"), "{msg}");
}

#[test]
fn scenario_is_checked_against_the_airframe() {
    let a = Airframe::paper();
    let text = uam_config::PAPER_SCENARIO_TOML.replace(
        "\nq_rad = [0.0, 0.02, 0.0, 0.0]",
        "\nq_rad = [0.0, 2.0, 0.0, 0.0]",
    );
    assert_ne!(text, uam_config::PAPER_SCENARIO_TOML);
    let e = Scenario::from_toml(&text, "s.toml", &[], Some(&a)).unwrap_err();
    assert_eq!(e.key(), Some("sim.initial.q_rad[1]"), "{e}");
    let e = Scenario::from_toml(
        uam_config::PAPER_SCENARIO_TOML,
        "s.toml",
        &["mission.phases.steady_rows=[\"x\", \"w\"]".into()],
        Some(&a),
    )
    .unwrap_err();
    assert_eq!(e.key(), Some("mission.phases.steady_rows[1]"), "{e}");
    let e = Scenario::from_toml(
        uam_config::PAPER_SCENARIO_TOML,
        "s.toml",
        &["sim.initial.q_rad=[0.0]".into()],
        Some(&a),
    )
    .unwrap_err();
    assert_eq!(e.key(), Some("sim.initial.q_rad"), "{e}");
    let e = Scenario::from_toml(
        uam_config::PAPER_SCENARIO_TOML,
        "s.toml",
        &["mission.preferred_q_rad=[0.0, 1.3, 0.0, 0.0]".into()],
        Some(&a),
    )
    .unwrap_err();
    assert_eq!(e.key(), Some("mission.preferred_q_rad[1]"), "{e}");
}

#[test]
fn the_mission_is_read_alone_and_its_errors_name_the_file_and_the_key() {
    let a = Airframe::paper();
    let s = Scenario::paper(Some(&a)).unwrap();
    assert_eq!(Mission::paper(Some(&a)).unwrap(), s.mission);
    // A broken simulator setting is none of the planner's business.
    let m = Mission::from_toml(
        uam_config::PAPER_SCENARIO_TOML,
        "s.toml",
        &["sim.plant.step_s=-1.0".into(), "sim.wind=3".into()],
        Some(&a),
    )
    .unwrap();
    assert_eq!(m, s.mission);
    // A broken mission setting is, by the file's own key.
    for (set, key) in [
        (
            "mission.phases.grasp_tolerance_m=0.0",
            "mission.phases.grasp_tolerance_m",
        ),
        ("mission.phases.dwell=1.0", "mission.phases.dwell"),
        ("mission.preferred_q_rad=[0.0]", "mission.preferred_q_rad"),
        (
            "mission.phases.grasp_offset_m=[0.0, nan, 0.0]",
            "mission.phases.grasp_offset_m[1]",
        ),
    ] {
        let e = Mission::from_toml(
            uam_config::PAPER_SCENARIO_TOML,
            "s.toml",
            &[set.into()],
            Some(&a),
        )
        .unwrap_err();
        assert_eq!(e.key(), Some(key), "{set}: {e}");
        assert!(e.to_string().starts_with(&format!("s.toml: {key}")), "{e}");
    }
    let e = Mission::from_toml(
        "name = \"x\"\n[sim]\nduration_s = 1.0\n",
        "s.toml",
        &[],
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains("missing table `[mission]`"), "{e}");
}

#[test]
fn a_scenario_of_the_old_layout_is_told_where_its_tables_went() {
    let old = "name = \"old\"\nduration_s = 5.0\n[phases]\nsteady_rows = [\"x\"]\n";
    for e in [
        Scenario::from_toml(old, "old.toml", &[], None).unwrap_err(),
        Mission::from_toml(old, "old.toml", &[], None)
            .map(|_| ())
            .unwrap_err(),
    ] {
        let msg = e.to_string();
        assert!(msg.starts_with("old.toml: "), "{msg}");
        assert!(
            msg.contains("moved: it is `sim.duration_s` now")
                || msg.contains("moved: it is `mission.phases` now"),
            "{msg}"
        );
    }
}

#[test]
fn shipped_files_never_let_the_companion_arm_or_take_offboard() {
    let a = Airframe::paper();
    assert!(!a.mavlink.request_offboard && !a.mavlink.request_arm);
    // Also spelled out in the file, so that nobody has to know the default.
    for key in ["request_offboard = false", "request_arm = false"] {
        assert!(uam_config::PAPER_AIRFRAME_TOML.contains(key), "{key}");
    }
    let s = Scenario::paper(Some(&a)).unwrap();
    assert_eq!(
        (s.sim.pilot.arm_at_s, s.sim.pilot.offboard_at_s),
        (0.5, 1.0)
    );
    assert_eq!(s.sim.pilot.takeover_at_s, None);
}

#[test]
fn the_removed_arm_key_is_refused_by_name() {
    let text = uam_config::PAPER_AIRFRAME_TOML.replace(
        "request_offboard = false",
        "request_offboard = false\narm = true",
    );
    let e = Airframe::from_toml(&text, "old.toml", &[]).unwrap_err();
    assert_eq!(e.key(), Some("mavlink.arm"), "{e}");
    let msg = e.to_string();
    assert!(msg.starts_with("old.toml: mavlink.arm: removed"), "{msg}");
    assert!(msg.contains("mavlink.request_arm"), "{msg}");
    // The same through an override.
    let e = bad(&["mavlink.arm=true"]);
    assert_eq!(e.key(), Some("mavlink.arm"), "{e}");
    // Arming without the companion's own OFFBOARD request is refused.
    let e = bad(&["mavlink.request_arm=true"]);
    assert_eq!(e.key(), Some("mavlink.request_arm"), "{e}");
    let a = Airframe::paper_with(&[
        "mavlink.request_offboard=true".into(),
        "mavlink.request_arm=true".into(),
    ])
    .unwrap();
    assert!(a.mavlink.request_offboard && a.mavlink.request_arm);
}

#[test]
fn pilot_section_defaults_and_rules() {
    let a = Airframe::paper();
    let text = uam_config::PAPER_SCENARIO_TOML;
    let s = Scenario::from_toml(
        text,
        "s.toml",
        &["sim.pilot.takeover_at_s=20.0".into()],
        Some(&a),
    )
    .unwrap();
    assert_eq!(s.sim.pilot.takeover_at_s, Some(20.0));
    // Without the section: the default pilot (arm 0.5 s, OFFBOARD 1.0 s).
    let cut = text.split("\n[sim.pilot]").next().unwrap();
    assert_ne!(cut, text);
    let s = Scenario::from_toml(cut, "s.toml", &[], Some(&a)).unwrap();
    assert_eq!(s.sim.pilot, uam_config::scenario::Pilot::default());
    for (set, key) in [
        ("sim.pilot.arm_at_s=-1.0", "sim.pilot.arm_at_s"),
        ("sim.pilot.offboard_at_s=-0.1", "sim.pilot.offboard_at_s"),
        ("sim.pilot.retry_s=0.0", "sim.pilot.retry_s"),
        ("sim.pilot.takeover_at_s=-2.0", "sim.pilot.takeover_at_s"),
        ("sim.pilot.rc=1", "sim.pilot.rc"),
    ] {
        let e = Scenario::from_toml(text, "s.toml", &[set.into()], Some(&a)).unwrap_err();
        assert_eq!(e.key(), Some(key), "{set}: {e}");
    }
}

#[test]
fn every_planner_mode_reads_by_the_name_its_status_carries() {
    for wire in uam_msgs::PlanMode::ALL {
        let a = Airframe::paper_with(&[format!("planner.mode={}", wire.name())])
            .unwrap_or_else(|e| panic!("{wire}: {e}"));
        assert_eq!(a.planner.mode.wire(), wire);
        assert_eq!(a.planner.mode.name(), wire.name());
    }
}

fn sets(s: &[&str]) -> Vec<String> {
    s.iter().map(|s| s.to_string()).collect()
}

const VRPN: &[&str] = &[
    "mocap.kind=vrpn",
    "mocap.host=127.0.0.1",
    "mocap.port=3883",
    "mocap.body=body",
    "mocap.target=target",
];

#[test]
fn the_mocap_section_defaults_to_none_and_takes_overrides() {
    use uam_config::{MocapKind, MocapUpAxis, VrpnMode};
    let a = Airframe::paper();
    assert_eq!(a.mocap.kind, MocapKind::None);
    assert_eq!(
        (a.mocap.port, a.mocap.command_port, a.mocap.data_port),
        (3883, 1510, 1511)
    );
    let a = Airframe::paper_with(&sets(VRPN)).unwrap();
    assert_eq!(a.mocap.kind, MocapKind::Vrpn);
    assert_eq!(a.mocap.host, "127.0.0.1");
    assert_eq!(
        (a.mocap.body.as_str(), a.mocap.target.as_str()),
        ("body", "target")
    );
    assert_eq!(a.mocap.vrpn_mode, VrpnMode::Tcp);
    let a = Airframe::paper_with(&sets(&[
        "mocap.kind=natnet",
        "mocap.host=motive.lab",
        "mocap.multicast=239.255.42.99",
        "mocap.up_axis=y",
        "mocap.world_offset_m=[1.0, 2.0, 0.0]",
        "mocap.world_yaw_deg=90",
        "mocap.latency_ms=2.5",
        "mocap.body=uam",
        "mocap.target=cup",
    ]))
    .unwrap();
    assert_eq!(a.mocap.up_axis, MocapUpAxis::Y);
    assert_eq!(a.mocap.world_offset_m, [1.0, 2.0, 0.0]);
    assert_eq!((a.mocap.world_yaw_deg, a.mocap.latency_ms), (90.0, 2.5));
}

#[test]
fn broken_mocap_rules_name_the_key() {
    let with = |extra: &[&str]| {
        let mut s: Vec<&str> = VRPN.to_vec();
        s.extend_from_slice(extra);
        bad(&s)
    };
    let cases: &[(&[&str], &str, &str)] = &[
        (
            &["mocap.host="],
            "mocap.host",
            "must name the vrpn server's host",
        ),
        (
            &["mocap.host=10.0.0.5:3883"],
            "mocap.host",
            "give the port in its own key",
        ),
        (&["mocap.body="], "mocap.body", "must name the rigid body"),
        (&["mocap.target=body"], "mocap.target", "is also mocap.body"),
        (&["mocap.port=0"], "mocap.port", "must be 1..=65535"),
        (&["mocap.latency_ms=-1"], "mocap.latency_ms", "must be >= 0"),
        (
            &["mocap.world_yaw_deg=400"],
            "mocap.world_yaw_deg",
            "must be in [-360, 360]",
        ),
        (
            &["mocap.kind=natnet", "mocap.multicast=10.0.0.1"],
            "mocap.multicast",
            "not an IPv4 multicast group",
        ),
    ];
    for (extra, key, rule) in cases {
        let e = with(extra);
        let msg = e.to_string();
        assert_eq!(e.key(), Some(*key), "{extra:?}: {msg}");
        assert!(msg.contains(rule), "{extra:?}: `{msg}` lacks `{rule}`");
    }
    // Schema errors name the key as the file spells it.
    for (extra, key, text) in [
        (&["mocap.kind=vicon"][..], "mocap.kind", "vicon"),
        (&["mocap.up_axis=x"][..], "mocap.up_axis", "unknown variant"),
        (&["mocap.port=70000"][..], "mocap.port", "70000"),
        (
            &["mocap.vrpn_mode=carrier-pigeon"][..],
            "mocap.vrpn_mode",
            "carrier-pigeon",
        ),
        (&["mocap.hots=x"][..], "mocap.hots", "unknown field"),
    ] {
        let e = with(extra);
        assert_eq!(e.key(), Some(key), "{extra:?}: {e}");
        assert!(e.to_string().contains(text), "{e}");
    }
    // With kind = "none" the connection keys are not needed.
    assert!(Airframe::paper_with(&sets(&["mocap.kind=none", "mocap.body="])).is_ok());
}

#[test]
fn the_zenoh_section_defaults_to_the_telemetry_set_and_its_errors_name_the_key() {
    use uam_config::{Zenoh, ZenohMode};
    let a = Airframe::paper();
    assert_eq!(a.zenoh, Zenoh::default());
    assert_eq!(a.zenoh.mode, ZenohMode::Peer);
    assert_eq!(
        a.zenoh.publish,
        [
            "state",
            "plan/status",
            "health/*",
            "trace/hops",
            "autopilot/state"
        ]
    );
    assert!(a.zenoh.subscribe.is_empty());
    let ok = Airframe::paper_with(&sets(&[
        "zenoh.mode=client",
        r#"zenoh.connect=["tcp/10.0.0.1:7447"]"#,
        r#"zenoh.subscribe=["uav2/state", "*/health/*"]"#,
        "zenoh.vehicle=uav1",
    ]))
    .unwrap();
    assert_eq!(ok.zenoh.mode, ZenohMode::Client);
    let cases: &[(&[&str], &str, &str)] = &[
        (&["zenoh.vehicle=\"a/b\""], "zenoh.vehicle", "key chunk"),
        (&["zenoh.mode=client"], "zenoh.connect", "router"),
        (
            &[r#"zenoh.connect=["7447"]"#],
            "zenoh.connect[0]",
            "endpoint",
        ),
        (&[r#"zenoh.listen=["tcp/"]"#], "zenoh.listen[0]", "endpoint"),
        (&["zenoh.max_age_ms=0.0"], "zenoh.max_age_ms", "(0, 60000]"),
        (
            &[r#"zenoh.publish=["state", "stat"]"#],
            "zenoh.publish[1]",
            "`stat`",
        ),
        (
            &[r#"zenoh.subscribe=["state"]"#],
            "zenoh.subscribe[0]",
            "<vehicle>/<topic>",
        ),
        (
            &[r#"zenoh.subscribe=["uav2/plan/body_velocity"]"#],
            "zenoh.subscribe[0]",
            "never cross inbound",
        ),
        (
            &[r#"zenoh.subscribe=["*/plan/*"]"#],
            "zenoh.subscribe[0]",
            "plan/*",
        ),
        (
            &[r#"zenoh.subscribe=["uav2/sim/clock"]"#],
            "zenoh.subscribe[0]",
            "sim/*",
        ),
        (
            &[r#"zenoh.subscribe=["uam/state"]"#],
            "zenoh.subscribe[0]",
            "this vehicle",
        ),
        (
            &[r#"zenoh.subscribe=["uav2/nope"]"#],
            "zenoh.subscribe[0]",
            "no topic",
        ),
    ];
    for (set, key, rule) in cases {
        let e = bad(set);
        assert_eq!(e.key(), Some(*key), "{set:?}: {e}");
        assert!(e.to_string().contains(rule), "{set:?}: {e}");
    }
    assert_eq!(Zenoh::inbound_refusal("state"), None);
    assert!(Zenoh::inbound_refusal("plan/gripper").is_some());
}

/// An override as `--set` gives it (`CommonArgs::load_airframe` passes its
/// `--set` list to `Airframe::paper_with`, or to `Airframe::load` with a file).
fn out_of_envelope(set: &str) -> (String, String, f64) {
    match bad(&[set]) {
        ConfigError::OutOfEnvelope {
            key, limit, value, ..
        } => (key, limit.to_string(), value),
        e => panic!("{set}: not an envelope error: {e}"),
    }
}

#[test]
fn values_beyond_the_physical_envelope_are_refused_naming_the_key_and_the_limit() {
    let cases = [
        (
            "body.velocity_mps=[[-30, 30], [-30, 30], [-1, 1]]",
            "body.velocity_mps[0]",
            "[-1, 1] m/s",
        ),
        (
            "body.velocity_mps[1]=[-0.5, 30]",
            "body.velocity_mps[1]",
            "[-1, 1] m/s",
        ),
        (
            "body.velocity_mps[2]=[-1, 0.2]",
            "body.velocity_mps[2]",
            "[-0.5, 0.5] m/s",
        ),
        ("timeouts.mocap_ms=1e9", "timeouts.mocap_ms", "[0, 250] ms"),
        (
            "timeouts.reference_ms=300",
            "timeouts.reference_ms",
            "[0, 250] ms",
        ),
        (
            "body.yaw_rate_radps=[-6, 6]",
            "body.yaw_rate_radps",
            "[-1, 1] rad/s",
        ),
        (
            "arm.joints[2].velocity_radps=[-10, 10]",
            "arm.joints[2].velocity_radps",
            "[-2, 2] rad/s",
        ),
        (
            "arm.joints[1].limit_rad=[-7, 7]",
            "arm.joints[1].limit_rad",
            "[-3.141592653589793, 3.141592653589793] rad",
        ),
        ("rates.mocap_hz=5000", "rates.mocap_hz", "[30, 1000] Hz"),
        ("planner.k1[2]=50", "planner.k1[2]", "[0, 5] 1/s"),
        (
            "planner.period_s=0.0001",
            "planner.period_s",
            "[0.001, 0.05] s",
        ),
    ];
    for (set, key, limit) in cases {
        let (k, l, _) = out_of_envelope(set);
        assert_eq!((k.as_str(), l.as_str()), (key, limit), "{set}");
        let msg = bad(&[set]).to_string();
        assert!(
            msg.starts_with(&format!("airframes/paper-uam.toml: {key}: ")),
            "{msg}"
        );
        assert!(
            msg.contains(limit) && msg.contains("physical envelope"),
            "{msg}"
        );
    }
    let (_, _, v) = out_of_envelope("timeouts.mocap_ms=1e9");
    assert_eq!(v, 1e9);
    assert!(
        bad(&["timeouts.mocap_ms=1e9"])
            .to_string()
            .contains("uam_msgs::envelope::MOCAP_TIMEOUT_MS"),
    );
    // The same through a file of one's own, and in the file itself.
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("wide.toml");
    std::fs::write(&path, uam_config::PAPER_AIRFRAME_TOML).expect("write");
    let e = Airframe::load(&path, &["timeouts.mocap_ms=1e9".into()]).unwrap_err();
    assert_eq!(e.key(), Some("timeouts.mocap_ms"), "{e}");
    let wide = uam_config::PAPER_AIRFRAME_TOML.replace(
        "velocity_mps = [[-0.5, 0.5], [-0.5, 0.5], [-0.2, 0.2]]",
        "velocity_mps = [[-0.5, 0.5], [-30.0, 30.0], [-0.2, 0.2]]",
    );
    let e = Airframe::from_toml(&wide, "wide.toml", &[]).unwrap_err();
    assert!(matches!(e, ConfigError::OutOfEnvelope { .. }), "{e}");
    assert_eq!(e.key(), Some("body.velocity_mps[1]"), "{e}");
}

#[test]
fn the_shipped_airframe_is_inside_the_envelope_and_every_value_at_a_limit_passes() {
    use uam_msgs::envelope::{self as env, Limit};
    let a = Airframe::paper();
    for (i, b) in a.body.velocity_mps.iter().enumerate() {
        assert!(b.iter().all(|v| env::body_velocity_mps(i).contains(*v)));
    }
    assert!(env::MOCAP_TIMEOUT_MS.contains(a.timeouts.mocap_ms));
    // (key, limit, is the key a [lower, upper] pair, may the value be the limit's min)
    let cases: &[(&str, Limit, bool, bool)] = &[
        (
            "body.velocity_mps[0]",
            env::BODY_HORIZONTAL_VELOCITY_MPS,
            true,
            true,
        ),
        (
            "body.velocity_mps[1]",
            env::BODY_HORIZONTAL_VELOCITY_MPS,
            true,
            true,
        ),
        (
            "body.velocity_mps[2]",
            env::BODY_VERTICAL_VELOCITY_MPS,
            true,
            true,
        ),
        ("body.yaw_rate_radps", env::BODY_YAW_RATE_RADPS, true, true),
        (
            "arm.joints[1].velocity_radps",
            env::JOINT_VELOCITY_RADPS,
            true,
            true,
        ),
        (
            "arm.joints[3].limit_rad",
            env::JOINT_POSITION_RAD,
            true,
            true,
        ),
        ("rates.mocap_hz", env::MOCAP_RATE_HZ, false, true),
        (
            "rates.joint_state_hz",
            env::JOINT_STATE_RATE_HZ,
            false,
            true,
        ),
        ("rates.autopilot_hz", env::AUTOPILOT_RATE_HZ, false, true),
        (
            "mavlink.setpoint_rate_hz",
            env::SETPOINT_RATE_HZ,
            false,
            true,
        ),
        ("timeouts.mocap_ms", env::MOCAP_TIMEOUT_MS, false, false),
        (
            "timeouts.joint_state_ms",
            env::JOINT_STATE_TIMEOUT_MS,
            false,
            false,
        ),
        (
            "timeouts.autopilot_ms",
            env::AUTOPILOT_TIMEOUT_MS,
            false,
            false,
        ),
        ("timeouts.state_ms", env::STATE_TIMEOUT_MS, false, false),
        (
            "timeouts.reference_ms",
            env::REFERENCE_TIMEOUT_MS,
            false,
            false,
        ),
        (
            "timeouts.no_reference_ms",
            env::NO_REFERENCE_TIMEOUT_MS,
            false,
            false,
        ),
        (
            "timeouts.heartbeat_ms",
            env::HEARTBEAT_TIMEOUT_MS,
            false,
            false,
        ),
        (
            "timeouts.service_health_ms",
            env::SERVICE_HEALTH_TIMEOUT_MS,
            false,
            false,
        ),
        ("planner.k1[0]", env::TASK_GAIN_K1, false, true),
        ("planner.k1[5]", env::TASK_GAIN_K1, false, true),
        ("planner.k2", env::TASK_GAIN_K2, false, true),
        ("planner.k3", env::TASK_GAIN_K3, false, true),
        (
            "planner.hard_limit_gain",
            env::HARD_LIMIT_GAIN,
            false,
            false,
        ),
        ("planner.regularization", env::REGULARIZATION, false, true),
        ("planner.period_s", env::PLANNER_PERIOD_S, false, true),
    ];
    for &(key, l, pair, min_ok) in cases {
        let (lo, hi) = (l.min, l.max);
        let at = |lo: f64, hi: f64| {
            if pair {
                format!("{key}=[{lo:?}, {hi:?}]")
            } else {
                format!("{key}={hi:?}")
            }
        };
        let ok = |set: String| {
            if let Err(e) = Airframe::paper_with(std::slice::from_ref(&set)) {
                panic!("{set}: at the limit {l}, refused: {e}");
            }
        };
        ok(at(lo, hi));
        if min_ok && !pair {
            ok(format!("{key}={lo:?}"));
        }
        let beyond = at(lo, hi.next_up());
        if key == "planner.hard_limit_gain" {
            // The older rule of the same limit speaks first.
            let e = bad(&[&beyond]);
            assert_eq!(e.key(), Some(key), "{e}");
            assert!(e.to_string().contains("must be in (0, 1]"), "{e}");
        } else {
            let (k, limit, _) = out_of_envelope(&beyond);
            assert_eq!((k.as_str(), limit), (key, l.to_string()));
        }
        if pair {
            let (k, _, _) = out_of_envelope(&at(lo.next_down(), hi));
            assert_eq!(k, key);
        } else if min_ok {
            let e = bad(&[&format!("{key}={:?}", lo.next_down())]);
            assert_eq!(e.key(), Some(key), "{e}");
        }
    }
}

#[test]
fn the_shipped_airframe_requires_mavlink_signing() {
    let a = Airframe::paper();
    assert_eq!(
        a.mavlink.signing_key_file.as_deref(),
        Some("/etc/uam/mavlink.key")
    );
    assert!(!a.mavlink.allow_unsigned_serial);
    // Without the key, a UDP link is refused, naming the key.
    let unsigned =
        uam_config::PAPER_AIRFRAME_TOML.replace("signing_key_file = \"/etc/uam/mavlink.key\"", "");
    for url in ["udpin:0.0.0.0:14540", "udpout:127.0.0.1:14540"] {
        let e =
            Airframe::from_toml(&unsigned, "a.toml", &[format!("mavlink.url={url}")]).unwrap_err();
        assert_eq!(e.key(), Some("mavlink.signing_key_file"), "{e}");
        assert!(e.to_string().contains("must be signed"), "{e}");
        // Opting out is for a serial link only.
        let e = Airframe::from_toml(
            &unsigned,
            "a.toml",
            &[
                format!("mavlink.url={url}"),
                "mavlink.allow_unsigned_serial=true".into(),
            ],
        )
        .unwrap_err();
        assert_eq!(e.key(), Some("mavlink.allow_unsigned_serial"), "{e}");
    }
    // A serial link without a key needs the explicit opt-out.
    let serial = "mavlink.url=serial:/dev/ttyS1:921600".to_string();
    let e = Airframe::from_toml(&unsigned, "a.toml", std::slice::from_ref(&serial)).unwrap_err();
    assert_eq!(e.key(), Some("mavlink.signing_key_file"), "{e}");
    let a = Airframe::from_toml(
        &unsigned,
        "a.toml",
        &[serial, "mavlink.allow_unsigned_serial=true".into()],
    )
    .unwrap();
    assert!(a.mavlink.allow_unsigned_serial && a.mavlink.signing_key_file.is_none());
    // Both at once is ambiguous; an empty path is no key.
    let e = bad(&[
        "mavlink.url=serial:/dev/ttyS1:921600",
        "mavlink.allow_unsigned_serial=true",
    ]);
    assert_eq!(e.key(), Some("mavlink.allow_unsigned_serial"), "{e}");
    let e = bad(&["mavlink.signing_key_file="]);
    assert_eq!(e.key(), Some("mavlink.signing_key_file"), "{e}");
}
