//! The cached method's settings derived from the scene (`scene::cache_auto`): the rules
//! on given figures, the analysis on the suite's family scenes, keys written in `[cache]`
//! winning over derived values, and the derived settings' error on a walled room.

mod common;

use fumee::bench::suite::families;
use fumee::scene::cache_auto::{self, SceneAnalysis};
use fumee::scene::{CacheSettings, Method, Scene, SurfaceMethod};

/// Figures of open smoke in sun and sky: no surface near, no lamp.
fn open() -> SceneAnalysis {
    SceneAnalysis {
        smoke_points: 2048,
        mean_sigma_t: 2.0,
        wall_fraction: 0.1,
        room_size: Some(3.0),
        lamp_share: 0.0,
        lamps: 0,
        voxel: 0.05,
        surface_diagonal: Some(10.0),
        pixel_footprint: 0.01,
    }
}

/// Figures of a walled corridor in thin smoke lit by ceiling lamps (family e's).
fn walled() -> SceneAnalysis {
    SceneAnalysis {
        smoke_points: 2048,
        mean_sigma_t: 0.15,
        wall_fraction: 0.88,
        room_size: Some(1.33),
        lamp_share: 1.0,
        lamps: 5,
        voxel: 0.2,
        surface_diagonal: Some(18.26),
        pixel_footprint: 0.07,
    }
}

#[test]
fn open_smoke_keeps_the_default_settings() {
    let mut s = CacheSettings::default();
    let d = cache_auto::derive(&open(), &mut s, &[]);
    assert_eq!(s, CacheSettings::default());
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0].key, "surfaces");
    assert!(d[0].reason.contains("open smoke"), "{}", d[0].reason);
}

#[test]
fn walled_lamp_lit_smoke_gets_the_surface_cache() {
    let a = walled();
    let mut s = CacheSettings::default();
    let d = cache_auto::derive(&a, &mut s, &[]);
    assert_eq!(s.surfaces, SurfaceMethod::Aric);
    assert!(s.surface_smoke && !s.surface_pixel_direct);
    assert_eq!(s.max_optical_radius, cache_auto::ENCLOSED_OPTICAL_RADIUS);
    // Zones: the smaller of 4 voxels (0.8 m) and a quarter of the room (0.33 m).
    let room = cache_auto::ROOM_FRACTION * 1.33;
    assert!((s.max_radius_voxels * a.voxel - room).abs() < 1e-4 * room);
    assert!((s.surface_max_radius * 18.26 - room).abs() < 1e-4 * room);
    // One pixel's footprint (0.07 m) is below the default 0.005 × 18.26 = 0.091 m: kept.
    assert_eq!(
        s.surface_min_radius,
        CacheSettings::default().surface_min_radius
    );
    assert_eq!(s.directions, cache_auto::ENCLOSED_DIRECTIONS);
    assert_eq!(
        s.surface_directions,
        cache_auto::ENCLOSED_SURFACE_DIRECTIONS
    );
    // Every derived key is reported once with a reason.
    let mut keys: Vec<&str> = d.iter().map(|x| x.key).collect();
    keys.sort_unstable();
    keys.dedup();
    assert_eq!(keys.len(), d.len());
    assert!(d.iter().all(|x| !x.reason.is_empty()));
    // Idempotent: a second derivation changes nothing.
    let mut again = s.clone();
    assert_eq!(cache_auto::derive(&a, &mut again, &[]), d);
    assert_eq!(again, s);
}

#[test]
fn a_coarse_image_raises_the_smallest_surface_record_to_a_pixel() {
    let a = SceneAnalysis {
        pixel_footprint: 0.2,
        ..walled()
    };
    let mut s = CacheSettings::default();
    cache_auto::derive(&a, &mut s, &[]);
    assert!((s.surface_min_radius * 18.26 - 0.2).abs() < 1e-4);
    assert!(s.surface_min_radius <= s.surface_max_radius);
}

#[test]
fn few_lamps_get_their_direct_light_per_pixel() {
    for (lamps, share, pd) in [
        (1, 1.0, true),
        (2, 0.9, true),
        (3, 1.0, false),
        (1, 0.2, false),
    ] {
        let a = SceneAnalysis {
            lamps,
            lamp_share: share,
            ..walled()
        };
        let mut s = CacheSettings::default();
        cache_auto::derive(&a, &mut s, &[]);
        assert_eq!(s.surface_pixel_direct, pd, "{lamps} lamps, share {share}");
        assert_eq!(s.surfaces, SurfaceMethod::Aric);
    }
}

