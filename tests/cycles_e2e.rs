//! End to end against Blender Cycles: the same small scenes rendered by fumee and by
//! Cycles (`fumee cycles --run`), compared with `fumee compare`. The tolerance comes from
//! both renders' noise, estimated from two seeds each.
//!
//! Runs when `blender` is on PATH or a Python with bpy is found (as `fumee cycles --bpy`
//! finds it: $FUMEE_BPY_PYTHON, the venv of `scripts/install-deps --bpy`, python3);
//! FUMEE_CYCLES_RUNNER=bpy or =blender picks one when both are there. Otherwise each
//! test prints "skipped: ..." and passes. The OpenImageDenoise test needs bpy.

mod common;
use common::{fumee_in, repo, stderr};
use fumee::film::{Image, write_exr};
use fumee::scene::{Camera, PixelFilter};
use glam::Vec3;
use serde_json::Value;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

struct Target {
    /// Extra arguments of `fumee cycles` selecting the runner.
    args: Vec<&'static str>,
    version: (u32, u32),
    label: String,
}

fn version_of(text: &str) -> Option<(u32, u32)> {
    let v = text
        .split_whitespace()
        .find(|w| w.chars().next().is_some_and(|c| c.is_ascii_digit()))?;
    let mut it = v.split('.');
    Some((it.next()?.parse().ok()?, it.next()?.parse().ok()?))
}

fn target() -> Option<Target> {
    let want = std::env::var("FUMEE_CYCLES_RUNNER").unwrap_or_default();
    if want != "bpy"
        && let Ok(o) = Command::new("blender").arg("--version").output()
        && o.status.success()
    {
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let first = text
            .lines()
            .find(|l| l.starts_with("Blender"))
            .unwrap_or("");
        if let Some(v) = version_of(first) {
            return Some(Target {
                args: vec!["--blender", "blender"],
                version: v,
                label: first.trim().to_string(),
            });
        }
    }
    if want != "blender"
        && let Ok(b) = fumee::cycles::find_bpy_runner()
        && let Some(v) = version_of(&b.version)
    {
        return Some(Target {
            args: vec!["--bpy"],
            version: v,
            label: format!("bpy {} ({})", b.version, b.python.display()),
        });
    }
    None
}

macro_rules! need_blender {
    () => {
        match target() {
            Some(t) => t,
            None => {
                eprintln!("skipped: blender not installed (neither `blender` on PATH nor a Python with bpy)");
                return;
            }
        }
    };
}

/// The voxel-centre line a scene needs for the Blender that will run.
fn voxel_centre(t: &Target) -> &'static str {
    if t.version >= (5, 0) {
        "voxel_centre = \"openvdb\""
    } else {
        "voxel_centre = \"cycles\""
    }
}

