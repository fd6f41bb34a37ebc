//! `fumee bench suite`: its scene families (each loads, builds and converts to a Cycles
//! script; the dense plume is optically thick along its central ray; the blob is
//! single scattering), its metrics and its equal-error interpolation.

use fumee::bench::suite::families::{self, DENSE_DENSITY_SCALE, PLUME_DENSITY_SCALE};
use fumee::bench::suite::table::{Curve, efficiency, equal_error, ratio, reach};
use fumee::bench::suite::{block_means, central_optical_depth, smoke_bias, smoke_mask};
use fumee::film::{Image, compare};
use fumee::scene::{Method, Scene};

fn family(name: &str) -> families::Family {
    families::families()
        .into_iter()
        .find(|f| f.name == name)
        .unwrap()
}

/// Every family's scene loads and builds (its volumes non-empty, its glTF read, its
/// lights made) and converts to a Cycles script.
#[test]
fn every_family_loads_builds_and_converts() {
    let dir = tempfile::tempdir().unwrap();
    let all = families::families();
    assert_eq!(
        all.iter().map(|f| f.name).collect::<Vec<_>>(),
        ["a", "b1", "b2", "c", "d", "e", "f", "g", "h"]
    );
    for f in &all {
        let path = f.write(&dir.path().join(f.name), (16, 12)).unwrap();
        let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{}: {e}", f.name));
        assert_eq!((scene.camera.width, scene.camera.height), (16, 12));
        assert!(
            !scene.media.is_empty() && scene.media.iter().all(|m| !m.is_empty()),
            "{}: no smoke",
            f.name
        );
        if matches!(f.name, "e" | "f" | "g") {
            assert!(!scene.surfaces.is_empty(), "{}: no walls", f.name);
        }
        fumee::cycles::generate(&path, &Default::default())
            .unwrap_or_else(|e| panic!("{}: Cycles script: {e}", f.name));
    }
}

/// The dense family's optical depth along the central ray, integrated from the grid,
/// exceeds 20, and is the open plume's scaled by the ratio of their σ_t scales (the same
/// grid and ray: τ is linear in σ_t), to the midpoint rule's rounding.
#[test]
fn dense_family_is_optically_thick() {
    let dir = tempfile::tempdir().unwrap();
    let load =
        |n: &str| Scene::load(&family(n).write(&dir.path().join(n), (16, 12)).unwrap()).unwrap();
    let (a, c) = (load("a"), load("c"));
    let (ta, tc) = (central_optical_depth(&a), central_optical_depth(&c));
    eprintln!("optical depth along the central ray: a {ta:.3}, c {tc:.3}");
    assert!(
        tc > 20.0,
        "dense plume: optical depth {tc} along the central ray"
    );
    let k = (DENSE_DENSITY_SCALE / PLUME_DENSITY_SCALE) as f64;
    assert!((tc / (k * ta) - 1.0).abs() < 1e-3, "a {ta}, c {tc}");
}

/// The blob family is single scattering: its path-traced render (the scene's
/// `max_bounces = 0`) equals the single-scattering preview (step 0.25 voxel) within
/// noise, while the same scene with multiple scattering allowed does not. 24×24 pixels,
/// path 2 × 128 spp, preview 16 spp. The path tracer's own relative RMSE at this spp
/// is estimated from its two halves (n, about 6 %); the preview's own noise and step
/// bias at 0.25 voxel are small beside it. Tolerances: the whole-image mean within 2 %
/// (the noise of a mean over 576 pixels is n/√576 ≈ 0.25 %: 2 % leaves room for the
/// step bias), the per-pixel relative RMSE within 1.5 n + 2 % (measured 5.5 % against
/// n = 6.0 %). With every bounce allowed the mean is 12 % brighter (measured ratio
/// 0.876), far outside the 4 % the test requires to tell them apart.
#[test]
fn blob_family_is_single_scattering() {
    let dir = tempfile::tempdir().unwrap();
    let path = family("h").write(dir.path(), (24, 24)).unwrap();
    let mut scene = Scene::load(&path).unwrap();
    assert_eq!(scene.settings.max_bounces, 0);
    let (a, b, _) = fumee::sweep::path_reference_halves(&mut scene, 256, |_| {}).unwrap();
    let noise = compare(&a, &b, None).unwrap().relative_rmse / 2.0;
    let path_img = fumee::sweep::average(&a, &b);
    scene.settings.method = Method::Single;
    scene.settings.spp = 16;
    scene.settings.step_voxels = 0.25;
    scene.settings.shadow_step_voxels = 0.25;
    let (single, _) = fumee::integrator::render(&scene, false);
    let m = compare(&single, &path_img, None).unwrap();
    eprintln!(
        "blob: single vs path (max_bounces 0): relative RMSE {:.4}, mean ratio {:.4}, path noise {noise:.4}",
        m.relative_rmse, m.mean_ratio
    );
    assert!(
        (m.mean_ratio - 1.0).abs() < 0.02,
        "mean ratio {}",
        m.mean_ratio
    );
    assert!(
        m.relative_rmse < 1.5 * noise + 0.02,
        "{} (noise {noise})",
        m.relative_rmse
    );
    // With multiple scattering the same blob is brighter than the preview: the check above
    // tells the two apart.
    scene.settings.method = Method::Path;
    scene.settings.max_bounces = 1024;
    scene.settings.spp = 128;
    let (multi, _) = fumee::integrator::render(&scene, false);
    let mm = compare(&single, &multi, None).unwrap();
    eprintln!(
        "blob: single vs path (all bounces): mean ratio {:.4}",
        mm.mean_ratio
    );
    assert!(
        (mm.mean_ratio - 1.0).abs() > 0.04,
        "mean ratio {}",
        mm.mean_ratio
    );
}

