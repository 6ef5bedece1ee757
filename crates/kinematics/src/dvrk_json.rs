//! Readers for the dVRK's own kinematics files (jhu-dvrk/sawIntuitiveResearchKit `share/`), so users can swap
//! instruments without recompiling.
//!
//! The files are JSON with `//` and `/* */` comments. What each release writes (checked against the files of the
//! tags 1.5.0, 2.0.0, 2.3.1 and 2.4.0):
//!
//! - **2.x arm files** (`share/kinematic/psm.json`, `ecm.json`, `psm-si.json`, `ecm-si.json` up to 2.3;
//!   `PSM.json`, `ECM.json`, `PSM_Si.json`, `ECM_Si.json` from 2.4): `"DH": {"convention": "modified",
//!   "joints": […]}` (`"links"` in the ECM files), each joint with `name` (absent in the ECM files before 2.4.0),
//!   `alpha`, `A`, `theta`, `D`, `type`, `offset` and its limits `qmin`/`qmax` in radians and metres. Arm joints
//!   only: a PSM needs a tool file as well.
//! - **2.x tool files** (`share/tool/*.json`): the tool's joints in the same form, `"jaw": {"qmin", "qmax"}` and
//!   the tip offset (4×4, rows first), spelt `"tooltip_offset"` from 2.4.0 on and `"tooltip-offset"` in 2.0–2.3.
//! - **1.x combined files** (`share/psm-large-needle-driver.json`, `share/ecm-straight.json`): arm and tool joints
//!   in one `"DH": {"links": […]}` list (the `convention` sits in each link; links have no names and no limits),
//!   `"tooltip-offset"` in the same file and the limits of all joints, the jaw last, in
//!   `"tool-joint-limit": {"lower": […], "upper": […]}` in **degrees and millimetres** (converted here to radians
//!   and metres). `ecm-straight.json` has no limits at all. No release wrote `pos_min`/`pos_max`.
//! - **2.x arm configurations** (`share/arm/*.json`): `"kinematic": "kinematic/PSM.json"` (relative to `share/`)
//!   and, for a fixed instrument, `"tool": "LARGE_NEEDLE_DRIVER:400006"` (2.3+, optionally with a `[n]` suffix) or
//!   `"LARGE_NEEDLE_DRIVER_400006"` (2.0), naming `share/tool/LARGE_NEEDLE_DRIVER_400006.json`. They are followed.
//!
//! Coupling matrices, torque limits, engage positions, masses and inertias are ignored: they do not enter forward
//! kinematics. The Si "physical" models (`psm-si-physical.json`, `PSM_Si_physical.json`, `ECM_Si_physical.json`:
//! passive or virtual parallelogram joints, no offsets or limits) are refused with that reason; their DH files
//! (`psm-si.json`, `PSM_Si.json`, …) are read.
//!
//! # cisst-exact links
//! The dVRK writes π/2 as the literal 1.5708. When cisst reads a link it snaps exactly that `alpha` literal to
//! ±π/2 and keeps `offset` literal; [`cisst_alpha_rad`] does the same for every link read here and for the
//! built-in presets, so both give the same numbers bit for bit.

use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use serde_json::Value;

use crate::dh::{isometry_from_rows, DhLink, Joint, JointKind, SerialChain};
use crate::error::{KinematicsError, Result};
use crate::presets::{self, Scope};
use crate::psm::Psm;

/// The literal the dVRK's files write for π/2 (in `alpha` and `offset` values).
// Not π/2: the dVRK's files write this value and cisst compares against it exactly.
#[allow(clippy::approx_constant)]
pub const DVRK_HALF_PI_LITERAL: f64 = 1.5708;

