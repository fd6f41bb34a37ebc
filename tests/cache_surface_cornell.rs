//! The surface cache (`[cache] surfaces = "aric" | "mdic" | "hmdic" | "hessian"`) on a
//! Cornell-like box of `[[quad]]`s against the path tracer, and a small bright light case.

mod common;

use common::{render, write_scene};
use fumee::film::compare;
use glam::Vec3;
use std::time::Instant;

/// Renders the box scene `text` with the surface cache and compares it with
/// `reference`: prints the records, fill and total time and the metrics under `label`,
/// checks every pixel is finite, and returns the record count and the metrics.
fn cached_against(
    dir: &std::path::Path,
    text: &str,
    reference: &fumee::film::Image,
    label: &str,
) -> (usize, fumee::film::Metrics) {
    let t0 = Instant::now();
    let (img, stats) = render(&write_scene(dir, text));
    let secs = t0.elapsed().as_secs_f64();
    let m = compare(&img, reference, None).unwrap();
    let s = stats.cache.unwrap().surface.unwrap();
    println!(
        "{label}: {} records, fill {:.2} s, total {secs:.2} s, mean rel diff {:.4}, p95 {:.4}, mean ratio {:.4}",
        s.records,
        s.fill_seconds,
        m.mean_relative_difference,
        m.p95_relative_difference,
        m.mean_ratio
    );
    assert!(img.pixels.iter().all(|p| p.iter().all(|v| v.is_finite())));
    (s.records, m)
}

