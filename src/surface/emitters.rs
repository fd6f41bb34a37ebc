//! Emissive triangles for next-event estimation: selection proportional to
//! area × luminance(emission), then a uniform point on the chosen triangle.

use super::{Surfaces, Texture};
use glam::{Vec2, Vec3};
use std::sync::Arc;

pub use crate::photometry::luminance;

/// One emissive triangle.
#[derive(Clone, Debug)]
struct Emitter {
    triangle: u32,
    positions: [Vec3; 3],
    uvs: Option<[Vec2; 3]>,
    normal: Vec3,
    area: f32,
    emission: Vec3,
    texture: Option<Arc<Texture>>,
    double_sided: bool,
    /// Selection probability (exactly the width of its CDF interval).
    pmf: f32,
}

/// A point sampled on an emissive triangle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmitterSample {
    /// The point (world space).
    pub position: Vec3,
    /// Unit geometric normal of the triangle (its front side).
    pub normal: Vec3,
    /// Emitted radiance in W/(m² sr) at the point (factor × emission texture), on the front
    /// side (and the back side too if `double_sided`).
    pub emission: Vec3,
    /// Whether the material emits from both sides.
    pub double_sided: bool,
    /// Probability density per unit area (m⁻²) of having sampled this point, including the
    /// probability of selecting the triangle: `P(triangle) / area`.
    pub pdf_area: f32,
    /// Index into [`Surfaces::triangles`].
    pub triangle: u32,
    /// Texture coordinates at the point, if the triangle has them.
    pub uv: Option<Vec2>,
}

impl EmitterSample {
    /// Radiance leaving the sample towards direction `to_receiver` (from the sample point):
    /// `emission` on the front side, on the back side only if double-sided, else zero.
    pub fn radiance_toward(&self, to_receiver: Vec3) -> Vec3 {
        if self.double_sided || self.normal.dot(to_receiver) > 0.0 {
            self.emission
        } else {
            Vec3::ZERO
        }
    }
}

/// The emissive triangles of a [`Surfaces`] with a CDF proportional to
/// area × luminance(emission factor) (emission textures are not part of the weight).
#[derive(Clone, Debug, Default)]
pub struct EmitterTable {
    emitters: Vec<Emitter>,
    /// `cdf[0] = 0`, `cdf[n] = 1`, non-decreasing.
    cdf: Vec<f32>,
    /// `slot[triangle]` is the emitter index of a triangle, `u32::MAX` if not emissive.
    slot: Vec<u32>,
    total_power: f64,
}

impl EmitterTable {
    /// Builds the table from the triangles whose material has an emission factor of
    /// positive luminance.
    pub fn new(surfaces: &Surfaces) -> EmitterTable {
        let mut emitters = Vec::new();
        let mut weights = Vec::new();
        let mut slot = vec![u32::MAX; surfaces.triangles().len()];
        let mut total_power = 0.0f64;
        for (i, tri) in surfaces.triangles().iter().enumerate() {
            let Some(m) = surfaces.materials().get(tri.material as usize) else {
                continue;
            };
            let emission = Vec3::from(m.emission).max(Vec3::ZERO);
            let lum = luminance(emission);
            let area = tri.area();
            let w = area as f64 * lum as f64;
            if !(w > 0.0 && w.is_finite()) {
                continue;
            }
            let sides = if m.double_sided { 2.0 } else { 1.0 };
            total_power += w * std::f64::consts::PI * sides;
            slot[i] = emitters.len() as u32;
            weights.push(w);
            emitters.push(Emitter {
                triangle: i as u32,
                positions: tri.positions,
                uvs: tri.uvs,
                normal: tri.geometric_normal(),
                area,
                emission,
                texture: m
                    .emission_texture
                    .and_then(|id| surfaces.textures().get(id.0 as usize).cloned()),
                double_sided: m.double_sided,
                pmf: 0.0,
            });
        }
        let total: f64 = weights.iter().sum();
        let mut cdf = Vec::with_capacity(weights.len() + 1);
        cdf.push(0.0f32);
        let mut acc = 0.0f64;
        for w in &weights {
            acc += w;
            cdf.push((acc / total) as f32);
        }
        if let Some(last) = cdf.last_mut()
            && !emitters.is_empty()
        {
            *last = 1.0;
        }
        for (k, e) in emitters.iter_mut().enumerate() {
            e.pmf = cdf[k + 1] - cdf[k];
        }
        EmitterTable {
            emitters,
            cdf,
            slot,
            total_power,
        }
    }

