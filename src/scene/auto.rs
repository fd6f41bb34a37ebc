//! Choices made for the user when a scene leaves them open: the smoke's extinction scale
//! when no `density_scale` (nor σ_s/σ_a) is given, and the default viewing direction.

use crate::volume::{ScalarGrid, active_offsets, local_of_offset};
use glam::{IVec3, Vec3};
use rayon::prelude::*;

/// The default camera direction, from the smoke's centre towards the camera: a
/// three-quarter view (40° round from the front, −Y, towards +X; 20° above the horizon),
/// which shows the smoke's depth as well as its width.
pub fn three_quarter_view() -> Vec3 {
    view_from(20.0)
}

/// The direction towards a camera 40° round from the front (−Y, towards +X) and
/// `elevation_deg` above the horizon.
fn view_from(elevation_deg: f32) -> Vec3 {
    let (az, el) = (40f32.to_radians(), elevation_deg.to_radians());
    Vec3::new(az.sin() * el.cos(), -az.cos() * el.cos(), el.sin())
}

/// Vertical extent below which smoke counts as a horizontal layer, relative to its
/// larger horizontal extent ([`default_view`]).
pub const LAYER_RATIO: f32 = 0.1;

/// The default camera direction for smoke at `points`: the [`three_quarter_view`], or,
/// for a horizontal layer (vertical extent under [`LAYER_RATIO`] of the horizontal one,
/// e.g. smoke spread under a ceiling), the same azimuth from 45° above: from 20° a layer
/// shows as a thin sliver, from 45° as a rhombus that fills the frame.
pub fn default_view(points: &[Vec3]) -> Vec3 {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for &p in points {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    let e = hi - lo;
    if e.is_finite() && e.z < LAYER_RATIO * e.x.max(e.y) {
        view_from(45.0)
    } else {
        three_quarter_view()
    }
}

/// The median optical depth the automatic extinction scale aims at along the probe rays
/// through the middle of the smoke: τ = 1 lets about a third of the light through the
/// centre of the picture, so the smoke's inside shows while its dense core stays dark.
pub const TARGET_MEDIAN_OPTICAL_DEPTH: f32 = 1.0;

/// Probe rays per side of the square grid of parallel rays [`auto_density_scale`] casts.
const PROBE_RAYS_PER_SIDE: usize = 48;

/// An extinction scale chosen from the grid itself ([`auto_density_scale`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutoScale {
    /// σ_t per unit grid value, 1/m.
    pub density_scale: f32,
    /// Median of `∫ max(ρ, 0) ds` (grid units · m) over the probe rays that cross the smoke.
    pub median_unit_depth: f32,
    /// How many probe rays crossed the smoke.
    pub rays: usize,
}

