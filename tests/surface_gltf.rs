//! glTF loading: axis convention, node hierarchy, materials, textures, .glb, validation errors.

use fumee::surface::{Material, SurfaceError, Surfaces, Triangle, quad, srgb_to_linear};
use glam::{Affine3A, Vec2, Vec3};
use std::path::PathBuf;

// ---------------------------------------------------------------------------------------
// A tiny glTF writer for the tests.

fn base64(data: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= c.len() {
                out.push(T[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// One primitive's data.
#[derive(Clone, Default)]
struct Prim {
    positions: Vec<[f32; 3]>,
    normals: Option<Vec<[f32; 3]>>,
    uvs: Option<Vec<[f32; 2]>>,
    indices: Option<Vec<u32>>,
    mode: Option<u32>,
    material: Option<usize>,
}

/// A document under construction: meshes become accessors in one buffer.
#[derive(Default)]
struct Doc {
    bin: Vec<u8>,
    views: Vec<String>,
    accessors: Vec<String>,
    meshes: Vec<String>,
    /// Raw JSON for "nodes", "scenes", "materials", "textures", "images", "samplers", and extras.
    nodes: String,
    scenes: String,
    materials: String,
    extra: String,
}

impl Doc {
    fn push_view(&mut self, bytes: &[u8]) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.views.push(format!(
            r#"{{"buffer":0,"byteOffset":{offset},"byteLength":{}}}"#,
            bytes.len()
        ));
        self.views.len() - 1
    }

    fn accessor_f32(&mut self, data: &[f32], ncomp: usize, minmax: bool) -> usize {
        let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.push_view(&bytes);
        let ty = ["", "SCALAR", "VEC2", "VEC3"][ncomp];
        let count = data.len() / ncomp;
        let mut extra = String::new();
        if minmax {
            let mut lo = vec![f32::INFINITY; ncomp];
            let mut hi = vec![f32::NEG_INFINITY; ncomp];
            for v in data.chunks(ncomp) {
                for k in 0..ncomp {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
            extra = format!(r#","min":{lo:?},"max":{hi:?}"#);
        }
        self.accessors.push(format!(
            r#"{{"bufferView":{view},"componentType":5126,"count":{count},"type":"{ty}"{extra}}}"#
        ));
        self.accessors.len() - 1
    }

    fn accessor_u32(&mut self, data: &[u32]) -> usize {
        let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.push_view(&bytes);
        self.accessors.push(format!(
            r#"{{"bufferView":{view},"componentType":5125,"count":{},"type":"SCALAR"}}"#,
            data.len()
        ));
        self.accessors.len() - 1
    }

    fn mesh(&mut self, name: &str, prims: &[Prim]) -> usize {
        let mut ps = Vec::new();
        for p in prims {
            let flat: Vec<f32> = p.positions.iter().flatten().copied().collect();
            let pos = self.accessor_f32(&flat, 3, true);
            let mut attrs = format!(r#""POSITION":{pos}"#);
            if let Some(n) = &p.normals {
                let flat: Vec<f32> = n.iter().flatten().copied().collect();
                let a = self.accessor_f32(&flat, 3, false);
                attrs += &format!(r#","NORMAL":{a}"#);
            }
            if let Some(uv) = &p.uvs {
                let flat: Vec<f32> = uv.iter().flatten().copied().collect();
                let a = self.accessor_f32(&flat, 2, false);
                attrs += &format!(r#","TEXCOORD_0":{a}"#);
            }
            let mut s = format!(r#"{{"attributes":{{{attrs}}}"#);
            if let Some(ix) = &p.indices {
                let a = self.accessor_u32(ix);
                s += &format!(r#","indices":{a}"#);
            }
            if let Some(m) = p.mode {
                s += &format!(r#","mode":{m}"#);
            }
            if let Some(m) = p.material {
                s += &format!(r#","material":{m}"#);
            }
            s += "}";
            ps.push(s);
        }
        self.meshes.push(format!(
            r#"{{"name":"{name}","primitives":[{}]}}"#,
            ps.join(",")
        ));
        self.meshes.len() - 1
    }

    fn json(&self, buffer_uri: Option<String>) -> String {
        let uri = buffer_uri.map_or(String::new(), |u| format!(r#","uri":"{u}""#));
        let mut s = format!(
            r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"byteLength":{}{uri}}}],"bufferViews":[{}],"accessors":[{}],"meshes":[{}],"nodes":{}"#,
            self.bin.len(),
            self.views.join(","),
            self.accessors.join(","),
            self.meshes.join(","),
            self.nodes,
        );
        if !self.scenes.is_empty() {
            s += &format!(r#","scenes":{}"#, self.scenes);
        }
        if !self.materials.is_empty() {
            s += &format!(r#","materials":{}"#, self.materials);
        }
        s += &self.extra;
        s += "}";
        s
    }

    /// Writes a .gltf with the buffer as a base64 data URI.
    fn write_gltf(&self, name: &str) -> PathBuf {
        let uri = format!("data:application/octet-stream;base64,{}", base64(&self.bin));
        let path = tmp(name);
        std::fs::write(&path, self.json(Some(uri))).unwrap();
        path
    }

    /// Writes a binary .glb (JSON chunk + BIN chunk).
    fn write_glb(&self, name: &str) -> PathBuf {
        let mut json = self.json(None).into_bytes();
        while !json.len().is_multiple_of(4) {
            json.push(b' ');
        }
        let mut bin = self.bin.clone();
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut out = Vec::new();
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&json);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
        let path = tmp(name);
        std::fs::write(&path, out).unwrap();
        path
    }
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fumee_surface_tests_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Unit quad in glTF's XZ plane (y = 0), front face (+Y normal, CCW seen from +Y).
fn xz_quad(material: Option<usize>) -> Prim {
    Prim {
        positions: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, -1.0],
            [0.0, 0.0, -1.0],
        ],
        normals: Some(vec![[0.0, 1.0, 0.0]; 4]),
        uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
        indices: Some(vec![0, 1, 2, 0, 2, 3]),
        mode: None,
        material,
    }
}

/// glTF (x, y, z) → fumee (x, −z, y).
fn to_world(p: [f32; 3]) -> Vec3 {
    Vec3::new(p[0], -p[2], p[1])
}

fn close(a: Vec3, b: Vec3, eps: f32) -> bool {
    (a - b).abs().max_element() <= eps
}

// ---------------------------------------------------------------------------------------

#[test]
fn y_up_maps_to_z_up_with_node_translation() {
    let mut doc = Doc::default();
    doc.mesh("Floor", &[xz_quad(None)]);
    doc.nodes = r#"[{"mesh":0,"translation":[1.0,2.0,3.0]}]"#.into();
    doc.scenes = r#"[{"nodes":[0]}]"#.into();
    doc.extra = r#","scene":0"#.into();
    let path = doc.write_gltf("translate.gltf");
    let s = Surfaces::load(&path).unwrap();
    assert_eq!(s.len(), 2);
    assert!(s.warnings().is_empty(), "{:?}", s.warnings());
    assert_eq!(s.meshes()[0].name, "Floor");
    let quad = xz_quad(None);
    let idx = quad.indices.unwrap();
    for (k, t) in s.triangles().iter().enumerate() {
        for j in 0..3 {
            let p = quad.positions[idx[3 * k + j] as usize];
            let expected = to_world([p[0] + 1.0, p[1] + 2.0, p[2] + 3.0]);
            assert!(close(t.positions[j], expected, 1e-6), "{t:?} vs {expected}");
            // z is the glTF translation's y.
            assert!((t.positions[j].z - 2.0).abs() < 1e-6);
            assert!(close(t.normals.unwrap()[j], Vec3::Z, 1e-6));
        }
        assert!(close(t.geometric_normal(), Vec3::Z, 1e-6));
    }
    // glTF x ∈ [0, 1] + 1, z ∈ [−1, 0] + 3 → world y = −z ∈ [−3, −2].
    let (lo, hi) = s.bounds().unwrap();
    assert!(close(lo, Vec3::new(1.0, -3.0, 2.0), 1e-6), "{lo}");
    assert!(close(hi, Vec3::new(2.0, -2.0, 2.0), 1e-6), "{hi}");

    // A ray from above hits the front face at z = 2 with a +Z shading normal.
    let hit = s
        .closest_hit(Vec3::new(1.5, -2.5, 10.0), -Vec3::Z, 0.0, f32::INFINITY)
        .unwrap();
    assert!((hit.t - 8.0).abs() < 1e-5);
    assert!(hit.front_face);
    assert!(close(hit.shading_normal, Vec3::Z, 1e-6));
    assert!(close(hit.position, Vec3::new(1.5, -2.5, 2.0), 1e-5));
    // UV (glTF space): world (1.5, −2.5) ↔ glTF x = 0.5, z = −0.5 → uv (0.5, 0.5).
    assert!((hit.uv.unwrap() - Vec2::new(0.5, 0.5)).abs().max_element() < 1e-5);
    // From below: back face.
    let hit = s
        .closest_hit(Vec3::new(1.5, -2.5, -1.0), Vec3::Z, 0.0, f32::INFINITY)
        .unwrap();
    assert!(!hit.front_face);
}

#[test]
fn node_hierarchy_composes_parent_times_child() {
    let mut doc = Doc::default();
    doc.mesh("Q", &[xz_quad(None)]);
    // Parent: column-major matrix = translate(10, 0, 0) · scale(2). Child: translation (0, 1, 0).
    doc.nodes = r#"[
        {"children":[1],"matrix":[2,0,0,0, 0,2,0,0, 0,0,2,0, 10,0,0,1]},
        {"mesh":0,"translation":[0.0,1.0,0.0]},
        {"mesh":0,"scale":[-1.0,1.0,1.0],"translation":[0.0,5.0,0.0]}
    ]"#
    .into();
    doc.scenes = r#"[{"nodes":[0,2]}]"#.into();
    doc.extra = r#","scene":0"#.into();
    let s = Surfaces::load(doc.write_gltf("hierarchy.gltf")).unwrap();
    assert_eq!(s.len(), 4);
    assert_eq!(s.meshes().len(), 2);
    // Vertex (1, 0, 0) → child (1, 1, 0) → parent (12, 2, 0) → world (12, 0, 2).
    let first = &s.triangles()[0];
    assert!(
        close(first.positions[1], Vec3::new(12.0, 0.0, 2.0), 1e-5),
        "{first:?}"
    );
    // The quad is scaled by 2: its area doubles twice.
    assert!((first.area() - 2.0).abs() < 1e-5);
    for t in &s.triangles()[..2] {
        assert!(t.positions.iter().all(|p| (p.z - 2.0).abs() < 1e-5));
    }
    // Mirrored node (negative determinant): the winding is fixed so the front stays +Z.
    for t in &s.triangles()[2..] {
        assert!(t.positions.iter().all(|p| (p.z - 5.0).abs() < 1e-5));
        assert!(t.positions.iter().all(|p| p.x <= 1e-6));
        assert!(close(t.geometric_normal(), Vec3::Z, 1e-6), "{t:?}");
        assert!(close(t.normals.unwrap()[0], Vec3::Z, 1e-6));
    }
}

#[test]
fn materials_albedo_and_emission_strength() {
    let mut doc = Doc::default();
    let mut lamp = xz_quad(Some(1));
    lamp.positions.iter_mut().for_each(|p| p[1] = 3.0);
    let mut panel = xz_quad(Some(2));
    panel.positions.iter_mut().for_each(|p| p[1] = 6.0);
    let mut plain = xz_quad(None);
    plain.positions.iter_mut().for_each(|p| p[1] = 9.0);
    doc.mesh("M", &[xz_quad(Some(0)), lamp, panel, plain]);
    doc.nodes = r#"[{"mesh":0}]"#.into();
    doc.scenes = r#"[{"nodes":[0]}]"#.into();
    doc.materials = r#"[
        {"name":"Wall","pbrMetallicRoughness":{"baseColorFactor":[0.2,0.4,0.6,1.0]}},
        {"name":"Lamp","emissiveFactor":[1.0,0.5,0.25],"doubleSided":true,
         "extensions":{"KHR_materials_emissive_strength":{"emissiveStrength":4.0}}},
        {"name":"Panel","emissiveFactor":[0.5,0.5,0.5]}
    ]"#
    .into();
    doc.extra = r#","scene":0,"extensionsUsed":["KHR_materials_emissive_strength"]"#.into();
    let s = Surfaces::load(doc.write_gltf("materials.gltf")).unwrap();
    let m = s.materials();
    assert_eq!(m.len(), 4, "three materials plus glTF's default");
    assert_eq!(m[0].name, "Wall");
    assert_eq!(m[0].albedo, [0.2, 0.4, 0.6]);
    assert_eq!(m[0].emission, [0.0; 3]);
    assert_eq!(m[1].emission, [4.0, 2.0, 1.0]);
    assert!(m[1].double_sided);
    assert_eq!(m[2].emission, [0.5, 0.5, 0.5]);
    assert!(!m[2].double_sided);
    assert_eq!(m[3].albedo, [1.0, 1.0, 1.0]);

    let down = -Vec3::Z;
    let up = Vec3::Z;
    let at = |z: f32, dir: Vec3| {
        s.closest_hit(Vec3::new(0.5, 0.5, z), dir, 0.0, f32::INFINITY)
            .unwrap()
    };
    // Wall at z = 0 (hit from below, z = −1).
    let h = at(-1.0, up);
    assert!(close(s.albedo_at(&h), Vec3::new(0.2, 0.4, 0.6), 1e-6));
    assert_eq!(s.emission_at(&h), Vec3::ZERO);
    // Lamp at z = 3, double-sided: emits towards both sides.
    let h = at(2.0, up);
    assert!(!h.front_face);
    assert_eq!(s.emission_at(&h), Vec3::new(4.0, 2.0, 1.0));
    assert!(close(s.albedo_at(&h), Vec3::ONE, 0.0));
    let h = at(4.0, down);
    assert_eq!(s.emission_at(&h), Vec3::new(4.0, 2.0, 1.0));
    // Panel at z = 6, single-sided: front (+Z) only.
    let h = at(7.0, down);
    assert!(h.front_face);
    assert_eq!(s.emission_at(&h), Vec3::splat(0.5));
    let h = at(5.0, up);
    assert_eq!(s.emission_at(&h), Vec3::ZERO);
    // The emitter table holds the lamp's and the panel's triangles.
    assert_eq!(s.emitters().len(), 4);
    let lum_lamp = 0.2126 * 4.0 + 0.7152 * 2.0 + 0.0722;
    let expected = std::f64::consts::PI * (lum_lamp * 2.0 + 0.5);
    assert!((s.emitters().total_power() - expected).abs() < 1e-5 * expected);
}

#[test]
fn base_color_texture_is_srgb_decoded_and_multiplied() {
    // 2×1 PNG: left texel red, right texel sRGB grey 128.
    let img = image::RgbImage::from_raw(2, 1, vec![255, 0, 0, 128, 128, 128]).unwrap();
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let mut doc = Doc::default();
    doc.mesh("T", &[xz_quad(Some(0))]);
    doc.nodes = r#"[{"mesh":0}]"#.into();
    doc.scenes = r#"[{"nodes":[0]}]"#.into();
    doc.materials = r#"[{"pbrMetallicRoughness":{"baseColorFactor":[0.5,1.0,1.0,1.0],
        "baseColorTexture":{"index":0}}}]"#
        .into();
    doc.extra = format!(
        r#","scene":0,"textures":[{{"source":0,"sampler":0}}],"samplers":[{{"wrapS":33071,"wrapT":33071}}],"images":[{{"uri":"data:image/png;base64,{}"}}]"#,
        base64(&png)
    );
    let s = Surfaces::load(doc.write_gltf("texture.gltf")).unwrap();
    assert_eq!(s.textures().len(), 1);
    assert!(s.materials()[0].albedo_texture.is_some());
    // UV u = glTF x; world x = glTF x. Left texel centre u = 0.25, right u = 0.75.
    let hit = |x: f32| {
        s.closest_hit(Vec3::new(x, 0.5, 1.0), -Vec3::Z, 0.0, f32::INFINITY)
            .unwrap()
    };
    let left = s.albedo_at(&hit(0.25));
    assert!(close(left, Vec3::new(0.5, 0.0, 0.0), 1e-5), "{left}");
    let right = s.albedo_at(&hit(0.75));
    let g = srgb_to_linear(128.0 / 255.0);
    assert!((g - 0.2158605).abs() < 1e-5);
    assert!(close(right, Vec3::new(0.5 * g, g, g), 1e-5), "{right}");
    // Halfway between the centres: the average of the linear values (not of the encoded ones).
    let mid = s.albedo_at(&hit(0.5));
    assert!(
        close(
            mid,
            Vec3::new(0.5 * (1.0 + g) / 2.0, g / 2.0, g / 2.0),
            1e-5
        ),
        "{mid}"
    );
}

#[test]
fn glb_loads_the_same_triangles_as_gltf() {
    let mut doc = Doc::default();
    doc.mesh("Floor", &[xz_quad(None)]);
    doc.nodes =
        r#"[{"mesh":0,"translation":[0.0,1.5,0.0],"rotation":[0.0,0.7071068,0.0,0.7071068]}]"#
            .into();
    doc.scenes = r#"[{"nodes":[0]}]"#.into();
    let a = Surfaces::load(doc.write_gltf("same.gltf")).unwrap();
    let b = Surfaces::load(doc.write_glb("same.glb")).unwrap();
    assert_eq!(a.triangles(), b.triangles());
    assert_eq!(b.len(), 2);
    assert!(
        b.triangles()[0]
            .positions
            .iter()
            .all(|p| (p.z - 1.5).abs() < 1e-6)
    );
}

#[test]
fn no_default_scene_uses_all_scenes() {
    let mut doc = Doc::default();
    doc.mesh("Q", &[xz_quad(None)]);
    doc.nodes = r#"[{"mesh":0},{"mesh":0,"translation":[0,1,0]}]"#.into();
    doc.scenes = r#"[{"nodes":[0]},{"nodes":[1]}]"#.into();
    let s = Surfaces::load(doc.write_gltf("scenes.gltf")).unwrap();
    assert_eq!(s.len(), 4);
    let default = {
        doc.extra = r#","scene":1"#.into();
        Surfaces::load(doc.write_gltf("scenes_default.gltf")).unwrap()
    };
    assert_eq!(default.len(), 2);
    assert!((default.triangles()[0].positions[0].z - 1.0).abs() < 1e-6);
}

#[test]
fn points_and_lines_are_skipped_with_warnings_strips_are_converted() {
    let mut doc = Doc::default();
    let points = Prim {
        positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
        mode: Some(0),
        ..Default::default()
    };
    let lines = Prim {
        mode: Some(1),
        ..points.clone()
    };
    // A strip of 4 vertices = 2 triangles, both front-facing +Y (glTF).
    let strip = Prim {
        positions: vec![
            [0.0, 2.0, 0.0],
            [1.0, 2.0, 0.0],
            [0.0, 2.0, -1.0],
            [1.0, 2.0, -1.0],
        ],
        mode: Some(5),
        ..Default::default()
    };
    doc.mesh("Mixed", &[points, xz_quad(None), lines, strip]);
    doc.nodes = r#"[{"mesh":0}]"#.into();
    doc.scenes = r#"[{"nodes":[0]}]"#.into();
    let path = doc.write_gltf("mixed.gltf");
    let s = Surfaces::load(&path).unwrap();
    assert_eq!(s.len(), 4);
    assert_eq!(s.warnings().len(), 2, "{:?}", s.warnings());
    assert!(
        s.warnings()
            .iter()
            .all(|w| w.contains("mixed.gltf") && w.contains("Mixed"))
    );
    assert!(s.warnings()[0].contains("Points"));
    assert!(s.warnings()[1].contains("Lines"));
    for t in &s.triangles()[2..] {
        assert!(close(t.geometric_normal(), Vec3::Z, 1e-6), "{t:?}");
        assert!((t.area() - 0.5).abs() < 1e-6);
    }
}

#[test]
fn degenerate_triangles_are_an_error_naming_file_mesh_and_count() {
    let mut doc = Doc::default();
    let bad = Prim {
        positions: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0], // collinear
            [0.0, 0.0, -1.0],
        ],
        indices: Some(vec![0, 1, 3, 0, 1, 2, 3, 3, 1]),
        ..Default::default()
    };
    doc.mesh("Good", &[xz_quad(None)]);
    doc.mesh("BadMesh", &[bad]);
    doc.nodes = r#"[{"mesh":0},{"mesh":1}]"#.into();
    doc.scenes = r#"[{"nodes":[0,1]}]"#.into();
    let path = doc.write_gltf("degenerate.gltf");
    let err = Surfaces::load(&path).unwrap_err();
    match &err {
        SurfaceError::Degenerate {
            source_name,
            mesh,
            count,
            first,
        } => {
            assert!(source_name.ends_with("degenerate.gltf"));
            assert_eq!(mesh, "BadMesh");
            assert_eq!(*count, 2);
            assert_eq!(*first, 1);
        }
        other => panic!("wrong error {other:?}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains("degenerate.gltf") && msg.contains("BadMesh") && msg.contains('2'),
        "{msg}"
    );

    // A scale of zero on the node makes the good mesh degenerate too.
    doc.nodes = r#"[{"mesh":0,"scale":[1,1,0]}]"#.into();
    doc.scenes = r#"[{"nodes":[0]}]"#.into();
    let err = Surfaces::load(doc.write_gltf("flat.gltf")).unwrap_err();
    assert!(matches!(err, SurfaceError::Degenerate { ref mesh, count: 2, .. } if mesh == "Good"));

    // In memory: non-finite coordinates.
    let nan = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::new(0.0, f32::NAN, 0.0), 0);
    let err =
        Surfaces::from_triangles(vec![nan], vec![Material::diffuse("m", [0.5; 3])]).unwrap_err();
    assert!(
        matches!(err, SurfaceError::Degenerate { count: 1, .. }),
        "{err}"
    );
}

#[test]
fn missing_and_non_gltf_files_are_errors_naming_the_file() {
    let missing = tmp("does_not_exist.glb");
    let err = Surfaces::load(&missing).unwrap_err();
    assert!(matches!(err, SurfaceError::NotFound { .. }));
    assert!(err.to_string().contains("does_not_exist.glb"), "{err}");

    let text = tmp("notes.gltf");
    std::fs::write(&text, "hello, I am not glTF").unwrap();
    let err = Surfaces::load(&text).unwrap_err();
    assert!(matches!(err, SurfaceError::NotGltf { .. }), "{err:?}");
    assert!(err.to_string().contains("notes.gltf"), "{err}");

    let json = tmp("empty.gltf");
    std::fs::write(&json, "{}").unwrap();
    let err = Surfaces::load(&json).unwrap_err();
    assert!(matches!(err, SurfaceError::NotGltf { .. }), "{err:?}");
    assert!(err.to_string().contains("empty.gltf"), "{err}");

    let garbage_glb = tmp("broken.glb");
    std::fs::write(&garbage_glb, b"glTF\x02\0\0\0\xff\xff").unwrap();
    let err = Surfaces::load(&garbage_glb).unwrap_err();
    assert!(err.to_string().contains("broken.glb"), "{err}");

    // A .gltf whose buffer file is missing.
    let dangling = tmp("dangling.gltf");
    std::fs::write(
        &dangling,
        r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":4,"uri":"nowhere.bin"}]}"#,
    )
    .unwrap();
    let err = Surfaces::load(&dangling).unwrap_err();
    assert!(matches!(err, SurfaceError::Gltf { .. }), "{err:?}");
    assert!(err.to_string().contains("dangling.gltf"), "{err}");
}

#[test]
fn index_out_of_range_is_an_error() {
    let mut doc = Doc::default();
    let mut p = xz_quad(None);
    p.indices = Some(vec![0, 1, 7]);
    doc.mesh("Oops", &[p]);
    doc.nodes = r#"[{"mesh":0}]"#.into();
    doc.scenes = r#"[{"nodes":[0]}]"#.into();
    let err = Surfaces::load(doc.write_gltf("oob.gltf")).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("oob.gltf") && msg.contains("Oops") && msg.contains('7'),
        "{msg}"
    );
}

#[test]
fn append_and_merge_place_files_and_remap_materials() {
    let mut doc = Doc::default();
    doc.mesh("Q", &[xz_quad(Some(0))]);
    doc.nodes = r#"[{"mesh":0}]"#.into();
    doc.scenes = r#"[{"nodes":[0]}]"#.into();
    doc.materials =
        r#"[{"name":"Red","pbrMetallicRoughness":{"baseColorFactor":[1,0,0,1]}}]"#.into();
    let file = doc.write_glb("part.glb");

    let floor = quad(
        Vec3::new(-5.0, -5.0, 0.0),
        Vec3::X * 10.0,
        Vec3::Y * 10.0,
        0,
    );
    let mut s =
        Surfaces::from_triangles(floor.to_vec(), vec![Material::diffuse("Floor", [0.3; 3])])
            .unwrap();
    let shift = Affine3A::from_translation(Vec3::new(0.0, 0.0, 2.0));
    s.append(Surfaces::load(&file).unwrap(), shift).unwrap();
    assert_eq!(s.len(), 4);
    assert_eq!(s.materials().len(), 2);
    assert_eq!(s.triangles()[2].material, 1);
    assert_eq!(s.meshes().len(), 2);
    assert_eq!(s.meshes()[1].triangles, 2..4);
    let h = s
        .closest_hit(Vec3::new(0.5, 0.5, 5.0), -Vec3::Z, 0.0, f32::INFINITY)
        .unwrap();
    assert!((h.position.z - 2.0).abs() < 1e-6);
    assert_eq!(s.albedo_at(&h), Vec3::new(1.0, 0.0, 0.0));
    // Outside the small quad the floor is hit.
    let h = s
        .closest_hit(Vec3::new(3.0, 3.0, 5.0), -Vec3::Z, 0.0, f32::INFINITY)
        .unwrap();
    assert_eq!(s.albedo_at(&h), Vec3::splat(0.3));

    // merge: two copies side by side.
    let m = Surfaces::merge([
        (Surfaces::load(&file).unwrap(), Affine3A::IDENTITY),
        (
            Surfaces::load(&file).unwrap(),
            Affine3A::from_translation(Vec3::new(5.0, 0.0, 0.0)),
        ),
    ])
    .unwrap();
    assert_eq!(m.len(), 4);
    assert_eq!(m.materials().len(), 2);
    assert_eq!(m.triangles()[3].material, 1);
    assert!(
        m.closest_hit(Vec3::new(5.5, 0.5, 1.0), -Vec3::Z, 0.0, f32::INFINITY)
            .is_some()
    );

    // A transform that flattens the part fails and leaves `s` unchanged.
    let before = s.len();
    let err = s.append(
        Surfaces::load(&file).unwrap(),
        Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0)),
    );
    assert!(matches!(err, Err(SurfaceError::Degenerate { .. })));
    assert_eq!(s.len(), before);
    assert_eq!(s.materials().len(), 2);
}
