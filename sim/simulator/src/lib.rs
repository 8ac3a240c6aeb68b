//! Loopback simulator of the UAM flight stack (SITL).
//!
//! The plant: the quadrotor's translational velocity loop (first order to
//! the autopilot's velocity setpoint, with the roll and pitch the
//! acceleration implies) and yaw; the arm joints, driven by emulated servos
//! that answer the arm driver on a pseudo-terminal; the target on its moving
//! platform; the gripper. With a gripper servo in the airframe
//! (`arm.gripper` on a Dynamixel bus) the jaws are that servo, emulated on
//! the arm's bus and driven by the arm driver: the simulator only tells the
//! emulator when the object is between the jaws (the EE within the grasp
//! tolerance), the jaws stop at it, and the object is held once the
//! emulated servo reports the hold (stopped short of closed at its current
//! limit) ([`Plant::jaws_from_servo`]). Without one (an AK bus) the gripper
//! follows `plan/gripper` both ways and keeps its state
//! without a command (a restarted arm driver or planner does not move it), closing and opening in `phases.gripper_close_s` (a
//! grasp succeeds when it closes while the EE is within tolerance of the
//! object). The held object moves with the EE; opened away from a support, the
//! object falls freely to the platform's top if above the platform, else to
//! the floor, and [`Plant::dropped_at_s`] is set).
//! The binary serves an emulated PX4-like autopilot over UDP MAVLink and
//! publishes emulated motion capture, the sim clock and the ground truth
//! (`SimTruth`: the plant, and what the emulators saw: the last setpoint
//! on the wire in ENU and its sim time, armed, the arm and mode requests
//! from the link, each servo's goal in joint space and the torque mask).
//! Its endpoints (servo pty, MAVLink URL) go to the launcher as the JSON of
//! [`Endpoints`] in sd_notify `STATUS`, and on stdout.
//! `--gcs udp:HOST:PORT` ([`gcs_link_url`]) sends the emulated autopilot's
//! MAVLink to a ground station as well (QGroundControl on UDP 14550), which
//! can watch the run and talk to the autopilot as to PX4 SITL.
//!
//! # Mocap over the network
//!
//! `uam-simulator --mocap vrpn|natnet` ([`MocapServe`]) publishes no
//! `mocap/body` or `mocap/target`: each mocap frame (same rate, noise,
//! latency and faults) goes out through a `uam_mocap_server` server on
//! 127.0.0.1 (an ephemeral port, in [`Endpoints::mocap`]) for `uam-mocap` to
//! read. VRPN serves a Z-up world (ENU as is) and sends no report for an
//! untracked body; NatNet serves a Y-up world as Motive does (ENU
//! `(x, y, z)` → `(x, z, −y)`, [`served_body`]) and sends an untracked body
//! with its tracking-valid bit clear.
//!
//! # Faults
//!
//! `uam-simulator --fault SPEC` (repeatable; [`uam_faults::FaultSpec`],
//! scheduled by [`faults::FaultSchedule`]) injects, at a sim time `T` (so at
//! any `--speed`), each logged at info level with its spec and sim time:
//!
//! | spec | what happens |
//! |---|---|
//! | `mocap-dropout:body\|target@T+D` | that rigid body's frames still come at the mocap rate but say untracked (`tracked = 0`, zero pose), as a mocap system reports a body it lost, for D s |
//! | `servo-silent:qJ@T+D` | joint J's servo neither executes nor answers anything for D s (Dynamixel and AK) |
//! | `servo-reboot:qJ@T` | joint J's servo browns out: limp at once, no answer for [`faults::REBOOT_SILENT_S`], then back with torque off (Dynamixel: RAM area at its initial values, Torque Enable 0, Hardware Error Status 0, Goal Position = Present Position; AK: out of MIT mode, commands ignored until enter-mode) |
//! | `mavlink-cut@T+D` | the emulated autopilot takes in no datagram and sends none for D s; it keeps running, so its offboard-loss failsafe (`COM_OF_LOSS_T`) triggers |
//! | `pilot-override@T` | the pilot flips the mode switch to POSCTL |
//! | `pilot-offboard@T` | the pilot flips it back to OFFBOARD, again every `pilot.retry_s` while PX4 refuses |
//! | `autopilot-failsafe@T` | PX4 leaves its mode for Hold (AUTO.LOITER) on its own |
//!
//! Process faults (`kill`, `term`, `stop`) are refused with an error naming
//! the spec: the launcher applies them.
//!
//! | topic | direction | type | rate |
//! |---|---|---|---|
//! | `mocap/body`, `mocap/target` | out | `MocapPose` | 120 Hz sim time (`--mocap direct`, the default) |
//! | `sim/clock` | out | `SimClock` | 1 kHz sim time (no wake-ups: readers poll) |
//! | `sim/truth` | out | `SimTruth` | with each mocap frame |
//! | `plan/gripper` | in | `GripperCmd` | the gripper command |
//! | `health/simulator` | out | `Health` | 10 Hz |
//!
//! The scenario's `[sim.pilot]` plays the RC switches on the emulated autopilot
//! ([`pilot::PilotScript`]): arm, OFFBOARD, an optional takeover to POSCTL.
//!
//! Everything here is a plain struct stepped by the binary's loop: no IPC.

pub mod faults;
pub mod pace;
pub mod pilot;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::collections::VecDeque;
use uam_config::{Airframe, FromAirframe, Scenario};
use uam_kinematics::{BodyPose, UamModel, cog_task, ee_pose_world};

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;

