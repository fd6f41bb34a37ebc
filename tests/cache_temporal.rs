//! Temporal reuse of volume records across frames (`integrator::render_with_cache`).
//! Bounds are set from measured behaviour, noted at each assertion.

use fumee::film::{Image, compare};
use fumee::scene::{Camera, Light, Scene};
use fumee::{cache::FrameCache, integrator::render_with_cache};
use std::path::PathBuf;

mod common;

fn volume(name: &str) -> PathBuf {
    common::volumes().join(name)
}

/// The bundled Mantaflow step `name` rendered by the cached method at 48x36, 2 spp.
fn scene(name: &str) -> Scene {
    common::cached_step_scene(name, 48, 36, 2, 5)
}

fn smoke(img: &Image) -> Vec<bool> {
    let t = img.aov("transmittance");
    match t {
        Some(t) => t.data.iter().map(|&v| v < 0.95).collect(),
        None => vec![true; img.pixels.len()],
    }
}

fn run(s: &Scene, prev: Option<FrameCache>) -> (Image, fumee::cache::CacheStats, FrameCache) {
    let (img, stats, next) = render_with_cache(s, false, prev);
    (img, stats.cache.unwrap(), next.unwrap())
}

#[test]
fn identical_frames_keep_the_records_and_the_image() {
    let s = scene("fluid_data_0040.vdb");
    let (fresh, st1, cache) = run(&s, None);
    let n = cache.len();
    let (reused, st2, _) = run(&s, Some(cache));
    eprintln!("identical: fresh {st1:?}\n reused {st2:?}");
    let m = compare(&reused, &fresh, Some(&smoke(&fresh))).unwrap();
    eprintln!(
        "identical: rel RMSE {:.4} mean rel {:.4}",
        m.relative_rmse, m.mean_relative_difference
    );
    assert_eq!(st2.dropped_smoke + st2.dropped_scene, 0);
    assert!(
        st2.kept as f64 >= 0.99 * n as f64,
        "kept {} of {n}",
        st2.kept
    );
    // Measured 2 new of 592 (0.3 %): a seeded ray whose uncovered parts hold at most
    // `variability` (5 %) of its ∫ T σ_s is converged; before that test rays whose fill
    // had stopped by convergence got one more iteration (34 new of 578, 5.9 %).
    assert!(st2.new_records as f64 <= 0.10 * n as f64, "{st2:?}");
    assert!(m.relative_rmse < 0.02, "{m:?}");
}

#[test]
fn changed_smoke_drops_records_and_agrees_with_a_fresh_render() {
    let s1 = scene("fluid_data_0039.vdb");
    let mut s2 = scene("fluid_data_0040.vdb");
    // The same camera and lights (a .vdb's default framing follows its bounds).
    s2.camera = s1.camera.clone();
    s2.lights = s1.lights.clone();
    let (_, _, cache) = run(&s1, None);
    let n = cache.len();
    let (reused, st, _) = run(&s2, Some(cache));
    let (fresh, st_f, _) = run(&s2, None);
    let m = compare(&reused, &fresh, Some(&smoke(&fresh))).unwrap();
    eprintln!(
        "changed: of {n}: {st:?}\n fresh {st_f:?}\n rel RMSE {:.4} mean rel {:.4}",
        m.relative_rmse, m.mean_relative_difference
    );
    assert!(st.dropped_smoke > 0, "{st:?}");
    assert!(st.kept > 0, "{st:?}");
    // The cache's own variation: a fresh render of frame 2 with another seed.
    let mut s3 = scene("fluid_data_0040.vdb");
    s3.camera = s1.camera.clone();
    s3.lights = s1.lights.clone();
    s3.settings.seed = 6;
    let (other, _, _) = run(&s3, None);
    let seeds = compare(&other, &fresh, Some(&smoke(&fresh))).unwrap();
    eprintln!(
        "changed: fresh seed 6 vs 5: rel RMSE {:.4}",
        seeds.relative_rmse
    );
    // Measured at 48x36, 2 spp: reused vs fresh 3.6 % (same render seed: cache
    // differences only, 545 of 608 records dropped, 520 rebuilt, and the lattice),
    // fresh seed 6 vs 5 19.1 % (cache and pixel noise). The reused render must be no further from the fresh one than another
    // fresh render is, and within 8 %.
    assert!(m.relative_rmse < 0.08, "{m:?}");
    assert!(m.relative_rmse < seeds.relative_rmse, "{m:?} {seeds:?}");
}

