//! PSM bases from the files dVRK users already have: the console (or system) configuration, the fixed set-up
//! joint file and the output of the dVRK's hand-eye tool.
//!
//! # Formats (confirmed from the dVRK's own sources)
//! All are JSON, with `//` and `/* */` comments allowed (as the dVRK reads them); every 4×4 `transform` /
//! `measured_cp` is **row-major, in metres** (dVRK 2.x, SI units: the schema's own example translations are
//! 0.18 m, 0.40 m). dVRK 1.x wrote some offsets in millimetres: a translation longer than
//! [`MAX_TRANSLATION_M`] is refused as "looks like millimetres" rather than scaled.
//!
//! 1. **Console / system configuration** (`sawIntuitiveResearchKit/share/schemas/dvrk-console.schema.json`
//!    and `dvrk-system-arm.schema.json`): `"arms": [{"name": "PSM1", "type": "PSM", …, "base_frame":
//!    {"reference_frame": "ECM", "transform": [[…4×4…]]}}]`. dVRK 2.4 spells the keys `base_frame` /
//!    `reference_frame`; 2.0–2.3 `base-frame` / `reference-frame`; both are read. A `base_frame` given as
//!    `{"component", "interface"}` (the set-up joints computing it at run time) has no fixed transform: such an
//!    arm is skipped (and the file refused if no PSM is left). Arms whose `type` (or, without a type, whose
//!    name) does not start with `PSM` are ignored, except the ECM (below).
//!    The dVRK wiki (*Coordinate Systems*) defines a PSM's base frame as the PSM base **in the camera frame**
//!    (ECM tip, dVRK convention X left, Y up, Z forward) when the camera is fixed; the dVRK names that frame after
//!    the arm, `ECM` (its tf frame `ECM` is the ECM tip, `ECM_base` its base). So:
//!    - `reference_frame` `"ECM"` or any name containing `camera` (case-insensitive) → [`MountFrame::Camera`],
//!      the transform taken as the PSM base in the **dVRK** camera frame;
//!    - `reference_frame` equal to the `reference_frame` of the ECM arm's own `base_frame` transform (e.g. both
//!      `"Cart"`) → [`MountFrame::World`], world = that frame, and the rig's `ecm_base_in_world` = the ECM's
//!      transform;
//!    - anything else is refused with the name found.
//! 2. **Fixed set-up joints** (`share/arm/suj-fixed-simulated.json`): `"arms": [{"name": "ECM", "measured_cp":
//!    4×4}, {"name": "PSM1", "measured_cp": 4×4}, …]`, every pose in one frame (the patient cart): the PSMs
//!    become [`MountFrame::World`] mounts and the ECM's pose the rig's `ecm_base_in_world` (identity when absent).
//! 3. **`dvrk_camera_registration`** (jhu-dvrk/dvrk_camera_registration, `scripts/camera_registration.py`,
//!    `save_registration`): `cv2.calibrateHandEye` gives the camera in the PSM base, which the script inverts
//!    into the **PSM base in the camera** and writes twice:
//!    - `PSMn-registration-open-cv.json`: `{"base-frame": {"reference-frame": <camera frame id>, "transform":
//!      4×4}}` in the **OpenCV** camera frame (x right, y down);
//!    - `PSMn-registration-dVRK.json`: the same transform pre-multiplied by `diag(−1, −1, 1)` (dVRK camera frame),
//!      written as the fragment `"base-frame": {…}` (no braces, to paste into a console file; read here as if
//!      braced); with `--ecm-name` instead `{"name": "PSMn", "measured_cp": 4×4}` = ECM tip (local) ·
//!      dVRK-camera transform, the PSM base in the ECM base frame, for `suj-fixed.json`.
//!
//!    The registration files do not name the arm: it is read from the file name's `PSMn` prefix, as the tool
//!    writes it. Which convention a `base-frame`-only file uses is told by the name as well: a name containing
//!    `open-cv` (or `opencv`) is the OpenCV camera frame and converted with [`dvrk_camera_to_opencv`]; any other
//!    name is the dVRK camera frame (what a console file holds). Both give [`MountFrame::Camera`] mounts.
//!
//! Files from these formats give a rig with a straight scope and ECM q = 0 (they do not say which scope is
//! mounted: set it on the returned [`Rig`] when it matters; it does not affect [`MountFrame::Camera`] mounts).

use std::path::Path;

use nalgebra::Isometry3;
use serde_json::{Map, Value};

