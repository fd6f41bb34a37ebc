//! The generated scenes of `fumee bench surface` and `fumee bench temporal --room`: a
//! Cornell-like box and a corridor room, written as glTF quads with a scene file.

use super::BenchError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One quad of a generated room: corner, edges (world, z up) and material index; its
/// front face is `edge_u × edge_v`.
pub(super) type Quad = ([f32; 3], [f32; 3], [f32; 3], usize);

/// A glTF material of a generated room.
pub(super) struct Mat {
    name: &'static str,
    albedo: [f32; 3],
    /// Emitted radiance W/(m²·sr) from the front face.
    emission: f32,
}

/// Writes `dir/name.gltf` (+ `name.bin`) with one mesh per material holding `quads`
/// (world z up mapped to glTF's y up: glTF = (x, z, −y), a rotation, so the windings and
/// front faces are kept). Emissive materials are one-sided.
pub(super) fn write_gltf(
    dir: &Path,
    name: &str,
    quads: &[Quad],
    mats: &[Mat],
) -> Result<PathBuf, BenchError> {
    let io = |e: std::io::Error| BenchError::Input(format!("{}: {e}", dir.display()));
    let mut bin: Vec<u8> = Vec::new();
    let (mut views, mut accessors, mut prims) = (Vec::new(), Vec::new(), Vec::new());
    for (m, _) in mats.iter().enumerate() {
        let mut pos: Vec<[f32; 3]> = Vec::new();
        let mut idx: Vec<u32> = Vec::new();
        for &(c, u, v, mi) in quads.iter().filter(|q| q.3 == m) {
            let _ = mi;
            let base = pos.len() as u32;
            for (s, t) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
                let w: [f32; 3] = std::array::from_fn(|k| c[k] + s * u[k] + t * v[k]);
                pos.push([w[0], w[2], -w[1]]);
            }
            idx.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        }
        if pos.is_empty() {
            continue;
        }
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for p in &pos {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let off = bin.len();
        for p in &pos {
            for k in p {
                bin.extend_from_slice(&k.to_le_bytes());
            }
        }
        views.push(format!(
            r#"{{"buffer":0,"byteOffset":{off},"byteLength":{}}}"#,
            pos.len() * 12
        ));
        accessors.push(format!(
            r#"{{"bufferView":{},"componentType":5126,"count":{},"type":"VEC3","min":{lo:?},"max":{hi:?}}}"#,
            views.len() - 1,
            pos.len()
        ));
        let off = bin.len();
        for i in &idx {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        views.push(format!(
            r#"{{"buffer":0,"byteOffset":{off},"byteLength":{}}}"#,
            idx.len() * 4
        ));
        accessors.push(format!(
            r#"{{"bufferView":{},"componentType":5125,"count":{},"type":"SCALAR"}}"#,
            views.len() - 1,
            idx.len()
        ));
        prims.push(format!(
            r#"{{"attributes":{{"POSITION":{}}},"indices":{},"material":{m}}}"#,
            accessors.len() - 2,
            accessors.len() - 1
        ));
    }
    let materials: Vec<String> = mats
        .iter()
        .map(|m| {
            let a = m.albedo;
            let mut s = format!(
                r#"{{"name":"{}","pbrMetallicRoughness":{{"baseColorFactor":[{},{},{},1.0],"metallicFactor":0.0,"roughnessFactor":1.0}}"#,
                m.name, a[0], a[1], a[2]
            );
            if m.emission > 0.0 {
                let _ = write!(
                    s,
                    r#","emissiveFactor":[1.0,1.0,1.0],"extensions":{{"KHR_materials_emissive_strength":{{"emissiveStrength":{}}}}}"#,
                    m.emission
                );
            }
            s + "}"
        })
        .collect();
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"extensionsUsed":["KHR_materials_emissive_strength"],"buffers":[{{"byteLength":{},"uri":"{name}.bin"}}],"bufferViews":[{}],"accessors":[{}],"materials":[{}],"meshes":[{{"name":"{name}","primitives":[{}]}}],"nodes":[{{"mesh":0}}],"scenes":[{{"nodes":[0]}}],"scene":0}}"#,
        bin.len(),
        views.join(","),
        accessors.join(","),
        materials.join(","),
        prims.join(",")
    );
    std::fs::write(dir.join(format!("{name}.bin")), &bin).map_err(io)?;
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).map_err(io)?;
    Ok(path)
}

/// An axis-aligned room `[x0, x1] × [y0, y1] × [0, h]` open toward −y (floor, ceiling,
/// back, left and right walls, faces toward the inside) with a one-sided ceiling panel
/// of side `panel` centred at (cx, cy), facing down, 1 mm below the ceiling.
fn room(x: (f32, f32), y: (f32, f32), h: f32, panel: (f32, f32, f32)) -> Vec<Quad> {
    let (x0, x1, y0, y1) = (x.0, x.1, y.0, y.1);
    let (w, d) = (x1 - x0, y1 - y0);
    let (cx, cy, s) = panel;
    vec![
        ([x0, y0, 0.0], [w, 0.0, 0.0], [0.0, d, 0.0], 0),
        ([x0, y0, h], [0.0, d, 0.0], [w, 0.0, 0.0], 0),
        ([x0, y1, 0.0], [w, 0.0, 0.0], [0.0, 0.0, h], 0),
        ([x0, y0, 0.0], [0.0, 0.0, h], [0.0, d, 0.0], 1),
        ([x1, y0, 0.0], [0.0, d, 0.0], [0.0, 0.0, h], 2),
        (
            [cx - 0.5 * s, cy - 0.5 * s, h - 1e-3],
            [0.0, s, 0.0],
            [s, 0.0, 0.0],
            3,
        ),
    ]
}

