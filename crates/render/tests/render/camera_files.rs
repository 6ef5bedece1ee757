//! Cameras from ROS camera_info YAML and OpenCV FileStorage YAML/XML (fixtures written by
//! `tests/fixtures/calibration/make_calibration.py` in the tools' own layouts; expected values are the numbers in
//! that script, or hand computations noted beside each assertion).

use std::path::{Path, PathBuf};

use kinseg_render::camera_files::{camera_from_str, split_camera_paths, MAX_BASELINE_M};
use kinseg_render::{Camera, Distortion, StereoView};

fn calib(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/calibration")
        .join(name)
}

/// The left camera of `make_calibration.py` (`L`).
fn left_camera() -> Camera {
    Camera {
        fx_px: 630.5,
        fy_px: 628.75,
        cx_px: 361.25,
        cy_px: 289.5,
        width_px: 720,
        height_px: 576,
        distortion: Some(Distortion {
            k1: -0.25,
            k2: 0.08,
            p1: 0.001,
            p2: -0.0005,
            k3: 0.0125,
        }),
        baseline_m: None,
    }
}

/// The right camera of `make_calibration.py` (`R`).
fn right_camera() -> Camera {
    Camera {
        fx_px: 631.0,
        fy_px: 629.25,
        cx_px: 358.75,
        cy_px: 290.0,
        width_px: 720,
        height_px: 576,
        distortion: Some(Distortion {
            k1: -0.24,
            k2: 0.07,
            p1: 0.0005,
            p2: 0.0002,
            k3: 0.0,
        }),
        baseline_m: None,
    }
}

fn assert_close(a: &Camera, b: &Camera) {
    let (da, db) = (
        a.distortion.unwrap_or_default(),
        b.distortion.unwrap_or_default(),
    );
    let pairs = [
        (a.fx_px, b.fx_px),
        (a.fy_px, b.fy_px),
        (a.cx_px, b.cx_px),
        (a.cy_px, b.cy_px),
        (da.k1, db.k1),
        (da.k2, db.k2),
        (da.p1, db.p1),
        (da.p2, db.p2),
        (da.k3, db.k3),
        (a.baseline_m.unwrap_or(0.0), b.baseline_m.unwrap_or(0.0)),
    ];
    for (x, y) in pairs {
        assert!(
            (x - y).abs() <= 1e-12 * x.abs().max(1.0),
            "{a:?}\nvs\n{b:?}"
        );
    }
    assert_eq!((a.width_px, a.height_px), (b.width_px, b.height_px));
    assert_eq!(a.baseline_m.is_some(), b.baseline_m.is_some());
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn ros_camera_info_gives_the_file_numbers() {
    let c = Camera::from_file(&calib("ros_left.yaml")).unwrap();
    assert_close(&c, &left_camera());
}

#[test]
fn ros_pair_baseline_is_minus_tx_over_fx() {
    let paths = [calib("ros_left.yaml"), calib("ros_right.yaml")];
    // Right P: fx' = 600, P[0][3] = Tx = −3.3 → B = 3.3 / 600 = 0.0055 m (by hand).
    let left = Camera::from_files(&paths, StereoView::Left).unwrap();
    assert_close(
        &left,
        &Camera {
            baseline_m: Some(0.0055),
            ..left_camera()
        },
    );
    let right = Camera::from_files(&paths, StereoView::Right).unwrap();
    assert_close(
        &right,
        &Camera {
            baseline_m: Some(0.0055),
            ..right_camera()
        },
    );
    // Swapped order: the first file has Tx ≠ 0.
    let err = Camera::from_files(&[&paths[1], &paths[0]], StereoView::Left)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("ros_right.yaml") && err.contains("projection_matrix") && err.contains("-3.3"),
        "{err}"
    );
    // The CLI form `left.yaml,right.yaml`.
    let joined = PathBuf::from(format!("{},{}", paths[0].display(), paths[1].display()));
    assert_eq!(split_camera_paths(&joined), paths.to_vec());
    assert_eq!(split_camera_paths(&paths[0]), vec![paths[0].clone()]);
}

#[test]
fn opencv_yaml_and_xml_give_the_same_camera() {
    let yaml = Camera::from_file(&calib("opencv_calibration.yml")).unwrap();
    let xml = Camera::from_file(&calib("opencv_calibration.xml")).unwrap();
    assert_eq!(yaml, xml);
    assert_close(&yaml, &left_camera());
    // ROS and OpenCV spellings of the same numbers agree too.
    assert_close(&Camera::from_file(&calib("ros_left.yaml")).unwrap(), &yaml);
}