/// Where the simulator serves what the drivers connect to, reported to the
/// launcher as JSON in sd_notify `STATUS` (and printed on stdout).
///
/// ```
/// use uam_simulator::Endpoints;
/// let e = Endpoints {
///     servo_device: "/dev/pts/7".into(),
///     mavlink_url: "udpout:127.0.0.1:14550".into(),
///     mocap: None,
/// };
/// assert_eq!(Endpoints::from_status(&e.to_status()).unwrap(), e);
/// ```
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Endpoints {
    /// The emulated servos' pseudo-terminal (the arm driver's `arm.bus.device`).
    pub servo_device: String,
    /// The emulated autopilot's MAVLink URL as the companion opens it
    /// (the bridge's `mavlink.url`).
    pub mavlink_url: String,
    /// The mocap server, when the simulator serves its mocap
    /// (`--mocap vrpn|natnet`); absent (and left out of the JSON, so older
    /// readers still parse it) when it publishes `mocap/*` itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mocap: Option<MocapEndpoint>,
}

/// How the simulator hands out its motion capture (`--mocap`).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum MocapServe {
    /// Published on `mocap/body` and `mocap/target` by the simulator.
    #[default]
    Direct,
    /// Served by a VRPN tracker server (Z-up world) for `uam-mocap`.
    Vrpn,
    /// Served by a NatNet (Motive) server (Y-up world) for `uam-mocap`.
    Natnet,
}

impl MocapServe {
    /// The name as on the command line (`direct`, `vrpn`, `natnet`), which
    /// is also the airframe's `mocap.kind` of the two servers.
    pub fn name(self) -> &'static str {
        match self {
            MocapServe::Direct => "direct",
            MocapServe::Vrpn => "vrpn",
            MocapServe::Natnet => "natnet",
        }
    }

    /// The up axis of the world the server serves: `z` for VRPN, `y` for
    /// NatNet (the airframe's `mocap.up_axis`).
    pub fn up_axis(self) -> &'static str {
        match self {
            MocapServe::Natnet => "y",
            MocapServe::Direct | MocapServe::Vrpn => "z",
        }
    }
}

/// Rigid-body (tracker) name the simulator serves the vehicle under.
pub const MOCAP_BODY_NAME: &str = "uam";
/// Rigid-body (tracker) name the simulator serves the target under.
pub const MOCAP_TARGET_NAME: &str = "target";

/// The simulator's mocap server, as `uam-mocap` is configured for it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MocapEndpoint {
    /// `vrpn` or `natnet` (never `direct`).
    pub kind: MocapServe,
    /// On 127.0.0.1: the VRPN port (TCP and UDP) or the NatNet command port
    /// (`mocap.port` / `mocap.command_port`).
    pub port: u16,
    /// The vehicle's rigid body (`mocap.body`).
    pub body: String,
    /// The target's rigid body (`mocap.target`).
    pub target: String,
    /// The served world's up axis, `z` or `y` (`mocap.up_axis`).
    pub up_axis: String,
}

/// A mocap sample (ENU) as `kind`'s server sends it: the pose as a unit
/// quaternion `[x, y, z, w]`, in a Y-up world for NatNet (the inverse of the
/// Y-up mapping of DESIGN.md §3: positions `(x, y, z)` → `(x, z, −y)`,
/// quaternions `(qx, qy, qz, qw)` → `(qx, qz, −qy, qw)`), in ENU as is
/// otherwise. An untracked sample keeps its zero pose and identity
/// orientation, flagged untracked.
pub fn served_body(name: &str, s: &MocapSample, kind: MocapServe) -> uam_mocap_server::ServedBody {
    use uam_kinematics::frames::{quat_xyzw_z_up_to_y_up, rpy_to_quat, z_up_to_y_up};
    let (position_m, quat_xyzw) = if s.tracked {
        let [w, x, y, z] = rpy_to_quat(s.rpy_rad);
        (s.position_w_m, [x, y, z, w])
    } else {
        ([0.0; 3], [0.0, 0.0, 0.0, 1.0])
    };
    let (position_m, quat_xyzw) = match kind {
        MocapServe::Natnet => (z_up_to_y_up(position_m), quat_xyzw_z_up_to_y_up(quat_xyzw)),
        MocapServe::Direct | MocapServe::Vrpn => (position_m, quat_xyzw),
    };
    uam_mocap_server::ServedBody {
        name: name.to_string(),
        position_m,
        quat_xyzw,
        tracked: s.tracked,
    }
}

/// Why a `--gcs` value is not `udp:HOST:PORT`.
#[derive(Debug, thiserror::Error)]
#[error("--gcs {spec:?}: expected udp:HOST:PORT (e.g. udp:127.0.0.1:14550 for QGroundControl)")]
pub struct GcsSpecError {
    /// The value given.
    pub spec: String,
}

/// The MAVLink link URL of `--gcs udp:HOST:PORT`: the emulated autopilot
/// pushes its MAVLink to a ground station listening there (QGroundControl
/// listens on UDP 14550), as PX4 SITL does, and answers what it sends.
pub fn gcs_link_url(spec: &str) -> Result<String, GcsSpecError> {
    let err = || GcsSpecError {
        spec: spec.to_string(),
    };
    let rest = spec.strip_prefix("udp:").ok_or_else(err)?;
    let (host, port) = rest.rsplit_once(':').ok_or_else(err)?;
    match port.parse::<u16>() {
        Ok(p) if p != 0 && !host.is_empty() => Ok(format!("udpout:{host}:{port}")),
        _ => Err(err()),
    }
}

/// Why a `STATUS` text is not the simulator's endpoints.
#[derive(Debug, thiserror::Error)]
pub enum EndpointsError {
    /// Not the JSON of an [`Endpoints`] (another status, or a field missing).
    #[error("simulator status `{status}` does not carry its endpoints: {source}")]
    Malformed {
        /// The status text.
        status: String,
        /// What the JSON parser said.
        source: serde_json::Error,
    },
}

impl Endpoints {
    /// The `STATUS` text: one line of JSON.
    pub fn to_status(&self) -> String {
        // Strings, a number and a unit enum always serialise.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// The endpoints in a `STATUS` text (surrounding blanks ignored).
    pub fn from_status(status: &str) -> Result<Self, EndpointsError> {
        serde_json::from_str(status.trim()).map_err(|source| EndpointsError::Malformed {
            status: status.to_string(),
            source,
        })
    }
}

/// What the autopilot asks of the vehicle, ENU.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VelocityCommand {
    /// Velocity (ENU), m/s.
    pub velocity_w_mps: [f64; 3],
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
}

