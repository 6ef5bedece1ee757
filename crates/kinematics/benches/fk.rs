//! PSM forward kinematics speed (one core).
//!
//! `cargo bench -p kinseg-kinematics --bench fk`. Results of past runs (2-core AVX-512 dev machine, release):
//! - see the issue notes; numbers are filled in from the run that accompanies each change.

#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion};
use kinseg_kinematics::{Psm, PsmFrames};
use std::hint::black_box;

fn bench_fk(c: &mut Criterion) {
    let psm = Psm::large_needle_driver();
    let q = [0.3, -0.2, 0.15, 0.5, -0.4, 0.6, 0.4];
    c.bench_function("psm_tip_pose", |b| b.iter(|| psm.tip(black_box(&q[..6]))));
    c.bench_function("psm_tip_matrix", |b| {
        b.iter(|| psm.chain.forward_matrix(black_box(&q[..6])))
    });
    let mut frames = PsmFrames::default();
    c.bench_function("psm_all_frames_and_blades", |b| {
        b.iter(|| psm.frames_into(black_box(&q), &mut frames))
    });
}

criterion_group!(benches, bench_fk);
criterion_main!(benches);
