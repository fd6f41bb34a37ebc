//! Simple shapes for tests and scene files (floors, walls, boxes) without glTF.

use super::Triangle;
use glam::{Vec2, Vec3};

/// The parallelogram `corner + s·edge_u + t·edge_v`, s, t ∈ [0, 1], as two triangles whose
/// front face (geometric normal) is `edge_u × edge_v`. UVs run (0, 0) at `corner` to
/// (1, 1) at the opposite corner. No vertex normals (flat shading).
pub fn quad(corner: Vec3, edge_u: Vec3, edge_v: Vec3, material: u32) -> [Triangle; 2] {
    let (a, b, c, d) = (
        corner,
        corner + edge_u,
        corner + edge_u + edge_v,
        corner + edge_v,
    );
    let (ua, ub, uc, ud) = (
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(0.0, 1.0),
    );
    [
        Triangle::new(a, b, c, material).with_uvs([ua, ub, uc]),
        Triangle::new(a, c, d, material).with_uvs([ua, uc, ud]),
    ]
}

/// The axis-aligned box between `min` and `max` as 12 triangles with outward-facing
/// geometric normals (the corners are sorted, so any two opposite corners work).
pub fn cuboid(min: Vec3, max: Vec3, material: u32) -> Vec<Triangle> {
    let (lo, hi) = (min.min(max), min.max(max));
    let d = hi - lo;
    let (x, y, z) = (Vec3::X * d.x, Vec3::Y * d.y, Vec3::Z * d.z);
    let faces = [
        // −X, +X
        quad(lo, z, y, material),
        quad(lo + x, y, z, material),
        // −Y, +Y
        quad(lo, x, z, material),
        quad(lo + y, z, x, material),
        // −Z, +Z
        quad(lo, y, x, material),
        quad(lo + z, x, y, material),
    ];
    faces.into_iter().flatten().collect()
}