/// A unit room (z up) open toward the camera: white floor, ceiling and back wall, red
/// left and green right walls, an emissive ceiling quad (side `light`, radiance `le`) and
/// a white box.
fn cornell(render_section: &str, light: f32, le: f32) -> String {
    let q = |c: [f32; 3], u: [f32; 3], v: [f32; 3], albedo: &str| {
        format!("[[quad]]\ncorner = {c:?}\nedge_u = {u:?}\nedge_v = {v:?}\nalbedo = {albedo}\n")
    };
    let white = "[0.73, 0.73, 0.73]";
    let mut s = format!(
        "[camera]\nposition = [0.5, -1.3, 0.5]\nlook_at = [0.5, 0.5, 0.5]\nfov = 40\nresolution = [48, 48]\n{render_section}\n"
    );
    s += &q([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], white);
    s += &q([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], white);
    s += &q([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], white);
    s += &q(
        [0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        "[0.63, 0.065, 0.05]",
    );
    s += &q(
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        "[0.14, 0.45, 0.09]",
    );
    // Box [0.2, 0.5] × [0.45, 0.75] × [0, 0.45].
    let (x0, x1, y0, y1, h) = (0.2f32, 0.5f32, 0.45f32, 0.75f32, 0.45f32);
    s += &q([x0, y0, h], [x1 - x0, 0.0, 0.0], [0.0, y1 - y0, 0.0], white);
    s += &q([x0, y0, 0.0], [x1 - x0, 0.0, 0.0], [0.0, 0.0, h], white);
    s += &q([x0, y1, 0.0], [x1 - x0, 0.0, 0.0], [0.0, 0.0, h], white);
    s += &q([x0, y0, 0.0], [0.0, y1 - y0, 0.0], [0.0, 0.0, h], white);
    s += &q([x1, y0, 0.0], [0.0, y1 - y0, 0.0], [0.0, 0.0, h], white);
    let c = 0.5 - 0.5 * light;
    s += &format!(
        "[[quad]]\ncorner = [{c}, {c}, 0.999]\nedge_u = [{light}, 0, 0]\nedge_v = [0, {light}, 0]\nalbedo = 0\nemission = {le}\n"
    );
    s
}

fn cache_section(method: &str) -> String {
    format!("[render]\nmethod = \"cached\"\nspp = 16\n[cache]\nsurfaces = \"{method}\"\n")
}

#[test]
fn aric_matches_the_path_tracer_on_a_cornell_box() {
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let (reference, _) = render(&write_scene(
        dir.path(),
        &cornell("[render]\nspp = 2048\n", 0.3, 12.0),
    ));
    let t_ref = t0.elapsed().as_secs_f64();
    // The reference's own noise: an independent half as long, against it.
    let t0 = Instant::now();
    let (path_half, _) = render(&write_scene(
        dir.path(),
        &cornell("[render]\nspp = 256\nseed = 7\n", 0.3, 12.0),
    ));
    let t_path = t0.elapsed().as_secs_f64();
    let mp = compare(&path_half, &reference, None).unwrap();
    println!(
        "path 2048 spp {t_ref:.1} s; path 256 spp {t_path:.1} s: mean rel diff {:.4}",
        mp.mean_relative_difference
    );
    let mut rows = Vec::new();
    for method in ["aric", "mdic", "hmdic", "aric-no-reuse", "aric-pd-reuse"] {
        let section = match method {
            "aric-no-reuse" => cache_section("aric") + "surface_reuse = false\n",
            "aric-pd-reuse" => {
                cache_section("aric") + "surface_reuse = true\nsurface_pixel_direct = true\n"
            }
            m => cache_section(m),
        };
        let (records, m) = cached_against(
            dir.path(),
            &cornell(&section, 0.3, 12.0),
            &reference,
            method,
        );
        rows.push((method, records, m));
    }
    let aric = &rows[0].2;
    // Measured 0.078 (ratio 1.003) with the defaults (0.087, ratio 0.983, before occluded
    // light samples were kept as sources, lights sampled one by one and record rays
    // started back toward the viewer); the reference's own noise is about 0.034 (the
    // 256-spp image is 0.097 from it, ×√(256/2048)); record noise (2–5 % per record) and
    // the scene's default sun's sharp shadows through the open front add the rest:
    // bound 0.12, ratio ±4 %.
    assert!(
        aric.mean_relative_difference < 0.12,
        "ARIC mean relative difference {}",
        aric.mean_relative_difference
    );
    assert!(
        (aric.mean_ratio - 1.0).abs() < 0.04,
        "ARIC mean ratio {}",
        aric.mean_ratio
    );
    // Reuse takes a covered surface's interpolated E as the light it reflects, so with
    // records that hold indirect light only (pixel-direct ARIC) a reused hit must add its
    // direct light: without it the record paths lost the direct light of every reused hit
    // (the 128×128 bench box: 1.2 % → 12 %; here the mean ratio 0.940). Its per-pixel
    // light samples at 16 spp are noisy (mean relative difference 0.22), so the bound is
    // on the mean ratio: ±3 %.
    let pd = &rows[4].2;
    assert!(
        (pd.mean_ratio - 1.0).abs() < 0.03,
        "pixel-direct ARIC with surface_reuse: mean ratio {}",
        pd.mean_ratio
    );
    // The baselines' records: fewer than the pixels, more than a handful.
    for (m, n, _) in &rows {
        assert!(*n > 10 && *n < 48 * 48, "{m}: {n} records");
    }
}

/// The Hessian-spaced baseline (both bounds, default settings: 512 paths per record,
/// ε = 0.05, 16 spp with one light sample per pixel sample) against a 2048-spp path-traced
/// reference of the 48×48 box. The reference's own noise is about 0.034 (see
/// `aric_matches_the_path_tracer_on_a_cornell_box`) and the 16 per-pixel light samples of
/// the direct part add about 0.2 (pixel-direct ARIC's 0.22 there): the bound on the mean
/// relative difference is 0.3, and the bias bound is on the mean ratio, ±3 %. Every record's
/// semi-axes lie within `[surface_min_radius, surface_max_radius]` × the diagonal, and the
/// radiometric bound's ellipses are not all circles. Measured: occlusion-aware 751
/// records, 0.245 (ratio 1.001), 1 ellipse elongated by more than 1.5 (the sum of absolute
/// patch Hessians is nearly isotropic); radiometric 239 records, 0.219 (ratio 1.002), 61
/// elongated.
#[test]
fn hessian_records_match_the_path_tracer_on_a_cornell_box() {
    let dir = tempfile::tempdir().unwrap();
    let (reference, _) = render(&write_scene(
        dir.path(),
        &cornell("[render]\nspp = 2048\n", 0.3, 12.0),
    ));
    for bound in ["occlusion", "radiometric"] {
        let section = cache_section("hessian") + &format!("surface_hessian = \"{bound}\"\n");
        let text = cornell(&section, 0.3, 12.0);
        let (records, m) =
            cached_against(dir.path(), &text, &reference, &format!("hessian ({bound})"));
        assert!(
            records > 10 && records < 48 * 48,
            "{bound}: {records} records"
        );
        assert!(
            m.mean_relative_difference < 0.3,
            "{bound}: mean relative difference {}",
            m.mean_relative_difference
        );
        assert!(
            (m.mean_ratio - 1.0).abs() < 0.03,
            "{bound}: mean ratio {}",
            m.mean_ratio
        );
        // The records' ellipses.
        let scene = fumee::scene::Scene::load(&write_scene(dir.path(), &text)).unwrap();
        let t = fumee::cache::CachedSurfaces::fill(&scene, false).unwrap();
        let diag = 3f32.sqrt();
        let (lo, hi) = (0.005 * diag, 0.1 * diag);
        let mut elongated = 0;
        for r in &t.cache.records {
            let fumee::cache::surface_record::SurfaceShape::Elliptic { radii, .. } = r.shape else {
                panic!("{bound}: not an elliptic record: {:?}", r.shape);
            };
            for a in radii {
                assert!(a >= lo * 0.999 && a <= hi * 1.001, "{bound}: semi-axis {a}");
            }
            if radii[0].max(radii[1]) > 1.5 * radii[0].min(radii[1]) {
                elongated += 1;
            }
        }
        println!(
            "  {elongated} of {} ellipses elongated by more than 1.5",
            t.cache.records.len()
        );
        assert!(
            bound == "occlusion" || elongated > 0,
            "{bound}: only circles"
        );
    }
}

/// Failure case: a small, very bright light (sharp shadows of the box) stays finite and
/// within a bounded error.
#[test]
fn small_bright_light_stays_finite_and_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let (reference, _) = render(&write_scene(
        dir.path(),
        &cornell("[render]\nspp = 512\n", 0.04, 700.0),
    ));
    let (img, stats) = render(&write_scene(
        dir.path(),
        &cornell(&cache_section("aric"), 0.04, 700.0),
    ));
    assert!(img.pixels.iter().all(|p| p.iter().all(|v| v.is_finite())));
    let m = compare(&img, &reference, None).unwrap();
    println!(
        "small light: {} records, mean rel diff {:.4}, mean ratio {:.4}",
        stats.cache.unwrap().surface.unwrap().records,
        m.mean_relative_difference,
        m.mean_ratio
    );
    assert!(m.mean_relative_difference < 0.5 && (m.mean_ratio - 1.0).abs() < 0.2);
}

