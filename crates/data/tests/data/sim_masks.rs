//! Simulated masks as a pipeline stage: the dataset's files and the masks rendered again from each video's
//! recording must both be `kinseg synth`'s `simulation/` PNGs, byte for byte, in any batching.

use image::GrayImage;
use kinseg_data::{
    generate, read_gray, Dataset, RenderedSimulation, SimMaskSource, SimulationFiles, SynthConfig,
    SynthJob, Video, VideoKinematics,
};
use kinseg_kinematics::{KinematicSource, Recording, Rig};

const FRAMES: usize = 7;

fn dataset() -> (tempfile::TempDir, Dataset) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig {
        videos: 3,
        frames: FRAMES,
        width: 96,
        height: 80,
        seed: 21,
        ..SynthConfig::default()
    };
    generate(dir.path(), &cfg, SynthJob::default(), &|| {}).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    (dir, ds)
}

/// The `simulation/` PNGs as `kinseg synth` wrote them, decoded independently of the sources.
fn written(video: &Video) -> Vec<GrayImage> {
    video
        .frames
        .iter()
        .map(|r| read_gray(r.simulation.as_ref().unwrap()).unwrap())
        .collect()
}

fn all(source: &dyn SimMaskSource, video: &Video) -> Vec<GrayImage> {
    let mut masks = source.for_video(video).unwrap();
    assert_eq!(masks.num_frames(), FRAMES);
    let mut out = Vec::new();
    masks.masks_into(0..FRAMES, &mut out).unwrap();
    out
}

#[test]
fn files_and_rendering_at_no_error_give_synths_simulated_masks() {
    let (_dir, ds) = dataset();
    let rendered = RenderedSimulation::new();
    let mut tool_px = 0usize;
    for video in &ds.videos {
        let expected = written(video);
        assert_eq!(expected.len(), FRAMES);
        tool_px += expected
            .iter()
            .map(|m| m.iter().filter(|&&v| v != 0).count())
            .sum::<usize>();
        assert_eq!(all(&SimulationFiles, video), expected, "{}", video.name);
        let again = all(&rendered, video);
        for (f, (a, e)) in again.iter().zip(&expected).enumerate() {
            assert_eq!(a.as_raw(), e.as_raw(), "{} frame {f}", video.name);
        }
    }
    // The comparison is not vacuous: the tools show.
    assert!(tool_px > 100, "{tool_px}");
}

#[test]
fn batches_of_three_give_the_masks_of_one_batch() {
    let (_dir, ds) = dataset();
    let video = &ds.videos[0];
    let rendered = RenderedSimulation::new();
    for source in [&SimulationFiles as &dyn SimMaskSource, &rendered] {
        let whole = all(source, video);
        let mut masks = source.for_video(video).unwrap();
        let mut batch = Vec::new();
        let mut streamed = Vec::new();
        for start in (0..FRAMES).step_by(3) {
            let end = (start + 3).min(FRAMES);
            masks.masks_into(start..end, &mut batch).unwrap();
            assert_eq!(batch.len(), end - start);
            streamed.extend(batch.iter().cloned());
        }
        assert_eq!(streamed, whole);
        assert_eq!(whole, written(video));
        // Past the end is an error naming the video and its length.
        let err = masks
            .masks_into(5..FRAMES + 1, &mut batch)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(&video.name) && err.contains("7 frames"),
            "{err}"
        );
    }
}

#[test]
fn an_adjusted_rig_moves_the_masks_and_a_no_op_does_not() {
    let (_dir, ds) = dataset();
    let video = &ds.videos[0];
    let expected = written(video);
    let same = RenderedSimulation::new()
        .with_adjustment(|_: &str, _: &mut Rig| -> kinseg_kinematics::Result<()> { Ok(()) });
    assert_eq!(all(&same, video), expected);
    // 2 cm sideways in the camera frame: the masks change.
    let moved = RenderedSimulation::new().with_adjustment(
        |v: &str, rig: &mut Rig| -> kinseg_kinematics::Result<()> {
            assert_eq!(v, "video01");
            for m in rig.arms.values_mut() {
                m.pose = nalgebra::Translation3::new(0.02, 0.0, 0.0) * m.pose;
            }
            Ok(())
        },
    );
    assert_ne!(all(&moved, video), expected);
}

/// A source with one step fewer than the video has frames.
struct Short;

impl VideoKinematics for Short {
    fn for_video(&self, video: &Video) -> Result<Box<dyn KinematicSource>, kinseg_data::DataError> {
        let full = video.recording()?;
        let mut short = Recording::new();
        for (name, t) in full.arms() {
            let n = t.num_joints();
            let q = t.positions()[..(t.num_steps() - 1) * n].to_vec();
            short
                .insert(
                    name,
                    kinseg_kinematics::JointTrajectory::new(t.kind, "short", n, q, None).unwrap(),
                )
                .unwrap();
        }
        Ok(Box::new(short))
    }
}

#[test]
fn kinematics_of_another_length_than_the_video_fail_with_both_counts() {
    let (dir, ds) = dataset();
    // A source that is one step short.
    let err = RenderedSimulation::new()
        .with_kinematics(Short)
        .for_video(&ds.videos[0])
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("video01") && err.contains("6 time steps") && err.contains("7 frames"),
        "{err}"
    );
    // A kinematics file one step short (7 joints × 6 steps), changed after the dataset was opened (opening
    // checks the lengths too): the file is named.
    let psm1 = dir.path().join("video02/kinematics/psm1.txt");
    let row = ["0.1"; FRAMES - 1].join(" ");
    std::fs::write(&psm1, format!("{row}\n").repeat(7)).unwrap();
    assert!(Dataset::open(dir.path()).is_err());
    let video = ds.videos.iter().find(|v| v.name == "video02").unwrap();
    for err in [
        video.recording().unwrap_err().to_string(),
        RenderedSimulation::new()
            .for_video(video)
            .err()
            .unwrap()
            .to_string(),
    ] {
        assert!(
            err.contains("psm1.txt") && err.contains("6 time steps") && err.contains("7 frames"),
            "{err}"
        );
    }
}

#[test]
fn controlled_masks_are_blank_or_another_frames() {
    use kinseg_data::{ControlledMasks, MaskControl};
    let (_dir, ds) = dataset();
    let video = &ds.videos[0];
    let expected = written(video);
    let zero = ControlledMasks {
        inner: &SimulationFiles,
        control: MaskControl::Zero,
    };
    for m in all(&zero, video) {
        assert!(m.iter().all(|&v| v == 0));
    }
    // 7 frames: frame i gets frame (i + 3) mod 7's mask, asked for in any batching.
    let shuffled = ControlledMasks {
        inner: &SimulationFiles,
        control: MaskControl::Shuffled,
    };
    let got = all(&shuffled, video);
    for (i, m) in got.iter().enumerate() {
        assert_eq!(m, &expected[(i + 3) % 7], "frame {i}");
    }
    let mut masks = shuffled.for_video(video).unwrap();
    let mut part = Vec::new();
    masks.masks_into(5..7, &mut part).unwrap();
    assert_eq!(part, vec![expected[1].clone(), expected[2].clone()]);
    assert!(masks.masks_into(6..8, &mut part).is_err());
}
