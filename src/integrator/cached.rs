//! `method = "cached"`: the thesis' volume irradiance cache ([`crate::cache`]) as a
//! rendering method. Its preprocess step is the cache's fill pass
//! ([`CachedVolume::fill_from`], seeded with the previous frame's records in a
//! sequence); each camera sample integrates the smoke from the records
//! ([`CachedVolume::camera_segment`]) and shades the surface behind from the surface
//! cache or the path tracer ([`CachedVolume::shade_surface`]).

use super::{Integrator, MethodReport};
use crate::cache::CachedVolume;
use crate::sampling::Rng;
use crate::transport::FirstHit;
use glam::Vec3;

impl Integrator for CachedVolume<'_> {
    /// `L = ∫ T (σ_s E/4π + ε) dx + T(x_e, x_s) L_behind` along the camera ray.
    fn radiance(&self, o: Vec3, d: Vec3, rng: &mut Rng, _want_tr: bool) -> (Vec3, FirstHit, f32) {
        let scene = self.scene();
        let hit = scene.surfaces.closest_hit(o, d, 0.0, f32::INFINITY);
        let t_max = hit.map_or(f32::INFINITY, |h| h.t);
        let mut first = FirstHit {
            depth: t_max,
            ..Default::default()
        };
        if let Some(h) = &hit {
            first.albedo = scene.surfaces.albedo_at(h);
            first.normal = h.shading_normal;
        }
        let (mut l, tr) = match self.medium_span(o, d, t_max) {
            Some(span) => self.camera_segment(o, d, span, rng),
            None => (Vec3::ZERO, Vec3::ONE),
        };
        match hit {
            Some(h) => l += tr * self.shade_surface(&h, d, rng),
            None => {
                for light in &scene.lights.lights {
                    l += tr * light.escaped_radiance(d);
                }
            }
        }
        (l, first, tr.element_sum() / 3.0)
    }

    /// The cache's figures, the record positions and the records for the next frame.
    fn finish(self: Box<Self>) -> MethodReport {
        MethodReport {
            cache: Some(self.finish_stats()),
            record_positions: self.cache.records.iter().map(|r| r.position).collect(),
            surface_record_positions: (self.surface.as_ref())
                .map(|s| s.cache.records.iter().map(|r| r.position).collect())
                .unwrap_or_default(),
            next_frame: Some(self.into_frame_cache()),
        }
    }
}
