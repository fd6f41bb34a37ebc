//! The stability suite: scenes built to break methods (`fumee::sweep::stability`).
//! Each scene: every method's output is finite with no dropped sample, and each method's
//! error stays under its bound (`stability::bound`, `stability::bound_single_vs_ss`, whose
//! comments give the measured values they were set from). 16×16 pixels, path 64 spp,
//! reference 2 × 512 spp: the renders are deterministic (fixed seeds, any thread count), so
//! the bounds guard against regressions, with a margin of about 2× over the measurements.

mod common;

use fumee::sweep::stability::{self, StabilityRow, SuiteOptions};
use std::path::PathBuf;

fn opts() -> SuiteOptions {
    SuiteOptions {
        resolution: 16,
        path_spp: 64,
        reference_spp: 1024,
        single_spp: 4,
        progress: false,
        ..Default::default()
    }
}

fn run(name: &str) -> Vec<StabilityRow> {
    let dir = tempfile::tempdir().unwrap();
    let written = stability::write_scenes(dir.path(), 16).unwrap();
    let (_, path): &(_, PathBuf) = written.iter().find(|(s, _)| s.name == name).unwrap();
    let rows = stability::run_scene(name, path, &opts()).unwrap();
    for r in &rows {
        eprintln!("{}", stability::format_row(r));
        assert!(r.finite, "{name} {}: output not finite", r.method);
        assert_eq!(r.invalid_samples, 0, "{name} {}: dropped samples", r.method);
        assert!(r.seconds.is_finite() && r.seconds >= 0.0);
    }
    assert_eq!(rows.len(), 2);
    rows
}

/// Finite, and under the per-method bounds.
fn check_bounds(name: &str) {
    for r in run(name) {
        assert!(
            r.relative_rmse <= stability::bound(&r.method),
            "{name} {}: relative RMSE {} above the bound {}",
            r.method,
            r.relative_rmse,
            stability::bound(&r.method)
        );
        if let Some(e) = r.vs_single_scatter {
            assert!(
                e <= stability::bound_single_vs_ss(),
                "{name} single: {e} against the single-scatter reference, above {}",
                stability::bound_single_vs_ss()
            );
        }
        // The preview lacks multiple scattering: never (beyond noise) brighter than the full.
        if r.method == "single" {
            assert!(
                r.mean_ratio <= 1.05,
                "{name}: single brighter than path: {}",
                r.mean_ratio
            );
        }
        assert_eq!(r.verdict, "ok", "{name} {}", r.method);
    }
}

#[test]
fn tiny_bright_light() {
    check_bounds("tiny_bright_light");
}

#[test]
fn thick_plume() {
    check_bounds("thick_plume");
}

#[test]
fn thin_sheet() {
    check_bounds("thin_sheet");
}

#[test]
fn grazing_camera() {
    check_bounds("grazing_camera");
}

#[test]
fn surface_cut() {
    check_bounds("surface_cut");
}

#[test]
fn density_range() {
    check_bounds("density_range");
}

#[test]
fn nan_voxels_sanitized() {
    check_bounds("nan_voxels");
}

/// Without `sanitize = true` the same grid is refused with a clear message.
#[test]
fn nan_voxels_refused_without_sanitize() {
    let dir = tempfile::tempdir().unwrap();
    stability::write_scenes(dir.path(), 16).unwrap();
    let scene = dir.path().join("nan_voxels").join("scene.toml");
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("sanitize = true\n", "");
    std::fs::write(&scene, text).unwrap();
    let err = fumee::scene::Scene::load(&scene).unwrap_err().to_string();
    assert!(err.to_lowercase().contains("nan"), "{err}");
}

/// An empty grid: both methods see only the sky.
#[test]
fn empty_frame() {
    for r in run("empty_frame") {
        // Only the constant sky: equal to float rounding.
        assert!(r.relative_rmse < 1e-5, "{} {}", r.method, r.relative_rmse);
        assert_eq!(r.verdict, "ok");
    }
}

/// A point light inside the smoke is the suite's known weakness: next-event estimation
/// from scattering points near the light has 1/r² contributions, whose variance is
/// infinite in 3D (∫ r⁻⁴ r² dr diverges), so the path tracer converges slower than
/// 1/√spp (measured: relative RMSE 889 % at 64 spp, the 1024-spp reference itself 77 %;
/// the preview 264 %, mean ratio 0.22 as most of the light reaches the camera after
/// several scatterings). The suite reports it as "degraded"; here we require finite
/// output, the path tracer's mean brightness within a factor 2 of the reference's
/// (measured 1.40), and the preview darker than the full transport (measured 0.22).
#[test]
fn light_inside_degrades_but_stays_finite() {
    let rows = run("light_inside");
    let path = rows.iter().find(|r| r.method == "path").unwrap();
    assert!(
        (0.5..=2.0).contains(&path.mean_ratio),
        "{}",
        path.mean_ratio
    );
    let single = rows.iter().find(|r| r.method == "single").unwrap();
    assert!(
        (0.05..=1.0).contains(&single.mean_ratio),
        "{}",
        single.mean_ratio
    );
    for r in &rows {
        assert!(r.relative_rmse.is_finite());
    }
}

/// `fumee sweep --suite stability` writes the CSV and markdown table; bad suite or
/// scene names exit with code 2.
#[test]
fn cli_suite_writes_tables() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("st");
    let o = common::fumee(&[
        "sweep",
        "--suite",
        "stability",
        "--suite-resolution",
        "8",
        "--path-spp",
        "4",
        "--reference-spp",
        "16",
        "--only",
        "empty_frame,thin_sheet",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let csv = std::fs::read_to_string(out.join("stability.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");
    assert!(csv.starts_with("scene,method,setting,finite"));
    let md = std::fs::read_to_string(out.join("stability.md")).unwrap();
    assert!(md.contains("| empty_frame | path |"), "{md}");
    for args in [
        vec!["sweep", "--suite", "nonsense"],
        vec![
            "sweep",
            "--suite",
            "stability",
            "--only",
            "nonsense",
            "-o",
            out.to_str().unwrap(),
        ],
    ] {
        let o = common::fumee(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", common::stderr(&o));
        assert!(common::stderr(&o).contains("error:"));
    }
}
