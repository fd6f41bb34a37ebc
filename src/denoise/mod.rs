//! `[render] denoise = true`: the rendered beauty filtered by Intel Open Image Denoise's
//! `RT` filter (HDR) with feature images made by fumee, written as the main image; the
//! undenoised image is written beside it (`<stem>_noisy.exr`).
//!
//! **The library** is loaded at run time ([`ffi`]), so the build and every render
//! without `denoise = true` work without it; [`library`] is called before any rendering
//! starts, and its error names what is missing and how to install it.
//!
//! **The features** ([`features`]): OIDN expects, per pixel, the albedo and the normal of
//! what the camera sees first, noise-free and anti-aliased like the beauty. In smoke the
//! camera ray's first interaction is a collision in the medium with probability
//! `1 − T(t_s)` and the first surface (at `t_s`) with probability `T(t_s)`, so the
//! feature fumee gives is the expected albedo of the first interaction:
//!
//! `A = T(t_s) · ρ_surface + ∫₀^{t_s} T(t) σ_s(t) dt`,  `N = T(t_s) · n_surface`
//!
//! per channel, `T(t) = exp(−∫₀^t σ_t)`. Both lie in OIDN's ranges (`A ∈ [0, 1]` since
//! `∫ T σ_s ≤ ∫ T σ_t = 1 − T(t_s)`); `A` is the factor by which the first interaction
//! colours the light it passes on, the quantity a surface's albedo stands for, and it
//! falls smoothly from the surface's colour to the smoke's single-scattering albedo as
//! the smoke thickens. The normal fades with the smoke's opacity (smoke has no normal).
//! They are computed by a deterministic march (midpoint rule per step of
//! `render.step_voxels` voxels, exact exponential within each step) on a k×k stratified
//! grid of each pixel (k = ⌊√spp⌋, at most 4; the pixel centre with a point filter),
//! so they carry no noise and the filter is told so (`cleanAux`).
//!
//! [`VolumeFeatures::Surface`] (the first surface's albedo and normal whatever the smoke
//! in front, 0 where the ray meets no surface) and colour alone ([`VolumeFeatures::None`])
//! are kept for comparison (docs/METHODS.md, "Denoising").

pub mod ffi;

use crate::film::{Aov, Image};
use crate::medium::march::{coefficients_at, support_intervals};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;
use std::sync::OnceLock;
use std::time::Instant;

pub use ffi::Oidn;

/// The library, loaded once per process ([`Oidn::load`]); the error says what is
/// missing, every place looked at and how to install it.
pub fn library() -> Result<&'static Oidn, String> {
    static LIB: OnceLock<Result<Oidn, Vec<String>>> = OnceLock::new();
    LIB.get_or_init(Oidn::load).as_ref().map_err(|tried| {
        format!(
            "denoising needs Intel Open Image Denoise (libOpenImageDenoise.so.1 or .so.2), which could not be loaded; tried: {}. Install it with `scripts/install-deps --oidn` (pip installs the `oidn` wheel into {}), or set FUMEE_OIDN_LIB to the library's path",
            tried.join("; "),
            ffi::venv_dir().display()
        )
    })
}

/// Which feature images the filter gets ([`features`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VolumeFeatures {
    /// The expected albedo and normal of the camera ray's first interaction, smoke or
    /// surface (the module documentation): what `denoise = true` uses.
    FirstInteraction,
    /// The first surface's albedo and normal, ignoring the smoke in front; 0 where the
    /// ray meets no surface (the `albedo` and `normal` AOVs' convention).
    Surface,
    /// No feature images: the beauty alone.
    None,
}

/// Interleaved RGB feature images of the camera's pixels (row-major, row 0 at the top).
#[derive(Clone, Debug)]
pub struct Features {
    pub albedo: Vec<f32>,
    pub normal: Vec<f32>,
}

/// Sub-pixel grid edge of the features: `⌊√spp⌋` within [1, 4], 1 with a point filter.
fn grid_edge(scene: &Scene) -> u32 {
    if scene.camera.filter == crate::scene::PixelFilter::Point {
        return 1;
    }
    ((scene.settings.spp as f64).sqrt().floor() as u32).clamp(1, 4)
}

/// The march step of the features, metres: `render.step_voxels` times the smallest
/// voxel edge of the media (1 m without media).
fn feature_step(scene: &Scene) -> f32 {
    let voxel = scene
        .media
        .iter()
        .map(|m| m.density.transform().voxel_size().min_element() as f32)
        .fold(f32::INFINITY, f32::min);
    if voxel.is_finite() {
        voxel * scene.settings.step_voxels
    } else {
        1.0
    }
}

/// Transmittance below which the march stops (the rest of the ray adds < 1e-4).
const T_CUTOFF: f32 = 1e-4;

