//! The Henyey–Greenstein phase function.

use crate::sampling::basis;
use glam::Vec3;
use std::f32::consts::PI;

/// `p(cosθ) = (1 − g²) / (4π (1 + g² − 2g cosθ)^{3/2})`, with cosθ between the
/// direction light travels before and after scattering (g > 0 forward), as Cycles.
#[inline]
pub fn hg(cos_theta: f32, g: f32) -> f32 {
    let denom = 1.0 + g * g - 2.0 * g * cos_theta;
    (1.0 - g * g) / (4.0 * PI * denom * denom.max(1e-12).sqrt())
}

/// Samples a travel direction after scattering from travel direction `wo`
/// (exact inversion of the HG CDF); returns (direction, pdf = hg(cos)).
#[inline]
pub fn sample_hg(wo: Vec3, g: f32, u1: f32, u2: f32) -> (Vec3, f32) {
    let cos_t = if g.abs() < 1e-3 {
        1.0 - 2.0 * u1
    } else {
        let s = (1.0 - g * g) / (1.0 + g - 2.0 * g * u1);
        ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
    };
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let phi = 2.0 * PI * u2;
    let (t, b) = basis(wo);
    let wi = (t * (sin_t * phi.cos()) + b * (sin_t * phi.sin()) + wo * cos_t).normalize();
    (wi, hg(cos_t, g))
}
