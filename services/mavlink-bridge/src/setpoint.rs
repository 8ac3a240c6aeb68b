//! The setpoint decision: forward a fresh reference, hover on a stale one,
//! stop streaming when references have been absent for long; and the
//! defence-in-depth checks on every reference (finite, clamped to bounds).
//!
//! The bounds are `min(airframe bound, fixed envelope)`: whatever the
//! configuration says, no setpoint beyond [`uam_msgs::envelope`]'s body
//! velocity and yaw-rate limits goes to the autopilot, no reference older
//! than [`envelope::REFERENCE_TIMEOUT_MS`] is forwarded, and the stream stops
//! after [`envelope::NO_REFERENCE_TIMEOUT_MS`] without one.

use uam_mavlink_link::VelocitySetpoint;

use uam_msgs::{envelope, stamp};

use crate::config::{BridgeConfig, VelocityLimits};

/// A body-velocity reference from the planner (world ENU).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Sample time of the reference (the planner's input), ns, on the bridge's clock.
    pub stamp_ns: u64,
    /// Velocity and yaw rate, ENU.
    pub setpoint: VelocitySetpoint,
}

/// What [`check_reference`] made of a reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Checked {
    /// Within bounds, unchanged.
    Accepted(Reference),
    /// Outside the bounds; clamped.
    Clamped(Reference),
    /// A non-finite value: dropped.
    Rejected,
    /// Stamped more than [`uam_msgs::stamp::FUTURE_MARGIN_NS`] ahead of the
    /// bridge's clock: invalid, dropped, counted (given by
    /// [`crate::Bridge::on_reference`]; [`check_reference`] does not look at time).
    Future {
        /// How far ahead, ns.
        ahead_ns: u64,
    },
}

fn clamp(x: f64, b: [f64; 2]) -> f64 {
    x.clamp(b[0], b[1])
}

/// `limits` narrowed to the fixed envelope ([`uam_msgs::envelope`]): each
/// bound clamped into the envelope's body velocity (per axis) and yaw-rate
/// limits, so that no configuration widens them.
pub fn within_envelope(limits: &VelocityLimits) -> VelocityLimits {
    let mut v = limits.velocity_enu_mps;
    for (axis, b) in v.iter_mut().enumerate() {
        *b = envelope::body_velocity_mps(axis).narrow(*b);
    }
    VelocityLimits {
        velocity_enu_mps: v,
        yaw_rate_radps: envelope::BODY_YAW_RATE_RADPS.narrow(limits.yaw_rate_radps),
    }
}

/// Rejects non-finite references and clamps the rest per axis to `limits`
/// within the fixed envelope ([`within_envelope`]).
pub fn check_reference(reference: Reference, limits: &VelocityLimits) -> Checked {
    let sp = reference.setpoint;
    if !sp.is_finite() {
        return Checked::Rejected;
    }
    let limits = within_envelope(limits);
    let mut out = sp;
    for (v, b) in out.velocity_enu_mps.iter_mut().zip(limits.velocity_enu_mps) {
        *v = clamp(*v, b);
    }
    out.yaw_rate_radps = clamp(sp.yaw_rate_radps, limits.yaw_rate_radps);
    let r = Reference {
        stamp_ns: reference.stamp_ns,
        setpoint: out,
    };
    if out == sp {
        Checked::Accepted(r)
    } else {
        Checked::Clamped(r)
    }
}

/// Where a sent setpoint came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetpointSource {
    /// A fresh planner reference with this sample time.
    Reference {
        /// The reference's sample time, ns.
        stamp_ns: u64,
    },
    /// No fresh reference: zero velocity, hover.
    Hover,
}

/// What to stream now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Stream this setpoint.
    Stream(VelocitySetpoint, SetpointSource),
    /// Stream nothing: references have been absent too long, the autopilot's
    /// offboard-loss failsafe takes over.
    Stop,
}

/// The setpoint decision at `now_ns`, from the last valid reference and the
/// time the bridge started (absence before the first reference counts from there).
///
/// - age `< stale_after_ns` → forward it;
/// - otherwise, no fresh reference for `> stop_streaming_after_ns` → stop;
/// - otherwise → hover (zero velocity).
///
/// Both times are capped by the fixed envelope
/// ([`envelope::REFERENCE_TIMEOUT_MS`], [`envelope::NO_REFERENCE_TIMEOUT_MS`]),
/// whatever `cfg` says.
///
/// A reference stamped in the future (beyond [`uam_msgs::stamp`]'s margin)
/// counts as no reference at all: it never becomes the last reference in
/// the bridge, and here it is taken as absent, so the stream still stops.
pub fn decide(
    now_ns: u64,
    last: Option<&Reference>,
    start_ns: u64,
    cfg: &BridgeConfig,
) -> Decision {
    let hover = Decision::Stream(VelocitySetpoint::ZERO, SetpointSource::Hover);
    let stale_after_ns = cfg
        .stale_after_ns
        .min(envelope_ns(envelope::REFERENCE_TIMEOUT_MS));
    let stop_after_ns = cfg
        .stop_streaming_after_ns
        .min(envelope_ns(envelope::NO_REFERENCE_TIMEOUT_MS));
    let last = last.filter(|r| !stamp::check(r.stamp_ns, now_ns, stale_after_ns).is_future());
    let Some(r) = last else {
        return if now_ns.saturating_sub(start_ns) > stop_after_ns {
            Decision::Stop
        } else {
            hover
        };
    };
    let age = now_ns.saturating_sub(r.stamp_ns);
    if age < stale_after_ns {
        Decision::Stream(
            r.setpoint,
            SetpointSource::Reference {
                stamp_ns: r.stamp_ns,
            },
        )
    } else if age > stop_after_ns {
        Decision::Stop
    } else {
        hover
    }
}

