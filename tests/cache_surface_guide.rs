//! Surface records' hemisphere paths aimed at the spots the lamps light brightly
//! (`[cache] surface_guide`, `cache::surface_guide`): the combined estimate stays
//! unbiased and its noise falls where a lamp hangs under a ceiling.

mod common;

use common::write_scene;
use fumee::cache::{CachedSurfaces, RecordSite};
use fumee::sampling::Rng;
use fumee::scene::Scene;
use fumee::surface::luminance;
use fumee::transport::PathTracer;
use glam::Vec3;

/// A 6 × 6 m floor (z = 0) and ceiling (z = 2.6), albedo 0.7, and a 6 W/sr point lamp
/// of radius 5 cm 15 cm under the ceiling at the origin: the ceiling above it receives
/// `6/(0.15² + 0.05²) = 240 W/m²`, the floor under it 1 W/m². No sun or sky; `max_bounces = bounces`. Camera: one pixel (records are created directly).
fn lamp_scene(guide: f32, directions: usize, bounces: u32) -> String {
    format!(
        "[camera]\nposition = [0.0, 0.0, 1.3]\nlook_at = [0.0, 0.0, 0.0]\nup = [0, 1, 0]\nfov = 10\nresolution = [1, 1]\n\
         [render]\nmethod = \"cached\"\nspp = 1\nmax_bounces = {bounces}\n\
         [cache]\nsurfaces = \"aric\"\nsurface_reuse = false\nsurface_directions = {directions}\nsurface_guide = {guide}\n\
         [[quad]]\ncorner = [-3, -3, 0]\nedge_u = [6, 0, 0]\nedge_v = [0, 6, 0]\nalbedo = 0.7\n\
         [[quad]]\ncorner = [-3, -3, 2.6]\nedge_u = [6, 0, 0]\nedge_v = [0, 6, 0]\nalbedo = 0.7\n\
         [[light]]\ntype = \"point\"\nposition = [0, 0, 2.45]\nintensity = 6\nradius = 0.05\n"
    )
}

/// Mean and standard deviation of the irradiance (luminance) of a floor record 1.3 m
/// from under the lamp over `seeds` random streams.
fn record_irradiance(guide: f32, directions: usize, bounces: u32, seeds: u64) -> (f64, f64) {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::load(&write_scene(
        dir.path(),
        &lamp_scene(guide, directions, bounces),
    ))
    .unwrap();
    let cache = CachedSurfaces::fill(&scene, false).unwrap();
    let site = RecordSite {
        x: Vec3::new(1.2, 0.4, 0.0),
        ng: Vec3::Z,
        ns: Vec3::Z,
        view: -Vec3::Z,
        albedo: Vec3::splat(0.7),
    };
    let e: Vec<f64> = (0..seeds)
        .map(|s| luminance(cache.create_record(site, 100 + s, 0).irradiance) as f64)
        .collect();
    let mean = e.iter().sum::<f64>() / e.len() as f64;
    let var = e.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (e.len() - 1) as f64;
    (mean, var.sqrt())
}

/// The record's E with a quarter of its 256 paths guided agrees with a 65536-path
/// cosine-weighted estimate within 3.5 standard errors (the combined density is
/// unbiased), and its spread over 48 streams is lower: with the first bounce only (the
/// lit ceiling seen directly) at most 0.3× the cosine-weighted spread (measured 0.15×),
/// with every bounce at most 0.7× (measured 0.49×: the later bounces of a path are not
/// guided).
#[test]
fn guided_record_paths_are_unbiased_and_less_noisy_under_a_lamp_lit_ceiling() {
    let seeds = 48;
    for (bounces, bound) in [(1, 0.3), (16, 0.7)] {
        let (truth, truth_sd) = record_irradiance(0.0, 65536, bounces, 4);
        let (m0, s0) = record_irradiance(0.0, 256, bounces, seeds);
        let (m1, s1) = record_irradiance(0.25, 256, bounces, seeds);
        println!(
            "bounces {bounces}: 65536 paths E = {truth:.4} ± {truth_sd:.4}; cosine {m0:.4} ± {s0:.4}; guided {m1:.4} ± {s1:.4}"
        );
        let se = (s1 * s1 / seeds as f64 + truth_sd * truth_sd / 4.0).sqrt();
        assert!(
            (m1 - truth).abs() <= 3.5 * se,
            "bounces {bounces}: guided mean {m1} against {truth} (standard error {se})"
        );
        assert!(
            s1 <= bound * s0,
            "bounces {bounces}: guided spread {s1} against cosine {s0}"
        );
    }
}

/// An uncovered camera hit shaded as one record path (`CachedSurfaces::shade_uncovered`:
/// a sample of every light and one hemisphere ray of the records' density) estimates the
/// same radiance as one path of the path tracer when no record covers what its ray
/// reaches: two lamps under the ceiling, a floor point 2.2 m from the only record. The
/// means of 4000 samples each agree within 4 standard errors (measured 0.6), and the
/// record path's spread is at most 0.6× the path's (measured 0.41×: no choice between the
/// lamps, the lamps' lit spots found).
#[test]
fn an_uncovered_hit_shaded_as_a_record_path_matches_the_path_tracer() {
    let dir = tempfile::tempdir().unwrap();
    let text = lamp_scene(0.25, 256, 16).replace("surface_reuse = false", "surface_reuse = true")
        + "[[light]]\ntype = \"point\"\nposition = [2.4, 1.6, 2.45]\nintensity = 6\nradius = 0.05\n";
    let scene = Scene::load(&write_scene(dir.path(), &text)).unwrap();
    let cache = CachedSurfaces::fill(&scene, false).unwrap();
    let (o, d) = (
        Vec3::new(1.9, 0.9, 1.3),
        Vec3::new(0.1, 0.1, -1.3).normalize(),
    );
    let hit = scene
        .surfaces
        .closest_hit(o, d, 0.0, f32::INFINITY)
        .unwrap();
    assert!((hit.position - Vec3::new(2.0, 1.0, 0.0)).length() < 1e-3);
    let path = PathTracer::new(&scene);
    let n = 4000u64;
    let stats = |f: &dyn Fn(&mut Rng) -> f32| {
        let v: Vec<f64> = (0..n)
            .map(|i| f(&mut Rng::for_sample(9, 1, i)) as f64)
            .collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        (mean, var.sqrt())
    };
    let (mu, su) = stats(&|rng| {
        let l = cache
            .shade_uncovered(&hit, d, None, rng)
            .expect("an uncovered diffuse hit");
        luminance(l)
    });
    let (mp, sp) = stats(&|rng| luminance(path.radiance(o, d, rng, false).0));
    println!("record path {mu:.5} ± {su:.5}; path tracer {mp:.5} ± {sp:.5}");
    let se = ((su * su + sp * sp) / n as f64).sqrt();
    assert!(
        (mu - mp).abs() <= 4.0 * se,
        "{mu} against {mp} (standard error {se})"
    );
    assert!(su <= 0.6 * sp, "record path spread {su} against {sp}");
}
