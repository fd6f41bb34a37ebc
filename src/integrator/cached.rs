//! `method = "cached"`: the thesis' volume irradiance cache (METHOD.md §3).
//!
//! **Fill pass** (Algorithm 1, batch-synchronous so that it is parallel and
//! deterministic): pixel-centre rays in coarse-to-fine order (every 16th pixel, then
//! 8th, 4th, 2nd, all), in chunks of 512 rays. For each ray crossing a medium on
//! [x_e, x_s]: collect the zones it crosses (bounding sphere and box + dichotomic
//! search); if parts are uncovered, propose `n` new records there (`records_per_step`),
//! placed with density ∝ `T(x_e, x) σ_s(x)` over the uncovered parts (METHOD.md's
//! proposed importance: an interval's expected contribution to the pixel); repeat until
//! the ray is covered, or its estimate `∫ T σ_s L_i` changes by at most `variability`
//! (relative) while its uncovered parts hold at most `variability` of its `∫ T σ_s`.
//! Proposals of a chunk are created in parallel, each record with its own random
//! stream (seed, record index), appended in ray order, then the tree is rebuilt.
//!
//! **Records**: E_4π from (a) every delta light (point, spot, sun) with its
//! transmittance (voxel-step quadrature) and (b) `directions` stratified uniform
//! sphere directions, each one path of the reference path tracer (so multiple
//! scattering, surfaces and non-delta lights are included): `E = Σ e_i`,
//! `e_i = 4π L_i / N`. Each contribution becomes an equivalent source; axes start at
//! the distance to surfaces along them (capped at `max_radius_voxels`) and are halved
//! by the interpolation-error test.
//!
//! **Render pass**: per sample, `L = ∫ T (σ_s E/4π + ε) dx + T(x_e, x_s) L_behind`, with
//! E interpolated from the records (0 where no zone covers the point, as the thesis),
//! integrated at voxel resolution (default) or by the trapezoid rule on control points
//! (entry, middle, exit of each covered interval). The surface behind is shaded by the
//! path tracer's estimator (correct, slower) until the surface cache exists.
//!
//! **Temporal reuse** (sequences; `[cache] temporal`, on by default): a render can be
//! seeded with the previous frame's records ([`FrameCache`], from
//! `integrator::render_with_cache`). Before the fill, a validation pass keeps a record
//! only if
//! (a) the geometry is the same (hash of triangles and materials), (b) the lights, the
//! media's coefficients per unit density and the cache/bounce settings are the same
//! (else every record is dropped: a record's E holds light from everywhere),
//! (c) the smoke around it has not changed: σ_t is sampled at the centre and at the
//! midpoint and end of each of its 18 axes; per axis the optical depth τ_k (Simpson's
//! rule) is compared with the one stored when the record was *created*, and the record
//! is kept while `Σ_k |τ'_k − τ_k| ≤ tolerance · (Σ_k τ_k + 18 · 0.02)` (the floor
//! makes changes in nearly clear air, τ < 0.02 per axis, count as relative to 0.02;
//! comparing with the creating frame, not the previous one, bounds slow drift), and
//! (d) its zone is still in view (the centre or an axis end projects into the image).
//! The normal fill then runs over the kept records: rays already covered create
//! nothing, uncovered parts get new records (with record streams numbered after every
//! earlier frame's, so no random stream is reused). In a seeded frame (some record
//! kept) a ray whose uncovered parts hold at most `variability` of its `∫ T σ_s` is
//! converged at once: the records missing there could change its estimate by about that
//! fraction, the fill's own stopping test. Without this, every ray touching a hole left
//! by a dropped record proposed records on its first iteration (the convergence test
//! needs two estimates), so holes were refilled by many full-size zones overlapping the
//! kept ones and the cache grew to twice the independent record count.
//!
//! **Records' memo** (`[cache] temporal_lattice`, on by default; `cache::memo`): in a
//! sequence frame the records' interpolated E is memoised at the voxel centres of the
//! first medium's density grid (trilinear blend of the covered corners, each computed
//! once on first use); the render pass's lattice corners (`cache::lattice`) read the
//! records through it. The memo is carried to the next frame, and a value is kept
//! unless a record dropped by the validation pass or created by the fill has a bounding
//! sphere containing it (a memo value depends only on the records whose zones contain
//! it, so the kept values are those a fresh memo would compute, up to float summation
//! order). It changes a frame by trilinear interpolation between voxel centres (exact
//! for a linear E): 0.9 % relative RMSE on the bundled frame at 48x36, where the
//! cache's seed-to-seed variation is 19 %. A sequence is started with
//! [`FrameCache::start`] (no records, but the memo is built); a plain render
//! (`integrator::render`) never uses it.
//! Tried and dropped: reading the fill's estimates through the memo too (invalidated
//! chunk by chunk as records are added) saved nothing at 256x256.
//!
//! The image therefore depends on the previous frames by design, within the cache's
//! tolerance, but not on the thread count (validation is a per-record pure function,
//! kept in record order; memo and lattice values are pure functions of the records).
//!
//! Isotropic media only: records store the scalar irradiance, so an anisotropic medium
//! is refused with a message (use `method = "path"`).

use super::surface_cache::{SegmentSmoke, SmokeSegments};
use crate::cache::{
    VolumeCache, VolumeRecord, coverage,
    lattice::{CornerValue, Lattice, LatticeSample, POINT_LIGHTS},
    memo::RecordMemo,
    sources::{Source, SourceSet},
    zone,
};
use crate::sampling::{Rng, uniform_sphere};
use crate::scene::{
    CacheSettings, DirectLight, Gradients, Integration, Light, Scene, SourceExtinction,
};
use crate::surface::luminance;
use crate::transport::{FirstHit, PathTracer, Prior, surface_epsilon};
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use std::f32::consts::PI;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// Path vertices closer than this many voxels to a record are held constant in its
/// equivalent-source model (their 1/d² would dominate the fits).
const NEAR_SOURCE_VOXELS: f32 = 2.0;

/// The thesis' hierarchical pixel order for filling: every 16th pixel in both
/// directions, then the pixels new at spacing 8, 4, 2 and 1; each pixel once.
pub fn coarse_to_fine_levels(w: u32, h: u32) -> Vec<Vec<(u32, u32)>> {
    let mut levels = Vec::new();
    for s in [16u32, 8, 4, 2, 1] {
        let mut v = Vec::new();
        for j in (0..h).step_by(s as usize) {
            for i in (0..w).step_by(s as usize) {
                let coarser = s < 16 && i % (2 * s) == 0 && j % (2 * s) == 0;
                if !coarser {
                    v.push((i, j));
                }
            }
        }
        levels.push(v);
    }
    levels
}

