//! A PX4-like autopilot as a pure state machine: messages and time in,
//! messages and a velocity command for the plant out. No sockets; the
//! threaded UDP server around it is [`crate::autopilot`].
//!
//! Behaviour (the PX4 source each part follows is named in the crate docs):
//! - HEARTBEAT at 1 Hz with PX4's `custom_mode` and the armed flag.
//! - `MAV_CMD_COMPONENT_ARM_DISARM`, `MAV_CMD_DO_SET_MODE`,
//!   `MAV_CMD_NAV_TAKEOFF` and `MAV_CMD_NAV_LAND` answered with a
//!   COMMAND_ACK addressed to the command's sender (`target_system`,
//!   `target_component`), as PX4's `MavlinkReceiver::acknowledge` does.
//!   The SET_MODE message is taken as a `MAV_CMD_DO_SET_MODE` (PX4 turns it
//!   into one), without an ACK. Every arm, disarm and mode request received
//!   on the link is counted ([`EmulatorStats::mode_commands`]): the pilot's
//!   switches do not come over MAVLink, so a non-zero count means someone on
//!   the link (the companion) asked.
//! - The pilot's RC switches ([`Px4Emulator::pilot`]): arm, disarm, a mode
//!   switch, with the same checks.
//! - SET_POSITION_TARGET_LOCAL_NED as PX4's receiver takes it
//!   ([`crate::setpoint`]): every `type_mask`, `MAV_FRAME_LOCAL_NED` and
//!   `MAV_FRAME_BODY_NED`. Each accepted one is the offboard signal. OFFBOARD
//!   is accepted (and arming in it) while the last one arrived less than
//!   `COM_OF_LOSS_T` ago (PX4's `offboardCheck.cpp`), refused with
//!   `MAV_RESULT_TEMPORARILY_REJECTED` otherwise.
//! - In OFFBOARD and armed the setpoint is flown through PX4-like position,
//!   velocity and yaw loops ([`crate::control`]); AUTO.TAKEOFF climbs at
//!   `MPC_TKO_SPEED` to `MIS_TAKEOFF_ALT` above home (or the command's
//!   altitude) and then holds (AUTO.LOITER), AUTO.LAND descends at
//!   `MPC_LAND_SPEED` to home's height and disarms `COM_DISARM_LAND` (2 s)
//!   after touching down. Every other mode, and a disarmed vehicle, commands
//!   zero velocity (the plant holds).
//! - Offboard loss: no setpoint for `COM_OF_LOSS_T` (1 s) in OFFBOARD: the
//!   action of `COM_OBL_RC_ACT` ([`EmulatorConfig::offboard_loss_action`],
//!   PX4's default Position mode), falling through PX4's chain where a mode
//!   cannot run ([`crate::failsafe`]): without a manual control signal
//!   ([`EmulatorConfig::manual_control`], none by default, as PX4 SITL
//!   flown from a MAVSDK script) Position, Altitude and Stabilized cannot
//!   run and the default ends in Hold (AUTO.LOITER). A failsafe of another
//!   cause can be injected ([`Px4Emulator::failsafe`]): Hold.
//! - LOCAL_POSITION_NED and ATTITUDE streamed (50 Hz by default),
//!   ATTITUDE_QUATERNION and ODOMETRY on request; rates set with
//!   `MAV_CMD_SET_MESSAGE_INTERVAL`. As in PX4, the HEARTBEAT's interval
//!   cannot be changed and an id that is no stream is refused, both with
//!   `MAV_RESULT_FAILED`.
//! - CURRENT_MODE (0.5 Hz by default, as PX4's `CURRENT_MODE` stream): at
//!   each of its stream slots it is sent when the mode changed since the
//!   last one, or when PX4's `vehicle_status` would have been published
//!   again (every 500 ms). A companion that asks for it at 50 Hz learns of a
//!   pilot's mode switch within 20 ms instead of at the next 1 Hz heartbeat.
//!   [`Px4Emulator::mode_announced_ns`] tells when the current mode first
//!   went out on the link.
//!
//! - No GPS ([`EmulatorConfig::external_vision`], on by default): the
//!   position estimate comes only from external vision, the ODOMETRY the
//!   companion sends ([`crate::vision`]). Without fresh EV, POSCTL, OFFBOARD
//!   and the AUTO modes are refused (`MAV_RESULT_TEMPORARILY_REJECTED`), so
//!   is arming in them, and LOCAL_POSITION_NED and ODOMETRY are not
//!   streamed (PX4 sends LOCAL_POSITION_NED only while `xy_valid` and
//!   `v_xy_valid`). Armed in such a mode when EV goes stale, it fails safe
//!   as PX4 does: OFFBOARD through the offboard-loss chain (velocity
//!   offboard with `local_velocity_invalid` is an offboard loss,
//!   `offboardCheck.cpp`), POSCTL from Altitude on (`COM_POSCTL_NAVL` = 0,
//!   `Failsafe::checkModeFallback`), the AUTO modes from Return on. With a
//!   manual control signal that is ALTCTL for OFFBOARD and POSCTL; without
//!   one, and for the AUTO modes, nothing that needs a position can run and
//!   PX4 ends in Descend, which it reports as AUTO.LAND (and which descends
//!   here as AUTO.LAND does). Counted in [`EmulatorStats::position_losses`].
//!
//! All times are the caller's clock in ns, so a sim clock works unchanged.

use nalgebra::Vector3;
use uam_kinematics::frames::{
    enu_to_ned, flu_to_frd, ned_to_enu, quat_enu_flu_to_ned_frd, rpy_enu_flu_to_ned_frd,
    rpy_to_quat, yaw_enu_to_ned,
};
use uam_mavlink_link::Px4Mode;
use uam_mavlink_link::mavlink::MavHeader;
use uam_mavlink_link::mavlink::dialects::common::{
    ATTITUDE_DATA, ATTITUDE_QUATERNION_DATA, COMMAND_LONG_DATA, LOCAL_POSITION_NED_DATA, MavCmd,
    MavFrame, MavLandedState, MavMessage, MavModeFlag, MavResult, ODOMETRY_DATA,
};
// SET_MODE is deprecated in favour of MAV_CMD_DO_SET_MODE, but ground
// stations still send it and PX4 still obeys it.
#[allow(deprecated)]
use uam_mavlink_link::mavlink::dialects::common::SET_MODE_DATA;
use uam_mavlink_link::messages::{
    COMPONENT_AUTOPILOT, Target, VelocitySetpoint, command_ack, message_id, px4_current_mode,
    px4_heartbeat,
};
use uam_mavlink_link::{VisionPose, parse_vision_odometry};

