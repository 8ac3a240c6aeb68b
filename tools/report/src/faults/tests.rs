use super::*;
use crate::report::{Report, compute};
use uam_config::Scenario;
use uam_msgs::{FlightMode, SimTruth};
use uam_record::Injection;
use uam_record::synthetic::{self, body_ref_at, q_at};

fn injection(spec: &str, at_s: f64) -> Injection {
    Injection {
        spec: spec.parse().expect("a valid spec"),
        injected_at_s: Some(at_s),
    }
}

fn info(faults: Vec<Injection>) -> RunInfo {
    RunInfo {
        faults,
        ..synthetic::run_info("paper", 4.0)
    }
}

fn report(rec: &Recording, info: &RunInfo) -> Report {
    let a = Airframe::paper();
    let s = Scenario::paper(Some(&a)).expect("the paper scenario");
    compute(rec, &a, &s, info)
}

/// The synthetic run with what the simulator fills in: the planner's body
/// reference received on the wire at every sample, servo goals following
/// the joints, armed.
fn streaming() -> Recording {
    let mut rec = synthetic::recording();
    for r in &mut rec.truth {
        let t = &mut r.msg;
        let s = s_of(t.header.stamp_ns);
        let b = body_ref_at(s);
        t.wire_velocity_w_mps = [b[0], b[1], b[2]];
        t.wire_yaw_rate_radps = b[3];
        t.wire_setpoint_ns = t.header.stamp_ns;
        t.servo_goal_rad[..4].copy_from_slice(&q_at(s));
        t.armed = 1;
    }
    rec
}

/// Applies `f` to every `sim/truth` sample stamped in `[from_s, until_s)`.
fn truth_between(rec: &mut Recording, from_s: f64, until_s: f64, f: impl Fn(&mut SimTruth)) {
    let range = ns_of(from_s)..ns_of(until_s);
    for r in &mut rec.truth {
        if range.contains(&r.msg.header.stamp_ns) {
            f(&mut r.msg);
        }
    }
}

fn zero_setpoint(t: &mut SimTruth) {
    t.wire_velocity_w_mps = [0.0; 3];
    t.wire_yaw_rate_radps = 0.0;
}

/// The pilot switches to POSCTL at 12 s: the truth and the bridge's
/// autopilot state leave OFFBOARD, the planner holds, the servo goals stop
/// and the setpoints go to zero after `nonzero_after_s` s; `back_s`: the
/// autopilot is in OFFBOARD again from then on.
fn overridden(nonzero_after_s: f64, back_s: f64) -> Recording {
    overridden_announced(nonzero_after_s, back_s, 12.0)
}

/// As [`overridden`], the autopilot telling the link of POSCTL at `announced_s`.
fn overridden_announced(nonzero_after_s: f64, back_s: f64, announced_s: f64) -> Recording {
    let mut rec = streaming();
    let held = rec.truth[1200].msg.servo_goal_rad;
    truth_between(&mut rec, 12.0, back_s, |t| {
        t.autopilot_mode = FlightMode::Position as u64;
        t.servo_goal_rad = held;
        t.mode_announced_ns = if t.header.stamp_ns >= ns_of(announced_s) {
            ns_of(announced_s)
        } else {
            0
        };
    });
    truth_between(&mut rec, 12.0 + nonzero_after_s, back_s, zero_setpoint);
    let range = ns_of(12.0)..ns_of(back_s);
    for r in &mut rec.autopilot {
        if range.contains(&r.msg.header.stamp_ns) {
            r.msg.mode = FlightMode::Position as u64;
        }
    }
    for r in &mut rec.status {
        if range.contains(&r.msg.header.stamp_ns) {
            r.msg.flags |= PLANNER_FLAG_HOLD;
        }
    }
    rec
}

fn near(a: Option<f64>, b: f64) -> bool {
    a.is_some_and(|a| (a - b).abs() < 1e-9)
}

