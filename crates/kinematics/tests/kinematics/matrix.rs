//! The paper's text matrices: layouts, separators and every bad input.

use kinseg_kinematics::readers::matrix::{parse_matrix, Layout};
use kinseg_kinematics::{ArmKind, KinematicsError, Psm};

#[test]
fn joints_by_rows_and_by_columns_give_the_same_trajectory() {
    let rows = "# PSM1, 7×3\n0.1 0.2 0.3\n0 0 0\n0.1,0.11,0.12\n0 0 0\n0 0 0\n0 0 0\n0.5 0.6 0.7\n";
    let cols = "0.1, 0, 0.1, 0, 0, 0, 0.5\n0.2 0 0.11 0 0 0 0.6\n\n0.3 0 0.12 0 0 0 0.7\n";
    let a = parse_matrix(rows, "a.txt", ArmKind::Psm, None).unwrap();
    let b = parse_matrix(cols, "b.txt", ArmKind::Psm, None).unwrap();
    assert_eq!(a.num_steps(), 3);
    assert_eq!(a.num_joints(), 7);
    assert_eq!(a.positions(), b.positions());
    assert_eq!(a.step(1).unwrap(), &[0.2, 0.0, 0.11, 0.0, 0.0, 0.0, 0.6]);
    // Origins point at the cell: step 2 (0-based 1), joint 3 is line 4, column 2 of a.txt.
    assert_eq!(a.location(1, 2), "a.txt:4:2");
    assert_eq!(b.location(2, 2), "b.txt:4:3");
    let ecm = parse_matrix("0 0.1\n0 0\n0.05 0.06\n0 0\n", "e.txt", ArmKind::Ecm, None).unwrap();
    assert_eq!(ecm.num_steps(), 2);
}

#[test]
fn ambiguous_shapes_need_a_layout() {
    let square = "0 0 0 0\n0 0 0 0\n0.1 0.1 0.1 0.1\n0 0 0 0\n";
    let e = parse_matrix(square, "s.txt", ArmKind::Ecm, None).unwrap_err();
    assert!(matches!(e, KinematicsError::Layout { .. }));
    assert!(
        e.to_string().contains("4×4 matrix is ambiguous") && e.to_string().contains("--layout"),
        "{e}"
    );
    let t = parse_matrix(square, "s.txt", ArmKind::Ecm, Some(Layout::JointsByRows)).unwrap();
    assert_eq!(t.step(0).unwrap(), &[0.0, 0.0, 0.1, 0.0]);
    let t = parse_matrix(square, "s.txt", ArmKind::Ecm, Some(Layout::JointsByColumns)).unwrap();
    assert_eq!(t.step(2).unwrap(), &[0.1, 0.1, 0.1, 0.1]);
    // 6×7 for a PSM: 6 joints × 7 steps, or 6 steps × 7 values.
    let six_by_seven = "0 0 0 0 0 0 0\n".repeat(6);
    let e = parse_matrix(&six_by_seven, "p.txt", ArmKind::Psm, None).unwrap_err();
    assert!(e.to_string().contains("6×7 matrix is ambiguous"), "{e}");
    let e = parse_matrix(
        "0 0 0\n0 0 0\n",
        "p.txt",
        ArmKind::Psm,
        Some(Layout::JointsByRows),
    )
    .unwrap_err();
    assert!(e.to_string().contains("does not fit layout"), "{e}");
}

#[test]
fn bad_inputs_name_file_line_and_column() {
    let cases: &[(&str, &str)] = &[
        ("", "b.txt: no values; expected a 7×N matrix"),
        ("# only a comment\n\n", "b.txt: no values"),
        (
            "0 0\n0 0 0\n",
            "b.txt:2: ragged matrix: this row has 3 values but the first row (line 1) has 2",
        ),
        ("0 0\n0 abc\n", "b.txt:2:2: \"abc\" is not a number"),
        ("0,,0\n", "b.txt:1:2: empty value between commas"),
        ("0 0 0\n0 0 0\n0 0 0\n", "b.txt: a 3×3 matrix has neither"),
    ];
    for (text, expected) in cases {
        let e = parse_matrix(text, "b.txt", ArmKind::Psm, None)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(expected),
            "{text:?}: got {e:?}, expected {expected:?}"
        );
    }
}

#[test]
fn non_finite_and_out_of_limit_values_are_located() {
    let psm = Psm::large_needle_driver();
    let text = "0 0\n0 0\n0.1 NaN\n0 0\n0 0\n0 0\n";
    let t = parse_matrix(text, "n.txt", ArmKind::Psm, None).unwrap();
    let e = t.check_psm(&psm, false).unwrap_err().to_string();
    assert_eq!(
        e,
        "n.txt:3:2: joint 3 (outer_insertion) is NaN, expected a finite number"
    );
    let text = "0 0\n0 0\n0.1 0.1\n0 0\n0 0\n0 inf\n";
    let e = parse_matrix(text, "n.txt", ArmKind::Psm, None)
        .unwrap()
        .check_psm(&psm, true)
        .unwrap_err();
    assert!(
        e.to_string()
            .starts_with("n.txt:6:2: joint 6 (outer_wrist_yaw) is inf"),
        "{e}"
    );
    let text = "0 0\n0 0\n0.1 0.3\n0 0\n0 0\n0 0\n";
    let t = parse_matrix(text, "n.txt", ArmKind::Psm, None).unwrap();
    let e = t.check_psm(&psm, false).unwrap_err().to_string();
    assert!(
        e.starts_with("n.txt:3:2: joint 3 (outer_insertion) = 0.3 m is outside its limits"),
        "{e}"
    );
    assert!(t.check_psm(&psm, true).is_ok());
}
