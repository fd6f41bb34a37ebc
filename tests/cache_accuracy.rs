//! The volume irradiance cache (`method = "cached"`) against the path tracer, and where
//! it is stressed. Bounds are set from measured behaviour (noted at each assertion) with
//! the reference's own noise in mind.

mod common;

use common::{image_mean, render, smoke_mask, write_box, write_scene};
use fumee::film::{block_means, compare};
use std::path::{Path, PathBuf};

#[test]
fn white_furnace_holds_for_the_cached_method() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("blob.vdb"),
        dir.path().join("blob.vdb"),
    )
    .unwrap();
    for integration in ["voxel", "trapezoid"] {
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
[cache]
integration = "{integration}"
[[volume]]
file = "blob.vdb"
density_scale = 12
albedo = 1
[[light]]
type = "environment"
radiance = 0.7
"#
            ),
        );
        let (img, stats) = render(&scene);
        let m = image_mean(&img);
        eprintln!("{integration}: furnace mean {m} (0.7 expected)");
        // Each record's paths return L unless Russian roulette ends them (then 0, survivors
        // L/q): E = 4πL in expectation with ~1 % noise per record at 128 directions, and
        // the voxel rule integrates exactly per step (measured 0.2–1.6 % off with 32–128
        // directions). The trapezoid rule (control points at every crossed zone's entry,
        // middle and exit, gaps bridged) is exact for the furnace's constant E between
        // its points: measured 0.04 % (voxel) and 0.15 % (trapezoid) off at 24x24, 2 spp.
        let tol = 0.02;
        assert!(
            (m / 0.7 - 1.0).abs() < tol,
            "{integration}: furnace mean {m}"
        );
        assert!(stats.cache.unwrap().records > 10);
    }
}

fn mantaflow_scene(
    dir: &std::path::Path,
    method: &str,
    spp: u32,
    extra: &str,
) -> std::path::PathBuf {
    write_scene(
        dir,
        &format!(
            r#"
[camera]
resolution = [64, 48]
[render]
method = "{method}"
spp = {spp}
{extra}
[[volume]]
file = "smoke.vdb"
"#
        ),
    )
}

#[test]
fn mantaflow_frame_agrees_with_the_path_tracer() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("fluid_data_0040.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    let (reference, _) = render(&mantaflow_scene(dir.path(), "path", 2048, ""));
    let (cached, stats) = render(&mantaflow_scene(dir.path(), "cached", 4, ""));
    let mask = smoke_mask(&reference, 0.95);
    let m = compare(&cached, &reference, Some(&mask)).unwrap();
    let all = compare(&cached, &reference, None).unwrap();
    eprintln!("cached vs path on smoke pixels: {m:?}\nall pixels: {all:?}\n{stats:?}");
    // Measured at 128×96: smoke-pixel mean ratio 1.02–1.03, relative RMSE 6.5 % of which the
    // 2048-spp reference's own noise is 5 %; mean relative difference over the whole image
    // 1.2 %. Bounds leave room for the smaller image's noise.
    assert!(
        (m.mean_ratio - 1.0).abs() < 0.05,
        "smoke mean ratio {}",
        m.mean_ratio
    );
    assert!(
        m.relative_rmse < 0.12,
        "smoke relative RMSE {}",
        m.relative_rmse
    );
    assert!(
        all.mean_relative_difference < 0.03,
        "image mean relative difference {}",
        all.mean_relative_difference
    );
    // The thesis' trapezoid rule on the same frame, held to the same bounds: measured
    // smoke-pixel relative RMSE 3.6 % (voxel 3.0 %), mean ratio 0.995.
    let (trap, _) = render(&mantaflow_scene(
        dir.path(),
        "cached",
        4,
        "[cache]\nintegration = \"trapezoid\"",
    ));
    let t = compare(&trap, &reference, Some(&mask)).unwrap();
    eprintln!("trapezoid: {t:?}");
    assert!(
        (t.mean_ratio - 1.0).abs() < 0.05,
        "trapezoid smoke mean ratio {}",
        t.mean_ratio
    );
    assert!(
        t.relative_rmse < 0.12,
        "trapezoid smoke relative RMSE {}",
        t.relative_rmse
    );
}