/// Failure cases: thin geometry (a 2 mm shelf, lit on top, dark below, records on both
/// faces 2 mm apart) and the concave corners it makes with the walls: finite output, no
/// light leaking through the shelf (the floor below keeps its brightness), bounded error.
#[test]
fn thin_shelf_does_not_leak_light() {
    let dir = tempfile::tempdir().unwrap();
    let mut shelf = String::new();
    for z in [0.25f32, 0.252] {
        shelf += &format!(
            "[[quad]]\ncorner = [0.55, 0.05, {z}]\nedge_u = [0.45, 0, 0]\nedge_v = [0, 0.55, 0]\nalbedo = 0.73\n"
        );
    }
    let reference_text = cornell("[render]\nspp = 1024\n", 0.3, 12.0) + &shelf;
    let (reference, _) = render(&write_scene(dir.path(), &reference_text));
    let (img, stats) = render(&write_scene(
        dir.path(),
        &(cornell(&cache_section("aric"), 0.3, 12.0) + &shelf),
    ));
    assert!(img.pixels.iter().all(|p| p.iter().all(|v| v.is_finite())));
    let m = compare(&img, &reference, None).unwrap();
    // The floor under the shelf: camera rays hitting z ≈ 0 with x > 0.55, y < 0.6.
    let cam = fumee::scene::Scene::load(&write_scene(dir.path(), &reference_text)).unwrap();
    let mask: Vec<bool> = (0..48 * 48)
        .map(|k| {
            let (i, j) = (k % 48, k / 48);
            let d = cam.camera.direction(i as f32 + 0.5, j as f32 + 0.5);
            cam.surfaces
                .closest_hit(cam.camera.position, d, 0.0, f32::INFINITY)
                .is_some_and(|h| h.position.z < 1e-3 && h.position.x > 0.6 && h.position.y < 0.55)
        })
        .collect();
    let under = compare(&img, &reference, Some(&mask)).unwrap();
    println!(
        "thin shelf: {} records, mean rel diff {:.4} (ratio {:.4}); under the shelf ({} px): {:.4} (ratio {:.4})",
        stats.cache.unwrap().surface.unwrap().records,
        m.mean_relative_difference,
        m.mean_ratio,
        under.pixels,
        under.mean_relative_difference,
        under.mean_ratio
    );
    // Measured: 298 records, 0.100 overall (ratio 1.011); under the shelf (103 px) 0.17 per
    // pixel with ratio 1.05 (0.40 and 0.895 before the shadow fixes): not leaking (the
    // reference is noisy there too).
    assert!(under.pixels > 10);
    assert!(m.mean_relative_difference < 0.2);
    assert!(
        (under.mean_ratio - 1.0).abs() < 0.25,
        "under the shelf {}",
        under.mean_ratio
    );
}