/// The twist cisst uses for a link whose file writes `alpha`: exactly ±π/2 for the literal ±1.5708, any other
/// value unchanged. cisst (`cisstRobot/code/robModifiedDH.cpp`, `robModifiedDH::ReadParameters`) does, for both
/// its stream and its JSON reader:
///
/// ```text
/// // just make sure we're accureate
/// if( this->alpha == -1.5708 ) this->alpha = -cmnPI_2;
/// if( this->alpha ==  1.5708 ) this->alpha =  cmnPI_2;
/// ```
///
/// and leaves the joint's position offset as read. `cmnPI_2` is π/2 to double precision (`FRAC_PI_2`).
pub fn cisst_alpha_rad(alpha: f64) -> f64 {
    if alpha == DVRK_HALF_PI_LITERAL {
        FRAC_PI_2
    } else if alpha == -DVRK_HALF_PI_LITERAL {
        -FRAC_PI_2
    } else {
        alpha
    }
}

/// Replaces `//` and `/* */` comments outside strings by spaces, keeping every newline so that line and column
/// numbers of the result are those of the original.
pub fn strip_json_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars().peekable();
    let mut in_string = false;
    while let Some(c) = chars.next() {
        if in_string {
            out.push(c);
            if c == '\\' {
                if let Some(n) = chars.next() {
                    out.push(n);
                }
            } else if c == '"' {
                in_string = false;
            }
            continue;
        }
        match (c, chars.peek()) {
            ('"', _) => {
                in_string = true;
                out.push(c);
            }
            ('/', Some('/')) => {
                for n in chars.by_ref() {
                    if n == '\n' {
                        out.push('\n');
                        break;
                    }
                    out.push(' ');
                }
                out.push(' ');
            }
            ('/', Some('*')) => {
                chars.next();
                out.push_str("  ");
                let mut prev = '\0';
                for n in chars.by_ref() {
                    out.push(if n == '\n' { '\n' } else { ' ' });
                    if prev == '*' && n == '/' {
                        break;
                    }
                    prev = n;
                }
            }
            _ => out.push(c),
        }
    }
    out
}

/// Which kind of dVRK file, and so which release family, a file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DvrkFileKind {
    /// A 2.x arm kinematics file (`share/kinematic/*.json`): arm joints with `qmin`/`qmax`, no tip offset.
    Arm2x,
    /// A 2.0–2.3 tool file (`share/tool/*.json`): tool joints, `jaw` and `"tooltip-offset"`.
    Tool2x,
    /// A 2.4+ tool file: as [`DvrkFileKind::Tool2x`] with the tip offset spelt `"tooltip_offset"`.
    Tool24,
    /// A 1.x combined file (`share/psm-large-needle-driver.json`, `share/ecm-straight.json`): all joints in one
    /// `DH.links` list, limits in `tool-joint-limit` (degrees, millimetres).
    Combined1x,
    /// A 2.x arm configuration (`share/arm/*.json`) naming its `kinematic` file and maybe its `tool`.
    ArmConfig2x,
}

impl DvrkFileKind {
    /// The kind in words, for messages.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Arm2x => {
                "a dVRK 2.x arm kinematics file (share/kinematic/*.json, arm joints only)"
            }
            Self::Tool2x => "a dVRK 2.0–2.3 tool file (share/tool/*.json, \"tooltip-offset\")",
            Self::Tool24 => "a dVRK 2.4+ tool file (share/tool/*.json, \"tooltip_offset\")",
            Self::Combined1x => {
                "a dVRK 1.x combined arm and tool file (share/*.json, \"tool-joint-limit\")"
            }
            Self::ArmConfig2x => "a dVRK 2.x arm configuration (share/arm/*.json)",
        }
    }

    /// Whether the kind is a tool file of either spelling.
    pub fn is_tool(self) -> bool {
        matches!(self, Self::Tool2x | Self::Tool24)
    }
}

