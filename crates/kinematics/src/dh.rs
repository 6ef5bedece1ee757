//! Modified Denavit–Hartenberg links and serial chains (Craig's convention, as cisst's `robModifiedDH`).
//!
//! A link's transform from the previous frame is `RotX(alpha) · TransX(a) · RotZ(theta) · TransZ(d)`. A revolute
//! joint adds `q + offset` to `theta`; a prismatic joint adds `q + offset` to `d`. A chain multiplies its links from
//! the base outwards and post-multiplies the tool-tip offset.
//!
//! The hot path works on a 3×3 rotation plus translation (`Frame`); [`Isometry3`] is the public pose type.

use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::error::{KinematicsError, Result};

/// Revolute or prismatic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// The joint value is an angle in radians added to `theta`.
    Revolute,
    /// The joint value is a length in metres added to `d`.
    Prismatic,
}

impl JointKind {
    /// The SI unit of the joint value.
    pub fn unit(self) -> &'static str {
        match self {
            Self::Revolute => "rad",
            Self::Prismatic => "m",
        }
    }
}

/// A joint's name, kind and limits (radians or metres).
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The dVRK's joint name (`outer_yaw`, …).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Lower limit (rad or m).
    pub lower: f64,
    /// Upper limit (rad or m).
    pub upper: f64,
}

impl Joint {
    /// Whether `value` lies within the limits (inclusive).
    pub fn within_limits(&self, value: f64) -> bool {
        value >= self.lower && value <= self.upper
    }
}

/// One modified-DH link with its joint.
#[derive(Debug, Clone, PartialEq)]
pub struct DhLink {
    /// Twist about the previous x axis (rad).
    pub alpha_rad: f64,
    /// Length along the previous x axis (m).
    pub a_m: f64,
    /// Constant part of the rotation about z (rad).
    pub theta_rad: f64,
    /// Constant part of the translation along z (m).
    pub d_m: f64,
    /// Added to the joint value before it enters `theta` (revolute) or `d` (prismatic).
    pub offset: f64,
    /// The joint moving this link.
    pub joint: Joint,
    cos_alpha: f64,
    sin_alpha: f64,
    /// sin and cos of `theta_rad`: a prismatic joint's whole rotation about z.
    theta_sin_cos: (f64, f64),
}

impl DhLink {
    /// A link from its DH parameters.
    pub fn new(
        alpha_rad: f64,
        a_m: f64,
        theta_rad: f64,
        d_m: f64,
        offset: f64,
        joint: Joint,
    ) -> Self {
        let (sin_alpha, cos_alpha) = alpha_rad.sin_cos();
        Self {
            theta_sin_cos: theta_rad.sin_cos(),
            alpha_rad,
            a_m,
            theta_rad,
            d_m,
            offset,
            joint,
            cos_alpha,
            sin_alpha,
        }
    }

    /// The link transform for joint value `q` (rad or m).
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        self.frame(q).to_isometry()
    }

    #[inline]
    fn frame(&self, q: f64) -> Frame {
        let ((st, ct), d) = match self.joint.kind {
            JointKind::Revolute => ((self.theta_rad + q + self.offset).sin_cos(), self.d_m),
            JointKind::Prismatic => (self.theta_sin_cos, self.d_m + q + self.offset),
        };
        let (sa, ca) = (self.sin_alpha, self.cos_alpha);
        Frame {
            r: Matrix3::new(ct, -st, 0.0, st * ca, ct * ca, -sa, st * sa, ct * sa, ca),
            t: Vector3::new(self.a_m, -sa * d, ca * d),
        }
    }
}

/// A rigid transform as rotation matrix and translation: cheap to compose, exact to convert.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    pub(crate) r: Matrix3<f64>,
    pub(crate) t: Vector3<f64>,
}

impl Frame {
    pub(crate) fn identity() -> Self {
        Self {
            r: Matrix3::identity(),
            t: Vector3::zeros(),
        }
    }

    pub(crate) fn from_isometry(iso: &Isometry3<f64>) -> Self {
        Self {
            r: *iso.rotation.to_rotation_matrix().matrix(),
            t: iso.translation.vector,
        }
    }