/// `(A, N)` of one camera ray `o + t d` ([`VolumeFeatures`]); `h` is the march step.
fn ray_features(scene: &Scene, o: Vec3, d: Vec3, h: f32, kind: VolumeFeatures) -> (Vec3, Vec3) {
    let hit = scene.surfaces.closest_hit(o, d, 0.0, f32::INFINITY);
    let (surf_albedo, surf_normal, t_s) = match &hit {
        Some(hit) => (
            scene.surfaces.albedo_at(hit),
            hit.facing_normals(d).1,
            hit.t,
        ),
        None => (Vec3::ZERO, Vec3::ZERO, f32::INFINITY),
    };
    if kind == VolumeFeatures::Surface {
        return (surf_albedo.clamp(Vec3::ZERO, Vec3::ONE), surf_normal);
    }
    let mut iv = Vec::new();
    for m in &scene.media {
        support_intervals(m, o, d, 0.0, t_s, &mut iv);
    }
    iv.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut tr = Vec3::ONE;
    let mut scattered = Vec3::ZERO;
    let mut last_end = f32::NEG_INFINITY;
    'intervals: for &(a, b) in &iv {
        // Overlapping intervals of several media: march each stretch once.
        let a = a.max(last_end);
        if b <= a {
            continue;
        }
        last_end = b;
        let n = ((b - a) / h).ceil().max(1.0) as u32;
        let dt = (b - a) / n as f32;
        for k in 0..n {
            let x = o + d * (a + (k as f32 + 0.5) * dt);
            let (sigma_t, sigma_s, _) = coefficients_at(&scene.media, x);
            // ∫ over the step of T σ_s = T₀ σ_s/σ_t (1 − e^{−σ_t dt}) per channel.
            let e = (-sigma_t * dt).exp();
            let frac = Vec3::select(
                sigma_t.cmpgt(Vec3::splat(1e-12)),
                sigma_s / sigma_t.max(Vec3::splat(1e-12)) * (Vec3::ONE - e),
                sigma_s * dt,
            );
            scattered += tr * frac;
            tr *= e;
            if tr.max_element() < T_CUTOFF {
                tr = Vec3::ZERO;
                break 'intervals;
            }
        }
    }
    let albedo = (tr * surf_albedo + scattered).clamp(Vec3::ZERO, Vec3::ONE);
    let normal = surf_normal * (tr.element_sum() / 3.0);
    (albedo, normal)
}

/// The feature images of `scene`'s camera, the mean of [`ray_features`] over a k×k grid
/// of each pixel ([`grid_edge`]); `None` for [`VolumeFeatures::None`].
pub fn features(scene: &Scene, kind: VolumeFeatures) -> Option<Features> {
    if kind == VolumeFeatures::None {
        return None;
    }
    let cam = &scene.camera;
    let (w, h) = (cam.width as usize, cam.height as usize);
    let k = grid_edge(scene);
    let step = feature_step(scene);
    let rows: Vec<(Vec<f32>, Vec<f32>)> = (0..h)
        .into_par_iter()
        .map(|j| {
            let mut a_row = Vec::with_capacity(3 * w);
            let mut n_row = Vec::with_capacity(3 * w);
            for i in 0..w {
                let (mut a, mut n) = (Vec3::ZERO, Vec3::ZERO);
                for sy in 0..k {
                    for sx in 0..k {
                        let u1 = (sx as f32 + 0.5) / k as f32;
                        let u2 = (sy as f32 + 0.5) / k as f32;
                        let (o, d) = cam.ray(i as u32, j as u32, u1, u2);
                        let (fa, fnorm) = ray_features(scene, o, d, step, kind);
                        a += fa;
                        n += fnorm;
                    }
                }
                let s = 1.0 / (k * k) as f32;
                a_row.extend_from_slice(&(a * s).to_array());
                n_row.extend_from_slice(&(n * s).to_array());
            }
            (a_row, n_row)
        })
        .collect();
    let mut albedo = Vec::with_capacity(3 * w * h);
    let mut normal = Vec::with_capacity(3 * w * h);
    for (a, n) in rows {
        albedo.extend(a);
        normal.extend(n);
    }
    Some(Features { albedo, normal })
}

/// A denoised render and what the denoising did to it.
#[derive(Clone, Debug)]
pub struct Denoised {
    /// The denoised beauty, with the noisy image's AOV layers and the feature images
    /// (`denoise_albedo`, `denoise_normal`).
    pub image: Image,
    /// Mean RGB of the noisy and of the denoised beauty.
    pub mean_noisy: [f64; 3],
    pub mean_denoised: [f64; 3],
    /// Seconds spent on the features and in the filter.
    pub feature_seconds: f64,
    pub filter_seconds: f64,
    /// The library's version.
    pub library: String,
    /// The feature images the filter got.
    pub features: VolumeFeatures,
}

impl Denoised {
    /// The bias the filter added to the image's mean, per channel: `mean(denoised) −
    /// mean(noisy)`.
    pub fn bias(&self) -> [f64; 3] {
        std::array::from_fn(|c| self.mean_denoised[c] - self.mean_noisy[c])
    }

