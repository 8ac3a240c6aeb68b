//! The services' health counters by name. [`crate::Health::counters`] is an
//! array of [`SLOTS`] numbers whose meaning depends on the service; each
//! service fills the struct named after it here and converts it into the
//! array with `to_slots()` (or `From`), and a reader turns the array back
//! with `from_slots()` or shows it with [`names`]. Fields map to slots in
//! declaration order; slots past the last field stay 0 and are unnamed.

use crate::NodeId;

/// Number of counter slots in [`crate::Health::counters`].
pub const SLOTS: usize = 8;

/// Pads a list of names to [`SLOTS`] with empty names.
const fn pad<const N: usize>(names: [&'static str; N]) -> [&'static str; SLOTS] {
    let mut out = [""; SLOTS];
    let mut i = 0;
    while i < N {
        out[i] = names[i];
        i += 1;
    }
    out
}

macro_rules! health_counters {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $(
                $(#[$fmeta:meta])*
                $field:ident
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
        pub struct $name {
            $(
                $(#[$fmeta])*
                pub $field: u64,
            )+
        }

        const _: () = assert!([$(stringify!($field)),+].len() <= SLOTS);

        impl $name {
            /// The name of each slot (the field's name); `""` for an unused slot.
            pub const NAMES: [&'static str; SLOTS] = pad([$(stringify!($field)),+]);

            /// The counters as [`crate::Health::counters`] carries them.
            pub fn to_slots(&self) -> [u64; SLOTS] {
                let mut slots = [0; SLOTS];
                let values = [$(self.$field),+];
                slots[..values.len()].copy_from_slice(&values);
                slots
            }

            /// The counters of a received [`crate::Health::counters`].
            pub fn from_slots(slots: [u64; SLOTS]) -> Self {
                let mut next = slots.into_iter();
                $(let $field = next.next().unwrap_or(0);)+
                $name { $($field),+ }
            }
        }

        impl From<$name> for [u64; SLOTS] {
            fn from(c: $name) -> [u64; SLOTS] {
                c.to_slots()
            }
        }
    };
}

health_counters! {
    /// `uam-estimator`'s counters, since start.
    pub struct Estimator {
        /// Mocap positions rejected beyond the gate (body and target).
        outliers,
        /// Inputs dropped for a non-finite number.
        non_finite,
        /// Inputs dropped for a stamp beyond the future margin.
        future,
        /// States published with a fatal reason.
        invalid_states,
        /// Inputs dropped because their stamp went backwards.
        out_of_order,
        /// Mocap frames with the rigid body untracked.
        untracked,
        /// Track restarts after a gap or a run of outliers.
        resets,
        /// Body samples received before the service clock ran (sim clock).
        no_clock,
    }
}

health_counters! {
    /// `uam-planner`'s counters, since start.
    pub struct Planner {
        /// States answered with published references.
        published,
        /// States skipped because the estimator flagged them invalid.
        state_invalid,
        /// States skipped because they were older than the staleness timeout.
        state_stale,
        /// States skipped because the solver failed.
        solver_failed,
        /// States skipped for a non-finite or out-of-bounds solution (and
        /// any other reason but a future stamp).
        bad_solution,
        /// Status reports that no state arrived (at 10 Hz while none does).
        no_state,
        /// Inputs (states, autopilot states) dropped for a stamp beyond the
        /// future margin.
        future_stamps,
    }
}

health_counters! {
    /// `uam-arm-driver`'s counters, since start (`silent_mask` is current).
    pub struct ArmDriver {
        /// Bus cycles run.
        bus_cycles,
        /// Answers dropped for a bad CRC, malformed packets or frames, and
        /// status packets reporting an instruction error.
        crc_errors,
        /// Servo answers that did not arrive in time (per servo, per cycle).
        timeouts,
        /// Requests repeated within a cycle.
        retries,
        /// Bit i set while joint i's servo is flagged silent.
        silent_mask,
        /// References rejected (non-finite rate or wrong joint count).
        rejected_refs,
        /// Cycles that held the goals because the reference was stale.
        stale_steps,
        /// Bus calls that failed outright (I/O errors, adapter rejections).
        bus_errors,
    }
}

health_counters! {
    /// `uam-mavlink-bridge`'s counters, since start.
    pub struct MavlinkBridge {
        /// Datagrams holding no valid MAVLink frame.
        garbage_datagrams,
        /// Frames dropped: bad signature or undecodable payload.
        dropped_frames,
        /// Setpoints forwarding a fresh reference.
        forwarded,
        /// Hover (zero) setpoints.
        hover,
        /// References rejected (non-finite, or stamped in the future).
        rejected,
        /// References clamped to the bounds.
        clamped,
        /// COMMAND_ACKs received from the autopilot.
        acks,
        /// Link send errors, and received messages dropped on a full queue.
        send_errors,
    }
}

health_counters! {
    /// `uam-mocap`'s counters, since start.
    pub struct Mocap {
        /// Poses published (body and target).
        published,
        /// Poses published with `tracked = 0` (the system lost the body, or
        /// the pose was degenerate).
        untracked,
        /// Samples with a non-finite position or a quaternion whose norm is
        /// far from 1 (published untracked).
        degenerate,
        /// Samples not published: no clock yet (sim clock), a stamp that
        /// could not follow the previous one, or a failed publish.
        dropped,
        /// Connections made.
        connects,
        /// Connection attempts that failed.
        connect_failures,
        /// Connections lost after they were made.
        disconnects,
        /// Packets the protocol client dropped as undecodable (all
        /// connections).
        decode_errors,
    }
}

health_counters! {
    /// `uam-recorder`'s counters, since start.
    pub struct Recorder {
        /// Messages written, all topics.
        written,
        /// Messages that never reached the recorder (gaps in `header.seq`),
        /// or that it dropped (writer behind, disk full), all topics.
        missing,
        /// Files started.
        files,
        /// Bytes on disk in the current file.
        bytes,
        /// Chunks put on disk.
        chunks,
        /// Old files deleted to keep `recorder.budget_mb`.
        deleted,
        /// 1 while recording is stopped (disk full or a write error).
        stopped,
    }
}

health_counters! {
    /// `uam-zenoh-bridge`'s counters, since start (`linked` and `age_us` are
    /// current). Per-topic counts are in its detail text.
    pub struct ZenohBridge {
        /// Samples sent to Zenoh, all topics.
        sent,
        /// Samples received from Zenoh and delivered, all topics.
        received,
        /// Samples dropped at arrival for being older than `zenoh.max_age_ms`.
        stale,
        /// Samples dropped at arrival for a timestamp in the future, or none.
        bad_time,
        /// Samples refused for an unknown type or layout.
        bad_layout,
        /// Samples dropped for another reason (not subscribed, refused
        /// inbound topic, a failed put or publish).
        other,
        /// Number of other Zenoh sessions connected now (0: no link).
        linked,
        /// Age of the newest inbound sample at arrival, µs.
        age_us,
    }
}

health_counters! {
    /// `uam-simulator`'s counters.
    pub struct Simulator {
        /// Sim time, ms.
        sim_time_ms,
    }
}

/// The names of a service's counter slots, by the `node_id` of its
/// [`crate::Health`]; `None` for a node without named counters.
pub fn names(node: NodeId) -> Option<[&'static str; SLOTS]> {
    match node {
        NodeId::Estimator => Some(Estimator::NAMES),
        NodeId::Planner => Some(Planner::NAMES),
        NodeId::ArmDriver => Some(ArmDriver::NAMES),
        NodeId::MavlinkBridge => Some(MavlinkBridge::NAMES),
        NodeId::Simulator => Some(Simulator::NAMES),
        NodeId::Mocap => Some(Mocap::NAMES),
        NodeId::Recorder => Some(Recorder::NAMES),
        NodeId::ZenohBridge => Some(ZenohBridge::NAMES),
        NodeId::None | NodeId::Tool => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_go_to_slots_in_declaration_order_and_come_back() {
        let c = Planner {
            published: 1,
            state_invalid: 2,
            future_stamps: 7,
            ..Default::default()
        };
        assert_eq!(c.to_slots(), [1, 2, 0, 0, 0, 0, 7, 0]);
        assert_eq!(Planner::from_slots(c.into()), c);
        assert_eq!(Planner::NAMES[6], "future_stamps");
        assert_eq!(Planner::NAMES[7], "");
    }

    #[test]
    fn the_arm_driver_slots_keep_the_documented_order() {
        let slots = [10, 11, 12, 13, 14, 15, 16, 17];
        let c = ArmDriver::from_slots(slots);
        assert_eq!(
            (c.bus_cycles, c.silent_mask, c.stale_steps, c.bus_errors),
            (10, 14, 16, 17)
        );
        assert_eq!(c.to_slots(), slots);
    }

    #[test]
    fn every_service_node_has_a_name_table() {
        assert_eq!(names(NodeId::Estimator).map(|n| n[0]), Some("outliers"));
        assert_eq!(
            names(NodeId::MavlinkBridge).map(|n| n[7]),
            Some("send_errors")
        );
        assert_eq!(names(NodeId::Simulator).map(|n| n[0]), Some("sim_time_ms"));
        assert_eq!(names(NodeId::Mocap).map(|n| n[7]), Some("decode_errors"));
        assert_eq!(names(NodeId::Tool), None);
    }
}