fn compare(dir: &Path, a: &str, b: &str, extra: &[&str]) -> Value {
    let mut args = vec!["compare", a, b, "--json"];
    args.extend_from_slice(extra);
    let o = fumee_in(dir, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn metric(v: &Value, k: &str) -> f64 {
    v["metrics"][k].as_f64().unwrap()
}

/// Renders `scene.toml` in `dir` twice with each renderer and checks that fumee and
/// Cycles agree within the noise. Returns (seconds fumee, seconds Cycles).
fn check(dir: &Path, name: &str, t: &Target, fumee_spp: u32, cycles_spp: u32, extra: &[&str]) {
    let mut tf = 0.0;
    let mut tc = 0.0;
    for seed in ["1", "2"] {
        let fs = fumee_spp.to_string();
        let t0 = Instant::now();
        let o = fumee_in(
            dir,
            &[
                "render",
                "scene.toml",
                "--spp",
                &fs,
                "--seed",
                seed,
                "-o",
                &format!("f{seed}.exr"),
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        tf += t0.elapsed().as_secs_f64();
        let cs = cycles_spp.to_string();
        let out = format!("c{seed}.exr");
        let mut args = vec![
            "cycles",
            "scene.toml",
            "-o",
            "scene_cycles.py",
            "--run",
            "--spp",
            &cs,
            "--seed",
            seed,
            "--output",
            &out,
        ];
        args.extend_from_slice(&t.args);
        let t0 = Instant::now();
        let o = fumee_in(dir, &args);
        tc += t0.elapsed().as_secs_f64();
        let e = stderr(&o);
        assert!(o.status.success(), "{e}");
        assert!(!e.contains("half a voxel"), "{e}");
    }
    let ff = compare(dir, "f2.exr", "f1.exr", extra);
    let cc = compare(dir, "c2.exr", "c1.exr", extra);
    let cf = compare(dir, "c1.exr", "f1.exr", extra);
    // Per-render relative noise: a pair of seeds differs by √2 of it.
    let nf = metric(&ff, "relative_rmse") / 2f64.sqrt();
    let nc = metric(&cc, "relative_rmse") / 2f64.sqrt();
    let expected = (nf * nf + nc * nc).sqrt();
    let rr = metric(&cf, "relative_rmse");
    let ratio = metric(&cf, "mean_ratio");
    let pixels = cf["metrics"]["pixels"].as_f64().unwrap();
    let ratio_tol = 4.0 * expected / pixels.sqrt() + 0.005;
    eprintln!(
        "cycles-e2e {name} [{}]: mean ratio Cycles/fumee {ratio:.5} (tol ±{ratio_tol:.4}), relative RMSE {:.3}% (noise-only {:.3}%: fumee {:.3}%, Cycles {:.3}%), mean relative difference {:.3}%, time fumee {tf:.1} s, Cycles {tc:.1} s (2 renders each)",
        t.label,
        100.0 * rr,
        100.0 * expected,
        100.0 * nf,
        100.0 * nc,
        100.0 * metric(&cf, "mean_relative_difference"),
    );
    assert!(
        (ratio - 1.0).abs() <= ratio_tol,
        "{name}: mean ratio {ratio}"
    );
    assert!(
        rr <= 1.3 * expected + 0.01,
        "{name}: relative RMSE {rr} above the noise {expected}"
    );
}

fn write_scene(dir: &Path, text: &str) {
    let text = text.replace("VOLUMES", repo().join("volumes").to_str().unwrap());
    std::fs::write(dir.join("scene.toml"), text).unwrap();
}

#[test]
fn lambert_plane_under_sun_and_point_light() {
    let t = need_blender!();
    let d = tempfile::tempdir().unwrap();
    let scene = r#"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 40
resolution = [32, 32]
pixel_filter = "point"

[render]
surface_bounces = 0

[[light]]
type = "sun"
direction_to_sun = [0, 0, 1]
irradiance = 1.0

[[light]]
type = "point"
position = [0.3, 0, 2]
intensity = 2.0

[[quad]]
corner = [-2, -2, 0]
edge_u = [4, 0, 0]
edge_v = [0, 4, 0]
albedo = 0.8
"#;
    write_scene(d.path(), scene);
    check(d.path(), "lambert-plane", &t, 512, 256, &[]);
    // Exact units: Cycles against the closed form ρ/π (E + I·h/(h² + r²)^1.5) at
    // the pixel centres (point filter).
    let cam = Camera::new(
        Vec3::new(0.0, 0.0, 3.0),
        Vec3::ZERO,
        Vec3::Y,
        40.0,
        32,
        32,
        PixelFilter::Point,
    )
    .unwrap();
    let mut img = Image::new(32, 32);
    let rho_pi = 0.8 / std::f64::consts::PI;
    for j in 0..32 {
        for i in 0..32 {
            let (o, dir) = cam.ray(i, j, 0.5, 0.5);
            let s = -o.z / dir.z;
            let p = o + dir * s;
            let (dx, dy, h) = (p.x as f64 - 0.3, p.y as f64, 2.0f64);
            let e = 1.0 + 2.0 * h / (h * h + dx * dx + dy * dy).powf(1.5);
            let v = (rho_pi * e) as f32;
            img.set(i as usize, j as usize, [v, v, v]);
        }
    }
    write_exr(d.path().join("exact.exr"), &img, &[]).unwrap();
    let ce = compare(d.path(), "c1.exr", "exact.exr", &[]);
    let cc = compare(d.path(), "c2.exr", "c1.exr", &[]);
    let noise = metric(&cc, "relative_rmse") / 2f64.sqrt();
    let ratio = metric(&ce, "mean_ratio");
    eprintln!(
        "cycles-e2e lambert-plane vs closed form [{}]: mean ratio {ratio:.5}, relative RMSE {:.3}% (noise {:.3}%)",
        t.label,
        100.0 * metric(&ce, "relative_rmse"),
        100.0 * noise
    );
    assert!((ratio - 1.0).abs() < 4.0 * noise / 32.0 + 0.002, "{ratio}");
}

/// A point light of radius r = 5 cm at h = 15 cm above a Lambert plane (ρ = 0.8), direct
/// light only, seen from above with pixel-centre rays through an odd image (the centre
/// pixel lies exactly under the light). fumee's light is a disk facing the shaded point,
/// of radiance I/(πr²): on axis E = I/(h² + r²) (the disk's solid angle
/// 2π(1 − h/√(h² + r²)), cosine-weighted, times I/(πr²)). Cycles must render the same:
/// a sphere of that radius (Blender 4+ without soft falloff) gives E = I/h² on axis,
/// (h² + r²)/h² = 1.111 times brighter, and 2 % brighter in the image mean, which the
/// agreement check's 0.5 % + noise tolerance excludes.
#[test]
fn point_light_with_a_radius_close_to_a_plane_is_a_disk() {
    let t = need_blender!();
    let d = tempfile::tempdir().unwrap();
    let scene = r#"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 40
resolution = [33, 33]
pixel_filter = "point"

[render]
surface_bounces = 0

[[light]]
type = "point"
position = [0, 0, 0.15]
intensity = 2.0
radius = 0.05

[[quad]]
corner = [-2, -2, 0]
edge_u = [4, 0, 0]
edge_v = [0, 4, 0]
albedo = 0.8
"#;
    write_scene(d.path(), scene);
    check(
        d.path(),
        "point-light-radius-near-plane",
        &t,
        4096,
        1024,
        &[],
    );
    let (h, r) = (0.15f64, 0.05f64);
    let exact = 0.8 / std::f64::consts::PI * 2.0 / (h * h + r * r);
    let centre = |f: &str| {
        let p = fumee::film::read_exr(d.path().join(f)).unwrap().get(16, 16);
        (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0
    };
    for (who, a, b) in [
        ("fumee", "f1.exr", "f2.exr"),
        ("Cycles", "c1.exr", "c2.exr"),
    ] {
        let (va, vb) = (centre(a), centre(b));
        let ratio = 0.5 * (va + vb) / exact;
        eprintln!(
            "cycles-e2e point-light-radius-near-plane [{}]: {who} on axis {:.5} and {:.5}, disk closed form {exact:.5}, ratio {ratio:.5} (a sphere: {:.5})",
            t.label,
            va,
            vb,
            (h * h + r * r) / (h * h)
        );
        // Two seeds of 4096 (fumee) or 1024 (Cycles, stratified) samples each: fumee's
        // disk estimator spreads by about 11 % per sample on axis (cos·cos/d² over the
        // disk's 18° half-angle), so its mean of 8192 is good to 0.12 %; 1 % is far
        // from noise and from the sphere's 11 %.
        assert!((ratio - 1.0).abs() < 0.01, "{who}: on-axis ratio {ratio}");
    }
}

/// The backlit slab (0.25 m of density 1, absorption only, σ_a = 2 /m) stretched to
/// 0.5 m by a `[volume.transform]` scale of [1, 1.5, 2]: every renderer must take σ_a per
/// metre of the world, so a pixel seeing the sky (L = 1) through the slab at angle θ to
/// its normal reads T = exp(−σ_a · 0.5 / cos θ) (exp(−1) = 0.368 at normal incidence).
/// Cycles' volume render space OBJECT divides the densities by a measure of the object's
/// scale instead: the image mean reads 0.523 then (bpy 5.0.1, 64 spp), 42 % too bright.
#[test]
fn backlit_slab_with_a_non_uniform_scale() {
    let t = need_blender!();
    let d = tempfile::tempdir().unwrap();
    let scene = format!(
        r#"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 15
resolution = [32, 32]
pixel_filter = "point"

[[light]]
type = "environment"
radiance = 1.0

[[volume]]
file = "VOLUMES/slab.vdb"
sigma_s = 0.0
sigma_a = 2.0
{}
[volume.transform]
scale = [1.0, 1.5, 2.0]
"#,
        voxel_centre(&t)
    );
    write_scene(d.path(), &scene);
    check(d.path(), "backlit-slab-scaled", &t, 1024, 64, &[]);
    let cam = Camera::new(
        Vec3::new(0.0, 0.0, 3.0),
        Vec3::ZERO,
        Vec3::Y,
        15.0,
        32,
        32,
        PixelFilter::Point,
    )
    .unwrap();
    let mut img = Image::new(32, 32);
    for j in 0..32 {
        for i in 0..32 {
            let (_, dir) = cam.ray(i, j, 0.5, 0.5);
            let v = (-2.0 * 0.5 / (-dir.z as f64)).exp() as f32;
            img.set(i as usize, j as usize, [v, v, v]);
        }
    }
    write_exr(d.path().join("exact.exr"), &img, &[]).unwrap();
    for (who, a, b) in [
        ("fumee", "f1.exr", "f2.exr"),
        ("Cycles", "c1.exr", "c2.exr"),
    ] {
        let ce = compare(d.path(), a, "exact.exr", &[]);
        let noise = metric(&compare(d.path(), b, a, &[]), "relative_rmse") / 2f64.sqrt();
        let ratio = metric(&ce, "mean_ratio");
        eprintln!(
            "cycles-e2e backlit-slab-scaled vs closed form [{}]: {who} mean ratio {ratio:.5} (noise {:.3}% per pixel)",
            t.label,
            100.0 * noise
        );
        // The mean of 1024 pixels: 4 standard errors plus 0.5 %; OBJECT space is +42 %.
        assert!(
            (ratio - 1.0).abs() < 4.0 * noise / 32.0 + 0.005,
            "{who}: {ratio}"
        );
    }
}

#[test]
fn backlit_absorbing_slab_transmittance() {
    let t = need_blender!();
    let d = tempfile::tempdir().unwrap();
    let scene = format!(
        r#"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 15
resolution = [32, 32]

[[light]]
type = "environment"
radiance = 1.0

[[volume]]
file = "VOLUMES/slab.vdb"
sigma_s = 0.0
sigma_a = 4.0
{}
"#,
        voxel_centre(&t)
    );
    write_scene(d.path(), &scene);
    check(d.path(), "backlit-slab", &t, 4096, 64, &[]);
}

#[test]
fn single_scattering_slab() {
    let t = need_blender!();
    let d = tempfile::tempdir().unwrap();
    let scene = format!(
        r#"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 15
resolution = [32, 32]

[render]
volume_bounces = 0

[[light]]
type = "sun"
direction_to_sun = [0.866, 0, 0.5]
irradiance = 3.0

[[volume]]
file = "VOLUMES/slab.vdb"
density_scale = 2.0
albedo = 1.0
anisotropy = 0.3
{}
"#,
        voxel_centre(&t)
    );
    write_scene(d.path(), &scene);
    check(d.path(), "single-scattering-slab", &t, 4096, 256, &[]);
}

#[test]
fn mantaflow_frame_with_multiple_scattering_and_a_floor() {
    let t = need_blender!();
    let d = tempfile::tempdir().unwrap();
    let scene = format!(
        r#"
[camera]
position = [1.0, -3.2, 1.9]
look_at = [1.0, 1.5, 1.3]
fov = 45
resolution = [40, 30]

[render]
max_bounces = 16
volume_bounces = 16
surface_bounces = 16

[[light]]
type = "sun"
direction_to_sun = [0.3, -0.4, 0.866]
irradiance = 3.0

[[light]]
type = "environment"
radiance = 0.05

[[quad]]
corner = [-1, -1, 0]
edge_u = [6, 0, 0]
edge_v = [0, 5, 0]
albedo = 0.5

[[volume]]
file = "VOLUMES/fluid_data_0040.vdb"
density_scale = 10
albedo = 0.8
{}
"#,
        voxel_centre(&t)
    );
    write_scene(d.path(), &scene);
    check(
        d.path(),
        "mantaflow-multiple-scattering-floor",
        &t,
        512,
        512,
        &[],
    );
}

/// Mean of the channel mean of an image.
fn mean_of(img: &Image) -> f64 {
    img.pixels
        .iter()
        .map(|p| (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0)
        .sum::<f64>()
        / img.pixels.len() as f64
}

/// The noise variance of one render, per pixel, from two renders with independent
/// seeds: Var(a − b)/2 over the pixels (the signal cancels in a − b).
fn noise_variance(a: &Image, b: &Image) -> f64 {
    let d: Vec<f64> = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| (0..3).map(|c| p[c] as f64 - q[c] as f64).sum::<f64>() / 3.0)
        .collect();
    let n = d.len() as f64;
    let m = d.iter().sum::<f64>() / n;
    d.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0) / 2.0
}

/// Cycles 5.0 of the bpy module, undenoised and denoised with OpenImageDenoise, on a
/// smoke slab (optical thickness 1, albedo 0.9, multiple scattering) over a Lambert
/// floor under a sun and a dim sky, at 64 spp. Each is rendered with two seeds, which
/// gives its per-pixel noise variance σ² = Var(a − b)/2 and the standard error of its
/// mean σ/√N. Undenoised, Cycles' mean agrees with fumee's path tracer within 4
/// standard errors of the difference plus 0.5 % (the agreement of the two renderers
/// measured on every scene kind). Denoised from the same samples, the mean stays within
/// a stated bias tolerance of 1 % of the undenoised mean (plus 4 standard errors:
/// OpenImageDenoise does not preserve the mean exactly), and the noise variance is at
/// most a quarter of the undenoised one.
#[test]
fn bpy_cycles_with_and_without_openimagedenoise() {
    let bpy = match fumee::cycles::find_bpy_runner() {
        Ok(b) => b,
        Err(e) => {
            eprintln!("skipped: bpy not found: {e}");
            return;
        }
    };
    let d = tempfile::tempdir().unwrap();
    let scene = r#"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 22
resolution = [48, 48]

[[light]]
type = "sun"
direction_to_sun = [0.6, 0.2, 0.775]
irradiance = 3.0

[[light]]
type = "environment"
radiance = 0.1

[[quad]]
corner = [-2, -2, -0.05]
edge_u = [4, 0, 0]
edge_v = [0, 4, 0]
albedo = 0.5

[[volume]]
file = "VOLUMES/slab.vdb"
density_scale = 4.0
albedo = 0.9
anisotropy = 0.3
"#;
    write_scene(d.path(), scene);
    let mut tf = 0.0;
    for seed in ["1", "2"] {
        let t0 = Instant::now();
        let o = fumee_in(
            d.path(),
            &[
                "render",
                "scene.toml",
                "--spp",
                "256",
                "--seed",
                seed,
                "-o",
                &format!("f{seed}.exr"),
            ],
        );
        tf += t0.elapsed().as_secs_f64();
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let mut tc = [0.0; 2];
    for (k, (tag, denoise)) in [("u", false), ("d", true)].into_iter().enumerate() {
        for seed in ["1", "2"] {
            let out = format!("{tag}{seed}.exr");
            let mut args = vec![
                "cycles",
                "scene.toml",
                "-o",
                "s.py",
                "--run",
                "--bpy",
                "--spp",
                "64",
                "--seed",
                seed,
                "--output",
                &out,
            ];
            if denoise {
                args.push("--denoise");
            }
            let t0 = Instant::now();
            let o = fumee_in(d.path(), &args);
            tc[k] += t0.elapsed().as_secs_f64();
            let e = stderr(&o);
            assert!(o.status.success(), "{e}");
            let said = common::stdout(&o);
            assert_eq!(
                said.contains("denoised with OpenImageDenoise"),
                denoise,
                "{said}"
            );
            assert!(e.contains(&format!("bpy {}", bpy.version)), "{e}");
            assert!(!e.contains("half a voxel"), "{e}");
        }
    }
    let read = |f: &str| fumee::film::read_exr(d.path().join(f)).unwrap();
    let (f1, f2, u1, u2, d1, d2) = (
        read("f1.exr"),
        read("f2.exr"),
        read("u1.exr"),
        read("u2.exr"),
        read("d1.exr"),
        read("d2.exr"),
    );
    let n = u1.pixels.len() as f64;
    let (vf, vu, vd) = (
        noise_variance(&f1, &f2),
        noise_variance(&u1, &u2),
        noise_variance(&d1, &d2),
    );
    let (mf, mu, md) = (mean_of(&f1), mean_of(&u1), mean_of(&d1));
    let (se_f, se_u) = ((vf / n).sqrt(), (vu / n).sqrt());
    eprintln!(
        "cycles-e2e bpy {} smoke slab: fumee 256 spp mean {mf:.5} (noise sd {:.4}), Cycles 64 spp mean {mu:.5} (noise sd {:.4}, ratio to fumee {:.4}), OpenImageDenoise mean {md:.5} (noise sd {:.4}, ratio to undenoised {:.4}, noise variance ratio {:.4}); time fumee {tf:.1} s, Cycles {:.1} s, denoised {:.1} s (2 renders each)",
        bpy.version,
        vf.sqrt(),
        vu.sqrt(),
        mu / mf,
        vd.sqrt(),
        md / mu,
        vd / vu,
        tc[0],
        tc[1],
    );
    assert!(
        vu > 0.0,
        "the undenoised render has no noise: nothing to denoise"
    );
    assert!(
        (mu - mf).abs() <= 4.0 * (se_u * se_u + se_f * se_f).sqrt() + 0.005 * mf,
        "Cycles mean {mu} against fumee {mf}"
    );
    assert!(
        (md - mu).abs() <= 4.0 * se_u + 0.01 * mu,
        "denoised mean {md} against undenoised {mu}"
    );
    assert!(vd <= 0.25 * vu, "denoised noise variance {vd} against {vu}");
}

/// `--denoise` with the `blender` on PATH: refused before rendering (exit 2, no image,
/// a message naming OpenImageDenoise and `--bpy`) when that Blender is built without
/// OpenImageDenoise (Debian's 3.4), else a denoised image.
#[test]
fn denoise_with_blender_on_path() {
    let Ok(o) = Command::new("blender")
        .args([
            "-b",
            "--factory-startup",
            "--python-expr",
            "import _cycles; print('FUMEE_OIDN', bool(_cycles.with_openimagedenoise))",
        ])
        .output()
    else {
        eprintln!("skipped: blender not installed");
        return;
    };
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let with_oidn = match text.lines().find_map(|l| l.strip_prefix("FUMEE_OIDN ")) {
        Some("True") => true,
        Some("False") => false,
        _ => panic!("blender did not say whether it has OpenImageDenoise: {text}"),
    };
    let d = tempfile::tempdir().unwrap();
    write_scene(
        d.path(),
        r#"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
resolution = [16, 16]

[[light]]
type = "environment"
radiance = 1.0

[[quad]]
corner = [-2, -2, 0]
edge_u = [4, 0, 0]
edge_v = [0, 4, 0]
"#,
    );
    let o = fumee_in(
        d.path(),
        &[
            "cycles",
            "scene.toml",
            "-o",
            "s.py",
            "--run",
            "--blender",
            "blender",
            "--denoise",
            "--spp",
            "2",
            "--output",
            "out.exr",
        ],
    );
    let e = stderr(&o);
    if with_oidn {
        assert!(o.status.success(), "{e}");
        assert!(common::stdout(&o).contains("denoised with OpenImageDenoise"));
    } else {
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(e.contains("OpenImageDenoise") && e.contains("--bpy"), "{e}");
        assert!(!d.path().join("out.exr").exists());
    }
}
