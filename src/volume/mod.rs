//! The renderer's own sparse grid: OpenVDB's 8³ leaf bricks and constant tiles,
//! an index↔world transform, nearest and trilinear lookups, and the active values' range.
//!
//! # Voxel-centre convention
//! OpenVDB puts the value of voxel (i,j,k) at index coordinate (i,j,k): the
//! voxel covers [i−½, i+½] and trilinear interpolation between integer
//! coordinates reconstructs the field ([`VoxelCentre::OpenVdb`], the default).
//! Blender Cycles 3.4 puts it at (i+½, j+½, k+½) (see `shared/docs/CYCLES.md`):
//! `density(p) = trilinear_OpenVDB(M⁻¹p − (½,½,½))` ([`VoxelCentre::Cycles`]).
//! Matching a Cycles 3.4 render needs the second; Cycles 5.0 uses the first.
//!
//! Memory scales with the active voxels: 512 values per allocated brick, one
//! value per tile, plus a brick table over the bounding box in brick units
//! (4 bytes per 8³ voxels of the box; a hash map replaces it when the box is
//! far larger than the bricks it holds).

mod blend;
mod fingerprint;
mod load;
mod transform;

pub use blend::{BlendError, MAX_BLEND_TILE, blend};
pub(crate) use load::transform_of;
pub use load::{LoadError, NonFinitePolicy, NonFiniteReport, load_scalar, load_vec3};
pub use transform::{IndexTransform, TransformError};

use glam::{DVec3, IVec3, Vec3};
use rayon::prelude::*;
use std::collections::HashMap;

/// Where a voxel's value sits in index space; see the module documentation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VoxelCentre {
    /// Value of voxel i at index coordinate i (OpenVDB, Cycles 5.0).
    #[default]
    #[serde(rename = "openvdb")]
    OpenVdb,
    /// Value of voxel i at index coordinate i + ½ (Cycles 3.4).
    Cycles,
}

impl VoxelCentre {
    /// The index coordinate at which voxel 0's value sits along each axis.
    pub fn offset(self) -> f32 {
        match self {
            VoxelCentre::OpenVdb => 0.0,
            VoxelCentre::Cycles => 0.5,
        }
    }
}

/// A value stored in a grid: something trilinear interpolation can blend.
pub trait GridValue: Copy + Default + PartialEq + Send + Sync + 'static {
    /// `a·(1−t) + b·t`.
    fn lerp(a: Self, b: Self, t: f32) -> Self;
    /// A scalar magnitude, used for brick ranges (the value itself, or the vector's length).
    fn magnitude(self) -> f32;
    /// True when the value (or a component of it) is NaN or ±inf: all exponent bits set.
    fn non_finite(self) -> bool;
}

impl GridValue for f32 {
    #[inline]
    fn lerp(a: f32, b: f32, t: f32) -> f32 {
        a + (b - a) * t
    }
    #[inline]
    fn magnitude(self) -> f32 {
        self
    }
    #[inline]
    fn non_finite(self) -> bool {
        self.to_bits() & 0x7f80_0000 == 0x7f80_0000
    }
}

impl GridValue for Vec3 {
    #[inline]
    fn lerp(a: Vec3, b: Vec3, t: f32) -> Vec3 {
        a + (b - a) * t
    }
    #[inline]
    fn magnitude(self) -> f32 {
        self.length()
    }
    #[inline]
    fn non_finite(self) -> bool {
        self.x.non_finite() | self.y.non_finite() | self.z.non_finite()
    }
}

/// Edge length of a brick (an OpenVDB leaf node) in voxels.
pub const BRICK: i32 = 8;
const BRICK_VOXELS: usize = 512;

/// A brick table entry: 0 = background, `1..=LEAF_LIMIT` a leaf, else a tile.
type Entry = u32;
const TILE_FLAG: u32 = 1 << 31;

#[derive(Clone, Debug)]
enum BrickTable {
    /// One entry per brick of the bounding box (in brick units).
    Dense {
        min: IVec3,
        dims: IVec3,
        entries: Vec<Entry>,
    },
    /// Entries for allocated bricks only, for boxes far larger than their content.
    Hashed(HashMap<IVec3, Entry>),
}

