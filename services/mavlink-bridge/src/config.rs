//! Settings of the bridge core, in the units the core works in (ns, m/s, rad/s).

use std::path::Path;

use uam_config::Airframe;
use uam_mavlink_link::messages::message_id;
use uam_mavlink_link::{LinkConfig, SigningSettings, Target};

use crate::BridgeError;

const MS: u64 = 1_000_000;

/// The rate the bridge asks PX4 to send EXTENDED_SYS_STATE (its landed
/// state) at, Hz: PX4's own rate on an onboard link
/// (`mavlink_main.cpp`, `MAVLINK_MODE_ONBOARD`), asked for explicitly since
/// the link may be in another mode. A stopping arm driver needs it fresh.
pub const LANDED_STATE_RATE_HZ: f64 = 5.0;

/// Per-axis bounds of the forwarded setpoint (defence in depth: the planner
/// already respects them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityLimits {
    /// `[lower, upper]` per world axis x (east), y (north), z (up), m/s.
    pub velocity_enu_mps: [[f64; 2]; 3],
    /// `[lower, upper]` yaw rate about up, rad/s.
    pub yaw_rate_radps: [f64; 2],
}

impl Default for VelocityLimits {
    fn default() -> Self {
        Self {
            velocity_enu_mps: [[-1.0, 1.0], [-1.0, 1.0], [-0.5, 0.5]],
            yaw_rate_radps: [-0.5, 0.5],
        }
    }
}

/// Settings of [`crate::Bridge`].
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeConfig {
    /// The autopilot (system 1, component 1 by default).
    pub target: Target,
    /// This stack's own ids (system 1, component 191 by default): a
    /// COMMAND_ACK counts only when addressed to them.
    pub own: Target,
    /// Bench only: ask for OFFBOARD (off by default: the pilot selects it).
    pub request_offboard: bool,
    /// Bench only: arm once OFFBOARD is engaged (off by default: the pilot arms).
    pub request_arm: bool,
    /// Ask for OFFBOARD while only zero setpoints stream (before the planner
    /// has sent a fresh reference). Off by default: the vehicle is not taken
    /// over for a planner that is not there.
    pub engage_without_reference: bool,
    /// Setpoint period, ns (20 ms: 50 Hz; must give ≥ 10 Hz).
    pub setpoint_period_ns: u64,
    /// A reference older than this (by its sample time) is stale: hover, ns (100 ms).
    pub stale_after_ns: u64,
    /// No fresh reference for this long: stop streaming, ns (1 s).
    pub stop_streaming_after_ns: u64,
    /// Setpoints streamed this long before OFFBOARD is requested, ns (1 s).
    pub prestream_ns: u64,
    /// A command with no COMMAND_ACK after this long is sent again, ns (500 ms).
    pub command_timeout_ns: u64,
    /// Wait after a refused command before asking again, ns (500 ms).
    pub retry_interval_ns: u64,
    /// Own heartbeat period, ns (1 s).
    pub heartbeat_period_ns: u64,
    /// The autopilot is flagged lost after this long without its heartbeat, ns (3 s).
    pub autopilot_timeout_ns: u64,
    /// Attempts per SET_MESSAGE_INTERVAL request (3).
    pub stream_request_attempts: u32,
    /// Telemetry streams to ask for: `(message id, rate Hz)`.
    pub streams: Vec<(u32, f64)>,
    /// Setpoint bounds.
    pub limits: VelocityLimits,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            target: Target::default(),
            own: Target {
                system: 1,
                component: uam_mavlink_link::messages::COMPONENT_ONBOARD_COMPUTER,
            },
            request_offboard: false,
            request_arm: false,
            engage_without_reference: false,
            setpoint_period_ns: 20 * MS,
            stale_after_ns: 100 * MS,
            stop_streaming_after_ns: 1_000 * MS,
            prestream_ns: 1_000 * MS,
            command_timeout_ns: 500 * MS,
            retry_interval_ns: 500 * MS,
            heartbeat_period_ns: 1_000 * MS,
            autopilot_timeout_ns: 3_000 * MS,
            stream_request_attempts: 3,
            streams: vec![
                (message_id::LOCAL_POSITION_NED, 50.0),
                (message_id::ATTITUDE, 50.0),
                (message_id::CURRENT_MODE, 50.0),
                (message_id::EXTENDED_SYS_STATE, LANDED_STATE_RATE_HZ),
            ],
            limits: VelocityLimits::default(),
        }
    }
}

/// Nanoseconds of a time in milliseconds from a configuration file (negative or non-finite: `None`).
pub fn ns_of_ms(ms: f64) -> Option<u64> {
    (ms.is_finite() && ms >= 0.0).then_some((ms * 1e6) as u64)
}

impl BridgeConfig {
    /// Checks the settings: rates, orderings of the timeouts, finite ordered bounds.
    pub fn validate(&self) -> Result<(), BridgeError> {
        let bad = |what: &str| Err(BridgeError::InvalidConfig(what.to_owned()));
        if self.setpoint_period_ns == 0 || self.setpoint_period_ns > 100 * MS {
            return bad("setpoint period must give at least 10 Hz");
        }
        if self.stale_after_ns == 0 || self.stop_streaming_after_ns < self.stale_after_ns {
            return bad("stop-streaming time must be at least the staleness time (> 0)");
        }
        if self.request_arm && !self.request_offboard {
            return bad("request_arm needs request_offboard");
        }
        if self.command_timeout_ns == 0
            || self.heartbeat_period_ns == 0
            || self.autopilot_timeout_ns == 0
        {
            return bad("command timeout, heartbeat period and autopilot timeout must be > 0");
        }
        let ordered =
            |b: [f64; 2]| b[0].is_finite() && b[1].is_finite() && b[0] <= 0.0 && 0.0 <= b[1];
        if !self.limits.velocity_enu_mps.iter().all(|&b| ordered(b))
            || !ordered(self.limits.yaw_rate_radps)
        {
            return bad("velocity and yaw-rate bounds must be finite with lower <= 0 <= upper");
        }
        if self
            .streams
            .iter()
            .any(|&(_, hz)| !hz.is_finite() || hz < 0.0)
        {
            return bad("stream rates must be finite and >= 0");
        }
        Ok(())
    }
}

