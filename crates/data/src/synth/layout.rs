//! The files of a synthetic dataset: per video its folders, `rig.toml`, `rig_true.toml` (evaluation only, not in
//! the manifest), `camera.toml`, the kinematics files and `meta.csv`, then `manifest.toml`; [`generate`] writes
//! them and renders every frame.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use image::RgbImage;
use kinseg_groundtruth::{FolderJob, GreenScreen, GreenScreenParams};
use kinseg_kinematics::readers::matrix::{parse_matrix, Layout};
use kinseg_kinematics::{ArmKind, Recording, Rig};
use kinseg_render::{Camera, RasterOptions, Rasteriser, Scene, SceneBuilder};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::frame::{render_frame, FrameResult, VideoCtx, Work};
use super::plan::{mix, plan_video, split_counts, SynthConfig, VideoPlan, SYNTH_STAMP};
use super::texture::{GREEN, PALETTES};
use crate::error::DataError;
use crate::manifest::{KinematicsFiles, Manifest, Split, VideoEntry};
use crate::truth::true_rig_path;

/// Which part of a dataset one run generates: groundtruth's [`FolderJob`] with videos as the items (videos `v`
/// that the job's [`Shard`](kinseg_io::Shard) contains, `v mod count == index`, are this run's).
/// `skip_existing` does not rewrite frames whose three images exist; they are still computed, so `meta.csv` and the summary stay exact and the output is
/// byte-identical to an uninterrupted run.
pub type SynthJob = FolderJob;

/// Per-video figures of a generated dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoSummary {
    /// Video name.
    pub name: String,
    /// Split.
    pub split: Split,
    /// Median IoU between the simulated mask and the ground truth (frames where either is non-empty).
    pub median_sim_iou: f64,
    /// Frames with the two tools overlapping in the image.
    pub overlap_frames: usize,
    /// Frames with a tool cut by the image border.
    pub cut_frames: usize,
    /// Frames without any tool pixel.
    pub empty_frames: usize,
}

fn video_entry(name: &str, split: Split) -> VideoEntry {
    let rel = |p: &str| PathBuf::from(name).join(p);
    VideoEntry {
        name: name.to_string(),
        split,
        frames: rel("frames"),
        ground_truth: Some(rel("ground_truth")),
        simulation: Some(rel("simulation")),
        ground_truth_name: None,
        simulation_name: None,
        kinematics: Some(KinematicsFiles {
            psm1: Some(rel("kinematics/psm1.txt")),
            psm2: Some(rel("kinematics/psm2.txt")),
            psm3: None,
            ecm: Some(rel("kinematics/ecm.txt")),
            layout: Some("joints-by-rows".into()),
        }),
        rig: Some(rel("rig.toml")),
        camera: Some(rel("camera.toml")),
    }
}

