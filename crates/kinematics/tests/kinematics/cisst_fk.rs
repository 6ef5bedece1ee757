//! cisst-exact chains: alpha snapped as cisst's `robModifiedDH::ReadParameters` does, offsets literal, against the
//! numpy reproduction of cisst's arithmetic (`tests/fixtures/cisst_fk/make_fixture.py` → `cisst_fk.json`).

// The dVRK's files write 1.5708 for π/2: the tests compare against that literal.
#![allow(clippy::approx_constant)]

use std::f64::consts::FRAC_PI_2;

use kinseg_kinematics::dvrk_json::{cisst_alpha_rad, ecm_from_dvrk_json};
use kinseg_kinematics::{ecm, DhLink, Psm, Scope, SerialChain};

use crate::common::{fixture, matrix4, max_diff, vec_f64};

fn reference() -> serde_json::Value {
    let text = std::fs::read_to_string(fixture("cisst_fk/cisst_fk.json")).expect("fixture");
    serde_json::from_str(&text).expect("json")
}

fn dvrk_psm() -> Psm {
    Psm::from_dvrk_files(
        &fixture("dvrk/2.4.0/share/kinematic/PSM.json"),
        Some(&fixture(
            "dvrk/2.4.0/share/tool/LARGE_NEEDLE_DRIVER_400006.json",
        )),
    )
    .unwrap()
}

#[test]
fn alpha_is_snapped_only_for_the_exact_literal() {
    assert_eq!(cisst_alpha_rad(1.5708), FRAC_PI_2);
    assert_eq!(cisst_alpha_rad(-1.5708), -FRAC_PI_2);
    assert_eq!(cisst_alpha_rad(1.57080001), 1.57080001);
    assert_eq!(cisst_alpha_rad(1.5707963), 1.5707963);
    assert_eq!(cisst_alpha_rad(0.0), 0.0);
    let psm = Psm::large_needle_driver();
    let alphas: Vec<f64> = psm.chain.links().iter().map(|l| l.alpha_rad).collect();
    assert_eq!(
        alphas,
        [FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, 0.0, -FRAC_PI_2, -FRAC_PI_2]
    );
    // Offsets stay as the files write them.
    let offsets: Vec<f64> = psm.chain.links().iter().map(|l| l.offset).collect();
    assert_eq!(offsets, [1.5708, -1.5708, -0.4318, 0.0, -1.5708, -1.5708]);
}

#[test]
fn presets_and_the_dvrk_files_are_bit_identical() {
    let reference = reference();
    let (file, preset) = (dvrk_psm(), Psm::large_needle_driver());
    for case in reference["psm"].as_array().unwrap() {
        let q = vec_f64(&case["q"]);
        let a = file.chain.forward_matrix(&q).unwrap();
        let b = preset.chain.forward_matrix(&q).unwrap();
        let bits = |m: &nalgebra::Matrix4<f64>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b), "q = {q:?}");
    }
    let file = ecm_from_dvrk_json(
        &fixture("dvrk/2.4.0/share/kinematic/ECM.json"),
        Scope::Straight,
    )
    .unwrap();
    assert_eq!(file, ecm(Scope::Straight));
}

#[test]
fn fk_matches_the_numpy_reproduction_of_cisst() {
    let reference = reference();
    let psm = Psm::large_needle_driver();
    for case in reference["psm"].as_array().unwrap() {
        let q = vec_f64(&case["q"]);
        let d = max_diff(&psm.tip(&q).unwrap(), &matrix4(&case["tip"]));
        assert!(d <= 1e-12, "q = {q:?}: {d:e}");
    }
    let cam = ecm(Scope::Straight);
    for case in reference["ecm_straight"].as_array().unwrap() {
        let q = vec_f64(&case["q"]);
        let d = max_diff(&cam.forward(&q).unwrap(), &matrix4(&case["tip"]));
        assert!(d <= 1e-12, "q = {q:?}: {d:e}");
    }
}

/// The tip distance between the snapped chain and one with alpha kept literal, over numpy's grid (7 values per
/// joint, evenly spaced over the limits), equals numpy's measurement — the number the presets' docs state.
#[test]
fn literal_alpha_moves_the_tip_by_the_measured_amount() {
    let measured = reference()["measured"]["alpha_literal_vs_cisst_m"]
        .as_f64()
        .unwrap();
    let snapped = Psm::large_needle_driver().chain;
    let literal_links: Vec<DhLink> = snapped
        .links()
        .iter()
        .map(|l| {
            let alpha = if l.alpha_rad == FRAC_PI_2 {
                1.5708
            } else if l.alpha_rad == -FRAC_PI_2 {
                -1.5708
            } else {
                l.alpha_rad
            };
            DhLink::new(alpha, l.a_m, l.theta_rad, l.d_m, l.offset, l.joint.clone())
        })
        .collect();
    let literal = SerialChain::new("PSM", literal_links, snapped.tool_tip_offset());
    let grids: Vec<Vec<f64>> = snapped
        .joints()
        .map(|j| {
            (0..7)
                .map(|k| j.lower + (j.upper - j.lower) * k as f64 / 6.0)
                .collect()
        })
        .collect();
    let mut worst: f64 = 0.0;
    let mut q = [0.0; 6];
    for index in 0..7usize.pow(6) {
        let mut rest = index;
        for (j, grid) in grids.iter().enumerate().rev() {
            q[j] = grid[rest % 7];
            rest /= 7;
        }
        let a = snapped.forward(&q).unwrap().translation.vector;
        let b = literal.forward(&q).unwrap().translation.vector;
        worst = worst.max((a - b).norm());
    }
    assert!(
        (worst - measured).abs() < 1e-12,
        "{worst:e} vs numpy {measured:e}"
    );
    // The presets' module docs state 2.27 µm.
    assert!((worst - 2.27e-6).abs() < 0.005e-6, "{worst:e}");
}