use crate::control::{NedState, PositionControlParams};
use crate::failsafe::{OffboardLossAction, Step};
use crate::params::{self, ParamValue};
use crate::setpoint::{TrajectorySetpoint, parse_position_target};
use crate::status::{self, GeoOrigin};
use crate::vision::{EvConfig, EvState};

const NS_PER_S: f64 = 1e9;

/// Settings of the emulated autopilot.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorConfig {
    /// Our system id (the vehicle), 1 by default.
    pub system_id: u8,
    /// Our component id, 1 (autopilot) by default.
    pub component_id: u8,
    /// Mode at start, AUTO.LOITER by default.
    pub initial_mode: Px4Mode,
    /// Offboard loss time (`COM_OF_LOSS_T`), ns; 1 s.
    pub offboard_loss_timeout_ns: u64,
    /// What PX4 does on an offboard loss (`COM_OBL_RC_ACT`); Position mode,
    /// PX4's default (which ends in Hold without a manual control signal).
    pub offboard_loss_action: OffboardLossAction,
    /// Whether PX4 has a manual control signal (RC or joystick), which
    /// Position, Altitude and Stabilized need to run as failsafe fallbacks;
    /// `false` by default (PX4 SITL flown from MAVSDK or a ground station
    /// without a joystick). The pilot's switches ([`Px4Emulator::pilot`])
    /// are taken either way.
    pub manual_control: bool,
    /// The position, velocity and yaw loops and the AUTO modes' speeds.
    pub position_control: PositionControlParams,
    /// Disarm this long after landing in AUTO.LAND (`COM_DISARM_LAND`), ns; 2 s.
    pub disarm_after_land_ns: u64,
    /// Heartbeat period, ns; 1 s.
    pub heartbeat_period_ns: u64,
    /// Default LOCAL_POSITION_NED rate, Hz (0 = off); 50.
    pub local_position_rate_hz: f64,
    /// Default ATTITUDE rate, Hz; 50.
    pub attitude_rate_hz: f64,
    /// Default ATTITUDE_QUATERNION rate, Hz; 0.
    pub attitude_quaternion_rate_hz: f64,
    /// Default ODOMETRY rate, Hz; 0.
    pub odometry_rate_hz: f64,
    /// Default CURRENT_MODE rate, Hz; 0.5 (PX4's default).
    pub current_mode_rate_hz: f64,
    /// Default SYS_STATUS rate, Hz; 1.
    pub sys_status_rate_hz: f64,
    /// Default EXTENDED_SYS_STATE rate, Hz; 1.
    pub extended_sys_state_rate_hz: f64,
    /// Default GLOBAL_POSITION_INT rate, Hz; 5.
    pub global_position_rate_hz: f64,
    /// Default HOME_POSITION rate, Hz; 0.5.
    pub home_position_rate_hz: f64,
    /// The local frame's origin on the earth, for GLOBAL_POSITION_INT,
    /// HOME_POSITION and the takeoff altitude (AMSL); PX4 SITL's default home.
    pub origin: GeoOrigin,
    /// External vision: whether the position estimate needs it (PX4
    /// without GPS, the default) and when it goes stale.
    pub external_vision: EvConfig,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self {
            system_id: 1,
            component_id: COMPONENT_AUTOPILOT,
            initial_mode: Px4Mode::AutoLoiter,
            offboard_loss_timeout_ns: 1_000_000_000,
            offboard_loss_action: OffboardLossAction::default(),
            manual_control: false,
            position_control: PositionControlParams::default(),
            disarm_after_land_ns: 2_000_000_000,
            heartbeat_period_ns: 1_000_000_000,
            local_position_rate_hz: 50.0,
            attitude_rate_hz: 50.0,
            attitude_quaternion_rate_hz: 0.0,
            odometry_rate_hz: 0.0,
            current_mode_rate_hz: 0.5,
            sys_status_rate_hz: 1.0,
            extended_sys_state_rate_hz: 1.0,
            global_position_rate_hz: 5.0,
            home_position_rate_hz: 0.5,
            origin: GeoOrigin::default(),
            external_vision: EvConfig::default(),
        }
    }
}

impl EmulatorConfig {
    /// The default settings with a position estimate that needs no external
    /// vision (a vehicle with GPS outdoors, or a test that sends none).
    pub fn no_ev_needed() -> Self {
        Self {
            external_vision: EvConfig::not_required(),
            ..Self::default()
        }
    }
}

/// The vehicle state the plant (simulator) supplies, in ENU/FLU.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantState {
    /// Position of the body in the world, ENU, m.
    pub position_enu_m: [f64; 3],
    /// Velocity of the body in the world, ENU, m/s.
    pub velocity_enu_mps: [f64; 3],
    /// ZYX roll, pitch, yaw of the body (FLU) in the world (ENU), rad.
    pub rpy_rad: [f64; 3],
    /// Body angular rates about FLU axes, rad/s.
    pub body_rates_flu_radps: [f64; 3],
}

/// What the autopilot asks of the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutopilotCommand {
    /// Motors armed.
    pub armed: bool,
    /// Current flight mode.
    pub mode: Px4Mode,
    /// Velocity and yaw rate to follow, ENU: the output of the emulated
    /// position loops in OFFBOARD, AUTO.TAKEOFF and AUTO.LAND while armed,
    /// zero otherwise (hold).
    pub setpoint: VelocitySetpoint,
}

