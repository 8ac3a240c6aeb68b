//! Rules a loaded configuration must follow.

use crate::ConfigError;
use crate::airframe::{Airframe, BusKind, Mocap, MocapKind, Recorder, Zenoh, ZenohMode};
use crate::mission::{EE_ROWS, Mission};
use crate::scenario::{Scenario, Sim};
use uam_msgs::envelope::{self, Limit};

/// `arm.gripper`: a Dynamixel servo of its own, angles within one turn of
/// the zero tick, a current limit the XM430 accepts, a hold margin inside
/// the jaws' travel. (On an AK bus the table is not used: see
/// [`crate::bus::gripper_config`].)
fn check_gripper(c: &mut Checker<'_>, a: &Airframe, g: &crate::airframe::Gripper) {
    let id = g.servo_id;
    c.rule((1..=252).contains(&id), "arm.gripper.servo_id", || {
        format!("Dynamixel ids are 1..=252, got {id}")
    });
    if let Some(j) = a.arm.joints.iter().position(|j| j.servo_id() == id) {
        c.rule(false, "arm.gripper.servo_id", || {
            format!("{id} is also the id of arm.joints[{j}]")
        });
    }
    let half_turn = std::f64::consts::PI;
    for (v, key) in [
        (g.open_rad, "arm.gripper.open_rad"),
        (g.closed_rad, "arm.gripper.closed_rad"),
    ] {
        c.rule(v.is_finite() && v.abs() < half_turn, key, || {
            format!("must be within (-pi, pi) of the zero tick, got {v}")
        });
    }
    let travel = (g.closed_rad - g.open_rad).abs();
    c.rule(travel > 0.0, "arm.gripper.closed_rad", || {
        "must differ from arm.gripper.open_rad".into()
    });
    c.rule(
        g.current_limit_ma > 0.0 && g.current_limit_ma <= 3209.0,
        "arm.gripper.current_limit_ma",
        || {
            format!(
                "must be in (0, 3209] mA (the XM430's Current Limit), got {}",
                g.current_limit_ma
            )
        },
    );
    c.rule(
        g.hold_margin_rad > 0.0 && g.hold_margin_rad < travel,
        "arm.gripper.hold_margin_rad",
        || {
            format!(
                "must be in (0, {travel}) (the jaws' travel), got {}",
                g.hold_margin_rad
            )
        },
    );
    c.rule(
        g.hold_current_fraction > 0.0 && g.hold_current_fraction <= 1.0,
        "arm.gripper.hold_current_fraction",
        || format!("must be in (0, 1], got {}", g.hold_current_fraction),
    );
}

/// Collects the first broken rule with its key.
pub(crate) struct Checker<'a> {
    file: &'a str,
    first: Option<ConfigError>,
}

impl<'a> Checker<'a> {
    pub(crate) fn new(file: &'a str) -> Self {
        Checker { file, first: None }
    }

    /// Records `rule` against `key` unless `ok`.
    pub(crate) fn rule(&mut self, ok: bool, key: impl Into<String>, rule: impl FnOnce() -> String) {
        if !ok && self.first.is_none() {
            self.first = Some(ConfigError::Invalid {
                file: self.file.to_string(),
                key: key.into(),
                rule: rule(),
            });
        }
    }

    /// Records `v` against `key` unless `limit` (the envelope constant
    /// `name`) contains it.
    fn within(&mut self, v: f64, limit: Limit, name: &'static str, key: impl Into<String>) {
        if !limit.contains(v) && self.first.is_none() {
            self.first = Some(ConfigError::OutOfEnvelope {
                file: self.file.to_string(),
                key: key.into(),
                value: v,
                limit,
                name,
            });
        }
    }

    fn positive(&mut self, v: f64, key: impl Into<String>) {
        self.rule(v > 0.0, key, || format!("must be > 0, got {v}"));
    }

    fn non_negative(&mut self, v: f64, key: impl Into<String>) {
        self.rule(v >= 0.0, key, || format!("must be >= 0, got {v}"));
    }

    fn range(&mut self, r: [f64; 2], key: impl Into<String>) {
        self.rule(r[0] <= r[1], key, || {
            format!("lower {} > upper {}", r[0], r[1])
        });
    }

