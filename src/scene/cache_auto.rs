//! The cached method's settings derived from the scene (`[cache] auto = true`, the
//! default): a short analysis of the smoke, the surfaces around it, the lights and the
//! image ([`analyse`]) and the rules that turn its figures into `[cache]` values
//! ([`derive`]). Every derived value is written to the scene's notes with its reason;
//! a key the scene file writes in `[cache]` keeps its written value.
//!
//! What is measured, from up to [`SMOKE_POINTS`] points of the smoke the image sees
//! (uniform along camera rays through random image positions, on their part inside the
//! media's box before the first surface; σ_t at least 1 % of the largest found):
//! - the mean σ_t over those points and its mean free path `1/σ̄_t`;
//! - the wall fraction: of two rays per point in uniform directions, the fraction that
//!   hits a surface, and the mean distance of those hits (the room's size as the smoke
//!   sees it);
//! - the lamp share: the share of the surface-unoccluded scalar irradiance at the points
//!   (smoke transmittance left out) that comes from point and spot lights and emissive
//!   surfaces rather than from the sun and the sky;
//! - the smallest voxel edge, the surfaces' bounding diagonal, and one pixel's footprint
//!   at the median distance of the camera's first surface hits.
//!
//! The rules ([`derive`]):
//! - **Open smoke** (wall fraction < [`ENCLOSED`]): the default settings, unchanged (they
//!   are the measured best on the sun-lit plume, docs/BENCHMARKS.md).
//! - **Enclosed smoke** (wall fraction ≥ [`ENCLOSED`]): the surfaces hold much of the
//!   light the smoke and the camera receive, so they get the ARIC surface cache
//!   (`surfaces = "aric"`, instead of one path per camera hit) whose record rays take
//!   their smoke from the volume cache (`surface_smoke = true`); that needs volume zones
//!   of at most a quarter of a mean free path and 4 voxels (docs/METHODS.md: wider zones
//!   read several per cent high through the surface records). A zone is also kept under
//!   [`ROOM_FRACTION`] of the room's size: light between walls varies at that scale
//!   however thin the smoke is. Surface records are at most that long too
//!   (`surface_max_radius`, a fraction of the surfaces' diagonal) and at least one pixel's
//!   footprint (`surface_min_radius`): a record smaller than a pixel is never shared.
//! - **Direct light on the walls per pixel** (`surface_pixel_direct = true`) when lamps
//!   light the smoke (lamp share ≥ [`LAMP_LIT`]) and there are at most
//!   [`PIXEL_DIRECT_MAX_LAMPS`] point and spot lights: one shadow ray per lamp and pixel
//!   sample then gets the lamps' 1/r² fall-off and sharp shadows exactly. With more
//!   lamps the shadow rays cost more than they buy: on the suite's corridor (five
//!   lamps) per-pixel lamp light measured the same per-pixel and block errors as the
//!   records' direct light at more time, in a one-lamp room lower ones
//!   (docs/METHODS.md); there the records keep the direct light.
//! - **Paths per record** in enclosed smoke: records see the lamp-lit walls, a wide and
//!   uneven source, and each record is shared by many pixels, so volume records take
//!   [`ENCLOSED_DIRECTIONS`] paths and surface records [`ENCLOSED_SURFACE_DIRECTIONS`].

use super::{CacheSettings, Light, Scene, SurfaceMethod};
use crate::sampling::{Rng, uniform_sphere};
use glam::Vec3;

/// Smoke points the analysis draws (two probe rays each).
pub const SMOKE_POINTS: usize = 2048;
/// Camera rays at most, to find [`SMOKE_POINTS`] smoke points.
const MAX_DRAWS: usize = 32_768;
/// Wall fraction from which the smoke counts as enclosed by surfaces.
pub const ENCLOSED: f32 = 0.5;
/// Lamp share from which smoke counts as lamp-lit ([`SceneAnalysis::lamp_lit`]).
pub const LAMP_LIT: f32 = 0.5;
/// Most point and spot lights for which enclosed lamp-lit smoke samples the walls'
/// direct light per pixel.
pub const PIXEL_DIRECT_MAX_LAMPS: usize = 2;
/// Largest record length in enclosed smoke, as a fraction of the room's size (mean
/// distance from the smoke to the surfaces).
pub const ROOM_FRACTION: f32 = 0.25;
/// Volume zones' optical radius in enclosed smoke, mean free paths.
pub const ENCLOSED_OPTICAL_RADIUS: f32 = 0.25;
/// Volume zones' largest axis in enclosed smoke, voxels.
pub const ENCLOSED_RADIUS_VOXELS: f32 = 4.0;
/// Paths per volume record in enclosed smoke.
pub const ENCLOSED_DIRECTIONS: usize = 256;
/// Hemisphere paths per surface record in enclosed smoke.
pub const ENCLOSED_SURFACE_DIRECTIONS: usize = 1024;

