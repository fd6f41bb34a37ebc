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
