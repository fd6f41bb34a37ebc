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
mod shapes;
mod texture;

pub use bvh::{EDGE_EPSILON, intersect_triangle};
pub use emitters::{EmitterSample, EmitterTable, luminance};
pub use error::SurfaceError;
pub use gltf_refs::referenced_files;
pub use shapes::{cuboid, quad};
pub use texture::{Texture, TextureId, Wrap, srgb_to_linear};

use glam::{Affine3A, Mat3, Vec2, Vec3};
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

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

/// One world-space triangle with optional per-vertex normals and texture coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    /// Vertex positions (world space, metres). The stored winding defines the front face.
    pub positions: [Vec3; 3],
    /// Per-vertex shading normals (world space), if the source had them.
    pub normals: Option<[Vec3; 3]>,
    /// Per-vertex texture coordinates (glTF convention: (0, 0) is the image's top-left).
    pub uvs: Option<[Vec2; 3]>,
    /// Index into [`Surfaces::materials`].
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

/// A Lambert material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name (glTF material name, or a generated one).
    pub name: String,
    /// Linear RGB albedo factor in [0, 1] (glTF `baseColorFactor.rgb`).
    pub albedo: [f32; 3],
    /// Albedo texture multiplied with `albedo`, if any.
    pub albedo_texture: Option<TextureId>,
    /// Emitted radiance in W/(m² sr) per unit, linear RGB (`emissiveFactor × emissive_strength`).
    pub emission: [f32; 3],
    /// Emission texture multiplied with `emission`, if any.
    pub emission_texture: Option<TextureId>,
    /// Whether emission leaves both sides (else only the front side). Reflection is always two-sided.
    pub double_sided: bool,
}

/// The end of the warning for triangles that coincide with an earlier one (the BVH
/// leaves them out: rays see the first of each coincident set).
const COINCIDENT_WARNING: &str = "triangle(s) coincide with an earlier triangle (the same three vertices) and are ignored: rays hit the first of each";

/// Largest accepted emitted radiance of a surface per channel, W/(m²·sr).
pub const MAX_EMISSION: f32 = 1e9;

impl Material {
    /// Checks the values a scene file or a glTF file gives: every albedo channel finite
    /// within [0, 1], every emission channel finite within [0, [`MAX_EMISSION`]]. The
    /// error is the field (`"albedo"` or `"emission"`) and what is wrong with it.
    pub fn check_values(
        albedo: [f32; 3],
        emission: [f32; 3],
    ) -> Result<(), (&'static str, String)> {
        for (field, v, hi) in [
            ("albedo", albedo, 1.0),
            ("emission", emission, MAX_EMISSION),
        ] {
            if v.iter().any(|c| !c.is_finite() || !(0.0..=hi).contains(c)) {
                return Err((
                    field,
                    format!("must be finite and within [0, {hi}] (got {v:?})"),
                ));
            }
        }
        Ok(())
    }

    /// A non-emissive grey-or-coloured Lambert material.
    pub fn diffuse(name: impl Into<String>, albedo: [f32; 3]) -> Material {
        Material {
            name: name.into(),
            albedo,
            albedo_texture: None,
            emission: [0.0; 3],
            emission_texture: None,
            double_sided: false,
        }
    }

    /// An emissive Lambert material with radiance `emission` in W/(m² sr).
    pub fn emissive(
        name: impl Into<String>,
        albedo: [f32; 3],
        emission: [f32; 3],
        double_sided: bool,
    ) -> Material {
        Material {
            emission,
            double_sided,
            ..Material::diffuse(name, albedo)
        }
    }

    /// Whether the emission factor is non-zero.
    pub fn is_emissive(&self) -> bool {
        self.emission.iter().any(|&e| e > 0.0)
    }
}

/// A named group of consecutive triangles (one glTF mesh instance, or one in-memory batch).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mesh {
    /// glTF mesh name, else node name, else `mesh #index`.
    pub name: String,
    /// The file path, or [`IN_MEMORY_SOURCE`].
    pub source: String,
    /// Its triangles in [`Surfaces::triangles`].
    pub triangles: Range<u32>,
}

/// A ray/surface intersection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter: the hit is at `origin + t·dir` (in units of `|dir|`).
    pub t: f32,
    /// Index into [`Surfaces::triangles`].
    pub triangle: u32,
    /// Barycentric coordinate of vertex 1: `position = (1−u−v)·p0 + u·p1 + v·p2`.
    pub u: f32,
    /// Barycentric coordinate of vertex 2.
    pub v: f32,
    /// The hit point, interpolated from the vertices.
    pub position: Vec3,
    /// Unit geometric normal as stored (front side), regardless of the ray direction.
    pub geometric_normal: Vec3,
    /// Unit interpolated vertex normal (the geometric normal when there are none).
    pub shading_normal: Vec3,
    /// Interpolated texture coordinates, if the triangle has them.
    pub uv: Option<Vec2>,
    /// Index into [`Surfaces::materials`].
    pub material: u32,
    /// Whether the ray arrived on the front side (`dir · geometric_normal < 0`).
    pub front_face: bool,
}

