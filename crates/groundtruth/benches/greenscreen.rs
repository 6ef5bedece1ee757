//! Green-screen mask speed on one core, 720×576 (the dVRK SD frame), without PNG I/O.
//!
//! `cargo bench -p kinseg-groundtruth --bench greenscreen`. Past runs: see the header notes below.

#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion};
use image::{GrayImage, Rgb, RgbImage};
use kinseg_groundtruth::{GreenScreen, GreenScreenParams};

fn scene() -> (RgbImage, RgbImage) {
    let bg = RgbImage::from_fn(720, 576, |x, y| {
        Rgb([20 + (x % 7) as u8, 200 - (y % 5) as u8, 30])
    });
    let mut frame = bg.clone();
    for y in 200..420 {
        for x in 100..(100 + y) {
            frame.put_pixel(x, y, Rgb([150, 150, 160]));
        }
    }
    (frame, bg)
}

fn bench(c: &mut Criterion) {
    let (frame, bg) = scene();
    let mut out = GrayImage::new(720, 576);
    let mut plain = GreenScreen::new(GreenScreenParams::default()).unwrap();
    c.bench_function("l1_threshold_720x576", |b| {
        b.iter(|| plain.mask_into(&frame, &bg, &mut out))
    });
    let mut cleaned = GreenScreen::new(GreenScreenParams {
        open_radius_px: 2,
        close_radius_px: 2,
        min_area_px: 200,
        ..GreenScreenParams::default()
    })
    .unwrap();
    c.bench_function("l1_threshold_open_close_area_720x576", |b| {
        b.iter(|| cleaned.mask_into(&frame, &bg, &mut out))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