/// HMDIC's neighbour clamping: after the fill every pair of records obeys
/// `R_i ≤ R_j + |x_i − x_j|` (up to float round-off), and clamping only shrinks radii.
/// Without clamping the Cornell box has pairs violating it (a record near a corner with a
/// small harmonic-mean distance beside one with a large radius): checked too, so the
/// property is not vacuous on this scene.
#[test]
fn hmdic_radii_obey_neighbour_clamping() {
    let dir = tempfile::tempdir().unwrap();
    let text = cornell(
        &(cache_section("hmdic") + "surface_directions = 64\n"),
        0.3,
        12.0,
    );
    let scene = fumee::scene::Scene::load(&write_scene(dir.path(), &text)).unwrap();
    let t = fumee::cache::CachedSurfaces::fill(&scene, false).unwrap();
    let recs = &t.cache.records;
    let worst = |radius: &dyn Fn(usize) -> f32| {
        let mut worst = f32::NEG_INFINITY;
        for i in 0..recs.len() {
            for j in 0..recs.len() {
                let d = (recs[i].position - recs[j].position).length();
                worst = worst.max(radius(i) - radius(j) - d);
            }
        }
        worst
    };
    let clamped = worst(&|i| recs[i].lengths[0]);
    // Unclamped radii: the same records' harmonic mean distances re-estimated.
    let raw: Vec<f32> = recs
        .iter()
        .map(|r| {
            let cam = scene.camera.position;
            let view = (r.position - cam).normalize();
            t.create_record(
                fumee::cache::RecordSite {
                    x: r.position,
                    ng: r.normal,
                    ns: r.normal,
                    view,
                    albedo: Vec3::splat(0.73),
                },
                1,
                0,
            )
            .lengths[0]
        })
        .collect();
    let unclamped = worst(&|i| raw[i]);
    println!(
        "hmdic: {} records; worst R_i − R_j − d: clamped {clamped:.2e}, unclamped {unclamped:.3}",
        recs.len()
    );
    assert!(
        clamped <= 1e-5,
        "clamped radii violate the bound by {clamped}"
    );
    assert!(
        unclamped > 0.01,
        "no violation without clamping: {unclamped}"
    );
    for (r, &u) in recs.iter().zip(&raw) {
        // Clamping only shrinks (the re-estimate has its own noise: 64 directions).
        assert!(r.lengths[0] <= u * 1.5 + 1e-6, "{} vs {u}", r.lengths[0]);
        assert!((r.max_length - 0.4 * r.lengths[0]).abs() < 1e-6);
    }
}

/// `record_image = true` with a surface cache writes `*_surface_records.png`: the render
/// in grey with one white pixel per surface record (records sit on distinct pixel
/// centres, and the grey image is at most 127, so the white pixels count the records).
#[test]
fn surface_record_image_marks_every_record() {
    let dir = tempfile::tempdir().unwrap();
    let text = cornell(
        &(cache_section("aric")
            + "record_image = true\nsurface_directions = 64\nsurface_light_samples = 16\n"),
        0.3,
        12.0,
    );
    let scene_path = write_scene(dir.path(), &text);
    let out = dir.path().join("box.exr");
    let o = common::fumee(&[
        "render",
        scene_path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let json: serde_json::Value = serde_json::from_str(&common::stdout(&o)).unwrap();
    let records = json["cache"]["surface"]["records"].as_u64().unwrap() as usize;
    let img = fumee::film::read_png(dir.path().join("box_surface_records.png")).unwrap();
    let white = img
        .pixels
        .iter()
        .filter(|p| p.iter().all(|&v| v >= 0.999))
        .count();
    println!("{records} records, {white} white pixels");
    assert!(records > 10);
    assert_eq!(white, records);
}
