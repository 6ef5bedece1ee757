//! PSM forward kinematics speed (one core).
//!
//! `cargo bench -p kinseg-kinematics --bench fk`. Results of past runs (2-core AVX-512 dev machine, quiet):
//! - 2026-12-13, column-wise DH composition, glibc sincos (FMA): tip as 4×4 matrix 196 ns, tip as
//!   `Isometry3` 207 ns (+ quaternion conversion), all six frames + both blades as `Isometry3` 298 ns.
//!   Profile: 46 % in glibc's `__sincos_fma` (5 revolute joints), 38 % composition, 9 % quaternion.
//! - before (generic 3×3 products): 227 / 219 / 345 ns. A hand-written fdlibm sincos was slower (349 ns) than
//!   glibc's FMA dispatch on this baseline-x86-64 build and was dropped.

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
