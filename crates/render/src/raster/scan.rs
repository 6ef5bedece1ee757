//! Scan conversion: triangles with fixed-point vertices filled row by row with exact integer edge functions and
//! the top-left rule, into a mask and, when asked for, a `1/z` buffer and labels.

use super::clip::Projected;
use super::{SUBPIXEL, SUBPIXEL_BITS};

/// An inclusive pixel rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Rect {
    pub(super) i0: i64,
    pub(super) i1: i64,
    pub(super) j0: i64,
    pub(super) j1: i64,
}

/// Buffers being drawn into.
pub(super) struct Canvas<'a> {
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) mask: &'a mut [u8],
    pub(super) labels: Option<&'a mut [u8]>,
    /// `1/z` of the nearest surface, 0 = nothing; present when labels or depth are wanted.
    pub(super) zbuf: Option<&'a mut [f32]>,
}

/// `floor(m / d)` along rows, exactly, with `m` growing by `step` per row: quotient `q` and remainder
/// `0 ≤ r < d`.
#[derive(Debug, Clone, Copy)]
struct Dda {
    q: i64,
    r: i64,
    d: i64,
    sq: i64,
    sr: i64,
}

impl Dda {
    fn new(m0: i64, d: i64, step: i64) -> Self {
        Self {
            q: m0.div_euclid(d),
            r: m0.rem_euclid(d),
            d,
            sq: step.div_euclid(d),
            sr: step.rem_euclid(d),
        }
    }

    #[inline]
    fn advance(&mut self) {
        self.q += self.sq;
        self.r += self.sr;
        if self.r >= self.d {
            self.r -= self.d;
            self.q += 1;
        }
    }
}

