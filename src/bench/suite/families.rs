//! The scene families of `fumee bench suite`: each writes its scene file (and any glTF or
//! generated grid it needs) into a folder of its own. The smoke comes from `volumes/`:
//! the Mantaflow frame `fluid_data_0040.vdb` (a plume of 64 × 48 × 48 cells of 6.25 cm,
//! `density` and `flame` grids), `corridor.vdb` (a homogeneous 18 × 1.2 × 2.4 m box of
//! 20 cm voxels) and `blob.vdb` (a Gaussian blob of standard deviation 0.25 m, peak 1).

use super::super::room::{corridor, materials, write_gltf};
use super::super::{BenchError, locate};
use crate::vdb::{FloatGridSpec, write_float_grids};
use std::path::{Path, PathBuf};

/// One family: its name (as `--families` takes it), what it measures, its image size at
/// `--scale quick` (doubled in each direction at `full`) and the spp of its path-traced
/// reference at each scale (two independent halves of half as many each).
pub struct Family {
    pub name: &'static str,
    pub what: &'static str,
    pub quick_resolution: (u32, u32),
    pub reference_spp: [u32; 2],
    write: fn(&Path, (u32, u32)) -> Result<String, BenchError>,
}

impl Family {
    /// Writes the family's scene into `dir` (created) at `resolution`; returns the scene
    /// file.
    pub fn write(&self, dir: &Path, resolution: (u32, u32)) -> Result<PathBuf, BenchError> {
        std::fs::create_dir_all(dir).map_err(|e| {
            BenchError::Input(format!("{}: cannot create the folder: {e}", dir.display()))
        })?;
        let text = (self.write)(dir, resolution)?;
        let path = dir.join("scene.toml");
        crate::film::write_atomic(&path, |w| {
            w.write_all(text.as_bytes())
                .map_err(|e| crate::film::FilmError::io(&path, "write", e))
        })
        .map_err(|e| BenchError::Input(e.to_string()))?;
        Ok(path)
    }
}

/// σ_t per unit density of the plume families (as `fumee bench`'s bare-`.vdb` scale).
pub const PLUME_DENSITY_SCALE: f32 = super::super::BENCH_DENSITY_SCALE;

/// σ_t per unit density of the dense plume: 12 times the open plume's, so the optical
/// depth along the central ray is 12 × 1.95 = 23.4 ([`super::central_optical_depth`];
/// `tests/bench_suite.rs` checks that it exceeds 20).
pub const DENSE_DENSITY_SCALE: f32 = 120.0;

/// σ_t of the homogeneous corridor smoke, 1/m.
pub const CORRIDOR_SIGMA_T: f32 = 0.15;

/// The families, in the suite's order.
pub fn families() -> Vec<Family> {
    vec![
        Family {
            name: "a",
            what: "open plume (Mantaflow frame 40, σ_t 10 /m per unit density) in sun and sky, isotropic",
            quick_resolution: (72, 96),
            reference_spp: [1024, 4096],
            write: |d, r| plume(d, r, PLUME_DENSITY_SCALE, 0.0),
        },
        Family {
            name: "b1",
            what: "the open plume with Henyey–Greenstein g = 0.3",
            quick_resolution: (72, 96),
            reference_spp: [1024, 4096],
            write: |d, r| plume(d, r, PLUME_DENSITY_SCALE, 0.3),
        },
        Family {
            name: "b2",
            what: "the open plume with Henyey–Greenstein g = 0.6",
            quick_resolution: (72, 96),
            reference_spp: [1024, 4096],
            write: |d, r| plume(d, r, PLUME_DENSITY_SCALE, 0.6),
        },
        Family {
            name: "c",
            what: "dense plume (σ_t 120 /m per unit density: optical depth 23.4 along the central ray)",
            quick_resolution: (54, 72),
            reference_spp: [512, 4096],
            write: |d, r| plume(d, r, DENSE_DENSITY_SCALE, 0.0),
        },
        Family {
            name: "d",
            what: "the plume with flame emission (the frame's flame grid, 1.5 W/(m³·sr) per unit, orange) at dusk",
            quick_resolution: (72, 96),
            reference_spp: [512, 4096],
            write: flame,
        },
        Family {
            name: "e",
            what: "18 m walled corridor, five ceiling point lights, thin homogeneous smoke (σ_t 0.15 /m, corridor.vdb)",
            quick_resolution: (96, 48),
            reference_spp: [512, 2048],
            write: |d, r| corridor_scene(d, r, false),
        },
        Family {
            name: "f",
            what: "the corridor with heterogeneous smoke (a generated ceiling layer, σ_t 0.02 to 0.6 /m)",
            quick_resolution: (96, 48),
            reference_spp: [512, 2048],
            write: |d, r| corridor_scene(d, r, true),
        },
        Family {
            name: "g",
            what: "Mantaflow smoke in its 4 × 3 × 3 m room (floor, ceiling, side walls; open ends) lit by two lamps",
            quick_resolution: (80, 60),
            reference_spp: [512, 2048],
            write: cfd_room,
        },
        Family {
            name: "h",
            what: "analytic blob (blob.vdb, optical depth 2.5 through the centre), single scattering only (max_bounces = 0)",
            quick_resolution: (80, 80),
            reference_spp: [1024, 4096],
            write: blob,
        },
    ]
}