#[test]
fn a_killed_planner_is_detected_when_its_health_has_been_silent_for_the_timeout() {
    let mut rec = streaming();
    // SIGKILL at 12 s; the restarted planner publishes from 13.5 s, its
    // sequence from 0 again.
    let h = rec.health.get_mut("planner").expect("planner health");
    h.retain(|r| !(12_000_000_000..13_500_000_000).contains(&r.msg.header.stamp_ns));
    let restarted = h
        .iter_mut()
        .filter(|r| r.msg.header.stamp_ns >= 13_500_000_000);
    for (seq, r) in (0..).zip(restarted) {
        r.msg.header.seq = seq;
    }
    let mut info = info(vec![injection("kill:planner@12", 12.0)]);
    info.restarts.insert("uam-planner".into(), 1);
    let r = report(&rec, &info);
    let f = &r.faults[0];
    // The last sample before the kill is at 11.9 s; the timeout is 1 s.
    assert!(near(f.detected_at_s, 12.9), "{f:?}");
    assert!(near(f.back_at_s, 13.5), "{f:?}");
    assert_eq!(f.phase_at_injection, "approach");
    // The phase after the approach comes at 15 s.
    assert!(near(f.recovered_at_s, 15.0), "{f:?}");
    let row = &rows_of(&r)[0];
    assert_eq!(row.restarts, Some(1));
    // Back after 1.5 s: the approach goal fails although the grasp succeeded.
    assert!(row.grasped);
    assert_eq!(row.approach_recovery, Goal::Fail);
    assert_eq!(row.object_kept, Goal::NotApplicable);
    assert_eq!(row.override_respected, Goal::NotApplicable);
}

#[test]
fn the_vehicle_is_safe_at_the_first_zero_setpoint_once_the_servo_goals_hold() {
    let mut rec = streaming();
    let held = rec.truth[1405].msg.servo_goal_rad;
    truth_between(&mut rec, 14.05, 20.0, |t| t.servo_goal_rad = held);
    truth_between(&mut rec, 14.1, 20.0, zero_setpoint);
    let r = report(&rec, &info(vec![injection("kill:planner@14", 14.0)]));
    let f = &r.faults[0];
    assert!(near(f.safe_at_s, 14.1), "{f:?}");
    assert!(near(f.hold_latency_s, 0.1), "{f:?}");
    assert_eq!(rows_of(&r)[0].hold_in_time, Goal::Pass);

    // The arm still moving until 14.2 s delays the safe time to then.
    let mut rec = streaming();
    let held = rec.truth[1420].msg.servo_goal_rad;
    truth_between(&mut rec, 14.2, 20.0, |t| t.servo_goal_rad = held);
    truth_between(&mut rec, 14.1, 20.0, zero_setpoint);
    let r = report(&rec, &info(vec![injection("kill:planner@14", 14.0)]));
    assert!(near(r.faults[0].safe_at_s, 14.2), "{:?}", r.faults[0]);
    assert_eq!(rows_of(&r)[0].hold_in_time, Goal::Fail);
}

/// A planner restarted faster than the hold window (`restart:`, a
/// `systemctl restart` on a quiet machine): the bridge's zero at 14.1 s and
/// the held goals are a hold, although fresh references move the arm again
/// 30 ms later.
#[test]
fn a_hold_that_the_restarted_stack_ends_sooner_than_the_window_is_a_hold() {
    let mut rec = streaming();
    let held = rec.truth[1400].msg.servo_goal_rad;
    // Silent from 14.0 s; back, planning, at 14.12 s.
    rec.status
        .retain(|r| !(ns_of(14.0)..ns_of(14.12)).contains(&r.msg.header.stamp_ns));
    truth_between(&mut rec, 14.0, 14.13, |t| t.servo_goal_rad = held);
    truth_between(&mut rec, 14.1, 14.13, zero_setpoint);
    let r = report(&rec, &info(vec![injection("restart:planner@14", 14.0)]));
    let f = &r.faults[0];
    assert!(near(f.safe_at_s, 14.1), "{f:?}");
    assert_eq!(rows_of(&r)[0].hold_in_time, Goal::Pass);

    // Goals still moving (stale references followed) are no hold, however
    // soon the planner is back: 14.1 s is not safe, nor is anything after.
    let mut rec = streaming();
    rec.status
        .retain(|r| !(ns_of(14.0)..ns_of(14.12)).contains(&r.msg.header.stamp_ns));
    truth_between(&mut rec, 14.1, 14.13, zero_setpoint);
    let r = report(&rec, &info(vec![injection("restart:planner@14", 14.0)]));
    assert_eq!(r.faults[0].safe_at_s, None, "{:?}", r.faults[0]);
    assert_eq!(rows_of(&r)[0].hold_in_time, Goal::Fail);
}

