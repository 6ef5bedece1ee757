//! A URDF robot driven by the dVRK's joint vector: the mapping from the dVRK's joint names and order
//! (`outer_yaw` … `outer_wrist_yaw`, then the jaw) to the URDF's joints, and the [`ArmKinematics`] that the rest of
//! the pipeline takes, so a URDF arm renders and reads recordings exactly like the DH chain.
//!
//! **Joint names.** [`DvrkJointMap::detect`] recognises the dVRK's own descriptions: the current `dvrk_model`
//! (`outer_yaw`, `outer_pitch`, `outer_insertion`, `outer_roll`, `outer_wrist_pitch`, `outer_wrist_yaw`, `jaw`, with or
//! without a `PSM1_`-style prefix) and the older one that SurRoL and AMBF ship (`psm_yaw_joint`,
//! `psm_pitch_back_joint`, `psm_main_insertion_joint`, `psm_tool_roll_joint`, `psm_tool_pitch_joint`,
//! `psm_tool_yaw_joint`, `psm_tool_gripper2_joint`). The parallelogram's other joints are `mimic`s of the pitch and
//! follow by themselves. The dVRK's jaw value is the total opening angle; where the URDF drives one blade
//! (`tool_gripper2_joint`, the other blade mimicking it with −1) that joint takes `jaw / 2`. Any other naming is
//! given with [`DvrkJointMap::parse`] (`outer_yaw=NAME,…,jaw=NAME*0.5`).
//!
//! **Frames.** [`PsmFrames::links`] holds every URDF link's pose, in file order (`links[i]` is
//! [`UrdfRobot::links`]`[i]`), so tool geometry attaches to URDF links by index. All poses are in the arm's base
//! frame, the frame a [`crate::Rig`] places: `base ← root` is [`UrdfArm::root_in_base`]. For the dVRK's
//! descriptions [`UrdfArm::dvrk_psm`] sets it so that the link moved by `outer_yaw` coincides with the DH chain's
//! frame 1 at q = 0: the rig's PSM base is then the remote centre of motion, oriented as DH frame 0, as for the DH
//! chain. The tip is the URDF's tool-tip link (`*tool_tip_link`, for the dVRK's files the jaw tip, 10.2 mm along the
//! tip's z beyond `measured_cp`), or the link moved by the wrist yaw when there is none.

use std::sync::Arc;

use nalgebra::Isometry3;

use crate::arm::ArmKinematics;
use crate::dh::{Joint, JointKind};
use crate::error::{KinematicsError, Result};
use crate::psm::{Psm, PsmFrames};
pub use crate::source::DVRK_PSM_JOINTS;
use crate::urdf::{UrdfJointKind, UrdfRobot};

/// URDF joint names the dVRK's descriptions use for each dVRK joint (matched whole, or after a `_`/`/` prefix),
/// with the factor `urdf value = factor · dVRK value`.
const KNOWN_NAMES: [&[(&str, f64)]; 7] = [
    &[
        ("outer_yaw", 1.0),
        ("outer_yaw_joint", 1.0),
        ("psm_yaw_joint", 1.0),
    ],
    &[
        ("outer_pitch", 1.0),
        ("outer_pitch_joint", 1.0),
        ("pitch_back_joint", 1.0),
    ],
    &[
        ("outer_insertion", 1.0),
        ("outer_insertion_joint", 1.0),
        ("main_insertion_joint", 1.0),
    ],
    &[
        ("outer_roll", 1.0),
        ("outer_roll_joint", 1.0),
        ("tool_roll_joint", 1.0),
    ],
    &[
        ("outer_wrist_pitch", 1.0),
        ("outer_wrist_pitch_joint", 1.0),
        ("tool_pitch_joint", 1.0),
    ],
    &[
        ("outer_wrist_yaw", 1.0),
        ("outer_wrist_yaw_joint", 1.0),
        ("tool_yaw_joint", 1.0),
    ],
    &[
        ("jaw", 1.0),
        ("jaw_joint", 1.0),
        ("tool_gripper2_joint", 0.5),
    ],
];

