//! Physics of the single-scattering preview (`method = "single"`): closed forms
//! for a homogeneous slab, transmittance of a backlit absorber, convergence to the
//! path tracer with `max_bounces = 0` as the step shrinks, determinism.

mod common;

use common::analytic::hg;
use fumee::film::{Image, luminance};
use fumee::scene::Scene;
use std::path::Path;

/// Voxel edge of the test slab, metres.
const VOXEL: f64 = 1.0 / 32.0;
/// Slab thickness: 8 voxels (box-filter extent; the trilinear ramps at the faces
/// integrate to the same optical depth), 2 m wide.
const D: f32 = 0.25;
const SIGMA_S: f32 = 3.2;
const SIGMA_A: f32 = 0.8;
const SIGMA_T: f32 = SIGMA_S + SIGMA_A;

/// Writes the slab (x, y ∈ [−1, 1], z ∈ [0, D]) into `dir/slab.vdb`.
fn write_slab(dir: &Path) {
    let h = VOXEL / 2.0;
    let g = fumee::samples::constant_box(
        "density",
        VOXEL,
        [-1.0 + h, -1.0 + h, h],
        [0, 0, 0],
        [63, 63, 7],
        1.0,
    );
    fumee::vdb::write_float_grids(dir.join("slab.vdb"), &[g]).expect("slab written");
}

fn load(dir: &Path, toml: &str) -> Scene {
    let p = dir.join("scene.toml");
    std::fs::write(&p, toml).expect("scene written");
    Scene::load(&p).unwrap_or_else(|e| panic!("scene loads: {e}\n{toml}"))
}

fn mean_luminance(img: &Image) -> f64 {
    let l = img.luminances();
    l.iter().map(|&v| v as f64).sum::<f64>() / l.len() as f64
}

/// A camera 2 m above the slab looking straight down with a 2° field of view.
fn slab_scene(dir: &Path, sun_deg: f32, g: f32, step: f32) -> Scene {
    let (s, c) = sun_deg.to_radians().sin_cos();
    load(
        dir,
        &format!(
            r#"
[render]
method = "single"
spp = 8
step_voxels = {step}
[camera]
position = [0, 0, 2]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 2
resolution = [4, 4]
[[volume]]
file = "slab.vdb"
sigma_s = {SIGMA_S}
sigma_a = {SIGMA_A}
anisotropy = {g}
[[light]]
type = "sun"
direction_to_sun = [{s}, 0, {c}]
irradiance = 1
"#
        ),
    )
}

/// Single scattering off a slab seen from above, sun at θ from the zenith:
/// `L = E σ_s p (1 − e^{−kD})/k`, `k = σ_t (1 + 1/cos θ)`, `p = p_HG(−cos θ)`.
///
/// The closed form holds for any vertical σ_t profile of optical depth σ_t D and
/// constant albedo (substitute dτ = σ_t dz), so the trilinear ramps at the faces do
/// not change it. The march's relative bias (module docs of `integrator::single`) is
/// `σ_t² h²/(12 cos θ)` along the camera ray plus the shadow march's Jensen term,
/// `Var(τ̂)/2 = O((σ_t h)²)`; the tolerance is twice
/// `σ_t² h² (1 + 1/cos θ)/12` plus 2e-3 for float sums.
#[test]
fn slab_single_scattering_matches_the_closed_form() {
    let dir = tempfile::tempdir().expect("temp dir");
    write_slab(dir.path());
    let mut cases = Vec::new();
    for sun in [0.0f32, 60.0] {
        for g in [0.0f32, 0.5, -0.5] {
            cases.push((sun, g, 1.0f32));
        }
    }
    cases.push((60.0, 0.0, 2.0));
    cases.push((60.0, 0.0, 0.5));
    for (sun, g, step) in cases {
        let scene = slab_scene(dir.path(), sun, g, step);
        let (img, stats) = fumee::integrator::render(&scene, false);
        assert_eq!(stats.invalid_samples, 0);
        let cos = sun.to_radians().cos();
        let k = SIGMA_T * (1.0 + 1.0 / cos);
        let want = SIGMA_S * hg(-cos as f64, g as f64) as f32 * (1.0 - (-k * D).exp()) / k;
        let got = mean_luminance(&img) as f32;
        let h = VOXEL as f32 * step;
        let tol = 2.0 * (SIGMA_T * h).powi(2) * (1.0 + 1.0 / cos) / 12.0 + 2e-3;
        let rel = (got - want).abs() / want;
        eprintln!(
            "sun {sun}° g {g} step {step}: got {got:.6e} want {want:.6e} rel err {rel:.2e} (tol {tol:.2e})"
        );
        assert!(
            rel < tol,
            "sun {sun}° g {g} step {step}: got {got} want {want} (rel {rel}, tol {tol})"
        );
    }
}