/// Figures about the cache.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct CacheStats {
    pub records: usize,
    /// Proposals dropped because `max_records` was reached.
    pub rejected: usize,
    pub fill_rays: usize,
    pub fill_seconds: f64,
    pub lookups: u64,
    /// Lookups that no zone covered (integrated as 0).
    pub uncovered_lookups: u64,
    /// The surface cache's figures (`[cache] surfaces` other than "path").
    pub surface: Option<super::surface_cache::SurfaceStats>,
    /// Temporal reuse: records kept from the previous frame.
    pub kept: usize,
    /// Temporal reuse: previous records dropped because the smoke around them changed.
    pub dropped_smoke: usize,
    /// Temporal reuse: previous records dropped because they left the view.
    pub dropped_view: usize,
    /// Temporal reuse: previous records dropped because geometry, lights or settings changed.
    pub dropped_scene: usize,
    /// Records created in this frame's fill.
    pub new_records: usize,
    /// Finest-level fill rays skipped because their neighbours ended fully covered.
    pub fill_rays_skipped: usize,
    /// Temporal reuse: irradiance-lattice values carried from the previous frame.
    pub lattice_carried: usize,
    /// Temporal reuse: irradiance-lattice values computed in this frame (and still valid
    /// at its end).
    pub lattice_computed: usize,
}

/// Optical depth per axis below which a zone counts as clear air (temporal reuse).
const CLEAR_TAU: f32 = 0.02;

/// What a cached render hands to the next frame of a sequence (temporal reuse).
#[derive(Clone, Debug, Default)]
pub struct FrameCache {
    pub cache: VolumeCache,
    /// Per record: optical depth along each axis in the frame that created it.
    depths: Vec<[f32; zone::AXES]>,
    /// Hash of what every record depends on besides the local smoke.
    signature: u64,
    /// First record stream index free for the next frame.
    next_index: u64,
    /// The memoised irradiance of the records (`cache::memo`).
    memo: Option<RecordMemo>,
    /// The surface cache's records (`[cache] surfaces`), validated by their own smoke
    /// test (`SurfaceTracer::reuse`) when the signature still matches.
    surface: Option<super::surface_cache::SurfaceFrame>,
}

impl FrameCache {
    /// The cache that starts a sequence: no records, but the frame it seeds builds the
    /// irradiance lattice (`[cache] temporal_lattice`) that the next frame carries.
    pub fn start() -> FrameCache {
        FrameCache::default()
    }

    /// Volume records carried.
    pub fn len(&self) -> usize {
        self.cache.records.len()
    }

    /// Surface records carried.
    pub fn surface_len(&self) -> usize {
        self.surface.as_ref().map_or(0, |s| s.len())
    }

    pub fn is_empty(&self) -> bool {
        self.cache.records.is_empty()
    }
}

/// Hash of the geometry, lights, media coefficients and settings a scene's records depend on.
fn scene_signature(scene: &Scene) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    scene.surfaces.fingerprint().hash(&mut h);
    format!("{:?}", scene.lights.lights).hash(&mut h);
    for m in &scene.media {
        format!("{:?} {:?} {}", m.sigma_t_scale, m.sigma_s_scale, m.g).hash(&mut h);
        m.emission.is_some().hash(&mut h);
    }
    let s = &scene.settings;
    let mut c = s.cache.clone();
    c.temporal_tolerance = 0.0;
    c.record_image = false;
    format!(
        "{:?} {} {} {}",
        c, s.max_bounces, s.volume_bounces, s.surface_bounces
    )
    .hash(&mut h);
    h.finish()
}

/// One step of a ray's voxel-step profile, coefficients held at the step's midpoint.
#[derive(Clone, Copy, Debug)]
struct ProfilePoint {
    /// Midpoint of the step.
    x: Vec3,
    t: f32,
    dt: f32,
    /// `∫_step T(x_e, x) dx` per channel, exact for constant coefficients:
    /// `T(x_e, step start) · (1 − e^{−σ_t dt})/σ_t` (→ `T·dt` as σ_t → 0).
    tr: Vec3,
    sigma_s: Vec3,
    emission: Vec3,
}

/// The cached method over one scene, after its fill pass.
pub struct CachedTracer<'a> {
    scene: &'a Scene,
    path: PathTracer<'a>,
    pub cache: VolumeCache,
    pub settings: CacheSettings,
    bounds: Option<(Vec3, Vec3)>,
    /// World step of the voxel-resolution marches.
    step: f32,
    lookups: AtomicU64,
    uncovered: AtomicU64,
    pub stats: CacheStats,
    /// The surface cache (`[cache] surfaces`), if any.
    pub surface: Option<super::surface_cache::SurfaceTracer<'a>>,
    /// Temporal reuse: stream index of record 0 (after earlier frames' records).
    index_base: u64,
    /// Temporal reuse: creation-frame axis depths of the kept records (a prefix of `cache`).
    kept_depths: Vec<[f32; zone::AXES]>,
    /// The render pass's lattice of E values (`[cache] lattice`), built after the fill.
    lattice: Option<Lattice>,
    /// Temporal reuse: the records' irradiance memoised at voxel centres and carried
    /// from frame to frame (`cache::memo`, `[cache] temporal_lattice`).
    memo: Option<RecordMemo>,
    /// Temporal reuse: bounding spheres of the previous frame's dropped records.
    dropped_spheres: Vec<(Vec3, f32)>,
    /// Fill pass: per pixel, whether its ray ended fully covered (or crossed no smoke).
    complete: Vec<bool>,
}

impl<'a> CachedTracer<'a> {
    /// Builds the tracer and runs the fill pass.
    pub fn fill(scene: &'a Scene, progress: bool) -> Self {
        Self::fill_from(scene, progress, None)
    }

