//! The options that say how `--data` is read, for `kinseg train`, `kinseg predict` and `kinseg compare`: one
//! definition, flattened into the three.

use std::path::Path;

use anyhow::{bail, Context};
use clap::Args;
use kinseg_data::{Dataset, DatasetFormat, EndoVisSplit};

/// The dataset's layout and, for EndoVis, its split.
#[derive(Debug, Args)]
pub struct DatasetArgs {
    /// Layout of --data: kinseg (manifest.toml), endovis2017 (instrument_dataset_K/) or endovis2018 (seq_K/);
    /// detected from the folder when absent.
    #[arg(long, value_name = "FORMAT")]
    pub format: Option<String>,
    /// Which EndoVis folders form which split, by number: `train=1-6;val=7;test=8` (folders not listed are not
    /// read). Default: 2017 `train=1-6;val=7;test=8`, 2018 `train=1,3,4,6-8,10-14;val=16;test=2,5,9,15`.
    #[arg(long, value_name = "SPLIT")]
    pub endovis_split: Option<String>,
}

/// An opened dataset and the layout it was read in.
#[derive(Debug)]
pub struct OpenedDataset {
    /// The dataset.
    pub dataset: Dataset,
    /// Its layout.
    pub format: DatasetFormat,
}

impl DatasetArgs {
    /// Opens `path` in the given or detected layout.
    pub fn open(&self, path: &Path) -> anyhow::Result<OpenedDataset> {
        let format = match &self.format {
            Some(name) => name
                .parse::<DatasetFormat>()
                .with_context(|| format!("--format {name:?}"))?,
            None => DatasetFormat::detect(path)?,
        };
        let split = self
            .endovis_split
            .as_deref()
            .map(|t| {
                t.parse::<EndoVisSplit>()
                    .with_context(|| format!("--endovis-split {t:?}"))
            })
            .transpose()?;
        let dataset = Dataset::open_any(path, Some(format), split.as_ref()).with_context(|| {
            format!(
                "{}: cannot open the dataset (format {format})",
                path.display()
            )
        })?;
        Ok(OpenedDataset { dataset, format })
    }
}

impl OpenedDataset {
    /// Fails, before any frame is read, when a frame has no ground truth (a recording's dataset until a
    /// green-screen take is added); `what` says what needs it.
    pub fn require_ground_truth(&self, what: &str) -> anyhow::Result<()> {
        if self.dataset.has_ground_truth() {
            return Ok(());
        }
        let videos: Vec<&str> = self
            .dataset
            .videos
            .iter()
            .filter(|v| v.frames.iter().any(|f| f.ground_truth.is_empty()))
            .map(|v| v.name.as_str())
            .collect();
        bail!(
            "{}: video(s) {} have no ground truth, which {what} needs (add a green-screen take: kinseg \
             groundtruth, then `ground_truth = \"…\"` for the video in manifest.toml)",
            self.dataset.source.display(),
            videos.join(", ")
        )
    }

    /// Fails, before any frame is read, when `methods` (the requested methods that take simulated masks) is
    /// not empty and the dataset has no simulated masks.
    pub fn require_sim_masks(&self, methods: &[&str]) -> anyhow::Result<()> {
        if methods.is_empty() || self.dataset.has_simulated_masks() {
            return Ok(());
        }
        bail!(
            "{}: the dataset {:?} (format {}) has no simulated masks (no kinematics to render them from), \
             which {} need(s); the image-only methods work on it: ternausnet11, rasnet",
            self.dataset.source.display(),
            self.dataset.name,
            self.format,
            methods.join(", ")
        )
    }
}