/// The absolute path of a bundled volume (the scene file is written elsewhere, against
/// which a relative path would resolve).
fn volume_file(rel: &str) -> Result<String, BenchError> {
    let p = locate(rel);
    std::fs::canonicalize(&p)
        .map(|p| format!("{:?}", p.to_string_lossy()))
        .map_err(|e| BenchError::Input(format!("{}: {e} (the suite needs it)", p.display())))
}

fn camera(position: [f32; 3], look_at: [f32; 3], fov: f32, (w, h): (u32, u32)) -> String {
    format!(
        "[camera]\nposition = {position:?}\nlook_at = {look_at:?}\nfov = {fov}\nresolution = [{w}, {h}]\n"
    )
}

/// The sun (3 W/m² from (0.4, −0.5, 0.8)) and a sky of 0.03 W/(m²·sr).
pub const SUN_AND_SKY: &str = "[[light]]\ntype = \"sun\"\ndirection_to_sun = [0.4, -0.5, 0.8]\nirradiance = 3.0\n\n[[light]]\ntype = \"environment\"\nradiance = 0.03\n";

/// The view of the plume families: from the front-left, above, looking at the plume's
/// core (the central ray crosses its stem and cap).
pub const PLUME_EYE: [f32; 3] = [2.4, -3.9, 2.3];
pub const PLUME_LOOK_AT: [f32; 3] = [1.0, 1.45, 1.35];

fn plume(_dir: &Path, res: (u32, u32), density_scale: f32, g: f32) -> Result<String, BenchError> {
    Ok(format!(
        "{}\n[[volume]]\nfile = {}\ndensity_scale = {density_scale}\nanisotropy = {g}\n\n{SUN_AND_SKY}",
        camera(PLUME_EYE, PLUME_LOOK_AT, 34.0, res),
        volume_file("volumes/fluid_data_0040.vdb")?
    ))
}

fn flame(_dir: &Path, res: (u32, u32)) -> Result<String, BenchError> {
    Ok(format!(
        "{}\n[[volume]]\nfile = {}\ndensity_scale = {PLUME_DENSITY_SCALE}\n[volume.emission]\ngrid = \"flame\"\nscale = 1.5\ncolour = [1.0, 0.45, 0.12]\n\n\
         [[light]]\ntype = \"sun\"\ndirection_to_sun = [0.8, -0.3, 0.25]\nirradiance = 0.6\n\n[[light]]\ntype = \"environment\"\nradiance = 0.01\n",
        camera(PLUME_EYE, PLUME_LOOK_AT, 34.0, res),
        volume_file("volumes/fluid_data_0040.vdb")?
    ))
}

/// Corridor geometry: 18 m long, 1.6 m wide, 2.6 m high, closed at the far end.
pub const CORRIDOR: (f32, f32, f32) = (18.0, 1.6, 2.6);

/// The heterogeneous corridor smoke: σ_t per unit density = 1 /m, voxels of 15 cm over
/// the corridor and 15–30 cm beyond it. Density `0.02 + 0.58 · s(z) · (0.7 + 0.3 n)`,
/// with `s` the smoothstep from z = 1.2 m to 2.2 m (a hot layer under the ceiling) and
/// `n ∈ [−1, 1]` a fixed sum of three sines along x, y and z (its lumps).
pub fn corridor_smoke() -> FloatGridSpec {
    let h = 0.15f64;
    let mut g = FloatGridSpec::fog("density", h, [-0.3, -0.95, -0.15]);
    let (l, _, ht) = CORRIDOR;
    let (nx, ny, nz) = (
        ((l as f64 + 0.6) / h).round() as i32,
        (1.9 / h).round() as i32,
        ((ht as f64 + 0.3) / h).round() as i32,
    );
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                let (x, y, z) = (
                    -0.3 + h * i as f64,
                    -0.95 + h * j as f64,
                    -0.15 + h * k as f64,
                );
                let t = ((z - 1.2) / 1.0).clamp(0.0, 1.0);
                let s = t * t * (3.0 - 2.0 * t);
                let n =
                    ((0.9 * x).sin() * (2.1 * y + 0.5).cos() + (1.7 * z + 0.37 * x).sin()) / 2.0;
                let d = 0.02 + 0.58 * s * (0.7 + 0.3 * n);
                g.voxels.push(([i, j, k], d as f32));
            }
        }
    }
    g
}

