//! The records' memo of temporal reuse (`[cache] temporal_lattice`): the records'
//! interpolated E_4π memoised at the voxel centres of the first medium's density grid,
//! so that the values whose records did not change carry over to the next frame of a
//! sequence (`cache::temporal`). Within a frame the render pass reads
//! the records through it (its corners, `cache::lattice`, ask the memo first).
//!
//! A lattice point `i` (integer index of the density grid) sits at world
//! `M (i + offset)`, the grid's voxel centre; its value is
//! `VolumeCache::interpolate` there, computed on first use (a pure function of the
//! records, so the image does not depend on which thread computes it first), and
//! marked uncovered when no zone contains the point. At a point `p` with index
//! coordinate `u` and cell corners `c`, the value is the trilinear blend of the
//! *covered* corners renormalised by their weights, `Σ w_c E_c / Σ w_c` over covered
//! `c`, and uncovered (`None`) when no corner is covered. Storage is the cache's
//! [`SparseLattice`]: bricks of 8³ points, which may exist for every brick of the
//! density grid and its 26 neighbours (a point with σ_s > 0 has at least one active
//! corner, so its other corners lie within one brick of it).

use super::VolumeCache;
use super::lattice::SparseLattice;
use crate::volume::ScalarGrid;
use glam::{IVec3, Vec3};

/// Largest number of bricks a memo may hold; beyond it (huge constant tiles) there is
/// no memo and lookups go to the records.
pub const MAX_BRICKS: usize = 8192;

/// The records' memo (see the module doc): per point E_4π (RGB) and 1 when covered,
/// 0 when no zone contains the point.
#[derive(Clone, Debug)]
pub struct RecordMemo {
    points: SparseLattice<[f32; 4]>,
}

fn brick_of(i: IVec3) -> IVec3 {
    IVec3::new(i.x >> 3, i.y >> 3, i.z >> 3)
}

impl RecordMemo {
    /// An empty memo over `density`'s voxel centres, whose bricks may exist for every
    /// brick of the grid (and each tile's bricks) and their neighbours; `None` beyond
    /// [`MAX_BRICKS`] or for an empty grid.
    pub fn new(density: &ScalarGrid) -> Option<RecordMemo> {
        let mut keys: Vec<IVec3> = Vec::new();
        let mut add = |b: IVec3| {
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        keys.push(b + IVec3::new(dx, dy, dz));
                    }
                }
            }
        };
        for b in 0..density.brick_count() {
            add(brick_of(density.brick_origin(b)));
        }
        for t in density.tiles() {
            let (lo, hi) = (brick_of(t.min), brick_of(t.min + IVec3::splat(t.size - 1)));
            let n = (hi - lo + IVec3::ONE).as_i64vec3();
            if n.x * n.y * n.z > MAX_BRICKS as i64 {
                return None;
            }
            for z in lo.z..=hi.z {
                for y in lo.y..=hi.y {
                    for x in lo.x..=hi.x {
                        add(IVec3::new(x, y, z));
                    }
                }
            }
        }
        keys.sort_unstable_by_key(|k| (k.x, k.y, k.z));
        keys.dedup();
        if keys.is_empty() || keys.len() > MAX_BRICKS {
            return None;
        }
        let lo = keys.iter().fold(IVec3::splat(i32::MAX), |a, &k| a.min(k));
        let hi = keys.iter().fold(IVec3::splat(i32::MIN), |a, &k| a.max(k));
        let cells = (hi - lo + IVec3::ONE).as_i64vec3();
        if cells.x * cells.y * cells.z > 64 * MAX_BRICKS as i64 {
            return None;
        }
        let off = Vec3::splat(density.voxel_centre().offset());
        let m = density.transform().index_to_world();
        let to_world =
            glam::Affine3A::from_mat3_translation(m.matrix3.as_mat3(), m.translation.as_vec3())
                * glam::Affine3A::from_translation(off);
        SparseLattice::with_bricks(to_world, &keys).map(|points| RecordMemo { points })
    }

    /// Whether `other` uses the same lattice points (same map to the world).
    pub fn same_points(&self, other: &RecordMemo) -> bool {
        self.points.same_points(&other.points)
    }

    /// World position of lattice point `i`.
    pub fn point(&self, i: IVec3) -> Vec3 {
        self.points.point(i)
    }

    /// E_4π at world point `p`: the covered corners' trilinear blend, renormalised
    /// (module doc). `Err(())` when a corner has no brick (the caller interpolates the
    /// records instead); `Ok(None)` when no corner is covered.
    #[allow(clippy::result_unit_err)]
    pub fn interpolate(&self, p: Vec3, cache: &VolumeCache) -> Result<Option<Vec3>, ()> {
        let eval = |x: Vec3, _: u64| match cache.interpolate(x) {
            Some(e) => [e.x, e.y, e.z, 1.0],
            None => [0.0, 0.0, 0.0, 0.0],
        };
        let mut sw = 0.0f32;
        let mut se = Vec3::ZERO;
        self.points
            .blend(p, &eval, |w, v| {
                if v[3] > 0.0 {
                    sw += w;
                    se += w * Vec3::new(v[0], v[1], v[2]);
                }
            })
            .ok_or(())?;
        Ok((sw > 0.0).then(|| se / sw))
    }

    /// Forgets the computed values within the world spheres `spheres` (centre, radius):
    /// the points whose value may change when a record with that bounding sphere is
    /// dropped or added (a zone lies inside its record's sphere).
    pub fn invalidate(&mut self, spheres: &[(Vec3, f32)]) {
        self.points.invalidate(spheres);
    }

    /// Moves the computed values of `previous` (same lattice points) into this memo,
    /// except within the world spheres `changed` ([`RecordMemo::invalidate`]). Returns the
    /// number of values carried.
    pub fn carry(&mut self, previous: RecordMemo, changed: &[(Vec3, f32)]) -> usize {
        self.points.carry(previous.points, changed)
    }

    /// Number of computed values.
    pub fn computed(&self) -> usize {
        self.points.computed()
    }

    /// Number of allocated bricks.
    pub fn bricks(&self) -> usize {
        self.points.bricks_used()
    }
}
