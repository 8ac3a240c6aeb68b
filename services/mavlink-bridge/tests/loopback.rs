//! The bridge core and the link wrapper against the emulated autopilot over
//! loopback UDP (PX4 SITL layout: the bridge listens, the autopilot sends to it).

use std::net::UdpSocket;
use std::sync::Arc;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use uam_mavlink_bridge::{
    Action, Bridge, BridgeConfig, EngagementState, Reference, SetpointSource,
};
use uam_mavlink_link::messages::COMPONENT_ONBOARD_COMPUTER;
use uam_mavlink_link::{LinkConfig, MavLink, Px4Mode, VelocitySetpoint};
use uam_px4_emu::{
    AutopilotHandle, Clock, EmulatedAutopilot, EmulatorConfig, PlantState, WallClock,
};

const MS: u64 = 1_000_000;

/// A sent setpoint: when, what, from where.
type Sent = (u64, VelocitySetpoint, SetpointSource);

struct Loop {
    clock: Arc<WallClock>,
    link: MavLink,
    bridge: Bridge,
    ap: AutopilotHandle,
    plant: PlantState,
    plant_ns: u64,
    sent: Vec<Sent>,
}

impl Loop {
    /// Runs the bridge loop (and a kinematic plant) for `dur_ms`, feeding a
    /// reference every 20 ms when `reference` is given; stops early when `until` holds.
    fn run(
        &mut self,
        dur_ms: u64,
        reference: Option<VelocitySetpoint>,
        until: impl Fn(&Self) -> bool,
    ) {
        let end = self.clock.now_ns() + dur_ms * MS;
        let mut next_ref = self.clock.now_ns();
        while self.clock.now_ns() < end && !until(self) {
            let now = self.clock.now_ns();
            if let Some(sp) = reference
                && now >= next_ref
            {
                self.bridge.on_reference(
                    now,
                    Reference {
                        stamp_ns: now,
                        setpoint: sp,
                    },
                );
                next_ref = now + 20 * MS;
            }
            for a in self.bridge.poll(now) {
                self.link.send(a.message()).unwrap();
                if let Action::SendSetpoint {
                    setpoint, source, ..
                } = a
                {
                    self.sent.push((now, setpoint, source));
                }
            }
            let wait = self
                .bridge
                .next_deadline_ns()
                .saturating_sub(self.clock.now_ns())
                .clamp(100_000, MS);
            if let Ok(Some((h, m))) = self.link.recv_timeout(Duration::from_nanos(wait)) {
                self.bridge.on_message(self.clock.now_ns(), &h, &m);
            }
            self.step_plant();
        }
    }

    fn step_plant(&mut self) {
        let now = self.clock.now_ns();
        let dt = (now - self.plant_ns) as f64 * 1e-9;
        self.plant_ns = now;
        let cmd = self.ap.command();
        let v = if cmd.armed {
            cmd.setpoint
        } else {
            VelocitySetpoint::ZERO
        };
        for i in 0..3 {
            self.plant.position_enu_m[i] += v.velocity_enu_mps[i] * dt;
        }
        self.plant.velocity_enu_mps = v.velocity_enu_mps;
        self.plant.rpy_rad[2] += v.yaw_rate_radps * dt;
        self.plant.body_rates_flu_radps = [0.0, 0.0, v.yaw_rate_radps];
        self.ap.set_plant(self.plant);
    }

    /// Position and yaw as the bridge sees them through the telemetry (ENU).
    fn seen(&self) -> ([f64; 3], f64) {
        let v = self.bridge.autopilot();
        let p = v
            .local_position
            .expect("LOCAL_POSITION_NED")
            .value
            .position_enu_m;
        let yaw = v.attitude.expect("ATTITUDE").value.rpy_rad[2];
        (p, yaw)
    }
}

fn sp(x: f64, y: f64, z: f64, r: f64) -> VelocitySetpoint {
    VelocitySetpoint {
        velocity_enu_mps: [x, y, z],
        yaw_rate_radps: r,
    }
}

