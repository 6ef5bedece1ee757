//! Recorded joint values: the [`KinematicSource`] trait, per-arm [`JointTrajectory`] and a multi-arm
//! [`Recording`] that every reader produces.

use std::collections::BTreeMap;

use crate::arm::ArmKinematics;
use crate::dh::SerialChain;
use crate::error::{KinematicsError, Result};

/// What kind of arm a trajectory belongs to: decides how many joint values a step holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ArmKind {
    /// Patient-side manipulator: 6 joints, optionally the jaw as 7th value.
    Psm,
    /// Endoscope camera manipulator: 4 joints.
    Ecm,
}

/// The dVRK's PSM joint names, in its order (the jaw last): `measured_js` names of dVRK 2.x, and the names
/// [`crate::urdf_arm::DvrkJointMap`] maps onto a URDF's joints.
pub const DVRK_PSM_JOINTS: [&str; 7] = [
    "outer_yaw",
    "outer_pitch",
    "outer_insertion",
    "outer_roll",
    "outer_wrist_pitch",
    "outer_wrist_yaw",
    "jaw",
];

impl ArmKind {
    /// The accepted numbers of values per time step.
    pub fn accepted_counts(self) -> &'static [usize] {
        match self {
            Self::Psm => &[6, 7],
            Self::Ecm => &[4],
        }
    }

    /// The accepted counts in words.
    pub fn accepted_in_words(self) -> &'static str {
        match self {
            Self::Psm => "6 or 7 (6 joints, then the jaw)",
            Self::Ecm => "4",
        }
    }

    /// The arm kind of an arm name: `PSM1`, `psm2`, `ECM`, …
    pub fn of_arm_name(name: &str) -> Option<Self> {
        let upper = name.to_ascii_uppercase();
        if upper.starts_with("PSM") {
            Some(Self::Psm)
        } else if upper.starts_with("ECM") {
            Some(Self::Ecm)
        } else {
            None
        }
    }

    /// The default joint names (dVRK 2.x `measured_js` names; the PSM's jaw last).
    pub fn joint_names(self) -> &'static [&'static str] {
        match self {
            Self::Psm => &DVRK_PSM_JOINTS,
            Self::Ecm => &["yaw", "pitch", "insertion", "roll"],
        }
    }
}

impl std::fmt::Display for ArmKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Psm => "PSM",
            Self::Ecm => "ECM",
        })
    }
}

/// Where one recorded value came from, for error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ValueOrigin {
    /// 1-based line in the source file (a message index for bags).
    pub line: u32,
    /// 1-based column (field index).
    pub column: u32,
}

/// One arm's joint values over time: `steps × joints`, row-major, in rad and m.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTrajectory {
    /// What kind of arm.
    pub kind: ArmKind,
    /// Joint names, one per column.
    pub joint_names: Vec<String>,
    /// Time of each step in seconds, when the source has it.
    pub time_s: Option<Vec<f64>>,
    /// The file (or other source) the values came from.
    pub source: String,
    positions: Vec<f64>,
    num_joints: usize,
    origins: Option<Vec<ValueOrigin>>,
}

impl JointTrajectory {
    /// A trajectory from row-major `steps × num_joints` values. Fails when the count is not accepted for `kind`
    /// or the values do not fill whole rows.
    pub fn new(
        kind: ArmKind,
        source: impl Into<String>,
        num_joints: usize,
        positions: Vec<f64>,
        time_s: Option<Vec<f64>>,
    ) -> Result<Self> {
        let source = source.into();
        if !kind.accepted_counts().contains(&num_joints) {
            return Err(KinematicsError::JointCount {
                location: source,
                arm: kind.to_string(),
                expected: kind.accepted_in_words().into(),
                got: num_joints,
            });
        }
        if positions.len() % num_joints != 0 {
            return Err(KinematicsError::parse(
                source,
                format!(
                    "{} values do not fill rows of {num_joints} joints",
                    positions.len()
                ),
            ));
        }
        let steps = positions.len() / num_joints;
        if let Some(t) = &time_s {
            if t.len() != steps {
                return Err(KinematicsError::parse(
                    source,
                    format!("{} time stamps for {steps} time steps", t.len()),
                ));
            }
        }
        let names = kind
            .joint_names()
            .iter()
            .take(num_joints)
            .map(|s| s.to_string())
            .collect();
        Ok(Self {
            kind,
            joint_names: names,
            time_s,
            source,
            positions,
            num_joints,
            origins: None,
        })
    }

    /// Attaches the origin (line, column) of every value, same order as the positions.
    pub fn with_origins(mut self, origins: Vec<ValueOrigin>) -> Self {
        if origins.len() == self.positions.len() {
            self.origins = Some(origins);
        }
        self
    }

    /// Number of time steps.
    pub fn num_steps(&self) -> usize {
        self.positions.len() / self.num_joints
    }

    /// Number of values per step.
    pub fn num_joints(&self) -> usize {
        self.num_joints
    }