/// The scene's figures the rules read ([`analyse`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SceneAnalysis {
    /// Smoke points found (0: no smoke; nothing is derived).
    pub smoke_points: usize,
    /// Mean σ_t (luminance) over the smoke points, 1/m.
    pub mean_sigma_t: f32,
    /// Fraction of the probe rays from the smoke that hit a surface.
    pub wall_fraction: f32,
    /// Mean distance of those hits, m (`None` when none hit).
    pub room_size: Option<f32>,
    /// Share of the surface-unoccluded irradiance at the smoke points from point and spot
    /// lights and emissive surfaces (the rest: sun and sky).
    pub lamp_share: f32,
    /// Point and spot lights in the scene.
    pub lamps: usize,
    /// Smallest voxel edge of the media, m.
    pub voxel: f32,
    /// Diagonal of the surfaces' bounding box, m (`None` without surfaces).
    pub surface_diagonal: Option<f32>,
    /// One pixel's footprint at the median distance of the camera's first surface hits
    /// (or of the media box's centre when no ray hits), m.
    pub pixel_footprint: f32,
}

impl SceneAnalysis {
    /// Mean free path `1/σ̄_t`, m (∞ in clear air).
    pub fn mean_free_path(&self) -> f32 {
        if self.mean_sigma_t > 0.0 {
            1.0 / self.mean_sigma_t
        } else {
            f32::INFINITY
        }
    }

    /// Whether the surfaces enclose the smoke (wall fraction ≥ [`ENCLOSED`]).
    pub fn enclosed(&self) -> bool {
        self.wall_fraction >= ENCLOSED && self.surface_diagonal.is_some()
    }

    /// Whether lamps light most of the smoke (lamp share ≥ [`LAMP_LIT`]).
    pub fn lamp_lit(&self) -> bool {
        self.lamp_share >= LAMP_LIT
    }
}

/// Luminance of `v`, clamped at 0.
fn lum(v: Vec3) -> f32 {
    crate::photometry::luminance(v).max(0.0)
}

