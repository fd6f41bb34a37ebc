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
//! `c`, and uncovered (`None`) when no corner is covered. Storage is sparse: bricks of
//! 8³ points, allocated for every brick of the density grid and its 26 neighbours (a
//! point with σ_s > 0 has at least one active corner, so its other corners lie within
//! one brick of it).

use super::VolumeCache;
use crate::volume::ScalarGrid;
use glam::{IVec3, Vec3};
use std::sync::OnceLock;

/// Points per brick edge.
const EDGE: i32 = 8;
const BRICK: usize = (EDGE * EDGE * EDGE) as usize;
/// Largest number of bricks a lattice allocates; beyond it (huge constant tiles) there
/// is no lattice and lookups go to the records.
pub const MAX_BRICKS: usize = 8192;

/// One memoised value: E_4π (RGB) and 1 when covered, 0 when no zone contains the point.
type Slot = OnceLock<[f32; 4]>;

/// The lattice (see the module doc).
#[derive(Clone, Debug)]
pub struct RecordMemo {
    /// World → index map of the density grid (with its voxel-centre shift), as f32.
    world_to_index: glam::Affine3A,
    index_to_world: glam::Affine3A,
    /// Brick coordinates of the dense brick table's first entry, and its size.
    table_min: IVec3,
    table_dims: IVec3,
    /// Per table cell: 1 + index into `bricks`, or 0 (no brick).
    table: Vec<u32>,
    /// Brick coordinates of each allocated brick.
    origins: Vec<IVec3>,
    bricks: Vec<Box<[Slot]>>,
}

fn brick_of(i: IVec3) -> IVec3 {
    IVec3::new(i.x >> 3, i.y >> 3, i.z >> 3)
}

fn slot_index(i: IVec3) -> usize {
    let l = i & IVec3::splat(EDGE - 1);
    ((l.x * EDGE + l.y) * EDGE + l.z) as usize
}