fn points(f: impl Fn(f64) -> f64, times: &[f64]) -> Vec<(f64, f64)> {
    times.iter().map(|&t| (t, f(t))).collect()
}

/// The equal-error interpolation on power-law curves, for which log-log interpolation is
/// exact: path e = 0.2/√t, Cycles e = 0.6/√t (9× the time to any error), a biased method
/// with floor 3 % (never reaching below it), Cycles + OIDN rungs at 4, 16, 64 spp with
/// errors 8 %, 4 %, 2.5 %. Path needs t = (0.2/e)², Cycles (0.6/e)², beyond the path's
/// last point by the 1/√t extrapolation.
#[test]
fn equal_error_interpolation_is_exact_on_power_laws() {
    let path = Curve {
        name: "path".into(),
        points: points(|t| 0.2 / t.sqrt(), &[0.5, 1.0, 2.0, 4.0, 8.0, 30.0]),
        extrapolates: true,
    };
    let cycles = Curve {
        name: "cycles5".into(),
        points: points(|t| 0.6 / t.sqrt(), &[3.0, 12.0, 48.0, 200.0, 900.0]),
        extrapolates: false,
    };
    let biased = Curve {
        name: "single".into(),
        points: vec![(0.05, 0.2), (0.1, 0.05), (0.2, 0.03), (0.4, 0.03)],
        extrapolates: false,
    };
    let oidn = [(4, 2.0, 0.08), (16, 3.0, 0.04), (64, 6.0, 0.025)];
    let rows = equal_error(
        &oidn,
        Some(&cycles),
        &[path.clone(), biased.clone()],
        "path",
    );
    assert_eq!(rows.iter().map(|r| r.spp).collect::<Vec<_>>(), [16, 64]);
    for r in &rows {
        let tp = (0.2 / r.error).powi(2);
        let tc = (0.6 / r.error).powi(2);
        let p = r.path.unwrap();
        assert!((p.seconds / tp - 1.0).abs() < 1e-9, "{} vs {tp}", p.seconds);
        // 2.5 % is beyond the path's last point (t = 30): reached by extrapolation,
        // exact on a power law of slope −1/2 too.
        assert_eq!(p.extrapolated, tp > 30.0);
        assert!((r.cycles.unwrap().seconds / tc - 1.0).abs() < 1e-9);
        assert!((ratio(r.cycles, r.path).unwrap() - 9.0).abs() < 1e-9);
    }
    // At 4 % the biased method (0.1 → 0.2 s between 5 % and 3 %) is faster than the
    // path tracer (25 s): t = 0.1 · 2^(ln(0.04/0.05)/ln(0.03/0.05)).
    let best = rows[0].best.as_ref().unwrap();
    let expect = 0.1 * 2f64.powf((0.8f64).ln() / (0.6f64).ln());
    assert_eq!(best.0, "single");
    assert!((best.1.seconds / expect - 1.0).abs() < 1e-9);
    // At 2.5 % it never gets there: the path tracer is the best.
    assert!(reach(&biased, 0.025).is_none());
    assert_eq!(rows[1].best.as_ref().unwrap().0, "path");
    // Beyond the last point: 1/√t extrapolation for the path tracer only.
    let r = reach(&path, 0.01).unwrap();
    assert!(r.extrapolated && (r.seconds / 400.0 - 1.0).abs() < 1e-9);
    assert!(reach(&cycles, 0.01).is_none());
    // e² t = 0.04 and 0.36: efficiency ratio 9.
    let ep = efficiency(&path).unwrap();
    let ec = efficiency(&cycles).unwrap();
    assert!((ep / ec - 9.0).abs() < 1e-9);
}

fn image(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Image {
    let mut img = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            img.pixels[y * w + x] = [f(x, y); 3];
        }
    }
    img
}

/// Block means average each 4×4 block; the smoke mask marks the pixels that differ from
/// the background by more than 2 %; the smoke bias is the relative error of the mean over
/// them.
#[test]
fn block_means_smoke_mask_and_bias() {
    let img = image(9, 5, |x, y| (x + 10 * y) as f32);
    let b = block_means(&img, 4);
    assert_eq!((b.width, b.height), (2, 1));
    // Mean of x + 10 y over x, y ∈ [0, 3]: 1.5 + 15.
    assert!((b.pixels[0][0] - 16.5).abs() < 1e-5);
    assert!((b.pixels[1][0] - 20.5).abs() < 1e-5);

    let background = image(12, 12, |_, _| 1.0);
    let reference = image(12, 12, |x, _| if x >= 6 { 2.0 } else { 1.0 });
    let mask = smoke_mask(&reference, &background);
    // The 3 × 3 average straddles the edge for x = 5: (1 + 1 + 2)/3 differs by 33 %.
    for y in 0..12 {
        for x in 0..12 {
            assert_eq!(mask[y * 12 + x], x >= 5, "x {x} y {y}");
        }
    }
    let test = image(12, 12, |x, _| if x >= 6 { 2.2 } else { 1.0 });
    // Over the mask: Σ test − ref = 6·12·0.2, Σ ref = 12·1 + 6·12·2.
    let expect = (72.0 * 0.2) / (12.0 + 144.0);
    assert!((smoke_bias(&test, &reference, &mask) - expect).abs() < 1e-6);
}
