//! A surface record's light samples: one sample for the pixel's direct light, ARIC's
//! per-light stratified samples and their equivalent sources.

use crate::cache::surface::CachedSurfaces;
use crate::cache::surface_record::SurfaceSource;
use crate::sampling::Rng;
use crate::scene::light::EXACT_POINT_LIGHTS;
use crate::scene::{Light, LightSample, Receiver};
use crate::surface::luminance;
use glam::Vec3;

/// A point lit by light samples: x, the offset origin its shadow rays leave from, and its
/// shading and geometric normals.
#[derive(Clone, Copy, Debug)]
pub(super) struct ShadingPoint {
    pub(super) x: Vec3,
    pub(super) origin: Vec3,
    pub(super) ns: Vec3,
    pub(super) ng: Vec3,
}

/// One light sample's irradiance contribution at x.
pub(in crate::cache) struct DirectSample {
    /// `L T cos/(p_sel p)`, the contribution without the surface visibility V.
    pub(in crate::cache) e: Vec3,
    /// V: no surface between x and the sampled point.
    pub(in crate::cache) visible: bool,
    pub(in crate::cache) wi: Vec3,
    pub(in crate::cache) dist: f32,
    pub(in crate::cache) cos: f32,
    pub(in crate::cache) delta: bool,
}

/// An ARIC record's light samples as equivalent sources.
pub(super) struct LightSources {
    /// One source per sample, its contribution weighted (`w_j e_j`), occluded or not.
    pub(super) sources: Vec<SurfaceSource>,
    /// Per sample: V at the record.
    pub(super) visible_at_x: Vec<bool>,
    /// Per sample: the index of its light.
    pub(super) light_of: Vec<usize>,
    /// `Σ luminance(w_j e_j)` over the visible samples.
    pub(super) luminance: f32,
    /// `Σ ω_j luminance(w_j e_j)` over the visible samples.
    pub(super) toward: Vec3,
}

impl<'a> CachedSurfaces<'a> {
    /// One light sample (light chosen by its importance at x, [`crate::scene::Lights`]) of the irradiance at
    /// x; `None` when the sample cannot contribute whatever the occluders (behind the
    /// surface, zero pdf). An occluded sample is returned with `visible = false` and its
    /// unoccluded contribution: ARIC keeps it as an equivalent source with V = 0 at the
    /// record, so that the shortening test sees the light reaching the record's lit
    /// neighbours (a record in a shadow with only its visible samples as sources would
    /// predict the shadow's level across the shadow edge).
    pub(in crate::cache) fn direct_sample(
        &self,
        x: Vec3,
        origin: Vec3,
        ns: Vec3,
        ng: Vec3,
        rng: &mut Rng,
    ) -> Option<DirectSample> {
        let lights = &self.scene.lights;
        let (_, light, sel) = lights.pick(&Receiver::surface(x, ng, ns), rng)?;
        let s = light.sample(x, &self.scene.surfaces, rng)?;
        let p = ShadingPoint { x, origin, ns, ng };
        self.weigh_light_sample(&p, &s, sel, rng)
    }

    /// The direct irradiance at x from one sample of every light that can reach it
    /// (importance > 0), each with its own shadow ray and smoke transmittance:
    /// `E_d = Σ_l V_l L_l T_l cos/p_l`. With up to [`EXACT_POINT_LIGHTS`] lights this
    /// replaces [`direct_sample`](Self::direct_sample)'s one light chosen by importance,
    /// whose choice noise dominated a pixel's direct light in a room of several lamps
    /// (the lamp that matters at a floor pixel is chosen with probability ≈ 1/n only
    /// where the lamps' importances are alike); past it, one light is chosen.
    pub(in crate::cache) fn pixel_direct(
        &self,
        x: Vec3,
        origin: Vec3,
        ns: Vec3,
        ng: Vec3,
        rng: &mut Rng,
    ) -> Vec3 {
        let lights = &self.scene.lights;
        if lights.lights.len() > EXACT_POINT_LIGHTS {
            return match self.direct_sample(x, origin, ns, ng, rng) {
                Some(ds) if ds.visible => ds.e,
                _ => Vec3::ZERO,
            };
        }
        let receiver = Receiver::surface(x, ng, ns);
        let p = ShadingPoint { x, origin, ns, ng };
        let mut e = Vec3::ZERO;
        for (i, light) in lights.lights.iter().enumerate() {
            if lights.importance(i, &receiver) <= 0.0 {
                continue;
            }
            if let Some(s) = light.sample(x, &self.scene.surfaces, rng)
                && let Some(ds) = self.weigh_light_sample(&p, &s, 1.0, rng)
                && ds.visible
            {
                e += ds.e;
            }
        }
        e
    }

