//! Readers for the dVRK's own kinematics files (sawIntuitiveResearchKit `share/kinematic/*.json` for arms and
//! `share/tool/*.json` for instruments), so users can swap instruments without recompiling.
//!
//! The files are JSON with `//` and `/* */` comments. Links sit under `"DH": {"convention": "modified",
//! "joints": […]}` (`"links"` in some releases), each with `alpha`, `A`, `theta`, `D`, `type`, `offset` and limits
//! `qmin`/`qmax` (`pos_min`/`pos_max` in 1.x releases). Tool files add `"tooltip-offset"` (4×4, row-major) and
//! `"jaw": {"qmin", "qmax"}`.

use std::path::Path;

use nalgebra::Isometry3;
use serde_json::Value;

use crate::dh::{isometry_from_rows, DhLink, Joint, JointKind, SerialChain};
use crate::error::{KinematicsError, Result};
use crate::presets::{self, Scope};
use crate::psm::Psm;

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

/// A chain's links and optional tool-tip offset read from one dVRK JSON file.
#[derive(Debug, Clone)]
pub struct DvrkKinematicsFile {
    /// The links, base first.
    pub links: Vec<DhLink>,
    /// `"tooltip-offset"`, when present.
    pub tool_tip_offset: Option<Isometry3<f64>>,
    /// `"jaw"` limits, when present.
    pub jaw: Option<Joint>,
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))
}

/// Parses a dVRK kinematics JSON file.
pub fn read_dvrk_json(path: &Path) -> Result<DvrkKinematicsFile> {
    parse_dvrk_json(&read_text(path)?, &path.display().to_string())
}

fn number(obj: &Value, key: &str, ctx: &str) -> Result<f64> {
    match obj.get(key) {
        Some(v) => v.as_f64().ok_or_else(|| {
            KinematicsError::parse(ctx, format!("\"{key}\" is {v}, expected a number"))
        }),
        None => Err(KinematicsError::parse(ctx, format!("missing \"{key}\""))),
    }
}

fn number_any(obj: &Value, keys: &[&str], ctx: &str) -> Result<f64> {
    let key = keys
        .iter()
        .find(|k| obj.get(**k).is_some())
        .unwrap_or(&keys[0]);
    number(obj, key, ctx)
}

/// Parses the text of a dVRK kinematics JSON file; `source` names it in errors.
pub fn parse_dvrk_json(text: &str, source: &str) -> Result<DvrkKinematicsFile> {
    let clean = strip_json_comments(text);
    let root: Value = serde_json::from_str(&clean).map_err(|e| {
        KinematicsError::parse(
            format!("{source}:{}:{}", e.line(), e.column()),
            format!("invalid JSON: {e}"),
        )
    })?;
    let dh = root.get("DH").ok_or_else(|| {
        KinematicsError::parse(
            source,
            "missing \"DH\" object (expected a dVRK kinematics file)",
        )
    })?;
    if let Some(conv) = dh.get("convention") {
        if conv.as_str() != Some("modified") {
            return Err(KinematicsError::parse(
                source,
                format!("DH convention is {conv}, expected \"modified\" (the dVRK's arms and tools use modified DH)"),
            ));
        }
    }
    let list = dh
        .get("joints")
        .or_else(|| dh.get("links"))
        .and_then(Value::as_array)
        .ok_or_else(|| {
            KinematicsError::parse(source, "\"DH\" has no \"joints\" (or \"links\") array")
        })?;
    let mut links = Vec::with_capacity(list.len());
    for (i, item) in list.iter().enumerate() {
        let name = item
            .get("name")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        let ctx = format!("{source}: DH joint {} ({name})", i + 1);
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
        let lower = number_any(item, &["qmin", "pos_min"], &ctx)?;
        let upper = number_any(item, &["qmax", "pos_max"], &ctx)?;
        if lower > upper {
            return Err(KinematicsError::parse(
                &ctx,
                format!("lower limit {lower} is above upper limit {upper}"),
            ));
        }
        let joint = Joint {
            name,
            kind,
            lower,
            upper,
        };
        links.push(DhLink::new(
            number(item, "alpha", &ctx)?,
            number(item, "A", &ctx)?,
            number(item, "theta", &ctx)?,
            number(item, "D", &ctx)?,
            number(item, "offset", &ctx)?,
            joint,
        ));
    }
    let tool_tip_offset = match root.get("tooltip-offset") {
        None => None,
        Some(v) => Some(matrix4(v, &format!("{source}: \"tooltip-offset\""))?),
    };
    let jaw = match root.get("jaw") {
        None => None,
        Some(j) => {
            let ctx = format!("{source}: \"jaw\"");
            Some(Joint {
                name: "jaw".into(),
                kind: JointKind::Revolute,
                lower: number(j, "qmin", &ctx)?,
                upper: number(j, "qmax", &ctx)?,
            })
        }
    };
    Ok(DvrkKinematicsFile {
        links,
        tool_tip_offset,
        jaw,
    })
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

impl Psm {
    /// A PSM from the dVRK's arm file (`psm.json`: yaw, pitch, insertion) and an instrument file (e.g.
    /// `LARGE_NEEDLE_DRIVER_400006.json`: tool links, `tooltip-offset`, `jaw`).
    pub fn from_dvrk_json(arm_file: &Path, tool_file: &Path) -> Result<Self> {
        let arm = read_dvrk_json(arm_file)?;
        let tool = read_dvrk_json(tool_file)?;
        let tip = tool.tool_tip_offset.ok_or_else(|| {
            KinematicsError::parse(
                tool_file.display().to_string(),
                "missing \"tooltip-offset\" (expected a tool file)",
            )
        })?;
        let mut links = arm.links;
        links.extend(tool.links);
        Ok(Self {
            chain: SerialChain::new("PSM", links, tip),
            jaw: tool.jaw.unwrap_or_else(presets::lnd_jaw),
            jaw_tip_m: presets::LND_JAW_TIP_M,
        })
    }
}

/// An ECM chain from the dVRK's `ecm.json`, with `scope`'s camera offset as its tip.
pub fn ecm_from_dvrk_json(file: &Path, scope: Scope) -> Result<SerialChain> {
    let ecm = read_dvrk_json(file)?;
    Ok(SerialChain::new("ECM", ecm.links, scope.camera_offset()))
}