/// A purely absorbing slab in front of an emissive quad of radiance 1:
/// every pixel and the transmittance AOV are `exp(−σ_t D / cos θ)` (θ the ray's
/// angle from the vertical).
#[test]
fn backlit_absorbing_slab_transmits_exp_minus_tau() {
    let dir = tempfile::tempdir().expect("temp dir");
    write_slab(dir.path());
    for step in [1.0f32, 3.0] {
        let scene = load(
            dir.path(),
            &format!(
                r#"
light = []
[render]
method = "single"
spp = 16
step_voxels = {step}
aovs = ["transmittance"]
[camera]
position = [0, 0, 2]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 10
resolution = [8, 8]
pixel_filter = "point"
[[volume]]
file = "slab.vdb"
sigma_s = 0
sigma_a = {SIGMA_T}
[[quad]]
corner = [-5, -5, -0.5]
edge_u = [10, 0, 0]
edge_v = [0, 10, 0]
albedo = 0
emission = 1
"#
            ),
        );
        let (img, _) = fumee::integrator::render(&scene, false);
        let tr = img.aov("transmittance").expect("transmittance AOV");
        // At step 1 each pixel is within float error; at step 3 (3 points across the
        // slab) a sample's τ̂ is off by up to one stratum, σ_t h, so each pixel is
        // checked to σ_t h and the image mean, where the jitter averages out, to
        // Jensen's bias bound (σ_t h)²/2.
        let h = step * VOXEL as f32;
        let (tol_pixel, tol_mean) = if step <= 1.0 {
            (1e-3, 1e-3)
        } else {
            (SIGMA_T * h, (SIGMA_T * h).powi(2) / 2.0)
        };
        let (mut sum_got, mut sum_want) = (0.0f64, 0.0f64);
        for p in 0..img.pixels.len() {
            // Oblique rays cross the slab over D / cos θ.
            let (i, j) = (p % 8, p / 8);
            let dir = scene.camera.direction(i as f32 + 0.5, j as f32 + 0.5);
            let want = (-SIGMA_T * D / dir.z.abs()).exp();
            for c in 0..3 {
                let v = img.pixels[p][c];
                sum_got += v as f64;
                sum_want += want as f64;
                assert!(
                    (v - want).abs() < tol_pixel * want,
                    "step {step}: pixel {p} channel {c}: {v} != exp(-σ_t D / cos θ) = {want}"
                );
            }
            let t = tr.pixel(p)[0];
            assert!(
                (t - want).abs() < tol_pixel * want,
                "step {step}: transmittance AOV {t} != {want}"
            );
        }
        let rel = (sum_got / sum_want - 1.0).abs();
        eprintln!("backlit slab, step {step}: mean relative error {rel:.2e} (tol {tol_mean:.2e})");
        assert!(rel < tol_mean as f64, "step {step}: mean off by {rel}");
    }
}

fn volume_scene(
    dir: &Path,
    file: &str,
    density_scale: f32,
    method: &str,
    spp: u32,
    step: f32,
    threads: usize,
) -> Scene {
    let blob = common::volumes().join(file);
    load(
        dir,
        &format!(
            r#"
[render]
method = "{method}"
spp = {spp}
seed = 7
step_voxels = {step}
max_bounces = 0
volume_bounces = 0
surface_bounces = 0
threads = {threads}
[camera]
resolution = [24, 24]
[[volume]]
file = "{}"
density_scale = {density_scale}
albedo = 0.8
anisotropy = 0.3
[[light]]
type = "sun"
direction_to_sun = [0.5, -0.3, 0.8]
irradiance = 2
[[light]]
type = "environment"
radiance = 0.1
"#,
            blob.display()
        ),
    )
}