    /// Number of emissive triangles.
    pub fn len(&self) -> usize {
        self.emitters.len()
    }

    /// Whether there is no emissive triangle.
    pub fn is_empty(&self) -> bool {
        self.emitters.is_empty()
    }

    /// Total emitted power Σ area × π × luminance(L_e) (× 2 for double-sided materials), in
    /// W per unit, for reporting. Emission textures are not included.
    pub fn total_power(&self) -> f64 {
        self.total_power
    }

    /// The world box of every emissive triangle, if any.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut points = self.emitters.iter().flat_map(|e| e.positions);
        let first = points.next()?;
        Some(points.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }

    /// Total area of the emissive triangles, m².
    pub fn total_area(&self) -> f32 {
        self.emitters.iter().map(|e| e.area).sum()
    }

    /// The probability that [`EmitterTable::sample`] selects `triangle` (0 if not emissive).
    pub fn selection_probability(&self, triangle: u32) -> f32 {
        match self.slot.get(triangle as usize) {
            Some(&s) if s != u32::MAX => self.emitters[s as usize].pmf,
            _ => 0.0,
        }
    }

    /// The area density (m⁻²) with which [`EmitterTable::sample`] produces any given point of
    /// `triangle`: `P(triangle) / area`, 0 for a non-emissive triangle. Use for MIS.
    pub fn pdf(&self, triangle: u32) -> f32 {
        match self.slot.get(triangle as usize) {
            Some(&s) if s != u32::MAX => {
                let e = &self.emitters[s as usize];
                e.pmf / e.area
            }
            _ => 0.0,
        }
    }

    /// The same density per unit solid angle seen from `from`, for the point `position` with
    /// unit normal `normal` on `triangle`: `pdf · |position − from|² / |cos θ|`
    /// (∞ at grazing angles, 0 for a non-emissive triangle).
    pub fn pdf_solid_angle(&self, triangle: u32, from: Vec3, position: Vec3, normal: Vec3) -> f32 {
        let pdf = self.pdf(triangle);
        if pdf == 0.0 {
            return 0.0;
        }
        let d = position - from;
        let dist2 = d.length_squared();
        let cos = normal.dot(d).abs() / dist2.sqrt();
        if cos > 0.0 {
            pdf * dist2 / cos
        } else {
            f32::INFINITY
        }
    }

    /// Samples an emissive point: `u0` picks the triangle by the CDF, `(u1, u2)` a uniformly
    /// distributed point on it (`b0 = 1 − √u1`, `b1 = u2·√u1`). All three in [0, 1).
    /// `None` if there are no emitters.
    pub fn sample(&self, u0: f32, u1: f32, u2: f32) -> Option<EmitterSample> {
        if self.emitters.is_empty() {
            return None;
        }
        let u0 = if u0.is_finite() {
            u0.clamp(0.0, 1.0)
        } else {
            0.0
        };
        // First k with cdf[k+1] > u0, skipping zero-width intervals.
        let k = self.cdf[1..]
            .partition_point(|&c| c <= u0)
            .min(self.emitters.len() - 1);
        let e = &self.emitters[k];
        let su = u1.clamp(0.0, 1.0).sqrt();
        let b1 = u2.clamp(0.0, 1.0) * su;
        let b0 = 1.0 - su;
        let b2 = 1.0 - b0 - b1;
        let [p0, p1, p2] = e.positions;
        let position = b0 * p0 + b1 * p1 + b2 * p2;
        let uv = e.uvs.map(|[a, b, c]| b0 * a + b1 * b + b2 * c);
        let emission = match (&e.texture, uv) {
            (Some(t), Some(uv)) => e.emission * t.sample(uv),
            _ => e.emission,
        };
        Some(EmitterSample {
            position,
            normal: e.normal,
            emission,
            double_sided: e.double_sided,
            pdf_area: e.pmf / e.area,
            triangle: e.triangle,
            uv,
        })
    }
}
