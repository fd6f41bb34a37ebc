//! Temporal reuse of surface records across the frames of a sequence
//! (`CachedSurfaces::reuse`): a record is carried while the smoke along its 16 probe rays
//! has not changed beyond `temporal_tolerance`, and the whole surface cache is dropped
//! when the geometry, the lights or the settings change.

mod common;

use common::{fumee, stderr, stdout, write_box, write_scene};
use fumee::cache::FrameCache;
use fumee::cache::{CachedSurfaces, SurfaceStats};
use fumee::film::{Image, compare};
use fumee::integrator::render_with_cache;
use fumee::scene::Scene;
use std::path::Path;

/// A 4 × 4 m grey floor under a 0.4 m emissive panel at z = 1.2 and a 1 × 1 × 0.5 m slab
/// of thin smoke (σ_t = 0.8 /m, τ = 0.4 across it) from `smoke` (a VDB in `dir`), seen
/// from above at 48 × 36 by the cached method with ARIC surface records.
fn room(dir: &Path, smoke: &str, emission: f32, cache: &str) -> Scene {
    let text = format!(
        "light = []\n[camera]\nposition = [0, -2.2, 2.4]\nlook_at = [0, 0, 0]\nfov = 70\nresolution = [48, 36]\n\
         [render]\nmethod = \"cached\"\nspp = 16\nseed = 3\n\
         [cache]\nsurfaces = \"aric\"\nsurface_directions = 1024\nsurface_light_samples = 512\n{cache}\n\
         [[volume]]\nfile = \"{smoke}\"\ndensity_scale = 0.8\nalbedo = 0.9\n\
         [[quad]]\ncorner = [-2, -2, 0]\nedge_u = [4, 0, 0]\nedge_v = [0, 4, 0]\nalbedo = 0.5\n\
         [[quad]]\ncorner = [-0.2, -0.2, 1.2]\nedge_u = [0.4, 0, 0]\nedge_v = [0, 0.4, 0]\nalbedo = 0\nemission = {emission}\n"
    );
    Scene::load(&write_scene(dir, &text)).unwrap()
}

/// A slab of 1/16 m voxels over x ∈ [x0, x0 + 1], y ∈ [−0.5, 0.5], z ∈ [0.25, 0.75].
fn slab(dir: &Path, name: &str, x0: f64) {
    let h = 1.0 / 16.0;
    write_box(
        dir,
        name,
        h,
        [x0 + h / 2.0, -0.5 + h / 2.0, 0.25 + h / 2.0],
        [0, 0, 0],
        [15, 15, 7],
        1.0,
    );
}

/// The room over a slab at x0 = −0.5 and its first sequence frame.
fn first_frame(dir: &Path) -> (Scene, (Image, SurfaceStats, FrameCache)) {
    slab(dir, "a.vdb", -0.5);
    let s = room(dir, "a.vdb", 40.0, "");
    let first = run(&s, Some(FrameCache::start()));
    (s, first)
}

fn run(s: &Scene, prev: Option<FrameCache>) -> (Image, SurfaceStats, FrameCache) {
    let (img, stats, next) = render_with_cache(s, false, prev);
    (img, stats.cache.unwrap().surface.unwrap(), next.unwrap())
}

/// Pixels that show the floor past almost no smoke (the surface records' own pixels).
fn clear_floor(img: &Image) -> Vec<bool> {
    let t = &img.aov("transmittance").unwrap().data;
    t.iter()
        .zip(&img.pixels)
        .map(|(&t, p)| t >= 0.99 && p[1] > 0.0)
        .collect()
}

/// The same scene twice: every surface record is kept, the fill adds almost none
/// (≤ 2 %: rays the old records cover make no record) and the image is the fresh one
/// up to the render pass's own sampling (same seed; ≤ 1 % mean relative difference on
/// the clear floor, where another seed's records are 3–4 % away: measured below).
#[test]
fn identical_frames_keep_every_surface_record() {
    let dir = tempfile::tempdir().unwrap();
    let (mut s, (fresh, st1, cache)) = first_frame(dir.path());
    let n = cache.surface_len();
    assert!(n > 50 && n == st1.records, "{st1:?}");
    let (reused, st2, _) = run(&s, Some(cache));
    eprintln!("fresh {st1:?}\nreused {st2:?}");
    assert_eq!(st2.kept, n);
    assert_eq!(st2.dropped_smoke + st2.dropped_scene, 0);
    assert!(st2.new_records * 50 <= n, "{st2:?}");
    let mask = clear_floor(&fresh);
    let same = compare(&reused, &fresh, Some(&mask)).unwrap();
    s.settings.seed = 4;
    let (another, _, _) = run(&s, Some(FrameCache::start()));
    let seed = compare(&another, &fresh, Some(&mask)).unwrap();
    eprintln!(
        "reused vs fresh {:.4}, another seed vs fresh {:.4}",
        same.mean_relative_difference, seed.mean_relative_difference
    );
    assert!(same.mean_relative_difference < 0.01, "{same:?}");
    assert!(same.mean_relative_difference < 0.5 * seed.mean_relative_difference);
}