    fn bound_around_zero(&mut self, r: [f64; 2], key: impl Into<String>) {
        let key = key.into();
        self.range(r, key.clone());
        self.rule(r[0] <= 0.0 && 0.0 <= r[1], key, || {
            format!(
                "bounds [{}, {}] must contain 0 (holding still must be allowed)",
                r[0], r[1]
            )
        });
    }

    pub(crate) fn finish(self) -> Result<(), ConfigError> {
        self.first.map_or(Ok(()), Err)
    }
}

pub(crate) fn airframe(a: &Airframe, file: &str) -> Result<(), ConfigError> {
    let mut c = Checker::new(file);
    let n = a.arm.joints.len();
    c.rule(n >= 1, "arm.joints", || {
        "at least one joint is needed".into()
    });
    c.rule(n <= uam_msgs::MAX_JOINTS, "arm.joints", || {
        format!("{n} joints, at most {} are supported", uam_msgs::MAX_JOINTS)
    });
    let mut total_mass = 0.0;
    for (i, j) in a.arm.joints.iter().enumerate() {
        let k = |f: &str| format!("arm.joints[{i}].{f}");
        c.range(j.limit_rad, k("limit_rad"));
        c.bound_around_zero(j.velocity_radps, k("velocity_radps"));
        c.non_negative(j.mass_kg, k("mass_kg"));
        c.rule(
            j.direction == 1 || j.direction == -1,
            k("direction"),
            || format!("must be 1 or -1, got {}", j.direction),
        );
        c.positive(j.scale, k("scale"));
        let id = j.servo_id();
        c.rule(id != 0, k("servo_id"), || "must be > 0".into());
        if a.arm.bus.kind == BusKind::Dynamixel {
            c.rule(id <= 252, k("servo_id"), || {
                format!("Dynamixel ids are 1..=252, got {id}")
            });
        }
        if let Some(dup) = a.arm.joints[..i].iter().position(|o| o.servo_id() == id) {
            c.rule(false, k("servo_id"), || {
                format!("{id} is also the id of arm.joints[{dup}]")
            });
        }
        total_mass += j.mass_kg;
    }
    c.rule(total_mass > 0.0, "arm.joints", || {
        "the links' total mass must be > 0".into()
    });
    let b = &a.arm.bus;
    c.rule(!b.device.trim().is_empty(), "arm.bus.device", || {
        "must not be empty".into()
    });
    c.rule(b.baud > 0, "arm.bus.baud", || "must be > 0".into());
    c.rule(
        b.rate_hz > 0.0 && b.rate_hz <= 1000.0,
        "arm.bus.rate_hz",
        || format!("must be in (0, 1000], got {}", b.rate_hz),
    );
    c.rule(b.ticks_per_rev > 0, "arm.bus.ticks_per_rev", || {
        "must be > 0".into()
    });
    c.rule(b.zero_tick < b.ticks_per_rev, "arm.bus.zero_tick", || {
        format!(
            "{} must be < ticks_per_rev {}",
            b.zero_tick, b.ticks_per_rev
        )
    });
    c.positive(b.timeout_ms, "arm.bus.timeout_ms");
    let ak = &b.ak;
    for (v, key) in [
        (ak.p_max_rad, "arm.bus.ak.p_max_rad"),
        (ak.v_max_radps, "arm.bus.ak.v_max_radps"),
        (ak.t_max_nm, "arm.bus.ak.t_max_nm"),
        (ak.kp_max, "arm.bus.ak.kp_max"),
        (ak.kd_max, "arm.bus.ak.kd_max"),
    ] {
        c.positive(v, key);
    }
    c.rule((0.0..=ak.kp_max).contains(&ak.kp), "arm.bus.ak.kp", || {
        format!("{} must be in [0, kp_max {}]", ak.kp, ak.kp_max)
    });
    c.rule((0.0..=ak.kd_max).contains(&ak.kd), "arm.bus.ak.kd", || {
        format!("{} must be in [0, kd_max {}]", ak.kd, ak.kd_max)
    });
    c.rule(ak.master_id < 0x800, "arm.bus.ak.master_id", || {
        format!("{} is not an 11-bit CAN id", ak.master_id)
    });
    if let Some(g) = &a.arm.gripper {
        check_gripper(&mut c, a, g);
    }
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        c.bound_around_zero(
            a.body.velocity_mps[i],
            format!("body.velocity_mps[{i}] ({axis})"),
        );
    }
    c.bound_around_zero(a.body.yaw_rate_radps, "body.yaw_rate_radps");
    let p = &a.planner;
    for (i, k) in p.k1.iter().enumerate() {
        c.non_negative(*k, format!("planner.k1[{i}]"));
    }
    c.non_negative(p.k2, "planner.k2");
    c.non_negative(p.k3, "planner.k3");
    c.non_negative(p.regularization, "planner.regularization");
    for (i, w) in p.weights.iter().enumerate() {
        c.positive(*w, format!("planner.weights[{i}]"));
    }
    c.rule(
        p.hard_limit_gain > 0.0 && p.hard_limit_gain <= 1.0,
        "planner.hard_limit_gain",
        || format!("must be in (0, 1], got {}", p.hard_limit_gain),
    );
    c.positive(p.period_s, "planner.period_s");
    c.non_negative(p.cog_damping_m2, "planner.cog_damping_m2");
    let e = &a.estimator;
    c.positive(e.mocap_noise_m, "estimator.mocap_noise_m");
    c.positive(e.mocap_yaw_noise_rad, "estimator.mocap_yaw_noise_rad");
    c.positive(e.accel_noise_mps2, "estimator.accel_noise_mps2");
    c.positive(
        e.target_accel_noise_mps2,
        "estimator.target_accel_noise_mps2",
    );
    c.positive(e.yaw_accel_noise_radps2, "estimator.yaw_accel_noise_radps2");
    c.positive(e.gate_m, "estimator.gate_m");
    c.rule(
        e.reset_after_outliers >= 1,
        "estimator.reset_after_outliers",
        || "must be >= 1".into(),
    );
    let m = &a.mavlink;
    let scheme = m.url.split(':').next().unwrap_or("");
    c.rule(
        ["udpin", "udpout", "udpbcast", "tcpin", "tcpout", "serial"].contains(&scheme)
            && m.url.matches(':').count() >= 2,
        "mavlink.url",
        || {
            format!(
                "`{}` is not udpin:/udpout:/udpbcast:/tcpin:/tcpout:HOST:PORT or serial:DEV:BAUD",
                m.url
            )
        },
    );
    c.rule(m.system_id != 0, "mavlink.system_id", || {
        "must be 1..=255".into()
    });
    c.rule(m.component_id != 0, "mavlink.component_id", || {
        "must be 1..=255".into()
    });
    c.rule(
        m.setpoint_rate_hz >= 10.0,
        "mavlink.setpoint_rate_hz",
        || {
            format!(
                "PX4 offboard needs a steady stream: must be >= 10, got {}",
                m.setpoint_rate_hz
            )
        },
    );
    c.positive(m.telemetry_rate_hz, "mavlink.telemetry_rate_hz");
    c.rule(
        m.odometry_rate_hz >= 30.0,
        "mavlink.odometry_rate_hz",
        || {
            format!(
                "PX4's EKF2 wants external vision at 30-50 Hz: must be >= 30, got {}",
                m.odometry_rate_hz
            )
        },
    );
    c.rule(
        !m.request_arm || m.request_offboard,
        "mavlink.request_arm",
        || "the companion arms only after its own OFFBOARD request: needs mavlink.request_offboard = true".into(),
    );
    c.positive(m.link_timeout_ms, "mavlink.link_timeout_ms");
    let serial = scheme == "serial";
    match (&m.signing_key_file, m.allow_unsigned_serial) {
        (Some(f), _) if f.trim().is_empty() => c.rule(false, "mavlink.signing_key_file", || {
            "is empty: give the path of the 0600 key file".into()
        }),
        (Some(_), true) => c.rule(false, "mavlink.allow_unsigned_serial", || {
            "is set together with mavlink.signing_key_file: choose one".into()
        }),
        (None, false) => c.rule(false, "mavlink.signing_key_file", || {
            if serial {
                "is required: the link to the autopilot must be signed (MAVLink 2 signing), \
                 or, on a serial link whose wire is the trust boundary, set \
                 mavlink.allow_unsigned_serial = true"
                    .into()
            } else {
                format!(
                    "is required: a {scheme} link to the autopilot must be signed \
                     (MAVLink 2 signing); unsigned is allowed on a serial link only"
                )
            }
        }),
        (None, true) => c.rule(serial, "mavlink.allow_unsigned_serial", || {
            format!(
                "allows an unsigned serial link only, but mavlink.url is {}",
                m.url
            )
        }),
        (Some(_), false) => {}
    }
    let r = &a.rates;
    for (v, key) in [
        (r.mocap_hz, "rates.mocap_hz"),
        (r.joint_state_hz, "rates.joint_state_hz"),
        (r.autopilot_hz, "rates.autopilot_hz"),
        (r.health_hz, "rates.health_hz"),
        (r.gripper_hz, "rates.gripper_hz"),
        (r.sim_clock_hz, "rates.sim_clock_hz"),
    ] {
        c.positive(v, key);
    }
    let t = &a.timeouts;
    for (v, key) in [
        (t.mocap_ms, "timeouts.mocap_ms"),
        (t.joint_state_ms, "timeouts.joint_state_ms"),
        (t.autopilot_ms, "timeouts.autopilot_ms"),
        (t.state_ms, "timeouts.state_ms"),
        (t.reference_ms, "timeouts.reference_ms"),
        (t.heartbeat_ms, "timeouts.heartbeat_ms"),
        (t.service_health_ms, "timeouts.service_health_ms"),
    ] {
        c.positive(v, key);
    }
    c.rule(
        t.no_reference_ms > t.reference_ms,
        "timeouts.no_reference_ms",
        || {
            format!(
                "{} must be > timeouts.reference_ms {}",
                t.no_reference_ms, t.reference_ms
            )
        },
    );
    check_mocap(&mut c, &a.mocap);
    check_recorder(&mut c, &a.recorder);
    c.rule(a.runtime.spin_us <= 5000, "runtime.spin_us", || {
        format!("must be in [0, 5000] µs, got {}", a.runtime.spin_us)
    });
    c.rule(a.runtime.rt_priority <= 99, "runtime.rt_priority", || {
        format!(
            "must be in [0, 99] (0: the normal scheduler), got {}",
            a.runtime.rt_priority
        )
    });
    let cpus = &a.runtime.cpus;
    c.rule(
        cpus.iter().all(|&n| n < 1024)
            && cpus.iter().enumerate().all(|(i, n)| !cpus[..i].contains(n)),
        "runtime.cpus",
        || format!("must be distinct CPU numbers below 1024 ([]: all CPUs), got {cpus:?}"),
    );
    check_zenoh(&mut c, &a.zenoh);
    check_envelope(&mut c, a);
    c.finish()
}