#[test]
fn given_keys_win_over_derived_values() {
    let mut s = CacheSettings {
        surface_smoke: false,
        directions: 64,
        ..CacheSettings::default()
    };
    let given = ["surface_smoke".to_string(), "directions".to_string()];
    let d = cache_auto::derive(&walled(), &mut s, &given);
    assert!(!s.surface_smoke);
    assert_eq!(s.directions, 64);
    assert_eq!(s.surfaces, SurfaceMethod::Aric);
    for k in given {
        let x = d.iter().find(|x| x.key == k).unwrap();
        assert!(x.reason.contains("given in [cache]"), "{x:?}");
    }
}

#[test]
fn a_second_derivation_over_open_smoke_undoes_the_first() {
    let mut s = CacheSettings::default();
    cache_auto::derive(&walled(), &mut s, &[]);
    cache_auto::derive(&open(), &mut s, &[]);
    assert_eq!(s, CacheSettings::default());
}

fn family_scene(name: &str, dir: &std::path::Path, extra: &str) -> Scene {
    let f = families::families()
        .into_iter()
        .find(|f| f.name == name)
        .unwrap();
    let path = f.write(&dir.join(name), (24, 12)).unwrap();
    let mut text = std::fs::read_to_string(&path).unwrap();
    text = format!("[render]\nmethod = \"cached\"\n{extra}\n{text}");
    std::fs::write(&path, text).unwrap();
    Scene::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The analysis on the suite's scenes: the open plume (a) in sun and sky keeps the
/// defaults; the corridors (e, f) and the CFD room (g) are enclosed and lamp-lit, and get
/// the ARIC surface cache reading the smoke from the volume cache (docs/METHODS.md,
/// "Settings derived from the scene").
#[test]
fn the_suite_families_derive_what_the_docs_say() {
    let dir = tempfile::tempdir().unwrap();
    let a = family_scene("a", dir.path(), "");
    let fa = cache_auto::analyse(&a);
    assert!(fa.smoke_points > 1000, "{fa:?}");
    assert!(!fa.enclosed() && !fa.lamp_lit(), "{fa:?}");
    assert_eq!(a.settings.cache, CacheSettings::default());
    assert!(
        a.notes
            .iter()
            .any(|n| n.starts_with("cache: scene analysis"))
    );
    for name in ["e", "f", "g"] {
        let s = family_scene(name, dir.path(), "");
        let f = cache_auto::analyse(&s);
        assert!(f.enclosed() && f.lamp_lit(), "{name}: {f:?}");
        let c = &s.settings.cache;
        assert_eq!(c.surfaces, SurfaceMethod::Aric, "{name}");
        assert!(c.surface_smoke, "{name}");
        // Five lamps in the corridors: direct light in the records; two in the room: per pixel.
        assert_eq!(c.surface_pixel_direct, name == "g", "{name}");
        // Every derived value is in the log with its reason.
        for key in ["surfaces", "surface_smoke", "max_radius_voxels"] {
            let note = format!("cache: {key} = ");
            assert!(
                s.notes.iter().any(|n| n.starts_with(&note)),
                "{name}: {key}"
            );
        }
    }
    // Family e's homogeneous smoke: the mean σ_t of the points the camera sees inside the
    // walls is the scene's 0.15 /m.
    let e = cache_auto::analyse(&family_scene("e", dir.path(), ""));
    assert!(
        (e.mean_sigma_t - families::CORRIDOR_SIGMA_T).abs() < 0.01 * families::CORRIDOR_SIGMA_T,
        "{e:?}"
    );
}

/// Keys written in `[cache]` keep their values; `auto = false` derives nothing; a path
/// scene is not analysed.
#[test]
fn keys_in_the_scene_file_win_and_auto_false_derives_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let e = family_scene(
        "e",
        dir.path(),
        "[cache]\nsurface_smoke = false\nmax_radius_voxels = 3\n",
    );
    let c = &e.settings.cache;
    assert_eq!(c.surfaces, SurfaceMethod::Aric);
    assert!(!c.surface_smoke);
    assert_eq!(c.max_radius_voxels, 3.0);
    assert!(
        e.notes
            .iter()
            .any(|n| n.starts_with("cache: surface_smoke") && n.contains("given in [cache]"))
    );
    let off = family_scene("e", dir.path(), "[cache]\nauto = false\n");
    assert_eq!(off.settings.cache.surfaces, SurfaceMethod::Path);
    assert!(!off.notes.iter().any(|n| n.starts_with("cache: ")));
    let f = families::families()
        .into_iter()
        .find(|f| f.name == "e")
        .unwrap();
    let path = Scene::load(&f.write(&dir.path().join("p"), (24, 12)).unwrap()).unwrap();
    assert_eq!(path.settings.method, Method::Path);
    assert!(!path.notes.iter().any(|n| n.starts_with("cache: ")));
}