/// A chain's links and optional tool-tip offset read from one dVRK JSON file.
#[derive(Debug, Clone)]
pub struct DvrkKinematicsFile {
    /// What kind of file it is.
    pub kind: DvrkFileKind,
    /// The links, base first, `alpha` snapped as cisst does ([`cisst_alpha_rad`]).
    pub links: Vec<DhLink>,
    /// Whether the file gave the joint limits; when it did not (1.x `ecm-straight.json`) the links' limits are
    /// unbounded (±∞) and [`Psm::from_dvrk_files`] / [`ecm_from_dvrk_json`] take the built-in preset's.
    pub limits_in_file: bool,
    /// `"tooltip_offset"` / `"tooltip-offset"`, when present.
    pub tool_tip_offset: Option<Isometry3<f64>>,
    /// The jaw's limits: `"jaw"` (2.x tool files) or the last `tool-joint-limit` value (1.x PSM files).
    pub jaw: Option<Joint>,
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))
}

fn parse_root(text: &str, source: &str) -> Result<Value> {
    let clean = strip_json_comments(text);
    serde_json::from_str(&clean).map_err(|e| {
        KinematicsError::parse(
            format!("{source}:{}:{}", e.line(), e.column()),
            format!("invalid JSON: {e}"),
        )
    })
}

/// Parses a dVRK kinematics JSON file (arm, tool or 1.x combined file; an arm configuration is an error here:
/// [`Psm::from_dvrk_files`] and [`ecm_from_dvrk_json`] follow it).
pub fn read_dvrk_json(path: &Path) -> Result<DvrkKinematicsFile> {
    parse_dvrk_json(&read_text(path)?, &path.display().to_string())
}

/// Says which kind of dVRK file `path` is.
pub fn dvrk_file_kind(path: &Path) -> Result<DvrkFileKind> {
    let source = path.display().to_string();
    kind_of(&parse_root(&read_text(path)?, &source)?, &source)
}

fn kind_of(root: &Value, source: &str) -> Result<DvrkFileKind> {
    let Some(dh) = root.get("DH") else {
        if root.get("kinematic").is_some() {
            return Ok(DvrkFileKind::ArmConfig2x);
        }
        return Err(KinematicsError::parse(
            source,
            "missing \"DH\" object (expected a dVRK kinematics file)",
        ));
    };
    let list = joint_list(dh, source)?;
    let no_limits = !list.is_empty()
        && list
            .iter()
            .all(|l| l.get("qmin").is_none() && l.get("qmax").is_none());
    if root.get("tool-joint-limit").is_some() || (no_limits && dh.get("convention").is_none()) {
        return Ok(DvrkFileKind::Combined1x);
    }
    match (root.get("tooltip_offset"), root.get("tooltip-offset")) {
        (Some(_), Some(_)) => Err(KinematicsError::parse(
            source,
            "both \"tooltip_offset\" and \"tooltip-offset\" are present; expected one (2.4+ or 2.0–2.3 spelling)",
        )),
        (Some(_), None) => Ok(DvrkFileKind::Tool24),
        (None, Some(_)) => Ok(DvrkFileKind::Tool2x),
        (None, None) => Ok(DvrkFileKind::Arm2x),
    }
}

fn joint_list<'v>(dh: &'v Value, source: &str) -> Result<&'v Vec<Value>> {
    dh.get("joints")
        .or_else(|| dh.get("links"))
        .and_then(Value::as_array)
        .ok_or_else(|| {
            KinematicsError::parse(source, "\"DH\" has no \"joints\" (or \"links\") array")
        })
}

fn number(obj: &Value, key: &str, ctx: &str) -> Result<f64> {
    match obj.get(key) {
        Some(v) => v.as_f64().ok_or_else(|| {
            KinematicsError::parse(ctx, format!("\"{key}\" is {v}, expected a number"))
        }),
        None => Err(KinematicsError::parse(ctx, format!("missing \"{key}\""))),
    }
}

fn check_convention(obj: &Value, ctx: &str) -> Result<()> {
    match obj.get("convention") {
        Some(conv) if conv.as_str() != Some("modified") => Err(KinematicsError::parse(
            ctx,
            format!(
                "DH convention is {conv}, expected \"modified\" (the dVRK's arms and tools use modified DH)"
            ),
        )),
        _ => Ok(()),
    }
}

/// Parses the text of a dVRK kinematics JSON file; `source` names it in errors.
pub fn parse_dvrk_json(text: &str, source: &str) -> Result<DvrkKinematicsFile> {
    parse_value(&parse_root(text, source)?, source)
}

