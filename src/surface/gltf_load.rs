//! glTF 2.0 (.gltf / .glb) loading: scene graph traversal, primitive reading, materials.

use super::{
    MAX_NODE_DEPTH, Material, Mesh, SurfaceError, Surfaces, Texture, TextureId, Triangle,
    gltf_to_world,
};
use glam::{Affine3A, Mat4, Vec2, Vec3};
use gltf::mesh::Mode;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// State shared while walking one file.
struct Loader<'a> {
    path: &'a Path,
    source: String,
    buffers: Vec<gltf::buffer::Data>,
    images: Vec<gltf::image::Data>,
    triangles: Vec<Triangle>,
    meshes: Vec<Mesh>,
    materials: Vec<Material>,
    /// Texture coordinate set used by each document material (base colour's, else emission's).
    material_uv_set: Vec<u32>,
    default_material: Option<u32>,
    textures: Vec<Arc<Texture>>,
    texture_cache: HashMap<(usize, super::Wrap, super::Wrap), TextureId>,
    warnings: Vec<String>,
}

/// Loads a glTF file; see [`Surfaces::load`].
pub(crate) fn load(path: &Path) -> Result<Surfaces, SurfaceError> {
    let bytes = std::fs::read(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => SurfaceError::NotFound {
            path: path.to_path_buf(),
        },
        _ => SurfaceError::Io {
            path: path.to_path_buf(),
            source: e,
        },
    })?;
    let not_gltf = |reason: String| SurfaceError::NotGltf {
        path: path.to_path_buf(),
        reason,
    };
    let is_glb = bytes.starts_with(b"glTF");
    let first = bytes.iter().find(|b| !b.is_ascii_whitespace());
    // Skip a UTF-8 byte-order mark when checking for JSON.
    let is_json = first == Some(&b'{') || bytes.starts_with(&[0xEF, 0xBB, 0xBF]);
    if !is_glb && !is_json {
        return Err(not_gltf(
            "neither JSON nor binary glTF (no 'glTF' magic)".to_string(),
        ));
    }
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| not_gltf(e.to_string()))?;
    drop(bytes);
    let base = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let gltf_err = |source: gltf::Error| SurfaceError::Gltf {
        path: path.to_path_buf(),
        source,
    };
    let gltf::Gltf { document, blob } = gltf;
    let buffers = gltf::import_buffers(&document, Some(base), blob).map_err(gltf_err)?;
    let images = gltf::import_images(&document, Some(base), &buffers).map_err(gltf_err)?;

    let mut loader = Loader {
        path,
        source: path.display().to_string(),
        buffers,
        images,
        triangles: Vec::new(),
        meshes: Vec::new(),
        materials: Vec::new(),
        material_uv_set: Vec::new(),
        default_material: None,
        textures: Vec::new(),
        texture_cache: HashMap::new(),
        warnings: Vec::new(),
    };
    for ext in document.extensions_required() {
        if ext != "KHR_materials_emissive_strength" {
            loader.warn(format!(
                "required extension {ext} is not supported and is ignored"
            ));
        }
    }
    for ext in document.extensions_used() {
        if ext == "KHR_texture_transform" {
            loader.warn("KHR_texture_transform is ignored".to_string());
        }
    }
    for m in document.materials() {
        let mat = loader.material(&m)?;
        loader.materials.push(mat);
    }
    let roots: Vec<gltf::Node> = match document.default_scene() {
        Some(scene) => scene.nodes().collect(),
        None => document.scenes().flat_map(|s| s.nodes()).collect(),
    };
    if roots.is_empty() {
        loader.warn("no scene nodes: nothing loaded".to_string());
    }
    let to_world = Mat4::from(gltf_to_world());
    for node in roots {
        loader.node(&node, to_world, 0)?;
    }
    Surfaces::from_parts(
        loader.triangles,
        loader.materials,
        loader.textures,
        loader.meshes,
        loader.warnings,
    )
}