fn name_matches(urdf_name: &str, known: &str) -> bool {
    urdf_name == known
        || urdf_name
            .strip_suffix(known)
            .is_some_and(|prefix| prefix.ends_with('_') || prefix.ends_with('/'))
}

/// Which URDF joint each dVRK joint drives, and by what factor.
#[derive(Debug, Clone, PartialEq)]
pub struct DvrkJointMap {
    /// For `outer_yaw` … `outer_wrist_yaw`: (URDF joint index, factor).
    pub arm: Vec<(usize, f64)>,
    /// The jaw's (URDF joint index, factor), if the description has jaws.
    pub jaw: Option<(usize, f64)>,
}

impl DvrkJointMap {
    /// Recognises the dVRK's own joint names (see the module doc); fails naming the joints it could not place.
    pub fn detect(robot: &UrdfRobot) -> Result<Self> {
        let mut found: Vec<Option<(usize, f64)>> = Vec::with_capacity(7);
        for known in KNOWN_NAMES {
            let hit = robot.actuated().iter().find_map(|&j| {
                known
                    .iter()
                    .find(|(name, _)| name_matches(&robot.joints()[j].name, name))
                    .map(|&(_, factor)| (j, factor))
            });
            found.push(hit);
        }
        let missing: Vec<&str> = DVRK_PSM_JOINTS[..6]
            .iter()
            .zip(&found)
            .filter(|(_, f)| f.is_none())
            .map(|(n, _)| *n)
            .collect();
        if !missing.is_empty() {
            return Err(KinematicsError::invalid(
                &robot.source,
                format!(
                    "no actuated joint for the dVRK's {} (the actuated joints are {}); name them with \
                     --urdf-joints outer_yaw=NAME,…",
                    missing.join(", "),
                    robot.actuated_names().join(", ")
                ),
            ));
        }
        let jaw = found.pop().flatten();
        Ok(Self {
            arm: found.into_iter().flatten().collect(),
            jaw,
        })
    }

    /// A map from `dvrk_name=urdf_name[*factor]` pairs, comma-separated; the six arm joints are required, the jaw
    /// optional. Example: `outer_yaw=yaw,outer_pitch=pitch,…,jaw=gripper*0.5`.
    pub fn parse(robot: &UrdfRobot, text: &str) -> Result<Self> {
        let err = |m: String| KinematicsError::invalid("--urdf-joints", m);
        let mut slots: [Option<(usize, f64)>; 7] = [None; 7];
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (dvrk, urdf) = item
                .split_once('=')
                .ok_or_else(|| err(format!("{item:?}: expected DVRK_NAME=URDF_JOINT[*FACTOR]")))?;
            let slot = DVRK_PSM_JOINTS
                .iter()
                .position(|n| *n == dvrk.trim())
                .ok_or_else(|| {
                    err(format!(
                        "{:?} is not a dVRK joint; expected one of {}",
                        dvrk.trim(),
                        DVRK_PSM_JOINTS.join(", ")
                    ))
                })?;
            let (name, factor) = match urdf.split_once('*') {
                Some((n, f)) => {
                    let f: f64 = f.trim().parse().map_err(|_| {
                        err(format!("{item:?}: factor {:?} is not a number", f.trim()))
                    })?;
                    if !(f.is_finite() && f != 0.0) {
                        return Err(err(format!(
                            "{item:?}: factor {f} must be finite and non-zero"
                        )));
                    }
                    (n.trim(), f)
                }
                None => (urdf.trim(), 1.0),
            };
            let j = robot.joint_index(name).ok_or_else(|| {
                err(format!(
                    "{}: no joint {name:?}; the actuated joints are {}",
                    robot.source,
                    robot.actuated_names().join(", ")
                ))
            })?;
            if robot.actuated_position(j).is_none() {
                return Err(err(format!(
                    "{}: joint {name:?} is fixed or a mimic; map the joint it follows instead",
                    robot.source
                )));
            }
            if slots[slot].replace((j, factor)).is_some() {
                return Err(err(format!("{} is mapped twice", DVRK_PSM_JOINTS[slot])));
            }
        }
        let missing: Vec<&str> = (0..6)
            .filter(|&k| slots[k].is_none())
            .map(|k| DVRK_PSM_JOINTS[k])
            .collect();
        if !missing.is_empty() {
            return Err(err(format!(
                "no URDF joint given for {}",
                missing.join(", ")
            )));
        }
        Ok(Self {
            arm: slots[..6].iter().flatten().copied().collect(),
            jaw: slots[6],
        })
    }
}