fn parse_value(root: &Value, source: &str) -> Result<DvrkKinematicsFile> {
    let kind = kind_of(root, source)?;
    if kind == DvrkFileKind::ArmConfig2x {
        return Err(KinematicsError::parse(
            source,
            "is a dVRK arm configuration (share/arm/*.json) with no \"DH\" object; pass the kinematic file it \
             names, or read it with Psm::from_dvrk_files / ecm_from_dvrk_json, which follow it",
        ));
    }
    let Some(dh) = root.get("DH") else {
        return Err(KinematicsError::parse(source, "missing \"DH\" object"));
    };
    check_convention(dh, source)?;
    let list = joint_list(dh, source)?;
    if let Some(i) = list.iter().position(|l| {
        matches!(
            l.get("mode").and_then(Value::as_str),
            Some("passive" | "virtual")
        )
    }) {
        return Err(KinematicsError::parse(
            format!("{source}: DH joint {}", i + 1),
            "is a passive joint (\"mode\": \"passive\" or \"virtual\"): this is a dVRK \"physical\" model (e.g. \
             PSM_Si_physical.json, the parallelogram with coupled joints), which kinseg does not model; pass the DH \
             file (PSM_Si.json, ECM_Si.json)",
        ));
    }
    let combined = kind == DvrkFileKind::Combined1x;
    let mut links = Vec::with_capacity(list.len());
    for (i, item) in list.iter().enumerate() {
        let name = item
            .get("name")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        let ctx = format!("{source}: DH joint {} ({name})", i + 1);
        check_convention(item, &ctx)?;
        let kind = match item.get("type").and_then(Value::as_str) {
            Some("revolute") => JointKind::Revolute,
            Some("prismatic") => JointKind::Prismatic,
            other => {
                return Err(KinematicsError::parse(
                    &ctx,
                    format!("\"type\" is {other:?}, expected \"revolute\" or \"prismatic\""),
                ))
            }
        };
        let (lower, upper) = if combined {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            let lower = number(item, "qmin", &ctx)?;
            let upper = number(item, "qmax", &ctx)?;
            check_order(lower, upper, &ctx)?;
            (lower, upper)
        };
        let joint = Joint {
            name,
            kind,
            lower,
            upper,
        };
        links.push(DhLink::new(
            cisst_alpha_rad(number(item, "alpha", &ctx)?),
            number(item, "A", &ctx)?,
            number(item, "theta", &ctx)?,
            number(item, "D", &ctx)?,
            number(item, "offset", &ctx)?,
            joint,
        ));
    }
    let tool_tip_offset = match (root.get("tooltip_offset"), root.get("tooltip-offset")) {
        (Some(v), _) => Some(matrix4(v, &format!("{source}: \"tooltip_offset\""))?),
        (None, Some(v)) => Some(matrix4(v, &format!("{source}: \"tooltip-offset\""))?),
        (None, None) => None,
    };
    let mut jaw = match root.get("jaw") {
        None => None,
        Some(j) => {
            let ctx = format!("{source}: \"jaw\"");
            let (lower, upper) = (number(j, "qmin", &ctx)?, number(j, "qmax", &ctx)?);
            check_order(lower, upper, &ctx)?;
            Some(Joint {
                name: "jaw".into(),
                kind: JointKind::Revolute,
                lower,
                upper,
            })
        }
    };
    let mut limits_in_file = !combined;
    if let Some(limits) = root.get("tool-joint-limit") {
        jaw = jaw.or(limits_1x(limits, &mut links, source)?);
        limits_in_file = true;
    }
    Ok(DvrkKinematicsFile {
        kind,
        links,
        limits_in_file,
        tool_tip_offset,
        jaw,
    })
}

fn check_order(lower: f64, upper: f64, ctx: &str) -> Result<()> {
    if lower > upper {
        return Err(KinematicsError::parse(
            ctx,
            format!("lower limit {lower} is above upper limit {upper}"),
        ));
    }
    Ok(())
}