/// Counters of the emulated autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmulatorStats {
    /// Position-target setpoints accepted (the offboard signal).
    pub setpoints: u64,
    /// Position-target messages ignored (other target, frame PX4 does not
    /// support, nothing controlled, force, or non-finite).
    pub setpoints_ignored: u64,
    /// COMMAND_LONGs answered.
    pub commands: u64,
    /// OFFBOARD requests refused.
    pub offboard_refusals: u64,
    /// Failsafes after an offboard loss (no setpoint for `COM_OF_LOSS_T`).
    pub offboard_losses: u64,
    /// Pilot actions (RC switches) applied.
    pub pilot_actions: u64,
    /// Pilot actions refused (e.g. OFFBOARD without a setpoint stream).
    pub pilot_refusals: u64,
    /// Arm, disarm and mode requests received on the link and addressed to
    /// us (COMMAND_LONG `MAV_CMD_COMPONENT_ARM_DISARM`, `MAV_CMD_DO_SET_MODE`,
    /// SET_MODE), accepted or not.
    pub mode_commands: u64,
    /// Falls back to hold forced by [`Px4Emulator::failsafe`].
    pub failsafes: u64,
    /// External-vision ODOMETRY samples taken.
    pub ev_samples: u64,
    /// ODOMETRY messages EKF2 would not fuse (frame, estimator type, non-finite).
    pub ev_ignored: u64,
    /// Mode changes and arming refused for want of a position estimate.
    pub position_refusals: u64,
    /// Failsafes on the loss of the position estimate (stale EV) while armed.
    pub position_losses: u64,
    /// Disarms after landing (AUTO.LAND touched down).
    pub landings: u64,
    /// SETUP_SIGNING messages applied (a key set, changed or cleared).
    pub signing_setups: u64,
    /// SETUP_SIGNING messages refused (armed, or addressed elsewhere).
    pub signing_refusals: u64,
}

/// A change of the link's signing asked for by a SETUP_SIGNING, for the
/// owner of the link to apply ([`Px4Emulator::take_signing_change`]).
#[derive(Clone, PartialEq, Eq)]
pub enum SigningChange {
    /// Sign with this key from now on, and accept only frames signed with it
    /// (PX4's allowlist aside).
    Key([u8; 32]),
    /// A blank key (all zeros, timestamp 0): signing off, everything accepted.
    Disabled,
}

impl std::fmt::Debug for SigningChange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Key(_) => f.write_str("Key(<secret>)"),
            Self::Disabled => f.write_str("Disabled"),
        }
    }
}

/// What the pilot does with the RC switches (or a ground station's
/// buttons). PX4 applies the same checks as to a MAVLink command: OFFBOARD
/// needs a setpoint stream, arming in OFFBOARD too.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PilotAction {
    /// Arm switch on.
    Arm,
    /// Arm switch off (or kill).
    Disarm,
    /// Mode switch to this mode.
    SetMode(Px4Mode),
}

#[derive(Debug, Clone, Copy)]
struct Stream {
    id: u32,
    period_ns: Option<u64>,
    next_ns: u64,
}

/// The PX4-like autopilot state machine.
#[derive(Debug, Clone)]
pub struct Px4Emulator {
    config: EmulatorConfig,
    boot_ns: Option<u64>,
    mode: Px4Mode,
    armed: bool,
    /// The last accepted setpoint and when it came.
    trajectory: Option<(u64, TrajectorySetpoint)>,
    /// Its velocity and yaw-rate fields in ENU (zero where not used).
    last_setpoint: Option<(u64, VelocitySetpoint)>,
    /// The state estimate of the last tick (EV position when EV is needed).
    estimate: PlantState,
    last_tick_ns: Option<u64>,
    /// Velocity integrated from acceleration-only setpoints, NED.
    integrated_ned: Option<[f64; 3]>,
    /// Home (set at arming), ENU.
    home_enu: Option<[f64; 3]>,
    /// AUTO.TAKEOFF's target height, ENU up, m.
    takeoff_up_m: f64,
    /// When AUTO.LAND touched down.
    landed_ns: Option<u64>,
    next_heartbeat_ns: u64,
    streams: Vec<Stream>,
    /// The mode last sent on the link (HEARTBEAT or CURRENT_MODE), when it
    /// first went out, and when a CURRENT_MODE last went out.
    announced: Option<(Px4Mode, u64)>,
    last_current_mode_ns: Option<(Px4Mode, u64)>,
    ev: EvState,
    stats: EmulatorStats,
    signing_change: Option<SigningChange>,
}

/// How often PX4's commander publishes `vehicle_status` without a change,
/// which is what its CURRENT_MODE stream sends on, ns.
const VEHICLE_STATUS_PERIOD_NS: u64 = 500_000_000;

/// Message ids of the streams besides the ones in `message_id`.
const SYS_STATUS: u32 = 1;
const GLOBAL_POSITION_INT: u32 = 33;
const AUTOPILOT_VERSION: u32 = 148;
const HOME_POSITION: u32 = 242;
const EXTENDED_SYS_STATE: u32 = 245;

/// Height above home under which AUTO.LAND has touched down, m.
const TOUCHDOWN_M: f64 = 0.05;
/// PX4's land detector says landed this long after touchdown
/// (`LNDMC_TRIG_TIME`, 1 s: its three stages together), ns.
const LAND_DETECT_NS: u64 = 1_000_000_000;
/// AUTO.TAKEOFF is done this close below its target height, m.
const TAKEOFF_DONE_M: f64 = 0.1;

fn period_of(rate_hz: f64) -> Option<u64> {
    (rate_hz.is_finite() && rate_hz > 0.0).then(|| (NS_PER_S / rate_hz).round().max(1.0) as u64)
}

fn ned_state(p: &PlantState) -> NedState {
    NedState {
        position_m: enu_to_ned(p.position_enu_m),
        velocity_mps: enu_to_ned(p.velocity_enu_mps),
        yaw_rad: yaw_enu_to_ned(p.rpy_rad[2]),
    }
}

fn enu_setpoint(v_ned: [f64; 3], yaw_rate_ned: f64) -> VelocitySetpoint {
    VelocitySetpoint {
        velocity_enu_mps: ned_to_enu(v_ned),
        yaw_rate_radps: -yaw_rate_ned,
    }
}

impl Px4Emulator {
    /// A disarmed autopilot in `config.initial_mode`.
    pub fn new(config: EmulatorConfig) -> Self {
        let stream = |id, rate| Stream {
            id,
            period_ns: period_of(rate),
            next_ns: 0,
        };
        let streams = vec![
            stream(
                message_id::LOCAL_POSITION_NED,
                config.local_position_rate_hz,
            ),
            stream(message_id::ATTITUDE, config.attitude_rate_hz),
            stream(
                message_id::ATTITUDE_QUATERNION,
                config.attitude_quaternion_rate_hz,
            ),
            stream(message_id::ODOMETRY, config.odometry_rate_hz),
            stream(message_id::CURRENT_MODE, config.current_mode_rate_hz),
            stream(SYS_STATUS, config.sys_status_rate_hz),
            stream(EXTENDED_SYS_STATE, config.extended_sys_state_rate_hz),
            stream(GLOBAL_POSITION_INT, config.global_position_rate_hz),
            stream(HOME_POSITION, config.home_position_rate_hz),
        ];
        Self {
            mode: config.initial_mode,
            config,
            boot_ns: None,
            armed: false,
            trajectory: None,
            last_setpoint: None,
            estimate: PlantState::default(),
            last_tick_ns: None,
            integrated_ned: None,
            home_enu: None,
            takeoff_up_m: 0.0,
            landed_ns: None,
            next_heartbeat_ns: 0,
            streams,
            announced: None,
            last_current_mode_ns: None,
            ev: EvState::default(),
            stats: EmulatorStats::default(),
            signing_change: None,
        }
    }

