//! ARIC records next to sharp shadow edges (the causes of the Cornell box's −20…−50 %
//! blocks): the equivalent sources of a record must describe the light its neighbours
//! receive, not only the light that reached the record itself.

mod common;

use common::write_scene;
use fumee::cache::{CachedSurfaces, RecordSite};
use fumee::scene::Scene;
use fumee::surface::luminance;
use glam::Vec3;

/// A 2 × 2 m white floor at z = 0, an opaque plate over x < 0 at z = 0.3 and a small
/// emissive quad (side 0.1 m, centred on x = 0) at z = 1: the floor is in the plate's
/// shadow for x < −0.02 and lit for x > 0.02 (the plate's edge seen from the light's
/// two sides: ±0.05 · 0.3/0.7). No sun or sky (`light = []`). Camera: one pixel looking down (the fill is not used).
fn shadow_scene(extra: &str) -> String {
    format!(
        "light = []\n[camera]\nposition = [0.5, 0.0, 2.0]\nlook_at = [0.5, 0.0, 0.0]\nup = [0, 1, 0]\nfov = 10\nresolution = [1, 1]\n\
         [render]\nmethod = \"cached\"\nspp = 1\n[cache]\nsurfaces = \"aric\"\n{extra}\n\
         [[quad]]\ncorner = [-1, -1, 0]\nedge_u = [2, 0, 0]\nedge_v = [0, 2, 0]\nalbedo = 0.5\n\
         [[quad]]\ncorner = [-1, -1, 0.3]\nedge_u = [1, 0, 0]\nedge_v = [0, 2, 0]\nalbedo = 0.5\n\
         [[quad]]\ncorner = [-0.05, -0.05, 1.0]\nedge_u = [0.1, 0, 0]\nedge_v = [0, 0.1, 0]\nalbedo = 0\nemission = 100\n"
    )
}

/// A record in the shadow, 6 cm from the edge: before the fix it had no light source
/// (its light samples were all occluded and dropped), so its fits saw the shadow's
/// level everywhere and its +x axis (0.3 m: the plate is the nearest geometry) reached
/// into the lit floor with E ≈ 10× too low. Now the occluded light samples are kept as
/// sources with V tested at every re-estimate: the lit side is either predicted within
/// 25 % (the record's light samples have ≈ 3 % noise; the fit is second order across an
/// edge) or excluded from the zone.
#[test]
fn shadowed_record_does_not_extend_into_the_light() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::load(&write_scene(dir.path(), &shadow_scene(""))).unwrap();
    let t = CachedSurfaces::fill(&scene, false).unwrap();
    let hi_scene = Scene::load(&write_scene(
        dir.path(),
        &shadow_scene("surface_directions = 4096\nsurface_light_samples = 4096"),
    ))
    .unwrap();
    let hi = CachedSurfaces::fill(&hi_scene, false).unwrap();
    let albedo = Vec3::splat(0.5);
    let (z, x_shadow) = (Vec3::Z, Vec3::new(-0.06, 0.0, 0.0));
    let shadow_site = RecordSite {
        x: x_shadow,
        ng: z,
        ns: z,
        view: -z,
        albedo,
    };
    let rec = t.create_record(shadow_site, 1, 0);
    let e_shadow = luminance(hi.create_record(shadow_site, 2, 0).irradiance);
    let mut tested = 0;
    for x in [0.03f32, 0.06, 0.1, 0.15, 0.2] {
        let p = Vec3::new(x, 0.0, 0.0);
        let truth = luminance(
            hi.create_record(
                RecordSite {
                    x: p,
                    ng: z,
                    ns: z,
                    view: -z,
                    albedo,
                },
                3,
                0,
            )
            .irradiance,
        );
        // The lit floor is far brighter than the shadow: the test means something.
        assert!(
            truth > 4.0 * e_shadow,
            "x = {x}: {truth} vs shadow {e_shadow}"
        );
        if let Some((_, e)) = rec.lookup(p, z) {
            tested += 1;
            let got = luminance(e);
            assert!(
                (got - truth).abs() < 0.25 * truth,
                "x = {x}: record in the shadow predicts {got}, truth {truth} (lengths {:?})",
                rec.lengths
            );
        }
    }
    println!(
        "shadow record: E {:.3} (truth {e_shadow:.3}), lengths {:?}, {tested} lit points inside",
        luminance(rec.irradiance),
        rec.lengths
    );
}

/// A floor (z = 0, x ∈ [0, 1]) against a wall (x = 1) with the sun behind the wall at
/// 45° (`direction_to_sun = (1, 0, 1)`, 3 W/m²): the whole floor is in the wall's shadow
/// and nothing else lights it (no sky, no other surface lit), so E = 0 there exactly.
fn corner_scene() -> String {
    "[[light]]\ntype = \"sun\"\ndirection_to_sun = [1, 0, 1]\nirradiance = 3\n\
     [camera]\nposition = [0.3, 0.5, 0.6]\nlook_at = [1.0, 0.5, 0.0]\nfov = 30\nresolution = [1, 1]\n\
     [render]\nmethod = \"cached\"\nspp = 1\n[cache]\nsurfaces = \"aric\"\n\
     [[quad]]\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\nalbedo = 0.5\n\
     [[quad]]\ncorner = [1, 0, 0]\nedge_u = [0, 1, 0]\nedge_v = [0, 0, 1]\nalbedo = 0.5\n"
        .to_string()
}