/// A joint matrix in the paper's layout (rows = joints, columns = time steps: the first `joints` values of each
/// step), values in Rust's shortest round-trip form so that reading the file gives back the exact `f64`s that were
/// rendered.
pub(crate) fn matrix_text<S: AsRef<[f64]>>(header: &str, steps: &[S], joints: usize) -> String {
    let mut s = format!("# {header}\n");
    for j in 0..joints {
        let row: Vec<String> = steps
            .iter()
            .filter_map(|q| q.as_ref().get(j))
            .map(|v| format!("{v}"))
            .collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    s
}

pub(crate) fn write_text_atomic(path: &Path, text: &str) -> Result<(), DataError> {
    Ok(kinseg_io::write_atomic(path, text.as_bytes())?)
}

pub(crate) fn mkdir(path: &Path) -> Result<(), DataError> {
    std::fs::create_dir_all(path).map_err(|source| {
        DataError::Io(kinseg_io::IoError::Write {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// The rig `rig_true.toml` holds: the true rig (the bases the frames were rendered with) with each PSM's
/// `joint_offsets` = −bias, so that recorded values + offsets = true values (up to encoder noise and clamping).
fn true_rig_of(plan: &VideoPlan) -> Rig {
    let mut rig = plan.true_rig.clone();
    for (arm, bias) in ["PSM1", "PSM2"].iter().zip(&plan.bias) {
        if let Some(m) = rig.arms.get_mut(*arm) {
            for (d, b) in m.joint_offsets.iter_mut().zip(bias) {
                *d = -b;
            }
        }
    }
    rig
}

/// Records `cfg`'s settings in `out` ([`SYNTH_STAMP`]). A folder already stamped with other settings is refused,
/// naming the first setting that differs, before anything is written: with `skip_existing` its files would be
/// kept among this job's, and without it the other dataset's files that this one does not overwrite (more
/// frames, more videos) would stay, and frames are found by listing, so either way two datasets would mix.
fn check_stamp(out: &Path, cfg: &SynthConfig, skip_existing: bool) -> Result<(), DataError> {
    let path = out.join(SYNTH_STAMP);
    let ours = cfg.stamp();
    match std::fs::read_to_string(&path) {
        Ok(theirs) if theirs == ours => return Ok(()),
        Ok(theirs) => {
            let differs = theirs
                .lines()
                .zip(ours.lines())
                .find(|(a, b)| a != b)
                .map(|(a, b)| format!("`{a}` there, `{b}` for this job"))
                .unwrap_or_else(|| "another record".to_string());
            let why = if skip_existing {
                "--skip-existing would keep its files among this job's"
            } else {
                "its files that this job does not overwrite would stay among this job's"
            };
            return Err(DataError::Invalid(format!(
                "{}: the folder holds a dataset of other settings ({differs}); {why}: remove the folder or choose another",
                path.display()
            )));
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(source) => {
            return Err(DataError::Io(kinseg_io::IoError::Read { path, source }));
        }
    }
    write_text_atomic(&path, &ours)
}

/// Generates the dataset under `out` (this `job`'s videos); `progress` is called once per finished frame.
/// `manifest.toml` is written last, and only once every video of the dataset is complete (its `meta.csv`
/// exists), so a dataset that opens is whole.
pub fn generate(
    out: &Path,
    cfg: &SynthConfig,
    job: SynthJob,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<VideoSummary>, DataError> {
    generate_with(out, cfg, job, progress, &|_| {})
}

/// [`generate`] with each video's plan passed through `adjust` before anything is written (tests render the
/// same frames without their tissue covers this way).
pub(super) fn generate_with(
    out: &Path,
    cfg: &SynthConfig,
    job: SynthJob,
    progress: &(dyn Fn() + Sync),
    adjust: &dyn Fn(&mut VideoPlan),
) -> Result<Vec<VideoSummary>, DataError> {
    if job.shard.count == 0 || job.shard.index >= job.shard.count {
        return Err(DataError::Invalid(format!(
            "shard {} of {}: expected 0 ≤ shard index < number of shards",
            job.shard.index, job.shard.count
        )));
    }
    let (n_train, n_val, _) = split_counts(cfg.videos)?;
    if cfg.frames == 0 {
        return Err(DataError::Invalid(
            "--frames 0: need at least one frame per video".into(),
        ));
    }
    if cfg.width < 32 || cfg.height < 32 {
        return Err(DataError::Invalid(format!(
            "size {}×{}: need at least 32×32",
            cfg.width, cfg.height
        )));
    }
    mkdir(out)?;
    check_stamp(out, cfg, job.skip_existing)?;
    let psm = Arc::clone(&cfg.robot.arm);
    let model = Arc::clone(&cfg.robot.model);
    let cam = Camera::from_hfov(cfg.width, cfg.height, 60f64.to_radians())?;
    let mut entries = Vec::with_capacity(cfg.videos);
    let mut summaries = Vec::with_capacity(cfg.videos);
    for v in 0..cfg.videos {
        let split = if v < n_train {
            Split::Train
        } else if v < n_train + n_val {
            Split::Val
        } else {
            Split::Test
        };
        let name = format!("video{:02}", v + 1);
        entries.push(video_entry(&name, split));
        if !job.shard.contains(v) {
            continue;
        }
        let mut plan = plan_video(cfg, v, split, &*psm);
        adjust(&mut plan);
        let dir = out.join(&plan.name);
        let dirs = (
            dir.join("frames"),
            dir.join("ground_truth"),
            dir.join("simulation"),
        );
        for d in [&dirs.0, &dirs.1, &dirs.2, &dir.join("kinematics")] {
            mkdir(d)?;
        }
        // Files first, then render the simulated masks from what the files say (exact reproduction).
        let rig_text = Rig::default().to_toml_string();
        write_text_atomic(&dir.join("rig.toml"), &rig_text)?;
        // Evaluation only, not in the manifest: the truth a calibration should recover.
        write_text_atomic(
            &true_rig_path(out, &plan.name),
            &true_rig_of(&plan).to_toml_string(),
        )?;
        let cam_text = cam.to_toml_string();
        write_text_atomic(&dir.join("camera.toml"), &cam_text)?;
        let nominal_rig = Rig::from_toml_str(&rig_text, "rig.toml")?;
        let file_cam = Camera::from_toml_str(&cam_text, "camera.toml")?;
        let mut recorded = Recording::new();
        for (a, arm) in ["psm1", "psm2"].iter().enumerate() {
            let steps: Vec<[f64; 7]> = plan.recorded_q.iter().map(|q| q[a]).collect();
            let text = matrix_text(
                &format!(
                    "{} recorded joint values, 7 × {} (rad, rad, m, rad, rad, rad, rad)",
                    arm.to_uppercase(),
                    cfg.frames
                ),
                &steps,
                7,
            );
            write_text_atomic(&dir.join("kinematics").join(format!("{arm}.txt")), &text)?;
            let back = parse_matrix(&text, arm, ArmKind::Psm, Some(Layout::JointsByRows))?;
            recorded.insert(arm.to_uppercase(), back)?;
        }
        let ecm_steps = vec![[0.0; 7]; cfg.frames];
        write_text_atomic(
            &dir.join("kinematics/ecm.txt"),
            &matrix_text(
                &format!("ECM recorded joint values, 4 × {}, still", cfg.frames),
                &ecm_steps,
                4,
            ),
        )?;
        let true_builder =
            SceneBuilder::with_arm(plan.true_rig.clone(), Arc::clone(&psm), Arc::clone(&model));
        let sim_builder = SceneBuilder::with_arm(nominal_rig, Arc::clone(&psm), Arc::clone(&model));
        let mut rng = ChaCha8Rng::seed_from_u64(mix(plan.seed, 303));
        let green_capture = RgbImage::from_fn(cfg.width, cfg.height, |_, _| {
            image::Rgb(GREEN.map(|g| {
                (g + cfg.sensor_noise * (2.0 * rng.random::<f32>() - 1.0))
                    .round()
                    .clamp(0.0, 255.0) as u8
            }))
        });
        let npx = (cfg.width * cfg.height) as usize;
        let gs_params = GreenScreenParams {
            min_area_px: 20,
            ..GreenScreenParams::default()
        };
        let raster = Rasteriser::new(RasterOptions::default())?;
        let green_screen = GreenScreen::new(gs_params)?;
        let ctx = VideoCtx {
            plan: &plan,
            cfg,
            cam: &file_cam,
            true_builder: &true_builder,
            sim_builder: &sim_builder,
            recorded: &recorded,
            green_capture: &green_capture,
            out_dirs: dirs,
        };
        let results: Vec<Result<FrameResult, DataError>> = (0..cfg.frames)
            .into_par_iter()
            .map_init(
                || Work {
                    raster: raster.clone(),
                    scene: Scene::default(),
                    labels: vec![0; npx],
                    depth: vec![0.0; npx],
                    mask: vec![0; npx],
                    per_tool: [vec![0; npx], vec![0; npx]],
                    single: Scene::default(),
                    green_screen: green_screen.clone(),
                },
                |work, f| {
                    let r = render_frame(&ctx, f, work, job.skip_existing);
                    progress();
                    r
                },
            )
            .collect();
        let mut frames = Vec::with_capacity(results.len());
        for r in results {
            frames.push(r?);
        }
        let mut meta = String::from("frame,tools_overlap,cut_by_border,tool_pixels\n");
        for (f, r) in frames.iter().enumerate() {
            meta.push_str(&format!(
                "{f:03},{},{},{}\n",
                u8::from(r.overlap),
                u8::from(r.cut),
                r.tool_px
            ));
        }
        write_text_atomic(&dir.join("meta.csv"), &meta)?;
        let mut ious: Vec<f64> = frames.iter().filter_map(|r| r.sim_iou).collect();
        ious.sort_by(f64::total_cmp);
        let median = if ious.is_empty() {
            f64::NAN
        } else if ious.len() % 2 == 1 {
            ious[ious.len() / 2]
        } else {
            0.5 * (ious[ious.len() / 2 - 1] + ious[ious.len() / 2])
        };
        summaries.push(VideoSummary {
            name: plan.name.clone(),
            split,
            median_sim_iou: median,
            overlap_frames: frames.iter().filter(|r| r.overlap).count(),
            cut_frames: frames.iter().filter(|r| r.cut).count(),
            empty_frames: frames.iter().filter(|r| r.tool_px == 0).count(),
        });
    }
    let complete = entries
        .iter()
        .all(|e| out.join(&e.name).join("meta.csv").is_file());
    if !complete {
        return Ok(summaries);
    }
    let manifest = Manifest {
        name: cfg.dataset_name(),
        frame_width: Some(cfg.width),
        frame_height: Some(cfg.height),
        // Rendered frames have no side artefacts: the networks see, and every method is scored on, the whole
        // frame (the dVRK SD crop is for real recordings).
        crop: crate::CropRule::None,
        videos: entries,
    };
    let text = toml::to_string_pretty(&manifest)
        .map_err(|e| DataError::Invalid(format!("manifest: {e}")))?;
    write_text_atomic(
        &out.join("manifest.toml"),
        &format!(
            "# Written by kinseg synth. Palettes by video: {}\n{text}",
            (0..cfg.videos)
                .map(|v| PALETTES[v % PALETTES.len()].name)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    )?;
    Ok(summaries)
}