/// An active constant tile: a cube of `size` voxels from `min`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tile<T> {
    pub min: IVec3,
    pub size: i32,
    pub value: T,
}

/// A sparse grid of `T` in OpenVDB's layout, with its transform.
#[derive(Clone, Debug)]
pub struct SparseGrid<T: GridValue> {
    name: String,
    background: T,
    leaf_origins: Vec<IVec3>,
    leaf_values: Vec<T>,
    leaf_masks: Vec<[u64; 8]>,
    tiles: Vec<Tile<T>>,
    /// Tiles larger than a brick, checked on a miss when the table is hashed.
    big_tiles: Vec<u32>,
    table: BrickTable,
    transform: IndexTransform,
    centre: VoxelCentre,
    active_voxels: u64,
    active_bounds: Option<(IVec3, IVec3)>,
    /// Min and max of the active values' magnitudes (leaves and tiles).
    active_range: Option<(f32, f32)>,
    /// The bricks holding a non-finite stored value (active or not), in brick order.
    non_finite_bricks: Vec<u32>,
}

/// The offsets `n` (voxel `(x*8 + y)*8 + z` of the brick) whose bit is set in a brick's
/// 512-bit value mask, in increasing order.
pub(crate) fn active_offsets(mask: &[u64; 8]) -> impl Iterator<Item = usize> + '_ {
    mask.iter().enumerate().flat_map(|(w, &word)| {
        let mut bits = word;
        std::iter::from_fn(move || {
            (bits != 0).then(|| {
                let n = w * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                n
            })
        })
    })
}

/// The voxel (x, y, z) within its brick of offset `n = (x*8 + y)*8 + z`.
#[inline]
pub(crate) fn local_of_offset(n: usize) -> IVec3 {
    IVec3::new((n >> 6) as i32, ((n >> 3) & 7) as i32, (n & 7) as i32)
}

/// Index of a voxel inside its brick, OpenVDB's order: `(x*8 + y)*8 + z`.
#[inline]
fn offset_in_brick(local: IVec3) -> usize {
    ((local.x * 64) + local.y * 8 + local.z) as usize
}

#[inline]
fn brick_of(ijk: IVec3) -> IVec3 {
    IVec3::new(ijk.x >> 3, ijk.y >> 3, ijk.z >> 3)
}

/// What [`SparseGrid::from_sparse`] needs of one brick, from one pass over its values:
/// the range of its active values, whether any stored value is non-finite, its active
/// count and the inclusive index bounds of its active voxels.
#[derive(Default)]
pub(crate) struct BrickSummary {
    active_range: (f32, f32),
    non_finite: bool,
    active: u64,
    bounds: Option<(IVec3, IVec3)>,
}

/// Lanes of the brick reductions: 8 independent min/max chains the compiler vectorises.
const LANES: usize = 8;

