//! The synthetic dataset: splits, determinism, a valid manifest, and simulated masks that are informative but
//! misaligned.

use kinseg_data::{generate, split_counts, Dataset, Shard, Split, SynthConfig, SynthJob};

fn small(seed: u64) -> SynthConfig {
    SynthConfig {
        videos: 3,
        frames: 24,
        seed,
        width: 320,
        height: 256,
        ..SynthConfig::default()
    }
}

#[test]
fn split_counts_are_the_papers_and_proportional() {
    assert_eq!(split_counts(14).unwrap(), (8, 2, 4));
    assert_eq!(split_counts(3).unwrap(), (1, 1, 1));
    assert_eq!(split_counts(5).unwrap(), (3, 1, 1));
    assert_eq!(split_counts(7).unwrap(), (4, 1, 2));
    assert_eq!(split_counts(28).unwrap(), (16, 4, 8));
    assert!(split_counts(2).is_err());
}

#[test]
fn same_seed_same_bytes_and_the_dataset_opens() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let cfg = SynthConfig {
        frames: 4,
        ..small(9)
    };
    generate(a.path(), &cfg, SynthJob::default(), &|| {}).unwrap();
    generate(b.path(), &cfg, SynthJob::default(), &|| {}).unwrap();
    let mut files = Vec::new();
    let mut stack = vec![a.path().to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                files.push(p);
            }
        }
    }
    files.sort();
    // 3 videos × (4 frames × 3 images + 3 kinematics + rig + true rig + camera + meta) + manifest + settings.
    assert_eq!(files.len(), 3 * (4 * 3 + 7) + 2);
    for f in &files {
        let rel = f.strip_prefix(a.path()).unwrap();
        assert_eq!(
            std::fs::read(f).unwrap(),
            std::fs::read(b.path().join(rel)).unwrap(),
            "{}",
            rel.display()
        );
        assert!(
            !rel.to_string_lossy().contains(".tmp"),
            "leftover temporary {}",
            rel.display()
        );
    }
    let ds = Dataset::open(a.path()).unwrap();
    let splits: Vec<Split> = ds.videos.iter().map(|v| v.split).collect();
    assert_eq!(splits, [Split::Train, Split::Val, Split::Test]);
    assert_eq!(ds.videos[0].frames.len(), 4);
    assert_eq!(ds.videos[0].frame_size, (320, 256));
    // Another seed, other data.
    let c = tempfile::tempdir().unwrap();
    generate(
        c.path(),
        &SynthConfig {
            frames: 4,
            ..small(10)
        },
        SynthJob::default(),
        &|| {},
    )
    .unwrap();
    let name = "video01/frames/000.png";
    assert_ne!(
        std::fs::read(a.path().join(name)).unwrap(),
        std::fs::read(c.path().join(name)).unwrap()
    );
}

#[test]
fn simulated_masks_are_informative_but_misaligned() {
    let dir = tempfile::tempdir().unwrap();
    let summaries = generate(dir.path(), &small(0), SynthJob::default(), &|| {}).unwrap();
    assert_eq!(summaries.len(), 3);
    for s in &summaries {
        assert!(
            (0.5..=0.95).contains(&s.median_sim_iou),
            "{}: median IoU {}",
            s.name,
            s.median_sim_iou
        );
        assert!(s.empty_frames < 24, "{}: no tool in any frame", s.name);
    }
    // Ground truth is binary and the frames carry the tools where the ground truth says.
    let gt = image::open(dir.path().join("video01/ground_truth/010.png"))
        .unwrap()
        .into_luma8();
    assert!(gt.pixels().all(|p| p.0[0] == 0 || p.0[0] == 255));
    assert!(gt.pixels().filter(|p| p.0[0] == 255).count() > 200);
    let meta = std::fs::read_to_string(dir.path().join("video01/meta.csv")).unwrap();
    assert!(meta.starts_with("frame,tools_overlap,cut_by_border,tool_pixels\n000,"));
    assert_eq!(meta.lines().count(), 25);
}

#[test]
fn bad_configurations_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    assert!(generate(
        dir.path(),
        &SynthConfig {
            videos: 2,
            ..small(0)
        },
        SynthJob::default(),
        &|| {}
    )
    .is_err());
    assert!(generate(
        dir.path(),
        &SynthConfig {
            frames: 0,
            ..small(0)
        },
        SynthJob::default(),
        &|| {}
    )
    .is_err());
    assert!(generate(
        dir.path(),
        &SynthConfig {
            width: 8,
            ..small(0)
        },
        SynthJob::default(),
        &|| {}
    )
    .is_err());
    std::fs::write(dir.path().join("file"), b"x").unwrap();
    let e = generate(
        &dir.path().join("file/sub"),
        &small(0),
        SynthJob::default(),
        &|| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("file/sub: cannot write"), "{e}");
}

#[test]
fn shards_and_resumes_give_the_uninterrupted_dataset() {
    let cfg = SynthConfig {
        frames: 3,
        ..small(4)
    };
    let (whole, sharded) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    generate(whole.path(), &cfg, SynthJob::default(), &|| {}).unwrap();
    // Shard 1 of 2 first: no manifest yet (video01 and video03 are missing).
    generate(
        sharded.path(),
        &cfg,
        SynthJob {
            shard: Shard::new(1, 2).unwrap(),
            skip_existing: false,
        },
        &|| {},
    )
    .unwrap();
    assert!(!sharded.path().join("manifest.toml").exists());
    assert!(
        !sharded.path().join("video01").exists()
            && sharded.path().join("video02/meta.csv").is_file()
    );
    // Simulate an interrupted shard 0: a frame lost; the resumed run with skip_existing completes it.
    generate(
        sharded.path(),
        &cfg,
        SynthJob {
            shard: Shard::new(0, 2).unwrap(),
            skip_existing: false,
        },
        &|| {},
    )
    .unwrap();
    std::fs::remove_file(sharded.path().join("video03/frames/001.png")).unwrap();
    generate(
        sharded.path(),
        &cfg,
        SynthJob {
            shard: Shard::new(0, 2).unwrap(),
            skip_existing: true,
        },
        &|| {},
    )
    .unwrap();
    for rel in [
        "manifest.toml",
        "video01/frames/002.png",
        "video02/simulation/000.png",
        "video03/frames/001.png",
        "video03/meta.csv",
    ] {
        assert_eq!(
            std::fs::read(whole.path().join(rel)).unwrap(),
            std::fs::read(sharded.path().join(rel)).unwrap(),
            "{rel}"
        );
    }
    assert!(generate(
        sharded.path(),
        &cfg,
        SynthJob {
            shard: Shard { index: 2, count: 2 },
            skip_existing: false
        },
        &|| {}
    )
    .is_err());
}
