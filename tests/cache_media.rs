//! The volume cache in anisotropic (Henyey–Greenstein) smoke, with records of the
//! view-weighted irradiance `Ẽ = ∫ L 4π p(ω → ω_o) dω` (`cache::view_phase`), and in
//! smoke of chromatic extinction, checked against closed forms and the path tracer.

mod common;

use common::{image_mean, render, smoke_mask, write_scene};
use fumee::film::{Image, compare};

fn copy_volume(dir: &std::path::Path, name: &str) {
    std::fs::copy(common::volumes().join(name), dir.join(name)).unwrap();
}

/// A white furnace (albedo 1, uniform environment) has L = 0.7 everywhere whatever the
/// phase function, so Ẽ = 4π · 0.7 and the image is 0.7: this checks the records'
/// mixture weights (uniform and HG halves, balance heuristic) and that the zones'
/// model adds no spurious gradient in the forward peak. Measured 0.9999 (g = 0.9) and
/// 1.0002 (g = −0.5) of 0.7 at 24×24, 2 spp; the bound is the isotropic furnace's.
#[test]
fn white_furnace_holds_in_anisotropic_smoke() {
    let dir = tempfile::tempdir().unwrap();
    copy_volume(dir.path(), "blob.vdb");
    for g in [0.9, -0.5] {
        let scene = write_scene(
            dir.path(),
            &format!(
                r#"
[camera]
position = [0, -2.5, 0.3]
look_at = [0, 0, 0]
fov = 30
resolution = [24, 24]
[render]
method = "cached"
spp = 2
[[volume]]
file = "blob.vdb"
density_scale = 12
albedo = 1
anisotropy = {g}
[[light]]
type = "environment"
radiance = 0.7
"#
            ),
        );
        let (img, stats) = render(&scene);
        let m = image_mean(&img);
        eprintln!("g = {g}: furnace mean {m} (0.7 expected)");
        assert!((m / 0.7 - 1.0).abs() < 0.02, "g = {g}: furnace mean {m}");
        assert!(stats.cache.unwrap().records > 10);
    }
}

/// The blob under a sun and a point light with `volume_bounces = 0`: the image is single
/// scattering, which the cached method computes per lookup from the delta lights with
/// the exact phase value toward the camera (records hold no scattered light then).
/// It must equal the path tracer's, and the phase function must matter: the same scene
/// isotropic differs by far more than the bound.
#[test]
fn single_scattering_toward_the_camera_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    copy_volume(dir.path(), "blob.vdb");
    let scene = |method: &str, spp: u32, g: f32| {
        write_scene(
            dir.path(),
            &format!(
                r#"
[camera]
position = [0, -2.5, 0.3]
look_at = [0, 0, 0]
fov = 30
resolution = [32, 32]
[render]
method = "{method}"
spp = {spp}
volume_bounces = 0
[[volume]]
file = "blob.vdb"
density_scale = 4
albedo = 0.9
anisotropy = {g}
[[light]]
type = "sun"
direction_to_sun = [0.3, 0.8, 0.5]
irradiance = 3
[[light]]
type = "point"
position = [-0.8, -0.9, 0.4]
power = 40
"#
            ),
        )
    };
    let (reference, _) = render(&scene("path", 1024, 0.6));
    let (cached, _) = render(&scene("cached", 16, 0.6));
    let (isotropic, _) = render(&scene("path", 128, 0.0));
    let mask = smoke_mask(&reference, 0.98);
    let m = compare(&cached, &reference, Some(&mask)).unwrap();
    let iso = compare(&isotropic, &reference, Some(&mask)).unwrap();
    eprintln!("cached vs path, g = 0.6: {m:?}\nisotropic vs g = 0.6: {iso:?}");
    // Measured: mean ratio 1.005, relative RMSE 4.6 % (mostly the reference's own noise:
    // two 512-spp path renders differ by 9.5 % per pixel, so the 1024-spp mean carries
    // ~0.3 % of noise; the lattice blends the point light's visibility). The isotropic
    // image is 16 % darker in mean, 50 % off per pixel.
    assert!(
        (m.mean_ratio - 1.0).abs() < 0.015,
        "mean ratio {}",
        m.mean_ratio
    );
    assert!(m.relative_rmse < 0.10, "relative RMSE {}", m.relative_rmse);
    assert!(
        (iso.mean_ratio - 1.0).abs() > 0.1,
        "the phase function barely matters here: {}",
        iso.mean_ratio
    );
}

