//! The dVRK's own kinematics files of every release family (`tests/fixtures/dvrk/<tag>/share/…`, copied unchanged
//! from sawIntuitiveResearchKit 1.5.0, 2.0.0, 2.3.1 and 2.4.0) against the built-in presets and the files' own
//! literal numbers.

// The dVRK's files write 1.5708 for π/2: the tests compare against that literal.
#![allow(clippy::approx_constant)]

use std::path::PathBuf;

use kinseg_kinematics::dvrk_json::{
    dvrk_file_kind, ecm_from_dvrk_json, parse_dvrk_json, read_arm_config, read_dvrk_json,
    DvrkFileKind,
};
use kinseg_kinematics::presets::lnd_tool_tip_offset;
use kinseg_kinematics::{ecm, Joint, JointKind, Psm, Scope, SerialChain};

use crate::common::fixture;

fn share(release: &str, rel: &str) -> PathBuf {
    fixture(&format!("dvrk/{release}/share/{rel}"))
}

const QS: [[f64; 6]; 4] = [
    [0.0; 6],
    [0.0, 0.0, 0.12, 0.0, 0.0, 0.0],
    [0.3, -0.2, 0.15, 0.5, -0.4, 0.6],
    [-1.2, 0.8, 0.21, -3.9, 1.3, -1.1],
];

/// The DH numbers (alpha, A, theta, D, offset) of every link, bit patterns, and the tip offset.
fn dh_numbers(chain: &SerialChain) -> Vec<[u64; 5]> {
    chain
        .links()
        .iter()
        .map(|l| {
            [
                l.alpha_rad.to_bits(),
                l.a_m.to_bits(),
                l.theta_rad.to_bits(),
                l.d_m.to_bits(),
                l.offset.to_bits(),
            ]
        })
        .collect()
}

fn limits(chain: &SerialChain) -> Vec<(f64, f64)> {
    chain.joints().map(|j| (j.lower, j.upper)).collect()
}

/// Same DH numbers and tip offset as the preset, so the same FK bit for bit.
fn assert_same_fk_as_preset(psm: &Psm) {
    let preset = Psm::large_needle_driver();
    assert_eq!(dh_numbers(&psm.chain), dh_numbers(&preset.chain));
    assert_eq!(psm.chain.tool_tip_offset(), preset.chain.tool_tip_offset());
    for q in &QS {
        assert_eq!(
            psm.tip(q).unwrap().to_homogeneous(),
            preset.tip(q).unwrap().to_homogeneous(),
            "q = {q:?}"
        );
    }
}

fn assert_limits(chain: &SerialChain, expected: &[(f64, f64)]) {
    let got = limits(chain);
    assert_eq!(got.len(), expected.len());
    for (i, (g, e)) in got.iter().zip(expected).enumerate() {
        assert!(
            (g.0 - e.0).abs() < 1e-15 && (g.1 - e.1).abs() < 1e-15,
            "joint {}: {g:?} vs {e:?}",
            i + 1
        );
    }
}

fn jaw(lower: f64, upper: f64) -> Joint {
    Joint {
        name: "jaw".into(),
        kind: JointKind::Revolute,
        lower,
        upper,
    }
}

#[test]
fn release_2_4_0_psm_tool_and_ecm() {
    let arm = share("2.4.0", "kinematic/PSM.json");
    let tool = share("2.4.0", "tool/LARGE_NEEDLE_DRIVER_400006.json");
    assert_eq!(dvrk_file_kind(&arm).unwrap(), DvrkFileKind::Arm2x);
    assert_eq!(dvrk_file_kind(&tool).unwrap(), DvrkFileKind::Tool24);
    let psm = Psm::from_dvrk_files(&arm, Some(&tool)).unwrap();
    assert_same_fk_as_preset(&psm);
    // PSM.json and the tool file: qmin/qmax as written.
    assert_eq!(
        limits(&psm.chain),
        limits(&Psm::large_needle_driver().chain)
    );
    assert_eq!(psm.jaw, jaw(-0.698132, 1.39626));
    let names: Vec<_> = psm.chain.joints().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "yaw",
            "pitch",
            "insertion",
            "roll",
            "wrist_pitch",
            "wrist_yaw"
        ]
    );
    // The ECM: same numbers and names as the preset.
    let chain = ecm_from_dvrk_json(&share("2.4.0", "kinematic/ECM.json"), Scope::Down).unwrap();
    assert_eq!(chain, ecm(Scope::Down));
}

