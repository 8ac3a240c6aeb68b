//! Validation of bad input and the JSON shape.

use hqp::{BackendKind, Error, Level, Problem, ProblemSpec, SolutionSpec, Solver};
use nalgebra::{DMatrix, DVector};

const GOOD: &str = r#"{"n": 3, "lower": [-1, 0, null], "upper": [1, 0, null],
  "levels": [{"A": [[1, 0, 0], [0, 0, 0]], "b": [0.5, 1]},
             {"A": [[0, 0, 1]], "b": [2], "C": [[1, 0, 1]], "c_lower": [null], "c_upper": [1.5]}]}"#;

fn spec(s: &str) -> ProblemSpec {
    serde_json::from_str(s).unwrap()
}

#[test]
fn json_problem_solves() {
    let p = Problem::try_from(spec(GOOD)).unwrap();
    assert_eq!(p.lower[2], f64::NEG_INFINITY);
    assert_eq!(
        p.levels[1].ineq.as_ref().unwrap().lower[0],
        f64::NEG_INFINITY
    );
    let s = Solver::new(BackendKind::Clarabel).solve(&p).unwrap();
    // x0 = 0.5 from level 1; level 2 wants x2 = 2 and x0 + x2 <= 1.5 at the
    // same priority: (x2 − 2)² + (x2 − 1)² is least at x2 = 1.5.
    assert!((s.x[0] - 0.5).abs() < 1e-9);
    assert_eq!(s.x[1], 0.0);
    assert!((s.x[2] - 1.5).abs() < 1e-9, "{}", s.x[2]);
    assert!((s.levels[1].residual_norm - 0.5f64.sqrt()).abs() < 1e-9);
    let out = serde_json::to_string(&SolutionSpec::from(&s)).unwrap();
    assert!(out.contains("\"status\":\"solved\""));
    let back: ProblemSpec =
        serde_json::from_str(&serde_json::to_string(&ProblemSpec::from(&p)).unwrap()).unwrap();
    let back = Problem::try_from(back).unwrap();
    assert_eq!(
        back,
        p,
        "{:?}",
        serde_json::to_string(&ProblemSpec::from(&p))
    );
}

#[test]
fn ragged_rows_are_named() {
    let e = Problem::try_from(spec(r#"{"n": 2, "lower": [0, 0], "upper": [1, 1], "levels": [{"A": [[1, 0], [1]], "b": [0, 0]}]}"#))
        .unwrap_err();
    assert!(e.to_string().contains("level 1 A row 1"), "{e}");
}

#[test]
fn inverted_bounds_name_the_index() {
    let e = Problem::try_from(spec(
        r#"{"n": 2, "lower": [0, 2], "upper": [1, 1], "levels": []}"#,
    ))
    .unwrap_err();
    assert!(matches!(e, Error::InvertedBounds { index: 1, .. }), "{e}");
}

#[test]
fn wrong_sizes_and_nan_are_errors_not_panics() {
    let lo = DVector::from_element(2, -1.0);
    let hi = DVector::from_element(2, 1.0);
    let bad_cols = Level::new(DMatrix::zeros(1, 3), DVector::zeros(1));
    let e = Problem::new(2, lo.clone(), hi.clone(), vec![bad_cols]).unwrap_err();
    assert!(e.to_string().contains("level 1 A columns"), "{e}");
    let mut a = DMatrix::zeros(1, 2);
    a[(0, 1)] = f64::NAN;
    let e = Problem::new(
        2,
        lo.clone(),
        hi.clone(),
        vec![
            Level::new(DMatrix::zeros(1, 2), DVector::zeros(1)),
            Level::new(a, DVector::zeros(1)),
        ],
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("level 2 A") && e.to_string().contains("(0, 1)"),
        "{e}"
    );
    let bad_b = Level::new(DMatrix::zeros(2, 2), DVector::zeros(1));
    assert!(Problem::new(2, lo.clone(), hi.clone(), vec![bad_b]).is_err());
    // A problem mutated in place into a bad state is caught by solve.
    let mut p = Problem::new(
        2,
        lo,
        hi,
        vec![Level::new(DMatrix::zeros(1, 2), DVector::zeros(1))],
    )
    .unwrap();
    p.levels[0].b[0] = f64::INFINITY;
    for backend in [
        BackendKind::Clarabel,
        BackendKind::Weighted,
        BackendKind::Nsb,
        BackendKind::Native,
    ] {
        assert!(Solver::new(backend).solve(&p).is_err());
    }
    p.levels[0].b[0] = 0.0;
    p.lower[0] = f64::NAN;
    assert!(Solver::new(BackendKind::Clarabel).solve(&p).is_err());
    assert!(matches!(
        Problem::new(0, DVector::zeros(0), DVector::zeros(0), vec![]),
        Err(Error::Empty)
    ));
}
