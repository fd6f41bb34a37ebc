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
/// that cross the smoke: τ = 1 lets about a third of the light through the typical line
/// of sight, so the smoke's inside shows while its dense core stays dark.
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
/// depth `k · ∫ max(ρ, 0) ds` along parallel probe rays through the grid, in the direction
/// opposite [`three_quarter_view`], equals [`TARGET_MEDIAN_OPTICAL_DEPTH`]. The rays form a
/// 48 × 48 grid over the grid's support box seen from that direction; each integral is a
/// midpoint rule with one sample per voxel (trilinear `ρ`); rays whose integral is 0 miss
/// the smoke and are left out. Returns `None` for a grid with no positive value on any
/// probe ray (nothing to scale).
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
    let voxel = grid.transform().voxel_size().min_element() as f32;
    let h = voxel.max(radius * 1e-4);
    let steps = ((2.0 * radius) / h).ceil() as usize;
    let mut depths = Vec::new();
    for j in 0..PROBE_RAYS_PER_SIDE {
        for i in 0..PROBE_RAYS_PER_SIDE {
            let s = ((i as f32 + 0.5) / PROBE_RAYS_PER_SIDE as f32 * 2.0 - 1.0) * radius;
            let t = ((j as f32 + 0.5) / PROBE_RAYS_PER_SIDE as f32 * 2.0 - 1.0) * radius;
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