    /// `self · RotX(α) · TransX(a) · RotZ(θ) · TransZ(d)` for `link` at joint value `q`, column by column:
    /// 30 multiplications instead of a general 3×3 product's 36 plus building the link matrix.
    #[inline(always)]
    pub(crate) fn then_link(&mut self, link: &DhLink, q: f64) {
        let ((st, ct), d) = match link.joint.kind {
            JointKind::Revolute => ((link.theta_rad + q + link.offset).sin_cos(), link.d_m),
            JointKind::Prismatic => (link.theta_sin_cos, link.d_m + q + link.offset),
        };
        let (sa, ca) = (link.sin_alpha, link.cos_alpha);
        let c0 = self.r.column(0).into_owned();
        let c1 = self.r.column(1).into_owned();
        let c2 = self.r.column(2).into_owned();
        // RotX(α): columns 1 and 2 turn.
        let c1x = c1 * ca + c2 * sa;
        let c2x = c2 * ca - c1 * sa;
        // TransX(a) along the new x (= old x).
        self.t += c0 * link.a_m;
        // RotZ(θ): columns 0 and 1 turn.
        let c0z = c0 * ct + c1x * st;
        let c1z = c1x * ct - c0 * st;
        // TransZ(d) along the new z.
        self.t += c2x * d;
        self.r.set_column(0, &c0z);
        self.r.set_column(1, &c1z);
        self.r.set_column(2, &c2x);
    }

    #[inline]
    pub(crate) fn mul(&self, other: &Frame) -> Frame {
        Frame {
            r: self.r * other.r,
            t: self.r * other.t + self.t,
        }
    }

    pub(crate) fn to_isometry(self) -> Isometry3<f64> {
        let rot = Rotation3::from_matrix_unchecked(self.r);
        Isometry3::from_parts(
            Translation3::from(self.t),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    }
}

/// A serial chain of modified-DH links, a tool-tip offset after the last link, and a name.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialChain {
    /// The chain's name, used in error messages (`PSM`, `ECM`, …).
    pub name: String,
    links: Vec<DhLink>,
    tool_tip: Frame,
}

impl SerialChain {
    /// A chain from its links and the tool-tip offset post-multiplied after the last link.
    pub fn new(
        name: impl Into<String>,
        links: Vec<DhLink>,
        tool_tip_offset: Isometry3<f64>,
    ) -> Self {
        Self {
            name: name.into(),
            links,
            tool_tip: Frame::from_isometry(&tool_tip_offset),
        }
    }

    /// The links, base first.
    pub fn links(&self) -> &[DhLink] {
        &self.links
    }

    /// The joints, base first.
    pub fn joints(&self) -> impl Iterator<Item = &Joint> {
        self.links.iter().map(|l| &l.joint)
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.links.len()
    }

    /// The tool-tip offset.
    pub fn tool_tip_offset(&self) -> Isometry3<f64> {
        self.tool_tip.to_isometry()
    }

    /// Replace the tool-tip offset (e.g. a scope change on the ECM).
    pub fn set_tool_tip_offset(&mut self, offset: &Isometry3<f64>) {
        self.tool_tip = Frame::from_isometry(offset);
    }

    fn check_len(&self, q: &[f64], location: impl FnOnce() -> String) -> Result<()> {
        if q.len() == self.links.len() {
            Ok(())
        } else {
            Err(KinematicsError::JointCount {
                location: location(),
                arm: self.name.clone(),
                expected: self.links.len().to_string(),
                got: q.len(),
            })
        }
    }

    #[inline]
    pub(crate) fn tip_frame(&self, q: &[f64]) -> Frame {
        // The first link's frame directly (composing it onto the identity would waste a link's work).
        let mut f = match (self.links.first(), q.first()) {
            (Some(link), Some(&q0)) => link.frame(q0),
            _ => Frame::identity(),
        };
        for (link, &qi) in self.links.iter().zip(q).skip(1) {
            f.then_link(link, qi);
        }
        f.mul(&self.tool_tip)
    }

    /// The tip pose in the chain's base frame (tool-tip offset applied).
    ///
    /// Fails when `q` does not hold exactly one value per joint. Limits are not checked here: see
    /// [`SerialChain::check_joints`].
    pub fn forward(&self, q: &[f64]) -> Result<Isometry3<f64>> {
        self.check_len(q, || "forward kinematics".into())?;
        Ok(self.tip_frame(q).to_isometry())
    }

