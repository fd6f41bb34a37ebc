//! The sparse lattice of the cached method: values at the points of a regular 3D grid,
//! each computed once on first use and blended trilinearly ([`SparseLattice`]), used by
//! the render pass (E at voxel-spaced corners, this module's [`Lattice`]) and by the
//! records' memo of temporal reuse (`memo`, the records' E at the density grid's voxel
//! centres, carried from frame to frame).
//!
//! A lattice point `i` (integer coordinates) sits at world `M i` for an affine map `M`
//! (axis-aligned spacing `h` from an origin for the render lattice, the density grid's
//! index-to-world map shifted to voxel centres for the memo). Storage is bricks of 8³
//! points in a dense table over the bricks' bounding box, each allocated on first use;
//! a lattice may restrict which bricks exist (the memo: those near the grid's active
//! voxels), and a point of a brick that may not exist has no value. Values are pure
//! functions of the point (their random stream is derived from its index), so the
//! result does not depend on which thread computed a point first.
//!
//! **The render lattice.**//!
//! The render pass needs `E_4π(x)` (records' indirect light plus the exact direct light)
//! at every voxel step of every camera sample: with many samples per pixel the same
//! neighbourhood is evaluated again and again. The lattice evaluates E once per corner
//! of a world-aligned grid of spacing `h` (one voxel) and blends the eight corners
//! around a point trilinearly:
//!
//! `D(x) = Σ_c w_c D_c` (direct light, always defined), and
//! `I(x) = Σ_{c covered} w_c I_c / Σ_{c covered} w_c` (records' indirect light, over the
//! corners some zone covers; undefined when none is), with the trilinear weights
//! `w_c = Π_axis (1 − |x − c|/h)`.
//!
//! Where some voxel is optically deep (`CachedVolume::deep_voxels`), the corners hold
//! each sun's transmittance `V T` and optical depth τ̂ instead of its E; a sample blends
//! `V T` where the corners' τ̂ agree ([`SUN_SPREAD_LIMIT`]) and otherwise marches the
//! first [`SUN_NEAR_VOXELS`] toward the sun itself, times the blend of the corners'
//! transmittance from as far ahead of them.
//!
//! Renormalising over covered corners keeps zone borders from being darkened by the
//! zeros of uncovered corners. Corner values are pure functions of the corner index
//! (their random stream is derived from it), so the image does not depend on which
//! thread evaluated a corner first. Storage is allocated per 8³ brick on first use, so
//! memory follows the part of the volume the camera sees.

use glam::{IVec3, Vec2, Vec3, Vec4};
use std::sync::OnceLock;

/// Points per brick edge (log2).
const BRICK_LOG2: i32 = 3;
const BRICK: usize = 1 << BRICK_LOG2;
const BRICK_POINTS: usize = BRICK * BRICK * BRICK;

type Brick<T> = Box<[OnceLock<T>]>;

/// World position of lattice point `i`, and lattice coordinates of world points.
#[derive(Clone, Copy, Debug)]
enum PointMap {
    /// `origin + i h`.
    Spacing { origin: Vec3, spacing: f32 },
    /// `M i`, with its inverse.
    Affine {
        to_world: glam::Affine3A,
        to_lattice: glam::Affine3A,
    },
}

impl PointMap {
    #[inline]
    fn world(&self, i: IVec3) -> Vec3 {
        match self {
            PointMap::Spacing { origin, spacing } => *origin + i.as_vec3() * *spacing,
            PointMap::Affine { to_world, .. } => to_world.transform_point3(i.as_vec3()),
        }
    }

    #[inline]
    fn lattice(&self, x: Vec3) -> Vec3 {
        match self {
            PointMap::Spacing { origin, spacing } => (x - *origin) / *spacing,
            PointMap::Affine { to_lattice, .. } => to_lattice.transform_point3(x),
        }
    }
}