    /// Builds the tracer, keeps the still-valid records of `previous` (temporal reuse,
    /// when `[cache] temporal`), then runs the fill pass over them.
    pub fn fill_from(scene: &'a Scene, progress: bool, previous: Option<FrameCache>) -> Self {
        let start = Instant::now();
        let path = PathTracer::new(scene);
        let bounds = path.media_box();
        let step = scene
            .media
            .iter()
            .map(|m| m.density.transform().voxel_size().min_element() as f32)
            .fold(f32::INFINITY, f32::min);
        let mut t = CachedTracer {
            scene,
            path,
            cache: VolumeCache::default(),
            settings: scene.settings.cache.clone(),
            bounds,
            step: if step.is_finite() { step } else { 1.0 },
            lookups: AtomicU64::new(0),
            uncovered: AtomicU64::new(0),
            stats: CacheStats::default(),
            surface: None,
            index_base: 0,
            kept_depths: Vec::new(),
            lattice: None,
            memo: None,
            dropped_spheres: Vec::new(),
            complete: Vec::new(),
        };
        let mut prev_memo = None;
        let mut prev_surface = None;
        let mut surface_dropped_scene = 0;
        let sequence = previous.is_some() && t.settings.temporal;
        if let Some(mut prev) = previous
            && t.settings.temporal
        {
            prev_memo = prev.memo.take();
            let same_scene = prev.signature == scene_signature(scene);
            match prev.surface.take() {
                Some(sf) if same_scene => prev_surface = Some(sf),
                Some(sf) => surface_dropped_scene = sf.len(),
                None => {}
            }
            t.reuse(prev, same_scene);
        }
        if bounds.is_some() {
            t.run_fill(progress);
        }
        if sequence && t.settings.temporal_lattice {
            t.build_memo(prev_memo);
        }
        if t.settings.lattice
            && let Some((lo, hi)) = bounds
        {
            t.lattice = Lattice::new(lo, hi, t.step);
        }
        let surface = super::surface_cache::SurfaceTracer::fill_with(
            scene,
            progress,
            (t.settings.surface_smoke && bounds.is_some()).then_some(&t as &dyn SmokeSegments),
            prev_surface,
        );
        t.surface = surface;
        if let Some(s) = &mut t.surface {
            s.stats.dropped_scene = surface_dropped_scene;
        }
        t.stats.surface = t.surface.as_ref().map(|s| s.stats.clone());
        t.stats.records = t.cache.records.len();
        t.stats.new_records = t.stats.records - t.stats.kept;
        t.stats.fill_seconds = start.elapsed().as_secs_f64();
        t
    }

    /// `[t_e, t_s]`: the part of `(0, t_max)` inside the media's bounding box.
    fn medium_span(&self, o: Vec3, d: Vec3, t_max: f32) -> Option<(f32, f32)> {
        let (lo, hi) = self.bounds?;
        let (t0, t1) = crate::ray::box_span(o, Vec3::ONE / d, lo, hi, 0.0, t_max);
        (t0 < t1).then_some((t0, t1))
    }

    /// Optical depth of all media along `[0, t]` (t clipped to the media box), by the
    /// midpoint rule at one point per voxel.
    fn tau(&self, o: Vec3, d: Vec3, t: f32) -> (f32, f32) {
        let Some((a, b)) = self.medium_span(o, d, t) else {
            return (0.0, t.min(1e30));
        };
        let mut tau = 0.0;
        for m in &self.scene.media {
            tau += luminance(m.optical_depth(o, d, a, b, 1.0));
        }
        (tau, if t.is_finite() { t } else { b })
    }

    /// Voxel-step profile of `[t_e, t_s]` starting at offset `u` ∈ [0, 1) of a step, and
    /// the transmittance through the whole span.
    fn profile(&self, o: Vec3, d: Vec3, te: f32, ts: f32, u: f32) -> (Vec<ProfilePoint>, Vec3) {
        let mut pts = Vec::with_capacity(((ts - te) / self.step) as usize + 2);
        let tr = self.profile_each(o, d, (te, ts), u, self.step, |p| pts.push(p));
        (pts, tr)
    }

    /// [`profile`](Self::profile)'s steps (of length `h`) handed to `f` in order instead of
    /// collected; returns the span's transmittance.
    fn profile_each(
        &self,
        o: Vec3,
        d: Vec3,
        (te, ts): (f32, f32),
        u: f32,
        h: f32,
        mut f: impl FnMut(ProfilePoint),
    ) -> Vec3 {
        let mut tr = Vec3::ONE;
        let mut t0 = te;
        let mut t1 = (te + u * h).min(ts);
        if t1 <= t0 {
            t1 = (te + h).min(ts);
        }
        loop {
            let dt = t1 - t0;
            if dt > 0.0 {
                let t = 0.5 * (t0 + t1);
                let x = o + d * t;
                let (mut st, mut ss, mut em) = (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
                for m in &self.scene.media {
                    let c = m.coefficients(x);
                    st += c.sigma_a + c.sigma_s;
                    ss += c.sigma_s;
                    em += c.emission;
                }
                // Grey extinction (smoke usually is): one exponential, not three.
                let step_tr = if st.x == st.y && st.y == st.z {
                    Vec3::splat((-st.x * dt).exp())
                } else {
                    (-st * dt).exp()
                };
                let integral = Vec3::select(
                    st.cmpgt(Vec3::splat(1e-6)),
                    (Vec3::ONE - step_tr) / st,
                    Vec3::splat(dt),
                );
                f(ProfilePoint {
                    x,
                    t,
                    dt,
                    tr: tr * integral,
                    sigma_s: ss,
                    emission: em,
                });
                tr *= step_tr;
            }
            if t1 >= ts {
                break;
            }
            t0 = t1;
            t1 = (t1 + h).min(ts);
        }
        tr
    }

    /// The records' interpolated E_4π at x (through the memo of a sequence frame,
    /// `cache::memo`); `None` where no zone covers x.
    fn records_at(&self, x: Vec3) -> Option<Vec3> {
        match &self.memo {
            Some(m) => m
                .interpolate(x, &self.cache)
                .unwrap_or_else(|()| self.cache.interpolate(x)),
            None => self.cache.interpolate(x),
        }
    }

    /// Interpolated E_4π at x, counting lookups (0 where uncovered).
    fn irradiance_at(&self, x: Vec3) -> Vec3 {
        self.lookups.fetch_add(1, Ordering::Relaxed);
        match self.records_at(x) {
            Some(e) => e,
            None => {
                self.uncovered.fetch_add(1, Ordering::Relaxed);
                Vec3::ZERO
            }
        }
    }

    /// `∫ T σ_s E/(4π)` over a profile, from each point's interpolation sums
    /// `(Σ w_R, Σ w_R E_R)` (0 where no zone covers the point).
    fn estimate(pts: &[ProfilePoint], sums: &[(f32, Vec3)]) -> Vec3 {
        pts.iter()
            .zip(sums)
            .filter(|(p, s)| p.sigma_s != Vec3::ZERO && s.0 > 0.0)
            .map(|(p, s)| p.tr * p.sigma_s * (s.1 / s.0) / (4.0 * PI))
            .sum()
    }

    /// Extends a profile's interpolation sums with the records of `chords` (records new
    /// since the sums were last extended): a record adds terms only at the points of its
    /// chord through its bounding sphere and box, which hold its whole zone on the ray.
    fn extend_sums(
        &self,
        pts: &[ProfilePoint],
        sums: &mut [(f32, Vec3)],
        chords: &[(u32, f32, f32)],
    ) {
        for &(i, a, b) in chords {
            let start = pts.partition_point(|p| p.t < a);
            for (p, s) in pts[start..].iter().zip(&mut sums[start..]) {
                if p.t > b {
                    break;
                }
                if p.sigma_s != Vec3::ZERO {
                    self.cache.accumulate(i as usize, p.x, s);
                }
            }
        }
    }

    fn run_fill(&mut self, progress: bool) {
        let cam = &self.scene.camera;
        let (w, h) = (cam.width, cam.height);
        let levels = coarse_to_fine_levels(w, h);
        let total: usize = levels.iter().map(Vec::len).sum();
        let bar = if progress {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} filling cache [{bar:40}] {percent:>3}% rays {pos}/{len} · {msg} · ETA {eta}")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            b
        } else {
            indicatif::ProgressBar::hidden()
        };
        let seed = self.scene.settings.seed;
        self.complete = vec![false; w as usize * h as usize];
        let last = levels.len() - 1;
        for (n, level) in levels.into_iter().enumerate() {
            let level = if n == last && self.settings.fill_skip_covered {
                let before = level.len();
                let kept: Vec<(u32, u32)> = level
                    .into_iter()
                    .filter(|&(i, j)| !self.neighbours_complete(i, j))
                    .collect();
                self.stats.fill_rays_skipped += before - kept.len();
                bar.inc((before - kept.len()) as u64);
                kept
            } else {
                level
            };
            for chunk in level.chunks(512) {
                self.fill_chunk(chunk, seed);
                bar.inc(chunk.len() as u64);
                bar.set_message(format!("{} records", self.cache.records.len()));
                self.stats.fill_rays += chunk.len();
            }
        }
        bar.finish_and_clear();
    }