#[test]
fn opencv_stereo_files_merge_and_pick_a_view() {
    let paths = [
        calib("stereo_intrinsics.yml"),
        calib("stereo_extrinsics.yml"),
    ];
    // |T| = |(−0.0054, 0.0001, −0.0002)| = 0.0054046276467486646 (make_calibration.py).
    let b = 0.005_404_627_646_748_664_6;
    let left = Camera::from_files(&paths, StereoView::Left).unwrap();
    assert_close(
        &left,
        &Camera {
            baseline_m: Some(b),
            ..left_camera()
        },
    );
    let right = Camera::from_files(&paths, StereoView::Right).unwrap();
    assert_close(
        &right,
        &Camera {
            baseline_m: Some(b),
            ..right_camera()
        },
    );
    // Intrinsics alone: the left camera, no baseline; the right view needs T.
    let intr = Camera::from_file(&calib("stereo_intrinsics.yml")).unwrap();
    assert_close(&intr, &left_camera());
    let err = Camera::from_files(&paths[..1], StereoView::Right)
        .unwrap_err()
        .to_string();
    assert!(err.contains("`T`") && err.contains("missing"), "{err}");
}

#[test]
fn stereo_translations_in_millimetres_or_swapped_are_refused() {
    let intr = std::fs::read_to_string(calib("stereo_intrinsics.yml")).unwrap();
    let t = |x: f64| {
        format!("{intr}T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ {x}, 0.1, -0.2 ]\n")
    };
    // T in millimetres: |T| ≈ 5.4 > MAX_BASELINE_M.
    const { assert!(5.4 > MAX_BASELINE_M) };
    let err = camera_from_str(&t(-5.4), "mm.yml", StereoView::Left)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("mm.yml")
            && err.contains("`T`")
            && err.contains("millimetres")
            && err.contains("metres"),
        "{err}"
    );
    // T.x > 0: the second camera is on the first one's left.
    let err = camera_from_str(&t(0.0054), "swap.yml", StereoView::Left)
        .unwrap_err()
        .to_string();
    assert!(err.contains("T.x < 0"), "{err}");
}

#[test]
fn distortion_models() {
    let base = std::fs::read_to_string(calib("ros_left.yaml")).unwrap();
    let with = |model: &str, data: &str| {
        let text = base
            .replace(
                "distortion_model: plumb_bob",
                &format!("distortion_model: {model}"),
            )
            .replace(
                "  cols: 5\n  data: [-0.250000, 0.080000, 0.001000, -0.000500, 0.012500]",
                &format!(
                    "  cols: {}\n  data: [{data}]",
                    if data.is_empty() {
                        0
                    } else {
                        data.split(',').count()
                    }
                ),
            );
        assert_ne!(text, base);
        camera_from_str(&text, "d.yaml", StereoView::Left)
    };
    // rational_polynomial with k4 = k5 = k6 = 0 is Brown–Conrady.
    let c = with(
        "rational_polynomial",
        "-0.25, 0.08, 0.001, -0.0005, 0.0125, 0, 0, 0",
    )
    .unwrap();
    assert_close(&c, &left_camera());
    // A non-zero k5 is refused, naming the coefficient and its value.
    let err = with(
        "rational_polynomial",
        "-0.25, 0.08, 0.001, -0.0005, 0.0125, 0, 0.03, 0",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("d.yaml") && err.contains("k5") && err.contains("0.03"),
        "{err}"
    );
    // Fisheye cannot be represented.
    let err = with("equidistant", "0.1, 0.01, 0.001, 0.0001")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("distortion_model") && err.contains("equidistant"),
        "{err}"
    );
    let err = with("weird", "0.1").unwrap_err().to_string();
    assert!(
        err.contains("\"weird\"") && err.contains("plumb_bob"),
        "{err}"
    );
    // plumb_bob with 8 coefficients is not plumb_bob.
    let err = with("plumb_bob", "0, 0, 0, 0, 0, 0, 0, 0")
        .unwrap_err()
        .to_string();
    assert!(err.contains("8 coefficients"), "{err}");
    // An empty list (a rectified camera) is the pinhole.
    let c = with("plumb_bob", "").unwrap();
    assert_eq!(c.distortion, None);
    assert_eq!(c.fx_px, 630.5);
}

