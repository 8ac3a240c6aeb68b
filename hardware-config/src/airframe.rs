//! The airframe schema: arm geometry and masses, bounds, gains, planner
//! mode, servo bus, MAVLink link, rates, staleness timeouts and the
//! motion-capture system.

use serde::{Deserialize, Serialize};

/// A whole airframe file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Airframe {
    /// A name for logs and reports.
    pub name: String,
    /// The arm: geometry, masses, limits, servo bus.
    pub arm: Arm,
    /// Bounds on the quadrotor's controlled velocities.
    pub body: Body,
    /// The HQP planner.
    #[serde(default)]
    pub planner: Planner,
    /// The state estimator.
    #[serde(default)]
    pub estimator: Estimator,
    /// The MAVLink link to the autopilot.
    pub mavlink: Mavlink,
    /// Publication rates.
    #[serde(default)]
    pub rates: Rates,
    /// Staleness timeouts.
    #[serde(default)]
    pub timeouts: Timeouts,
    /// The motion-capture system `uam-mocap` reads.
    #[serde(default)]
    pub mocap: Mocap,
    /// The flight recorder (`uam-recorder`, `uam record`).
    #[serde(default)]
    pub recorder: Recorder,
    /// How every service's loop waits for its inputs.
    #[serde(default)]
    pub runtime: RuntimeWait,
    /// The Zenoh bridge to ground stations and other vehicles
    /// (`uam-zenoh-bridge`).
    #[serde(default)]
    pub zenoh: Zenoh,
}

/// The arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arm {
    /// Translation of the arm base in the body frame (FLU), m.
    #[serde(default = "default_mount_xyz")]
    pub mount_xyz_m: [f64; 3],
    /// Rotation of the arm base in the body frame, ZYX Euler (roll, pitch, yaw), rad.
    /// The default, Rx(π), points the base z axis down.
    #[serde(default = "default_mount_rpy")]
    pub mount_rpy_rad: [f64; 3],
    /// Tool offset in the last DH frame, m.
    #[serde(default)]
    pub tool_xyz_m: [f64; 3],
    /// The joints, base first. Standard DH: `T_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`.
    pub joints: Vec<Joint>,
    /// The servo bus.
    pub bus: Bus,
    /// The gripper servo on the arm's bus, if there is one. Dynamixel buses
    /// only: on an AK (CAN) bus it is not used. Without it nothing measures
    /// the gripper: the joint state says so and never reports a hold.
    #[serde(default)]
    pub gripper: Option<Gripper>,
}

/// The gripper: a Dynamixel X-series servo with current sensing (XM430
/// class) on the arm's bus, in current-based position control (Operating
/// Mode 5) with its current limited by Goal Current, so that it closes on
/// an object and holds it without stalling at full current. Angles are the
/// servo shaft's, rad, with `arm.bus.zero_tick` at 0 rad (tick = zero_tick
/// + rad · ticks_per_rev / 2π).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gripper {
    /// Dynamixel id of the gripper servo (1..=252, not a joint's).
    pub servo_id: u8,
    /// Goal angle of the open jaws, rad.
    pub open_rad: f64,
    /// Goal angle of the closed jaws (nothing between them), rad.
    pub closed_rad: f64,
    /// Current limit (Goal Current, address 102), mA; at most the XM430's
    /// Current Limit range (3209 mA).
    pub current_limit_ma: f64,
    /// The jaws hold something when they stop at least this far short of
    /// `closed_rad`, rad.
    #[serde(default = "default_hold_margin")]
    pub hold_margin_rad: f64,
    /// ... with at least this share of the current limit, (0, 1].
    #[serde(default = "default_hold_current_fraction")]
    pub hold_current_fraction: f64,
}

fn default_hold_margin() -> f64 {
    0.05
}
fn default_hold_current_fraction() -> f64 {
    0.8
}

fn default_mount_xyz() -> [f64; 3] {
    [0.0, 0.0, -0.05]
}

fn default_mount_rpy() -> [f64; 3] {
    [std::f64::consts::PI, 0.0, 0.0]
}

