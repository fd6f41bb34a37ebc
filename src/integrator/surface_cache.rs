//! The surface irradiance cache of `method = "cached"` (METHOD.md §2), selected by
//! `[cache] surfaces = "aric" | "mdic" | "hmdic"`.
//!
//! **Records** at a diffuse surface point x (normal facing the camera ray):
//! - indirect part: `surface_directions` stratified cosine-weighted hemisphere paths of
//!   the reference path tracer with the first segment's emission left out
//!   (`PathTracer::radiance_ex`), `e_i = π L_i / N` (cosine-weighted rather than the
//!   thesis' uniform solid angle: lower variance, same equivalent-source model);
//! - direct part (ARIC only): `surface_light_samples` light samples (the path tracer's
//!   light choice and shadow rays, transmittance through smoke), `e_j = L cos/(p M)`.
//!
//! Each contribution becomes an equivalent source (`cache::surface_record`). ARIC's
//! axes start at the minimum hit distance of the hemisphere rays whose tangent-plane
//! angle is within ±22.5° of the axis, clamped to `[surface_min_radius,
//! surface_max_radius]` × the surfaces' diagonal, and are halved by the fit test with the
//! automatic threshold `ρ = ρ_min (1 + 2 L₀/(L + L₀))`, L the record's outgoing luminance
//! `luminance(albedo E/π)`, L₀ = 0.05 (a monotone simplification of Adrian's law: dark
//! records tolerate up to 3 ρ_min, bright ones ρ_min). MDIC's radius is the minimum hit
//! distance (a = 1), HMDIC's the harmonic mean (a = 0.4); both store indirect light only
//! and the render adds one light sample of direct light per pixel sample.
//!
//! **Fill pass** (deterministic in parallel, like the volume cache's): pixel-centre camera
//! rays in coarse-to-fine order (every 16th pixel, then 8th, 4th, 2nd, all) in chunks of
//! 512; within a chunk, up to 8 rounds: the chunk's first hits on diffuse surfaces that
//! no record covers propose records, kept at least 3 pixels apart within the round;
//! records are created in parallel (each with its own random stream) and appended in
//! pixel order, then the tree is rebuilt.
//!
//! **Render**: a camera ray's diffuse hit covered by records is shaded as
//! `L_e + albedo/π · E`; an uncovered hit (or a non-diffuse one) uses the path tracer.
//! **Cache reuse** (`surface_reuse`, ARIC in smoke-free scenes): a record's hemisphere
//! ray whose first hit is a diffuse surface already covered by records takes
//! `albedo/π · E` there instead of continuing the path (records of the same round do not
//! see each other, so the fill stays deterministic).
//! Not implemented: reuse with smoke, HMDIC's neighbour clamping,
//! glossy materials (the renderer has Lambert surfaces only), visibility retests in the
//! equivalent-source model.

use super::path::{PathTracer, Prior, surface_epsilon};
use crate::cache::surface_record::{ShapeParams, SurfaceCache, SurfaceRecord, SurfaceSource};
use crate::cache::surface_zone::{SECTORS, sector};
use crate::cache::{CacheSettings, SurfaceMethod};
use crate::sampling::{Rng, basis, cosine_hemisphere};
use crate::scene::Scene;
use crate::surface::{Hit, luminance};
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;
use std::time::Instant;

/// Figures about the surface cache.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SurfaceStats {
    pub records: usize,
    pub fill_rays: usize,
    pub fill_seconds: f64,
}

/// Shading frame of a hit seen along `d`: position, geometric and shading normals facing
/// the ray, and the offset origin for rays leaving the surface.
pub fn frame(h: &Hit, d: Vec3) -> (Vec3, Vec3, Vec3, Vec3) {
    let flip = if h.geometric_normal.dot(d) > 0.0 {
        -1.0
    } else {
        1.0
    };
    let ng = h.geometric_normal * flip;
    let mut ns = h.shading_normal * flip;
    if ns.dot(ng) <= 0.0 {
        ns = ng;
    }
    let x = h.position;
    (x, ng, ns, x + ng * surface_epsilon(x))
}

/// One light sample's irradiance contribution at x.
struct DirectSample {
    e: Vec3,
    wi: Vec3,
    dist: f32,
    cos: f32,
    delta: bool,
}

