use super::*;
use uam_record::synthetic;

fn info() -> RunInfo {
    synthetic::run_info("paper", 4.0)
}

fn report_of(rec: &Recording) -> Report {
    let a = Airframe::paper();
    let s = Scenario::paper(Some(&a)).unwrap();
    compute(rec, &a, &s, &info())
}

#[test]
fn clean_run_numbers() {
    let r = report_of(&synthetic::recording());
    assert!(r.grasped);
    assert!((r.grasp_time_s.unwrap() - 15.2).abs() < 1e-9);
    assert_eq!(r.ee_error_at_grasp_m, Some(synthetic::GRASP_ERROR_M));
    assert_eq!(r.velocity_bound_violations, 0);
    assert_eq!(r.bound_violation_max, 0.0);
    // q2 reaches its limit 1.25 exactly: no excess.
    assert_eq!(r.joint_limit_max_excess_rad, 0.0);
    assert_eq!(r.joint_range_rad["q2"], [0.02, 1.25]);
    let cog = r.cog_shift_at_motion_start_m.unwrap();
    assert!((cog - synthetic::cog_at(10.0)).abs() < 1e-12);
    // From 10 s to the grasp at 15.2 s the synthetic shift rises with
    // |sin(π (t − 10) / 12)|: its largest value is at the grasp.
    let moving = r.cog_shift_while_moving_m;
    assert!(
        (moving.max - synthetic::cog_at(15.2)).abs() < 1e-6,
        "{moving:?}"
    );
    assert!(
        (moving.p50 - synthetic::cog_at(12.6)).abs() < 1e-3,
        "{moving:?}"
    );
    assert!(moving.count > 100 && moving.count < 1000, "{moving:?}");
    assert_eq!(r.messages_lost, 0);
    assert!(r.messages_lost_by_topic.is_empty());
    assert_eq!(r.chatter_flips, 0);
    assert_eq!((r.speed, r.mode.as_str()), (4.0, "paper"));
    // Solve times 50..149 µs, each 20 times.
    assert_eq!(r.hqp_solve_us.p50, 99.0);
    assert_eq!(r.hqp_solve_us.max, 149.0);
    assert_eq!(r.hqp_solve_us.count, 2000);
    assert_eq!(r.phase_times_s["steady"], 0.0);
    assert!((r.phase_times_s["approach"] - 10.0).abs() < 1e-9);
    assert!((r.phase_times_s["hold"] - 18.5).abs() < 1e-9);
    assert!((r.level1_residual_p99 - 6e-4).abs() < 1e-12);
}

#[test]
fn hop_latencies_by_transport_and_processing() {
    let r = report_of(&synthetic::recording());
    let l = &r.latency_us;
    let names: Vec<&str> = l.keys().map(String::as_str).collect();
    assert_eq!(
        names,
        [
            "arm-driver",
            "estimator",
            "estimator->planner",
            "mavlink-bridge",
            "planner",
            "planner->arm-driver",
            "planner->mavlink-bridge",
            "simulator",
            "simulator->estimator",
        ]
    );
    // The shared hops are counted once per trace, not once per sink.
    assert_eq!(l["simulator->estimator"].count, 2000);
    assert!((l["simulator->estimator"].p50 - 30.0).abs() < 0.1);
    assert!((l["estimator"].max - 120.0).abs() < 0.2);
    assert!((l["estimator->planner"].p50 - 30.0).abs() < 0.1);
    assert_eq!(l["planner->arm-driver"].count, 2000);
    assert!((l["planner->arm-driver"].p99 - 40.0).abs() < 0.1);
    assert!((l["arm-driver"].p50 - 60.0).abs() < 0.1);
    // Planner processing 270..279 µs.
    assert!((l["planner"].max - 279.0).abs() < 0.3);
    assert!(l["planner"].p50 >= 270.0 && l["planner"].p50 <= 279.3);
    // End to end: 600..609 µs at both sinks.
    assert_eq!(r.end_to_end_us.count, 4000);
    assert!((r.end_to_end_us.max - 609.0).abs() < 0.7);
    assert!(r.end_to_end_us.p50 >= 600.0 - 0.7);
    assert_eq!(r.end_to_end_by_sink_us.len(), 2);
    assert_eq!(r.end_to_end_by_sink_us["mavlink-bridge"].count, 2000);
}

#[test]
fn a_repeated_hop_trace_counts_once() {
    let mut rec = synthetic::recording();
    let again = rec.hops[10];
    rec.hops.push(again);
    let r = report_of(&rec);
    assert_eq!(r.latency_us["simulator->estimator"].count, 2000);
    assert_eq!(r.end_to_end_us.count, 4000);
}