/// Measures the scene's figures (module doc); deterministic (fixed random stream).
pub fn analyse(scene: &Scene) -> SceneAnalysis {
    let media = &scene.media;
    let bounds = media
        .iter()
        .filter_map(|m| m.world_bounds())
        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)));
    let voxel = media
        .iter()
        .map(|m| m.density.transform().voxel_size().min_element() as f32)
        .fold(f32::INFINITY, f32::min);
    let surfaces = &scene.surfaces;
    let surface_diagonal = (!surfaces.is_empty())
        .then(|| surfaces.bounds())
        .flatten()
        .map(|(lo, hi)| (hi - lo).length())
        .filter(|d| *d > 0.0);
    let mut rng = Rng::new(0x5eed_ca11);
    let sigma = |x: Vec3| lum(crate::medium::march::coefficients_at(media, x).0);
    let cam = &scene.camera;
    let mut points: Vec<(Vec3, f32)> = Vec::new();
    if let Some((lo, hi)) = bounds {
        // Points the image sees: along camera rays through uniform random image
        // positions, uniform on the part of the ray inside the media's box and before the
        // first surface.
        let mut draws: Vec<(Vec3, f32)> = Vec::new();
        for _ in 0..MAX_DRAWS {
            let (u, v) = (rng.uniform(), rng.uniform());
            let i = ((u * cam.width as f32) as u32).min(cam.width - 1);
            let j = ((v * cam.height as f32) as u32).min(cam.height - 1);
            let (o, d) = cam.ray(i, j, rng.uniform(), rng.uniform());
            let t_hit = surfaces
                .closest_hit(o, d, 0.0, f32::INFINITY)
                .map_or(f32::INFINITY, |h| h.t);
            let (t0, t1) = crate::ray::box_span(o, Vec3::ONE / d, lo, hi, 0.0, t_hit);
            if t0 < t1 && t1.is_finite() {
                let x = o + d * (t0 + (t1 - t0) * rng.uniform());
                let st = sigma(x);
                if st > 0.0 {
                    draws.push((x, st));
                }
            }
            if draws.len() >= 4 * SMOKE_POINTS {
                break;
            }
        }
        let max = draws.iter().map(|d| d.1).fold(0.0f32, f32::max);
        points = draws
            .into_iter()
            .filter(|d| d.1 >= 0.01 * max)
            .take(SMOKE_POINTS)
            .collect();
    }
    let n = points.len();
    let mean_sigma_t = if n > 0 {
        points.iter().map(|p| p.1).sum::<f32>() / n as f32
    } else {
        0.0
    };
    let (mut rays, mut hits, mut hit_dist) = (0usize, 0usize, 0.0f64);
    let (mut lamp_e, mut all_e) = (0.0f64, 0.0f64);
    for &(x, _) in &points {
        // Two uniform probe rays: walls, the room's size, the sky's and emitters' share.
        for _ in 0..2 {
            let d = uniform_sphere(rng.uniform(), rng.uniform());
            rays += 1;
            let hit = surfaces.closest_hit(x, d, 0.0, f32::INFINITY);
            if let Some(h) = &hit {
                hits += 1;
                hit_dist += h.t as f64;
                let mat = &surfaces.materials()[h.material as usize];
                if mat.is_emissive() && (mat.double_sided || h.front_face) {
                    // E_4π estimate from one uniform direction: 4π L / 2 rays.
                    let e = 2.0 * std::f64::consts::PI * lum(surfaces.emission_at(h)) as f64;
                    lamp_e += e;
                    all_e += e;
                }
            }
            for l in &scene.lights.lights {
                if let (Light::Environment { radiance }, None) = (l, &hit) {
                    all_e += 2.0 * std::f64::consts::PI * lum(*radiance) as f64;
                }
            }
        }
        for l in &scene.lights.lights {
            match *l {
                Light::Sun {
                    to_sun, irradiance, ..
                } => {
                    if !surfaces.occluded(x, to_sun, 0.0, f32::INFINITY) {
                        all_e += lum(irradiance) as f64;
                    }
                }
                Light::Point {
                    position, radius, ..
                }
                | Light::Spot {
                    position, radius, ..
                } => {
                    let v = position - x;
                    let r = v.length();
                    if r > radius && !surfaces.occluded(x, v / r, 0.0, r - radius) {
                        let e = lum(l.intensity_toward(x)) as f64 / (r as f64 * r as f64);
                        lamp_e += e;
                        all_e += e;
                    }
                }
                Light::Environment { .. } | Light::EmissiveSurfaces => {}
            }
        }
    }
    let mut dists: Vec<f32> = Vec::new();
    for a in 0..8 {
        for b in 0..8 {
            let i = ((a as f32 + 0.5) / 8.0 * cam.width as f32) as u32;
            let j = ((b as f32 + 0.5) / 8.0 * cam.height as f32) as u32;
            let (o, d) = cam.ray(i.min(cam.width - 1), j.min(cam.height - 1), 0.5, 0.5);
            if let Some(h) = surfaces.closest_hit(o, d, 0.0, f32::INFINITY) {
                dists.push(h.t);
            }
        }
    }
    dists.sort_by(f32::total_cmp);
    let median = dists.get(dists.len() / 2).copied().unwrap_or_else(|| {
        bounds.map_or(1.0, |(lo, hi)| {
            let (o, _) = cam.ray(cam.width / 2, cam.height / 2, 0.5, 0.5);
            ((lo + hi) * 0.5 - o).length()
        })
    });
    let pixel_footprint = median * 2.0 * (0.5 * cam.fov).tan() / cam.height.max(1) as f32;
    SceneAnalysis {
        smoke_points: n,
        mean_sigma_t,
        wall_fraction: if rays > 0 {
            hits as f32 / rays as f32
        } else {
            0.0
        },
        room_size: (hits > 0).then(|| (hit_dist / hits as f64) as f32),
        lamps: (scene.lights.lights.iter())
            .filter(|l| matches!(l, Light::Point { .. } | Light::Spot { .. }))
            .count(),
        lamp_share: if all_e > 0.0 {
            (lamp_e / all_e) as f32
        } else {
            0.0
        },
        voxel: if voxel.is_finite() { voxel } else { 1.0 },
        surface_diagonal,
        pixel_footprint,
    }
}

