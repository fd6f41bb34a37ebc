//! Lights and their sampling, with the units and formulas of Blender Cycles
//! (measured in `shared/docs/CYCLES.md`).
//!
//! - Sun: irradiance `E` W/m² on a surface facing it. With an angular diameter
//!   `2θ_h`, a disc of radiance `L = E / (π sin²θ_h)` (so that a surface facing the
//!   sun receives exactly `E`); with 0, a delta direction.
//! - Point: power `P` W, intensity `I = P/(4π)` W/sr, `E = I cosθ / d²`. With a
//!   radius `r`, a disc facing the shaded point, of radiance `I/(πr²)`; on axis
//!   `E = P/(4π(d² + r²))`, as Cycles.
//! - Spot: a point light times a cone factor: 0 outside the half-angle
//!   `θ_o = cone/2`, 1 inside, with a smoothstep over the outer `blend` fraction of
//!   `1 − cos θ_o` (Blender's spot_blend). No extra cosine falloff.
//! - Environment: constant radiance `L` from every direction.
//! - Emissive surfaces (glTF emissive materials, `[[quad]]` emission): radiance `L_e`
//!   W/(m²·sr), sampled by area ∝ area × luminance.

use crate::sampling::{Rng, uniform_cone, uniform_disk, uniform_sphere};
use crate::surface::Surfaces;
use glam::Vec3;
use std::f32::consts::PI;

/// One light (emissive surfaces are one light: the surfaces' emitter table).
#[derive(Clone, Debug)]
pub enum Light {
    Sun {
        to_sun: Vec3,
        irradiance: Vec3,
        /// cos θ_h of the disc's half-angle; 1 for a delta sun.
        cos_half: f32,
    },
    Point {
        position: Vec3,
        intensity: Vec3,
        radius: f32,
    },
    Spot {
        position: Vec3,
        axis: Vec3,
        intensity: Vec3,
        radius: f32,
        cos_outer: f32,
        smooth: f32,
    },
    Environment {
        radiance: Vec3,
    },
    EmissiveSurfaces,
}

/// A light sample seen from a shading point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the shading point to the light.
    pub wi: Vec3,
    /// Distance to the sampled point (∞ for distant lights).
    pub dist: f32,
    /// Incident radiance (or, for delta lights, irradiance at normal incidence).
    pub li: Vec3,
    /// Solid-angle pdf of `wi` (1 for delta lights), not including light selection.
    pub pdf: f32,
    /// No ray can hit this light (points, spots, delta suns): next-event estimation takes full weight.
    pub delta: bool,
}