/// Records a value beyond the envelope limit `$limit` (a constant of
/// [`uam_msgs::envelope`], named in the error) against `$key`.
macro_rules! within {
    ($c:expr, $v:expr, $limit:ident, $key:expr) => {
        $c.within($v, envelope::$limit, stringify!($limit), $key)
    };
}

/// The fixed physical envelope ([`uam_msgs::envelope`]): checked after
/// the other rules, so that a value both malformed and out of the
/// envelope gets the more specific message.
fn check_envelope(c: &mut Checker<'_>, a: &Airframe) {
    for (i, b) in a.body.velocity_mps.iter().enumerate() {
        let key = format!("body.velocity_mps[{i}]");
        for v in b {
            let name = if i < 2 {
                "BODY_HORIZONTAL_VELOCITY_MPS"
            } else {
                "BODY_VERTICAL_VELOCITY_MPS"
            };
            c.within(*v, envelope::body_velocity_mps(i), name, key.clone());
        }
    }
    for v in a.body.yaw_rate_radps {
        within!(c, v, BODY_YAW_RATE_RADPS, "body.yaw_rate_radps");
    }
    for (i, j) in a.arm.joints.iter().enumerate() {
        for v in j.velocity_radps {
            let key = format!("arm.joints[{i}].velocity_radps");
            within!(c, v, JOINT_VELOCITY_RADPS, key);
        }
        for v in j.limit_rad {
            within!(
                c,
                v,
                JOINT_POSITION_RAD,
                format!("arm.joints[{i}].limit_rad")
            );
        }
    }
    let r = &a.rates;
    within!(c, r.mocap_hz, MOCAP_RATE_HZ, "rates.mocap_hz");
    within!(
        c,
        r.joint_state_hz,
        JOINT_STATE_RATE_HZ,
        "rates.joint_state_hz"
    );
    within!(c, r.autopilot_hz, AUTOPILOT_RATE_HZ, "rates.autopilot_hz");
    let sp = a.mavlink.setpoint_rate_hz;
    within!(c, sp, SETPOINT_RATE_HZ, "mavlink.setpoint_rate_hz");
    let t = &a.timeouts;
    within!(c, t.mocap_ms, MOCAP_TIMEOUT_MS, "timeouts.mocap_ms");
    let js = t.joint_state_ms;
    within!(c, js, JOINT_STATE_TIMEOUT_MS, "timeouts.joint_state_ms");
    within!(
        c,
        t.autopilot_ms,
        AUTOPILOT_TIMEOUT_MS,
        "timeouts.autopilot_ms"
    );
    within!(c, t.state_ms, STATE_TIMEOUT_MS, "timeouts.state_ms");
    within!(
        c,
        t.reference_ms,
        REFERENCE_TIMEOUT_MS,
        "timeouts.reference_ms"
    );
    let nr = t.no_reference_ms;
    within!(c, nr, NO_REFERENCE_TIMEOUT_MS, "timeouts.no_reference_ms");
    within!(
        c,
        t.heartbeat_ms,
        HEARTBEAT_TIMEOUT_MS,
        "timeouts.heartbeat_ms"
    );
    let sh = t.service_health_ms;
    within!(
        c,
        sh,
        SERVICE_HEALTH_TIMEOUT_MS,
        "timeouts.service_health_ms"
    );
    let p = &a.planner;
    for (i, k) in p.k1.iter().enumerate() {
        within!(c, *k, TASK_GAIN_K1, format!("planner.k1[{i}]"));
    }
    within!(c, p.k2, TASK_GAIN_K2, "planner.k2");
    within!(c, p.k3, TASK_GAIN_K3, "planner.k3");
    within!(
        c,
        p.hard_limit_gain,
        HARD_LIMIT_GAIN,
        "planner.hard_limit_gain"
    );
    within!(
        c,
        p.regularization,
        REGULARIZATION,
        "planner.regularization"
    );
    within!(c, p.period_s, PLANNER_PERIOD_S, "planner.period_s");
}

