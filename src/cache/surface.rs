//! The surface irradiance cache of `method = "cached"` (METHOD.md §2), selected by
//! `[cache] surfaces = "aric" | "mdic" | "hmdic" | "hessian"`.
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
//! pixel sample. The Hessian baseline (Schwarzhaupt, Jensen, Jarosz 2012,
//! `cache::surface_hessian`) stores indirect light only too, with its gradient, on an
//! ellipse of semi-axes `R_i = sqrt(4 ε E/|λ_i|)` along the eigenvectors of the
//! irradiance Hessian estimated from the record's hemisphere samples (each a flat patch;
//! `surface_hessian = "radiometric"` or `"occlusion"`), clamped like the others.
//!
//! The fill pass is in `fill`, record creation in `surface_create`, temporal reuse
//! in `surface_temporal`.
//!
//! **Render**: a camera ray's diffuse hit covered by records is shaded as
//! `L_e + albedo/π · E`; an uncovered diffuse hit, with ARIC and cache reuse, as one
//! record path: a sample of every light and one hemisphere ray of the records' density
//! taking the cache where it lands (`CachedSurfaces::shade_uncovered`); other uncovered
//! or non-diffuse hits use the path tracer.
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
//! `albedo/π · E` there instead of continuing the path (with `surface_pixel_direct`'s
//! indirect-only records, `albedo/π · (E + E_d)`, E_d one sample of every light there;
//! records of the same round do not see each other, so the fill stays deterministic).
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

use super::surface_guide::BounceGuide;
use super::surface_record::{SMOKE_PROBES, SurfaceCache, SurfaceRecord};
use crate::sampling::Rng;
use crate::scene::{CacheSettings, Scene, SurfaceMethod};
use crate::surface::Hit;
use crate::transport::{PathTracer, surface_epsilon};
use glam::Vec3;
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
    pub(super) depths: Vec<[f32; SMOKE_PROBES]>,
    /// First record stream index free for the next frame.
    pub(super) next_index: u64,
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

/// The surface cache over a scene (`[cache] surfaces`), after its fill pass.
pub struct CachedSurfaces<'a> {
    pub(super) scene: &'a Scene,
    pub(super) path: PathTracer<'a>,
    pub method: SurfaceMethod,
    pub cache: SurfaceCache,
    pub(super) settings: CacheSettings,
    pub(super) min_r: f32,
    pub(super) max_r: f32,
    /// Reuse the cache inside record paths (ARIC, `surface_reuse`, no media).
    pub(super) reuse: bool,
    pub stats: SurfaceStats,
    /// Temporal reuse: stream index of this frame's first new record (after earlier
    /// frames' records), and the creation-frame probe depths of the kept records (a
    /// prefix of `cache`).
    pub(super) index_base: u64,
    pub(super) kept_depths: Vec<[f32; SMOKE_PROBES]>,
    /// ARIC with `surface_guide > 0`: the lamps' lit patches its record paths aim at.
    pub(super) guide: Option<BounceGuide>,
}

impl<'a> CachedSurfaces<'a> {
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
        let mut t = CachedSurfaces {
            scene,
            path: PathTracer::new(scene),
            method: settings.surfaces,
            cache: SurfaceCache::default(),
            // With `surface_pixel_direct` the records hold indirect light only: a reused
            // hit adds one sample of every light there (`path_radiance`).
            reuse: settings.surface_reuse
                && settings.surfaces == SurfaceMethod::Aric
                && (scene.media.is_empty() || smoke.is_some()),
            min_r: settings.surface_min_radius * diag,
            max_r: settings.surface_max_radius * diag,
            settings,
            stats: SurfaceStats::default(),
            index_base: 0,
            kept_depths: Vec::new(),
            guide: None,
        };
        if t.method == SurfaceMethod::Aric && t.settings.surface_guide > 0.0 {
            t.guide =
                Some(BounceGuide::build(scene, scene.settings.seed)).filter(|g| !g.is_empty());
        }
        if let Some(prev) = previous {
            t.reuse(prev);
        }
        t.run_fill(progress, smoke);
        t.stats.records = t.cache.records.len();
        t.stats.new_records = t.stats.records - t.stats.kept;
        t.stats.fill_seconds = start.elapsed().as_secs_f64();
        Some(t)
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
        if self.method != SurfaceMethod::Aric || self.settings.surface_pixel_direct {
            e += self.pixel_direct(x, origin, ns, ng, rng);
        }
        Some(self.leaving(h, albedo, e))
    }

    /// Radiance leaving the diffuse hit `h` of albedo ρ toward the viewer when it
    /// receives the irradiance `e`: `ρ e/π`, plus its emission where its emitting side
    /// is seen.
    pub(super) fn leaving(&self, h: &Hit, albedo: Vec3, e: Vec3) -> Vec3 {
        let surfaces = &self.scene.surfaces;
        let mat = &surfaces.materials()[h.material as usize];
        let mut l = albedo * e / PI;
        if (mat.double_sided || h.front_face) && mat.is_emissive() {
            l += surfaces.emission_at(h);
        }
        l
    }
}
