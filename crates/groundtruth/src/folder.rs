//! Whole folders: every frame of a green-screen capture against one background, in parallel, and the agreement
//! of two captures of the same motion.

use std::path::{Path, PathBuf};

use image::{GrayImage, RgbImage};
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

/// The sorted PNG files directly inside `dir`.
pub fn png_files(dir: &Path) -> Result<Vec<PathBuf>, GroundTruthError> {
    let read = |source| GroundTruthError::Read {
        path: dir.to_path_buf(),
        source,
    };
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(read)? {
        let path = entry.map_err(read)?.path();
        let is_png = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"));
        if is_png && path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

fn decode(path: &Path) -> Result<image::DynamicImage, GroundTruthError> {
    let bytes = std::fs::read(path).map_err(|source| GroundTruthError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    image::load_from_memory_with_format(&bytes, image::ImageFormat::Png).map_err(|e| {
        GroundTruthError::Decode {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    })
}

/// Reads an RGB PNG (grey and RGBA are converted).
pub fn read_rgb(path: &Path) -> Result<RgbImage, GroundTruthError> {
    Ok(decode(path)?.into_rgb8())
}

/// Reads a mask PNG as 8-bit grey.
pub fn read_gray(path: &Path) -> Result<GrayImage, GroundTruthError> {
    Ok(decode(path)?.into_luma8())
}

/// Writes a grey PNG atomically: a temporary file in the same folder, renamed over `path` once complete.
pub fn write_gray_atomic(path: &Path, mask: &GrayImage) -> Result<(), GroundTruthError> {
    write_png_atomic(
        path,
        mask.as_raw(),
        mask.width(),
        mask.height(),
        image::ExtendedColorType::L8,
    )
}

/// Writes bytes atomically: a temporary file in the same folder, renamed over `path` once complete.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<(), GroundTruthError> {
    use std::io::Write;
    let werr = |source| GroundTruthError::Write {
        path: path.to_path_buf(),
        source,
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut builder = tempfile::Builder::new();
    builder.prefix(".kinseg-").suffix(".tmp");
    // Like any other output (rw for all, less the umask), not the temporary file's private 0600.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder.tempfile_in(dir).map_err(werr)?;
    tmp.write_all(bytes).map_err(werr)?;
    tmp.persist(path).map_err(|e| werr(e.error))?;
    Ok(())
}

/// Writes an RGB PNG atomically.
pub fn write_rgb_atomic(path: &Path, frame: &RgbImage) -> Result<(), GroundTruthError> {
    write_png_atomic(
        path,
        frame.as_raw(),
        frame.width(),
        frame.height(),
        image::ExtendedColorType::Rgb8,
    )
}

/// Writes raw 8-bit pixels as a PNG atomically (fast compression): a temporary file in the same folder, renamed
/// over `path` once complete, so an interrupted run never leaves a truncated file under the final name.
pub fn write_png_atomic(
    path: &Path,
    raw: &[u8],
    width: u32,
    height: u32,
    color: image::ExtendedColorType,
) -> Result<(), GroundTruthError> {
    let mut bytes = Vec::with_capacity(raw.len() / 4 + 1024);
    let encoder = image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    );
    image::ImageEncoder::write_image(encoder, raw, width, height, color).map_err(|e| {
        GroundTruthError::Write {
            path: path.to_path_buf(),
            source: std::io::Error::other(e),
        }
    })?;
    write_bytes_atomic(path, &bytes)
}

/// Which frames of a folder a run does: all of them by default; with `skip_existing`, not those whose output
/// exists; with `num_shards` > 1, only the sorted frames `k` with `k mod num_shards == shard_index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FolderJob {
    /// Keep outputs that already exist.
    pub skip_existing: bool,
    /// This run's shard (0-based).
    pub shard_index: usize,
    /// Number of shards (≥ 1).
    pub num_shards: usize,
}

impl Default for FolderJob {
    fn default() -> Self {
        Self {
            skip_existing: false,
            shard_index: 0,
            num_shards: 1,
        }
    }
}

impl FolderJob {
    /// Whether item `k` of the sorted list belongs to this run's shard.
    pub fn owns(&self, k: usize) -> bool {
        k % self.num_shards.max(1) == self.shard_index
    }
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
    let all = png_files(frames_dir)?;
    if all.is_empty() {
        return Err(GroundTruthError::Empty {
            path: frames_dir.to_path_buf(),
        });
    }
    let frames: Vec<PathBuf> = all
        .into_iter()
        .enumerate()
        .filter(|(k, _)| job.owns(*k))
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
                    write_gray_atomic(&out, mask).map(|()| true)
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
    let a = png_files(a_dir)?;
    let b = png_files(b_dir)?;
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