#[test]
fn a_light_change_drops_every_record() {
    let s = scene("fluid_data_0040.vdb");
    let (_, _, cache) = run(&s, None);
    let n = cache.len();
    let mut s2 = scene("fluid_data_0040.vdb");
    for l in &mut s2.lights.lights {
        if let Light::Sun { irradiance, .. } = l {
            *irradiance *= 1.5;
        }
    }
    let (_, st, _) = run(&s2, Some(cache));
    assert_eq!(st.dropped_scene, n);
    assert_eq!(st.kept, 0);
}

/// Records in anisotropic smoke hold the light scattered toward the camera
/// (`cache::view_phase`): a camera that moves drops them all, where in isotropic smoke
/// the same move keeps those still in view.
#[test]
fn a_camera_move_drops_anisotropic_records_only() {
    for g in [0.0f32, 0.5] {
        let mut s = scene("fluid_data_0040.vdb");
        for m in &mut s.media {
            m.g = g;
        }
        let (_, _, cache) = run(&s, None);
        let n = cache.len();
        let mut s2 = scene("fluid_data_0040.vdb");
        for m in &mut s2.media {
            m.g = g;
        }
        let c = &s.camera;
        let moved = c.position + (c.look_at - c.position).normalize() * 0.05;
        s2.camera =
            Camera::new(moved, c.look_at, c.up, c.fov.to_degrees(), 48, 36, c.filter).unwrap();
        let (_, st, _) = run(&s2, Some(cache));
        eprintln!("g = {g}: of {n}: {st:?}");
        if g == 0.0 {
            assert_eq!(st.dropped_scene, 0, "{st:?}");
            assert!(st.kept > n / 2, "{st:?}");
        } else {
            assert_eq!((st.dropped_scene, st.kept), (n, 0), "{st:?}");
        }
    }
}

#[test]
fn a_reused_frame_does_not_depend_on_the_thread_count() {
    let s1 = scene("fluid_data_0039.vdb");
    let mut images = Vec::new();
    for threads in [1, 2] {
        let mut a = scene("fluid_data_0039.vdb");
        a.settings.threads = Some(threads);
        let mut b = scene("fluid_data_0040.vdb");
        b.camera = s1.camera.clone();
        b.lights = s1.lights.clone();
        b.settings.threads = Some(threads);
        let (_, _, cache) = run(&a, None);
        let (img, st, _) = run(&b, Some(cache));
        images.push((img.pixels, st.kept, st.records));
    }
    assert_eq!(images[0], images[1]);
}

/// `n³` records on a grid of spacing `h` from `lo`, each shaped from the linear field
/// `field` with all 18 axes starting at `len`.
fn grid_records(
    lo: glam::Vec3,
    h: f32,
    n: usize,
    len: f32,
    field: impl Fn(glam::Vec3) -> glam::Vec3 + Copy,
) -> Vec<fumee::cache::VolumeRecord> {
    let mut v = Vec::new();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let x = lo + h * glam::Vec3::new(i as f32, j as f32, k as f32);
                v.push(fumee::cache::VolumeRecord::shape(
                    x,
                    field(x),
                    field,
                    None,
                    [len; 18],
                    &fumee::cache::record::ZoneParams {
                        threshold: 0.05,
                        max_halvings: 4,
                        shape: fumee::scene::ZoneShape::Adaptive,
                    },
                ));
            }
        }
    }
    v
}