use crate::dh::isometry_from_rows;
use crate::dvrk_json::strip_json_comments;
use crate::error::{KinematicsError, Result};
use crate::presets::Scope;
use crate::rig::{dvrk_camera_to_opencv, Mount, MountFrame, Rig};

/// Longest accepted translation in a dVRK JSON transform (m): longer ones are taken for millimetres (dVRK 1.x)
/// and refused. The dVRK's own simulated SUJ file places arms up to 3 m apart.
pub const MAX_TRANSLATION_M: f64 = 5.0;

/// How a rig file is read: chosen by [`rig_format`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RigFormat {
    /// kinseg's own TOML (see [`crate::rig`]).
    Toml,
    /// A dVRK JSON file (console, set-up joints, or hand-eye registration; see the module docs).
    DvrkJson,
}

/// The format of a rig file: by extension (`.toml`, `.json`), else by content (`{` or `"` first → JSON).
pub fn rig_format(path: &Path, text: &str) -> RigFormat {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("toml") => RigFormat::Toml,
        Some("json") => RigFormat::DvrkJson,
        _ => {
            let first = strip_json_comments(text)
                .trim_start_matches('\u{feff}')
                .trim_start()
                .chars()
                .next();
            if matches!(first, Some('{' | '"')) {
                RigFormat::DvrkJson
            } else {
                RigFormat::Toml
            }
        }
    }
}

/// Reads a rig from `path` in any supported format ([`rig_format`]).
pub fn rig_from_file(path: &Path) -> Result<Rig> {
    let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
    let source = path.display().to_string();
    match rig_format(path, &text) {
        RigFormat::Toml => Rig::from_toml_str(&text, &source),
        RigFormat::DvrkJson => {
            let name = path.file_name().and_then(|n| n.to_str());
            rig_from_dvrk_json_str(&text, &source, name)
        }
    }
}

/// Parses a dVRK JSON rig file (see the module docs). `source` names it in errors; `file_name` (the file's name
/// without folders) gives the arm and the camera convention of hand-eye registration files.
pub fn rig_from_dvrk_json_str(text: &str, source: &str, file_name: Option<&str>) -> Result<Rig> {
    let clean = strip_json_comments(text);
    let trimmed = clean.trim_start_matches('\u{feff}').trim();
    // The registration tool writes its dVRK-convention file as the fragment `"base-frame": {…}`.
    let wrapped;
    let body = if trimmed.starts_with('"') {
        wrapped = format!("{{{trimmed}}}");
        wrapped.as_str()
    } else {
        trimmed
    };
    let root: Value = serde_json::from_str(body).map_err(|e| {
        KinematicsError::parse(
            format!("{source}:{}:{}", e.line(), e.column()),
            format!("invalid JSON: {e}"),
        )
    })?;
    let Some(obj) = root.as_object() else {
        return Err(KinematicsError::parse(
            source,
            "expected a JSON object (a dVRK console, set-up joint or registration file)",
        ));
    };
    let mut rig = Rig::empty(Scope::Straight);
    if let Some(arms) = obj.get("arms") {
        read_arms(arms, source, &mut rig)?;
    } else if let Some((key, frame)) = base_frame_of(obj) {
        let arm = arm_from_file_name(file_name).ok_or_else(|| {
            KinematicsError::parse(
                source,
                format!(
                    "a lone \"{key}\" (a dvrk_camera_registration result) does not name its arm, and the file \
                     name {file_name:?} does not start with PSM1/PSM2/PSM3 as the tool writes it \
                     (PSMn-registration-open-cv.json); rename the file or put the arm in a console file"
                ),
            )
        })?;
        let ctx = format!("{source}: {key}");
        let pose = transform_of(frame, &ctx)?;
        let opencv = file_name.is_some_and(|n| {
            let n = n.to_ascii_lowercase();
            n.contains("open-cv") || n.contains("opencv")
        });
        let pose = if opencv {
            dvrk_camera_to_opencv().inverse() * pose
        } else {
            pose
        };
        rig.arms.insert(arm, Mount::new(MountFrame::Camera, pose));
    } else if let (Some(name), Some(cp)) = (obj.get("name"), obj.get("measured_cp")) {
        let name = name.as_str().ok_or_else(|| {
            KinematicsError::parse(source, format!("\"name\" is {name}, expected a string"))
        })?;
        let pose = matrix_pose(cp, &format!("{source}: measured_cp"))?;
        insert_world(&mut rig, name, pose, source)?;
    } else {
        return Err(KinematicsError::parse(
            source,
            "no \"arms\" list, no \"base_frame\"/\"base-frame\" and no \"name\" + \"measured_cp\": expected a dVRK \
             console or system file, a set-up joint file (suj-fixed.json) or a dvrk_camera_registration result",
        ));
    }
    if rig.arms.is_empty() {
        return Err(KinematicsError::parse(
            source,
            "no PSM with a fixed base frame (a base_frame with a transform, or a measured_cp)",
        ));
    }
    Ok(rig)
}