fn check_recorder(c: &mut Checker<'_>, r: &Recorder) {
    c.rule(!r.dir.trim().is_empty(), "recorder.dir", || {
        "must name a folder".into()
    });
    c.rule(
        r.chunk_ms > 0.0 && r.chunk_ms <= 1000.0,
        "recorder.chunk_ms",
        || format!("must be in (0, 1000], got {}", r.chunk_ms),
    );
    c.positive(r.split_mb, "recorder.split_mb");
    c.positive(r.split_s, "recorder.split_s");
    c.rule(r.budget_mb >= r.split_mb, "recorder.budget_mb", || {
        format!(
            "{} must be >= recorder.split_mb {}",
            r.budget_mb, r.split_mb
        )
    });
    c.non_negative(r.min_free_mb, "recorder.min_free_mb");
    for (i, t) in r.topics.iter().enumerate() {
        c.rule(
            !t.trim().is_empty(),
            format!("recorder.topics[{i}]"),
            || "must name a topic".into(),
        );
    }
}

/// A name usable as one chunk of a Zenoh key expression.
fn key_chunk(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_' || ch == '.')
}

fn check_zenoh(c: &mut Checker<'_>, z: &Zenoh) {
    c.rule(key_chunk(&z.vehicle), "zenoh.vehicle", || {
        format!(
            "{:?} must be a name of letters, digits, '-', '_' or '.' (it is a key chunk of uam/<vehicle>/<topic>)",
            z.vehicle
        )
    });
    for (key, list) in [("zenoh.connect", &z.connect), ("zenoh.listen", &z.listen)] {
        for (i, e) in list.iter().enumerate() {
            c.rule(
                e.split_once('/')
                    .is_some_and(|(p, a)| !p.is_empty() && !a.is_empty()),
                format!("{key}[{i}]"),
                || format!("{e:?} is not a Zenoh endpoint like tcp/192.168.1.10:7447"),
            );
        }
    }
    c.rule(
        z.mode != ZenohMode::Client || !z.connect.is_empty() || !z.config_file.is_empty(),
        "zenoh.connect",
        || "client mode needs the router's endpoint (or a zenoh.config_file that names it)".into(),
    );
    c.rule(
        z.max_age_ms > 0.0 && z.max_age_ms <= 60_000.0,
        "zenoh.max_age_ms",
        || format!("must be in (0, 60000], got {}", z.max_age_ms),
    );
    for (i, p) in z.publish.iter().enumerate() {
        c.rule(
            uam_msgs::topics::select(std::slice::from_ref(p)).is_ok(),
            format!("zenoh.publish[{i}]"),
            || format!("`{p}` is no topic of the stack (see `uam top`)"),
        );
    }
    for (i, s) in z.subscribe.iter().enumerate() {
        let key = format!("zenoh.subscribe[{i}]");
        let Some((vehicle, topic)) = s.split_once('/') else {
            c.rule(false, key, || {
                format!("{s:?} must be <vehicle>/<topic>, e.g. uav2/state or */health/*")
            });
            continue;
        };
        c.rule(vehicle == "*" || key_chunk(vehicle), key.clone(), || {
            format!("{vehicle:?} is not a vehicle name or *")
        });
        c.rule(vehicle != z.vehicle, key.clone(), || {
            format!(
                "{vehicle:?} is this vehicle (zenoh.vehicle): its own topics never come back in"
            )
        });
        if let Some(why) = Zenoh::inbound_refusal(topic) {
            c.rule(false, key.clone(), || format!("`{topic}`: {why}"));
        }
        c.rule(
            uam_msgs::topics::select(&[topic.to_string()]).is_ok(),
            key,
            || format!("`{topic}` is no topic of the stack"),
        );
    }
}

