//! Robot descriptions in URDF (parsed with `urdf-rs`): the kinematic tree, forward kinematics of every link, and
//! the visual geometry a renderer draws.
//!
//! A joint moves its child link relative to its parent: `child_in_parent = origin · motion(value)`, with
//! `origin = Trans(xyz) · Rz(yaw) · Ry(pitch) · Rx(roll)` (URDF's fixed-axis roll-pitch-yaw) and `motion` a rotation
//! about `axis` (revolute, continuous) or a translation along it (prismatic); fixed joints do not move. A `mimic`
//! joint takes `multiplier · value(driver) + offset` (chains of mimics are followed). The joint vector holds the
//! *actuated* joints (neither fixed nor mimic) in file order ([`UrdfRobot::actuated_names`]), or is given by name
//! ([`UrdfRobot::q_from_names`]). Poses are in the root link's frame, metres and radians.
//!
//! Checked when a file is read, each with a message naming the file and the element: one root link (a tree, no
//! cycle, no link with two parents), every joint's parent and child exist, joint types the tree can move
//! (`floating`, `planar` and `spherical` are refused), finite origins, axes, limits and mimic factors, a non-zero
//! axis, `lower ≤ upper`, mimics that end at an actuated joint.
//!
//! The dVRK's arms map onto this through [`crate::urdf_arm::UrdfArm`].

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::dh::{Joint, JointKind};
use crate::error::{KinematicsError, Result};
use crate::guard::contain_panic;

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UrdfJointKind {
    /// Does not move.
    Fixed,
    /// Rotation about the axis, within limits (rad).
    Revolute,
    /// Rotation about the axis without limits (rad).
    Continuous,
    /// Translation along the axis (m).
    Prismatic,
}

impl UrdfJointKind {
    /// The URDF spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Fixed => "fixed",
            Self::Revolute => "revolute",
            Self::Continuous => "continuous",
            Self::Prismatic => "prismatic",
        }
    }
}

/// Where a joint's value comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ValueSource {
    Fixed,
    /// Entry of the actuated joint vector.
    Actuated(usize),
    /// `multiplier · q[actuated] + offset` (mimic chains composed).
    Mimic {
        actuated: usize,
        multiplier: f64,
        offset: f64,
    },
}

/// A `<mimic>` element as written.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfMimic {
    /// The joint it follows.
    pub joint: String,
    /// Factor (default 1).
    pub multiplier: f64,
    /// Offset (rad or m, default 0).
    pub offset: f64,
}

/// One joint of the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfJoint {
    /// Its name.
    pub name: String,
    /// How it moves.
    pub kind: UrdfJointKind,
    /// Index of the parent link in [`UrdfRobot::links`].
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// Child frame in the parent frame at value 0.
    pub origin: Isometry3<f64>,
    /// Unit axis in the child frame (for fixed joints: whatever the file says, unused).
    pub axis: Unit<Vector3<f64>>,
    /// Lower limit (rad or m; −∞ for continuous joints).
    pub lower: f64,
    /// Upper limit (rad or m; +∞ for continuous joints).
    pub upper: f64,
    /// The mimic element, if any.
    pub mimic: Option<UrdfMimic>,
    source: ValueSource,
}

impl UrdfJoint {
    /// The child frame in the parent frame at joint value `value`.
    #[inline]
    pub fn transform(&self, value: f64) -> Isometry3<f64> {
        match self.kind {
            UrdfJointKind::Fixed => self.origin,
            UrdfJointKind::Revolute | UrdfJointKind::Continuous => {
                self.origin * UnitQuaternion::from_axis_angle(&self.axis, value)
            }
            UrdfJointKind::Prismatic => {
                self.origin * Translation3::from(self.axis.into_inner() * value)
            }
        }
    }

    /// The joint as a [`Joint`] record (name, kind, limits) for checks and messages; `None` for fixed joints.
    pub fn as_joint(&self) -> Option<Joint> {
        let kind = match self.kind {
            UrdfJointKind::Fixed => return None,
            UrdfJointKind::Prismatic => JointKind::Prismatic,
            UrdfJointKind::Revolute | UrdfJointKind::Continuous => JointKind::Revolute,
        };
        Some(Joint {
            name: self.name.clone(),
            kind,
            lower: self.lower,
            upper: self.upper,
        })
    }
}