impl BrickSummary {
    /// The range of the active values' magnitudes (empty, `(∞, −∞)`, when none is
    /// active), reduced in [`LANES`] interleaved chains (value `n` in chain `n % 8`)
    /// combined in chain order, NaN skipped (`min = if m < lo { m } else { lo }`); whether
    /// any of the 512 stored values has all exponent bits set (NaN, ±inf). Bounds from the
    /// mask alone: bit `n = x·64 + y·8 + z` is bit `y·8 + z` of word `x`, so the x extent
    /// is that of the non-zero words, and with `w` = the OR of the words, the y extent
    /// that of the non-zero bytes of `w` and the z extent that of the set bits of the OR
    /// of its bytes.
    pub(crate) fn of<T: GridValue>(origin: IVec3, mask: &[u64; 8], values: &[T]) -> Self {
        let non_finite = values.iter().fold(false, |b, v| b | v.non_finite());
        let mut lo = [f32::INFINITY; LANES];
        let mut hi = [f32::NEG_INFINITY; LANES];
        let full = mask.iter().all(|&w| w == u64::MAX);
        if full {
            for chunk in values.chunks_exact(LANES) {
                for k in 0..LANES {
                    let m = chunk[k].magnitude();
                    lo[k] = if m < lo[k] { m } else { lo[k] };
                    hi[k] = if m > hi[k] { m } else { hi[k] };
                }
            }
        } else if mask.iter().any(|&w| w != 0) {
            for (c, chunk) in values.chunks_exact(LANES).enumerate() {
                // Bits n = 8c .. 8c + 7 of the mask: byte c % 8 of word c / 8.
                let bits = (mask[c / 8] >> (8 * (c % 8))) as u8;
                for k in 0..LANES {
                    let m = chunk[k].magnitude();
                    let on = bits >> k & 1 == 1;
                    lo[k] = if on && m < lo[k] { m } else { lo[k] };
                    hi[k] = if on && m > hi[k] { m } else { hi[k] };
                }
            }
        }
        let active_range = (
            lo.iter()
                .fold(f32::INFINITY, |a, &b| if b < a { b } else { a }),
            hi.iter()
                .fold(f32::NEG_INFINITY, |a, &b| if b > a { b } else { a }),
        );
        let active = mask.iter().map(|w| w.count_ones() as u64).sum();
        let bounds = (active > 0).then(|| {
            let x0 = mask.iter().position(|&w| w != 0).unwrap_or(0) as i32;
            let x1 = mask.iter().rposition(|&w| w != 0).unwrap_or(0) as i32;
            let w = mask.iter().fold(0u64, |a, &b| a | b);
            let bytes = w.to_le_bytes();
            let y0 = bytes.iter().position(|&b| b != 0).unwrap_or(0) as i32;
            let y1 = bytes.iter().rposition(|&b| b != 0).unwrap_or(0) as i32;
            let z = bytes.iter().fold(0u8, |a, &b| a | b);
            let z0 = z.trailing_zeros() as i32;
            let z1 = 7 - z.leading_zeros() as i32;
            (
                origin + IVec3::new(x0, y0, z0),
                origin + IVec3::new(x1, y1, z1),
            )
        });
        BrickSummary {
            active_range,
            non_finite,
            active,
            bounds,
        }
    }
}

/// The value statistics a grid keeps, from its bricks' summaries and its tiles.
struct ValueSummary {
    active_range: Option<(f32, f32)>,
    non_finite_bricks: Vec<u32>,
}

impl ValueSummary {
    /// The active range joined over the bricks in order, then the tiles (a tile counts as
    /// one active value; NaN skipped); the bricks with a non-finite value.
    fn of<T: GridValue>(bricks: &[BrickSummary], tiles: &[Tile<T>]) -> Self {
        let (mut lo, mut hi, mut any) = (f32::INFINITY, f32::NEG_INFINITY, false);
        let mut non_finite_bricks = Vec::new();
        for (b, s) in bricks.iter().enumerate() {
            lo = if s.active_range.0 < lo {
                s.active_range.0
            } else {
                lo
            };
            hi = if s.active_range.1 > hi {
                s.active_range.1
            } else {
                hi
            };
            any |= s.active > 0;
            if s.non_finite {
                non_finite_bricks.push(b as u32);
            }
        }
        for t in tiles {
            let m = t.value.magnitude();
            lo = if m < lo { m } else { lo };
            hi = if m > hi { m } else { hi };
            any = true;
        }
        ValueSummary {
            active_range: any.then_some((lo, hi)),
            non_finite_bricks,
        }
    }
}

impl<T: GridValue> SparseGrid<T> {
    /// Builds the grid from OpenVDB's leaves and tiles (see [`crate::vdb::SparseData`]).
    pub fn from_sparse(
        name: &str,
        data: crate::vdb::SparseData<T>,
        transform: IndexTransform,
        centre: VoxelCentre,
    ) -> Self {
        // Each brick's value ranges, non-finite flag, active count and bounds, brick by
        // brick in parallel (bricks are independent).
        let per_brick: Vec<BrickSummary> = (data.leaf_origins.par_iter())
            .zip(data.leaf_masks.par_iter())
            .zip(data.leaf_values.par_chunks(BRICK_VOXELS))
            .map(|((o, mask), values)| BrickSummary::of(IVec3::from_array(*o), mask, values))
            .collect();
        Self::from_summarised(name, data, per_brick, transform, centre)
    }

