//! Loading a named grid of a `.vdb` file into a [`SparseGrid`], with the checks
//! a renderer needs: affine transform, finite values.

use super::{IndexTransform, ScalarGrid, SparseGrid, Vec3Grid, VoxelCentre};
use crate::vdb::{GridDescriptor, GridTransform, VdbError, VdbFile};
use glam::IVec3;
use rayon::prelude::*;

/// Why a grid could not be loaded. Every message names the file and the grid.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error(transparent)]
    Vdb(#[from] VdbError),
    #[error(
        "{path}: grid '{grid}' has a non-affine transform ({map_type}); only linear (affine) transforms are supported"
    )]
    NonAffine {
        path: String,
        grid: String,
        map_type: String,
    },
    #[error("{path}: grid '{grid}': {message}")]
    BadTransform {
        path: String,
        grid: String,
        message: String,
    },
    #[error("{path}: grid '{grid}' has {report}; pass --sanitize to replace them with 0")]
    NonFinite {
        path: String,
        grid: String,
        report: NonFiniteReport,
    },
}

/// Counts of non-finite values in a grid, with the first voxel of each kind.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct NonFiniteReport {
    pub nan: u64,
    pub pos_inf: u64,
    pub neg_inf: u64,
    pub first_nan: Option<[i32; 3]>,
    pub first_pos_inf: Option<[i32; 3]>,
    pub first_neg_inf: Option<[i32; 3]>,
}

impl NonFiniteReport {
    /// True when the grid holds no NaN or infinite active value.
    pub fn is_clean(&self) -> bool {
        self.nan + self.pos_inf + self.neg_inf == 0
    }

    /// Counts the non-finite active values of a scalar grid; the first voxel of each kind
    /// is the first in brick order, then tile order (as [`SparseGrid::for_each_active`]).
    /// Only the bricks the grid found a non-finite value in when it was built
    /// ([`SparseGrid::non_finite_bricks`]) are looked at, voxel by voxel, in parallel.
    pub fn of(grid: &ScalarGrid) -> Self {
        let bricks: Vec<NonFiniteReport> = (grid.non_finite_bricks().par_iter())
            .map(|&b| {
                let b = b as usize;
                let values = grid.brick_values(b);
                let mut r = NonFiniteReport::default();
                let origin = grid.brick_origin(b);
                for n in super::active_offsets(grid.brick_mask(b)) {
                    r.add(origin + super::local_of_offset(n), 1, values[n]);
                }
                r
            })
            .collect();
        let mut r = NonFiniteReport::default();
        for b in bricks {
            r.nan += b.nan;
            r.pos_inf += b.pos_inf;
            r.neg_inf += b.neg_inf;
            r.first_nan = r.first_nan.or(b.first_nan);
            r.first_pos_inf = r.first_pos_inf.or(b.first_pos_inf);
            r.first_neg_inf = r.first_neg_inf.or(b.first_neg_inf);
        }
        for t in grid.tiles() {
            r.add(t.min, t.size, t.value);
        }
        r
    }

    /// Counts one active cube of `edge`³ voxels from `ijk` holding `v`.
    fn add(&mut self, ijk: IVec3, edge: i32, v: f32) {
        let n = (edge as u64).pow(3);
        let at = Some(ijk.to_array());
        if v.is_nan() {
            self.nan += n;
            self.first_nan = self.first_nan.or(at);
        } else if v == f32::INFINITY {
            self.pos_inf += n;
            self.first_pos_inf = self.first_pos_inf.or(at);
        } else if v == f32::NEG_INFINITY {
            self.neg_inf += n;
            self.first_neg_inf = self.first_neg_inf.or(at);
        }
    }
}

impl std::fmt::Display for NonFiniteReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut parts = Vec::new();
        let at = |c: Option<[i32; 3]>| {
            c.map(|c| format!(" (first at ijk {},{},{})", c[0], c[1], c[2]))
                .unwrap_or_default()
        };
        if self.nan > 0 {
            parts.push(format!("{} NaN voxel(s){}", self.nan, at(self.first_nan)));
        }
        if self.pos_inf > 0 {
            parts.push(format!(
                "{} +inf voxel(s){}",
                self.pos_inf,
                at(self.first_pos_inf)
            ));
        }
        if self.neg_inf > 0 {
            parts.push(format!(
                "{} -inf voxel(s){}",
                self.neg_inf,
                at(self.first_neg_inf)
            ));
        }
        f.write_str(&parts.join(", "))
    }
}

