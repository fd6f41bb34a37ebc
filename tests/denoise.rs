//! `[render] denoise = true` (Intel Open Image Denoise): the scene key and the command
//! line's override, the clear error without the library (nothing written), the feature
//! images against their closed forms, and — when the library can be loaded — the
//! denoised image against the slab's closed-form radiance. Tests that need the library
//! print a note and return when it is absent (`scripts/install-deps --oidn` installs it).

mod common;

use common::analytic::{single_scatter_reference, write_slab};
use common::{mean_and_se, write_scene};
use std::path::Path;
use std::process::{Command, Output};

/// The slab seen straight down through a 2° field of view (every ray crosses the slab's
/// constant region, within 1° of the vertical: the optical depth differs from the
/// vertical one by < 2e-4), lit by a sun at 30° with E = 3 W/m², σ_t = 4 /m (τ = 1
/// vertically), `albedo`, single scattering; `extra` is appended.
fn slab_scene(spp: u32, albedo: f64, extra: &str) -> String {
    format!(
        r#"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 2
resolution = [64, 64]
[render]
spp = {spp}
volume_bounces = 0
{extra}
[[volume]]
file = "slab.vdb"
density_scale = 4
albedo = {albedo}
[[light]]
type = "sun"
direction_to_sun = [0.5, 0, 0.8660254]
irradiance = 3
"#
    )
}

/// fumee in `dir` with `env` set (and FUMEE_OIDN_LIB removed unless given).
fn fumee_env(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_fumee"));
    c.current_dir(dir).args(args).env_remove("FUMEE_OIDN_LIB");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the fumee binary runs")
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The library, or `None` with a note saying the test is skipped.
fn library_or_skip(test: &str) -> Option<&'static fumee::denoise::Oidn> {
    match fumee::denoise::library() {
        Ok(l) => Some(l),
        Err(e) => {
            eprintln!("note: skipping {test}: Open Image Denoise is not installed here ({e})");
            None
        }
    }
}

#[test]
fn a_bad_denoise_value_is_an_error_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    write_slab(dir.path());
    for bad in ["\"yes\"", "1", "[true]"] {
        write_scene(dir.path(), &slab_scene(1, 1.0, &format!("denoise = {bad}")));
        let out = fumee_env(dir.path(), &["render", "scene.toml", "-o", "out.exr"], &[]);
        assert_eq!(out.status.code(), Some(2), "denoise = {bad}");
        let err = common::stderr(&out);
        assert!(
            err.contains("scene.toml") && err.contains("render.denoise must be true or false"),
            "denoise = {bad}: {err}"
        );
        assert_eq!(files_in(dir.path()), vec!["scene.toml", "slab.vdb"]);
    }
    let out = fumee_env(
        dir.path(),
        &["render", "scene.toml", "--denoise=maybe", "-o", "out.exr"],
        &[],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(common::stderr(&out).contains("--denoise"));
}

#[test]
fn without_the_library_denoise_fails_before_rendering_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    write_slab(dir.path());
    write_scene(dir.path(), &slab_scene(1, 1.0, "denoise = true"));
    let missing = dir.path().join("no").join("libOpenImageDenoise.so.1");
    let missing = missing.to_str().unwrap();
    let out = fumee_env(
        dir.path(),
        &["render", "scene.toml", "-o", "out.exr"],
        &[("FUMEE_OIDN_LIB", missing)],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = common::stderr(&out);
    for part in [
        "render.denoise = true",
        "Open Image Denoise",
        missing,
        "no such file",
        "scripts/install-deps --oidn",
    ] {
        assert!(err.contains(part), "missing {part:?} in: {err}");
    }
    assert!(!err.contains("rendered"), "{err}");
    assert_eq!(files_in(dir.path()), vec!["scene.toml", "slab.vdb"]);

    // --denoise=false overrides the scene: no library needed, no `_noisy.exr`.
    let out = fumee_env(
        dir.path(),
        &["render", "scene.toml", "--denoise=false", "-o", "out.exr"],
        &[("FUMEE_OIDN_LIB", missing)],
    );
    assert!(out.status.success(), "{}", common::stderr(&out));
    assert_eq!(
        files_in(dir.path()),
        vec!["out.exr", "out.png", "scene.toml", "slab.vdb"]
    );

    // Nothing in the search order (an empty HOME, no venv): the error lists what was
    // tried. Where the system has the library, the search succeeds and this part is
    // skipped.
    let home = dir.path().join("home");
    std::fs::create_dir(&home).unwrap();
    let out = fumee_env(
        dir.path(),
        &["render", "scene.toml", "--denoise", "-o", "out2.exr"],
        &[
            ("HOME", home.to_str().unwrap()),
            ("FUMEE_BPY_VENV", home.join("venv").to_str().unwrap()),
        ],
    );
    if out.status.success() {
        eprintln!(
            "note: the system's library path has Open Image Denoise: search-order failure not tested"
        );
    } else {
        let err = common::stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{err}");
        for part in [
            "--denoise",
            "site-packages/oidn",
            "libOpenImageDenoise.so.1 (system library path)",
            "libOpenImageDenoise.so.2 (system library path)",
            "FUMEE_OIDN_LIB",
        ] {
            assert!(err.contains(part), "missing {part:?} in: {err}");
        }
        assert!(!dir.path().join("out2.exr").exists());
    }
}