/// The `base_frame` (2.4) or `base-frame` (2.0–2.3) entry of an object, with the spelling found.
fn base_frame_of(obj: &Map<String, Value>) -> Option<(&'static str, &Value)> {
    ["base_frame", "base-frame"]
        .into_iter()
        .find_map(|k| obj.get(k).map(|v| (k, v)))
}

/// `PSM1`… from a file name that starts with it (`PSM1-registration-open-cv.json`).
fn arm_from_file_name(file_name: Option<&str>) -> Option<String> {
    let name = file_name?;
    let prefix: String = name.chars().take(4).collect();
    let digit = prefix.chars().nth(3)?;
    (prefix.get(..3)?.eq_ignore_ascii_case("PSM") && digit.is_ascii_digit())
        .then(|| format!("PSM{digit}"))
}

fn insert_world(rig: &mut Rig, name: &str, pose: Isometry3<f64>, source: &str) -> Result<()> {
    if name.starts_with("PSM") {
        if rig.arms.contains_key(name) {
            return Err(KinematicsError::parse(
                source,
                format!("arm {name:?} appears twice"),
            ));
        }
        rig.arms
            .insert(name.to_string(), Mount::new(MountFrame::World, pose));
    } else if name == "ECM" {
        rig.ecm_base_in_world = pose;
    }
    Ok(())
}

fn is_psm(item: &Map<String, Value>, name: &str) -> bool {
    match item.get("type").and_then(Value::as_str) {
        Some(t) => t.starts_with("PSM"),
        None => name.starts_with("PSM"),
    }
}

fn is_camera_frame(name: &str) -> bool {
    name == "ECM" || name.to_ascii_lowercase().contains("camera")
}

fn read_arms(arms: &Value, source: &str, rig: &mut Rig) -> Result<()> {
    let list = arms.as_array().ok_or_else(|| {
        KinematicsError::parse(source, format!("\"arms\" is {arms}, expected a list"))
    })?;
    // First pass: the ECM's own base frame, which names the world frame of the console file.
    let mut ecm_frame: Option<(String, Isometry3<f64>)> = None;
    let mut psms: Vec<(String, String, Isometry3<f64>)> = Vec::new();
    for (i, item) in list.iter().enumerate() {
        let Some(item) = item.as_object() else {
            return Err(KinematicsError::parse(
                source,
                format!("arms[{i}] is {item}, expected an object"),
            ));
        };
        let name = match item.get("name") {
            Some(Value::String(s)) => s.clone(),
            Some(other) => {
                return Err(KinematicsError::parse(
                    source,
                    format!("arms[{i}].name is {other}, expected a string"),
                ))
            }
            None => {
                return Err(KinematicsError::parse(
                    source,
                    format!("arms[{i}] has no \"name\""),
                ))
            }
        };
        if name != "ECM" && !is_psm(item, &name) {
            // MTMs, SUJ and other devices: their base frames do not place a PSM.
            continue;
        }
        let ctx = format!("{source}: arms[{i}] ({name})");
        if let Some(cp) = item.get("measured_cp") {
            // Fixed set-up joints: every pose in the cart frame.
            let pose = matrix_pose(cp, &format!("{ctx}.measured_cp"))?;
            insert_world(rig, &name, pose, source)?;
            continue;
        }
        let Some((key, frame)) = base_frame_of(item) else {
            continue;
        };
        let Some(frame_obj) = frame.as_object() else {
            return Err(KinematicsError::parse(
                &ctx,
                format!("\"{key}\" is {frame}, expected an object"),
            ));
        };
        if frame_obj.get("transform").is_none() && frame_obj.get("component").is_some() {
            // Computed at run time by another component (the set-up joints): nothing fixed to read.
            continue;
        }
        let ctx = format!("{ctx}.{key}");
        let reference = reference_frame_of(frame_obj, &ctx)?;
        let pose = transform_of(frame, &ctx)?;
        if name == "ECM" {
            ecm_frame = Some((reference, pose));
        } else if is_psm(item, &name) {
            psms.push((name, reference, pose));
        }
    }
    for (name, reference, pose) in psms {
        let frame = if is_camera_frame(&reference) {
            MountFrame::Camera
        } else if ecm_frame.as_ref().is_some_and(|(r, _)| *r == reference) {
            MountFrame::World
        } else {
            return Err(KinematicsError::parse(
                source,
                format!(
                    "arm {name}: base frame reference frame {reference:?}: expected \"ECM\" or a camera frame (the \
                     PSM base in the camera frame), or the reference frame of the ECM's own base frame{}",
                    match &ecm_frame {
                        Some((r, _)) => format!(" ({r:?})"),
                        None => " (the file gives the ECM none)".to_string(),
                    }
                ),
            ));
        };
        if rig.arms.contains_key(&name) {
            return Err(KinematicsError::parse(
                source,
                format!("arm {name:?} appears twice"),
            ));
        }
        rig.arms.insert(name, Mount::new(frame, pose));
    }
    if let Some((_, pose)) = ecm_frame {
        if rig.arms.values().any(|m| m.frame == MountFrame::World) {
            rig.ecm_base_in_world = pose;
        }
    }
    Ok(())
}

