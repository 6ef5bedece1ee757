//! The distortion remap: the pinhole raster that covers a distorted camera's undistorted footprint, and where
//! each output (sub-)pixel looks it up.

use crate::camera::Camera;

/// Where output (sub-)pixels look up the internal pinhole raster of a distorted camera.
#[derive(Debug, Clone)]
pub(super) struct RemapCache {
    pub(super) camera: Camera,
    pub(super) supersample: u32,
    pub(super) internal: Camera,
    /// `s²` entries per output pixel, row-major: index into the internal raster or `u32::MAX`.
    pub(super) index: Vec<u32>,
}

/// The pinhole raster covering a distorted camera's footprint and each output sub-pixel's index into it.
pub(super) fn build_remap(camera: &Camera, s: u32) -> RemapCache {
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    let su = s as usize;
    let sf = f64::from(s);
    let ss = su * su;
    // Undistorted normalised coordinates of every sub-pixel centre (NaN: none).
    let mut rays = Vec::with_capacity(w * h * ss);
    let (wf, hf) = (w as f64, h as f64);
    let (mut x_min, mut x_max, mut y_min, mut y_max) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for j in 0..h {
        for i in 0..w {
            for k in 0..ss {
                let (a, b) = ((k % su) as f64, (k / su) as f64);
                let u = i as f64 + (a + 0.5) / sf - 0.5;
                let v = j as f64 + (b + 0.5) / sf - 0.5;
                let ray = camera.pixel_ray(u, v).map(|r| [r.x, r.y]).filter(|[x, y]| {
                    // Within one image size around the pinhole image.
                    let (up, vp) = (
                        camera.fx_px * x + camera.cx_px,
                        camera.fy_px * y + camera.cy_px,
                    );
                    up > -wf && up < 2.0 * wf && vp > -hf && vp < 2.0 * hf
                });
                if let Some([x, y]) = ray {
                    x_min = x_min.min(x);
                    x_max = x_max.max(x);
                    y_min = y_min.min(y);
                    y_max = y_max.max(y);
                }
                rays.push(ray);
            }
        }
    }
    if x_min > x_max {
        (x_min, x_max, y_min, y_max) = (0.0, 0.0, 0.0, 0.0);
    }
    // The pinhole raster is at least twice as fine as the output, so that the nearest-sample error is ≤ ¼ px.
    let fine = if s == 1 { 2.0 } else { sf };
    let (fx, fy) = (camera.fx_px * fine, camera.fy_px * fine);
    // One pixel of margin on each side.
    let cx = 1.0 - fx * x_min;
    let cy = 1.0 - fy * y_min;
    let width = ((fx * (x_max - x_min)).ceil() as u32 + 3).max(1);
    let height = ((fy * (y_max - y_min)).ceil() as u32 + 3).max(1);
    let internal = Camera {
        fx_px: fx,
        fy_px: fy,
        cx_px: cx,
        cy_px: cy,
        width_px: width,
        height_px: height,
        distortion: None,
        baseline_m: camera.baseline_m,
    };
    let index = rays
        .iter()
        .map(|r| match r {
            Some([x, y]) => {
                let (u, v) = (fx * x + cx, fy * y + cy);
                let (iu, iv) = ((u + 0.5).floor(), (v + 0.5).floor());
                if iu >= 0.0 && iv >= 0.0 && iu < f64::from(width) && iv < f64::from(height) {
                    (iv as usize * width as usize + iu as usize) as u32
                } else {
                    u32::MAX
                }
            }
            None => u32::MAX,
        })
        .collect();
    RemapCache {
        camera: *camera,
        supersample: s,
        internal,
        index,
    }
}
