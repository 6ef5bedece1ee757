//! Shared helpers of the kinematics tests.

use std::path::PathBuf;

use nalgebra::{Isometry3, Matrix4};

pub fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(rel)
}

pub fn matrix4(rows: &serde_json::Value) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| rows[i][j].as_f64().expect("fixture number"))
}

pub fn vec_f64(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Largest absolute difference between a pose and a homogeneous matrix.
pub fn max_diff(pose: &Isometry3<f64>, m: &Matrix4<f64>) -> f64 {
    (pose.to_homogeneous() - m).abs().max()
}

pub fn assert_pose(pose: &Isometry3<f64>, p: [f64; 3], r_rows: Option<[[f64; 3]; 3]>, tol: f64) {
    let t = pose.translation.vector;
    for k in 0..3 {
        assert!(
            (t[k] - p[k]).abs() < tol,
            "position {t:?} vs expected {p:?}"
        );
    }
    if let Some(r) = r_rows {
        let m = pose.rotation.to_rotation_matrix();
        for i in 0..3 {
            for j in 0..3 {
                assert!(
                    (m[(i, j)] - r[i][j]).abs() < tol,
                    "rotation {m} vs expected {r:?}"
                );
            }
        }
    }
}
