//! Equivalent sources for light samples and the shadow-ray subsets of ARIC's shortening
//! test (`cache::surface`): facts of geometry, checked against closed forms.

mod common;

use common::write_scene;
use fumee::cache::surface_record::SurfaceSource;
use fumee::cache::{CachedSurfaces, RecordSite, shadow_subsets};
use fumee::scene::Scene;
use fumee::surface::luminance;
use glam::Vec3;

/// A point sampled on a Lambertian emitter of normal m: its irradiance at (p, n) is
/// `e · (cos_p'/cos_p)(cos_l'/cos_l)(d²/d'²)` exactly (radiance constant, intensity ∝
/// cos_l). Checked at grazing emission (cos_l = 0.017 at the record: a wall point 8.5 mm
/// below a ceiling panel), where the rise is 9.3× over 8 cm, and on the emitter's dark
/// side (0). A diffuse reflector's patch follows the same law (its radiance is the same
/// in every direction; no clamp on the rise) and is seen from both sides.
#[test]
fn emitter_sources_follow_the_cosine_law_at_grazing_angles() {
    let (r, n) = (Vec3::new(0.585, 1.0, 0.9905), Vec3::new(0.0, -1.0, 0.0));
    let s = Vec3::new(0.5, 0.5, 0.999);
    let m = Vec3::Z; // the panel's geometric normal (sign irrelevant)
    let e = Vec3::splat(0.01);
    let exact = |p: Vec3| {
        let (v0, v1) = (s - r, s - p);
        let (d0, d1) = (v0.length(), v1.length());
        let cos_p = |v: Vec3, d: f32| n.dot(v / d);
        let cos_l = |v: Vec3, d: f32| m.dot(v / d).abs();
        e.x * (cos_p(v1, d1) / cos_p(v0, d0)) * (cos_l(v1, d1) / cos_l(v0, d0)) * (d0 * d0)
            / (d1 * d1)
    };
    let em = SurfaceSource::emitter(r, n, s, Some(m), e, 0.001);
    let refl = SurfaceSource::new(r, n, s, Some(m), e, 0.001);
    for z in [0.9905f32, 0.98, 0.95, 0.92, 0.85] {
        let p = Vec3::new(0.585, 1.0, z);
        let got = em.irradiance(p, n).x;
        assert!(
            (got - exact(p)).abs() <= 1e-4 * exact(p),
            "z {z}: {got} vs {}",
            exact(p)
        );
    }
    // 8 cm below the emitter rises 9.3×, and so does a reflector's patch.
    let p = Vec3::new(0.585, 1.0, 0.92);
    assert!(exact(p) > 8.0 * e.x, "{}", exact(p));
    let got = refl.irradiance(p, n).x;
    assert!(
        (got - exact(p)).abs() <= 1e-4 * exact(p),
        "reflector {got} vs {}",
        exact(p)
    );
    // Above the panel's plane the emitter's emitting side is not seen; a reflector's
    // other side is, by the same law.
    let above = Vec3::new(0.585, 1.0, 1.05);
    assert_eq!(em.irradiance(above, n), Vec3::ZERO);
    let got = refl.irradiance(above, n).x;
    assert!(
        (got - exact(above)).abs() <= 1e-4 * exact(above),
        "{got} vs {}",
        exact(above)
    );
}

/// The subsets: distinct positions, at most k per light, every sample when k = 0 or the
/// light has ≤ k samples, and spread over the light's sample order (the first k samples
/// would lie in one of k equal bins; the subset hits at least half of them).
#[test]
fn shadow_subsets_are_distinct_and_spread() {
    for (n, k) in [
        (256usize, 32usize),
        (512, 32),
        (300, 32),
        (37, 8),
        (20, 32),
        (64, 0),
    ] {
        // Two lights interleaved: a sun sample at 0, then the emitter's n samples.
        let light_of: Vec<usize> = std::iter::once(0)
            .chain(std::iter::repeat_n(1, n))
            .collect();
        let g = shadow_subsets(&light_of, k);
        assert_eq!(g.len(), 2);
        assert_eq!(g[0].0, vec![0]);
        assert_eq!(g[0].1, vec![0]);
        let (members, subset) = &g[1];
        assert_eq!(members.len(), n);
        let want = if k == 0 { n } else { k.min(n) };
        assert_eq!(subset.len(), want, "n {n} k {k}");
        let mut sorted = subset.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), want, "duplicates for n {n} k {k}");
        assert!(subset.iter().all(|&i| i < n));
        let bins: std::collections::BTreeSet<usize> =
            subset.iter().map(|&i| i * want / n).collect();
        assert!(
            2 * bins.len() >= want,
            "n {n} k {k}: {} bins of {want}",
            bins.len()
        );
    }
}