/// A lazily filled sparse lattice of values `T` (module doc).
#[derive(Debug)]
pub struct SparseLattice<T> {
    map: PointMap,
    /// Points per axis, `[0, dims)`, when the lattice is bounded (the render lattice).
    dims: Option<IVec3>,
    /// Brick coordinates of the table's first cell, and the table's size in bricks.
    table_min: IVec3,
    table_dims: IVec3,
    /// Per table cell: whether the brick may exist (`None`: every brick may).
    allowed: Option<Vec<bool>>,
    bricks: Vec<OnceLock<Brick<T>>>,
}

impl<T: Clone> Clone for SparseLattice<T> {
    fn clone(&self) -> Self {
        SparseLattice {
            map: self.map,
            dims: self.dims,
            table_min: self.table_min,
            table_dims: self.table_dims,
            allowed: self.allowed.clone(),
            bricks: self.bricks.clone(),
        }
    }
}

impl<T: Copy> SparseLattice<T> {
    /// Largest number of bricks a lattice's table may hold.
    pub const MAX_TABLE: usize = 1 << 22;

    /// The bounded lattice of points `origin + i h`, `i ∈ [0, dims)`; `None` beyond
    /// [`Self::MAX_TABLE`] bricks.
    pub fn with_spacing(origin: Vec3, spacing: f32, dims: IVec3) -> Option<Self> {
        let table_dims = (dims + IVec3::splat(BRICK as i32 - 1)) >> BRICK_LOG2;
        let count = table_dims.as_i64vec3();
        let count = count.x * count.y * count.z;
        if count <= 0 || count > Self::MAX_TABLE as i64 {
            return None;
        }
        Some(SparseLattice {
            map: PointMap::Spacing { origin, spacing },
            dims: Some(dims),
            table_min: IVec3::ZERO,
            table_dims,
            allowed: None,
            bricks: (0..count).map(|_| OnceLock::new()).collect(),
        })
    }

    /// The unbounded lattice of points `to_world(i)` whose bricks are `bricks` (brick
    /// coordinates, `i >> 3`); `None` when empty or beyond [`Self::MAX_TABLE`].
    pub fn with_bricks(to_world: glam::Affine3A, bricks: &[IVec3]) -> Option<Self> {
        let first = *bricks.first()?;
        let lo = bricks.iter().fold(first, |a, &k| a.min(k));
        let hi = bricks.iter().fold(first, |a, &k| a.max(k));
        let table_dims = hi - lo + IVec3::ONE;
        let n = table_dims.as_i64vec3();
        if n.x * n.y * n.z > Self::MAX_TABLE as i64 {
            return None;
        }
        let count = (n.x * n.y * n.z) as usize;
        let mut allowed = vec![false; count];
        let mut lattice = SparseLattice {
            map: PointMap::Affine {
                to_world,
                to_lattice: to_world.inverse(),
            },
            dims: None,
            table_min: lo,
            table_dims,
            allowed: None,
            bricks: (0..count).map(|_| OnceLock::new()).collect(),
        };
        for &b in bricks {
            if let Some(c) = lattice.table_cell(b) {
                allowed[c] = true;
            }
        }
        lattice.allowed = Some(allowed);
        Some(lattice)
    }

    /// World position of point `i`.
    #[inline]
    pub fn point(&self, i: IVec3) -> Vec3 {
        self.map.world(i)
    }

    /// Linear index of point `i` of a bounded lattice (the seed of its random stream).
    #[inline]
    pub fn point_index(&self, i: IVec3) -> u64 {
        let d = self.dims.unwrap_or(self.table_dims << BRICK_LOG2);
        (i.z as u64 * d.y as u64 + i.y as u64) * d.x as u64 + i.x as u64
    }

    /// Whether `other` has the same points (same map to the world).
    pub fn same_points(&self, other: &SparseLattice<T>) -> bool {
        let close = |a: &[f32], b: &[f32]| {
            a.iter()
                .zip(b)
                .all(|(a, b)| (a - b).abs() <= 1e-6 * a.abs().max(1.0))
        };
        match (self.map, other.map) {
            (PointMap::Affine { to_world: a, .. }, PointMap::Affine { to_world: b, .. }) => {
                close(&a.to_cols_array(), &b.to_cols_array())
            }
            (
                PointMap::Spacing {
                    origin: a,
                    spacing: h,
                },
                PointMap::Spacing {
                    origin: b,
                    spacing: k,
                },
            ) => close(&[a.x, a.y, a.z, h], &[b.x, b.y, b.z, k]),
            _ => false,
        }
    }

