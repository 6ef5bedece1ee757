//! Preprocessing of SPEC §4: crop the dVRK SD frame's side artefacts, then resize to the networks' input size
//! (256 × 320 by default). Frames resize with Catmull–Rom (bicubic, better than bilinear), masks with nearest
//! neighbour so they stay binary.

use crate::resample::{self, Filter};
use image::{GrayImage, RgbImage};
use serde::{Deserialize, Serialize};

use crate::error::DataError;

/// A crop rectangle in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Crop {
    /// Left edge.
    pub x: u32,
    /// Top edge.
    pub y: u32,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
}

/// Crop and resize.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Preprocess {
    /// The crop applied first; `None` keeps the whole frame.
    pub crop: Option<Crop>,
    /// Output height (px).
    pub height: u32,
    /// Output width (px).
    pub width: u32,
}

/// The default crop of a 720×576 dVRK SD frame: 36 px off each side (the dark bands and the interlacing
/// artefacts at the SD frame's left and right edges) and 29 px top and bottom, which keeps the 4:5 aspect of the
/// 256×320 output (648×518 → 320×256 with 0.1 % anisotropy). The paper does not give its crop: this is ours.
pub const DVRK_SD_CROP: Crop = Crop {
    x: 36,
    y: 29,
    width: 648,
    height: 518,
};

/// EndoVis 2017's usual crop of its 1920×1080 frames (SPEC §4): 1280×1024 at x = 320, y = 28.
pub const ENDOVIS_CROP: Crop = Crop {
    x: 320,
    y: 28,
    width: 1280,
    height: 1024,
};

/// How a dataset says which part of its frames the networks see (the manifest's `crop`): the frames' own rule
/// for their size (the default), the whole frame, or a rectangle.
///
/// In the manifest: `crop = "auto"` (the default when absent: [`Preprocess::for_frame_size`]), `crop = "none"`
/// (the whole frame: synthetic frames have no side artefacts), `crop = "dvrk-sd"`, `crop = "endovis-2017"`, or
/// `crop = { x = 36, y = 29, width = 648, height = 518 }`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CropRule {
    /// By frame size ([`Preprocess::for_frame_size`]): the dVRK SD crop for 720×576, EndoVis's for 1920×1080.
    #[default]
    Auto,
    /// The whole frame.
    None,
    /// This rectangle.
    Rect(Crop),
}

impl CropRule {
    /// The crop for a frame of `width × height` (`None`: the whole frame).
    pub fn resolve(self, width: u32, height: u32) -> Option<Crop> {
        match self {
            Self::Auto => Preprocess::for_frame_size(width, height).crop,
            Self::None => None,
            Self::Rect(c) => Some(c),
        }
    }
}

impl std::str::FromStr for CropRule {
    type Err = DataError;
    fn from_str(s: &str) -> Result<Self, DataError> {
        match s {
            "auto" => Ok(Self::Auto),
            "none" => Ok(Self::None),
            "dvrk-sd" => Ok(Self::Rect(DVRK_SD_CROP)),
            "endovis-2017" => Ok(Self::Rect(ENDOVIS_CROP)),
            other => Err(DataError::Invalid(format!(
                "unknown crop {other:?}; expected auto, none, dvrk-sd, endovis-2017 or {{ x, y, width, height }}"
            ))),
        }
    }
}

impl std::fmt::Display for CropRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Auto => f.write_str("auto"),
            Self::None => f.write_str("none"),
            Self::Rect(c) if *c == DVRK_SD_CROP => f.write_str("dvrk-sd"),
            Self::Rect(c) if *c == ENDOVIS_CROP => f.write_str("endovis-2017"),
            Self::Rect(c) => write!(f, "{}×{} at ({}, {})", c.width, c.height, c.x, c.y),
        }
    }
}

/// The manifest's spelling: a name, or a table.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum CropRuleRepr {
    Name(String),
    Rect(Crop),
}