/// One joint of the arm: its DH row, mass, limits and servo mapping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    /// A name for plots and logs.
    #[serde(default)]
    pub name: String,
    /// Offset added to the joint angle in the DH row, rad.
    #[serde(default)]
    pub theta_offset_rad: f64,
    /// DH d, m.
    pub d_m: f64,
    /// DH a, m.
    pub a_m: f64,
    /// DH α, rad.
    pub alpha_rad: f64,
    /// Link mass, kg.
    pub mass_kg: f64,
    /// Link CoG in the joint's own DH frame, m; absent: the midpoint of the
    /// link's two frame origins.
    #[serde(default)]
    pub cog_m: Option<[f64; 3]>,
    /// Joint limits `[lower, upper]`, rad.
    pub limit_rad: [f64; 2],
    /// Joint velocity bounds `[lower, upper]`, rad/s.
    pub velocity_radps: [f64; 2],
    /// Servo id on the bus; default: index + 1.
    #[serde(default)]
    pub servo_id: Option<u8>,
    /// Servo reading at joint angle 0, rad (added after direction and scale).
    #[serde(default)]
    pub offset_rad: f64,
    /// +1 or −1: the servo's sense of rotation relative to the joint's.
    #[serde(default = "one_i")]
    pub direction: i8,
    /// Servo radians per joint radian (a gear ratio), > 0.
    #[serde(default = "one_f")]
    pub scale: f64,
}

impl Joint {
    /// The servo id (resolved at load: index + 1 when absent).
    pub fn servo_id(&self) -> u8 {
        self.servo_id.unwrap_or(0)
    }
}

fn one_i() -> i8 {
    1
}
fn one_f() -> f64 {
    1.0
}

/// Kind of servo bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BusKind {
    /// Dynamixel Protocol 2.0 over a serial port.
    Dynamixel,
    /// CubeMars AK-series MIT mode over CAN through an SLCAN serial adapter.
    AkSlcan,
    /// CubeMars AK-series MIT mode over SocketCAN.
    AkSocketcan,
}

/// The servo bus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bus {
    /// Kind of bus.
    pub kind: BusKind,
    /// A serial path (`/dev/ttyUSB0`) or a CAN interface (`can0`).
    pub device: String,
    /// Serial baud rate.
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// Bus cycle rate, Hz.
    #[serde(default = "default_bus_rate")]
    pub rate_hz: f64,
    /// Dynamixel ticks per revolution.
    #[serde(default = "default_ticks")]
    pub ticks_per_rev: u32,
    /// Dynamixel tick at joint angle 0.
    #[serde(default = "default_zero_tick")]
    pub zero_tick: u32,
    /// Reply timeout per transaction, ms.
    #[serde(default = "default_bus_timeout")]
    pub timeout_ms: f64,
    /// Retries of a failed transaction within one cycle.
    #[serde(default = "default_retries")]
    pub retries: u32,
    /// CAN bitrate (SLCAN `S` command, SocketCAN is set up by the system), bit/s.
    #[serde(default = "default_can_bitrate")]
    pub can_bitrate: u32,
    /// AK MIT-mode parameters.
    #[serde(default)]
    pub ak: AkParams,
}

fn default_baud() -> u32 {
    1_000_000
}
fn default_bus_rate() -> f64 {
    100.0
}
fn default_ticks() -> u32 {
    4096
}
fn default_zero_tick() -> u32 {
    2048
}
fn default_bus_timeout() -> f64 {
    3.0
}
fn default_retries() -> u32 {
    1
}
fn default_can_bitrate() -> u32 {
    1_000_000
}

/// CubeMars AK-series MIT-mode ranges and gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AkParams {
    /// Position range ±, rad.
    pub p_max_rad: f64,
    /// Velocity range ±, rad/s.
    pub v_max_radps: f64,
    /// Torque range ±, N·m.
    pub t_max_nm: f64,
    /// Largest kp of the encoding.
    pub kp_max: f64,
    /// Largest kd of the encoding.
    pub kd_max: f64,
    /// Position gain sent with each command.
    pub kp: f64,
    /// Damping gain sent with each command.
    pub kd: f64,
    /// CAN id the motors reply on.
    pub master_id: u16,
}