/// The quadrotor: a first-order velocity loop and a first-order yaw-rate loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrotor {
    /// Position (ENU), m.
    pub position_w_m: [f64; 3],
    /// Velocity (ENU), m/s.
    pub velocity_w_mps: [f64; 3],
    /// Acceleration (ENU) of the last step, m/s².
    pub accel_w_mps2: [f64; 3],
    /// Yaw, rad.
    pub yaw_rad: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    tau_v: f64,
    tau_yaw: f64,
}

impl Quadrotor {
    /// A hovering quadrotor.
    pub fn new(position_w_m: [f64; 3], yaw_rad: f64, tau_v: f64, tau_yaw: f64) -> Self {
        Quadrotor {
            position_w_m,
            velocity_w_mps: [0.0; 3],
            accel_w_mps2: [0.0; 3],
            yaw_rad,
            yaw_rate_radps: 0.0,
            tau_v,
            tau_yaw,
        }
    }

    /// Advances by `dt` toward `cmd` (exact discretisation of the first-order loops).
    pub fn step(&mut self, dt: f64, cmd: &VelocityCommand) {
        let a = 1.0 - (-dt / self.tau_v).exp();
        for i in 0..3 {
            let v0 = self.velocity_w_mps[i];
            let v1 = v0 + a * (cmd.velocity_w_mps[i] - v0);
            self.accel_w_mps2[i] = (v1 - v0) / dt;
            self.position_w_m[i] += 0.5 * (v0 + v1) * dt;
            self.velocity_w_mps[i] = v1;
        }
        let ay = 1.0 - (-dt / self.tau_yaw).exp();
        let r0 = self.yaw_rate_radps;
        self.yaw_rate_radps = r0 + ay * (cmd.yaw_rate_radps - r0);
        self.yaw_rad = uam_kinematics::frames::wrap_angle(
            self.yaw_rad + 0.5 * (r0 + self.yaw_rate_radps) * dt,
        );
    }

    /// Roll, pitch, yaw: the tilt that produces the horizontal acceleration
    /// (FLU: forward acceleration pitches the nose down, θ > 0; leftward
    /// acceleration rolls right, φ < 0).
    pub fn rpy_rad(&self) -> [f64; 3] {
        let (s, c) = self.yaw_rad.sin_cos();
        let [ax, ay, _] = self.accel_w_mps2;
        let fwd = c * ax + s * ay;
        let left = -s * ax + c * ay;
        [-(left / G).atan(), (fwd / G).atan(), self.yaw_rad]
    }

    /// The body pose.
    pub fn pose(&self) -> BodyPose {
        BodyPose {
            position: self.position_w_m,
            rpy: self.rpy_rad(),
        }
    }
}

/// The target's platform: at rest until `start_s`, then ramping up to its
/// velocity over `ramp_s`, stopping after `move_duration_s` (0: never).
#[derive(Debug, Clone, PartialEq)]
pub struct Platform {
    start: [f64; 3],
    velocity: [f64; 3],
    start_s: f64,
    ramp_s: f64,
    duration_s: f64,
}

impl Platform {
    /// The platform of a scenario.
    pub fn new(s: &Scenario) -> Self {
        Platform {
            start: s.sim.target.position_w_m,
            velocity: s.sim.target.velocity_w_mps,
            start_s: s.sim.target.start_s,
            ramp_s: s.sim.target.ramp_s,
            duration_s: s.sim.target.move_duration_s,
        }
    }

    /// Distance travelled along the velocity direction in units of the velocity, s.
    fn travel(&self, t: f64) -> (f64, f64) {
        let mut tau = (t - self.start_s).max(0.0);
        if self.duration_s > 0.0 {
            tau = tau.min(self.duration_s);
        }
        let moving =
            t > self.start_s && (self.duration_s <= 0.0 || t < self.start_s + self.duration_s);
        let r = self.ramp_s;
        let (s, gain) = if r <= 0.0 {
            (tau, 1.0)
        } else if tau < r {
            (tau * tau / (2.0 * r), tau / r)
        } else {
            (tau - r / 2.0, 1.0)
        };
        (s, if moving { gain } else { 0.0 })
    }

    /// Position (ENU) at sim time `t`, m.
    pub fn position(&self, t: f64) -> [f64; 3] {
        let (s, _) = self.travel(t);
        [0, 1, 2].map(|i| self.start[i] + self.velocity[i] * s)
    }

    /// Velocity (ENU) at sim time `t`, m/s.
    pub fn velocity(&self, t: f64) -> [f64; 3] {
        let (_, g) = self.travel(t);
        self.velocity.map(|v| v * g)
    }
}

/// Half the side of the platform's square top, m: the object lands on the
/// platform when it falls within this distance of the platform's centre
/// (horizontally), else on the floor. The platform's top is at the height
/// of the object at rest on it.
pub const PLATFORM_HALF_SIZE_M: f64 = 0.25;

/// An object released this close above a support (or closer) is set down,
/// not dropped, m.
pub const SUPPORT_GAP_M: f64 = 0.01;

/// The gripper's jaws. Closing and opening each take `gripper_close_s`; a
/// command withdrawn before the jaws get there leaves them as they were.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Gripper {
    /// Sim time the close command arrived while the jaws were open, s.
    pub closing_since_s: Option<f64>,
    /// Sim time the open command arrived while the jaws were closed, s.
    pub opening_since_s: Option<f64>,
    /// True while the jaws are shut.
    pub jaws_closed: bool,
    /// The last time the jaws closed: (sim time, EE-to-object distance, grasped).
    pub closed: Option<(f64, f64, bool)>,
}

