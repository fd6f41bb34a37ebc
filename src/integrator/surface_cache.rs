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
//! records tolerate up to 3 ρ_min, bright ones ρ_min); `surface_pixel_direct = true` keeps
//! ARIC's zones but stores indirect light only and samples the direct light per pixel
//! sample like the baselines. MDIC's radius is the minimum hit
//! distance (a = 1), HMDIC's the harmonic mean (a = 0.4) with neighbour clamping
//! (`R_i ≤ R_j + |x_i − x_j|`, [`crate::cache::surface_record::clamp_neighbours`]); both
//! store indirect light only and the render adds one light sample of direct light per
//! pixel sample.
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
//! **Smoke from the volume cache** (`surface_smoke`, with `method = "cached"`'s volume
//! records): a record's hemisphere ray takes its first segment's smoke as the render
//! pass does for a camera ray, `∫ T (σ_s E/4π + ε) dt` with the volume records' E on a
//! voxel-step profile and the segment's transmittance T as a weight on what lies beyond
//! (traced on by the path tracer with the first segment clear,
//! `PathTracer::radiance_past_first_segment`), where the volume records' zones hold at
//! least 95 % of the segment's `∫ T σ_s`; elsewhere the path tracer tracks the segment.
//! In thin smoke a delta-tracked ray collides with probability 1 − T and then carries all
//! of the smoke's light, which made records in smoke noisy (corridor room: two seeds
//! 3.1 % apart, 0.6 % without the smoke). The smoke's light is then as accurate as the
//! volume cache: tight volume zones (the corridor bench uses 0.25 mean free path; with
//! the default 1 mfp the room's smoke pixels read +6 % and the walls +3 %).
//! **Cache reuse** (`surface_reuse`, ARIC; in smoke only with `surface_smoke`): a record's
//! hemisphere ray whose first hit is a diffuse surface already covered by records takes
//! `albedo/π · E` there instead of continuing the path (records of the same round do not
//! see each other, so the fill stays deterministic).
//! **Temporal reuse** (`fumee sequence` with `[cache] temporal`, through the volume
//! cache's `FrameCache`): when the geometry, lights and settings are unchanged, a frame's
//! fill starts from the previous frame's records whose light through the smoke has not
//! changed: 17 probe rays (the centres of 16 cosine-weighted strata and the mean
//! direction of the lights, to the first surface), each weighted by the share of the
//! record's irradiance that came through it, `Σ_j s_j |τ'_j − τ_j| ≤ temporal_tolerance`;
//! new records take random streams numbered after all earlier frames'
//! ([`SurfaceTracer::reuse`]).
//! Not implemented: Křivánek's adaptive caching for HMDIC,
//! glossy materials (the renderer has Lambert surfaces only), visibility retests of the
//! path (indirect) sources in the equivalent-source model (light sources are retested).

use crate::cache::surface_record::{
    LightShares, SMOKE_PROBES, ShapeParams, SurfaceCache, SurfaceRecord, SurfaceSource,
};
use crate::cache::surface_zone::{SECTORS, sector};
use crate::sampling::{Rng, basis, cosine_hemisphere};
use crate::scene::{CacheSettings, SurfaceMethod};
use crate::scene::{Light, LightSample, Scene};
use crate::surface::{Hit, luminance};
use crate::transport::{PathTracer, Prior, surface_epsilon};
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;
use std::time::Instant;

/// The smoke's light along a ray segment (see [`SmokeSegments`]).
#[derive(Clone, Copy, Debug)]
pub struct SegmentSmoke {
    /// `∫ T (σ_s L_s + ε) dt`: the light the smoke sends along the ray.
    pub light: Vec3,
    /// Transmittance across the segment.
    pub transmittance: Vec3,
    /// Where that light comes from: the mean of t weighted by the integrand's luminance
    /// (0 when it is 0).
    pub centroid: f32,
}

/// The smoke's part of a ray segment from another method's representation of it (the
/// volume irradiance cache) over `o + t d`, `t ∈ (0, t_max)`, or `None` where that
/// representation does not hold the segment (the path tracer then tracks it).
pub trait SmokeSegments: Sync {
    fn segment(&self, o: Vec3, d: Vec3, t_max: f32, rng: &mut Rng) -> Option<SegmentSmoke>;
}