impl Default for AkParams {
    fn default() -> Self {
        AkParams {
            p_max_rad: 12.5,
            v_max_radps: 50.0,
            t_max_nm: 18.0,
            kp_max: 500.0,
            kd_max: 5.0,
            kp: 20.0,
            kd: 1.0,
            master_id: 0,
        }
    }
}

/// Bounds on the quadrotor's controlled velocities (Table II's first four entries).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// `[lower, upper]` per world axis x, y, z, m/s.
    pub velocity_mps: [[f64; 2]; 3],
    /// `[lower, upper]` yaw rate, rad/s.
    pub yaw_rate_radps: [f64; 2],
}

/// Planner mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerMode {
    /// The paper's HQP with the soft joint-limit task.
    #[default]
    Paper,
    /// HQP with joint limits also turned into position-dependent velocity bounds.
    HardLimits,
    /// Baseline: one weighted QP over all tasks.
    Weighted,
    /// Baseline: null-space projection, no bounds.
    Nsb,
}

impl PlannerMode {
    /// The mode as `PlannerStatus::mode` carries it.
    pub fn wire(self) -> uam_msgs::PlanMode {
        match self {
            PlannerMode::Paper => uam_msgs::PlanMode::Paper,
            PlannerMode::HardLimits => uam_msgs::PlanMode::HardLimits,
            PlannerMode::Weighted => uam_msgs::PlanMode::Weighted,
            PlannerMode::Nsb => uam_msgs::PlanMode::Nsb,
        }
    }

    /// The mode's name as written in configuration (and in the status).
    pub fn name(self) -> &'static str {
        self.wire().name()
    }
}

/// HQP backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SolverBackend {
    /// The native hierarchical active-set solver (falls back to clarabel).
    #[default]
    Native,
    /// One clarabel QP per level.
    Clarabel,
}

/// The HQP planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Planner {
    /// Mode.
    pub mode: PlannerMode,
    /// HQP backend.
    pub backend: SolverBackend,
    /// Level-1 gain K1 on (x, y, z, roll, pitch, yaw).
    pub k1: [f64; 6],
    /// Level-2 gain K2.
    pub k2: f64,
    /// Level-3 gain K3.
    pub k3: f64,
    /// Weight of the regularising last level `min ‖ξ‖²` (0 disables it).
    pub regularization: f64,
    /// Level weights of the weighted-QP baseline.
    pub weights: [f64; 3],
    /// Hard-limit mode: fraction of the remaining range a joint may cover in one period, (0, 1].
    pub hard_limit_gain: f64,
    /// Control period assumed by the hard-limit bounds, s.
    pub period_s: f64,
    /// Damping of the level-3 desired rate near its minimum, m² (σ_G of the knee).
    pub cog_damping_m2: f64,
    /// With a gripper servo that measures the hold (`arm.gripper`): the
    /// longest wait in the grasp phase for the hold, from the close command
    /// on, s; then the UAM holds where it is with the gripper closed and
    /// reports `grasp not confirmed` (docs/safety.md).
    pub grasp_confirm_timeout_s: f64,
}

impl Default for Planner {
    fn default() -> Self {
        Planner {
            mode: PlannerMode::Paper,
            backend: SolverBackend::Native,
            k1: [1.1, 1.1, 1.1, 0.0, 0.5, 2.0],
            k2: 2.0,
            k3: 2.0,
            regularization: 1e-3,
            weights: [1.0, 1e-2, 1e-4],
            hard_limit_gain: 0.5,
            period_s: 1.0 / 120.0,
            cog_damping_m2: 1e-4,
            grasp_confirm_timeout_s: 1.0,
        }
    }
}

