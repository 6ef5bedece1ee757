//! One video's calibration on one core: a synthetic 40-frame video (the first of `kinseg_data::generate`'s
//! 4 videos × 40 frames at the default 720×576, generated once into a temporary folder), both PSMs, 6 DoF (base
//! only), fitted at 320×256 from the ground truth with the options of `kinseg calibrate --target ground-truth`
//! (3 starts, blur levels 8, 4, 2, 1, 0 px, the ground truth's prior weight), one worker inside a one-thread rayon pool. The time includes what `kinseg calibrate` does per video
//! besides the search: the targets' resampling and the agreement before and after at 720×576.
//!
//! Run: `cargo bench -p kinseg-calibrate`. Target (issue): ≤ 10 s per video on one core.
//!
//! # Past runs
//! Release (`cargo bench`), one thread, 2-core AMD EPYC VM shared with other builds. Seconds per video
//! (criterion's estimate and interval):
//!
//! | run | seconds per video | evaluations | load average |
//! |---|---|---|---|
//! | first version (a release build of the workspace beside it) | 11.37 (10.38–12.41) | 3,310 | 2.5–3.6 |
//! | with the prior on the correction's size (fewer evaluations), on a quiet machine | 8.41 (7.91–8.92) | 2,974 | 1.0–1.2 |
//! | the ground truth's prior weight (0.001 instead of 0.01), quiet machine | 8.76 (8.33–9.25) | 2,981 | 1.0 |
//!
//! The fit on video01 goes from a median IoU of 0.698 to 0.990 (accepted; 0.987 with the weight 0.01). Within the
//! 10 s target.

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use kinseg_calibrate::{TargetSource, VideoCalibrator};
use kinseg_data::{generate, Dataset, RenderedSimulation, SynthConfig, SynthJob};

fn bench_calibrate(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temporary folder");
    let root = dir.path().join("synthetic");
    let config = SynthConfig {
        videos: 4,
        frames: 40,
        ..SynthConfig::default()
    };
    generate(&root, &config, SynthJob::default(), &|| {}).expect("synthetic dataset");
    let dataset = Dataset::open(Path::new(&root)).expect("open the synthetic dataset");
    let video = &dataset.videos[0];
    let (targets, region) = TargetSource::GroundTruth.load(video).expect("ground truth");
    let sim = RenderedSimulation::new();
    let mut calibrator = VideoCalibrator {
        working_width_px: 320,
        workers: 1,
        ..VideoCalibrator::default()
    };
    calibrator.options.prior_weight = TargetSource::GroundTruth.default_prior_weight();
    assert_eq!(calibrator.working_size(video.frame_size), (320, 256));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("one-thread pool");
    let run = || {
        pool.install(|| calibrator.calibrate(&sim, video, &targets, region))
            .expect("calibration")
    };
    let first = run();
    assert_eq!(first.arms.len(), 2);
    eprintln!(
        "{}: median IoU {:.3} → {:.3}, {} evaluations, {:.2} s, accepted {}",
        first.video,
        first.before.median,
        first.after.median,
        first.calibration.evaluations,
        first.elapsed_s,
        first.calibration.accepted
    );
    let mut group = c.benchmark_group("calibrate");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(120));
    group.bench_function("video 40 frames, 2 PSMs, 6 DoF, 320x256, 1 thread", |b| {
        b.iter(|| std::hint::black_box(run()))
    });
    group.finish();
}

criterion_group!(benches, bench_calibrate);
criterion_main!(benches);