    /// Whether the already-filled neighbours of a finest-level pixel `(i, j)` (the
    /// pixels of the spacing-2 level next to it: left/right, above/below, or the four
    /// diagonals) all ended fully covered: then its own ray, between theirs, is taken as
    /// covered and the fill skips it (`[cache] fill_skip_covered`).
    fn neighbours_complete(&self, i: u32, j: u32) -> bool {
        let (w, h) = (
            self.scene.camera.width as i64,
            self.scene.camera.height as i64,
        );
        let (i, j) = (i as i64, j as i64);
        let offsets: &[(i64, i64)] = match (i % 2, j % 2) {
            (1, 0) => &[(-1, 0), (1, 0)],
            (0, 1) => &[(0, -1), (0, 1)],
            _ => &[(-1, -1), (1, -1), (-1, 1), (1, 1)],
        };
        let mut seen = 0;
        for &(di, dj) in offsets {
            let (x, y) = (i + di, j + dj);
            if x < 0 || y < 0 || x >= w || y >= h {
                continue;
            }
            if !self.complete[(y * w + x) as usize] {
                return false;
            }
            seen += 1;
        }
        seen >= 2
    }

    fn fill_chunk(&mut self, chunk: &[(u32, u32)], seed: u64) {
        let cam = &self.scene.camera;
        let s = self.settings.clone();
        struct RayState {
            o: Vec3,
            d: Vec3,
            pixel: u64,
            pts: Vec<ProfilePoint>,
            /// The ray's whole `∫ T σ_s` (luminance), the scale of the coverage test.
            scattering: f32,
            prev: Option<f32>,
            active: bool,
            /// Coverage by the first `seen` records (records are only added).
            covered: Vec<(f32, f32)>,
            seen: usize,
            /// Interpolation sums `(Σ w, Σ w E)` of the first `seen` records at each
            /// profile point: the estimate is extended with the new records only.
            sums: Vec<(f32, Vec3)>,
        }
        struct Proposal {
            ray: usize,
            positions: Vec<Vec3>,
            estimate: f32,
            /// The ray counts as complete for the finest level's skip: fully covered,
            /// or converged at once in a seeded frame.
            full: bool,
            covered: Vec<(f32, f32)>,
            sums: Option<Vec<(f32, Vec3)>>,
        }
        let mut rays: Vec<RayState> = chunk
            .par_iter()
            .filter_map(|&(i, j)| {
                let o = cam.position;
                let d = cam.direction(i as f32 + 0.5, j as f32 + 0.5);
                let t_max = self
                    .scene
                    .surfaces
                    .closest_hit(o, d, 0.0, f32::INFINITY)
                    .map_or(f32::INFINITY, |h| h.t);
                let (te, ts) = self.medium_span(o, d, t_max)?;
                let (pts, _) = self.profile(o, d, te, ts, 0.5);
                let scattering: f32 = pts.iter().map(|p| luminance(p.tr * p.sigma_s)).sum();
                pts.iter()
                    .any(|p| p.sigma_s != Vec3::ZERO)
                    .then_some(RayState {
                        o,
                        d,
                        pixel: j as u64 * cam.width as u64 + i as u64,
                        scattering,
                        prev: None,
                        active: true,
                        sums: vec![(0.0, Vec3::ZERO); pts.len()],
                        covered: Vec::new(),
                        seen: 0,
                        pts,
                    })
            })
            .collect();
        for &(i, j) in chunk {
            self.complete[j as usize * cam.width as usize + i as usize] = true;
        }
        for r in &rays {
            self.complete[r.pixel as usize] = false;
        }
        // Temporal reuse: a ray of a seeded frame whose uncovered parts hold at most
        // `variability` of its `∫ T σ_s` is taken as converged (see the module doc).
        let seeded = self.stats.kept > 0;
        for it in 0..s.max_iterations {
            let n_records = self.cache.records.len();
            let done = |ray, full, covered| Proposal {
                ray,
                positions: Vec::new(),
                estimate: 0.0,
                full,
                covered,
                sums: None,
            };
            let proposals: Vec<Proposal> = rays
                .par_iter()
                .enumerate()
                .filter(|(_, r)| r.active)
                .map(|(k, r)| {
                    let (te, ts) = (
                        r.pts[0].t - 0.5 * r.pts[0].dt,
                        r.pts.last().map_or(0.0, |p| p.t + 0.5 * p.dt),
                    );
                    let chords = self.cache.chords_from(r.o, r.d, te, ts, r.seen);
                    let covered =
                        self.cache
                            .cover_chords(r.o, r.d, s.bisections, &chords, r.covered.clone());
                    let uncovered = coverage::complement(&covered, te, ts);
                    if uncovered.is_empty() {
                        return done(k, true, covered);
                    }
                    // Importance: T σ_s over profile points in uncovered parts. Computed
                    // before the estimate: a ray with no scattering left uncovered is done
                    // whatever the estimate says, and needs no interpolation.
                    let in_unc = |t: f32| uncovered.iter().any(|&(a, b)| t >= a && t <= b);
                    let weights: Vec<f32> = r
                        .pts
                        .iter()
                        .map(|p| {
                            if in_unc(p.t) {
                                luminance(p.tr * p.sigma_s)
                            } else {
                                0.0
                            }
                        })
                        .collect();
                    let total: f32 = weights.iter().sum();
                    if total <= 0.0 {
                        return done(k, true, covered);
                    }
                    // Whether the uncovered parts hold at most `variability` of the ray's
                    // whole `∫ T σ_s`.
                    let mostly_covered = total <= s.variability * r.scattering;
                    if seeded && r.prev.is_none() && mostly_covered {
                        // Complete for the finest level's skip too: a ray between two
                        // such rays would be taken as converged at once as well.
                        return done(k, true, covered);
                    }
                    let mut sums = r.sums.clone();
                    self.extend_sums(&r.pts, &mut sums, &chords);
                    let est = luminance(Self::estimate(&r.pts, &sums));
                    // Converged: a stable estimate, and uncovered parts (counted as 0 in the
                    // estimate) holding at most `variability` of the ray's scattering. A
                    // stable estimate alone stopped rays whose uncovered parts one record
                    // at a time barely moved (light inside the smoke 25 % dark with one
                    // record per step).
                    let converged = mostly_covered
                        && r.prev
                            .is_some_and(|p| (est - p).abs() <= s.variability * est.abs());
                    if converged {
                        return done(k, false, covered);
                    }
                    let mut rng = Rng::for_sample(seed ^ 0x000F_111C_AC4E, r.pixel, it as u64);
                    let mut out = Vec::with_capacity(s.records_per_step);
                    for _ in 0..s.records_per_step {
                        let mut u = rng.uniform() * total;
                        let mut idx = weights.len() - 1;
                        for (n, wgt) in weights.iter().enumerate() {
                            if u < *wgt {
                                idx = n;
                                break;
                            }
                            u -= wgt;
                        }
                        let p = r.pts[idx];
                        let t = p.t + (rng.uniform() - 0.5) * p.dt;
                        out.push(r.o + r.d * t);
                    }
                    Proposal {
                        ray: k,
                        positions: out,
                        estimate: est,
                        full: false,
                        covered,
                        sums: Some(sums),
                    }
                })
                .collect();
            let mut positions = Vec::new();
            for p in proposals {
                let r = &mut rays[p.ray];
                r.covered = p.covered;
                r.seen = n_records;
                if let Some(sums) = p.sums {
                    r.sums = sums;
                }
                if p.positions.is_empty() {
                    r.active = false;
                    if p.full {
                        self.complete[r.pixel as usize] = true;
                    }
                } else {
                    // The estimate with the records before this iteration's (the
                    // cache has not changed since the proposals were made).
                    r.prev = Some(p.estimate);
                    positions.extend_from_slice(&p.positions);
                }
            }
            if positions.is_empty() {
                break;
            }
            let room = s.max_records.saturating_sub(self.cache.records.len());
            if positions.len() > room {
                self.stats.rejected += positions.len() - room;
                positions.truncate(room);
            }
            let base = self.index_base + self.cache.records.len() as u64;
            let new: Vec<VolumeRecord> = positions
                .par_iter()
                .enumerate()
                .map(|(n, &x)| self.create_record(x, seed, base + n as u64))
                .collect();
            self.cache.extend(new);
            if self.cache.records.len() >= s.max_records {
                break;
            }
        }
    }