#[test]
fn release_2_4_0_arm_configurations_are_followed() {
    let config = share(
        "2.4.0",
        "arm/PSM_KIN_SIMULATED_LARGE_NEEDLE_DRIVER_400006.json",
    );
    assert_eq!(dvrk_file_kind(&config).unwrap(), DvrkFileKind::ArmConfig2x);
    let resolved = read_arm_config(&config).unwrap();
    assert_eq!(resolved.kinematic, share("2.4.0", "kinematic/PSM.json"));
    assert_eq!(
        resolved.tool,
        Some(share("2.4.0", "tool/LARGE_NEEDLE_DRIVER_400006.json"))
    );
    let psm = Psm::from_dvrk_files(&config, None).unwrap();
    assert_same_fk_as_preset(&psm);
    // MANUAL tool detection names no tool: the tool file must be passed.
    let manual = share("2.4.0", "arm/PSM_KIN_SIMULATED_MANUAL.json");
    let e = Psm::from_dvrk_files(&manual, None).unwrap_err().to_string();
    assert!(
        e.contains("PSM.json") && e.contains("pass the instrument's tool file"),
        "{e}"
    );
    let tool = share("2.4.0", "tool/LARGE_NEEDLE_DRIVER_400006.json");
    assert_same_fk_as_preset(&Psm::from_dvrk_files(&manual, Some(&tool)).unwrap());
    let chain = ecm_from_dvrk_json(
        &share("2.4.0", "arm/ECM_KIN_SIMULATED_STRAIGHT.json"),
        Scope::Straight,
    )
    .unwrap();
    assert_eq!(chain, ecm(Scope::Straight));
}

#[test]
fn release_2_4_0_si_arms_differ_where_their_files_do() {
    let tool = share("2.4.0", "tool/LARGE_NEEDLE_DRIVER_400006.json");
    let si = Psm::from_dvrk_files(&share("2.4.0", "kinematic/PSM_Si.json"), Some(&tool)).unwrap();
    // PSM_Si.json: yaw ±2.964, pitch −1.265 … 1.301, insertion 0 … 0.29, insertion offset −0.4826.
    assert_limits(
        &si.chain,
        &[
            (-2.964, 2.964),
            (-1.265, 1.301),
            (0.0, 0.29),
            (-4.53786, 4.53786),
            (-1.39626, 1.39626),
            (-1.39626, 1.39626),
        ],
    );
    assert_eq!(si.chain.links()[2].offset, -0.4826);
    // At q = 0 every link axis is along the shaft: the tip sits at −(offset + D_roll + A_wrist_yaw) on z, so the
    // Si insertion offset (−0.4826 instead of −0.4318) moves it by 0.0508 m: z = 0.4826 − 0.4162 − 0.0091.
    let z = si.tip(&[0.0; 6]).unwrap().translation.z;
    assert!((z - (0.4826 - 0.4162 - 0.0091)).abs() < 1e-9, "z = {z}");
    let chain =
        ecm_from_dvrk_json(&share("2.4.0", "kinematic/ECM_Si.json"), Scope::Straight).unwrap();
    assert_limits(
        &chain,
        &[
            (-2.964, 2.964),
            (-1.10, 1.04),
            (0.001, 0.259),
            (-1.54, 1.54),
        ],
    );
    assert_eq!(dh_numbers(&chain), dh_numbers(&ecm(Scope::Straight)));
    // The "physical" Si model (joint 2 is the passive "intermediate yaw") is refused with its reason.
    let e = Psm::from_dvrk_files(
        &share("2.4.0", "kinematic/PSM_Si_physical.json"),
        Some(&tool),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("PSM_Si_physical.json: DH joint 2") && e.contains("passive joint"),
        "{e}"
    );
}

#[test]
fn release_2_3_1_psm_tool_and_ecm() {
    let tool = share("2.3.1", "tool/LARGE_NEEDLE_DRIVER_400006.json");
    assert_eq!(dvrk_file_kind(&tool).unwrap(), DvrkFileKind::Tool2x);
    let psm = Psm::from_dvrk_files(&share("2.3.1", "kinematic/psm.json"), Some(&tool)).unwrap();
    assert_same_fk_as_preset(&psm);
    assert_eq!(
        limits(&psm.chain),
        limits(&Psm::large_needle_driver().chain)
    );
    assert_eq!(psm.jaw, jaw(-0.698132, 1.39626));
    let chain = ecm_from_dvrk_json(&share("2.3.1", "kinematic/ecm.json"), Scope::Up).unwrap();
    assert_eq!(chain, ecm(Scope::Up));
    let si = ecm_from_dvrk_json(&share("2.3.1", "kinematic/ecm-si.json"), Scope::Up).unwrap();
    assert_limits(
        &si,
        &[
            (-2.964, 2.964),
            (-1.10, 1.04),
            (0.001, 0.259),
            (-1.54, 1.54),
        ],
    );
}