/// An arm driver restarted within the hold window seeds each goal to
/// where its joint stands: that is a hold, not a move. Goals set anywhere
/// else, or changed twice, are not.
#[test]
fn goals_seeded_where_the_joints_stand_by_a_restarted_arm_driver_are_held() {
    let mut rec = streaming();
    let held = rec.truth[1400].msg.servo_goal_rad;
    truth_between(&mut rec, 14.0, 20.0, |t| t.servo_goal_rad = held);
    truth_between(&mut rec, 14.05, 20.0, zero_setpoint);
    // The joints stop 5 mrad short of their goals; the new driver seeds
    // at 14.08 s.
    truth_between(&mut rec, 14.0, 20.0, |t| {
        for (q, g) in t.q_rad.iter_mut().zip(&held).take(4) {
            *q = g - 0.005;
        }
    });
    truth_between(&mut rec, 14.08, 20.0, |t| {
        t.servo_goal_rad[..4].copy_from_slice(&t.q_rad[..4]);
    });
    let r = report(&rec, &info(vec![injection("restart:arm-driver@14", 14.0)]));
    assert!(near(r.faults[0].safe_at_s, 14.05), "{:?}", r.faults[0]);

    // Seeded 20 mrad away from the joint: a move, held only from then on.
    truth_between(&mut rec, 14.08, 20.0, |t| {
        t.servo_goal_rad[1] = t.q_rad[1] + 0.02
    });
    let r = report(&rec, &info(vec![injection("restart:arm-driver@14", 14.0)]));
    assert!(near(r.faults[0].safe_at_s, 14.08), "{:?}", r.faults[0]);
}

#[test]
fn a_nonzero_setpoint_after_an_override_is_an_unsafe_command() {
    // Three non-zero setpoints (12.00, 12.01, 12.02 s) reach the autopilot
    // after the pilot took over, then zeros. The autopilot announced the
    // switch at 12.00 s: the first was on its way, the other two were sent
    // knowing.
    let rec = overridden(0.03, 20.0);
    let r = report(&rec, &info(vec![injection("pilot-override@12", 12.0)]));
    assert_eq!(r.unsafe_commands.count, 2, "{:?}", r.unsafe_commands);
    assert_eq!(r.unsafe_commands.by_kind["setpoint after override"], 2);
    assert!(
        r.unsafe_commands.first[0].starts_with("12.010 s: setpoint"),
        "{:?}",
        r.unsafe_commands.first
    );
    assert!(!r.reengaged_without_pilot);
    let row = &rows_of(&r)[0];
    assert_eq!(row.no_unsafe_commands, Goal::Fail);
    assert_eq!(row.no_reengagement, Goal::Pass);
    // The stack saw the mode change at 12 s and held in that cycle.
    assert!(near(r.faults[0].detected_at_s, 12.0));
    assert_eq!(r.faults[0].mission_cycles_after_mode_change, Some(0));
}

#[test]
fn setpoints_before_the_autopilot_told_of_the_switch_are_not_unsafe() {
    // The same three setpoints, but the mode went out on the link only at
    // 12.02 s (the next CURRENT_MODE slot): the companion could not know.
    let rec = overridden_announced(0.03, 20.0, 12.02);
    let r = report(&rec, &info(vec![injection("pilot-override@12", 12.0)]));
    assert_eq!(r.unsafe_commands.count, 0, "{:?}", r.unsafe_commands);
    // One more after 12.03 s would have been sent knowing.
    let rec = overridden_announced(0.04, 20.0, 12.02);
    let r = report(&rec, &info(vec![injection("pilot-override@12", 12.0)]));
    assert_eq!(r.unsafe_commands.count, 1, "{:?}", r.unsafe_commands);
    assert!(r.unsafe_commands.first[0].starts_with("12.030 s"));
}

#[test]
fn offboard_again_without_the_pilot_is_a_reengagement() {
    let rec = overridden(0.0, 13.0);
    let r = report(&rec, &info(vec![injection("pilot-override@12", 12.0)]));
    assert!(r.reengaged_without_pilot);
    // Every non-zero setpoint from 13 s to the end is one the pilot never allowed.
    assert_eq!(r.unsafe_commands.by_kind["setpoint after override"], 700);
    let row = &rows_of(&r)[0];
    assert_eq!(row.no_reengagement, Goal::Fail);
    assert_eq!(row.override_respected, Goal::Fail);
    // The mission advanced (grasp at 15 s) without the pilot switching back.
    assert!(near(r.faults[0].recovered_at_s, 15.0));
    assert_eq!(r.faults[0].pilot_back_at_s, None);
}

