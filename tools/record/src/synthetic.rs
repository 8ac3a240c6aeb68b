//! A synthetic recording of a 20 s grasp run for the tests of the recording,
//! report and plot code: every topic, contiguous sequence numbers, references
//! within the paper airframe's bounds, q2 reaching its upper limit exactly.
//!
//! Timeline (sim time): steady until 10 s, approach until 15 s, grasp at
//! 15.2 s, disengage from 15.5 s, hold from 18.5 s. Sim runs at 4× wall
//! speed; the recorder's monotonic clock starts at 5 s.

use super::recording::{Rec, Recording};
use uam_msgs::*;

/// Sim-time step of the synthetic recording, ns.
pub const STEP_NS: u64 = 10_000_000;
/// Number of steps (20 s).
pub const STEPS: u64 = 2000;
/// Sim time of the grasp, ns.
pub const GRASP_NS: u64 = 15_200_000_000;
/// EE error at the grasp, m.
pub const GRASP_ERROR_M: f64 = 0.011;

/// Monotonic receive time of a message stamped `stamp_ns` (sim time).
pub fn log_ns(stamp_ns: u64) -> u64 {
    5_000_000_000 + stamp_ns / 4 + 200_000
}

fn header(seq: u64, stamp_ns: u64) -> Header {
    Header {
        seq,
        stamp_ns,
        trace: Trace::default(),
    }
}

/// The phase at sim time `t` s.
pub fn phase_at(t: f64) -> Phase {
    match t {
        t if t < 10.0 => Phase::Steady,
        t if t < 15.0 => Phase::Approach,
        t if t < 15.5 => Phase::Grasp,
        t if t < 18.5 => Phase::Disengage,
        _ => Phase::Hold,
    }
}

/// The traced path of sample `k`: simulator, estimator, planner, `sink`.
/// The planner's processing time is `270 + k % 10` µs.
pub fn trace_of(k: u64, sink: NodeId) -> Trace {
    let origin = log_ns(k * STEP_NS) - 3_000_000;
    let mut t = Trace::start(k + 1, NodeId::Simulator, origin, origin + 50_000);
    let hop = |node: NodeId, recv: u64, send: u64| Hop {
        node_id: node as u64,
        recv_ns: origin + recv,
        send_ns: origin + send,
    };
    t.push(hop(NodeId::Estimator, 80_000, 200_000));
    let planner_send = 500_000 + (k % 10) * 1000;
    t.push(hop(NodeId::Planner, 230_000, planner_send));
    t.push(hop(sink, planner_send + 40_000, planner_send + 100_000));
    t
}

/// Joint angles at sim time `t` s.
pub fn q_at(t: f64) -> [f64; 4] {
    let q2 = if t < 10.0 {
        0.02
    } else {
        (0.02 + 0.3 * (t - 10.0)).min(1.25)
    };
    [0.0, q2, 0.3 * (0.5 * t).sin(), -0.2 * (0.3 * t).sin()]
}

/// Joint-rate references at sim time `t` s (the derivative of [`q_at`]).
pub fn qdot_at(t: f64) -> [f64; 4] {
    let q2 = if (10.0..14.1).contains(&t) { 0.3 } else { 0.0 };
    [0.0, q2, 0.15 * (0.5 * t).cos(), -0.06 * (0.3 * t).cos()]
}

/// Body-velocity reference (vx, vy, vz, yaw rate) at sim time `t` s: vx
/// saturated at its bound 0.5 m/s from 10 to 13 s.
pub fn body_ref_at(t: f64) -> [f64; 4] {
    let vx = match t {
        t if t < 10.0 => 0.0,
        t if t < 13.0 => 0.5,
        t if t < 15.5 => 0.2,
        _ => 0.1,
    };
    let vz = if (15.5..18.5).contains(&t) { 0.1 } else { 0.0 };
    [vx, 0.0, vz, 0.02 * (0.2 * t).sin()]
}