#[test]
fn release_2_3_1_physical_si_model_is_refused() {
    // psm-si-physical.json marks its parallelogram joints "mode": "virtual" (joint 2, "intermediate yaw").
    let e = read_dvrk_json(&share("2.3.1", "kinematic/psm-si-physical.json"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("psm-si-physical.json: DH joint 2") && e.contains("virtual"),
        "{e}"
    );
}

#[test]
fn release_2_3_1_si_tool_on_the_si_arm() {
    let si_tool = share("2.3.1", "tool/LARGE_NEEDLE_DRIVER_420006.json");
    let psm =
        Psm::from_dvrk_files(&share("2.3.1", "kinematic/psm-si.json"), Some(&si_tool)).unwrap();
    // LARGE_NEEDLE_DRIVER_420006.json: roll D = 0.4670 (longer shaft), jaw −0.349066 … 1.39626.
    assert_eq!(psm.chain.links()[3].d_m, 0.4670);
    assert_eq!(psm.jaw, jaw(-0.349066, 1.39626));
    // The Si shaft is 0.4670 − 0.4162 = 0.0508 m longer and the Si insertion offset 0.0508 m shorter
    // (−0.4826 vs −0.4318), both along the same axis (alpha = 0 between them): the tip is the Classic one.
    let preset = Psm::large_needle_driver();
    for q in &QS {
        let d = psm.tip(q).unwrap().to_homogeneous() - preset.tip(q).unwrap().to_homogeneous();
        assert!(d.abs().max() < 1e-12, "q = {q:?}: {d}");
    }
    // The arm configuration names "LARGE_NEEDLE_DRIVER:420006[1]": the same files.
    let config = share(
        "2.3.1",
        "arm/PSM_Si_KIN_SIMULATED_LARGE_NEEDLE_DRIVER_420006.json",
    );
    assert_eq!(
        read_arm_config(&config).unwrap().tool,
        Some(si_tool.clone())
    );
    assert_eq!(Psm::from_dvrk_files(&config, None).unwrap(), psm);
}

#[test]
fn release_2_0_0_psm_tool_and_ecm() {
    let tool = share("2.0.0", "tool/LARGE_NEEDLE_DRIVER_400006.json");
    assert_eq!(dvrk_file_kind(&tool).unwrap(), DvrkFileKind::Tool2x);
    let psm = Psm::from_dvrk_files(&share("2.0.0", "kinematic/psm.json"), Some(&tool)).unwrap();
    assert_same_fk_as_preset(&psm);
    // 2.0.0's psm.json: yaw ±4.71239 (±270°), the preset's (2.4.0) ±1.588; names outer_*.
    assert_limits(
        &psm.chain,
        &[
            (-4.71239, 4.71239),
            (-0.925025, 0.925025),
            (0.0, 0.24),
            (-4.53786, 4.53786),
            (-1.39626, 1.39626),
            (-1.39626, 1.39626),
        ],
    );
    assert_eq!(psm.chain.links()[0].joint.name, "outer_yaw");
    assert_eq!(psm.jaw, jaw(-0.698132, 1.39626));
    // The 2.0.0 arm configuration's tool is "LARGE_NEEDLE_DRIVER_400006".
    let config = share(
        "2.0.0",
        "arm/PSM_KIN_SIMULATED_LARGE_NEEDLE_DRIVER_400006.json",
    );
    assert_eq!(Psm::from_dvrk_files(&config, None).unwrap(), psm);
    // 2.0.0's ecm.json: no names (the preset's are used), pitch −0.7853 … 1.1344, insertion 0 … 0.235,
    // roll ±1.5708.
    let chain = ecm_from_dvrk_json(&share("2.0.0", "kinematic/ecm.json"), Scope::Straight).unwrap();
    assert_limits(
        &chain,
        &[
            (-1.5708, 1.5708),
            (-0.7853, 1.1344),
            (0.0, 0.235),
            (-1.5708, 1.5708),
        ],
    );
    let names: Vec<_> = chain.joints().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["yaw", "pitch", "insertion", "roll"]);
    let preset = ecm(Scope::Straight);
    assert_eq!(dh_numbers(&chain), dh_numbers(&preset));
    let q = [0.2, -0.3, 0.12, 0.4];
    assert_eq!(chain.forward(&q).unwrap(), preset.forward(&q).unwrap());
}