/// Chooses the extinction scale `k` (1/m per unit grid value) so that the median optical
/// depth `k · ∫ max(ρ, 0) ds` along parallel probe rays through the middle of the smoke,
/// in the direction opposite the [`default_view`], equals
/// [`TARGET_MEDIAN_OPTICAL_DEPTH`]. "The middle": the central third, across and up, of
/// the extent of the [`visible_points`] seen from that direction — the centre of what the
/// default camera frames, whatever camera the scene uses, so the choice depends on the
/// grid only. The rays form a 48 × 48 grid there; each integral is a midpoint rule with
/// one sample per voxel (trilinear `ρ`) across the grid's support box; rays whose
/// integral is 0 miss the smoke and are left out. Returns `None` for a grid with no
/// positive value on any probe ray (nothing to scale).
pub fn auto_density_scale(grid: &ScalarGrid) -> Option<AutoScale> {
    let (lo, hi) = grid.support_bounds()?;
    let (lo, hi) = (lo.as_vec3(), hi.as_vec3());
    let centre = (lo + hi) * 0.5;
    let radius = ((hi - lo) * 0.5).length();
    if !(radius.is_finite() && radius > 0.0) {
        return None;
    }
    let visible = visible_points(grid);
    let (right, up, d) = super::camera::view_basis(default_view(&visible));
    let (mut a, mut b) = (
        glam::Vec2::splat(f32::INFINITY),
        glam::Vec2::splat(f32::NEG_INFINITY),
    );
    for p in visible {
        let q = glam::Vec2::new((p - centre).dot(right), (p - centre).dot(up));
        a = a.min(q);
        b = b.max(q);
    }
    if !(a.is_finite() && b.is_finite()) {
        return None;
    }
    let (mid, third) = ((a + b) * 0.5, (b - a) / 3.0);
    let voxel = grid.transform().voxel_size().min_element() as f32;
    let h = voxel.max(radius * 1e-4);
    let steps = ((2.0 * radius) / h).ceil() as usize;
    let mut depths = Vec::new();
    for j in 0..PROBE_RAYS_PER_SIDE {
        for i in 0..PROBE_RAYS_PER_SIDE {
            let f = |n: usize| (n as f32 + 0.5) / PROBE_RAYS_PER_SIDE as f32 - 0.5;
            let s = mid.x + f(i) * third.x;
            let t = mid.y + f(j) * third.y;
            let origin = centre + right * s + up * t - d * radius;
            let mut tau = 0.0f64;
            for k in 0..steps {
                let p = origin + d * ((k as f32 + 0.5) * h);
                tau += grid.trilinear(p).max(0.0) as f64 * h as f64;
            }
            if tau > 0.0 && tau.is_finite() {
                depths.push(tau as f32);
            }
        }
    }
    if depths.is_empty() {
        return None;
    }
    depths.sort_by(f32::total_cmp);
    let median = depths[depths.len() / 2];
    let density_scale = TARGET_MEDIAN_OPTICAL_DEPTH / median;
    density_scale.is_finite().then_some(AutoScale {
        density_scale,
        median_unit_depth: median,
        rays: depths.len(),
    })
}

/// Fraction of the grid's largest value below which voxels are not framed
/// ([`visible_points`]).
pub const VISIBLE_FRACTION: f32 = 0.05;

/// Largest number of points [`visible_points`] returns.
const MAX_VISIBLE_POINTS: usize = 50_000;

/// World positions of the smoke a default camera should frame: the cell corners of the
/// voxels (and tiles) whose value is at least [`VISIBLE_FRACTION`] of the grid's largest
/// value (the faint tails of a puff and the padding of a simulation box are left out),
/// every n-th voxel when there are more than 50 000 / 8 of them. Empty for a grid with no
/// positive value.
///
/// Voxels are numbered 1, 2, … in [`ScalarGrid::for_each_active`] order (bricks, then
/// tiles) among those not below the threshold, and voxel `n` is kept when `n` is a
/// multiple of the stride (tiles always). Bricks are counted and then visited in
/// parallel, each from the number of kept-or-skipped voxels before it (a prefix sum of
/// the counts), so the points and their order are those of the sequential walk.
pub fn visible_points(grid: &ScalarGrid) -> Vec<Vec3> {
    let vmax = grid.active_range().map_or(0.0, |r| r.1.max(0.0));
    if !(vmax > 0.0 && vmax.is_finite()) {
        return Vec::new();
    }
    let threshold = vmax * VISIBLE_FRACTION;
    let count = grid.count_active_at_least(threshold);
    let stride = (count * 8).div_ceil(MAX_VISIBLE_POINTS).max(1);
    let off = grid.voxel_centre().offset();
    let xf = grid.transform();
    let corners = |min: IVec3, edge: i32, out: &mut Vec<Vec3>| {
        let lo = min.as_vec3() + Vec3::splat(off - 0.5);
        for k in 0..8 {
            let c = Vec3::new((k & 1) as f32, ((k >> 1) & 1) as f32, ((k >> 2) & 1) as f32);
            out.push(xf.index_to_world_point(lo + c * edge as f32));
        }
    };
    // Per brick, the active voxels not below the threshold (NaN included, as the
    // sequential walk's `v < threshold` test lets NaN through).
    let shown = |b: usize| {
        let values = grid.brick_values(b);
        active_offsets(grid.brick_mask(b))
            .filter(move |&n| values[n] >= threshold || values[n].is_nan())
    };
    let counts: Vec<usize> = (0..grid.brick_count())
        .into_par_iter()
        .map(|b| shown(b).count())
        .collect();
    let mut before = Vec::with_capacity(counts.len());
    let mut n = 0usize;
    for c in &counts {
        before.push(n);
        n += c;
    }
    let parts: Vec<Vec<Vec3>> = (0..grid.brick_count())
        .into_par_iter()
        .map(|b| {
            let mut out = Vec::new();
            // No multiple of the stride in (before, before + count]: nothing kept.
            if (before[b] + counts[b]) / stride == before[b] / stride {
                return out;
            }
            let origin = grid.brick_origin(b);
            for (j, v) in shown(b).enumerate() {
                if (before[b] + j + 1).is_multiple_of(stride) {
                    corners(origin + local_of_offset(v), 1, &mut out);
                }
            }
            out
        })
        .collect();
    let mut points = parts.concat();
    for t in grid.tiles() {
        if t.value < threshold {
            continue;
        }
        n += 1;
        if !n.is_multiple_of(stride) && t.size == 1 {
            continue;
        }
        corners(t.min, t.size, &mut points);
    }
    points
}