    /// The contribution `L T cos/(sel · pdf)` of light sample `s` at `p`, with its
    /// visibility (a shadow ray from `p.origin`) and T the smoke's transmittance.
    fn weigh_light_sample(
        &self,
        p: &ShadingPoint,
        s: &LightSample,
        sel: f32,
        rng: &mut Rng,
    ) -> Option<DirectSample> {
        let c = p.ns.dot(s.wi);
        if c <= 0.0 || p.ng.dot(s.wi) <= 0.0 || s.pdf <= 0.0 || !s.pdf.is_finite() {
            return None;
        }
        let t_max = if s.dist.is_finite() {
            (s.dist - (p.origin - p.x).length()) * (1.0 - 1e-4)
        } else {
            f32::INFINITY
        };
        let visible = !self.scene.surfaces.occluded(p.origin, s.wi, 0.0, t_max);
        let tr = self.path.transmittance(p.origin, s.wi, t_max, rng);
        let e = s.li * tr * (c / (sel * s.pdf));
        (e.is_finite() && e != Vec3::ZERO).then_some(DirectSample {
            e,
            visible,
            wi: s.wi,
            dist: s.dist,
            cos: c,
            delta: s.delta,
        })
    }

    /// An ARIC record's light samples with their weights: every light sampled on its own
    /// (no selection noise: with a sun in the scene, selection by power gave the ceiling
    /// light of the Cornell box 14 % of the samples and the records ±15 % noise). A
    /// deterministic light (delta sun, point or spot of radius 0) takes one sample of
    /// weight 1; the `m` samples are shared among the other lights in proportion to their
    /// importance at x (at least 8 each), `m_l` samples of weight `1/m_l`; the
    /// emissive surfaces' uniforms are stratified (jittered ⌈√m_l⌉² grid on the triangle
    /// coordinates, the emitter choice stratified in 1D and shuffled):
    /// `E_d = Σ_l (1/m_l) Σ_j L cos/pdf`.
    fn record_light_samples(
        &self,
        p: &ShadingPoint,
        m: usize,
        rng: &mut Rng,
    ) -> Vec<(DirectSample, f32, usize)> {
        let mut out = Vec::new();
        if m == 0 {
            return out;
        }
        let (x, surfaces, lights) = (p.x, &self.scene.surfaces, &self.scene.lights);
        let deterministic = |light: &Light| match *light {
            Light::Sun { cos_half, .. } => cos_half >= 1.0,
            Light::Point { radius, .. } | Light::Spot { radius, .. } => radius <= 0.0,
            _ => false,
        };
        let receiver = Receiver::surface(x, p.ng, p.ns);
        let p_rest: f32 = (0..lights.lights.len())
            .filter(|&i| !deterministic(&lights.lights[i]))
            .map(|i| lights.importance(i, &receiver))
            .sum();
        for (index, light) in lights.lights.iter().enumerate() {
            if deterministic(light) {
                if let Some(s) = light.sample(x, surfaces, rng)
                    && let Some(ds) = self.weigh_light_sample(p, &s, 1.0, rng)
                {
                    out.push((ds, 1.0, index));
                }
                continue;
            }
            let share = lights.importance(index, &receiver) / p_rest.max(1e-12);
            let m = ((m as f32 * share).round() as usize).max(8);
            let w = 1.0 / m as f32;
            if matches!(light, Light::EmissiveSurfaces) {
                let side = (m as f32).sqrt().ceil() as usize;
                let mut order: Vec<usize> = (0..m).collect();
                for i in (1..m).rev() {
                    let j = (rng.next_u32() as usize) % (i + 1);
                    order.swap(i, j);
                }
                for (k, &o) in order.iter().enumerate() {
                    let cell = k % (side * side);
                    let u = [
                        (o as f32 + rng.uniform()) / m as f32,
                        ((cell % side) as f32 + rng.uniform()) / side as f32,
                        ((cell / side) as f32 + rng.uniform()) / side as f32,
                    ];
                    if let Some(s) = Light::sample_emitters(x, surfaces, u)
                        && let Some(ds) = self.weigh_light_sample(p, &s, 1.0, rng)
                    {
                        out.push((ds, w, index));
                    }
                }
            } else {
                for _ in 0..m {
                    if let Some(s) = light.sample(x, surfaces, rng)
                        && let Some(ds) = self.weigh_light_sample(p, &s, 1.0, rng)
                    {
                        out.push((ds, w, index));
                    }
                }
            }
        }
        out
    }

