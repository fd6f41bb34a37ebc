//! IES LM-63 profiles: hand-made files read as tabulated (variants of the header, TILT,
//! symmetries), their flux against the analytic integral, renders against point lights
//! and closed forms, and broken files refused with the file and the line named.

mod common;

use common::analytic::{at, lum, ray_dir};
use common::{mean_and_se, render, write_scene};
use fumee::scene::Scene;
use fumee::scene::ies::{IesProfile, OrientedProfile};
use glam::Vec3;
use std::f64::consts::PI;
use std::sync::Arc;

/// The text of a type C file with `header` lines (up to and including TILT), vertical
/// angles `v`, horizontal angles `h` and candela `f(θ, φ)` (degrees), 10 values a line.
fn ies_text(header: &str, v: &[f64], h: &[f64], f: impl Fn(f64, f64) -> f64) -> String {
    let mut s = format!(
        "{header}\n1 -1 1.0 {} {} 1 2 0.1 0.1 0.0\n1.0 1.0 50\n",
        v.len(),
        h.len()
    );
    let line = |xs: Vec<f64>| {
        xs.chunks(10)
            .map(|c| {
                c.iter()
                    .map(|x| format!("{x}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    s += &line(v.to_vec());
    s += "\n";
    s += &line(h.to_vec());
    s += "\n";
    for &p in h {
        s += &line(v.iter().map(|&t| f(t, p)).collect());
        s += "\n";
    }
    s
}

const HEADER_2002: &str = "IESNA:LM-63-2002\n[TEST] hand-made\n[MANUFAC] fumee tests\nTILT=NONE";

/// `lo, lo + step, …, hi`.
fn range(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let n = ((hi - lo) / step).round() as usize;
    (0..=n).map(|k| lo + k as f64 * step).collect()
}

fn parse(text: &str) -> Result<IesProfile, String> {
    IesProfile::parse(text, "lamp.ies")
}

/// An isotropic profile of 100 cd: 100 cd in every direction, flux 4π · 100 lm (the
/// midpoint rule on 720 rings: relative error ~ (π/720)²/24 ≈ 1e-6).
#[test]
fn isotropic_profile_is_uniform_with_flux_four_pi_i() {
    let p = parse(&ies_text(
        HEADER_2002,
        &range(0.0, 180.0, 10.0),
        &[0.0],
        |_, _| 100.0,
    ))
    .unwrap();
    for (t, ph) in [(0.0, 0.0), (33.3, 17.0), (90.0, 200.0), (180.0, 359.0)] {
        assert_eq!(p.candela(t, ph), 100.0);
    }
    let flux = p.flux();
    assert!((flux - 400.0 * PI).abs() < 1e-4 * flux, "{flux}");
}

/// A cosine profile `I = I0 cos θ` on 0–90° (1° steps) emits `∫ I0 cos θ dω = π I0`
/// over the lower hemisphere; the bilinear table's chord error is ≤ (1°)²/8 of the
/// curvature, ~4e-5 relative: 2e-4 allowed.
#[test]
fn cosine_profile_flux_is_pi_i0() {
    let p = parse(&ies_text(
        HEADER_2002,
        &range(0.0, 90.0, 1.0),
        &[0.0],
        |t, _| 1000.0 * t.to_radians().cos(),
    ))
    .unwrap();
    let flux = p.flux();
    assert!((flux - 1000.0 * PI).abs() < 2e-4 * flux, "{flux}");
    assert_eq!(p.candela(120.0, 0.0), 0.0, "nothing above the horizontal");
}

/// The same quadrant-symmetric distribution `I = 100 + 60 sin θ cos 2φ` tabulated on
/// 0–90, 0–180, 90–270 (its mirror is the same function) and 0–360 horizontal angles
/// gives the same candela in every direction, exactly (the unfolded grids coincide).
#[test]
fn symmetry_variants_equal_the_full_profile() {
    let f = |t: f64, p: f64| 100.0 + 60.0 * t.to_radians().sin() * (2.0 * p.to_radians()).cos();
    let v = range(0.0, 180.0, 5.0);
    let full = parse(&ies_text(HEADER_2002, &v, &range(0.0, 360.0, 15.0), f)).unwrap();
    let variants = [
        range(0.0, 90.0, 15.0),
        range(0.0, 180.0, 15.0),
        range(90.0, 270.0, 15.0),
    ];
    let mut rng = fumee::sampling::Rng::new(3);
    for h in variants {
        let sym = parse(&ies_text(HEADER_2002, &v, &h, f)).unwrap();
        for _ in 0..2000 {
            let (t, p) = (180.0 * rng.uniform() as f64, 360.0 * rng.uniform() as f64);
            let (a, b) = (sym.candela(t, p), full.candela(t, p));
            assert!((a - b).abs() < 1e-9 * b, "{h:?} at ({t}, {p}): {a} vs {b}");
        }
        assert!((sym.flux() - full.flux()).abs() < 1e-9 * full.flux());
    }
    // The distribution itself: 160 cd at θ = 90°, φ = 0 and 180; 40 at φ = 90 and 270.
    for (p, want) in [(0.0, 160.0), (90.0, 40.0), (180.0, 160.0), (270.0, 40.0)] {
        assert!((full.candela(90.0, p) - want).abs() < 1e-9);
    }
}

/// The 1986 form (no first line, no keywords), LM-63-1995 with `TILT=INCLUDE` and its
/// tilt table, comma separators and values wrapped over lines all read the same table;
/// the multiplier and both ballast factors scale it.
#[test]
fn header_variants_tilt_include_and_multipliers() {
    let v = [0.0, 45.0, 90.0];
    let f = |t: f64, _| 300.0 - t;
    let plain = parse(&ies_text("TILT=NONE", &v, &[0.0], f)).unwrap();
    let tilt = "IESNA:LM-63-1995\n[TEST] tilt\nTILT=INCLUDE\n1\n3\n0, 45, 90\n1.0 0.95\n0.9";
    let with_tilt = parse(&ies_text(tilt, &v, &[0.0], f)).unwrap();
    let text = "IESNA91\n[TEST] scaled\nTILT=NONE\n1 1000 2.0 3 1 1 2 0 0 0\n0.5 0.8 40\n0 45\n90\n0\n300 255 210\n";
    let scaled = parse(text).unwrap();
    for t in [0.0, 20.0, 45.0, 80.0, 90.0] {
        assert_eq!(plain.candela(t, 0.0), f(t, 0.0));
        assert_eq!(with_tilt.candela(t, 0.0), f(t, 0.0));
        let want = 2.0 * 0.5 * 0.8 * f(t, 0.0);
        assert!((scaled.candela(t, 0.0) - want).abs() < 1e-9 * want);
    }
    assert_eq!(scaled.lamp_lumens, 1000.0);
    assert_eq!(plain.lamp_lumens, -1.0);
}

/// Broken files: each error names the file and, where there is one, the line and what
/// is wrong.
#[test]
fn broken_files_are_refused_with_file_and_line() {
    let good = ies_text(HEADER_2002, &[0.0, 45.0, 90.0], &[0.0], |_, _| 10.0);
    let lines: Vec<&str> = good.lines().collect();
    // Line 4 is TILT, 5 the counts, 6 the ballast line, 7 the vertical angles,
    // 8 the horizontal ones, 9 the candela values.
    let without_tilt: String = lines
        .iter()
        .filter(|l| !l.starts_with("TILT"))
        .map(|l| format!("{l}\n"))
        .collect();
    let cases = [
        (without_tilt, "lamp.ies: no TILT= line"),
        (
            good.replace("1.0 1.0 50", "1.0 1.0 fifty"),
            "lamp.ies line 6: the input watts must be a number (got \"fifty\")",
        ),
        (
            good.replace("\n10 10 10\n", "\n10 10\n"),
            "lamp.ies: the file ends at line 9 before candela value 3 of 3",
        ),
        (
            good.replace("\n10 10 10\n", "\n10 10 10 10\n"),
            "lamp.ies line 9: unexpected \"10\" after the 3 candela values",
        ),
        (
            good.replace(" 1 2 0.1", " 2 2 0.1"),
            "lamp.ies line 5: photometric type 2 (type B, floodlights) is not supported",
        ),
        (
            good.replace("0 45 90", "0 45 60"),
            "lamp.ies line 7: type C vertical angles must run 0-90, 0-180 or 90-180",
        ),
        (
            good.replace("0 45 90", "0 90 45"),
            "lamp.ies line 7: the vertical angles must increase",
        ),
        (
            good.replace("\n10 10 10\n", "\n10 -1 10\n"),
            "lamp.ies line 9: candela values must be >= 0",
        ),
        (
            good.replace("TILT=NONE", "TILT=lamp.tlt"),
            "lamp.ies line 4: TILT=lamp.tlt",
        ),
        (
            good.replace("1 -1 1.0 3 1", "1 -1 1.0 3.5 1"),
            "lamp.ies line 5: the number of vertical angles must be a whole number",
        ),
        (
            good.replace("\n10 10 10\n", "\n0 0 0\n"),
            "every candela value is 0",
        ),
    ];
    for (text, want) in cases {
        let err = parse(&text).unwrap_err();
        assert!(err.contains(want), "want {want:?}, got {err:?}\n{text}");
    }
    let err = parse(&good.replace("\n0\n", "\n45\n")).unwrap_err();
    assert!(
        err.contains("lamp.ies line 8: type C horizontal angles"),
        "{err}"
    );
    // Through a scene: the scene file and the profile are both named.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bad.ies"),
        good.replace("\n10 10 10\n", "\n10 10\n"),
    )
    .unwrap();
    let scene = write_scene(
        dir.path(),
        "[[light]]\ntype = \"point\"\nposition = [0, 0, 1]\nies = \"bad.ies\"\n",
    );
    let err = Scene::load(&scene).unwrap_err().to_string();
    assert!(
        err.contains("scene.toml")
            && err.contains("light[0].ies")
            && err.contains("bad.ies: the file ends at line 9"),
        "{err}"
    );
    let scene = write_scene(
        dir.path(),
        "[[light]]\ntype = \"point\"\nposition = [0, 0, 1]\nies = \"missing.ies\"\n",
    );
    let err = Scene::load(&scene).unwrap_err().to_string();
    assert!(err.contains("missing.ies"), "{err}");
}

/// The profile's frame: nadir along the light's direction, φ = 0 along world +X projected
/// (turned by `ies_rotate_deg`), φ = 90° along `u × nadir`.
#[test]
fn orientation_follows_the_documented_axes() {
    let p = Arc::new(
        parse(&ies_text(
            HEADER_2002,
            &range(0.0, 180.0, 5.0),
            &range(0.0, 360.0, 5.0),
            |t, p| 1.0 + t + p / 1000.0,
        ))
        .unwrap(),
    );
    let down = OrientedProfile::new(p.clone(), -Vec3::Z, 0.0);
    let at_angles = |o: &OrientedProfile, d: Vec3| o.angles(d.normalize());
    let (t, ph) = at_angles(&down, -Vec3::Z);
    assert!(t.abs() < 1e-3, "nadir {t}");
    let (t, ph2) = at_angles(&down, Vec3::X);
    assert!((t - 90.0).abs() < 1e-3 && ph2.abs() < 1e-3, "+X: {t} {ph2}");
    let (_, ph3) = at_angles(&down, Vec3::Y);
    assert!((ph3 - 90.0).abs() < 1e-3, "+Y is φ = 90°: {ph3}");
    let _ = ph;
    let turned = OrientedProfile::new(p.clone(), -Vec3::Z, 30.0);
    let (_, ph4) = at_angles(&turned, Vec3::X);
    assert!(
        (ph4 - 330.0).abs() < 1e-3,
        "turned 30°: +X at φ = -30°: {ph4}"
    );
    let side = OrientedProfile::new(p, Vec3::X, 0.0);
    let (t, _) = at_angles(&side, Vec3::X);
    assert!(t.abs() < 1e-3);
    let (t, ph5) = at_angles(&side, Vec3::Y);
    assert!(
        (t - 90.0).abs() < 1e-3 && ph5.abs() < 1e-3,
        "nadir +X: φ = 0 along +Y: {t} {ph5}"
    );
}

/// The plane scene of `physics_path` (24 × 18 point pixels, direct light, ρ = 0.8) with
/// `lights` and `files` (name, text) beside the scene, rendered with `method`.
fn plane(lights: &str, files: &[(&str, String)], method: &str, spp: u32) -> fumee::film::Image {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in files {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    let text = format!(
        "[camera]\nposition = [0.3, -4, 3]\nlook_at = [0, 0, 0]\nfov = 30\nresolution = [24, 18]\npixel_filter = \"point\"\n\
         [render]\nmethod = \"{method}\"\nspp = {spp}\nsurface_bounces = 0\n\
         [[quad]]\ncorner = [-10, -10, 0]\nedge_u = [20, 0, 0]\nedge_v = [0, 20, 0]\nalbedo = 0.8\n{lights}"
    );
    render(&write_scene(dir.path(), &text)).0
}

/// An isotropic profile of 150 cd renders the same image as a point light of
/// `candela = 150` (the factor is exactly 1 everywhere: equal to f32 rounding), with the
/// path tracer and the single-scattering method; a `lumens` key rescales it to the
/// point light of that flux.
#[test]
fn isotropic_profile_renders_as_a_point_light_of_the_same_intensity() {
    let iso = ies_text(HEADER_2002, &range(0.0, 180.0, 30.0), &[0.0], |_, _| 150.0);
    for method in ["path", "single"] {
        let a = plane(
            "[[light]]\ntype = \"point\"\nposition = [0.5, 0.2, 2]\nies = \"iso.ies\"\n",
            &[("iso.ies", iso.clone())],
            method,
            1,
        );
        let b = plane(
            "[[light]]\ntype = \"point\"\nposition = [0.5, 0.2, 2]\ncandela = 150\n",
            &[],
            method,
            1,
        );
        for (p, q) in a.pixels.iter().zip(&b.pixels) {
            assert!(
                (lum(*p) - lum(*q)).abs() <= 1e-5 * lum(*q),
                "{method}: {p:?} vs {q:?}"
            );
        }
    }
    let a = plane(
        "[[light]]\ntype = \"point\"\nposition = [0.5, 0.2, 2]\nies = \"iso.ies\"\nlumens = 1000\n",
        &[("iso.ies", iso)],
        "path",
        1,
    );
    let b = plane(
        "[[light]]\ntype = \"point\"\nposition = [0.5, 0.2, 2]\nlumens = 1000\n",
        &[],
        "path",
        1,
    );
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        // The profile's flux by the 720-ring midpoint rule: ~1e-6 relative.
        assert!(
            (lum(*p) - lum(*q)).abs() <= 1e-4 * lum(*q),
            "{p:?} vs {q:?}"
        );
    }
}

/// A cosine profile `I = I0 cos θ` (I0 = 2000 cd, nadir down) at height 2 lights the
/// plane with `E = I0 cos θ · cos θ / d²`, so each pixel is `ρ E / π / 683` W/(m²·sr).
/// Alone (delta light, 1 sample, exact up to the table's chord error ≤ 1e-3 away from the
/// horizon, pixels with cos θ > 0.2), and beside a sun, where next-event estimation picks
/// one light per sample by its importance: the ratio to `ρ(E_ies + E_sun cos θ_s)/π` has
/// mean 1 within 4.5 SE over the pixels (512 samples), by the path, single and cached
/// methods.
#[test]
fn cosine_profile_lights_a_plane_as_the_closed_form() {
    let cos = ies_text(HEADER_2002, &range(0.0, 90.0, 1.0), &[0.0], |t, _| {
        2000.0 * t.to_radians().cos()
    });
    let light = [0.5, 0.2, 2.0];
    let cam = [0.3, -4.0, 3.0];
    let e_ies = |x: [f64; 3]| {
        let v = [light[0] - x[0], light[1] - x[1], light[2] - x[2]];
        let d2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        let c = v[2] / d2.sqrt();
        (2000.0 / 683.0 * c * c / d2, c)
    };
    let lamp = format!("[[light]]\ntype = \"point\"\nposition = {light:?}\nies = \"cos.ies\"\n");
    let img = plane(&lamp, &[("cos.ies", cos.clone())], "path", 1);
    let mut checked = 0;
    for j in 0..18 {
        for i in 0..24 {
            let d = ray_dir(cam, [0.0; 3], [0.0, 0.0, 1.0], 30.0, (24, 18), (i, j));
            let x = at(cam, d, -cam[2] / d[2]);
            let (e, c) = e_ies(x);
            if c > 0.2 {
                let want = 0.8 * e / PI;
                let got = lum(img.get(i as usize, j as usize));
                assert!(
                    (got - want).abs() < 1e-3 * want,
                    "({i},{j}): {got} vs {want}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 100, "{checked} pixels checked");
    let sun_e = 2.0;
    let sun = format!(
        "{lamp}[[light]]\ntype = \"sun\"\ndirection_to_sun = [0, 0.5, 0.866025]\nirradiance = {sun_e}\n"
    );
    for method in ["path", "single", "cached"] {
        let img = plane(&sun, &[("cos.ies", cos.clone())], method, 512);
        let mut ratios = Vec::new();
        for j in 0..18 {
            for i in 0..24 {
                let d = ray_dir(cam, [0.0; 3], [0.0, 0.0, 1.0], 30.0, (24, 18), (i, j));
                let x = at(cam, d, -cam[2] / d[2]);
                let want = 0.8 * (e_ies(x).0 + sun_e * 0.866025) / PI;
                ratios.push(lum(img.get(i as usize, j as usize)) / want);
            }
        }
        let (mean, se) = mean_and_se(&ratios);
        assert!(
            (mean - 1.0).abs() < 4.5 * se + 1e-3,
            "{method}: {mean} ± {se}"
        );
    }
}

/// The quadrant-symmetric file renders the same image as its full 0–360 table (a spot
/// with the profile, turned 20° about its nadir, so every C-plane is crossed).
#[test]
fn symmetric_profile_renders_as_its_full_table() {
    let f = |t: f64, p: f64| 500.0 + 300.0 * t.to_radians().sin() * (2.0 * p.to_radians()).cos();
    let v = range(0.0, 90.0, 5.0);
    let quad = ies_text(HEADER_2002, &v, &range(0.0, 90.0, 10.0), f);
    let full = ies_text(HEADER_2002, &v, &range(0.0, 360.0, 10.0), f);
    let spot = |file: &str| {
        format!(
            "[[light]]\ntype = \"spot\"\nposition = [0.5, 0.2, 2]\ndirection = [0.1, 0, -1]\nies = \"{file}\"\nies_rotate_deg = 20\n"
        )
    };
    let a = plane(&spot("q.ies"), &[("q.ies", quad)], "path", 1);
    let b = plane(&spot("f.ies"), &[("f.ies", full)], "path", 1);
    let mut lit = 0;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        assert!(
            (lum(*p) - lum(*q)).abs() <= 1e-5 * lum(*q).max(1e-12),
            "{p:?} vs {q:?}"
        );
        lit += usize::from(lum(*q) > 0.0);
    }
    assert!(lit > 100);
}

/// The scene notes what a profile light emits: an isotropic 150 cd file has 4π · 150 =
/// 1885.0 lm; rescaled to `lumens = 1000` its peak is 1000 / (4π) = 79.6 cd.
#[test]
fn the_scene_notes_the_profile_peak_and_flux() {
    let dir = tempfile::tempdir().unwrap();
    let iso = ies_text(HEADER_2002, &range(0.0, 180.0, 30.0), &[0.0], |_, _| 150.0);
    std::fs::write(dir.path().join("iso.ies"), iso).unwrap();
    let scene = write_scene(
        dir.path(),
        "[[light]]\ntype = \"point\"\nposition = [0, 0, 1]\nies = \"iso.ies\"\nlumens = 1000\n",
    );
    let s = Scene::load(&scene).unwrap();
    let note = s
        .notes
        .iter()
        .find(|n| n.starts_with("light[0]: IES profile"))
        .expect("a note");
    assert!(
        note.contains("the file gives a peak of 150.0 cd and 1885.0 lm")
            && note.contains("the light emits a peak of 79.6 cd and 1000.0 lm"),
        "{note}"
    );
    assert!(
        s.inputs.iter().any(|p| p.ends_with("iso.ies")),
        "the profile is an input"
    );
}

/// `fumee cycles` refuses a profile light, naming the light and the file, rather than
/// export an isotropic light in its place.
#[test]
fn cycles_export_refuses_profile_lights() {
    let dir = tempfile::tempdir().unwrap();
    let iso = ies_text(HEADER_2002, &range(0.0, 180.0, 30.0), &[0.0], |_, _| 150.0);
    std::fs::write(dir.path().join("iso.ies"), iso).unwrap();
    let scene = write_scene(
        dir.path(),
        "[[light]]\ntype = \"spot\"\nposition = [0, 0, 1]\ndirection = [0, 0, -1]\nies = \"iso.ies\"\n\
         [[quad]]\ncorner = [-1, -1, 0]\nedge_u = [2, 0, 0]\nedge_v = [0, 2, 0]\n",
    );
    let Err(err) = fumee::cycles::generate(&scene, &Default::default()) else {
        panic!("a profile light is exported");
    };
    let err = err.to_string();
    assert!(
        err.contains("light[0] has the IES profile") && err.contains("iso.ies"),
        "{err}"
    );
}
