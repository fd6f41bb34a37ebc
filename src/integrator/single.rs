//! A fast single-scattering preview (`method = "single"`): deterministic ray
//! marching, no multiple scattering.
//!
//! Along each camera ray `x(t) = o + t·d` (unit `d`) up to the first surface,
//!
//! `L = ∫ T(t) [σ_s(x) Σ_lights p(θ) L_i(x) T_l(x) + ε(x)] dt + T(t_s) L_surface`
//!
//! with `T(t) = exp(−∫_0^t σ_t)` and `T_l` the transmittance towards the light.
//!
//! - **Where**: only through the media's support: the cells of each medium's
//!   majorant grid with σ̄ > 0, visited with [`Medium::walk_majorants`] (σ̄ = 0
//!   guarantees σ_t = ε = 0 in the cell, so skipping it is exact). Several media are
//!   marched together over the union of their intervals, coefficients summed.
//! - **Step**: `h = step_voxels × (smallest voxel edge of the media)` (scene key
//!   `render.step_voxels`, default 1). The march points are `t_k = t_a + (k + u)h`,
//!   `k = 0, 1, …`, with `t_a` the ray's entry into the support and one uniform
//!   jitter `u` per pixel sample (`sampling::Rng::for_sample`), so point `k` is
//!   uniform in its stratum `[t_a + kh, t_a + (k+1)h)`: averaging samples removes
//!   the banding of a fixed grid, and the Riemann sums are unbiased estimates of the
//!   integrals they replace.
//! - **Camera transmittance**: the exact exponential of the marched optical depth,
//!   `T_k = exp(−h Σ_{j<k} σ_t(t_j))` at the start of stratum `k`; inside the stratum
//!   σ_t and the source `S` are held at their values at `t_k` and the stratum is
//!   integrated in closed form: `L += T_k S_k (1 − e^{−σ_t h})/σ_t`, then
//!   `T_{k+1} = T_k e^{−σ_t h}`. This is exact for a homogeneous medium at any step;
//!   for the slab lit at angle θ its relative bias is `σ_t² h² / (12 cos θ)` (the
//!   correlation of the source's and the transmittance's decay within a stratum).
//!   The march stops once every channel's `T < 1e-7` (optical depth > 16).
//! - **Light transmittance** `T_l`: a deterministic jittered march along the shadow
//!   ray through the same majorant structure (σ̄ = 0 cells skipped), step
//!   `shadow_step_voxels` voxels of that medium (scene key `render.shadow_step_voxels`,
//!   default: the camera step), `T_l = exp(−h Σ σ_t)`, stopping at optical depth 16.
//!   Chosen over ratio tracking because (1) it is noise-free, which is what a preview
//!   needs: one sample per pixel already gives a smooth image, whereas ratio tracking
//!   adds an independent 0..1 random factor per march point; (2) its cost is bounded by
//!   the number of voxels crossed (`length / h` lookups), whereas ratio tracking costs
//!   one lookup per tentative collision, `σ̄ × length`, which grows without bound with
//!   `density_scale` (dense fire smoke: hundreds per shadow ray); (3) its bias is
//!   small and controlled: with the jittered start the optical depth is unbiased,
//!   `E[τ̂] = τ`, so the only bias is Jensen's, `E[e^{−τ̂}] − e^{−τ} ≈ e^{−τ} Var(τ̂)/2`,
//!   which vanishes as O(h²) as the step shrinks.
//! - **Lights**: every light is sampled once per march point (sum over lights, not
//!   a random pick): delta lights exactly, area lights, sun discs and the
//!   environment with one light sample; surfaces occlude shadow rays as in the path
//!   tracer. Phase: Henyey–Greenstein of each medium, `p(d·ω_i, g)` as in
//!   [`super::path`].
//! - **Surface behind**: its emission (front side or double-sided) and direct light
//!   on its Lambert BSDF (next-event estimation of every light, shadow rays as
//!   above), both attenuated by the camera `T`; a ray that escapes sees the
//!   environment and sun discs times `T`. No further bounce: this is the path
//!   tracer's expectation with `max_bounces = 0` (Cycles: single scattering with
//!   next-event estimation), up to the marching bias above.
//! - The transmittance AOV is the channel mean of the camera `T` at the surface (or
//!   the end of the media).

