//! CSV reader: every accepted format (rostopic `echo -p` exports, name keying, 7 values, named columns) and every
//! bad input (empty, header only, ragged, not a number, NaN / inf, missing columns, wrong count), with the
//! file:line:column each error names.

// Tests fail loudly on purpose; the workspace's unwrap lint is for library code.
#![allow(clippy::unwrap_used)]

use kinseg_kinematics::readers::csv::{parse_csv, read_csv};
use kinseg_kinematics::readers::matrix::Layout;
use kinseg_kinematics::readers::read_trajectory;
use kinseg_kinematics::{ArmKind, KinematicsError, Psm};

use crate::common::fixture;

const T: u64 = 1_600_000_000_123_456_789;

fn secs(ns: u64) -> f64 {
    (ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 * 1e-9
}

fn rows() -> [[f64; 6]; 4] {
    [
        [0.10, -0.20, 0.120, 0.30, -0.40, 0.50],
        [0.11, -0.19, 0.121, 0.31, -0.39, 0.51],
        [0.12, -0.18, 0.122, 0.32, -0.38, 0.52],
        [0.13, -0.17, 0.123, 0.33, -0.37, 0.53],
    ]
}

fn err_text(path: &str, kind: ArmKind) -> String {
    let p = fixture(path);
    match read_csv(&p, kind) {
        Ok(t) => panic!("{path}: expected an error, read {} steps", t.num_steps()),
        Err(e) => e.to_string(),
    }
}

fn path_of(rel: &str) -> String {
    fixture(rel).display().to_string()
}

#[test]
fn rostopic_export_of_measured_js() {
    let t = read_csv(&fixture("csv/psm1_measured_js.csv"), ArmKind::Psm).unwrap();
    assert_eq!(t.num_steps(), 4);
    assert_eq!(t.num_joints(), 6);
    assert_eq!(t.kind, ArmKind::Psm);
    for (s, q) in rows().iter().enumerate() {
        assert_eq!(t.step(s).unwrap(), q, "step {s}");
    }
    // header.stamp wins over %time; the zero stamp of row 3 falls back on %time (stamp + 2 ms).
    let time = t.time_s.as_ref().unwrap();
    let expected = [
        secs(T),
        secs(T + 10_000_000),
        secs(T + 20_000_000 + 2_000_000),
        secs(T + 30_000_000),
    ];
    for (a, b) in time.iter().zip(expected) {
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    }
    // Every value keeps its cell: step 2 (line 3), joint 3 is field.position2, the 13th column.
    assert_eq!(
        t.location(1, 2),
        format!("{}:3:13", path_of("csv/psm1_measured_js.csv"))
    );
    t.check_psm(&Psm::large_needle_driver(), false).unwrap();
}

#[test]
fn name_columns_key_the_joints() {
    let t = read_csv(&fixture("csv/psm1_shuffled_names.csv"), ArmKind::Psm).unwrap();
    for (s, q) in rows().iter().enumerate() {
        assert_eq!(t.step(s).unwrap(), q, "step {s}");
    }
    // outer_yaw is the second name, so its value sits in field.position1 (column 12).
    assert_eq!(
        t.location(0, 0),
        format!("{}:2:12", path_of("csv/psm1_shuffled_names.csv"))
    );
}

#[test]
fn seven_values_with_the_jaw_and_bracket_spelling() {
    let t = read_csv(&fixture("csv/psm1_jaw7.csv"), ArmKind::Psm).unwrap();
    assert_eq!(t.num_joints(), 7);
    assert_eq!(t.joint_names.last().map(String::as_str), Some("jaw"));
    for (s, q) in rows().iter().enumerate() {
        let step = t.step(s).unwrap();
        assert_eq!(&step[..6], q);
        assert!((step[6] - (0.2 + 0.1 * s as f64)).abs() < 1e-15);
    }
    assert!((t.time_s.as_ref().unwrap()[1] - secs(T + 10_000_000)).abs() < 1e-6);
}

#[test]
fn ecm_named_columns_in_seconds() {
    let t = read_csv(&fixture("csv/ecm_named.csv"), ArmKind::Ecm).unwrap();
    assert_eq!((t.num_steps(), t.num_joints()), (3, 4));
    assert_eq!(t.step(2).unwrap(), &[0.2, -0.2, 0.07, 0.2]);
    assert_eq!(t.time_s.as_deref(), Some(&[1.5, 1.65, 1.8][..]));
    // The ECM's joint names do not include a jaw; the same file is not a PSM file (no wrist joints).
    let e = err_text("csv/ecm_named.csv", ArmKind::Psm);
    assert!(
        e.contains("ecm_named.csv:1:1") && e.contains("missing columns"),
        "{e}"
    );
    assert!(e.contains("outer_wrist_pitch, outer_wrist_yaw"), "{e}");
}

#[test]
fn named_columns_any_order_with_bom_and_crlf() {
    let t = read_csv(&fixture("csv/psm_named_jaw.csv"), ArmKind::Psm).unwrap();
    assert_eq!((t.num_steps(), t.num_joints()), (3, 7));
    for (s, q) in rows().iter().take(3).enumerate() {
        let step = t.step(s).unwrap();
        assert_eq!(&step[..6], q, "step {s}");
        assert_eq!(step[6], 0.3);
    }
    assert_eq!(t.time_s.as_deref(), Some(&[10.0, 10.15, 10.3][..]));
    // outer_yaw is the 4th column.
    assert_eq!(
        t.location(0, 0),
        format!("{}:2:4", path_of("csv/psm_named_jaw.csv"))
    );
}

#[test]
fn other_position_spellings() {
    for h in [
        "position_",
        "position.",
        "position",
        "/PSM1/measured_js/position_",
    ] {
        let header: Vec<String> = (0..6).map(|i| format!("{h}{i}")).collect();
        let text = format!("time,{}\n0.5,1,2,3,4,5,6\n", header.join(","));
        let t = parse_csv(&text, "mem.csv", ArmKind::Psm).unwrap();
        assert_eq!(t.step(0).unwrap(), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], "{h}");
        assert_eq!(t.time_s.as_deref(), Some(&[0.5][..]));
    }
    // Columns out of index order are put back in order.
    let t = parse_csv(
        "position1,position0,position3,position2\n2,1,4,3\n",
        "m.csv",
        ArmKind::Ecm,
    )
    .unwrap();
    assert_eq!(t.step(0).unwrap(), &[1.0, 2.0, 3.0, 4.0]);
    // 1-based indices.
    let t = parse_csv(
        "q,position1,position2,position3,position4\nx,1,2,3,4\n",
        "m.csv",
        ArmKind::Ecm,
    )
    .unwrap();
    assert_eq!(t.step(0).unwrap(), &[1.0, 2.0, 3.0, 4.0]);
    // No time column.
    assert_eq!(t.time_s, None);
}