impl Canvas<'_> {
    pub(super) fn clear(&mut self) {
        self.mask.fill(0);
        if let Some(l) = self.labels.as_deref_mut() {
            l.fill(0);
        }
        if let Some(z) = self.zbuf.as_deref_mut() {
            z.fill(0.0);
        }
    }

    pub(super) fn full_rect(&self) -> Rect {
        Rect {
            i0: 0,
            i1: self.width as i64 - 1,
            j0: 0,
            j1: self.height as i64 - 1,
        }
    }

    pub(super) fn triangle(&mut self, v: [Projected; 3], label: u8, rect: Rect) {
        let [v0, mut v1, mut v2] = v;
        let area2 = (v1.x - v0.x) * (v2.y - v0.y) - (v1.y - v0.y) * (v2.x - v0.x);
        if area2 == 0 {
            return;
        }
        if area2 < 0 {
            std::mem::swap(&mut v1, &mut v2);
        }
        let vs = [v0, v1, v2];
        let ymin = v0.y.min(v1.y).min(v2.y);
        let ymax = v0.y.max(v1.y).max(v2.y);
        let xmin = v0.x.min(v1.x).min(v2.x);
        let xmax = v0.x.max(v1.x).max(v2.x);
        // Pixel centres at integer coordinates: rows ceil(ymin) … floor(ymax).
        let j0 = (-((-ymin) >> SUBPIXEL_BITS)).max(rect.j0);
        let j1 = (ymax >> SUBPIXEL_BITS).min(rect.j1);
        let i0 = (-((-xmin) >> SUBPIXEL_BITS)).max(rect.i0);
        let i1 = (xmax >> SUBPIXEL_BITS).min(rect.i1);
        if j0 > j1 || i0 > i1 {
            return;
        }
        // Each edge bounds the rows' spans from the left (a > 0), from the right (a < 0) or, horizontal, the rows.
        let empty = Dda {
            q: 0,
            r: 0,
            d: 1,
            sq: 0,
            sr: 0,
        };
        let (mut left, mut right) = ([empty; 3], [empty; 3]);
        let (mut n_left, mut n_right) = (0, 0);
        let (mut j0, mut j1) = (j0, j1);
        let row0 = j0;
        for k in 0..3 {
            let (p, q) = (vs[k], vs[(k + 1) % 3]);
            let (dx, dy) = (q.x - p.x, q.y - p.y);
            // E(P) = dx·(Py − py) − dy·(Px − px) > 0 inside; with y down, top-left edges have dy < 0 or
            // (dy = 0, dx > 0). Along row j: E(i) = a·i + c(j), inside where a·i + c(j) ≥ 0.
            let bias = if dy < 0 || (dy == 0 && dx > 0) { 0 } else { 1 };
            let a = -dy * SUBPIXEL;
            let c0 = dx * (row0 * SUBPIXEL - p.y) + dy * p.x - bias;
            let dc = dx * SUBPIXEL;
            if a > 0 {
                // First i with a·i + c ≥ 0: ceil(−c/a) = floor((a − 1 − c)/a).
                left[n_left] = Dda::new(a - 1 - c0, a, -dc);
                n_left += 1;
            } else if a < 0 {
                // Last i with a·i + c ≥ 0: floor(c/−a).
                right[n_right] = Dda::new(c0, -a, dc);
                n_right += 1;
            } else if dc > 0 {
                // c(j) = c0 + dc·(j − row0) ≥ 0 from row row0 + ceil(−c0/dc) on.
                j0 = j0.max(row0 + (-c0 + dc - 1).div_euclid(dc));
            } else if dc < 0 {
                j1 = j1.min(row0 + c0.div_euclid(-dc));
            } else if c0 < 0 {
                return;
            }
        }
        // Skip to row j0.
        for _ in row0..j0 {
            for e in left[..n_left].iter_mut().chain(&mut right[..n_right]) {
                e.advance();
            }
        }
        // 1/z as a plane over the image (pixel units).
        let plane = self.zbuf.is_some().then(|| InvZPlane::new(&vs));
        for j in j0..=j1 {
            let mut lo = i0;
            let mut hi = i1;
            for e in &mut left[..n_left] {
                lo = lo.max(e.q);
                e.advance();
            }
            for e in &mut right[..n_right] {
                hi = hi.min(e.q);
                e.advance();
            }
            if lo > hi {
                continue;
            }
            let start = j as usize * self.width;
            let (lo, hi) = (lo as usize, hi as usize);
            match (&mut self.zbuf, &plane) {
                (Some(zbuf), Some(plane)) => {
                    let mut wz = plane.at(lo as f64, j as f64);
                    for i in lo..=hi {
                        let p = start + i;
                        self.mask[p] = 255;
                        let wc = wz.clamp(plane.min, plane.max) as f32;
                        if wc > zbuf[p] {
                            zbuf[p] = wc;
                            if let Some(l) = self.labels.as_deref_mut() {
                                l[p] = label;
                            }
                        }
                        wz += plane.gx;
                    }
                }
                _ => self.mask[start + lo..=start + hi].fill(255),
            }
        }
    }
}

/// `1/z` over the image: `w(u, v) = w0 + gx·(u − u0) + gy·(v − v0)`, clamped to the vertices' range.
struct InvZPlane {
    u0: f64,
    v0: f64,
    w0: f64,
    gx: f64,
    gy: f64,
    min: f64,
    max: f64,
}

impl InvZPlane {
    fn new(v: &[Projected; 3]) -> Self {
        let s = SUBPIXEL as f64;
        let (u0, v0) = (v[0].x as f64 / s, v[0].y as f64 / s);
        let (e1x, e1y) = (v[1].x as f64 / s - u0, v[1].y as f64 / s - v0);
        let (e2x, e2y) = (v[2].x as f64 / s - u0, v[2].y as f64 / s - v0);
        let (d1, d2) = (v[1].inv_z - v[0].inv_z, v[2].inv_z - v[0].inv_z);
        let det = e1x * e2y - e1y * e2x;
        let (gx, gy) = if det != 0.0 {
            ((d1 * e2y - d2 * e1y) / det, (d2 * e1x - d1 * e2x) / det)
        } else {
            (0.0, 0.0)
        };
        Self {
            u0,
            v0,
            w0: v[0].inv_z,
            gx,
            gy,
            min: v[0].inv_z.min(v[1].inv_z).min(v[2].inv_z),
            max: v[0].inv_z.max(v[1].inv_z).max(v[2].inv_z),
        }
    }