/// The largest time of a timeout envelope, ns.
fn envelope_ns(limit: envelope::Limit) -> u64 {
    (limit.max * 1e6) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn reference(stamp_ms: u64, v: [f64; 3], r: f64) -> Reference {
        Reference {
            stamp_ns: stamp_ms * MS,
            setpoint: VelocitySetpoint {
                velocity_enu_mps: v,
                yaw_rate_radps: r,
            },
        }
    }

    #[test]
    fn fresh_forwards_stale_hovers_absent_stops() {
        let cfg = BridgeConfig::default();
        let r = reference(1_000, [0.3, -0.2, 0.1], 0.05);
        let fwd = Decision::Stream(
            r.setpoint,
            SetpointSource::Reference {
                stamp_ns: r.stamp_ns,
            },
        );
        let hover = Decision::Stream(VelocitySetpoint::ZERO, SetpointSource::Hover);
        assert_eq!(decide(1_000 * MS, Some(&r), 0, &cfg), fwd);
        assert_eq!(decide(1_099 * MS, Some(&r), 0, &cfg), fwd);
        assert_eq!(decide(1_100 * MS, Some(&r), 0, &cfg), hover);
        assert_eq!(decide(2_000 * MS, Some(&r), 0, &cfg), hover);
        assert_eq!(decide(2_001 * MS, Some(&r), 0, &cfg), Decision::Stop);
        // Before any reference: hover for the stop time after start, then stop.
        assert_eq!(decide(500 * MS, None, 0, &cfg), hover);
        assert_eq!(decide(1_001 * MS, None, 0, &cfg), Decision::Stop);
        // A reference from the far future counts as none: hover, then stop.
        assert_eq!(decide(0, Some(&r), 0, &cfg), hover);
        let far = reference(60_000, [0.3, 0.0, 0.0], 0.0);
        assert_eq!(decide(1_001 * MS, Some(&far), 0, &cfg), Decision::Stop);
        // Ahead within the stamp margin (clock granularity) is fine.
        assert_eq!(decide(985 * MS, Some(&r), 0, &cfg), fwd);
        assert_eq!(decide(979 * MS, Some(&r), 0, &cfg), hover);
    }

    #[test]
    fn non_finite_rejected_out_of_bounds_clamped() {
        let lim = VelocityLimits::default();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(
                check_reference(reference(0, [bad, 0.0, 0.0], 0.0), &lim),
                Checked::Rejected
            );
            assert_eq!(
                check_reference(reference(0, [0.0; 3], bad), &lim),
                Checked::Rejected
            );
        }
        let ok = reference(3, [0.5, -0.5, 0.2], -0.1);
        assert_eq!(check_reference(ok, &lim), Checked::Accepted(ok));
        let Checked::Clamped(c) = check_reference(reference(3, [5.0, -5.0, -2.0], 9.0), &lim)
        else {
            panic!()
        };
        assert_eq!(c.setpoint.velocity_enu_mps, [1.0, -1.0, -0.5]);
        assert_eq!(c.setpoint.yaw_rate_radps, 0.5);
        assert_eq!(c.stamp_ns, 3 * MS);
    }

    #[test]
    fn an_over_wide_airframe_is_clamped_to_the_fixed_envelope() {
        // Built in code, so never validated: 30 m/s and 30 rad/s bounds.
        let mut a = uam_config::Airframe::paper();
        a.body.velocity_mps = [[-30.0, 30.0]; 3];
        a.body.yaw_rate_radps = [-30.0, 30.0];
        let cfg = BridgeConfig::from_airframe(&a);
        let Checked::Clamped(c) =
            check_reference(reference(3, [30.0, -30.0, 30.0], -30.0), &cfg.limits)
        else {
            panic!()
        };
        assert_eq!(c.setpoint.velocity_enu_mps, [1.0, -1.0, 0.5]);
        assert_eq!(c.setpoint.yaw_rate_radps, -1.0);
        // Narrower airframe bounds stay as they are.
        let shipped = BridgeConfig::from_airframe(&uam_config::Airframe::paper()).limits;
        assert_eq!(within_envelope(&shipped), shipped);
        // Bounds wholly outside the envelope collapse onto its edge.
        let odd = VelocityLimits {
            velocity_enu_mps: [[2.0, 3.0], [-3.0, -2.0], [-0.1, 0.1]],
            yaw_rate_radps: [-0.1, 0.1],
        };
        let n = within_envelope(&odd);
        assert_eq!(n.velocity_enu_mps, [[1.0, 1.0], [-1.0, -1.0], [-0.1, 0.1]]);
    }

    #[test]
    fn the_staleness_and_stop_times_are_capped_by_the_envelope() {
        // Timeouts of a million seconds from an airframe built in code.
        let cfg = BridgeConfig {
            stale_after_ns: 1_000_000_000 * MS,
            stop_streaming_after_ns: 2_000_000_000 * MS,
            ..BridgeConfig::default()
        };
        let r = reference(1_000, [0.3, 0.0, 0.0], 0.0);
        let fwd = Decision::Stream(
            r.setpoint,
            SetpointSource::Reference {
                stamp_ns: r.stamp_ns,
            },
        );
        let hover = Decision::Stream(VelocitySetpoint::ZERO, SetpointSource::Hover);
        assert_eq!(decide(1_249 * MS, Some(&r), 0, &cfg), fwd);
        assert_eq!(decide(1_250 * MS, Some(&r), 0, &cfg), hover);
        assert_eq!(decide(3_000 * MS, Some(&r), 0, &cfg), hover);
        assert_eq!(decide(3_001 * MS, Some(&r), 0, &cfg), Decision::Stop);
        assert_eq!(decide(2_001 * MS, None, 0, &cfg), Decision::Stop);
    }
}
