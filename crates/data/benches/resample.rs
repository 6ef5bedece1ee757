//! kinseg's resampling against `image::imageops::resize` (the same bits, `resample`'s tests) on the experiment's
//! two hot shapes, one core: a 720×576 frame to the CPU preset's 160×128 input (RGB, Catmull–Rom), and a
//! network's 160×128 output back to the frame (grey, bilinear). `cargo bench -p kinseg-data --bench resample`.
//!
//! 2026-12-22, the 2-core AMD EPYC (AVX2) development VM, criterion medians (`-- --warm-up-time 1
//! --measurement-time 3`): frame down, image 4.19 ms, kinseg 1.54 ms (2.7×); output up, image 10.67 ms, kinseg
//! 1.58 ms (6.8×).

#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion};
use image::imageops::{self, FilterType};
use image::{GrayImage, Luma, Rgb, RgbImage};
use kinseg_data::resample::{resize_gray, resize_rgb, Filter};

fn bench(c: &mut Criterion) {
    let frame = RgbImage::from_fn(720, 576, |x, y| {
        Rgb([(x % 256) as u8, (y % 256) as u8, ((x * y) % 251) as u8])
    });
    let output = GrayImage::from_fn(160, 128, |x, y| Luma([((x * 7 + y * 3) % 256) as u8]));
    c.bench_function("frame_720x576_to_160x128_image", |b| {
        b.iter(|| imageops::resize(&frame, 160, 128, FilterType::CatmullRom))
    });
    c.bench_function("frame_720x576_to_160x128_kinseg", |b| {
        b.iter(|| resize_rgb(&frame, (0, 0, 720, 576), 160, 128, Filter::CatmullRom))
    });
    c.bench_function("output_160x128_to_720x576_image", |b| {
        b.iter(|| imageops::resize(&output, 720, 576, FilterType::Triangle))
    });
    c.bench_function("output_160x128_to_720x576_kinseg", |b| {
        b.iter(|| resize_gray(&output, 720, 576, Filter::Triangle))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