/// The surface cache over a scene.
pub struct SurfaceTracer<'a> {
    scene: &'a Scene,
    path: PathTracer<'a>,
    pub method: SurfaceMethod,
    pub cache: SurfaceCache,
    settings: CacheSettings,
    min_r: f32,
    max_r: f32,
    /// Reuse the cache inside record paths (ARIC, `surface_reuse`, no media).
    reuse: bool,
    pub stats: SurfaceStats,
}

impl<'a> SurfaceTracer<'a> {
    /// Builds the cache with its fill pass (`None` for `surfaces = "path"`).
    pub fn fill(scene: &'a Scene, progress: bool) -> Option<Self> {
        let settings = scene.settings.cache.clone();
        if settings.surfaces == SurfaceMethod::Path {
            return None;
        }
        let start = Instant::now();
        let diag = scene
            .surfaces
            .bounds()
            .map_or(1.0, |(lo, hi)| (hi - lo).length().max(1e-6));
        let mut t = SurfaceTracer {
            scene,
            path: PathTracer::new(scene),
            method: settings.surfaces,
            cache: SurfaceCache::default(),
            reuse: settings.surface_reuse
                && settings.surfaces == SurfaceMethod::Aric
                && scene.media.is_empty(),
            min_r: settings.surface_min_radius * diag,
            max_r: settings.surface_max_radius * diag,
            settings,
            stats: SurfaceStats::default(),
        };
        t.run_fill(progress);
        t.stats.records = t.cache.records.len();
        t.stats.fill_seconds = start.elapsed().as_secs_f64();
        Some(t)
    }

    /// One light sample (light chosen uniformly) of the irradiance at x.
    fn direct_sample(
        &self,
        x: Vec3,
        origin: Vec3,
        ns: Vec3,
        ng: Vec3,
        rng: &mut Rng,
    ) -> Option<DirectSample> {
        let lights = &self.scene.lights;
        let (index, light) = lights.pick(rng)?;
        let sel = lights.select_pdf(index);
        let s = light.sample(x, &self.scene.surfaces, rng)?;
        let c = ns.dot(s.wi);
        if c <= 0.0 || ng.dot(s.wi) <= 0.0 || s.pdf <= 0.0 || !s.pdf.is_finite() {
            return None;
        }
        let t_max = if s.dist.is_finite() {
            (s.dist - (origin - x).length()) * (1.0 - 1e-4)
        } else {
            f32::INFINITY
        };
        if self.scene.surfaces.occluded(origin, s.wi, 0.0, t_max) {
            return None;
        }
        let tr = self.path.transmittance(origin, s.wi, t_max, rng);
        let e = s.li * tr * (c / (sel * s.pdf));
        (e.is_finite() && e != Vec3::ZERO).then_some(DirectSample {
            e,
            wi: s.wi,
            dist: s.dist,
            cos: c,
            delta: s.delta,
        })
    }

