//! The surfaces of a scene: triangles grouped in meshes, materials and textures, with
//! their BVH and emitter table; building them (glTF, in memory, appending, merging) and
//! reading them.

use super::{
    EmitterTable, IN_MEMORY_SOURCE, Material, SurfaceError, Texture, TextureId, Triangle, bvh,
    gltf_load,
};
use glam::{Affine3A, Vec3};
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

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

/// The end of the warning for triangles that coincide with an earlier one (the BVH
/// leaves them out: rays see the first of each coincident set).
const COINCIDENT_WARNING: &str = "triangle(s) coincide with an earlier triangle (the same three vertices) and are ignored: rays hit the first of each";

/// Triangles, materials, textures, a BVH and the emitter table.
pub struct Surfaces {
    pub(super) triangles: Vec<Triangle>,
    pub(super) materials: Vec<Material>,
    textures: Vec<Arc<Texture>>,
    meshes: Vec<Mesh>,
    warnings: Vec<String>,
    pub(super) bvh: Option<bvh::Bvh>,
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

    /// Multiplies every material's emission by `k` (e.g. `1/683` to read values given in
    /// cd/m² as radiance W/(m²·sr)) and rebuilds the emitter table.
    pub fn scale_emission(&mut self, k: f32) {
        for m in &mut self.materials {
            m.emission = m.emission.map(|e| e * k);
        }
        self.emitters = EmitterTable::new(self);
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
}
