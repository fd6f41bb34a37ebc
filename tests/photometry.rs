//! Photometric scene keys against hand calculations (683 lm/W, Rec.709 luminance
//! weights), their errors, and the luminance output (EXR layer in cd/m² and the
//! false-colour PNG) of a Lambert plane under a sun given in lux.

mod common;

use common::write_scene;
use fumee::photometry::{LUMENS_PER_WATT, luminance, photometric};
use fumee::scene::{Light, Scene};
use glam::Vec3;
use std::f32::consts::PI;

/// A scene of one quad (albedo 0.5) and `lights` (TOML), loaded from a temp folder.
fn load(lights: &str) -> Result<Scene, String> {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "[camera]\nposition = [0, -4, 3]\nlook_at = [0, 0, 0]\nresolution = [8, 6]\n\
         [[quad]]\ncorner = [-1, -1, 0]\nedge_u = [2, 0, 0]\nedge_v = [0, 2, 0]\nalbedo = 0.5\n{lights}"
    );
    Scene::load(&write_scene(dir.path(), &text)).map_err(|e| e.to_string())
}

/// Relative difference `|a − b| / |b|`.
fn rel(a: f32, b: f32) -> f32 {
    (a - b).abs() / b.abs()
}

/// Each photometric key becomes the radiometric value of the hand calculation:
/// - point, 800 lm white: `I = 800 / (4π · 683)` W/sr per channel;
/// - point, 100 cd of colour (1, 0.5, 0.25): `I = 100/683 · c / Y(c)` (Y(c) = 0.5978);
/// - spot, 1000 lm in a 60° cone with blend 0.2: `I_v = Φ / (2π((1 − cos 30°) − s/2))`,
///   `s = 0.2 (1 − cos 30°)`;
/// - sun 50 000 lx: `E = 50 000 / 683` W/m²; environment 2000 cd/m²: `L = 2000/683`;
/// - quad 300 cd/m²: emitted radiance `300/683` W/(m²·sr).
#[test]
fn photometric_keys_convert_as_hand_calculations() {
    let s = load(
        "[[light]]\ntype = \"point\"\nposition = [0, 0, 2]\nlumens = 800\n\
         [[light]]\ntype = \"point\"\nposition = [0, 0, 2]\ncandela = 100\ncolour = [1, 0.5, 0.25]\n\
         [[light]]\ntype = \"spot\"\nposition = [0, 0, 2]\ndirection = [0, 0, -1]\nlumens = 1000\ncone_deg = 60\nblend = 0.2\n\
         [[light]]\ntype = \"sun\"\ndirection_to_sun = [0, 0, 1]\nlux = 50000\n\
         [[light]]\ntype = \"environment\"\nluminance = 2000\n\
         [[quad]]\ncorner = [-1, -1, 1]\nedge_u = [0.1, 0, 0]\nedge_v = [0, 0.1, 0]\nluminance = 300\n",
    )
    .unwrap();
    let l = &s.lights.lights;
    let Light::Point { intensity, .. } = &l[0] else {
        panic!("{:?}", l[0])
    };
    let want = 800.0 / (4.0 * PI * 683.0);
    for c in intensity.to_array() {
        assert!(rel(c, want) < 1e-5, "{c} vs {want}");
    }
    let Light::Point { intensity, .. } = &l[1] else {
        panic!()
    };
    let y_c = 0.2126 + 0.7152 * 0.5 + 0.0722 * 0.25;
    let want = Vec3::new(1.0, 0.5, 0.25) * (100.0 / 683.0 / y_c);
    assert!((*intensity - want).abs().max_element() < 1e-5 * want.x);
    assert!(rel(photometric(*intensity), 100.0) < 1e-5);
    let Light::Spot { intensity, .. } = &l[2] else {
        panic!()
    };
    let one_minus = 1.0 - 30f32.to_radians().cos();
    let omega = 2.0 * PI * (one_minus - 0.2 * one_minus / 2.0);
    assert!(rel(intensity.x, 1000.0 / omega / 683.0) < 1e-5);
    let Light::Sun { irradiance, .. } = &l[3] else {
        panic!()
    };
    assert!(rel(irradiance.y, 50_000.0 / 683.0) < 1e-5);
    let Light::Environment { radiance } = &l[4] else {
        panic!()
    };
    assert!(rel(radiance.z, 2000.0 / 683.0) < 1e-5);
    // The emissive quad: its emitters' power is area × π × L (double-sided: × 2).
    let power = s.surfaces.emitters().total_power() as f32;
    let want = 0.01 * PI * (300.0 / 683.0) * 2.0;
    assert!(rel(power, want) < 1e-4, "{power} vs {want}");
    assert_eq!(LUMENS_PER_WATT, 683.0);
    assert!(rel(luminance(Vec3::new(0.0, 1.0, 0.0)), 0.7152) < 1e-7);
}

