//! Shared helpers: analytic ray–cylinder silhouettes and IoU.

use std::sync::Arc;

use kinseg_kinematics::PsmFrames;
use kinseg_render::{AttachFrame, Camera, Part, PartLabel, Scene, SceneTool, ToolModel, TriMesh};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A finite solid cylinder: axis z of `pose`, radius `radius_m`, from `z_m[0]` to `z_m[1]` along it.
#[derive(Debug, Clone, Copy)]
pub struct Cylinder {
    pub pose: Isometry3<f64>,
    pub radius_m: f64,
    pub z_m: [f64; 2],
}

impl Cylinder {
    /// The cylinder from `a` to `b` (camera frame) with radius `r`.
    pub fn between(a: Vector3<f64>, b: Vector3<f64>, radius_m: f64) -> Self {
        let axis = b - a;
        let rot = UnitQuaternion::rotation_between(&Vector3::z(), &axis)
            .unwrap_or_else(UnitQuaternion::identity);
        Self {
            pose: Isometry3::from_parts(Translation3::from(a), rot),
            radius_m,
            z_m: [0.0, axis.norm()],
        }
    }

    /// Does the ray `s·d` (camera centre at the origin, `d.z = 1`, so `s` is the depth) meet the solid at a
    /// depth `≥ z_near_m`? The independent reference: ray–cylinder and ray–slab intervals.
    pub fn hit(&self, d: &Vector3<f64>, z_near_m: f64) -> bool {
        let inv = self.pose.inverse();
        let o = inv * Point3::origin();
        let dl = inv.rotation * d;
        // Slab along the axis.
        let (mut lo, mut hi) = (z_near_m, f64::INFINITY);
        if dl.z.abs() < 1e-15 {
            if o.z < self.z_m[0] || o.z > self.z_m[1] {
                return false;
            }
        } else {
            let (s0, s1) = ((self.z_m[0] - o.z) / dl.z, (self.z_m[1] - o.z) / dl.z);
            lo = lo.max(s0.min(s1));
            hi = hi.min(s0.max(s1));
        }
        // Infinite cylinder: |o_xy + s d_xy|² ≤ r².
        let a = dl.x * dl.x + dl.y * dl.y;
        let b = 2.0 * (o.x * dl.x + o.y * dl.y);
        let c = o.x * o.x + o.y * o.y - self.radius_m * self.radius_m;
        if a < 1e-18 {
            if c > 0.0 {
                return false;
            }
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc < 0.0 {
                return false;
            }
            let q = disc.sqrt();
            lo = lo.max((-b - q) / (2.0 * a));
            hi = hi.min((-b + q) / (2.0 * a));
        }
        lo <= hi
    }

    /// The reference mask (0/255) through `camera`'s pixel centres.
    pub fn reference(&self, camera: &Camera, z_near_m: f64) -> Vec<u8> {
        let (w, h) = (camera.width_px, camera.height_px);
        let mut out = vec![0u8; camera.pixel_count()];
        for j in 0..h {
            for i in 0..w {
                if let Some(d) = camera.pixel_ray(f64::from(i), f64::from(j)) {
                    if self.hit(&d, z_near_m) {
                        out[(j * w + i) as usize] = 255;
                    }
                }
            }
        }
        out
    }

    /// The reference of a supersampled render: 255 where at least half of the `s × s` sub-pixel centres
    /// `(i + (a + ½)/s − ½, j + (b + ½)/s − ½)` see the cylinder.
    pub fn reference_supersampled(&self, camera: &Camera, s: u32, z_near_m: f64) -> Vec<u8> {
        let (w, h) = (camera.width_px, camera.height_px);
        let sf = f64::from(s);
        let mut out = vec![0u8; camera.pixel_count()];
        for j in 0..h {
            for i in 0..w {
                let mut n = 0;
                for b in 0..s {
                    for a in 0..s {
                        let u = f64::from(i) + (f64::from(a) + 0.5) / sf - 0.5;
                        let v = f64::from(j) + (f64::from(b) + 0.5) / sf - 0.5;
                        if camera
                            .pixel_ray(u, v)
                            .is_some_and(|d| self.hit(&d, z_near_m))
                        {
                            n += 1;
                        }
                    }
                }
                if 2 * n >= s * s && n > 0 {
                    out[(j * w + i) as usize] = 255;
                }
            }
        }
        out
    }

    /// A one-part scene with this cylinder meshed with `segments` sides.
    pub fn scene(&self, segments: u32) -> Scene {
        let mesh = TriMesh::cylinder_z(self.radius_m, self.z_m, segments).unwrap();
        let part = Part::new("cylinder", PartLabel::Shaft, AttachFrame::Link(1), mesh).unwrap();
        let model = Arc::new(ToolModel::from_parts("cylinder", vec![part]).unwrap());
        Scene {
            tools: vec![SceneTool {
                model,
                frames: PsmFrames {
                    links: vec![self.pose],
                    ..PsmFrames::default()
                },
            }],
        }
    }
}

/// Intersection over union of two masks (non-zero = set).
pub fn iou(a: &[u8], b: &[u8]) -> f64 {
    let (mut inter, mut union) = (0usize, 0usize);
    for (x, y) in a.iter().zip(b) {
        let (x, y) = (*x != 0, *y != 0);
        inter += usize::from(x && y);
        union += usize::from(x || y);
    }
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

/// Number of set pixels.
pub fn count(mask: &[u8]) -> usize {
    mask.iter().filter(|v| **v != 0).count()
}

/// A rotation from rows, for readable poses.
#[allow(dead_code)]
pub fn rot(rows: [[f64; 3]; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&nalgebra::Matrix3::from_fn(
        |i, j| rows[i][j],
    )))
}
