//! `kinseg synth` end to end, and the contract between synth and render: `kinseg render` on a synthetic video's
//! own kinematics, rig and camera files reproduces its `simulation/` masks exactly.

#![allow(clippy::unwrap_used)]

use crate::common::{kinseg, s, synth_args};

/// `kinseg render` on a synthetic video's own kinematics, rig and camera files (7×N matrices named by their
/// layout, as the manifest does), into `out`, with `extra` options.
fn render_video(v: &std::path::Path, out: &std::path::Path, extra: &[&str]) {
    let files = [
        s(&v.join("kinematics/psm1.txt")),
        s(&v.join("kinematics/psm2.txt")),
        s(&v.join("rig.toml")),
        s(&v.join("camera.toml")),
        s(out),
    ];
    let mut args = vec![
        "render",
        "--psm1",
        &files[0],
        "--psm2",
        &files[1],
        "--rig",
        &files[2],
        "--camera",
        &files[3],
        "--layout",
        "joints-by-rows",
        "--out",
        &files[4],
    ];
    args.extend_from_slice(extra);
    let (code, _, err) = kinseg(&args);
    assert_eq!(code, 0, "{}: {err}", v.display());
}

#[test]
fn render_reproduces_the_simulated_masks_of_every_video() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    // 7 frames: the PSM matrices are 7×7, so the layout must be named (as the manifest does).
    let (code, _, err) = kinseg(&[
        "synth",
        "--out",
        &s(&data),
        "--videos",
        "3",
        "--frames",
        "7",
        "--size",
        "160x128",
        "--seed",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("median IoU"), "{err}");
    for video in ["video01", "video02", "video03"] {
        let v = data.join(video);
        let out = dir.path().join(format!("render_{video}"));
        render_video(&v, &out, &["--ecm", &s(&v.join("kinematics/ecm.txt"))]);
        for f in 0..7 {
            let name = format!("{f:03}.png");
            let rendered = image::open(out.join(&name)).unwrap().into_luma8();
            let stored = image::open(v.join("simulation").join(&name))
                .unwrap()
                .into_luma8();
            assert_eq!(rendered.dimensions(), (160, 128));
            assert!(
                rendered == stored,
                "{video}/{name}: render differs from simulation/"
            );
        }
        assert!(std::fs::read_to_string(v.join("manifest.toml")).is_err());
    }
    assert!(data.join("manifest.toml").is_file());
}

#[test]
fn bad_options_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = s(&dir.path().join("d"));
    let cases: &[(&[&str], &str)] = &[
        (&["--videos", "2"], "2 videos: need at least 3"),
        (
            &["--size", "720by576"],
            "--size \"720by576\": expected WIDTHxHEIGHT",
        ),
        (&["--frames", "0"], "--frames 0"),
        (&["--base-error-mm=-1"], "--base-error-mm -1"),
    ];
    for (extra, expected) in cases {
        let mut args = vec!["synth", "--out", &out];
        args.extend_from_slice(extra);
        let (code, _, err) = kinseg(&args);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains(expected), "{extra:?}: {err}");
    }
    std::fs::write(dir.path().join("file"), b"x").unwrap();
    let (code, _, err) = kinseg(&[
        "synth",
        "--out",
        &s(&dir.path().join("file/d")),
        "--videos",
        "3",
        "--frames",
        "1",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("file/d: cannot write"), "{err}");
}

/// `synth --urdf` draws the dataset with the URDF's meshes and kinematics, and `render --urdf` with the same
/// description reproduces its `simulation/` masks exactly.
#[test]
fn a_urdf_dataset_is_reproduced_by_render_urdf() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let urdf =
        s(&std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("examples/data/surrol/psm/psm.urdf"));
    let mut args = synth_args(&data, 3, 4, "160x128", 5);
    args.extend(["--urdf".to_string(), urdf.clone()]);
    let mut args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, _, err) = kinseg(&args);
    assert_eq!(code, 0, "{err}");
    let v = data.join("video01");
    let out = dir.path().join("render");
    render_video(&v, &out, &["--urdf", &urdf]);
    // The procedural tool on the same kinematics gives other masks: the URDF really was used.
    let plain = dir.path().join("plain");
    render_video(&v, &plain, &[]);
    let mut differs_from_procedural = false;
    for f in 0..4 {
        let name = format!("{f:03}.png");
        let rendered = image::open(out.join(&name)).unwrap().into_luma8();
        let stored = image::open(v.join("simulation").join(&name))
            .unwrap()
            .into_luma8();
        assert!(
            rendered == stored,
            "{name}: render --urdf differs from simulation/"
        );
        assert!(rendered.pixels().any(|p| p.0[0] == 255), "{name}: no tool");
        differs_from_procedural |= image::open(plain.join(&name)).unwrap().into_luma8() != stored;
    }
    assert!(differs_from_procedural);
    // The settings record says which robot drew the frames, so that a resumed job with the other one is refused.
    let stamp = std::fs::read_to_string(data.join("synth_settings.toml")).unwrap();
    assert!(
        !stamp.contains("robot = \"PSM / large needle driver\""),
        "{stamp}"
    );
    // Generated again into the same folder with the procedural tool, resumed or not, the other dataset's files
    // would mix with this one's: refused, the folder as it was.
    let before = std::fs::read(v.join("frames/000.png")).unwrap();
    args.pop();
    args.pop();
    for extra in [None, Some("--skip-existing")] {
        let mut a = args.clone();
        a.extend(extra);
        let (code, _, err) = kinseg(&a);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(
            err.contains("holds a dataset of other settings (`robot = "),
            "{err}"
        );
    }
    assert!(std::fs::read(v.join("frames/000.png")).unwrap() == before);
}