/// One derived value: the `[cache]` key, the value as written in a scene file, the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct Derived {
    pub key: &'static str,
    pub value: String,
    pub reason: String,
}

/// Applies the rules (module doc) to `settings` for the figures `a`, leaving the keys in
/// `given` (written in `[cache]`) as they are; returns each derived value with its reason,
/// and each given key that overrode a derived value (reason "given in [cache]").
/// Idempotent: a key it sets gets a value that depends on `a` only.
pub fn derive(a: &SceneAnalysis, settings: &mut CacheSettings, given: &[String]) -> Vec<Derived> {
    let mut out = Vec::new();
    if a.smoke_points == 0 {
        return out;
    }
    let defaults = CacheSettings::default();
    // Every key the rules own starts from the preset's value, so that a second derivation
    // over a changed scene leaves nothing of the first.
    let base = CacheSettings::of_preset(settings.preset);
    let keep = |k: &str| given.iter().any(|g| g == k);
    macro_rules! reset {
        ($($f:ident),*) => {$(if !keep(stringify!($f)) { settings.$f = base.$f; })*};
    }
    reset!(
        surfaces,
        surface_smoke,
        surface_pixel_direct,
        max_optical_radius,
        max_radius_voxels,
        surface_max_radius,
        surface_min_radius,
        directions,
        surface_directions
    );
    let figures = format!(
        "wall fraction {:.2}, lamp share {:.2}, mean free path {:.3} m{}",
        a.wall_fraction,
        a.lamp_share,
        a.mean_free_path(),
        a.room_size
            .map_or(String::new(), |r| format!(", room size {r:.2} m"))
    );
    let mut set = |key: &'static str, value: String, reason: String, apply: &mut dyn FnMut()| {
        if given.iter().any(|g| g == key) {
            out.push(Derived {
                key,
                value,
                reason: "derived value not used: given in [cache]".into(),
            });
        } else {
            apply();
            out.push(Derived { key, value, reason });
        }
    };
    if !a.enclosed() {
        let why = format!(
            "open smoke ({figures}): the preset's surfaces and zones, measured best on open smoke"
        );
        let value = format!("\"{}\"", format!("{:?}", settings.surfaces).to_lowercase());
        set("surfaces", value, why, &mut || {});
        return out;
    }
    let room = a.room_size.unwrap_or(f32::INFINITY);
    let diag = a.surface_diagonal.unwrap_or(1.0);
    let s = &mut *settings;
    set(
        "surfaces",
        "\"aric\"".into(),
        format!(
            "enclosed smoke ({figures}): the surfaces' light is cached by ARIC records instead of a path per camera hit"
        ),
        &mut || s.surfaces = SurfaceMethod::Aric,
    );
    set(
        "surface_smoke",
        "true".into(),
        "enclosed smoke: surface records take the smoke along their rays from the volume cache"
            .into(),
        &mut || s.surface_smoke = true,
    );
    let pd = a.lamp_lit() && a.lamps <= PIXEL_DIRECT_MAX_LAMPS;
    set(
        "surface_pixel_direct",
        pd.to_string(),
        if pd {
            format!(
                "lamp share {:.2}, {} lamp(s): the lamps' direct light on the surfaces (1/r², sharp shadows) is sampled per pixel",
                a.lamp_share, a.lamps
            )
        } else if a.lamp_lit() {
            format!(
                "{} lamps (more than {PIXEL_DIRECT_MAX_LAMPS}): a shadow ray per lamp and pixel sample costs more than the records' direct light and buys no lower error",
                a.lamps
            )
        } else {
            format!(
                "lamp share {:.2}: sun and sky light the smoke, the records hold the direct light",
                a.lamp_share
            )
        },
        &mut || s.surface_pixel_direct = pd,
    );
    set(
        "max_optical_radius",
        format!("{ENCLOSED_OPTICAL_RADIUS}"),
        format!(
            "surface_smoke reads the volume zones: at most {ENCLOSED_OPTICAL_RADIUS} mean free path ({:.3} m)",
            ENCLOSED_OPTICAL_RADIUS * a.mean_free_path()
        ),
        &mut || s.max_optical_radius = ENCLOSED_OPTICAL_RADIUS,
    );
    // The zones' length cap in voxels: 4 voxels, or less where the room is small.
    let room_voxels = ROOM_FRACTION * room / a.voxel;
    let voxels = ENCLOSED_RADIUS_VOXELS.min(room_voxels).max(1.0);
    set(
        "max_radius_voxels",
        format!("{voxels:.3}"),
        format!(
            "volume zones at most {voxels:.2} voxels ({:.3} m): the smaller of {ENCLOSED_RADIUS_VOXELS} voxels and {ROOM_FRACTION} of the room's size",
            voxels * a.voxel
        ),
        &mut || s.max_radius_voxels = voxels,
    );
    let max_r = (ROOM_FRACTION * room / diag).clamp(defaults.surface_min_radius, 1.0);
    let max_r = max_r.min(defaults.surface_max_radius);
    set(
        "surface_max_radius",
        format!("{max_r:.5}"),
        format!(
            "surface records at most {:.3} m: {ROOM_FRACTION} of the room's size, as a fraction of the surfaces' diagonal ({diag:.2} m), at most the default {}",
            max_r * diag,
            defaults.surface_max_radius
        ),
        &mut || s.surface_max_radius = max_r,
    );
    let given_max = if given.iter().any(|g| g == "surface_max_radius") {
        s.surface_max_radius
    } else {
        max_r
    };
    let min_r = (a.pixel_footprint / diag)
        .max(defaults.surface_min_radius)
        .min(given_max);
    set(
        "surface_min_radius",
        format!("{min_r:.5}"),
        format!(
            "surface records at least {:.3} m: one pixel's footprint ({:.3} m) or the default {}, whichever is larger",
            min_r * diag,
            a.pixel_footprint,
            defaults.surface_min_radius
        ),
        &mut || s.surface_min_radius = min_r,
    );
    set(
        "directions",
        ENCLOSED_DIRECTIONS.to_string(),
        "enclosed smoke: volume records see the lit walls, a wide uneven source".into(),
        &mut || s.directions = ENCLOSED_DIRECTIONS,
    );
    set(
        "surface_directions",
        ENCLOSED_SURFACE_DIRECTIONS.to_string(),
        "enclosed smoke: surface records see the lit walls, a wide uneven source".into(),
        &mut || s.surface_directions = ENCLOSED_SURFACE_DIRECTIONS,
    );
    out
}

