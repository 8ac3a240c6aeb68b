//! `Planner::step` alone on the paper mission's kinematic plant, paced at
//! 120 Hz (sleeping between cycles) and back to back: time and heap
//! allocations per step. It uses only `Planner::step`, so the same file
//! measures an older build side by side:
//! `cargo run --release -p uam-planner --example step_time [CYCLES]`.

#[path = "../tests/support/plant.rs"]
mod plant;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use uam_config::{Airframe, Scenario};
use uam_planner::Planner;

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static G: Counting = Counting;

fn q(v: &[f64], p: f64) -> f64 {
    v[((v.len() as f64 - 1.0) * p).round() as usize]
}

fn run(paced: bool, cycles: usize) {
    let a = Airframe::paper();
    let s = Scenario::paper(Some(&a)).unwrap();
    let mut planner = Planner::from_config(&a, &s.mission).unwrap();
    let mut plant = plant::Plant::new(&a, &s);
    let dt = 1.0 / 120.0;
    let mut t_us = Vec::new();
    let mut allocs = 0u64;
    let mut next = Instant::now();
    for k in 0..120 + cycles {
        let t_ns = (k as f64 * dt * 1e9) as u64;
        let st = plant.state(t_ns);
        if paced {
            next += Duration::from_secs_f64(dt);
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
        }
        let a0 = ALLOCS.load(Ordering::Relaxed);
        let t0 = Instant::now();
        let out = std::hint::black_box(planner.step(&st, t_ns));
        let el = t0.elapsed();
        let a1 = ALLOCS.load(Ordering::Relaxed);
        if k >= 120 {
            t_us.push(el.as_secs_f64() * 1e6);
            allocs += a1 - a0;
        }
        let (Some(b), Some(j)) = (out.body, out.joints) else {
            panic!("no references at cycle {k}");
        };
        let mut xi = b.velocity_w_mps.to_vec();
        xi.push(b.yaw_rate_radps);
        xi.extend_from_slice(&j.qdot_radps[..4]);
        plant.apply(&xi, dt);
    }
    t_us.sort_by(f64::total_cmp);
    println!(
        "{:<6} step  cycles {:>5}  p50 {:>7.2}  p99 {:>7.2}  p999 {:>7.2}  max {:>7.2} µs  allocations/step {:.1}",
        if paced { "paced" } else { "hot" },
        t_us.len(),
        q(&t_us, 0.5),
        q(&t_us, 0.99),
        q(&t_us, 0.999),
        t_us.last().unwrap(),
        allocs as f64 / t_us.len() as f64
    );
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000);
    run(true, n);
    run(false, n);
}