#[test]
fn features_are_the_first_interactions_albedo_and_normal() {
    // Features need no library. The slab alone: A = a (1 − T), T = e^{−τ}, N = 0; over a
    // Lambert floor of albedo ρ facing up: A = T ρ + a (1 − T), N = T ẑ. τ comes from a
    // midpoint march over the slab's tent profile: its error is at most k h/8 per
    // profile end (a kink of slope 1/h straddled by a step of h), so |ΔT| ≤ T k h/4 =
    // 0.012 with k = 4 /m, h = 1/32 m.
    let dir = tempfile::tempdir().unwrap();
    write_slab(dir.path());
    let (a, rho) = (0.8, 0.5);
    let t = (-1.0f64).exp();
    let bound = t * 4.0 / 32.0 / 4.0;
    let floor =
        "[[quad]]\ncorner = [-2, -2, -0.5]\nedge_u = [4, 0, 0]\nedge_v = [0, 4, 0]\nalbedo = 0.5\n";
    for (extra, want_a, want_nz) in [
        ("", a * (1.0 - t), 0.0),
        (floor, t * rho + a * (1.0 - t), t),
    ] {
        let scene = write_scene(dir.path(), &(slab_scene(16, a, "") + extra));
        let scene = fumee::scene::Scene::load(&scene).unwrap();
        let f = fumee::denoise::features(&scene, fumee::denoise::VolumeFeatures::FirstInteraction)
            .expect("features");
        for p in 0..64 * 64 {
            for c in 0..3 {
                let got = f.albedo[3 * p + c] as f64;
                assert!(
                    (got - want_a).abs() <= a * bound + 1e-5,
                    "pixel {p}: albedo {got} vs {want_a}"
                );
            }
            let n = &f.normal[3 * p..3 * p + 3];
            assert!(n[0].abs() < 1e-6 && n[1].abs() < 1e-6, "normal {n:?}");
            assert!(
                (n[2] as f64 - want_nz).abs() <= bound + 1e-5,
                "pixel {p}: normal z {} vs {want_nz}",
                n[2]
            );
        }
        // The surface convention ignores the smoke: ρ under the slab, 0 without a floor.
        let s = fumee::denoise::features(&scene, fumee::denoise::VolumeFeatures::Surface)
            .expect("features");
        let want = if extra.is_empty() { 0.0 } else { rho as f32 };
        assert!(s.albedo.iter().all(|&v| (v - want).abs() < 1e-6));
    }
}

/// Per-pixel relative RMSE of channel means against a constant `reference`.
fn rel_rmse(pixels: &[[f32; 3]], reference: f64) -> f64 {
    let s: f64 = pixels
        .iter()
        .map(|p| (common::analytic::lum(*p) / reference - 1.0).powi(2))
        .sum();
    (s / pixels.len() as f64).sqrt()
}

#[test]
fn denoising_lowers_the_error_against_the_closed_form_and_keeps_the_mean() {
    let Some(lib) = library_or_skip("denoising_lowers_the_error_against_the_closed_form") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    write_slab(dir.path());
    let reference = single_scatter_reference(3.0, 4.0, 1.0, 0.0, 30.0);
    for spp in [1, 4, 16] {
        let scene = write_scene(dir.path(), &slab_scene(spp, 1.0, "denoise = true"));
        let scene = fumee::scene::Scene::load(&scene).unwrap();
        let (noisy, _) = fumee::integrator::render(&scene, false);
        let d = fumee::denoise::denoise(&scene, &noisy).unwrap();
        let e_noisy = rel_rmse(&noisy.pixels, reference);
        let e_denoised = rel_rmse(&d.image.pixels, reference);
        let lum: Vec<f64> = noisy
            .pixels
            .iter()
            .map(|p| common::analytic::lum(*p))
            .collect();
        let (mean_noisy, se) = mean_and_se(&lum);
        let mean_denoised = d.mean_denoised.iter().sum::<f64>() / 3.0;
        eprintln!(
            "OIDN {} {spp} spp: rel. RMSE noisy {e_noisy:.4} denoised {e_denoised:.4}; mean noisy {mean_noisy:.5} ± {se:.5}, denoised {mean_denoised:.5}, closed form {reference:.5}",
            lib.version
        );
        // The noisy image is unbiased: its mean agrees with the closed form.
        assert!(
            (mean_noisy - reference).abs() < 4.5 * se + 1e-3 * reference,
            "{spp} spp: noisy mean {mean_noisy} ± {se} vs {reference}"
        );
        // A denoiser trades variance for bias; on this smooth image it must remove most
        // of the noise: the error falls at least 4-fold (what 16 times the samples give
        // an unbiased estimate). Measured with OIDN 1.4.3: 35x, 21x, 13x at 1, 4, 16 spp.
        assert!(
            e_denoised < 0.25 * e_noisy,
            "{spp} spp: denoised {e_denoised} vs noisy {e_noisy}"
        );
        // The bias it adds to the mean stays within 3 % of the noisy mean (measured:
        // 1.7 %, 0.8 %, 0.1 % at 1, 4, 16 spp), and the denoised mean agrees with the
        // closed form within that plus the noisy mean's 4.5 SE.
        assert!(
            d.relative_bias().abs() < 0.03,
            "{spp} spp: bias {:+.4}",
            d.relative_bias()
        );
        assert!(
            (mean_denoised - reference).abs() < 4.5 * se + 0.03 * reference,
            "{spp} spp: denoised mean {mean_denoised} vs {reference}"
        );
        assert!((d.relative_bias() - (mean_denoised / mean_noisy - 1.0)).abs() < 1e-9);
    }
}