#[test]
fn quoted_fields_and_blank_lines() {
    let text = "\"%time\",\"frame\",position0,position1,position2,position3\n\n\
                1000000000,\"a, \"\"quoted\"\"\nframe\",1,2,3,4\n\n2000000000 , plain , 5 , 6 , 7 , 8 \n";
    let t = parse_csv(text, "q.csv", ArmKind::Ecm).unwrap();
    assert_eq!(t.num_steps(), 2);
    assert_eq!(t.step(1).unwrap(), &[5.0, 6.0, 7.0, 8.0]);
    assert_eq!(t.time_s.as_deref(), Some(&[1.0, 2.0][..]));
    // The second data row starts on line 6 (the quoted field spans lines 3-4, line 5 is blank).
    assert_eq!(t.location(1, 0), "q.csv:6:3");
    // An unclosed quote and text after a closing quote.
    let e = parse_csv("a,position0\n\"x,1\n", "u.csv", ArmKind::Ecm)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("u.csv:2:1:") && e.contains("never closed"),
        "{e}"
    );
    let e = parse_csv("a,b\n\"x\"y,1\n", "v.csv", ArmKind::Ecm)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("v.csv:2:1:") && e.contains("after the closing quote"),
        "{e}"
    );
}

#[test]
fn read_trajectory_dispatches_by_extension() {
    let t = read_trajectory(&fixture("csv/ecm_named.csv"), ArmKind::Ecm, None).unwrap();
    assert_eq!(t.num_steps(), 3);
    let e = read_trajectory(
        &fixture("dvrk2x.bag"),
        ArmKind::Psm,
        Some(Layout::JointsByRows),
    )
    .unwrap_err();
    // A bag is refused with the two ways in: one arm's messages, or every arm on one grid.
    assert!(
        e.to_string().contains("read_arm_messages") && e.to_string().contains("read_recording"),
        "{e}"
    );
}