/// A name a mocap server can know a rigid body by.
fn body_name(c: &mut Checker<'_>, name: &str, key: &str) {
    c.rule(!name.trim().is_empty(), key, || {
        "must name the rigid body (tracker) as the mocap system calls it".into()
    });
    c.rule(
        name.trim() == name && !name.contains('\0') && name.len() < 128,
        key,
        || format!("{name:?} is not a usable rigid-body name"),
    );
}

fn check_mocap(c: &mut Checker<'_>, m: &Mocap) {
    c.non_negative(m.latency_ms, "mocap.latency_ms");
    c.rule(m.latency_ms <= 1000.0, "mocap.latency_ms", || {
        format!("must be <= 1000, got {}", m.latency_ms)
    });
    c.rule(
        (-360.0..=360.0).contains(&m.world_yaw_deg),
        "mocap.world_yaw_deg",
        || format!("must be in [-360, 360], got {}", m.world_yaw_deg),
    );
    if m.kind == MocapKind::None {
        return;
    }
    c.rule(!m.host.trim().is_empty(), "mocap.host", || {
        format!("must name the {} server's host", m.kind.name())
    });
    c.rule(
        !m.host.contains(char::is_whitespace) && !m.host.contains(':'),
        "mocap.host",
        || {
            format!(
                "{:?} is not a host name or IPv4 address (give the port in its own key)",
                m.host
            )
        },
    );
    body_name(c, &m.body, "mocap.body");
    body_name(c, &m.target, "mocap.target");
    c.rule(m.body != m.target, "mocap.target", || {
        format!(
            "{:?} is also mocap.body: the target needs its own rigid body",
            m.target
        )
    });
    match m.kind {
        MocapKind::Vrpn => c.rule(m.port != 0, "mocap.port", || "must be 1..=65535".into()),
        MocapKind::Natnet => {
            c.rule(m.command_port != 0, "mocap.command_port", || {
                "must be 1..=65535".into()
            });
            if !m.multicast.is_empty() {
                let group = m.multicast.parse::<std::net::Ipv4Addr>();
                c.rule(
                    group.is_ok_and(|g| g.is_multicast()),
                    "mocap.multicast",
                    || {
                        format!(
                            "{:?} is not an IPv4 multicast group (224.0.0.0/4; Motive's default \
                             is 239.255.42.99); leave it empty for unicast",
                            m.multicast
                        )
                    },
                );
                c.rule(m.data_port != 0, "mocap.data_port", || {
                    "must be 1..=65535".into()
                });
            }
        }
        MocapKind::None => {}
    }
}

