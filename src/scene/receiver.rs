//! Where next-event estimation chooses its light (a [`Receiver`]: a medium or surface
//! vertex) and how a choice by importance keeps every reachable light ([`defensive_pdf`]).

use glam::Vec3;

/// Where next-event estimation chooses its light: the shading point and what it is.
#[derive(Clone, Copy, Debug)]
pub struct Receiver {
    pub x: Vec3,
    /// At a surface vertex, its geometric and shading normals on the side light must
    /// arrive from; `None` at a medium vertex.
    pub normals: Option<(Vec3, Vec3)>,
    /// Point and spot lights left out: their light is estimated by equiangular sampling
    /// along the segment instead.
    pub skip_points: bool,
}

impl Receiver {
    /// A scattering vertex in a medium.
    pub fn medium(x: Vec3, skip_points: bool) -> Self {
        Self {
            x,
            normals: None,
            skip_points,
        }
    }

    /// A surface vertex with geometric normal `ng` and shading normal `ns`, both facing
    /// the side light arrives from.
    pub fn surface(x: Vec3, ng: Vec3, ns: Vec3) -> Self {
        Self {
            x,
            normals: Some((ng, ns)),
            skip_points: false,
        }
    }

    /// Upper bound of the cosine factor for light arriving from a cone of directions of
    /// axis `dir` and half-angle α (`sin_a`, `cos_a`): `cos(max(θ − α, 0))` for each
    /// normal, θ its angle to `dir`, the smaller of the two, at least 0. 1 in a medium.
    /// When it is 0 no direction of the cone reaches the surface's lit side.
    pub(crate) fn cos_bound(&self, dir: Vec3, sin_a: f32, cos_a: f32) -> f32 {
        let Some((ng, ns)) = self.normals else {
            return 1.0;
        };
        let bound = |n: Vec3| {
            let c = n.dot(dir).clamp(-1.0, 1.0);
            if c >= cos_a {
                1.0
            } else {
                c * cos_a + (1.0 - c * c).sqrt() * sin_a
            }
        };
        bound(ng).min(bound(ns)).max(0.0)
    }
}

/// Share of the light choice spread uniformly over the lights of nonzero importance, so
/// that a light whose importance is underestimated (it ignores occlusion) is still picked.
const DEFENSIVE_SHARE: f32 = 0.1;

/// Light selection from importances `w_i ≥ 0`: `p_i = (1 − δ) w_i/Σw + δ/n₊` for `w_i > 0`
/// (n₊ lights of nonzero importance, δ = [`DEFENSIVE_SHARE`]), 0 otherwise.
pub fn defensive_pdf(w: f32, total: f32, positive: u32) -> f32 {
    if w > 0.0 && total > 0.0 {
        (1.0 - DEFENSIVE_SHARE) * w / total + DEFENSIVE_SHARE / positive as f32
    } else {
        0.0
    }
}
