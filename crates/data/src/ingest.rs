//! A real recording becomes a dataset: `kinseg ingest`.
//!
//! From one bag (ROS1 `.bag`, ROS 2 folder, `.mcap` or `.db3`) holding the endoscope's images and the arms' joint
//! states, [`ingest`] writes kinseg's dataset layout (see [`crate::manifest`]) for one video:
//! ```text
//! manifest.toml                         written last: a folder without it is incomplete
//! <video>/frames/0000.png …             the camera images, decoded to RGB (rgb8, bgr8, rgba8, bgra8, mono8,
//!                                       mono16; CompressedImage JPEG or PNG)
//! <video>/kinematics/psm1.txt …         joint values of every arm at each image's stamp (the paper's 7×N / 4×N)
//! <video>/kinematics/stamps.txt         each frame's image stamp (ns since the epoch) and its message index
//! <video>/simulation/0000.png …         the simulated tool masks rendered from those joint values
//! <video>/rig.toml, camera.toml         the rig and the camera the masks were rendered with
//! <video>/ingest.json                   the report: frames written, images left out and why, each arm's stream
//! ```
//! There is no ground truth in a recording: the manifest names none, and `train`/`compare` ask for it (a
//! green-screen take through `kinseg groundtruth`); `predict` runs as is.
//!
//! # Time
//! Joint values are **linearly interpolated** at each image's stamp between the two joint messages around it, as
//! the bag reader does (messages out of stamp order are sorted first, and counted in the report). An image is left
//! out, and listed in the report with the reason, when it lies before the first or after the last joint message of
//! any arm (never extrapolated), or inside a gap between two joint messages longer than
//! [`IngestOptions::max_gap_s`] (never interpolated across a dropout). Frames are numbered in image message order.
//!
//! The bag is read twice: first the joint states of every arm (held in memory: a few MB per hour of recording),
//! then the images, streamed one at a time, so memory stays that of one frame. Where a ROS1 bag or an MCAP file
//! interleaves images and joint states in the same chunks, the first pass decompresses the image chunks too.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use image::{GrayImage, RgbImage};
use kinseg_kinematics::readers::bag::{
    read_arm_series, read_image_messages, BagOptions, ImageMessage,
};
use kinseg_kinematics::readers::rosmsg::ImagePayload;
use kinseg_kinematics::readers::series::ArmSeries;
use kinseg_kinematics::{ArmKind, ArmKinematics, KinematicsError, Rig};
use kinseg_render::{
    Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder, ToolModel,
};
use serde::Serialize;

use crate::error::DataError;
use crate::manifest::{KinematicsFiles, Manifest, Split, VideoEntry};
use crate::synth::{matrix_text, mkdir, write_text_atomic};

/// The default longest gap between two joint messages that an image may fall in (s). The dVRK publishes joint
/// states at 100 Hz or more; 100 ms is ten missed messages.
pub const DEFAULT_MAX_GAP_S: f64 = 0.1;

/// What [`ingest`] reads and how.
#[derive(Debug, Clone)]
pub struct IngestOptions {
    /// The image topic (`None`: the bag's only `Image`/`CompressedImage` topic).
    pub image_topic: Option<String>,
    /// Arms to take (`PSM1`, `ECM`, …); empty: every PSM and ECM with joint states.
    pub arms: Vec<String>,
    /// The longest gap between two joint messages an image may fall in (s).
    pub max_gap_s: f64,
    /// Use every message's record time instead of its header stamp.
    pub use_record_time: bool,
    /// The video's name (default in the CLI: the bag's file stem).
    pub video: String,
    /// The video's split in the manifest.
    pub split: Split,
    /// Where the arms stand.
    pub rig: Rig,
    /// The endoscope camera (`None`: a 60° horizontal field of view at the images' size, reported as a warning).
    pub camera: Option<Camera>,
    /// The PSMs' kinematics.
    pub arm: Arc<dyn ArmKinematics>,
    /// The instrument drawn.
    pub model: Arc<ToolModel>,
    /// Accept joint values outside the joint limits.
    pub allow_out_of_limits: bool,
}

/// An image that was not turned into a frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkippedImage {
    /// 1-based index of the image message on its topic.
    pub message: usize,
    /// Its stamp (ns since the epoch).
    pub stamp_ns: u64,
    /// Why it was left out (the first arm's cause).
    pub cause: SkipCause,
    /// Why, for every arm that does not cover it.
    pub reason: String,
}