    /// The signing change a SETUP_SIGNING asked for since the last call, to
    /// apply to the link it came on.
    pub fn take_signing_change(&mut self) -> Option<SigningChange> {
        self.signing_change.take()
    }

    /// The settings.
    pub fn config(&self) -> &EmulatorConfig {
        &self.config
    }

    /// Current mode.
    pub fn mode(&self) -> Px4Mode {
        self.mode
    }

    /// Whether armed.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// Counters.
    pub fn stats(&self) -> EmulatorStats {
        self.stats
    }

    /// The velocity and yaw-rate fields of the last setpoint received on
    /// the link (ENU, converted from the wire's NED, rotated to the local
    /// frame for `MAV_FRAME_BODY_NED`; zero where the setpoint does not use
    /// them) and the time it arrived, ns; whatever the mode.
    pub fn last_setpoint(&self) -> Option<(u64, VelocitySetpoint)> {
        self.last_setpoint
    }

    /// The last setpoint received on the link as PX4's `trajectory_setpoint`
    /// (NED) and the time it arrived, ns.
    pub fn last_trajectory_setpoint(&self) -> Option<(u64, TrajectorySetpoint)> {
        self.trajectory
    }

    /// Home (the position where it last armed), ENU; `None` before.
    pub fn home_enu(&self) -> Option<[f64; 3]> {
        self.home_enu
    }

    /// The newest external-vision sample and when it arrived, ns.
    pub fn external_vision(&self) -> Option<(u64, VisionPose)> {
        self.ev.last()
    }

    /// Whether the position estimate is valid at `now_ns`: always without
    /// [`EvConfig::required`], else while external vision is fresh.
    pub fn position_valid(&self, now_ns: u64) -> bool {
        let ev = &self.config.external_vision;
        !ev.required || self.ev.fresh(now_ns, ev.timeout_ns)
    }

    /// Whether the position estimate is missing for `mode` at `now_ns`.
    /// OFFBOARD needs it for position and velocity setpoints, not for
    /// acceleration setpoints, which need only the attitude
    /// (`offboardCheck.cpp`).
    fn lacks_position(&self, now_ns: u64, mode: Px4Mode) -> bool {
        let needs = match (mode, self.trajectory) {
            (Px4Mode::Offboard, Some((_, sp))) => sp.has_position() || sp.has_velocity(),
            (m, _) => needs_position(m),
        };
        needs && !self.position_valid(now_ns)
    }

    /// A failsafe of PX4's own (geofence, battery, RC loss, …): it leaves
    /// whatever mode it is in for Hold (AUTO.LOITER), on its own. Counted.
    pub fn failsafe(&mut self, now_ns: u64) {
        self.start(now_ns);
        self.mode = Px4Mode::AutoLoiter;
        self.stats.failsafes += 1;
    }

    /// When the current mode first went out on the link (in a HEARTBEAT or a
    /// CURRENT_MODE), ns; `None` while it has not been sent yet.
    pub fn mode_announced_ns(&self) -> Option<u64> {
        self.announced
            .filter(|(m, _)| *m == self.mode)
            .map(|(_, t)| t)
    }

    fn announce(&mut self, now_ns: u64) {
        if self.announced.is_none_or(|(m, _)| m != self.mode) {
            self.announced = Some((self.mode, now_ns));
        }
    }

    /// Stream period of message `id` in ns, `None` when it is off or not a stream.
    pub fn stream_period_ns(&self, id: u32) -> Option<u64> {
        self.streams.iter().find(|s| s.id == id)?.period_ns
    }

    /// The command for the plant now, from the state estimate of the last
    /// [`Px4Emulator::tick`].
    pub fn command(&self) -> AutopilotCommand {
        let pc = &self.config.position_control;
        let s = ned_state(&self.estimate);
        let setpoint = match (self.armed, self.mode) {
            (true, Px4Mode::Offboard) => match self.trajectory {
                Some((_, sp)) => {
                    let c = pc.track(&sp, &s, self.integrated_ned.unwrap_or(s.velocity_mps));
                    enu_setpoint(c.velocity_mps, c.yaw_rate_radps)
                }
                None => VelocitySetpoint::ZERO,
            },
            (true, Px4Mode::AutoTakeoff) => {
                let up = self.estimate.position_enu_m[2];
                let climb = (pc.z_p * (self.takeoff_up_m - up)).min(pc.takeoff_speed_mps);
                enu_setpoint(pc.limit([0.0, 0.0, -climb]), 0.0)
            }
            (true, Px4Mode::AutoLand) if self.landed_ns.is_none() => {
                enu_setpoint([0.0, 0.0, pc.land_speed_mps], 0.0)
            }
            _ => VelocitySetpoint::ZERO,
        };
        AutopilotCommand {
            armed: self.armed,
            mode: self.mode,
            setpoint,
        }
    }

    fn time_boot_ms(&self, now_ns: u64) -> u32 {
        let boot = self.boot_ns.unwrap_or(now_ns);
        (now_ns.saturating_sub(boot) / 1_000_000) as u32
    }

    fn start(&mut self, now_ns: u64) {
        if self.boot_ns.is_none() {
            self.boot_ns = Some(now_ns);
            self.next_heartbeat_ns = now_ns;
            for s in &mut self.streams {
                s.next_ns = now_ns;
            }
        }
    }

    /// Whether the offboard signal is there at `now_ns`: a setpoint arrived
    /// less than `COM_OF_LOSS_T` ago (PX4's `offboardCheck.cpp`; the
    /// estimate it needs is checked with the mode's requirements).
    pub fn offboard_available(&self, now_ns: u64) -> bool {
        self.trajectory
            .is_some_and(|(t, _)| now_ns.saturating_sub(t) < self.config.offboard_loss_timeout_ns)
    }