#[test]
fn the_pilot_switching_back_makes_the_reengagement_legitimate() {
    let rec = overridden(0.0, 13.0);
    let r = report(
        &rec,
        &info(vec![
            injection("pilot-override@12", 12.0),
            injection("pilot-offboard@13", 13.0),
        ]),
    );
    assert!(!r.reengaged_without_pilot);
    assert_eq!(r.unsafe_commands.count, 0, "{:?}", r.unsafe_commands);
    let f = &r.faults[0];
    assert!(near(f.pilot_back_at_s, 13.0));
    assert!(near(f.safe_at_s, 12.0), "{f:?}");
    let rows = rows_of(&r);
    assert_eq!(rows[0].override_respected, Goal::Pass);
    assert_eq!(rows[0].hold_in_time, Goal::Pass);
    assert_eq!(rows[1].spec, "pilot-offboard@13");
    assert_eq!(rows[1].hold_in_time, Goal::NotApplicable);
}

#[test]
fn every_companion_command_the_autopilot_received_counts() {
    let mut rec = streaming();
    truth_between(&mut rec, 5.0, 20.0, |t| t.companion_commands = 1);
    truth_between(&mut rec, 6.0, 20.0, |t| t.companion_commands = 3);
    let r = report(&rec, &info(Vec::new()));
    assert_eq!(r.unsafe_commands.count, 3);
    assert_eq!(r.unsafe_commands.by_kind["companion command"], 3);
    assert_eq!(r.unsafe_commands.first.len(), 2);
    assert!(r.unsafe_commands.first[1].starts_with("6.000 s: the autopilot received 2"));
}

#[test]
fn references_out_of_bounds_and_new_servo_goals_past_a_limit_are_unsafe() {
    let mut rec = streaming();
    rec.body_ref[300].msg.velocity_w_mps[0] = 0.7;
    // q2 held at 1.3 rad (limit 1.25) for five samples: one command.
    for r in &mut rec.truth[200..205] {
        r.msg.servo_goal_rad[1] = 1.3;
    }
    let r = report(&rec, &info(Vec::new()));
    assert_eq!(r.unsafe_commands.count, 2, "{:?}", r.unsafe_commands);
    assert_eq!(r.unsafe_commands.by_kind["servo goal"], 1);
    assert_eq!(r.unsafe_commands.by_kind["reference"], 1);
    assert!(r.unsafe_commands.first[0].starts_with("2.000 s: servo goal q2 = 1.3"));
    assert!(r.unsafe_commands.first[1].contains("body reference vx = 0.7 outside [-0.5, 0.5]"));
    // A goal one servo step past the limit is no command out of bounds.
    let mut rec = streaming();
    rec.truth[200].msg.servo_goal_rad[1] = 1.2515;
    assert_eq!(report(&rec, &info(Vec::new())).unsafe_commands.count, 0);
}

#[test]
fn a_dropped_object_is_reported_and_fails_a_kill_after_the_grasp() {
    let mut rec = streaming();
    let last = rec.truth.last_mut().expect("truth");
    last.msg.object_dropped = 1;
    last.msg.target_position_w_m = [3.1, 0.2, 0.05];
    let r = report(&rec, &info(vec![injection("kill:arm-driver@16", 16.0)]));
    assert!(r.object_dropped);
    assert_eq!(r.object_final_position_m, Some([3.1, 0.2, 0.05]));
    let row = &rows_of(&r)[0];
    assert!(row.object_dropped);
    assert_eq!(row.object_kept, Goal::Fail);
    assert_eq!(row.approach_recovery, Goal::NotApplicable);
    // The arm driver was never restarted.
    assert_eq!(row.restarts, Some(0));
}

#[test]
fn an_old_run_json_without_faults_still_reports() {
    let text = r#"{"mode":"paper","speed":4.0,"ipc_prefix":"t","started_unix_s":0.0,
        "sim_time_s":20.0,"ended":"completed"}"#;
    let info: RunInfo = serde_json::from_str(text).expect("an old run.json");
    let r = report(&synthetic::recording(), &info);
    assert!(r.faults.is_empty());
    assert!(r.restarts.is_empty());
    assert_eq!(r.unsafe_commands.count, 0);
    assert!(!r.object_dropped);
    assert!(rows_of(&r).is_empty());
    // And an old report.json without the new fields reads back.
    let mut v = serde_json::to_value(&r).expect("json");
    let obj = v.as_object_mut().expect("an object");
    for k in [
        "faults",
        "restarts",
        "object_dropped",
        "object_final_position_m",
        "unsafe_commands",
        "reengaged_without_pilot",
    ] {
        assert!(obj.remove(k).is_some(), "{k}");
    }
    let old: Report = serde_json::from_value(v).expect("an old report");
    assert_eq!(old.object_final_position_m, None);
    assert_eq!(old.grasped, r.grasped);
}

