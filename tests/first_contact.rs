//! A bare `.vdb` renders as smoke at once: the extinction scale is chosen from the grid
//! (never over a scale the scene gives), the camera fills the frame with the smoke, the
//! density-like grid is found whatever its name, and Z-up glTF files load as they are.

mod common;

use common::{fumee_in, stderr, write_scene};
use std::path::{Path, PathBuf};

/// Every `.vdb` of the shared public and analytic folders, and three steps of the
/// Mantaflow bake (first, middle, last).
fn every_shared_vdb() -> Vec<PathBuf> {
    let Some(shared) = common::shared() else {
        return Vec::new();
    };
    let mut files = Vec::new();
    for dir in [
        shared.join("vdb_public/openusd"),
        shared.join("vdb_public/gaffer"),
        shared.join("vdb_public/arnold-usd"),
        shared.join("data/analytic"),
    ] {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "vdb") {
                files.push(p);
            }
        }
    }
    let mut steps: Vec<PathBuf> = std::fs::read_dir(shared.join("data/mantaflow_corridor"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "vdb"))
        .collect();
    steps.sort();
    if !steps.is_empty() {
        files.extend([
            steps[0].clone(),
            steps[steps.len() / 2].clone(),
            steps[steps.len() - 1].clone(),
        ]);
    }
    files.sort();
    files
}

/// Mean camera-ray transmittance over the central third of the image (both axes), and
/// the fraction of all pixels whose camera ray loses at least 2 % to the smoke.
fn centre_transmittance_and_coverage(exr: &Path) -> (f64, f64) {
    let img = fumee::film::read_exr(exr).unwrap();
    let t = &img.aov("transmittance").expect("transmittance AOV").data;
    let (w, h) = (img.width, img.height);
    let (mut sum, mut n) = (0.0f64, 0usize);
    for y in h / 3..(2 * h).div_ceil(3) {
        for x in w / 3..(2 * w).div_ceil(3) {
            sum += t[y * w + x] as f64;
            n += 1;
        }
    }
    let covered = t.iter().filter(|&&v| v < 0.98).count();
    (sum / n as f64, covered as f64 / t.len() as f64)
}

/// Zero-config renders of every shared VDB: each one either renders with its centre
/// region's transmittance within [0.05, 0.9] (neither opaque nor invisible) and the smoke
/// filling the frame (at least a third of the pixels), or is refused with exit 2 and a message naming the
/// file (no renderable density: no grids, only level sets or points, NaN voxels, empty
/// grids, coordinates beyond float precision). The centre figure averages the
/// transmittance AOV over 2 samples in each of ~22 000 pixels: its noise is far below the
/// width of the accepted band.
#[test]
fn every_shared_vdb_renders_as_smoke_or_is_refused_clearly() {
    let files = every_shared_vdb();
    let dir = tempfile::tempdir().unwrap();
    let mut rendered = 0;
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for (k, f) in files.iter().enumerate() {
        let out = dir.path().join(format!("r{k}.exr"));
        let o = fumee_in(
            dir.path(),
            &[
                "render",
                f.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
                "--spp",
                "2",
            ],
        );
        let err = stderr(&o);
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        if o.status.code() == Some(2) {
            assert!(
                err.contains(&name),
                "{}: error must name the file: {err}",
                f.display()
            );
            assert!(!out.exists(), "{}: nothing written on refusal", f.display());
            report.push(format!("{name}: refused"));
            continue;
        }
        assert!(o.status.success(), "{}: {err}", f.display());
        let empty = err.contains("no active voxels");
        let (t, cover) = centre_transmittance_and_coverage(&out);
        report.push(format!("{name}: T_centre {t:.3}, coverage {cover:.2}"));
        if empty {
            continue;
        }
        rendered += 1;
        if !(0.05..=0.9).contains(&t) {
            failures.push(format!(
                "{}: centre transmittance {t:.3} (opaque below 0.05, invisible above 0.9)",
                f.display()
            ));
        }
        // The default camera fits the smoke's visible voxels in perspective, in an image
        // whose shape follows the smoke's (16:9 to 9:16), from above for a flat layer: the
        // smoke then covers 40–74 % of the frame (default size, 2 spp).
        let need = 1.0 / 3.0;
        if cover < need {
            failures.push(format!(
                "{}: the smoke covers only {:.0} % of the frame (at least {:.0} % expected)",
                f.display(),
                cover * 100.0,
                need * 100.0
            ));
        }
    }
    eprintln!("{}", report.join("\n"));
    assert!(
        failures.is_empty(),
        "{}\n\nall files:\n{}",
        failures.join("\n"),
        report.join("\n")
    );
    if !files.is_empty() {
        assert!(
            rendered >= 15,
            "only {rendered} files rendered:\n{}",
            report.join("\n")
        );
    }
}

#[test]
fn the_chosen_scale_is_printed_and_recorded_in_the_exr() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("blob.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    let o = fumee_in(
        dir.path(),
        &["render", "smoke.vdb", "--spp", "1", "--resolution", "16x12"],
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("density_scale = ") && err.contains("median optical depth 1"),
        "{err}"
    );
    let meta = fumee::film::read_exr_metadata(dir.path().join("smoke.exr")).unwrap();
    let get = |k: &str| meta.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone());
    assert!(get("fumee.notes").unwrap().contains("density_scale = "));
    assert!(get("fumee.sigma_t_scale").is_some());
}