/// The default image's pixel count (512 × 384, as a 4:3 image).
pub const DEFAULT_PIXELS: u32 = 512 * 384;

/// The image shapes a default camera chooses from (width : height).
const DEFAULT_SHAPES: [(u32, u32); 5] = [(16, 9), (4, 3), (1, 1), (3, 4), (9, 16)];

/// Width over height of `points` seen from the direction `from` (world, towards the
/// camera), orthographically: the extents of their projections on the camera's right
/// and up axes (the basis [`super::Camera::framing_points`] uses). 1 for a degenerate set.
pub fn projected_aspect(points: &[Vec3], from: Vec3) -> f32 {
    let (right, up, _) = super::camera::view_basis(from);
    let (mut lo, mut hi) = (
        glam::Vec2::splat(f32::INFINITY),
        glam::Vec2::splat(f32::NEG_INFINITY),
    );
    for p in points {
        let q = glam::Vec2::new(p.dot(right), p.dot(up));
        lo = lo.min(q);
        hi = hi.max(q);
    }
    let e = hi - lo;
    if e.x > 0.0 && e.y > 0.0 && e.is_finite() {
        e.x / e.y
    } else {
        1.0
    }
}

/// The default image size for smoke whose projection has width/height `aspect`: of the
/// shapes 16:9, 4:3, 1:1, 3:4 and 9:16, the one nearest to `aspect` (in log ratio), at
/// about [`DEFAULT_PIXELS`] pixels, sides rounded to multiples of 16. A tall plume gets a
/// portrait image and a flat layer a wide one, so that the framed smoke fills the frame
/// (a 1:3 plume in a 4:3 image covers a quarter of it at most).
pub fn default_resolution(aspect: f32) -> (u32, u32) {
    let (sw, sh) = DEFAULT_SHAPES
        .into_iter()
        .min_by(|a, b| {
            let d = |s: (u32, u32)| ((s.0 as f32 / s.1 as f32) / aspect).ln().abs();
            d(*a).total_cmp(&d(*b))
        })
        .expect("shapes");
    let unit = (DEFAULT_PIXELS as f32 / (sw * sh) as f32).sqrt();
    let round = |v: f32| ((v / 16.0).round() as u32).max(1) * 16;
    (round(sw as f32 * unit), round(sh as f32 * unit))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vdb::SparseData;
    use crate::volume::{IndexTransform, SparseGrid, VoxelCentre};

    /// The sequential walk [`visible_points`] must reproduce: voxels in
    /// `for_each_active` order, the n-th not below the threshold kept when n is a multiple
    /// of the stride, tiles always.
    fn visible_points_sequential(grid: &ScalarGrid) -> Vec<Vec3> {
        let vmax = grid.active_range().map_or(0.0, |r| r.1.max(0.0));
        if !(vmax > 0.0 && vmax.is_finite()) {
            return Vec::new();
        }
        let threshold = vmax * VISIBLE_FRACTION;
        let count = grid.count_active_at_least(threshold);
        let stride = (count * 8).div_ceil(MAX_VISIBLE_POINTS).max(1);
        let off = grid.voxel_centre().offset();
        let xf = grid.transform();
        let mut points = Vec::new();
        let mut n = 0usize;
        grid.for_each_active(|min, edge, v| {
            if v < threshold {
                return;
            }
            n += 1;
            if !n.is_multiple_of(stride) && edge == 1 {
                return;
            }
            let lo = min.as_vec3() + Vec3::splat(off - 0.5);
            for k in 0..8 {
                let c = Vec3::new((k & 1) as f32, ((k >> 1) & 1) as f32, ((k >> 2) & 1) as f32);
                points.push(xf.index_to_world_point(lo + c * edge as f32));
            }
        });
        points
    }

    /// A grid of `bricks` random bricks (about half their voxels active, values in
    /// [0, 1), a few NaN) and two tiles, one below the visibility threshold.
    fn random_grid(bricks: usize, seed: u64) -> ScalarGrid {
        let mut rng = crate::sampling::Rng::new(seed);
        let mut data = SparseData {
            background: 0.0f32,
            leaf_origins: Vec::new(),
            leaf_values: Vec::new(),
            leaf_masks: Vec::new(),
            tiles: vec![([64, 0, -64], 8, 0.9), ([64, 64, -64], 8, 0.01)],
        };
        for b in 0..bricks as i32 {
            data.leaf_origins
                .push([8 * (b % 7), 8 * (b / 7 % 11), 8 * (b / 77)]);
            let mut mask = [0u64; 8];
            for m in 0..512 {
                let v = rng.uniform();
                data.leaf_values.push(if v < 0.001 { f32::NAN } else { v });
                if rng.uniform() < 0.5 {
                    mask[m / 64] |= 1 << (m % 64);
                }
            }
            data.leaf_masks.push(mask);
        }
        let t = IndexTransform::uniform(0.1, glam::DVec3::new(0.3, -0.2, 1.0));
        SparseGrid::from_sparse("density", data, t, VoxelCentre::Cycles)
    }

    /// The parallel pass keeps the same points in the same order as the sequential walk,
    /// with stride 1 (12 bricks) and with strides above 1 (300 and 3000 bricks).
    #[test]
    fn visible_points_match_the_sequential_walk() {
        for (bricks, seed) in [(12, 1), (300, 2), (3000, 3)] {
            let g = random_grid(bricks, seed);
            let want = visible_points_sequential(&g);
            let got = visible_points(&g);
            assert!(!want.is_empty());
            assert_eq!(got.len(), want.len(), "{bricks} bricks");
            for (i, (a, b)) in got.iter().zip(&want).enumerate() {
                assert!(
                    a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits),
                    "{bricks} bricks, point {i}: {a} vs {b}"
                );
            }
        }
    }

    /// 4:3 smoke keeps the 512 × 384 default; a tall plume gets a portrait image, a flat
    /// layer a wide one, at about the same pixel count.
    #[test]
    fn the_default_image_follows_the_smoke_shape() {
        assert_eq!(default_resolution(4.0 / 3.0), (512, 384));
        assert_eq!(default_resolution(1.25), (512, 384));
        assert_eq!(default_resolution(0.3), (336, 592));
        assert_eq!(default_resolution(0.75), (384, 512));
        assert_eq!(default_resolution(1.0), (448, 448));
        assert_eq!(default_resolution(5.0), (592, 336));
        for a in [0.1, 0.5, 1.0, 2.0, 10.0] {
            let (w, h) = default_resolution(a);
            let n = (w * h) as f32 / DEFAULT_PIXELS as f32;
            assert!((0.9..1.1).contains(&n), "{a}: {w}x{h}");
        }
        // A layer is seen from 45° above, anything else from 20°.
        let layer = [Vec3::ZERO, Vec3::new(3.0, 3.0, 0.05)];
        assert!((default_view(&layer).z - 45f32.to_radians().sin()).abs() < 1e-6);
        let puff = [Vec3::ZERO, Vec3::new(3.0, 3.0, 0.5)];
        assert_eq!(default_view(&puff), three_quarter_view());
        // A box twice as tall as it is wide, seen from the side.
        let pts = [
            Vec3::ZERO,
            Vec3::new(1.0, 0.0, 2.0),
            Vec3::new(1.0, 0.0, 0.0),
        ];
        assert!((projected_aspect(&pts, -Vec3::Y) - 0.5).abs() < 1e-6);
    }
}