    /// The tip pose as a homogeneous 4×4 matrix (row-major `[[r00, r01, r02, x], …, [0, 0, 0, 1]]`).
    pub fn forward_matrix(&self, q: &[f64]) -> Result<Matrix4<f64>> {
        self.check_len(q, || "forward kinematics".into())?;
        let f = self.tip_frame(q);
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&f.r);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&f.t);
        Ok(m)
    }

    /// Every link frame in the base frame, base first (`frames[i]` is DH frame `i + 1`), into a caller-owned
    /// buffer; the tool-tip pose is returned. The buffer is cleared first.
    pub fn forward_frames_into(
        &self,
        q: &[f64],
        frames: &mut Vec<Isometry3<f64>>,
    ) -> Result<Isometry3<f64>> {
        self.check_len(q, || "forward kinematics".into())?;
        frames.clear();
        let mut f = Frame::identity();
        for (link, &qi) in self.links.iter().zip(q) {
            f.then_link(link, qi);
            frames.push(f.to_isometry());
        }
        Ok(f.mul(&self.tool_tip).to_isometry())
    }

    /// Checks that `q` has one value per joint, every value is finite and (unless `allow_out_of_limits`) within
    /// its joint's limits. `location(Some(i))` names where value `i` (0-based) came from, `location(None)` the
    /// vector as a whole.
    pub fn check_joints(
        &self,
        q: &[f64],
        allow_out_of_limits: bool,
        location: &dyn Fn(Option<usize>) -> String,
    ) -> Result<()> {
        self.check_len(q, || location(None))?;
        check_values(self.joints(), q, allow_out_of_limits, location)
    }
}

/// Finite and limit checks of joint values against joints (shared by chains and the PSM's jaw).
pub(crate) fn check_values<'a>(
    joints: impl Iterator<Item = &'a Joint>,
    q: &[f64],
    allow_out_of_limits: bool,
    location: &dyn Fn(Option<usize>) -> String,
) -> Result<()> {
    for (i, (joint, &value)) in joints.zip(q).enumerate() {
        if !value.is_finite() {
            return Err(KinematicsError::NotFinite {
                location: location(Some(i)),
                index: i + 1,
                name: joint.name.clone(),
                value,
            });
        }
        if !allow_out_of_limits && !joint.within_limits(value) {
            return Err(KinematicsError::OutOfLimits {
                location: location(Some(i)),
                index: i + 1,
                name: joint.name.clone(),
                value,
                lower: joint.lower,
                upper: joint.upper,
                unit: joint.kind.unit(),
            });
        }
    }
    Ok(())
}

/// Row-major 4×4 homogeneous matrix of a pose, as printed by `kinseg fk`.
pub fn isometry_to_rows(pose: &Isometry3<f64>) -> [[f64; 4]; 4] {
    let m = pose.to_homogeneous();
    let mut rows = [[0.0; 4]; 4];
    for (r, row) in rows.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    rows
}

/// A pose from a row-major 3×3 rotation (re-orthonormalised) and a translation in metres.
///
/// `location` names the source for the error when the rotation is not a rotation (orthonormal to 1e-3 with
/// determinant +1): values rounded to four decimals, as published tables are, are accepted and cleaned up.
pub fn isometry_from_rows(
    rotation: &[[f64; 3]; 3],
    translation_m: &[f64; 3],
    location: &str,
) -> Result<Isometry3<f64>> {
    let r = Matrix3::from_fn(|i, j| rotation[i][j]);
    if r.iter().chain(translation_m.iter()).any(|v| !v.is_finite()) {
        return Err(KinematicsError::invalid(
            location,
            "rotation and translation must be finite numbers",
        ));
    }
    let err = (r.transpose() * r - Matrix3::identity()).abs().max();
    let det = r.determinant();
    if err > 1e-3 || det <= 0.0 {
        return Err(KinematicsError::invalid(
            location,
            format!(
                "rotation is not a rotation matrix (|RᵀR − I|max = {err:.2e}, det = {det:.6}); expected an orthonormal \
                 3×3 matrix with determinant +1, rows first"
            ),
        ));
    }
    // Nearest rotation (polar decomposition): R = U·Vᵀ from the SVD.
    let svd = r.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(KinematicsError::invalid(
            location,
            "rotation matrix could not be decomposed",
        ));
    };
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(u * v_t));
    Ok(Isometry3::from_parts(
        Translation3::new(translation_m[0], translation_m[1], translation_m[2]),
        rot,
    ))
}

/// The rotation rows and translation of a pose (inverse of [`isometry_from_rows`]).
pub fn rows_of_isometry(pose: &Isometry3<f64>) -> ([[f64; 3]; 3], [f64; 3]) {
    let r = pose.rotation.to_rotation_matrix();
    let mut rows = [[0.0; 3]; 3];
    for (i, row) in rows.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = r[(i, j)];
        }
    }
    let t = pose.translation.vector;
    (rows, [t.x, t.y, t.z])
}