/// Where the object is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Object {
    /// At rest on the platform, at this offset from the platform's point (ENU), m.
    OnPlatform {
        /// Offset (ENU), m.
        offset_m: [f64; 3],
    },
    /// In the jaws, at this offset from the EE (ENU), m.
    Held {
        /// Offset (ENU), m.
        offset_m: [f64; 3],
    },
    /// Falling freely (no drag).
    Falling {
        /// Position (ENU), m.
        position_m: [f64; 3],
        /// Vertical velocity, m/s (up positive).
        velocity_z_mps: f64,
    },
    /// At rest on the floor.
    OnFloor {
        /// Position (ENU), m.
        position_m: [f64; 3],
    },
}

/// The whole plant.
pub struct Plant {
    /// The quadrotor.
    pub body: Quadrotor,
    /// The arm model.
    pub model: UamModel,
    /// The platform.
    pub platform: Platform,
    /// The gripper.
    pub gripper: Gripper,
    /// The object.
    pub object: Object,
    /// Sim time the object left the opened gripper away from a support, s.
    pub dropped_at_s: Option<f64>,
    /// Sim time, s.
    pub t_s: f64,
    close_s: f64,
    tolerance_m: f64,
    object_yaw: f64,
    /// The jaws are a gripper servo's (the emulated one on the arm's bus):
    /// [`Plant::jaws_from_servo`] moves them, not the command's timing.
    servo_jaws: bool,
}

/// What the emulated gripper servo reports in one step, for
/// [`Plant::jaws_from_servo`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct JawReport {
    /// Stopped at the object with its current at the limit (the servo's hold).
    pub held: bool,
    /// At its closed angle: nothing between the jaws.
    pub shut: bool,
    /// Open wider than the object.
    pub open: bool,
}

impl Plant {
    /// The plant at the scenario's initial state.
    pub fn new(airframe: &Airframe, scenario: &Scenario) -> Self {
        let p = &scenario.sim.plant;
        Plant {
            body: Quadrotor::new(
                scenario.sim.initial.body_position_w_m,
                scenario.sim.initial.body_yaw_rad,
                p.velocity_tau_s,
                p.yaw_tau_s,
            ),
            model: UamModel::from_airframe(airframe),
            platform: Platform::new(scenario),
            gripper: Gripper::default(),
            object: Object::OnPlatform { offset_m: [0.0; 3] },
            dropped_at_s: None,
            t_s: 0.0,
            close_s: scenario.mission.phases.gripper_close_s,
            tolerance_m: scenario.mission.phases.grasp_tolerance_m,
            object_yaw: scenario.sim.target.yaw_rad,
            servo_jaws: false,
        }
    }

    /// From now on the jaws follow a gripper servo ([`Plant::jaws_from_servo`]);
    /// the `close` of [`Plant::step`] is then only the command, not the jaws.
    pub fn use_gripper_servo(&mut self) {
        self.servo_jaws = true;
    }

    /// True while the object is not held and lies between the jaws: the
    /// EE within `tolerances` grasp tolerances of it (1 to enter the jaws;
    /// more to stay between jaws that are closing while the EE tracks a
    /// moving target). The simulator tells the emulated gripper servo so,
    /// and the jaws stop at the object.
    pub fn object_between_jaws(&self, q: &[f64], tolerances: f64) -> bool {
        !self.holding()
            && dist(&self.ee_position(q), &self.object_position(q)) <= tolerances * self.tolerance_m
    }

    /// The jaws as the gripper servo reports them at joint angles `q`: the
    /// object is held from the servo's hold on (the grasp, recorded in
    /// [`Gripper::closed`]); jaws shut on nothing are a miss; jaws opened
    /// wider than the object let go of it (set down on a support, or
    /// dropped).
    pub fn jaws_from_servo(&mut self, q: &[f64], r: JawReport) {
        let t = self.t_s;
        if r.held && !self.holding() {
            let e = self.ee_position(q);
            let o = self.object_position(q);
            self.gripper.jaws_closed = true;
            self.gripper.closed = Some((t, dist(&e, &o), true));
            self.object = Object::Held {
                offset_m: [o[0] - e[0], o[1] - e[1], o[2] - e[2]],
            };
        } else if r.shut && !self.gripper.jaws_closed {
            let d = dist(&self.ee_position(q), &self.object_position(q));
            self.gripper.jaws_closed = true;
            self.gripper.closed = Some((t, d, false));
        } else if r.open && self.gripper.jaws_closed {
            self.gripper.jaws_closed = false;
            if self.holding() {
                self.release(q);
            }
        }
    }

    /// The jaws let go of the held object at `q`.
    fn release(&mut self, q: &[f64]) {
        let t = self.t_s;
        let p = self.object_position(q);
        let (support, on_platform) = self.support_under(&p, t);
        if p[2] - support <= SUPPORT_GAP_M {
            self.set_down(p, on_platform);
        } else {
            self.object = Object::Falling {
                position_m: p,
                velocity_z_mps: 0.0,
            };
            self.dropped_at_s = Some(t);
        }
    }

    /// True EE position (ENU) for joint angles `q`, m.
    pub fn ee_position(&self, q: &[f64]) -> [f64; 3] {
        match ee_pose_world(&self.model, &self.body.pose(), q) {
            Ok(p) => [p[0], p[1], p[2]],
            Err(_) => [f64::NAN; 3],
        }
    }

    /// The object's true position (ENU), wherever it is, m.
    pub fn object_position(&self, q: &[f64]) -> [f64; 3] {
        match self.object {
            Object::Held { offset_m } => add(&self.ee_position(q), &offset_m),
            Object::OnPlatform { offset_m } => add(&self.platform.position(self.t_s), &offset_m),
            Object::Falling { position_m, .. } | Object::OnFloor { position_m } => position_m,
        }
    }