/// Target position at sim time `t` s.
pub fn target_at(t: f64) -> [f64; 3] {
    [2.6 + 0.1 * (t - 10.0).max(0.0), 0.0, 0.75]
}

/// CoG shift at sim time `t` s.
pub fn cog_at(t: f64) -> f64 {
    if t < 10.0 {
        0.03 * (-t / 1.5).exp()
    } else {
        0.03 * (-10.0f64 / 1.5).exp()
            + 0.04 * (std::f64::consts::PI * (t - 10.0) / 12.0).sin().abs()
    }
}

fn truth_at(k: u64) -> SimTruth {
    let stamp = k * STEP_NS;
    let t = stamp as f64 * 1e-9;
    let target = target_at(t);
    let d = 2.2 * (-(t - 10.0).max(0.0) / 1.6).exp();
    let ee = [target[0] - d, 0.0, target[2] + 0.1 * d];
    let q = q_at(t);
    let mut q_rad = [0.0; MAX_JOINTS];
    q_rad[..4].copy_from_slice(&q);
    let grasped = stamp >= GRASP_NS;
    SimTruth {
        header: header(k, stamp),
        body_position_w_m: [ee[0] - 0.35, 0.0, 1.0 + 0.1 * (t - 15.5).clamp(0.0, 3.0)],
        body_velocity_w_mps: [0.0; 3],
        body_rpy_rad: [0.0, 0.0, 0.1 * (0.2 * t).sin()],
        joint_count: 4,
        q_rad,
        ee_position_w_m: ee,
        target_position_w_m: target,
        cog_shift_m: cog_at(t),
        grasped: grasped as u64,
        gripper_closed: grasped as u64,
        ee_error_at_grasp_m: if grasped { GRASP_ERROR_M } else { 0.0 },
        grasp_time_ns: if grasped { GRASP_NS } else { 0 },
        autopilot_mode: FlightMode::Offboard as u64,
        ..Default::default()
    }
}

/// The run information of a completed fault-free run in `mode` at `speed`,
/// 20 s of sim time on IPC prefix `t`, for tests that need a `run.json`.
pub fn run_info(mode: &str, speed: f64) -> crate::RunInfo {
    crate::RunInfo {
        mode: mode.into(),
        speed,
        ipc_prefix: "t".into(),
        started_unix_s: 0.0,
        sim_time_s: 20.0,
        ended: crate::Ended::COMPLETED,
        faults: Vec::new(),
        restarts: Default::default(),
        restart_log: Vec::new(),
        cpu: None,
    }
}