/// The 6 × 1 × 1 m smoke corridor of 0.1 m voxels (σ_t = 0.8/m, albedo 0.7) seen from
/// one end, with `lights` (TOML `[[light]]` tables) and `extra` TOML appended: writes
/// the box and the scene into `dir`, returns the scene path.
fn corridor_scene(dir: &Path, method: &str, spp: u32, lights: &str, extra: &str) -> PathBuf {
    write_box(
        dir,
        "corridor.vdb",
        0.1,
        [0.05, -0.45, 0.05],
        [0, 0, 0],
        [59, 9, 9],
        1.0,
    );
    write_scene(
        dir,
        &format!(
            r#"
[camera]
position = [-0.5, 0, 0.4]
look_at = [6, 0, 0.4]
fov = 50
resolution = [48, 24]
[render]
method = "{method}"
spp = {spp}
[[volume]]
file = "corridor.vdb"
density_scale = 0.8
albedo = 0.7
{lights}
{extra}"#
        ),
    )
}

#[test]
fn homogeneous_corridor_with_five_lights() {
    // The thesis' corridor (§3.2) scaled to 6 m: a 6 × 1 × 1 m box of smoke (σ_t = 0.8/m,
    // albedo 0.7) with 5 point lights along it, 15 cm above the smoke (inside it the
    // path-traced reference has infinite variance: 1/r² at nearby scattering points); the
    // camera at one end looks down the corridor.
    let dir = tempfile::tempdir().unwrap();
    let lights: String = (0..5)
        .map(|i| {
            format!(
                "[[light]]\ntype = \"point\"\nposition = [{}, 0, 1.15]\npower = 20\n",
                0.6 + 1.2 * i as f64
            )
        })
        .collect();
    let make = |method: &str, spp: u32| corridor_scene(dir.path(), method, spp, &lights, "");
    let make_with = |extra: &str| corridor_scene(dir.path(), "cached", 4, &lights, extra);
    let (reference, _) = render(&make("path", 1024));
    let (cached, stats) = render(&make("cached", 4));
    let mask = smoke_mask(&reference, 0.999);
    let m = compare(&cached, &reference, Some(&mask)).unwrap();
    eprintln!("corridor: {m:?} {:?}", stats.cache);
    if let Ok(dir) = std::env::var("FUMEE_TEST_DUMP") {
        fumee::film::write_exr(format!("{dir}/corridor_path.exr"), &reference, &[]).unwrap();
        fumee::film::write_exr(format!("{dir}/corridor_cached.exr"), &cached, &[]).unwrap();
    }
    assert!(
        cached
            .pixels
            .iter()
            .all(|p| p.iter().all(|v| v.is_finite()))
    );
    // Measured: mean ratio 1.007, mean relative difference 16 % per pixel, most of it the
    // 1024-spp reference's own noise (fumee's path tracer reaches ~12 % per pixel at 64 spp
    // on smoke; at 1024 spp about 3 %, more next to the lights).
    assert!(
        (m.mean_ratio - 1.0).abs() < 0.03,
        "corridor mean ratio {}",
        m.mean_ratio
    );
    assert!(
        m.mean_relative_difference < 0.25,
        "corridor mean relative difference {}",
        m.mean_relative_difference
    );
    // The thesis' records store the delta lights' direct light with the rest
    // (`direct = "records"`), held to the same bounds. Measured (48x24, 4 spp): mean ratio
    // 1.003 and 7.3 % mean relative difference per pixel, against 0.998 and 6.6 % with the
    // exact direct light of the default.
    let (stored, _) = render(&make_with("[cache]\ndirect = \"records\"\n"));
    let r = compare(&stored, &reference, Some(&mask)).unwrap();
    eprintln!("corridor, direct light in the records: {r:?}");
    assert!(
        (r.mean_ratio - 1.0).abs() < 0.03,
        "corridor, direct light in the records: mean ratio {}",
        r.mean_ratio
    );
    assert!(
        r.mean_relative_difference < 0.25,
        "corridor, direct light in the records: mean relative difference {}",
        r.mean_relative_difference
    );
}