/// A corridor `[x0, x1] × [−half_width, half_width] × [0, h]`: floor, ceiling and the two
/// side walls, plus the end wall at x = x1 when `far_wall`; faces toward the inside,
/// material 0 (white).
pub(super) fn corridor(x: (f32, f32), half_width: f32, h: f32, far_wall: bool) -> Vec<Quad> {
    let (x0, x1, w) = (x.0, x.1, half_width);
    let l = x1 - x0;
    let mut q = vec![
        ([x0, -w, 0.0], [l, 0.0, 0.0], [0.0, 2.0 * w, 0.0], 0),
        ([x0, -w, h], [0.0, 2.0 * w, 0.0], [l, 0.0, 0.0], 0),
        ([x0, -w, 0.0], [0.0, 0.0, h], [l, 0.0, 0.0], 0),
        ([x0, w, 0.0], [l, 0.0, 0.0], [0.0, 0.0, h], 0),
    ];
    if far_wall {
        q.push(([x1, -w, 0.0], [0.0, 0.0, h], [0.0, 2.0 * w, 0.0], 0));
    }
    q
}

/// The box `[x0, x1] × [y0, y1] × [0, h]` (5 faces, outward), material 0.
fn short_box(x: (f32, f32), y: (f32, f32), h: f32) -> Vec<Quad> {
    let (x0, x1, y0, y1) = (x.0, x.1, y.0, y.1);
    let (w, d) = (x1 - x0, y1 - y0);
    vec![
        ([x0, y0, h], [w, 0.0, 0.0], [0.0, d, 0.0], 0),
        ([x0, y0, 0.0], [w, 0.0, 0.0], [0.0, 0.0, h], 0),
        ([x0, y1, 0.0], [0.0, 0.0, h], [w, 0.0, 0.0], 0),
        ([x0, y0, 0.0], [0.0, 0.0, h], [0.0, d, 0.0], 0),
        ([x1, y0, 0.0], [0.0, d, 0.0], [0.0, 0.0, h], 0),
    ]
}

/// The rooms' materials: White (0), Red (1), Green (2) and the ceiling Panel (3),
/// emitting `panel_radiance` W/(m²·sr) (0: not emissive).
pub(super) fn materials(panel_radiance: f32) -> [Mat; 4] {
    [
        Mat {
            name: "White",
            albedo: [0.73, 0.73, 0.73],
            emission: 0.0,
        },
        Mat {
            name: "Red",
            albedo: [0.63, 0.065, 0.05],
            emission: 0.0,
        },
        Mat {
            name: "Green",
            albedo: [0.14, 0.45, 0.09],
            emission: 0.0,
        },
        Mat {
            name: "Panel",
            albedo: [0.0, 0.0, 0.0],
            emission: panel_radiance,
        },
    ]
}

/// Writes the scene `which` into `dir`; returns the scene file and whether to mask by
/// transmittance.
pub(super) fn write_scene(
    dir: &Path,
    which: &str,
    res: (u32, u32),
) -> Result<(PathBuf, bool), BenchError> {
    let (w, h) = res;
    let (text, masked) = match which {
        "cornell" => {
            let mut quads = room((0.0, 1.0), (0.0, 1.0), 1.0, (0.5, 0.5, 0.3));
            quads.extend(short_box((0.2, 0.5), (0.45, 0.75), 0.45));
            let g = write_gltf(dir, "cornell", &quads, &materials(12.0))?;
            (
                format!(
                    "light = []\n[camera]\nposition = [0.5, -1.3, 0.5]\nlook_at = [0.5, 0.5, 0.5]\nfov = 40\nresolution = [{w}, {h}]\n\
                     [[surface]]\nfile = {:?}\n",
                    g.to_string_lossy()
                ),
                false,
            )
        }
        "corridor" => (
            corridor_room_text(dir, res, &super::locate("volumes/fluid_data_0040.vdb"), "")?,
            true,
        ),
        other => {
            return Err(BenchError::Input(format!(
                "unknown scene '{other}' (cornell, corridor)"
            )));
        }
    };
    let p = dir.join(format!("{which}.toml"));
    std::fs::write(&p, text).map_err(|e| BenchError::Input(format!("{}: {e}", p.display())))?;
    Ok((p, masked))
}

/// The corridor room's scene text (its glTF written into `dir`): the smoke `vdb` in a
/// room lit by a one-sided ceiling panel, the volume cache at its tight rung (0.25 mean
/// free path, 4 voxels) and `surface_smoke`; `cache` adds `[cache]` keys.
pub(super) fn corridor_room_text(
    dir: &Path,
    (w, h): (u32, u32),
    vdb: &Path,
    cache: &str,
) -> Result<String, BenchError> {
    let quads = room((-0.5, 2.5), (0.0, 3.5), 3.2, (1.0, 1.5, 1.0));
    let g = write_gltf(dir, "corridor_room", &quads, &materials(8.0))?;
    // Absolute: the scene file is written in another folder, against which a relative
    // path would resolve.
    let vdb = std::fs::canonicalize(vdb).map_err(|e| {
        BenchError::Input(format!(
            "{}: {e} (the corridor scene needs it)",
            vdb.display()
        ))
    })?;
    Ok(format!(
        "light = []\n[camera]\nposition = [1.0, -2.6, 1.6]\nlook_at = [1.0, 1.5, 1.3]\nfov = 60\nresolution = [{w}, {h}]\n\
         [cache]\nmax_optical_radius = 0.25\nmax_radius_voxels = 4\nsurface_smoke = true\n{cache}\
         [[surface]]\nfile = {:?}\n[[volume]]\nfile = {:?}\ndensity_scale = 10\n",
        g.to_string_lossy(),
        vdb.to_string_lossy()
    ))
}
