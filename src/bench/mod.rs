//! `fumee bench`: benchmarks that print figures.
//!
//! - [`load()`]: time to load every grid of every file with fumee against OpenVDB's
//!   own read of the same files (`vdb_print -l`, which reads every tree), measured
//!   in the same run; memory of each grid against its sparse content; peak RSS
//!   (`bench/load.rs`).
//! - [`render()`]: path-tracer throughput and time to a relative RMSE against a
//!   high-spp reference rendered in the same run (with a 1/√spp fit); the
//!   single-scattering preview against OpenVDB's `vdb_render` on the same grid,
//!   view and step (`bench/render.rs`).
//! - [`cache()`]: the volume cache against the path tracer at equal error, adaptive
//!   against spherical zones (`bench/cache.rs`).
//! - [`presets()`]: the cached method's default preset against the thesis preset, and
//!   the effect of each choice on which they differ (`bench/presets.rs`).
//! - [`surface()`]: the surface cache (ARIC, MDIC, HMDIC, Hessian) against the path
//!   tracer at equal error, the thesis' table 2.1 (`bench/surface.rs`, its scenes in
//!   `bench/room.rs`).
//! - [`temporal()`]: the cached method's temporal reuse on a sequence (`bench/temporal.rs`),
//!   against a converged reference sequence and Cycles 5.0 (`bench/temporal_baselines.rs`).
//! - [`suite()`]: every fumee method and Cycles 5.0 (with and without OIDN) on nine scene
//!   families at equal error (`bench/suite/`).
//! - [`scale()`]: the same picture from ever finer upsampled copies of one frame:
//!   time per sample against the voxel count, whole run and peak RSS against Cycles 5.0
//!   (`bench/scale.rs`).

mod cache;
mod load;
mod presets;
mod render;
mod room;
mod scale;
pub mod suite;
mod surface;
mod temporal;
pub mod temporal_baselines;

pub use cache::{CacheBench, cache};
pub use load::{BRICK_OVERHEAD, LoadBench, default_load_files, load, peak_rss_bytes, rss_bytes};
pub use presets::{ChoiceScope, PRESET_CHOICES, PresetChoice, PresetsBench, presets};
pub use render::{RenderBench, render};
pub use scale::{ScaleBench, scale, upsample, upsampled_transform};
pub use suite::{SuiteBench, suite};
pub use surface::{SurfaceBench, surface, surface_ladder};
pub use temporal::{TemporalBench, temporal};

use crate::film::Image;
use crate::scene::{Method, Scene};
use crate::volume;
use glam::Vec3;
use std::path::{Path, PathBuf};

/// The benchmarks of `fumee bench`.
#[derive(Clone, Debug, clap::Subcommand)]
pub enum BenchCommand {
    /// Time loading every grid (fumee vs OpenVDB's vdb_print -l), memory per grid, peak RSS.
    Load(LoadBench),
    /// Path-tracer samples/s and time to a relative RMSE; preview vs vdb_render.
    Render(RenderBench),
    /// Volume cache vs path tracer at equal error; adaptive vs spherical zones (records).
    Cache(CacheBench),
    /// The cached method's default preset against the thesis', and each choice they differ on.
    Presets(PresetsBench),
    /// Surface cache (ARIC, MDIC, HMDIC, Hessian) vs path tracer at equal error: the
    /// thesis' table 2.1.
    Surface(SurfaceBench),
    /// Temporal reuse of the cached method: a Mantaflow sequence with a moving camera,
    /// independent frames vs reuse (time, records rebuilt, flicker).
    Temporal(TemporalBench),
    /// Every fumee method and Cycles 5.0 (with and without OIDN) on nine scene families
    /// against a reference made in the same run: equal-error speed ratios.
    Suite(SuiteBench),
    /// The plume from 2×, 4×, 8× upsampled copies of one frame (same image): fumee's time
    /// per sample against the voxel count, whole run and peak RSS against Cycles 5.0.
    Scale(ScaleBench),
}