    #[inline]
    fn at(&self, u: f64, v: f64) -> f64 {
        self.w0 + self.gx * (u - self.u0) + self.gy * (v - self.v0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::clip::to_fixed;

    fn canvas_mask(w: usize, h: usize, tris: &[[(f64, f64); 3]]) -> Vec<u8> {
        let mut mask = vec![0u8; w * h];
        let mut c = Canvas {
            width: w,
            height: h,
            mask: &mut mask,
            labels: None,
            zbuf: None,
        };
        for t in tris {
            c.triangle(
                t.map(|(x, y)| Projected {
                    x: to_fixed(x),
                    y: to_fixed(y),
                    inv_z: 1.0,
                }),
                10,
                Rect {
                    i0: 0,
                    i1: w as i64 - 1,
                    j0: 0,
                    j1: h as i64 - 1,
                },
            );
        }
        mask
    }

    #[test]
    fn dda_is_exact_floor_division() {
        for d in [1i64, 3, 256, 1000, 123_457] {
            for m0 in [-1_000_000i64, -257, -1, 0, 1, 5, 999_999] {
                for step in [-70_001i64, -256, -1, 0, 1, 255, 1_000_003] {
                    let mut dda = Dda::new(m0, d, step);
                    for row in 0..50 {
                        assert_eq!(
                            dda.q,
                            (m0 + step * row).div_euclid(d),
                            "{m0} {d} {step} {row}"
                        );
                        dda.advance();
                    }
                }
            }
        }
    }

    #[test]
    fn top_left_rule_covers_each_centre_once() {
        // A square split along its diagonal, with pixel centres exactly on every edge: the union covers each
        // centre of [1, 5) × [1, 5) once (left and top edges in, right and bottom out).
        let (w, h) = (8, 8);
        let a = (1.0, 1.0);
        let b = (5.0, 1.0);
        let c = (5.0, 5.0);
        let d = (1.0, 5.0);
        let m1 = canvas_mask(w, h, &[[a, b, c]]);
        let m2 = canvas_mask(w, h, &[[a, c, d]]);
        for j in 0..h {
            for i in 0..w {
                let inside = (1..5).contains(&i) && (1..5).contains(&j);
                let n = usize::from(m1[j * w + i] != 0) + usize::from(m2[j * w + i] != 0);
                assert_eq!(n, usize::from(inside), "pixel ({i}, {j})");
            }
        }
    }

    #[test]
    fn fan_of_triangles_has_no_cracks_or_overlaps() {
        // 12 triangles around a centre at a non-integer position: every pixel centre inside the dodecagon is
        // covered exactly once.
        let (w, h) = (40, 40);
        let centre = (19.37, 20.11);
        let pts: Vec<(f64, f64)> = (0..12)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 12.0;
                (centre.0 + 15.0 * t.cos(), centre.1 + 15.0 * t.sin())
            })
            .collect();
        let mut count = vec![0u32; w * h];
        for k in 0..12 {
            let m = canvas_mask(w, h, &[[centre, pts[k], pts[(k + 1) % 12]]]);
            for (c, v) in count.iter_mut().zip(&m) {
                *c += u32::from(*v != 0);
            }
        }
        assert!(count.iter().all(|&c| c <= 1));
        assert_eq!(count[20 * w + 19], 1);
        let covered: u32 = count.iter().sum();
        // Area of the dodecagon: 3 r²; pixel-centre count is within its perimeter of it.
        assert!(
            (f64::from(covered) - 3.0 * 225.0).abs() < 2.0 * 15.0 * 6.3,
            "{covered}"
        );
    }
}
