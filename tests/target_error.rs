//! `[render] target_error` and `method = "auto"`: the error estimate against the error
//! measured with a converged reference, the determinism of the rounds, and the checks
//! of the keys.
//!
//! Honesty: the estimate `ε̂` of an image I is compared with its measured error
//! `ε² = (1/N) Σ_p (L_I − L_R)²/L_R² − (1/N) Σ_p v_R/L_R²` over I's smoke pixels, R a
//! path-traced reference rendered to a tighter target and `v_R` its own per-pixel
//! variance estimate (its noise removed in quadrature; I and R use disjoint random
//! streams, so they are independent). The estimate is a statistic of a few hundred to
//! a few thousand pixels: within 1.5× of the measured error either way is what it must
//! meet.

mod common;

use common::{volumes, write_scene};
use fumee::film::Image;
use fumee::integrator::RenderStats;
use fumee::integrator::target::{TargetReport, render_to_target};
use fumee::scene::{Method, Scene};
use std::path::Path;

fn lum(p: [f32; 3]) -> f64 {
    0.2126 * f64::from(p[0]) + 0.7152 * f64::from(p[1]) + 0.0722 * f64::from(p[2])
}

/// Renders a loaded scene to its target (no progress bar, log printed).
fn to_target(scene: &Scene) -> (Image, RenderStats) {
    render_to_target(scene, false, &mut |l| eprintln!("  {l}"))
}

/// The measured error of `img` (its smoke pixels) against the reference (module doc),
/// and the standard error of the measured `ε²` (the per-pixel terms' spread over √N).
fn measured_error(
    img: &Image,
    t: &TargetReport,
    reference: &Image,
    r: &TargetReport,
) -> (f64, f64) {
    let mut terms = Vec::new();
    for p in 0..img.pixels.len() {
        let lr = lum(reference.pixels[p]);
        if t.smoke_mask[p] && lr > 0.0 {
            let d = lum(img.pixels[p]) - lr;
            terms.push((d * d - r.variance[p]) / (lr * lr));
        }
    }
    assert!(terms.len() > 100, "only {} smoke pixels", terms.len());
    let (mean, se) = common::mean_and_se(&terms);
    (mean.max(0.0).sqrt(), se)
}

/// Loads `text` as a scene in `dir`, sets its method and target, renders it, renders the
/// path-traced reference to `reference_target`, and returns the ratio measured/estimate.
fn honesty(dir: &Path, text: &str, method: Method, target: f32, reference_target: f32) -> Honesty {
    let path = write_scene(dir, text);
    honesty_of(&path, Some(method), target, reference_target)
}

/// As [`honesty`] for a scene file; `None` is `method = "auto"`.
fn honesty_of(path: &Path, method: Option<Method>, target: f32, reference_target: f32) -> Honesty {
    let mut scene = Scene::load(path).unwrap_or_else(|e| panic!("{e}"));
    scene.settings.method = method.unwrap_or(Method::Path);
    scene.settings.auto_method = method.is_none();
    scene.settings.target_error = Some(target);
    scene.settings.max_spp = 1 << 16;
    let (img, stats) = to_target(&scene);
    let t = stats.target.expect("a target report");
    if let Some(m) = method {
        assert_eq!(t.method, m);
    } else {
        assert!(t.choice.is_some(), "auto says why it chose {:?}", t.method);
    }
    let method = t.method;
    let mut reference = Scene::load(path).unwrap_or_else(|e| panic!("{e}"));
    reference.settings.method = Method::Path;
    reference.settings.auto_method = false;
    reference.settings.target_error = Some(reference_target);
    let (ref_img, ref_stats) = to_target(&reference);
    let r = ref_stats.target.expect("a target report");
    assert!(r.reached, "the reference met its target: {}", r.stop);
    let (measured, se) = measured_error(&img, &t, &ref_img, &r);
    eprintln!(
        "{:?} at {} spp: estimate {:.4} (noise {:.4}, bias {:.4}), measured {:.4} (ε² ± {:.1e}) against a reference at {} spp (noise {:.4}): ratio {:.3}",
        method,
        t.spp,
        t.error,
        t.noise,
        t.bias,
        measured,
        se,
        r.spp,
        r.noise,
        measured / t.error
    );
    Honesty {
        estimate: t.error,
        estimate_se: t.bias_estimate.as_ref().map_or(0.0, |b| b.se),
        measured,
        se,
    }
}

