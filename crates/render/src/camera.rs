//! The endoscope camera: pinhole intrinsics with optional Brown–Conrady distortion, in OpenCV conventions.
//!
//! # Conventions
//! - **Frame**: the OpenCV camera frame, x right, y down, z forward (into the scene). Poses come from
//!   [`kinseg_kinematics::Rig::psm_base_in_camera_cv`], the one place where the dVRK camera frame (X left, Y up,
//!   Z forward) is flipped (`diag(−1, −1, 1)`). Nothing in this crate flips again.
//! - **Pixels**: OpenCV's: pixel `(i, j)` (column, row) has its *centre* at `(u, v) = (i, j)` and covers
//!   `[i − ½, i + ½] × [j − ½, j + ½]`; `u = fx·x/z + cx`, `v = fy·y/z + cy` for the ideal pinhole. A pixel belongs
//!   to a tool when its centre does (or, with supersampling, when most of its sub-pixel centres do).
//! - **Distortion**: OpenCV's Brown–Conrady model on normalised coordinates `x' = x/z`, `y' = y/z`, `r² = x'² + y'²`:
//!   `x'' = x'(1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x'y' + p2 (r² + 2x'²)`,
//!   `y'' = y'(1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2y'²) + 2 p2 x'y'`, then `u = fx·x'' + cx`, `v = fy·y'' + cy`.
//! - **Stereo**: the rig's camera is the *left* camera; the right camera sits `baseline_m` along +x, with the
//!   same intrinsics (a rectified pair).
//!
//! # TOML
//! ```toml
//! fx = 623.5382907247958   # focal lengths (px), > 0
//! fy = 623.5382907247958
//! cx = 360.0               # principal point (px)
//! cy = 288.0
//! width = 720              # image size (px), > 0
//! height = 576
//! baseline_m = 0.0055      # optional: stereo baseline (m), > 0
//! [distortion]             # optional; missing coefficients are 0
//! k1 = -0.1
//! k2 = 0.02
//! p1 = 0.0
//! p2 = 0.0
//! k3 = 0.0
//! ```

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{toml_error, RenderError, Result};

/// Largest accepted image side (px): keeps a typo from allocating gigabytes.
pub const MAX_SIDE_PX: u32 = 16_384;

/// Brown–Conrady (OpenCV `k1, k2, p1, p2, k3`) distortion coefficients.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Distortion {
    /// Radial r² coefficient.
    pub k1: f64,
    /// Radial r⁴ coefficient.
    pub k2: f64,
    /// First tangential coefficient.
    pub p1: f64,
    /// Second tangential coefficient.
    pub p2: f64,
    /// Radial r⁶ coefficient.
    pub k3: f64,
}

impl Distortion {
    /// True when every coefficient is zero (the ideal pinhole).
    pub fn is_zero(&self) -> bool {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
            .iter()
            .all(|c| *c == 0.0)
    }

    /// Distorts normalised coordinates `(x', y')` to `(x'', y'')`.
    pub fn apply(&self, x: f64, y: f64) -> [f64; 2] {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        [
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        ]
    }

    /// Jacobian of [`Distortion::apply`] at `(x, y)`, rows `[∂x''/∂x, ∂x''/∂y]`, `[∂y''/∂x, ∂y''/∂y]`.
    fn jacobian(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d radial / d r² .
        let d_radial = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let (p1, p2) = (self.p1, self.p2);
        [
            [
                radial + x * d_radial * 2.0 * x + 2.0 * p1 * y + p2 * 6.0 * x,
                x * d_radial * 2.0 * y + 2.0 * p1 * x + p2 * 2.0 * y,
            ],
            [
                y * d_radial * 2.0 * x + p1 * 2.0 * x + 2.0 * p2 * y,
                radial + y * d_radial * 2.0 * y + p1 * 6.0 * y + 2.0 * p2 * x,
            ],
        ]
    }