/// The state estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Estimator {
    /// Mocap position noise (1 σ), m.
    pub mocap_noise_m: f64,
    /// Mocap yaw noise (1 σ), rad.
    pub mocap_yaw_noise_rad: f64,
    /// Acceleration noise density of the constant-velocity model, m/s².
    pub accel_noise_mps2: f64,
    /// Acceleration noise of the target's track, m/s². The target rides a
    /// slow platform: with the vehicle's 2 m/s² its velocity estimate would
    /// carry about 2.5 cm/s of noise at 0.5 mm of mocap noise, above a 2 cm/s
    /// approach trigger; 0.1 m/s² leaves about 3 mm/s.
    pub target_accel_noise_mps2: f64,
    /// Yaw acceleration noise, rad/s².
    pub yaw_accel_noise_radps2: f64,
    /// A position sample farther than this from the prediction is an outlier, m.
    pub gate_m: f64,
    /// Consecutive outliers after which the filter resets to the measurement.
    pub reset_after_outliers: u32,
}

impl Default for Estimator {
    fn default() -> Self {
        Estimator {
            mocap_noise_m: 0.001,
            mocap_yaw_noise_rad: 0.002,
            accel_noise_mps2: 2.0,
            target_accel_noise_mps2: 0.1,
            yaw_accel_noise_radps2: 2.0,
            gate_m: 0.15,
            reset_after_outliers: 12,
        }
    }
}

/// The MAVLink link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mavlink {
    /// A `mavlink` crate URL: `udpout:127.0.0.1:14540`, `udpin:0.0.0.0:14540`, `serial:/dev/ttyS1:921600`.
    pub url: String,
    /// System id of this stack (usually the autopilot's).
    #[serde(default = "one_u8")]
    pub system_id: u8,
    /// Component id of this stack (191: onboard computer).
    #[serde(default = "default_component")]
    pub component_id: u8,
    /// System id of the autopilot.
    #[serde(default = "one_u8")]
    pub target_system: u8,
    /// Component id of the autopilot.
    #[serde(default = "one_u8")]
    pub target_component: u8,
    /// Bench only: the companion asks for OFFBOARD itself (DO_SET_MODE)
    /// once it streams. Off by default and in every shipped file: the pilot
    /// (RC switch or ground station) selects OFFBOARD. With it on, a mode
    /// change the companion did not ask for latches an override that only an
    /// operator clears (`uam override clear`).
    #[serde(default)]
    pub request_offboard: bool,
    /// Bench only: the companion arms the vehicle once OFFBOARD is engaged
    /// (needs `request_offboard`). Off by default and in every shipped file.
    #[serde(default)]
    pub request_arm: bool,
    /// Folder of the override latch file when neither `$RUNTIME_DIRECTORY`
    /// (set by systemd's `RuntimeDirectory=`) nor `/run/uam` is usable.
    #[serde(default)]
    pub override_dir: Option<String>,
    /// Without the link's device (serial port gone, socket unusable) for
    /// this long the bridge exits non-zero so that systemd restarts it, ms.
    #[serde(default = "default_link_timeout_ms")]
    pub link_timeout_ms: f64,
    /// The stack services whose `health/<service>` the companion's HEARTBEAT
    /// reports: silent past `timeouts.service_health_ms` or in Error gives
    /// `MAV_STATE_CRITICAL`.
    #[serde(default = "default_stack_services")]
    pub stack_services: Vec<String>,
    /// Setpoint stream rate, Hz (≥ 10).
    #[serde(default = "default_setpoint_rate")]
    pub setpoint_rate_hz: f64,
    /// Telemetry rate asked for with SET_MESSAGE_INTERVAL, Hz.
    #[serde(default = "default_telemetry_rate")]
    pub telemetry_rate_hz: f64,
    /// Highest rate of the external-vision ODOMETRY (the mocap body pose)
    /// sent to the autopilot, Hz (≥ 30: PX4 asks for 30–50 Hz). Poses go out
    /// as they arrive, at most at this rate.
    #[serde(default = "default_odometry_rate")]
    pub odometry_rate_hz: f64,
    /// A file holding the 32-byte MAVLink 2 signing key (32 raw bytes or 64
    /// hex digits), mode 0600 and owned by the bridge's user. Required on a
    /// UDP link; absent only on a serial link with `allow_unsigned_serial`.
    #[serde(default)]
    pub signing_key_file: Option<String>,
    /// A `serial:` link without signing, where the wire (TELEM2 to the
    /// flight controller) is the trust boundary: the bridge warns at start.
    /// Refused on a UDP link, and with a `signing_key_file`.
    #[serde(default)]
    pub allow_unsigned_serial: bool,
    /// Link id of this stack in signed messages.
    #[serde(default)]
    pub signing_link_id: u8,
}

