//! fBm smoke: range, low-frequency structure, determinism, the cubic upsampler and the blend.

use image::{Rgb, RgbImage};
use kinseg_data::{add_smoke, blend_smoke, cubic_upsample_into, fbm_noise, frame_seed};

#[test]
fn cubic_upsampling_reproduces_quadratics_in_the_interior_and_keeps_samples_at_factor_one() {
    // Keys' a = −0.5 kernel reproduces polynomials up to degree 2 exactly (Keys 1981); with half-pixel centres the
    // output pixel o of factor f sits at input coordinate (o + 0.5)/f − 0.5.
    let n = 12;
    let f = |x: f64, y: f64| 0.3 * x * x - 1.2 * x + 0.7 * y * y + 0.1 * x * y + 2.0;
    let src: Vec<f64> = (0..n * n)
        .map(|k| f((k % n) as f64, (k / n) as f64))
        .collect();
    let (mut rows, mut out) = (Vec::new(), Vec::new());
    let factor = 4;
    cubic_upsample_into(&src, n, factor, n * factor, n * factor, &mut rows, &mut out);
    let mut checked = 0;
    for oy in 0..n * factor {
        for ox in 0..n * factor {
            let (x, y) = (
                (ox as f64 + 0.5) / factor as f64 - 0.5,
                (oy as f64 + 0.5) / factor as f64 - 0.5,
            );
            // Interior: all four taps inside the grid.
            if x >= 1.0 && y >= 1.0 && x <= (n - 3) as f64 && y <= (n - 3) as f64 {
                let v = out[oy * n * factor + ox];
                assert!(
                    (v - f(x, y)).abs() < 1e-9,
                    "({ox}, {oy}): {v} vs {}",
                    f(x, y)
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 1000);
    cubic_upsample_into(&src, n, 1, 5, 7, &mut rows, &mut out);
    for y in 0..5 {
        for x in 0..7 {
            assert!((out[y * 7 + x] - src[y * n + x]).abs() < 1e-12);
        }
    }
}

fn correlation_at_lag(field: &[f32], w: usize, h: usize, lag: usize) -> f64 {
    let mean = field.iter().map(|&v| f64::from(v)).sum::<f64>() / field.len() as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for y in 0..h {
        for x in 0..w - lag {
            let a = f64::from(field[y * w + x]) - mean;
            let b = f64::from(field[y * w + x + lag]) - mean;
            num += a * b;
        }
    }
    for v in field {
        let a = f64::from(*v) - mean;
        den += a * a;
    }
    num / den * (w as f64 / (w - lag) as f64)
}

#[test]
fn fbm_is_normalised_smooth_and_deterministic() {
    let (h, w) = (256, 320);
    let a = fbm_noise(h, w, 42);
    assert_eq!(a.len(), h * w);
    let (lo, hi) = a
        .iter()
        .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    assert_eq!((lo, hi), (0.0, 1.0));
    // Low-frequency structure: neighbours 8 px apart still correlate strongly; white noise would give ~0.
    let c8 = correlation_at_lag(&a, w, h, 8);
    let c1 = correlation_at_lag(&a, w, h, 1);
    assert!(c1 > 0.9 && c8 > 0.5, "lag-1 {c1:.3}, lag-8 {c8:.3}");
    assert_eq!(a, fbm_noise(h, w, 42));
    assert_ne!(a, fbm_noise(h, w, 43));
    // Portrait and landscape use m = max(H, W) grids; both fill the frame.
    assert_eq!(fbm_noise(40, 10, 1).len(), 400);
    assert!(fbm_noise(0, 10, 1).is_empty());
}

#[test]
fn blend_follows_the_formula() {
    // I' = clamp(I·(1 − a·S) + a·S): I = 51/255 = 0.2, S = 1, a = 0.5 → 0.6 → 153; S = 0 leaves I.
    let mut f = RgbImage::from_pixel(2, 1, Rgb([51, 0, 255]));
    blend_smoke(&mut f, &[1.0, 0.0], 0.5).unwrap();
    assert_eq!(f.get_pixel(0, 0).0, [153, 128, 255]);
    assert_eq!(f.get_pixel(1, 0).0, [51, 0, 255]);
    assert!(blend_smoke(&mut f, &[1.0], 0.5).is_err());
    assert!(blend_smoke(&mut f, &[1.0, 0.0], 1.5).is_err());
    // Seeded end to end, and per-frame seeds that depend on the name only.
    let mut g1 = RgbImage::from_pixel(64, 48, Rgb([100, 50, 20]));
    let mut g2 = g1.clone();
    add_smoke(&mut g1, frame_seed(7, "000.png"), 0.5).unwrap();
    add_smoke(&mut g2, frame_seed(7, "000.png"), 0.5).unwrap();
    assert_eq!(g1, g2);
    assert_ne!(frame_seed(7, "000.png"), frame_seed(7, "001.png"));
    assert_ne!(frame_seed(7, "000.png"), frame_seed(8, "000.png"));
}