#[test]
fn engages_moves_the_vehicle_survives_garbage_and_falls_back_to_hold() {
    let clock = Arc::new(WallClock::new());
    let link = MavLink::open(&LinkConfig::new(
        "udpin:127.0.0.1:0",
        1,
        COMPONENT_ONBOARD_COMPUTER,
    ))
    .unwrap();
    let port = link.local_addr().unwrap().port();
    let autopilot = EmulatedAutopilot::spawn(
        &LinkConfig::new(format!("udpout:127.0.0.1:{port}"), 1, 1),
        EmulatorConfig::no_ev_needed(),
        clock.clone(),
    )
    .unwrap();
    let mut lp = Loop {
        plant_ns: clock.now_ns(),
        clock,
        link,
        // Bench keys: the bridge engages the vehicle itself.
        bridge: Bridge::new(BridgeConfig {
            request_offboard: true,
            request_arm: true,
            ..BridgeConfig::default()
        })
        .unwrap(),
        ap: autopilot.handle(),
        plant: PlantState {
            position_enu_m: [0.0, 0.0, 2.0],
            ..PlantState::default()
        },
        sent: Vec::new(),
    };

    // 1. Engagement: stream zero references until OFFBOARD and armed.
    lp.run(5_000, Some(VelocitySetpoint::ZERO), |l| {
        l.bridge.state() == EngagementState::Engaged
    });
    assert_eq!(lp.bridge.state(), EngagementState::Engaged);
    lp.run(100, Some(VelocitySetpoint::ZERO), |_| false);
    let cmd = lp.ap.command();
    assert!(cmd.armed && cmd.mode == Px4Mode::Offboard, "{cmd:?}");

    // 2. Each axis and yaw, positive and negative: the vehicle moves that way,
    //    as seen both in the plant and through the telemetry the bridge parses.
    let moves = [
        sp(0.5, 0.0, 0.0, 0.0),
        sp(-0.5, 0.0, 0.0, 0.0),
        sp(0.0, 0.5, 0.0, 0.0),
        sp(0.0, -0.5, 0.0, 0.0),
        sp(0.0, 0.0, 0.5, 0.0),
        sp(0.0, 0.0, -0.5, 0.0),
        sp(0.0, 0.0, 0.0, 0.4),
        sp(0.0, 0.0, 0.0, -0.4),
    ];
    for m in moves {
        let (p0, yaw0) = lp.seen();
        let truth0 = lp.plant;
        lp.run(500, Some(m), |_| false);
        lp.run(60, Some(VelocitySetpoint::ZERO), |_| false); // let telemetry catch up
        let (p1, yaw1) = lp.seen();
        for i in 0..3 {
            // 0.5 m/s for 0.5 s: about 0.25 m; ask for more than 0.1 m in the right direction.
            let commanded = m.velocity_enu_mps[i];
            let want = commanded.signum() * 0.1;
            let (seen, truth) = (
                p1[i] - p0[i],
                lp.plant.position_enu_m[i] - truth0.position_enu_m[i],
            );
            if commanded == 0.0 {
                assert!(
                    seen.abs() < 0.03 && truth.abs() < 0.03,
                    "{m:?} axis {i}: {seen} {truth}"
                );
            } else {
                assert!(
                    seen * want.signum() > want.abs() && truth * want.signum() > want.abs(),
                    "{m:?} axis {i}: {seen} {truth}"
                );
            }
        }
        let dyaw = yaw1 - yaw0;
        if m.yaw_rate_radps == 0.0 {
            assert!(dyaw.abs() < 0.03, "{m:?}: yaw {dyaw}");
        } else {
            assert!(dyaw * m.yaw_rate_radps.signum() > 0.08, "{m:?}: yaw {dyaw}");
        }
    }

    // 3. 10 000 random datagrams at the bridge's port while it flies.
    let garbage = std::thread::spawn(move || {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(42);
        for i in 0..10_000 {
            let len = rng.random_range(1..300);
            let mut d: Vec<u8> = (0..len).map(|_| rng.random()).collect();
            if i % 2 == 0 {
                d[0] = if i % 4 == 0 { 0xFD } else { 0xFE };
            }
            s.send_to(&d, ("127.0.0.1", port)).unwrap();
            if i % 20 == 0 {
                std::thread::sleep(Duration::from_micros(500));
            }
        }
    });
    while !garbage.is_finished() {
        lp.run(50, Some(VelocitySetpoint::ZERO), |_| false);
    }
    garbage.join().unwrap();
    lp.run(300, Some(VelocitySetpoint::ZERO), |_| false);
    let stats = lp.link.stats();
    assert!(
        stats.rx_garbage_datagrams >= 9_500 && stats.rx_garbage_datagrams <= 10_000,
        "{stats:?}"
    );
    assert_eq!(lp.bridge.state(), EngagementState::Engaged);
    assert_eq!(lp.ap.command().mode, Px4Mode::Offboard);
    assert!(!lp.bridge.autopilot().lost);

    // 4. The planner stops: zero setpoints within 150 ms, streaming stops after
    //    1 s, and the autopilot falls back to hold 1 s after the last setpoint.
    lp.run(200, Some(sp(0.2, 0.0, 0.0, 0.0)), |_| false);
    let last_ref = lp.sent.iter().rev().find_map(|(_, _, s)| match s {
        SetpointSource::Reference { stamp_ns } => Some(*stamp_ns),
        SetpointSource::Hover => None,
    });
    let last_ref = last_ref.unwrap();
    let from = lp.sent.len();
    lp.run(3_000, None, |l| l.ap.command().mode == Px4Mode::AutoLoiter);
    let hold_at = lp.clock.now_ns();
    let after = &lp.sent[from..];
    let first_zero = after
        .iter()
        .find(|(_, v, _)| *v == VelocitySetpoint::ZERO)
        .unwrap()
        .0;
    assert!(
        first_zero - last_ref <= 150 * MS,
        "zero after {} ms",
        (first_zero - last_ref) / MS
    );
    let last_sent = after.last().unwrap().0;
    assert!(
        after
            .iter()
            .all(|(t, v, _)| *t < first_zero || *v == VelocitySetpoint::ZERO)
    );
    assert_eq!(lp.ap.command().mode, Px4Mode::AutoLoiter);
    let gap = (hold_at - last_sent) / MS;
    assert!(
        (1_000..1_300).contains(&gap),
        "hold {gap} ms after the last setpoint"
    );
    assert_eq!(lp.ap.command().setpoint, VelocitySetpoint::ZERO);
    assert_eq!(lp.bridge.state(), EngagementState::NotStreaming);
    eprintln!(
        "zero {} ms after the last reference, hold {gap} ms after the last setpoint, {} garbage datagrams counted",
        (first_zero - last_ref) / MS,
        stats.rx_garbage_datagrams
    );
    autopilot.stop();
}
