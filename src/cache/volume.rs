//! `method = "cached"` over one scene: the thesis' volume irradiance cache (METHOD.md §3),
//! built by its fill pass ([`CachedVolume::fill_from`]) and read by the render pass.
//! Where each part of the method lives: the fill (Algorithm 1) in `fill`, record
//! creation in `create`, lookups in `lookup`, the integral along a ray in `estimate`,
//! temporal reuse in `temporal`; the surface cache in `surface`.
//!
//! In isotropic media records store the scalar irradiance E_4π; in anisotropic
//! (Henyey–Greenstein) media the view-weighted irradiance Ẽ of the light scattered
//! toward the camera ([`super::view_phase`]).

use super::frame::{FrameCache, scene_signature};
use super::lattice::Lattice;
use super::memo::RecordMemo;
use super::surface::{CachedSurfaces, SmokeSegments};
use super::view_phase::ViewPhase;
use super::{VolumeCache, zone};
use crate::sampling::Rng;
use crate::scene::{CacheSettings, Scene};
use crate::surface::{Hit, luminance};
use crate::transport::{PathTracer, surface_epsilon};
use glam::Vec3;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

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
    pub surface: Option<super::SurfaceStats>,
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
    /// Temporal reuse: irradiance-lattice values carried from the previous frame (the
    /// records' memo; in a frame given its records whole, the render lattice's corners).
    pub lattice_carried: usize,
    /// Temporal reuse: irradiance-lattice values computed in this frame (and still valid
    /// at its end; the same two lattices).
    pub lattice_computed: usize,
}

/// The cached method's volume part over one scene, after its fill pass: the records,
/// their lattice and memo, and the surface cache (`[cache] surfaces`).
/// Optical depth of a voxel, in mean free paths, above which the cache's marches and
/// its lattice's sun light resolve the inside of voxels (`CachedVolume::deep_voxels`).
/// On the bundled plume at σ_t = 10 /m per unit density (0.56 at most) they would cost
/// 1.5× the render for an error change within the seeds' spread; at 120 /m (6.8) one
/// reading per voxel reads its single scattering 3.7 % high.
pub const DEEP_VOXEL: f32 = 1.0;

pub struct CachedVolume<'a> {
    pub(super) scene: &'a Scene,
    pub(super) path: PathTracer<'a>,
    pub cache: VolumeCache,
    pub settings: CacheSettings,
    pub(super) bounds: Option<(Vec3, Vec3)>,
    /// World step of the voxel-resolution marches.
    pub(super) step: f32,
    /// Some voxel is more than [`DEEP_VOXEL`] mean free paths deep (by the majorants):
    /// the marches then cut deep voxels into finer steps (`Steps::Dense`) and lattice
    /// cells whose corners' sun depths disagree march the sun's nearby path per sample
    /// (`cache::lattice::SUN_SPREAD_LIMIT`). Thinner smoke keeps one reading per voxel
    /// and the corners' blends, whose errors there are below the cache's own.
    pub(super) deep_voxels: bool,
    /// How many of the scene's delta suns the lattice corners hold as `V T` and τ̂: the
    /// first `cache::lattice::SUN_LIGHTS` with [`deep_voxels`](Self::deep_voxels), none
    /// otherwise (their E is then in the corners' direct light).
    pub(super) lattice_suns: usize,
    pub(super) lookups: AtomicU64,
    pub(super) uncovered: AtomicU64,
    pub stats: CacheStats,
    /// The surface cache (`[cache] surfaces`), if any.
    pub surface: Option<CachedSurfaces<'a>>,
    /// Temporal reuse: stream index of record 0 (after earlier frames' records).
    pub(super) index_base: u64,
    /// Temporal reuse: creation-frame axis depths of the kept records (a prefix of `cache`).
    pub(super) kept_depths: Vec<[f32; zone::AXES]>,
    /// The render pass's lattice of E values (`[cache] lattice`), built after the fill.
    pub(super) lattice: Option<std::sync::Arc<Lattice>>,
    /// Temporal reuse: the records' irradiance memoised at voxel centres and carried
    /// from frame to frame (`cache::memo`, `[cache] temporal_lattice`).
    pub(super) memo: Option<RecordMemo>,
    /// Temporal reuse: bounding spheres of the previous frame's dropped records.
    pub(super) dropped_spheres: Vec<(Vec3, f32)>,
    /// Fill pass: per pixel, whether its ray ended fully covered (or crossed no smoke).
    pub(super) complete: Vec<bool>,
    /// Anisotropic media: the camera and phase functions of the view-weighted
    /// irradiance the records hold (`None`: isotropic, records hold E_4π).
    pub(super) phase: Option<ViewPhase>,
    /// Whether any medium's extinction differs between channels (the delta lights'
    /// transmittance is then computed per channel).
    pub(super) chromatic: bool,
    /// Whether any medium has an emission grid with a positive scale.
    pub(super) emissive: bool,
    /// How many point and spot lights' `(V, κ)` the render lattice's corners hold
    /// (`CachedVolume::lattice_point_lights`, at most as many as the scene has).
    pub(super) lattice_points: usize,
    /// Each direction of a record's estimate draws from its own random stream
    /// (`cache::lifespan`, whose paired estimates of one record at two frames share their
    /// paths until the smoke makes them differ).
    pub(super) paired_streams: bool,
    /// With paired streams, each fill record's per-direction contributions
    /// (`RecordEstimate::per_direction`), in record order.
    pub(super) per_direction: Vec<Vec<f32>>,
    /// The records were given whole ([`FrameCache::fixed`]).
    pub(super) from_fixed: bool,
    /// With records given whole, the fingerprint of the frame's smoke, lights and
    /// settings (`cache::lifespan`), handed on with the lattice.
    pub(super) fixed_fingerprint: Option<u64>,
}