/// 1.x `tool-joint-limit` (degrees for revolute joints and the jaw, millimetres for prismatic ones) into the links'
/// limits (rad, m); returns the jaw when the lists hold one value more than the links.
fn limits_1x(limits: &Value, links: &mut [DhLink], source: &str) -> Result<Option<Joint>> {
    let ctx = format!("{source}: \"tool-joint-limit\"");
    let list = |key: &str| -> Result<Vec<f64>> {
        let bad = || {
            KinematicsError::parse(
                &ctx,
                format!("\"{key}\" must be an array of numbers (degrees or millimetres)"),
            )
        };
        limits
            .get(key)
            .and_then(Value::as_array)
            .ok_or_else(bad)?
            .iter()
            .map(|v| v.as_f64().ok_or_else(bad))
            .collect()
    };
    let (lower, upper) = (list("lower")?, list("upper")?);
    let n = links.len();
    if lower.len() != upper.len() || (lower.len() != n && lower.len() != n + 1) {
        return Err(KinematicsError::parse(
            &ctx,
            format!(
                "\"lower\" has {} values and \"upper\" {}; expected {n} (one per DH link) or {} (with the jaw)",
                lower.len(),
                upper.len(),
                n + 1
            ),
        ));
    }
    let to_si = |kind: JointKind, v: f64| match kind {
        JointKind::Revolute => v.to_radians(),
        JointKind::Prismatic => v / 1000.0,
    };
    for (i, link) in links.iter_mut().enumerate() {
        let kind = link.joint.kind;
        let (lo, hi) = (to_si(kind, lower[i]), to_si(kind, upper[i]));
        check_order(lo, hi, &format!("{ctx} value {}", i + 1))?;
        link.joint.lower = lo;
        link.joint.upper = hi;
    }
    if lower.len() == n + 1 {
        let (lo, hi) = (lower[n].to_radians(), upper[n].to_radians());
        check_order(lo, hi, &format!("{ctx} value {} (jaw)", n + 1))?;
        return Ok(Some(Joint {
            name: "jaw".into(),
            kind: JointKind::Revolute,
            lower: lo,
            upper: hi,
        }));
    }
    Ok(None)
}

fn matrix4(v: &Value, ctx: &str) -> Result<Isometry3<f64>> {
    let bad = || KinematicsError::parse(ctx, "expected a 4×4 array of numbers, rows first");
    let rows = v.as_array().filter(|r| r.len() == 4).ok_or_else(bad)?;
    let mut m = [[0.0; 4]; 4];
    for (i, row) in rows.iter().enumerate() {
        let row = row.as_array().filter(|r| r.len() == 4).ok_or_else(bad)?;
        for (j, x) in row.iter().enumerate() {
            m[i][j] = x.as_f64().ok_or_else(bad)?;
        }
    }
    if m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(KinematicsError::parse(
            ctx,
            format!("last row is {:?}, expected [0, 0, 0, 1]", m[3]),
        ));
    }
    let r = [
        [m[0][0], m[0][1], m[0][2]],
        [m[1][0], m[1][1], m[1][2]],
        [m[2][0], m[2][1], m[2][2]],
    ];
    isometry_from_rows(&r, &[m[0][3], m[1][3], m[2][3]], ctx)
}

/// The files an arm configuration (`share/arm/*.json`) names: its kinematic file and, for a fixed instrument,
/// its tool file, both under the `share/` folder above the configuration's folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DvrkArmConfig {
    /// `share/<kinematic>`.
    pub kinematic: PathBuf,
    /// `share/tool/<NAME>_<NUMBER>.json` for `"tool": "NAME:NUMBER[n]"` (or `"NAME_NUMBER"`), when present.
    pub tool: Option<PathBuf>,
}

/// Reads an arm configuration file (`share/arm/*.json`) and resolves the files it names (they need not exist).
pub fn read_arm_config(path: &Path) -> Result<DvrkArmConfig> {
    let source = path.display().to_string();
    let root = parse_root(&read_text(path)?, &source)?;
    arm_config(&root, path)
}