/// One arm's joint stream as found in the bag.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmStream {
    /// `PSM1`, `ECM`, …
    pub arm: String,
    /// Joint messages read.
    pub messages: usize,
    /// Messages whose stamp is earlier than their predecessor's (sorted before interpolation).
    pub out_of_order: usize,
    /// The longest gap between consecutive joint messages (s).
    pub max_gap_s: f64,
    /// First and last joint message (s since the epoch).
    pub first_s: f64,
    /// Last joint message (s since the epoch).
    pub last_s: f64,
}

/// What [`ingest`] did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IngestReport {
    /// The bag.
    pub bag: PathBuf,
    /// The image topic read.
    pub image_topic: String,
    /// The video written.
    pub video: String,
    /// Image messages seen.
    pub images: usize,
    /// Frames written.
    pub frames: usize,
    /// Images whose stamp is earlier than the previous image's.
    pub images_out_of_order: usize,
    /// Images left out, with the reason.
    pub skipped: Vec<SkippedImage>,
    /// Every arm's joint stream.
    pub arms: Vec<ArmStream>,
    /// Frame size (width, height).
    pub frame_size: (u32, u32),
    /// Warnings (e.g. the default camera was used).
    pub warnings: Vec<String>,
}

/// Decodes an image message to RGB: raw `rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8`, `mono16` (the high byte), the
/// OpenCV spellings `8UC1`, `8UC3` (BGR) and `16UC1`, or a
/// compressed JPEG/PNG (recognised by its bytes, whatever the `format` string says). `location` names the
/// message in errors.
pub fn decode_image(payload: &ImagePayload, location: &str) -> Result<RgbImage, DataError> {
    let bad = |message: String| DataError::Parse {
        location: location.to_string(),
        message,
    };
    match payload {
        ImagePayload::Compressed { format, data } => {
            let decoded = image::load_from_memory(data).map_err(|e| {
                bad(format!(
                    "compressed image (format {format:?}, {} bytes) does not decode: {e}",
                    data.len()
                ))
            })?;
            Ok(decoded.to_rgb8())
        }
        ImagePayload::Raw {
            width,
            height,
            encoding,
            is_bigendian,
            step,
            data,
        } => {
            let (w, h, step) = (*width as usize, *height as usize, *step as usize);
            let channels = match encoding.as_str() {
                "rgb8" | "bgr8" | "8UC3" => 3,
                "rgba8" | "bgra8" => 4,
                "mono8" | "8UC1" => 1,
                "mono16" | "16UC1" => 2,
                other => {
                    return Err(bad(format!(
                        "image encoding {other:?} is not supported (expected rgb8, bgr8, rgba8, bgra8, mono8, mono16, 8UC1, 8UC3 or \
                         16UC1; debayer Bayer images before recording)"
                    )))
                }
            };
            if w == 0 || h == 0 {
                return Err(bad(format!("image is {w}×{h}: expected a non-empty image")));
            }
            let row = w
                .checked_mul(channels)
                .ok_or_else(|| bad(format!("image width {w} overflows")))?;
            if step < row {
                return Err(bad(format!(
                    "row step {step} bytes is shorter than {w} pixels of {encoding} ({row} bytes)"
                )));
            }
            let need = step
                .checked_mul(h - 1)
                .and_then(|n| n.checked_add(row))
                .ok_or_else(|| bad(format!("image {w}×{h} with step {step} overflows")))?;
            if data.len() < need {
                return Err(bad(format!(
                    "image data holds {} bytes, {w}×{h} {encoding} with step {step} needs {need}",
                    data.len()
                )));
            }
            let mut out = RgbImage::new(*width, *height);
            for (y, dst) in out.chunks_exact_mut(w * 3).enumerate() {
                let src = &data[y * step..y * step + row];
                for (d, s) in dst.chunks_exact_mut(3).zip(src.chunks_exact(channels)) {
                    let px = match encoding.as_str() {
                        "rgb8" | "rgba8" => [s[0], s[1], s[2]],
                        // OpenCV's 8UC3 is BGR.
                        "bgr8" | "bgra8" | "8UC3" => [s[2], s[1], s[0]],
                        "mono8" | "8UC1" => [s[0]; 3],
                        // mono16: the high byte of each sample.
                        _ => [if *is_bigendian { s[0] } else { s[1] }; 3],
                    };
                    d.copy_from_slice(&px);
                }
            }
            Ok(out)
        }
    }
}