    /// Length of the media box along `o + t d` from `o` (0 when outside).
    fn exit_distance(&self, o: Vec3, d: Vec3) -> f32 {
        self.medium_span(o, d, f32::INFINITY)
            .map_or(0.0, |(_, b)| b)
    }

    /// Computes one record at `x`: its estimate, equivalent sources and zone.
    pub fn create_record(&self, x: Vec3, seed: u64, index: u64) -> VolumeRecord {
        let scene = self.scene;
        let s = &self.settings;
        let mut rng = Rng::for_sample(seed ^ 0x05EC_04D5, u64::MAX - 7, index);
        let mut e = Vec3::ZERO;
        // (a) Delta lights, with their exact transmittance (also when shaping the zone:
        // self-shadowing of smoke varies at voxel scale, which average extinction misses).
        let with_direct = s.direct == DirectLight::Records;
        let direct = |p: Vec3, rng: &mut Rng| {
            if with_direct {
                self.direct(p, rng)
            } else {
                Vec3::ZERO
            }
        };
        e += direct(x, &mut rng);
        let (scattered, srcs) = self.incident(x, &mut rng, true);
        e += scattered;
        // Initial axes: distance to surfaces along each axis, capped by max_radius and by
        // half the distance to every point or spot light (a zone never reaches a light,
        // so 1/d² varies by at most 4× across it).
        let mut cap = s.max_radius_voxels * self.step;
        for light in &scene.lights.lights {
            if let Some(position) = light.position() {
                cap = cap.min(0.5 * (position - x).length());
            }
        }
        // A light within two maximal radii is what shortened the cap.
        let near_light = cap < s.max_radius_voxels * self.step;
        let mut initial = [cap; zone::AXES];
        for (k, len) in initial.iter_mut().enumerate() {
            if let Some(h) = scene
                .surfaces
                .closest_hit(x, zone::AXIS_DIRECTIONS[k], 0.0, cap)
            {
                *len = h.t.max(0.25 * self.step).min(cap);
            }
        }
        if s.max_optical_radius.is_finite() {
            for (k, len) in initial.iter_mut().enumerate() {
                *len = self.optical_reach(x, zone::AXIS_DIRECTIONS[k], s.max_optical_radius, *len);
            }
        }
        let set = SourceSet::new(x, &srcs);
        let e_at = |p: Vec3| {
            let mut r = Rng::new(index);
            direct(p, &mut r) + set.irradiance(p)
        };
        let analytic = |k: usize| set.gradient_along(zone::AXIS_DIRECTIONS[k]);
        // Near a point or spot light E really curves (1/d² of the light's first
        // scatterings): there the second-order fit is kept (tests: light inside the smoke).
        let gradient: Option<&dyn Fn(usize) -> Vec3> = match s.gradients {
            Gradients::Analytic if !near_light => Some(&analytic),
            _ => None,
        };
        VolumeRecord::shape(
            x,
            e,
            e_at,
            gradient,
            initial,
            s.threshold,
            s.max_halvings,
            s.zone,
        )
    }

    /// `[cache] source_extinction = "local"`: mean σ_t over `x + t d`, t within half a
    /// voxel of the record (midpoint rule, 4 points).
    fn local_kappa(&self, x: Vec3, d: Vec3) -> f32 {
        let h = 0.5 * self.step;
        (0..4)
            .map(|i| self.sigma_t(x + d * (h * ((i as f32 + 0.5) / 2.0 - 1.0))))
            .sum::<f32>()
            / 4.0
    }