#[test]
fn empty_file() {
    let e = err_text("csv/empty.csv", ArmKind::Psm);
    assert!(
        e.starts_with(&format!("{}:1:1:", path_of("csv/empty.csv"))) && e.contains("empty file"),
        "{e}"
    );
    let e = parse_csv("\n\n  \n", "blank.csv", ArmKind::Psm)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("blank.csv:1:1:") && e.contains("empty file"),
        "{e}"
    );
}

#[test]
fn header_only() {
    let e = err_text("csv/header_only.csv", ArmKind::Psm);
    assert!(
        e.starts_with(&format!("{}:1:1:", path_of("csv/header_only.csv"))),
        "{e}"
    );
    assert!(e.contains("no data rows"), "{e}");
}

#[test]
fn no_header() {
    let e = parse_csv(
        "0.1,0.2,0.3,0.4\n0.1,0.2,0.3,0.4\n",
        "bare.csv",
        ArmKind::Ecm,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("bare.csv:1:1:") && e.contains("header row"),
        "{e}"
    );
}

#[test]
fn ragged_row() {
    let e = err_text("csv/ragged.csv", ArmKind::Psm);
    // Line 4 has 5 fields for 7 columns: the first missing one is column 6.
    assert!(
        e.starts_with(&format!("{}:4:6:", path_of("csv/ragged.csv"))),
        "{e}"
    );
    assert!(
        e.contains("ragged row: 5 fields but the header (line 1) has 7"),
        "{e}"
    );
    // Too many fields: the first extra one.
    let e = parse_csv(
        "a,position0,position1,position2,position3\nx,1,2,3,4,5\n",
        "r.csv",
        ArmKind::Ecm,
    )
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("r.csv:2:6:") && e.contains("ragged"), "{e}");
}

#[test]
fn not_a_number() {
    let e = err_text("csv/not_a_number.csv", ArmKind::Psm);
    assert!(
        e.starts_with(&format!("{}:3:4:", path_of("csv/not_a_number.csv"))),
        "{e}"
    );
    assert!(
        e.contains("\"abc\"") && e.contains("field.position2") && e.contains("not a number"),
        "{e}"
    );
    let e = parse_csv(
        "position0,position1,position2,position3\n1,,3,4\n",
        "e.csv",
        ArmKind::Ecm,
    )
    .unwrap_err();
    assert!(
        e.to_string().starts_with("e.csv:2:2:") && e.to_string().contains("empty cell"),
        "{e}"
    );
    let e = parse_csv(
        "%time,position0,position1,position2,position3\n1.5,1,2,3,4\n",
        "t.csv",
        ArmKind::Ecm,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("t.csv:2:1:") && e.contains("integer number of nanoseconds"),
        "{e}"
    );
}

#[test]
fn nan_and_infinity_are_kept_and_flagged_at_their_cell() {
    let psm = Psm::large_needle_driver();
    let t = read_csv(&fixture("csv/nan.csv"), ArmKind::Psm).unwrap();
    assert!(t.step(1).unwrap()[3].is_nan());
    let e = t.check_psm(&psm, true).unwrap_err();
    assert!(
        matches!(e, KinematicsError::NotFinite { index: 4, .. }),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(
        e.starts_with(&format!("{}:3:5:", path_of("csv/nan.csv"))) && e.contains("NaN"),
        "{e}"
    );

    let t = read_csv(&fixture("csv/inf.csv"), ArmKind::Psm).unwrap();
    assert_eq!(t.step(2).unwrap()[5], f64::NEG_INFINITY);
    let e = t.check_psm(&psm, true).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}:4:7:", path_of("csv/inf.csv"))) && e.contains("inf"),
        "{e}"
    );
}