/// The joint angles at `key` (`q` of them) fit the airframe: one per joint,
/// each within its limits.
fn joint_angles(c: &mut Checker<'_>, q: &[f64], key: &str, a: &Airframe) {
    let n = a.arm.joints.len();
    c.rule(q.len() == n, key, || {
        format!("has {} entries, the airframe has {n} joints", q.len())
    });
    for (i, (q, j)) in q.iter().zip(&a.arm.joints).enumerate() {
        let [lo, hi] = j.limit_rad;
        c.rule(*q >= lo && *q <= hi, format!("{key}[{i}]"), || {
            format!("{q} is outside the joint limits [{lo}, {hi}]")
        });
    }
}

/// The rules of a scenario's `[mission]`.
pub(crate) fn mission(
    m: &Mission,
    file: &str,
    airframe: Option<&Airframe>,
) -> Result<(), ConfigError> {
    let mut c = Checker::new(file);
    check_mission(&mut c, m, airframe);
    c.finish()
}

/// The rules of a whole scenario: its mission and its simulated world.
pub(crate) fn scenario(
    s: &Scenario,
    file: &str,
    airframe: Option<&Airframe>,
) -> Result<(), ConfigError> {
    let mut c = Checker::new(file);
    check_mission(&mut c, &s.mission, airframe);
    check_sim(&mut c, &s.sim, airframe);
    c.finish()
}