/// An estimate and the error measured against the reference, with the standard errors
/// of the estimate's `ε²` (its bias term's) and of the measured `ε²`.
struct Honesty {
    estimate: f64,
    estimate_se: f64,
    measured: f64,
    se: f64,
}

/// The measured error is within 1.5× of the estimate either way; where the reference's
/// noise cannot resolve the error (an estimate far below it), within that band up to
/// three standard errors of the measured `ε²`, and of the estimate's `ε²` where it holds
/// a bias measured against a path pilot (that pilot's noise makes the bias term itself an
/// estimate with a standard error).
fn assert_honest(what: &str, h: Honesty) {
    let ratio = h.measured / h.estimate;
    let e2 = h.estimate * h.estimate;
    let lo = (e2 - 3.0 * h.estimate_se).max(0.0) / (1.5 * 1.5);
    let hi = (e2 + 3.0 * h.estimate_se) * (1.5 * 1.5);
    let m2 = h.measured * h.measured;
    assert!(
        (1.0 / 1.5..=1.5).contains(&ratio) || (m2 + 3.0 * h.se >= lo && m2 - 3.0 * h.se <= hi),
        "{what}: measured error {:.4} (ε² ± {:.1e}) / estimate {:.4} (ε² ± {:.1e}) = {ratio:.3}, outside [1/1.5, 1.5]",
        h.measured,
        h.se,
        h.estimate,
        h.estimate_se
    );
}

fn copy_volume(dir: &Path, name: &str) {
    std::fs::copy(volumes().join(name), dir.join(name)).unwrap();
}

/// The analytic slab (1 × 1 × 0.25 m of σ_t = 4 /m: optical depth 1 straight through)
/// seen obliquely in a sun: path tracing.
const SLAB: &str = r#"
[camera]
position = [0.9, -1.6, 1.3]
look_at = [0, 0, 0.12]
fov = 40
resolution = [32, 24]
[[volume]]
file = "slab.vdb"
density_scale = 4
albedo = 0.9
[[light]]
type = "sun"
direction_to_sun = [0.3, -0.4, 0.87]
irradiance = 3
"#;

/// The analytic Gaussian blob (s = 0.25 m) in a sun and a dim sky.
const BLOB: &str = r#"
[camera]
position = [0, -2.5, 0.3]
look_at = [0, 0, 0]
fov = 30
resolution = [32, 32]
[[volume]]
file = "blob.vdb"
density_scale = 6
albedo = 0.9
[[light]]
type = "sun"
direction_to_sun = [0.5, -0.3, 0.8]
irradiance = 3
[[light]]
type = "environment"
radiance = 0.03
"#;

#[test]
fn path_estimate_is_honest_on_the_analytic_slab_and_blob() {
    let dir = tempfile::tempdir().unwrap();
    copy_volume(dir.path(), "slab.vdb");
    copy_volume(dir.path(), "blob.vdb");
    assert_honest(
        "slab, path",
        honesty(dir.path(), SLAB, Method::Path, 0.08, 0.03),
    );
    assert_honest(
        "blob, path",
        honesty(dir.path(), BLOB, Method::Path, 0.08, 0.03),
    );
}

/// Single scattering of the blob misses its multiple scattering (albedo 0.9): the
/// half-buffers see almost no noise, so an honest estimate is the pilot's bias.
#[test]
fn single_estimate_includes_its_bias() {
    let dir = tempfile::tempdir().unwrap();
    copy_volume(dir.path(), "blob.vdb");
    let h = honesty(dir.path(), BLOB, Method::Single, 0.05, 0.03);
    assert_honest("blob, single with multiple scattering missing", h);
}