fn one_u8() -> u8 {
    1
}
fn default_component() -> u8 {
    191
}
fn default_setpoint_rate() -> f64 {
    50.0
}
fn default_telemetry_rate() -> f64 {
    50.0
}
fn default_odometry_rate() -> f64 {
    50.0
}
fn default_link_timeout_ms() -> f64 {
    10_000.0
}
fn default_stack_services() -> Vec<String> {
    ["estimator", "planner", "arm-driver"]
        .map(String::from)
        .to_vec()
}

/// How every service's loop waits for its inputs (`[runtime]`).
///
/// With `spin_us = 0` (the default) a loop sleeps in the kernel until an
/// input's notification wakes it, which costs the wake-up latency (tens of
/// µs, more on a loaded machine) at each hop. With `spin_us > 0` it trades
/// CPU for that latency: after each message it polls its inputs for up to
/// `spin_us` before it sleeps, and it wakes `spin_us` before the expected
/// arrival of a periodic input (its mean period after the last arrival)
/// and polls until `spin_us` after it.
///
/// `rt_priority > 0` runs the services of the control path (estimator,
/// planner, arm driver, MAVLink bridge, mocap; the simulator in SITL)
/// under the kernel's real-time scheduling (`SCHED_FIFO` at that
/// priority): a woken service runs before any normal process, which
/// shortens the tail of each hop's wake-up on a loaded computer. The
/// recorder, the Zenoh bridge and the tools keep the normal scheduler.
///
/// `cpus` (empty by default: any CPU) keeps the same services on those
/// CPUs. Wake-ups between processes on one CPU need no inter-processor
/// interrupt and find the caches warmer; in SITL the simulator and the
/// launcher then run on the other CPUs. It needs root or `CAP_SYS_NICE` (in a unit,
/// `LimitRTPRIO=` or `AmbientCapabilities=CAP_SYS_NICE`); a service that may
/// not use it refuses to start, naming the key. 0 (the default) keeps the
/// normal scheduler.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuntimeWait {
    /// Busy-poll window, µs (0 to 5000; 0 = always sleep).
    pub spin_us: u32,
    /// `SCHED_FIFO` priority of the control path's services (1 to 99; 0 =
    /// the normal scheduler).
    pub rt_priority: u8,
    /// CPUs the control path's services run on (empty = any).
    pub cpus: Vec<u16>,
}

/// Publication rates, Hz.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rates {
    /// Mocap poses (body and target).
    pub mocap_hz: f64,
    /// Joint states (the bus rate unless the bus says otherwise).
    pub joint_state_hz: f64,
    /// Autopilot state.
    pub autopilot_hz: f64,
    /// Health of every service.
    pub health_hz: f64,
    /// Gripper command repetition.
    pub gripper_hz: f64,
    /// Sim clock, in sim time.
    pub sim_clock_hz: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Rates {
            mocap_hz: 120.0,
            joint_state_hz: 100.0,
            autopilot_hz: 50.0,
            health_hz: 10.0,
            gripper_hz: 2.0,
            sim_clock_hz: 1000.0,
        }
    }
}

