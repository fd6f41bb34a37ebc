//! One world-space triangle: positions, optional vertex normals and texture coordinates,
//! its material index, and its geometry (area, normal, degeneracy, transforms).

use glam::{Affine3A, Mat3, Vec2, Vec3};

/// One world-space triangle with optional per-vertex normals and texture coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    /// Vertex positions (world space, metres). The stored winding defines the front face.
    pub positions: [Vec3; 3],
    /// Per-vertex shading normals (world space), if the source had them.
    pub normals: Option<[Vec3; 3]>,
    /// Per-vertex texture coordinates (glTF convention: (0, 0) is the image's top-left).
    pub uvs: Option<[Vec2; 3]>,
    /// Index into [`Surfaces::materials`](super::Surfaces::materials).
    pub material: u32,
}

impl Triangle {
    /// A triangle with positions only.
    pub fn new(p0: Vec3, p1: Vec3, p2: Vec3, material: u32) -> Triangle {
        Triangle {
            positions: [p0, p1, p2],
            normals: None,
            uvs: None,
            material,
        }
    }

    /// The same triangle with per-vertex normals.
    pub fn with_normals(mut self, normals: [Vec3; 3]) -> Triangle {
        self.normals = Some(normals);
        self
    }

    /// The same triangle with per-vertex texture coordinates.
    pub fn with_uvs(mut self, uvs: [Vec2; 3]) -> Triangle {
        self.uvs = Some(uvs);
        self
    }

    /// `(p1 − p0) × (p2 − p0)`: twice the area times the front-facing unit normal.
    pub fn cross(&self) -> Vec3 {
        let [p0, p1, p2] = self.positions;
        (p1 - p0).cross(p2 - p0)
    }

    /// The area in m².
    pub fn area(&self) -> f32 {
        0.5 * self.cross().length()
    }

    /// The unit geometric normal `normalize((p1 − p0) × (p2 − p0))` (zero if degenerate).
    pub fn geometric_normal(&self) -> Vec3 {
        self.cross().normalize_or_zero()
    }

    /// Whether the triangle has a non-finite coordinate or (numerically) zero area:
    /// `|(p1−p0)×(p2−p0)| ≤ 1e−7 · max edge²`, i.e. its smallest angle is below about
    /// 1e−7 rad, where f32 cannot tell it from a segment.
    pub fn is_degenerate(&self) -> bool {
        if !self.positions.iter().all(|p| p.is_finite()) {
            return true;
        }
        let [p0, p1, p2] = self.positions;
        let max_edge2 = (p1 - p0)
            .length_squared()
            .max((p2 - p1).length_squared())
            .max((p0 - p2).length_squared());
        let c = self.cross().length();
        !c.is_finite() || c <= 1.0e-7 * max_edge2 || max_edge2 == 0.0
    }

    /// The triangle under `m`: positions transformed as points, normals by the inverse
    /// transpose (renormalised), and two vertices swapped when `det(m) < 0` so that the
    /// stored winding still gives the front face.
    pub fn transformed(&self, m: &Affine3A) -> Triangle {
        let mut positions = self.positions.map(|p| m.transform_point3(p));
        let normal_matrix = Mat3::from(m.matrix3).inverse().transpose();
        let mut normals = self
            .normals
            .map(|ns| ns.map(|n| (normal_matrix * n).normalize_or_zero()));
        let mut uvs = self.uvs;
        if m.matrix3.determinant() < 0.0 {
            positions.swap(1, 2);
            if let Some(ns) = normals.as_mut() {
                ns.swap(1, 2);
            }
            if let Some(uv) = uvs.as_mut() {
                uv.swap(1, 2);
            }
        }
        Triangle {
            positions,
            normals,
            uvs,
            material: self.material,
        }
    }
}
