//! Temporal radiance caching over known frames (`cache::lifespan`): records made at key
//! frames, evaluated at the others where their light is not linear in time, and
//! interpolated in between.

use fumee::cache::lifespan::key_frames;
use fumee::cache::{TemporalCache, VolumeRecord};
use fumee::scene::{Light, Scene};
use fumee::surface::luminance;
use std::sync::Arc;

mod common;

/// The bundled Mantaflow step rendered by the cached method at 40x30, every light
/// scaled by `gain` (sun and sky alike, so the light's shape does not change).
fn scene(gain: f32, directions: usize) -> Scene {
    let mut s = common::cached_step_scene("fluid_data_0040.vdb", 40, 30, 1, 3);
    s.settings.cache.temporal_span = 8;
    s.settings.cache.directions = directions;
    for l in &mut s.lights.lights {
        match l {
            Light::Sun { irradiance, .. } => *irradiance *= gain,
            Light::Environment { radiance, .. } => *radiance *= gain,
            _ => {}
        }
    }
    s.lights.finalize(&s.surfaces);
    s
}

/// Frame `f`'s records from `tc`.
fn records(tc: &mut TemporalCache, f: usize) -> (Vec<VolumeRecord>, fumee::cache::TemporalStats) {
    let (_, fc, st) = tc.frame(f, None).unwrap();
    (fc.cache.records, st)
}

#[test]
fn key_frames_are_every_span_and_the_last() {
    assert_eq!(key_frames(17, 8), vec![0, 8, 16]);
    assert_eq!(key_frames(10, 8), vec![0, 8, 9]);
    assert_eq!(key_frames(1, 8), vec![0]);
    assert_eq!(key_frames(3, 1), vec![0, 1, 2]);
}

/// With the smoke fixed and every light scaled by `1 + f/4`, a record's paths are the
/// same at every frame (same point, same stream) and its estimate scales exactly with the
/// light: linear in time. The halving then stops at the first middle (3 keys per
/// record) and every frame's records are frame 0's scaled by `1 + f/4`, to float
/// rounding.
#[test]
fn light_linear_in_time_is_interpolated_exactly_from_three_keys() {
    let scenes: Vec<Arc<Scene>> = (0..9)
        .map(|f| Arc::new(scene(1.0 + f as f32 / 4.0, 64)))
        .collect();
    let scene_of = |f: usize| Ok(scenes[f].clone());
    let mut tc = TemporalCache::new(9, &scenes[0].settings.cache, &scene_of);
    let (r0, st0) = records(&mut tc, 0);
    assert!(r0.len() > 50, "{} records", r0.len());
    assert!(
        (st0.keys_per_record - 3.0).abs() < 1e-9,
        "keys per record {}",
        st0.keys_per_record
    );
    for f in 1..9 {
        let (rf, _) = records(&mut tc, f);
        assert_eq!(rf.len(), r0.len());
        let k = 1.0 + f as f32 / 4.0;
        for (a, b) in r0.iter().zip(&rf) {
            assert_eq!(a.position, b.position);
            let (ya, yb) = (luminance(a.irradiance), luminance(b.irradiance));
            assert!(
                (yb - k * ya).abs() <= 1e-4 * k * ya.abs() + 1e-12,
                "frame {f}: {yb} vs {}",
                k * ya
            );
        }
    }
}

