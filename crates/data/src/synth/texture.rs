//! The colours of a synthetic dataset: the tissue palettes and textures (fibres, test videos' kidneys), the
//! green screen's colour, and the blend used for tool and tissue colours and blood.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::plan::mix;
use crate::smoke::fbm_noise;

/// The per-video palette of tissue colours (dark, light, fibre), sRGB 0–255.
#[derive(Debug, Clone, Copy)]
pub(super) struct Palette {
    pub(super) name: &'static str,
    dark: [f32; 3],
    light: [f32; 3],
    fibre: [f32; 3],
}

pub(super) const PALETTES: [Palette; 5] = [
    Palette {
        name: "chicken breast",
        dark: [170.0, 105.0, 95.0],
        light: [235.0, 185.0, 170.0],
        fibre: [250.0, 215.0, 200.0],
    },
    Palette {
        name: "chicken back",
        dark: [165.0, 110.0, 70.0],
        light: [230.0, 190.0, 140.0],
        fibre: [245.0, 225.0, 180.0],
    },
    Palette {
        name: "lamb loin",
        dark: [110.0, 30.0, 35.0],
        light: [185.0, 70.0, 70.0],
        fibre: [235.0, 210.0, 200.0],
    },
    Palette {
        name: "pork loin",
        dark: [160.0, 80.0, 80.0],
        light: [225.0, 150.0, 145.0],
        fibre: [245.0, 230.0, 220.0],
    },
    Palette {
        name: "beef sirloin",
        dark: [90.0, 20.0, 25.0],
        light: [160.0, 45.0, 45.0],
        fibre: [230.0, 205.0, 190.0],
    },
];

pub(super) const GREEN: [f32; 3] = [30.0, 190.0, 60.0];

pub(super) fn lerp3(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// The tissue of one video, linear 0–255 colours before illumination: fBm mottling between the palette's dark
/// and light colours, fibres along a random direction, and (test videos) blood pools and kidneys.
pub(super) fn tissue_texture(
    w: usize,
    h: usize,
    p: &Palette,
    seed: u64,
    test: bool,
) -> Vec<[f32; 3]> {
    let mottle = fbm_noise(h, w, seed);
    let detail = fbm_noise(h, w, mix(seed, 1));
    let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, 2));
    let angle = std::f32::consts::PI * rng.random::<f32>();
    let (dx, dy) = (angle.cos(), angle.sin());
    let period = 9.0 + 10.0 * rng.random::<f32>();
    let kidneys: Vec<(f32, f32, f32, f32)> = if test {
        (0..2)
            .map(|_| {
                (
                    w as f32 * rng.random::<f32>(),
                    h as f32 * rng.random::<f32>(),
                    (0.12 + 0.08 * rng.random::<f32>()) * w as f32,
                    std::f32::consts::PI * rng.random::<f32>(),
                )
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let m = mottle[i];
            let mut c = lerp3(p.dark, p.light, (m * 1.4 - 0.2).clamp(0.0, 1.0));
            let along = (x as f32 * dx + y as f32 * dy) / period + 6.0 * detail[i];
            let fibre = ((along * std::f32::consts::TAU).sin() * 0.5 + 0.5).powi(8)
                * (detail[i] * 1.5 - 0.3).clamp(0.0, 1.0);
            c = lerp3(c, p.fibre, 0.6 * fibre);
            for &(kx, ky, size, rot) in &kidneys {
                // A bean: an ellipse with a notch cut by a second, smaller one.
                let (ux, uy) = (x as f32 - kx, y as f32 - ky);
                let (rx, ry) = (
                    ux * rot.cos() + uy * rot.sin(),
                    -ux * rot.sin() + uy * rot.cos(),
                );
                let e = (rx / size).powi(2) + (ry / (0.6 * size)).powi(2);
                let notch = ((rx / (0.35 * size)).powi(2)
                    + ((ry - 0.55 * size) / (0.3 * size)).powi(2))
                    < 1.0;
                if e < 1.0 && !notch {
                    let shade = 1.0 - 0.5 * e;
                    c = lerp3(
                        [70.0, 25.0, 30.0],
                        [140.0, 55.0, 60.0],
                        shade * (0.7 + 0.3 * detail[i]),
                    );
                }
            }
            out.push(c);
        }
    }
    out
}