    /// The table cell of brick `b`, if the table holds it and the brick may exist.
    #[inline]
    fn table_cell(&self, b: IVec3) -> Option<usize> {
        let r = b - self.table_min;
        let d = self.table_dims;
        if r.cmplt(IVec3::ZERO).any() || r.cmpge(d).any() {
            return None;
        }
        let c = ((r.z * d.y + r.y) * d.x + r.x) as usize;
        match &self.allowed {
            Some(a) if !a[c] => None,
            _ => Some(c),
        }
    }

    /// The slot of point `i` (its brick allocated on first use), `None` when `i` is
    /// outside the lattice.
    #[inline]
    fn slot(&self, i: IVec3) -> Option<&OnceLock<T>> {
        if let Some(d) = self.dims
            && (i.cmplt(IVec3::ZERO).any() || i.cmpge(d).any())
        {
            return None;
        }
        let c = self.table_cell(i >> BRICK_LOG2)?;
        let brick =
            self.bricks[c].get_or_init(|| (0..BRICK_POINTS).map(|_| OnceLock::new()).collect());
        let l = i & IVec3::splat(BRICK as i32 - 1);
        Some(&brick[(l.z as usize * BRICK + l.y as usize) * BRICK + l.x as usize])
    }

    /// The value at point `i`, computed by `eval(position, index)` on first use; `None`
    /// outside the lattice.
    #[inline]
    pub fn value(&self, i: IVec3, eval: &impl Fn(Vec3, u64) -> T) -> Option<T> {
        self.value_ref(i, eval).copied()
    }

    /// [`value`](Self::value) by reference (no copy of a large value).
    #[inline]
    fn value_ref(&self, i: IVec3, eval: &impl Fn(Vec3, u64) -> T) -> Option<&T> {
        let s = self.slot(i)?;
        Some(s.get_or_init(|| eval(self.point(i), self.point_index(i))))
    }