    /// Computes one record at x (normals facing the viewer, albedo for the threshold).
    pub fn create_record(
        &self,
        x: Vec3,
        ng: Vec3,
        ns: Vec3,
        albedo: Vec3,
        seed: u64,
        index: u64,
    ) -> SurfaceRecord {
        let s = &self.settings;
        let surfaces = &self.scene.surfaces;
        let mut rng = Rng::for_sample(seed ^ 0x5EF_ACE5, u64::MAX - 11, index);
        let origin = x + ng * surface_epsilon(x);
        let side = (s.surface_directions as f32).sqrt().ceil().max(1.0) as usize;
        let n = side * side;
        let (t, b) = basis(ns);
        let mut srcs: Vec<SurfaceSource> = Vec::with_capacity(n + s.surface_light_samples);
        let mut e = Vec3::ZERO;
        let mut lengths = [self.max_r; SECTORS];
        let (mut d_min, mut inv_sum) = (f32::INFINITY, 0.0f32);
        for k in 0..n {
            let (i, j) = (k % side, k / side);
            let u1 = (i as f32 + rng.uniform()) / side as f32;
            let u2 = (j as f32 + rng.uniform()) / side as f32;
            let w = cosine_hemisphere(ns, u1, u2);
            if ng.dot(w) <= 0.0 {
                continue;
            }
            let hit = surfaces.closest_hit(origin, w, 0.0, f32::INFINITY);
            if let Some(h) = &hit {
                d_min = d_min.min(h.t);
                inv_sum += 1.0 / h.t.max(1e-6);
                let (ks, _) = sector(w.dot(b).atan2(w.dot(t)) + std::f32::consts::PI / 8.0);
                lengths[ks] = lengths[ks].min(h.t);
            }
            // Cache reuse (ARIC, smoke-free scenes): a path reaching a covered diffuse
            // surface stops there with the interpolated irradiance (albedo/π · E).
            let reused = if self.reuse {
                hit.as_ref().and_then(|h| {
                    let albedo = surfaces.albedo_at(h);
                    if albedo == Vec3::ZERO {
                        return None;
                    }
                    let (hx, _, hn, _) = frame(h, w);
                    let e = self.cache.interpolate(hx, hn)?;
                    Some((albedo * e / PI, Some(hx)))
                })
            } else {
                None
            };
            let (l, vertex) = match reused {
                Some((l, v)) => (l, v),
                None => {
                    let (l, first, _) = self.path.radiance_ex(
                        origin,
                        w,
                        &mut rng,
                        false,
                        false,
                        Prior::SURFACE_VERTEX,
                    );
                    (l, first.vertex)
                }
            };
            if !l.is_finite() || l == Vec3::ZERO {
                continue;
            }
            let ek = l * (PI / n as f32);
            e += ek;
            let src = match (vertex, &hit) {
                (Some(v), Some(h)) if (v - h.position).length() <= 1e-3 * h.t.max(1e-3) => {
                    SurfaceSource::new(x, ns, v, Some(h.geometric_normal), ek, self.min_r)
                }
                (Some(v), _) => SurfaceSource::new(x, ns, v, None, ek, self.min_r),
                (None, _) => SurfaceSource::Distant {
                    direction: w,
                    irradiance: ek,
                    cos_r: ns.dot(w),
                },
            };
            srcs.push(src);
        }
        let clamp = |r: f32| r.clamp(self.min_r, self.max_r);
        match self.method {
            SurfaceMethod::Mdic => {
                return SurfaceRecord::circular(x, ns, e, clamp(d_min), 1.0);
            }
            SurfaceMethod::Hmdic => {
                let hm = if inv_sum > 0.0 {
                    n as f32 / inv_sum
                } else {
                    f32::INFINITY
                };
                return SurfaceRecord::circular(x, ns, e, clamp(hm), 0.4);
            }
            _ => {}
        }
        // ARIC: direct part from the lights.
        let m = s.surface_light_samples;
        let mut direct: Vec<SurfaceSource> = Vec::with_capacity(m);
        for _ in 0..m {
            let Some(ds) = self.direct_sample(x, origin, ns, ng, &mut rng) else {
                continue;
            };
            let ej = ds.e / m as f32;
            e += ej;
            direct.push(if ds.dist.is_finite() {
                let p = x + ds.wi * ds.dist;
                let normal = if ds.delta {
                    None
                } else {
                    surfaces
                        .closest_hit(origin, ds.wi, 0.0, ds.dist * 1.001 + 1e-4)
                        .map(|h| h.geometric_normal)
                };
                SurfaceSource::new(x, ns, p, normal, ej, self.min_r)
            } else {
                SurfaceSource::Distant {
                    direction: ds.wi,
                    irradiance: ej,
                    cos_r: ds.cos,
                }
            });
        }
        let lengths = lengths.map(clamp);
        let lum = luminance(albedo * e / PI).max(0.0);
        let l0 = 0.05;
        let threshold = s.surface_threshold * (1.0 + 2.0 * l0 / (lum + l0));
        let params = ShapeParams {
            threshold,
            max_halvings: s.max_halvings,
            alpha_max: s.surface_alpha_max.to_radians(),
            rotation: true,
        };
        // Light sources are re-estimated with a shadow ray (V tested: sharp shadows of
        // small lights are where direct light varies fastest); path sources without.
        let e_at = |p: Vec3, nn: Vec3| {
            let mut sum = crate::cache::surface_record::irradiance(&srcs, p, nn);
            let o = p + nn * surface_epsilon(p);
            for src in &direct {
                let visible = match *src {
                    SurfaceSource::Near { position, .. } => {
                        let v = position - o;
                        let dist = v.length();
                        !surfaces.occluded(o, v / dist.max(1e-12), 0.0, dist * (1.0 - 1e-3))
                    }
                    SurfaceSource::Distant { direction, .. } => {
                        !surfaces.occluded(o, direction, 0.0, f32::INFINITY)
                    }
                    SurfaceSource::Constant { .. } => true,
                };
                if visible {
                    sum += src.irradiance(p, nn);
                }
            }
            sum
        };
        SurfaceRecord::shape(x, ns, e, e_at, lengths, &params)
    }

