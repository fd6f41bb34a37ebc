//! Analytic sample volumes with known optical properties, written by fumee's
//! own VDB writer (`fumee samples DIR`, and test helpers). They regenerate
//! `volumes/` exactly; nothing in `volumes/` is a hand-made binary blob.

use crate::vdb::{self, FloatGridSpec, VdbError};
use std::path::Path;

/// A box of constant `value` over index `[lo, hi]` (inclusive), stored voxel by voxel
/// (not as tiles: Cycles drops half a voxel at tile borders, see CYCLES.md).
pub fn constant_box(
    name: &str,
    voxel_size: f64,
    translation: [f64; 3],
    lo: [i32; 3],
    hi: [i32; 3],
    value: f32,
) -> FloatGridSpec {
    let mut g = FloatGridSpec::fog(name, voxel_size, translation);
    for i in lo[0]..=hi[0] {
        for j in lo[1]..=hi[1] {
            for k in lo[2]..=hi[2] {
                g.voxels.push(([i, j, k], value));
            }
        }
    }
    g
}

/// A Gaussian blob `exp(−r²/(2s²))` centred on the world origin, voxels below
/// `clip` left inactive. Optical depth through the centre: `s·√(2π)` per unit σ_t
/// (up to the clipped tails).
pub fn gaussian_blob(name: &str, s: f64, voxel_size: f64, clip: f32) -> FloatGridSpec {
    let mut g = FloatGridSpec::fog(name, voxel_size, [0.0; 3]);
    let n = ((s * (-2.0 * (clip as f64).ln()).sqrt()) / voxel_size).ceil() as i32 + 1;
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                let r2 = ((i * i + j * j + k * k) as f64) * voxel_size * voxel_size;
                let v = (-r2 / (2.0 * s * s)).exp() as f32;
                if v >= clip {
                    g.voxels.push(([i, j, k], v));
                }
            }
        }
    }
    g
}

/// The sample files fumee ships in `volumes/`, by file name.
pub fn sample_files() -> Vec<(&'static str, Vec<FloatGridSpec>)> {
    vec![
        (
            // 1 m × 1 m × 0.25 m slab of density 1 (voxel 1/32 m), centred on x = y = 0,
            // occupying z ∈ [0, 0.25] (box-filter extent). Optical depth 0.25 per unit σ_t
            // along z.
            "slab.vdb",
            vec![constant_box(
                "density",
                1.0 / 32.0,
                [-0.5 + 1.0 / 64.0, -0.5 + 1.0 / 64.0, 1.0 / 64.0],
                [0, 0, 0],
                [31, 31, 7],
                1.0,
            )],
        ),
        (
            "blob.vdb",
            vec![gaussian_blob("density", 0.25, 1.0 / 16.0, 1e-3)],
        ),
        (
            // The thesis' corridor (§3.2): 18 m × 1.2 m × 2.4 m of homogeneous smoke of
            // density 1 in 0.2 m voxels, x ∈ [0, 18], y ∈ [−0.6, 0.6], z ∈ [0, 2.4]
            // (box-filter extent).
            "corridor.vdb",
            vec![constant_box(
                "density",
                0.2,
                [0.1, -0.5, 0.1],
                [0, 0, 0],
                [89, 5, 11],
                1.0,
            )],
        ),
    ]
}

/// Writes every sample file into `dir` (created if missing).
pub fn write_samples(dir: &Path) -> Result<Vec<std::path::PathBuf>, VdbError> {
    std::fs::create_dir_all(dir).map_err(|e| VdbError::Io {
        path: dir.display().to_string(),
        message: format!("cannot create the folder: {e}"),
    })?;
    let mut written = Vec::new();
    for (file, grids) in sample_files() {
        let path = dir.join(file);
        vdb::write_float_grids(&path, &grids)?;
        written.push(path);
    }
    Ok(written)
}