/// The slab moves 1 m along x between the frames: records whose probes cross the old
/// or the new slab are dropped, those far from both are kept. Carrying every record
/// regardless (tolerance 10⁹, the control) leaves the old slab's shadow and light on
/// the floor. Against a fresh render of the new frame, beyond the noise another seed's
/// fresh render shows (`√(e² − e_seed²)`), the reused frame's staleness is at most half
/// the control's (measured 0.05 against 0.157: the records kept see the slab's change
/// only through light that went past it more than once), and the control is at least
/// 1.5× as far as the reused frame (measured 0.163 against 0.068).
#[test]
fn moved_smoke_drops_the_records_that_see_it() {
    let dir = tempfile::tempdir().unwrap();
    slab(dir.path(), "a.vdb", -1.0);
    slab(dir.path(), "b.vdb", 0.0);
    let (_, st1, cache) = run(
        &room(dir.path(), "a.vdb", 40.0, ""),
        Some(FrameCache::start()),
    );
    let mut next = room(dir.path(), "b.vdb", 40.0, "");
    let (reused, st2, _) = run(&next, Some(cache.clone()));
    eprintln!("first {st1:?}\nmoved {st2:?}");
    assert!(st2.dropped_smoke > 0 && st2.kept > 0, "{st2:?}");
    let (fresh, _, _) = run(&next, Some(FrameCache::start()));
    next.settings.seed = 4;
    let (another, _, _) = run(&next, Some(FrameCache::start()));
    let blind = room(dir.path(), "b.vdb", 40.0, "temporal_tolerance = 1e9");
    let (_, _, blind_cache) = run(
        &room(dir.path(), "a.vdb", 40.0, "temporal_tolerance = 1e9"),
        Some(FrameCache::start()),
    );
    let (stale, st3, _) = run(&blind, Some(blind_cache));
    assert_eq!(st3.dropped_smoke, 0);
    let mask = clear_floor(&fresh);
    let e = |img: &Image| {
        compare(img, &fresh, Some(&mask))
            .unwrap()
            .mean_relative_difference
    };
    let (e_reused, e_seed, e_stale) = (e(&reused), e(&another), e(&stale));
    eprintln!("vs fresh: reused {e_reused:.4}, another seed {e_seed:.4}, stale {e_stale:.4}");
    let beyond_noise = |e: f64| (e * e - e_seed * e_seed).max(0.0).sqrt();
    assert!(
        beyond_noise(e_reused) <= 0.5 * beyond_noise(e_stale),
        "staleness {} vs the control's {}",
        beyond_noise(e_reused),
        beyond_noise(e_stale)
    );
    assert!(e_stale > 1.5 * e_reused, "{e_stale} vs {e_reused}");
}

/// The shares of the records' light over the smoke test's probes (`LightShares`) sum
/// to 1, and under the panel (no walls: the floor's light is nearly all direct) the
/// light probe holds most of it and points up at the panel.
#[test]
fn light_shares_follow_where_the_light_came_from() {
    let dir = tempfile::tempdir().unwrap();
    slab(dir.path(), "a.vdb", 1.0);
    let s = room(dir.path(), "a.vdb", 40.0, "");
    let t = CachedSurfaces::fill(&s, false).unwrap();
    let mut under = 0;
    for r in &t.cache.records {
        let sh = &r.light_shares;
        let sum: f32 = sh.shares.iter().sum();
        assert!((sum - 1.0).abs() < 1e-4, "{sh:?}");
        let offset = r.position.truncate().length();
        if offset < 0.8 {
            under += 1;
            eprintln!(
                "{:?} light share {:.3} direction {:?}",
                r.position, sh.shares[16], sh.light_direction
            );
            // The panel's centre is seen at z / |·| = 1.2 / √(1.2² + offset²).
            let expected = 1.2 / (1.44 + offset * offset).sqrt();
            assert!(sh.shares[16] > 0.8, "{:?} {sh:?}", r.position);
            assert!(
                (sh.light_direction.z - expected).abs() < 0.05,
                "{:?} {sh:?}",
                r.position
            );
        }
    }
    assert!(under >= 3, "records under the panel: {under}");
}

/// A brighter panel drops every surface record (their E holds the panel's light), and
/// the reused frame is identical at 1 and 2 threads.
#[test]
fn light_change_drops_all_and_reuse_is_thread_independent() {
    let dir = tempfile::tempdir().unwrap();
    let (mut s, (_, _, cache)) = first_frame(dir.path());
    let n = cache.surface_len();
    let (_, st, _) = run(&room(dir.path(), "a.vdb", 60.0, ""), Some(cache.clone()));
    assert_eq!((st.dropped_scene, st.kept), (n, 0), "{st:?}");
    let mut images = Vec::new();
    for threads in [1, 2] {
        s.settings.threads = Some(threads);
        images.push(run(&s, Some(cache.clone())).0);
    }
    assert_eq!(images[0].pixels, images[1].pixels);
}

/// `fumee bench temporal --room` on static smoke with a still camera: the second frame
/// keeps every surface record of the first (the probes see the same smoke) and builds
/// at most 10 % more (hits the first frame's 8 fill rounds per chunk left uncovered;
/// measured 20 of 412), and the bench prints it.
#[test]
fn room_bench_keeps_every_surface_record_on_static_smoke() {
    let out = fumee(&[
        "bench",
        "temporal",
        "--room",
        "--static-smoke",
        "--first",
        "40",
        "--frames",
        "2",
        "--orbit",
        "0",
        "--resolution",
        "32x24",
        "--spp",
        "1",
    ]);
    let text = stdout(&out);
    assert!(out.status.success(), "{}\n{text}", stderr(&out));
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().starts_with("surface records: independent"))
        .collect();
    assert_eq!(lines.len(), 2, "{text}");
    let numbers = |l: &str| -> Vec<usize> {
        l.split(|c: char| !c.is_ascii_digit())
            .filter_map(|w| w.parse().ok())
            .collect()
    };
    // "surface records: independent N | reuse kept K dropped D new M (...)"
    let second = numbers(lines[1]);
    let (n, kept, dropped, new) = (second[0], second[1], second[2], second[3]);
    assert!(n > 20, "{text}");
    assert_eq!((kept, dropped), (n, 0), "{text}");
    assert!(new * 10 <= n, "{text}");
}
