//! `rig_true.toml`: the truth a calibration should recover, checked by rendering the recorded kinematics with it;
//! the training videos' tool looks and tissue covers, and test videos as they were before those.

use std::path::Path;
use std::sync::Arc;

use kinseg_kinematics::{Psm, Rig};
use kinseg_render::ToolModel;
use kinseg_render::{
    Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder,
};

use super::layout::generate_with;
use super::plan::{plan_video, split_counts, ToolLook, COVER_FRACTION};
use crate::manifest::{read_gray, Dataset, Split};
use crate::truth::{read_true_rig, true_rig_path, TRUE_RIG_FILE};
use crate::{generate, SynthConfig, SynthJob};

/// Per-frame IoU of masks rendered from `video`'s recorded kinematics with `rig` against its ground truth
/// (frames where either mask has tool pixels; tissue over a tool leaves the ground truth as it is).
fn ious_with(ds: &Dataset, video: usize, rig: &Rig) -> Vec<f64> {
    let v = &ds.videos[video];
    let recording = v.recording().unwrap();
    let cam = Camera::from_toml_file(v.camera.as_ref().unwrap()).unwrap();
    let builder = SceneBuilder::new(
        rig.clone(),
        Psm::large_needle_driver(),
        Arc::new(ToolModel::large_needle_driver()),
    );
    let mut raster = Rasteriser::new(RasterOptions::default()).unwrap();
    let mut scene = Scene::default();
    let (w, h) = v.frame_size;
    let mut mask = vec![0u8; (w * h) as usize];
    let mut ious = Vec::new();
    for (f, record) in v.frames.iter().enumerate() {
        builder
            .build_step_into(&recording, f, &["PSM1", "PSM2"], &mut scene)
            .unwrap();
        raster
            .render(&scene, &cam, &mut RenderTarget::mask_only(&mut mask))
            .unwrap();
        let gt = read_gray(&record.ground_truth[0]).unwrap();
        let (mut inter, mut union) = (0usize, 0usize);
        for (a, b) in mask.iter().zip(gt.iter()) {
            inter += usize::from(*a != 0 && *b != 0);
            union += usize::from(*a != 0 || *b != 0);
        }
        if union > 0 {
            ious.push(inter as f64 / union as f64);
        }
    }
    ious
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn the_true_rig_aligns_the_recorded_kinematics_with_the_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig {
        videos: 3,
        frames: 16,
        width: 320,
        height: 256,
        ..SynthConfig::default()
    };
    generate(dir.path(), &cfg, SynthJob::default(), &|| {}).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    let manifest = std::fs::read_to_string(dir.path().join("manifest.toml")).unwrap();
    assert!(
        !manifest.contains(TRUE_RIG_FILE),
        "methods must not find the truth through the manifest"
    );
    for (i, v) in ds.videos.iter().enumerate() {
        assert!(true_rig_path(dir.path(), &v.name).is_file());
        let truth = read_true_rig(dir.path(), &v.name).unwrap().unwrap();
        let nominal = Rig::from_toml_file(v.rig.as_ref().unwrap()).unwrap();
        // Every arm has offsets (the bias of joints 1–6 is a draw, never exactly 0) and the bases differ.
        for arm in ["PSM1", "PSM2"] {
            assert!(truth.arms[arm].has_joint_offsets(), "{}: {arm}", v.name);
            assert!(!nominal.arms[arm].has_joint_offsets());
            assert_ne!(truth.arms[arm].pose, nominal.arms[arm].pose);
        }
        let with_truth = ious_with(&ds, i, &truth);
        let with_nominal = ious_with(&ds, i, &nominal);
        assert!(!with_truth.is_empty(), "{}: no tool in any frame", v.name);
        // Measured (seed 0, 3 videos × 16 frames of 320×256), per video min / median IoU over frames:
        //   rig_true.toml: 0.9834 / 0.9924, 0.9876 / 0.9921, 0.9796 / 0.9934 (not 1: the ground truth is the
        //     green-screen pass, and the recorded values keep their encoder noise);
        //   rig.toml:      0.6154 / 0.6530, 0.8820 / 0.9307, 0.5228 / 0.5450 (the known misalignment).
        let worst = with_truth.iter().copied().fold(f64::INFINITY, f64::min);
        let m = median(with_nominal);
        assert!(
            worst >= 0.97,
            "{}: a frame's IoU with the true rig is {worst}",
            v.name
        );
        assert!(
            (0.5..=0.95).contains(&m) && m < worst,
            "{}: median IoU with rig.toml {m}, worst frame with the true rig {worst}",
            v.name
        );
    }
}

