//! fBm smoke speed on one core. `cargo bench -p kinseg-data --bench smoke`.

#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion};
use kinseg_data::fbm_noise;

fn bench(c: &mut Criterion) {
    c.bench_function("fbm_256x320", |b| b.iter(|| fbm_noise(256, 320, 7)));
    c.bench_function("fbm_576x720", |b| b.iter(|| fbm_noise(576, 720, 7)));
}

criterion_group!(benches, bench);
criterion_main!(benches);
