//! `kinseg fk` end to end: JSON output, files, and exit code 2 with a located message for every bad input.

#![allow(clippy::unwrap_used)]

use crate::common::{kinseg, write};

#[test]
fn psm_pose_as_json() {
    let (code, out, err) = kinseg(&["fk", "--arm", "psm", "--q", "0.3,-0.2,0.15,0.5,-0.4,0.6"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["arm"], "psm");
    let m = &v["tip_in_base"];
    // SPEC §2 golden value.
    let expected = [
        [0.261610, 0.475175, 0.840100, 0.042795],
        [0.714825, -0.680242, 0.162158, 0.031415],
        [0.648525, 0.558103, -0.517625, -0.132593],
        [0.0, 0.0, 0.0, 1.0],
    ];
    for (i, row) in expected.iter().enumerate() {
        for (j, e) in row.iter().enumerate() {
            assert!(
                (m[i][j].as_f64().unwrap() - e).abs() < 1e-5,
                "[{i}][{j}] = {}",
                m[i][j]
            );
        }
    }
}

#[test]
fn ecm_pose_as_json_with_scopes() {
    let (code, out, _) = kinseg(&["fk", "--arm", "ecm", "--q", "0.2,-0.3,0.12,0.4"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["arm"], "ecm");
    assert!((v["tip_in_base"][0][3].as_f64().unwrap() - 0.022909).abs() < 1e-5);
    assert!((v["tip_in_base"][2][2].as_f64().unwrap() - -0.936292).abs() < 1e-5);
    let (code, up, _) = kinseg(&[
        "fk",
        "--arm",
        "ecm",
        "--q",
        "0.2,-0.3,0.12,0.4",
        "--scope",
        "up",
    ]);
    assert_eq!(code, 0);
    let u: serde_json::Value = serde_json::from_str(&up).unwrap();
    assert_eq!(u["tip_in_base"][0][3], v["tip_in_base"][0][3]);
    assert_ne!(u["tip_in_base"][0][1], v["tip_in_base"][0][1]);
}

#[test]
fn matrix_file_gives_one_pose_per_step_in_either_layout() {
    let dir = tempfile::tempdir().unwrap();
    let rows = write(
        dir.path(),
        "psm1.txt",
        "0 0.1 0.2\n0 0 0\n0.12 0.1 0.08\n0 0 0\n0 0 0\n0 0 0\n0.5 0.5 0.5\n",
    );
    let (code, out, err) = kinseg(&["fk", "--arm", "psm", "--file", &rows]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let poses = v.as_array().unwrap();
    assert_eq!(poses.len(), 3);
    // Step 1 is q = [0, 0, 0.12, 0, 0, 0]: tip at z = −0.1135 (SPEC §2).
    assert!((poses[0][2][3].as_f64().unwrap() - -0.1135).abs() < 1e-5);
    let cols = write(
        dir.path(),
        "psm1_t.txt",
        "0,0,0.12,0,0,0,0.5\n0.1,0,0.1,0,0,0,0.5\n0.2,0,0.08,0,0,0,0.5\n",
    );
    let (code, out2, _) = kinseg(&["fk", "--arm", "psm", "--file", &cols]);
    assert_eq!(code, 0);
    assert_eq!(out, out2);
    let square = write(
        dir.path(),
        "ecm.txt",
        "0 0 0 0\n0 0 0 0\n0.1 0.1 0.1 0.1\n0 0 0 0\n",
    );
    let (code, _, err) = kinseg(&["fk", "--arm", "ecm", "--file", &square]);
    assert_eq!(code, 2);
    assert!(
        err.contains("ambiguous") && err.contains("--layout"),
        "{err}"
    );
    let (code, out, _) = kinseg(&[
        "fk",
        "--arm",
        "ecm",
        "--file",
        &square,
        "--layout",
        "joints-by-rows",
    ]);
    assert_eq!(code, 0);
    assert_eq!(
        serde_json::from_str::<serde_json::Value>(&out)
            .unwrap()
            .as_array()
            .unwrap()
            .len(),
        4
    );
}

#[test]
fn every_bad_input_exits_2_with_one_located_message() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ragged = write(d, "ragged.txt", "0 0\n0 0 0\n");
    let empty = write(d, "empty.txt", "");
    let nan = write(d, "nan.txt", "0\n0\nnan\n0\n0\n0\n");
    let limits = write(d, "limits.txt", "0\n0\n0.5\n0\n0\n0\n");
    let text = write(d, "text.txt", "0\n0\nzero\n0\n0\n0\n");
    let missing = d.join("missing.txt").display().to_string();
    let cases: Vec<(Vec<&str>, String)> = vec![
        (
            vec!["fk", "--arm", "psm", "--q", "0,0,0"],
            "--q: expected 6 or 7".into(),
        ),
        (
            vec!["fk", "--arm", "ecm", "--q", "0,0,0,0,0"],
            "--q: expected 4 joint values for the ECM, got 5".into(),
        ),
        (
            vec!["fk", "--arm", "psm", "--q", "0,0,NaN,0,0,0"],
            "--q value 3: joint 3 (outer_insertion) is NaN".into(),
        ),
        (
            vec!["fk", "--arm", "psm", "--q", "0,0,inf,0,0,0"],
            "--q value 3: joint 3 (outer_insertion) is inf".into(),
        ),
        (
            vec!["fk", "--arm", "psm", "--q", "2,0,0.1,0,0,0"],
            "--q value 1: joint 1 (outer_yaw) = 2 rad is outside".into(),
        ),
        (
            vec!["fk", "--arm", "psm", "--q", "0,0,x,0,0,0"],
            "--q value 3: \"x\" is not a number".into(),
        ),
        (
            vec!["fk", "--arm", "scope", "--q", "0"],
            "invalid value 'scope' for '--arm".into(),
        ),
        (vec!["fk", "--arm", "psm"], "--q".into()),
        (
            vec!["fk", "--arm", "psm", "--file", &ragged],
            format!("{ragged}:2: ragged matrix"),
        ),
        (
            vec!["fk", "--arm", "psm", "--file", &empty],
            format!("{empty}: no values"),
        ),
        (
            vec!["fk", "--arm", "psm", "--file", &nan],
            format!("{nan}:3:1: joint 3 (outer_insertion) is NaN"),
        ),
        (
            vec!["fk", "--arm", "psm", "--file", &limits],
            format!("{limits}:3:1: joint 3 (outer_insertion) = 0.5 m"),
        ),
        (
            vec!["fk", "--arm", "psm", "--file", &text],
            format!("{text}:3:1: \"zero\" is not a number"),
        ),
        (
            vec!["fk", "--arm", "psm", "--file", &missing],
            format!("{missing}: cannot read"),
        ),
    ];
    for (args, expected) in cases {
        let (code, out, err) = kinseg(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?} printed {out}");
        assert!(
            err.contains(&expected),
            "{args:?}: {err:?} lacks {expected:?}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    // --allow-out-of-limits accepts the out-of-range file.
    let (code, _, err) = kinseg(&[
        "fk",
        "--arm",
        "psm",
        "--file",
        &limits,
        "--allow-out-of-limits",
    ]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn instruments_swap_through_the_dvrk_json_files() {
    let fixtures = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/crates/kinematics/tests/fixtures/dvrk_json"
    );
    let arm = format!("{fixtures}/psm.json");
    let q = "0,0,0.1,0,0,0";
    let tip_z = |extra: &[&str]| {
        let mut args = vec!["fk", "--arm", "psm", "--q", q];
        args.extend_from_slice(extra);
        let (code, out, err) = kinseg(&args);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        v["tip_in_base"][2][3].as_f64().unwrap()
    };
    let built_in = tip_z(&[]);
    let lnd = tip_z(&[
        "--dvrk-arm",
        &arm,
        "--dvrk-tool",
        &format!("{fixtures}/LARGE_NEEDLE_DRIVER_400006.json"),
    ]);
    let long = tip_z(&[
        "--dvrk-arm",
        &arm,
        "--dvrk-tool",
        &format!("{fixtures}/LONG_WRIST_TOOL.json"),
    ]);
    assert!((built_in - lnd).abs() < 1e-12);
    // The long-wrist instrument's A is 0.0150 m instead of 0.0091 m.
    assert!(
        ((built_in - long).abs() - 0.0059).abs() < 1e-6,
        "{built_in} vs {long}"
    );
    let (code, _, err) = kinseg(&["fk", "--arm", "psm", "--q", q, "--dvrk-arm", &arm]);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = kinseg(&[
        "fk",
        "--arm",
        "psm",
        "--q",
        q,
        "--dvrk-arm",
        &arm,
        "--dvrk-tool",
        &arm,
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("missing \"tooltip-offset\""), "{err}");
    let (code, out, _) = kinseg(&[
        "fk",
        "--arm",
        "ecm",
        "--q",
        "0.2,-0.3,0.12,0.4",
        "--dvrk-ecm",
        &format!("{fixtures}/ecm.json"),
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!((v["tip_in_base"][0][3].as_f64().unwrap() - 0.022909).abs() < 1e-5);
}

/// `fk --urdf` on the shipped SurRoL PSM: the tool-tip link's pose in the URDF's root frame equals the DH chain's
/// `measured_cp` (from `fk --arm psm`) composed with the two fixed transforms the kinematics tests state
/// (`A`: the RCM 0.4864 m along the base's y; `B`: 10.2 mm along tip z and RotZ(π)), to the 2 µm by which the
/// dVRK's literal 1.5708 differs from π/2; in dVRK order, by dVRK name and by URDF name alike.
#[test]
fn urdf_tip_link_equals_the_dh_tip_up_to_the_stated_transforms() {
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/data/surrol/psm/psm.urdf")
        .display()
        .to_string();
    let q = "0.3,-0.2,0.15,0.5,-0.4,0.6";
    let pose = |args: &[&str], key: &str| -> Vec<Vec<f64>> {
        let (code, out, err) = kinseg(args);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        serde_json::from_value(v[key].clone()).unwrap()
    };
    let dh = pose(&["fk", "--arm", "psm", "--q", q], "tip_in_base");
    let by_order = pose(&["fk", "--urdf", &urdf, "--q", q], "link_in_root");
    let by_dvrk_name = pose(
        &[
            "fk", "--urdf", &urdf, "--q",
            "outer_yaw=0.3,outer_pitch=-0.2,outer_insertion=0.15,outer_roll=0.5,outer_wrist_pitch=-0.4,outer_wrist_yaw=0.6",
        ],
        "link_in_root",
    );
    let by_urdf_name = pose(
        &[
            "fk", "--urdf", &urdf, "--link", "psm_tool_tip_link", "--q",
            "psm_yaw_joint=0.3,psm_pitch_back_joint=-0.2,psm_main_insertion_joint=0.15,psm_tool_roll_joint=0.5,\
             psm_tool_pitch_joint=-0.4,psm_tool_yaw_joint=0.6,psm_tool_gripper2_joint=0",
        ],
        "link_in_root",
    );
    // Expected: A · T_dh · B with A = Trans(0, 0.4864, 0) and B = Trans(0, 0, 0.0102) · RotZ(π), by hand:
    // rotation columns x, y flip sign; position = p + 0.0102 · z + (0, 0.4864, 0).
    let mut expected = dh.clone();
    for r in 0..3 {
        expected[r][0] = -dh[r][0];
        expected[r][1] = -dh[r][1];
        expected[r][3] = dh[r][3] + 0.0102 * dh[r][2] + if r == 1 { 0.4864 } else { 0.0 };
    }
    for got in [&by_order, &by_dvrk_name, &by_urdf_name] {
        for r in 0..4 {
            for c in 0..4 {
                // Positions to 3 µm, rotation entries to 3e-5 (the 1.8e-5 rad orientation residual).
                let tol = if c == 3 { 3e-6 } else { 3e-5 };
                assert!(
                    (got[r][c] - expected[r][c]).abs() < tol,
                    "[{r}][{c}]: {got:?} vs {expected:?}"
                );
            }
        }
    }
    // A recording: one pose per step.
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/psm1.txt");
    let (code, out, err) = kinseg(&["fk", "--urdf", &urdf, "--file", &file.display().to_string()]);
    assert_eq!(code, 0, "{err}");
    let poses: Vec<Vec<Vec<f64>>> = serde_json::from_str(&out).unwrap();
    assert_eq!(poses.len(), 60);
}

/// The dVRK's own files of each release family: a 1.x combined file alone, a 2.x arm file with its tool file, and a
/// 2.x arm file alone (exit 2, naming the file and asking for the tool file).
#[test]
fn dvrk_files_of_every_release_family() {
    let share = |release: &str, rel: &str| {
        format!(
            "{}/crates/kinematics/tests/fixtures/dvrk/{release}/share/{rel}",
            env!("CARGO_MANIFEST_DIR")
        )
    };
    let q = "0.3,-0.2,0.15,0.5,-0.4,0.6";
    let tip = |extra: &[&str]| {
        let mut args = vec!["fk", "--arm", "psm", "--q", q];
        args.extend_from_slice(extra);
        let (code, out, err) = kinseg(&args);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        v["tip_in_base"].clone()
    };
    let built_in = tip(&[]);
    // Same DH numbers in every release: the same pose, printed identically.
    let one_x = tip(&[
        "--dvrk-arm",
        &share("1.5.0", "psm-large-needle-driver.json"),
    ]);
    let two_four = tip(&[
        "--dvrk-arm",
        &share("2.4.0", "kinematic/PSM.json"),
        "--dvrk-tool",
        &share("2.4.0", "tool/LARGE_NEEDLE_DRIVER_400006.json"),
    ]);
    assert_eq!(one_x, built_in);
    assert_eq!(two_four, built_in);
    // SPEC §2 golden value.
    assert!((built_in[0][3].as_f64().unwrap() - 0.042795).abs() < 1e-5);
    let arm = share("2.4.0", "kinematic/PSM.json");
    let (code, _, err) = kinseg(&["fk", "--arm", "psm", "--q", q, "--dvrk-arm", &arm]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("PSM.json") && err.contains("--dvrk-tool"),
        "{err}"
    );
}

#[test]
fn a_reader_that_stops_early_is_not_an_error() {
    // `kinseg fk --file … | head`: 3000 poses (~600 KB of JSON) into a pipe whose reader closes at once.
    use std::io::Read;
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let rows: Vec<String> = [0.1, -0.2, 0.12, 0.3, 0.2, -0.1, 0.4]
        .iter()
        .map(|v| vec![v.to_string(); 3000].join(" "))
        .collect();
    let file = write(dir.path(), "long.txt", &(rows.join("\n") + "\n"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_kinseg"))
        .args(["fk", "--arm", "psm", "--file", &file])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 16];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    // The read end is dropped here: the rest of the output meets a closed pipe.
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {err}", out.status);
    assert!(!err.contains("panicked"), "{err}");
    assert!(first.starts_with(b"[[["));
}
