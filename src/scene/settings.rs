//! How to render: the method, samples, seeds, bounce limits, march steps, threads and
//! AOV layers, with their defaults and limits.

use serde::Deserialize;

/// Which AOV layers to write beside the beauty image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AovKind {
    /// Distance along the camera ray to the first surface (∞ when none).
    Depth,
    /// Transmittance of the media along the camera ray up to the first surface.
    Transmittance,
    /// Lambert albedo of the first surface.
    Albedo,
    /// Shading normal of the first surface.
    Normal,
}

/// How to render.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RenderSettings {
    pub method: Method,
    pub spp: u32,
    /// Samples in pixels that straddle a geometric edge (0 = `spp` everywhere):
    /// `integrator::is_edge_pixel`.
    pub edge_spp: u32,
    pub seed: u64,
    /// Cycles-style limits: a limit of N allows N+1 scattering vertices of that kind.
    pub max_bounces: u32,
    pub volume_bounces: u32,
    pub surface_bounces: u32,
    pub threads: Option<usize>,
    /// `method = "single"`: camera-ray march step, voxels.
    pub step_voxels: f32,
    /// `method = "single"`: shadow-ray march step, voxels.
    pub shadow_step_voxels: f32,
    /// Settings of the cached method.
    pub cache: super::CacheSettings,
    /// Denoise the beauty with Open Image Denoise (`crate::denoise`); the undenoised
    /// image is written beside it.
    pub denoise: bool,
    /// `[render] target_error`: render in rounds until the estimated relative error of
    /// the smoke pixels is at most this (`integrator::target`); `None` renders `spp`.
    pub target_error: Option<f32>,
    /// `[render] max_spp`: the most samples per pixel a `target_error` render takes.
    pub max_spp: u32,
    /// `method = "auto"`: `integrator::target` chooses the method (then `method` is the
    /// one chosen; before the choice it is the path tracer).
    pub auto_method: bool,
}

/// `[render] method` as a scene file or `--method` names it: a method, or `"auto"`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum MethodSpec {
    Path,
    Single,
    Cached,
    /// Chosen per scene by pilot renders (`integrator::target`).
    Auto,
}

/// Default `render.max_spp`: the cap of a `target_error` render.
pub const DEFAULT_MAX_SPP: u32 = 4096;

/// The target a `method = "auto"` render uses when `target_error` is not given.
pub const DEFAULT_AUTO_TARGET: f32 = 0.02;

/// Smallest and largest accepted `target_error` (a relative error).
pub const TARGET_ERROR_RANGE: (f32, f32) = (0.001, 0.5);

/// Samples per pixel of a `target_error` render's first round (half in each
/// half-buffer), so the smallest accepted `max_spp`.
pub const FIRST_ROUND_SPP: u32 = 8;

/// Checks a `target_error` value: finite, within [`TARGET_ERROR_RANGE`]; the message
/// names `key`.
pub fn check_target_error(key: &str, t: f32) -> Result<(), String> {
    let (lo, hi) = TARGET_ERROR_RANGE;
    if !t.is_finite() || !(lo..=hi).contains(&t) {
        return Err(format!(
            "{key} must be a relative error within [{lo}, {hi}] (got {t}; 0.02 is 2 %)"
        ));
    }
    Ok(())
}

/// Checks a `max_spp` value: even (half the samples go to each half-buffer) and within
/// [`FIRST_ROUND_SPP`, 1000000]; the message names `key`.
pub fn check_max_spp(key: &str, n: u32) -> Result<(), String> {
    if !(FIRST_ROUND_SPP..=1_000_000).contains(&n) || !n.is_multiple_of(2) {
        return Err(format!(
            "{key} must be an even number of samples per pixel within [{FIRST_ROUND_SPP}, 1000000] (got {n}): half go to each of the two half-buffers the error is estimated from"
        ));
    }
    Ok(())
}

/// Rendering method.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Unbiased volumetric path tracing (the reference).
    #[default]
    Path,
    /// Single-scattering preview by ray marching (no multiple scattering), see
    /// `integrator::single`.
    Single,
    /// The thesis' volume irradiance cache (`cache::CachedVolume`, settings in `[cache]`).
    Cached,
}

/// Default march step of `method = "single"` along camera rays, in voxels.
pub const DEFAULT_STEP_VOXELS: f32 = 1.0;

/// Smallest march step of `method = "single"`, in voxels: ten samples per voxel already
/// resolve the trilinear density; finer steps only cost time.
pub const MIN_STEP_VOXELS: f32 = 0.1;

/// Largest accepted worker-thread count (`render.threads`, `--threads`).
pub const MAX_THREADS: usize = 1024;

/// Checks a requested worker-thread count: within `[1, MAX_THREADS]`; the message names `key`.
pub fn check_threads(key: &str, threads: usize) -> Result<(), String> {
    if !(1..=MAX_THREADS).contains(&threads) {
        return Err(format!(
            "{key} must be within [1, {MAX_THREADS}] (got {threads})"
        ));
    }
    Ok(())
}

/// The worker threads a render uses for a requested count: at most 4 per available core
/// (more only adds scheduling and per-thread memory; the image does not depend on it).
pub fn capped_threads(threads: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    threads.clamp(1, 4 * cores)
}

/// A warning when [`capped_threads`] lowers the requested count, naming `key`.
pub fn threads_warning(key: &str, threads: usize) -> Option<String> {
    let used = capped_threads(threads);
    (used < threads).then(|| {
        format!("{key} = {threads} is more than 4 per available core: using {used} threads")
    })
}

/// The AOVs a `[render] aovs` list names (unknown names left out: [`super::Scene::build`]
/// refuses them), or the default depth and transmittance when there is no list.
pub fn named_aovs(names: Option<&[String]>) -> Vec<AovKind> {
    let Some(names) = names else {
        return vec![AovKind::Depth, AovKind::Transmittance];
    };
    names
        .iter()
        .filter_map(|n| match n.as_str() {
            "depth" => Some(AovKind::Depth),
            "transmittance" => Some(AovKind::Transmittance),
            "albedo" => Some(AovKind::Albedo),
            "normal" => Some(AovKind::Normal),
            _ => None,
        })
        .collect()
}