#[test]
fn the_render_command_writes_the_denoised_and_the_noisy_image() {
    if library_or_skip("the_render_command_writes_the_denoised_and_the_noisy_image").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    write_slab(dir.path());
    write_scene(dir.path(), &slab_scene(4, 1.0, ""));
    let out = fumee_env(
        dir.path(),
        &["render", "scene.toml", "--denoise", "-o", "out.exr"],
        &[],
    );
    let err = common::stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("denoised by Open Image Denoise") && err.contains("bias"));
    assert_eq!(
        files_in(dir.path()),
        vec![
            "out.exr",
            "out.png",
            "out_noisy.exr",
            "scene.toml",
            "slab.vdb"
        ]
    );
    let plain = fumee_env(
        dir.path(),
        &["render", "scene.toml", "-o", "plain.exr"],
        &[],
    );
    assert!(plain.status.success());
    // The undenoised image is the render without denoising, bit for bit.
    let noisy = fumee::film::read_exr(dir.path().join("out_noisy.exr")).unwrap();
    let plain = fumee::film::read_exr(dir.path().join("plain.exr")).unwrap();
    assert_eq!(noisy.pixels, plain.pixels);
    let denoised = fumee::film::read_exr(dir.path().join("out.exr")).unwrap();
    assert_ne!(denoised.pixels, noisy.pixels);
    assert!(denoised.aov("denoise_albedo").is_some() && denoised.aov("denoise_normal").is_some());
    let meta = fumee::film::read_exr_metadata(dir.path().join("out.exr")).unwrap();
    let get = |k: &str| meta.iter().find(|(m, _)| m == k).map(|(_, v)| v.clone());
    assert_eq!(get("fumee.noisy_image").as_deref(), Some("out_noisy.exr"));
    let bias = get("fumee.denoise_bias").expect("bias metadata");
    assert!(
        bias.starts_with("mean(denoised) - mean(noisy) RGB "),
        "{bias}"
    );
    assert!(get("fumee.denoise").unwrap().contains("Open Image Denoise"));
}

#[test]
fn sequence_frames_are_denoised_or_refused_before_any_frame() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir(&data).unwrap();
    for s in [39, 40] {
        let name = format!("fluid_data_{s:04}.vdb");
        std::fs::copy(common::volumes().join(&name), data.join(&name)).unwrap();
    }
    std::fs::write(
        dir.path().join("s.toml"),
        "[camera]\nresolution = [32, 24]\n[render]\nspp = 2\ndenoise = true\n[[volume]]\nfile = \"data/fluid_data_####.vdb\"\ndensity_scale = 10\n[sequence]\noutput = \"frames/f_####.exr\"\n",
    )
    .unwrap();
    let missing = dir.path().join("none.so");
    let out = fumee_env(
        dir.path(),
        &["sequence", "s.toml"],
        &[("FUMEE_OIDN_LIB", missing.to_str().unwrap())],
    );
    let err = common::stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("s.toml: render.denoise = true") && err.contains("Open Image Denoise"),
        "{err}"
    );
    assert!(!dir.path().join("frames").exists());
    if library_or_skip("sequence_frames_are_denoised").is_none() {
        return;
    }
    let out = fumee_env(dir.path(), &["sequence", "s.toml"], &[]);
    let err = common::stderr(&out);
    assert!(out.status.success(), "{err}");
    assert_eq!(
        files_in(&dir.path().join("frames")),
        vec![
            "f_0039.exr",
            "f_0039.png",
            "f_0039_noisy.exr",
            "f_0040.exr",
            "f_0040.png",
            "f_0040_noisy.exr"
        ]
    );
    assert_eq!(
        err.matches("denoised by Open Image Denoise").count(),
        2,
        "{err}"
    );
    // The noisy image is part of a frame: without it the frame is rendered again.
    std::fs::remove_file(dir.path().join("frames/f_0040_noisy.exr")).unwrap();
    let out = fumee_env(dir.path(), &["sequence", "s.toml"], &[]);
    let err = common::stderr(&out);
    assert!(err.contains("1 rendered, 1 skipped"), "{err}");
    assert!(dir.path().join("frames/f_0040_noisy.exr").exists());
}