/// The number of active voxels of a vector grid with a non-finite component (tiles
/// counted voxel by voxel) and the first of them in [`SparseGrid::for_each_active`]
/// order. Only the bricks the grid found a non-finite component in when it was built
/// ([`SparseGrid::non_finite_bricks`]) are scanned, voxel by voxel, in parallel; the
/// per-brick results are combined in brick order, then the tiles, so the first voxel is
/// the sequential walk's.
fn vec3_non_finite(grid: &Vec3Grid) -> (u64, Option<[i32; 3]>) {
    let bricks: Vec<(u64, [i32; 3])> = (grid.non_finite_bricks().par_iter())
        .filter_map(|&b| {
            let b = b as usize;
            let values = grid.brick_values(b);
            let origin = grid.brick_origin(b);
            let mut bad = super::active_offsets(grid.brick_mask(b))
                .filter(|&n| !values[n].is_finite())
                .map(|n| origin + super::local_of_offset(n));
            let first = bad.next()?;
            Some((1 + bad.count() as u64, first.to_array()))
        })
        .collect();
    let mut bad: u64 = bricks.iter().map(|b| b.0).sum();
    let mut first = bricks.first().map(|b| b.1);
    for t in grid.tiles() {
        if !t.value.is_finite() {
            bad += (t.size as u64).pow(3);
            first = first.or(Some(t.min.to_array()));
        }
    }
    (bad, first)
}

/// How to treat non-finite values when loading.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NonFinitePolicy {
    /// Refuse the grid with [`LoadError::NonFinite`].
    #[default]
    Refuse,
    /// Replace NaN and ±inf (stored anywhere, active or not) by 0.
    Sanitize,
    /// Keep them (for inspection only).
    Keep,
}

/// The index↔world transform of grid `d`, refused when it is not affine.
pub(crate) fn transform_of(
    file: &VdbFile,
    d: &GridDescriptor,
) -> Result<IndexTransform, LoadError> {
    let path = file.path().display().to_string();
    match &d.transform {
        GridTransform::Affine { index_to_world } => {
            IndexTransform::from_openvdb_rows(index_to_world).map_err(|e| LoadError::BadTransform {
                path,
                grid: d.unique_name.clone(),
                message: e.to_string(),
            })
        }
        GridTransform::NonAffine { map_type } => Err(LoadError::NonAffine {
            path,
            grid: d.unique_name.clone(),
            map_type: map_type.clone(),
        }),
    }
}

/// Reads scalar grid `name` of an open file into a [`ScalarGrid`].
pub fn load_scalar(
    file: &VdbFile,
    name: &str,
    centre: VoxelCentre,
    policy: NonFinitePolicy,
) -> Result<ScalarGrid, LoadError> {
    let d = file.find_grid(name)?;
    let transform = transform_of(file, d)?;
    // Each brick is summarised by the task that decoded it, while its values are in cache.
    let (data, per_brick) = file.read_scalar_grid_with(&d.unique_name, |o, mask, values| {
        super::BrickSummary::of(IVec3::from_array(o), mask, values)
    })?;
    let mut grid = SparseGrid::from_summarised(&d.unique_name, data, per_brick, transform, centre);
    match policy {
        NonFinitePolicy::Keep => {}
        NonFinitePolicy::Refuse => {
            let report = NonFiniteReport::of(&grid);
            if !report.is_clean() {
                return Err(LoadError::NonFinite {
                    path: file.path().display().to_string(),
                    grid: d.unique_name.clone(),
                    report,
                });
            }
        }
        NonFinitePolicy::Sanitize => grid.map_values(|v| if v.is_finite() { v } else { 0.0 }),
    }
    Ok(grid)
}