    /// [`from_sparse`](Self::from_sparse) with the bricks' summaries already made
    /// (`per_brick[b] = BrickSummary::of(origin, mask, values)` of leaf `b`), e.g. by the
    /// decoder as it decoded each leaf.
    fn from_summarised(
        name: &str,
        data: crate::vdb::SparseData<T>,
        per_brick: Vec<BrickSummary>,
        transform: IndexTransform,
        centre: VoxelCentre,
    ) -> Self {
        assert_eq!(
            per_brick.len(),
            data.leaf_origins.len(),
            "one summary per brick"
        );
        let crate::vdb::SparseData {
            background,
            leaf_origins,
            leaf_values,
            leaf_masks,
            tiles,
        } = data;
        let leaf_origins: Vec<IVec3> = leaf_origins.into_iter().map(IVec3::from_array).collect();
        assert!(
            leaf_origins
                .iter()
                .all(|o| (o.x | o.y | o.z) & (BRICK - 1) == 0),
            "grid '{name}': a leaf origin is not a multiple of {BRICK} (OpenVDB leaves are aligned)"
        );
        let tiles: Vec<Tile<T>> = tiles
            .into_iter()
            .map(|(min, size, value)| Tile {
                min: IVec3::from_array(min),
                size,
                value,
            })
            .collect();

        // Exact active bounds and count from the bricks' summaries, then the tiles.
        let mut active_voxels = 0u64;
        let mut lo = IVec3::splat(i32::MAX);
        let mut hi = IVec3::splat(i32::MIN);
        for b in &per_brick {
            active_voxels += b.active;
            if let Some((a, c)) = b.bounds {
                lo = lo.min(a);
                hi = hi.max(c);
            }
        }
        let values = ValueSummary::of(&per_brick, &tiles);
        drop(per_brick);
        for t in &tiles {
            active_voxels += (t.size as u64).pow(3);
            lo = lo.min(t.min);
            hi = hi.max(t.min + IVec3::splat(t.size - 1));
        }
        let active_bounds = (lo.x <= hi.x).then_some((lo, hi));

        // The brick table covers every allocated brick and tile.
        let mut blo = IVec3::splat(i32::MAX);
        let mut bhi = IVec3::splat(i32::MIN);
        for o in &leaf_origins {
            blo = blo.min(brick_of(*o));
            bhi = bhi.max(brick_of(*o));
        }
        for t in &tiles {
            blo = blo.min(brick_of(t.min));
            bhi = bhi.max(brick_of(t.min + IVec3::splat(t.size - 1)));
        }
        let bricks_allocated = leaf_origins.len() as u64
            + tiles
                .iter()
                .map(|t| ((t.size.max(BRICK) / BRICK) as u64).pow(3))
                .sum::<u64>();
        let dense_cells = if blo.x <= bhi.x {
            let d = (bhi - blo + IVec3::ONE).as_i64vec3();
            (d.x * d.y * d.z) as u64
        } else {
            0
        };
        let use_dense =
            dense_cells <= (64 * bricks_allocated).max(1 << 16) && dense_cells < (1 << 28);
        let mut big_tiles = Vec::new();
        let mut table = if use_dense {
            let dims = if dense_cells == 0 {
                IVec3::ZERO
            } else {
                bhi - blo + IVec3::ONE
            };
            BrickTable::Dense {
                min: if dense_cells == 0 { IVec3::ZERO } else { blo },
                dims,
                entries: vec![0; dense_cells as usize],
            }
        } else {
            BrickTable::Hashed(HashMap::with_capacity(leaf_origins.len() + tiles.len()))
        };
        let set = |table: &mut BrickTable, brick: IVec3, entry: Entry| match table {
            BrickTable::Dense { min, dims, entries } => {
                let r = brick - *min;
                entries[((r.z * dims.y + r.y) * dims.x + r.x) as usize] = entry;
            }
            BrickTable::Hashed(map) => {
                map.insert(brick, entry);
            }
        };
        for (t, tile) in tiles.iter().enumerate() {
            let n = (tile.size / BRICK).max(1);
            let b0 = brick_of(tile.min);
            let hashed = matches!(table, BrickTable::Hashed(_));
            if hashed && (n as i64).pow(3) > 4096 {
                big_tiles.push(t as u32);
                continue;
            }
            for z in 0..n {
                for y in 0..n {
                    for x in 0..n {
                        set(&mut table, b0 + IVec3::new(x, y, z), TILE_FLAG | t as u32);
                    }
                }
            }
        }
        for (l, o) in leaf_origins.iter().enumerate() {
            set(&mut table, brick_of(*o), (l + 1) as u32);
        }
        SparseGrid {
            name: name.to_string(),
            background,
            leaf_origins,
            leaf_values,
            leaf_masks,
            tiles,
            big_tiles,
            table,
            transform,
            centre,
            active_voxels,
            active_bounds,
            active_range: values.active_range,
            non_finite_bricks: values.non_finite_bricks,
        }
    }