/// A visual shape of a link, in metres.
#[derive(Debug, Clone, PartialEq)]
pub enum UrdfGeometry {
    /// A box centred on the visual origin.
    Box {
        /// Full side lengths (m).
        size_m: Vector3<f64>,
    },
    /// A cylinder along z, centred on the visual origin.
    Cylinder {
        /// Radius (m).
        radius_m: f64,
        /// Length (m).
        length_m: f64,
    },
    /// A capsule along z (cylinder of `length_m` plus two half spheres), centred on the visual origin.
    Capsule {
        /// Radius (m).
        radius_m: f64,
        /// Length of the cylindrical part (m).
        length_m: f64,
    },
    /// A sphere centred on the visual origin.
    Sphere {
        /// Radius (m).
        radius_m: f64,
    },
    /// A mesh file (STL, OBJ, DAE) as written in the URDF (`package://…`, `file://…`, absolute or relative).
    Mesh {
        /// The file name as written.
        filename: String,
        /// Per-axis scale (mesh units → m).
        scale: Vector3<f64>,
    },
}

/// One `<visual>` of a link.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfVisual {
    /// Its name, if the file gives one.
    pub name: Option<String>,
    /// The geometry's frame in the link frame.
    pub origin: Isometry3<f64>,
    /// The shape.
    pub geometry: UrdfGeometry,
}

/// One link of the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfLink {
    /// Its name.
    pub name: String,
    /// The joint whose child it is (`None` for the root).
    pub parent_joint: Option<usize>,
    /// Its visual geometry.
    pub visuals: Vec<UrdfVisual>,
}

/// A robot read from a URDF file: links, joints, and the order to evaluate them in.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfRobot {
    /// The `<robot name>`.
    pub name: String,
    /// The file (or the name given to [`UrdfRobot::from_urdf_str`]), for messages.
    pub source: String,
    /// The folder relative mesh paths are resolved against (the file's folder).
    pub base_dir: PathBuf,
    links: Vec<UrdfLink>,
    joints: Vec<UrdfJoint>,
    /// Joint indices from the root outwards (every joint after its parent link's joint).
    order: Vec<usize>,
    /// Joint indices of the actuated joints, in file order: the joint vector's order.
    actuated: Vec<usize>,
    root: usize,
}

/// Largest translation accepted in an origin (m): anything beyond is a unit mistake, not a robot.
const MAX_OFFSET_M: f64 = 1.0e3;

