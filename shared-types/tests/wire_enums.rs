//! The enums and reason bits carried as numbers in messages: their wire
//! values are part of the layout (recordings and other processes read them).

use uam_msgs::*;

/// Each value's number and name, in the order of `ALL`.
fn table<T>(all: &[T]) -> Vec<(u64, String)>
where
    T: Copy + Into<u64> + core::fmt::Display,
{
    all.iter().map(|v| ((*v).into(), v.to_string())).collect()
}

fn round_trips<T>(all: &[T])
where
    T: Copy + Into<u64> + TryFrom<u64, Error = UnknownValue> + PartialEq + core::fmt::Debug,
{
    for v in all {
        assert_eq!(T::try_from((*v).into()), Ok(*v));
    }
    let past = all.iter().map(|v| (*v).into()).max().unwrap_or(0) + 1;
    assert_eq!(T::try_from(past).map_err(|e| e.value), Err(past));
}

#[test]
fn every_wire_enum_keeps_its_numbers_and_names() {
    let n = |pairs: &[(u64, &str)]| -> Vec<(u64, String)> {
        pairs.iter().map(|(v, s)| (*v, s.to_string())).collect()
    };
    assert_eq!(
        table(&Phase::ALL),
        n(&[
            (0, "init"),
            (1, "steady"),
            (2, "approach"),
            (3, "grasp"),
            (4, "disengage"),
            (5, "hold")
        ])
    );
    assert_eq!(
        table(&FlightMode::ALL),
        n(&[
            (0, "unknown"),
            (1, "manual"),
            (2, "position"),
            (3, "hold"),
            (4, "offboard"),
            (5, "land")
        ])
    );
    assert_eq!(
        table(&LandedState::ALL),
        n(&[
            (0, "unknown"),
            (1, "on_ground"),
            (2, "in_air"),
            (3, "takeoff"),
            (4, "landing")
        ])
    );
    assert_eq!(
        table(&ServiceState::ALL),
        n(&[
            (0, "starting"),
            (1, "ok"),
            (2, "degraded"),
            (3, "error"),
            (4, "stopping")
        ])
    );
    assert_eq!(
        table(&SkipReason::ALL),
        n(&[
            (0, "none"),
            (1, "state invalid"),
            (2, "state stale"),
            (3, "solver failed"),
            (4, "bad solution"),
            (5, "no state"),
            (6, "state stamped in the future"),
        ])
    );
    assert_eq!(
        table(&PlanMode::ALL),
        n(&[
            (0, "paper"),
            (1, "hard-limits"),
            (2, "weighted"),
            (3, "nsb")
        ])
    );
    assert_eq!(
        table(&Backend::ALL),
        n(&[(0, "clarabel"), (1, "native"), (2, "weighted"), (3, "nsb")])
    );
    assert_eq!(
        table(&NodeId::ALL),
        n(&[
            (0, "none"),
            (1, "mocap"),
            (2, "simulator"),
            (3, "estimator"),
            (4, "planner"),
            (5, "arm-driver"),
            (6, "mavlink-bridge"),
            (7, "tool"),
            (8, "recorder"),
            (9, "zenoh-bridge"),
        ])
    );
}

#[test]
fn every_wire_enum_reads_back_its_values_and_refuses_the_next_number() {
    round_trips(&Phase::ALL);
    round_trips(&FlightMode::ALL);
    round_trips(&LandedState::ALL);
    round_trips(&ServiceState::ALL);
    round_trips(&SkipReason::ALL);
    round_trips(&PlanMode::ALL);
    round_trips(&Backend::ALL);
    round_trips(&NodeId::ALL);
}

#[test]
fn an_unknown_number_reads_as_the_documented_fallback() {
    assert_eq!(Phase::from_u64(99), Phase::Init);
    assert_eq!(FlightMode::from_u64(99), FlightMode::Unknown);
    assert_eq!(LandedState::from_u64(99), LandedState::Unknown);
    assert_eq!(ServiceState::from_u64(99), ServiceState::Error);
    assert_eq!(NodeId::from_u64(99), None);
    let e = Phase::try_from(99).unwrap_err();
    assert_eq!(e.to_string(), "99 is not a Phase value");
}

#[test]
fn the_invalid_reason_bits_keep_their_positions_and_names() {
    let bits: Vec<(u64, String)> = InvalidReasons::all()
        .iter_names()
        .map(|(n, f)| (f.bits(), n.to_ascii_lowercase()))
        .collect();
    let want = [
        "body_stale",
        "target_stale",
        "joints_stale",
        "autopilot_stale",
        "non_finite",
        "body_outlier",
        "target_outlier",
        "joint_count",
        "future_stamp",
    ];
    let want: Vec<(u64, String)> = want
        .iter()
        .enumerate()
        .map(|(i, n)| (1 << i, n.to_string()))
        .collect();
    assert_eq!(bits, want);
    assert_eq!(InvalidReasons::FATAL.bits(), 0b1001_0111);
}

#[test]
fn a_states_reasons_show_as_their_names_and_keep_unnamed_bits() {
    let s = UamState {
        invalid_reasons: (InvalidReasons::BODY_STALE | InvalidReasons::FUTURE_STAMP).bits()
            | 1 << 40,
        ..Default::default()
    };
    let r = s.reasons();
    assert!(r.contains(InvalidReasons::BODY_STALE));
    assert!(!r.contains(InvalidReasons::TARGET_STALE));
    assert_eq!(r.bits() & 1 << 40, 1 << 40);
    assert_eq!(r.to_string(), "body_stale,future_stamp");
    assert!(r.intersects(InvalidReasons::FATAL));
}