fn ns_to_s(ns: u64) -> f64 {
    (ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 * 1e-9
}

/// Why an image was left out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SkipCause {
    /// Before the first joint message of an arm.
    BeforeFirst,
    /// After the last joint message of an arm.
    AfterLast,
    /// Inside a gap between two joint messages longer than allowed.
    Gap,
}

impl SkipCause {
    fn describe(self) -> &'static str {
        match self {
            Self::BeforeFirst => "before an arm's first joint message",
            Self::AfterLast => "after an arm's last joint message",
            Self::Gap => "inside a gap of an arm's joint messages",
        }
    }
}

/// Where one image falls in an arm's stream: `None` when it can be interpolated there.
fn coverage(series: &ArmSeries, t_ns: u64, max_gap_ns: u64) -> Option<(SkipCause, String)> {
    let (first, last) = (series.first_ns(), series.last_ns());
    if t_ns < first {
        return Some((
            SkipCause::BeforeFirst,
            format!(
                "before the first joint message of {} (by {:.1} ms): never extrapolated",
                series.arm,
                (first - t_ns) as f64 * 1e-6
            ),
        ));
    }
    if t_ns > last {
        return Some((
            SkipCause::AfterLast,
            format!(
                "after the last joint message of {} (by {:.1} ms): never extrapolated",
                series.arm,
                (t_ns - last) as f64 * 1e-6
            ),
        ));
    }
    let gap = series.gap_around_ns(t_ns);
    (gap > max_gap_ns).then(|| {
        (
            SkipCause::Gap,
            format!(
                "inside a {:.1} ms gap between joint messages of {} (longer than the {:.1} ms allowed)",
                gap as f64 * 1e-6,
                series.arm,
                max_gap_ns as f64 * 1e-6
            ),
        )
    })
}