/// The Mantaflow frame under the default sun and sky, all bounces, forward (g = 0.6) and
/// backward (g = −0.5) smoke: cached against a 2 × 512-spp path reference on smoke
/// pixels.
#[test]
fn sunlit_plume_agrees_with_the_path_tracer_in_anisotropic_smoke() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("fluid_data_0040.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    for g in [0.6, -0.5] {
        let scene = |method: &str, spp: u32, seed: u64| {
            write_scene(
                dir.path(),
                &format!(
                    r#"
[camera]
resolution = [48, 36]
[render]
method = "{method}"
spp = {spp}
seed = {seed}
[[volume]]
file = "smoke.vdb"
anisotropy = {g}
"#
                ),
            )
        };
        let (reference, _) = render(&scene("path", 1024, 1));
        let (cached, stats) = render(&scene("cached", 4, 2));
        let mask = smoke_mask(&reference, 0.95);
        let m = compare(&cached, &reference, Some(&mask)).unwrap();
        eprintln!("g = {g}: cached vs path {m:?}\n{:?}", stats.cache);
        // Measured here: mean ratio 0.995 (g = 0.6) and 1.002 (g = −0.5), relative RMSE
        // 4.7 % and 4.1 % (with the reference's own noise). On the suite's plume at
        // 72×96: mean bias +0.04 % and +0.22 %, per-pixel error 4.3 % and 1.7 % net of a
        // 2 × 1024-spp reference's noise.
        assert!(
            (m.mean_ratio - 1.0).abs() < 0.015,
            "g = {g}: mean ratio {}",
            m.mean_ratio
        );
        assert!(
            m.relative_rmse < 0.10,
            "g = {g}: relative RMSE {}",
            m.relative_rmse
        );
    }
}

/// Per-channel means over the masked pixels.
fn channel_means(img: &Image, mask: &[bool]) -> [f64; 3] {
    let mut sum = [0.0f64; 3];
    for (p, _) in img.pixels.iter().zip(mask).filter(|(_, m)| **m) {
        for c in 0..3 {
            sum[c] += p[c] as f64;
        }
    }
    sum
}

/// The Mantaflow frame with chromatic extinction (σ_s = [4, 8, 12], σ_a = [3, 1, 0.3] per
/// unit density) under the default sun and sky: each channel's mean over the smoke
/// pixels agrees with the path tracer's. Measured here +0.6 %, +0.5 %, −0.7 %; on the
/// suite's plume view +0.6 %, +1.1 %, +1.6 % (48×64 against 2 × 1024 spp); the grey smoke of the blue channel's coefficients alone is +0.7 %, the
/// cache's own bias at albedo 0.98. With the delta lights' transmittance taken from the
/// luminance of τ the blue channel was +7.9 %.
#[test]
fn chromatic_extinction_agrees_with_the_path_tracer_per_channel() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("fluid_data_0040.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    let scene = |method: &str, spp: u32| {
        write_scene(
            dir.path(),
            &format!(
                r#"
[camera]
resolution = [48, 36]
[render]
method = "{method}"
spp = {spp}
[[volume]]
file = "smoke.vdb"
sigma_s = [4, 8, 12]
sigma_a = [3, 1, 0.3]
"#
            ),
        )
    };
    let (reference, _) = render(&scene("path", 1024));
    let (cached, _) = render(&scene("cached", 8));
    let mask = smoke_mask(&reference, 0.95);
    let (r, c) = (
        channel_means(&reference, &mask),
        channel_means(&cached, &mask),
    );
    for k in 0..3 {
        let ratio = c[k] / r[k];
        eprintln!("channel {k}: cached / path {ratio}");
        assert!((ratio - 1.0).abs() < 0.03, "channel {k}: ratio {ratio}");
    }
}

/// The Mantaflow frame's flame (emission grid "flame", orange) at dusk: cached against
/// the path tracer in mean over the smoke pixels. Near the flame a path's emitted light
/// becomes a source at its first scattering, not where the smoke glows, so the zones
/// there are capped (`emission_radius_voxels`). Measured on the suite's flame family
/// (72×96, 16 spp, 2 × 1024-spp reference): +0.07 % mean bias with the cap, +1.84 %
/// without; here (36×48) 0.997 with it, and without it 1.013 over the whole image.
#[test]
fn flame_light_agrees_with_the_path_tracer() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("fluid_data_0040.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    let scene = |method: &str, spp: u32| {
        write_scene(
            dir.path(),
            &format!(
                r#"
[camera]
position = [2.4, -3.9, 2.3]
look_at = [1.0, 1.45, 1.35]
fov = 34
resolution = [36, 48]
[render]
method = "{method}"
spp = {spp}
[[volume]]
file = "smoke.vdb"
density_scale = 10
[volume.emission]
grid = "flame"
scale = 1.5
colour = [1.0, 0.45, 0.12]
[[light]]
type = "sun"
direction_to_sun = [0.8, -0.3, 0.25]
irradiance = 0.6
[[light]]
type = "environment"
radiance = 0.01
"#
            ),
        )
    };
    let (reference, _) = render(&scene("path", 1024));
    let (cached, _) = render(&scene("cached", 16));
    let mask = smoke_mask(&reference, 0.95);
    let m = compare(&cached, &reference, Some(&mask)).unwrap();
    eprintln!("flame: cached vs path {m:?}");
    assert!(
        (m.mean_ratio - 1.0).abs() < 0.01,
        "mean ratio {}",
        m.mean_ratio
    );
}
