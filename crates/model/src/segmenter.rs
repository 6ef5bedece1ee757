//! The [`Segmenter`] plug-in trait: batch inference from frames (and, for some, simulated masks) to
//! probability maps. Implemented by every [`Network`] and by the non-learned [`SimOnly`] baseline.

use std::sync::Arc;

use candle_nn::ops::sigmoid;
use image::{GrayImage, ImageBuffer, Luma, RgbImage};

use crate::error::{ModelError, Result};
use crate::net::{frames_to_tensor, masks_to_tensor, Network};

/// A per-pixel tool probability in [0, 1].
pub type ProbabilityMap = ImageBuffer<Luma<f32>, Vec<f32>>;

/// A segmentation method (object-safe: pipelines hold `Box<dyn Segmenter>`).
pub trait Segmenter {
    /// Short name for reports ("ternausnet11", "rasnet", "dual", "sim-only").
    fn name(&self) -> &str;
    /// Whether [`Segmenter::predict`] needs the simulated masks.
    fn needs_sim_mask(&self) -> bool;
    /// The input size (H×W, px) frames must be resized to before [`Segmenter::predict`] (a network's
    /// training size), or `None` when the method runs on frames at their native size.
    fn input_size(&self) -> Option<(u32, u32)> {
        None
    }
    /// Probability maps at the input size, one per frame. `sims`, when given, has one mask per frame at the
    /// frames' size.
    fn predict(
        &self,
        frames: &[RgbImage],
        sims: Option<&[GrayImage]>,
    ) -> Result<Vec<ProbabilityMap>>;
}

impl Segmenter for Network {
    fn name(&self) -> &str {
        self.kind().as_str()
    }

    fn needs_sim_mask(&self) -> bool {
        self.kind().needs_sim_mask()
    }

    /// [`Network::input_size`]: the size from the checkpoint's metadata or [`Network::with_input_size`].
    fn input_size(&self) -> Option<(u32, u32)> {
        Network::input_size(self)
    }

    /// Eval mode (running batch-norm statistics); frames must be H, W divisible by 32.
    fn predict(
        &self,
        frames: &[RgbImage],
        sims: Option<&[GrayImage]>,
    ) -> Result<Vec<ProbabilityMap>> {
        if frames.is_empty() {
            return Ok(Vec::new());
        }
        let x = frames_to_tensor(frames, self.device())?;
        let sim = match (self.needs_sim_mask(), sims) {
            (true, Some(s)) => {
                check_sims(frames, s)?;
                Some(masks_to_tensor(s, self.device())?)
            }
            (true, None) => {
                return Err(ModelError::Input(format!(
                    "{} needs the simulated masks",
                    self.name()
                )))
            }
            (false, _) => None,
        };
        let p = sigmoid(&self.forward_t(&x, sim.as_ref(), false)?)?;
        let (n, _, h, w) = p.dims4()?;
        let flat = p.flatten_all()?.to_vec1::<f32>()?;
        let plane = h * w;
        (0..n)
            .map(|i| {
                ProbabilityMap::from_raw(
                    w as u32,
                    h as u32,
                    flat[i * plane..(i + 1) * plane].to_vec(),
                )
                .ok_or_else(|| ModelError::Input("probability map size".into()))
            })
            .collect()
    }
}

/// `Segmenter` for a pointer to one (`&S`, `Box<S>`, `Arc<S>`), forwarding every method.
macro_rules! forward_segmenter {
    ($($ptr:ty),+) => {$(
        impl<S: Segmenter + ?Sized> Segmenter for $ptr {
            fn name(&self) -> &str {
                (**self).name()
            }
            fn needs_sim_mask(&self) -> bool {
                (**self).needs_sim_mask()
            }
            fn input_size(&self) -> Option<(u32, u32)> {
                (**self).input_size()
            }
            fn predict(
                &self,
                frames: &[RgbImage],
                sims: Option<&[GrayImage]>,
            ) -> Result<Vec<ProbabilityMap>> {
                (**self).predict(frames, sims)
            }
        }
    )+};
}

forward_segmenter!(&S, Box<S>, Arc<S>);

fn check_sims(frames: &[RgbImage], sims: &[GrayImage]) -> Result<()> {
    if sims.len() != frames.len() {
        return Err(ModelError::Input(format!(
            "{} frames but {} simulated masks",
            frames.len(),
            sims.len()
        )));
    }
    for (i, (f, s)) in frames.iter().zip(sims).enumerate() {
        if f.dimensions() != s.dimensions() {
            return Err(ModelError::Input(format!(
                "frame {i} is {:?} but its simulated mask is {:?} (W×H)",
                f.dimensions(),
                s.dimensions()
            )));
        }
    }
    Ok(())
}

/// The non-learned baseline: the simulated mask itself is the prediction (255 → 1, 0 → 0), either at the
/// frames' native size ([`SimOnly::native`]) or, like a network, cropped and resized to an input size and back
/// ([`SimOnly::at`]: the same path as the networks, so that no method is scored on pixels another cannot see).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SimOnly {
    input_size: Option<(u32, u32)>,
}

impl SimOnly {
    /// At the frames' native size.
    pub fn native() -> Self {
        Self { input_size: None }
    }

    /// At the input size `height × width` (px), the networks' path.
    pub fn at(height: u32, width: u32) -> Self {
        Self {
            input_size: Some((height, width)),
        }
    }
}

impl Segmenter for SimOnly {
    /// "sim-only" at an input size, "sim-only (native)" at the frames' size.
    fn name(&self) -> &str {
        match self.input_size {
            Some(_) => "sim-only",
            None => "sim-only (native)",
        }
    }

    fn needs_sim_mask(&self) -> bool {
        true
    }

    /// The input size of [`SimOnly::at`]; `None` for [`SimOnly::native`].
    fn input_size(&self) -> Option<(u32, u32)> {
        self.input_size
    }

    fn predict(
        &self,
        frames: &[RgbImage],
        sims: Option<&[GrayImage]>,
    ) -> Result<Vec<ProbabilityMap>> {
        let sims =
            sims.ok_or_else(|| ModelError::Input("sim-only needs the simulated masks".into()))?;
        check_sims(frames, sims)?;
        Ok(sims
            .iter()
            .map(|s| {
                let (w, h) = s.dimensions();
                ProbabilityMap::from_fn(w, h, |x, y| {
                    Luma([f32::from(s.get_pixel(x, y).0[0]) / 255.0])
                })
            })
            .collect())
    }
}
