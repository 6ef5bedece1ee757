//! Tool geometry: triangle meshes attached to DH frames, with EndoVis part labels.
//!
//! The procedural Large Needle Driver (SPEC §3) is built from parry3d primitives (cylinder, cuboid, capsule,
//! convex hull), triangulated once in its DH frame. parry3d 0.31 speaks glam (`glamx`, f32); the conversion to
//! nalgebra `f64` lives in one place, `from_parry`. User meshes (STL/OBJ/DAE) come through
//! [`crate::tool_file`].
//!
//! Every part's mesh is welded (exactly coincident vertices merged) and, when it is *closed* (every edge shared by
//! exactly two triangles with opposite directions), oriented so that its triangles wind counter-clockwise seen from
//! outside. The rasteriser culls back faces of closed parts that lie wholly in front of the near plane; open
//! meshes are always drawn two-sided.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::math::Vector as ParryVector;
use parry3d::shape::{Capsule, Cuboid, Cylinder};
use serde::{Deserialize, Serialize};

use crate::error::{RenderError, Result};

/// EndoVis 2017 part classes; [`PartLabel::value`] is the pixel value in part-label images.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PartLabel {
    /// The shaft: 10.
    Shaft,
    /// The wrist (clevis and wrist-pitch link): 20.
    Wrist,
    /// The jaws (EndoVis "clasper"), pivot included: 30.
    Jaws,
}

impl PartLabel {
    /// The EndoVis pixel value: 10 shaft, 20 wrist, 30 jaws.
    pub fn value(self) -> u8 {
        match self {
            Self::Shaft => 10,
            Self::Wrist => 20,
            Self::Jaws => 30,
        }
    }

    /// The label of an EndoVis pixel value.
    pub fn from_value(value: u8) -> Option<Self> {
        match value {
            10 => Some(Self::Shaft),
            20 => Some(Self::Wrist),
            30 => Some(Self::Jaws),
            _ => None,
        }
    }
}

/// The frame a part is attached to: one of the arm's frames (a DH frame of the PSM chain, or a URDF link) or a jaw
/// blade's frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AttachFrame {
    /// Frame `k` of the arm, 1-based (`PsmFrames::links[k − 1]`): DH frame `k` for a DH chain (`Link(4)` is the
    /// shaft's), URDF link `k − 1` in file order for a URDF arm.
    Link(u8),
    /// Jaw blade 1 (`frame6 · RotZ(+jaw/2)`, on the −x side) or 2 (`RotZ(−jaw/2)`, on +x).
    Blade(u8),
}

impl AttachFrame {
    /// Parses `link1` … `link9`, `blade1`, `blade2`.
    pub fn parse(s: &str) -> Option<Self> {
        if let Some(k) = s.strip_prefix("link") {
            let k: u8 = k.parse().ok()?;
            (1..=9).contains(&k).then_some(Self::Link(k))
        } else if let Some(k) = s.strip_prefix("blade") {
            let k: u8 = k.parse().ok()?;
            (1..=2).contains(&k).then_some(Self::Blade(k))
        } else {
            None
        }
    }
}

impl std::fmt::Display for AttachFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Link(k) => write!(f, "link{k}"),
            Self::Blade(k) => write!(f, "blade{k}"),
        }
    }
}