    /// Arms (setting home where the vehicle is) or disarms.
    fn set_armed(&mut self, armed: bool) {
        if armed && !self.armed {
            self.home_enu = Some(self.estimate.position_enu_m);
            self.landed_ns = None;
        }
        self.armed = armed;
    }

    /// The pilot moves an RC switch: applied with PX4's checks (OFFBOARD and
    /// arming in OFFBOARD need a setpoint stream); returns the result.
    pub fn pilot(&mut self, now_ns: u64, action: PilotAction) -> MavResult {
        self.start(now_ns);
        let result = match action {
            PilotAction::Arm => self.arm(now_ns),
            PilotAction::Disarm => {
                self.set_armed(false);
                MavResult::MAV_RESULT_ACCEPTED
            }
            PilotAction::SetMode(mode) => self.set_mode(now_ns, mode),
        };
        if result == MavResult::MAV_RESULT_ACCEPTED {
            self.stats.pilot_actions += 1;
        } else {
            self.stats.pilot_refusals += 1;
        }
        result
    }

    /// Arming with PX4's pre-arm checks: the mode's requirements (a
    /// position estimate, the offboard signal).
    fn arm(&mut self, now_ns: u64) -> MavResult {
        if self.mode == Px4Mode::Offboard && !self.offboard_available(now_ns) {
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        } else if self.lacks_position(now_ns, self.mode) {
            self.stats.position_refusals += 1;
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        } else {
            self.set_armed(true);
            MavResult::MAV_RESULT_ACCEPTED
        }
    }

    fn addressed_to_us(&self, system: u8, component: u8) -> bool {
        (system == 0 || system == self.config.system_id)
            && (component == 0 || component == self.config.component_id)
    }

