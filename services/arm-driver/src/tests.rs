use super::*;

const MS: u64 = 1_000_000;

fn cfg() -> CoreConfig {
    CoreConfig::new(
        vec![0.0, -0.5, -1.0, -1.5],
        vec![0.0, 1.25, 1.0, 1.5],
        vec![0.0, -0.5, -0.5, -0.15],
        vec![0.0, 0.5, 0.5, 0.15],
    )
}

fn core() -> ArmDriverCore {
    ArmDriverCore::new(cfg(), &[0.0, 0.1, 0.2, 0.3]).unwrap()
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
}

#[test]
fn integrates_fresh_reference_at_the_bus_rate() {
    let mut c = core();
    c.on_reference(1000 * MS, &[0.0, 0.2, -0.1, 0.05]).unwrap();
    for k in 0..10 {
        assert_eq!(c.step(1000 * MS + k * 10 * MS, 0.01), RefStatus::Fresh);
    }
    assert!(close(
        c.goals(),
        &[0.0, 0.1 + 0.02, 0.2 - 0.01, 0.3 + 0.005]
    ));
}

#[test]
fn rates_are_clamped_to_their_bounds() {
    let mut c = core();
    c.on_reference(0, &[1.0, 3.0, -3.0, 0.2]).unwrap();
    assert_eq!(c.reference(), &[0.0, 0.5, -0.5, 0.15]);
    assert_eq!(c.counters().rate_clamped, 1);
    c.step(0, 0.04);
    assert!(close(c.goals(), &[0.0, 0.12, 0.18, 0.306]));
}

#[test]
fn goals_are_clamped_to_joint_limits() {
    let mut c = core();
    c.on_reference(0, &[0.0, 0.5, 0.5, 0.15]).unwrap();
    for _ in 0..10 {
        c.step(0, 0.05);
    }
    // After 0.5 s nothing has reached a limit yet; later every moving joint caps.
    assert!(close(
        c.goals(),
        &[0.0, 0.1 + 0.25, 0.2 + 0.25, 0.3 + 0.075]
    ));
    for _ in 0..200 {
        c.step(0, 0.05);
    }
    assert!(close(c.goals(), &[0.0, 1.25, 1.0, 1.5]));
    assert!(c.counters().position_clamped > 0);
}

#[test]
fn initial_goal_is_clamped_into_limits() {
    let c = ArmDriverCore::new(cfg(), &[0.3, 2.0, -2.0, 0.0]).unwrap();
    assert_eq!(c.goals(), &[0.0, 1.25, -1.0, 0.0]);
    assert!(ArmDriverCore::new(cfg(), &[0.0, f64::NAN, 0.0, 0.0]).is_err());
    assert!(ArmDriverCore::new(cfg(), &[0.0; 3]).is_err());
}

#[test]
fn non_finite_and_wrong_count_references_are_rejected_and_counted() {
    let mut c = core();
    c.on_reference(0, &[0.0, 0.1, 0.0, 0.0]).unwrap();
    assert!(matches!(
        c.on_reference(5 * MS, &[0.0, f64::NAN, 0.0, 0.0]),
        Err(CoreError::NonFinite(_))
    ));
    assert!(
        c.on_reference(5 * MS, &[0.0, 0.0, f64::INFINITY, 0.0])
            .is_err()
    );
    assert!(matches!(
        c.on_reference(5 * MS, &[0.0, 0.1]),
        Err(CoreError::WrongCount {
            expected: 4,
            got: 2
        })
    ));
    let n = c.counters();
    assert_eq!(
        (n.accepted, n.rejected_non_finite, n.rejected_count),
        (1, 2, 1)
    );
    // The previous reference stays in force with its own stamp.
    assert_eq!(c.reference(), &[0.0, 0.1, 0.0, 0.0]);
    c.step(10 * MS, 0.1);
    assert!(c.goals().iter().all(|g| g.is_finite()));
    assert_eq!(c.status(150 * MS), RefStatus::Stale);
}