/// Runs the benchmark `which` (its figures go to stdout).
pub fn run(which: &BenchCommand) -> Result<(), BenchError> {
    match which {
        BenchCommand::Load(o) => load(o),
        BenchCommand::Render(o) => render(o),
        BenchCommand::Cache(o) => cache(o),
        BenchCommand::Presets(o) => presets(o),
        BenchCommand::Surface(o) => surface(o),
        BenchCommand::Temporal(o) => temporal(o),
        BenchCommand::Suite(o) => suite(o),
        BenchCommand::Scale(o) => scale(o),
    }
}

/// Why a benchmark cannot run (bad input: exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{0}")]
    Input(String),
}

impl From<volume::LoadError> for BenchError {
    fn from(e: volume::LoadError) -> Self {
        BenchError::Input(e.to_string())
    }
}

impl From<crate::scene::SceneError> for BenchError {
    fn from(e: crate::scene::SceneError) -> Self {
        BenchError::Input(e.to_string())
    }
}

/// A path relative to the current folder, else to the source tree's root (where
/// `volumes/` and `../shared` are).
fn locate(rel: &str) -> PathBuf {
    let p = PathBuf::from(rel);
    if p.exists() {
        return p;
    }
    let q = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    if q.exists() { q } else { p }
}

/// The first executable `name` on PATH.
fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// Renders `scene` with `method`, `spp` and `seed` (left in its settings); returns the
/// image and the render's seconds.
fn render_image(scene: &mut Scene, method: Method, spp: u32, seed: u64) -> (Image, f64) {
    scene.settings.method = method;
    scene.settings.spp = spp;
    scene.settings.seed = seed;
    let (img, stats) = crate::integrator::render(scene, false);
    (img, stats.seconds)
}

/// The median of `v` (mean of the middle two for an even count).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// σ_t per unit density with which the benchmarks render a bare `.vdb` (their tables were
/// measured with it; a bare `.vdb` rendered by `fumee render` gets a scale chosen from
/// the grid instead).
pub const BENCH_DENSITY_SCALE: f32 = 10.0;

/// Loads a benchmark scene: a scene file as it is; a bare `.vdb` with σ_t =
/// [`BENCH_DENSITY_SCALE`] per unit density (so every step of a sequence shares it) and
/// the front view the tables were measured with: looking at the centre of the smoke's
/// bounds from the direction (0.25, −1, 0.3), at 1.1 times the distance at which the
/// bounds' sphere fills the narrower field of view.
pub fn load_bench_scene(path: &Path) -> Result<Scene, BenchError> {
    if !path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("vdb"))
    {
        return Ok(Scene::load(path)?);
    }
    let mut spec = crate::scene::read_scene_file(path)?;
    for v in &mut spec.volumes {
        v.density_scale = Some(BENCH_DENSITY_SCALE);
    }
    let mut scene = Scene::build(spec, path)?;
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for m in &scene.media {
        if let Some((a, b)) = m.world_bounds() {
            lo = lo.min(a);
            hi = hi.max(b);
        }
    }
    if lo.x <= hi.x {
        let c = &scene.camera;
        let centre = (lo + hi) * 0.5;
        let radius = ((hi - lo) * 0.5).length().max(1e-3);
        let vfov = c.fov;
        let hfov = 2.0 * ((vfov / 2.0).tan() * c.width as f32 / c.height as f32).atan();
        let dist = 1.1 * radius / (vfov.min(hfov) / 2.0).sin();
        let from = Vec3::new(0.25, -1.0, 0.3).normalize();
        scene.camera = crate::scene::Camera::new(
            centre + from * dist,
            centre,
            Vec3::Z,
            c.fov.to_degrees(),
            c.width,
            c.height,
            c.filter,
        )
        .map_err(|e| BenchError::Input(format!("{}: {e}", path.display())))?;
    }
    Ok(scene)
}

/// The benchmark's scene: `scene` if given, else the bundled Mantaflow frame; an error
/// when the file is missing.
fn scene_or_bundled_frame(scene: Option<&Path>) -> Result<PathBuf, BenchError> {
    let path = scene
        .map(Path::to_path_buf)
        .unwrap_or_else(|| locate("volumes/fluid_data_0040.vdb"));
    if !path.is_file() {
        return Err(BenchError::Input(format!(
            "{}: no such file",
            path.display()
        )));
    }
    Ok(path)
}