impl UrdfRobot {
    /// Reads and checks a URDF file; relative mesh paths will resolve against its folder.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
        let base = path
            .parent()
            .unwrap_or_else(|| Path::new("."))
            .to_path_buf();
        Self::from_urdf_str(&text, &path.display().to_string(), base)
    }

    /// Parses and checks URDF text; `source` names it in messages, `base_dir` is where relative meshes live.
    pub fn from_urdf_str(text: &str, source: &str, base_dir: PathBuf) -> Result<Self> {
        let parsed = contain_panic(|| urdf_rs::read_from_string(text))
            .map_err(|panic| {
                KinematicsError::parse(source, format!("the URDF parser failed: {panic}"))
            })?
            .map_err(|e| KinematicsError::parse(source, format!("not a valid URDF: {e}")))?;
        Self::from_parsed(&parsed, source, base_dir)
    }

    fn from_parsed(robot: &urdf_rs::Robot, source: &str, base_dir: PathBuf) -> Result<Self> {
        let err = |what: String| KinematicsError::invalid(source, what);
        if robot.links.is_empty() {
            return Err(err("the robot has no <link>".into()));
        }
        let mut link_index = HashMap::new();
        let mut links = Vec::with_capacity(robot.links.len());
        for (i, l) in robot.links.iter().enumerate() {
            if link_index.insert(l.name.clone(), i).is_some() {
                return Err(err(format!("link {:?} is defined twice", l.name)));
            }
            let visuals = l
                .visual
                .iter()
                .enumerate()
                .map(|(k, v)| visual(v, &format!("link {:?} visual {}", l.name, k + 1)))
                .collect::<std::result::Result<Vec<_>, String>>()
                .map_err(err)?;
            links.push(UrdfLink {
                name: l.name.clone(),
                parent_joint: None,
                visuals,
            });
        }
        let mut joint_index = HashMap::new();
        let mut joints = Vec::with_capacity(robot.joints.len());
        for (j, uj) in robot.joints.iter().enumerate() {
            let at = format!("joint {:?}", uj.name);
            if joint_index.insert(uj.name.clone(), j).is_some() {
                return Err(err(format!("{at} is defined twice")));
            }
            let kind = match uj.joint_type {
                urdf_rs::JointType::Fixed => UrdfJointKind::Fixed,
                urdf_rs::JointType::Revolute => UrdfJointKind::Revolute,
                urdf_rs::JointType::Continuous => UrdfJointKind::Continuous,
                urdf_rs::JointType::Prismatic => UrdfJointKind::Prismatic,
                ref other => {
                    return Err(err(format!(
                        "{at} has type {}: expected revolute, continuous, prismatic or fixed (a {} joint has no \
                         single joint value)",
                        format!("{other:?}").to_lowercase(),
                        format!("{other:?}").to_lowercase()
                    )))
                }
            };
            let link_of = |name: &str, role: &str| {
                link_index
                    .get(name)
                    .copied()
                    .ok_or_else(|| err(format!("{at}: its {role} link {name:?} is not defined")))
            };
            let parent = link_of(&uj.parent.link, "parent")?;
            let child = link_of(&uj.child.link, "child")?;
            if parent == child {
                return Err(err(format!(
                    "{at}: link {:?} is its own parent",
                    uj.child.link
                )));
            }
            if let Some(other) = links[child].parent_joint {
                return Err(err(format!(
                    "link {:?} is the child of two joints ({:?} and {:?}): a URDF is a tree",
                    uj.child.link,
                    joints_name(&joints, other),
                    uj.name
                )));
            }
            links[child].parent_joint = Some(j);
            let origin = pose(&uj.origin, &at).map_err(err)?;
            let axis_v = Vector3::from(uj.axis.xyz.0);
            if !axis_v.iter().all(|c| c.is_finite()) {
                return Err(err(format!("{at}: axis {axis_v:?} is not finite")));
            }
            let axis = match Unit::try_new(axis_v, 1e-9) {
                Some(a) => a,
                None if kind == UrdfJointKind::Fixed => Vector3::x_axis(),
                None => return Err(err(format!("{at}: axis {axis_v:?} has no direction"))),
            };
            let (lower, upper) = match kind {
                UrdfJointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                UrdfJointKind::Fixed => (0.0, 0.0),
                _ => {
                    let (lo, hi) = (uj.limit.lower, uj.limit.upper);
                    if lo.is_nan() || hi.is_nan() {
                        return Err(err(format!(
                            "{at}: limit lower={lo} upper={hi} is not a number"
                        )));
                    }
                    if lo > hi {
                        return Err(err(format!("{at}: limit lower={lo} is above upper={hi}")));
                    }
                    (lo, hi)
                }
            };
            let mimic = match &uj.mimic {
                None => None,
                Some(m) => {
                    let multiplier = m.multiplier.unwrap_or(1.0);
                    let offset = m.offset.unwrap_or(0.0);
                    if !(multiplier.is_finite() && offset.is_finite()) {
                        return Err(err(format!(
                            "{at}: mimic multiplier={multiplier} offset={offset} must be finite"
                        )));
                    }
                    if kind == UrdfJointKind::Fixed {
                        return Err(err(format!(
                            "{at}: a fixed joint cannot mimic {:?}",
                            m.joint
                        )));
                    }
                    Some(UrdfMimic {
                        joint: m.joint.clone(),
                        multiplier,
                        offset,
                    })
                }
            };
            joints.push(UrdfJoint {
                name: uj.name.clone(),
                kind,
                parent,
                child,
                origin,
                axis,
                lower,
                upper,
                mimic,
                source: ValueSource::Fixed,
            });
        }

        // One root, everything reachable from it.
        let roots: Vec<usize> = (0..links.len())
            .filter(|&i| links[i].parent_joint.is_none())
            .collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => {
                return Err(err(
                    "every link is the child of a joint: the joints form a cycle (a URDF is a tree with one root link)"
                        .into(),
                ))
            }
            many => {
                return Err(err(format!(
                    "{} root links ({}): a URDF is one tree; connect them with joints",
                    many.len(),
                    many.iter()
                        .map(|&i| format!("{:?}", links[i].name))
                        .collect::<Vec<_>>()
                        .join(", ")
                )))
            }
        };
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
        for (j, joint) in joints.iter().enumerate() {
            children[joint.parent].push(j);
        }
        let mut order = Vec::with_capacity(joints.len());
        let mut stack = vec![root];
        let mut reached = vec![false; links.len()];
        reached[root] = true;
        while let Some(l) = stack.pop() {
            for &j in children[l].iter().rev() {
                let c = joints[j].child;
                if !reached[c] {
                    reached[c] = true;
                    order.push(j);
                    stack.push(c);
                }
            }
        }
        if let Some(lost) = (0..links.len()).find(|&i| !reached[i]) {
            return Err(err(format!(
                "link {:?} is not connected to the root link {:?}: its joints form a cycle",
                links[lost].name, links[root].name
            )));
        }

        // Joint values: actuated joints in file order, mimics resolved to them.
        let actuated: Vec<usize> = (0..joints.len())
            .filter(|&j| joints[j].kind != UrdfJointKind::Fixed && joints[j].mimic.is_none())
            .collect();
        for (a, &j) in actuated.iter().enumerate() {
            joints[j].source = ValueSource::Actuated(a);
        }
        for j in 0..joints.len() {
            if joints[j].mimic.is_none() {
                continue;
            }
            let (mut multiplier, mut offset) = (1.0, 0.0);
            let mut cur = j;
            let mut hops = 0;
            let actuated_index = loop {
                let Some(m) = &joints[cur].mimic else {
                    break actuated.iter().position(|&a| a == cur);
                };
                let Some(&next) = joint_index.get(&m.joint) else {
                    return Err(err(format!(
                        "joint {:?} mimics {:?}, which is not defined",
                        joints[cur].name, m.joint
                    )));
                };
                offset += multiplier * m.offset;
                multiplier *= m.multiplier;
                cur = next;
                hops += 1;
                if hops > joints.len() {
                    return Err(err(format!(
                        "joint {:?}: its mimic elements form a cycle",
                        joints[j].name
                    )));
                }
            };
            let Some(actuated) = actuated_index else {
                return Err(err(format!(
                    "joint {:?} mimics the fixed joint {:?}",
                    joints[j].name, joints[cur].name
                )));
            };
            joints[j].source = ValueSource::Mimic {
                actuated,
                multiplier,
                offset,
            };
        }
        Ok(Self {
            name: robot.name.clone(),
            source: source.to_string(),
            base_dir,
            links,
            joints,
            order,
            actuated,
            root,
        })
    }

    /// The links, in file order.
    pub fn links(&self) -> &[UrdfLink] {
        &self.links
    }

    /// The joints, in file order.
    pub fn joints(&self) -> &[UrdfJoint] {
        &self.joints
    }

    /// Index of the root link.
    pub fn root(&self) -> usize {
        self.root
    }

    /// Index of the link called `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of the joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The link called `name`, or an error listing the links there are.
    pub fn require_link(&self, name: &str) -> Result<usize> {
        self.link_index(name).ok_or_else(|| {
            KinematicsError::invalid(
                &self.source,
                format!(
                    "no link {name:?}; the links are {}",
                    self.links
                        .iter()
                        .map(|l| l.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })
    }

    /// Joint indices of the actuated joints: the joint vector's order.
    pub fn actuated(&self) -> &[usize] {
        &self.actuated
    }

    /// Names of the actuated joints, in the joint vector's order.
    pub fn actuated_names(&self) -> Vec<&str> {
        self.actuated
            .iter()
            .map(|&j| self.joints[j].name.as_str())
            .collect()
    }

    /// Position of joint `joint` in the joint vector, if it is actuated.
    pub fn actuated_position(&self, joint: usize) -> Option<usize> {
        match self.joints.get(joint)?.source {
            ValueSource::Actuated(a) => Some(a),
            _ => None,
        }
    }

    /// The value of joint `joint` for the actuated joint vector `q` (0 for fixed joints).
    pub fn joint_value(&self, joint: usize, q: &[f64]) -> f64 {
        self.joint_value_with(joint, &|a| q[a])
    }

    /// [`UrdfRobot::joint_value`] with actuated joint `a`'s value given by `actuated(a)`.
    #[inline]
    fn joint_value_with(&self, joint: usize, actuated: &impl Fn(usize) -> f64) -> f64 {
        match self.joints[joint].source {
            ValueSource::Fixed => 0.0,
            ValueSource::Actuated(a) => actuated(a),
            ValueSource::Mimic {
                actuated: a,
                multiplier,
                offset,
            } => multiplier * actuated(a) + offset,
        }
    }

    /// Checks an actuated joint vector: count, finiteness and (unless allowed) limits. `location(Some(i))` names
    /// where value `i` came from, `location(None)` the vector.
    pub fn check_q(
        &self,
        q: &[f64],
        allow_out_of_limits: bool,
        location: &dyn Fn(Option<usize>) -> String,
    ) -> Result<()> {
        if q.len() != self.actuated.len() {
            return Err(KinematicsError::JointCount {
                location: location(None),
                arm: format!(
                    "URDF robot {:?} ({})",
                    self.name,
                    self.actuated_names().join(", ")
                ),
                expected: self.actuated.len().to_string(),
                got: q.len(),
            });
        }
        let joints: Vec<Joint> = self
            .actuated
            .iter()
            .filter_map(|&j| self.joints[j].as_joint())
            .collect();
        crate::dh::check_values(joints.iter(), q, allow_out_of_limits, location)
    }

    /// An actuated joint vector from `(name, value)` pairs: every actuated joint must be named once; a name may
    /// also be an alias given by `alias` (e.g. the dVRK's joint names).
    pub fn q_from_names(&self, values: &[(String, f64)]) -> Result<Vec<f64>> {
        let mut q = vec![f64::NAN; self.actuated.len()];
        for (name, value) in values {
            let Some(j) = self.joint_index(name) else {
                return Err(KinematicsError::invalid(
                    &self.source,
                    format!(
                        "no joint {name:?}; the actuated joints are {}",
                        self.actuated_names().join(", ")
                    ),
                ));
            };
            let Some(a) = self.actuated_position(j) else {
                return Err(KinematicsError::invalid(
                    &self.source,
                    format!(
                        "joint {name:?} is not actuated (fixed or a mimic); the actuated joints are {}",
                        self.actuated_names().join(", ")
                    ),
                ));
            };
            if !q[a].is_nan() {
                return Err(KinematicsError::invalid(
                    &self.source,
                    format!("joint {name:?} is given twice"),
                ));
            }
            q[a] = *value;
        }
        if let Some(a) = q.iter().position(|v| v.is_nan()) {
            return Err(KinematicsError::invalid(
                &self.source,
                format!(
                    "joint {:?} has no value; give every actuated joint: {}",
                    self.joints[self.actuated[a]].name,
                    self.actuated_names().join(", ")
                ),
            ));
        }
        Ok(q)
    }

    /// The pose of every link in the root frame (indexed like [`UrdfRobot::links`]) for the actuated joint
    /// vector `q`, into a caller-owned buffer.
    pub fn link_poses_into(&self, q: &[f64], out: &mut Vec<Isometry3<f64>>) -> Result<()> {
        if q.len() != self.actuated.len() {
            return Err(KinematicsError::JointCount {
                location: "URDF forward kinematics".into(),
                arm: format!("URDF robot {:?}", self.name),
                expected: self.actuated.len().to_string(),
                got: q.len(),
            });
        }
        self.link_poses_with(&|a| q[a], out);
        Ok(())
    }

    /// [`UrdfRobot::link_poses_into`] with actuated joint `a`'s value given by `actuated(a)` (`a` below
    /// `actuated().len()`), so a caller that maps its own joint vector needs no intermediate one.
    pub fn link_poses_with(&self, actuated: &impl Fn(usize) -> f64, out: &mut Vec<Isometry3<f64>>) {
        out.clear();
        out.resize(self.links.len(), Isometry3::identity());
        for &j in &self.order {
            let joint = &self.joints[j];
            out[joint.child] =
                out[joint.parent] * joint.transform(self.joint_value_with(j, actuated));
        }
    }

    /// The pose of link `link` in the root frame for the actuated joint vector `q`.
    pub fn link_pose(&self, q: &[f64], link: usize) -> Result<Isometry3<f64>> {
        let mut poses = Vec::new();
        self.link_poses_into(q, &mut poses)?;
        poses.get(link).copied().ok_or_else(|| {
            KinematicsError::invalid(&self.source, format!("link index {link} out of range"))
        })
    }

    /// The joints from the root to `link` (root side first).
    pub fn path_to(&self, link: usize) -> Vec<usize> {
        let mut path = Vec::new();
        let mut cur = link;
        while let Some(j) = self.links[cur].parent_joint {
            path.push(j);
            cur = self.joints[j].parent;
        }
        path.reverse();
        path
    }
}

fn joints_name(joints: &[UrdfJoint], j: usize) -> &str {
    joints.get(j).map_or("?", |j| j.name.as_str())
}

fn pose(p: &urdf_rs::Pose, at: &str) -> std::result::Result<Isometry3<f64>, String> {
    let xyz = Vector3::from(p.xyz.0);
    let [roll, pitch, yaw] = p.rpy.0;
    if !(xyz.iter().all(|v| v.is_finite()) && [roll, pitch, yaw].iter().all(|v| v.is_finite())) {
        return Err(format!(
            "{at}: origin xyz={:?} rpy={:?} is not finite",
            p.xyz.0, p.rpy.0
        ));
    }
    if xyz.amax() > MAX_OFFSET_M {
        return Err(format!(
            "{at}: origin xyz={:?} is more than {MAX_OFFSET_M} m away (URDF lengths are metres)",
            p.xyz.0
        ));
    }
    Ok(Isometry3::from_parts(
        Translation3::from(xyz),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    ))
}

fn visual(v: &urdf_rs::Visual, at: &str) -> std::result::Result<UrdfVisual, String> {
    let origin = pose(&v.origin, at)?;
    let positive = |what: &str, x: f64| {
        if x.is_finite() && x > 0.0 && x <= MAX_OFFSET_M {
            Ok(x)
        } else {
            Err(format!(
                "{at}: {what} {x} must be a positive length of at most {MAX_OFFSET_M} m"
            ))
        }
    };
    let geometry = match &v.geometry {
        urdf_rs::Geometry::Box { size } => {
            let s = size.0;
            for x in s {
                positive("box size", x)?;
            }
            UrdfGeometry::Box {
                size_m: Vector3::from(s),
            }
        }
        urdf_rs::Geometry::Cylinder { radius, length } => UrdfGeometry::Cylinder {
            radius_m: positive("cylinder radius", *radius)?,
            length_m: positive("cylinder length", *length)?,
        },
        urdf_rs::Geometry::Capsule { radius, length } => UrdfGeometry::Capsule {
            radius_m: positive("capsule radius", *radius)?,
            length_m: positive("capsule length", *length)?,
        },
        urdf_rs::Geometry::Sphere { radius } => UrdfGeometry::Sphere {
            radius_m: positive("sphere radius", *radius)?,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let scale = Vector3::from(scale.map_or([1.0; 3], |s| s.0));
            if scale
                .iter()
                .any(|s| !(s.is_finite() && s.abs() >= 1e-6 && s.abs() <= 1e3))
            {
                return Err(format!(
                    "{at}: mesh {filename:?} scale {:?}: expected finite factors between 1e-6 and 1e3 in size",
                    scale.as_slice()
                ));
            }
            if filename.trim().is_empty() {
                return Err(format!("{at}: mesh has an empty filename"));
            }
            UrdfGeometry::Mesh {
                filename: filename.clone(),
                scale,
            }
        }
    };
    Ok(UrdfVisual {
        name: v.name.clone(),
        origin,
        geometry,
    })
}

/// Resolves a URDF mesh file name to a path: `package://PKG/rest` → `package_root/PKG/rest` (the folder that holds
/// the ROS packages; without one, the URDF's folder and its parents are tried for `PKG/rest`, then `rest`),
/// `file:///abs` → `/abs`, an absolute path as is, anything else relative to the URDF's folder.
pub fn resolve_mesh_path(
    filename: &str,
    base_dir: &Path,
    package_root: Option<&Path>,
) -> std::result::Result<PathBuf, String> {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (package, inner) = rest
            .split_once('/')
            .ok_or_else(|| format!("{filename:?}: expected package://PACKAGE/path/to/mesh"))?;
        if let Some(root) = package_root {
            return Ok(root.join(package).join(inner));
        }
        for dir in base_dir.ancestors() {
            let candidate = dir.join(package).join(inner);
            if candidate.is_file() {
                return Ok(candidate);
            }
            if dir.file_name().is_some_and(|n| n == package) {
                let candidate = dir.join(inner);
                if candidate.is_file() {
                    return Ok(candidate);
                }
            }
        }
        let here = base_dir.join(inner);
        if here.is_file() {
            return Ok(here);
        }
        return Err(format!(
            "{filename:?}: package {package:?} not found next to the URDF; pass --package-root DIR (the folder \
             that holds {package}/)"
        ));
    }
    if let Some(abs) = filename.strip_prefix("file://") {
        return Ok(PathBuf::from(abs));
    }
    let p = Path::new(filename);
    Ok(if p.is_absolute() {
        p.to_path_buf()
    } else {
        base_dir.join(p)
    })
}