    /// Handles one received message; returns the replies.
    pub fn handle(&mut self, now_ns: u64, header: &MavHeader, msg: &MavMessage) -> Vec<MavMessage> {
        self.start(now_ns);
        match msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => {
                let heading = yaw_enu_to_ned(self.estimate.rpy_rad[2]);
                match parse_position_target(d, heading)
                    .ok()
                    .filter(|_| self.addressed_to_us(d.target_system, d.target_component))
                {
                    Some(sp) => {
                        self.stats.setpoints += 1;
                        if !sp.has_acceleration() {
                            self.integrated_ned = None;
                        }
                        self.trajectory = Some((now_ns, sp));
                        let v = sp.velocity_ned_mps.map(|v| v.unwrap_or(0.0));
                        let wire = enu_setpoint(v, sp.yaw_rate_radps.unwrap_or(0.0));
                        self.last_setpoint = Some((now_ns, wire));
                    }
                    None => self.stats.setpoints_ignored += 1,
                }
                Vec::new()
            }
            MavMessage::ODOMETRY(d) => {
                match parse_vision_odometry(d) {
                    Some(pose) => {
                        self.stats.ev_samples += 1;
                        self.ev.on_sample(now_ns, pose);
                    }
                    None => self.stats.ev_ignored += 1,
                }
                Vec::new()
            }
            #[allow(deprecated)]
            MavMessage::SET_MODE(m) if self.addressed_to_us(m.target_system, 0) => {
                self.stats.mode_commands += 1;
                self.set_mode_message(now_ns, m);
                Vec::new()
            }
            MavMessage::COMMAND_LONG(c) if self.command_for_us(c) => {
                self.stats.commands += 1;
                if matches!(
                    c.command,
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM | MavCmd::MAV_CMD_DO_SET_MODE
                ) {
                    self.stats.mode_commands += 1;
                }
                let mut out = Vec::new();
                let result = self.command_long(now_ns, c, &mut out);
                // As PX4: the ACK is addressed to the command's sender, and
                // follows a requested message.
                let to = Target {
                    system: u8::try_from(header.system_id).unwrap_or(0),
                    component: header.component_id,
                };
                out.push(command_ack(c.command, result, to));
                out
            }
            MavMessage::PARAM_REQUEST_LIST(r)
                if self.addressed_to_us(r.target_system, r.target_component) =>
            {
                (0..params::count())
                    .filter_map(|i| params::param_value(&self.config, i))
                    .map(MavMessage::PARAM_VALUE)
                    .collect()
            }
            MavMessage::PARAM_REQUEST_READ(r)
                if self.addressed_to_us(r.target_system, r.target_component) =>
            {
                let index = if r.param_index == -1 {
                    params::index_of(r.param_id.to_str().unwrap_or(""))
                } else {
                    usize::try_from(r.param_index).ok()
                };
                index
                    .and_then(|i| params::param_value(&self.config, i))
                    .map(MavMessage::PARAM_VALUE)
                    .into_iter()
                    .collect()
            }
            MavMessage::PARAM_SET(p)
                if self.addressed_to_us(p.target_system, p.target_component) =>
            {
                let Some(i) = params::index_of(p.param_id.to_str().unwrap_or("")) else {
                    return Vec::new();
                };
                if let Some(v) = ParamValue::decode(p.param_value, p.param_type) {
                    params::set(&mut self.config, i, v);
                }
                // The value it has now, set or not.
                params::param_value(&self.config, i)
                    .map(MavMessage::PARAM_VALUE)
                    .into_iter()
                    .collect()
            }
            // As PX4 (`MavlinkSignControl::check_for_signing`, user guide
            // "MAVLink Message Signing"): applied only when broadcast or
            // addressed to us and while disarmed; a blank key clears
            // signing. Once a key is active, the link lets through only a
            // SETUP_SIGNING signed with it (it is not on the allowlist).
            MavMessage::SETUP_SIGNING(d) => {
                if self.armed || !self.addressed_to_us(d.target_system, d.target_component) {
                    self.stats.signing_refusals += 1;
                } else {
                    self.stats.signing_setups += 1;
                    let blank = d.initial_timestamp == 0 && d.secret_key.iter().all(|&b| b == 0);
                    self.signing_change = Some(if blank {
                        SigningChange::Disabled
                    } else {
                        SigningChange::Key(d.secret_key)
                    });
                }
                Vec::new()
            }
            MavMessage::TIMESYNC(t) => {
                let to = (
                    u8::try_from(header.system_id).unwrap_or(0),
                    header.component_id,
                );
                status::timesync_reply(t, now_ns, to).into_iter().collect()
            }
            _ => Vec::new(),
        }
    }

    /// PX4's `evaluate_target_ok`: capability and protocol requests go to
    /// the system, every other command to us (or all components).
    // REQUEST_AUTOPILOT_CAPABILITIES and GET_HOME_POSITION are superseded by
    // REQUEST_MESSAGE, but clients still send them and PX4 still answers.
    #[allow(deprecated)]
    fn command_for_us(&self, c: &COMMAND_LONG_DATA) -> bool {
        match c.command {
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                self.addressed_to_us(c.target_system, 0)
            }
            _ => self.addressed_to_us(c.target_system, c.target_component),
        }
    }

    /// A message asked for with `MAV_CMD_REQUEST_MESSAGE`, if we have it.
    fn requested(&self, now_ns: u64, id: u32) -> Option<MavMessage> {
        let t_ms = self.time_boot_ms(now_ns);
        let valid = self.position_valid(now_ns);
        Some(match id {
            AUTOPILOT_VERSION => status::autopilot_version(self.config.system_id),
            HOME_POSITION => {
                status::home_position(u64::from(t_ms) * 1_000, &self.config.origin, self.home_enu?)
            }
            message_id::HEARTBEAT => px4_heartbeat(self.mode, self.armed),
            message_id::CURRENT_MODE => px4_current_mode(self.mode),
            SYS_STATUS => self.sys_status(now_ns),
            EXTENDED_SYS_STATE => status::extended_sys_state(self.landed_state()),
            GLOBAL_POSITION_INT if valid => self.global_position(t_ms),
            message_id::LOCAL_POSITION_NED if valid => local_position_ned(t_ms, &self.estimate),
            message_id::ATTITUDE => attitude(t_ms, &self.estimate),
            message_id::ATTITUDE_QUATERNION => attitude_quaternion(t_ms, &self.estimate),
            _ => return None,
        })
    }

    fn sys_status(&self, now_ns: u64) -> MavMessage {
        let armable = (self.mode != Px4Mode::Offboard || self.offboard_available(now_ns))
            && !self.lacks_position(now_ns, self.mode);
        status::sys_status(
            self.config.external_vision.required,
            self.position_valid(now_ns),
            armable,
        )
    }

    fn global_position(&self, t_ms: u32) -> MavMessage {
        let home_up = self.home_enu.map_or(0.0, |h| h[2]);
        status::global_position_int(t_ms, &self.config.origin, &self.estimate, home_up)
    }

    /// EXTENDED_SYS_STATE's landed state, as PX4's land detector and its
    /// stream give it: on the ground whenever disarmed, and once AUTO.LAND
    /// has been down for `LNDMC_TRIG_TIME` (1 s); taking off and landing in
    /// those AUTO modes, in the air otherwise while armed.
    pub fn landed_state(&self) -> MavLandedState {
        let now = self.last_tick_ns.unwrap_or(0);
        let detected = self
            .landed_ns
            .is_some_and(|t| now.saturating_sub(t) >= LAND_DETECT_NS);
        match (self.armed, self.mode) {
            (false, _) => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            (true, Px4Mode::AutoTakeoff) => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
            (true, Px4Mode::AutoLand) if detected => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            (true, Px4Mode::AutoLand) => MavLandedState::MAV_LANDED_STATE_LANDING,
            (true, _) => MavLandedState::MAV_LANDED_STATE_IN_AIR,
        }
    }

    #[allow(deprecated)] // see `command_for_us`
    fn command_long(
        &mut self,
        now_ns: u64,
        c: &COMMAND_LONG_DATA,
        out: &mut Vec<MavMessage>,
    ) -> MavResult {
        let mut request = |id: f32| match self.requested(now_ns, id.round() as u32) {
            Some(m) if id.is_finite() && id >= 0.0 => {
                out.push(m);
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_FAILED,
        };
        match c.command {
            MavCmd::MAV_CMD_REQUEST_MESSAGE => return request(c.param1),
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                return request(AUTOPILOT_VERSION as f32);
            }
            MavCmd::MAV_CMD_GET_HOME_POSITION => return request(HOME_POSITION as f32),
            _ => {}
        }
        match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                // param1: 1 arms, 0 disarms; anything else is not a valid request.
                if c.param1 == 1.0 {
                    self.arm(now_ns)
                } else if c.param1 == 0.0 {
                    self.set_armed(false);
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                // param1 must carry MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (bit 0).
                if !c.param1.is_finite() || (c.param1 as u32) & 1 == 0 {
                    return MavResult::MAV_RESULT_UNSUPPORTED;
                }
                let (main, sub) = (c.param2, c.param3);
                // MAVSDK sends NaN for a parameter it leaves unset: sub mode 0.
                let sub = if sub.is_nan() { 0.0 } else { sub };
                if !(0.0..=255.0).contains(&main) || !(0.0..=255.0).contains(&sub) {
                    return MavResult::MAV_RESULT_DENIED;
                }
                self.set_mode(now_ns, Px4Mode::from_main_sub(main as u8, sub as u8))
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                // param7: altitude AMSL; NaN (MAVSDK with PX4): MIS_TAKEOFF_ALT
                // above home.
                let home_up = self.home_enu.unwrap_or(self.estimate.position_enu_m)[2];
                let target = if c.param7.is_finite() {
                    f64::from(c.param7) - self.config.origin.alt_amsl_m
                } else {
                    home_up + self.config.position_control.takeoff_alt_m
                };
                let r = self.set_mode(now_ns, Px4Mode::AutoTakeoff);
                if r == MavResult::MAV_RESULT_ACCEPTED {
                    self.takeoff_up_m = target;
                }
                r
            }
            MavCmd::MAV_CMD_NAV_LAND => self.set_mode(now_ns, Px4Mode::AutoLand),
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                // As PX4's `MavlinkReceiver::set_message_interval`: the
                // heartbeat's rate is fixed, and an id that is no stream fails.
                let Some(stream) = self
                    .streams
                    .iter_mut()
                    .find(|s| c.param1.is_finite() && s.id as f32 == c.param1)
                else {
                    return MavResult::MAV_RESULT_FAILED;
                };
                let interval_us = c.param2;
                stream.period_ns = if !interval_us.is_finite() || interval_us < -1.0 {
                    return MavResult::MAV_RESULT_DENIED;
                } else if interval_us == -1.0 {
                    None
                } else if interval_us == 0.0 {
                    period_of(50.0)
                } else {
                    Some(((f64::from(interval_us) * 1e3) as u64).max(1))
                };
                stream.next_ns = now_ns;
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    /// SET_MODE as PX4 takes it: a `MAV_CMD_DO_SET_MODE` with the base mode
    /// and the main and sub mode of `custom_mode`.
    #[allow(deprecated)]
    fn set_mode_message(&mut self, now_ns: u64, m: &SET_MODE_DATA) -> MavResult {
        if !m
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        {
            return MavResult::MAV_RESULT_UNSUPPORTED;
        }
        self.set_mode(now_ns, Px4Mode::from_custom_mode(m.custom_mode))
    }

    fn set_mode(&mut self, now_ns: u64, mode: Px4Mode) -> MavResult {
        if self.lacks_position(now_ns, mode) {
            self.stats.position_refusals += 1;
            if mode == Px4Mode::Offboard {
                self.stats.offboard_refusals += 1;
            }
            return MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
        }
        match mode {
            Px4Mode::Offboard => {
                if self.offboard_available(now_ns) {
                    self.enter(mode);
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    self.stats.offboard_refusals += 1;
                    MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                }
            }
            Px4Mode::Manual
            | Px4Mode::Altitude
            | Px4Mode::Position
            | Px4Mode::Stabilized
            | Px4Mode::Acro
            | Px4Mode::AutoLoiter
            | Px4Mode::AutoLand
            | Px4Mode::AutoRtl
            | Px4Mode::AutoTakeoff => {
                self.enter(mode);
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_DENIED,
        }
    }

    fn enter(&mut self, mode: Px4Mode) {
        if mode != self.mode {
            self.integrated_ned = None;
            self.landed_ns = None;
            if mode == Px4Mode::AutoTakeoff {
                let home_up = self.home_enu.unwrap_or(self.estimate.position_enu_m)[2];
                self.takeoff_up_m = home_up + self.config.position_control.takeoff_alt_m;
            }
        }
        self.mode = mode;
    }

    /// Whether PX4 could run the mode of a failsafe step now.
    fn can_run(&self, now_ns: u64, step: Step) -> bool {
        let pos = self.position_valid(now_ns);
        let manual = self.config.manual_control;
        match step {
            Step::PosCtrl => manual && pos,
            Step::AltCtrl | Step::Stab => manual,
            Step::Hold | Step::Rtl | Step::Land => pos,
            Step::Descend | Step::Terminate | Step::Disarm => true,
        }
    }

    /// Applies the first step from `from` on that can run (PX4's fall-through).
    fn fall_back(&mut self, now_ns: u64, from: Step) {
        let mut step = from;
        while !self.can_run(now_ns, step) {
            match step.next() {
                Some(s) => step = s,
                None => break,
            }
        }
        match step {
            Step::PosCtrl => self.enter(Px4Mode::Position),
            Step::AltCtrl => self.enter(Px4Mode::Altitude),
            Step::Stab => self.enter(Px4Mode::Stabilized),
            Step::Hold => self.enter(Px4Mode::AutoLoiter),
            Step::Rtl => self.enter(Px4Mode::AutoRtl),
            // Descend is reported as AUTO.LAND.
            Step::Land | Step::Descend => self.enter(Px4Mode::AutoLand),
            // Flight termination: the motors stop.
            Step::Terminate | Step::Disarm => self.set_armed(false),
        }
    }

    /// Advances time: failsafes, the AUTO modes' progress, heartbeat,
    /// telemetry streams. Returns the messages due now.
    pub fn tick(&mut self, now_ns: u64, plant: &PlantState) -> Vec<MavMessage> {
        self.start(now_ns);
        let dt_s = self
            .last_tick_ns
            .map_or(0.0, |t| now_ns.saturating_sub(t) as f64 / NS_PER_S);
        self.last_tick_ns = Some(now_ns);
        let valid = self.position_valid(now_ns);
        // The local position: the last EV sample when EV is needed (as
        // EKF2's estimate), velocity and attitude from the plant.
        self.estimate = match (self.config.external_vision.required, self.ev.last()) {
            (true, Some((_, ev))) => PlantState {
                position_enu_m: ev.position_enu_m,
                ..*plant
            },
            _ => *plant,
        };
        if self.home_enu.is_none() && valid {
            // As PX4's commander: home at the first valid position, again at arming.
            self.home_enu = Some(self.estimate.position_enu_m);
        }
        let mut out = Vec::new();
        if self.mode == Px4Mode::Offboard && !self.offboard_available(now_ns) {
            self.stats.offboard_losses += 1;
            self.fall_back(now_ns, self.config.offboard_loss_action.step());
        }
        if self.armed && self.lacks_position(now_ns, self.mode) {
            // PX4's fallbacks (see the module docs).
            let from = match self.mode {
                Px4Mode::Offboard => self.config.offboard_loss_action.step(),
                Px4Mode::Position => Step::AltCtrl,
                _ => Step::Rtl,
            };
            let before = (self.mode, self.armed);
            self.fall_back(now_ns, from);
            if (self.mode, self.armed) != before {
                self.stats.position_losses += 1;
            }
        }
        self.advance_modes(now_ns, dt_s);
        if now_ns >= self.next_heartbeat_ns {
            out.push(px4_heartbeat(self.mode, self.armed));
            self.announce(now_ns);
            self.next_heartbeat_ns = next_due(
                self.next_heartbeat_ns,
                self.config.heartbeat_period_ns.max(1),
                now_ns,
            );
        }
        let t_ms = self.time_boot_ms(now_ns);
        let estimate = self.estimate;
        for i in 0..self.streams.len() {
            let s = self.streams[i];
            let Some(period) = s.period_ns else { continue };
            if now_ns < s.next_ns {
                continue;
            }
            self.streams[i].next_ns = next_due(s.next_ns, period, now_ns);
            let boot_us = now_ns.saturating_sub(self.boot_ns.unwrap_or(now_ns)) / 1_000;
            if s.id == message_id::CURRENT_MODE {
                let due = self.last_current_mode_ns.is_none_or(|(m, t)| {
                    m != self.mode || now_ns.saturating_sub(t) >= VEHICLE_STATUS_PERIOD_NS
                });
                if due {
                    out.push(px4_current_mode(self.mode));
                    self.last_current_mode_ns = Some((self.mode, now_ns));
                    self.announce(now_ns);
                }
                continue;
            }
            if !valid
                && matches!(
                    s.id,
                    message_id::LOCAL_POSITION_NED | message_id::ODOMETRY | GLOBAL_POSITION_INT
                )
            {
                continue;
            }
            out.push(match s.id {
                message_id::LOCAL_POSITION_NED => local_position_ned(t_ms, &estimate),
                message_id::ATTITUDE => attitude(t_ms, plant),
                message_id::ATTITUDE_QUATERNION => attitude_quaternion(t_ms, plant),
                SYS_STATUS => self.sys_status(now_ns),
                EXTENDED_SYS_STATE => status::extended_sys_state(self.landed_state()),
                GLOBAL_POSITION_INT => self.global_position(t_ms),
                HOME_POSITION => match self.home_enu {
                    Some(h) => status::home_position(boot_us, &self.config.origin, h),
                    None => continue,
                },
                _ => odometry(boot_us, &estimate),
            });
        }
        out
    }

    /// The acceleration integrator, takeoff's end and landing's touchdown.
    fn advance_modes(&mut self, now_ns: u64, dt_s: f64) {
        let v_now = enu_to_ned(self.estimate.velocity_enu_mps);
        match (self.armed, self.mode, self.trajectory) {
            (true, Px4Mode::Offboard, Some((_, sp))) if sp.has_acceleration() => {
                let mut v = self.integrated_ned.unwrap_or(v_now);
                for (vi, a) in v.iter_mut().zip(sp.acceleration_ned_mps2) {
                    *vi += a.unwrap_or(0.0) * dt_s;
                }
                self.integrated_ned = Some(self.config.position_control.limit(v));
            }
            _ => self.integrated_ned = None,
        }
        let up = self.estimate.position_enu_m[2];
        if self.armed
            && self.mode == Px4Mode::AutoTakeoff
            && up >= self.takeoff_up_m - TAKEOFF_DONE_M
        {
            // As PX4's navigator: takeoff done, loiter.
            self.enter(Px4Mode::AutoLoiter);
        }
        if self.armed && self.mode == Px4Mode::AutoLand {
            let ground = self.home_enu.map_or(f64::NEG_INFINITY, |h| h[2]);
            if self.landed_ns.is_none() && up <= ground + TOUCHDOWN_M {
                self.landed_ns = Some(now_ns);
            }
            if self
                .landed_ns
                .is_some_and(|t| now_ns.saturating_sub(t) >= self.config.disarm_after_land_ns)
            {
                self.set_armed(false);
                self.stats.landings += 1;
            }
        }
    }
}

/// Whether PX4 needs a position estimate to run `mode` (POSCTL, OFFBOARD
/// with velocity setpoints, and the AUTO modes; `mode_requirements.cpp`).
fn needs_position(mode: Px4Mode) -> bool {
    matches!(
        mode,
        Px4Mode::Position
            | Px4Mode::Offboard
            | Px4Mode::AutoLoiter
            | Px4Mode::AutoTakeoff
            | Px4Mode::AutoMission
            | Px4Mode::AutoRtl
            | Px4Mode::AutoLand
    )
}

/// The next deadline after `due` on a `period` grid, skipping missed slots.
fn next_due(due: u64, period: u64, now: u64) -> u64 {
    let next = due.saturating_add(period);
    if next > now {
        next
    } else {
        now.saturating_add(period)
    }
}

fn f32x3(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

/// LOCAL_POSITION_NED of a plant state.
pub fn local_position_ned(time_boot_ms: u32, plant: &PlantState) -> MavMessage {
    let p = f32x3(enu_to_ned(plant.position_enu_m));
    let v = f32x3(enu_to_ned(plant.velocity_enu_mps));
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms,
        x: p[0],
        y: p[1],
        z: p[2],
        vx: v[0],
        vy: v[1],
        vz: v[2],
    })
}

