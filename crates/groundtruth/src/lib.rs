//! kinseg-groundtruth: green-screen ground truth (SPEC §4) and the agreement study of repeated captures.
//!
//! The paper records each motion twice: over tissue (the frames) and over an OLED green screen, plus one image
//! of the screen without tools. A pixel is tool when the L1 norm of its RGB difference to that background image
//! exceeds a threshold: `Σ_c |frame_c − background_c| > τ`, with τ on the 0…765 scale of 8-bit channels.
//! The paper gives no τ; the default here, [`DEFAULT_THRESHOLD`], is a parameter. Optional clean-up: a
//! morphological opening and closing with square structuring elements and the removal of small components.
//!
//! Buffers are caller-owned: a [`GreenScreen`] keeps its scratch space and writes into a mask the caller
//! reuses across frames; [`masks_for_folder`] runs one per rayon worker.

#![warn(missing_docs)]

mod error;
mod folder;
pub mod morphology;

pub use error::GroundTruthError;
pub use folder::{
    agreement_of_folders, masks_for_folder, AgreementFrame, FolderJob, FolderSummary,
};
pub use kinseg_io::Shard;

use image::{GrayImage, RgbImage};

/// Default L1 threshold τ on the 0…765 scale: a clear margin over the sensor noise of a static scene (a few units
/// per channel) and well under the difference between a green screen and a metallic or dark tool.
pub const DEFAULT_THRESHOLD: u32 = 90;

/// Parameters of the green-screen mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GreenScreenParams {
    /// A pixel is tool when `Σ_c |frame_c − background_c| > threshold` (0…765).
    pub threshold: u32,
    /// Radius (px) of the square opening that removes specks; 0 = none.
    pub open_radius_px: u32,
    /// Radius (px) of the square closing that fills pinholes; 0 = none.
    pub close_radius_px: u32,
    /// Connected tool regions (8-connected) smaller than this many pixels are removed; 0 = keep all.
    pub min_area_px: u32,
}

impl Default for GreenScreenParams {
    fn default() -> Self {
        Self {
            threshold: DEFAULT_THRESHOLD,
            open_radius_px: 0,
            close_radius_px: 0,
            min_area_px: 0,
        }
    }
}

impl GreenScreenParams {
    /// Checks the parameters' ranges.
    pub fn validate(&self) -> Result<(), GroundTruthError> {
        if self.threshold >= 765 {
            return Err(GroundTruthError::InvalidParameter {
                name: "threshold",
                value: self.threshold.to_string(),
                expected: "an L1 threshold below 765 (three 8-bit channels)",
            });
        }
        for (name, r) in [
            ("open radius", self.open_radius_px),
            ("close radius", self.close_radius_px),
        ] {
            if r > 64 {
                return Err(GroundTruthError::InvalidParameter {
                    name,
                    value: r.to_string(),
                    expected: "a radius of at most 64 px",
                });
            }
        }
        Ok(())
    }
}

/// The L1 threshold alone: `out[p] = 255` where `Σ_c |frame_c − background_c| > threshold`, else 0.
///
/// The three slices are interleaved RGB (`frame`, `background`: 3 bytes per pixel) and one byte per pixel (`out`);
/// lengths must agree (checked by [`GreenScreen::mask_pixels_into`]).
pub fn l1_threshold(frame: &[u8], background: &[u8], threshold: u32, out: &mut [u8]) {
    for ((f, b), o) in frame
        .chunks_exact(3)
        .zip(background.chunks_exact(3))
        .zip(out.iter_mut())
    {
        let d = u32::from(f[0].abs_diff(b[0]))
            + u32::from(f[1].abs_diff(b[1]))
            + u32::from(f[2].abs_diff(b[2]));
        *o = if d > threshold { 255 } else { 0 };
    }
}

/// A green-screen mask builder with its own scratch buffers: one per thread.
#[derive(Debug, Clone, Default)]
pub struct GreenScreen {
    /// The parameters.
    pub params: GreenScreenParams,
    scratch: morphology::Scratch,
}

impl GreenScreen {
    /// A builder with validated parameters.
    pub fn new(params: GreenScreenParams) -> Result<Self, GroundTruthError> {
        params.validate()?;
        Ok(Self {
            params,
            scratch: morphology::Scratch::default(),
        })
    }

    /// The mask of `frame` against `background` into `out` (resized to the frame's size when it differs).
    pub fn mask_into(
        &mut self,
        frame: &RgbImage,
        background: &RgbImage,
        out: &mut GrayImage,
    ) -> Result<(), GroundTruthError> {
        if frame.dimensions() != background.dimensions() {
            return Err(GroundTruthError::SizeMismatch {
                path: "frame".into(),
                got: frame.dimensions(),
                expected: background.dimensions(),
                reference: "background".into(),
            });
        }
        let (w, h) = frame.dimensions();
        if out.dimensions() != (w, h) {
            *out = GrayImage::new(w, h);
        }
        self.mask_pixels_into(
            frame.as_raw(),
            background.as_raw(),
            w as usize,
            h as usize,
            out,
        )
    }

    /// [`GreenScreen::mask_into`] on raw buffers (for callers that hold pixels elsewhere, e.g. numpy arrays):
    /// `frame` and `background` interleaved RGB of `width × height` pixels, `out` one byte per pixel. Fails when a
    /// length does not match the size.
    pub fn mask_pixels_into(
        &mut self,
        frame: &[u8],
        background: &[u8],
        width: usize,
        height: usize,
        out: &mut [u8],
    ) -> Result<(), GroundTruthError> {
        let n = width * height;
        for (buffer, got, expected) in [
            ("frame", frame.len(), 3 * n),
            ("background", background.len(), 3 * n),
            ("mask", out.len(), n),
        ] {
            if got != expected {
                return Err(GroundTruthError::BufferLength {
                    buffer,
                    got,
                    expected,
                    width,
                    height,
                });
            }
        }
        l1_threshold(frame, background, self.params.threshold, out);
        let (w, h) = (width, height);
        let p = self.params;
        if p.open_radius_px > 0 {
            morphology::open(out, w, h, p.open_radius_px as usize, &mut self.scratch);
        }
        if p.close_radius_px > 0 {
            morphology::close(out, w, h, p.close_radius_px as usize, &mut self.scratch);
        }
        if p.min_area_px > 0 {
            morphology::remove_small_components(
                out,
                w,
                h,
                p.min_area_px as usize,
                &mut self.scratch,
            );
        }
        Ok(())
    }
}

/// IoU of two masks (non-zero = tool); two empty masks agree perfectly (1.0), as in SPEC §6.
pub fn mask_iou(a: &[u8], b: &[u8]) -> f64 {
    let (mut inter, mut union) = (0u64, 0u64);
    for (&x, &y) in a.iter().zip(b) {
        let (x, y) = (x != 0, y != 0);
        inter += u64::from(x & y);
        union += u64::from(x | y);
    }
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}
