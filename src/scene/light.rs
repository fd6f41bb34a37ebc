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
//! - Point and spot lights with an IES profile ([`OrientedProfile`]): the intensity
//!   above (the peak, W/sr) times `I(ω)/I_peak` of the profile toward the shaded point
//!   (and, for a spot, its cone factor).
//! - Environment: constant radiance `L` from every direction.
//! - Emissive surfaces (glTF emissive materials, `[[quad]]` emission): radiance `L_e`
//!   W/(m²·sr), sampled by area ∝ area × luminance.

use super::ies::OrientedProfile;
use super::light_tree::{Cone, LightTree, NodeBounds};
pub use super::receiver::{Receiver, defensive_pdf};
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
        /// Intensity W/sr (the peak of the profile when there is one).
        intensity: Vec3,
        radius: f32,
        /// An IES profile: the intensity toward ω is `intensity · I(ω)/I_peak`.
        profile: Option<OrientedProfile>,
    },
    Spot {
        position: Vec3,
        axis: Vec3,
        intensity: Vec3,
        radius: f32,
        cos_outer: f32,
        smooth: f32,
        profile: Option<OrientedProfile>,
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

    /// The spot's cone factor toward the unit direction `dir` from the light (1 for a
    /// point light, 0 for the other lights).
    pub fn cone_factor(&self, dir: Vec3) -> f32 {
        match *self {
            Light::Point { .. } => 1.0,
            Light::Spot {
                axis,
                cos_outer,
                smooth,
                ..
            } => Self::spot_factor(axis, cos_outer, smooth, dir),
            _ => 0.0,
        }
    }

    /// The fraction `spot(ω) · I_profile(ω)/I_peak` of a point or spot light's intensity
    /// emitted toward the unit direction `dir` from the light (1 for a plain point light,
    /// 0 for the other lights).
    pub fn emission_factor(&self, dir: Vec3) -> f32 {
        let f = self.cone_factor(dir);
        if f <= 0.0 {
            return 0.0;
        }
        match self {
            Light::Point { profile, .. } | Light::Spot { profile, .. } => {
                f * profile.as_ref().map_or(1.0, |p| p.factor(dir))
            }
            _ => 0.0,
        }
    }

    /// Intensity W/sr of a point or spot light toward the point `x`:
    /// `I · spot(ω) · I_profile(ω)/I_peak`, ω the direction from the light to `x`
    /// ([`Light::emission_factor`]); 0 for the other lights.
    pub fn intensity_toward(&self, x: Vec3) -> Vec3 {
        match self {
            Light::Point {
                position,
                intensity,
                ..
            }
            | Light::Spot {
                position,
                intensity,
                ..
            } => *intensity * self.emission_factor((x - *position).normalize_or_zero()),
            _ => Vec3::ZERO,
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
                position, radius, ..
            }
            | Light::Spot {
                position, radius, ..
            } => {
                let i = self.intensity_toward(x);
                if i.max_element() <= 0.0 {
                    return None;
                }
                Self::sample_point(x, position, i, radius, rng)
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

/// Above this many point and spot lights, they are chosen through a [`LightTree`].
pub const EXACT_POINT_LIGHTS: usize = 16;

/// Up to this many lights, [`Lights::pick`] keeps their importances instead of
/// computing them twice (once for the total, once for the choice).
const KEPT_WEIGHTS: usize = 32;

/// The scene's lights, and how next-event estimation picks one of them at a vertex.
///
/// Each light has an **importance** at the receiver `x`, an estimate of the irradiance
/// (at a surface) or fluence (in a medium) it brings there, without occlusion:
/// - sun: `E · c`; environment: `π L` at a surface, `4π L` in a medium;
/// - point and spot: `I · f(x) · c / (d² + r²)`, `d` the distance, `r` the radius, `f`
///   the spot and profile factor toward `x` ([`Light::emission_factor`]);
/// - emissive surfaces: `(Φ/4π) / (d_box² + A/4π)`, `Φ` their power, `A` their area,
///   `d_box` the distance to their box (at the box, the exitance Φ/A);
///
/// with `c` the cosine bound of [`Receiver::cos_bound`] over the light's cone of
/// directions (1 in a medium). The light is picked with [`defensive_pdf`] of these
/// importances (luminances of the RGB values): exact per-vertex importance, so a vertex
/// near one lamp of many takes its light mostly from that lamp, and a light that cannot
/// reach the vertex (outside a spot's cone, below the surface) is never picked. The cost
/// is linear in the number of lights at every vertex; past [`EXACT_POINT_LIGHTS`] point
/// and spot lights, those are chosen through a [`LightTree`] instead (one entry of the
/// choice above, of the root's importance, then down the tree), in logarithmic time.
#[derive(Clone, Debug, Default)]
pub struct Lights {
    pub lights: Vec<Light>,
    /// The tree over the point and spot lights, when there are many.
    tree: Option<LightTree>,
    /// Luminance of each light's strength (`E`, `L`, `I`, `Φ/4π`; for a profile, its mean
    /// intensity `I_peak · ∫ I dω / (4π I_peak)`), same order as `lights`;
    /// filled by [`Lights::finalize`].
    strength: Vec<f32>,
    /// The emissive surfaces' box and total area.
    emitter_box: Option<(Vec3, Vec3)>,
    emitter_area: f32,
}

impl Lights {
    /// Computes the lights' strengths; call after the last light is added.
    pub fn finalize(&mut self, surfaces: &Surfaces) {
        let lum = |v: Vec3| crate::photometry::luminance(v).max(0.0);
        self.strength = self
            .lights
            .iter()
            .map(|l| match l {
                Light::Sun { irradiance, .. } => lum(*irradiance),
                Light::Environment { radiance } => lum(*radiance),
                Light::Point {
                    intensity, profile, ..
                }
                | Light::Spot {
                    intensity, profile, ..
                } => lum(*intensity) * profile.as_ref().map_or(1.0, |p| p.mean_factor),
                Light::EmissiveSurfaces => surfaces.emitters().total_power() as f32 / (4.0 * PI),
            })
            .collect();
        self.emitter_box = surfaces.emitters().bounds();
        self.emitter_area = surfaces.emitters().total_area();
        let points: Vec<(usize, NodeBounds)> = (self.lights.iter().enumerate())
            .filter_map(|(i, l)| {
                let (position, radius, cone) = match *l {
                    Light::Point {
                        position, radius, ..
                    } => (position, radius, Cone::SPHERE),
                    Light::Spot {
                        position,
                        radius,
                        axis,
                        cos_outer,
                        ..
                    } => (
                        position,
                        radius,
                        Cone {
                            axis,
                            cos_half: cos_outer,
                        },
                    ),
                    _ => return None,
                };
                Some((
                    i,
                    NodeBounds {
                        lo: position - Vec3::splat(radius),
                        hi: position + Vec3::splat(radius),
                        strength: self.strength[i],
                        cone,
                    },
                ))
            })
            .collect();
        self.tree = if points.len() > EXACT_POINT_LIGHTS {
            LightTree::build(&points, self.lights.len())
        } else {
            None
        };
    }

    /// Whether light `i` is chosen through the tree.
    fn in_tree(&self, i: usize) -> bool {
        self.tree.is_some() && self.lights[i].position().is_some()
    }

    /// Importance at `r` of a node of the tree: the sum of its lights' when they are
    /// given (few), else its bounds'.
    fn tree_weight(&self, r: &Receiver, b: &NodeBounds, lights: Option<&[usize]>) -> f32 {
        match lights {
            Some(ls) => ls.iter().map(|&i| self.importance(i, r)).sum(),
            None => b.importance(r),
        }
    }

    /// Importance of the tree's entry in the choice at `r` (that of its root).
    fn tree_importance(&self, r: &Receiver) -> f32 {
        match &self.tree {
            Some(t) if !r.skip_points => t.root().importance(r),
            _ => 0.0,
        }
    }

    /// Luminance of light `i`'s strength (`E`, `L`, `I` or `Φ/4π`).
    pub fn strength(&self, i: usize) -> f32 {
        self.strength.get(i).copied().unwrap_or(1.0)
    }

    /// Importance of light `i` at the receiver `r` (see [`Lights`]).
    pub fn importance(&self, i: usize, r: &Receiver) -> f32 {
        let s = self.strength(i);
        if s.is_nan() || s <= 0.0 {
            return 0.0;
        }
        match self.lights[i] {
            Light::Sun {
                to_sun, cos_half, ..
            } => {
                let sin_half = (1.0 - cos_half * cos_half).max(0.0).sqrt();
                s * r.cos_bound(to_sun, sin_half, cos_half)
            }
            Light::Environment { .. } => {
                if r.normals.is_some() {
                    PI * s
                } else {
                    4.0 * PI * s
                }
            }
            Light::Point {
                position,
                radius,
                intensity,
                ..
            }
            | Light::Spot {
                position,
                radius,
                intensity,
                ..
            } => {
                if r.skip_points {
                    return 0.0;
                }
                let l = &self.lights[i];
                let f = l.emission_factor((r.x - position).normalize_or_zero());
                let peak = crate::photometry::luminance(intensity).max(0.0);
                Self::point_importance(peak, position, radius, f, r)
            }
            Light::EmissiveSurfaces => {
                let Some((lo, hi)) = self.emitter_box else {
                    return 0.0;
                };
                let d2 = (r.x.clamp(lo, hi) - r.x).length_squared();
                s / (d2 + self.emitter_area / (4.0 * PI)).max(1e-12)
            }
        }
    }

    /// `I · f · c / (d² + r²)` of a point or spot light at `position` seen from `r`.
    fn point_importance(s: f32, position: Vec3, radius: f32, f: f32, r: &Receiver) -> f32 {
        let v = position - r.x;
        let d2 = v.length_squared();
        if d2.is_nan() || d2 <= 0.0 || f <= 0.0 {
            return 0.0;
        }
        let d = d2.sqrt();
        let sin_a = (radius / d).min(1.0);
        let cos_a = (1.0 - sin_a * sin_a).sqrt();
        s * f * r.cos_bound(v / d, sin_a, cos_a) / (d2 + radius * radius)
    }

    /// Σ of the importances of the choice's entries at `r` (the lights outside the tree,
    /// and the tree) and the number of entries with nonzero importance.
    fn importance_total(&self, r: &Receiver) -> (f32, u32) {
        let tree = self.tree_importance(r);
        (0..self.lights.len())
            .filter(|&i| !self.in_tree(i))
            .map(|i| self.importance(i, r))
            .chain(std::iter::once(tree))
            .fold(
                (0.0, 0),
                |(t, n), w| if w > 0.0 { (t + w, n + 1) } else { (t, n) },
            )
    }

    /// Probability that [`Lights::pick`] chooses light `i` at `r`.
    pub fn select_pdf(&self, i: usize, r: &Receiver) -> f32 {
        let (total, positive) = self.importance_total(r);
        match &self.tree {
            Some(t) if self.in_tree(i) => {
                defensive_pdf(self.tree_importance(r), total, positive)
                    * t.pdf(i, |b, leaf| self.tree_weight(r, b, leaf))
            }
            _ => defensive_pdf(self.importance(i, r), total, positive),
        }
    }

    /// Picks a light for next-event estimation at `r`: (index, light, its probability);
    /// `None` when no light can reach `r`.
    pub fn pick(&self, r: &Receiver, rng: &mut Rng) -> Option<(usize, &Light, f32)> {
        // The importances, computed once when the lights are few enough to keep them.
        let mut kept = [0.0f32; KEPT_WEIGHTS];
        let keep = self.lights.len() <= KEPT_WEIGHTS;
        let (total, positive) = if keep {
            let tree = self.tree_importance(r);
            let mut acc = (0.0f32, 0u32);
            for i in (0..self.lights.len()).filter(|&i| !self.in_tree(i)) {
                kept[i] = self.importance(i, r);
                if kept[i] > 0.0 {
                    acc = (acc.0 + kept[i], acc.1 + 1);
                }
            }
            if tree > 0.0 {
                acc = (acc.0 + tree, acc.1 + 1);
            }
            acc
        } else {
            self.importance_total(r)
        };
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        let mut u = rng.uniform();
        let mut last = None;
        for i in (0..self.lights.len()).filter(|&i| !self.in_tree(i)) {
            let w = if keep { kept[i] } else { self.importance(i, r) };
            let p = defensive_pdf(w, total, positive);
            if p <= 0.0 {
                continue;
            }
            if u < p {
                return Some((i, &self.lights[i], p));
            }
            u -= p;
            last = Some((i, p));
        }
        if let Some(tree) = &self.tree {
            let p = defensive_pdf(self.tree_importance(r), total, positive);
            if p > 0.0 {
                let (i, p_tree) = tree.pick(rng, |b, leaf| self.tree_weight(r, b, leaf))?;
                return Some((i, &self.lights[i], p * p_tree));
            }
        }
        // Rounding left u past the last interval: the last light of nonzero probability.
        last.map(|(i, p)| (i, &self.lights[i], p))
    }

    /// Whether the scene has point or spot lights of nonzero strength.
    pub fn has_points(&self) -> bool {
        (0..self.lights.len())
            .any(|i| self.lights[i].position().is_some() && self.strength(i) > 0.0)
    }

    /// Chooses a point or spot light for equiangular sampling along the segment
    /// `o + t d`, `t ∈ [a, b]`: (index, probability), by intensity × `∫_a^b dt/r²` =
    /// `I (θ_b − θ_a)/h` ([`NodeBounds::segment_importance`] for the tree's inner nodes),
    /// mixed as [`defensive_pdf`] says. `None` when every weight underflowed.
    pub fn pick_for_segment(
        &self,
        o: Vec3,
        d: Vec3,
        span: (f32, f32),
        rng: &mut Rng,
    ) -> Option<(usize, f32)> {
        let exact = |i: usize| match self.lights[i].position() {
            Some(c) if self.strength(i) > 0.0 => {
                let b = NodeBounds {
                    lo: c,
                    hi: c,
                    strength: self.strength(i),
                    cone: Cone::SPHERE,
                };
                b.segment_importance(o, d, span)
            }
            _ => 0.0,
        };
        if let Some(tree) = &self.tree {
            return tree.pick(rng, |b, lights| match lights {
                Some(ls) => ls.iter().map(|&i| exact(i)).sum(),
                None => b.segment_importance(o, d, span),
            });
        }
        let (total, positive) =
            (0..self.lights.len())
                .map(exact)
                .fold((0.0f32, 0u32), |(t, n), w| {
                    if w > 0.0 { (t + w, n + 1) } else { (t, n) }
                });
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        let mut u = rng.uniform();
        let mut pick = None;
        for i in 0..self.lights.len() {
            let p = defensive_pdf(exact(i), total, positive);
            if p <= 0.0 {
                continue;
            }
            pick = Some((i, p));
            if u < p {
                break;
            }
            u -= p;
        }
        pick
    }

    /// Index of the emissive-surfaces light, if any.
    pub fn emissive_surfaces(&self) -> Option<usize> {
        self.lights
            .iter()
            .position(|l| matches!(l, Light::EmissiveSurfaces))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lights() -> Lights {
        let mut l = Lights {
            lights: vec![
                Light::Point {
                    position: Vec3::new(0.0, 0.0, 1.0),
                    intensity: Vec3::splat(10.0),
                    radius: 0.0,
                    profile: None,
                },
                Light::Point {
                    position: Vec3::new(5.0, 0.0, 1.0),
                    intensity: Vec3::splat(10.0),
                    radius: 0.5,
                    profile: None,
                },
                // Below the plane z = 0 and tiny: cannot light its upper side.
                Light::Point {
                    position: Vec3::new(0.0, 0.0, -1.0),
                    intensity: Vec3::splat(100.0),
                    radius: 0.1,
                    profile: None,
                },
                // Points away from the origin: its cone does not contain it.
                Light::Spot {
                    position: Vec3::new(0.0, 0.0, 2.0),
                    axis: Vec3::X,
                    intensity: Vec3::splat(50.0),
                    radius: 0.0,
                    cos_outer: 0.9,
                    smooth: 0.0,
                    profile: None,
                },
                Light::Sun {
                    to_sun: Vec3::new(0.0, 0.6, 0.8),
                    irradiance: Vec3::ONE,
                    cos_half: 1.0,
                },
            ],
            ..Default::default()
        };
        l.finalize(&Surfaces::empty());
        l
    }

    /// The choice is a distribution (Σ p = 1), zero exactly for the lights that cannot
    /// reach the receiver, and `pick` draws each light with its `select_pdf`.
    #[test]
    fn selection_sums_to_one_skips_unreachable_lights_and_picks_by_its_pdf() {
        let l = lights();
        let r = Receiver::surface(Vec3::ZERO, Vec3::Z, Vec3::Z);
        let p: Vec<f32> = (0..5).map(|i| l.select_pdf(i, &r)).collect();
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-5, "{p:?}");
        assert_eq!(p[2], 0.0, "a light below the surface");
        assert_eq!(p[3], 0.0, "a spot pointing away");
        // The near lamp (d = 1) has 90× the far one's importance (d² + r² = 26.25, cos bound
        // ≈ 0.29); the defensive share keeps the far one at ≥ δ/3.
        assert!(p[0] > 10.0 * p[1], "{p:?}");
        let mut rng = Rng::new(7);
        let n = 200_000;
        let mut counts = [0u32; 5];
        for _ in 0..n {
            let (i, _, pi) = l.pick(&r, &mut rng).unwrap();
            assert_eq!(pi, p[i]);
            counts[i] += 1;
        }
        for i in 0..5 {
            let f = counts[i] as f32 / n as f32;
            // Binomial SE ≤ √(0.25/n) = 0.0011: 5 SE.
            assert!((f - p[i]).abs() < 0.0056, "light {i}: {f} vs {}", p[i]);
        }
        // In a medium every light reaches, the spot aside; with skip_points only the sun.
        let m = Receiver::medium(Vec3::ZERO, false);
        assert!(l.select_pdf(2, &m) > 0.0);
        assert_eq!(l.select_pdf(3, &m), 0.0);
        let m = Receiver::medium(Vec3::ZERO, true);
        assert_eq!(l.select_pdf(4, &m), 1.0);
    }
}

#[cfg(test)]
mod tree_tests {
    use super::*;

    /// 40 point and spot lights on a grid above and below the plane z = 0 (past
    /// [`EXACT_POINT_LIGHTS`], so chosen through the tree), plus a sun.
    fn many() -> Lights {
        let mut lights = Vec::new();
        for k in 0..40 {
            let position = Vec3::new(
                (k % 8) as f32 - 3.5,
                (k / 8) as f32 - 2.0,
                if k % 5 == 0 {
                    -0.5
                } else {
                    1.0 + 0.1 * k as f32
                },
            );
            let intensity = Vec3::splat(1.0 + (k % 7) as f32);
            lights.push(if k % 3 == 0 {
                Light::Spot {
                    position,
                    axis: if k % 2 == 0 { -Vec3::Z } else { Vec3::X },
                    intensity,
                    radius: 0.0,
                    cos_outer: 0.8,
                    smooth: 0.1,
                    profile: None,
                }
            } else {
                Light::Point {
                    position,
                    intensity,
                    radius: 0.05,
                    profile: None,
                }
            });
        }
        lights.push(Light::Sun {
            to_sun: Vec3::new(0.0, 0.6, 0.8),
            irradiance: Vec3::ONE,
            cos_half: 1.0,
        });
        let mut l = Lights {
            lights,
            ..Default::default()
        };
        l.finalize(&Surfaces::empty());
        assert!(l.tree.is_some());
        l
    }

    /// Through the tree the choice is still a distribution over every light (Σ p = 1 at
    /// surface and medium receivers), `pick` reports the probability `select_pdf` gives
    /// and draws lights with it, and a light that cannot reach the receiver is never
    /// chosen (those below the plane, spots whose cone misses the receiver).
    #[test]
    fn tree_choice_is_a_distribution_that_pick_follows_and_skips_unreachable_lights() {
        let l = many();
        let receivers = [
            Receiver::surface(Vec3::new(0.3, -0.2, 0.0), Vec3::Z, Vec3::Z),
            Receiver::surface(
                Vec3::new(2.0, 1.0, 0.0),
                Vec3::Z,
                Vec3::new(0.3, 0.0, 1.0).normalize(),
            ),
            Receiver::medium(Vec3::new(-1.0, 0.5, 0.7), false),
        ];
        let n_lights = l.lights.len();
        for r in &receivers {
            let p: Vec<f32> = (0..n_lights).map(|i| l.select_pdf(i, r)).collect();
            // No walk dead-ends here (nodes of ≤ 4 lights weigh exactly), so Σ p = 1.
            assert!(
                (p.iter().sum::<f32>() - 1.0).abs() < 1e-4,
                "Σp = {}",
                p.iter().sum::<f32>()
            );
            for (i, &pi) in p.iter().enumerate() {
                if l.importance(i, r) == 0.0 {
                    assert_eq!(pi, 0.0, "light {i} cannot reach {r:?}");
                }
            }
            let mut rng = Rng::new(11);
            let n = 100_000;
            let mut counts = vec![0u32; n_lights];
            for _ in 0..n {
                let (i, _, pi) = l.pick(r, &mut rng).unwrap();
                assert!(
                    (pi - p[i]).abs() <= 1e-5 * p[i].max(1e-3),
                    "light {i}: {pi} vs {}",
                    p[i]
                );
                assert!(
                    l.importance(i, r) > 0.0,
                    "picked light {i} that cannot reach"
                );
                counts[i] += 1;
            }
            for i in 0..n_lights {
                let f = counts[i] as f32 / n as f32;
                let se = (p[i] * (1.0 - p[i]) / n as f32).sqrt();
                assert!(
                    (f - p[i]).abs() < 5.0 * se + 1e-4,
                    "light {i}: {f} vs {}",
                    p[i]
                );
            }
        }
        // Along a segment: every probability the walk reports is the product of its
        // branch choices, and the frequencies follow them.
        let (o, d) = (Vec3::new(-5.0, 0.0, 0.5), Vec3::X);
        let mut rng = Rng::new(5);
        let mut seen = vec![(0u32, 0.0f32); n_lights];
        let n = 100_000;
        for _ in 0..n {
            let (i, p) = l.pick_for_segment(o, d, (0.0, 10.0), &mut rng).unwrap();
            seen[i].0 += 1;
            seen[i].1 = p;
        }
        let total: f32 = seen.iter().filter(|s| s.0 > 0).map(|s| s.1).sum();
        assert!(
            total <= 1.0 + 1e-4 && total > 0.98,
            "Σ p of the chosen lights = {total}"
        );
        for (i, &(c, p)) in seen.iter().enumerate().filter(|s| s.1.0 > 0) {
            let f = c as f32 / n as f32;
            let se = (p * (1.0 - p) / n as f32).sqrt();
            assert!((f - p).abs() < 5.0 * se + 1e-4, "light {i}: {f} vs {p}");
        }
    }
}