fn reference_frame_of(frame: &Map<String, Value>, ctx: &str) -> Result<String> {
    let (key, value) = ["reference_frame", "reference-frame"]
        .into_iter()
        .find_map(|k| frame.get(k).map(|v| (k, v)))
        .ok_or_else(|| {
            KinematicsError::parse(
                ctx,
                "missing \"reference_frame\" (or \"reference-frame\"): the frame the transform is given in",
            )
        })?;
    value.as_str().map(str::to_string).ok_or_else(|| {
        KinematicsError::parse(ctx, format!("\"{key}\" is {value}, expected a string"))
    })
}

/// The `transform` of a base-frame object.
fn transform_of(frame: &Value, ctx: &str) -> Result<Isometry3<f64>> {
    let m = frame.get("transform").ok_or_else(|| {
        KinematicsError::parse(
            ctx,
            "missing \"transform\" (a 4×4 row-major matrix, metres)",
        )
    })?;
    matrix_pose(m, &format!("{ctx}.transform"))
}

/// A pose from a 4×4 row-major JSON matrix in metres.
fn matrix_pose(m: &Value, ctx: &str) -> Result<Isometry3<f64>> {
    let expected = "expected a 4×4 row-major matrix of numbers (4 rows of 4)";
    let rows = m
        .as_array()
        .filter(|r| r.len() == 4)
        .ok_or_else(|| KinematicsError::parse(ctx, format!("is {m}: {expected}")))?;
    let mut v = [[0.0_f64; 4]; 4];
    for (i, row) in rows.iter().enumerate() {
        let cells = row
            .as_array()
            .filter(|r| r.len() == 4)
            .ok_or_else(|| KinematicsError::parse(ctx, format!("row {i} is {row}: {expected}")))?;
        for (j, cell) in cells.iter().enumerate() {
            v[i][j] = cell.as_f64().ok_or_else(|| {
                KinematicsError::parse(ctx, format!("[{i}][{j}] is {cell}: {expected}"))
            })?;
        }
    }
    let last = v[3];
    if (last[0].abs() + last[1].abs() + last[2].abs() + (last[3] - 1.0).abs()) > 1e-6 {
        return Err(KinematicsError::parse(
            ctx,
            format!("last row is {last:?}, expected [0, 0, 0, 1] (a rigid transform)"),
        ));
    }
    let rotation = [
        [v[0][0], v[0][1], v[0][2]],
        [v[1][0], v[1][1], v[1][2]],
        [v[2][0], v[2][1], v[2][2]],
    ];
    let translation_m = [v[0][3], v[1][3], v[2][3]];
    let norm_m = translation_m.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm_m > MAX_TRANSLATION_M {
        return Err(KinematicsError::parse(
            ctx,
            format!(
                "translation {translation_m:?} is {norm_m} long: expected metres (dVRK 2.x); a length over \
                 {MAX_TRANSLATION_M} m looks like millimetres (dVRK 1.x): divide the last column by 1000"
            ),
        ));
    }
    isometry_from_rows(&rotation, &translation_m, ctx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arm_names_from_registration_file_names() {
        assert_eq!(
            arm_from_file_name(Some("PSM2-registration-dVRK.json")).as_deref(),
            Some("PSM2")
        );
        assert_eq!(arm_from_file_name(Some("registration.json")), None);
        assert_eq!(arm_from_file_name(Some("PSMx.json")), None);
        assert_eq!(arm_from_file_name(Some("PS")), None);
        assert_eq!(arm_from_file_name(None), None);
    }
}
