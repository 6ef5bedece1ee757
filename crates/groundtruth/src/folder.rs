//! Whole folders: every frame of a green-screen capture against one background, in parallel, and the agreement
//! of two captures of the same motion.

use std::path::{Path, PathBuf};

use image::GrayImage;
use kinseg_io::{list_png, read_gray, read_rgb, write_png, Shard};
use rayon::prelude::*;

use crate::{mask_iou, GreenScreen, GreenScreenParams, GroundTruthError};

/// What [`masks_for_folder`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FolderSummary {
    /// Masks written.
    pub written: usize,
    /// Frames skipped because their mask existed (`skip_existing`).
    pub skipped: usize,
}

/// Which frames of a folder a run does: all of them by default; with `skip_existing`, not those whose output
/// exists; with a [`Shard`] of several, only the frames `k` (in natural order) that the shard contains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FolderJob {
    /// Keep outputs that already exist.
    pub skip_existing: bool,
    /// This run's share of the frames (default: all).
    pub shard: Shard,
}

/// Builds the mask of every PNG frame in `frames_dir` (of this `job`'s shard) against `background`, writing
/// 0/255 PNGs of the same names into `out_dir` (created). Frames run in parallel; every failing frame is
/// reported, with its path. `progress` is called once per finished frame.
pub fn masks_for_folder(
    background_path: &Path,
    frames_dir: &Path,
    out_dir: &Path,
    params: GreenScreenParams,
    job: FolderJob,
    progress: &(dyn Fn() + Sync),
) -> Result<FolderSummary, GroundTruthError> {
    let skip_existing = job.skip_existing;
    params.validate()?;
    let background = read_rgb(background_path)?;
    let all = list_png(frames_dir)?;
    if all.is_empty() {
        return Err(GroundTruthError::Empty {
            path: frames_dir.to_path_buf(),
        });
    }
    let frames: Vec<PathBuf> = all
        .into_iter()
        .enumerate()
        .filter(|(k, _)| job.shard.contains(*k))
        .map(|(_, p)| p)
        .collect();
    std::fs::create_dir_all(out_dir).map_err(|source| GroundTruthError::Write {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let results: Vec<Result<bool, GroundTruthError>> = frames
        .par_iter()
        .map_init(
            || {
                (
                    GreenScreen {
                        params,
                        ..GreenScreen::default()
                    },
                    GrayImage::new(0, 0),
                )
            },
            |(gs, mask), frame_path| {
                let out = out_dir.join(frame_path.file_name().unwrap_or_default());
                let result = if skip_existing && out.is_file() {
                    Ok(false)
                } else {
                    let frame = read_rgb(frame_path)?;
                    if frame.dimensions() != background.dimensions() {
                        return Err(GroundTruthError::SizeMismatch {
                            path: frame_path.clone(),
                            got: frame.dimensions(),
                            expected: background.dimensions(),
                            reference: background_path.to_path_buf(),
                        });
                    }
                    gs.mask_into(&frame, &background, mask)?;
                    write_png(&out, mask)
                        .map(|()| true)
                        .map_err(GroundTruthError::from)
                };
                progress();
                result
            },
        )
        .collect();
    let total = results.len();
    let mut summary = FolderSummary {
        written: 0,
        skipped: 0,
    };
    let mut errors = Vec::new();
    for r in results {
        match r {
            Ok(true) => summary.written += 1,
            Ok(false) => summary.skipped += 1,
            Err(e) => errors.push(e),
        }
    }
    if errors.is_empty() {
        Ok(summary)
    } else {
        Err(GroundTruthError::Frames { errors, total })
    }
}

/// One frame of the agreement study.
#[derive(Debug, Clone, PartialEq)]
pub struct AgreementFrame {
    /// The frame's file name.
    pub name: String,
    /// IoU of the two captures' masks.
    pub iou: f64,
}

/// IoU per frame between two folders of masks of the same motion (same file names, same sizes). Every frame
/// without a counterpart is listed in the error.
pub fn agreement_of_folders(
    a_dir: &Path,
    b_dir: &Path,
) -> Result<Vec<AgreementFrame>, GroundTruthError> {
    let a = list_png(a_dir)?;
    let b = list_png(b_dir)?;
    let names = |v: &[PathBuf]| {
        v.iter()
            .filter_map(|p| p.file_name().map(|n| n.to_owned()))
            .collect::<Vec<_>>()
    };
    let (na, nb) = (names(&a), names(&b));
    let only_a: Vec<PathBuf> = a
        .iter()
        .filter(|p| p.file_name().is_some_and(|n| !nb.contains(&n.to_owned())))
        .cloned()
        .collect();
    let only_b: Vec<PathBuf> = b
        .iter()
        .filter(|p| p.file_name().is_some_and(|n| !na.contains(&n.to_owned())))
        .cloned()
        .collect();
    if !only_a.is_empty() || !only_b.is_empty() {
        return Err(GroundTruthError::Mismatch { only_a, only_b });
    }
    if a.is_empty() {
        return Err(GroundTruthError::Empty {
            path: a_dir.to_path_buf(),
        });
    }
    let results: Vec<Result<AgreementFrame, GroundTruthError>> = a
        .par_iter()
        .zip(b.par_iter())
        .map(|(pa, pb)| {
            let (ma, mb) = (read_gray(pa)?, read_gray(pb)?);
            if ma.dimensions() != mb.dimensions() {
                return Err(GroundTruthError::SizeMismatch {
                    path: pb.clone(),
                    got: mb.dimensions(),
                    expected: ma.dimensions(),
                    reference: pa.clone(),
                });
            }
            Ok(AgreementFrame {
                name: pa
                    .file_name()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned(),
                iou: mask_iou(ma.as_raw(), mb.as_raw()),
            })
        })
        .collect();
    let total = results.len();
    let (ok, errors): (Vec<_>, Vec<_>) = results.into_iter().partition(Result::is_ok);
    if errors.is_empty() {
        Ok(ok.into_iter().filter_map(Result::ok).collect())
    } else {
        Err(GroundTruthError::Frames {
            errors: errors.into_iter().filter_map(Result::err).collect(),
            total,
        })
    }
}
