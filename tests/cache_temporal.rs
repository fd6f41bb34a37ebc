//! Temporal reuse of volume records across frames (`integrator::render_with_cache`).
//! Bounds are set from measured behaviour, noted at each assertion.

use fumee::film::{Image, compare};
use fumee::integrator::{cached::FrameCache, render_with_cache};
use fumee::scene::{Camera, Light, Method, Scene};
use std::path::PathBuf;

fn volume(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("volumes")
        .join(name)
}

/// The bundled Mantaflow step `name` rendered by the cached method at 48x36.
fn scene(name: &str) -> Scene {
    let mut s = Scene::load(&volume(name)).unwrap();
    let c = &s.camera;
    s.camera = Camera::new(
        c.position,
        c.look_at,
        c.up,
        c.fov.to_degrees(),
        48,
        36,
        c.filter,
    )
    .unwrap();
    s.settings.method = Method::Cached;
    s.settings.spp = 2;
    s.settings.seed = 5;
    s
}

fn smoke(img: &Image) -> Vec<bool> {
    let t = img.aov("transmittance");
    match t {
        Some(t) => t.data.iter().map(|&v| v < 0.95).collect(),
        None => vec![true; img.pixels.len()],
    }
}

fn run(
    s: &Scene,
    prev: Option<FrameCache>,
) -> (Image, fumee::integrator::cached::CacheStats, FrameCache) {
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
    // Measured 34 new of 578 (5.9 %): rays whose fill stopped by convergence with parts
    // uncovered get one more fill iteration.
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
    // Measured at 48x36, 2 spp: reused vs fresh 5.2 % (same render seed: cache
    // differences only, 88 % of the records rebuilt), fresh seed 6 vs 5 18.6 % (cache and
    // pixel noise). The reused render must be no further from the fresh one than another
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