impl Loader<'_> {
    fn warn(&mut self, msg: String) {
        self.warnings.push(format!("{}: {msg}", self.source));
    }

    /// Converts a glTF material (textures loaded and cached); fails on values out of
    /// range ([`Material::check_values`]).
    fn material(&mut self, m: &gltf::Material) -> Result<Material, SurfaceError> {
        let name = m.name().map_or_else(
            || format!("material #{}", m.index().unwrap_or(0)),
            str::to_string,
        );
        let pbr = m.pbr_metallic_roughness();
        let bc = pbr.base_color_factor();
        let strength = m.emissive_strength().unwrap_or(1.0);
        let emission = m.emissive_factor().map(|e| e * strength);
        let albedo = [bc[0], bc[1], bc[2]];
        Material::check_values(albedo, emission).map_err(|(field, reason)| {
            let gltf_name = match field {
                "albedo" => "baseColorFactor",
                _ => "emissiveFactor × emissiveStrength",
            };
            SurfaceError::MaterialValue {
                source_name: self.source.clone(),
                material: name.clone(),
                reason: format!("{field} ({gltf_name}) {reason}"),
            }
        })?;
        let base_tex = pbr.base_color_texture();
        let emis_tex = m.emissive_texture();
        let set = match (&base_tex, &emis_tex) {
            (Some(b), Some(e)) => {
                if b.tex_coord() != e.tex_coord() {
                    self.warn(format!(
                        "material \"{name}\": emissive texture uses TEXCOORD_{} but base colour uses TEXCOORD_{}; using the latter for both",
                        e.tex_coord(),
                        b.tex_coord()
                    ));
                }
                b.tex_coord()
            }
            (Some(b), None) => b.tex_coord(),
            (None, Some(e)) => e.tex_coord(),
            (None, None) => 0,
        };
        self.material_uv_set.push(set);
        match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => {}
            mode => self.warn(format!(
                "material \"{name}\": alpha mode {mode:?} is ignored (surfaces are opaque)"
            )),
        }
        let albedo_texture = base_tex.and_then(|t| self.texture(&t.texture(), &name));
        let emission_texture = emis_tex.and_then(|t| self.texture(&t.texture(), &name));
        Ok(Material {
            albedo,
            emission,
            albedo_texture,
            emission_texture,
            double_sided: m.double_sided(),
            name,
        })
    }

    /// The texture for a glTF texture (one per image and wrap modes).
    fn texture(&mut self, t: &gltf::texture::Texture, material: &str) -> Option<TextureId> {
        let image = t.source().index();
        let sampler = t.sampler();
        let key = (image, sampler.wrap_s().into(), sampler.wrap_t().into());
        if let Some(&id) = self.texture_cache.get(&key) {
            return Some(id);
        }
        let Some(mut tex) = self.images.get(image).and_then(Texture::from_gltf) else {
            self.warn(format!(
                "material \"{material}\": image {image} cannot be used as a texture; ignored"
            ));
            return None;
        };
        tex.wrap_u = key.1;
        tex.wrap_v = key.2;
        let id = TextureId(self.textures.len() as u32);
        self.textures.push(Arc::new(tex));
        self.texture_cache.insert(key, id);
        Some(id)
    }

    fn default_material(&mut self) -> u32 {
        if let Some(i) = self.default_material {
            return i;
        }
        let i = self.materials.len() as u32;
        self.materials
            .push(Material::diffuse("default", [1.0, 1.0, 1.0]));
        self.material_uv_set.push(0);
        self.default_material = Some(i);
        i
    }

    /// Walks a node and its children with `parent` = world transform of the parent
    /// (including the Y-up → Z-up rotation).
    fn node(&mut self, node: &gltf::Node, parent: Mat4, depth: usize) -> Result<(), SurfaceError> {
        if depth > MAX_NODE_DEPTH {
            return Err(SurfaceError::NodeDepth {
                path: self.path.to_path_buf(),
                depth: MAX_NODE_DEPTH,
            });
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if node.skin().is_some() {
            self.warn(format!(
                "node \"{}\": skinning is ignored (rest pose used)",
                node.name().unwrap_or("?")
            ));
        }
        if let Some(mesh) = node.mesh() {
            self.mesh(node, &mesh, world)?;
        }
        for child in node.children() {
            self.node(&child, world, depth + 1)?;
        }
        Ok(())
    }

    /// Adds the triangles of one mesh instance.
    fn mesh(
        &mut self,
        node: &gltf::Node,
        mesh: &gltf::Mesh,
        world: Mat4,
    ) -> Result<(), SurfaceError> {
        let name = mesh
            .name()
            .or(node.name())
            .map_or_else(|| format!("mesh #{}", mesh.index()), str::to_string);
        let xf = Affine3A::from_mat4(world);
        if !world.is_finite() {
            return Err(SurfaceError::Degenerate {
                source_name: self.source.clone(),
                mesh: name,
                count: mesh.primitives().count(),
                first: 0,
            });
        }
        let start = self.triangles.len();
        for prim in mesh.primitives() {
            self.primitive(&name, &prim, &xf)?;
        }
        let end = self.triangles.len();
        if u32::try_from(end).is_err() {
            return Err(SurfaceError::TooManyTriangles {
                source_name: self.source.clone(),
                count: end,
            });
        }
        if end > start {
            self.meshes.push(Mesh {
                name,
                source: self.source.clone(),
                triangles: start as u32..end as u32,
            });
        }
        Ok(())
    }

    fn primitive(
        &mut self,
        mesh: &str,
        prim: &gltf::Primitive,
        xf: &Affine3A,
    ) -> Result<(), SurfaceError> {
        let mode = prim.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            self.warn(format!(
                "mesh \"{mesh}\": primitive {} has mode {mode:?} (not triangles); skipped",
                prim.index()
            ));
            return Ok(());
        }
        if prim.morph_targets().len() > 0 {
            self.warn(format!(
                "mesh \"{mesh}\": morph targets are ignored (base shape used)"
            ));
        }
        let material = match prim.material().index() {
            Some(i) if i < self.materials.len() => i as u32,
            _ => self.default_material(),
        };
        let uv_set = self.material_uv_set[material as usize];
        let invalid = |reason: String| SurfaceError::InvalidPrimitive {
            source_name: self.source.clone(),
            mesh: mesh.to_string(),
            reason,
        };
        let buffers = &self.buffers;
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
        let Some(positions) = reader.read_positions() else {
            self.warn(format!(
                "mesh \"{mesh}\": primitive {} has no POSITION; skipped",
                prim.index()
            ));
            return Ok(());
        };
        let positions: Vec<Vec3> = positions.map(Vec3::from).collect();
        let n = positions.len();
        let normals: Option<Vec<Vec3>> =
            reader.read_normals().map(|it| it.map(Vec3::from).collect());
        let uvs: Option<Vec<Vec2>> = reader
            .read_tex_coords(uv_set)
            .map(|it| it.into_f32().map(Vec2::from).collect());
        if let Some(ns) = &normals
            && ns.len() != n
        {
            return Err(invalid(format!(
                "primitive {}: {} normals for {n} positions",
                prim.index(),
                ns.len()
            )));
        }
        if let Some(uv) = &uvs
            && uv.len() != n
        {
            return Err(invalid(format!(
                "primitive {}: {} texture coordinates for {n} positions",
                prim.index(),
                uv.len()
            )));
        }
        let indices: Vec<u32> = match reader.read_indices() {
            Some(it) => it.into_u32().collect(),
            None => (0..n as u32).collect(),
        };
        if let Some(&bad) = indices.iter().find(|&&i| i as usize >= n) {
            return Err(invalid(format!(
                "primitive {}: index {bad} out of range ({n} vertices)",
                prim.index()
            )));
        }
        let tris: Vec<[u32; 3]> = match mode {
            Mode::Triangles => indices
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
            Mode::TriangleStrip => (2..indices.len())
                .map(|i| {
                    if i % 2 == 0 {
                        [indices[i - 2], indices[i - 1], indices[i]]
                    } else {
                        [indices[i - 1], indices[i - 2], indices[i]]
                    }
                })
                .collect(),
            _ => (2..indices.len())
                .map(|i| [indices[0], indices[i - 1], indices[i]])
                .collect(),
        };
        if mode == Mode::Triangles && !indices.len().is_multiple_of(3) {
            self.warn(format!(
                "mesh \"{mesh}\": primitive {}: {} indices is not a multiple of 3; last {} ignored",
                prim.index(),
                indices.len(),
                indices.len() % 3
            ));
        }
        for [a, b, c] in tris {
            let (a, b, c) = (a as usize, b as usize, c as usize);
            let mut t = Triangle::new(positions[a], positions[b], positions[c], material);
            if let Some(ns) = &normals {
                t.normals = Some([ns[a], ns[b], ns[c]]);
            }
            if let Some(uv) = &uvs {
                t.uvs = Some([uv[a], uv[b], uv[c]]);
            }
            self.triangles.push(t.transformed(xf));
        }
        Ok(())
    }
}
