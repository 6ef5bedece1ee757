//! Sharded batch runs: N jobs (options or the scheduler's environment) together write exactly what one run
//! writes, each item once; `--skip-existing` resumes.

#![allow(clippy::unwrap_used)]

use crate::common::kinseg_env;

use std::collections::BTreeSet;
use std::path::Path;

fn files(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn render_shards_by_option_and_by_slurm_environment() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let psm1 = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/psm1.txt");
    let out_all = d.join("all").display().to_string();
    let (code, _, err) = kinseg_env(&["render", "--psm1", psm1, "--out", &out_all], &[]);
    assert_eq!(code, 0, "{err}");
    let all = files(&d.join("all"));
    assert_eq!(all.len(), 60);
    let out = d.join("sharded").display().to_string();
    // Shard 0 of 3 by option; shards 1 and 2 as a Slurm array 1-3 would run them (task ids 2 and 3, min 1).
    let (code, _, err) = kinseg_env(
        &[
            "render",
            "--psm1",
            psm1,
            "--out",
            &out,
            "--shard-index",
            "0",
            "--num-shards",
            "3",
        ],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(files(&d.join("sharded")).len(), 20);
    for id in ["2", "3"] {
        let env = [
            ("SLURM_ARRAY_TASK_ID", id),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ];
        let (code, _, err) = kinseg_env(&["render", "--psm1", psm1, "--out", &out], &env);
        assert_eq!(code, 0, "{err}");
    }
    assert_eq!(files(&d.join("sharded")), all);
    for name in &all {
        assert_eq!(
            std::fs::read(d.join("all").join(name)).unwrap(),
            std::fs::read(d.join("sharded").join(name)).unwrap()
        );
    }
    // Resume: remove two masks; --skip-existing renders only those.
    std::fs::remove_file(d.join("sharded/007.png")).unwrap();
    std::fs::remove_file(d.join("sharded/042.png")).unwrap();
    let (code, _, _) = kinseg_env(
        &["render", "--psm1", psm1, "--out", &out, "--skip-existing"],
        &[],
    );
    assert_eq!(code, 0);
    assert_eq!(files(&d.join("sharded")), all);
    // A left-over mask of a longer recording (060.png of 60 steps, 000–059) or any other PNG would be listed with
    // this render's masks: refused, naming them, with the folder as it was; other files are no concern.
    for extra in ["060.png", "0007.png", "notes.png", "notes.txt"] {
        std::fs::copy(d.join("sharded/000.png"), d.join("sharded").join(extra)).unwrap();
    }
    let before = files(&d.join("sharded"));
    for skip in [None, Some("--skip-existing")] {
        let mut a = vec!["render", "--psm1", psm1, "--out", &out];
        a.extend(skip);
        let (code, _, err) = kinseg_env(&a, &[]);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains("holds 0007.png, 060.png, notes.png, not among this recording's 60 time steps (000.png … 059.png)"),
            "{err}"
        );
        assert_eq!(files(&d.join("sharded")), before);
    }
    for extra in ["060.png", "0007.png", "notes.png", "notes.txt"] {
        std::fs::remove_file(d.join("sharded").join(extra)).unwrap();
    }
    // Out of range and nonsense environments are errors.
    let (code, _, err) = kinseg_env(
        &[
            "render",
            "--psm1",
            psm1,
            "--out",
            &out,
            "--shard-index",
            "3",
            "--num-shards",
            "3",
        ],
        &[],
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("shard index 3 is out of range for 3 shard(s)"),
        "{err}"
    );
    let (code, _, err) = kinseg_env(
        &["render", "--psm1", psm1, "--out", &out],
        &[("SLURM_ARRAY_TASK_ID", "x")],
    );
    assert_eq!(code, 2);
    assert!(err.contains("SLURM_ARRAY_TASK_ID"), "{err}");
}

#[test]
fn smoke_and_groundtruth_shard_over_sorted_frames() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("in")).unwrap();
    image::RgbImage::from_pixel(32, 24, image::Rgb([20, 200, 30]))
        .save(d.join("bg.png"))
        .unwrap();
    for i in 0..5 {
        image::RgbImage::from_pixel(32, 24, image::Rgb([20 + 40 * i, 100, 30]))
            .save(d.join(format!("in/{i:03}.png")))
            .unwrap();
    }
    let p = |rel: &str| d.join(rel).display().to_string();
    for k in ["0", "1"] {
        let (code, _, err) = kinseg_env(
            &[
                "smoke",
                "--in",
                &p("in"),
                "--out",
                &p("smoke"),
                "--shard-index",
                k,
                "--num-shards",
                "2",
            ],
            &[],
        );
        assert_eq!(code, 0, "{err}");
        let env = [("JOB_COMPLETION_INDEX", k)];
        let (code, _, err) = kinseg_env(
            &[
                "groundtruth",
                "--background",
                &p("bg.png"),
                "--frames",
                &p("in"),
                "--out",
                &p("gt"),
                "--num-shards",
                "2",
            ],
            &env,
        );
        assert_eq!(code, 0, "{err}");
        let expect = if k == "0" { 3 } else { 5 };
        assert_eq!(files(&d.join("smoke")).len(), expect);
        assert_eq!(files(&d.join("gt")).len(), expect);
    }
    let (code, _, _) = kinseg_env(&["smoke", "--in", &p("in"), "--out", &p("smoke1")], &[]);
    assert_eq!(code, 0);
    for i in 0..5 {
        let name = format!("{i:03}.png");
        assert_eq!(
            std::fs::read(d.join("smoke").join(&name)).unwrap(),
            std::fs::read(d.join("smoke1").join(&name)).unwrap()
        );
    }
}