#[test]
fn the_lattice_reproduces_a_linear_field_and_carries_exactly_the_unchanged_values() {
    use fumee::cache::{VolumeCache, memo::RecordMemo};
    use glam::Vec3;
    let s = Scene::load(&volume("fluid_data_0040.vdb")).unwrap();
    let density = &s.media[0].density;
    // A linear irradiance field: every record's second-order fit reproduces it exactly
    // (G2 = 0, no axis is shortened), the zones' weighted blend of equal values is the
    // field, and trilinear interpolation of a linear field is exact, so the lattice
    // must agree with the records to float rounding wherever its corners are covered.
    let field = |p: Vec3| Vec3::new(1.0, 0.8, 0.6) + 0.4 * (p - Vec3::splat(1.0));
    // Records 0.15 m apart with 0.3 m axes: every point of the grid's hull lies within
    // 0.13 m (half a cell diagonal) of a record, inside its zone.
    let lo = Vec3::new(0.6, 0.9, 0.5);
    let mut cache = VolumeCache::default();
    cache.extend(grid_records(lo, 0.15, 8, 0.3, field));
    let mut rng = fumee::sampling::Rng::new(3);
    let points: Vec<Vec3> = (0..2000)
        .map(|_| {
            lo + Vec3::splat(0.1) + 0.85 * Vec3::new(rng.uniform(), rng.uniform(), rng.uniform())
        })
        .collect();
    let first = RecordMemo::new(density).expect("a lattice over the Mantaflow grid");
    let mut checked = 0;
    for &p in &points {
        let Ok(Some(e)) = first.interpolate(p, &cache) else {
            continue;
        };
        let exact = cache.interpolate(p).unwrap();
        assert!(
            (e - exact).abs().max_element() <= 1e-4 * exact.max_element(),
            "{p}: lattice {e} records {exact}"
        );
        checked += 1;
    }
    assert!(checked > 1000, "only {checked} points in the lattice");
    // Next frame: the records of one corner of the grid are replaced by records of
    // another field (as if the smoke there changed). Carrying the first lattice, with
    // the dropped and new records' bounding spheres invalidated, must give the same
    // values as a lattice computed afresh from the new records.
    let other = |p: Vec3| 2.0 * field(p);
    let corner = |r: &fumee::cache::VolumeRecord| (r.position - lo).max_element() < 0.4;
    let dropped: Vec<(Vec3, f32)> = cache
        .records
        .iter()
        .filter(|r| corner(r))
        .map(|r| (r.position, r.max_length))
        .collect();
    let mut next = VolumeCache::default();
    next.extend(cache.records.iter().filter(|r| !corner(r)).cloned());
    let added = grid_records(lo, 0.15, 3, 0.3, other);
    let mut changed = dropped.clone();
    changed.extend(added.iter().map(|r| (r.position, r.max_length)));
    next.extend(added);
    let mut carried = RecordMemo::new(density).unwrap();
    let n = carried.carry(first.clone(), &changed);
    let fresh = RecordMemo::new(density).unwrap();
    let mut stale = RecordMemo::new(density).unwrap();
    stale.carry(first.clone(), &[]);
    eprintln!(
        "lattice: {} values computed, {n} carried, {} dropped spheres",
        first.computed(),
        dropped.len()
    );
    assert!(
        n > 0 && n < first.computed(),
        "carried {n} of {}",
        first.computed()
    );
    let mut stale_differs = false;
    for &p in &points {
        let (Ok(a), Ok(b)) = (carried.interpolate(p, &next), fresh.interpolate(p, &next)) else {
            continue;
        };
        let (a, b) = (a.unwrap_or(Vec3::ZERO), b.unwrap_or(Vec3::ZERO));
        assert!(
            (a - b).abs().max_element() <= 1e-5 * b.max_element().max(1e-6),
            "{p}: carried {a} fresh {b}"
        );
        if let Ok(c) = stale.interpolate(p, &next) {
            stale_differs |= (c.unwrap_or(Vec3::ZERO) - b).abs().max_element() > 0.1;
        }
    }
    // Control: carrying without invalidation keeps wrong values (the test can fail).
    assert!(stale_differs);
}

#[test]
fn the_lattice_changes_a_frame_far_less_than_the_cache_noise() {
    let s = scene("fluid_data_0040.vdb");
    // Same seed, same records: the sequence-start frame differs from the plain render
    // only by reading the records through the lattice.
    let (plain, _, _) = run(&s, None);
    let (lat, st, _) = run(&s, Some(FrameCache::start()));
    assert!(st.lattice_computed > 0, "{st:?}");
    let m = compare(&lat, &plain, Some(&smoke(&plain))).unwrap();
    let mut s6 = scene("fluid_data_0040.vdb");
    s6.settings.seed = 6;
    let (other, _, _) = run(&s6, None);
    let seeds = compare(&other, &plain, Some(&smoke(&plain))).unwrap();
    eprintln!(
        "lattice vs records: rel RMSE {:.4} mean ratio {:.4}; seed 6 vs 5: {:.4}",
        m.relative_rmse, m.mean_ratio, seeds.relative_rmse
    );
    // Trilinear interpolation between voxel centres is exact for a linear irradiance and
    // errs by ~h²/8·|E''| otherwise; the renormalised blend of covered corners extends
    // the coverage by under a voxel. Both are far below the cache's seed-to-seed
    // variation: measured (48x36, 2 spp) 0.91 % (mean ratio 0.9994),
    // seed to seed 19.1 %.
    assert!(
        m.relative_rmse < 0.25 * seeds.relative_rmse,
        "{m:?} {seeds:?}"
    );
    assert!((m.mean_ratio - 1.0).abs() < 0.01, "{m:?}");
}