/// Conflicting, absurd or misplaced keys are refused with the key named.
#[test]
fn conflicting_or_absurd_photometric_keys_are_refused() {
    let cases = [
        (
            "type = \"point\"\nposition = [0, 0, 2]\npower = 10\nlumens = 800\n",
            "power and lumens",
        ),
        (
            "type = \"point\"\nposition = [0, 0, 2]\nlumens = -5\n",
            "light[0].lumens must be finite and within",
        ),
        (
            "type = \"point\"\nposition = [0, 0, 2]\ncandela = 1e12\n",
            "light[0].candela must be finite",
        ),
        (
            "type = \"point\"\nposition = [0, 0, 2]\npower = 10\ncolour = [1, 0, 0]\n",
            "light[0].colour is the colour of a photometric value",
        ),
        (
            "type = \"point\"\nposition = [0, 0, 2]\nlumens = 10\ncolour = [0, 0, 0]\n",
            "zero luminance",
        ),
        (
            "type = \"sun\"\ndirection_to_sun = [0, 0, 1]\nlux = 1e9\n",
            "light[0].lux must be finite and within [0, 1e7] lx",
        ),
        (
            "type = \"sun\"\ndirection_to_sun = [0, 0, 1]\nlux = 100\nirradiance = 1\n",
            "not both",
        ),
        (
            "type = \"environment\"\n",
            "radiance (W/(m²·sr)) or luminance",
        ),
        (
            "type = \"point\"\nposition = [0, 0, 2]\nlumens = 10\ndirection = [0, 0, -1]\n",
            "there is no ies",
        ),
    ];
    for (light, want) in cases {
        let err = load(&format!("[[light]]\n{light}")).unwrap_err();
        assert!(err.contains(want), "{light}: {err}");
        assert!(err.contains("scene.toml"), "names the file: {err}");
    }
    let err = load(
        "[[light]]\ntype = \"sun\"\ndirection_to_sun = [0, 0, 1]\nlux = 1\n\
         [[quad]]\ncorner = [0, 0, 1]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\nemission = 1\nluminance = 5\n",
    )
    .unwrap_err();
    assert!(err.contains("quad[1]: give emission"), "{err}");
}

/// A Lambert plane (ρ = 0.5) under a sun of 30 000 lx at 60° from the zenith has the
/// luminance `ρ E cos θ / π` = 2387.3 cd/m² everywhere; the EXR's `luminance.Y` layer
/// says so in every pixel, exactly up to f32 rounding (a delta sun with no other light
/// and no bounce is noise-free: 1 sample per pixel, no surface bounce). The same for a
/// coloured sun of the same illuminance. The luminance PNG is the map and its legend.
#[test]
fn lambert_plane_under_a_sun_in_lux_has_luminance_rho_e_over_pi() {
    for colour in ["[1, 1, 1]", "[1, 0.3, 0.1]"] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("plane.exr");
        let (s, c) = (60f32.to_radians().sin(), 60f32.to_radians().cos());
        let text = format!(
            "[camera]\nposition = [0.3, -4, 3]\nlook_at = [0, 0, 0]\nfov = 30\nresolution = [24, 18]\npixel_filter = \"point\"\n\
             [render]\nspp = 1\nsurface_bounces = 0\nluminance = true\npng = false\noutput = {:?}\n\
             [[quad]]\ncorner = [-10, -10, 0]\nedge_u = [20, 0, 0]\nedge_v = [0, 20, 0]\nalbedo = 0.5\n\
             [[light]]\ntype = \"sun\"\ndirection_to_sun = [0, {s}, {c}]\nlux = 30000\ncolour = {colour}\n",
            out.display().to_string()
        );
        let scene = Scene::load(&write_scene(dir.path(), &text)).unwrap();
        let (img, stats) = fumee::integrator::render(&scene, false);
        let written = fumee::integrator::write_outputs(&scene, &img, &stats, None).unwrap();
        let png = dir.path().join("plane_luminance.png");
        assert_eq!(written, vec![out.clone(), png.clone()]);
        let back = fumee::film::read_exr(&out).unwrap();
        let layer = back.aov("luminance").expect("luminance layer");
        assert_eq!(layer.channels, vec!["Y".to_string()]);
        let want = 0.5 * 30_000.0 * c / PI;
        for (i, &v) in layer.data.iter().enumerate() {
            assert!(rel(v, want) < 1e-5, "pixel {i}: {v} cd/m² vs {want}");
        }
        let map = fumee::film::read_png(&png).unwrap();
        assert_eq!(map.width, 24 + fumee::film::legend_width(18));
    }
}