impl Hit {
    /// `(n_g, n_s)`: the geometric and shading normals turned to the side the ray along
    /// `d` arrived from; a shading normal on the other side of the surface is replaced
    /// by the geometric one.
    pub fn facing_normals(&self, d: Vec3) -> (Vec3, Vec3) {
        let flip = if self.geometric_normal.dot(d) > 0.0 {
            -1.0
        } else {
            1.0
        };
        let ng = self.geometric_normal * flip;
        let ns = self.shading_normal * flip;
        (ng, if ns.dot(ng) <= 0.0 { ng } else { ns })
    }
}

/// Triangles, materials, textures, a BVH and the emitter table.
pub struct Surfaces {
    triangles: Vec<Triangle>,
    materials: Vec<Material>,
    textures: Vec<Arc<Texture>>,
    meshes: Vec<Mesh>,
    warnings: Vec<String>,
    bvh: Option<bvh::Bvh>,
    emitters: EmitterTable,
}

impl Surfaces {
    /// A hash of the geometry (triangle positions, material indices, materials): equal for
    /// the same surfaces, used by the cached method's temporal reuse.
    pub fn fingerprint(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.triangles.len().hash(&mut h);
        for t in &self.triangles {
            for p in t.positions {
                p.to_array().map(f32::to_bits).hash(&mut h);
            }
            t.material.hash(&mut h);
        }
        format!("{:?}", self.materials).hash(&mut h);
        h.finish()
    }
}

impl std::fmt::Debug for Surfaces {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Surfaces")
            .field("triangles", &self.triangles.len())
            .field("materials", &self.materials)
            .field("textures", &self.textures.len())
            .field("meshes", &self.meshes)
            .field("warnings", &self.warnings)
            .field("emitters", &self.emitters.len())
            .finish()
    }
}

impl Default for Surfaces {
    fn default() -> Self {
        Surfaces::empty()
    }
}

impl Surfaces {
    /// No surfaces at all (every ray misses).
    pub fn empty() -> Surfaces {
        Surfaces {
            triangles: Vec::new(),
            materials: Vec::new(),
            textures: Vec::new(),
            meshes: Vec::new(),
            warnings: Vec::new(),
            bvh: None,
            emitters: EmitterTable::default(),
        }
    }

    /// Loads a `.gltf` (with external or data-URI buffers and images) or `.glb` file; see the
    /// module documentation for the conventions. Fails on a missing or non-glTF file, on
    /// buffers or images that cannot be loaded, and on degenerate triangles.
    pub fn load(path: impl AsRef<Path>) -> Result<Surfaces, SurfaceError> {
        gltf_load::load(path.as_ref())
    }

    /// Surfaces from world-space triangles and their materials (one mesh named `triangles`,
    /// source [`IN_MEMORY_SOURCE`]). Fails on degenerate triangles and on material indices
    /// out of range.
    pub fn from_triangles(
        triangles: Vec<Triangle>,
        materials: Vec<Material>,
    ) -> Result<Surfaces, SurfaceError> {
        let n = u32::try_from(triangles.len()).map_err(|_| SurfaceError::TooManyTriangles {
            source_name: IN_MEMORY_SOURCE.to_string(),
            count: triangles.len(),
        })?;
        let mesh = Mesh {
            name: "triangles".to_string(),
            source: IN_MEMORY_SOURCE.to_string(),
            triangles: 0..n,
        };
        Surfaces::from_parts(triangles, materials, Vec::new(), vec![mesh], Vec::new())
    }

    /// Assembles validated parts: checks degeneracy per mesh and material indices, then
    /// builds the BVH and the emitter table.
    pub(crate) fn from_parts(
        triangles: Vec<Triangle>,
        materials: Vec<Material>,
        textures: Vec<Arc<Texture>>,
        meshes: Vec<Mesh>,
        warnings: Vec<String>,
    ) -> Result<Surfaces, SurfaceError> {
        let mut s = Surfaces {
            triangles,
            materials,
            textures,
            meshes,
            warnings,
            bvh: None,
            emitters: EmitterTable::default(),
        };
        s.validate(0)?;
        s.rebuild();
        Ok(s)
    }