/// The x positions of the corridor's five ceiling lights, m.
pub const CORRIDOR_LIGHTS_X: [f32; 5] = [1.8, 5.4, 9.0, 12.6, 16.2];

fn corridor_scene(dir: &Path, res: (u32, u32), heterogeneous: bool) -> Result<String, BenchError> {
    let (l, w, h) = CORRIDOR;
    let g = write_gltf(
        dir,
        "corridor",
        &corridor((0.0, l), 0.5 * w, h, true),
        &materials(0.0),
    )?;
    let volume = if heterogeneous {
        let vdb = dir.join("smoke.vdb");
        write_float_grids(&vdb, &[corridor_smoke()])
            .map_err(|e| BenchError::Input(format!("{}: {e}", vdb.display())))?;
        "[[volume]]\nfile = \"smoke.vdb\"\ndensity_scale = 1.0\nalbedo = 0.9\n".to_string()
    } else {
        // corridor.vdb spans [0, 18] × [−0.6, 0.6] × [0, 2.4]: stretched and moved so
        // that the smoke reaches 0.3 m past every wall, floor and ceiling.
        format!(
            "[[volume]]\nfile = {}\ndensity_scale = {CORRIDOR_SIGMA_T}\nalbedo = 0.9\n[volume.transform]\nscale = [1.0333, 1.8333, 1.3333]\ntranslate = [-0.3, 0.0, -0.3]\n",
            volume_file("volumes/corridor.vdb")?
        )
    };
    let mut s = camera([0.4, 0.25, 1.55], [18.0, -0.1, 1.25], 40.0, res);
    s.push_str(&format!(
        "\n[[surface]]\nfile = {:?}\n\n{volume}",
        g.file_name().unwrap_or_default().to_string_lossy()
    ));
    for x in CORRIDOR_LIGHTS_X {
        s.push_str(&format!(
            "\n[[light]]\ntype = \"point\"\nposition = [{x}, 0.0, {}]\nintensity = 6.0\nradius = 0.05\n",
            h - 0.15
        ));
    }
    Ok(s)
}

fn cfd_room(dir: &Path, res: (u32, u32)) -> Result<String, BenchError> {
    // The Mantaflow domain: x ∈ [−2, 2], y ∈ [−1.5, 1.5], z ∈ [0, 3]; floor, ceiling and
    // the y = ±1.5 walls closed, the x ends open. The file's world is domain-local with
    // cell i centred at (i + ½) dx (dx = 6.25 cm); with voxel_centre "openvdb" the grid
    // samples voxel i at i dx, hence the half-cell shift.
    let g = write_gltf(
        dir,
        "room",
        &corridor((-2.0, 2.0), 1.5, 3.0, false),
        &materials(0.0),
    )?;
    let half = 0.5 * 0.0625;
    Ok(format!(
        "{}\n[[surface]]\nfile = {:?}\n\n[[volume]]\nfile = {}\ndensity_scale = {PLUME_DENSITY_SCALE}\n[volume.transform]\ntranslate = [{}, {}, {half}]\n\n\
         [[light]]\ntype = \"point\"\nposition = [-1.2, 0.9, 2.7]\nintensity = 8.0\nradius = 0.05\n\n\
         [[light]]\ntype = \"point\"\nposition = [1.0, -0.8, 2.7]\nintensity = 8.0\nradius = 0.05\n\n\
         [[light]]\ntype = \"environment\"\nradiance = 0.05\n",
        camera([1.9, -1.3, 1.5], [-0.9, 0.3, 1.3], 62.0, res),
        g.file_name().unwrap_or_default().to_string_lossy(),
        volume_file("volumes/fluid_data_0040.vdb")?,
        -2.0 + half,
        -1.5 + half
    ))
}

fn blob(_dir: &Path, res: (u32, u32)) -> Result<String, BenchError> {
    Ok(format!(
        "{}\n[render]\nmax_bounces = 0\n\n[[volume]]\nfile = {}\ndensity_scale = 4.0\nalbedo = 0.8\n\n{SUN_AND_SKY}",
        camera([0.0, -3.2, 0.8], [0.0, 0.0, 0.0], 38.0, res),
        volume_file("volumes/blob.vdb")?
    ))
}