#[test]
fn chatter_between_opposite_bounds_counts() {
    let mut rec = synthetic::recording();
    for (i, vx) in [(100, 0.5), (101, -0.5), (102, 0.5)] {
        rec.body_ref[i].msg.velocity_w_mps[0] = vx;
    }
    // q4 (bounds ±0.15) flips once.
    rec.joint_ref[300].msg.qdot_radps[3] = 0.15;
    rec.joint_ref[301].msg.qdot_radps[3] = -0.15 + 5e-7;
    let r = report_of(&rec);
    assert_eq!(r.chatter_flips, 3);
    // A saturated component that stays on its bound is not chatter.
    assert_eq!(report_of(&synthetic::recording()).chatter_flips, 0);
}

#[test]
fn a_sequence_gap_counts_and_a_restart_does_not() {
    let mut rec = synthetic::recording();
    rec.state.drain(500..503);
    let r = report_of(&rec);
    assert_eq!(r.messages_lost, 3);
    assert_eq!(r.messages_lost_by_topic["state"], 3);

    let mut rec = synthetic::recording();
    for (k, js) in rec.joint_state.iter_mut().enumerate().skip(1000) {
        js.msg.header.seq = (k - 1000) as u64;
    }
    assert_eq!(report_of(&rec).messages_lost, 0);

    // A gap in one sink's hop traces, not hidden by the other sink.
    let mut rec = synthetic::recording();
    let idx = rec
        .hops
        .iter()
        .position(|h| h.msg.sink == NodeId::MavlinkBridge as u64 && h.msg.header.seq == 7)
        .unwrap();
    rec.hops.remove(idx);
    let r = report_of(&rec);
    assert_eq!(r.messages_lost_by_topic["trace/hops"], 1);
}

#[test]
fn a_bound_violation_counts() {
    let mut rec = synthetic::recording();
    rec.body_ref[200].msg.velocity_w_mps[2] = 0.25;
    // Within the tolerance: not a violation.
    rec.joint_ref[50].msg.qdot_radps[2] = 0.3 + 5e-7;
    // Not finite: a violation.
    rec.joint_ref[60].msg.qdot_radps[3] = f64::NAN;
    // Beyond the message's joint count: ignored.
    rec.joint_ref[70].msg.qdot_radps[5] = 9.0;
    let r = report_of(&rec);
    assert_eq!(r.velocity_bound_violations, 2);
    assert_eq!(r.non_finite_references, 1);
    assert!((r.bound_violation_max - 0.05).abs() < 1e-12);

    let mut rec = synthetic::recording();
    rec.body_ref[200].msg.velocity_w_mps[2] = 0.25;
    rec.joint_ref[80].msg.qdot_radps[1] = -0.5;
    let r = report_of(&rec);
    assert_eq!(r.velocity_bound_violations, 2);
    assert!((r.bound_violation_max - 0.05).abs() < 1e-12);
}

#[test]
fn joint_limit_excess_is_the_largest_distance_beyond_a_limit() {
    let mut rec = synthetic::recording();
    rec.joint_state[300].msg.q_rad[1] = 1.30;
    rec.joint_state[400].msg.q_rad[3] = -0.6;
    // A joint the message does not carry is ignored.
    rec.joint_state[500].msg.count = 2;
    rec.joint_state[500].msg.q_rad[3] = -5.0;
    let r = report_of(&rec);
    assert!((r.joint_limit_max_excess_rad - 0.1).abs() < 1e-12);
    assert_eq!(r.joint_range_rad["q4"][0], -0.6);
}

#[test]
fn no_grasp_and_a_short_run() {
    let mut rec = synthetic::recording();
    rec.truth.truncate(900);
    let r = report_of(&rec);
    assert!(!r.grasped);
    assert_eq!(r.grasp_time_s, None);
    assert_eq!(r.ee_error_at_grasp_m, None);
    // The run ended at 9 s, before the target moved.
    assert_eq!(r.cog_shift_at_motion_start_m, None);
    let empty = report_of(&Recording::default());
    assert_eq!(empty.hqp_solve_us, Quantiles::default());
    assert!(empty.latency_us.is_empty());
}

#[test]
fn json_has_the_report_fields() {
    let v = serde_json::to_value(report_of(&synthetic::recording())).unwrap();
    for k in [
        "grasped",
        "grasp_time_s",
        "ee_error_at_grasp_m",
        "velocity_bound_violations",
        "joint_limit_max_excess_rad",
        "cog_shift_at_motion_start_m",
        "cog_shift_while_moving_m",
        "hqp_solve_us",
        "latency_us",
        "end_to_end_us",
        "messages_lost",
        "chatter_flips",
        "speed",
        "mode",
    ] {
        assert!(v.get(k).is_some(), "{k}");
    }
    for k in ["p50", "p99", "max"] {
        assert!(v["hqp_solve_us"][k].is_number());
    }
    for k in ["p50", "p99", "p999", "max", "count"] {
        assert!(v["end_to_end_us"][k].is_number());
        assert!(v["latency_us"]["planner"][k].is_number());
    }
    let back: Report = serde_json::from_value(v).unwrap();
    assert_eq!(back, report_of(&synthetic::recording()));
}