impl RecordMemo {
    /// An empty lattice over `density`'s voxel centres, with a brick for every brick of
    /// the grid (and each tile's bricks) and their neighbours; `None` beyond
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
        let dims = hi - lo + IVec3::ONE;
        let cells = dims.as_i64vec3();
        if cells.x * cells.y * cells.z > 64 * MAX_BRICKS as i64 {
            return None;
        }
        let mut table = vec![0u32; (cells.x * cells.y * cells.z) as usize];
        for (n, k) in keys.iter().enumerate() {
            let r = *k - lo;
            table[((r.z * dims.y + r.y) * dims.x + r.x) as usize] = n as u32 + 1;
        }
        let off = Vec3::splat(density.voxel_centre().offset());
        let m = density.transform().index_to_world();
        let to_world =
            glam::Affine3A::from_mat3_translation(m.matrix3.as_mat3(), m.translation.as_vec3())
                * glam::Affine3A::from_translation(off);
        Some(RecordMemo {
            world_to_index: to_world.inverse(),
            index_to_world: to_world,
            table_min: lo,
            table_dims: dims,
            table,
            bricks: keys
                .iter()
                .map(|_| (0..BRICK).map(|_| Slot::new()).collect())
                .collect(),
            origins: keys,
        })
    }

    /// Number of allocated bricks.
    pub fn bricks(&self) -> usize {
        self.bricks.len()
    }

    /// Whether `other` uses the same lattice points (same map to the world).
    pub fn same_points(&self, other: &RecordMemo) -> bool {
        self.index_to_world
            .to_cols_array()
            .iter()
            .zip(other.index_to_world.to_cols_array())
            .all(|(a, b)| (a - b).abs() <= 1e-6 * a.abs().max(1.0))
    }

    fn brick_at(&self, b: IVec3) -> Option<usize> {
        let r = b - self.table_min;
        let d = self.table_dims;
        if r.x < 0 || r.y < 0 || r.z < 0 || r.x >= d.x || r.y >= d.y || r.z >= d.z {
            return None;
        }
        match self.table[((r.z * d.y + r.y) * d.x + r.x) as usize] {
            0 => None,
            n => Some(n as usize - 1),
        }
    }

    fn slot(&self, i: IVec3) -> Option<&Slot> {
        self.brick_at(brick_of(i))
            .map(|b| &self.bricks[b][slot_index(i)])
    }

    /// World position of lattice point `i`.
    pub fn point(&self, i: IVec3) -> Vec3 {
        self.index_to_world.transform_point3(i.as_vec3())
    }

    /// Memoised `(E, covered)` at lattice point `i`, computed from `cache` on first use;
    /// `None` when `i` has no brick.
    fn value(&self, i: IVec3, cache: &VolumeCache) -> Option<[f32; 4]> {
        let s = self.slot(i)?;
        Some(*s.get_or_init(|| match cache.interpolate(self.point(i)) {
            Some(e) => [e.x, e.y, e.z, 1.0],
            None => [0.0, 0.0, 0.0, 0.0],
        }))
    }

    /// E_4π at world point `p`: the covered corners' trilinear blend, renormalised
    /// (module doc). `Err(())` when a corner has no brick (the caller interpolates the
    /// records instead); `Ok(None)` when no corner is covered.
    #[allow(clippy::result_unit_err)]
    pub fn interpolate(&self, p: Vec3, cache: &VolumeCache) -> Result<Option<Vec3>, ()> {
        let u = self.world_to_index.transform_point3(p);
        let c = u.floor();
        let f = u - c;
        let c = c.as_ivec3();
        let mut sw = 0.0f32;
        let mut se = Vec3::ZERO;
        for n in 0..8 {
            let o = IVec3::new(n & 1, (n >> 1) & 1, (n >> 2) & 1);
            let w = (if o.x == 1 { f.x } else { 1.0 - f.x })
                * (if o.y == 1 { f.y } else { 1.0 - f.y })
                * (if o.z == 1 { f.z } else { 1.0 - f.z });
            let v = self.value(c + o, cache).ok_or(())?;
            if v[3] > 0.0 && w > 0.0 {
                sw += w;
                se += w * Vec3::new(v[0], v[1], v[2]);
            }
        }
        Ok((sw > 0.0).then(|| se / sw))
    }

    /// Forgets the computed values within the world spheres `spheres` (centre, radius):
    /// the points whose value may change when a record with that bounding sphere is
    /// dropped or added (a zone lies inside its record's sphere).
    pub fn invalidate(&mut self, spheres: &[(Vec3, f32)]) {
        for &(c, r) in spheres {
            let a = self.world_to_index.transform_point3(c - Vec3::splat(r));
            let b = self.world_to_index.transform_point3(c + Vec3::splat(r));
            let (lo, hi) = (a.min(b).floor().as_ivec3(), a.max(b).ceil().as_ivec3());
            let r2 = r * r;
            for z in lo.z..=hi.z {
                for y in lo.y..=hi.y {
                    for x in lo.x..=hi.x {
                        let i = IVec3::new(x, y, z);
                        if (self.point(i) - c).length_squared() > r2 {
                            continue;
                        }
                        if let Some(b) = self.brick_at(brick_of(i)) {
                            self.bricks[b][slot_index(i)].take();
                        }
                    }
                }
            }
        }
    }

    /// Moves the computed values of `previous` (same lattice points) into this lattice,
    /// except within the world spheres `changed` ([`RecordMemo::invalidate`]). Returns the
    /// number of values carried.
    pub fn carry(&mut self, mut previous: RecordMemo, changed: &[(Vec3, f32)]) -> usize {
        if !self.same_points(&previous) {
            return 0;
        }
        previous.invalidate(changed);
        let mut carried = 0;
        for (k, o) in previous.origins.iter().enumerate() {
            let Some(b) = self.brick_at(*o) else { continue };
            let old = std::mem::take(&mut previous.bricks[k]);
            carried += old.iter().filter(|s| s.get().is_some()).count();
            self.bricks[b] = old;
        }
        carried
    }

    /// Number of computed values.
    pub fn computed(&self) -> usize {
        self.bricks
            .iter()
            .map(|b| b.iter().filter(|s| s.get().is_some()).count())
            .sum()
    }
}
