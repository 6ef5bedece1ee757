//! Headerless numeric `.csv` / `.tsv` files (numpy.savetxt, MATLAB csvwrite) read as matrices through
//! `read_trajectory`; a CSV export with a header still goes to the CSV reader.

use kinseg_kinematics::readers::csv::read_csv;
use kinseg_kinematics::readers::matrix::{is_headerless_matrix, Layout};
use kinseg_kinematics::readers::read_trajectory;
use kinseg_kinematics::{ArmKind, JointTrajectory, KinematicsError};

use crate::common::fixture;

fn expected(name: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(fixture("csv_matrix/expected.json")).expect("fixture");
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    v[name]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            r.as_array()
                .expect("row")
                .iter()
                .map(|x| f64::from_bits(x.as_u64().expect("bit pattern")))
                .collect()
        })
        .collect()
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

/// The trajectory's steps, bit patterns, against numpy's rows (time steps by rows) or their transpose.
fn assert_bit_exact(t: &JointTrajectory, rows: &[Vec<f64>], joints_by_rows: bool) {
    let steps: Vec<Vec<f64>> = if joints_by_rows {
        (0..rows[0].len())
            .map(|s| rows.iter().map(|r| r[s]).collect())
            .collect()
    } else {
        rows.to_vec()
    };
    assert_eq!(t.num_steps(), steps.len());
    for (s, step) in steps.iter().enumerate() {
        assert_eq!(bits(t.step(s).unwrap()), bits(step), "step {s}");
    }
}

#[test]
fn numpy_savetxt_with_each_delimiter_reads_back_bit_exact() {
    let path = fixture("csv_matrix/psm_comma.csv");
    let t = read_trajectory(&path, ArmKind::Psm, None).unwrap();
    assert_eq!(t.num_joints(), 7);
    assert_bit_exact(&t, &expected("psm_comma.csv"), false);

    let path = fixture("csv_matrix/psm_semicolon.csv");
    let t = read_trajectory(&path, ArmKind::Psm, None).unwrap();
    assert_bit_exact(&t, &expected("psm_semicolon.csv"), true);

    let path = fixture("csv_matrix/ecm_tab.tsv");
    let t = read_trajectory(&path, ArmKind::Ecm, None).unwrap();
    assert_eq!(t.num_joints(), 4);
    assert_bit_exact(&t, &expected("ecm_tab.tsv"), false);

    // 7×7 with spaces: ambiguous, as for the text matrices; --layout resolves it.
    let path = fixture("csv_matrix/psm_space.csv");
    let e = read_trajectory(&path, ArmKind::Psm, None).unwrap_err();
    assert!(matches!(e, KinematicsError::Layout { .. }), "{e}");
    let t = read_trajectory(&path, ArmKind::Psm, Some(Layout::JointsByColumns)).unwrap();
    assert_bit_exact(&t, &expected("psm_space.csv"), false);
    let t = read_trajectory(&path, ArmKind::Psm, Some(Layout::JointsByRows)).unwrap();
    assert_bit_exact(&t, &expected("psm_space.csv"), true);
}

#[test]
fn matlab_csvwrite_short_numbers() {
    // Hand-written in csvwrite's style: the values are the file's decimal literals.
    let t = read_trajectory(
        &fixture("csv_matrix/matlab_csvwrite.csv"),
        ArmKind::Psm,
        None,
    )
    .unwrap();
    assert_eq!(t.num_steps(), 3);
    assert_eq!(t.step(0).unwrap(), &[0.3, -0.2, 0.15, 0.5, -0.4, 0.6, 0.1]);
    assert_eq!(
        t.step(1).unwrap(),
        &[0.31, -0.19, 0.1502, 0.4999, -0.41, 0.6, 0.2]
    );
    assert_eq!(
        t.step(2).unwrap(),
        &[1e-05, 0.0, 0.12, -1.5, 1.2, -0.75, 0.0]
    );
    assert_eq!(
        t.location(2, 0),
        format!(
            "{}:3:1",
            fixture("csv_matrix/matlab_csvwrite.csv").display()
        )
    );
}

#[test]
fn a_bad_value_names_file_line_column_and_value() {
    let path = fixture("csv_matrix/bad_value.csv");
    let e = read_trajectory(&path, ArmKind::Psm, None)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!("{}:2:5: \"abc\" is not a number", path.display())
    );
}

#[test]
fn a_header_row_still_means_a_csv_export() {
    let path = fixture("csv/psm1_measured_js.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(!is_headerless_matrix(&text));
    let via_dispatch = read_trajectory(&path, ArmKind::Psm, None).unwrap();
    let direct = read_csv(&path, ArmKind::Psm).unwrap();
    assert_eq!(bits(via_dispatch.positions()), bits(direct.positions()));
    assert_eq!(via_dispatch.time_s, direct.time_s);
    assert!(via_dispatch.time_s.is_some());
    // Detection: numbers only (any delimiter) → matrix; a name anywhere in the first value line → header.
    assert!(is_headerless_matrix("# comment\n\n1;2;3\n"));
    assert!(is_headerless_matrix("\u{feff}1.5e-3\t-2\t3\n"));
    assert!(!is_headerless_matrix("time,1,2\n0,1,2\n"));
    assert!(!is_headerless_matrix("%time,field.position0\n1,2\n"));
    assert!(!is_headerless_matrix(""));
    // A decimal comma under a semicolon delimiter is not a number.
    assert!(!is_headerless_matrix("1,5;2,5\n"));
}