impl Serialize for CropRule {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Rect(c) if *c != DVRK_SD_CROP && *c != ENDOVIS_CROP => {
                CropRuleRepr::Rect(*c).serialize(s)
            }
            other => CropRuleRepr::Name(other.to_string()).serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for CropRule {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match CropRuleRepr::deserialize(d)? {
            CropRuleRepr::Name(n) => n.parse().map_err(serde::de::Error::custom),
            CropRuleRepr::Rect(c) => Ok(Self::Rect(c)),
        }
    }
}

impl Default for Preprocess {
    fn default() -> Self {
        Self {
            crop: Some(DVRK_SD_CROP),
            height: 256,
            width: 320,
        }
    }
}

impl Preprocess {
    /// The preprocessing for a frame of `width × height`: the dVRK SD crop for 720×576 frames, EndoVis's
    /// 1280×1024 crop for its 1920×1080 frames, none for other sizes; output 256×320.
    pub fn for_frame_size(width: u32, height: u32) -> Self {
        let crop = match (width, height) {
            (720, 576) => Some(DVRK_SD_CROP),
            (1920, 1080) => Some(ENDOVIS_CROP),
            _ => None,
        };
        Self {
            crop,
            ..Self::default()
        }
    }

    /// The preprocessing of a frame of `width × height` under `rule`, output `height_px × width_px`.
    pub fn with_rule(rule: CropRule, frame: (u32, u32), height_px: u32, width_px: u32) -> Self {
        Self {
            crop: rule.resolve(frame.0, frame.1),
            height: height_px,
            width: width_px,
        }
    }

    fn check(&self, w: u32, h: u32) -> Result<(), DataError> {
        if self.width == 0 || self.height == 0 {
            return Err(DataError::Invalid(format!(
                "output size {}×{} must be positive",
                self.width, self.height
            )));
        }
        if let Some(c) = self.crop {
            let fits = c.width > 0
                && c.height > 0
                && c.x.checked_add(c.width).is_some_and(|r| r <= w)
                && c.y.checked_add(c.height).is_some_and(|b| b <= h);
            if !fits {
                return Err(DataError::Invalid(format!(
                    "crop {}×{} at ({}, {}) does not fit a {w}×{h} image",
                    c.width, c.height, c.x, c.y
                )));
            }
        }
        Ok(())
    }

    /// Crops and resizes a frame (Catmull–Rom; [`crate::resample`], bit for bit `image`'s resize of the crop).
    pub fn frame(&self, frame: &RgbImage) -> Result<RgbImage, DataError> {
        let (w, h) = frame.dimensions();
        self.check(w, h)?;
        let rect = match self.crop {
            Some(c) => (c.x, c.y, c.width, c.height),
            None => (0, 0, w, h),
        };
        Ok(resample::resize_rgb(
            frame,
            rect,
            self.width,
            self.height,
            Filter::CatmullRom,
        ))
    }

    /// Crops and resizes a mask (nearest neighbour: the values stay those of the input).
    pub fn mask(&self, mask: &GrayImage) -> Result<GrayImage, DataError> {
        let (w, h) = mask.dimensions();
        self.check(w, h)?;
        let (cx, cy, cw, ch) = match self.crop {
            Some(c) => (c.x, c.y, c.width, c.height),
            None => (0, 0, w, h),
        };
        // Nearest with pixel centres: output (ox, oy) takes input (cx + floor((ox + 0.5)·cw/W), …).
        let src_x: Vec<u32> = (0..self.width)
            .map(|ox| {
                cx + (((2 * u64::from(ox) + 1) * u64::from(cw)) / (2 * u64::from(self.width)))
                    as u32
            })
            .collect();
        let mut out = GrayImage::new(self.width, self.height);
        for oy in 0..self.height {
            let sy = cy
                + (((2 * u64::from(oy) + 1) * u64::from(ch)) / (2 * u64::from(self.height))) as u32;
            for (ox, &sx) in src_x.iter().enumerate() {
                out.put_pixel(ox as u32, oy, *mask.get_pixel(sx, sy));
            }
        }
        Ok(out)
    }
}