    /// ARIC's direct part at `p`: the record's light samples
    /// ([`record_light_samples`](Self::record_light_samples); none with
    /// `surface_pixel_direct`) as equivalent sources of their weighted contributions
    /// `w_j e_j`, each visible one added to `e` in turn.
    pub(super) fn aric_light_sources(
        &self,
        p: &ShadingPoint,
        e: &mut Vec3,
        rng: &mut Rng,
    ) -> LightSources {
        let s = &self.settings;
        let m = if s.surface_pixel_direct {
            0
        } else {
            s.surface_light_samples
        };
        let mut out = LightSources {
            sources: Vec::with_capacity(m),
            visible_at_x: Vec::with_capacity(m),
            light_of: Vec::with_capacity(m),
            luminance: 0.0,
            toward: Vec3::ZERO,
        };
        for (ds, weight, light) in self.record_light_samples(p, m, rng) {
            out.light_of.push(light);
            let ej = ds.e * weight;
            if ds.visible {
                *e += ej;
                out.luminance += luminance(ej);
                out.toward += ds.wi * luminance(ej);
            }
            out.visible_at_x.push(ds.visible);
            out.sources.push(self.light_source(p, &ds, ej));
        }
        out
    }

    /// The equivalent source of light sample `ds` (weighted contribution `ej`) at `p`: an
    /// emitter source at the sampled point `x + ω_i d` with the emitter's normal, or a
    /// distant source for a light at infinity.
    fn light_source(&self, p: &ShadingPoint, ds: &DirectSample, ej: Vec3) -> SurfaceSource {
        if !ds.dist.is_finite() {
            return SurfaceSource::Distant {
                direction: ds.wi,
                irradiance: ej,
                cos_r: ds.cos,
            };
        }
        let q = p.x + ds.wi * ds.dist;
        // The emitter's normal (for its cos α' profile): the hit at the sampled point, by
        // a short ray along ω_i through it. (A ray from the record's offset origin missed
        // it at grazing angles: the origin's ε offset moves the crossing of the emitter's
        // plane by ε/cos α, 7 mm at the Cornell box's wall tops, past the search window;
        // without the normal ρ = 1 and the records saw no rise of the light below the
        // ceiling panel.)
        let normal = if ds.delta {
            None
        } else {
            let delta = 1e-3 * ds.dist + 1e-5;
            (self.scene.surfaces)
                .closest_hit(q - ds.wi * delta, ds.wi, 0.0, 2.0 * delta)
                .map(|h| h.geometric_normal)
        };
        SurfaceSource::emitter(p.x, p.ns, q, normal, ej, self.min_r)
    }
}