    /// The object's velocity (ENU): the platform's, the body's while held, m/s.
    pub fn object_velocity(&self) -> [f64; 3] {
        match self.object {
            Object::Held { .. } => self.body.velocity_w_mps,
            Object::OnPlatform { .. } => self.platform.velocity(self.t_s),
            Object::Falling { velocity_z_mps, .. } => [0.0, 0.0, velocity_z_mps],
            Object::OnFloor { .. } => [0.0; 3],
        }
    }

    /// True while the object is in the jaws.
    pub fn holding(&self) -> bool {
        matches!(self.object, Object::Held { .. })
    }

    /// The object's yaw, rad.
    pub fn object_yaw(&self) -> f64 {
        self.object_yaw
    }

    /// True horizontal offset of the arm's CoG from the body's vertical, m.
    pub fn cog_shift(&self, q: &[f64]) -> f64 {
        cog_task(&self.model, &self.body.pose(), q).map_or(f64::NAN, |c| c.horizontal_offset_m())
    }

    /// The support under a point at sim time `t`: the platform's top (and
    /// true) when `p` is above the platform, else the floor (z = 0).
    pub fn support_under(&self, p: &[f64; 3], t: f64) -> (f64, bool) {
        let c = self.platform.position(t);
        let over = (p[0] - c[0]).abs() <= PLATFORM_HALF_SIZE_M
            && (p[1] - c[1]).abs() <= PLATFORM_HALF_SIZE_M
            && p[2] >= c[2] - SUPPORT_GAP_M;
        if over { (c[2], true) } else { (0.0, false) }
    }

    /// The object comes to rest at `p` on the platform or the floor.
    fn set_down(&mut self, p: [f64; 3], on_platform: bool) {
        self.object = if on_platform {
            let c = self.platform.position(self.t_s);
            Object::OnPlatform {
                offset_m: [p[0] - c[0], p[1] - c[1], 0.0],
            }
        } else {
            Object::OnFloor {
                position_m: [p[0], p[1], 0.0],
            }
        };
    }

    /// Advances by `dt`: the body toward `cmd`; the gripper with `close`
    /// (as the arm driver applied it) at joint angles `q`; the object.
    pub fn step(&mut self, dt: f64, cmd: &VelocityCommand, q: &[f64], close: bool) {
        self.body.step(dt, cmd);
        self.t_s += dt;
        let t = self.t_s;
        let g = &mut self.gripper;
        if self.servo_jaws {
            // The gripper servo moves the jaws (jaws_from_servo).
        } else if close {
            g.opening_since_s = None;
            if !g.jaws_closed && g.closing_since_s.is_none() {
                g.closing_since_s = Some(t);
            }
        } else {
            g.closing_since_s = None;
            if g.jaws_closed && g.opening_since_s.is_none() {
                g.opening_since_s = Some(t);
            }
        }
        if let Some(since) = self.gripper.closing_since_s
            && t - since >= self.close_s
        {
            self.gripper.closing_since_s = None;
            self.gripper.jaws_closed = true;
            let e = self.ee_position(q);
            let o = self.object_position(q);
            let d = dist(&e, &o);
            let ok = d <= self.tolerance_m;
            self.gripper.closed = Some((t, d, ok));
            if ok {
                self.object = Object::Held {
                    offset_m: [o[0] - e[0], o[1] - e[1], o[2] - e[2]],
                };
            }
        }
        if let Some(since) = self.gripper.opening_since_s
            && t - since >= self.close_s
        {
            self.gripper.opening_since_s = None;
            self.gripper.jaws_closed = false;
            if self.holding() {
                self.release(q);
            }
        }
        if let Object::Falling {
            mut position_m,
            velocity_z_mps,
        } = self.object
        {
            // The support under where it was at the start of the step.
            let (support, on_platform) = self.support_under(&position_m, t);
            position_m[2] += velocity_z_mps * dt - 0.5 * G * dt * dt;
            let v = velocity_z_mps - G * dt;
            if position_m[2] <= support {
                position_m[2] = support;
                self.set_down(position_m, on_platform);
            } else {
                self.object = Object::Falling {
                    position_m,
                    velocity_z_mps: v,
                };
            }
        }
    }
}

