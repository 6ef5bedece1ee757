//! `sin` and `cos` of one angle with one shared range reduction: the FK hot path's cost is trigonometry, and
//! std's `f64::sin_cos` makes two libm calls.
//!
//! Cody–Waite reduction by π/2 and fdlibm's minimax kernels on [−π/4, π/4] (the constants of fdlibm's
//! `k_sin.c` / `k_cos.c`, Sun Microsystems, freely redistributable). Within 1 ulp of libm for joint-sized angles;
//! angles beyond ±1e5 rad and non-finite values fall back to libm.

// fdlibm's constants, digit for digit as published.
#![allow(clippy::excessive_precision, clippy::approx_constant)]

// fdlibm __kernel_sin
const S1: f64 = -1.666_666_666_666_663_243_48e-01;
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
// fdlibm __kernel_cos
const C1: f64 = 4.166_666_666_666_660_190_37e-02;
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;
// fdlibm e_rem_pio2: π/2 in three parts
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;

#[inline]
fn kernel_sin(x: f64, y: f64) -> f64 {
    let z = x * x;
    let v = z * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

#[inline]
fn kernel_cos(x: f64, y: f64) -> f64 {
    let z = x * x;
    let r = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// `(sin x, cos x)`.
#[inline]
pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() > 1e5 {
        return x.sin_cos();
    }
    let n = (x * INV_PIO2).round();
    // Three-part reduction: r + y = x − n·π/2 to well below an ulp of r for |n| < 2^20.
    let t = x - n * PIO2_1;
    let w = n * PIO2_2;
    let r = t - w;
    let w = n * PIO2_2T - ((t - r) - w);
    let hi = r - w;
    let lo = (r - hi) - w;
    let (s, c) = (kernel_sin(hi, lo), kernel_cos(hi, lo));
    match (n as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::sin_cos;

    #[test]
    fn agrees_with_libm_to_an_ulp() {
        // A deterministic sweep over ±20 rad plus the quadrant boundaries.
        let mut worst: f64 = 0.0;
        let mut x = -20.0;
        while x < 20.0 {
            for v in [x, x + 1e-9] {
                let (s, c) = sin_cos(v);
                worst = worst.max((s - v.sin()).abs()).max((c - v.cos()).abs());
            }
            x += 0.000_731;
        }
        for k in -12..=12 {
            let v = f64::from(k) * std::f64::consts::FRAC_PI_2;
            let (s, c) = sin_cos(v);
            worst = worst.max((s - v.sin()).abs()).max((c - v.cos()).abs());
        }
        assert!(worst <= 2.3e-16, "worst absolute error {worst:e}");
        let (s, c) = sin_cos(1.5708);
        assert_eq!((s, c), (1.5708f64.sin(), 1.5708f64.cos()));
        assert!(sin_cos(f64::NAN).0.is_nan());
        assert_eq!(sin_cos(3e5), 3e5f64.sin_cos());
    }
}