/// An indexed triangle mesh in metres.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions (m).
    pub vertices_m: Vec<Point3<f64>>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// A mesh from vertices and triangles; fails on an index out of range or a non-finite vertex.
    pub fn new(vertices_m: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        if let Some(p) = vertices_m
            .iter()
            .find(|p| !p.coords.iter().all(|c| c.is_finite()))
        {
            return Err(RenderError::tool(
                "mesh",
                format!("vertex {p} is not finite"),
            ));
        }
        let n = vertices_m.len();
        if let Some(t) = triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= n))
        {
            return Err(RenderError::tool(
                "mesh",
                format!("triangle {t:?} indexes past the {n} vertices"),
            ));
        }
        Ok(Self {
            vertices_m,
            triangles,
        })
    }

    /// The mesh with every vertex mapped by `pose` after scaling by `scale` (per axis).
    pub fn transformed(&self, pose: &Isometry3<f64>, scale: &Vector3<f64>) -> Self {
        Self {
            vertices_m: self
                .vertices_m
                .iter()
                .map(|p| pose * Point3::from(p.coords.component_mul(scale)))
                .collect(),
            triangles: if scale.x * scale.y * scale.z < 0.0 {
                // A mirroring scale turns the winding inside out.
                self.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect()
            } else {
                self.triangles.clone()
            },
        }
    }

    /// A closed cylinder about the z axis from `z_m[0]` to `z_m[1]` with `segments` sides (parry3d's
    /// triangulation), its polygon radius set by [`mean_width_radius`] so that the silhouette is as wide as the
    /// true cylinder's on average.
    pub fn cylinder_z(radius_m: f64, z_m: [f64; 2], segments: u32) -> Result<Self> {
        if !(radius_m.is_finite()
            && radius_m > 0.0
            && z_m[0].is_finite()
            && z_m[1].is_finite()
            && z_m[0] < z_m[1])
        {
            return Err(RenderError::tool(
                "cylinder",
                format!("radius {radius_m} m must be positive and z range {z_m:?} increasing"),
            ));
        }
        let segments = segments.max(3);
        let shape = Cylinder::new(
            (0.5 * (z_m[1] - z_m[0])) as f32,
            mean_width_radius(radius_m, segments) as f32,
        );
        let (v, t) = shape.to_trimesh(segments);
        // parry's cylinders run along y; RotX(+90°) takes y to z.
        let place = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.5 * (z_m[0] + z_m[1])),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
        );
        from_parry(&v, t, &place)
    }

    /// Appends `other`'s vertices and triangles.
    pub fn append(&mut self, other: &TriMesh) {
        let offset = self.vertices_m.len() as u32;
        self.vertices_m.extend_from_slice(&other.vertices_m);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + offset, t[1] + offset, t[2] + offset]),
        );
    }

    /// Merges vertices with bit-identical coordinates and drops triangles that become degenerate (two equal
    /// indices). Keeps the first occurrence's order.
    pub fn weld(&mut self) {
        let mut index_of: HashMap<[u64; 3], u32> = HashMap::new();
        let mut vertices = Vec::with_capacity(self.vertices_m.len());
        let mut remap = Vec::with_capacity(self.vertices_m.len());
        for p in &self.vertices_m {
            // +0.0 and −0.0 are the same point.
            let key = [p.x + 0.0, p.y + 0.0, p.z + 0.0].map(f64::to_bits);
            let i = *index_of.entry(key).or_insert_with(|| {
                vertices.push(*p);
                (vertices.len() - 1) as u32
            });
            remap.push(i);
        }
        self.vertices_m = vertices;
        self.triangles = self
            .triangles
            .iter()
            .map(|t| t.map(|i| remap[i as usize]))
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
    }

    /// The mesh simplified by vertex clustering on a grid of `cell_m`: the vertices in one grid cell merge into
    /// their mean, triangles that collapse (two corners in one cell) or repeat another are dropped. Every vertex
    /// moves by at most the cell's diagonal, `√3 · cell_m`, so the silhouette moves by at most that much.
    pub fn simplified(&self, cell_m: f64) -> Self {
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return self.clone();
        }
        let mut cell_of: HashMap<[i64; 3], u32> = HashMap::new();
        let mut sums: Vec<(Vector3<f64>, f64)> = Vec::new();
        let remap: Vec<u32> = self
            .vertices_m
            .iter()
            .map(|p| {
                let key = [p.x, p.y, p.z].map(|c| (c / cell_m).floor() as i64);
                let i = *cell_of.entry(key).or_insert_with(|| {
                    sums.push((Vector3::zeros(), 0.0));
                    (sums.len() - 1) as u32
                });
                let s = &mut sums[i as usize];
                s.0 += p.coords;
                s.1 += 1.0;
                i
            })
            .collect();
        let vertices_m = sums.iter().map(|(sum, n)| Point3::from(sum / *n)).collect();
        let mut seen = std::collections::HashSet::new();
        let triangles = self
            .triangles
            .iter()
            .map(|t| t.map(|i| remap[i as usize]))
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .filter(|t| {
                // The same corners in either winding draw the same pixels.
                let mut key = *t;
                key.sort_unstable();
                seen.insert(key)
            })
            .collect();
        Self {
            vertices_m,
            triangles,
        }
    }

    /// True when every directed edge appears once and its reverse once: a closed, consistently wound surface.
    pub fn is_closed(&self) -> bool {
        if self.triangles.is_empty() {
            return false;
        }
        let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
    }

    /// Signed volume (m³): positive when the triangles wind counter-clockwise seen from outside (meaningful for
    /// closed meshes).
    pub fn signed_volume_m3(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices_m[i as usize].coords);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    /// Reverses every triangle's winding.
    pub fn flip(&mut self) {
        for t in &mut self.triangles {
            t.swap(1, 2);
        }
    }
}

