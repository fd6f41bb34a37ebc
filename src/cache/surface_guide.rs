//! Hemisphere paths of surface records aimed at the spots that point and spot lights
//! light brightly (`[cache] surface_guide`).
//!
//! A lamp a few centimetres under a ceiling lights the ceiling above it hundreds of times
//! more than the floor: `E = I cos θ / d²` at d = 15 cm against 2.5 m. That small, bright
//! spot then lights the whole room by reflection, and a record's cosine-weighted
//! hemisphere paths find it rarely (a spot of 0.3 m radius 2.6 m away is about 1 % of
//! the cosine measure): its light arrives in a few paths of large weight, the record's
//! noise, and it shows as blotches the size of a zone.
//!
//! **The lamps' first bounce.** Each point or spot light sends `PATCH_RAYS` rays over
//! the sphere (stratified, fixed jitter). A ray's first diffuse hit y becomes a patch:
//! its outgoing luminance `L = ρ(y) I(ω) cos θ_y / (π d²)` (the lamp's direct light,
//! smoke and the lamp's radius left out) and the area the ray's solid angle covers there,
//! `A = (4π / PATCH_RAYS) d² / cos θ_y`.
//!
//! **The guide of a record at x** (normal n): the patches' unoccluded irradiance at x,
//! `Φ_m = L_m A_m max(0, n·ω_m) max(0, −n_m·ω_m) / |y_m − x|²`, the `GUIDE_PATCHES`
//! largest kept; the guide samples patch m with probability `π_m = Φ_m / Σ Φ` and then a
//! direction uniformly in the cone toward y_m of half-angle `asin(min(r_m / |y_m − x|,
//! 1/2))`, `r_m = √(A_m/π)`: the density `p_g(ω) = Σ_m π_m [ω ∈ C_m] / (2π(1 − cos θ_m))`.
//!
//! **The estimate** (the balance heuristic over two sample counts, Veach 1997 §9.2): the
//! record's `N_c` stratified cosine-weighted paths and `N_g` guided ones all count as
//! samples of the one combined density, `E = Σ_k L_k cos θ_k / (N_c cos θ_k/π + N_g
//! p_g(ω_k))`: unbiased whatever the guide (the cosine density is positive wherever the
//! integrand is), the plain cosine estimate `π L / N_c` where no cone reaches. The guided
//! rays are traced like the others (cache reuse, smoke from the volume cache, the path
//! tracer past the first hit): only where they go changes.

use crate::sampling::{Rng, basis};
use crate::scene::{Light, Scene};
use crate::surface::luminance;
use glam::Vec3;
use std::f32::consts::PI;

/// Rays per lamp that find its lit patches.
pub const PATCH_RAYS: usize = 64;
/// Patches in one record's guide (the largest contributions).
pub const GUIDE_PATCHES: usize = 48;
/// A cone's radius over its patch's equal-area radius: the discs overlap and cover
/// the lit surface without gaps (a gap is left to the cosine-weighted paths alone).
const COVER: f32 = 1.5;
/// Below this share of the unoccluded lamp light at a record (direct + patches), the
/// patches do not guide it: its guided paths would be mostly wasted.
const MIN_GUIDE_SHARE: f32 = 0.02;

/// A lamp-lit surface patch.
#[derive(Clone, Copy, Debug)]
struct Patch {
    position: Vec3,
    /// Unit normal on the lamp's side.
    normal: Vec3,
    /// `L · A`: outgoing luminance times area.
    power: f32,
    /// `√(A/π)`.
    radius: f32,
}

/// The patches of every point and spot light's first bounce, and the lamps.
#[derive(Clone, Debug, Default)]
pub struct BounceGuide {
    patches: Vec<Patch>,
    /// (position, luminance of the intensity's peak) of each point and spot light.
    lamps: Vec<(Vec3, f32)>,
}