    /// Visits the eight points around world `x` with their trilinear weights
    /// `w = Π_axis (1 − |u − i|)` (`u` the lattice coordinates of `x`), in a fixed
    /// order, skipping those of weight 0: `f(w, &value)`. `None` (after visiting some)
    /// when a point of non-zero weight is outside the lattice.
    ///
    /// When the eight points lie in one brick (7 cells in 8 along each axis), the brick
    /// is found once for all of them; the values and their order are the same either way.
    #[inline]
    pub fn blend(
        &self,
        x: Vec3,
        eval: &impl Fn(Vec3, u64) -> T,
        mut f: impl FnMut(f32, &T),
    ) -> Option<()> {
        let u = self.map.lattice(x);
        let b = IVec3::new(floor_i32(u.x), floor_i32(u.y), floor_i32(u.z));
        let frac = u - b.as_vec3();
        if let Some(d) = self.dims
            && (b.cmplt(IVec3::ZERO).any() || (b + IVec3::ONE).cmpge(d).any())
        {
            return None;
        }
        let wx = [1.0 - frac.x, frac.x];
        let wy = [1.0 - frac.y, frac.y];
        let wz = [1.0 - frac.z, frac.z];
        let mask = IVec3::splat(BRICK as i32 - 1);
        let l = b & mask;
        if l.cmplt(mask).all()
            && let Some(c) = self.table_cell(b >> BRICK_LOG2)
        {
            let brick =
                self.bricks[c].get_or_init(|| (0..BRICK_POINTS).map(|_| OnceLock::new()).collect());
            let first = (l.z as usize * BRICK + l.y as usize) * BRICK + l.x as usize;
            for corner in 0..8usize {
                let (ox, oy, oz) = (corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
                let w = wx[ox] * wy[oy] * wz[oz];
                if w <= 0.0 {
                    continue;
                }
                let i = b + IVec3::new(ox as i32, oy as i32, oz as i32);
                let slot = &brick[first + (oz * BRICK + oy) * BRICK + ox];
                f(
                    w,
                    slot.get_or_init(|| eval(self.point(i), self.point_index(i))),
                );
            }
            return Some(());
        }
        for corner in 0..8usize {
            let (ox, oy, oz) = (corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
            let w = wx[ox] * wy[oy] * wz[oz];
            if w <= 0.0 {
                continue;
            }
            f(
                w,
                self.value_ref(b + IVec3::new(ox as i32, oy as i32, oz as i32), eval)?,
            );
        }
        Some(())
    }

    /// Forgets the computed values within the world spheres `spheres` (centre, radius).
    pub fn invalidate(&mut self, spheres: &[(Vec3, f32)]) {
        for &(c, r) in spheres {
            let a = self.map.lattice(c - Vec3::splat(r));
            let b = self.map.lattice(c + Vec3::splat(r));
            let (lo, hi) = (a.min(b).floor().as_ivec3(), a.max(b).ceil().as_ivec3());
            let r2 = r * r;
            for z in lo.z..=hi.z {
                for y in lo.y..=hi.y {
                    for x in lo.x..=hi.x {
                        let i = IVec3::new(x, y, z);
                        if (self.point(i) - c).length_squared() > r2 {
                            continue;
                        }
                        if let Some(t) = self.table_cell(i >> BRICK_LOG2)
                            && let Some(brick) = self.bricks[t].get_mut()
                        {
                            let l = i & IVec3::splat(BRICK as i32 - 1);
                            let k = (l.z as usize * BRICK + l.y as usize) * BRICK + l.x as usize;
                            brick[k].take();
                        }
                    }
                }
            }
        }
    }

    /// Moves the computed values of `previous` (same points) into this lattice, except
    /// within the world spheres `changed` ([`invalidate`](Self::invalidate)); returns
    /// the number of values carried.
    pub fn carry(&mut self, mut previous: SparseLattice<T>, changed: &[(Vec3, f32)]) -> usize {
        if !self.same_points(&previous) {
            return 0;
        }
        previous.invalidate(changed);
        let mut carried = 0;
        let brick_of_cell = |l: &SparseLattice<T>, c: usize| {
            let d = l.table_dims;
            let c = c as i32;
            l.table_min + IVec3::new(c % d.x, (c / d.x) % d.y, c / (d.x * d.y))
        };
        for c in 0..previous.bricks.len() {
            let Some(old) = previous.bricks[c].take() else {
                continue;
            };
            let Some(t) = self.table_cell(brick_of_cell(&previous, c)) else {
                continue;
            };
            carried += old.iter().filter(|s| s.get().is_some()).count();
            self.bricks[t] = OnceLock::from(old);
        }
        carried
    }

    /// Number of computed values.
    pub fn computed(&self) -> usize {
        (self.bricks.iter().filter_map(OnceLock::get))
            .map(|b| b.iter().filter(|s| s.get().is_some()).count())
            .sum()
    }

    /// Bricks allocated so far (memory: 8³ values each).
    pub fn bricks_used(&self) -> usize {
        self.bricks.iter().filter(|b| b.get().is_some()).count()
    }
}

/// `⌊v⌋` as an integer (saturating beyond the i32 range, 0 for NaN, as `v.floor() as
/// i32`), without the library call `f32::floor` compiles to on baseline x86-64.
#[inline]
fn floor_i32(v: f32) -> i32 {
    let t = v as i32;
    if (t as f32) > v { t - 1 } else { t }
}

/// Point and spot lights whose transmittance a corner holds (the first ones of a scene;
/// any further ones are computed per sample by the caller).
pub const POINT_LIGHTS: usize = 8;

/// Delta suns whose transmittance and optical depth a corner holds (the first ones of a
/// scene; any further ones are in the corner's direct E).
pub const SUN_LIGHTS: usize = 2;

/// τ̂ of a corner whose sun a surface occludes: a cell across a surface's shadow edge
/// then has a large spread, like one across the lit edge of dense smoke.
pub const OCCLUDED_DEPTH: f32 = 16.0;

/// Largest spread of τ̂ over a cell's corners at which a sample blends the corners' sun
/// transmittance. If τ varies by Δ across a cell, the trilinear blend of `e^{−τ}` errs by
/// up to `cosh(Δ/2) − 1` at the cell's middle where τ is affine (1.1 % at Δ = 0.3), and
/// by more, either way, where the lit edge of dense smoke crosses the cell. A wider
/// spread gets the sun's transmittance marched exactly over [`SUN_NEAR_VOXELS`] from the
/// sample, times the blend of the corners' transmittance from as far ahead of them
/// (`CornerValue::sun_far`).
pub const SUN_SPREAD_LIMIT: f32 = 0.3;

/// Length, in voxels, of the part of the path to a sun that a sample in a cell of wide
/// spread marches itself. The lit edge of smoke whose voxels are several mean free
/// paths deep is a shell about a voxel thick: within two voxels of the sample the march
/// resolves it, and beyond them the corners' far transmittances either agree (the edge
/// is behind the sample) or no longer matter (the sample is two voxels deep in dense
/// smoke).
pub const SUN_NEAR_VOXELS: f32 = 2.0;

/// One corner: direct E_4π of the suns beyond the first [`SUN_LIGHTS`], the records'
/// indirect E_4π when a zone covers it, toward each of the first [`SUN_LIGHTS`] delta
/// suns `(V T_r, V T_g, V T_b, τ̂)`: the visibility times the transmittance of the path
/// to the sun, and its optical depth τ̂ (luminance; [`OCCLUDED_DEPTH`] where a surface
/// occludes the sun), whose spread over a cell's corners tells the caller where the
/// trilinear blend of `T` cannot be trusted, and toward each of the first
/// [`POINT_LIGHTS`] point and spot lights `(V, κ)`: the visibility and the mean
/// extinction `κ = τ/r` of the path to the light. Neither 1/r² nor `T = e^{−κ r}` is
/// trilinear near a light (T has a cone-shaped kink at it, ~σh/2 within the voxel around
/// it, where 1/r² puts most of the light); κ and V are smooth, so the caller blends them
/// and applies `V e^{−κ r}/r²` with the exact r of the sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CornerValue {
    pub direct: Vec3,
    pub indirect: Option<Vec3>,
    /// The voxel's optical depth at the corner, `σ_t h` (luminance): where every corner
    /// of a cell is deeper than [`DEEP_CORNER`], the cell lies inside deep smoke.
    pub depth: f32,
    pub suns: [Vec4; SUN_LIGHTS],
    /// Per sun, `V T` from [`SUN_NEAR_VOXELS`] ahead of the corner toward the sun.
    pub sun_far: [Vec3; SUN_LIGHTS],
    pub points: [Vec2; POINT_LIGHTS],
}

/// A lattice sample: the blends of the module doc.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatticeSample {
    /// `D(x)`, always defined.
    pub direct: Vec3,
    /// `I(x)`, over the covered corners; `None` when none is.
    pub indirect: Option<Vec3>,
    /// `Σ_c w_c (V T)_c,s` per sun s.
    pub suns: [Vec3; SUN_LIGHTS],
    /// `max_c τ̂_c,s − min_c τ̂_c,s` over the corners of non-zero weight, per sun s.
    pub sun_spread: [f32; SUN_LIGHTS],
    /// `Σ_c w_c (V T_far)_c,s` per sun s.
    pub sun_far: [Vec3; SUN_LIGHTS],
    /// `Σ_c w_c (V, κ)_c,l` per point light l.
    pub points: [Vec2; POINT_LIGHTS],
}