/// Reads vec3 grid `name` of an open file into a [`Vec3Grid`]; non-finite
/// components are refused or zeroed like scalars.
pub fn load_vec3(
    file: &VdbFile,
    name: &str,
    centre: VoxelCentre,
    policy: NonFinitePolicy,
) -> Result<Vec3Grid, LoadError> {
    let d = file.find_grid(name)?;
    let transform = transform_of(file, d)?;
    let data = file.read_vec3_grid(&d.unique_name)?;
    let mut grid = Vec3Grid::from_sparse_xyz(&d.unique_name, data, transform, centre);
    match policy {
        NonFinitePolicy::Keep => {}
        NonFinitePolicy::Refuse => {
            let (bad, first) = vec3_non_finite(&grid);
            if bad > 0 {
                return Err(LoadError::NonFinite {
                    path: file.path().display().to_string(),
                    grid: d.unique_name.clone(),
                    report: NonFiniteReport {
                        nan: bad,
                        first_nan: first,
                        ..Default::default()
                    },
                });
            }
        }
        NonFinitePolicy::Sanitize => {
            grid.map_values(|v| if v.is_finite() { v } else { glam::Vec3::ZERO })
        }
    }
    Ok(grid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vdb::SparseData;

    /// The counts and first voxels of the report, and the grid's active range (kept from
    /// its construction), are those of a sequential walk over
    /// [`SparseGrid::for_each_active`]: NaN, +inf and −inf in active and inactive voxels
    /// (only active ones count), bricks without an active voxel, a tile; and again after
    /// sanitising, which leaves no non-finite brick.
    #[test]
    fn scalar_scan_and_active_range_match_the_sequential_walk() {
        let mut rng = crate::sampling::Rng::new(23);
        for (bricks, rate) in [(0usize, 0.0f32), (50, 0.0), (50, 0.003), (300, 0.001)] {
            let mut data = SparseData {
                background: 0.0f32,
                leaf_origins: Vec::new(),
                leaf_values: Vec::new(),
                leaf_masks: Vec::new(),
                tiles: vec![([800, 0, 0], 8, 0.25)],
            };
            for b in 0..bricks as i32 {
                data.leaf_origins.push([8 * (b % 7), 8 * (b / 7), 0]);
                let mut mask = [0u64; 8];
                let p_active = if b % 5 == 0 { 0.0 } else { 0.6 };
                for m in 0..512 {
                    // Values in [−2, 3): the range's ends come from the active voxels.
                    let mut v = rng.uniform() * 5.0 - 2.0;
                    if rng.uniform() < rate {
                        v = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][m % 3];
                    }
                    data.leaf_values.push(v);
                    if rng.uniform() < p_active {
                        mask[m / 64] |= 1 << (m % 64);
                    }
                }
                data.leaf_masks.push(mask);
            }
            let t = IndexTransform::uniform(0.1, glam::DVec3::ZERO);
            let mut grid = ScalarGrid::from_sparse("d", data, t, VoxelCentre::OpenVdb);
            for pass in 0..2 {
                let mut want = NonFiniteReport::default();
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                grid.for_each_active(|ijk, edge, v| {
                    want.add(ijk, edge, v);
                    lo = lo.min(v);
                    hi = hi.max(v);
                });
                if rate > 0.0 && pass == 0 {
                    assert!(!want.is_clean());
                }
                assert_eq!(NonFiniteReport::of(&grid), want, "{bricks} bricks");
                assert_eq!(grid.active_range(), Some((lo, hi)), "{bricks} bricks");
                grid.map_values(|v| if v.is_finite() { v } else { 0.0 });
                assert!(grid.non_finite_bricks().is_empty());
            }
        }
    }

    /// The parallel scan counts and locates the non-finite vectors as the sequential walk
    /// over [`SparseGrid::for_each_active`] does: NaN, +inf and −inf components, in active
    /// and inactive voxels (only active ones count), and in a tile.
    #[test]
    fn vec3_scan_matches_the_sequential_walk() {
        let mut rng = crate::sampling::Rng::new(11);
        for (bricks, rate) in [(0usize, 0.0f32), (40, 0.0), (40, 0.002), (400, 0.0005)] {
            let mut data = SparseData {
                background: [0.0f32; 3],
                leaf_origins: Vec::new(),
                leaf_values: Vec::new(),
                leaf_masks: Vec::new(),
                tiles: vec![([800, 0, 0], 8, [1.0, 2.0, 3.0])],
            };
            if bricks == 400 {
                data.tiles
                    .push(([808, 0, 0], 8, [f32::NEG_INFINITY, 0.0, 0.0]));
            }
            for b in 0..bricks as i32 {
                data.leaf_origins.push([8 * (b % 9), 8 * (b / 9), 0]);
                let mut mask = [0u64; 8];
                for m in 0..512 {
                    let mut v = [rng.uniform(), rng.uniform(), rng.uniform()];
                    if rng.uniform() < rate {
                        let c = (rng.uniform() * 3.0) as usize % 3;
                        v[c] = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][m % 3];
                    }
                    data.leaf_values.push(v);
                    if rng.uniform() < 0.6 {
                        mask[m / 64] |= 1 << (m % 64);
                    }
                }
                data.leaf_masks.push(mask);
            }
            let t = IndexTransform::uniform(0.1, glam::DVec3::ZERO);
            let grid = Vec3Grid::from_sparse_xyz("v", data, t, VoxelCentre::OpenVdb);
            let (mut bad, mut first) = (0u64, None);
            grid.for_each_active(|ijk, edge, v| {
                if !v.is_finite() {
                    bad += (edge as u64).pow(3);
                    first = first.or(Some(ijk.to_array()));
                }
            });
            if rate > 0.0 {
                assert!(bad > 0);
            }
            assert_eq!(vec3_non_finite(&grid), (bad, first), "{bricks} bricks");
        }
    }
}