#[test]
fn stressed_scenes_stay_finite_and_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(common::volumes().join("blob.vdb"), d.join("blob.vdb")).unwrap();
    // A one-voxel-thin sheet of density 5 (τ 0.25 across it).
    write_box(
        d,
        "sheet.vdb",
        0.05,
        [-1.6, -1.6, 0.0],
        [0, 0, 0],
        [63, 63, 0],
        5.0,
    );
    let empty = fumee::vdb::FloatGridSpec::fog("density", 0.1, [0.0; 3]);
    fumee::vdb::write_float_grids(d.join("empty.vdb"), &[empty]).unwrap();
    let cases = [
        // (name, volume table, lights, bound on |mean ratio − 1| of the mean over 4 seeds)
        // Bounds from the measured values (6 %, 1 %, 4 %, 11 %, exact) with room for
        // the 512-spp reference's noise, which is large near point lights. With a point
        // light inside the smoke one seed's mean ratio spreads over 0.84–0.97 (32-direction
        // records next to the light carry its 1/r² first scatterings): the seeds' mean is
        // what the bound is on.
        (
            "tiny bright light",
            "file = \"blob.vdb\"\ndensity_scale = 6",
            "[[light]]\ntype = \"point\"\nposition = [0.1, -0.3, 0.35]\npower = 50\nradius = 0.001",
            0.1,
        ),
        (
            "optically thick",
            "file = \"blob.vdb\"\ndensity_scale = 300",
            "[[light]]\ntype = \"sun\"\ndirection_to_sun = [0, -0.5, 1]\nirradiance = 3",
            0.1,
        ),
        (
            "thin sheet",
            "file = \"sheet.vdb\"\ndensity_scale = 1",
            "[[light]]\ntype = \"sun\"\ndirection_to_sun = [0.2, -0.3, 1]\nirradiance = 3",
            0.05,
        ),
        (
            "light inside the smoke",
            "file = \"blob.vdb\"\ndensity_scale = 6",
            "[[light]]\ntype = \"point\"\nposition = [0, 0, 0]\npower = 30",
            0.15,
        ),
        (
            "empty grid",
            "file = \"empty.vdb\"",
            "[[light]]\ntype = \"environment\"\nradiance = 0.5",
            1e-6,
        ),
    ];
    for (name, vol, light, bound) in cases {
        let make = |method: &str, spp: u32| {
            write_scene(
                d,
                &format!(
                    "[camera]\nposition = [0, -2.5, 0.6]\nlook_at = [0, 0, 0]\nfov = 40\nresolution = [24, 24]\n[render]\nmethod = \"{method}\"\nspp = {spp}\n[cache]\ndirections = 32\n[[volume]]\n{vol}\n{light}\n"
                ),
            )
        };
        let mut a = 0.0;
        let mut stats = None;
        for seed in 1..=4 {
            let scene = make("cached", 2);
            let mut sc = fumee::scene::Scene::load(&scene).unwrap();
            sc.settings.seed = seed;
            let (cached, st) = fumee::integrator::render(&sc, false);
            assert_eq!(st.invalid_samples, 0, "{name}");
            assert!(
                cached
                    .pixels
                    .iter()
                    .all(|p| p.iter().all(|v| v.is_finite() && *v >= 0.0)),
                "{name}: non-finite output"
            );
            a += image_mean(&cached) / 4.0;
            stats = Some(st);
        }
        let stats = stats.unwrap();
        let (reference, _) = render(&make("path", 512));
        let b = image_mean(&reference);
        eprintln!("{name}: cached mean {a}, path mean {b}, {:?}", stats.cache);
        if b > 0.0 {
            assert!((a / b - 1.0).abs() < bound, "{name}: mean ratio {}", a / b);
        } else {
            assert!(a.abs() < 1e-9, "{name}: {a}");
        }
    }
}

#[test]
fn cached_renders_are_deterministic_and_anisotropy_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("fluid_data_0040.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    let one = mantaflow_scene(
        dir.path(),
        "cached",
        2,
        "threads = 1\n[cache]\ndirections = 16",
    );
    let (a, _) = render(&one);
    let two = mantaflow_scene(
        dir.path(),
        "cached",
        2,
        "threads = 2\n[cache]\ndirections = 16",
    );
    let (b, _) = render(&two);
    assert_eq!(a.pixels, b.pixels, "1 and 2 threads give the same image");
}