    /// Inverts [`Distortion::apply`]: the normalised `(x', y')` whose distorted image is `(xd, yd)`, by Newton's
    /// method from `(xd, yd)`. `None` where it does not converge to 1e-12 or the model folds there (Jacobian
    /// determinant ≤ 0: the polynomial is no longer a valid lens model at that radius).
    pub fn invert(&self, xd: f64, yd: f64) -> Option<[f64; 2]> {
        if self.is_zero() {
            return Some([xd, yd]);
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..100 {
            let [fx, fy] = self.apply(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            let j = self.jacobian(x, y);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if det.is_nan() || det <= 0.0 || !det.is_finite() {
                return None;
            }
            if ex.abs() < 1e-12 && ey.abs() < 1e-12 {
                return Some([x, y]);
            }
            let dx = (j[1][1] * ex - j[0][1] * ey) / det;
            let dy = (-j[1][0] * ex + j[0][0] * ey) / det;
            x -= dx;
            y -= dy;
            if !x.is_finite() || !y.is_finite() {
                return None;
            }
        }
        None
    }
}

/// Which camera of a stereo pair renders.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum StereoView {
    /// The rig's camera.
    #[default]
    Left,
    /// The camera `baseline_m` along the left camera's +x.
    Right,
}

impl std::str::FromStr for StereoView {
    type Err = RenderError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "left" => Ok(Self::Left),
            "right" => Ok(Self::Right),
            other => Err(RenderError::Option {
                option: "view",
                value: other.to_string(),
                expected: "left or right",
            }),
        }
    }
}

/// A pinhole camera with optional distortion and stereo baseline (OpenCV conventions, see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Horizontal focal length (px).
    pub fx_px: f64,
    /// Vertical focal length (px).
    pub fy_px: f64,
    /// Principal point, column (px).
    pub cx_px: f64,
    /// Principal point, row (px).
    pub cy_px: f64,
    /// Image width (px).
    pub width_px: u32,
    /// Image height (px).
    pub height_px: u32,
    /// Lens distortion; `None` (or all zeros) is the ideal pinhole.
    pub distortion: Option<Distortion>,
    /// Stereo baseline (m): the right camera's offset along the left camera's +x.
    pub baseline_m: Option<f64>,
}

impl Default for Camera {
    /// SPEC §2: 720×576 with a 60° horizontal field of view, `fx = fy = 360 / tan 30° ≈ 623.54`, `cx = 360`,
    /// `cy = 288`, no distortion, no baseline.
    fn default() -> Self {
        let fx = 360.0 / (30.0_f64).to_radians().tan();
        Self {
            fx_px: fx,
            fy_px: fx,
            cx_px: 360.0,
            cy_px: 288.0,
            width_px: 720,
            height_px: 576,
            distortion: None,
            baseline_m: None,
        }
    }
}

impl Camera {
    /// A pinhole camera of `width_px × height_px` with horizontal field of view `hfov_rad`, square pixels and the
    /// principal point at the image centre (`cx = width/2`, `cy = height/2`, as the SPEC's default).
    pub fn from_hfov(width_px: u32, height_px: u32, hfov_rad: f64) -> Result<Self> {
        if !(hfov_rad > 0.0 && hfov_rad < std::f64::consts::PI) {
            return Err(RenderError::Option {
                option: "hfov_rad",
                value: hfov_rad.to_string(),
                expected: "a field of view in (0, π) radians",
            });
        }
        let f = 0.5 * f64::from(width_px) / (0.5 * hfov_rad).tan();
        let camera = Self {
            fx_px: f,
            fy_px: f,
            cx_px: 0.5 * f64::from(width_px),
            cy_px: 0.5 * f64::from(height_px),
            width_px,
            height_px,
            distortion: None,
            baseline_m: None,
        };
        camera.validate("camera")?;
        Ok(camera)
    }

    /// The same camera scaled to `width_px × height_px` (e.g. 320×256 from 720×576): focal lengths scale with
    /// each side, the principal point keeps its place relative to the pixel grid (pixel centres at integers).
    pub fn resized(&self, width_px: u32, height_px: u32) -> Result<Self> {
        let sx = f64::from(width_px) / f64::from(self.width_px);
        let sy = f64::from(height_px) / f64::from(self.height_px);
        let camera = Self {
            fx_px: self.fx_px * sx,
            fy_px: self.fy_px * sy,
            cx_px: (self.cx_px + 0.5) * sx - 0.5,
            cy_px: (self.cy_px + 0.5) * sy - 0.5,
            width_px,
            height_px,
            ..*self
        };
        camera.validate("camera")?;
        Ok(camera)
    }

