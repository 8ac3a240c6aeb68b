//! The emulated autopilot over loopback UDP, flown with MAVSDK's exact
//! message sequences (`offboard_impl.cpp`, `action_impl.cpp`,
//! `system_impl.cpp` of MAVSDK): the type masks and frames of its offboard
//! setpoints, streamed at its 20 Hz, its DO_SET_MODE, arm, takeoff and land
//! commands with NaN in every parameter it leaves unset. The test owns the
//! clock and a kinematic plant that follows the autopilot's command; the
//! flight mode is read from the HEARTBEAT's `custom_mode` as PX4 packs it
//! (`px4_custom_mode.h`: main mode in bits 16–23, sub mode in 24–31).

use std::f64::consts::FRAC_PI_2;
use std::sync::Arc;
use std::time::{Duration, Instant};

use uam_mavlink_link::mavlink::dialects::common::{
    COMMAND_LONG_DATA, MavCmd, MavFrame, MavMessage, MavModeFlag, MavResult,
    PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use uam_mavlink_link::{LinkConfig, MavLink};
use uam_px4_emu::{
    AutopilotHandle, Clock, EmulatedAutopilot, EmulatorConfig, ManualClock, OffboardLossAction,
    PlantState,
};

const MS: u64 = 1_000_000;
/// MAVSDK's offboard setpoint period (`SEND_INTERVAL_S`, 20 Hz).
const SEND_PERIOD_MS: u64 = 50;
/// The plant's step, ms.
const STEP_MS: u64 = 10;

// MAVSDK's type masks (offboard_impl.cpp).
const IGNORE_X: u16 = 1 << 0;
const IGNORE_Y: u16 = 1 << 1;
const IGNORE_Z: u16 = 1 << 2;
const IGNORE_VX: u16 = 1 << 3;
const IGNORE_VY: u16 = 1 << 4;
const IGNORE_VZ: u16 = 1 << 5;
const IGNORE_AX: u16 = 1 << 6;
const IGNORE_AY: u16 = 1 << 7;
const IGNORE_AZ: u16 = 1 << 8;
const IGNORE_YAW: u16 = 1 << 10;
const IGNORE_YAW_RATE: u16 = 1 << 11;

// px4_custom_mode.h
const MAIN_POSCTL: u8 = 3;
const MAIN_AUTO: u8 = 4;
const MAIN_OFFBOARD: u8 = 6;
const SUB_TAKEOFF: u8 = 2;
const SUB_LOITER: u8 = 3;
const SUB_LAND: u8 = 6;

/// MAVSDK's system and component ids (its default: 245, MISSIONPLANNER).
const MAVSDK_SYSTEM: u8 = 245;
const MAVSDK_COMPONENT: u8 = 190;

fn position_target(
    frame: MavFrame,
    mask: u16,
    p: [f32; 3],
    v: [f32; 3],
    yaw: f32,
    yaw_rate: f32,
) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: 0,
        x: p[0],
        y: p[1],
        z: p[2],
        vx: v[0],
        vy: v[1],
        vz: v[2],
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw,
        yaw_rate,
        type_mask: PositionTargetTypemask::from_bits_retain(mask),
        target_system: 1,
        target_component: 1,
        coordinate_frame: frame,
    })
}

/// `offboard.set_velocity_ned(VelocityNedYaw)`.
fn velocity_ned_yaw(north: f32, east: f32, down: f32, yaw_deg: f32) -> MavMessage {
    position_target(
        MavFrame::MAV_FRAME_LOCAL_NED,
        IGNORE_X | IGNORE_Y | IGNORE_Z | IGNORE_AX | IGNORE_AY | IGNORE_AZ | IGNORE_YAW_RATE,
        [0.0; 3],
        [north, east, down],
        yaw_deg.to_radians(),
        0.0,
    )
}

/// `offboard.set_position_ned(PositionNedYaw)`.
fn position_ned_yaw(north: f32, east: f32, down: f32, yaw_deg: f32) -> MavMessage {
    position_target(
        MavFrame::MAV_FRAME_LOCAL_NED,
        IGNORE_VX | IGNORE_VY | IGNORE_VZ | IGNORE_AX | IGNORE_AY | IGNORE_AZ | IGNORE_YAW_RATE,
        [north, east, down],
        [0.0; 3],
        yaw_deg.to_radians(),
        0.0,
    )
}