#[test]
fn release_1_5_0_combined_file_alone() {
    let file = share("1.5.0", "psm-large-needle-driver.json");
    assert_eq!(dvrk_file_kind(&file).unwrap(), DvrkFileKind::Combined1x);
    let psm = Psm::from_dvrk_files(&file, None).unwrap();
    assert_same_fk_as_preset(&psm);
    // tool-joint-limit, degrees and millimetres: [−91, −53, 0, −260, −80, −80, −20] … [91, 53, 240, 260, 80, 80, 80]
    // (radians by hand: 91° = 1.5882496193148399, 53° = 0.9250245035569946, 260° = 4.537856055185257,
    // 80° = 1.3962634015954636, 20° = 0.3490658503988659).
    assert_limits(
        &psm.chain,
        &[
            (-1.5882496193148399, 1.5882496193148399),
            (-0.9250245035569946, 0.9250245035569946),
            (0.0, 0.240),
            (-4.537856055185257, 4.537856055185257),
            (-1.3962634015954636, 1.3962634015954636),
            (-1.3962634015954636, 1.3962634015954636),
        ],
    );
    assert!((psm.jaw.lower - -0.3490658503988659).abs() < 1e-15);
    assert!((psm.jaw.upper - 1.3962634015954636).abs() < 1e-15);
    // Links have no names in 1.x: the preset's.
    assert_eq!(psm.chain.links()[5].joint.name, "outer_wrist_yaw");
    // A tool file on top of a combined file is a mistake.
    let tool = share("2.4.0", "tool/LARGE_NEEDLE_DRIVER_400006.json");
    let e = Psm::from_dvrk_files(&file, Some(&tool))
        .unwrap_err()
        .to_string();
    assert!(e.contains("pass it alone"), "{e}");
    // ecm-straight.json: no limits at all (the preset's are used); its DH numbers are the preset's.
    let chain = ecm_from_dvrk_json(&share("1.5.0", "ecm-straight.json"), Scope::Straight).unwrap();
    assert_eq!(chain, ecm(Scope::Straight));
    let raw = read_dvrk_json(&share("1.5.0", "ecm-straight.json")).unwrap();
    assert!(!raw.limits_in_file);
    assert_eq!(raw.kind, DvrkFileKind::Combined1x);
}

#[test]
fn both_spellings_of_the_tip_offset() {
    let new = read_dvrk_json(&share("2.4.0", "tool/LARGE_NEEDLE_DRIVER_400006.json")).unwrap();
    let old = read_dvrk_json(&share("2.3.1", "tool/LARGE_NEEDLE_DRIVER_400006.json")).unwrap();
    let one_x = read_dvrk_json(&share("1.5.0", "psm-large-needle-driver.json")).unwrap();
    // All three write [[0,−1,0,0],[0,0,1,0],[−1,0,0,0],[0,0,0,1]] (SPEC §2).
    for file in [&new, &old, &one_x] {
        assert_eq!(file.tool_tip_offset, Some(lnd_tool_tip_offset()));
    }
    assert_eq!(new.kind, DvrkFileKind::Tool24);
    assert_eq!(old.kind, DvrkFileKind::Tool2x);
    let both = r#"{"DH": {"convention": "modified", "joints": []},
        "tooltip_offset": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]],
        "tooltip-offset": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}"#;
    let e = parse_dvrk_json(both, "t.json").unwrap_err().to_string();
    assert!(e.starts_with("t.json: both"), "{e}");
}

#[test]
fn a_2x_arm_file_without_its_tool_file_says_so() {
    let arm = share("2.4.0", "kinematic/PSM.json");
    let e = Psm::from_dvrk_files(&arm, None).unwrap_err().to_string();
    assert!(
        e.contains("PSM.json")
            && e.contains("dVRK 2.x arm kinematics file")
            && e.contains("--dvrk-tool"),
        "{e}"
    );
    // A tool file where the arm file belongs.
    let tool = share("2.4.0", "tool/LARGE_NEEDLE_DRIVER_400006.json");
    let e = Psm::from_dvrk_files(&tool, None).unwrap_err().to_string();
    assert!(e.contains("2.4+ tool file"), "{e}");
    // A 1.x file whose tool-joint-limit lists do not fit its links.
    let text = r#"{"DH": {"links": [{"convention": "modified", "alpha": 0, "A": 0, "theta": 0, "D": 0,
        "type": "revolute", "offset": 0}]}, "tool-joint-limit": {"lower": [1, 2, 3], "upper": [4, 5, 6]}}"#;
    let e = parse_dvrk_json(text, "old.json").unwrap_err().to_string();
    assert!(
        e.starts_with("old.json: \"tool-joint-limit\": \"lower\" has 3 values"),
        "{e}"
    );
}