/// Staleness timeouts, ms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Timeouts {
    /// Mocap samples (body, target).
    pub mocap_ms: f64,
    /// Joint states.
    pub joint_state_ms: f64,
    /// Autopilot state.
    pub autopilot_ms: f64,
    /// The estimator's state, as the planner sees it.
    pub state_ms: f64,
    /// Planner references, as the drivers see them.
    pub reference_ms: f64,
    /// No references for this long: the MAVLink bridge stops streaming.
    pub no_reference_ms: f64,
    /// The autopilot's heartbeat.
    pub heartbeat_ms: f64,
    /// A stack service's `health/<service>` topic silent this long: the
    /// service counts as down.
    pub service_health_ms: f64,
}

impl Default for Timeouts {
    fn default() -> Self {
        Timeouts {
            mocap_ms: 100.0,
            joint_state_ms: 100.0,
            autopilot_ms: 200.0,
            state_ms: 100.0,
            reference_ms: 100.0,
            no_reference_ms: 1000.0,
            heartbeat_ms: 3000.0,
            service_health_ms: 1000.0,
        }
    }
}

/// Kind of motion-capture system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum MocapKind {
    /// None on this airframe (SITL, where the simulator publishes mocap).
    #[default]
    None,
    /// A VRPN tracker server (Vicon Tracker, Motive, QTM, `vrpn_server`).
    Vrpn,
    /// OptiTrack Motive's NatNet stream.
    Natnet,
}

impl MocapKind {
    /// The kind as written in configuration.
    pub fn name(self) -> &'static str {
        match self {
            MocapKind::None => "none",
            MocapKind::Vrpn => "vrpn",
            MocapKind::Natnet => "natnet",
        }
    }
}

/// Which axis of the mocap world points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum MocapUpAxis {
    /// Z up: the mocap world is taken as ENU.
    #[default]
    Z,
    /// Y up (Motive's default): mapped by Rx(+90°).
    Y,
}

/// How a VRPN client reaches its server.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum VrpnMode {
    /// One outgoing TCP connection carries everything (nothing to open on
    /// the vehicle).
    #[default]
    Tcp,
    /// A UDP request that the server answers by connecting back over TCP,
    /// and reports over UDP (what a plain `host:port` VRPN client does).
    Udp,
}

/// The motion-capture system: what `uam-mocap` connects to and how its
/// world maps to ENU.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mocap {
    /// `vrpn`, `natnet` or `none`.
    pub kind: MocapKind,
    /// Server host name or IPv4 address.
    pub host: String,
    /// VRPN server port (TCP and UDP).
    pub port: u16,
    /// VRPN connection mode: `tcp` or `udp`.
    pub vrpn_mode: VrpnMode,
    /// NatNet command port.
    pub command_port: u16,
    /// NatNet data port (multicast).
    pub data_port: u16,
    /// NatNet multicast group; empty for unicast.
    pub multicast: String,
    /// Rigid-body (NatNet) or tracker (VRPN) name of the vehicle.
    pub body: String,
    /// Rigid-body or tracker name of the target.
    pub target: String,
    /// Up axis of the mocap world: `z` or `y`.
    pub up_axis: MocapUpAxis,
    /// Position of the mocap origin in ENU, m.
    pub world_offset_m: [f64; 3],
    /// Rotation of the mocap world about ENU z, degrees (counter-clockwise).
    pub world_yaw_deg: f64,
    /// Latency added to the latency the system reports (NatNet), or the
    /// whole latency where it reports none (VRPN), ms.
    pub latency_ms: f64,
}

impl Default for Mocap {
    fn default() -> Self {
        Mocap {
            kind: MocapKind::None,
            host: String::new(),
            port: 3883,
            vrpn_mode: VrpnMode::Tcp,
            command_port: 1510,
            data_port: 1511,
            multicast: String::new(),
            body: String::new(),
            target: String::new(),
            up_axis: MocapUpAxis::Z,
            world_offset_m: [0.0; 3],
            world_yaw_deg: 0.0,
            latency_ms: 0.0,
        }
    }
}

/// Compression of the recorder's MCAP chunks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RecorderCompression {
    /// Zstandard: smaller files, more CPU.
    #[default]
    Zstd,
    /// LZ4: less CPU, larger files.
    Lz4,
    /// Uncompressed chunks.
    None,
}

