//! Helpers shared by the binary's integration tests: running `kinseg` as a child process (with the scheduler's
//! shard variables removed), paths as arguments, small input files and synthetic datasets.

use std::path::Path;
use std::process::Command;

/// The scheduler variables that shard batch commands: removed from every test run, so a test suite started
/// inside a Slurm or Kubernetes job still runs each command whole.
const SHARD_VARIABLES: [&str; 4] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_COUNT",
    "JOB_COMPLETION_INDEX",
];

/// Runs `kinseg args` with extra environment variables: (exit code, stdout, stderr).
pub fn kinseg_env(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_kinseg"));
    cmd.args(args);
    for var in SHARD_VARIABLES {
        cmd.env_remove(var);
    }
    cmd.envs(env.iter().copied());
    let out = cmd.output().expect("run kinseg");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs `kinseg args`: (exit code, stdout, stderr).
pub fn kinseg(args: &[&str]) -> (i32, String, String) {
    kinseg_env(args, &[])
}

/// A path as a command-line argument.
pub fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Writes `text` to `dir/name` and returns the path as an argument.
pub fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write test input");
    p.display().to_string()
}

/// `kinseg synth` arguments for a small dataset: `videos` × `frames` frames of `size` (WIDTHxHEIGHT), `seed`.
pub fn synth_args(out: &Path, videos: usize, frames: usize, size: &str, seed: u64) -> Vec<String> {
    [
        "synth".to_string(),
        "--out".into(),
        s(out),
        "--videos".into(),
        videos.to_string(),
        "--frames".into(),
        frames.to_string(),
        "--size".into(),
        size.into(),
        "--seed".into(),
        seed.to_string(),
    ]
    .into()
}

/// Synthesises a small dataset into `out` (see [`synth_args`]); panics with synth's message if it fails.
pub fn synth_dataset(out: &Path, videos: usize, frames: usize, size: &str, seed: u64) {
    let args = synth_args(out, videos, frames, size, seed);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, _, err) = kinseg(&args);
    assert_eq!(code, 0, "{err}");
}

/// `kinseg predict` of `checkpoint` on the test split of `data` (probability maps into `pred`, ground truth into
/// `gt`), then `kinseg eval` of them into `json`: the overall median IoU and eval's stdout. Panics with the
/// command's message if either fails.
pub fn predict_and_eval(
    checkpoint: &Path,
    data: &Path,
    pred: &Path,
    gt: &Path,
    json: &Path,
) -> (f64, String) {
    let (code, _, err) = kinseg(&[
        "predict",
        "--checkpoint",
        &s(checkpoint),
        "--data",
        &s(data),
        "--split",
        "test",
        "--out",
        &s(pred),
        "--gt-out",
        &s(gt),
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, stdout, err) = kinseg(&[
        "eval",
        "--pred",
        &s(pred),
        "--gt",
        &s(gt),
        "--json",
        &s(json),
    ]);
    assert_eq!(code, 0, "{err}");
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).expect("eval's JSON")).expect("JSON");
    let median = e["overall"]["iou"]["median"]
        .as_f64()
        .expect("overall.iou.median in eval's JSON");
    (median, stdout)
}