    /// The Monte Carlo estimate of E_4π at `x` from `directions` stratified reference
    /// paths (all light but the delta lights' direct part when `direct = "exact"`), and,
    /// with `sources`, each path's equivalent point source (METHOD.md §3).
    fn incident(&self, x: Vec3, rng: &mut Rng, sources: bool) -> (Vec3, Vec<Source>) {
        let s = &self.settings;
        let mut e = Vec3::ZERO;
        let mut srcs: Vec<Source> = Vec::new();
        let near_limit = NEAR_SOURCE_VOXELS * self.step;
        let local = s.source_extinction == SourceExtinction::Local;
        // Stratified directions, one reference path each.
        // Stratified: `rows` bands of u2, each cut into its own number of cells of u1 (the
        // last band may hold fewer); each sample weighs 4π/(rows·cells in its band), so
        // the weights sum to 4π and the estimate stays unbiased for any N.
        let n = s.directions.max(1);
        let side = (n as f32).sqrt().ceil() as usize;
        let rows = n.div_ceil(side);
        for k in 0..n {
            let (a, b) = (k % side, k / side);
            let cells = side.min(n - b * side);
            let weight = 4.0 * PI / (rows * cells) as f32;
            let u1 = ((a as f32) + rng.uniform()) / cells as f32;
            let u2 = ((b as f32 + rng.uniform()) / rows as f32).min(0.999_999);
            let w = uniform_sphere(u1, u2);
            let (l, first, _) = self
                .path
                .radiance_ex(x, w, rng, false, true, Prior::VOLUME_VERTEX);
            if !l.is_finite() || l == Vec3::ZERO {
                continue;
            }
            let ek = l * weight;
            e += ek;
            if !sources {
                continue;
            }
            match first.vertex {
                Some(v) if (v - x).length() < near_limit => {
                    srcs.push(Source::Constant { irradiance: ek })
                }
                Some(v) => {
                    let dist = (v - x).length();
                    let kappa = if local {
                        self.local_kappa(x, w)
                    } else {
                        let (tau, _) = self.tau(x, w, dist);
                        tau / dist.max(1e-6)
                    };
                    srcs.push(Source::near(x, v, ek, kappa));
                }
                None => {
                    let kappa = if local {
                        self.local_kappa(x, w)
                    } else {
                        let len = self.exit_distance(x, w);
                        let (tau, _) = self.tau(x, w, len);
                        tau / len.max(1e-6)
                    };
                    srcs.push(Source::Distant {
                        direction: w,
                        irradiance: ek,
                        kappa,
                    });
                }
            }
        }
        (e, srcs)
    }

    /// Distance along `x + t d`, at most `cap`, at which the optical depth (luminance,
    /// all media; midpoint rule at quarter-voxel steps) reaches `tau_max`; at least a
    /// quarter voxel.
    fn optical_reach(&self, x: Vec3, d: Vec3, tau_max: f32, cap: f32) -> f32 {
        let h = 0.25 * self.step;
        let mut tau = 0.0;
        let mut t = 0.0;
        while t < cap {
            let dt = h.min(cap - t);
            let st = self.sigma_t(x + d * (t + 0.5 * dt));
            if tau + st * dt >= tau_max {
                let reach = t + (tau_max - tau) / st.max(1e-12);
                return reach.max(h);
            }
            tau += st * dt;
            t += dt;
        }
        cap
    }

    /// Irradiance E_4π at `p` from the point, spot and delta-sun lights, with exact
    /// (voxel-step quadrature) transmittance and surface occlusion.
    fn direct(&self, p: Vec3, rng: &mut Rng) -> Vec3 {
        self.direct_from(p, rng, |_| true)
    }

    /// [`direct`](Self::direct) from the delta lights `which` accepts.
    fn direct_from(&self, p: Vec3, rng: &mut Rng, which: impl Fn(&Light) -> bool) -> Vec3 {
        (self.scene.lights.lights.iter())
            .filter(|l| l.is_delta() && which(l))
            .map(|l| self.direct_of(l, p, rng))
            .sum()
    }

    /// One delta light's direct E at `p`: `L/pdf · e^{−τ}` (0 when a surface occludes it).
    fn direct_of(&self, light: &Light, p: Vec3, rng: &mut Rng) -> Vec3 {
        let scene = self.scene;
        let Some(ls) = light.sample(p, &scene.surfaces, rng) else {
            return Vec3::ZERO;
        };
        let t_occ = if ls.dist.is_finite() {
            ls.dist * (1.0 - 1e-4)
        } else {
            f32::INFINITY
        };
        if scene.surfaces.occluded(p, ls.wi, 0.0, t_occ) {
            return Vec3::ZERO;
        }
        let (tau, _) = self.tau(p, ls.wi, ls.dist);
        ls.li * ((-tau).exp() / ls.pdf)
    }

    /// E_4π at `p`: interpolated from the records, plus the exact direct light when the
    /// records hold indirect light only. Through the lattice, point and spot lights give
    /// `Σ_l L_l(p)/pdf · V̄_l e^{−κ̄_l r}`: their exact falloff and distance r at `p`
    /// (`Light::sample`) with the trilinear blends of the corners' visibility V and mean
    /// extinction κ toward them.
    fn lookup(&self, p: Vec3, rng: &mut Rng) -> Vec3 {
        if let Some(lattice) = &self.lattice
            && let Some(s) = lattice.sample(p, &|x, index| self.corner_value(x, index))
        {
            return self.lattice_value(&s, p, rng);
        }
        let e = self.irradiance_at(p);
        if self.settings.direct == DirectLight::Exact {
            e + self.direct(p, rng)
        } else {
            e
        }
    }

    /// [`lookup`](Self::lookup)'s value at `p` from its lattice blend `s`.
    fn lattice_value(&self, s: &LatticeSample, p: Vec3, rng: &mut Rng) -> Vec3 {
        let mut near = Vec3::ZERO;
        if self.settings.direct == DirectLight::Exact {
            let points = (self.scene.lights.lights.iter()).filter(|l| l.position().is_some());
            for (k, light) in points.enumerate() {
                if k >= POINT_LIGHTS {
                    near += self.direct_of(light, p, rng);
                } else if s.points[k].x > 0.0
                    && let Some(ls) = light.sample(p, &self.scene.surfaces, rng)
                {
                    let [visibility, kappa] = s.points[k].to_array();
                    near += ls.li * (visibility * (-kappa * ls.dist).exp() / ls.pdf);
                }
            }
        }
        s.direct + s.indirect.unwrap_or(Vec3::ZERO) + near
    }

