//! Blending two sparse grids of one series: `(1−w)·a + w·b` voxel by voxel, over the
//! union of both grids' bricks (for linear interpolation between simulation steps).

use super::{BRICK, ScalarGrid, SparseGrid};
use glam::IVec3;
use std::collections::BTreeSet;

/// Why two grids cannot be blended.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BlendError {
    #[error("cannot blend grid '{a}' with '{b}': {message}")]
    Incompatible {
        a: String,
        b: String,
        message: String,
    },
}

/// Largest tile (edge in voxels) voxelised into bricks by [`blend`].
pub const MAX_BLEND_TILE: i32 = 128;

/// The grid `(1−w)·a + w·b`, `w` in [0, 1]: every brick of either grid (tiles up to
/// 128³ voxels are split into bricks) holds `(1−w)·a.value(ijk) + w·b.value(ijk)` for
/// its 512 voxels, active where either grid is active; the background is blended the
/// same way. Lookups at `w = 0` and `w = 1` give exactly `a`'s and `b`'s values, and
/// `w = ½` their average. Both grids need the same transform and voxel-centre
/// convention (one simulation's steps).
pub fn blend(a: &ScalarGrid, b: &ScalarGrid, w: f32) -> Result<ScalarGrid, BlendError> {
    let fail = |message: String| BlendError::Incompatible {
        a: a.name().to_string(),
        b: b.name().to_string(),
        message,
    };
    if !w.is_finite() || !(0.0..=1.0).contains(&w) {
        return Err(fail(format!("the weight must be within [0, 1] (got {w})")));
    }
    if a.transform() != b.transform() {
        return Err(fail(
            "their index-to-world transforms differ (voxel size or origin changed between steps)"
                .into(),
        ));
    }
    if a.voxel_centre() != b.voxel_centre() {
        return Err(fail("their voxel-centre conventions differ".into()));
    }
    // Brick origins (multiples of 8) of both grids' leaves and tiles.
    let mut bricks: BTreeSet<[i32; 3]> = BTreeSet::new();
    for g in [a, b] {
        for l in 0..g.brick_count() {
            bricks.insert(g.brick_origin(l).to_array());
        }
        for t in g.tiles() {
            if t.size > MAX_BLEND_TILE {
                return Err(fail(format!(
                    "grid '{}' has a constant tile of {}³ voxels; tiles above {MAX_BLEND_TILE}³ are not supported for blending",
                    g.name(),
                    t.size
                )));
            }
            let n = (t.size / BRICK).max(1);
            for z in 0..n {
                for y in 0..n {
                    for x in 0..n {
                        bricks.insert((t.min + IVec3::new(x, y, z) * BRICK).to_array());
                    }
                }
            }
        }
    }
    let mix = |x: f32, y: f32| x * (1.0 - w) + y * w;
    // Per-grid map brick origin → leaf index, and tile coverage, for active masks.
    let leaf_index = |g: &ScalarGrid| -> std::collections::HashMap<[i32; 3], usize> {
        (0..g.brick_count())
            .map(|l| (g.brick_origin(l).to_array(), l))
            .collect()
    };
    let (la, lb) = (leaf_index(a), leaf_index(b));
    let in_tile = |g: &ScalarGrid, o: IVec3| {
        g.tiles().iter().any(|t| {
            let r = o - t.min;
            r.cmpge(IVec3::ZERO).all() && r.cmplt(IVec3::splat(t.size)).all()
        })
    };
    let mut data = crate::vdb::SparseData {
        background: mix(a.background(), b.background()),
        leaf_origins: Vec::with_capacity(bricks.len()),
        leaf_values: Vec::with_capacity(bricks.len() * 512),
        leaf_masks: Vec::with_capacity(bricks.len()),
        tiles: Vec::new(),
    };
    for o in bricks {
        let origin = IVec3::from_array(o);
        let mut mask = [0u64; 8];
        for (g, li) in [(a, &la), (b, &lb)] {
            match li.get(&o) {
                Some(&l) => {
                    for (n, word) in mask.iter_mut().enumerate() {
                        for bit in 0..64 {
                            if g.brick_voxel_active(l, n * 64 + bit) {
                                *word |= 1 << bit;
                            }
                        }
                    }
                }
                None => {
                    if in_tile(g, origin) {
                        mask = [u64::MAX; 8];
                    }
                }
            }
        }
        for x in 0..BRICK {
            for y in 0..BRICK {
                for z in 0..BRICK {
                    let ijk = origin + IVec3::new(x, y, z);
                    data.leaf_values.push(mix(a.value(ijk), b.value(ijk)));
                }
            }
        }
        data.leaf_origins.push(o);
        data.leaf_masks.push(mask);
    }
    Ok(SparseGrid::from_sparse(
        a.name(),
        data,
        *a.transform(),
        a.voxel_centre(),
    ))
}
