//! What a renderer draws: tools with their frames in the OpenCV camera frame, and the helper that builds them
//! from a rig, a PSM model and joint values (used by the CLI and the synthetic-dataset generator).

use std::collections::BTreeMap;
use std::sync::Arc;

use kinseg_kinematics::{ArmKind, ArmKinematics, KinematicSource, KinematicsError, PsmFrames, Rig};
use nalgebra::Isometry3;

use crate::camera::{Camera, StereoView};
use crate::error::Result;
use crate::geometry::{AttachFrame, ToolModel};

/// One tool in the scene.
#[derive(Debug, Clone)]
pub struct SceneTool {
    /// Its geometry.
    pub model: Arc<ToolModel>,
    /// Its frames **in the OpenCV camera frame** (x right, y down, z forward): `links[k − 1]` is frame `k` (DH
    /// frame `k`, or URDF link `k − 1` in file order), `blades` the jaw blades. `tip` (`measured_cp`) is not drawn.
    pub frames: PsmFrames,
}

impl SceneTool {
    /// The pose of `frame` in the camera frame, if the tool has it.
    pub fn frame(&self, frame: AttachFrame) -> Option<&Isometry3<f64>> {
        match frame {
            AttachFrame::Link(k) => self.frames.links.get(usize::from(k).checked_sub(1)?),
            AttachFrame::Blade(k) => self.frames.blades.get(usize::from(k).checked_sub(1)?),
        }
    }
}

/// Tools to draw; reuse one across frames with [`SceneBuilder::build_into`].
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// The tools, drawn in this order (later tools win depth ties).
    pub tools: Vec<SceneTool>,
}

/// Joint vectors up to this length get their mount's joint offsets in a stack buffer (longer ones, only URDF arms
/// with many joints, in a heap copy).
const OFFSET_BUFFER_LEN: usize = 16;

/// The arm name whose joint values move the camera in [`SceneBuilder::build_step_into`].
pub const ECM_ARM: &str = "ECM";

/// The PSMs of `source` (arm names of kind [`ArmKind::Psm`]: `PSM1`, `psm2`, …), in the source's order.
pub fn psm_arms(source: &dyn KinematicSource) -> Vec<String> {
    source
        .arm_names()
        .into_iter()
        .filter(|a| ArmKind::of_arm_name(a) == Some(ArmKind::Psm))
        .collect()
}

/// Builds scenes from joint values: PSM forward kinematics, the rig's arm placement (in the OpenCV camera frame,
/// flipped once by [`Rig::psm_base_in_camera_cv`]) and the stereo view.
#[derive(Debug, Clone)]
pub struct SceneBuilder {
    /// Arm bases and camera.
    pub rig: Rig,
    /// The PSM's kinematics with its instrument: the DH chain ([`kinseg_kinematics::Psm`]) or a URDF arm
    /// ([`kinseg_kinematics::UrdfArm`]).
    pub arm: Arc<dyn ArmKinematics>,
    /// The geometry drawn for every arm without an entry in `arm_models`.
    pub model: Arc<ToolModel>,
    /// Per-arm geometry overrides (`"PSM2"` → another instrument).
    pub arm_models: BTreeMap<String, Arc<ToolModel>>,
    /// Left camera frame → the rendered view's frame (identity for the left view).
    pub view_from_left: Isometry3<f64>,
}

impl SceneBuilder {
    /// A builder for the left view; `arm` is a [`kinseg_kinematics::Psm`], a [`kinseg_kinematics::UrdfArm`] or any
    /// other [`ArmKinematics`].
    pub fn new(rig: Rig, arm: impl ArmKinematics + 'static, model: Arc<ToolModel>) -> Self {
        Self::with_arm(rig, Arc::new(arm), model)
    }

    /// [`SceneBuilder::new`] for an arm already shared (several builders, threads).
    pub fn with_arm(rig: Rig, arm: Arc<dyn ArmKinematics>, model: Arc<ToolModel>) -> Self {
        Self {
            rig,
            arm,
            model,
            arm_models: BTreeMap::new(),
            view_from_left: Isometry3::identity(),
        }
    }

    /// Renders `view` of `camera`'s stereo pair (the right view needs `camera.baseline_m`).
    pub fn with_view(mut self, camera: &Camera, view: StereoView) -> Result<Self> {
        self.view_from_left = camera.view_from_left(view)?;
        Ok(self)
    }

