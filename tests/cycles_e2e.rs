//! End to end against Blender Cycles: the same small scenes rendered by fumee and by
//! Cycles (`fumee cycles --run`), compared with `fumee compare`. The tolerance comes from
//! both renders' noise, estimated from two seeds each.
//!
//! Runs when `blender` is on PATH or python3 can import bpy (FUMEE_CYCLES_RUNNER=bpy or
//! =blender picks one when both are there); otherwise each test prints
//! "skipped: blender not installed" and passes.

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
        && let Ok(o) = Command::new("python3")
            .args(["-c", "import bpy; print(bpy.app.version_string)"])
            .output()
        && o.status.success()
    {
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        if let Some(v) = version_of(text.lines().last().unwrap_or("")) {
            return Some(Target {
                args: vec!["--bpy"],
                version: v,
                label: format!("bpy {}", text.trim()),
            });
        }
    }
    None
}

macro_rules! need_blender {
    () => {
        match target() {
            Some(t) => t,
            None => {
                eprintln!("skipped: blender not installed (neither `blender` on PATH nor python3 -c 'import bpy')");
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