    /// The grid's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The value returned outside every brick and tile.
    pub fn background(&self) -> T {
        self.background
    }
    /// The index↔world transform.
    pub fn transform(&self) -> &IndexTransform {
        &self.transform
    }
    /// Replaces the index↔world transform (e.g. composed with an object transform).
    pub fn set_transform(&mut self, transform: IndexTransform) {
        self.transform = transform;
    }
    /// The voxel-centre convention lookups use.
    pub fn voxel_centre(&self) -> VoxelCentre {
        self.centre
    }
    /// Changes the voxel-centre convention (the data is unchanged).
    pub fn set_voxel_centre(&mut self, centre: VoxelCentre) {
        self.centre = centre;
    }
    /// Number of active voxels, tiles counted voxel by voxel.
    pub fn active_voxels(&self) -> u64 {
        self.active_voxels
    }
    /// Number of allocated bricks (leaf nodes).
    pub fn brick_count(&self) -> usize {
        self.leaf_origins.len()
    }
    /// Active constant tiles.
    pub fn tiles(&self) -> &[Tile<T>] {
        &self.tiles
    }
    /// Inclusive index bounds of the active voxels and tiles (exact), or `None` when empty.
    pub fn active_index_bounds(&self) -> Option<(IVec3, IVec3)> {
        self.active_bounds
    }
    /// Origin (index of its first voxel) of brick `b`.
    pub fn brick_origin(&self, b: usize) -> IVec3 {
        self.leaf_origins[b]
    }
    /// The 512 stored values of brick `b`, in OpenVDB's `(x*8 + y)*8 + z` order.
    pub fn brick_values(&self, b: usize) -> &[T] {
        &self.leaf_values[b * BRICK_VOXELS..(b + 1) * BRICK_VOXELS]
    }
    /// The active mask of brick `b`: voxel `n` (in brick order) is bit `n % 64` of word `n / 64`.
    pub fn brick_mask(&self, b: usize) -> &[u64; 8] {
        &self.leaf_masks[b]
    }
    /// Whether voxel `n` (in brick order) of brick `b` is active.
    pub fn brick_voxel_active(&self, b: usize, n: usize) -> bool {
        self.leaf_masks[b][n / 64] >> (n % 64) & 1 == 1
    }

    /// Visits every active value as a cube `f(min, edge, value)`: edge 1 for
    /// each active leaf voxel, the tile's edge length (in voxels) for each tile.
    pub fn for_each_active(&self, mut f: impl FnMut(IVec3, i32, T)) {
        for (l, origin) in self.leaf_origins.iter().enumerate() {
            for n in active_offsets(&self.leaf_masks[l]) {
                f(
                    *origin + local_of_offset(n),
                    1,
                    self.leaf_values[l * BRICK_VOXELS + n],
                );
            }
        }
        for t in &self.tiles {
            f(t.min, t.size, t.value);
        }
    }