/// `offboard.set_velocity_body(VelocityBodyYawspeed)`.
#[allow(deprecated)] // MAV_FRAME_BODY_NED: what MAVSDK sends and PX4 takes
fn velocity_body_yawspeed(forward: f32, right: f32, down: f32, yawspeed_deg_s: f32) -> MavMessage {
    position_target(
        MavFrame::MAV_FRAME_BODY_NED,
        IGNORE_X | IGNORE_Y | IGNORE_Z | IGNORE_AX | IGNORE_AY | IGNORE_AZ | IGNORE_YAW,
        [0.0; 3],
        [forward, right, down],
        0.0,
        yawspeed_deg_s.to_radians(),
    )
}

/// A COMMAND_LONG as MAVSDK's command sender makes it: unset parameters NaN.
fn command(command: MavCmd, params: [Option<f32>; 7]) -> MavMessage {
    let p = params.map(|p| p.unwrap_or(f32::NAN));
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

/// `make_command_px4_mode`: param1 custom mode enabled (and armed), main, sub.
fn set_flight_mode(armed: bool, main: u8, sub: u8) -> MavMessage {
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    command(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [
            Some(f32::from(base.bits())),
            Some(f32::from(main)),
            Some(f32::from(sub)),
            None,
            None,
            None,
            None,
        ],
    )
}

fn arm() -> MavMessage {
    command(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [Some(1.0), None, None, None, None, None, None],
    )
}

fn gcs_heartbeat() -> MavMessage {
    use uam_mavlink_link::mavlink::dialects::common::{
        HEARTBEAT_DATA, MavAutopilot, MavState, MavType,
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// A MAVSDK-style client, the emulated autopilot it flies and the plant.
struct Flight {
    _ap: EmulatedAutopilot,
    handle: AutopilotHandle,
    clock: Arc<ManualClock>,
    link: MavLink,
    plant: PlantState,
    /// The streamed setpoint (MAVSDK's call_every), if any.
    streaming: Option<MavMessage>,
    next_send_ms: u64,
    /// The last HEARTBEAT: main mode, sub mode, armed.
    heartbeat: Option<(u8, u8, bool)>,
    /// Every message received since the last [`Flight::take`].
    received: Vec<MavMessage>,
}

impl Flight {
    /// MAVSDK's `offboard.start()` (DO_SET_MODE OFFBOARD) and then
    /// `action.arm()`, each accepted.
    fn start_offboard_and_arm(&mut self) {
        assert_eq!(
            self.ack(&set_flight_mode(false, MAIN_OFFBOARD, 0)),
            MavResult::MAV_RESULT_ACCEPTED,
            "offboard.start()"
        );
        assert_eq!(
            self.ack(&arm()),
            MavResult::MAV_RESULT_ACCEPTED,
            "action.arm()"
        );
    }

    fn new(config: EmulatorConfig, plant: PlantState) -> Self {
        let clock = Arc::new(ManualClock::new(0));
        let ap = EmulatedAutopilot::spawn(
            &LinkConfig::new("udpin:127.0.0.1:0", 1, 1),
            config,
            clock.clone(),
        )
        .expect("autopilot");
        let handle = ap.handle();
        handle.set_plant(plant);
        let port = ap.local_addr().expect("port").port();
        let link = MavLink::open(&LinkConfig::new(
            format!("udpout:127.0.0.1:{port}"),
            MAVSDK_SYSTEM,
            MAVSDK_COMPONENT,
        ))
        .expect("client link");
        let mut f = Flight {
            _ap: ap,
            handle,
            clock,
            link,
            plant,
            streaming: None,
            next_send_ms: 0,
            heartbeat: None,
            received: Vec::new(),
        };
        // MAVSDK's first message makes the autopilot know its peer.
        f.send(&command(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [Some(148.0), None, None, None, None, None, None],
        ));
        f.step(0);
        f
    }

    fn now_ms(&self) -> u64 {
        self.clock.now_ns() / MS
    }

    fn send(&self, m: &MavMessage) {
        self.link.send(m).expect("send");
    }

    /// Reads what arrived; keeps the last heartbeat; returns a COMMAND_ACK's result if one came.
    fn drain(&mut self) -> Option<(MavCmd, MavResult)> {
        let mut ack = None;
        while let Ok(Some((_, m))) = self.link.recv_timeout(Duration::from_millis(0)) {
            self.received.push(m.clone());
            match m {
                MavMessage::HEARTBEAT(h) => {
                    let main = ((h.custom_mode >> 16) & 0xFF) as u8;
                    let sub = ((h.custom_mode >> 24) & 0xFF) as u8;
                    let armed = h
                        .base_mode
                        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                    self.heartbeat = Some((main, sub, armed));
                }
                MavMessage::COMMAND_ACK(a) => {
                    assert_eq!(
                        (a.target_system, a.target_component),
                        (MAVSDK_SYSTEM, MAVSDK_COMPONENT),
                        "ACK addressed to the sender"
                    );
                    ack = Some((a.command, a.result));
                }
                _ => {}
            }
        }
        ack
    }

    /// Sends a command and waits (wall time, the clock stands) for its ACK.
    fn ack(&mut self, m: &MavMessage) -> MavResult {
        self.send(m);
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            if let Some((_, r)) = self.drain() {
                return r;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        panic!("no COMMAND_ACK");
    }

    /// Waits until the autopilot's thread has run at the clock's time.
    fn sync(&self) {
        let now = self.clock.now_ns();
        let deadline = Instant::now() + Duration::from_secs(3);
        while self.handle.status().now_ns < now {
            assert!(Instant::now() < deadline, "the autopilot does not run");
            std::thread::yield_now();
        }
    }

    /// Sends one setpoint now (as MAVSDK's `set_*` does) and streams it from now on.
    fn set_setpoint(&mut self, m: MavMessage) {
        let before = self.handle.status().stats.setpoints;
        self.send(&m);
        let deadline = Instant::now() + Duration::from_secs(3);
        while self.handle.status().stats.setpoints == before {
            assert!(Instant::now() < deadline, "setpoint not taken");
            std::thread::sleep(Duration::from_micros(200));
        }
        self.streaming = Some(m);
        self.next_send_ms = self.now_ms() + SEND_PERIOD_MS;
    }

    /// `offboard.stop()` stops the stream first.
    fn stop_streaming(&mut self) {
        self.streaming = None;
    }

    /// Advances `ms` in plant steps: the stream goes out, the plant follows
    /// the command.
    fn step(&mut self, ms: u64) {
        let end = self.now_ms() + ms;
        loop {
            self.sync();
            let cmd = self.handle.command();
            if self.now_ms() >= end {
                // Read what came only now: an empty socket's read waits a
                // timer tick of the kernel.
                self.drain();
                break;
            }
            let dt = STEP_MS as f64 * 1e-3;
            let v = cmd.setpoint.velocity_enu_mps;
            for (p, v) in self.plant.position_enu_m.iter_mut().zip(v) {
                *p += v * dt;
            }
            self.plant.velocity_enu_mps = v;
            self.plant.rpy_rad[2] = uam_kinematics::frames::wrap_angle(
                self.plant.rpy_rad[2] + cmd.setpoint.yaw_rate_radps * dt,
            );
            self.plant.body_rates_flu_radps = [0.0, 0.0, cmd.setpoint.yaw_rate_radps];
            self.handle.set_plant(self.plant);
            self.clock.advance_ns(STEP_MS * MS);
            // A GCS heartbeat (MAVSDK sends one a second; the autopilot
            // ignores them) wakes the autopilot's thread at once.
            self.send(&gcs_heartbeat());
            if let Some(m) = &self.streaming
                && self.now_ms() >= self.next_send_ms
            {
                let before = self.handle.status().stats.setpoints;
                self.send(m);
                let deadline = Instant::now() + Duration::from_secs(3);
                while self.handle.status().stats.setpoints == before {
                    assert!(Instant::now() < deadline, "setpoint not taken");
                    std::thread::sleep(Duration::from_micros(200));
                }
                self.next_send_ms += SEND_PERIOD_MS;
            }
        }
    }

    /// The flight mode and armed flag of the newest HEARTBEAT, after one
    /// more heartbeat period (1 s) has passed.
    fn reported(&mut self) -> (u8, u8, bool) {
        self.heartbeat = None;
        self.step(1_000);
        self.heartbeat.expect("a HEARTBEAT a second")
    }

    /// The messages received since the last call.
    fn take(&mut self) -> Vec<MavMessage> {
        self.drain();
        std::mem::take(&mut self.received)
    }

    /// Heading of the plant in NED, degrees.
    fn heading_deg(&self) -> f64 {
        uam_kinematics::frames::yaw_enu_to_ned(self.plant.rpy_rad[2]).to_degrees()
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn velocity_ned_with_yaw_start_arm_move_and_stop_as_mavsdk() {
    let mut f = Flight::new(EmulatorConfig::no_ev_needed(), PlantState::default());
    // offboard.set_velocity_ned({0, 0, 0, 0}): one setpoint, then 20 Hz.
    f.set_setpoint(velocity_ned_yaw(0.0, 0.0, 0.0, 0.0));
    // offboard.start() (DO_SET_MODE OFFBOARD, disarmed), then action.arm().
    f.start_offboard_and_arm();
    assert_eq!(f.reported(), (MAIN_OFFBOARD, 0, true));
    // North 1 m/s, up 0.5 m/s, facing east (yaw 90°).
    let start = f.plant.position_enu_m;
    f.set_setpoint(velocity_ned_yaw(1.0, 0.0, -0.5, 90.0));
    f.step(3_000);
    let p = f.plant.position_enu_m;
    assert!(close(p[1] - start[1], 3.0, 0.1), "3 m north: {p:?}");
    assert!(close(p[0] - start[0], 0.0, 1e-6), "no east: {p:?}");
    assert!(close(p[2] - start[2], 1.5, 0.1), "1.5 m up: {p:?}");
    assert!(
        close(f.heading_deg(), 90.0, 1.0),
        "heading {}",
        f.heading_deg()
    );
    assert_eq!(f.reported(), (MAIN_OFFBOARD, 0, true));
    // offboard.stop(): the stream stops, then DO_SET_MODE Hold.
    f.stop_streaming();
    assert_eq!(
        f.ack(&set_flight_mode(true, MAIN_AUTO, SUB_LOITER)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let held = f.plant.position_enu_m;
    assert_eq!(f.reported(), (MAIN_AUTO, SUB_LOITER, true));
    assert_eq!(f.plant.position_enu_m, held, "Hold: the plant stands");
    assert_eq!(f.handle.status().stats.offboard_losses, 0);
}

#[test]
fn position_ned_is_reached_through_the_position_loop() {
    let mut f = Flight::new(EmulatorConfig::no_ev_needed(), PlantState::default());
    f.set_setpoint(position_ned_yaw(0.0, 0.0, 0.0, 90.0));
    // offboard.start() (DO_SET_MODE OFFBOARD), then action.arm().
    f.start_offboard_and_arm();
    // 4 m north, 2 m west, 3 m up.
    f.set_setpoint(position_ned_yaw(4.0, -2.0, -3.0, 90.0));
    f.step(500);
    // On the way: MPC_XY_P 0.95 on a 4.5 m horizontal error, MPC_Z_P 1 on 3 m,
    // the climb limited to MPC_Z_VEL_MAX_UP (3 m/s).
    let v = f.handle.command().setpoint.velocity_enu_mps;
    assert!(
        v[1] > 0.0 && v[0] < 0.0 && v[2] > 0.0 && v[2] <= 3.0,
        "{v:?}"
    );
    f.step(9_500);
    let p = f.plant.position_enu_m;
    assert!(
        close(p[0], -2.0, 0.01) && close(p[1], 4.0, 0.01) && close(p[2], 3.0, 0.01),
        "at the setpoint: {p:?}"
    );
    assert!(close(f.heading_deg(), 90.0, 0.5));
    assert_eq!(f.reported(), (MAIN_OFFBOARD, 0, true));
}

#[test]
fn velocity_in_the_body_frame_follows_the_heading() {
    // Facing north (ENU yaw π/2, NED heading 0).
    let plant = PlantState {
        rpy_rad: [0.0, 0.0, FRAC_PI_2],
        ..PlantState::default()
    };
    let mut f = Flight::new(EmulatorConfig::no_ev_needed(), plant);
    f.set_setpoint(velocity_body_yawspeed(0.0, 0.0, 0.0, 0.0));
    // offboard.start() (DO_SET_MODE OFFBOARD), then action.arm().
    f.start_offboard_and_arm();
    // 1 m/s to the right: east while facing north.
    f.set_setpoint(velocity_body_yawspeed(0.0, 1.0, 0.0, 0.0));
    f.step(2_000);
    let p = f.plant.position_enu_m;
    assert!(
        close(p[0], 2.0, 0.1) && close(p[1], 0.0, 1e-6),
        "east: {p:?}"
    );
    // Forward while turning right at 30°/s: the heading goes to 90° in 3 s,
    // and the path bends from north to east.
    f.set_setpoint(velocity_body_yawspeed(1.0, 0.0, 0.0, 30.0));
    f.step(3_000);
    assert!(
        close(f.heading_deg(), 90.0, 2.0),
        "heading {}",
        f.heading_deg()
    );
    let q = f.plant.position_enu_m;
    let (north, east) = (q[1] - p[1], q[0] - p[0]);
    assert!(
        north > 1.5 && east > 1.5,
        "a quarter turn: {north} N, {east} E"
    );
    // Now facing east, forward is east.
    f.set_setpoint(velocity_body_yawspeed(1.0, 0.0, 0.0, 0.0));
    f.step(1_000);
    let r = f.plant.position_enu_m;
    assert!(
        close(r[0] - q[0], 1.0, 0.1) && close(r[1] - q[1], 0.0, 0.1),
        "{r:?}"
    );
    assert_eq!(f.reported(), (MAIN_OFFBOARD, 0, true));
}

#[test]
fn offboard_loss_holds_after_com_of_loss_t_or_does_what_com_obl_rc_act_says() {
    // PX4's defaults: COM_OF_LOSS_T 1 s, COM_OBL_RC_ACT 0 (Position), no
    // RC: Position mode cannot run, PX4 falls through to Hold.
    let mut f = Flight::new(EmulatorConfig::no_ev_needed(), PlantState::default());
    f.set_setpoint(velocity_ned_yaw(0.5, 0.0, 0.0, 0.0));
    // offboard.start() (DO_SET_MODE OFFBOARD), then action.arm().
    f.start_offboard_and_arm();
    f.step(1_000);
    // The client dies: no more setpoints, no mode change.
    f.stop_streaming();
    let last = f.handle.status().wire_setpoint.expect("a setpoint").0 / MS;
    f.step(last + 990 - f.now_ms());
    assert_eq!(f.handle.command().mode, uam_mavlink_link::Px4Mode::Offboard);
    assert!(
        f.handle.command().setpoint.velocity_enu_mps[1] > 0.4,
        "still flying the last setpoint"
    );
    f.step(20);
    let at = f.plant.position_enu_m;
    assert_eq!(f.reported(), (MAIN_AUTO, SUB_LOITER, true));
    assert_eq!(f.plant.position_enu_m, at, "Hold: no motion");
    assert_eq!(f.handle.status().stats.offboard_losses, 1);

    // COM_OBL_RC_ACT 4 (Land): AUTO.LAND, descending at MPC_LAND_SPEED to
    // home, then disarmed.
    let mut f = Flight::new(
        EmulatorConfig {
            offboard_loss_action: OffboardLossAction::Land,
            ..EmulatorConfig::no_ev_needed()
        },
        PlantState::default(),
    );
    f.set_setpoint(velocity_ned_yaw(0.0, 0.0, -1.0, 0.0));
    f.ack(&set_flight_mode(false, MAIN_OFFBOARD, 0));
    assert_eq!(f.ack(&arm()), MavResult::MAV_RESULT_ACCEPTED);
    f.step(2_000);
    assert!(close(f.plant.position_enu_m[2], 2.0, 0.1));
    f.stop_streaming();
    f.step(1_100);
    assert_eq!(
        f.handle.command().setpoint.velocity_enu_mps,
        [0.0, 0.0, -0.7]
    );
    assert_eq!(f.reported(), (MAIN_AUTO, SUB_LAND, true));
    f.step(5_000);
    assert!(f.plant.position_enu_m[2] < 0.06, "down at home");
    assert!(!f.reported().2, "disarmed after touchdown");
}

#[test]
fn takeoff_and_land_as_mavsdk() {
    let mut f = Flight::new(EmulatorConfig::no_ev_needed(), PlantState::default());
    assert_eq!(f.ack(&arm()), MavResult::MAV_RESULT_ACCEPTED);
    // action.takeoff() for PX4: MAV_CMD_NAV_TAKEOFF, every parameter NaN:
    // MIS_TAKEOFF_ALT (2.5 m) above home.
    assert_eq!(
        f.ack(&command(MavCmd::MAV_CMD_NAV_TAKEOFF, [None; 7])),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(f.reported(), (MAIN_AUTO, SUB_TAKEOFF, true));
    // MPC_TKO_SPEED (1.5 m/s) up to 1 m below the target, then slowing
    // down (MPC_Z_P).
    let up = f.plant.position_enu_m[2];
    assert!(up > 1.2 && up < 1.5, "{up}");
    f.step(3_000);
    let (main, sub, armed) = f.reported();
    assert_eq!(
        (main, sub, armed),
        (MAIN_AUTO, SUB_LOITER, true),
        "Hold after takeoff"
    );
    let up = f.plant.position_enu_m[2];
    assert!(close(up, 2.5, 0.15), "at MIS_TAKEOFF_ALT: {up}");
    // action.land(): MAV_CMD_NAV_LAND, param4 NaN (keep yaw).
    assert_eq!(
        f.ack(&command(MavCmd::MAV_CMD_NAV_LAND, [None; 7])),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(f.reported(), (MAIN_AUTO, SUB_LAND, true));
    assert!(
        close(f.plant.position_enu_m[2], up - 0.7, 0.05),
        "MPC_LAND_SPEED"
    );
    f.step(4_000);
    assert!(f.plant.position_enu_m[2] <= 0.05 && f.plant.position_enu_m[2] > -0.05);
    // COM_DISARM_LAND 2 s after touchdown.
    assert_eq!(f.reported(), (MAIN_AUTO, SUB_LAND, false));
    assert_eq!(f.handle.status().stats.landings, 1);
    // A position mode for completeness: POSCTL is taken as DO_SET_MODE too.
    assert_eq!(
        f.ack(&set_flight_mode(false, MAIN_POSCTL, 0)),
        MavResult::MAV_RESULT_ACCEPTED
    );
}

// What MAVSDK and QGroundControl ask of a PX4 at connection.

use uam_mavlink_link::mavlink::dialects::common::{
    MavAutopilot, MavLandedState, MavParamType, MavProtocolCapability, MavSysStatusSensor, MavType,
    PARAM_REQUEST_LIST_DATA, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA, TIMESYNC_DATA,
};

fn request_message(id: u32) -> MavMessage {
    command(
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [Some(id as f32), None, None, None, None, None, None],
    )
}

/// The message a command asked for, which comes before its ACK.
fn requested(f: &mut Flight, m: &MavMessage) -> (Vec<MavMessage>, MavResult) {
    f.take();
    let r = f.ack(m);
    (f.take(), r)
}

fn param_value(msgs: &[MavMessage], name: &str) -> Option<(f32, MavParamType, u16, u16)> {
    msgs.iter().rev().find_map(|m| match m {
        MavMessage::PARAM_VALUE(p) if p.param_id.to_str().ok() == Some(name) => {
            Some((p.param_value, p.param_type, p.param_index, p.param_count))
        }
        _ => None,
    })
}

/// Sends `m` and collects what comes back until `done` says it is all
/// there (within 3 s of wall time; the clock stands).
fn exchange_until(
    f: &mut Flight,
    m: &MavMessage,
    done: impl Fn(&[MavMessage]) -> bool,
) -> Vec<MavMessage> {
    f.take();
    f.send(m);
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut got = Vec::new();
    while !done(&got) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
        got.extend(f.take());
    }
    got
}

/// [`exchange_until`] a PARAM_VALUE of `name` came.
fn exchange_param(f: &mut Flight, m: &MavMessage, name: &str) -> Vec<MavMessage> {
    exchange_until(f, m, |got| param_value(got, name).is_some())
}

#[test]
fn connection_heartbeat_status_position_home_and_version_as_mavsdk_reads_them() {
    let mut f = Flight::new(EmulatorConfig::no_ev_needed(), PlantState::default());
    f.step(2_000);
    let msgs = f.take();
    let hb = msgs
        .iter()
        .find_map(|m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.clone()),
            _ => None,
        })
        .expect("HEARTBEAT");
    assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
    assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert!(
        hb.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    );
    assert_eq!(
        hb.custom_mode,
        (u32::from(SUB_LOITER) << 24) | (u32::from(MAIN_AUTO) << 16)
    );
    let sys = msgs
        .iter()
        .find_map(|m| match m {
            MavMessage::SYS_STATUS(s) => Some(s.clone()),
            _ => None,
        })
        .expect("SYS_STATUS");
    for s in [
        MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO,
        MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL,
        MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS,
        MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK,
    ] {
        assert!(sys.onboard_control_sensors_health.contains(s), "{s:?}");
    }
    assert!(
        msgs.iter()
            .any(|m| matches!(m, MavMessage::EXTENDED_SYS_STATE(e)
        if e.landed_state == MavLandedState::MAV_LANDED_STATE_ON_GROUND))
    );
    let g = msgs
        .iter()
        .find_map(|m| match m {
            MavMessage::GLOBAL_POSITION_INT(g) => Some(g.clone()),
            _ => None,
        })
        .expect("GLOBAL_POSITION_INT");
    assert_eq!((g.lat, g.lon), (473_977_420, 85_455_940));
    assert_eq!((g.alt, g.relative_alt), (488_000, 0));
    // MAVSDK's telemetry sets these rates: PX4 takes every one.
    for id in [31_u32, 32, 33, 242, 245, 1] {
        let m = command(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [
                Some(id as f32),
                Some(50_000.0),
                None,
                None,
                None,
                None,
                None,
            ],
        );
        assert_eq!(
            f.ack(&m),
            MavResult::MAV_RESULT_ACCEPTED,
            "interval of {id}"
        );
    }
    f.step(1_000);
    let n = |msgs: &[MavMessage], want: u32| {
        msgs.iter()
            .filter(|m| uam_mavlink_link::mavlink::Message::message_id(*m) == want)
            .count()
    };
    let msgs = f.take();
    assert!(
        (19..=21).contains(&n(&msgs, 245)),
        "EXTENDED_SYS_STATE at 20 Hz"
    );
    // Home, on request (MAVSDK asks every 2 s until it has one).
    let (msgs, r) = requested(&mut f, &request_message(242));
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    let home = msgs
        .iter()
        .find_map(|m| match m {
            MavMessage::HOME_POSITION(h) => Some(h.clone()),
            _ => None,
        })
        .expect("HOME_POSITION before the ACK");
    assert_eq!(
        (home.latitude, home.longitude, home.altitude),
        (473_977_420, 85_455_940, 488_000)
    );
    // AUTOPILOT_VERSION both ways.
    for req in [
        request_message(148),
        #[allow(deprecated)]
        command(
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            [Some(1.0), None, None, None, None, None, None],
        ),
    ] {
        let (msgs, r) = requested(&mut f, &req);
        assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
        let v = msgs
            .iter()
            .find_map(|m| match m {
                MavMessage::AUTOPILOT_VERSION(v) => Some(v.clone()),
                _ => None,
            })
            .expect("AUTOPILOT_VERSION");
        assert!(v.capabilities.contains(
            MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        ));
        assert_eq!(v.flight_sw_version >> 24, 1, "PX4 v1.x");
    }
    // A message that is none of ours: FAILED, as PX4.
    assert_eq!(
        f.ack(&request_message(12_345)),
        MavResult::MAV_RESULT_FAILED
    );
    // TIMESYNC: our clock in tc1, theirs echoed.
    f.step(1_234);
    let now = f.clock.now_ns();
    let replies = exchange_until(
        &mut f,
        &MavMessage::TIMESYNC(TIMESYNC_DATA {
            tc1: 0,
            ts1: 777,
            target_system: 1,
            target_component: 1,
        }),
        |got| got.iter().any(|m| matches!(m, MavMessage::TIMESYNC(_))),
    );
    let t = replies
        .iter()
        .find_map(|m| match m {
            MavMessage::TIMESYNC(t) => Some(t.clone()),
            _ => None,
        })
        .expect("TIMESYNC answer");
    assert_eq!((t.tc1, t.ts1), (now as i64, 777));
    assert_eq!(
        (t.target_system, t.target_component),
        (MAVSDK_SYSTEM, MAVSDK_COMPONENT)
    );
}

#[test]
fn parameters_list_read_and_set_change_the_offboard_failsafe() {
    let mut f = Flight::new(EmulatorConfig::no_ev_needed(), PlantState::default());
    let last = uam_px4_emu::params::name_of(uam_px4_emu::params::count() - 1).unwrap();
    let list = exchange_param(
        &mut f,
        &MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        }),
        last,
    );
    let values: Vec<_> = list
        .iter()
        .filter_map(|m| match m {
            MavMessage::PARAM_VALUE(p) => Some(p.clone()),
            _ => None,
        })
        .collect();
    assert!(values.len() >= 10);
    let count = values[0].param_count as usize;
    assert_eq!(values.len(), count);
    assert!(
        values
            .iter()
            .enumerate()
            .all(|(i, p)| p.param_index as usize == i)
    );
    let (v, t, _, _) = param_value(
        &values
            .iter()
            .map(|p| MavMessage::PARAM_VALUE(p.clone()))
            .collect::<Vec<_>>(),
        "COM_OF_LOSS_T",
    )
    .unwrap();
    assert_eq!((v, t), (1.0, MavParamType::MAV_PARAM_TYPE_REAL32));
    // Read by name: COM_OBL_RC_ACT, an INT32 encoded bytewise, PX4's default 0.
    let read = |name: &str| {
        MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
        })
    };
    let r = exchange_param(&mut f, &read("COM_OBL_RC_ACT"), "COM_OBL_RC_ACT");
    let (v, t, _, _) = param_value(&r, "COM_OBL_RC_ACT").expect("PARAM_VALUE");
    assert_eq!((v.to_bits(), t), (0, MavParamType::MAV_PARAM_TYPE_INT32));
    let set = |name: &str, value: f32, t: MavParamType| {
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
            param_type: t,
        })
    };
    // COM_OBL_RC_ACT = 4 (Land), COM_OF_LOSS_T = 0.5 s: each answered with its new value.
    let int32 = MavParamType::MAV_PARAM_TYPE_INT32;
    let real32 = MavParamType::MAV_PARAM_TYPE_REAL32;
    let m = set("COM_OBL_RC_ACT", f32::from_bits(4), int32);
    let r = exchange_param(&mut f, &m, "COM_OBL_RC_ACT");
    assert_eq!(param_value(&r, "COM_OBL_RC_ACT").unwrap().0.to_bits(), 4);
    let m = set("COM_OF_LOSS_T", 0.5, real32);
    let r = exchange_param(&mut f, &m, "COM_OF_LOSS_T");
    assert_eq!(param_value(&r, "COM_OF_LOSS_T").unwrap().0, 0.5);
    // Out of range: refused, the old value comes back.
    let m = set("COM_OBL_RC_ACT", f32::from_bits(99), int32);
    let r = exchange_param(&mut f, &m, "COM_OBL_RC_ACT");
    assert_eq!(param_value(&r, "COM_OBL_RC_ACT").unwrap().0.to_bits(), 4);
    // Unknown: no answer, as PX4 (the read that follows is answered first).
    f.send(&set("NO_SUCH_PARAM", 1.0, real32));
    let r = exchange_param(&mut f, &read("MPC_XY_P"), "MPC_XY_P");
    assert!(param_value(&r, "NO_SUCH_PARAM").is_none());
    // The new values fly: lost 0.5 s after the last setpoint, then Land.
    f.set_setpoint(velocity_ned_yaw(0.0, 0.0, -1.0, 0.0));
    // offboard.start() (DO_SET_MODE OFFBOARD), then action.arm().
    f.start_offboard_and_arm();
    f.step(1_000);
    f.stop_streaming();
    f.step(490);
    assert_eq!(f.handle.command().mode, uam_mavlink_link::Px4Mode::Offboard);
    f.step(20);
    assert_eq!(f.handle.command().mode, uam_mavlink_link::Px4Mode::AutoLand);
    assert_eq!(f.reported(), (MAIN_AUTO, SUB_LAND, true));
}

#[test]
#[allow(deprecated)] // SET_MODE: superseded, still sent by ground stations
fn set_mode_and_no_arming_without_a_position_estimate() {
    use uam_mavlink_link::mavlink::dialects::common::SET_MODE_DATA;
    use uam_mavlink_link::{VisionPose, vision_odometry};
    // PX4 indoors: the position comes from external vision only.
    let mut f = Flight::new(EmulatorConfig::default(), PlantState::default());
    f.step(1_000);
    let health = |msgs: &[MavMessage]| {
        msgs.iter()
            .rev()
            .find_map(|m| match m {
                MavMessage::SYS_STATUS(s) => Some(s.onboard_control_sensors_health),
                _ => None,
            })
            .expect("SYS_STATUS")
    };
    let h = health(&f.take());
    assert!(
        !h.contains(MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK),
        "not armable"
    );
    assert!(!h.contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_VISION_POSITION));
    assert_eq!(f.ack(&arm()), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    assert!(!f.reported().2);
    // Vision arrives (50 Hz): position valid, armable, arming accepted.
    for i in 0..50 {
        f.send(&vision_odometry(&VisionPose {
            time_usec: i * 20_000,
            position_enu_m: [0.0, 0.0, 0.0],
            quat_wxyz: [1.0, 0.0, 0.0, 0.0],
            reset_counter: 0,
            quality: 100,
        }));
        f.step(20);
    }
    f.step(1_000);
    let h = health(&f.take());
    assert!(h.contains(MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK));
    assert!(h.contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_VISION_POSITION));
    assert_eq!(f.ack(&arm()), MavResult::MAV_RESULT_ACCEPTED);
    // SET_MODE (QGroundControl's older way): POSCTL, no ACK, the heartbeat tells.
    f.send(&MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: u32::from(MAIN_POSCTL) << 16,
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    }));
    assert_eq!(f.reported(), (MAIN_POSCTL, 0, true));
}
