//! Messages between real processes through iceoryx2: every message type
//! through a relay process, with the relay's hop appended; and a publisher
//! killed with SIGKILL and restarted.

use std::cell::RefCell;
use std::time::Duration;
use uam_msgs::*;
use uam_runtime::{
    CommonArgs, Flow, Input, InputId, Ipc, Publisher, Runtime, Subscriber, mono_ns, trace,
};
use uam_test_support::{spawn_test_child, unique_prefix, wait_for};

fn echo<T: Message>(t: &Topic<T>) -> Topic<T> {
    Topic::owned(format!("echo/{}", t.name()))
}

/// A type-erased relay from a topic to `echo/<topic>`.
trait Relay {
    fn input(&self) -> &dyn Input;
    fn pump(&self);
}

struct Pair<T: Message> {
    sub: Subscriber<T>,
    out: RefCell<Publisher<T>>,
}

impl<T: Message> Relay for Pair<T> {
    fn input(&self) -> &dyn Input {
        &self.sub
    }
    fn pump(&self) {
        while let Some(r) = self.sub.receive() {
            let mut m = r.msg;
            m.header_mut().trace =
                trace::forward(&m.header().trace, NodeId::Estimator, r.recv_ns, mono_ns());
            self.out.borrow_mut().publish(m).expect("publish");
        }
    }
}

fn pair<T: Message>(ipc: &Ipc, t: Topic<T>) -> Box<dyn Relay> {
    Box::new(Pair {
        sub: ipc.subscriber(&t).expect("sub"),
        out: RefCell::new(ipc.publisher(&echo(&t)).expect("pub")),
    })
}

fn relay_main() {
    let args = CommonArgs {
        ipc_prefix: std::env::var("UAM_IPC_PREFIX").unwrap(),
        ..Default::default()
    };
    let mut airframe = uam_config::Airframe::paper();
    if let Ok(us) = std::env::var("UAM_TEST_SPIN_US") {
        airframe.runtime.spin_us = us.parse().unwrap();
    }
    let mut rt = Runtime::new("relay", NodeId::Estimator, &args, &airframe).unwrap();
    let ipc = rt.ipc();
    let relays: Vec<Box<dyn Relay>> = vec![
        pair(ipc, topics::MOCAP_BODY),
        pair(ipc, topics::MOCAP_TARGET),
        pair(ipc, topics::ARM_JOINT_STATE),
        pair(ipc, topics::AUTOPILOT_STATE),
        pair(ipc, topics::STATE),
        pair(ipc, topics::PLAN_BODY_VELOCITY),
        pair(ipc, topics::PLAN_JOINT_VELOCITY),
        pair(ipc, topics::PLAN_GRIPPER),
        pair(ipc, topics::PLAN_STATUS),
        pair(ipc, topics::TRACE_HOPS),
        pair(ipc, topics::SIM_CLOCK),
        pair(ipc, topics::health("other")),
    ];
    let ids: Vec<InputId> = relays.iter().map(|r| rt.attach(r.input())).collect();
    rt.spin(|_, ev| {
        for (id, relay) in ids.iter().zip(&relays) {
            if ev.is(*id) {
                relay.pump();
            }
        }
        Flow::Continue
    })
    .unwrap();
}