    /// Replaces every stored value `v` (leaves and tiles) by `f(v)`, e.g. to sanitise;
    /// leaf values in parallel.
    pub fn map_values(&mut self, f: impl Fn(T) -> T + Sync) {
        self.leaf_values.par_iter_mut().for_each(|v| *v = f(*v));
        for t in &mut self.tiles {
            t.value = f(t.value);
        }
        let per_brick: Vec<BrickSummary> = (self.leaf_origins.par_iter())
            .zip(self.leaf_masks.par_iter())
            .zip(self.leaf_values.par_chunks(BRICK_VOXELS))
            .map(|((origin, mask), values)| BrickSummary::of(*origin, mask, values))
            .collect();
        let values = ValueSummary::of(&per_brick, &self.tiles);
        self.active_range = values.active_range;
        self.non_finite_bricks = values.non_finite_bricks;
    }

    #[inline]
    fn entry(&self, brick: IVec3) -> Entry {
        match &self.table {
            BrickTable::Dense { min, dims, entries } => {
                let r = brick - *min;
                if r.x < 0 || r.y < 0 || r.z < 0 || r.x >= dims.x || r.y >= dims.y || r.z >= dims.z
                {
                    0
                } else {
                    entries[((r.z * dims.y + r.y) * dims.x + r.x) as usize]
                }
            }
            BrickTable::Hashed(map) => map.get(&brick).copied().unwrap_or(0),
        }
    }

    /// The stored value of voxel `ijk` (OpenVDB's `getValue`): a leaf value,
    /// a tile value, or the background.
    #[inline]
    pub fn value(&self, ijk: IVec3) -> T {
        let e = self.entry(brick_of(ijk));
        if e == 0 {
            return self.big_tile_value(ijk);
        }
        if e & TILE_FLAG != 0 {
            return self.tiles[(e & !TILE_FLAG) as usize].value;
        }
        // Leaf origins are multiples of the brick edge (OpenVDB's leaf alignment, which
        // the brick table's `ijk >> 3` relies on too), so the offset needs no origin.
        let l = (e - 1) as usize;
        let local = IVec3::new(ijk.x & 7, ijk.y & 7, ijk.z & 7);
        self.leaf_values[l * BRICK_VOXELS + offset_in_brick(local)]
    }

    #[cold]
    fn big_tile_value(&self, ijk: IVec3) -> T {
        for &t in &self.big_tiles {
            let tile = &self.tiles[t as usize];
            let r = ijk - tile.min;
            if r.cmpge(IVec3::ZERO).all() && r.cmplt(IVec3::splat(tile.size)).all() {
                return tile.value;
            }
        }
        self.background
    }

    /// Trilinear reconstruction at a continuous index coordinate `u` (OpenVDB's
    /// convention, value of voxel i at u = i; the voxel-centre shift is not applied here):
    /// `f(u) = Σ_corners Π_axis (1−|u−c|) v(c)` over the 8 voxels around `u`.
    #[inline]
    pub fn trilinear_index(&self, u: Vec3) -> T {
        let base = u.floor();
        let f = u - base;
        let i = base.as_ivec3();
        // Fast path: all 8 corners in one brick.
        let local = IVec3::new(i.x & 7, i.y & 7, i.z & 7);
        let v = if local.cmplt(IVec3::splat(7)).all() {
            let e = self.entry(brick_of(i));
            if e == 0 && self.big_tiles.is_empty() {
                return self.background;
            }
            if e != 0 && e & TILE_FLAG != 0 {
                return self.tiles[(e & !TILE_FLAG) as usize].value;
            }
            if e == 0 {
                self.corners(i)
            } else {
                let l = (e - 1) as usize;
                let vals = &self.leaf_values[l * BRICK_VOXELS..(l + 1) * BRICK_VOXELS];
                let o = offset_in_brick(local);
                [
                    vals[o],
                    vals[o + 1],
                    vals[o + 8],
                    vals[o + 9],
                    vals[o + 64],
                    vals[o + 65],
                    vals[o + 72],
                    vals[o + 73],
                ]
            }
        } else {
            self.corners(i)
        };
        // v = [000, 001, 010, 011, 100, 101, 110, 111] in (x, y, z) bits.
        let z00 = T::lerp(v[0], v[1], f.z);
        let z01 = T::lerp(v[2], v[3], f.z);
        let z10 = T::lerp(v[4], v[5], f.z);
        let z11 = T::lerp(v[6], v[7], f.z);
        let y0 = T::lerp(z00, z01, f.y);
        let y1 = T::lerp(z10, z11, f.y);
        T::lerp(y0, y1, f.x)
    }