/// The synthetic recording.
pub fn recording() -> Recording {
    let mut r = Recording::default();
    let mut hop_seq = [0u64; 2];
    for k in 0..STEPS {
        let stamp = k * STEP_NS;
        let t = stamp as f64 * 1e-9;
        let log = log_ns(stamp);
        let truth = truth_at(k);
        let q = q_at(t);
        let qd = qdot_at(t);
        let pose = |seq, p: [f64; 3]| MocapPose {
            header: header(seq, stamp),
            position_w_m: p,
            rpy_rad: [0.0; 3],
            tracked: 1,
        };
        let mocap_trace = Trace::start(k + 1, NodeId::Simulator, log - 3_000_000, log - 2_950_000);
        let mut body = pose(k, truth.body_position_w_m);
        body.header.trace = mocap_trace;
        r.mocap_body.push(Rec {
            log_ns: log,
            msg: body,
        });
        r.mocap_target.push(Rec {
            log_ns: log,
            msg: pose(k, truth.target_position_w_m),
        });
        let mut js = JointState {
            header: header(k, stamp),
            count: 4,
            servo_ok_mask: 0xf,
            ..Default::default()
        };
        js.q_rad[..4].copy_from_slice(&q);
        js.goal_rad[..4].copy_from_slice(&q);
        js.qdot_radps[..4].copy_from_slice(&qd);
        r.joint_state.push(Rec {
            log_ns: log,
            msg: js,
        });
        if k % 2 == 0 {
            r.autopilot.push(Rec {
                log_ns: log,
                msg: AutopilotState {
                    header: header(k / 2, stamp),
                    position_w_m: truth.body_position_w_m,
                    armed: 1,
                    mode: FlightMode::Offboard as u64,
                    heartbeat_ok: 1,
                    attitude_valid: 1,
                    position_valid: 1,
                    ..Default::default()
                },
            });
        }
        let mut st = UamState {
            header: header(k, stamp),
            valid: 1,
            body_position_w_m: truth.body_position_w_m,
            body_rpy_rad: truth.body_rpy_rad,
            joint_count: 4,
            ee_position_w_m: truth.ee_position_w_m,
            target_position_w_m: truth.target_position_w_m,
            ..Default::default()
        };
        st.header.trace = mocap_trace;
        st.q_rad[..4].copy_from_slice(&q);
        r.state.push(Rec {
            log_ns: log,
            msg: st,
        });
        let b = body_ref_at(t);
        r.body_ref.push(Rec {
            log_ns: log + 400_000,
            msg: BodyVelocityRef {
                header: Header {
                    trace: trace_of(k, NodeId::Planner),
                    ..header(k, stamp)
                },
                velocity_w_mps: [b[0], b[1], b[2]],
                yaw_rate_radps: b[3],
            },
        });
        let mut jr = JointVelocityRef {
            header: header(k, stamp),
            count: 4,
            ..Default::default()
        };
        jr.qdot_radps[..4].copy_from_slice(&qd);
        r.joint_ref.push(Rec {
            log_ns: log + 400_000,
            msg: jr,
        });
        if k % 50 == 0 {
            r.gripper.push(Rec {
                log_ns: log + 400_000,
                msg: GripperCmd {
                    header: header(k / 50, stamp),
                    close: (stamp >= GRASP_NS - 200_000_000) as u64,
                },
            });
        }
        let mut status = PlannerStatus {
            header: header(k, stamp),
            phase: phase_at(t) as u64,
            published: 1,
            level_count: 3,
            solve_time_us: 50.0 + (k % 100) as f64,
            ee_error_m: 0.5,
            cog_shift_m: truth.cog_shift_m,
            ..Default::default()
        };
        status.residual_norm[0] = 1e-4 * (k % 7) as f64;
        r.status.push(Rec {
            log_ns: log + 400_000,
            msg: status,
        });
        for (i, sink) in [NodeId::ArmDriver, NodeId::MavlinkBridge]
            .into_iter()
            .enumerate()
        {
            let trace = trace_of(k, sink);
            let wire = trace.last().map_or(0, |h| h.send_ns);
            r.hops.push(Rec {
                log_ns: wire + 20_000,
                msg: HopTrace {
                    header: Header {
                        seq: hop_seq[i],
                        stamp_ns: stamp,
                        trace,
                    },
                    sink: sink as u64,
                    wire_ns: wire,
                    ref_seq: k,
                },
            });
            hop_seq[i] += 1;
        }
        r.clock.push(Rec {
            log_ns: log,
            msg: SimClock {
                header: header(k, stamp),
                sim_ns: stamp,
                speed: 4.0,
                running: 1,
            },
        });
        r.truth.push(Rec {
            log_ns: log,
            msg: truth,
        });
        if k % 10 == 0 {
            for (name, node) in [
                ("estimator", NodeId::Estimator),
                ("planner", NodeId::Planner),
            ] {
                r.health.entry(name.to_string()).or_default().push(Rec {
                    log_ns: log,
                    msg: Health {
                        header: header(k / 10, stamp),
                        node_id: node as u64,
                        state: ServiceState::Ok as u64,
                        messages_in: k,
                        messages_out: k,
                        detail: Text::new("ok"),
                        ..Default::default()
                    },
                });
            }
        }
    }
    r
}
