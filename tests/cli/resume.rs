//! Kill and resume: `kinseg synth` killed (SIGKILL) in the middle of a video and resumed with
//! `--skip-existing` gives the dataset of an uninterrupted run, byte for byte; `kinseg train` killed in the
//! middle of an epoch and resumed with `--resume` gives the checkpoints of an uninterrupted run with the same
//! seed, byte for byte (weights, batch-norm statistics, Adam's moments, sidecars).

#![allow(clippy::unwrap_used)]

use crate::common::{kinseg, s, synth_dataset};

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Every file under `dir` by relative path, with its bytes. Temporary files of an interrupted writer
/// (`.kinseg-*.tmp`, `*.tmp-<pid>`) are returned separately: they never carry a final name.
fn tree(dir: &Path) -> (BTreeMap<String, Vec<u8>>, Vec<String>) {
    fn walk(
        root: &Path,
        dir: &Path,
        files: &mut BTreeMap<String, Vec<u8>>,
        temps: &mut Vec<String>,
    ) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, files, temps);
                continue;
            }
            let rel = p.strip_prefix(root).unwrap().display().to_string();
            let name = e.file_name().to_string_lossy().into_owned();
            if name.ends_with(".tmp") || name.contains(".tmp-") {
                temps.push(rel);
            } else {
                files.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    let mut files = BTreeMap::new();
    let mut temps = Vec::new();
    walk(dir, dir, &mut files, &mut temps);
    (files, temps)
}

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_kinseg"))
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// Waits until `ready()` holds, then SIGKILLs the child (`Child::kill` sends SIGKILL on unix). Returns whether
/// the child was still running when killed.
fn kill_when(child: &mut Child, what: &str, ready: impl Fn() -> bool) -> bool {
    let start = Instant::now();
    while !ready() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the child ended ({status}) before {what}");
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    let running = child.try_wait().unwrap().is_none();
    child.kill().unwrap();
    child.wait().unwrap();
    running
}

fn count_pngs(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .filter(|e| e.file_name().to_string_lossy().ends_with(".png"))
                .count()
        })
        .unwrap_or(0)
}

#[test]
fn synth_killed_mid_video_resumes_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full");
    let cut = dir.path().join("cut");
    let args = |out: &Path| -> Vec<String> {
        [
            "synth",
            "--out",
            &s(out),
            "--videos",
            "3",
            "--frames",
            "16",
            "--size",
            "160x128",
            "--seed",
            "4",
        ]
        .iter()
        .map(|a| a.to_string())
        .collect()
    };
    let a = args(&full);
    let (code, _, err) = kinseg(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");

    let c = args(&cut);
    let mut child = spawn(&c.iter().map(String::as_str).collect::<Vec<_>>());
    let frames = cut.join("video01/frames");
    let running = kill_when(&mut child, "the first frames of video01", || {
        count_pngs(&frames) >= 3
    });
    assert!(running, "synth finished before it could be killed");
    assert!(
        !cut.join("manifest.toml").exists(),
        "a killed synth left a manifest"
    );
    let written = count_pngs(&frames);
    assert!(
        written < 16,
        "video01 was complete ({written} frames) when killed"
    );

    // Resumed with another seed, the frames already there would be of another dataset: refused before anything
    // is written, naming the setting.
    let before = tree(&cut);
    let mut other: Vec<&str> = c.iter().map(String::as_str).collect();
    *other.last_mut().unwrap() = "5";
    other.push("--skip-existing");
    let (code, _, err) = kinseg(&other);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("synth_settings.toml")
            && err.contains("`seed = 4` there, `seed = 5` for this job"),
        "{err}"
    );
    assert!(tree(&cut) == before, "a refused resume changed files");

    let mut resume = c.clone();
    resume.push("--skip-existing".into());
    let (code, _, err) = kinseg(&resume.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let (want, no_temps) = tree(&full);
    assert!(no_temps.is_empty(), "{no_temps:?}");
    let (got, temps) = tree(&cut);
    // A kill can strand a writer's temporary file; it never has a final name and nothing reads it.
    assert!(
        temps
            .iter()
            .all(|t| t.contains(".kinseg-") || t.contains(".tmp-")),
        "{temps:?}"
    );
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "file sets differ"
    );
    for (name, bytes) in &want {
        assert!(got[name] == *bytes, "{name} differs after kill and resume");
    }
}

#[test]
fn train_killed_mid_epoch_resumes_to_the_same_weights() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    synth_dataset(&data, 3, 12, "64x64", 2);
    let args = |out: &Path| -> Vec<String> {
        [
            "train",
            "--data",
            &s(&data),
            "--model",
            "dual",
            "--width",
            "0.125",
            "--size",
            "64x64",
            "--epochs",
            "3",
            "--batch",
            "2",
            "--seed",
            "9",
            "--out",
            &s(out),
        ]
        .iter()
        .map(|a| a.to_string())
        .collect()
    };
    let full = dir.path().join("full");
    let a = args(&full);
    let (code, out, err) = kinseg(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(summary["epochs_done"], 3);

    // Kill as soon as the first epoch's `last` checkpoint is complete: the run is then inside epoch 2.
    let cut = dir.path().join("cut");
    let c = args(&cut);
    let mut child = spawn(&c.iter().map(String::as_str).collect::<Vec<_>>());
    let last_json = cut.join("last.json");
    let running = kill_when(&mut child, "the first epoch's checkpoint", || {
        std::fs::read_to_string(&last_json)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some()
    });
    assert!(running, "train finished before it could be killed");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&last_json).unwrap()).unwrap();
    assert_eq!(meta["epoch"], 0, "killed after epoch 1 only");

    let mut resume = c.clone();
    resume.push("--resume".into());
    let (code, out, err) = kinseg(&resume.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let resumed: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(resumed["epochs_done"], 3);
    assert_eq!(resumed["best_val_iou"], summary["best_val_iou"]);
    // Training on the CPU is deterministic (same seed ⇒ byte-identical checkpoints), so the resumed run must
    // end with exactly the uninterrupted run's files.
    for f in [
        "last.safetensors",
        "last.json",
        "best.safetensors",
        "best.json",
    ] {
        let (x, y) = (
            std::fs::read(full.join(f)).unwrap(),
            std::fs::read(cut.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{f} differs between the uninterrupted and the resumed run"
        );
    }
    // `best` stays a plain checkpoint that `predict` loads: no optimiser state in it.
    let best = std::fs::read(full.join("best.safetensors")).unwrap();
    let n = u64::from_le_bytes(best[..8].try_into().unwrap()) as usize;
    let header = String::from_utf8_lossy(&best[8..8 + n]).into_owned();
    assert!(
        !header.contains("\"optim."),
        "best.safetensors holds optimiser state"
    );
    let last = std::fs::read(full.join("last.safetensors")).unwrap();
    let n = u64::from_le_bytes(last[..8].try_into().unwrap()) as usize;
    let header = String::from_utf8_lossy(&last[8..8 + n]).into_owned();
    assert!(
        header.contains("\"optim.step\"") && header.contains("\"optim.m."),
        "last.safetensors lacks the optimiser state"
    );
}