/// Corners' indirect E over a cell whose largest exceeds its smallest by more than this
/// factor (e^0.3) are blended geometrically by [`log_blend`] inside optically deep smoke
/// (every corner deeper than [`DEEP_CORNER`]).
pub const LOG_BLEND_RATIO: f32 = 1.35;

/// Optical depth of a voxel, `σ_t h`, at every corner of a cell for [`log_blend`]: inside
/// such smoke E falls exponentially; across the smoke's edge (a corner in thinner smoke or
/// outside) it is flat on one side, and the geometric blend would read low there.
pub const DEEP_CORNER: f32 = 0.1;

/// The geometric blend `exp(Σ w_c ln E_c / Σ w_c)` per channel of covered corners'
/// indirect E (each floored at 1e−4 of the largest), where they differ by more than
/// [`LOG_BLEND_RATIO`]; `None` where they agree (the arithmetic blend then stands).
/// Inside smoke whose voxels are several mean free paths deep E falls exponentially
/// across a cell, and the trilinear blend of an exponential reads high, by
/// `cosh(Δ/2) − 1` at the cell's middle for a fall of e^Δ; the geometric blend is exact
/// for it.
fn log_blend(covered: &[(f32, Vec3)], weight: f32) -> Option<Vec3> {
    let magnitude = |e: Vec3| e.x + e.y + e.z;
    let high = covered
        .iter()
        .map(|c| magnitude(c.1))
        .fold(0.0f32, f32::max);
    let low = covered
        .iter()
        .map(|c| magnitude(c.1))
        .fold(f32::INFINITY, f32::min);
    if high <= 0.0 || high <= low * LOG_BLEND_RATIO {
        return None;
    }
    let top = covered.iter().fold(Vec3::ZERO, |m, c| m.max(c.1));
    let floor = (top * 1e-4).max(Vec3::splat(f32::MIN_POSITIVE));
    let mut log = [0.0f32; 3];
    for &(w, e) in covered {
        let e = e.max(floor);
        log[0] += w * e.x.ln();
        log[1] += w * e.y.ln();
        log[2] += w * e.z.ln();
    }
    Some(Vec3::new(
        (log[0] / weight).exp(),
        (log[1] / weight).exp(),
        (log[2] / weight).exp(),
    ))
}

