//! Joint names as recorders spell them, mapped onto the dVRK joint order of [`ArmKind::joint_names`].

use crate::source::ArmKind;

/// Short joint names in dVRK order: PSM 6 joints then the jaw; the ECM's 4 joints.
pub(crate) fn short_names(kind: ArmKind) -> &'static [&'static str] {
    match kind {
        ArmKind::Psm => &[
            "yaw",
            "pitch",
            "insertion",
            "roll",
            "wrist_pitch",
            "wrist_yaw",
            "jaw",
        ],
        ArmKind::Ecm => &["yaw", "pitch", "insertion", "roll"],
    }
}

/// Number of joints every step must have (PSM 6, the jaw being optional; ECM 4).
pub(crate) fn required_joints(kind: ArmKind) -> usize {
    match kind {
        ArmKind::Psm => 6,
        ArmKind::Ecm => 4,
    }
}

/// The dVRK-order index of a joint name, case-insensitively: the 2.x names (`outer_yaw`, …, `jaw`), the short
/// forms (`yaw`, `pitch`, `insertion`, `roll`, `wrist_pitch`, `wrist_yaw`, `jaw`) and the old ECM names
/// (`outer_yaw`, `outer_pitch`, `insertion`, `outer_roll`). Spaces and dashes count as underscores; an arm prefix
/// (`PSM1_`, `ecm_`), a path (`/PSM1/outer_yaw`) and a unit suffix (`_rad`, `_m`) are ignored.
pub(crate) fn joint_index(kind: ArmKind, name: &str) -> Option<usize> {
    let mut n: String = name
        .trim()
        .chars()
        .map(|c| {
            if c == ' ' || c == '-' {
                '_'
            } else {
                c.to_ascii_lowercase()
            }
        })
        .collect();
    if let Some(i) = n.rfind('/') {
        n = n[i + 1..].to_string();
    }
    let mut s = n.as_str();
    s = strip_arm_prefix(s);
    s = s.strip_prefix("outer_").unwrap_or(s);
    let candidates = [
        s,
        s.strip_suffix("_rad").unwrap_or(s),
        s.strip_suffix("_m").unwrap_or(s),
    ];
    let names = short_names(kind);
    candidates
        .iter()
        .find_map(|c| names.iter().position(|known| known == c))
}

/// `psm1_outer_yaw` → `outer_yaw`, `ecm_yaw` → `yaw`.
fn strip_arm_prefix(s: &str) -> &str {
    for arm in ["psm", "ecm"] {
        if let Some(rest) = s.strip_prefix(arm) {
            let rest = rest.trim_start_matches(|c: char| c.is_ascii_digit());
            if let Some(rest) = rest.strip_prefix('_') {
                return rest;
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spellings() {
        let p = ArmKind::Psm;
        assert_eq!(joint_index(p, "outer_yaw"), Some(0));
        assert_eq!(joint_index(p, "Outer_Wrist_Yaw"), Some(5));
        assert_eq!(joint_index(p, "wrist pitch"), Some(4));
        assert_eq!(joint_index(p, "PSM1_outer_insertion"), Some(2));
        assert_eq!(joint_index(p, "/PSM2/jaw"), Some(6));
        assert_eq!(joint_index(p, "insertion_m"), Some(2));
        assert_eq!(joint_index(p, "roll_rad"), Some(3));
        assert_eq!(joint_index(p, "tool_gripper1_joint"), None);
        assert_eq!(joint_index(ArmKind::Ecm, "outer_roll"), Some(3));
        assert_eq!(joint_index(ArmKind::Ecm, "jaw"), None);
        assert_eq!(joint_index(ArmKind::Ecm, ""), None);
    }
}