/// Figures about the surface cache.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SurfaceStats {
    pub records: usize,
    pub fill_rays: usize,
    pub fill_seconds: f64,
    /// Temporal reuse: records carried from the previous frame, records it had that the
    /// smoke test dropped, and records this frame's fill created.
    pub kept: usize,
    pub dropped_smoke: usize,
    /// Records of the previous frame dropped because geometry, lights or settings changed.
    pub dropped_scene: usize,
    pub new_records: usize,
}

/// What a surface cache hands to the next frame of a sequence (temporal reuse; the
/// caller checks that the geometry, lights and settings are unchanged).
#[derive(Clone, Debug, Default)]
pub struct SurfaceFrame {
    pub records: Vec<SurfaceRecord>,
    /// Per record: optical depth along each probe in the frame that created it.
    depths: Vec<[f32; SMOKE_PROBES]>,
    /// First record stream index free for the next frame.
    next_index: u64,
}

impl SurfaceFrame {
    pub fn len(&self) -> usize {
        self.records.len()
    }

    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }
}

/// Shading frame of a hit seen along `d`: position, geometric and shading normals facing
/// the ray, and the offset origin for rays leaving the surface, [`leave_origin`].
pub fn frame(h: &Hit, d: Vec3) -> (Vec3, Vec3, Vec3, Vec3) {
    let (ng, ns) = h.facing_normals(d);
    let x = h.position;
    (x, ng, ns, leave_origin(x, ng, d))
}

/// The origin of rays leaving x (geometric normal `ng`, reached along `d`):
/// `x + ε n_g − ε d`, ε = [`surface_epsilon`]. The step back along `d` keeps the origin on
/// the side the point was seen from: a hit on the edge of a concave corner (the floor
/// against a wall: the hit lies on the wall's plane) otherwise starts its rays on the
/// wall's plane, and they leave through the wall (a record there saw the sun behind the
/// wall and spread it along the corner, +200 % in the Cornell box's corner pixels).
pub fn leave_origin(x: Vec3, ng: Vec3, d: Vec3) -> Vec3 {
    let eps = surface_epsilon(x);
    x + ng * eps - d * eps
}

/// One light sample's irradiance contribution at x.
struct DirectSample {
    /// `L T cos/(p_sel p)`, the contribution without the surface visibility V.
    e: Vec3,
    /// V: no surface between x and the sampled point.
    visible: bool,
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
    /// Temporal reuse: stream index of this frame's first new record (after earlier
    /// frames' records), and the creation-frame probe depths of the kept records (a
    /// prefix of `cache`).
    index_base: u64,
    kept_depths: Vec<[f32; SMOKE_PROBES]>,
}

impl<'a> SurfaceTracer<'a> {
    /// Builds the cache with its fill pass (`None` for `surfaces = "path"`).
    pub fn fill(scene: &'a Scene, progress: bool) -> Option<Self> {
        Self::fill_with(scene, progress, None, None)
    }