    /// Radiance leaving the camera ray's hit `h` toward the camera from the cache, or
    /// `None` when the hit is not diffuse or no record covers it.
    pub fn shade(&self, h: &Hit, d: Vec3, rng: &mut Rng) -> Option<Vec3> {
        let surfaces = &self.scene.surfaces;
        let albedo = surfaces.albedo_at(h);
        if albedo == Vec3::ZERO {
            return None;
        }
        let (x, ng, ns, origin) = frame(h, d);
        let mut e = self.cache.interpolate(x, ns)?;
        if self.method != SurfaceMethod::Aric
            && let Some(ds) = self.direct_sample(x, origin, ns, ng, rng)
        {
            e += ds.e;
        }
        let mat = &surfaces.materials()[h.material as usize];
        let mut l = albedo * e / PI;
        if (mat.double_sided || h.front_face) && mat.is_emissive() {
            l += surfaces.emission_at(h);
        }
        Some(l)
    }

    fn run_fill(&mut self, progress: bool) {
        use super::cached::coarse_to_fine_levels;
        let cam = &self.scene.camera;
        let (w, h) = (cam.width, cam.height);
        let levels = coarse_to_fine_levels(w, h);
        let bar = if progress {
            let total: usize = levels.iter().map(Vec::len).sum();
            indicatif::ProgressBar::new(total as u64)
        } else {
            indicatif::ProgressBar::hidden()
        };
        let seed = self.scene.settings.seed;
        for level in levels {
            for chunk in level.chunks(512) {
                self.fill_chunk(chunk, seed);
                bar.inc(chunk.len() as u64);
                self.stats.fill_rays += chunk.len();
            }
        }
        bar.finish_and_clear();
    }

    fn fill_chunk(&mut self, chunk: &[(u32, u32)], seed: u64) {
        let cam = &self.scene.camera;
        let surfaces = &self.scene.surfaces;
        // (pixel, x, ng, ns, albedo) of diffuse first hits.
        type Cand = ((u32, u32), Vec3, Vec3, Vec3, Vec3);
        let cands: Vec<Cand> = chunk
            .par_iter()
            .filter_map(|&(i, j)| {
                let d = cam.direction(i as f32 + 0.5, j as f32 + 0.5);
                let h = surfaces.closest_hit(cam.position, d, 0.0, f32::INFINITY)?;
                let albedo = surfaces.albedo_at(&h);
                if albedo == Vec3::ZERO {
                    return None;
                }
                let (x, ng, ns, _) = frame(&h, d);
                Some(((i, j), x, ng, ns, albedo))
            })
            .collect();
        const GAP: u32 = 3;
        for _round in 0..8 {
            let uncovered: Vec<&Cand> = cands
                .par_iter()
                .filter(|c| self.cache.interpolate(c.1, c.3).is_none())
                .collect();
            if uncovered.is_empty() {
                break;
            }
            let mut chosen: Vec<&Cand> = Vec::new();
            for c in uncovered {
                let far = chosen
                    .iter()
                    .all(|o| o.0.0.abs_diff(c.0.0) >= GAP || o.0.1.abs_diff(c.0.1) >= GAP);
                if far {
                    chosen.push(c);
                }
            }
            let base = self.cache.records.len() as u64;
            let new: Vec<SurfaceRecord> = chosen
                .par_iter()
                .enumerate()
                .map(|(k, c)| self.create_record(c.1, c.2, c.3, c.4, seed, base + k as u64))
                .collect();
            self.cache.extend(new);
        }
    }
}