fn add(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Euclidean distance.
pub fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A mocap sample before noise: the time it was taken and the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapSample {
    /// Capture time, sim ns.
    pub stamp_ns: u64,
    /// Position (ENU), m.
    pub position_w_m: [f64; 3],
    /// ZYX Euler, rad.
    pub rpy_rad: [f64; 3],
    /// False when the tracker did not see the rigid body (a dropout): the
    /// frame is still sent, flagged untracked and with no pose (zeros), as a
    /// mocap system reports a rigid body it lost.
    pub tracked: bool,
}

impl MocapSample {
    /// The frame of a rigid body the tracker lost at `stamp_ns`.
    pub fn untracked(stamp_ns: u64) -> Self {
        Self {
            stamp_ns,
            position_w_m: [0.0; 3],
            rpy_rad: [0.0; 3],
            tracked: false,
        }
    }
}

/// Emulated motion capture: Gaussian noise, a fixed latency and random dropouts.
pub struct Mocap {
    rng: StdRng,
    noise_m: f64,
    noise_rad: f64,
    latency_ns: u64,
    dropout: f64,
    queue: VecDeque<(MocapSample, MocapSample)>,
}

impl Mocap {
    /// Mocap as the scenario says.
    pub fn new(s: &Scenario) -> Self {
        Mocap {
            rng: StdRng::seed_from_u64(s.sim.mocap.seed),
            noise_m: s.sim.mocap.noise_m,
            noise_rad: s.sim.mocap.noise_rad,
            latency_ns: (s.sim.mocap.latency_ms * 1e6) as u64,
            dropout: s.sim.mocap.dropout_probability,
            queue: VecDeque::new(),
        }
    }

    fn gauss(&mut self) -> f64 {
        // Box–Muller.
        let u1: f64 = self.rng.random::<f64>().max(1e-300);
        let u2: f64 = self.rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn noisy(&mut self, s: MocapSample) -> MocapSample {
        let mut o = s;
        if !s.tracked {
            return o;
        }
        for i in 0..3 {
            o.position_w_m[i] += self.noise_m * self.gauss();
            o.rpy_rad[i] += self.noise_rad * self.gauss();
        }
        o
    }

    /// Captures the body and target; returns the frames due for publication
    /// at `now_ns` (after the latency), dropped frames left out.
    pub fn capture(
        &mut self,
        body: MocapSample,
        target: MocapSample,
        now_ns: u64,
    ) -> Vec<(MocapSample, MocapSample)> {
        if self.dropout <= 0.0 || self.rng.random::<f64>() >= self.dropout {
            let (b, t) = (self.noisy(body), self.noisy(target));
            self.queue.push_back((b, t));
        }
        let mut due = Vec::new();
        while let Some((b, _)) = self.queue.front() {
            if b.stamp_ns + self.latency_ns > now_ns {
                break;
            }
            if let Some(f) = self.queue.pop_front() {
                due.push(f);
            }
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gcs_spec_is_udp_host_port() {
        assert_eq!(
            gcs_link_url("udp:127.0.0.1:14550").unwrap(),
            "udpout:127.0.0.1:14550"
        );
        assert_eq!(
            gcs_link_url("udp:qgc.local:14550").unwrap(),
            "udpout:qgc.local:14550"
        );
        for bad in [
            "127.0.0.1:14550",
            "udp:127.0.0.1",
            "udp::14550",
            "udp:h:0",
            "tcp:h:1",
        ] {
            assert!(gcs_link_url(bad).is_err(), "{bad}");
        }
    }

    fn paper() -> (Airframe, Scenario) {
        let a = Airframe::paper();
        let s = Scenario::paper(Some(&a)).unwrap();
        (a, s)
    }

    #[test]
    fn endpoints_go_through_status_and_anything_else_is_refused() {
        let e = Endpoints {
            servo_device: "/dev/pts/3".into(),
            mavlink_url: "udpout:127.0.0.1:40000".into(),
            mocap: None,
        };
        // Without a mocap server the JSON is what older readers expect.
        assert_eq!(
            e.to_status(),
            r#"{"servo_device":"/dev/pts/3","mavlink_url":"udpout:127.0.0.1:40000"}"#
        );
        let served = Endpoints {
            mocap: Some(MocapEndpoint {
                kind: MocapServe::Natnet,
                port: 40001,
                body: MOCAP_BODY_NAME.into(),
                target: MOCAP_TARGET_NAME.into(),
                up_axis: "y".into(),
            }),
            ..e.clone()
        };
        let st = served.to_status();
        assert!(
            st.contains(r#""kind":"natnet""#) && st.contains(r#""port":40001"#),
            "{st}"
        );
        assert_eq!(Endpoints::from_status(&st).unwrap(), served);
        let st = e.to_status();
        assert!(!st.contains('\n'));
        assert_eq!(Endpoints::from_status(&format!(" {st}\n")).unwrap(), e);
        for bad in [
            "servo-device=/dev/pts/3 mavlink-url=udpout:127.0.0.1:1",
            "{\"servo_device\":\"/dev/pts/3\"}",
            "",
        ] {
            let err = Endpoints::from_status(bad).unwrap_err().to_string();
            assert!(err.contains(bad), "names the status: {err}");
        }
    }

    #[test]
    fn served_bodies_are_enu_for_vrpn_and_y_up_for_natnet() {
        use uam_kinematics::frames::{MocapWorld, UpAxis};
        let s = MocapSample {
            stamp_ns: 1,
            position_w_m: [1.0, 2.0, 3.0],
            rpy_rad: [0.05, -0.1, 1.2],
            tracked: true,
        };
        let v = served_body("uam", &s, MocapServe::Vrpn);
        assert_eq!(v.position_m, [1.0, 2.0, 3.0]);
        let n = served_body("uam", &s, MocapServe::Natnet);
        assert_eq!(n.position_m, [1.0, 3.0, -2.0]);
        assert!(n.tracked && n.name == "uam");
        // Read back as uam-mocap reads each world.
        for (b, up) in [(&v, UpAxis::Z), (&n, UpAxis::Y)] {
            let w = MocapWorld {
                up,
                ..Default::default()
            };
            let p = w.position_to_enu(b.position_m);
            let rpy = w.rpy_of_quat_xyzw(b.quat_xyzw);
            for (a, e) in p
                .iter()
                .chain(&rpy)
                .zip(s.position_w_m.iter().chain(&s.rpy_rad))
            {
                assert!((a - e).abs() < 1e-9, "{up:?}: {p:?} {rpy:?}");
            }
        }
        let lost = served_body("target", &MocapSample::untracked(5), MocapServe::Natnet);
        assert!(!lost.tracked);
        assert_eq!(lost.quat_xyzw, [0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn velocity_loop_is_first_order_and_tilts_with_acceleration() {
        let mut q = Quadrotor::new([0.0; 3], 0.0, 0.15, 0.1);
        let cmd = VelocityCommand {
            velocity_w_mps: [0.5, 0.0, 0.0],
            yaw_rate_radps: 0.0,
        };
        q.step(0.001, &cmd);
        let rpy = q.rpy_rad();
        assert!(
            rpy[1] > 0.0,
            "forward acceleration pitches the nose down: {rpy:?}"
        );
        for _ in 0..149 {
            q.step(0.001, &cmd);
        }
        // After one time constant: 63 % of the step.
        assert!((q.velocity_w_mps[0] - 0.5 * (1.0 - (-1.0f64).exp())).abs() < 1e-6);
        let mut q = Quadrotor::new([0.0; 3], 0.0, 0.15, 0.1);
        q.step(
            0.001,
            &VelocityCommand {
                velocity_w_mps: [0.0, 0.5, 0.0],
                yaw_rate_radps: 0.0,
            },
        );
        assert!(q.rpy_rad()[0] < 0.0, "leftward acceleration rolls right");
        // Yaw 90°: world +y is forward.
        let mut q = Quadrotor::new([0.0; 3], std::f64::consts::FRAC_PI_2, 0.15, 0.1);
        q.step(
            0.001,
            &VelocityCommand {
                velocity_w_mps: [0.0, 0.5, 0.0],
                yaw_rate_radps: 0.0,
            },
        );
        let rpy = q.rpy_rad();
        assert!(rpy[1] > 0.0 && rpy[0].abs() < 1e-9, "{rpy:?}");
    }

    #[test]
    fn platform_waits_ramps_and_moves() {
        let (_, s) = paper();
        let p = Platform::new(&s);
        assert_eq!(p.position(5.0), s.sim.target.position_w_m);
        assert_eq!(p.velocity(9.99), [0.0; 3]);
        let v = s.sim.target.velocity_w_mps[0];
        assert!(
            (p.velocity(s.sim.target.start_s + s.sim.target.ramp_s / 2.0)[0] - v / 2.0).abs()
                < 1e-12
        );
        let t = s.sim.target.start_s + 5.0;
        let expect = s.sim.target.position_w_m[0] + v * (5.0 - s.sim.target.ramp_s / 2.0);
        assert!((p.position(t)[0] - expect).abs() < 1e-12);
        // Position is the integral of velocity.
        let (mut x, dt) = (p.position(9.0)[0], 1e-4);
        let mut t = 9.0;
        while t < 13.0 {
            x += p.velocity(t + dt / 2.0)[0] * dt;
            t += dt;
        }
        assert!((x - p.position(t)[0]).abs() < 1e-6);
    }

    #[test]
    fn grasp_succeeds_only_within_tolerance_and_object_follows() {
        let (a, mut s) = paper();
        let q = [0.0, 0.3, 0.2, 0.1];
        s.sim.target.velocity_w_mps = [0.0; 3];
        let mut plant = Plant::new(&a, &s);
        // Put the object at the EE: a grasp.
        plant.platform.start = plant.ee_position(&q);
        let cmd = VelocityCommand::default();
        for _ in 0..300 {
            plant.step(0.001, &cmd, &q, true);
        }
        let (_, d, ok) = plant.gripper.closed.expect("closed after gripper_close_s");
        assert!(ok && d < 1e-9, "{d}");
        assert!(plant.holding());
        let up = VelocityCommand {
            velocity_w_mps: [0.0, 0.0, 0.2],
            yaw_rate_radps: 0.0,
        };
        for _ in 0..1000 {
            plant.step(0.001, &up, &q, true);
        }
        let (o, e) = (plant.object_position(&q), plant.ee_position(&q));
        assert!(dist(&o, &e) < 1e-9, "the object moves with the EE");
        // 5 cm away: the jaws close on nothing.
        let mut plant = Plant::new(&a, &s);
        let e = plant.ee_position(&q);
        plant.platform.start = [e[0] + 0.05, e[1], e[2]];
        for _ in 0..300 {
            plant.step(0.001, &cmd, &q, true);
        }
        let (_, d, ok) = plant.gripper.closed.unwrap();
        assert!(!ok && (d - 0.05).abs() < 1e-6);
        assert!(!plant.holding());
    }

    #[test]
    fn with_a_gripper_servo_only_the_servos_hold_grasps_and_opening_lets_go() {
        let (a, mut s) = paper();
        let q = [0.0, 0.3, 0.2, 0.1];
        s.sim.target.velocity_w_mps = [0.0; 3];
        let mut plant = Plant::new(&a, &s);
        plant.use_gripper_servo();
        plant.platform.start = plant.ee_position(&q);
        assert!(plant.object_between_jaws(&q, 1.0));
        // The command alone closes nothing: the servo does.
        let cmd = VelocityCommand::default();
        for _ in 0..300 {
            plant.step(0.001, &cmd, &q, true);
        }
        assert!(plant.gripper.closed.is_none() && !plant.holding());
        let moving = JawReport::default();
        plant.jaws_from_servo(&q, moving);
        assert!(!plant.holding());
        // The servo reports its hold: the object is in the jaws.
        plant.jaws_from_servo(
            &q,
            JawReport {
                held: true,
                ..moving
            },
        );
        let (_, d, ok) = plant.gripper.closed.expect("grasped");
        assert!(ok && d < 1e-9 && plant.holding());
        assert!(!plant.object_between_jaws(&q, 1.0), "held, not between");
        // Opened wider than the object on the platform: set down, not dropped.
        plant.jaws_from_servo(
            &q,
            JawReport {
                open: true,
                ..moving
            },
        );
        assert!(!plant.holding() && plant.dropped_at_s.is_none());
        // Jaws shut on nothing: a miss.
        let mut plant = Plant::new(&a, &s);
        plant.use_gripper_servo();
        let e = plant.ee_position(&q);
        plant.platform.start = [e[0] + 0.05, e[1], e[2]];
        assert!(!plant.object_between_jaws(&q, 1.0));
        plant.jaws_from_servo(
            &q,
            JawReport {
                shut: true,
                ..moving
            },
        );
        let (_, d, ok) = plant.gripper.closed.unwrap();
        assert!(!ok && (d - 0.05).abs() < 1e-6 && !plant.holding());
    }

    /// A plant holding the object at the EE, the platform at rest.
    fn holding(q: &[f64]) -> Plant {
        let (a, mut s) = paper();
        s.sim.target.velocity_w_mps = [0.0; 3];
        let mut plant = Plant::new(&a, &s);
        plant.platform.start = plant.ee_position(q);
        for _ in 0..300 {
            plant.step(0.001, &VelocityCommand::default(), q, true);
        }
        assert!(plant.holding());
        plant
    }

    #[test]
    fn opening_away_from_the_platform_drops_the_object_to_the_floor_in_free_fall() {
        let q = [0.0, 0.3, 0.2, 0.1];
        let mut plant = holding(&q);
        // Fly 1 m sideways, away from the platform.
        let side = VelocityCommand {
            velocity_w_mps: [0.0, 1.0, 0.0],
            yaw_rate_radps: 0.0,
        };
        for _ in 0..2000 {
            plant.step(0.001, &side, &q, true);
        }
        let stop = VelocityCommand::default();
        for _ in 0..2000 {
            plant.step(0.001, &stop, &q, true);
        }
        let h = plant.object_position(&q)[2];
        assert!(h > 0.5, "held up high: {h}");
        // Opening takes gripper_close_s: still held until then.
        let close_s = plant.close_s;
        let steps = (close_s / 0.001).round() as usize;
        for _ in 0..steps - 1 {
            plant.step(0.001, &stop, &q, false);
        }
        assert!(plant.holding(), "the jaws are still opening");
        plant.step(0.001, &stop, &q, false);
        plant.step(0.001, &stop, &q, false);
        assert!(!plant.holding() && plant.dropped_at_s.is_some());
        let p0 = plant.object_position(&q);
        // Free fall: h = g t² / 2.
        let t_fall = (2.0 * h / G).sqrt();
        let n = (0.9 * t_fall / 0.001) as usize;
        for _ in 0..n {
            plant.step(0.001, &stop, &q, false);
        }
        let p = plant.object_position(&q);
        let t = n as f64 * 0.001;
        assert!(
            (p0[2] - p[2] - 0.5 * G * t * t).abs() < 0.02,
            "fell {} m in {t} s",
            p0[2] - p[2]
        );
        assert!(matches!(plant.object, Object::Falling { .. }));
        for _ in 0..(t_fall / 0.001) as usize {
            plant.step(0.001, &stop, &q, false);
        }
        let p = plant.object_position(&q);
        assert!(
            matches!(plant.object, Object::OnFloor { .. }),
            "{:?}",
            plant.object
        );
        assert_eq!(p[2], 0.0);
        assert!((p[0] - p0[0]).abs() < 1e-12 && (p[1] - p0[1]).abs() < 1e-12);
    }

    #[test]
    fn opening_above_the_platform_drops_the_object_onto_it_and_it_rides_along() {
        let q = [0.0, 0.3, 0.2, 0.1];
        let mut plant = holding(&q);
        let top = plant.platform.position(plant.t_s)[2];
        let up = VelocityCommand {
            velocity_w_mps: [0.0, 0.0, 0.5],
            yaw_rate_radps: 0.0,
        };
        for _ in 0..1000 {
            plant.step(0.001, &up, &q, true);
        }
        let stop = VelocityCommand::default();
        for _ in 0..3000 {
            plant.step(0.001, &stop, &q, false);
        }
        assert!(plant.dropped_at_s.is_some(), "above its support: it fell");
        let p = plant.object_position(&q);
        assert!(
            matches!(plant.object, Object::OnPlatform { .. }),
            "{:?}",
            plant.object
        );
        assert!((p[2] - top).abs() < 1e-12, "{} vs the top {top}", p[2]);
        // It moves with the platform now.
        plant.platform.velocity = [0.3, 0.0, 0.0];
        plant.platform.start_s = plant.t_s;
        plant.platform.ramp_s = 0.0;
        for _ in 0..1000 {
            plant.step(0.001, &stop, &q, false);
        }
        assert!(plant.object_velocity()[0] > 0.29);
    }

    #[test]
    fn opening_where_the_object_rests_sets_it_down_without_a_drop() {
        let q = [0.0, 0.3, 0.2, 0.1];
        let mut plant = holding(&q);
        for _ in 0..300 {
            plant.step(0.001, &VelocityCommand::default(), &q, false);
        }
        assert!(!plant.holding());
        assert_eq!(plant.dropped_at_s, None);
        assert!(matches!(plant.object, Object::OnPlatform { .. }));
        // A close withdrawn halfway leaves the jaws open.
        plant.step(0.001, &VelocityCommand::default(), &q, true);
        plant.step(0.001, &VelocityCommand::default(), &q, false);
        assert!(plant.gripper.closing_since_s.is_none() && !plant.gripper.jaws_closed);
        // And it can be grasped again.
        for _ in 0..300 {
            plant.step(0.001, &VelocityCommand::default(), &q, true);
        }
        assert!(plant.holding());
    }

    #[test]
    fn mocap_latency_delays_and_dropouts_drop() {
        let (_, mut s) = paper();
        s.sim.mocap.latency_ms = 20.0;
        s.sim.mocap.noise_m = 0.0;
        s.sim.mocap.noise_rad = 0.0;
        let mut m = Mocap::new(&s);
        let at = |ns| MocapSample {
            stamp_ns: ns,
            position_w_m: [ns as f64, 0.0, 0.0],
            rpy_rad: [0.0; 3],
            tracked: true,
        };
        assert!(m.capture(at(0), at(0), 0).is_empty());
        assert!(
            m.capture(at(10_000_000), at(10_000_000), 10_000_000)
                .is_empty()
        );
        let due = m.capture(at(20_000_000), at(20_000_000), 20_000_000);
        assert_eq!(due.len(), 1);
        assert_eq!(due[0].0.stamp_ns, 0);
        s.sim.mocap.latency_ms = 0.0;
        s.sim.mocap.dropout_probability = 0.5;
        let mut m = Mocap::new(&s);
        let kept: usize = (0..2000u64).map(|i| m.capture(at(i), at(i), i).len()).sum();
        assert!((800..1200).contains(&kept), "{kept}");
        // An untracked frame keeps its flag and gets no noise on its zero pose.
        s.sim.mocap.dropout_probability = 0.0;
        s.sim.mocap.noise_m = 0.01;
        let mut m = Mocap::new(&s);
        let due = m.capture(MocapSample::untracked(5), at(5), 5);
        assert!(!due[0].0.tracked && due[0].0.position_w_m == [0.0; 3]);
        assert!(due[0].1.tracked && due[0].1.position_w_m != at(5).position_w_m);
    }
}