/// The flight recorder: where it writes MCAP files, what, and how much.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Recorder {
    /// Folder of the recordings (created if missing).
    pub dir: String,
    /// Topics to record (e.g. `state`, `health/*`); empty: every topic.
    pub topics: Vec<String>,
    /// Chunk compression: `zstd`, `lz4` or `none`.
    pub compression: RecorderCompression,
    /// Longest time a message waits in memory before its chunk goes to
    /// disk, ms: what a SIGKILL or a power cut can lose at most.
    pub chunk_ms: f64,
    /// A file is closed and the next one started at this size, MB.
    pub split_mb: f64,
    /// ... or after this long, s.
    pub split_s: f64,
    /// The recordings of this folder together stay under this size, MB: the
    /// oldest files are deleted first.
    pub budget_mb: f64,
    /// Recording stops while the disk has less free space than this, MB.
    pub min_free_mb: f64,
}

impl Default for Recorder {
    fn default() -> Self {
        Recorder {
            dir: "/var/lib/uam/recordings".into(),
            topics: Vec::new(),
            compression: RecorderCompression::Zstd,
            chunk_ms: 500.0,
            split_mb: 512.0,
            split_s: 900.0,
            budget_mb: 8192.0,
            min_free_mb: 256.0,
        }
    }
}

/// How the Zenoh bridge joins the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ZenohMode {
    /// A peer: finds the others (multicast scouting, `connect`, `listen`)
    /// and talks to them directly.
    #[default]
    Peer,
    /// A client of a Zenoh router (`connect` names it).
    Client,
}

/// The Zenoh bridge: which topics leave the vehicle, which come in, and
/// how old a sample may be at arrival.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Zenoh {
    /// `peer` or `client`.
    pub mode: ZenohMode,
    /// Endpoints to connect to (`tcp/192.168.1.10:7447`).
    pub connect: Vec<String>,
    /// Endpoints to listen on (`tcp/0.0.0.0:7447`).
    pub listen: Vec<String>,
    /// A Zenoh JSON5 configuration file read first (TLS, access control,
    /// scouting...); `mode`, `connect`, `listen` and timestamping are set
    /// over it. Empty: none.
    pub config_file: String,
    /// This vehicle's name: its key expressions are `uam/<vehicle>/<topic>`.
    pub vehicle: String,
    /// Topics sent out (`state`, `plan/*`, `health/*`).
    pub publish: Vec<String>,
    /// Topics taken in, `<vehicle>/<topic>` (`uav2/state`, `*/health/*`):
    /// republished read-only under `remote/<vehicle>/<topic>`, never on a
    /// topic of this stack. Topics that command a vehicle are refused
    /// ([`Zenoh::inbound_refusal`]).
    pub subscribe: Vec<String>,
    /// A sample older than this at arrival is dropped and counted, ms.
    pub max_age_ms: f64,
}

impl Default for Zenoh {
    fn default() -> Self {
        Zenoh {
            mode: ZenohMode::Peer,
            connect: Vec::new(),
            listen: Vec::new(),
            config_file: String::new(),
            vehicle: "uam".into(),
            publish: [
                "state",
                "plan/status",
                "health/*",
                "trace/hops",
                "autopilot/state",
            ]
            .map(String::from)
            .to_vec(),
            subscribe: Vec::new(),
            max_age_ms: 500.0,
        }
    }
}

impl Zenoh {
    /// Why topic (pattern) `topic` may never come in from another machine,
    /// or `None` when it may: the references and the gripper command
    /// (`plan/*`) reach the actuators, and the simulator's topics (`sim/*`)
    /// drive every service's clock. Whatever is allowed is republished
    /// under `remote/<vehicle>/`, which no onboard service reads.
    pub fn inbound_refusal(topic: &str) -> Option<&'static str> {
        let folder = topic.split('/').next().unwrap_or("");
        match folder {
            "plan" | "*" => Some("commands of a vehicle (plan/*) never cross inbound"),
            "sim" => Some("the simulator's clock and truth (sim/*) never cross inbound"),
            _ => None,
        }
    }
}
