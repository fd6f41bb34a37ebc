//! Choices made for the user when a scene leaves them open: the smoke's extinction scale
//! when no `density_scale` (nor σ_s/σ_a) is given, and the default viewing direction.

use crate::volume::ScalarGrid;
use glam::Vec3;

/// The default camera direction, from the smoke's centre towards the camera: a
/// three-quarter view (40° round from the front, −Y, towards +X; 20° above the horizon),
/// which shows the smoke's depth as well as its width.
pub fn three_quarter_view() -> Vec3 {
    let (az, el) = (40f32.to_radians(), 20f32.to_radians());
    Vec3::new(az.sin() * el.cos(), -az.cos() * el.cos(), el.sin())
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
/// in the direction opposite [`three_quarter_view`], equals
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
    let d = -three_quarter_view();
    let right = d.cross(Vec3::Z).normalize();
    let up = right.cross(d);
    let (mut a, mut b) = (
        glam::Vec2::splat(f32::INFINITY),
        glam::Vec2::splat(f32::NEG_INFINITY),
    );
    for p in visible_points(grid) {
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
pub fn visible_points(grid: &ScalarGrid) -> Vec<Vec3> {
    let mut vmax = 0.0f32;
    let mut count = 0usize;
    grid.for_each_active(|_, _, v| vmax = vmax.max(v));
    if !(vmax > 0.0 && vmax.is_finite()) {
        return Vec::new();
    }
    let threshold = vmax * VISIBLE_FRACTION;
    grid.for_each_active(|_, _, v| count += usize::from(v >= threshold));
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