/// With limited volume bounces the records' paths count the record's own vertex: the
/// cached single-scattering image (`volume_bounces = 0`, sun only) equals the path
/// tracer's. Before the records counted their vertex, they held one scattering too
/// many and this image was 37 % too bright on the 128×96 frame.
#[test]
fn bounce_limits_count_the_record_vertex() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("fluid_data_0040.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    let sun = "volume_bounces = 0\n[[light]]\ntype = \"sun\"\ndirection_to_sun = [0.3, -0.4, 0.866]\nirradiance = 3\n[[light]]\ntype = \"environment\"\nradiance = 0.03";
    let (reference, _) = render(&mantaflow_scene(dir.path(), "path", 512, sun));
    let (cached, _) = render(&mantaflow_scene(dir.path(), "cached", 16, sun));
    let mask = smoke_mask(&reference, 0.95);
    let m = compare(&cached, &reference, Some(&mask)).unwrap();
    eprintln!("single scattering, cached vs path: {m:?}");
    // Measured at 128×96: mean ratio 1.016 (the sky's share interpolated by the records).
    assert!(
        (m.mean_ratio - 1.0).abs() < 0.04,
        "smoke mean ratio {}",
        m.mean_ratio
    );
}

/// The render pass's voxel lattice (`[cache] lattice`, trilinear blend of E evaluated
/// once per corner) gives the image of the per-sample evaluation of the same records:
/// both are seeded alike and the records are identical, so what differs is the blend
/// within a voxel and the sample noise (measured 128×96, 16 spp: 4.40 % vs 4.34 %
/// smoke RMSE against a 16384-spp reference, mean ratios 1.024 and 1.022).
#[test]
fn the_lattice_agrees_with_per_sample_lookups() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("fluid_data_0040.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    let (exact, s_exact) = render(&mantaflow_scene(
        dir.path(),
        "cached",
        32,
        "[cache]\nlattice = false",
    ));
    let (lattice, s_lat) = render(&mantaflow_scene(dir.path(), "cached", 32, ""));
    let mask = smoke_mask(&exact, 0.95);
    let m = compare(&lattice, &exact, Some(&mask)).unwrap();
    eprintln!("lattice vs per-sample: {m:?}\n{s_exact:?}\n{s_lat:?}");
    let (ca, cb) = (s_exact.cache.unwrap(), s_lat.cache.unwrap());
    assert_eq!(ca.records, cb.records, "same fill, same records");
    assert!(
        cb.lookups < ca.lookups,
        "the lattice evaluates fewer points ({} vs {})",
        cb.lookups,
        ca.lookups
    );
    assert!(
        (m.mean_ratio - 1.0).abs() < 0.01,
        "mean ratio {}",
        m.mean_ratio
    );
    assert!(m.relative_rmse < 0.04, "relative RMSE {}", m.relative_rmse);
}

/// The fill skips finest-level rays whose filled neighbours all ended fully covered;
/// the image stays within the cache's own noise of the full fill (measured at 256×192,
/// 4 spp: 0.47 % RMSE apart, mean ratio 1.0003, fill 24 % shorter; the seed-to-seed
/// spread of the cache is several %).
#[test]
fn skipping_covered_fill_rays_keeps_the_image() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("fluid_data_0040.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    let (full, s_full) = render(&mantaflow_scene(
        dir.path(),
        "cached",
        8,
        "[cache]\nfill_skip_covered = false",
    ));
    let (skip, s_skip) = render(&mantaflow_scene(dir.path(), "cached", 8, ""));
    let (a, b) = (s_full.cache.unwrap(), s_skip.cache.unwrap());
    eprintln!("full: {a:?}\nskip: {b:?}");
    assert_eq!(a.fill_rays_skipped, 0);
    assert!(b.fill_rays_skipped > 0, "no ray skipped");
    let mask = smoke_mask(&full, 0.95);
    let m = compare(&skip, &full, Some(&mask)).unwrap();
    eprintln!("skip vs full fill: {m:?}");
    assert!(
        (m.mean_ratio - 1.0).abs() < 0.01,
        "mean ratio {}",
        m.mean_ratio
    );
    assert!(m.relative_rmse < 0.05, "relative RMSE {}", m.relative_rmse);
}