/// The one place where parry3d's glam (f32) meshes become nalgebra (f64) meshes, placed by `pose`.
pub(crate) fn from_parry(
    vertices: &[ParryVector],
    triangles: Vec<[u32; 3]>,
    pose: &Isometry3<f64>,
) -> Result<TriMesh> {
    let points = vertices
        .iter()
        .map(|v| pose * Point3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z)))
        .collect();
    TriMesh::new(points, triangles)
}

fn to_parry(p: &Point3<f64>) -> ParryVector {
    ParryVector::new(p.x as f32, p.y as f32, p.z as f32)
}

/// One rigid part of a tool.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// Name, for messages (`shaft`, `clevis`, a mesh file's stem, …).
    pub name: String,
    /// EndoVis class.
    pub label: PartLabel,
    /// The frame the mesh is expressed in.
    pub frame: AttachFrame,
    mesh: TriMesh,
    closed: bool,
}

impl Part {
    /// A part from a mesh in `frame`'s coordinates. Welds the mesh, detects whether it is closed and, if so,
    /// orients it outward. Fails on a mesh without triangles.
    pub fn new(
        name: impl Into<String>,
        label: PartLabel,
        frame: AttachFrame,
        mut mesh: TriMesh,
    ) -> Result<Self> {
        let name = name.into();
        mesh.weld();
        if mesh.triangles.is_empty() {
            return Err(RenderError::tool(
                format!("part {name:?}"),
                "the mesh has no (non-degenerate) triangles",
            ));
        }
        let closed = mesh.is_closed();
        if closed && mesh.signed_volume_m3() < 0.0 {
            mesh.flip();
        }
        Ok(Self {
            name,
            label,
            frame,
            mesh,
            closed,
        })
    }

    /// The welded mesh in the part's frame.
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// Whether the mesh is closed and oriented outward (then back faces may be culled).
    pub fn is_closed(&self) -> bool {
        self.closed
    }
}

/// A tool: rigid parts attached to frames of the PSM chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ToolModel {
    /// Name, for messages.
    pub name: String,
    parts: Vec<Part>,
}

impl Default for ToolModel {
    /// The procedural Large Needle Driver.
    fn default() -> Self {
        Self::large_needle_driver()
    }
}

impl ToolModel {
    /// A tool from its parts; fails without parts.
    pub fn from_parts(name: impl Into<String>, parts: Vec<Part>) -> Result<Self> {
        let name = name.into();
        if parts.is_empty() {
            return Err(RenderError::tool(format!("tool {name:?}"), "has no parts"));
        }
        Ok(Self { name, parts })
    }

    /// The procedural Large Needle Driver of SPEC §3 with [`LndGeometry::default`].
    pub fn large_needle_driver() -> Self {
        match Self::procedural_lnd(&LndGeometry::default()) {
            Ok(model) => model,
            // The default geometry is fixed and tested; a failure here is a bug caught by the unit tests.
            Err(_) => Self {
                name: "large needle driver".into(),
                parts: Vec::new(),
            },
        }
    }

    /// The procedural Large Needle Driver with the given dimensions.
    pub fn procedural_lnd(g: &LndGeometry) -> Result<Self> {
        g.validate()?;
        let n = g.cylinder_segments;
        let cylinder = |radius: f64, z: [f64; 2]| TriMesh::cylinder_z(radius, z, n);
        let mut parts = Vec::new();
        // 1. Shaft, frame 4.
        parts.push(Part::new(
            "shaft",
            PartLabel::Shaft,
            AttachFrame::Link(4),
            cylinder(g.shaft_radius_m, g.shaft_z_m)?,
        )?);
        // 2. Clevis, frame 4.
        let [hx, hy] = g.clevis_half_xy_m;
        let [z0, z1] = g.clevis_z_m;
        let (v, t) = Cuboid::new(ParryVector::new(
            hx as f32,
            hy as f32,
            (0.5 * (z1 - z0)) as f32,
        ))
        .to_trimesh();
        let place = Isometry3::translation(0.0, 0.0, 0.5 * (z0 + z1));
        parts.push(Part::new(
            "clevis",
            PartLabel::Wrist,
            AttachFrame::Link(4),
            from_parry(&v, t, &place)?,
        )?);
        // 3. Wrist-pitch link, frame 5: a capsule along x5.
        let [x0, x1] = g.wrist_x_m;
        let capsule = Capsule::new(
            ParryVector::new(x0 as f32, 0.0, 0.0),
            ParryVector::new(x1 as f32, 0.0, 0.0),
            g.wrist_radius_m as f32,
        );
        let (v, t) = capsule.to_trimesh(g.capsule_segments, g.capsule_segments);
        parts.push(Part::new(
            "wrist link",
            PartLabel::Wrist,
            AttachFrame::Link(5),
            from_parry(&v, t, &Isometry3::identity())?,
        )?);
        // 4. Pivot disc about z6, frame 6.
        let h = g.pivot_half_thickness_m;
        parts.push(Part::new(
            "jaw pivot",
            PartLabel::Jaws,
            AttachFrame::Link(6),
            cylinder(g.pivot_radius_m, [-h, h])?,
        )?);
        // 5. Blades: tapered boxes along +y of their frames, blade 1 on −x, blade 2 on +x.
        for (k, side) in [(1u8, -1.0), (2u8, 1.0)] {
            let [y0, y1] = g.blade_y_m;
            let [w0, w1] = g.blade_half_width_m;
            let [t0, t1] = g.blade_half_thickness_m;
            let mut corners = Vec::with_capacity(8);
            for (y, w, th) in [(y0, w0, t0), (y1, w1, t1)] {
                for x in [0.0, side * w] {
                    for z in [-th, th] {
                        corners.push(to_parry(&Point3::new(x, y, z)));
                    }
                }
            }
            let (v, t) = parry3d::transformation::try_convex_hull(&corners).map_err(|e| {
                RenderError::tool(format!("blade {k}"), format!("convex hull failed: {e:?}"))
            })?;
            parts.push(Part::new(
                format!("blade {k}"),
                PartLabel::Jaws,
                AttachFrame::Blade(k),
                from_parry(&v, t, &Isometry3::identity())?,
            )?);
        }
        Self::from_parts("large needle driver", parts)
    }

