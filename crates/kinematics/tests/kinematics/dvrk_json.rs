//! Loading the dVRK's own JSON kinematics files (comments included).

use kinseg_kinematics::dvrk_json::{ecm_from_dvrk_json, parse_dvrk_json, strip_json_comments};
use kinseg_kinematics::{ecm, Psm, Scope};

use crate::common::fixture;

#[test]
fn comment_stripping_keeps_strings_and_positions() {
    let text = "{ // c1\n \"a\": \"x // y /* z */\", /* block\n more */ \"b\": 1 }";
    let clean = strip_json_comments(text);
    assert_eq!(clean.len(), text.len());
    assert_eq!(clean.lines().count(), text.lines().count());
    let v: serde_json::Value = serde_json::from_str(&clean).unwrap();
    assert_eq!(v["a"], "x // y /* z */");
    assert_eq!(v["b"], 1);
}

#[test]
fn dvrk_files_reproduce_the_built_in_needle_driver() {
    let loaded = Psm::from_dvrk_json(
        &fixture("dvrk_json/psm.json"),
        &fixture("dvrk_json/LARGE_NEEDLE_DRIVER_400006.json"),
    )
    .unwrap();
    let built_in = Psm::large_needle_driver();
    assert_eq!(loaded.chain.links(), built_in.chain.links());
    assert_eq!(loaded.jaw, built_in.jaw);
    let q = [0.3, -0.2, 0.15, 0.5, -0.4, 0.6];
    let diff =
        loaded.tip(&q).unwrap().to_homogeneous() - built_in.tip(&q).unwrap().to_homogeneous();
    assert!(diff.abs().max() < 1e-12);
    let chain = ecm_from_dvrk_json(&fixture("dvrk_json/ecm.json"), Scope::Up).unwrap();
    assert_eq!(chain, ecm(Scope::Up));
}

#[test]
fn swapping_the_instrument_changes_the_wrist() {
    let long = Psm::from_dvrk_json(
        &fixture("dvrk_json/psm.json"),
        &fixture("dvrk_json/LONG_WRIST_TOOL.json"),
    )
    .unwrap();
    let lnd = Psm::large_needle_driver();
    let q = [0.0, 0.0, 0.1, 0.0, 0.0, 0.0];
    // At q = 0 the wrist link's length A lies along the shaft: 0.0150 − 0.0091 further out along −z.
    let dz = long.tip(&q).unwrap().translation.z - lnd.tip(&q).unwrap().translation.z;
    assert!(
        (dz - -(0.0150 - 0.0091)).abs() < 1e-6 || (dz - (0.0150 - 0.0091)).abs() < 1e-6,
        "dz = {dz}"
    );
    assert!((dz.abs() - 0.0059).abs() < 1e-6);
}

#[test]
fn malformed_files_name_the_problem() {
    let e = parse_dvrk_json(
        "{ \"DH\": { \"joints\": [ {\"name\": \"x\" } ] } }",
        "t.json",
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .starts_with("t.json: DH joint 1 (x): \"type\""),
        "{e}"
    );
    let e = parse_dvrk_json("{\n  \"DH\": {,\n}", "t.json").unwrap_err();
    assert!(e.to_string().starts_with("t.json:2:"), "{e}");
    let e = parse_dvrk_json("{}", "t.json").unwrap_err();
    assert!(e.to_string().contains("missing \"DH\""), "{e}");
    let e = parse_dvrk_json(
        "{\"DH\": {\"convention\": \"standard\", \"joints\": []}}",
        "t.json",
    )
    .unwrap_err();
    assert!(e.to_string().contains("expected \"modified\""), "{e}");
    let text = r#"{"DH": {"joints": [{"name": "j", "alpha": 0, "A": 0, "theta": 0, "D": 0, "type": "revolute",
        "offset": 0, "qmin": 0, "qmax": "big"}]}}"#;
    let e = parse_dvrk_json(text, "t.json").unwrap_err();
    assert!(
        e.to_string()
            .contains("\"qmax\" is \"big\", expected a number"),
        "{e}"
    );
    let text = r#"{"DH": {"joints": []}, "tooltip-offset": [[1,0,0,0],[0,1,0,0],[0,0,1,0]]}"#;
    let e = parse_dvrk_json(text, "t.json").unwrap_err();
    assert!(e.to_string().contains("4×4"), "{e}");
    let text =
        r#"{"DH": {"joints": []}, "tooltip-offset": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}"#;
    let e = parse_dvrk_json(text, "t.json").unwrap_err();
    assert!(e.to_string().contains("not a rotation matrix"), "{e}");
    // A tool file without a tooltip offset cannot be a PSM instrument.
    let e = Psm::from_dvrk_json(
        &fixture("dvrk_json/psm.json"),
        &fixture("dvrk_json/psm.json"),
    )
    .unwrap_err();
    assert!(e.to_string().contains("missing \"tooltip-offset\""), "{e}");
    let e = Psm::from_dvrk_json(
        &fixture("dvrk_json/nope.json"),
        &fixture("dvrk_json/psm.json"),
    )
    .unwrap_err();
    assert!(e.to_string().contains("nope.json: cannot read"), "{e}");
}