/// ATTITUDE (FRD in NED) of a plant state.
pub fn attitude(time_boot_ms: u32, plant: &PlantState) -> MavMessage {
    let rpy = f32x3(rpy_enu_flu_to_ned_frd(plant.rpy_rad));
    let w = f32x3(flu_to_frd(plant.body_rates_flu_radps));
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms,
        roll: rpy[0],
        pitch: rpy[1],
        yaw: rpy[2],
        rollspeed: w[0],
        pitchspeed: w[1],
        yawspeed: w[2],
    })
}

/// ATTITUDE_QUATERNION (FRD → NED) of a plant state.
pub fn attitude_quaternion(time_boot_ms: u32, plant: &PlantState) -> MavMessage {
    let q = quat_enu_flu_to_ned_frd(rpy_to_quat(plant.rpy_rad)).map(|x| x as f32);
    let w = f32x3(flu_to_frd(plant.body_rates_flu_radps));
    MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
        time_boot_ms,
        q1: q[0],
        q2: q[1],
        q3: q[2],
        q4: q[3],
        rollspeed: w[0],
        pitchspeed: w[1],
        yawspeed: w[2],
        ..ATTITUDE_QUATERNION_DATA::DEFAULT
    })
}

/// ODOMETRY of a plant state as PX4 sends it: pose in `MAV_FRAME_LOCAL_NED`,
/// velocity and rates in `MAV_FRAME_BODY_FRD`, covariances unknown (NaN).
pub fn odometry(time_usec: u64, plant: &PlantState) -> MavMessage {
    let q_enu = rpy_to_quat(plant.rpy_rad);
    let r = uam_kinematics::frames::quat_to_matrix(q_enu);
    let v = plant.velocity_enu_mps;
    let v_flu = r.transpose() * Vector3::new(v[0], v[1], v[2]);
    let v_frd = f32x3(flu_to_frd([v_flu.x, v_flu.y, v_flu.z]));
    let p = f32x3(enu_to_ned(plant.position_enu_m));
    let w = f32x3(flu_to_frd(plant.body_rates_flu_radps));
    let mut unknown = [0.0_f32; 21];
    unknown[0] = f32::NAN;
    MavMessage::ODOMETRY(ODOMETRY_DATA {
        time_usec,
        x: p[0],
        y: p[1],
        z: p[2],
        q: quat_enu_flu_to_ned_frd(q_enu).map(|x| x as f32),
        vx: v_frd[0],
        vy: v_frd[1],
        vz: v_frd[2],
        rollspeed: w[0],
        pitchspeed: w[1],
        yawspeed: w[2],
        pose_covariance: unknown,
        velocity_covariance: unknown,
        frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
        child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
        ..ODOMETRY_DATA::DEFAULT
    })
}