    /// Checks every field: focal lengths positive and finite, principal point finite, sizes in
    /// `1 ..= MAX_SIDE_PX`, distortion coefficients finite, baseline positive and finite. `source` names the file
    /// in the error.
    pub fn validate(&self, source: &str) -> Result<()> {
        let err =
            |field: &'static str, value: String, expected: &'static str| RenderError::Camera {
                source_name: source.to_string(),
                field,
                value,
                expected,
            };
        for (field, v) in [("fx", self.fx_px), ("fy", self.fy_px)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(err(
                    field,
                    v.to_string(),
                    "the focal length must be a positive, finite number of pixels",
                ));
            }
        }
        for (field, v) in [("cx", self.cx_px), ("cy", self.cy_px)] {
            if !v.is_finite() {
                return Err(err(
                    field,
                    v.to_string(),
                    "the principal point must be a finite number of pixels",
                ));
            }
        }
        for (field, v) in [("width", self.width_px), ("height", self.height_px)] {
            if v == 0 || v > MAX_SIDE_PX {
                return Err(err(
                    field,
                    v.to_string(),
                    "the image side must be 1 … 16384 pixels",
                ));
            }
        }
        if let Some(d) = &self.distortion {
            for (field, v) in [
                ("distortion.k1", d.k1),
                ("distortion.k2", d.k2),
                ("distortion.p1", d.p1),
                ("distortion.p2", d.p2),
                ("distortion.k3", d.k3),
            ] {
                if !v.is_finite() {
                    return Err(err(
                        field,
                        v.to_string(),
                        "distortion coefficients must be finite",
                    ));
                }
            }
        }
        if let Some(b) = self.baseline_m {
            if !(b.is_finite() && b > 0.0) {
                return Err(err(
                    "baseline_m",
                    b.to_string(),
                    "the stereo baseline must be a positive, finite length in metres",
                ));
            }
        }
        Ok(())
    }

    /// Number of pixels, `width × height`.
    pub fn pixel_count(&self) -> usize {
        self.width_px as usize * self.height_px as usize
    }

    /// The distortion when it is set and not all zeros.
    pub fn active_distortion(&self) -> Option<&Distortion> {
        self.distortion.as_ref().filter(|d| !d.is_zero())
    }

    /// The same intrinsics without distortion.
    pub fn pinhole(&self) -> Self {
        Self {
            distortion: None,
            ..*self
        }
    }

    /// Projects a point of the OpenCV camera frame (m) to pixel coordinates `(u, v)` (distortion applied when
    /// set); `None` for points with `z ≤ 0`.
    pub fn project(&self, p_cv: &Vector3<f64>) -> Option<[f64; 2]> {
        if p_cv.z.is_nan() || p_cv.z <= 0.0 {
            return None;
        }
        let (mut x, mut y) = (p_cv.x / p_cv.z, p_cv.y / p_cv.z);
        if let Some(d) = self.active_distortion() {
            [x, y] = d.apply(x, y);
        }
        Some([self.fx_px * x + self.cx_px, self.fy_px * y + self.cy_px])
    }

    /// The viewing ray through pixel coordinates `(u, v)` as a direction with `z = 1` (distortion removed when
    /// set); `None` where the distortion model cannot be inverted.
    pub fn pixel_ray(&self, u: f64, v: f64) -> Option<Vector3<f64>> {
        let (xd, yd) = ((u - self.cx_px) / self.fx_px, (v - self.cy_px) / self.fy_px);
        let [x, y] = match self.active_distortion() {
            Some(d) => d.invert(xd, yd)?,
            None => [xd, yd],
        };
        Some(Vector3::new(x, y, 1.0))
    }

    /// The transform from the left (rig) camera frame to `view`'s camera frame (both OpenCV): identity for
    /// the left view, a shift of `−baseline_m` along x for the right one. Fails for the right view without a
    /// baseline.
    pub fn view_from_left(&self, view: StereoView) -> Result<Isometry3<f64>> {
        match view {
            StereoView::Left => Ok(Isometry3::identity()),
            StereoView::Right => {
                let b = self.baseline_m.ok_or(RenderError::Option {
                    option: "view",
                    value: "right".into(),
                    expected: "a camera with `baseline_m` set (stereo) for the right view",
                })?;
                Ok(Isometry3::from_parts(
                    Translation3::new(-b, 0.0, 0.0),
                    UnitQuaternion::identity(),
                ))
            }
        }
    }

    /// Reads a camera from a file in any format kinseg accepts: its TOML (`.toml`), a ROS `camera_info` YAML, an
    /// OpenCV FileStorage YAML (`.yaml`/`.yml`) or XML (`.xml`); without those extensions the content decides.
    /// A stereo file gives the left camera (see [`crate::camera_files`]).
    pub fn from_file(path: &Path) -> Result<Self> {
        crate::camera_files::camera_from_file(path, StereoView::Left)
    }

    /// Reads a camera from one file or two (a ROS `camera_info` pair, left then right, or OpenCV's
    /// `intrinsics.yml` + `extrinsics.yml`), holding the intrinsics of `view`'s camera and the pair's baseline
    /// (see [`crate::camera_files`]).
    pub fn from_files<P: AsRef<Path>>(paths: &[P], view: StereoView) -> Result<Self> {
        crate::camera_files::camera_from_files(paths, view)
    }

    /// Reads a camera from a TOML file (see the module docs) and validates it; errors name the file and field.
    pub fn from_toml_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| RenderError::io(path, e))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates a camera from TOML text; `source` names it in errors.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self> {
        let file: CameraFile = toml::from_str(text).map_err(|e| toml_error(text, source, &e))?;
        let camera = Self {
            fx_px: file.fx,
            fy_px: file.fy,
            cx_px: file.cx,
            cy_px: file.cy,
            width_px: file.width,
            height_px: file.height,
            distortion: file.distortion,
            baseline_m: file.baseline_m,
        };
        camera.validate(source)?;
        Ok(camera)
    }

    /// The camera as TOML (round-trips through [`Camera::from_toml_str`]).
    pub fn to_toml_string(&self) -> String {
        let file = CameraFile {
            fx: self.fx_px,
            fy: self.fy_px,
            cx: self.cx_px,
            cy: self.cy_px,
            width: self.width_px,
            height: self.height_px,
            baseline_m: self.baseline_m,
            distortion: self.distortion,
        };
        toml::to_string_pretty(&file).unwrap_or_default()
    }

    /// The pinhole camera of a render `factor`× finer in each direction (supersampling): pixel `(i, j)` of this
    /// camera is covered by the `factor × factor` fine pixels `(factor·i + a, factor·j + b)`, so
    /// `c' = factor·c + (factor − 1)/2`.
    pub(crate) fn supersampled(&self, factor: u32) -> Self {
        let s = f64::from(factor);
        Self {
            fx_px: self.fx_px * s,
            fy_px: self.fy_px * s,
            cx_px: self.cx_px * s + 0.5 * (s - 1.0),
            cy_px: self.cy_px * s + 0.5 * (s - 1.0),
            width_px: self.width_px * factor,
            height_px: self.height_px * factor,
            distortion: None,
            baseline_m: self.baseline_m,
        }
    }
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    width: u32,
    height: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    baseline_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    distortion: Option<Distortion>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_60_degrees() {
        let c = Camera::default();
        assert!((c.fx_px - 623.538_290_724_795_8).abs() < 1e-9);
        let hfov = 2.0 * (360.0 / c.fx_px).atan();
        assert!((hfov.to_degrees() - 60.0).abs() < 1e-12);
        assert_eq!(Camera::from_hfov(720, 576, 60f64.to_radians()).unwrap(), c);
    }

    #[test]
    fn projection_follows_opencv() {
        let c = Camera::default();
        // A point right of and below the axis lands right of and below the principal point.
        let [u, v] = c.project(&Vector3::new(0.01, 0.02, 0.1)).unwrap();
        assert!((u - (c.fx_px * 0.1 + 360.0)).abs() < 1e-9);
        assert!((v - (c.fy_px * 0.2 + 288.0)).abs() < 1e-9);
        assert!(c.project(&Vector3::new(0.0, 0.0, -0.1)).is_none());
    }

    #[test]
    fn distortion_round_trips() {
        let d = Distortion {
            k1: -0.2,
            k2: 0.05,
            p1: 0.001,
            p2: -0.002,
            k3: 0.01,
        };
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.5, 0.4), (0.55, 0.45)] {
            let [xd, yd] = d.apply(x, y);
            let [xu, yu] = d.invert(xd, yd).unwrap();
            assert!(
                (xu - x).abs() < 1e-10 && (yu - y).abs() < 1e-10,
                "{x} {y} -> {xu} {yu}"
            );
        }
        // Jacobian against finite differences.
        let (x, y, h) = (0.31, -0.27, 1e-6);
        let j = d.jacobian(x, y);
        let fd = |dx: f64, dy: f64| {
            let a = d.apply(x + dx, y + dy);
            let b = d.apply(x - dx, y - dy);
            [(a[0] - b[0]) / (2.0 * h), (a[1] - b[1]) / (2.0 * h)]
        };
        let cx = fd(h, 0.0);
        let cy = fd(0.0, h);
        assert!((j[0][0] - cx[0]).abs() < 1e-6 && (j[1][0] - cx[1]).abs() < 1e-6);
        assert!((j[0][1] - cy[0]).abs() < 1e-6 && (j[1][1] - cy[1]).abs() < 1e-6);
    }

    #[test]
    fn toml_round_trip_and_errors() {
        let c = Camera {
            distortion: Some(Distortion {
                k1: -0.1,
                ..Distortion::default()
            }),
            baseline_m: Some(0.005),
            ..Camera::default()
        };
        let text = c.to_toml_string();
        assert_eq!(Camera::from_toml_str(&text, "x.toml").unwrap(), c);
        let bad = "fx = 0.0\nfy = 600.0\ncx = 1.0\ncy = 1.0\nwidth = 10\nheight = 10\n";
        let msg = Camera::from_toml_str(bad, "cam.toml")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("cam.toml") && msg.contains("`fx`"), "{msg}");
        let bad = "fx = 600.0\nfy = -1.0\ncx = 1.0\ncy = 1.0\nwidth = 10\nheight = 10\n";
        assert!(Camera::from_toml_str(bad, "c")
            .unwrap_err()
            .to_string()
            .contains("`fy`"));
        let bad = "fx = 600.0\nfy = 600.0\ncx = nan\ncy = 1.0\nwidth = 10\nheight = 10\n";
        assert!(Camera::from_toml_str(bad, "c")
            .unwrap_err()
            .to_string()
            .contains("`cx`"));
        let bad = "fx = 600.0\nfy = 600.0\ncx = 1.0\ncy = 1.0\nwidth = 0\nheight = 10\n";
        assert!(Camera::from_toml_str(bad, "c")
            .unwrap_err()
            .to_string()
            .contains("`width`"));
        let bad = "fx = 600.0\nfy = 600.0\ncx = 1.0\ncy = 1.0\nwidth = 10\nheight = 10\nzoom = 2\n";
        assert!(Camera::from_toml_str(bad, "c.toml")
            .unwrap_err()
            .to_string()
            .starts_with("c.toml:7"));
    }

    #[test]
    fn resize_and_supersample_keep_pixel_centres() {
        let c = Camera::default();
        let small = c.resized(320, 256).unwrap();
        // The principal point's position relative to the image is kept: (cx + ½)/W constant.
        assert!(((small.cx_px + 0.5) / 320.0 - (c.cx_px + 0.5) / 720.0).abs() < 1e-12);
        let s = c.supersampled(3);
        // Fine pixel 3i+1 (the middle one) has its centre where coarse pixel i has its centre.
        let p = Vector3::new(0.013, -0.007, 0.1);
        let [u, v] = c.project(&p).unwrap();
        let [us, vs] = s.project(&p).unwrap();
        assert!((us - (3.0 * u + 1.0)).abs() < 1e-9 && (vs - (3.0 * v + 1.0)).abs() < 1e-9);
    }

    #[test]
    fn right_view_needs_baseline() {
        let c = Camera::default();
        assert!(c.view_from_left(StereoView::Right).is_err());
        let s = Camera {
            baseline_m: Some(0.005),
            ..c
        };
        let t = s.view_from_left(StereoView::Right).unwrap();
        // A point straight ahead of the left camera is left of the right camera's axis.
        assert!((t * nalgebra::Point3::new(0.0, 0.0, 0.1)).x < 0.0);
    }
}