/// A cone of directions toward a patch.
#[derive(Clone, Copy, Debug)]
struct Cone {
    axis: Vec3,
    /// sin² of the half-angle.
    sin2_max: f32,
    /// `1 − cos` of the half-angle, `sin²/(1 + cos)` (no cancellation for small cones).
    h_max: f32,
    /// The cone's probability over its solid angle `2π h_max`.
    density: f32,
    /// Cumulative probability up to and including this cone.
    cumulative: f32,
}

/// One record's guide: cones toward its strongest patches.
#[derive(Clone, Debug)]
pub struct RecordGuide {
    cones: Vec<Cone>,
}

impl BounceGuide {
    /// Traces each point and spot light's `PATCH_RAYS` rays (stratified over the sphere
    /// with a jitter fixed by `seed`) to their first diffuse hits.
    pub fn build(scene: &Scene, seed: u64) -> Self {
        let side = (PATCH_RAYS as f32).sqrt() as usize;
        let n = side * side;
        let solid_angle = 4.0 * PI / n as f32;
        let mut guide = BounceGuide::default();
        for (li, light) in scene.lights.lights.iter().enumerate() {
            let (Light::Point {
                position,
                intensity,
                ..
            }
            | Light::Spot {
                position,
                intensity,
                ..
            }) = light
            else {
                continue;
            };
            guide
                .lamps
                .push((*position, luminance(*intensity).max(0.0)));
            let mut rng = Rng::for_sample(seed ^ 0xB0_0CE5, u64::MAX - 13, li as u64);
            for k in 0..n {
                let (i, j) = (k % side, k / side);
                let u1 = (i as f32 + rng.uniform()) / side as f32;
                let u2 = (j as f32 + rng.uniform()) / side as f32;
                let w = crate::sampling::uniform_sphere(u1, u2);
                let factor = light.emission_factor(w);
                if factor <= 0.0 {
                    continue;
                }
                let Some(h) = scene.surfaces.closest_hit(*position, w, 0.0, f32::INFINITY) else {
                    continue;
                };
                let albedo = luminance(scene.surfaces.albedo_at(&h));
                let normal = if h.geometric_normal.dot(w) < 0.0 {
                    h.geometric_normal
                } else {
                    -h.geometric_normal
                };
                let cos = (-normal.dot(w)).max(0.05);
                let d2 = h.t * h.t;
                let radiance = albedo * luminance(*intensity) * factor * cos / (PI * d2);
                let area = solid_angle * d2 / cos;
                if radiance > 0.0 && radiance.is_finite() {
                    guide.patches.push(Patch {
                        position: h.position,
                        normal,
                        power: radiance * area,
                        radius: (area / PI).sqrt(),
                    });
                }
            }
        }
        guide
    }

    /// Whether any lamp lit a patch.
    pub fn is_empty(&self) -> bool {
        self.patches.is_empty()
    }