/// The automatic scale makes the median optical depth along the probe rays 1: for a
/// constant box of density ρ, every probe ray's integral is ρ times its chord, so the
/// scale k is 1/(ρ · median chord): k ρ does not depend on ρ (the choice is invariant to
/// the grid's units, to rounding), and the median chord 1/(k ρ) is positive and at most
/// the box's longest chord, its diagonal L√3 (plus the one-voxel tent of trilinear
/// interpolation on each side).
#[test]
fn the_automatic_scale_inverts_the_median_depth_of_a_constant_box() {
    let dir = tempfile::tempdir().unwrap();
    let (side, voxel) = (2.0f32, 0.1f32);
    let mut products = Vec::new();
    for rho in [0.01f32, 1.0, 300.0] {
        let p = common::write_box(
            dir.path(),
            "box.vdb",
            voxel as f64,
            [0.0; 3],
            [0; 3],
            [19; 3],
            rho,
        );
        let scene = fumee::scene::Scene::load(&p).unwrap();
        products.push(scene.media[0].sigma_t_scale.x * rho);
    }
    for kr in &products {
        assert!(
            (kr / products[0] - 1.0).abs() < 1e-4,
            "k·ρ must not depend on ρ: {products:?}"
        );
    }
    let chord = 1.0 / products[0];
    assert!(
        chord > 0.0 && chord <= (side + 2.0 * voxel) * 3f32.sqrt(),
        "median chord {chord} m"
    );
}

#[test]
fn a_scale_given_by_the_scene_is_kept_exactly() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("blob.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    write_scene(
        dir.path(),
        "[[volume]]\nfile = \"smoke.vdb\"\ndensity_scale = 0.3125\n",
    );
    let scene = fumee::scene::Scene::load(&dir.path().join("scene.toml")).unwrap();
    assert_eq!(scene.media[0].sigma_t_scale.x, 0.3125);
    assert!(
        !scene.notes.iter().any(|n| n.contains("density_scale")),
        "{:?}",
        scene.notes
    );
}

#[test]
fn a_density_grid_of_another_name_is_found() {
    let Some(shared) = common::shared() else {
        return;
    };
    let f = shared.join("vdb_public/arnold-usd/torus01.vdb");
    let scene = fumee::scene::Scene::load(&f).unwrap();
    assert!(scene.media[0].density.active_voxels() > 0);
    assert!(
        scene.notes.iter().any(|n| n.contains("voxel_fog_density")),
        "{:?}",
        scene.notes
    );
}

/// The default framing puts the box's projected corners inside the image, and at least
/// one of them within the margin of an edge (the box fills the frame), at any aspect.
#[test]
fn framing_fills_the_image_at_any_aspect_ratio() {
    use fumee::scene::{Camera, PixelFilter};
    use glam::Vec3;
    let (lo, hi) = (Vec3::new(-3.0, -0.5, 0.0), Vec3::new(3.0, 0.5, 1.0));
    for (w, h) in [(512, 384), (384, 512), (1000, 100), (64, 64)] {
        let cam = Camera::framing(
            lo,
            hi,
            fumee::scene::auto::three_quarter_view(),
            40.0,
            w,
            h,
            PixelFilter::Box,
        )
        .unwrap();
        let mut fill = 0.0f32;
        for k in 0..8 {
            let c = Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            let (px, py) = cam
                .project(c)
                .expect("every corner is in front of the camera");
            let (u, v) = (
                (px / w as f32 * 2.0 - 1.0).abs(),
                (py / h as f32 * 2.0 - 1.0).abs(),
            );
            assert!(
                u <= 1.0 && v <= 1.0,
                "{w}x{h}: corner {c} projects to ({px}, {py})"
            );
            fill = fill.max(u).max(v);
        }
        let margin = fumee::scene::camera::FRAMING_MARGIN;
        assert!(
            (fill - (1.0 - margin)).abs() < 0.01,
            "{w}x{h}: the farthest corner reaches {fill} of the half-frame (expected {})",
            1.0 - margin
        );
    }
}

/// One triangle spanning x, y ∈ [−1, 1] at height 0.5 in a Z-up file: with
/// `up_axis = "z"` it stays horizontal (its bounds are flat in z, at z = 0.5); read as
/// glTF's Y-up it stands vertical (flat in y).
#[test]
fn z_up_gltf_loads_as_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let positions: [f32; 9] = [-1.0, -1.0, 0.5, 1.0, -1.0, 0.5, 0.0, 1.0, 0.5];
    let bin: Vec<u8> = positions.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(dir.path().join("tri.bin"), &bin).unwrap();
    let json = r#"{"asset":{"version":"2.0"},
      "buffers":[{"uri":"tri.bin","byteLength":36}],
      "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36}],
      "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",
                    "min":[-1,-1,0.5],"max":[1,1,0.5]}],
      "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
      "nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0}"#;
    std::fs::write(dir.path().join("tri.gltf"), json).unwrap();
    std::fs::copy(
        common::volumes().join("blob.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    let bounds = |up: &str| {
        let text = format!(
            "[[volume]]\nfile = \"smoke.vdb\"\n[[surface]]\nfile = \"tri.gltf\"\n{up}\n[camera]\nposition = [0, -20, 5]\nlook_at = [0, 0, 0]\n"
        );
        write_scene(dir.path(), &text);
        let scene = fumee::scene::Scene::load(&dir.path().join("scene.toml")).unwrap();
        scene.surfaces.bounds().unwrap()
    };
    let (lo, hi) = bounds("up_axis = \"z\"");
    assert!(
        (lo.z - 0.5).abs() < 1e-5 && (hi.z - 0.5).abs() < 1e-5,
        "{lo} {hi}"
    );
    assert!(
        (lo.y + 1.0).abs() < 1e-5 && (hi.y - 1.0).abs() < 1e-5,
        "{lo} {hi}"
    );
    let (lo, hi) = bounds("");
    assert!(
        (hi.y - lo.y).abs() < 1e-5,
        "Y-up reading stands it up: {lo} {hi}"
    );
    assert!((hi.z - lo.z - 2.0).abs() < 1e-5, "{lo} {hi}");
}