/// Concave corner: a record on the edge where the floor meets the wall (a camera ray's
/// hit can lie on the wall's plane) must not see the sun through the wall. With its rays
/// leaving from x + ε n (no step back toward the viewer: `view` = 0) they start on the
/// wall's plane, meet the wall at t = 0 ± round-off, and those rounded below 0 pass
/// through it: the record gets part of the sun's 3 cos 45° = 2.12 W/m² (0.54 measured;
/// the full 2.12 while the BVH also skipped walls nearer than 1e-4); leaving from
/// x + ε n − ε d it gets the shadow's 0.
#[test]
fn record_in_a_concave_corner_does_not_see_through_the_wall() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::load(&write_scene(dir.path(), &corner_scene())).unwrap();
    let t = CachedSurfaces::fill(&scene, false).unwrap();
    let (z, albedo) = (Vec3::Z, Vec3::splat(0.5));
    let x = Vec3::new(1.0, 0.5, 0.0);
    let view = (x - scene.camera.position).normalize();
    let leaking = luminance(
        t.create_record(
            RecordSite {
                x,
                ng: z,
                ns: z,
                view: Vec3::ZERO,
                albedo,
            },
            1,
            0,
        )
        .irradiance,
    );
    // The degenerate case is real: without the step back the sun leaks in.
    assert!(
        leaking > 0.1 * 3.0 * 0.5f32.sqrt(),
        "leaking record {leaking}"
    );
    let e = luminance(
        t.create_record(
            RecordSite {
                x,
                ng: z,
                ns: z,
                view,
                albedo,
            },
            1,
            0,
        )
        .irradiance,
    );
    println!("corner record: E {e} (leaking {leaking})");
    // Only the wall's unlit face and the unlit floor around: E = 0 up to round-off.
    assert!(e < 1e-3 * leaking, "corner record E {e}");
}

/// A floor under a roof (z = 2) with an emissive quad at z = 0.95, and the
/// default lights (a 3 W/m² sun and a dim sky, both hidden by the roof from the floor's
/// centre). With one light chosen per sample by power, the sun took 77 % of a record's
/// 256 light samples, the ceiling light ≈ 36 ± 5.5 of them: ±15 % noise per record (the
/// Cornell box's blotches). Sampling each light on its own (the sun once, stratified
/// emitter samples) leaves the hemisphere paths' noise: below 4 % here (measured 0.95 %;
/// 12.6 % with one light chosen per sample by power).
#[test]
fn record_light_samples_are_not_starved_by_an_occluded_sun() {
    let text = "[camera]\nposition = [0.0, 0.0, 0.5]\nlook_at = [0.0, 0.0, 0.0]\nup = [0, 1, 0]\nfov = 20\nresolution = [1, 1]\n\
         [render]\nmethod = \"cached\"\nspp = 1\n[cache]\nsurfaces = \"aric\"\n\
         [[quad]]\ncorner = [-1, -1, 0]\nedge_u = [2, 0, 0]\nedge_v = [0, 2, 0]\nalbedo = 0.5\n\
         [[quad]]\ncorner = [-3, -3, 2]\nedge_u = [6, 0, 0]\nedge_v = [0, 6, 0]\nalbedo = 0.5\n\
         [[quad]]\ncorner = [-0.15, -0.15, 0.95]\nedge_u = [0.3, 0, 0]\nedge_v = [0, 0.3, 0]\nalbedo = 0\nemission = 12\n";
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::load(&write_scene(dir.path(), text)).unwrap();
    assert!(
        scene.lights.lights.len() == 3,
        "sun, sky and the emissive quad"
    );
    let t = CachedSurfaces::fill(&scene, false).unwrap();
    let (z, albedo) = (Vec3::Z, Vec3::splat(0.5));
    let x = Vec3::new(0.0, 0.0, 0.0);
    let e: Vec<f32> = (0..8)
        .map(|seed| {
            luminance(
                t.create_record(
                    RecordSite {
                        x,
                        ng: z,
                        ns: z,
                        view: -z,
                        albedo,
                    },
                    100 + seed,
                    0,
                )
                .irradiance,
            )
        })
        .collect();
    let mean = e.iter().sum::<f32>() / e.len() as f32;
    let sd = (e.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / (e.len() - 1) as f32).sqrt();
    println!("record E over 8 seeds: {e:?}, relative sd {:.4}", sd / mean);
    // E ≈ L A cos²/h² = 12 · 0.09 / 0.95² = 1.2 W/m² of direct light: the test means something.
    assert!(mean > 1.0, "mean E {mean}");
    assert!(sd < 0.04 * mean, "relative sd {}", sd / mean);
}
