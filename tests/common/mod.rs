//! Helpers shared by the integration tests: paths, the fumee binary, scratch folders;
//! the analytic scenes and their closed forms in [`analytic`].
#![allow(dead_code)]

pub mod analytic;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `volumes/` of the repository.
pub fn volumes() -> PathBuf {
    repo().join("volumes")
}

/// The project's `shared/` folder (beside the clone, as CI lays it out), if present.
/// CI's `.ci/run` fails when it is missing, so tests that use it do run there.
pub fn shared() -> Option<PathBuf> {
    let p = repo().join("..").join("shared");
    if p.join("data").is_dir() {
        Some(p)
    } else {
        eprintln!("note: ../shared/data is missing; skipping the tests that read it");
        None
    }
}

/// Runs the fumee binary with arguments.
pub fn fumee(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fumee"))
        .args(args)
        .output()
        .expect("the fumee binary runs")
}

/// Runs fumee in a working directory.
pub fn fumee_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fumee"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the fumee binary runs")
}

/// Standard error of a run as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Standard output of a run as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Writes `text` as `scene.toml` in `dir` and returns its path.
pub fn write_scene(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Writes a constant box of density `value` over index `[lo, hi]` (voxels, not tiles).
pub fn write_box(
    dir: &Path,
    name: &str,
    voxel: f64,
    translation: [f64; 3],
    lo: [i32; 3],
    hi: [i32; 3],
    value: f32,
) -> PathBuf {
    let p = dir.join(name);
    let g = fumee::samples::constant_box("density", voxel, translation, lo, hi, value);
    fumee::vdb::write_float_grids(&p, &[g]).unwrap();
    p
}

/// Loads and renders a scene (no progress bar).
pub fn render(scene: &Path) -> (fumee::film::Image, fumee::integrator::RenderStats) {
    let scene = fumee::scene::Scene::load(scene).unwrap_or_else(|e| panic!("{e}"));
    fumee::integrator::render(&scene, false)
}

/// Mean and standard error of a set of independent estimates.
pub fn mean_and_se(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Pixels whose `transmittance` AOV is below `below`: the smoke pixels of a render.
pub fn smoke_mask(img: &fumee::film::Image, below: f32) -> Vec<bool> {
    let t = img.aov("transmittance").expect("transmittance AOV");
    t.data.iter().map(|&v| v < below).collect()
}

/// The mean over pixels of the channels' mean.
pub fn image_mean(img: &fumee::film::Image) -> f64 {
    img.pixels
        .iter()
        .map(|p| (p[0] + p[1] + p[2]) as f64 / 3.0)
        .sum::<f64>()
        / img.pixels.len() as f64
}

/// The bundled Mantaflow step `name` (in `volumes/`) with σ_t = 10 /m per unit density
/// (one scale for every step, as a sequence fixes it), rendered by the cached method at
/// `w`×`h` with `spp` samples and seed `seed`.
pub fn cached_step_scene(name: &str, w: u32, h: u32, spp: u32, seed: u64) -> fumee::scene::Scene {
    use fumee::scene::{Method, Scene, SceneFile};
    let path = volumes().join(name);
    let spec: SceneFile = toml::from_str(&format!(
        "[[volume]]\nfile = {:?}\ndensity_scale = 10\n",
        path.to_str().unwrap()
    ))
    .unwrap();
    let mut s = Scene::build(spec, &path).unwrap();
    s.camera = s.camera.with_resolution(w, h).unwrap();
    s.settings.method = Method::Cached;
    s.settings.spp = spp;
    s.settings.seed = seed;
    s
}