/// The render pass's lattice of E values over a box (module doc).
#[derive(Debug)]
pub struct Lattice {
    points: SparseLattice<CornerValue>,
}

impl Lattice {
    /// A lattice of spacing `spacing` covering `[lo, hi]`, or `None` when the box is
    /// degenerate or too large (the caller then evaluates E directly).
    pub fn new(lo: Vec3, hi: Vec3, spacing: f32) -> Option<Lattice> {
        if spacing.is_nan()
            || spacing <= 0.0
            || !lo.is_finite()
            || !hi.is_finite()
            || hi.cmplt(lo).any()
        {
            return None;
        }
        let cells = ((hi - lo) / spacing).ceil();
        if cells.max_element() > 1e6 {
            return None;
        }
        let dims = cells.as_ivec3() + IVec3::splat(2);
        SparseLattice::with_spacing(lo, spacing, dims).map(|points| Lattice { points })
    }

    /// Bricks allocated so far (memory: 8³ corners each).
    pub fn bricks_used(&self) -> usize {
        self.points.bricks_used()
    }

    /// Number of corners computed so far.
    pub fn computed(&self) -> usize {
        self.points.computed()
    }

    /// `(D(x), I(x))` by the blends of the module doc, the blends of the first
    /// `sun_lights` (at most [`SUN_LIGHTS`]) suns' `V T`, far `V T` and τ̂ spread, and of
    /// the first `point_lights` (at most [`POINT_LIGHTS`]) point lights' `(V, κ)`; the
    /// others are left at 0 (the corners of a scene with fewer lights hold 0 there).
    /// `None` when `x` is outside the lattice.
    pub fn sample(
        &self,
        x: Vec3,
        (sun_lights, point_lights, log_indirect): (usize, usize, bool),
        eval: &impl Fn(Vec3, u64) -> CornerValue,
    ) -> Option<LatticeSample> {
        let suns_used = sun_lights.min(SUN_LIGHTS);
        let mut direct = Vec3::ZERO;
        let mut suns = [Vec3::ZERO; SUN_LIGHTS];
        let mut sun_far = [Vec3::ZERO; SUN_LIGHTS];
        let mut depth_low = [f32::INFINITY; SUN_LIGHTS];
        let mut depth_high = [f32::NEG_INFINITY; SUN_LIGHTS];
        let mut points = [Vec2::ZERO; POINT_LIGHTS];
        let n = point_lights.min(POINT_LIGHTS);
        let (mut indirect, mut covered_weight) = (Vec3::ZERO, 0.0f32);
        let mut covered: [(f32, Vec3); 8] = [(0.0, Vec3::ZERO); 8];
        let mut count = 0usize;
        let mut inside = true;
        self.points.blend(x, eval, |w, v| {
            inside &= v.depth > DEEP_CORNER;
            direct += w * v.direct;
            for (k, t) in v.suns[..suns_used].iter().enumerate() {
                suns[k] += w * t.truncate();
                sun_far[k] += w * v.sun_far[k];
                depth_low[k] = depth_low[k].min(t.w);
                depth_high[k] = depth_high[k].max(t.w);
            }
            for (p, t) in points[..n].iter_mut().zip(&v.points[..n]) {
                *p += w * *t;
            }
            if let Some(i) = v.indirect {
                indirect += w * i;
                covered_weight += w;
                if log_indirect && count < 8 {
                    covered[count] = (w, i);
                    count += 1;
                }
            }
        })?;
        let mut indirect = (covered_weight > 0.0).then(|| indirect / covered_weight);
        if log_indirect && inside && count > 1 {
            indirect = indirect.map(|arithmetic| {
                log_blend(&covered[..count], covered_weight).unwrap_or(arithmetic)
            });
        }
        let sun_spread = std::array::from_fn(|k| (depth_high[k] - depth_low[k]).max(0.0));
        Some(LatticeSample {
            direct,
            indirect,
            suns,
            sun_spread,
            sun_far,
            points,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Trilinear blending reproduces any affine field exactly; corners are evaluated
    /// once each.
    #[test]
    fn affine_fields_are_exact_and_corners_evaluated_once() {
        let lat = Lattice::new(Vec3::new(-1.0, 0.5, 2.0), Vec3::new(3.0, 4.0, 5.0), 0.25).unwrap();
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let f = |p: Vec3| Vec3::new(2.0 * p.x - p.y + 3.0, p.z + 0.5 * p.x, 7.0 - p.y);
        let eval = |p: Vec3, _i: u64| {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            CornerValue {
                direct: f(p),
                indirect: Some(2.0 * f(p)),
                depth: 0.0,
                suns: [f(p).extend(p.x); SUN_LIGHTS],
                sun_far: [2.0 * f(p); SUN_LIGHTS],
                points: [f(p).truncate(); POINT_LIGHTS],
            }
        };
        let mut rng = crate::sampling::Rng::new(5);
        for _ in 0..2000 {
            let p = Vec3::new(
                -1.0 + 4.0 * rng.uniform(),
                0.5 + 3.5 * rng.uniform(),
                2.0 + 3.0 * rng.uniform(),
            );
            let LatticeSample {
                direct: d,
                indirect: i,
                suns,
                sun_far,
                points,
                ..
            } = lat
                .sample(p, (SUN_LIGHTS, POINT_LIGHTS, false), &eval)
                .unwrap();
            assert!((d - f(p)).abs().max_element() < 1e-4, "{p} {d} {}", f(p));
            assert!((i.unwrap() - 2.0 * f(p)).abs().max_element() < 2e-4);
            assert!((points[3] - f(p).truncate()).abs().max_element() < 1e-4);
            assert!((suns[1] - f(p)).abs().max_element() < 1e-4);
            assert!((sun_far[0] - 2.0 * f(p)).abs().max_element() < 2e-4);
        }
        let n = calls.load(std::sync::atomic::Ordering::Relaxed);
        let corners = 17 * 15 * 13;
        assert!(
            n <= corners,
            "{n} evaluations for at most {corners} corners"
        );
        assert!(
            lat.sample(
                Vec3::new(-2.0, 1.0, 3.0),
                (SUN_LIGHTS, POINT_LIGHTS, false),
                &eval
            )
            .is_none()
        );
    }

    /// In optically deep smoke an indirect E that falls exponentially across cells is
    /// blended exactly (geometrically); the arithmetic blend of the same corners reads
    /// high at the cells' middles by `cosh(Δ/2) − 1` for a fall of e^Δ per cell.
    #[test]
    fn deep_indirect_blend_is_exact_for_an_exponential_fall() {
        let lat = Lattice::new(Vec3::ZERO, Vec3::splat(4.0), 1.0).unwrap();
        let field = |p: Vec3| Vec3::new(2.0, 1.0, 0.5) * (-1.5 * p.x - 0.7 * p.y + 0.2 * p.z).exp();
        let eval = |p: Vec3, _i: u64| CornerValue {
            direct: Vec3::ZERO,
            indirect: Some(field(p)),
            depth: 2.0,
            suns: [Vec4::ZERO; SUN_LIGHTS],
            sun_far: [Vec3::ZERO; SUN_LIGHTS],
            points: [Vec2::ZERO; POINT_LIGHTS],
        };
        let mut rng = crate::sampling::Rng::new(9);
        let mut high = 0.0f32;
        for _ in 0..500 {
            let p = Vec3::new(
                3.5 * rng.uniform(),
                3.5 * rng.uniform(),
                3.5 * rng.uniform(),
            );
            let deep = lat
                .sample(p, (0, 0, true), &eval)
                .unwrap()
                .indirect
                .unwrap();
            let rel = (deep - field(p)).abs() / field(p);
            assert!(rel.max_element() < 1e-4, "{p}: {deep} against {}", field(p));
            let thin = lat
                .sample(p, (0, 0, false), &eval)
                .unwrap()
                .indirect
                .unwrap();
            high = high.max(thin.x / field(p).x - 1.0);
        }
        // A fall of e^2.4 along the cell's diagonal: the arithmetic blend is far off.
        assert!(high > 0.2, "arithmetic blend at most {high} high");
    }

    /// Uncovered corners do not darken the indirect blend; with no covered corner the
    /// indirect value is undefined.
    #[test]
    fn indirect_blend_renormalises_over_covered_corners() {
        let lat = Lattice::new(Vec3::ZERO, Vec3::splat(2.0), 1.0).unwrap();
        let eval = |p: Vec3, _i: u64| CornerValue {
            direct: Vec3::ONE,
            indirect: (p.x < 0.5).then_some(Vec3::splat(4.0)),
            depth: 0.0,
            suns: [Vec4::ZERO; SUN_LIGHTS],
            sun_far: [Vec3::ZERO; SUN_LIGHTS],
            points: [Vec2::ZERO; POINT_LIGHTS],
        };
        let s = lat
            .sample(Vec3::new(0.3, 0.6, 0.2), (0, 0, false), &eval)
            .unwrap();
        let (d, i) = (s.direct, s.indirect);
        assert!((d - Vec3::ONE).abs().max_element() < 1e-6);
        assert!((i.unwrap() - Vec3::splat(4.0)).abs().max_element() < 1e-5);
        let none = |_p: Vec3, _i: u64| CornerValue {
            direct: Vec3::ZERO,
            indirect: None,
            depth: 0.0,
            suns: [Vec4::ZERO; SUN_LIGHTS],
            sun_far: [Vec3::ZERO; SUN_LIGHTS],
            points: [Vec2::ZERO; POINT_LIGHTS],
        };
        let lat2 = Lattice::new(Vec3::ZERO, Vec3::splat(2.0), 1.0).unwrap();
        assert_eq!(
            lat2.sample(Vec3::splat(0.5), (0, 0, false), &none)
                .unwrap()
                .indirect,
            None
        );
    }
}
