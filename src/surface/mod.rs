//! Opaque surfaces (rooms, walls, objects, emissive panels): triangles loaded from glTF
//! or built in memory, Lambert materials, a BVH for ray queries and a table of emissive
//! triangles for light sampling.
//!
//! # Coordinate convention
//! fumee's world is **Z-up, right-handed, in metres** (like Blender). glTF is +Y-up, so
//! every glTF position and normal, after the node transforms have been applied, is mapped
//! `(x, y, z) → (x, −z, y)`: a +90° rotation about X, exactly what Blender's glTF importer
//! does, so scenes line up with Blender renders. glTF's +Y (up) becomes +Z, glTF's +Z
//! (towards the viewer) becomes −Y. Units are taken as metres (glTF's unit).
//!
//! # Geometry
//! [`Surfaces::load`] takes every triangle of every mesh reachable from the default scene's
//! root nodes (all scenes' root nodes if there is no default scene), with node transforms
//! composed down the hierarchy (`world = parent · local`, each local transform either a
//! matrix or T·R·S). Triangle strips and fans are converted to triangles; points and
//! lines are skipped and recorded in [`Surfaces::warnings`], as are ignored features
//! (skins, morph targets, alpha modes, texture transforms). Geometry is never silently
//! changed: triangles with zero area or non-finite coordinates are an error
//! ([`SurfaceError::Degenerate`]) naming the file, the mesh and the count.
//!
//! Winding: the geometric normal is `(p1 − p0) × (p2 − p0)` normalised. glTF's front face
//! is counter-clockwise unless the node's world transform has a negative determinant; such
//! triangles are stored with two vertices swapped so that the stored winding always gives
//! the front face. Per-vertex normals (if present) are transformed by the inverse
//! transpose of the world matrix; otherwise the shading normal is the geometric one.
//!
//! # Materials
//! Lambert only. Albedo = `baseColorFactor.rgb` × `baseColorTexture` (if any) sampled at the
//! hit's UV with bilinear filtering of sRGB-decoded texels; alpha is ignored (surfaces are
//! opaque). Emission = `emissiveFactor` × `KHR_materials_emissive_strength` (default 1) ×
//! `emissiveTexture` (if any), taken as **radiance in W/(m² sr)** per unit of the renderer's
//! radiometric unit (the same meaning as the colour × strength of Blender's Emission shader).
//! All triangles reflect on both sides. Emission: a `doubleSided: true` material emits from
//! both sides; a single-sided (`doubleSided: false`, glTF's default) material emits only on
//! the side its geometric normal faces. Primitives without a material get glTF's default
//! material (white, not emissive, single-sided).
//!
//! # Thread safety
//! [`Surfaces`] is immutable after construction and `Sync`: ray queries take `&self` and can
//! be called from many rayon workers at once.

mod bvh;
mod emitters;
mod error;
mod gltf_load;
mod gltf_refs;
mod hit;
mod material;
mod shapes;
mod surfaces;
mod texture;
mod triangle;

pub use bvh::{EDGE_EPSILON, intersect_triangle};
pub use emitters::{EmitterSample, EmitterTable, luminance};
pub use error::SurfaceError;
pub use gltf_refs::referenced_files;
pub use hit::Hit;
pub use material::{MAX_EMISSION, Material};
pub use shapes::{cuboid, quad};
pub use surfaces::{Mesh, Surfaces};
pub use texture::{Texture, TextureId, Wrap, srgb_to_linear};
pub use triangle::Triangle;

use glam::{Affine3A, Mat3, Vec3};

/// Deepest glTF node hierarchy accepted (deeper is reported as a probable cycle).
pub const MAX_NODE_DEPTH: usize = 256;

/// The label used as the source of surfaces built with [`Surfaces::from_triangles`].
pub const IN_MEMORY_SOURCE: &str = "<triangles>";

/// The fixed rotation from glTF's +Y-up frame to fumee's Z-up frame: `(x, y, z) → (x, −z, y)`.
pub fn gltf_to_world() -> Affine3A {
    Affine3A::from_mat3(Mat3::from_cols(
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(0.0, -1.0, 0.0),
    ))
}