/// Two scenes of `fumee bench suite` at a quarter of their quick size: the open plume
/// (family a) with `method = "auto"` and with the cache, and the analytic blob in single
/// scattering (family h, `max_bounces = 0`) with `method = "auto"`.
#[test]
fn estimates_are_honest_on_bench_suite_scenes() {
    let families = fumee::bench::suite::families::families();
    let family = |name: &str| families.iter().find(|f| f.name == name).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let plume = family("a").write(&dir.path().join("a"), (36, 48)).unwrap();
    assert_honest("plume, auto", honesty_of(&plume, None, 0.1, 0.04));
    assert_honest(
        "plume, cached",
        honesty_of(&plume, Some(Method::Cached), 0.05, 0.02),
    );
    let blob = family("h").write(&dir.path().join("h"), (40, 40)).unwrap();
    assert_honest(
        "blob in single scattering, auto",
        honesty_of(&blob, None, 0.05, 0.02),
    );
}

/// The rounds' stopping decisions and auto's choice depend on the seed only: 1 and 2
/// threads give the same method, spp and image, bit for bit.
#[test]
fn rounds_and_choice_do_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    copy_volume(dir.path(), "blob.vdb");
    let path = write_scene(
        dir.path(),
        &BLOB.replace("[[volume]]", "[render]\nmax_bounces = 0\n[[volume]]"),
    );
    let run = |threads: usize, auto: bool| {
        let mut scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        scene.settings.threads = Some(threads);
        scene.settings.auto_method = auto;
        scene.settings.target_error = Some(0.1);
        let (img, stats) = to_target(&scene);
        let t = stats.target.unwrap();
        (img.pixels, t.spp, t.method, t.rounds.len())
    };
    for auto in [false, true] {
        let (a, b) = (run(1, auto), run(2, auto));
        assert_eq!(
            (a.1, a.2, a.3),
            (b.1, b.2, b.3),
            "auto {auto}: spp, method, rounds"
        );
        assert!(
            a.0 == b.0,
            "auto {auto}: the images differ between 1 and 2 threads"
        );
    }
    // The cache's fill and its path pilot, on the bench suite's open plume.
    let plume = fumee::bench::suite::families::families()
        .into_iter()
        .find(|f| f.name == "a")
        .unwrap()
        .write(&dir.path().join("a"), (24, 32))
        .unwrap();
    let cached = |threads: usize| {
        let mut scene = Scene::load(&plume).unwrap_or_else(|e| panic!("{e}"));
        scene.settings.threads = Some(threads);
        scene.settings.method = Method::Cached;
        scene.settings.target_error = Some(0.1);
        let (img, stats) = to_target(&scene);
        let t = stats.target.unwrap();
        (img.pixels, t.spp, t.error)
    };
    let (a, b) = (cached(1), cached(2));
    assert_eq!((a.1, a.2), (b.1, b.2), "cached: spp and estimate");
    assert!(
        a.0 == b.0,
        "cached: the images differ between 1 and 2 threads"
    );
}

/// `fumee render --method auto --target-error`: the log gives each round and the choice,
/// the EXR metadata the method, the error estimate and the spp.
#[test]
fn cli_logs_rounds_and_writes_the_estimate_in_the_metadata() {
    let dir = tempfile::tempdir().unwrap();
    copy_volume(dir.path(), "blob.vdb");
    let scene = write_scene(dir.path(), &BLOB.replace("[32, 32]", "[16, 16]"));
    let out = dir.path().join("out.exr");
    let o = common::fumee(&[
        "render",
        scene.to_str().unwrap(),
        "--method",
        "auto",
        "--target-error",
        "0.1",
        "--threads",
        "2",
        "-o",
        out.to_str().unwrap(),
    ]);
    let err = common::stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("auto: chose"), "{err}");
    assert!(err.contains("spp: error estimate"), "{err}");
    let meta = fumee::film::read_exr_metadata(&out).unwrap();
    let get = |k: &str| {
        meta.iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.clone())
            .unwrap_or_else(|| panic!("{k} missing from {meta:?}"))
    };
    let method = get("fumee.method");
    assert!(
        ["path", "single", "cached"].contains(&method.as_str()),
        "{method}"
    );
    assert!(get("fumee.method_choice").starts_with(&method));
    assert_eq!(get("fumee.target_error"), "0.1");
    let estimate = get("fumee.error_estimate");
    let value: f64 = estimate.split(' ').next().unwrap().parse().unwrap();
    assert!(value <= 0.1 + 1e-9, "{estimate}");
    let spp: u32 = get("fumee.spp").parse().unwrap();
    assert!(estimate.contains(&format!("at {spp} spp")), "{estimate}");
}