#[test]
fn opencv_extra_coefficients_must_be_zero() {
    let xml = std::fs::read_to_string(calib("opencv_calibration.xml")).unwrap();
    let eight = xml.replace("<rows>5</rows>", "<rows>8</rows>").replace(
        "1.2500000000000001e-02</data>",
        "1.2500000000000001e-02 0. 0. 0.</data>",
    );
    let c = camera_from_str(&eight, "eight.xml", StereoView::Left).unwrap();
    assert_close(&c, &left_camera());
    let bad = eight.replace(
        "1.2500000000000001e-02 0. 0. 0.",
        "1.2500000000000001e-02 0.5 0. 0.",
    );
    let err = camera_from_str(&bad, "eight.xml", StereoView::Left)
        .unwrap_err()
        .to_string();
    assert!(err.contains("k4") && err.contains("0.5"), "{err}");
}

#[test]
fn wrong_and_missing_keys_name_the_file_key_and_value() {
    let yaml = std::fs::read_to_string(calib("opencv_calibration.yml")).unwrap();
    let cases: Vec<(String, &str, &[&str])> = vec![
        (yaml.replace("image_width: 720\n", ""), "a.yml", &["a.yml", "`image_width`", "missing"]),
        (yaml.replace("image_height: 576", "image_height: 57.5"), "a.yml", &["`image_height`", "57.5"]),
        (yaml.replace("camera_matrix:", "camera_mtx:"), "a.yml", &["no camera matrix", "camera_matrix"]),
        (
            yaml.replace("   rows: 3\n   cols: 3", "   rows: 2\n   cols: 3"),
            "a.yml",
            &["`camera_matrix`", "rows = 2", "9 values"],
        ),
        (
            yaml.replace("3.6125000000000000e+02, 0.0000000000000000e+00,", "3.6125000000000000e+02, 0.5,"),
            "a.yml",
            &["`camera_matrix`", "[0.5, 628.75, 289.5]"],
        ),
        (
            yaml.replace("6.3050000000000000e+02, 0.0000000000000000e+00,", "6.3050000000000000e+02, 1.5,"),
            "a.yml",
            &["skew", "1.5"],
        ),
        (yaml.replace("image_width: 720", "image_width: [720"), "a.yml", &["a.yml:", "invalid YAML"]),
        ("<opencv_storage><image_width>7".to_string(), "x.xml", &["x.xml", "truncated"]),
        ("<storage></storage>".to_string(), "x.xml", &["x.xml:", "<opencv_storage>"]),
        (
            "<opencv_storage><camera_matrix type_id=\"opencv-matrix\"><rows>3</rows><cols>x</cols></camera_matrix></opencv_storage>"
                .to_string(),
            "x.xml",
            &["`camera_matrix`", "<cols> is \"x\""],
        ),
    ];
    for (text, source, needles) in cases {
        let err = camera_from_str(&text, source, StereoView::Left)
            .unwrap_err()
            .to_string();
        for n in needles {
            assert!(err.contains(n), "{n:?} not in {err:?}");
        }
    }
}

#[test]
fn from_file_reads_every_format_and_sniffs_without_extension() {
    let dir = tempfile::tempdir().unwrap();
    let toml = write(
        dir.path(),
        "cam.toml",
        "fx = 500\nfy = 510\ncx = 160\ncy = 128\nwidth = 320\nheight = 256\n",
    );
    assert_eq!(Camera::from_file(&toml).unwrap().fy_px, 510.0);
    for name in [
        "opencv_calibration.yml",
        "opencv_calibration.xml",
        "ros_left.yaml",
    ] {
        let text = std::fs::read_to_string(calib(name)).unwrap();
        let bare = write(dir.path(), &format!("{name}.calib"), &text);
        assert_close(&Camera::from_file(&bare).unwrap(), &left_camera());
    }
    let err = Camera::from_files(&[&toml, &toml], StereoView::Left)
        .unwrap_err()
        .to_string();
    assert!(err.contains("TOML") && err.contains("alone"), "{err}");
    let err = Camera::from_files::<&Path>(&[], StereoView::Left)
        .unwrap_err()
        .to_string();
    assert!(err.contains("0 files"), "{err}");
}
