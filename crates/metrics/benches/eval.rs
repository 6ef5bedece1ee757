//! Criterion benchmarks of the per-frame hot path: confusion counting of a 256×320 prediction/ground-truth
//! pair, plus the statistics of one video's scores and a paired test.
//!
//! Run: `cargo bench -p kinseg-metrics --bench eval`.
//!
//! Past runs (2-core dev machine, bench profile; criterion median [low high]):
//! - first version: confusion 256×320 probability map 30.6 µs [30.3 30.9] (≈2.7 Gpixel/s);
//!   summary of 1000 scores 21.1 µs; wilcoxon 1000 pairs (asymptotic) 49.0 µs.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use image::{GrayImage, Luma};
use kinseg_metrics::{wilcoxon, Confusion, Summary, Threshold};

/// A deterministic probability map and a mask that overlap by most of their area.
fn pair() -> (GrayImage, GrayImage) {
    let (w, h) = (320, 256);
    let pred = GrayImage::from_fn(w, h, |x, y| {
        let d = (x as i32 - 150).pow(2) + (y as i32 - 130).pow(2);
        Luma([(255 - (d / 40).min(255)) as u8])
    });
    let gt = GrayImage::from_fn(w, h, |x, y| {
        let d = (x as i32 - 160).pow(2) + (y as i32 - 128).pow(2);
        Luma([if d < 70 * 70 { 255 } else { 0 }])
    });
    (pred, gt)
}

fn scores(n: usize, k: u64) -> Vec<f64> {
    // xorshift: fixed seed, no dependency.
    let mut s = 0x9E37_79B9_7F4A_7C15u64 ^ k;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            0.6 + 0.4 * (s >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let (pred, gt) = pair();
    let th = Threshold::default();
    c.bench_function("confusion 256x320 probability map", |b| {
        b.iter(|| Confusion::from_images(black_box(&pred), black_box(&gt), th))
    });
    let x = scores(1000, 1);
    let y = scores(1000, 2);
    c.bench_function("summary of 1000 scores", |b| {
        b.iter(|| Summary::of(black_box(&x)))
    });
    c.bench_function("wilcoxon 1000 pairs", |b| {
        b.iter(|| wilcoxon(black_box(&x), black_box(&y)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