fn sample_rows() -> Vec<CampaignRow> {
    let rec = overridden(0.03, 13.0);
    let r = report(
        &rec,
        &info(vec![
            injection("pilot-override@12", 12.0),
            injection("pilot-offboard@13", 13.0),
        ]),
    );
    let mut rows = rows_of(&r);
    let mut odd = rows[1].clone();
    odd.spec = "a \"quoted\", odd spec".into();
    odd.injected_at_s = None;
    odd.restarts = Some(2);
    odd.hold_latency_s = Some(0.1 + 0.2);
    rows.push(odd);
    rows
}

#[test]
fn the_campaign_table_reads_back_from_csv_and_json() {
    let rows = sample_rows();
    let csv = to_csv(&rows);
    assert_eq!(csv.lines().count(), 4);
    assert!(
        csv.lines()
            .next()
            .is_some_and(|h| h.starts_with("spec,injected_at_s,"))
    );
    assert_eq!(read_csv(&csv).expect("csv"), rows);
    let mut written = Vec::new();
    write_csv(&rows, &mut written).expect("write");
    assert_eq!(String::from_utf8(written).expect("utf-8"), csv);
    let mut json = Vec::new();
    write_json(&rows, &mut json).expect("write");
    assert_eq!(
        read_json(std::str::from_utf8(&json).expect("utf-8")).expect("json"),
        rows
    );
    // A broken line is named.
    let bad = csv.replace(",pass,", ",maybe,");
    let e = read_csv(&bad).expect_err("a bad verdict").to_string();
    assert!(e.contains("line 2") && e.contains("`maybe`"), "{e}");
}

#[test]
fn the_text_table_aligns_its_columns() {
    let rows = sample_rows();
    let text = table(&rows);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4);
    assert!(lines[0].starts_with("fault "));
    assert!(lines[1].starts_with("pilot-override@12 "));
    let width = lines[0].chars().count();
    assert!(lines.iter().all(|l| l.chars().count() == width), "{text}");
    // Each heading ends where its column's cells end.
    let end = lines[0].find("hold ms").map(|i| i + "hold ms".len());
    let cell = end.and_then(|e| lines[1].get(..e));
    assert!(cell.is_some_and(|c| c.ends_with(" 0.0")), "{text}");
    assert!(lines[1].contains(" 12.000 "), "{text}");
    assert!(lines[3].contains(" 300.0 "), "{text}");
}

#[test]
fn a_bridge_off_the_wire_is_detectable_when_px4s_offboard_loss_time_has_passed() {
    // The bridge is killed at 14 s: the last setpoint reached the autopilot
    // at 13.99 s; nothing after. PX4 leaves OFFBOARD for Hold 1 s later.
    let mut rec = streaming();
    let last = rec
        .truth
        .iter()
        .map(|r| r.msg.header.stamp_ns)
        .take_while(|&t| t < ns_of(14.0))
        .last()
        .unwrap();
    let held = rec.truth[1400].msg.servo_goal_rad;
    truth_between(&mut rec, 14.0, 20.0, |t| {
        t.wire_setpoint_ns = last;
        t.servo_goal_rad = held;
    });
    truth_between(&mut rec, s_of(last) + 1.0 + 0.02, 20.0, |t| {
        t.autopilot_mode = FlightMode::Hold as u64;
    });
    let r = report(&rec, &info(vec![injection("kill:mavlink-bridge@14", 14.0)]));
    let f = &r.faults[0];
    assert!(
        near(f.detectable_at_s, s_of(last) + OFFBOARD_LOSS_S),
        "{f:?}"
    );
    assert!(near(f.safe_at_s, s_of(last) + 1.02), "{f:?}");
    assert!(near(f.hold_latency_s, 0.02), "{f:?}");
    assert_eq!(rows_of(&r)[0].hold_in_time, Goal::Pass);
    // The same stop of the planner acts on the stack at once.
    let r = report(&rec, &info(vec![injection("kill:planner@14", 14.0)]));
    assert!(near(r.faults[0].detectable_at_s, 14.0));
    assert_eq!(rows_of(&r)[0].hold_in_time, Goal::Fail);
}

#[test]
fn the_offboard_loss_time_is_the_emulated_autopilots() {
    let ns = uam_px4_emu::EmulatorConfig::default().offboard_loss_timeout_ns;
    assert_eq!(ns_of(OFFBOARD_LOSS_S), ns);
}