/// Turns the recording `bag` into a one-video dataset under `out` (see the module docs). `out` must be missing or
/// an empty folder. `progress(frames_done)` is called after every frame. Errors name the bag, the topic and the
/// message; on an error nothing is left behind (the video's folder is removed, and `out` when this call made it).
pub fn ingest(
    bag: &Path,
    out: &Path,
    options: &IngestOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<IngestReport, DataError> {
    if options.video.is_empty()
        || options.video.contains(['/', '\\'])
        || options.video == "."
        || options.video == ".."
    {
        return Err(DataError::Invalid(format!(
            "video name {:?}: expected a plain folder name",
            options.video
        )));
    }
    match std::fs::read_dir(out) {
        Ok(mut entries) => {
            if entries.next().is_some() {
                return Err(DataError::Invalid(format!(
                    "{}: the output folder is not empty; choose a new one",
                    out.display()
                )));
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(source) => {
            return Err(DataError::Io(kinseg_io::IoError::Read {
                path: out.to_path_buf(),
                source,
            }))
        }
    }
    // From here on `out` is missing or empty: whatever is in it on an error was written by this call.
    let existed = out.exists();
    let result = ingest_into(bag, out, options, progress);
    if result.is_err() && !out.join("manifest.toml").exists() {
        let video_dir = out.join(&options.video);
        if video_dir.is_dir() {
            let _ = std::fs::remove_dir_all(&video_dir);
        }
        if !existed {
            let _ = std::fs::remove_dir(out);
        }
    }
    result
}

fn ingest_into(
    bag: &Path,
    out: &Path,
    options: &IngestOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<IngestReport, DataError> {
    if !(options.max_gap_s.is_finite() && options.max_gap_s > 0.0) {
        return Err(DataError::Invalid(format!(
            "max gap {} s: expected a positive number of seconds",
            options.max_gap_s
        )));
    }
    let file = bag.display().to_string();
    let bag_options = BagOptions {
        arms: options.arms.clone(),
        period_s: None,
        use_record_time: options.use_record_time,
    };
    let mut series = read_arm_series(bag, &bag_options)?;
    series.sort_by(|a, b| a.arm.cmp(&b.arm));
    let psms: Vec<&ArmSeries> = series.iter().filter(|s| s.kind == ArmKind::Psm).collect();
    let ecm = series.iter().find(|s| s.kind == ArmKind::Ecm);
    if psms.is_empty() {
        return Err(DataError::Invalid(format!(
            "{file}: no PSM joint states (arms found: {}); nothing to render",
            series
                .iter()
                .map(|s| s.arm.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    if psms.len() > 3 {
        return Err(DataError::Invalid(format!(
            "{file}: {} PSMs; a dataset holds at most PSM1, PSM2 and PSM3",
            psms.len()
        )));
    }
    let mut kin_names = Vec::new();
    for s in &psms {
        let lower = s.arm.to_ascii_lowercase();
        if !matches!(lower.as_str(), "psm1" | "psm2" | "psm3") {
            return Err(DataError::Invalid(format!(
                "{file}: arm {} cannot be stored in a dataset (PSM1, PSM2 or PSM3 expected); choose arms with --arms",
                s.arm
            )));
        }
        kin_names.push(lower);
    }
    let arm_streams: Vec<ArmStream> = series
        .iter()
        .map(|s| ArmStream {
            arm: s.arm.clone(),
            messages: s.len(),
            out_of_order: s.out_of_order(),
            max_gap_s: s.max_gap_ns() as f64 * 1e-9,
            first_s: ns_to_s(s.first_ns()),
            last_s: ns_to_s(s.last_ns()),
        })
        .collect();
    let max_gap_ns = (options.max_gap_s * 1e9).round() as u64;

    let video_dir = out.join(&options.video);
    let frames_dir = video_dir.join("frames");
    let sim_dir = video_dir.join("simulation");
    let kin_dir = video_dir.join("kinematics");
    for d in [&frames_dir, &sim_dir, &kin_dir] {
        mkdir(d)?;
    }

    let mut warnings = Vec::new();
    let mut skipped = Vec::new();
    let mut images = 0usize;
    let mut images_out_of_order = 0usize;
    let mut last_stamp: Option<u64> = None;
    let mut rows: Vec<Vec<Vec<f64>>> = vec![Vec::new(); psms.len()];
    let mut ecm_rows: Vec<Vec<f64>> = Vec::new();
    let mut stamps: Vec<(u64, usize)> = Vec::new();
    // Set up on the first image (its size fixes the camera).
    struct Render {
        camera: Camera,
        builder: SceneBuilder,
        raster: Rasteriser,
        scene: Scene,
        mask: GrayImage,
    }
    let mut render: Option<Render> = None;
    let mut row = Vec::with_capacity(8);
    let mut frame_size = (0, 0);

    let mut failure: Option<DataError> = None;
    let mut step = |msg: ImageMessage| -> Result<(), DataError> {
        images += 1;
        let index = msg.index + 1;
        let location = format!("{file}: {} message {index}", msg.topic);
        let t = msg.stamp_ns;
        if last_stamp.is_some_and(|p| t < p) {
            images_out_of_order += 1;
        }
        last_stamp = Some(last_stamp.map_or(t, |p| p.max(t)));
        let uncovered: Vec<(SkipCause, String)> = series
            .iter()
            .filter_map(|s| coverage(s, t, max_gap_ns))
            .collect();
        if let Some((cause, _)) = uncovered.first() {
            skipped.push(SkippedImage {
                message: index,
                stamp_ns: t,
                cause: *cause,
                reason: uncovered
                    .iter()
                    .map(|(_, r)| r.as_str())
                    .collect::<Vec<_>>()
                    .join("; "),
            });
            return Ok(());
        }
        let frame = decode_image(&msg.payload, &location)?;
        let size = frame.dimensions();
        let r = match &mut render {
            Some(r) => {
                if size != frame_size {
                    return Err(DataError::Parse {
                        location,
                        message: format!(
                            "image is {}×{}, earlier images are {}×{}: one video has one frame size",
                            size.0, size.1, frame_size.0, frame_size.1
                        ),
                    });
                }
                r
            }
            None => {
                frame_size = size;
                let camera = camera_for(options, size, &mut warnings)?;
                let builder = SceneBuilder::with_arm(
                    options.rig.clone(),
                    Arc::clone(&options.arm),
                    Arc::clone(&options.model),
                );
                builder.check_arms(psms.iter().map(|s| s.arm.as_str()))?;
                let raster = Rasteriser::new(RasterOptions::default())?;
                render.insert(Render {
                    mask: GrayImage::new(camera.width_px, camera.height_px),
                    camera,
                    builder,
                    raster,
                    scene: Scene::default(),
                })
            }
        };
        let mut qs: Vec<Vec<f64>> = Vec::with_capacity(psms.len());
        for s in &psms {
            row.clear();
            s.sample_at(t, &mut row)?;
            options
                .arm
                .check_joints(&row, options.allow_out_of_limits, &|j| match j {
                    Some(j) => format!("{location}: {} joint {} at this stamp", s.arm, j + 1),
                    None => format!("{location}: {} at this stamp", s.arm),
                })?;
            qs.push(row.clone());
        }
        let ecm_q = match ecm {
            Some(s) => {
                row.clear();
                s.sample_at(t, &mut row)?;
                let q: [f64; 4] =
                    row.get(..4)
                        .and_then(|r| r.try_into().ok())
                        .ok_or_else(|| DataError::Parse {
                            location: location.clone(),
                            message: format!(
                                "{} gives {} joint values, expected 4",
                                s.arm,
                                row.len()
                            ),
                        })?;
                options.rig.ecm_chain().check_joints(
                    &q,
                    options.allow_out_of_limits,
                    &|j| match j {
                        Some(j) => format!("{location}: {} joint {} at this stamp", s.arm, j + 1),
                        None => format!("{location}: {} at this stamp", s.arm),
                    },
                )?;
                Some(q)
            }
            None => None,
        };
        let named: Vec<(&str, &[f64])> = psms
            .iter()
            .zip(&qs)
            .map(|(s, q)| (s.arm.as_str(), &q[..]))
            .collect();
        r.builder.build_into(&named, ecm_q.as_ref(), &mut r.scene)?;
        r.raster.render(
            &r.scene,
            &r.camera,
            &mut RenderTarget::mask_only(&mut r.mask),
        )?;
        let name = format!("{:04}.png", stamps.len());
        kinseg_io::write_png(&frames_dir.join(&name), &frame)?;
        kinseg_io::write_png(&sim_dir.join(&name), &r.mask)?;
        for (dst, q) in rows.iter_mut().zip(qs) {
            dst.push(q);
        }
        if let Some(q) = ecm_q {
            ecm_rows.push(q.to_vec());
        }
        stamps.push((t, index));
        progress(stamps.len());
        Ok(())
    };
    let read = read_image_messages(
        bag,
        options.image_topic.as_deref(),
        options.use_record_time,
        &mut |msg: ImageMessage| {
            step(msg).map_err(|e| {
                let message = e.to_string();
                failure = Some(e);
                KinematicsError::Invalid {
                    location: file.clone(),
                    message,
                }
            })
        },
    );
    let image_topic = match (read, failure) {
        (_, Some(e)) => return Err(e),
        (Err(e), None) => return Err(e.into()),
        (Ok(topic), None) => topic,
    };

    let Some(render) = render else {
        let causes: Vec<String> = [SkipCause::BeforeFirst, SkipCause::AfterLast, SkipCause::Gap]
            .into_iter()
            .filter_map(|c| {
                let n = skipped.iter().filter(|s| s.cause == c).count();
                (n > 0).then(|| format!("{n} {}", c.describe()))
            })
            .collect();
        return Err(DataError::Invalid(format!(
            "{file}: none of the {images} images on {image_topic} can be lined up with every arm's joint states \
             ({}){}; nothing written",
            causes.join(", "),
            skipped
                .iter()
                .find(|s| s.cause == SkipCause::Gap)
                .or(skipped.first())
                .map(|s| format!("; e.g. image {}: {}", s.message, s.reason))
                .unwrap_or_default()
        )));
    };

    // Kinematics, stamps, rig and camera; the manifest last.
    let n = stamps.len();
    let mut kin = KinematicsFiles {
        layout: Some("joints-by-rows".into()),
        ..KinematicsFiles::default()
    };
    let rel = |p: &str| PathBuf::from(&options.video).join(p);
    for ((name, s), r) in kin_names.iter().zip(&psms).zip(&rows) {
        let width = r.first().map_or(0, Vec::len);
        let text = matrix_text(
            &format!(
                "{} joint values at each frame's image stamp, {width} × {n} (rad, rad, m, rad, rad, rad{}); from {file}",
                s.arm,
                if width == 7 { ", rad" } else { "" }
            ),
            r,
            width,
        );
        write_text_atomic(&kin_dir.join(format!("{name}.txt")), &text)?;
        let path = Some(rel(&format!("kinematics/{name}.txt")));
        match name.as_str() {
            "psm1" => kin.psm1 = path,
            "psm2" => kin.psm2 = path,
            _ => kin.psm3 = path,
        }
    }
    if let Some(s) = ecm {
        let text = matrix_text(
            &format!(
                "{} joint values at each frame's image stamp, 4 × {n} (rad, rad, m, rad); from {file}",
                s.arm
            ),
            &ecm_rows,
            4,
        );
        write_text_atomic(&kin_dir.join("ecm.txt"), &text)?;
        kin.ecm = Some(rel("kinematics/ecm.txt"));
    }
    let mut stamp_text =
        String::from("# frame image_stamp_ns image_message (1-based, on the image topic)\n");
    for (k, (t, index)) in stamps.iter().enumerate() {
        stamp_text.push_str(&format!("{k:04} {t} {index}\n"));
    }
    write_text_atomic(&kin_dir.join("stamps.txt"), &stamp_text)?;
    write_text_atomic(&video_dir.join("rig.toml"), &options.rig.to_toml_string())?;
    write_text_atomic(
        &video_dir.join("camera.toml"),
        &render.camera.to_toml_string(),
    )?;

    let report = IngestReport {
        bag: bag.to_path_buf(),
        image_topic,
        video: options.video.clone(),
        images,
        frames: n,
        images_out_of_order,
        skipped,
        arms: arm_streams,
        frame_size,
        warnings,
    };
    let json = serde_json::to_string_pretty(&report)
        .map_err(|e| DataError::Invalid(format!("the ingest report does not serialise: {e}")))?;
    write_text_atomic(&video_dir.join("ingest.json"), &json)?;

    let manifest = Manifest {
        name: options.video.clone(),
        frame_width: Some(frame_size.0),
        frame_height: Some(frame_size.1),
        // A real recording: its frames' own rule (the dVRK SD crop for 720×576).
        crop: crate::CropRule::Auto,
        videos: vec![VideoEntry {
            name: options.video.clone(),
            split: options.split,
            frames: rel("frames"),
            ground_truth: None,
            simulation: Some(rel("simulation")),
            ground_truth_name: None,
            simulation_name: None,
            kinematics: Some(kin),
            rig: Some(rel("rig.toml")),
            camera: Some(rel("camera.toml")),
        }],
    };
    let text = toml::to_string(&manifest)
        .map_err(|e| DataError::Invalid(format!("the manifest does not serialise: {e}")))?;
    write_text_atomic(&out.join("manifest.toml"), &text)?;
    Ok(report)
}

/// The camera for images of `size`: the given one (resized when only the resolution differs), or a 60° horizontal
/// field of view.
fn camera_for(
    options: &IngestOptions,
    size: (u32, u32),
    warnings: &mut Vec<String>,
) -> Result<Camera, DataError> {
    match &options.camera {
        Some(c) if (c.width_px, c.height_px) == size => Ok(*c),
        Some(c) => {
            let (cw, ch) = (u64::from(c.width_px), u64::from(c.height_px));
            if cw * u64::from(size.1) != ch * u64::from(size.0) {
                return Err(DataError::Invalid(format!(
                    "the camera is {}×{} but the images are {}×{}: a different aspect ratio, so it is not this \
                     camera's calibration",
                    c.width_px, c.height_px, size.0, size.1
                )));
            }
            warnings.push(format!(
                "the camera is {}×{}, the images {}×{}: its intrinsics were scaled to the images",
                c.width_px, c.height_px, size.0, size.1
            ));
            Ok(c.resized(size.0, size.1)?)
        }
        None => {
            warnings.push(format!(
                "no camera calibration given: masks rendered with a 60° horizontal field of view at {}×{} (pass \
                 the endoscope's calibration for masks that line up)",
                size.0, size.1
            ));
            Ok(Camera::from_hfov(size.0, size.1, 60f64.to_radians())?)
        }
    }
}
