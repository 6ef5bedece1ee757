//! Clipping in 3-D and projection: the near plane and the guard band as planes, Sutherland–Hodgman clipping of
//! triangles, and the pinhole projection to fixed-point pixel coordinates.

use nalgebra::Vector3;

use super::SUBPIXEL;
use crate::camera::Camera;

/// Outcode bit of the near plane (the first of the clip volume's planes).
pub(super) const NEAR: u8 = 1;

/// A projected vertex: fixed-point pixel coordinates (1/256 px) and `1/z`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Projected {
    pub(super) x: i64,
    pub(super) y: i64,
    pub(super) inv_z: f64,
}

/// `n · p + d ≥ 0` inside.
#[derive(Debug, Clone, Copy)]
pub(super) struct Plane {
    n: Vector3<f64>,
    d: f64,
}

impl Plane {
    #[inline]
    fn dist(&self, p: &Vector3<f64>) -> f64 {
        self.n.dot(p) + self.d
    }
}

/// The near plane and the guard band's four side planes (one image size around the image).
#[derive(Debug, Clone, Copy)]
pub(super) struct ClipVolume {
    pub(super) planes: [Plane; 5],
    pub(super) z_near_m: f64,
    pub(super) fx: f64,
    pub(super) fy: f64,
    pub(super) cx: f64,
    pub(super) cy: f64,
}

impl ClipVolume {
    pub(super) fn new(camera: &Camera, z_near_m: f64) -> Self {
        let (fx, fy, cx, cy) = (camera.fx_px, camera.fy_px, camera.cx_px, camera.cy_px);
        let g = f64::from(camera.width_px.max(camera.height_px));
        let (u0, u1) = (-g, f64::from(camera.width_px) - 1.0 + g);
        let (v0, v1) = (-g, f64::from(camera.height_px) - 1.0 + g);
        let plane = |x: f64, y: f64, z: f64, d: f64| Plane {
            n: Vector3::new(x, y, z),
            d,
        };
        Self {
            planes: [
                plane(0.0, 0.0, 1.0, -z_near_m),
                plane(fx, 0.0, cx - u0, 0.0),
                plane(-fx, 0.0, u1 - cx, 0.0),
                plane(0.0, fy, cy - v0, 0.0),
                plane(0.0, -fy, v1 - cy, 0.0),
            ],
            z_near_m,
            fx,
            fy,
            cx,
            cy,
        }
    }

    #[inline]
    pub(super) fn outcode(&self, p: &Vector3<f64>) -> u8 {
        let mut code = 0;
        for (k, plane) in self.planes.iter().enumerate() {
            if plane.dist(p) < 0.0 {
                code |= 1 << k;
            }
        }
        code
    }

    #[inline]
    pub(super) fn project(&self, p: &Vector3<f64>) -> Projected {
        let inv_z = 1.0 / p.z;
        let u = self.fx * p.x * inv_z + self.cx;
        let v = self.fy * p.y * inv_z + self.cy;
        Projected {
            x: to_fixed(u),
            y: to_fixed(v),
            inv_z,
        }
    }
}

/// `round(u · 256)` without libm: the offset keeps the value positive so that truncation is floor.
#[inline]
pub(super) fn to_fixed(u: f64) -> i64 {
    const OFFSET: f64 = (1u64 << 40) as f64;
    let u = u.clamp(-1e9, 1e9);
    (u * SUBPIXEL as f64 + 0.5 + OFFSET) as i64 - (1i64 << 40)
}

/// A convex polygon of at most 8 vertices (a triangle clipped by 5 planes).
#[derive(Debug, Clone, Copy)]
pub(super) struct Polygon {
    pub(super) v: [Vector3<f64>; 8],
    pub(super) len: usize,
}

impl Polygon {
    pub(super) fn triangle(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> Self {
        let mut v = [Vector3::zeros(); 8];
        v[0] = a;
        v[1] = b;
        v[2] = c;
        Self { v, len: 3 }
    }

    /// Sutherland–Hodgman against one plane. Intersections are computed from the inside end of an edge, so both
    /// triangles sharing the edge get the same point; on the near plane z is set exactly.
    pub(super) fn clip(&self, plane: &Plane, is_near: bool, z_near_m: f64) -> Self {
        let mut out = Self {
            v: [Vector3::zeros(); 8],
            len: 0,
        };
        let mut push = |p: Vector3<f64>| {
            if out.len < 8 {
                out.v[out.len] = p;
                out.len += 1;
            }
        };
        for i in 0..self.len {
            let cur = self.v[i];
            let next = self.v[(i + 1) % self.len];
            let (dc, dn) = (plane.dist(&cur), plane.dist(&next));
            let (cur_in, next_in) = (dc >= 0.0, dn >= 0.0);
            if cur_in {
                push(cur);
            }
            if cur_in != next_in {
                let (pin, pout, din, dout) = if cur_in {
                    (cur, next, dc, dn)
                } else {
                    (next, cur, dn, dc)
                };
                let t = din / (din - dout);
                let mut p = pin + (pout - pin) * t;
                if is_near {
                    p.z = z_near_m;
                }
                push(p);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_point_rounds_to_nearest() {
        assert_eq!(to_fixed(0.0), 0);
        assert_eq!(to_fixed(1.0), 256);
        assert_eq!(to_fixed(-1.0), -256);
        assert_eq!(to_fixed(-0.001), 0);
        assert_eq!(to_fixed(-0.003), -1);
        assert_eq!(to_fixed(2.5 / 256.0), 3);
    }

    #[test]
    fn clipping_keeps_the_inside() {
        let plane = Plane {
            n: Vector3::new(0.0, 0.0, 1.0),
            d: -1.0,
        };
        let p = Polygon::triangle(
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 2.0),
            Vector3::new(0.0, 1.0, 2.0),
        );
        let c = p.clip(&plane, true, 1.0);
        assert_eq!(c.len, 4);
        assert!(c.v[..c.len].iter().all(|v| v.z >= 1.0));
    }
}