fn arm_config(root: &Value, path: &Path) -> Result<DvrkArmConfig> {
    let source = path.display().to_string();
    let kinematic = root
        .get("kinematic")
        .and_then(Value::as_str)
        .ok_or_else(|| {
            KinematicsError::parse(
                &source,
                "\"kinematic\" must be a file name relative to share/ (e.g. \"kinematic/PSM.json\")",
            )
        })?;
    // share/arm/X.json → share/
    let share = path
        .parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let tool = match root.get("tool") {
        None => None,
        Some(v) => {
            let name = v.as_str().ok_or_else(|| {
                KinematicsError::parse(
                    &source,
                    format!("\"tool\" is {v}, expected a tool name such as \"LARGE_NEEDLE_DRIVER:400006\""),
                )
            })?;
            let base = name.split('[').next().unwrap_or(name).replace(':', "_");
            Some(share.join("tool").join(format!("{base}.json")))
        }
    };
    Ok(DvrkArmConfig {
        kinematic: share.join(kinematic),
        tool,
    })
}

/// Reads a DH file, following an arm configuration to its kinematic file; returns the file, its path and the
/// configuration's tool file when it names one.
fn read_following_config(path: &Path) -> Result<(DvrkKinematicsFile, PathBuf, Option<PathBuf>)> {
    let source = path.display().to_string();
    let root = parse_root(&read_text(path)?, &source)?;
    if kind_of(&root, &source)? == DvrkFileKind::ArmConfig2x {
        let config = arm_config(&root, path)?;
        let file = read_dvrk_json(&config.kinematic)?;
        return Ok((file, config.kinematic, config.tool));
    }
    Ok((parse_value(&root, &source)?, path.to_path_buf(), None))
}

/// Gives links without a name (1.x files, 2.0.0's `ecm.json`) the preset's names, and links of a file without
/// limits the preset's limits (the dVRK 2.x values of SPEC §2), when the chain has the preset's joint count.
fn complete_from_preset(
    file: &mut DvrkKinematicsFile,
    preset: &[DhLink],
    path: &Path,
) -> Result<()> {
    if !file.limits_in_file && file.links.len() != preset.len() {
        return Err(KinematicsError::parse(
            path.display().to_string(),
            format!(
                "holds no joint limits and {} joints, not the built-in arm's {}; expected \"tool-joint-limit\"",
                file.links.len(),
                preset.len()
            ),
        ));
    }
    if file.links.len() != preset.len() {
        return Ok(());
    }
    for (link, p) in file.links.iter_mut().zip(preset) {
        if link.joint.name.is_empty() {
            link.joint.name.clone_from(&p.joint.name);
        }
        if !file.limits_in_file {
            link.joint.lower = p.joint.lower;
            link.joint.upper = p.joint.upper;
        }
    }
    Ok(())
}

fn preset_psm_links() -> Vec<DhLink> {
    let mut links = presets::psm_arm_links();
    links.extend(presets::lnd_tool_links());
    links
}

impl Psm {
    /// A PSM from the dVRK's arm file (`psm.json` / `PSM.json`: yaw, pitch, insertion) and an instrument file
    /// (e.g. `LARGE_NEEDLE_DRIVER_400006.json`: tool links, tip offset, `jaw`). See [`Psm::from_dvrk_files`].
    pub fn from_dvrk_json(arm_file: &Path, tool_file: &Path) -> Result<Self> {
        Self::from_dvrk_files(arm_file, Some(tool_file))
    }