/// A URDF robot as a dVRK PSM: [`ArmKinematics`] over a [`UrdfRobot`] and a [`DvrkJointMap`].
#[derive(Debug, Clone)]
pub struct UrdfArm {
    /// The description.
    pub robot: Arc<UrdfRobot>,
    /// dVRK joint → URDF joint.
    pub map: DvrkJointMap,
    /// The URDF root frame in the arm's base frame (the frame the rig places).
    pub root_in_base: Isometry3<f64>,
    /// The link whose pose [`ArmKinematics::tip`] returns.
    pub tip_link: usize,
    /// The dVRK's joints (names, kinds, limits from the URDF in dVRK units), jaw last.
    joints: Vec<Joint>,
    /// Links moved by the jaw joint (or a mimic of it): the blade frames.
    blade_links: [Option<usize>; 2],
    /// For each actuated URDF joint: the dVRK joint driving it (index 6 is the jaw) and the factor.
    driver: Vec<Option<(usize, f64)>>,
}

impl UrdfArm {
    /// An arm from a description, a joint map and the root's pose in the arm's base frame.
    pub fn new(
        robot: Arc<UrdfRobot>,
        map: DvrkJointMap,
        root_in_base: Isometry3<f64>,
    ) -> Result<Self> {
        let mut joints = Vec::with_capacity(7);
        let all = map
            .arm
            .iter()
            .copied()
            .map(Some)
            .chain(std::iter::once(map.jaw));
        for (k, entry) in all.enumerate() {
            let joint = match entry {
                Some((j, factor)) => {
                    let u = &robot.joints()[j];
                    let kind = match u.kind {
                        UrdfJointKind::Prismatic => JointKind::Prismatic,
                        _ => JointKind::Revolute,
                    };
                    let (a, b) = (u.lower / factor, u.upper / factor);
                    Joint {
                        name: DVRK_PSM_JOINTS[k].to_string(),
                        kind,
                        lower: a.min(b),
                        upper: a.max(b),
                    }
                }
                // No jaw in the description: accept any value, it moves nothing.
                None => Joint {
                    name: DVRK_PSM_JOINTS[k].to_string(),
                    kind: JointKind::Revolute,
                    lower: f64::NEG_INFINITY,
                    upper: f64::INFINITY,
                },
            };
            joints.push(joint);
        }
        let expected_kinds = [
            JointKind::Revolute,
            JointKind::Revolute,
            JointKind::Prismatic,
            JointKind::Revolute,
            JointKind::Revolute,
            JointKind::Revolute,
        ];
        for (k, (joint, expected)) in joints.iter().zip(expected_kinds).enumerate() {
            if joint.kind != expected {
                return Err(KinematicsError::invalid(
                    &robot.source,
                    format!(
                        "the dVRK's {} is {:?} but URDF joint {:?} is not",
                        DVRK_PSM_JOINTS[k],
                        expected,
                        robot.joints()[map.arm[k].0].name
                    ),
                ));
            }
        }
        let tip_link = robot
            .links()
            .iter()
            .position(|l| name_matches(&l.name, "tool_tip_link"))
            .unwrap_or(robot.joints()[map.arm[5].0].child);
        let mut blade_links = [None, None];
        if let Some((jaw, _)) = map.jaw {
            blade_links[0] = Some(robot.joints()[jaw].child);
            blade_links[1] = robot
                .joints()
                .iter()
                .find(|u| {
                    u.mimic
                        .as_ref()
                        .is_some_and(|m| m.joint == robot.joints()[jaw].name)
                })
                .map(|u| u.child);
        }
        let mut driver = vec![None; robot.actuated().len()];
        for (k, entry) in map
            .arm
            .iter()
            .copied()
            .map(Some)
            .chain([map.jaw])
            .enumerate()
        {
            if let Some((j, factor)) = entry {
                if let Some(a) = robot.actuated_position(j) {
                    driver[a] = Some((k, factor));
                }
            }
        }
        Ok(Self {
            robot,
            map,
            root_in_base,
            tip_link,
            joints,
            blade_links,
            driver,
        })
    }

