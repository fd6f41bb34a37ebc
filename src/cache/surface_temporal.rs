//! Temporal reuse of the surface records in a sequence.
//!
//! **Temporal reuse** (`fumee sequence` with `[cache] temporal`, through the volume
//! cache's `FrameCache`): when the geometry, lights and settings are unchanged, a frame's
//! fill starts from the previous frame's records whose light through the smoke has not
//! changed: 17 probe rays (the centres of 16 cosine-weighted strata and the mean
//! direction of the lights, to the first surface), each weighted by the share of the
//! record's irradiance that came through it, `Σ_j s_j |τ'_j − τ_j| ≤ temporal_tolerance`;
//! new records take random streams numbered after all earlier frames'
//! ([`CachedSurfaces::reuse`]).
//! Not implemented: Křivánek's adaptive caching for HMDIC,
//! glossy materials (the renderer has Lambert surfaces only), visibility retests of the
//! path (indirect) sources in the equivalent-source model (light sources are retested).

use super::surface::{CachedSurfaces, SurfaceFrame};
use super::surface_record::{SMOKE_PROBES, SurfaceRecord};
use crate::surface::luminance;
use crate::transport::surface_epsilon;
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;

impl<'a> CachedSurfaces<'a> {
    /// Optical depth (luminance) of the media along `o + t d`, `t ∈ (0, t_max)` clipped
    /// to the media's box: every medium's midpoint rule at `steps_per_voxel` points per
    /// voxel (`Medium::optical_depth`); 0 without media.
    pub(super) fn media_depth(&self, o: Vec3, d: Vec3, t_max: f32, steps_per_voxel: f32) -> f32 {
        let Some((lo, hi)) = self.path.media_box() else {
            return 0.0;
        };
        let (t0, t1) = crate::ray::box_span(o, Vec3::ONE / d, lo, hi, 0.0, t_max);
        if t1 <= t0 {
            return 0.0;
        }
        self.scene
            .media
            .iter()
            .map(|m| luminance(m.optical_depth(o, d, t0, t1, steps_per_voxel)))
            .sum()
    }

    /// [`media_depth`](Self::media_depth) on 3-voxel steps: the smoke's shadow between a
    /// shape test's point and a light sample (smooth at that scale; hundreds per record).
    pub(super) fn smoke_depth(&self, o: Vec3, d: Vec3, t_max: f32) -> f32 {
        self.media_depth(o, d, t_max, 1.0 / 3.0)
    }

    /// Optical depth `τ_j = ∫ σ_t dt` (luminance, every medium's midpoint rule on voxel
    /// steps, `Medium::optical_depth`) along each of the record's [`SMOKE_PROBES`] probe
    /// rays, from the record to the first surface or out of the media's box (all 0
    /// without media; the light probe 0 for a record without direct light).
    pub fn probe_depths(&self, r: &SurfaceRecord) -> [f32; SMOKE_PROBES] {
        if self.scene.media.is_empty() {
            return [0.0; SMOKE_PROBES];
        }
        let origin = r.position + r.normal * surface_epsilon(r.position);
        std::array::from_fn(|j| {
            let d = if j < 16 {
                // Centre of cosine-weighted stratum (j mod 4, j div 4), Malley's method
                // as in `sampling::cosine_hemisphere`: r = √u, φ = 2πv on the tangent
                // disc, lifted to the hemisphere.
                let (u, v) = ((j % 4) as f32 * 0.25 + 0.125, (j / 4) as f32 * 0.25 + 0.125);
                let (rad, phi) = (u.sqrt(), 2.0 * PI * v);
                (r.tangent * (rad * phi.cos())
                    + r.bitangent * (rad * phi.sin())
                    + r.normal * (1.0 - u).max(0.0).sqrt())
                .normalize()
            } else if r.light_shares.shares[16] > 0.0 {
                r.light_shares.light_direction
            } else {
                return 0.0;
            };
            let t_hit = self
                .scene
                .surfaces
                .closest_hit(origin, d, 0.0, f32::INFINITY)
                .map_or(f32::INFINITY, |h| h.t);
            self.media_depth(origin, d, t_hit, 1.0)
        })
    }

    /// The validation pass of temporal reuse: keeps a record of `prev` while the light
    /// reaching it through the smoke has changed by at most `temporal_tolerance`, to
    /// first order `Σ_j s_j |τ'_j − τ_j| ≤ temporal_tolerance`: `s_j` the share of its
    /// irradiance that came through probe j's stratum or from its lights
    /// ([`LightShares`]), `τ_j` the probe's optical depth in the frame that created it
    /// (so slow drift cannot accumulate). A change Δτ along a probe scales the light
    /// attenuated along it by `e^{−Δτ} ≈ 1 − Δτ` and changes the light the smoke
    /// scatters into it by about as much, relative to the stratum's share. (Light that
    /// reaches the record after another bounce off a surface the smoke now shadows is
    /// second order and not tested.) A record is kept whether or not it is in view: it
    /// still serves the reuse in other records' paths, and the geometry bounds how many
    /// there can be.
    pub(super) fn reuse(&mut self, prev: SurfaceFrame) {
        self.index_base = prev.next_index;
        let tol = self.settings.temporal_tolerance;
        let verdict: Vec<Option<[f32; SMOKE_PROBES]>> = prev
            .records
            .par_iter()
            .zip(prev.depths.par_iter())
            .map(|(r, old)| {
                let new = self.probe_depths(r);
                let change: f32 = (new.iter().zip(old))
                    .zip(&r.light_shares.shares)
                    .map(|((a, b), s)| s * (a - b).abs())
                    .sum();
                (change <= tol).then_some(*old)
            })
            .collect();
        let mut kept = Vec::new();
        for (r, v) in prev.records.into_iter().zip(verdict) {
            match v {
                Some(d) => {
                    kept.push(r);
                    self.kept_depths.push(d);
                }
                None => self.stats.dropped_smoke += 1,
            }
        }
        self.stats.kept = kept.len();
        self.cache.extend(kept);
    }

    /// The random stream index of the next record created: after all earlier frames'
    /// records and this frame's new ones (kept records keep their own).
    pub(super) fn next_stream_index(&self) -> u64 {
        self.index_base + (self.cache.records.len() - self.stats.kept) as u64
    }

    /// The records for the next frame: the kept ones with their creation-frame probe
    /// depths, the new ones with this frame's.
    pub fn into_frame(self) -> SurfaceFrame {
        let fresh: Vec<[f32; SMOKE_PROBES]> = self.cache.records[self.kept_depths.len()..]
            .par_iter()
            .map(|r| self.probe_depths(r))
            .collect();
        let next_index = self.next_stream_index();
        let mut depths = self.kept_depths;
        depths.extend(fresh);
        SurfaceFrame {
            next_index,
            depths,
            records: self.cache.records,
        }
    }
}
