//! After warm-up, the bridge's per-reference setpoint step performs no heap
//! allocation: the reference taken by the core, the poll that decides the
//! setpoint, and each action encoded as MAVLink 2 and sent over a real UDP
//! socket. The autopilot is the emulated PX4 in lockstep (its side is not
//! counted); the bridge engages it and then forwards the references.

use std::net::UdpSocket;
use std::time::Duration;

use uam_mavlink_bridge::{Action, Bridge, BridgeConfig, EngagementState, Reference};
use uam_mavlink_link::{LinkConfig, MavHeader, MavLink, VelocitySetpoint};
use uam_px4_emu::{EmulatorConfig, PlantState, Px4Emulator};
use uam_test_support::{CountingAlloc, count_allocations, counter_works};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

const MS: u64 = 1_000_000;
const FROM_AP: MavHeader = MavHeader {
    system_id: 1,
    component_id: 1,
    sequence: 0,
};
const FROM_BRIDGE: MavHeader = MavHeader {
    system_id: 1,
    component_id: 191,
    sequence: 0,
};

#[test]
fn no_allocation_per_reference_setpoint_step_after_warm_up() {
    assert!(counter_works(), "the counting allocator is not installed");
    let peer = UdpSocket::bind("127.0.0.1:0").expect("bind the autopilot's socket");
    peer.set_read_timeout(Some(Duration::from_secs(2)))
        .expect("timeout");
    let url = format!("udpout:{}", peer.local_addr().expect("addr"));
    let link = MavLink::open(&LinkConfig::new(url, 1, 191)).expect("link");
    let mut bridge = Bridge::new(BridgeConfig {
        request_offboard: true,
        request_arm: true,
        ..BridgeConfig::default()
    })
    .expect("bridge");
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    let mut actions: Vec<Action> = Vec::with_capacity(8);
    let mut allocating = Vec::new();
    let mut setpoints = 0;
    let mut buf = [0u8; 512];
    let warm_up_ms = 2_000;
    // A reference every 10 ms (the planner at 100 Hz), the bridge polled
    // every millisecond as its loop does.
    for t in 0..6_000u64 {
        let now = t * MS;
        let reference = (t % 10 == 0).then(|| Reference {
            stamp_ns: now,
            setpoint: VelocitySetpoint {
                velocity_enu_mps: [0.3 * (t as f64 * 1e-3).sin(), 0.1, -0.05],
                yaw_rate_radps: 0.02,
            },
        });
        let ((), n) = count_allocations(|| {
            if let Some(r) = reference {
                bridge.on_reference(now, r);
            }
            bridge.poll_into(now, &mut actions);
            for a in &actions {
                link.send(a.message()).expect("send");
            }
        });
        if t >= warm_up_ms && reference.is_some() && n > 0 {
            allocating.push((t, n));
        }
        // The autopilot's side, not counted: it reads what went out and answers.
        for a in actions.drain(..) {
            let (len, _) = peer.recv_from(&mut buf).expect("a frame on the wire");
            assert!(len > 0);
            if matches!(a, Action::SendSetpoint { .. }) && t >= warm_up_ms {
                setpoints += 1;
            }
            for reply in ap.handle(now, &FROM_BRIDGE, a.message()) {
                bridge.on_message(now, &FROM_AP, &reply);
            }
        }
        for m in ap.tick(now, &PlantState::default()) {
            bridge.on_message(now, &FROM_AP, &m);
        }
    }
    assert_eq!(bridge.state(), EngagementState::Engaged);
    assert!(bridge.autopilot_engaged());
    assert!(
        setpoints >= 300,
        "{setpoints} setpoints sent after the warm-up"
    );
    assert!(
        allocating.is_empty(),
        "{} reference cycles allocated (ms, count): {:?}",
        allocating.len(),
        &allocating[..allocating.len().min(20)]
    );
}