/// Bad targets and caps stop before rendering, naming the key and the problem, with
/// exit code 2 and no output.
#[test]
fn bad_targets_and_caps_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    copy_volume(dir.path(), "blob.vdb");
    let cases: [(&str, &str); 8] = [
        (
            "target_error = -0.1",
            "render.target_error must be a relative error within",
        ),
        (
            "target_error = nan",
            "render.target_error must be a relative error within",
        ),
        (
            "target_error = 0",
            "render.target_error must be a relative error within",
        ),
        (
            "target_error = 0.02\nmax_spp = 7",
            "render.max_spp must be an even number",
        ),
        (
            "target_error = 0.02\nmax_spp = 4",
            "render.max_spp must be an even number",
        ),
        (
            "max_spp = 64",
            "render.max_spp = 64 caps a target_error render, but there is no render.target_error",
        ),
        (
            "target_error = 0.02\nspp = 16",
            "render.spp = 16 and render.target_error cannot both be given",
        ),
        (
            "method = \"auto\"\nedge_spp = 64",
            "render.edge_spp = 64 and method = \"auto\"",
        ),
    ];
    for (keys, message) in cases {
        let scene = write_scene(
            dir.path(),
            &BLOB.replace("[[volume]]", &format!("[render]\n{keys}\n[[volume]]")),
        );
        let out = dir.path().join("bad.exr");
        let o = common::fumee(&[
            "render",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        let err = common::stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{keys}: {err}");
        assert!(err.contains(message), "{keys}: {err}");
        assert!(
            err.contains("scene.toml"),
            "{keys}: the message names the file: {err}"
        );
        assert!(!out.exists(), "{keys}: no output");
    }
    let scene = write_scene(dir.path(), BLOB);
    let out = dir.path().join("bad.exr");
    for (args, message) in [
        (
            &["--target-error", "-1"][..],
            "--target-error must be a relative error within",
        ),
        (
            &["--target-error", "0.6"][..],
            "--target-error must be a relative error within",
        ),
        (
            &["--max-spp", "64"][..],
            "--max-spp 64 caps a target-error render, but there is no target",
        ),
        (
            &["--target-error", "0.05", "--max-spp", "9"][..],
            "--max-spp must be an even number",
        ),
        (
            &["--method", "auto", "--spp", "16"][..],
            "--method auto chooses the method for a target error",
        ),
    ] {
        let mut all = vec![
            "render",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ];
        all.extend_from_slice(args);
        let o = common::fumee(&all);
        let err = common::stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}: no output");
    }
}

/// `fumee sequence` renders every frame with one method and spp: a target or auto in its
/// scene is refused before anything renders.
#[test]
fn sequences_refuse_a_target() {
    let dir = tempfile::tempdir().unwrap();
    for keys in ["target_error = 0.05", "method = \"auto\""] {
        let scene = write_scene(
            dir.path(),
            &format!(
                "[render]\n{keys}\n[[volume]]\nfile = \"{}/fluid_data_####.vdb\"\n",
                volumes().display()
            ),
        );
        let o = common::fumee_in(dir.path(), &["sequence", scene.to_str().unwrap()]);
        let err = common::stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{keys}: {err}");
        assert!(err.contains("are for fumee render"), "{keys}: {err}");
        assert!(
            !dir.path().join("frames").exists(),
            "{keys}: nothing rendered"
        );
    }
}