    /// The parts, in drawing order.
    pub fn parts(&self) -> &[Part] {
        &self.parts
    }

    /// Total number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.parts.iter().map(|p| p.mesh.triangles.len()).sum()
    }
}

/// The radius of a regular `n`-gon whose mean width (perimeter / π) equals the circle's diameter: the polygon's
/// silhouette is then, on average over viewing directions, as wide as the true cylinder's
/// (`R = r · π / (n · sin(π/n))`, +0.16 % for n = 32).
pub fn mean_width_radius(radius_m: f64, segments: u32) -> f64 {
    let n = f64::from(segments.max(3));
    radius_m * std::f64::consts::PI / (n * (std::f64::consts::PI / n).sin())
}

/// Dimensions of the procedural Large Needle Driver (SPEC §3), metres, in the DH frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LndGeometry {
    /// Shaft radius (cylinder along z4).
    pub shaft_radius_m: f64,
    /// Shaft extent along z4 `[from, to]`.
    pub shaft_z_m: [f64; 2],
    /// Clevis half-extents along x4 and y4.
    pub clevis_half_xy_m: [f64; 2],
    /// Clevis extent along z4 `[from, to]`.
    pub clevis_z_m: [f64; 2],
    /// Wrist-pitch link: capsule radius (along x5).
    pub wrist_radius_m: f64,
    /// Wrist-pitch link: capsule segment along x5 `[from, to]`.
    pub wrist_x_m: [f64; 2],
    /// Jaw pivot disc radius (about z6).
    pub pivot_radius_m: f64,
    /// Jaw pivot disc half-thickness along z6.
    pub pivot_half_thickness_m: f64,
    /// Blade extent along the blade frame's y `[from, to]`.
    pub blade_y_m: [f64; 2],
    /// Half-width of the closed pair (each blade's width) at `[from, to]`.
    pub blade_half_width_m: [f64; 2],
    /// Blade half-thickness along z at `[from, to]`.
    pub blade_half_thickness_m: [f64; 2],
    /// Segments around cylinders (shaft, pivot). Radii are set by [`mean_width_radius`].
    pub cylinder_segments: u32,
    /// Subdivisions of the capsule (around and along).
    pub capsule_segments: u32,
}

impl Default for LndGeometry {
    /// SPEC §3, with the capsule wrist link and a pivot disc as thick as the blades' root (our choice: the SPEC
    /// gives only its radius), 32 cylinder segments, 12 capsule subdivisions.
    fn default() -> Self {
        Self {
            shaft_radius_m: 0.0042,
            shaft_z_m: [-0.40, -0.0012],
            clevis_half_xy_m: [0.0025, 0.00416],
            clevis_z_m: [-0.0012, 0.0019],
            wrist_radius_m: 0.003,
            wrist_x_m: [-0.0024, 0.0106],
            pivot_radius_m: 0.0025,
            pivot_half_thickness_m: 0.0010,
            blade_y_m: [0.0026, 0.0102],
            blade_half_width_m: [0.0016, 0.0011],
            blade_half_thickness_m: [0.0010, 0.0008],
            cylinder_segments: 32,
            capsule_segments: 12,
        }
    }
}

