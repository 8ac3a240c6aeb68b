//! After warm-up, a native solve performs no heap allocation.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use hqp::{BackendKind, Level, Problem, Solution, Solver};
use nalgebra::{DMatrix, DVector};

struct Counting;

thread_local! {
    static ON: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ON.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ON.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn problem(t: f64) -> Problem {
    let n = 8;
    let a1 = DMatrix::from_fn(4, n, |i, j| ((i * 3 + j * 7) as f64 * 0.37 + t).sin());
    let b1 = DVector::from_fn(4, |i, _| 1.5 * (t + i as f64).cos());
    let a2 = DMatrix::from_fn(1, n, |_, j| ((j as f64) * 0.9 - t).cos());
    let a3 = DMatrix::from_fn(1, n, |_, j| ((j as f64) * 1.3 + 2.0 * t).sin());
    let mut lo = DVector::from_element(n, -0.5);
    let mut hi = DVector::from_element(n, 0.5);
    lo[4] = 0.0;
    hi[4] = 0.0;
    let c = DMatrix::from_fn(1, n, |_, j| if j < 3 { 1.0 } else { 0.0 });
    let mut levels = vec![
        Level::new(a1, b1),
        Level::new(a2, DVector::from_element(1, 0.4 + 0.1 * t.sin())).with_inequality(
            c,
            DVector::from_element(1, -0.6),
            DVector::from_element(1, 0.6),
        ),
        Level::new(a3, DVector::from_element(1, -0.3)),
    ];
    // Soft rate limits on three variables, second, as the planner's
    // joint-limit level: now met, now violated.
    levels.insert(
        1,
        Level::inequality_only(
            DMatrix::from_fn(3, n, |r, j| if j == 5 + r { 1.0 } else { 0.0 }),
            DVector::from_element(3, -0.05 + 0.1 * (3.0 * t).sin()),
            DVector::from_element(3, 0.05 + 0.1 * (3.0 * t).sin()),
        ),
    );
    Problem::new(n, lo, hi, levels).unwrap()
}

#[test]
fn no_allocation_per_solve_after_warm_up() {
    let mut solver = Solver::new(BackendKind::Native);
    let mut p = problem(0.0);
    let mut out = Solution::default();
    for k in 0..5 {
        solver
            .solve_into(&problem(k as f64 * 0.01), &mut out)
            .unwrap();
    }
    let mut total = 0;
    for k in 5..200 {
        // Update the data in place, as a control loop would.
        let q = problem(k as f64 * 0.01);
        for (dst, src) in p.levels.iter_mut().zip(&q.levels) {
            dst.a.copy_from(&src.a);
            dst.b.copy_from(&src.b);
            if let (Some(d), Some(s)) = (dst.ineq.as_mut(), src.ineq.as_ref()) {
                d.lower.copy_from(&s.lower);
                d.upper.copy_from(&s.upper);
            }
        }
        ON.with(|c| c.set(true));
        solver.solve_into(&p, &mut out).unwrap();
        ON.with(|c| c.set(false));
        total += COUNT.with(|c| c.replace(0));
        assert_eq!(out.backend, BackendKind::Native);
        assert_eq!(out.fallbacks, 0);
    }
    assert_eq!(total, 0, "allocations during 195 warm solves");
    // The counter does count: an allocation is seen.
    ON.with(|c| c.set(true));
    let v = vec![1u8; 3];
    ON.with(|c| c.set(false));
    assert_eq!(COUNT.with(Cell::get), 1);
    drop(v);
}
