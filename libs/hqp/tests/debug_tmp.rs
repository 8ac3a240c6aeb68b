//! tmp
mod common;
use common::*;
use nalgebra::*;
use hqp::*;
#[test]
fn dbg_seed() {
    let seed: u64 = std::env::var("SEED").unwrap().parse().unwrap();
        let mut rng = Rng::new(seed);
        let n = rng.int(3, 10);
        let mut lo = DVector::from_element(n, -1.0);
        let mut hi = DVector::from_element(n, 1.0);
        lo[0] = 0.0;
        hi[0] = 0.0;
        let rows = rng.int(2, 5);
        let mut a = DMatrix::from_fn(rows, n, |_, _| rng.uniform(-1.0, 1.0));
        a.row_mut(rows - 1).fill(0.0);
        let dup = a.row(0).into_owned();
        a.row_mut(1).copy_from(&dup);
        let b = DVector::from_fn(rows, |_, _| rng.uniform(-3.0, 3.0));
        let l2 = hqp::Level::new(a.clone(), -&b);
        let p = Problem::new(n, lo, hi, vec![hqp::Level::new(a, b), l2]).unwrap();
    println!("{}", serde_json::to_string(&hqp::ProblemSpec::from(&p)).unwrap());
    for b in [BackendKind::Clarabel] {
    let s = hqp::Solver::new(b).solve(&p).unwrap();
    println!("{:?}", s);
    }
}