use crate::medium::march::{grid_points, support_intervals};
use crate::medium::{Medium, phase};
use crate::sampling::Rng;
use crate::scene::Scene;
use crate::transport::FirstHit;
use glam::Vec3;
use std::f32::consts::PI;

/// Optical depth at which marching stops (`e^{−16} ≈ 1.1e-7`).
const TAU_CUTOFF: f32 = 16.0;

/// Relative offset for rays leaving a surface (as the path tracer).
fn surface_epsilon(p: Vec3) -> f32 {
    1e-4 * p.abs().max_element().max(1.0)
}

/// `(1 − e^{−σh})/σ` per channel, `h` when σ → 0.
#[inline]
fn stratum_weight(sigma_t: Vec3, h: f32) -> Vec3 {
    let f = |s: f32| {
        let x = s * h;
        if x < 1e-3 {
            h * (1.0 - 0.5 * x)
        } else {
            -(-x).exp_m1() / s
        }
    };
    Vec3::new(f(sigma_t.x), f(sigma_t.y), f(sigma_t.z))
}

/// The single-scattering preview over one scene.
pub struct SingleTracer<'a> {
    pub scene: &'a Scene,
    /// Camera-ray step, metres.
    step: f32,
    /// Shadow-ray step of each medium, metres.
    shadow_steps: Vec<f32>,
}

impl<'a> SingleTracer<'a> {
    pub fn new(scene: &'a Scene) -> Self {
        let s = &scene.settings;
        let voxel = |m: &Medium| m.density.transform().voxel_size().min_element() as f32;
        let min_voxel = scene.media.iter().map(voxel).fold(f32::INFINITY, f32::min);
        let step = if min_voxel.is_finite() {
            min_voxel * s.step_voxels
        } else {
            1.0
        };
        let shadow_steps = scene
            .media
            .iter()
            .map(|m| voxel(m) * s.shadow_step_voxels)
            .collect();
        Self {
            scene,
            step,
            shadow_steps,
        }
    }

    /// Transmittance of every medium along `o + t d`, `t ∈ (0, t_max)`, by the
    /// deterministic jittered march described in the module documentation.
    pub fn shadow_transmittance(&self, o: Vec3, d: Vec3, t_max: f32, rng: &mut Rng) -> Vec3 {
        let mut tau = Vec3::ZERO;
        let mut iv = Vec::new();
        for (m, &h) in self.scene.media.iter().zip(&self.shadow_steps) {
            iv.clear();
            support_intervals(m, o, d, 0.0, t_max, &mut iv);
            if iv.is_empty() {
                continue;
            }
            let u = rng.uniform();
            // σ_t only, in index space (the map is affine: one transform per ray).
            let grid = &m.density;
            let (io, id) = (
                grid.index_of_world(o),
                grid.transform().world_to_index_vector(d),
            );
            let k = m.sigma_t_scale * h;
            grid_points(&iv, h, u, |t| {
                tau += k * grid.trilinear_index(io + id * t).max(0.0);
                tau.min_element() < TAU_CUTOFF
            });
            if tau.min_element() >= TAU_CUTOFF {
                return Vec3::ZERO;
            }
        }
        (-tau).exp()
    }

    /// Direct light at `x` (shadow rays from `origin`), summed over every light:
    /// `Σ f(ω_i) L_i T_l / pdf` with `eval(ω_i) = f` (phase value or BSDF × cos).
    fn direct(&self, x: Vec3, origin: Vec3, rng: &mut Rng, eval: impl Fn(Vec3) -> Vec3) -> Vec3 {
        let scene = self.scene;
        let mut sum = Vec3::ZERO;
        for light in &scene.lights.lights {
            let Some(s) = light.sample(x, &scene.surfaces, rng) else {
                continue;
            };
            if s.pdf <= 0.0 || !s.pdf.is_finite() {
                continue;
            }
            let f = eval(s.wi);
            if f == Vec3::ZERO {
                continue;
            }
            let t_max = if s.dist.is_finite() {
                (s.dist - (origin - x).length()) * (1.0 - 1e-4)
            } else {
                f32::INFINITY
            };
            if scene.surfaces.occluded(origin, s.wi, 0.0, t_max) {
                continue;
            }
            let tr = self.shadow_transmittance(origin, s.wi, t_max, rng);
            if tr == Vec3::ZERO {
                continue;
            }
            sum += f * s.li * tr / s.pdf;
        }
        sum
    }
}