    /// A PSM from the dVRK's files of any release: a 2.x arm file (or arm configuration `share/arm/*.json`) with
    /// its tool file, or a 1.x combined file alone (`share/psm-large-needle-driver.json`). An arm configuration
    /// that names a fixed tool supplies the tool file when `tool_file` is `None`.
    ///
    /// A 1.x file's names and (if absent) limits come from the built-in preset; a missing jaw takes the Large
    /// Needle Driver's.
    pub fn from_dvrk_files(arm_file: &Path, tool_file: Option<&Path>) -> Result<Self> {
        let (mut arm, arm_path, config_tool) = read_following_config(arm_file)?;
        let arm_source = arm_path.display().to_string();
        let (links, tip, jaw) = match arm.kind {
            DvrkFileKind::Combined1x => {
                if let Some(tool) = tool_file {
                    return Err(KinematicsError::invalid(
                        tool.display().to_string(),
                        format!(
                            "{arm_source} is {}, which holds the tool's joints too; pass it alone, without a tool \
                             file",
                            arm.kind.describe()
                        ),
                    ));
                }
                complete_from_preset(&mut arm, &preset_psm_links(), &arm_path)?;
                let tip = arm.tool_tip_offset.ok_or_else(|| {
                    KinematicsError::parse(
                        &arm_source,
                        "missing \"tooltip-offset\" (expected a 1.x PSM file with its instrument)",
                    )
                })?;
                (arm.links, tip, arm.jaw)
            }
            DvrkFileKind::Arm2x => {
                let tool_path = match (tool_file, config_tool.as_deref()) {
                    (Some(t), _) | (None, Some(t)) => t,
                    (None, None) => {
                        return Err(KinematicsError::invalid(
                            &arm_source,
                            format!(
                                "is {}: pass the instrument's tool file as well (--dvrk-tool \
                                 share/tool/LARGE_NEEDLE_DRIVER_400006.json or another share/tool/*.json)",
                                arm.kind.describe()
                            ),
                        ))
                    }
                };
                let tool = read_dvrk_json(tool_path)?;
                let tool_source = tool_path.display().to_string();
                if !tool.kind.is_tool() {
                    return Err(KinematicsError::parse(
                        &tool_source,
                        format!(
                            "missing \"tooltip-offset\" (2.0–2.3; \"tooltip_offset\" from 2.4): this is {}, expected \
                             a tool file (share/tool/*.json)",
                            tool.kind.describe()
                        ),
                    ));
                }
                let tip = tool.tool_tip_offset.ok_or_else(|| {
                    KinematicsError::parse(&tool_source, "missing \"tooltip-offset\"")
                })?;
                let mut links = arm.links;
                links.extend(tool.links);
                (links, tip, tool.jaw)
            }
            kind => {
                return Err(KinematicsError::invalid(
                    &arm_source,
                    format!(
                    "is {}; expected an arm file (share/kinematic/*.json) or a 1.x combined file",
                    kind.describe()
                ),
                ))
            }
        };
        Ok(Self {
            chain: SerialChain::new("PSM", links, tip),
            jaw: jaw.unwrap_or_else(presets::lnd_jaw),
            jaw_tip_m: presets::LND_JAW_TIP_M,
        })
    }
}

/// An ECM chain from the dVRK's ECM file of any release (2.x `ecm.json`, `ecm-si.json`, `ECM.json`,
/// `ECM_Si.json`; 1.x `ecm-straight.json`; or an arm configuration naming one), with `scope`'s camera offset as its
/// tip. A file's own tip offset (1.x `ecm-straight.json` writes `[[0,−1,0],[−1,0,0],[0,0,−1]]`) is not used: the
/// camera frame is SPEC §2's. Links without names take the preset's; a file without limits (1.x) the preset's.
pub fn ecm_from_dvrk_json(file: &Path, scope: Scope) -> Result<SerialChain> {
    let (mut ecm, path, _) = read_following_config(file)?;
    if !matches!(ecm.kind, DvrkFileKind::Arm2x | DvrkFileKind::Combined1x) {
        return Err(KinematicsError::invalid(
            path.display().to_string(),
            format!(
                "is {}; expected the ECM's kinematics file",
                ecm.kind.describe()
            ),
        ));
    }
    complete_from_preset(&mut ecm, &presets::ecm_links(), &path)?;
    Ok(SerialChain::new("ECM", ecm.links, scope.camera_offset()))
}