impl BridgeConfig {
    /// The settings of an airframe: `mavlink.*` (target and own ids,
    /// `request_offboard`, `request_arm`,
    /// `setpoint_rate_hz`, `telemetry_rate_hz` for LOCAL_POSITION_NED,
    /// ATTITUDE and CURRENT_MODE; EXTENDED_SYS_STATE at
    /// [`LANDED_STATE_RATE_HZ`]), `timeouts.reference_ms` (stale: hover),
    /// `timeouts.no_reference_ms` (stop streaming), `timeouts.heartbeat_ms`
    /// (autopilot lost) and the `body` velocity and yaw-rate bounds. Values the
    /// airframe does not name keep their defaults. Check the result with
    /// [`BridgeConfig::validate`] (done by [`crate::Bridge::new`]).
    pub fn from_airframe(airframe: &Airframe) -> Self {
        let m = &airframe.mavlink;
        let t = &airframe.timeouts;
        let d = Self::default();
        let period_ns = if m.setpoint_rate_hz.is_finite() && m.setpoint_rate_hz > 0.0 {
            (1e9 / m.setpoint_rate_hz).round() as u64
        } else {
            // Not a rate: 0 is refused by `validate`.
            0
        };
        Self {
            target: Target {
                system: m.target_system,
                component: m.target_component,
            },
            own: Target {
                system: m.system_id,
                component: m.component_id,
            },
            request_offboard: m.request_offboard,
            request_arm: m.request_arm,
            setpoint_period_ns: period_ns,
            stale_after_ns: ns_of_ms(t.reference_ms).unwrap_or(0),
            stop_streaming_after_ns: ns_of_ms(t.no_reference_ms).unwrap_or(0),
            autopilot_timeout_ns: ns_of_ms(t.heartbeat_ms).unwrap_or(0),
            streams: vec![
                (message_id::LOCAL_POSITION_NED, m.telemetry_rate_hz),
                (message_id::ATTITUDE, m.telemetry_rate_hz),
                // The mode on every change, at this rate's latency: a pilot's
                // switch is seen within one period instead of at the next
                // 1 Hz heartbeat.
                (message_id::CURRENT_MODE, m.telemetry_rate_hz),
                // The landed state, for the arm driver's decision at a stop.
                (message_id::EXTENDED_SYS_STATE, LANDED_STATE_RATE_HZ),
            ],
            limits: VelocityLimits {
                velocity_enu_mps: airframe.body.velocity_mps,
                yaw_rate_radps: airframe.body.yaw_rate_radps,
            },
            ..d
        }
    }
}

/// The external-vision settings of an airframe: the rate cap
/// `mavlink.odometry_rate_hz` (finite, ≥ 30 Hz, as PX4's EKF2 asks), and
/// `timeouts.mocap_ms` as both the staleness and the track-restart time.
pub fn vision_config(airframe: &Airframe) -> Result<crate::vision::VisionConfig, BridgeError> {
    let rate = airframe.mavlink.odometry_rate_hz;
    if !(rate.is_finite() && rate >= 30.0) {
        return Err(BridgeError::InvalidConfig(format!(
            "mavlink.odometry_rate_hz must be >= 30, got {rate}"
        )));
    }
    let Some(stale) = ns_of_ms(airframe.timeouts.mocap_ms).filter(|&ns| ns > 0) else {
        return Err(BridgeError::InvalidConfig(format!(
            "timeouts.mocap_ms must be > 0, got {}",
            airframe.timeouts.mocap_ms
        )));
    };
    Ok(crate::vision::VisionConfig {
        min_period_ns: (1e9 / rate).round() as u64,
        stale_after_ns: stale,
        restart_after_ns: stale,
    })
}

/// The link settings of an airframe: `mavlink.url`, `system_id`,
/// `component_id`; the autopilot's `target_system`/`target_component` as
/// the only ids a `udpin` link learns its reply address from; and signing
/// with the key in `signing_key_file` (signed outgoing frames, only signed
/// frames accepted, nothing allowlisted) under `signing_link_id`. A link
/// without a key is refused unless it is a serial one with
/// `allow_unsigned_serial` (the airframe's validation says the same).
pub fn link_config(airframe: &Airframe) -> Result<LinkConfig, BridgeError> {
    let m = &airframe.mavlink;
    let mut link = LinkConfig::new(m.url.clone(), m.system_id, m.component_id);
    link.peer_ids = Some((m.target_system, m.target_component));
    match &m.signing_key_file {
        Some(file) => {
            let signing = SigningSettings::from_key_file(Path::new(file), m.signing_link_id)
                .map_err(|e| BridgeError::Signing(format!("mavlink.signing_key_file: {e}")))?;
            link.signing = Some(signing);
        }
        None if m.allow_unsigned_serial && m.url.starts_with("serial:") => {}
        None => {
            return Err(BridgeError::Signing(format!(
                "mavlink.signing_key_file is required: the link {} must be signed \
                 (only a serial link may be unsigned, with mavlink.allow_unsigned_serial)",
                m.url
            )));
        }
    }
    Ok(link)
}