fn publisher_main() {
    let prefix = std::env::var("UAM_IPC_PREFIX").unwrap();
    let generation: u64 = std::env::var("UAM_TEST_GEN").unwrap().parse().unwrap();
    let ipc = Ipc::new("test-publisher", &prefix).unwrap();
    let mut p = ipc.publisher(&topics::MOCAP_BODY).unwrap();
    loop {
        let m = MocapPose {
            tracked: generation,
            ..Default::default()
        };
        p.publish(m).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A service with a 5 s health period that turns Degraded on its first
/// `mocap/body` message.
fn flagger_main() {
    let args = CommonArgs {
        ipc_prefix: std::env::var("UAM_IPC_PREFIX").unwrap(),
        ..Default::default()
    };
    let mut airframe = uam_config::Airframe::paper();
    airframe.rates.health_hz = 0.2;
    let mut rt = Runtime::new("flagger", NodeId::Estimator, &args, &airframe).unwrap();
    let sub = rt.ipc().subscriber(&topics::MOCAP_BODY).unwrap();
    let id = rt.attach(&sub);
    rt.spin(|ctx, ev| {
        if ev.is(id) {
            while sub.receive().is_some() {}
            ctx.health.state = Some(ServiceState::Degraded);
        }
        Flow::Continue
    })
    .unwrap();
}

#[test]
fn child_entry() {
    match std::env::var("UAM_TEST_CHILD").as_deref() {
        Ok("relay") => relay_main(),
        Ok("publisher") => publisher_main(),
        Ok("flagger") => flagger_main(),
        _ => {}
    }
}

/// Sends `msg` on `t` and waits for it on `echo/t`; checks the payload and the relay's hop.
fn round_trip<T: Message + PartialEq>(ipc: &Ipc, t: Topic<T>, mut msg: T) {
    let back = ipc.subscriber(&echo(&t)).unwrap();
    let mut out = ipc.publisher(&t).unwrap();
    let sent_ns = mono_ns();
    msg.header_mut().stamp_ns = 42;
    msg.header_mut().trace = trace::start(99, NodeId::Simulator, sent_ns, sent_ns);
    // The relay's subscriber may connect a moment after ours: resend until echoed.
    let got = wait_for(Duration::from_secs(5), || {
        out.publish(msg).unwrap();
        std::thread::sleep(Duration::from_millis(5));
        back.latest()
    })
    .unwrap_or_else(|| panic!("no echo on {}", t.name()));
    let mut m = got.msg;
    let hops = m.header().trace.hops().to_vec();
    assert_eq!(hops.len(), 2, "{}: {hops:?}", t.name());
    assert_eq!(hops[0].node_id, NodeId::Simulator as u64);
    assert_eq!(hops[1].node_id, NodeId::Estimator as u64);
    assert!(
        hops[1].recv_ns >= sent_ns && hops[1].send_ns >= hops[1].recv_ns,
        "{hops:?}"
    );
    assert!(got.recv_ns >= hops[1].send_ns);
    assert_eq!(m.header().trace.trace_id, 99);
    assert_eq!(m.header().stamp_ns, 42);
    *m.header_mut() = *msg.header();
    assert_eq!(m, msg, "payload of {} changed on the way", t.name());
}

#[test]
fn every_message_type_crosses_processes_with_a_hop_appended() {
    let prefix = unique_prefix("relay");
    let ipc = Ipc::new("test-parent", &prefix).unwrap();
    let health = ipc.subscriber(&topics::health("relay")).unwrap();
    let _child = spawn_test_child("child_entry", "relay", &prefix, &[]).expect("spawn child");
    wait_for(Duration::from_secs(10), || health.receive()).expect("relay never became ready");

    let q = [0.1, 0.2, 0.3, 0.4, 0.0, 0.0, 0.0, 0.0];
    round_trip(
        &ipc,
        topics::MOCAP_BODY,
        MocapPose {
            position_w_m: [1.0, 2.0, 3.0],
            rpy_rad: [0.1, 0.2, 0.3],
            tracked: 1,
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::MOCAP_TARGET,
        MocapPose {
            position_w_m: [-1.0, 0.5, 0.7],
            tracked: 1,
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::ARM_JOINT_STATE,
        JointState {
            count: 4,
            q_rad: q,
            qdot_radps: q,
            goal_rad: q,
            servo_ok_mask: 0b1011,
            gripper_closed: 1,
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::AUTOPILOT_STATE,
        AutopilotState {
            position_w_m: [1.0, 1.0, 1.0],
            armed: 1,
            mode: FlightMode::Offboard as u64,
            custom_mode: 6 << 16,
            heartbeat_ok: 1,
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::STATE,
        UamState {
            valid: 1,
            joint_count: 4,
            q_rad: q,
            ee_position_w_m: [0.4, 0.0, 0.9],
            target_velocity_w_mps: [0.1, 0.0, 0.0],
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::PLAN_BODY_VELOCITY,
        BodyVelocityRef {
            velocity_w_mps: [0.5, -0.2, 0.1],
            yaw_rate_radps: 0.3,
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::PLAN_JOINT_VELOCITY,
        JointVelocityRef {
            count: 4,
            qdot_radps: q,
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::PLAN_GRIPPER,
        GripperCmd {
            close: 1,
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::PLAN_STATUS,
        PlannerStatus {
            phase: Phase::Approach as u64,
            level_count: 3,
            residual_norm: [0.1, 0.0, 0.2, 0.0, 0.0, 0.0],
            solve_time_us: 12.5,
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::TRACE_HOPS,
        HopTrace {
            sink: NodeId::ArmDriver as u64,
            wire_ns: 123,
            ref_seq: 7,
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::SIM_CLOCK,
        SimClock {
            sim_ns: 1_000_000,
            speed: 4.0,
            running: 1,
            ..Default::default()
        },
    );
    round_trip(
        &ipc,
        topics::health("other"),
        Health {
            node_id: NodeId::Planner as u64,
            state: ServiceState::Degraded as u64,
            counters: [1, 2, 3, 4, 5, 6, 7, 8],
            detail: Text::new("stale state"),
            ..Default::default()
        },
    );
}

#[test]
fn a_spinning_loop_relays_every_message_of_a_periodic_stream_in_order() {
    let prefix = unique_prefix("relay-spin");
    let ipc = Ipc::new("test-parent", &prefix).unwrap();
    let health = ipc.subscriber(&topics::health("relay")).unwrap();
    let back = ipc.subscriber(&echo(&topics::MOCAP_BODY)).unwrap();
    let mut out = ipc.publisher(&topics::MOCAP_BODY).unwrap();
    let _child = spawn_test_child(
        "child_entry",
        "relay",
        &prefix,
        &[("UAM_TEST_SPIN_US", "200")],
    )
    .expect("spawn child");
    wait_for(Duration::from_secs(10), || health.receive()).expect("relay never became ready");
    // Until the relay's subscriber is connected, nothing comes back.
    wait_for(Duration::from_secs(5), || {
        out.publish(MocapPose::default()).unwrap();
        std::thread::sleep(Duration::from_millis(5));
        back.receive()
    })
    .expect("no echo");
    std::thread::sleep(Duration::from_millis(50));
    while back.receive().is_some() {}
    // A 500 Hz stream, then a burst of 10 back to back (within the
    // subscribers' buffers of 16): the loop expects the periodic messages
    // and polls after each one.
    let mut sent = Vec::new();
    let mut got = Vec::new();
    for k in 0..210u64 {
        let m = MocapPose {
            tracked: 1000 + k,
            ..Default::default()
        };
        out.publish(m).unwrap();
        sent.push(1000 + k);
        if k < 200 {
            std::thread::sleep(Duration::from_millis(2));
            while let Some(r) = back.receive() {
                got.push(r.msg.tracked);
            }
        }
    }
    wait_for(Duration::from_secs(5), || {
        while let Some(r) = back.receive() {
            got.push(r.msg.tracked);
        }
        (got.len() >= sent.len()).then_some(())
    });
    assert_eq!(got, sent);
}

#[test]
fn subscriber_receives_again_after_the_publisher_is_killed_and_restarted() {
    let prefix = unique_prefix("kill");
    let ipc = Ipc::new("test-subscriber", &prefix).unwrap();
    let sub = ipc.subscriber(&topics::MOCAP_BODY).unwrap();
    let gen_of = |g: u64| {
        move |m: Option<uam_runtime::Received<MocapPose>>| m.filter(|m| m.msg.tracked == g)
    };

    let mut first = spawn_test_child(
        "child_entry",
        "publisher",
        &prefix,
        &[("UAM_TEST_GEN", "1")],
    )
    .expect("spawn child");
    wait_for(Duration::from_secs(10), || gen_of(1)(sub.receive()))
        .expect("no message from the first publisher");
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(first.id() as i32),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap();
    let status = first.wait().unwrap();
    assert!(!status.success());
    while sub.receive().is_some() {}

    let _second = spawn_test_child(
        "child_entry",
        "publisher",
        &prefix,
        &[("UAM_TEST_GEN", "2")],
    )
    .expect("spawn child");
    wait_for(Duration::from_secs(10), || gen_of(2)(sub.receive()))
        .expect("no message after the restart");
}

#[test]
fn a_change_of_health_state_is_published_at_once_not_at_the_next_period() {
    let prefix = unique_prefix("flag");
    let ipc = Ipc::new("test-parent", &prefix).unwrap();
    let health = ipc.subscriber(&topics::health("flagger")).unwrap();
    let _child = spawn_test_child("child_entry", "flagger", &prefix, &[]).expect("spawn child");
    // The first health (Ok) goes out when the loop starts.
    wait_for(Duration::from_secs(10), || {
        health
            .receive()
            .filter(|h| h.msg.state == ServiceState::Ok as u64)
    })
    .expect("the first health");
    let mut out = ipc.publisher(&topics::MOCAP_BODY).unwrap();
    let sent = std::time::Instant::now();
    let degraded = wait_for(Duration::from_secs(10), || {
        out.publish(MocapPose::default()).unwrap();
        std::thread::sleep(Duration::from_millis(5));
        health
            .receive()
            .filter(|h| h.msg.state == ServiceState::Degraded as u64)
    });
    assert!(degraded.is_some(), "no Degraded health");
    // The period is 5 s; the change came with the first message.
    let after = sent.elapsed();
    assert!(
        after < Duration::from_millis(2_500),
        "Degraded after {after:?}"
    );
}