#[test]
fn no_true_rig_is_none() {
    let dir = tempfile::tempdir().unwrap();
    assert!(read_true_rig(dir.path(), "video01").unwrap().is_none());
    std::fs::create_dir_all(dir.path().join("video01")).unwrap();
    std::fs::write(true_rig_path(dir.path(), "video01"), "scope = 3\n").unwrap();
    let e = read_true_rig(dir.path(), "video01")
        .unwrap_err()
        .to_string();
    assert!(e.contains("rig_true.toml:1:"), "{e}");
}

/// The split of video `v` of `n` (as `generate` assigns them).
fn split_of(v: usize, n: usize) -> Split {
    let (train, val, _) = split_counts(n).unwrap();
    if v < train {
        Split::Train
    } else if v < train + val {
        Split::Val
    } else {
        Split::Test
    }
}

#[test]
fn test_videos_keep_the_old_look_and_no_cover_and_training_videos_vary() {
    // Planning only (no rendering): the paper's 14 videos, small frames to keep the tissue textures cheap.
    let cfg = SynthConfig {
        videos: 14,
        frames: 200,
        width: 64,
        height: 48,
        ..SynthConfig::default()
    };
    let psm = Psm::large_needle_driver();
    let (mut covered, mut frames) = (0usize, 0usize);
    let mut tints: Vec<[f32; 3]> = Vec::new();
    for v in 0..cfg.videos {
        let split = split_of(v, cfg.videos);
        let plan = plan_video(&cfg, v, split, &psm);
        assert_eq!(plan.covers.len(), cfg.frames);
        if split == Split::Test {
            // The renderer's constants before training videos varied: grey metal and black shaft as they are,
            // highlight 230 · (n·v)^30.
            assert_eq!(plan.look.metal_tint, [1.0, 1.0, 1.0], "{}", plan.name);
            assert_eq!(plan.look.shaft_tint, [1.0, 1.0, 1.0], "{}", plan.name);
            assert_eq!(plan.look.specular, 230.0, "{}", plan.name);
            assert_eq!(plan.look.shininess, 30, "{}", plan.name);
            assert!(plan.covers.iter().all(Option::is_none), "{}", plan.name);
            continue;
        }
        let look = plan.look;
        assert_ne!(look, ToolLook::NEUTRAL, "{}", plan.name);
        // Metal: lightness 0.65–1.1 times warmth factors within ±12 %.
        for t in look.metal_tint {
            assert!(
                (0.65 * 0.88..=1.1 * 1.12).contains(&t),
                "{}: {look:?}",
                plan.name
            );
        }
        // The tinted metal (base 170, 172, 176) stays a metal tone: red at most 8 % above green (blood, 110, 10,
        // 15, is eleven times), and a modest saturation (max − min < 25 % of max).
        let base: [f32; 3] = [170.0, 172.0, 176.0];
        let c = [0, 1, 2].map(|k| base[k] * look.metal_tint[k]);
        assert!(c[0] <= 1.08 * c[1], "{}: {c:?}", plan.name);
        let (max, min) = (
            c.iter().copied().fold(0.0, f32::max),
            c.iter().copied().fold(f32::MAX, f32::min),
        );
        assert!(max - min < 0.25 * max, "{}: {c:?}", plan.name);
        assert!(
            (110.0..=260.0).contains(&look.specular),
            "{}: {look:?}",
            plan.name
        );
        assert!(
            (8..=60).contains(&look.shininess),
            "{}: {look:?}",
            plan.name
        );
        tints.push(look.metal_tint);
        covered += plan.covers.iter().filter(|c| c.is_some()).count();
        frames += cfg.frames;
    }
    // Every training and validation video its own tint.
    assert_eq!(tints.len(), 10);
    for (a, ta) in tints.iter().enumerate() {
        for tb in &tints[a + 1..] {
            assert_ne!(ta, tb);
        }
    }
    // 2000 Bernoulli(0.25) draws: standard deviation √(2000 · 0.25 · 0.75) ≈ 19 frames, so ±70 is ±3.6σ.
    assert_eq!(COVER_FRACTION, 0.25);
    assert_eq!(frames, 2000);
    assert!(
        (430..=570).contains(&covered),
        "{covered} of {frames} frames covered"
    );
}

/// Tool (non-zero) pixels of a mask.
fn tool_pixels(m: &image::GrayImage) -> usize {
    m.iter().filter(|&&v| v != 0).count()
}

