//! Time of one full model evaluation (FK, J_c/J_uc, σ_L/J_L, σ_G/J_G) on the paper's UAM.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use uam_kinematics::{BodyPose, EulerInverseSettings, UamModel, ee_jacobians, evaluate};

fn bench(c: &mut Criterion) {
    let model = UamModel::paper();
    let body = BodyPose::level([0.3, -0.2, 1.5], 0.4);
    let q = [0.0, 0.8, 0.4, 0.2];
    let q_min = [0.0, -1.25, -1.0, -0.5];
    let q_max = [0.0, 1.25, 1.0, 0.5];
    let settings = EulerInverseSettings::default();
    c.bench_function("ee_jacobians", |b| {
        b.iter(|| ee_jacobians(&model, black_box(&body), black_box(&q), &settings))
    });
    c.bench_function("evaluate", |b| {
        b.iter(|| {
            evaluate(
                &model,
                black_box(&body),
                black_box(&q),
                &q_min,
                &q_max,
                &settings,
            )
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