    /// [`lookup`](Self::lookup) where records cover `p` (some lattice corner around it
    /// covered, or a zone holding it without the lattice); `None` elsewhere.
    fn lookup_covered(&self, p: Vec3, rng: &mut Rng) -> Option<Vec3> {
        if let Some(lattice) = &self.lattice {
            let s = lattice.sample(p, &|x, index| self.corner_value(x, index))?;
            s.indirect?;
            return Some(self.lattice_value(&s, p, rng));
        }
        self.records_at(p)?;
        Some(self.lookup(p, rng))
    }

    /// A lattice corner's value (`cache::lattice`): the records' indirect E_4π (counted as
    /// a lookup) and, with `direct = "exact"`, the exact direct light of the delta suns
    /// and, toward the first point and spot lights, the visibility and the mean
    /// extinction `κ = τ/r` (σ_t at the light itself); r and 1/r² are applied per sample.
    fn corner_value(&self, x: Vec3, index: u64) -> CornerValue {
        self.lookups.fetch_add(1, Ordering::Relaxed);
        let indirect = self.records_at(x);
        if indirect.is_none() {
            self.uncovered.fetch_add(1, Ordering::Relaxed);
        }
        let mut points = [Vec2::ZERO; POINT_LIGHTS];
        let direct = if self.settings.direct == DirectLight::Exact {
            let scene = self.scene;
            let point_lights = (scene.lights.lights.iter())
                .filter_map(Light::position)
                .take(POINT_LIGHTS);
            for (slot, c) in points.iter_mut().zip(point_lights) {
                let v = c - x;
                let dist = v.length();
                let kappa = if dist > 1e-6 * self.step {
                    let wi = v / dist;
                    if scene.surfaces.occluded(x, wi, 0.0, dist * (1.0 - 1e-4)) {
                        continue;
                    }
                    self.tau(x, wi, dist).0 / dist
                } else {
                    self.sigma_t(x)
                };
                *slot = Vec2::new(1.0, kappa);
            }
            let mut rng = Rng::for_sample(self.scene.settings.seed ^ 0x1A77_1CE5, index, 0);
            self.direct_from(x, &mut rng, |l| matches!(l, Light::Sun { .. }))
        } else {
            Vec3::ZERO
        };
        CornerValue {
            direct,
            indirect,
            points,
        }
    }

    /// Optical depth (RGB) over `[t0, t1]` of the ray, one point per voxel.
    fn tau_between(&self, o: Vec3, d: Vec3, t0: f32, t1: f32) -> (Vec3, f32) {
        let mut tau = Vec3::ZERO;
        if t1 > t0 {
            for m in &self.scene.media {
                tau += m.optical_depth(o, d, t0, t1, 1.0);
            }
        }
        (tau, t1 - t0)
    }

    /// σ_t (luminance, all media) at `x`.
    fn sigma_t(&self, x: Vec3) -> f32 {
        self.scene
            .media
            .iter()
            .map(|m| {
                let c = m.coefficients(x);
                luminance(c.sigma_a + c.sigma_s)
            })
            .sum()
    }

    /// Optical depth along each axis of `r`'s zone in this frame (Simpson's rule on σ_t at
    /// the centre, midpoint and end).
    fn axis_depths(&self, r: &VolumeRecord) -> [f32; zone::AXES] {
        let s0 = self.sigma_t(r.position);
        std::array::from_fn(|k| {
            let (dir, l) = (zone::AXIS_DIRECTIONS[k], r.lengths[k]);
            let mid = self.sigma_t(r.position + dir * (0.5 * l));
            let end = self.sigma_t(r.position + dir * l);
            l * (s0 + 4.0 * mid + end) / 6.0
        })
    }

    /// Whether some point of `r`'s zone (centre, axis ends) projects into the image.
    fn in_view(&self, r: &VolumeRecord) -> bool {
        let cam = &self.scene.camera;
        let (w, h) = (cam.width as f32, cam.height as f32);
        std::iter::once(r.position)
            .chain((0..zone::AXES).map(|k| r.position + zone::AXIS_DIRECTIONS[k] * r.lengths[k]))
            .any(|p| cam.project(p).is_some_and(|(x, y)| x <= w && y <= h))
    }

    /// The validation pass of temporal reuse (module doc): keeps the valid records of
    /// `prev` as this frame's initial cache.
    /// `same_scene`: `prev`'s signature is this scene's ([`scene_signature`]).
    fn reuse(&mut self, prev: FrameCache, same_scene: bool) {
        self.index_base = prev.next_index;
        if !same_scene {
            self.stats.dropped_scene = prev.cache.records.len();
            return;
        }
        let tol = self.settings.temporal_tolerance;
        // 0 keep, 1 smoke, 2 view.
        let verdict: Vec<u8> = prev
            .cache
            .records
            .par_iter()
            .zip(prev.depths.par_iter())
            .map(|(r, old)| {
                if !self.in_view(r) {
                    return 2;
                }
                let new = self.axis_depths(r);
                let change: f32 = new.iter().zip(old).map(|(a, b)| (a - b).abs()).sum();
                let scale: f32 = old.iter().sum::<f32>() + zone::AXES as f32 * CLEAR_TAU;
                if change <= tol * scale { 0 } else { 1 }
            })
            .collect();
        let mut kept = Vec::new();
        for ((r, d), v) in prev.cache.records.into_iter().zip(prev.depths).zip(verdict) {
            match v {
                0 => {
                    kept.push(r);
                    self.kept_depths.push(d);
                }
                1 => {
                    self.stats.dropped_smoke += 1;
                    self.dropped_spheres.push((r.position, r.max_length));
                }
                _ => {
                    self.stats.dropped_view += 1;
                    self.dropped_spheres.push((r.position, r.max_length));
                }
            }
        }
        self.stats.kept = kept.len();
        self.cache.extend(kept);
    }

    /// Temporal reuse, after the fill: the records' memo over the first medium's
    /// voxel centres, seeded with `previous`'s values except within the bounding spheres
    /// of the records dropped by the validation pass and of those the fill created (the
    /// only points whose interpolated irradiance can differ; every previous value is
    /// dropped when the scene signature changed, since then no record was kept).
    fn build_memo(&mut self, previous: Option<RecordMemo>) {
        let Some(mut memo) = self
            .scene
            .media
            .first()
            .and_then(|m| RecordMemo::new(&m.density))
        else {
            return;
        };
        if let Some(prev) = previous
            && self.stats.dropped_scene == 0
        {
            let mut changed = std::mem::take(&mut self.dropped_spheres);
            changed.extend(
                self.cache.records[self.stats.kept..]
                    .iter()
                    .map(|r| (r.position, r.max_length)),
            );
            self.stats.lattice_carried = memo.carry(prev, &changed);
        }
        self.memo = Some(memo);
    }