/// A 4 × 2 × 2.5 m room of `[[quad]]`s (floor, ceiling, side walls, far end; the near end
/// open), thin homogeneous smoke (σ_t 0.3 /m, albedo 0.9) filling it, one ceiling lamp;
/// the camera inside looking down the room. `method` and `spp` from the caller.
fn small_room(dir: &std::path::Path, method: &str, spp: u32, seed: u64) -> std::path::PathBuf {
    let smoke = dir.join("room_smoke.vdb");
    if !smoke.exists() {
        // 0.1 m voxels over x ∈ [0, 4], y ∈ [−1, 1], z ∈ [0, 2.5].
        common::write_box(
            dir,
            "room_smoke.vdb",
            0.1,
            [0.05, -0.95, 0.05],
            [0, 0, 0],
            [39, 19, 24],
            1.0,
        );
    }
    let quad = |c: [f32; 3], u: [f32; 3], v: [f32; 3]| {
        format!("[[quad]]\ncorner = {c:?}\nedge_u = {u:?}\nedge_v = {v:?}\nalbedo = 0.7\n")
    };
    let mut text = format!(
        "[camera]\nposition = [0.3, 0.2, 1.3]\nlook_at = [4.0, -0.1, 1.1]\nfov = 60\nresolution = [24, 16]\n\
         [render]\nmethod = \"{method}\"\nspp = {spp}\nseed = {seed}\n\
         [[volume]]\nfile = \"room_smoke.vdb\"\ndensity_scale = 0.3\nalbedo = 0.9\n\
         [[light]]\ntype = \"point\"\nposition = [2.5, 0.3, 2.3]\nintensity = 4.0\nradius = 0.05\n"
    );
    for q in [
        quad([0.0, -1.0, 0.0], [4.0, 0.0, 0.0], [0.0, 2.0, 0.0]),
        quad([0.0, -1.0, 2.5], [4.0, 0.0, 0.0], [0.0, 2.0, 0.0]),
        quad([0.0, -1.0, 0.0], [4.0, 0.0, 0.0], [0.0, 0.0, 2.5]),
        quad([0.0, 1.0, 0.0], [4.0, 0.0, 0.0], [0.0, 0.0, 2.5]),
        quad([4.0, -1.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.5]),
    ] {
        text += &q;
    }
    let path = dir.join(format!("room_{method}_{seed}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// The derived settings on a small walled lamp-lit room reach the path tracer's image:
/// the ARIC surface cache reading the volume cache's smoke, the one lamp's direct light
/// per pixel, tight zones, 16 spp, against a
/// 2 × 4096-spp path-traced reference (its own noise measured from the two halves and
/// removed in quadrature). Bounds: the image mean within 2 % (the cache's bias; the
/// reference's mean is known to ~0.1 %), and the per-pixel relative RMSE under 8 %
/// (measured 3.9 % px, mean ratio 1.001 with this build: the bound leaves room
/// for other seeds' record placement, which decides most of the cache's error).
#[test]
fn derived_settings_reach_the_path_tracer_in_a_small_walled_room() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cached = Scene::load(&small_room(d, "cached", 16, 3)).unwrap();
    let c = &cached.settings.cache;
    assert_eq!(c.surfaces, SurfaceMethod::Aric, "{:?}", cached.notes);
    assert!(c.surface_smoke && c.surface_pixel_direct);
    let (img, _) = fumee::integrator::render(&cached, false);
    let (a, _) = common::render(&small_room(d, "path", 4096, 11));
    let (b, _) = common::render(&small_room(d, "path", 4096, 12));
    // Each half's relative noise is relrmse(A, B)/√2; their average's, relrmse(A, B)/2.
    let ref_noise = fumee::film::compare(&a, &b, None).unwrap().relative_rmse / 2.0;
    let reference = {
        let mut r = a.clone();
        for (p, q) in r.pixels.iter_mut().zip(&b.pixels) {
            for k in 0..3 {
                p[k] = 0.5 * (p[k] + q[k]);
            }
        }
        r
    };
    let m = fumee::film::compare(&img, &reference, None).unwrap();
    let err = (m.relative_rmse.powi(2) - ref_noise.powi(2))
        .max(0.0)
        .sqrt();
    println!(
        "cached 16 spp: relative RMSE {:.2} % (reference noise {:.2} % removed), mean ratio {:.4}",
        100.0 * err,
        100.0 * ref_noise,
        m.mean_ratio
    );
    assert!(
        (m.mean_ratio - 1.0).abs() < 0.02,
        "mean ratio {}",
        m.mean_ratio
    );
    assert!(err < 0.08, "relative RMSE {err}");
}