/// Mean luminance of 4×4-pixel blocks (to compare images at a noise level the path
/// tracer reaches in a test's time).
fn blocks(img: &Image) -> Vec<f64> {
    let (w, h) = img.size();
    let mut out = Vec::new();
    for by in (0..h).step_by(4) {
        for bx in (0..w).step_by(4) {
            let mut s = 0.0;
            for y in by..by + 4 {
                for x in bx..bx + 4 {
                    s += luminance(img.get(x, y)) as f64;
                }
            }
            out.push(s / 16.0);
        }
    }
    out
}

/// On the bundled Mantaflow frame (heterogeneous, sharp-edged smoke; sun + sky,
/// g = 0.3, σ_t up to 36 /m, i.e. 2.25 per voxel), the preview converges
/// to the path tracer with `max_bounces = 0` (single scattering with next-event
/// estimation, Cycles' semantics) as the step shrinks.
#[test]
fn converges_to_the_path_tracer_without_bounces() {
    let dir = tempfile::tempdir().expect("temp dir");
    let frame = "fluid_data_0040.vdb";
    let path = volume_scene(dir.path(), frame, 40.0, "path", 1024, 1.0, 2);
    let (reference, _) = fumee::integrator::render(&path, false);
    let rb = blocks(&reference);
    let ref_mean = rb.iter().sum::<f64>() / rb.len() as f64;
    let mut errs = Vec::new();
    for step in [4.0f32, 1.0, 0.25] {
        let scene = volume_scene(dir.path(), frame, 40.0, "single", 16, step, 2);
        let (img, _) = fumee::integrator::render(&scene, false);
        let b = blocks(&img);
        let mean = b.iter().sum::<f64>() / b.len() as f64;
        let rms = (b.iter().zip(&rb).map(|(a, r)| (a - r).powi(2)).sum::<f64>() / b.len() as f64)
            .sqrt()
            / ref_mean;
        let bias = mean / ref_mean - 1.0;
        eprintln!("step {step}: mean ratio − 1 = {bias:+.4}, block relative RMSE {rms:.4}");
        errs.push((step, bias.abs(), rms));
    }
    let (_, bias_fine, rms_fine) = errs[2];
    assert!(bias_fine < 0.01, "step 0.25: mean differs by {bias_fine}");
    assert!(rms_fine < 0.02, "step 0.25: block RMSE {rms_fine}");
    assert!(
        errs[2].2 < errs[0].2,
        "the block RMSE does not shrink with the step: {errs:?}"
    );
    assert!(
        errs[2].1 <= errs[0].1 + 0.005,
        "the error does not shrink with the step: {errs:?}"
    );
}

/// The same seed gives the same image, bit for bit, on 1 and 2 threads.
#[test]
fn deterministic_across_thread_counts() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (a, _) = fumee::integrator::render(
        &volume_scene(dir.path(), "blob.vdb", 12.0, "single", 2, 1.0, 1),
        false,
    );
    let (b, _) = fumee::integrator::render(
        &volume_scene(dir.path(), "blob.vdb", 12.0, "single", 2, 1.0, 2),
        false,
    );
    assert!(
        a.pixels == b.pixels,
        "images differ between 1 and 2 threads"
    );
    assert!(mean_luminance(&a) > 0.0);
}

/// A bad step is refused with a message naming the key.
#[test]
fn bad_step_is_refused() {
    let dir = tempfile::tempdir().expect("temp dir");
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, "[render]\nmethod = \"single\"\nstep_voxels = 0\n").unwrap();
    let e = Scene::load(&p).expect_err("step 0 is refused").to_string();
    assert!(e.contains("render.step_voxels"), "{e}");
    let o = common::fumee(&["render", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", common::stderr(&o));
}