    /// [`fill`](Self::fill) with the records' hemisphere rays taking the smoke of their
    /// first segment from `smoke` (the volume cache) where it holds it: in-scattered light
    /// integrated along the segment and a transmittance weight, instead of delta-tracked
    /// collisions (a thin plume is rarely collided with, and each collision carries all
    /// its light); cache reuse then applies in smoke too. With `previous` (temporal reuse
    /// in a sequence, same geometry, lights and settings) the fill starts from its records
    /// that pass the smoke test ([`reuse`](Self::reuse)).
    pub fn fill_with(
        scene: &'a Scene,
        progress: bool,
        smoke: Option<&dyn SmokeSegments>,
        previous: Option<SurfaceFrame>,
    ) -> Option<Self> {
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
            // Reuse needs records holding all the light leaving a surface: not with
            // `surface_pixel_direct` (indirect-only records).
            reuse: settings.surface_reuse
                && settings.surfaces == SurfaceMethod::Aric
                && !settings.surface_pixel_direct
                && (scene.media.is_empty() || smoke.is_some()),
            min_r: settings.surface_min_radius * diag,
            max_r: settings.surface_max_radius * diag,
            settings,
            stats: SurfaceStats::default(),
            index_base: 0,
            kept_depths: Vec::new(),
        };
        if let Some(prev) = previous {
            t.reuse(prev);
        }
        t.run_fill(progress, smoke);
        t.stats.records = t.cache.records.len();
        t.stats.new_records = t.stats.records - t.stats.kept;
        t.stats.fill_seconds = start.elapsed().as_secs_f64();
        Some(t)
    }

    /// One light sample (light chosen by the scene's light selection) of the irradiance at
    /// x; `None` when the sample cannot contribute whatever the occluders (behind the
    /// surface, zero pdf). An occluded sample is returned with `visible = false` and its
    /// unoccluded contribution: ARIC keeps it as an equivalent source with V = 0 at the
    /// record, so that the shortening test sees the light reaching the record's lit
    /// neighbours (a record in a shadow with only its visible samples as sources would
    /// predict the shadow's level across the shadow edge).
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
        self.weigh_light_sample(x, origin, ns, ng, &s, sel, rng)
    }

    /// The contribution `L T cos/(sel · pdf)` of light sample `s` at x, with its visibility.
    #[allow(clippy::too_many_arguments)]
    fn weigh_light_sample(
        &self,
        x: Vec3,
        origin: Vec3,
        ns: Vec3,
        ng: Vec3,
        s: &LightSample,
        sel: f32,
        rng: &mut Rng,
    ) -> Option<DirectSample> {
        let c = ns.dot(s.wi);
        if c <= 0.0 || ng.dot(s.wi) <= 0.0 || s.pdf <= 0.0 || !s.pdf.is_finite() {
            return None;
        }
        let t_max = if s.dist.is_finite() {
            (s.dist - (origin - x).length()) * (1.0 - 1e-4)
        } else {
            f32::INFINITY
        };
        let visible = !self.scene.surfaces.occluded(origin, s.wi, 0.0, t_max);
        let tr = self.path.transmittance(origin, s.wi, t_max, rng);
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
    /// selection probabilities (at least 8 each), `m_l` samples of weight `1/m_l`; the
    /// emissive surfaces' uniforms are stratified (jittered ⌈√m_l⌉² grid on the triangle
    /// coordinates, the emitter choice stratified in 1D and shuffled):
    /// `E_d = Σ_l (1/m_l) Σ_j L cos/pdf`.
    fn record_light_samples(
        &self,
        x: Vec3,
        origin: Vec3,
        ns: Vec3,
        ng: Vec3,
        m: usize,
        rng: &mut Rng,
    ) -> Vec<(DirectSample, f32, usize)> {
        let mut out = Vec::new();
        if m == 0 {
            return out;
        }
        let surfaces = &self.scene.surfaces;
        let lights = &self.scene.lights;
        let deterministic = |light: &Light| match *light {
            Light::Sun { cos_half, .. } => cos_half >= 1.0,
            Light::Point { radius, .. } | Light::Spot { radius, .. } => radius <= 0.0,
            _ => false,
        };
        let p_rest: f32 = (0..lights.lights.len())
            .filter(|&i| !deterministic(&lights.lights[i]))
            .map(|i| lights.select_pdf(i))
            .sum();
        for (index, light) in lights.lights.iter().enumerate() {
            if deterministic(light) {
                if let Some(s) = light.sample(x, surfaces, rng)
                    && let Some(ds) = self.weigh_light_sample(x, origin, ns, ng, &s, 1.0, rng)
                {
                    out.push((ds, 1.0, index));
                }
                continue;
            }
            let share = lights.select_pdf(index) / p_rest.max(1e-12);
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
                        && let Some(ds) = self.weigh_light_sample(x, origin, ns, ng, &s, 1.0, rng)
                    {
                        out.push((ds, w, index));
                    }
                }
            } else {
                for _ in 0..m {
                    if let Some(s) = light.sample(x, surfaces, rng)
                        && let Some(ds) = self.weigh_light_sample(x, origin, ns, ng, &s, 1.0, rng)
                    {
                        out.push((ds, w, index));
                    }
                }
            }
        }
        out
    }

    /// Computes one record at x seen along `view` (normals facing the viewer, albedo for
    /// the threshold); its rays leave from [`leave_origin`].
    #[allow(clippy::too_many_arguments)]
    pub fn create_record(
        &self,
        x: Vec3,
        ng: Vec3,
        ns: Vec3,
        view: Vec3,
        albedo: Vec3,
        seed: u64,
        index: u64,
    ) -> SurfaceRecord {
        self.create_record_with(x, ng, ns, view, albedo, seed, index, None)
    }

    /// [`create_record`](Self::create_record), the hemisphere rays' first segments taking
    /// their smoke from `smoke` where it holds it ([`fill_with`](Self::fill_with)).
    #[allow(clippy::too_many_arguments)] // create_record's, plus the smoke
    pub fn create_record_with(
        &self,
        x: Vec3,
        ng: Vec3,
        ns: Vec3,
        view: Vec3,
        albedo: Vec3,
        seed: u64,
        index: u64,
        smoke: Option<&dyn SmokeSegments>,
    ) -> SurfaceRecord {
        let s = &self.settings;
        let surfaces = &self.scene.surfaces;
        let mut rng = Rng::for_sample(seed ^ 0x5EF_ACE5, u64::MAX - 11, index);
        let origin = leave_origin(x, ng, view);
        let side = (s.surface_directions as f32).sqrt().ceil().max(1.0) as usize;
        let n = side * side;
        let (t, b) = basis(ns);
        let mut srcs: Vec<SurfaceSource> = Vec::with_capacity(n + s.surface_light_samples);
        let mut e = Vec3::ZERO;
        let mut lengths = [self.max_r; SECTORS];
        let (mut d_min, mut inv_sum) = (f32::INFINITY, 0.0f32);
        // Luminance through each of the smoke test's 16 strata (`LightShares`).
        let mut strata = [0.0f32; 16];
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
            // The first segment's smoke from the volume cache, when it holds it.
            let segment = smoke.and_then(|sm| {
                sm.segment(
                    origin,
                    w,
                    hit.as_ref().map_or(f32::INFINITY, |h| h.t),
                    &mut rng,
                )
            });
            // Cache reuse (ARIC; in smoke only with the segment's smoke from the volume
            // cache): a path reaching a covered diffuse surface stops there with the
            // interpolated irradiance (albedo/π · E).
            let reused = if self.reuse && (segment.is_some() || self.scene.media.is_empty()) {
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
                    let (l, first) = if segment.is_some() {
                        (self.path).radiance_past_first_segment(
                            origin,
                            w,
                            &mut rng,
                            false,
                            Prior::SURFACE_VERTEX,
                        )
                    } else {
                        let (l, first, _) = self.path.radiance_ex(
                            origin,
                            w,
                            &mut rng,
                            false,
                            false,
                            Prior::SURFACE_VERTEX,
                        );
                        (l, first)
                    };
                    (l, first.vertex)
                }
            };
            // The first segment's smoke: its light (an equivalent source of its own, at
            // the centroid of the in-scattered light along the ray: the shape tests see
            // the smoke's glow where it is, not on the surface behind it), and its
            // transmittance on the rest.
            let (l, glow) = match segment {
                Some(sg) => (sg.transmittance * l, Some(sg)),
                None => (l, None),
            };
            let stratum = (4 * i / side).min(3) + 4 * (4 * j / side).min(3);
            if let Some(sg) = glow
                && sg.light.is_finite()
                && sg.light != Vec3::ZERO
            {
                let eg = sg.light * (PI / n as f32);
                e += eg;
                strata[stratum] += luminance(eg);
                let at = origin + w * sg.centroid;
                srcs.push(SurfaceSource::new(x, ns, at, None, eg, self.min_r));
            }
            if !l.is_finite() || l == Vec3::ZERO {
                continue;
            }
            let ek = l * (PI / n as f32);
            e += ek;
            strata[stratum] += luminance(ek);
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
                let mut r = SurfaceRecord::circular(x, ns, e, clamp(d_min), 1.0);
                r.light_shares = LightShares::new(strata, 0.0, ns);
                return r;
            }
            SurfaceMethod::Hmdic => {
                let hm = if inv_sum > 0.0 {
                    n as f32 / inv_sum
                } else {
                    f32::INFINITY
                };
                let mut r = SurfaceRecord::circular(x, ns, e, clamp(hm), 0.4);
                r.light_shares = LightShares::new(strata, 0.0, ns);
                return r;
            }
            _ => {}
        }
        // ARIC: direct part from the lights (none with `surface_pixel_direct`).
        let m = if s.surface_pixel_direct {
            0
        } else {
            s.surface_light_samples
        };
        let mut direct: Vec<SurfaceSource> = Vec::with_capacity(m);
        let mut visible_at_x: Vec<bool> = Vec::with_capacity(m);
        let mut light_of: Vec<usize> = Vec::with_capacity(m);
        let (mut direct_lum, mut toward) = (0.0f32, Vec3::ZERO);
        for (ds, weight, light) in self.record_light_samples(x, origin, ns, ng, m, &mut rng) {
            light_of.push(light);
            let ej = ds.e * weight;
            if ds.visible {
                e += ej;
                direct_lum += luminance(ej);
                toward += ds.wi * luminance(ej);
            }
            visible_at_x.push(ds.visible);
            direct.push(if ds.dist.is_finite() {
                let p = x + ds.wi * ds.dist;
                // The emitter's normal (for its cos α' profile): the hit at the sampled
                // point, by a short ray along ω_i through it. (A ray from the record's
                // offset origin missed it at grazing angles: the origin's ε offset moves
                // the crossing of the emitter's plane by ε/cos α, 7 mm at the Cornell
                // box's wall tops, past the search window; without the normal ρ = 1 and
                // the records saw no rise of the light below the ceiling panel.)
                let normal = if ds.delta {
                    None
                } else {
                    let delta = 1e-3 * ds.dist + 1e-5;
                    surfaces
                        .closest_hit(p - ds.wi * delta, ds.wi, 0.0, 2.0 * delta)
                        .map(|h| h.geometric_normal)
                };
                SurfaceSource::emitter(x, ns, p, normal, ej, self.min_r)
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
        // Light sources (visible from the record or not) are re-estimated with shadow rays
        // (V tested: sharp shadows are where direct light varies fastest); path sources
        // without. Per light, a subset of `surface_shape_shadow_rays` of its samples
        // (spread over its stratified order: stride coprime with the count) is tested and
        // its visible fraction (luminance-weighted) scales the light's unoccluded sum: exact
        // where the light is wholly visible or hidden, a ratio estimate in penumbrae (which
        // shorten the axes anyway); a shadow ray per sample cost 8–16× more than the record's
        // paths.
        //
        // In smoke, a light sample's contribution holds the transmittance from the record
        // to the light: its re-estimate at p is scaled by `e^{−(τ(p) − τ(x))}` (luminance
        // optical depths on 3-voxel steps, [`smoke_depth`](Self::smoke_depth)) for the
        // tested samples, so that the gradients see the smoke's shadow. (Without it the
        // corridor room's records predicted ~half of the change of E over 2 cm and ~10 %
        // of it over 8 cm where the plume's shadow lies.)
        let groups = shadow_subsets(&light_of, s.surface_shape_shadow_rays);
        let smoky = !self.scene.media.is_empty();
        // The shadow ray from `o` toward a light source: direction and length (`None` for
        // a constant source, which no surface hides).
        let source_ray = |o: Vec3, src: &SurfaceSource| -> Option<(Vec3, f32)> {
            match *src {
                SurfaceSource::Near { position, .. } => {
                    let v = position - o;
                    let dist = v.length();
                    (dist > 0.0).then(|| (v / dist, dist * (1.0 - 1e-3)))
                }
                SurfaceSource::Distant { direction, .. } => Some((direction, f32::INFINITY)),
                SurfaceSource::Constant { .. } => None,
            }
        };
        let tau_from = |o: Vec3, src: &SurfaceSource| -> f32 {
            source_ray(o, src).map_or(0.0, |(d, t)| self.smoke_depth(o, d, t))
        };
        let mut tau_x = vec![0.0f32; direct.len()];
        if smoky {
            for (members, subset) in &groups {
                let tested: Vec<usize> = if subset.len() == members.len() {
                    members.clone()
                } else {
                    subset.iter().map(|&i| members[i]).collect()
                };
                for j in tested {
                    tau_x[j] = tau_from(origin, &direct[j]);
                }
            }
        }
        let smoke_ratio = |o: Vec3, j: usize| -> f32 {
            if smoky {
                (tau_x[j] - tau_from(o, &direct[j])).min(80.0).exp()
            } else {
                1.0
            }
        };
        let visible_from = |o: Vec3, src: &SurfaceSource| {
            source_ray(o, src).is_none_or(|(d, t)| !surfaces.occluded(o, d, 0.0, t))
        };
        let e_at = |p: Vec3, nn: Vec3| {
            let mut sum = crate::cache::surface_record::irradiance(&srcs, p, nn);
            // At the record itself (the rotation fits tilt only the normal) V is the
            // record's own: no new shadow rays.
            if p == x {
                for (src, &seen) in direct.iter().zip(&visible_at_x) {
                    if seen {
                        sum += src.irradiance(p, nn);
                    }
                }
                return sum;
            }
            // Shadow rays leave p a step toward the record (inside, as seen from x): an
            // axis end on a perpendicular wall's plane would otherwise see through it.
            let o = leave_origin(p, nn, (p - x).normalize_or_zero());
            for (members, subset) in &groups {
                let irr: Vec<Vec3> = members
                    .iter()
                    .map(|&j| direct[j].irradiance(p, nn))
                    .collect();
                let all_tested = subset.len() == members.len();
                let (mut num, mut den) = (0.0f32, 0.0f32);
                if !all_tested {
                    for &i in subset {
                        let l = luminance(irr[i]);
                        if l > 0.0 {
                            den += l;
                            if visible_from(o, &direct[members[i]]) {
                                num += l * smoke_ratio(o, members[i]);
                            }
                        }
                    }
                }
                if all_tested || den <= 0.0 {
                    for (i, &j) in members.iter().enumerate() {
                        if irr[i] != Vec3::ZERO && visible_from(o, &direct[j]) {
                            sum += irr[i] * smoke_ratio(o, j);
                        }
                    }
                } else {
                    sum += irr.iter().copied().sum::<Vec3>() * (num / den);
                }
            }
            sum
        };
        let mut r = SurfaceRecord::shape(x, ns, e, e_at, lengths, &params);
        r.light_shares = LightShares::new(strata, direct_lum, toward);
        r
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
        if (self.method != SurfaceMethod::Aric || self.settings.surface_pixel_direct)
            && let Some(ds) = self.direct_sample(x, origin, ns, ng, rng)
            && ds.visible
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

    /// Optical depth (luminance) of the media along `o + t d`, `t ∈ (0, t_max)` clipped
    /// to the media's box: every medium's midpoint rule at `steps_per_voxel` points per
    /// voxel (`Medium::optical_depth`); 0 without media.
    fn media_depth(&self, o: Vec3, d: Vec3, t_max: f32, steps_per_voxel: f32) -> f32 {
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
    fn smoke_depth(&self, o: Vec3, d: Vec3, t_max: f32) -> f32 {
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
    fn reuse(&mut self, prev: SurfaceFrame) {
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
    fn next_stream_index(&self) -> u64 {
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

    fn run_fill(&mut self, progress: bool, smoke: Option<&dyn SmokeSegments>) {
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
                self.fill_chunk(chunk, seed, smoke);
                bar.inc(chunk.len() as u64);
                self.stats.fill_rays += chunk.len();
            }
        }
        bar.finish_and_clear();
    }

    fn fill_chunk(&mut self, chunk: &[(u32, u32)], seed: u64, smoke: Option<&dyn SmokeSegments>) {
        let cam = &self.scene.camera;
        let surfaces = &self.scene.surfaces;
        // (pixel, x, ng, ns, view direction, albedo) of diffuse first hits.
        type Cand = ((u32, u32), Vec3, Vec3, Vec3, Vec3, Vec3);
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
                Some(((i, j), x, ng, ns, d, albedo))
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
            let base = self.next_stream_index();
            let new: Vec<SurfaceRecord> = chosen
                .par_iter()
                .enumerate()
                .map(|(k, c)| {
                    let index = base + k as u64;
                    self.create_record_with(c.1, c.2, c.3, c.4, c.5, seed, index, smoke)
                })
                .collect();
            self.cache
                .extend_clamped(new, self.method == SurfaceMethod::Hmdic);
        }
    }
}

/// Groups the light samples by light (`light_of[j]` = light of sample j): per light, its
/// sample indices and a subset of at most `k` positions in that list (`k = 0`: all),
/// `{(i·step) mod n : i < k}` with `step ≥ n/k` coprime with n, so that the subset spans
/// the light's stratified sample order instead of its first strata.
pub fn shadow_subsets(light_of: &[usize], k: usize) -> Vec<(Vec<usize>, Vec<usize>)> {
    let mut groups: Vec<(usize, Vec<usize>)> = Vec::new();
    for (j, &l) in light_of.iter().enumerate() {
        match groups.iter_mut().find(|g| g.0 == l) {
            Some(g) => g.1.push(j),
            None => groups.push((l, vec![j])),
        }
    }
    let gcd = |mut a: usize, mut b: usize| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    groups
        .into_iter()
        .map(|(_, members)| {
            let n = members.len();
            let subset: Vec<usize> = if k == 0 || n <= k {
                (0..n).collect()
            } else {
                let mut step = n.div_ceil(k);
                while gcd(step, n) != 1 {
                    step += 1;
                }
                (0..k).map(|i| (i * step) % n).collect()
            };
            (members, subset)
        })
        .collect()
}