    /// The records for the next frame: the kept ones with their creation-frame depths,
    /// the new ones with this frame's.
    pub fn into_frame_cache(mut self) -> FrameCache {
        let mut depths = self.kept_depths.clone();
        let fresh: Vec<[f32; zone::AXES]> = self.cache.records[depths.len()..]
            .par_iter()
            .map(|r| self.axis_depths(r))
            .collect();
        depths.extend(fresh);
        FrameCache {
            surface: self.surface.take().map(|s| s.into_frame()),
            next_index: self.index_base + self.cache.records.len() as u64,
            signature: scene_signature(self.scene),
            depths,
            memo: self.memo.take(),
            cache: self.cache,
        }
    }

    /// Final figures (lookups counted during the render).
    pub fn finish_stats(&self) -> CacheStats {
        let mut s = self.stats.clone();
        s.lookups = self.lookups.load(Ordering::Relaxed);
        s.uncovered_lookups = self.uncovered.load(Ordering::Relaxed);
        if let Some(m) = &self.memo {
            s.lattice_computed = m.computed() - s.lattice_carried;
        }
        s
    }
}

impl super::Integrator for CachedTracer<'_> {
    /// Radiance along a camera ray.
    fn radiance(&self, o: Vec3, d: Vec3, rng: &mut Rng, _want_tr: bool) -> (Vec3, FirstHit, f32) {
        let scene = self.scene;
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
        let mut l = Vec3::ZERO;
        let mut tr = Vec3::ONE;
        if let Some((te, ts)) = self.medium_span(o, d, t_max) {
            let (pts, span_tr) = self.profile(o, d, te, ts, rng.uniform());
            tr = span_tr;
            for p in &pts {
                l += p.tr * p.emission;
            }
            match self.settings.integration {
                Integration::Voxel => {
                    for p in &pts {
                        if p.sigma_s != Vec3::ZERO {
                            l += p.tr * p.sigma_s * self.lookup(p.x, rng) / (4.0 * PI);
                        }
                    }
                }
                Integration::Trapezoid => {
                    let covered = self.cache.covered(o, d, te, ts, self.settings.bisections);
                    for (a, b) in covered {
                        let ctrl: Vec<(f32, Vec3)> = [a, 0.5 * (a + b), b]
                            .iter()
                            .map(|&t| {
                                let x = o + d * t;
                                let (tau, _) = self.tau_between(o, d, te, t);
                                let ss: Vec3 =
                                    scene.media.iter().map(|m| m.coefficients(x).sigma_s).sum();
                                (t, (-tau).exp() * ss * self.lookup(x, rng) / (4.0 * PI))
                            })
                            .collect();
                        l += coverage::trapezoid(&ctrl);
                    }
                }
            }
        }
        match hit {
            Some(h) => {
                let cached = self.surface.as_ref().and_then(|s| s.shade(&h, d, rng));
                let ls = cached.unwrap_or_else(|| {
                    let start = h.position - d * surface_epsilon(h.position);
                    self.path.radiance(start, d, rng, false).0
                });
                l += tr * ls;
            }
            None => {
                for light in &scene.lights.lights {
                    l += tr * light.escaped_radiance(d);
                }
            }
        }
        (l, first, tr.element_sum() / 3.0)
    }

    /// The cache's figures, the record positions and the records for the next frame.
    fn finish(self: Box<Self>) -> super::MethodReport {
        super::MethodReport {
            cache: Some(self.finish_stats()),
            record_positions: self.cache.records.iter().map(|r| r.position).collect(),
            surface_record_positions: (self.surface.as_ref())
                .map(|s| s.cache.records.iter().map(|r| r.position).collect())
                .unwrap_or_default(),
            next_frame: Some(self.into_frame_cache()),
        }
    }
}

/// Share of a segment's `∫ T σ_s` that may lie outside the records' zones for the volume
/// cache to take the segment (the uncovered part counts no in-scattered light).
const SEGMENT_UNCOVERED_SHARE: f32 = 0.05;

/// Profile step of a surface record's segment, in voxels: each record averages thousands
/// of rays, so 3-voxel steps (random offset per ray) lose nothing measurable. Corridor
/// room, 128×96, 4096 + 2048 samples at 1024 spp against the 2 × 65536-spp reference:
/// 2.14 % net at 1 voxel (25.7–31.4 s), 2.09 % at 2, 2.14 % at 3 (20.7–21.1 s); mean ratio
/// 1.0006 / 1.0002 / 1.0003.
const RECORD_SEGMENT_STEP_VOXELS: f32 = 3.0;

impl SmokeSegments for CachedTracer<'_> {
    /// The render pass's integral on a surface record's ray: a profile of
    /// [`RECORD_SEGMENT_STEP_VOXELS`]-voxel steps,
    /// `Σ_steps ∫T (σ_s E/4π + ε)` with E from the records (through the lattice) and the
    /// span's transmittance; `None` when more than [`SEGMENT_UNCOVERED_SHARE`] of the
    /// segment's `∫ T σ_s` (luminance) is outside every zone.
    fn segment(&self, o: Vec3, d: Vec3, t_max: f32, rng: &mut Rng) -> Option<SegmentSmoke> {
        let Some((te, ts)) = self.medium_span(o, d, t_max) else {
            return Some(SegmentSmoke {
                light: Vec3::ZERO,
                transmittance: Vec3::ONE,
                centroid: 0.0,
            });
        };
        let (mut l, mut all, mut missing) = (Vec3::ZERO, 0.0f32, 0.0f32);
        let (mut t_sum, mut w_sum) = (0.0f32, 0.0f32);
        let u = rng.uniform();
        let h = self.step * RECORD_SEGMENT_STEP_VOXELS;
        let tr = self.profile_each(o, d, (te, ts), u, h, |p| {
            let mut step = p.tr * p.emission;
            if p.sigma_s != Vec3::ZERO {
                let w = luminance(p.tr * p.sigma_s);
                all += w;
                match self.lookup_covered(p.x, rng) {
                    Some(e) => step += p.tr * p.sigma_s * e / (4.0 * PI),
                    None => missing += w,
                }
            }
            l += step;
            let ws = luminance(step);
            t_sum += ws * p.t;
            w_sum += ws;
        });
        (missing <= SEGMENT_UNCOVERED_SHARE * all).then_some(SegmentSmoke {
            light: l,
            transmittance: tr,
            centroid: if w_sum > 0.0 { t_sum / w_sum } else { 0.0 },
        })
    }
}