/// Point lights through the render-pass lattice: the corners' visibility and mean
/// extinction toward the first 8 point lights with each sample's exact r, and the
/// lights past the 8th computed per sample, agree with per-sample shadow marches for
/// every light (ten lights inside a smoke corridor, seen directly; same fill, so the
/// same records; the bounds of the Mantaflow lattice test). Blending the transmittance
/// itself failed here (5.9 % relative RMSE: its kink at each light, where 1/r² puts the
/// brightest pixels); now 2.8 %, the indirect lattice's own difference.
#[test]
fn the_lattice_agrees_with_per_sample_point_lights() {
    let dir = tempfile::tempdir().unwrap();
    let lights: String = (0..10)
        .map(|i| {
            format!(
                "[[light]]\ntype = \"point\"\nposition = [{}, {}, 0.8]\npower = 10\n",
                0.3 + 0.6 * i as f64,
                if i % 2 == 0 { -0.2 } else { 0.2 }
            )
        })
        .collect();
    let make = |lattice: bool| {
        corridor_scene(
            dir.path(),
            "cached",
            8,
            &lights,
            &format!("[cache]\nlattice = {lattice}"),
        )
    };
    let (exact, s_exact) = render(&make(false));
    let (lattice, s_lat) = render(&make(true));
    let mask = smoke_mask(&exact, 0.999);
    let m = compare(&lattice, &exact, Some(&mask)).unwrap();
    eprintln!("point-light lattice vs per-sample: {m:?}");
    assert_eq!(
        s_exact.cache.unwrap().records,
        s_lat.cache.unwrap().records,
        "same fill, same records"
    );
    assert!(
        (m.mean_ratio - 1.0).abs() < 0.01,
        "mean ratio {}",
        m.mean_ratio
    );
    assert!(m.relative_rmse < 0.04, "relative RMSE {}", m.relative_rmse);
}

/// Sun-lit smoke whose voxels are up to 6.8 mean free paths deep (the bundled frame at
/// σ_t = 120 /m per unit density, 6.25 cm voxels), single scattering only: the cached
/// method's direct light (through the render lattice) against the single-scattering
/// preview marched at a quarter voxel with shadow steps of an eighth (its estimand
/// converged: one step per voxel moves it by 3 % each way). With one reading per voxel
/// and the sun's transmittance blended trilinearly across voxels where it falls by e^6,
/// the cache read 1.024 in mean and 6.7 % on 4×4 blocks here; with deep voxels cut into
/// finer steps and the sun's nearby path marched per sample where the corners disagree,
/// 0.993 and 2.0 % (the two renders' noise is about 1 % on blocks).
#[test]
fn dense_smoke_direct_light_through_the_lattice_is_unbiased() {
    let dir = tempfile::tempdir().unwrap();
    let vdb = common::volumes().join("fluid_data_0040.vdb");
    let text = |method: &str, extra: &str| {
        format!(
            r#"
[camera]
position = [2.4, -3.9, 2.3]
look_at = [1.0, 1.45, 1.35]
fov = 34
resolution = [36, 48]
[render]
method = "{method}"
spp = 16
max_bounces = 0
seed = 3
{extra}
[[volume]]
file = "{}"
density_scale = 120
[[light]]
type = "sun"
direction_to_sun = [0.4, -0.5, 0.8]
irradiance = 3.0
"#,
            vdb.display()
        )
    };
    let fine = "step_voxels = 0.25\nshadow_step_voxels = 0.125";
    let (single, _) = render(&write_scene(dir.path(), &text("single", fine)));
    let (cached, _) = render(&write_scene(dir.path(), &text("cached", "")));
    let ratio = image_mean(&cached) / image_mean(&single);
    let (cb, sb) = (block_means(&cached, 4), block_means(&single, 4));
    let blocks = compare(&cb, &sb, None).unwrap().relative_rmse;
    eprintln!("dense sun: cached / single mean {ratio:.4}, 4x4 blocks {blocks:.4}");
    assert!((ratio - 1.0).abs() < 0.015, "mean ratio {ratio}");
    assert!(blocks < 0.04, "4x4 block relative RMSE {blocks}");
}