#[test]
fn missing_columns() {
    let e = err_text("csv/missing_position.csv", ArmKind::Psm);
    assert!(
        e.starts_with(&format!("{}:1:4:", path_of("csv/missing_position.csv"))),
        "{e}"
    );
    assert!(e.contains("missing column position2"), "{e}");
    let e = err_text("csv/missing_named.csv", ArmKind::Psm);
    assert!(
        e.starts_with(&format!("{}:1:1:", path_of("csv/missing_named.csv"))),
        "{e}"
    );
    assert!(e.contains("outer_roll") && !e.contains("outer_yaw,"), "{e}");
    let e = err_text("csv/no_joint_columns.csv", ArmKind::Psm);
    assert!(
        e.contains("no joint columns") && e.contains("field.data"),
        "{e}"
    );
    let e = parse_csv(
        "position0,position0,position1,position2\n1,2,3,4\n",
        "d.csv",
        ArmKind::Ecm,
    )
    .unwrap_err();
    assert!(
        e.to_string().starts_with("d.csv:1:2:") && e.to_string().contains("second position column"),
        "{e}"
    );
}

#[test]
fn wrong_joint_count() {
    let e = read_csv(&fixture("csv/wrong_count.csv"), ArmKind::Psm).unwrap_err();
    assert!(
        matches!(e, KinematicsError::JointCount { got: 5, .. }),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(
        e.starts_with(&format!("{}:1:2:", path_of("csv/wrong_count.csv"))),
        "{e}"
    );
    assert!(e.contains("6 or 7"), "{e}");
    // 6 positions are not an ECM.
    let e = err_text("csv/psm1_measured_js.csv", ArmKind::Ecm);
    assert!(
        e.contains("expected 4 joint values for the ECM, got 6"),
        "{e}"
    );
}

#[test]
fn bad_joint_names() {
    let header = "position0,position1,position2,position3,name0,name1,name2,name3";
    // A name the reader does not know among known ones.
    let e = parse_csv(
        &format!("{header}\n1,2,3,4,yaw,pitch,insertion,spin\n"),
        "n.csv",
        ArmKind::Ecm,
    )
    .unwrap_err();
    assert!(
        e.to_string().starts_with("n.csv:2:8:") && e.to_string().contains("\"spin\""),
        "{e}"
    );
    // Names that change between rows.
    let text =
        format!("{header}\n1,2,3,4,yaw,pitch,insertion,roll\n1,2,3,4,pitch,yaw,insertion,roll\n");
    let e = parse_csv(&text, "c.csv", ArmKind::Ecm)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("c.csv:3:5:") && e.contains("joint names change"),
        "{e}"
    );
    // Unknown names everywhere: positional.
    let t = parse_csv(
        &format!("{header}\n1,2,3,4,a,b,c,d\n"),
        "p.csv",
        ArmKind::Ecm,
    )
    .unwrap();
    assert_eq!(t.step(0).unwrap(), &[1.0, 2.0, 3.0, 4.0]);
}

#[test]
fn never_panics_on_odd_input() {
    let inputs = [
        "",
        "\"",
        "\"\"\"",
        ",,,\n,,,",
        "position0\n",
        "position0,position1,position2,position3\n1,2,3",
        "position[,position[]\n1,2",
        "position99999999999999999999999,position0\n1,2\n",
        "\u{feff}",
        "a,\"b\"\r\n\"\r\n",
        "time,yaw,pitch,insertion,roll\nnan,1,2,3,4\n",
        "field.header.stamp,%time,yaw,pitch,insertion,roll\n0,,1,2,3,4\n",
        "field.header.stamp,yaw,pitch,insertion,roll\n-5,1,2,3,4\n",
        "é,ü,position0\nx,y,1\n",
    ];
    for text in inputs {
        for kind in [ArmKind::Psm, ArmKind::Ecm] {
            let _ = parse_csv(text, "odd.csv", kind);
        }
    }
}