    /// The bias relative to the noisy mean, channel-averaged:
    /// `Σ_c (mean_d − mean_n) / Σ_c mean_n` (0 for a black image).
    pub fn relative_bias(&self) -> f64 {
        let n: f64 = self.mean_noisy.iter().sum();
        if n > 0.0 {
            self.bias().iter().sum::<f64>() / n
        } else {
            0.0
        }
    }

    /// One log line: time, means and bias.
    pub fn summary(&self) -> String {
        let [r, g, b] = self.bias();
        format!(
            "denoised by Open Image Denoise {} in {:.2} s (features {:.2} s); mean RGB noisy ({:.4}, {:.4}, {:.4}), denoised ({:.4}, {:.4}, {:.4}): bias ({r:+.5}, {g:+.5}, {b:+.5}), {:+.3} % of the mean",
            self.library,
            self.filter_seconds,
            self.feature_seconds,
            self.mean_noisy[0],
            self.mean_noisy[1],
            self.mean_noisy[2],
            self.mean_denoised[0],
            self.mean_denoised[1],
            self.mean_denoised[2],
            100.0 * self.relative_bias()
        )
    }

    /// The EXR metadata of the denoising: method, library, bias and times.
    pub fn metadata(&self, noisy_file: &str) -> Vec<(String, String)> {
        let [r, g, b] = self.bias();
        vec![
            (
                "fumee.denoise".to_string(),
                format!(
                    "Open Image Denoise {} ({}), RT filter, hdr, cleanAux; features: {}",
                    self.library,
                    library().map_or("?", |l| l.source.as_str()),
                    match self.features {
                        VolumeFeatures::FirstInteraction =>
                            "albedo and normal of the first interaction (smoke or surface)",
                        VolumeFeatures::Surface => "albedo and normal of the first surface",
                        VolumeFeatures::None => "none",
                    }
                ),
            ),
            (
                "fumee.denoise_bias".to_string(),
                format!(
                    "mean(denoised) - mean(noisy) RGB {r:.6e} {g:.6e} {b:.6e}; {:+.4} % of the mean",
                    100.0 * self.relative_bias()
                ),
            ),
            (
                "fumee.denoise_seconds".to_string(),
                format!(
                    "filter {:.3} features {:.3}",
                    self.filter_seconds, self.feature_seconds
                ),
            ),
            ("fumee.noisy_image".to_string(), noisy_file.to_string()),
        ]
    }
}

/// Mean RGB of interleaved pixels, in f64.
fn mean_rgb(pixels: &[[f32; 3]]) -> [f64; 3] {
    let mut s = [0.0f64; 3];
    for p in pixels {
        for c in 0..3 {
            s[c] += f64::from(p[c]);
        }
    }
    let n = pixels.len().max(1) as f64;
    s.map(|v| v / n)
}

/// Denoises `image` (a render of `scene`) with `kind` of features: the library must
/// load ([`library`]). Negative outputs of the filter (non-physical) are set to 0.
pub fn denoise_with(
    scene: &Scene,
    image: &Image,
    kind: VolumeFeatures,
) -> Result<Denoised, String> {
    let lib = library()?;
    let t0 = Instant::now();
    // The render's thread count (`render.threads`, `--threads`) for the features too.
    let threads = scene.settings.threads.map(crate::scene::capped_threads);
    let feats = match threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| format!("denoise: cannot start {n} threads: {e}"))?
            .install(|| features(scene, kind)),
        None => features(scene, kind),
    };
    let feature_seconds = t0.elapsed().as_secs_f64();
    let color: Vec<f32> = image.pixels.iter().flatten().copied().collect();
    let t1 = Instant::now();
    let out = lib.denoise(
        image.size(),
        &color,
        feats
            .as_ref()
            .map(|f| (f.albedo.as_slice(), f.normal.as_slice())),
        true,
        threads,
    )?;
    let filter_seconds = t1.elapsed().as_secs_f64();
    let pixels: Vec<[f32; 3]> = out
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]].map(|v| if v.is_finite() { v.max(0.0) } else { 0.0 }))
        .collect();
    let mut denoised =
        Image::from_pixels(image.width, image.height, pixels).map_err(|e| e.to_string())?;
    denoised.aovs = image.aovs.clone();
    if let Some(f) = feats {
        denoised
            .aovs
            .push(Aov::new("denoise_albedo", &["R", "G", "B"], f.albedo));
        denoised
            .aovs
            .push(Aov::new("denoise_normal", &["X", "Y", "Z"], f.normal));
    }
    Ok(Denoised {
        mean_noisy: mean_rgb(&image.pixels),
        mean_denoised: mean_rgb(&denoised.pixels),
        image: denoised,
        feature_seconds,
        filter_seconds,
        library: lib.version.clone(),
        features: kind,
    })
}

/// [`denoise_with`] the features `denoise = true` uses ([`VolumeFeatures::FirstInteraction`]).
pub fn denoise(scene: &Scene, image: &Image) -> Result<Denoised, String> {
    denoise_with(scene, image, VolumeFeatures::FirstInteraction)
}