#[test]
fn tissue_over_a_tool_changes_the_camera_frame_and_neither_label() {
    let cfg = SynthConfig {
        videos: 3,
        frames: 16,
        width: 160,
        height: 128,
        seed: 5,
        ..SynthConfig::default()
    };
    let (with, without) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    generate(with.path(), &cfg, SynthJob::default(), &|| {}).unwrap();
    generate_with(without.path(), &cfg, SynthJob::default(), &|| {}, &|plan| {
        plan.covers.iter_mut().for_each(|c| *c = None);
    })
    .unwrap();
    let psm = Psm::large_needle_driver();
    let read_rgb = |root: &Path, rel: &str| image::open(root.join(rel)).unwrap().into_rgb8();
    let (mut checked, mut hidden) = (0usize, 0usize);
    for v in 0..cfg.videos {
        let plan = plan_video(&cfg, v, split_of(v, cfg.videos), &psm);
        for f in 0..cfg.frames {
            let rel = |d: &str| format!("{}/{d}/{f:03}.png", plan.name);
            let (sim_a, sim_b) = (
                read_gray(&with.path().join(rel("simulation"))).unwrap(),
                read_gray(&without.path().join(rel("simulation"))).unwrap(),
            );
            // The simulated mask knows nothing of the tissue.
            assert_eq!(sim_a, sim_b, "{}", rel("simulation"));
            // Nor does the green-screen pass, whose tissue (the blob's included) is the screen: the ground
            // truth is the same, byte for byte.
            let (gt_a, gt_b) = (
                read_gray(&with.path().join(rel("ground_truth"))).unwrap(),
                read_gray(&without.path().join(rel("ground_truth"))).unwrap(),
            );
            assert_eq!(gt_a, gt_b, "{}", rel("ground_truth"));
            let (im_a, im_b) = (
                read_rgb(with.path(), &rel("frames")),
                read_rgb(without.path(), &rel("frames")),
            );
            if plan.covers[f].is_none() {
                // Frames without a cover (and every test frame) are untouched: the covers' draws shift nothing.
                assert_eq!(im_a, im_b, "{}", rel("frames"));
                continue;
            }
            // The blob is where the camera frame changed; over the tool it shows tissue where the ground truth
            // and the simulated mask say tool.
            let mut changed_tool = 0usize;
            let pixels = im_a.pixels().zip(im_b.pixels());
            for ((pa, pb), (&g, &m)) in pixels.zip(gt_b.iter().zip(sim_a.iter())) {
                if pa != pb && g != 0 {
                    changed_tool += 1;
                    hidden += usize::from(m != 0);
                }
            }
            if tool_pixels(&gt_b) > 0 {
                // A tool shows, so the blob (anchored on a tool pixel, at most 40 % of that tool's area) hides
                // some of it and not all.
                assert!(
                    changed_tool > 0 && changed_tool < tool_pixels(&gt_b),
                    "{}: {changed_tool} of {} tool pixels changed",
                    rel("frames"),
                    tool_pixels(&gt_b)
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 2, "only {checked} covered frames show a tool");
    // Where tissue hides the tool, the image says tissue and both labels say tool.
    assert!(hidden > 0);
}

/// FNV-1a, 64 bits.
fn fnv1a64(h: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *h ^= u64::from(b);
        *h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
}

/// `test_video_hash.py`'s hash of `video`: its frames', ground truths' and simulated masks' pixels and its text
/// files.
fn video_hash(root: &Path, video: &str, frames: usize) -> u64 {
    let mut h = 0xCBF2_9CE4_8422_2325;
    for f in 0..frames {
        let frame = image::open(root.join(format!("{video}/frames/{f:03}.png")))
            .unwrap()
            .into_rgb8();
        fnv1a64(&mut h, frame.as_raw());
        for d in ["ground_truth", "simulation"] {
            let m = read_gray(&root.join(format!("{video}/{d}/{f:03}.png"))).unwrap();
            fnv1a64(&mut h, m.as_raw());
        }
    }
    for name in [
        "meta.csv",
        "kinematics/psm1.txt",
        "kinematics/psm2.txt",
        "kinematics/ecm.txt",
        "rig.toml",
        "rig_true.toml",
        "camera.toml",
    ] {
        fnv1a64(&mut h, &std::fs::read(root.join(video).join(name)).unwrap());
    }
    h
}

#[test]
fn test_videos_are_the_generators_before_training_variation() {
    // The reference: `test_video_hash.py` on `kinseg synth --videos 3 --frames 3 --seed 21 --size 96x80` as
    // written before training videos varied (commit 251af58). The test video must not move (its published
    // numbers stay valid); the training video must (it now has its own tool look).
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig {
        videos: 3,
        frames: 3,
        seed: 21,
        width: 96,
        height: 80,
        ..SynthConfig::default()
    };
    generate(dir.path(), &cfg, SynthJob::default(), &|| {}).unwrap();
    assert_eq!(video_hash(dir.path(), "video03", 3), 0x8d4f_5633_d7ae_7838);
    assert_ne!(video_hash(dir.path(), "video01", 3), 0xdab9_1e2d_f585_d671);
}