#[test]
fn stale_reference_holds_the_last_goal() {
    let mut c = core();
    c.on_reference(0, &[0.0, 0.5, 0.0, 0.0]).unwrap();
    assert_eq!(c.step(50 * MS, 0.01), RefStatus::Fresh);
    let held = c.goals().to_vec();
    assert_eq!(
        c.step(100 * MS, 0.0),
        RefStatus::Fresh,
        "exactly at the timeout is fresh"
    );
    for k in 0..20 {
        assert_eq!(c.step(101 * MS + k * 10 * MS, 0.01), RefStatus::Stale);
    }
    assert_eq!(c.goals(), &held[..]);
    assert_eq!(c.counters().stale_steps, 20);
    // A new reference resumes integration.
    c.on_reference(400 * MS, &[0.0, -0.5, 0.0, 0.0]).unwrap();
    assert_eq!(c.step(405 * MS, 0.01), RefStatus::Fresh);
    assert!((c.goals()[1] - (held[1] - 0.005)).abs() < 1e-12);
}

#[test]
fn reference_stamped_far_ahead_is_stale() {
    let mut c = core();
    c.on_reference(1000 * MS, &[0.0, 0.5, 0.0, 0.0]).unwrap();
    // The stack's stamp rule: up to 20 ms ahead is now, more is invalid.
    assert_eq!(c.status(985 * MS), RefStatus::Fresh);
    assert_eq!(c.status(950 * MS), RefStatus::Stale);
    assert_eq!(c.status(850 * MS), RefStatus::Stale);
    assert_eq!(c.step(950 * MS, 0.01), RefStatus::Stale);
    assert_eq!(c.reference_age_ns(950 * MS), Some(0));
    assert_eq!(c.reference_age_ns(1030 * MS), Some(30 * MS));
}

#[test]
fn never_received_holds_and_reports() {
    let mut c = core();
    assert_eq!(c.status(0), RefStatus::NeverReceived);
    assert_eq!(c.reference_age_ns(0), None);
    assert_eq!(c.step(10 * MS, 0.01), RefStatus::NeverReceived);
    assert_eq!(c.goals(), &[0.0, 0.1, 0.2, 0.3]);
    assert_eq!(c.counters().stale_steps, 0);
}

#[test]
fn long_or_bad_dt_cannot_make_the_goal_jump() {
    let mut c = core();
    c.on_reference(0, &[0.0, 0.5, 0.0, 0.0]).unwrap();
    c.step(0, 2.0);
    assert!((c.goals()[1] - (0.1 + 0.5 * DEFAULT_MAX_DT_S)).abs() < 1e-12);
    let g = c.goals().to_vec();
    c.step(0, f64::NAN);
    c.step(0, -1.0);
    assert_eq!(c.goals(), &g[..]);
    assert_eq!(c.counters().dt_clamped, 3);
}

#[test]
fn config_is_validated() {
    let mut bad = cfg();
    bad.q_min_rad[2] = 2.0;
    assert!(ArmDriverCore::new(bad, &[0.0; 4]).is_err());
    let mut bad = cfg();
    bad.qdot_max_radps.pop();
    assert!(bad.validate().is_err());
    let mut bad = cfg();
    bad.qdot_min_radps[1] = 0.1;
    assert!(bad.validate().is_err());
    let mut bad = cfg();
    bad.q_max_rad[0] = f64::INFINITY;
    assert!(bad.validate().is_err());
    let mut bad = cfg();
    bad.stale_timeout_ns = 0;
    assert!(bad.validate().is_err());
    assert!(cfg().validate().is_ok());
}

#[test]
fn locked_joint_never_moves() {
    let mut c = core();
    c.on_reference(0, &[0.3, 0.0, 0.0, 0.0]).unwrap();
    c.step(0, 0.01);
    assert_eq!(c.goals()[0], 0.0);
}