    /// Checks that the rig places every arm in `arms` (`PSM1`, …), with the rig's own error naming what it has.
    pub fn check_arms<'a>(&self, arms: impl IntoIterator<Item = &'a str>) -> Result<()> {
        for arm in arms {
            self.rig.psm_base_in_camera_cv(arm, None)?;
        }
        Ok(())
    }

    /// The scene for one time step: `arms` pairs arm names with joint vectors (6 values, or 7 with the jaw);
    /// `ecm_q` moves the camera (`None`: where the rig puts it).
    pub fn build(&self, arms: &[(&str, &[f64])], ecm_q: Option<&[f64; 4]>) -> Result<Scene> {
        let mut scene = Scene::default();
        self.build_into(arms, ecm_q, &mut scene)?;
        Ok(scene)
    }

    /// The scene of time step `step` of `source` into an existing scene: the tools of `arms` (in this order,
    /// see [`psm_arms`]) at their joint values of that step; the camera moved by the source's `ECM` arm when it
    /// has one (else where the rig puts it). Fails when an arm has no values at `step` or the ECM's are not 4.
    pub fn build_step_into(
        &self,
        source: &dyn KinematicSource,
        step: usize,
        arms: &[&str],
        scene: &mut Scene,
    ) -> Result<()> {
        let missing = |arm: &str| KinematicsError::Invalid {
            location: format!("{arm} at time step {}", step + 1),
            message: format!(
                "no joint values (the source has {} time steps of {})",
                source.num_steps(),
                source.arm_names().join(", ")
            ),
        };
        let mut qs: Vec<(&str, &[f64])> = Vec::with_capacity(arms.len());
        for &arm in arms {
            qs.push((arm, source.joints(arm, step).ok_or_else(|| missing(arm))?));
        }
        let ecm_q = match source.joints(ECM_ARM, step) {
            Some(q) => Some(
                <[f64; 4]>::try_from(q).map_err(|_| KinematicsError::Invalid {
                    location: format!("{ECM_ARM} at time step {}", step + 1),
                    message: format!("{} joint values, expected 4", q.len()),
                })?,
            ),
            None if source.arm_names().iter().any(|a| a == ECM_ARM) => {
                return Err(missing(ECM_ARM).into())
            }
            None => None,
        };
        self.build_into(&qs, ecm_q.as_ref(), scene)
    }

    /// [`SceneBuilder::build`] into an existing scene, reusing its buffers. Each arm's joint values get its
    /// mount's [`joint_offsets`](kinseg_kinematics::Mount::joint_offsets) added to the first `min(6, q.len())`
    /// of them before forward kinematics.
    pub fn build_into(
        &self,
        arms: &[(&str, &[f64])],
        ecm_q: Option<&[f64; 4]>,
        scene: &mut Scene,
    ) -> Result<()> {
        scene.tools.truncate(arms.len());
        for (i, (arm, q)) in arms.iter().enumerate() {
            let base = self.view_from_left * self.rig.psm_base_in_camera_cv(arm, ecm_q)?;
            let model = self.arm_models.get(*arm).unwrap_or(&self.model);
            if scene.tools.len() <= i {
                scene.tools.push(SceneTool {
                    model: Arc::clone(model),
                    frames: PsmFrames::default(),
                });
            } else if !Arc::ptr_eq(&scene.tools[i].model, model) {
                scene.tools[i].model = Arc::clone(model);
            }
            let frames = &mut scene.tools[i].frames;
            match self.rig.joint_offsets(arm) {
                Some(offsets) if offsets.iter().any(|&d| d != 0.0) => {
                    // The mount's joint-zero corrections on the first min(6, len) values; a stack copy for
                    // every arm up to OFFSET_BUFFER_LEN joints, a heap copy only beyond.
                    let mut stack = [0.0; OFFSET_BUFFER_LEN];
                    let mut heap = Vec::new();
                    let shifted: &mut [f64] = if q.len() <= OFFSET_BUFFER_LEN {
                        &mut stack[..q.len()]
                    } else {
                        heap.resize(q.len(), 0.0);
                        &mut heap
                    };
                    shifted.copy_from_slice(q);
                    for (v, d) in shifted.iter_mut().zip(offsets) {
                        *v += d;
                    }
                    self.arm.frames_into(shifted, frames)?;
                }
                // Zero offsets: the recorded values as they are (bit for bit, signed zeros included).
                _ => self.arm.frames_into(q, frames)?,
            }
            for link in &mut frames.links {
                *link = base * *link;
            }
            for blade in &mut frames.blades {
                *blade = base * *blade;
            }
            frames.tip = base * frames.tip;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinseg_kinematics::{Joint, Psm};

    /// An arm whose frames echo its joint values (`links[k].translation.x = q[k]`), to see what it was given.
    #[derive(Debug)]
    struct Echo;

    impl ArmKinematics for Echo {
        fn name(&self) -> &str {
            "echo"
        }
        fn dof(&self) -> usize {
            0
        }
        fn joint(&self, _index: usize) -> Option<&Joint> {
            None
        }
        fn tip(&self, _q: &[f64]) -> kinseg_kinematics::Result<Isometry3<f64>> {
            Ok(Isometry3::identity())
        }
        fn frames_into(&self, q: &[f64], out: &mut PsmFrames) -> kinseg_kinematics::Result<()> {
            out.links.clear();
            out.links
                .extend(q.iter().map(|&v| Isometry3::translation(v, 0.0, 0.0)));
            Ok(())
        }
        fn jaw_tip_m(&self) -> f64 {
            0.0
        }
    }

    const D: [f64; 6] = [0.01, -0.02, 0.003, 0.1, -0.05, 0.07];

    fn with_offsets(offsets: [f64; 6]) -> Rig {
        let mut rig = Rig::default();
        if let Some(m) = rig.arms.get_mut("PSM1") {
            m.joint_offsets = offsets;
        }
        rig
    }

    #[test]
    fn joint_offsets_render_as_the_zero_offset_rig_at_q_plus_d() {
        let model = Arc::new(ToolModel::large_needle_driver());
        let shifted = SceneBuilder::new(
            with_offsets(D),
            Psm::large_needle_driver(),
            Arc::clone(&model),
        );
        let plain = SceneBuilder::new(Rig::default(), Psm::large_needle_driver(), model);
        let q7 = [0.75, 0.02, 0.16, 0.3, -0.1, 0.2, 0.5];
        let mut q7d = q7;
        for (v, d) in q7d.iter_mut().zip(D) {
            *v += d; // the jaw (7th value) has no offset
        }
        let q2 = [-0.65, -0.05, 0.16, 0.0, 0.1, -0.1];
        let a = shifted
            .build(&[("PSM1", &q7[..]), ("PSM2", &q2[..])], None)
            .unwrap();
        let b = plain
            .build(&[("PSM1", &q7d[..]), ("PSM2", &q2[..])], None)
            .unwrap();
        assert_eq!(a.tools[0].frames, b.tools[0].frames);
        // PSM2 has no offsets: untouched.
        assert_eq!(a.tools[1].frames, b.tools[1].frames);
        // 6 values (no jaw) too, and the offsets really move the tool.
        let a6 = shifted.build(&[("PSM1", &q7[..6])], None).unwrap();
        let b6 = plain.build(&[("PSM1", &q7d[..6])], None).unwrap();
        assert_eq!(a6.tools[0].frames, b6.tools[0].frames);
        let c6 = plain.build(&[("PSM1", &q7[..6])], None).unwrap();
        assert_ne!(a6.tools[0].frames, c6.tools[0].frames);
    }

    #[test]
    fn offsets_apply_to_the_first_min_6_len_values_of_any_arm() {
        let model = Arc::new(ToolModel::large_needle_driver());
        let shifted = SceneBuilder::new(with_offsets(D), Echo, Arc::clone(&model));
        let plain = SceneBuilder::new(Rig::default(), Echo, model);
        // 3 values (fewer than 6), 9 (stack buffer) and 20 (beyond it: the heap copy).
        for n in [0usize, 3, 9, 20] {
            let q: Vec<f64> = (0..n).map(|k| 0.1 * k as f64).collect();
            let got = shifted.build(&[("PSM1", &q)], None).unwrap();
            let base = plain.build(&[("PSM1", &q)], None).unwrap();
            let moved: Vec<f64> = got.tools[0]
                .frames
                .links
                .iter()
                .zip(&base.tools[0].frames.links)
                .map(|(g, b)| (b.inverse() * g).translation.x)
                .collect();
            let expected: Vec<f64> = (0..n).map(|k| D.get(k).copied().unwrap_or(0.0)).collect();
            assert_eq!(moved.len(), n);
            for (k, (m, e)) in moved.iter().zip(&expected).enumerate() {
                assert!(
                    (m - e).abs() < 1e-12,
                    "n = {n}, joint {k}: moved {m}, expected {e}"
                );
            }
        }
    }
}