impl super::Integrator for SingleTracer<'_> {
    /// Radiance along the camera ray `o + t d` (unit `d`), what it saw first, and
    /// the camera transmittance (channel mean) up to the first surface.
    fn radiance(
        &self,
        o: Vec3,
        d: Vec3,
        rng: &mut Rng,
        _want_transmittance: bool,
    ) -> (Vec3, FirstHit, f32) {
        let scene = self.scene;
        let hit = scene.surfaces.closest_hit(o, d, 0.0, f32::INFINITY);
        let t_max = hit.map_or(f32::INFINITY, |h| h.t);
        let mut first = FirstHit {
            depth: f32::INFINITY,
            ..Default::default()
        };
        if let Some(h) = &hit {
            first.depth = h.t;
            first.albedo = scene.surfaces.albedo_at(h);
            first.normal = h.shading_normal;
        }

        // Support intervals of all media, sorted and merged.
        let mut iv = Vec::new();
        for m in &scene.media {
            support_intervals(m, o, d, 0.0, t_max, &mut iv);
        }
        if scene.media.len() > 1 {
            iv.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut merged: Vec<(f32, f32)> = Vec::with_capacity(iv.len());
            for (a, b) in iv.drain(..) {
                match merged.last_mut() {
                    Some(last) if a <= last.1 => last.1 = last.1.max(b),
                    _ => merged.push((a, b)),
                }
            }
            iv = merged;
        }

        let mut l = Vec3::ZERO;
        let mut tr = Vec3::ONE;
        let h = self.step;
        let u = rng.uniform();
        // (σ_s, g) of each medium at the current point.
        let mut scatterers: Vec<(Vec3, f32)> = Vec::with_capacity(scene.media.len());
        grid_points(&iv, h, u, |t| {
            let x = o + d * t;
            let mut sigma_t = Vec3::ZERO;
            let mut source = Vec3::ZERO;
            scatterers.clear();
            for m in &scene.media {
                let c = m.coefficients(x);
                sigma_t += c.sigma_a + c.sigma_s;
                source += c.emission;
                if c.sigma_s != Vec3::ZERO {
                    scatterers.push((c.sigma_s, m.g));
                }
            }
            if !scatterers.is_empty() {
                source += self.direct(x, x, rng, |wi| {
                    let c = d.dot(wi);
                    scatterers
                        .iter()
                        .fold(Vec3::ZERO, |acc, &(s, g)| acc + s * phase::hg(c, g))
                });
            }
            if source != Vec3::ZERO {
                l += tr * source * stratum_weight(sigma_t, h);
            }
            tr *= (-sigma_t * h).exp();
            tr.max_element() >= (-TAU_CUTOFF).exp()
        });
        let camera_tr = tr.element_sum() / 3.0;
        if tr.max_element() < (-TAU_CUTOFF).exp() {
            return (l, first, camera_tr);
        }

        let Some(hit) = hit else {
            for light in &scene.lights.lights {
                l += tr * light.escaped_radiance(d);
            }
            return (l, first, camera_tr);
        };
        let mat = &scene.surfaces.materials()[hit.material as usize];
        if (mat.double_sided || hit.front_face) && mat.is_emissive() {
            l += tr * scene.surfaces.emission_at(&hit);
        }
        let albedo = scene.surfaces.albedo_at(&hit);
        if albedo != Vec3::ZERO {
            let (ng, ns) = hit.facing_normals(d);
            let x = hit.position;
            let origin = x + ng * surface_epsilon(x);
            let f = albedo / PI;
            l += tr
                * self.direct(x, origin, rng, |wi| {
                    let c = ns.dot(wi);
                    if c <= 0.0 || ng.dot(wi) <= 0.0 {
                        Vec3::ZERO
                    } else {
                        f * c
                    }
                });
        }
        (l, first, camera_tr)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stratum_weight_is_the_exact_integral() {
        let w = stratum_weight(Vec3::new(0.0, 1e-6, 2.0), 0.5);
        assert!((w.x - 0.5).abs() < 1e-7);
        assert!((w.y - 0.5).abs() < 1e-6);
        assert!((w.z - (1.0 - (-1.0f32).exp()) / 2.0).abs() < 1e-6);
    }
}