/// Smoothstep of Blender's spot blend: `t²(3 − 2t)` of t clamped to [0, 1].
fn smoothstep(t: f32) -> f32 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl Light {
    /// The position of a point or spot light; `None` for the distant and area lights.
    pub fn position(&self) -> Option<Vec3> {
        match *self {
            Light::Point { position, .. } | Light::Spot { position, .. } => Some(position),
            _ => None,
        }
    }

    /// Whether the light can be hit by a ray (and so needs MIS).
    pub fn is_delta(&self) -> bool {
        match self {
            Light::Sun { cos_half, .. } => *cos_half >= 1.0,
            Light::Point { .. } | Light::Spot { .. } => true,
            Light::Environment { .. } | Light::EmissiveSurfaces => false,
        }
    }

    /// Radiance of a sun disc `E / (π sin²θ_h)`.
    fn sun_radiance(irradiance: Vec3, cos_half: f32) -> Vec3 {
        irradiance / (PI * (1.0 - cos_half * cos_half))
    }

    /// Spot cone factor for the direction `dir` from the light to the point.
    fn spot_factor(axis: Vec3, cos_outer: f32, smooth: f32, dir: Vec3) -> f32 {
        let c = axis.dot(dir);
        if c <= cos_outer {
            0.0
        } else if smooth > 0.0 {
            smoothstep((c - cos_outer) / smooth)
        } else {
            1.0
        }
    }

    /// Samples the light from shading point `x`.
    pub fn sample(&self, x: Vec3, surfaces: &Surfaces, rng: &mut Rng) -> Option<LightSample> {
        match *self {
            Light::Sun {
                to_sun,
                irradiance,
                cos_half,
            } => {
                if cos_half >= 1.0 {
                    Some(LightSample {
                        wi: to_sun,
                        dist: f32::INFINITY,
                        li: irradiance,
                        pdf: 1.0,
                        delta: true,
                    })
                } else {
                    let wi = uniform_cone(to_sun, cos_half, rng.uniform(), rng.uniform());
                    Some(LightSample {
                        wi,
                        dist: f32::INFINITY,
                        li: Self::sun_radiance(irradiance, cos_half),
                        pdf: 1.0 / (2.0 * PI * (1.0 - cos_half)),
                        delta: false,
                    })
                }
            }
            Light::Point {
                position,
                intensity,
                radius,
            } => Self::sample_point(x, position, intensity, radius, rng),
            Light::Spot {
                position,
                axis,
                intensity,
                radius,
                cos_outer,
                smooth,
            } => {
                let f =
                    Self::spot_factor(axis, cos_outer, smooth, (x - position).normalize_or_zero());
                if f <= 0.0 {
                    return None;
                }
                Self::sample_point(x, position, intensity * f, radius, rng)
            }
            Light::Environment { radiance } => Some(LightSample {
                wi: uniform_sphere(rng.uniform(), rng.uniform()),
                dist: f32::INFINITY,
                li: radiance,
                pdf: 1.0 / (4.0 * PI),
                delta: false,
            }),
            Light::EmissiveSurfaces => {
                Self::sample_emitters(x, surfaces, [rng.uniform(), rng.uniform(), rng.uniform()])
            }
        }
    }

    /// The emissive surfaces' sample of [`Light::sample`] from given uniforms `u` (emitter
    /// choice, then the triangle's two coordinates), for callers that stratify them.
    pub fn sample_emitters(x: Vec3, surfaces: &Surfaces, u: [f32; 3]) -> Option<LightSample> {
        let s = surfaces.emitters().sample(u[0], u[1], u[2])?;
        let d = s.position - x;
        let dist2 = d.length_squared();
        if dist2 <= 0.0 {
            return None;
        }
        let dist = dist2.sqrt();
        let wi = d / dist;
        let cos_l = s.normal.dot(-wi).abs();
        if cos_l <= 1e-8 {
            return None;
        }
        let li = s.radiance_toward(-wi);
        if li == Vec3::ZERO {
            return None;
        }
        Some(LightSample {
            wi,
            dist,
            li,
            pdf: s.pdf_area * dist2 / cos_l,
            delta: false,
        })
    }

    /// A point light of intensity `i`, or a disc of radius `r` facing `x` with radiance `I/(πr²)`.
    fn sample_point(
        x: Vec3,
        position: Vec3,
        i: Vec3,
        r: f32,
        rng: &mut Rng,
    ) -> Option<LightSample> {
        let to_x = x - position;
        let d2 = to_x.length_squared();
        if d2 <= 0.0 {
            return None;
        }
        if r <= 0.0 {
            let d = d2.sqrt();
            return Some(LightSample {
                wi: -to_x / d,
                dist: d,
                li: i / d2,
                pdf: 1.0,
                delta: true,
            });
        }
        let n = to_x / d2.sqrt();
        let (t, b) = crate::sampling::basis(n);
        let (dx, dy) = uniform_disk(rng.uniform(), rng.uniform());
        let q = position + (t * dx + b * dy) * r;
        let v = q - x;
        let dist = v.length();
        let wi = v / dist;
        let cos_l = n.dot(-wi);
        if cos_l <= 1e-8 {
            return None;
        }
        let area = PI * r * r;
        // The disc cannot be hit by rays, so it has no MIS partner: flagged like a delta light.
        Some(LightSample {
            wi,
            dist,
            li: i / area,
            pdf: dist * dist / (cos_l * area),
            delta: true,
        })
    }

    /// Radiance seen along an escaping ray of direction `d` (environment, sun disc).
    pub fn escaped_radiance(&self, d: Vec3) -> Vec3 {
        match *self {
            Light::Environment { radiance } => radiance,
            Light::Sun {
                to_sun,
                irradiance,
                cos_half,
            } if cos_half < 1.0 && d.dot(to_sun) >= cos_half => {
                Self::sun_radiance(irradiance, cos_half)
            }
            _ => Vec3::ZERO,
        }
    }

    /// Solid-angle pdf with which [`Light::sample`] picks an escaping direction `d`.
    pub fn escaped_pdf(&self, d: Vec3) -> f32 {
        match *self {
            Light::Environment { .. } => 1.0 / (4.0 * PI),
            Light::Sun {
                to_sun, cos_half, ..
            } if cos_half < 1.0 && d.dot(to_sun) >= cos_half => 1.0 / (2.0 * PI * (1.0 - cos_half)),
            _ => 0.0,
        }
    }
}

