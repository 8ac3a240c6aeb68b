//! Time to turn one `state` into its Foxglove messages (with and without
//! the scene), and one unchanged health, on the paper's UAM.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use uam_config::Airframe;
use uam_foxglove::{SCENE_PERIOD_NS, SceneBuilder};
use uam_msgs::{Health, UamState};

fn state(stamp_ns: u64) -> UamState {
    let mut s = UamState::default();
    s.header.stamp_ns = stamp_ns;
    s.body_position_w_m = [1.2, -0.7, 1.5];
    s.body_rpy_rad = [0.05, -0.08, 0.9];
    s.joint_count = 4;
    s.q_rad[..4].copy_from_slice(&[0.0, -0.6, 0.7, -0.35]);
    s.ee_position_w_m = [1.4, -0.6, 1.2];
    s.target_position_w_m = [1.6, -0.4, 0.9];
    s
}

fn bench(c: &mut Criterion) {
    let airframe = Airframe::paper();
    let mut b = SceneBuilder::new(&airframe, 1_765_929_600_000_000_000);
    let mut out = Vec::new();
    // The same stamp: the scene is not due again.
    let s = state(1_000);
    b.on_state(&s, &mut out);
    c.bench_function("on_state without scene", |bch| {
        bch.iter(|| {
            out.clear();
            b.on_state(black_box(&s), &mut out);
        })
    });
    let mut t = 1_000;
    c.bench_function("on_state with scene", |bch| {
        bch.iter(|| {
            t += SCENE_PERIOD_NS;
            out.clear();
            b.on_state(black_box(&state(t)), &mut out);
        })
    });
    let h = Health::default();
    b.on_health("planner", &h, &mut out);
    c.bench_function("on_health unchanged", |bch| {
        bch.iter(|| b.on_health("planner", black_box(&h), &mut out))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