/// With every light scaled by `1 + 3(f/8)²`, linear interpolation of the ends alone
/// would be 43 % too bright at the middle frame (2.5 against 1.75). The halving adds keys
/// until each tested middle is within `temporal_error` (5 %) of Ȳ plus twice the
/// estimate's standard error (with 1024 paths per record, a few per cent), and a
/// quadratic's linear interpolation errs most at an interval's middle, so every frame's
/// total record irradiance is within 10 % of the exact scaling.
#[test]
fn light_quadratic_in_time_is_halved_until_within_tolerance() {
    let gain = |f: usize| 1.0 + 3.0 * (f as f32 / 8.0).powi(2);
    let scenes: Vec<Arc<Scene>> = (0..9).map(|f| Arc::new(scene(gain(f), 1024))).collect();
    let scene_of = |f: usize| Ok(scenes[f].clone());
    let mut tc = TemporalCache::new(9, &scenes[0].settings.cache, &scene_of);
    let (r0, st) = records(&mut tc, 0);
    assert!(
        st.keys_per_record > 3.5,
        "keys per record {}",
        st.keys_per_record
    );
    let total = |r: &[VolumeRecord]| {
        r.iter()
            .map(|r| luminance(r.irradiance) as f64)
            .sum::<f64>()
    };
    let y0 = total(&r0);
    for f in 1..9 {
        let (rf, _) = records(&mut tc, f);
        let ratio = total(&rf) / (y0 * gain(f) as f64);
        assert!((ratio - 1.0).abs() < 0.10, "frame {f}: ratio {ratio}");
    }
}

/// A frame's records depend only on its interval's frames: asked first on a fresh cache,
/// on 1 or 2 threads, frame 6 gets the same records as after frames 0–5 in order.
#[test]
fn a_frame_is_the_same_in_any_order_and_at_any_thread_count() {
    let scenes: Vec<Arc<Scene>> = (0..9)
        .map(|f| {
            let mut s = scene(1.0, 32);
            // A sun that turns by 4° per frame: every record's light changes.
            for l in &mut s.lights.lights {
                if let Light::Sun { to_sun, .. } = l {
                    let a = (4.0 * f as f32).to_radians();
                    *to_sun = glam::Vec3::new(
                        to_sun.x * a.cos() - to_sun.y * a.sin(),
                        to_sun.x * a.sin() + to_sun.y * a.cos(),
                        to_sun.z,
                    );
                }
            }
            s.lights.finalize(&s.surfaces);
            Arc::new(s)
        })
        .collect();
    let scene_of = |f: usize| Ok(scenes[f].clone());
    let settings = &scenes[0].settings.cache;
    let in_order = {
        let mut tc = TemporalCache::new(9, settings, &scene_of);
        for f in 0..6 {
            records(&mut tc, f);
        }
        records(&mut tc, 6).0
    };
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let alone = pool.install(|| {
            let mut tc = TemporalCache::new(9, settings, &scene_of);
            records(&mut tc, 6).0
        });
        assert_eq!(alone.len(), in_order.len());
        for (a, b) in alone.iter().zip(&in_order) {
            assert_eq!(a.position, b.position);
            assert_eq!(a.irradiance, b.irradiance, "{threads} thread(s)");
            assert_eq!(a.lengths, b.lengths);
        }
    }
}

/// Static smoke and lights (a fly-through at one instant): every evaluation is the
/// creation's, copied, so no record is evaluated again; the frames' records are the same
/// within an interval, and a frame rendered with the render lattice the frame before
/// handed on is the same image as one rendered alone.
#[test]
fn static_smoke_copies_the_estimates_and_carries_the_lattice() {
    let scenes: Vec<Arc<Scene>> = (0..9).map(|_| Arc::new(scene(1.0, 32))).collect();
    let scene_of = |f: usize| Ok(scenes[f].clone());
    let settings = &scenes[0].settings.cache;
    let mut tc = TemporalCache::new(9, settings, &scene_of);
    let (s2, c2, st) = tc.frame(2, None).unwrap();
    assert_eq!(st.evaluations, 0);
    assert!(st.copied > 0);
    let (_, _, after) = fumee::integrator::render_with_cache(&s2, false, Some(c2));
    let (s3, c3, _) = tc.frame(3, after).unwrap();
    let (carried, stats, _) = fumee::integrator::render_with_cache(&s3, false, Some(c3));
    assert!(
        stats.cache.unwrap().lattice_carried > 0,
        "the render lattice was carried"
    );
    let mut fresh = TemporalCache::new(9, settings, &scene_of);
    let (s3b, c3b, _) = fresh.frame(3, None).unwrap();
    let (alone, _, _) = fumee::integrator::render_with_cache(&s3b, false, Some(c3b));
    assert!(
        carried.pixels == alone.pixels,
        "the carried lattice changed the image"
    );
}