    /// The guide of a record at `x` (shading normal `n`, geometric normal `ng`): the cones
    /// toward its `GUIDE_PATCHES` strongest patches, or `None` when the patches' light is
    /// below `MIN_GUIDE_SHARE` of the lamps' unoccluded direct plus patch light there.
    pub fn at(&self, x: Vec3, n: Vec3, ng: Vec3) -> Option<RecordGuide> {
        let mut flux: Vec<(f32, usize)> = Vec::new();
        for (m, p) in self.patches.iter().enumerate() {
            let v = p.position - x;
            let d2 = v.length_squared();
            if d2 <= 1e-8 {
                continue;
            }
            let w = v / d2.sqrt();
            if ng.dot(w) <= 0.0 {
                continue;
            }
            let f = p.power * n.dot(w).max(0.0) * (-p.normal.dot(w)).max(0.0) / d2;
            if f > 0.0 && f.is_finite() {
                flux.push((f, m));
            }
        }
        let total: f32 = flux.iter().map(|f| f.0).sum();
        let direct: f32 = (self.lamps.iter())
            .map(|&(q, i)| {
                let v = q - x;
                let d2 = v.length_squared().max(1e-8);
                i * n.dot(v / d2.sqrt()).max(0.0) / d2
            })
            .sum();
        let guided = total > MIN_GUIDE_SHARE * (total + direct);
        if !guided || !total.is_finite() {
            return None;
        }
        if flux.len() > GUIDE_PATCHES {
            flux.select_nth_unstable_by(GUIDE_PATCHES - 1, |a, b| b.0.total_cmp(&a.0));
            flux.truncate(GUIDE_PATCHES);
        }
        // A fixed order (by patch index), so the sampling does not depend on the
        // selection's internal order.
        flux.sort_unstable_by_key(|f| f.1);
        let kept: f32 = flux.iter().map(|f| f.0).sum();
        let mut cumulative = 0.0;
        let cones = flux
            .iter()
            .map(|&(f, m)| {
                let p = &self.patches[m];
                let v = p.position - x;
                let d = v.length();
                let sin = (COVER * p.radius / d).min(0.5);
                let sin2_max = sin * sin;
                let h_max = sin2_max / (1.0 + (1.0 - sin2_max).sqrt());
                let prob = f / kept;
                cumulative += prob;
                Cone {
                    axis: v / d,
                    sin2_max,
                    h_max,
                    density: prob / (2.0 * PI * h_max),
                    cumulative,
                }
            })
            .collect();
        Some(RecordGuide { cones })
    }
}

impl RecordGuide {
    /// A guided direction from the stratified number `u0` (which cone, by inverse CDF)
    /// and `(u1, u2)` (where in it: `1 − cos θ = u1 h_max`, φ = 2π u2).
    pub fn sample(&self, u0: f32, u1: f32, u2: f32) -> Vec3 {
        let last = self.cones.len() - 1;
        let i = self.cones.partition_point(|c| c.cumulative <= u0).min(last);
        let c = &self.cones[i];
        let h = u1 * c.h_max;
        let sin = (h * (2.0 - h)).max(0.0).sqrt();
        let phi = 2.0 * PI * u2;
        let (t, b) = basis(c.axis);
        (t * (sin * phi.cos()) + b * (sin * phi.sin()) + c.axis * (1.0 - h)).normalize()
    }

    /// `a cos θ/π + b p_g(ω)` at the unit direction `w` (`cos` = cos θ to the normal): the
    /// density of `a` cosine-weighted samples and `b` guided ones together, a sample
    /// count each (the balance heuristic's denominator) or a probability each (a
    /// one-sample mixture).
    pub fn combined_density(&self, w: Vec3, cos: f32, a: f32, b: f32) -> f32 {
        a * cos / PI + b * self.pdf(w)
    }

    /// `p_g(ω)`, the guide's solid-angle density at the unit direction `w`: the sum of
    /// the densities of the cones holding it (`|w × axis|² ≤ sin²`, which keeps its
    /// precision in cones of a fraction of a degree, where `w · axis ≥ cos` does not).
    pub fn pdf(&self, w: Vec3) -> f32 {
        (self.cones.iter())
            .filter(|c| {
                c.axis.dot(w) > 0.0 && c.axis.cross(w).length_squared() <= c.sin2_max * (1.0 + 1e-4)
            })
            .map(|c| c.density)
            .sum()
    }
}

/// The cosine-weighted stratum (of the 4 × 4 over `(u1, u2)` that
/// [`crate::sampling::cosine_hemisphere`] maps) a unit direction `w` above the tangent
/// plane of `n` falls in: `u1 = sin²θ`, `u2 = φ/2π`.
pub fn cosine_stratum(n: Vec3, w: Vec3) -> usize {
    let (t, b) = basis(n);
    let z = w.dot(n).clamp(0.0, 1.0);
    let u1 = 1.0 - z * z;
    let mut phi = w.dot(b).atan2(w.dot(t));
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let u2 = phi / (2.0 * PI);
    ((4.0 * u1) as usize).min(3) + 4 * ((4.0 * u2) as usize).min(3)
}