/// The scene's lights, selected for next-event estimation with probability ∝ a rough
/// measure of the irradiance each brings (sun: E; environment: 4πL; point and spot: I at
/// 1 m; emissive surfaces: their power over 4π·(1 m)²), floored at 5 % of the mean so
/// that no light is starved (selection only changes variance, never the expectation).
#[derive(Clone, Debug, Default)]
pub struct Lights {
    pub lights: Vec<Light>,
    /// Selection probabilities, same order as `lights`; filled by [`Lights::finalize`].
    probabilities: Vec<f32>,
}

impl Lights {
    /// Computes the selection probabilities; call after the last light is added.
    pub fn finalize(&mut self, surfaces: &Surfaces) {
        let lum = |v: Vec3| (0.2126 * v.x + 0.7152 * v.y + 0.0722 * v.z).max(0.0);
        let raw: Vec<f32> = self
            .lights
            .iter()
            .map(|l| match l {
                Light::Sun { irradiance, .. } => lum(*irradiance),
                Light::Environment { radiance } => 4.0 * PI * lum(*radiance),
                Light::Point { intensity, .. } | Light::Spot { intensity, .. } => lum(*intensity),
                Light::EmissiveSurfaces => surfaces.emitters().total_power() as f32 / (4.0 * PI),
            })
            .collect();
        let n = raw.len().max(1) as f32;
        let mean = raw.iter().sum::<f32>() / n;
        let floored: Vec<f32> = raw
            .iter()
            .map(|&w| if mean > 0.0 { w.max(0.05 * mean) } else { 1.0 })
            .collect();
        let total: f32 = floored.iter().sum();
        self.probabilities = floored.iter().map(|w| w / total).collect();
    }

    /// Probability of selecting light `i`.
    pub fn select_pdf(&self, i: usize) -> f32 {
        if self.probabilities.len() == self.lights.len() {
            self.probabilities[i]
        } else if self.lights.is_empty() {
            0.0
        } else {
            1.0 / self.lights.len() as f32
        }
    }

    /// Picks a light by the selection probabilities: (index, light).
    pub fn pick(&self, rng: &mut Rng) -> Option<(usize, &Light)> {
        if self.lights.is_empty() {
            return None;
        }
        let mut u = rng.uniform();
        for i in 0..self.lights.len() {
            let p = self.select_pdf(i);
            if u < p {
                return Some((i, &self.lights[i]));
            }
            u -= p;
        }
        let last = self.lights.len() - 1;
        Some((last, &self.lights[last]))
    }

    /// Index of the emissive-surfaces light, if any.
    pub fn emissive_surfaces(&self) -> Option<usize> {
        self.lights
            .iter()
            .position(|l| matches!(l, Light::EmissiveSurfaces))
    }
}