    /// Checks meshes `first_mesh..` for degenerate triangles and bad material indices.
    fn validate(&self, first_mesh: usize) -> Result<(), SurfaceError> {
        for mesh in &self.meshes[first_mesh..] {
            let range = mesh.triangles.start as usize..mesh.triangles.end as usize;
            let tris = &self.triangles[range.clone()];
            let mut bad = tris.iter().enumerate().filter(|(_, t)| t.is_degenerate());
            if let Some((first, _)) = bad.next() {
                return Err(SurfaceError::Degenerate {
                    source_name: mesh.source.clone(),
                    mesh: mesh.name.clone(),
                    count: 1 + bad.count(),
                    first,
                });
            }
            for (i, t) in tris.iter().enumerate() {
                if t.material as usize >= self.materials.len() {
                    return Err(SurfaceError::InvalidMaterial {
                        source_name: mesh.source.clone(),
                        triangle: range.start + i,
                        material: t.material,
                        count: self.materials.len(),
                    });
                }
            }
        }
        Ok(())
    }

    /// Rebuilds the BVH and the emitter table from the triangles.
    fn rebuild(&mut self) {
        let positions: Vec<[Vec3; 3]> = self.triangles.iter().map(|t| t.positions).collect();
        self.bvh = bvh::Bvh::build(&positions);
        self.warnings.retain(|w| !w.ends_with(COINCIDENT_WARNING));
        if let Some(n) = self.bvh.as_ref().map(|b| b.coincident).filter(|&n| n > 0) {
            self.warnings.push(format!("{n} {COINCIDENT_WARNING}"));
        }
        self.emitters = EmitterTable::new(self);
    }

    /// Adds `other` placed by `object_to_world` (applied after `other`'s own transforms),
    /// remapping its material and texture indices, then rebuilds the BVH. Fails (leaving
    /// `self` unchanged) if the transform makes a triangle degenerate.
    pub fn append(
        &mut self,
        other: Surfaces,
        object_to_world: Affine3A,
    ) -> Result<(), SurfaceError> {
        let (old_tris, old_mats, old_tex, old_meshes, old_warn) = (
            self.triangles.len(),
            self.materials.len(),
            self.textures.len(),
            self.meshes.len(),
            self.warnings.len(),
        );
        let result = self.extend(other, object_to_world);
        if result.is_err() {
            self.triangles.truncate(old_tris);
            self.materials.truncate(old_mats);
            self.textures.truncate(old_tex);
            self.meshes.truncate(old_meshes);
            self.warnings.truncate(old_warn);
            return result;
        }
        self.rebuild();
        Ok(())
    }

    /// Combines several surfaces, each placed by its own object-to-world transform, into one
    /// (BVH built once).
    pub fn merge(
        parts: impl IntoIterator<Item = (Surfaces, Affine3A)>,
    ) -> Result<Surfaces, SurfaceError> {
        let mut all = Surfaces::empty();
        for (s, xf) in parts {
            all.extend(s, xf)?;
        }
        all.rebuild();
        Ok(all)
    }

    /// Appends without rebuilding.
    fn extend(&mut self, other: Surfaces, xf: Affine3A) -> Result<(), SurfaceError> {
        let tri_offset = self.triangles.len();
        let total = tri_offset + other.triangles.len();
        if u32::try_from(total).is_err() {
            return Err(SurfaceError::TooManyTriangles {
                source_name: other
                    .meshes
                    .first()
                    .map_or(IN_MEMORY_SOURCE.to_string(), |m| m.source.clone()),
                count: total,
            });
        }
        let mat_offset = self.materials.len() as u32;
        let tex_offset = self.textures.len() as u32;
        let first_mesh = self.meshes.len();
        let identity = xf == Affine3A::IDENTITY;
        self.triangles.extend(other.triangles.iter().map(|t| {
            let mut t = if identity { *t } else { t.transformed(&xf) };
            t.material += mat_offset;
            t
        }));
        let shift = |id: Option<TextureId>| id.map(|TextureId(i)| TextureId(i + tex_offset));
        self.materials
            .extend(other.materials.into_iter().map(|mut m| {
                m.albedo_texture = shift(m.albedo_texture);
                m.emission_texture = shift(m.emission_texture);
                m
            }));
        self.textures.extend(other.textures);
        self.meshes.extend(other.meshes.into_iter().map(|mut m| {
            m.triangles =
                m.triangles.start + tri_offset as u32..m.triangles.end + tri_offset as u32;
            m
        }));
        self.warnings.extend(other.warnings);
        self.validate(first_mesh)
    }

    /// All triangles (world space).
    pub fn triangles(&self) -> &[Triangle] {
        &self.triangles
    }