fn check_mission(c: &mut Checker<'_>, m: &Mission, airframe: Option<&Airframe>) {
    if let Some(a) = airframe {
        joint_angles(c, &m.preferred_q_rad, "mission.preferred_q_rad", a);
    }
    let ph = &m.phases;
    for (rows, key) in [
        (&ph.steady_rows, "mission.phases.steady_rows"),
        (&ph.approach_rows, "mission.phases.approach_rows"),
    ] {
        c.rule(!rows.is_empty(), key, || {
            "must name at least one row".into()
        });
        for (i, r) in rows.iter().enumerate() {
            c.rule(EE_ROWS.contains(&r.as_str()), format!("{key}[{i}]"), || {
                format!("unknown row `{r}`, expected one of {}", EE_ROWS.join(", "))
            });
        }
    }
    let key = |k: &str| format!("mission.phases.{k}");
    c.non_negative(ph.approach_speed_mps, key("approach_speed_mps"));
    c.non_negative(ph.approach_at_s, key("approach_at_s"));
    c.positive(ph.grasp_tolerance_m, key("grasp_tolerance_m"));
    c.non_negative(ph.grasp_dwell_s, key("grasp_dwell_s"));
    c.non_negative(ph.gripper_close_s, key("gripper_close_s"));
    c.non_negative(ph.disengage_height_m, key("disengage_height_m"));
    c.positive(ph.disengage_s, key("disengage_s"));
}

fn check_sim(c: &mut Checker<'_>, s: &Sim, airframe: Option<&Airframe>) {
    c.positive(s.duration_s, "sim.duration_s");
    if let Some(a) = airframe {
        joint_angles(c, &s.initial.q_rad, "sim.initial.q_rad", a);
    }
    c.non_negative(s.target.start_s, "sim.target.start_s");
    c.non_negative(s.target.ramp_s, "sim.target.ramp_s");
    c.non_negative(s.target.move_duration_s, "sim.target.move_duration_s");
    let pl = &s.pilot;
    c.non_negative(pl.arm_at_s, "sim.pilot.arm_at_s");
    c.non_negative(pl.offboard_at_s, "sim.pilot.offboard_at_s");
    c.positive(pl.retry_s, "sim.pilot.retry_s");
    if let Some(t) = pl.takeover_at_s {
        c.non_negative(t, "sim.pilot.takeover_at_s");
    }
    let m = &s.mocap;
    c.non_negative(m.noise_m, "sim.mocap.noise_m");
    c.non_negative(m.noise_rad, "sim.mocap.noise_rad");
    c.non_negative(m.latency_ms, "sim.mocap.latency_ms");
    c.rule(
        (0.0..1.0).contains(&m.dropout_probability),
        "sim.mocap.dropout_probability",
        || format!("must be in [0, 1), got {}", m.dropout_probability),
    );
    let p = &s.plant;
    c.positive(p.velocity_tau_s, "sim.plant.velocity_tau_s");
    c.positive(p.yaw_tau_s, "sim.plant.yaw_tau_s");
    c.positive(p.servo_tau_s, "sim.plant.servo_tau_s");
    c.positive(p.servo_max_radps, "sim.plant.servo_max_radps");
    c.rule(
        p.step_s > 0.0 && p.step_s <= 0.01,
        "sim.plant.step_s",
        || format!("must be in (0, 0.01], got {}", p.step_s),
    );
}