impl LndGeometry {
    fn validate(&self) -> Result<()> {
        let positive = [
            ("shaft_radius_m", self.shaft_radius_m),
            ("wrist_radius_m", self.wrist_radius_m),
            ("pivot_radius_m", self.pivot_radius_m),
            ("pivot_half_thickness_m", self.pivot_half_thickness_m),
            ("clevis_half_xy_m[0]", self.clevis_half_xy_m[0]),
            ("clevis_half_xy_m[1]", self.clevis_half_xy_m[1]),
            ("blade_half_width_m[0]", self.blade_half_width_m[0]),
            ("blade_half_width_m[1]", self.blade_half_width_m[1]),
            ("blade_half_thickness_m[0]", self.blade_half_thickness_m[0]),
            ("blade_half_thickness_m[1]", self.blade_half_thickness_m[1]),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(RenderError::tool(
                    "LND geometry",
                    format!("{name} = {v} must be positive"),
                ));
            }
        }
        let ranges = [
            ("shaft_z_m", self.shaft_z_m),
            ("clevis_z_m", self.clevis_z_m),
            ("wrist_x_m", self.wrist_x_m),
            ("blade_y_m", self.blade_y_m),
        ];
        for (name, [a, b]) in ranges {
            if !(a.is_finite() && b.is_finite() && a < b) {
                return Err(RenderError::tool(
                    "LND geometry",
                    format!("{name} = [{a}, {b}] must be increasing"),
                ));
            }
        }
        if self.cylinder_segments < 3 || self.capsule_segments < 2 {
            return Err(RenderError::tool(
                "LND geometry",
                format!(
                    "cylinder_segments = {} must be ≥ 3 and capsule_segments = {} ≥ 2",
                    self.cylinder_segments, self.capsule_segments
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lnd_parts_are_closed_and_outward() {
        let m = ToolModel::large_needle_driver();
        let names: Vec<_> = m.parts().iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "shaft",
                "clevis",
                "wrist link",
                "jaw pivot",
                "blade 1",
                "blade 2"
            ]
        );
        for p in m.parts() {
            assert!(p.is_closed(), "{} is not closed", p.name);
            assert!(p.mesh().signed_volume_m3() > 0.0, "{}", p.name);
        }
        // The shaft's volume is close to π r² L (mean-width radius, inscribed polygon area).
        let shaft = &m.parts()[0];
        let v = shaft.mesh().signed_volume_m3();
        let exact = std::f64::consts::PI * 0.0042f64.powi(2) * (0.40 - 0.0012);
        assert!((v / exact - 1.0).abs() < 0.01, "{v} vs {exact}");
        // Shaft along z4, ending at −0.0012.
        let zmax = shaft
            .mesh()
            .vertices_m
            .iter()
            .map(|p| p.z)
            .fold(f64::MIN, f64::max);
        assert!((zmax + 0.0012).abs() < 1e-6, "{zmax}");
        // Blade 1 on −x, blade 2 on +x, both along +y.
        for (i, sign) in [(4, -1.0), (5, 1.0)] {
            let b = &m.parts()[i];
            assert!(b
                .mesh()
                .vertices_m
                .iter()
                .all(|p| p.x * sign >= -1e-9 && p.y > 0.0025));
        }
    }

    #[test]
    fn weld_and_closedness() {
        // Two triangles of a tetrahedron with duplicated vertices: open.
        let p = |x, y, z| Point3::new(x, y, z);
        let mut m = TriMesh::new(
            vec![
                p(0., 0., 0.),
                p(1., 0., 0.),
                p(0., 1., 0.),
                p(0., 0., 0.),
                p(0., 0., 1.),
                p(1., 0., 0.),
            ],
            vec![[0, 2, 1], [3, 5, 4]],
        )
        .unwrap();
        m.weld();
        assert_eq!(m.vertices_m.len(), 4);
        assert!(!m.is_closed());
        m.triangles.extend([[0, 3, 2], [1, 2, 3]]);
        assert!(m.is_closed());
        assert!(m.signed_volume_m3() > 0.0);
        assert!(TriMesh::new(vec![p(0., 0., 0.)], vec![[0, 1, 2]]).is_err());
    }

    #[test]
    fn attach_frames_parse() {
        assert_eq!(AttachFrame::parse("link4"), Some(AttachFrame::Link(4)));
        assert_eq!(AttachFrame::parse("blade2"), Some(AttachFrame::Blade(2)));
        assert_eq!(AttachFrame::parse("blade3"), None);
        assert_eq!(AttachFrame::parse("link0"), None);
        assert_eq!(AttachFrame::Link(5).to_string(), "link5");
    }
}