/// The prefix of the notes the derivation writes.
pub const NOTE_PREFIX: &str = "cache: ";

/// The notes of a derivation: the figures, then one line per derived value.
pub fn notes(a: &SceneAnalysis, derived: &[Derived]) -> Vec<String> {
    if a.smoke_points == 0 {
        return vec![format!(
            "{NOTE_PREFIX}no smoke found: the [cache] settings are not derived"
        )];
    }
    let mut v = vec![format!(
        "{NOTE_PREFIX}scene analysis: {} smoke points, mean σ_t {:.4} /m (mean free path {:.3} m), wall fraction {:.2}{}, lamp share {:.2} ({} lamps), voxel {:.4} m, pixel footprint {:.4} m",
        a.smoke_points,
        a.mean_sigma_t,
        a.mean_free_path(),
        a.wall_fraction,
        a.room_size
            .map_or(String::new(), |r| format!(" (room size {r:.2} m)")),
        a.lamp_share,
        a.lamps,
        a.voxel,
        a.pixel_footprint
    )];
    v.extend(
        derived
            .iter()
            .map(|d| format!("{NOTE_PREFIX}{} = {}: {}", d.key, d.value, d.reason)),
    );
    v
}

impl Scene {
    /// For `method = "cached"` with `[cache] auto = true`: derives the cache settings
    /// from the scene ([`analyse`], [`derive`]), keeping the keys the scene file wrote
    /// ([`Scene::cache_keys`]), and replaces the scene's earlier derivation notes with
    /// the new ones. Idempotent; call again after changing the camera or the method.
    pub fn derive_cache_settings(&mut self) {
        self.notes.retain(|n| !n.starts_with(NOTE_PREFIX));
        if self.settings.method != super::Method::Cached || !self.settings.cache.auto {
            return;
        }
        let a = analyse(self);
        let derived = derive(&a, &mut self.settings.cache, &self.cache_keys);
        self.notes.extend(notes(&a, &derived));
    }
}