/// A back wall under a ceiling panel (the Cornell box's wall tops): the direct light
/// rises ≈ 9× from 1 cm to 8 cm below the ceiling. A record 9.5 mm below it must predict
/// the light lower down within 15 % wherever its zone reaches (it predicted 0.42 where
/// the truth is 1.07: the emitter's normal was missed at grazing angles, so its samples
/// had no cosine profile, and the fits and the shortening test saw a flat light).
#[test]
fn a_record_below_a_ceiling_panel_sees_the_light_rise() {
    let text = |extra: &str| {
        format!(
            "light = []\n[camera]\nposition = [0.5, -1.3, 0.5]\nlook_at = [0.5, 0.5, 0.5]\nfov = 40\nresolution = [1, 1]\n\
             [render]\nmethod = \"cached\"\nspp = 1\n[cache]\nsurfaces = \"aric\"\n{extra}\n\
             [[quad]]\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\nalbedo = 0.73\n\
             [[quad]]\ncorner = [0, 0, 1]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\nalbedo = 0.73\n\
             [[quad]]\ncorner = [0, 1, 0]\nedge_u = [1, 0, 0]\nedge_v = [0, 0, 1]\nalbedo = 0.73\n\
             [[quad]]\ncorner = [0.35, 0.35, 0.999]\nedge_u = [0.3, 0, 0]\nedge_v = [0, 0.3, 0]\nalbedo = 0\nemission = 12\n"
        )
    };
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::load(&write_scene(dir.path(), &text(""))).unwrap();
    let t = CachedSurfaces::fill(&scene, false).unwrap();
    let hi_scene = Scene::load(&write_scene(
        dir.path(),
        &text("surface_directions = 4096\nsurface_light_samples = 4096"),
    ))
    .unwrap();
    let hi = CachedSurfaces::fill(&hi_scene, false).unwrap();
    let (n, albedo) = (Vec3::new(0.0, -1.0, 0.0), Vec3::splat(0.73));
    let cam = scene.camera.position;
    let at = |z: f32| Vec3::new(0.585, 1.0, z);
    let view = |p: Vec3| (p - cam).normalize();
    let x = at(0.9905);
    let rec = t.create_record(
        RecordSite {
            x,
            ng: n,
            ns: n,
            view: view(x),
            albedo,
        },
        1,
        0,
    );
    let top = luminance(
        hi.create_record(
            RecordSite {
                x,
                ng: n,
                ns: n,
                view: view(x),
                albedo,
            },
            2,
            0,
        )
        .irradiance,
    );
    let mut inside = 0;
    for z in [0.98f32, 0.96, 0.94, 0.92, 0.9] {
        let p = at(z);
        let truth = luminance(
            hi.create_record(
                RecordSite {
                    x: p,
                    ng: n,
                    ns: n,
                    view: view(p),
                    albedo,
                },
                3,
                0,
            )
            .irradiance,
        );
        let Some((_, e)) = rec.lookup(p, n) else {
            continue;
        };
        inside += 1;
        let got = luminance(e);
        println!("z {z}: record predicts {got:.4}, truth {truth:.4} (record E {top:.4})");
        assert!(
            (got - truth).abs() < 0.15 * truth,
            "z {z}: {got} vs {truth}"
        );
    }
    // The light does rise, and the zone does reach down: the test means something.
    let low = luminance(
        hi.create_record(
            RecordSite {
                x: at(0.92),
                ng: n,
                ns: n,
                view: view(at(0.92)),
                albedo,
            },
            4,
            0,
        )
        .irradiance,
    );
    assert!(low > 1.8 * top, "{low} vs {top}");
    assert!(
        inside >= 2,
        "{inside} points inside the zone (lengths {:?})",
        rec.lengths
    );
}