impl<'a> CachedVolume<'a> {
    /// Builds the tracer and runs the fill pass.
    pub fn fill(scene: &'a Scene, progress: bool) -> Self {
        Self::fill_from(scene, progress, None)
    }

    /// Builds the tracer, keeps the still-valid records of `previous` (temporal reuse,
    /// when `[cache] temporal`), then runs the fill pass over them.
    pub fn fill_from(scene: &'a Scene, progress: bool, previous: Option<FrameCache>) -> Self {
        let start = Instant::now();
        let mut t = Self::unfilled(scene);
        let bounds = t.bounds;
        // Records given whole (`FrameCache::fixed`, the temporal cache's records at this
        // frame's time): no validation and no fill.
        let previous = match previous {
            Some(mut prev) if prev.fixed => {
                t.index_base = prev.next_index;
                t.stats.kept = prev.cache.records.len();
                t.from_fixed = true;
                // No records' memo: it pays where part of the records carry over to the
                // next frame (temporal reuse). A fixed frame's records are either the
                // frame before's, and then so is its render lattice when the smoke is too
                // (carried below), or all moved in time (moving smoke), where a memo built
                // from nothing would add a second interpolation (voxel centres, then the
                // lattice's corners) to every corner.
                // The render lattice: carried when the frame before had these records and
                // this very smoke, lights and settings (`FrameCache::fixed_after`); its
                // corner values are pure functions of them.
                t.lattice = prev.lattice.take();
                t.stats.lattice_carried = t.lattice.as_ref().map_or(0, |l| l.computed());
                t.fixed_fingerprint = prev.fingerprint;
                t.cache = prev.cache;
                t.finish_fill(progress, None, 0, start);
                return t;
            }
            other => other,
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
        t.finish_fill(progress, prev_surface, surface_dropped_scene, start);
        t
    }

    /// After the volume fill: the render lattice, the surface cache (seeded with
    /// `prev_surface`'s records) and the figures.
    fn finish_fill(
        &mut self,
        progress: bool,
        prev_surface: Option<super::SurfaceFrame>,
        surface_dropped_scene: usize,
        start: Instant,
    ) {
        let scene = self.scene;
        if self.settings.lattice
            && self.lattice.is_none()
            && let Some((lo, hi)) = self.bounds
        {
            self.lattice = Lattice::new(lo, hi, self.step).map(std::sync::Arc::new);
        }
        let surface = CachedSurfaces::fill_with(
            scene,
            progress,
            (self.settings.surface_smoke && self.bounds.is_some())
                .then_some(&*self as &dyn SmokeSegments),
            prev_surface,
        );
        self.surface = surface;
        if let Some(s) = &mut self.surface {
            s.stats.dropped_scene = surface_dropped_scene;
        }
        self.stats.surface = self.surface.as_ref().map(|s| s.stats.clone());
        self.stats.records = self.cache.records.len();
        self.stats.new_records = self.stats.records - self.stats.kept;
        self.stats.fill_seconds = start.elapsed().as_secs_f64();
    }

    /// The method over `scene` with no record yet: the tracer, the media's box and voxel
    /// step (the state the fill starts from, and what creating records at given points
    /// needs).
    pub(super) fn unfilled(scene: &'a Scene) -> Self {
        let path = PathTracer::new(scene);
        let bounds = path.media_box();
        let step = scene
            .media
            .iter()
            .map(|m| m.density.transform().voxel_size().min_element() as f32)
            .fold(f32::INFINITY, f32::min);
        let deep_voxels = (scene.media.iter()).any(|m| {
            let voxel = m.density.transform().voxel_size().min_element() as f32;
            m.majorants().max_majorant() * voxel > DEEP_VOXEL
        });
        let chromatic = (scene.media.iter())
            .any(|m| m.sigma_t_scale.min_element() != m.sigma_t_scale.max_element());
        let point_lights = (scene.lights.lights.iter())
            .filter(|l| l.position().is_some())
            .count();
        CachedVolume {
            scene,
            path,
            cache: VolumeCache::default(),
            settings: scene.settings.cache.clone(),
            bounds,
            step: if step.is_finite() { step } else { 1.0 },
            deep_voxels,
            lattice_suns: if deep_voxels {
                let suns = scene.lights.lights.iter();
                suns.filter(|l| matches!(l, crate::scene::Light::Sun { .. }) && l.is_delta())
                    .count()
                    .min(super::lattice::SUN_LIGHTS)
            } else {
                0
            },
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
            phase: ViewPhase::new(&scene.media, scene.camera.position),
            chromatic,
            lattice_points: if chromatic {
                0
            } else {
                point_lights.min(super::lattice::POINT_LIGHTS)
            },
            emissive: (scene.media.iter()).any(|m| {
                m.emission
                    .as_ref()
                    .is_some_and(|e| e.scale.max_element() > 0.0)
            }),
            paired_streams: false,
            per_direction: Vec::new(),
            from_fixed: false,
            fixed_fingerprint: None,
        }
    }

    /// `[t_e, t_s]`: the part of `(0, t_max)` inside the media's bounding box.
    pub fn medium_span(&self, o: Vec3, d: Vec3, t_max: f32) -> Option<(f32, f32)> {
        let (lo, hi) = self.bounds?;
        let (t0, t1) = crate::ray::box_span(o, Vec3::ONE / d, lo, hi, 0.0, t_max);
        (t0 < t1).then_some((t0, t1))
    }

    /// Length of the media box along `o + t d` from `o` (0 when outside).
    pub(super) fn exit_distance(&self, o: Vec3, d: Vec3) -> f32 {
        self.medium_span(o, d, f32::INFINITY)
            .map_or(0.0, |(_, b)| b)
    }

    /// σ_t (luminance, all media) at `x`.
    pub(super) fn sigma_t(&self, x: Vec3) -> f32 {
        luminance(crate::medium::march::coefficients_at(&self.scene.media, x).0)
    }

    /// Final figures (lookups counted during the render).
    pub fn finish_stats(&self) -> CacheStats {
        let mut s = self.stats.clone();
        s.lookups = self.lookups.load(Ordering::Relaxed);
        s.uncovered_lookups = self.uncovered.load(Ordering::Relaxed);
        if let Some(m) = &self.memo {
            s.lattice_computed = m.computed() - s.lattice_carried;
        } else if self.from_fixed
            && let Some(l) = &self.lattice
        {
            s.lattice_computed = l.computed() - s.lattice_carried;
        }
        s
    }

    /// Radiance leaving the camera ray's surface hit `h` toward the camera: from the
    /// surface cache where its records cover the hit; where they do not, ARIC's one
    /// record path ([`CachedSurfaces::shade_uncovered`]); else one path of the reference
    /// path tracer.
    pub fn shade_surface(&self, h: &Hit, d: Vec3, rng: &mut Rng) -> Vec3 {
        let cached = self.surface.as_ref().and_then(|s| {
            s.shade(h, d, rng).or_else(|| {
                let smoke = (self.settings.surface_smoke && self.bounds.is_some())
                    .then_some(self as &dyn SmokeSegments);
                s.shade_uncovered(h, d, smoke, rng)
            })
        });
        cached.unwrap_or_else(|| {
            let start = h.position - d * surface_epsilon(h.position);
            self.path.radiance(start, d, rng, false).0
        })
    }

    /// `4π p(x; wi → ω_o)` in anisotropic media ([`ViewPhase::weight`]); `None` in
    /// isotropic ones (the factor is 1).
    #[inline]
    pub(super) fn phase_weight(&self, x: Vec3, wi: Vec3) -> Option<f32> {
        (self.phase.as_ref()).map(|v| v.weight(&self.scene.media, x, wi))
    }

    /// The scene the cache was filled over.
    pub fn scene(&self) -> &'a Scene {
        self.scene
    }
}