    /// The values at `step`.
    pub fn step(&self, step: usize) -> Option<&[f64]> {
        let n = self.num_joints;
        self.positions.get(step * n..(step + 1) * n)
    }

    /// All values, row-major.
    pub fn positions(&self) -> &[f64] {
        &self.positions
    }

    /// `file:line:column` of value `joint` at `step` when known, else `file: step S, joint J`.
    pub fn location(&self, step: usize, joint: usize) -> String {
        match self
            .origins
            .as_ref()
            .and_then(|o| o.get(step * self.num_joints + joint))
        {
            Some(o) => format!("{}:{}:{}", self.source, o.line, o.column),
            None => format!(
                "{}: time step {}, joint {}",
                self.source,
                step + 1,
                joint + 1
            ),
        }
    }

    /// Checks every step: finite values and (unless `allow_out_of_limits`) joint limits of `psm`.
    pub fn check_psm(&self, psm: &dyn ArmKinematics, allow_out_of_limits: bool) -> Result<()> {
        for s in 0..self.num_steps() {
            let q = self.step(s).unwrap_or_default();
            psm.check_joints(q, allow_out_of_limits, &|j| {
                self.location(s, j.unwrap_or(0))
            })?;
        }
        Ok(())
    }

    /// Checks every step against a chain (the ECM): count, finite values, limits.
    pub fn check_chain(&self, chain: &SerialChain, allow_out_of_limits: bool) -> Result<()> {
        if self.num_joints != chain.dof() {
            return Err(KinematicsError::JointCount {
                location: self.source.clone(),
                arm: chain.name.clone(),
                expected: chain.dof().to_string(),
                got: self.num_joints,
            });
        }
        for s in 0..self.num_steps() {
            let q = self.step(s).unwrap_or_default();
            chain.check_joints(q, allow_out_of_limits, &|j| {
                self.location(s, j.unwrap_or(0))
            })?;
        }
        Ok(())
    }
}

/// Recorded joint values of the arms of one run, by time step.
///
/// Object-safe, so pipelines hold `Box<dyn KinematicSource>`.
pub trait KinematicSource {
    /// Number of time steps.
    fn num_steps(&self) -> usize;
    /// The arms recorded (`PSM1`, `PSM2`, `ECM`, …), sorted.
    fn arm_names(&self) -> Vec<String>;
    /// The joint values of `arm` at `step` (PSM: 6 joints and optionally the jaw; ECM: 4), or `None` if the arm
    /// is not recorded or the step is past the end.
    fn joints(&self, arm: &str, step: usize) -> Option<&[f64]>;
    /// The time of `step` in seconds, when known.
    fn time_s(&self, _step: usize) -> Option<f64> {
        None
    }
}

/// Several arms' trajectories with the same number of steps: what readers return.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    arms: BTreeMap<String, JointTrajectory>,
}

impl Recording {
    /// An empty recording.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `arm`'s trajectory. Fails when its step count differs from the arms already there.
    pub fn insert(&mut self, arm: impl Into<String>, trajectory: JointTrajectory) -> Result<()> {
        let arm = arm.into();
        if let Some((other, t)) = self.arms.iter().next() {
            if t.num_steps() != trajectory.num_steps() {
                return Err(KinematicsError::parse(
                    trajectory.source.clone(),
                    format!(
                        "{arm} has {} time steps but {other} ({}) has {}",
                        trajectory.num_steps(),
                        t.source,
                        t.num_steps()
                    ),
                ));
            }
        }
        self.arms.insert(arm, trajectory);
        Ok(())
    }

    /// The trajectory of `arm`.
    pub fn arm(&self, arm: &str) -> Option<&JointTrajectory> {
        self.arms.get(arm)
    }

    /// All arms with their trajectories, sorted by name.
    pub fn arms(&self) -> impl Iterator<Item = (&str, &JointTrajectory)> {
        self.arms.iter().map(|(k, v)| (k.as_str(), v))
    }
}

impl KinematicSource for Recording {
    fn num_steps(&self) -> usize {
        self.arms
            .values()
            .next()
            .map_or(0, JointTrajectory::num_steps)
    }

    fn arm_names(&self) -> Vec<String> {
        self.arms.keys().cloned().collect()
    }

    fn joints(&self, arm: &str, step: usize) -> Option<&[f64]> {
        self.arms.get(arm)?.step(step)
    }

    fn time_s(&self, step: usize) -> Option<f64> {
        self.arms
            .values()
            .find_map(|t| t.time_s.as_ref()?.get(step).copied())
    }
}

impl<S: KinematicSource + ?Sized> KinematicSource for Box<S> {
    fn num_steps(&self) -> usize {
        (**self).num_steps()
    }
    fn arm_names(&self) -> Vec<String> {
        (**self).arm_names()
    }
    fn joints(&self, arm: &str, step: usize) -> Option<&[f64]> {
        (**self).joints(arm, step)
    }
    fn time_s(&self, step: usize) -> Option<f64> {
        (**self).time_s(step)
    }
}