    /// A dVRK PSM description with its joints recognised ([`DvrkJointMap::detect`]), placed so that the link moved
    /// by `outer_yaw` coincides with the Large Needle Driver DH chain's frame 1 at q = 0 (the rig's PSM base is
    /// then the remote centre of motion, as for the DH chain).
    pub fn dvrk_psm(robot: Arc<UrdfRobot>) -> Result<Self> {
        let map = DvrkJointMap::detect(&robot)?;
        Self::aligned_to_dh(robot, map)
    }

    /// [`UrdfArm::new`] with [`UrdfArm::root_in_base`] chosen as in [`UrdfArm::dvrk_psm`].
    pub fn aligned_to_dh(robot: Arc<UrdfRobot>, map: DvrkJointMap) -> Result<Self> {
        let arm = Self::new(robot, map, Isometry3::identity())?;
        let zero = vec![0.0; arm.robot.actuated().len()];
        let yaw_link = arm.robot.joints()[arm.map.arm[0].0].child;
        let yaw_in_root = arm.robot.link_pose(&zero, yaw_link)?;
        let dh = Psm::large_needle_driver();
        let frame1_in_base = dh.chain.links()[0].transform(0.0);
        Ok(Self {
            root_in_base: frame1_in_base * yaw_in_root.inverse(),
            ..arm
        })
    }

    /// The actuated URDF joint vector for a dVRK joint vector (`dof` values, or `dof + 1` with the jaw; a missing
    /// jaw counts as closed, a negative one as closed). Actuated joints the map does not name stay at 0.
    pub fn urdf_q(&self, q: &[f64]) -> Result<Vec<f64>> {
        let value = self.actuated_values(q)?;
        Ok((0..self.driver.len()).map(value).collect())
    }

    /// Actuated URDF joint `a`'s value for the dVRK joint vector `q`, as a function (no intermediate vector).
    fn actuated_values(&self, q: &[f64]) -> Result<impl Fn(usize) -> f64 + '_> {
        if q.len() != 6 && q.len() != 7 {
            return Err(KinematicsError::JointCount {
                location: "forward kinematics".into(),
                arm: self.name().to_string(),
                expected: self.accepted_counts(),
                got: q.len(),
            });
        }
        let mut dvrk = [0.0; 7];
        dvrk[..6].copy_from_slice(&q[..6]);
        dvrk[6] = q.get(6).copied().unwrap_or(0.0).max(0.0);
        Ok(move |a: usize| match self.driver[a] {
            Some((k, factor)) => factor * dvrk[k],
            None => 0.0,
        })
    }
}

impl ArmKinematics for UrdfArm {
    fn name(&self) -> &str {
        &self.robot.name
    }

    fn dof(&self) -> usize {
        6
    }

    fn joint(&self, index: usize) -> Option<&Joint> {
        self.joints.get(index)
    }

    fn tip(&self, q: &[f64]) -> Result<Isometry3<f64>> {
        let mut frames = PsmFrames::default();
        self.frames_into(q, &mut frames)?;
        Ok(frames.tip)
    }

    fn frames_into(&self, q: &[f64], out: &mut PsmFrames) -> Result<()> {
        let value = self.actuated_values(q)?;
        self.robot.link_poses_with(&value, &mut out.links);
        for pose in &mut out.links {
            *pose = self.root_in_base * *pose;
        }
        out.tip = out.links[self.tip_link];
        out.blades = self
            .blade_links
            .map(|b| b.map_or(out.tip, |l| out.links[l]));
        Ok(())
    }

    fn jaw_tip_m(&self) -> f64 {
        0.0
    }
}
