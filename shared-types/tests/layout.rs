//! Pins the layout of every message: a change of layout must be deliberate.

use core::mem::{align_of, offset_of, size_of};
use uam_msgs::*;

#[test]
fn sizes() {
    let got = [
        ("Hop", size_of::<Hop>()),
        ("Trace", size_of::<Trace>()),
        ("Header", size_of::<Header>()),
        ("MocapPose", size_of::<MocapPose>()),
        ("JointState", size_of::<JointState>()),
        ("AutopilotState", size_of::<AutopilotState>()),
        ("UamState", size_of::<UamState>()),
        ("BodyVelocityRef", size_of::<BodyVelocityRef>()),
        ("JointVelocityRef", size_of::<JointVelocityRef>()),
        ("GripperCmd", size_of::<GripperCmd>()),
        ("PlannerStatus", size_of::<PlannerStatus>()),
        ("HopTrace", size_of::<HopTrace>()),
        ("Health", size_of::<Health>()),
        ("SimClock", size_of::<SimClock>()),
        ("SimTruth", size_of::<SimTruth>()),
    ];
    println!("{got:?}");
    let want = [
        ("Hop", 24),
        ("Trace", 216),
        ("Header", 232),
        ("MocapPose", 288),
        ("JointState", 488),
        ("AutopilotState", 400),
        ("UamState", 624),
        ("BodyVelocityRef", 264),
        ("JointVelocityRef", 304),
        ("GripperCmd", 240),
        ("PlannerStatus", 400),
        ("HopTrace", 256),
        ("Health", 384),
        ("SimClock", 256),
        ("SimTruth", 616),
    ];
    assert_eq!(got, want);
}

#[test]
fn all_messages_are_8_byte_aligned() {
    assert_eq!(align_of::<Header>(), 8);
    assert_eq!(align_of::<UamState>(), 8);
    assert_eq!(align_of::<Health>(), 8);
}

#[test]
fn field_offsets() {
    // Header and trace.
    assert_eq!(offset_of!(Header, seq), 0);
    assert_eq!(offset_of!(Header, stamp_ns), 8);
    assert_eq!(offset_of!(Header, trace), 16);
    assert_eq!(offset_of!(Trace, origin_ns), 0);
    assert_eq!(offset_of!(Trace, trace_id), 8);
    assert_eq!(offset_of!(Trace, hop_count), 16);
    assert_eq!(offset_of!(Trace, hops), 24);
    assert_eq!(offset_of!(Hop, node_id), 0);
    assert_eq!(offset_of!(Hop, recv_ns), 8);
    assert_eq!(offset_of!(Hop, send_ns), 16);
    // Payload fields start right after the header.
    assert_eq!(offset_of!(MocapPose, position_w_m), 232);
    assert_eq!(offset_of!(MocapPose, rpy_rad), 256);
    assert_eq!(offset_of!(MocapPose, tracked), 280);
    assert_eq!(offset_of!(JointState, count), 232);
    assert_eq!(offset_of!(JointState, q_rad), 240);
    assert_eq!(offset_of!(JointState, qdot_radps), 304);
    assert_eq!(offset_of!(JointState, goal_rad), 368);
    assert_eq!(offset_of!(JointState, servo_ok_mask), 432);
    assert_eq!(offset_of!(JointState, gripper_closed), 440);
    assert_eq!(offset_of!(JointState, gripper_position_rad), 464);
    assert_eq!(offset_of!(JointState, gripper_holding), 480);
    assert_eq!(offset_of!(AutopilotState, position_w_m), 232);
    assert_eq!(offset_of!(AutopilotState, armed), 328);
    assert_eq!(offset_of!(AutopilotState, heartbeat_rx_ns), 376);
    assert_eq!(offset_of!(AutopilotState, landed_state), 384);
    assert_eq!(offset_of!(AutopilotState, landed_rx_ns), 392);
    assert_eq!(AutopilotState::LAYOUT_VERSION, 2);
    assert_eq!(MocapPose::LAYOUT_VERSION, 1);
    assert_eq!(JointState::LAYOUT_VERSION, 2);
    assert_eq!(UamState::LAYOUT_VERSION, 2);
    assert_eq!(offset_of!(UamState, valid), 232);
    assert_eq!(offset_of!(UamState, body_position_w_m), 248);
    assert_eq!(offset_of!(UamState, q_rad), 336);
    assert_eq!(offset_of!(UamState, ee_position_w_m), 464);
    assert_eq!(offset_of!(UamState, target_position_w_m), 512);
    assert_eq!(offset_of!(BodyVelocityRef, velocity_w_mps), 232);
    assert_eq!(offset_of!(BodyVelocityRef, yaw_rate_radps), 256);
    assert_eq!(offset_of!(JointVelocityRef, count), 232);
    assert_eq!(offset_of!(JointVelocityRef, qdot_radps), 240);
    assert_eq!(offset_of!(GripperCmd, close), 232);
    assert_eq!(offset_of!(PlannerStatus, phase), 232);
    assert_eq!(offset_of!(PlannerStatus, residual_norm), 288);
    assert_eq!(offset_of!(PlannerStatus, solve_time_us), 344);
    assert_eq!(offset_of!(HopTrace, sink), 232);
    assert_eq!(offset_of!(HopTrace, wire_ns), 240);
    assert_eq!(offset_of!(Health, node_id), 232);
    assert_eq!(offset_of!(Health, counters), 256);
    assert_eq!(offset_of!(Health, detail), 336);
    assert_eq!(offset_of!(SimClock, sim_ns), 232);
    assert_eq!(offset_of!(SimClock, speed), 240);
    assert_eq!(offset_of!(SimTruth, body_position_w_m), 232);
    assert_eq!(offset_of!(SimTruth, q_rad), 312);
    assert_eq!(offset_of!(SimTruth, grasped), 432);
}

#[test]
fn type_names_are_namespaced_and_unique() {
    let names: Vec<&str> = topics::ALL.iter().map(|(_, t)| *t).collect();
    for n in &names {
        assert!(n.starts_with("uam::"), "{n}");
    }
    let mut topics: Vec<&str> = topics::ALL.iter().map(|(t, _)| *t).collect();
    topics.sort();
    topics.dedup();
    assert_eq!(topics.len(), topics::ALL.len());
    assert_eq!(topics::health("planner").name(), "health/planner");
    assert_eq!(topics::STATE.type_name(), "uam::UamState");
}

#[test]
fn trace_push_keeps_sink_last_when_full() {
    let mut t = Trace::start(7, NodeId::Simulator, 100, 110);
    for i in 0..20u64 {
        t.push(Hop {
            node_id: NodeId::Estimator as u64,
            recv_ns: 200 + i,
            send_ns: 300 + i,
        });
    }
    assert_eq!(t.hops().len(), MAX_HOPS);
    t.push(Hop {
        node_id: NodeId::ArmDriver as u64,
        recv_ns: 1,
        send_ns: 2,
    });
    assert_eq!(t.last().map(|h| h.node_id), Some(NodeId::ArmDriver as u64));
    assert_eq!(t.hops()[0].node_id, NodeId::Simulator as u64);
}