    /// The 8 voxels `i + (dx, dy, dz)`, `d ∈ {0,1}³`, in the order `dx·4 + dy·2 + dz`,
    /// when they straddle bricks: each brick among them is looked up in the table once.
    fn corners(&self, i: IVec3) -> [T; 8] {
        let b0 = brick_of(i);
        let local = IVec3::new(i.x & 7, i.y & 7, i.z & 7);
        // Corner d's brick is b0 + (d & step): the +1 corners leave b0 where local is 7.
        let step = IVec3::new(
            i32::from(local.x == 7),
            i32::from(local.y == 7),
            i32::from(local.z == 7),
        );
        let mut entries = [0 as Entry; 8];
        for (n, e) in entries.iter_mut().enumerate() {
            let d = IVec3::new((n >> 2) as i32 & 1, (n >> 1) as i32 & 1, n as i32 & 1);
            if d & step == d {
                *e = self.entry(b0 + d);
            }
        }
        let mut v = [T::default(); 8];
        for (n, slot) in v.iter_mut().enumerate() {
            let d = IVec3::new((n >> 2) as i32 & 1, (n >> 1) as i32 & 1, n as i32 & 1);
            let c = i + d;
            let nb = d & step;
            let e = entries[(nb.x << 2 | nb.y << 1 | nb.z) as usize];
            *slot = if e == 0 {
                self.big_tile_value(c)
            } else if e & TILE_FLAG != 0 {
                self.tiles[(e & !TILE_FLAG) as usize].value
            } else {
                let l = (e - 1) as usize;
                let cl = IVec3::new(c.x & 7, c.y & 7, c.z & 7);
                self.leaf_values[l * BRICK_VOXELS + offset_in_brick(cl)]
            };
        }
        v
    }

    /// Continuous OpenVDB index coordinate of a world point, with this grid's
    /// voxel-centre shift applied: `u = M⁻¹p − offset`.
    #[inline]
    pub fn index_of_world(&self, p: Vec3) -> Vec3 {
        self.transform.world_to_index(p) - Vec3::splat(self.centre.offset())
    }

    /// Trilinear value at world point `p` under the grid's voxel-centre convention.
    #[inline]
    pub fn trilinear(&self, p: Vec3) -> T {
        self.trilinear_index(self.index_of_world(p))
    }

    /// Value of the voxel whose cell contains world point `p` (nearest voxel centre).
    #[inline]
    pub fn nearest(&self, p: Vec3) -> T {
        let u = self.index_of_world(p);
        self.value((u + Vec3::splat(0.5)).floor().as_ivec3())
    }

    /// World-space axis-aligned box of the active voxels' cells: index box
    /// `[min − ½, max + ½] + offset` mapped through the transform (all 8 corners).
    pub fn world_bounds(&self) -> Option<(DVec3, DVec3)> {
        let (lo, hi) = self.active_bounds?;
        let off = self.centre.offset() as f64;
        let a = lo.as_dvec3() - DVec3::splat(0.5 - off);
        let b = hi.as_dvec3() + DVec3::splat(0.5 + off);
        Some(self.transform.world_box_of_index_box(a, b))
    }