    /// All materials.
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// All textures, indexed by [`TextureId`].
    pub fn textures(&self) -> &[Arc<Texture>] {
        &self.textures
    }

    /// The texture with this id, if it exists.
    pub fn texture(&self, id: TextureId) -> Option<&Texture> {
        self.textures.get(id.0 as usize).map(|t| &**t)
    }

    /// The meshes (named triangle ranges).
    pub fn meshes(&self) -> &[Mesh] {
        &self.meshes
    }

    /// Things that were skipped or ignored while loading (each names its file).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The emissive triangles, for light sampling.
    pub fn emitters(&self) -> &EmitterTable {
        &self.emitters
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Axis-aligned bounds `(min, max)` of all triangles, `None` if empty.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self.triangles.iter().flat_map(|t| t.positions);
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }

    /// The closest intersection of the ray `origin + t·dir` with `t_min ≤ t < t_max`
    /// (`dir` need not be unit; `t` is in units of `|dir|`). Both faces are hit. `None` on a
    /// miss or for non-finite / zero-direction rays.
    pub fn closest_hit(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        let bvh = self.bvh.as_ref()?;
        if !ray_ok(origin, dir, t_min, t_max) {
            return None;
        }
        let raw = bvh.closest(origin, dir, t_min, t_max)?;
        Some(self.make_hit(raw.triangle, raw.t, raw.u, raw.v, dir))
    }

    /// Whether the ray `origin + t·dir` hits any triangle with `t_min ≤ t < t_max`
    /// (shadow rays; stops at the first hit found).
    pub fn occluded(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> bool {
        match &self.bvh {
            Some(bvh) if ray_ok(origin, dir, t_min, t_max) => bvh.any(origin, dir, t_min, t_max),
            _ => false,
        }
    }

    /// Builds the [`Hit`] for triangle `triangle` at barycentrics `(u, v)` (clamped into the
    /// triangle) reached by a ray along `dir`.
    pub fn make_hit(&self, triangle: u32, t: f32, u: f32, v: f32, dir: Vec3) -> Hit {
        let tri = &self.triangles[triangle as usize];
        let (mut u, mut v) = (u.max(0.0), v.max(0.0));
        if u + v > 1.0 {
            let s = u + v;
            u /= s;
            v /= s;
        }
        let w = 1.0 - u - v;
        let [p0, p1, p2] = tri.positions;
        let position = w * p0 + u * p1 + v * p2;
        let geometric_normal = tri.geometric_normal();
        let shading_normal = tri
            .normals
            .map(|[n0, n1, n2]| (w * n0 + u * n1 + v * n2).normalize_or_zero())
            .filter(|n| *n != Vec3::ZERO)
            .unwrap_or(geometric_normal);
        let uv = tri.uvs.map(|[a, b, c]| w * a + u * b + v * c);
        Hit {
            t,
            triangle,
            u,
            v,
            position,
            geometric_normal,
            shading_normal,
            uv,
            material: tri.material,
            front_face: dir.dot(geometric_normal) < 0.0,
        }
    }

    /// Linear RGB albedo at the hit: the material's factor times its texture at the hit's UV
    /// (the factor alone when there is no texture or no UV).
    pub fn albedo_at(&self, hit: &Hit) -> Vec3 {
        let Some(m) = self.materials.get(hit.material as usize) else {
            return Vec3::ZERO;
        };
        Vec3::from(m.albedo) * self.texture_factor(m.albedo_texture, hit.uv)
    }

    /// Emitted radiance (W/(m² sr), linear RGB) leaving the hit point back along the ray:
    /// factor × texture, and zero on the back side of a single-sided material.
    pub fn emission_at(&self, hit: &Hit) -> Vec3 {
        let Some(m) = self.materials.get(hit.material as usize) else {
            return Vec3::ZERO;
        };
        if !m.is_emissive() || (!m.double_sided && !hit.front_face) {
            return Vec3::ZERO;
        }
        Vec3::from(m.emission) * self.texture_factor(m.emission_texture, hit.uv)
    }

    fn texture_factor(&self, id: Option<TextureId>, uv: Option<Vec2>) -> Vec3 {
        match (id.and_then(|id| self.texture(id)), uv) {
            (Some(tex), Some(uv)) => tex.sample(uv),
            _ => Vec3::ONE,
        }
    }
}

/// Whether a ray can be traced: finite origin and direction, non-zero direction, and a
/// non-empty, non-NaN interval.
fn ray_ok(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> bool {
    origin.is_finite() && dir.is_finite() && dir != Vec3::ZERO && t_min < t_max && !t_min.is_nan()
}