    /// World-space box outside which the trilinear field equals the background:
    /// the index box `[min − 1, max + 1] + offset`, where each voxel's tent ends.
    pub fn support_bounds(&self) -> Option<(DVec3, DVec3)> {
        let (lo, hi) = self.active_bounds?;
        let off = self.centre.offset() as f64;
        let a = lo.as_dvec3() - DVec3::splat(1.0 - off);
        let b = hi.as_dvec3() + DVec3::splat(1.0 + off);
        Some(self.transform.world_box_of_index_box(a, b))
    }

    /// Min and max of the active values' magnitudes (like `vdb_print`'s), or `None` when
    /// empty; kept from the grid's construction (NaN is skipped, as by `f32::min`/`max`).
    pub fn active_range(&self) -> Option<(f32, f32)> {
        self.active_range
    }

    /// The bricks holding a NaN or ±inf stored value (active or not), in brick order.
    pub fn non_finite_bricks(&self) -> &[u32] {
        &self.non_finite_bricks
    }

    /// The number of active voxels (leaves) plus tiles whose value's magnitude is at
    /// least `threshold`, each tile counted once whatever its size (as
    /// [`for_each_active`](Self::for_each_active) visits it once), bricks in parallel.
    pub fn count_active_at_least(&self, threshold: f32) -> usize {
        let bricks: usize = self
            .par_fold_active_bricks(0usize, |n, v| n + usize::from(v.magnitude() >= threshold))
            .into_iter()
            .sum();
        bricks
            + (self.tiles.iter())
                .filter(|t| t.value.magnitude() >= threshold)
                .count()
    }

    /// `fold` over each brick's active values (mask order), bricks in parallel, one
    /// result per brick in brick order: the deterministic parallel form of
    /// [`for_each_active`](Self::for_each_active) over the leaves.
    fn par_fold_active_bricks<A: Copy + Send + Sync>(
        &self,
        init: A,
        fold: impl Fn(A, T) -> A + Sync,
    ) -> Vec<A> {
        self.leaf_masks
            .par_iter()
            .zip(self.leaf_values.par_chunks(BRICK_VOXELS))
            .map(|(mask, values)| active_offsets(mask).fold(init, |acc, n| fold(acc, values[n])))
            .collect()
    }

    /// Bytes of memory this grid holds (values, masks, tiles, brick table).
    pub fn memory_bytes(&self) -> usize {
        let table = match &self.table {
            BrickTable::Dense { entries, .. } => entries.capacity() * std::mem::size_of::<Entry>(),
            BrickTable::Hashed(map) => map.capacity() * (std::mem::size_of::<(IVec3, Entry)>() + 1),
        };
        self.leaf_values.capacity() * std::mem::size_of::<T>()
            + self.leaf_origins.capacity() * std::mem::size_of::<IVec3>()
            + self.leaf_masks.capacity() * 64
            + self.non_finite_bricks.capacity() * 4
            + self.tiles.capacity() * std::mem::size_of::<Tile<T>>()
            + self.big_tiles.capacity() * 4
            + table
            + std::mem::size_of::<Self>()
    }
}

/// A scalar grid (density, flame, temperature).
pub type ScalarGrid = SparseGrid<f32>;
/// A vector grid (velocity).
pub type Vec3Grid = SparseGrid<Vec3>;

impl Vec3Grid {
    /// Converts OpenVDB's `[x, y, z]` values into a vector grid.
    pub fn from_sparse_xyz(
        name: &str,
        data: crate::vdb::SparseData<[f32; 3]>,
        transform: IndexTransform,
        centre: VoxelCentre,
    ) -> Self {
        let converted = crate::vdb::SparseData {
            background: Vec3::from_array(data.background),
            leaf_origins: data.leaf_origins,
            leaf_values: data.leaf_values.into_iter().map(Vec3::from_array).collect(),
            leaf_masks: data.leaf_masks,
            tiles: data
                .tiles
                .into_iter()
                .map(|(o, s, v)| (o, s, Vec3::from_array(v)))
                .collect(),
        };
        SparseGrid::from_sparse(name, converted, transform, centre)
    }
}
