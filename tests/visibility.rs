//! Soot in physical units, visibility S = C/K along view rays and on slices, and the
//! legibility of a sign seen through smoke (Koschmieder's law).

mod common;

use common::{mean_and_se, write_scene};
use fumee::scene::Scene;
use fumee::scene::fire::{C_EMITTING, C_REFLECTING};
use fumee::visibility::{density_integral, view_ray, visibility_layer};
use glam::Vec3;
use std::path::Path;

fn load(dir: &Path, text: &str) -> Result<Scene, String> {
    Scene::load(&write_scene(dir, text)).map_err(|e| e.to_string())
}

/// A soot density grid (kg/m³) becomes σ_t = K_m ρ, σ_s = ω σ_t: by hand,
/// 8700 m²/kg × 2e-4 kg/m³ = 1.74 /m and 0.25 × 1.74 = 0.435 /m; with K_m = 7600 and
/// ω = 0.3, 1.52 /m and 0.456 /m.
#[test]
fn soot_density_converts_to_extinction_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::write_box(d, "soot.vdb", 0.1, [0.0; 3], [0; 3], [20; 3], 2e-4);
    let centre = Vec3::splat(1.0);
    for (extra, st, ss) in [
        ("", 1.74f32, 0.435f32),
        ("mass_extinction = 7600\nalbedo = 0.3\n", 1.52, 0.456),
    ] {
        let s = load(
            d,
            &format!("[[volume]]\nfile = \"soot.vdb\"\nsoot_density = true\n{extra}"),
        )
        .unwrap();
        let c = s.media[0].coefficients(centre);
        let sigma_t = c.sigma_a + c.sigma_s;
        for k in 0..3 {
            // f32 products of the grid value (2e-4 rounded to f32) and the scale.
            assert!(
                (sigma_t[k] - st).abs() <= 1e-5 * st,
                "{extra}: σ_t {sigma_t}"
            );
            assert!(
                (c.sigma_s[k] - ss).abs() <= 1e-5 * ss,
                "{extra}: σ_s {}",
                c.sigma_s
            );
        }
        // The visibility of the same point: S = 8 / 1.74 m.
        let k = fumee::visibility::extinction_at(&s.media, centre);
        assert!((k - f64::from(st)).abs() <= 1e-5 * f64::from(st));
    }
}

#[test]
fn a_dimensionless_grid_read_as_soot_is_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::write_box(d, "unit.vdb", 0.1, [0.0; 3], [0; 3], [4; 3], 0.9);
    let s = load(d, "[[volume]]\nfile = \"unit.vdb\"\nsoot_density = true\n").unwrap();
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("soot_density") && w.contains("dimensionless")),
        "{:?}",
        s.warnings
    );
}

/// Camera and wall inside a box of constant σ_t = 0.7 /m: every pixel's mean K is 0.7
/// and S = 8/0.7 and 3/0.7, to float precision.
#[test]
fn visibility_in_a_homogeneous_medium_is_c_over_k() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Active voxels 0..=59 at 0.1 m: the trilinear field is exactly 1 on [0, 5.9]³.
    common::write_box(d, "box.vdb", 0.1, [0.0; 3], [0; 3], [59; 3], 1.0);
    let s = load(
        d,
        "[camera]\nposition = [1, 3, 3]\nlook_at = [5, 3, 3]\nfov = 40\nresolution = [24, 16]\n\
         [[volume]]\nfile = \"box.vdb\"\ndensity_scale = 0.7\n\
         [[quad]]\ncorner = [5, 0.2, 0.2]\nedge_u = [0, 5.5, 0]\nedge_v = [0, 0, 5.5]\n\
         [visibility]\nmax_visibility = 100\n",
    )
    .unwrap();
    let layer = visibility_layer(&s, s.visibility.as_ref().unwrap());
    let k = 0.7f64;
    for i in 0..24 * 16 {
        let p = layer.pixel(i);
        let rel = |a: f32, b: f64| (f64::from(a) - b).abs() / b;
        assert!(rel(p[0], k) < 2e-6, "pixel {i}: K {}", p[0]);
        assert!(rel(p[1], f64::from(C_EMITTING) / k) < 2e-6, "S_e {}", p[1]);
        assert!(
            rel(p[2], f64::from(C_REFLECTING) / k) < 2e-6,
            "S_r {}",
            p[2]
        );
        // τ = K ℓ, ℓ the distance to the wall.
        assert!(
            rel(p[3], k * f64::from(p[4])) < 2e-6,
            "τ {} ℓ {}",
            p[3],
            p[4]
        );
    }
    // Beyond the cap S is the cap: K = 0.7 gives 11.4 m, under a 10 m cap it reads 10.
    let mut capped = s.visibility.clone().unwrap();
    capped.max_visibility = 10.0;
    let layer = visibility_layer(&s, &capped);
    assert_eq!(layer.pixel(0)[1], 10.0);
    assert!((layer.pixel(0)[2] - 3.0 / 0.7).abs() < 1e-5);
}

/// v = 1 + 0.5x + 0.3yz + 0.2xyz lies in the span trilinear interpolation reproduces
/// exactly, so along a ray inside the grid the field is that polynomial, a cubic in t:
/// its integral is exact by 3-point Gauss–Legendre (exact to degree 5), the reference
/// here, independent of the cell-by-cell Simpson of `density_integral`.
#[test]
fn k_along_a_ray_through_a_trilinear_grid_is_the_analytic_integral() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let v = |p: [f64; 3]| 1.0 + 0.5 * p[0] + 0.3 * p[1] * p[2] + 0.2 * p[0] * p[1] * p[2];
    let mut g = fumee::vdb::FloatGridSpec::fog("density", 0.1, [0.0; 3]);
    for i in 0..=40 {
        for j in 0..=40 {
            for k in 0..=40 {
                let p = [0.1 * i as f64, 0.1 * j as f64, 0.1 * k as f64];
                g.voxels.push(([i, j, k], v(p) as f32));
            }
        }
    }
    fumee::vdb::write_float_grids(d.join("poly.vdb"), &[g]).unwrap();
    let s = load(d, "[[volume]]\nfile = \"poly.vdb\"\ndensity_scale = 1\n").unwrap();
    for (a, b) in [
        ([0.33, 0.51, 0.72], [3.61, 3.2, 2.93]),
        ([3.9, 0.05, 1.0], [0.1, 3.95, 3.3]),
        ([2.0, 2.0, 0.05], [2.0, 2.0, 3.95]),
    ] {
        let (a, b) = (Vec3::from_array(a), Vec3::from_array(b));
        let len = (b - a).length();
        let dir = (b - a) / len;
        let got = density_integral(&s.media[0], a, dir, 0.0, len);
        let (x, w) = (
            [-(0.6f64.sqrt()), 0.0, 0.6f64.sqrt()],
            [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0],
        );
        let l = f64::from(len);
        let want: f64 = (0..3)
            .map(|n| {
                let t = 0.5 * l * (x[n] + 1.0);
                let p = a.as_dvec3() + dir.as_dvec3() * t;
                w[n] * v(p.to_array())
            })
            .sum::<f64>()
            * 0.5
            * l;
        assert!(
            (got - want).abs() <= 1e-5 * want,
            "{a} → {b}: {got} against {want}"
        );
        // The view-ray form: K̄ = τ/ℓ over the same span when a wall ends it.
    }
}

/// The slice of C/K(x) at a point is C/(σ_t scale · v(x)).
#[test]
fn the_slice_is_c_over_local_k() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::write_box(d, "box.vdb", 0.1, [0.0; 3], [0; 3], [30; 3], 1.0);
    let s = load(
        d,
        "[[volume]]\nfile = \"box.vdb\"\ndensity_scale = 2\n[visibility]\nslice_axis = \"z\"\nslice_at = 1.5\nslice_step = 0.1\n",
    )
    .unwrap();
    let v = s.visibility.clone().unwrap();
    let sl = fumee::visibility::slice(&s, v.slice.unwrap(), v.max_visibility).unwrap();
    // The pixel over (1.55, 1.55): K = 2 × 1, S = 8/2 and 3/2.
    let i = ((1.55 - sl.corner[0]) / sl.step) as usize;
    let j = ((sl.corner[1] - 1.55) / sl.step) as usize;
    assert!(sl.step == 0.1 && sl.width >= 32 && sl.height >= 32);
    let centre = sl.data[(j * sl.width + i) * 3..][..3].to_vec();
    assert!((centre[0] - 2.0).abs() < 1e-5, "{centre:?}");
    assert!((centre[1] - 4.0).abs() < 1e-5 && (centre[2] - 1.5).abs() < 1e-5);
    let miss = load(
        d,
        "[[volume]]\nfile = \"box.vdb\"\n[visibility]\nslice_axis = \"z\"\nslice_at = 9\n",
    )
    .unwrap();
    let v = miss.visibility.clone().unwrap();
    let e = fumee::visibility::slice(&miss, v.slice.unwrap(), 30.0).unwrap_err();
    assert!(e.contains("slice_at = 9 misses the smoke"), "{e}");
}

/// Koschmieder's law: an object of inherent contrast C₀ against the horizon sky, seen
/// through a homogeneous medium of extinction K over a distance d, has the apparent
/// contrast C(d) = C₀ e^{−Kd}. Its premise is airlight that makes the background
/// luminance independent of distance: here a box of smoke (σ_t = 1, σ_s = σ_a = 0.5 /m)
/// that emits ε = σ_a L∞ (from the density grid itself) under an environment of radiance
/// L∞ = 1, so that L ≡ L∞ solves the transfer equation everywhere (dL/ds = −σ_a L∞ + ε
/// = 0, in the box's edge voxels too, where ε/σ_a is the same). A sign of radiance
/// L₀ = 3 (albedo 0: C₀ = 2) inside the box is seen through an optical depth τ, taken
/// from `view_ray` along the sign's pixels, so L_sign = L₀e^{−τ} + L∞(1 − e^{−τ}) and the
/// surround, the horizon, stays at L∞.
///
/// Tolerance: 4 standard errors of the mean over 8 independent seeds, plus 1 % of C for
/// the one effect the premise leaves out, the sign's own light scattered into the rays
/// near it: for a sign of half-width a it adds about σ_s·a/2 ≈ 0.5 % of the sign's
/// contrast (∫ Ω(r)/4π dr over the axis in front of a disk of radius a is a/2).
#[test]
fn sign_contrast_through_a_homogeneous_medium_follows_koschmieder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Active voxels cover x ∈ [0, 6], y, z ∈ [−1.5, 1.5] at 0.1 m.
    common::write_box(
        d,
        "fog.vdb",
        0.1,
        [0.0, -1.5, -1.5],
        [0; 3],
        [60, 30, 30],
        1.0,
    );
    for x_sign in [0.6f32, 1.6, 3.0] {
        let dist = x_sign + 1.0;
        let half = 0.02f32;
        let fov = 3.2 * (2.0 * half / dist).atan().to_degrees();
        let mut contrasts = Vec::new();
        let mut tau = 0.0;
        for seed in 1..=8 {
            let s = load(
                d,
                &format!(
                    "[camera]\nposition = [-1, 0, 0]\nlook_at = [1, 0, 0]\nfov = {fov}\nresolution = [32, 32]\n\
                     [render]\nspp = 128\nseed = {seed}\n\
                     [[volume]]\nfile = \"fog.vdb\"\ndensity_scale = 1\nalbedo = 0.5\n\
                     [volume.emission]\ngrid = \"density\"\nscale = 0.5\n\
                     [[light]]\ntype = \"environment\"\nradiance = 1\n\
                     [[quad]]\ncorner = [{x_sign}, {m}, {m}]\nedge_u = [0, {w}, 0]\nedge_v = [0, 0, {w}]\nalbedo = 0\nemission = 3\nsign = true\n",
                    m = -half,
                    w = 2.0 * half
                ),
            )
            .unwrap();
            let (image, _) = fumee::integrator::render(&s, false);
            let l = fumee::visibility::legibility::measure(&s, &image).unwrap();
            assert!(l.sign_pixels >= 50 && l.surround_pixels >= 100, "{l:?}");
            contrasts.push(l.contrast.unwrap());
            tau = l.mean_extinction * l.distance;
        }
        // The sign's rays: τ = K̄ ℓ, close to x_sign (the box starts with a half-voxel ramp).
        let r = view_ray(
            &load(d, "[[volume]]\nfile = \"fog.vdb\"\ndensity_scale = 1\n").unwrap(),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::X,
        );
        assert!(r.tau > 0.0);
        assert!(
            (tau - f64::from(x_sign)).abs() < 0.06,
            "τ {tau} for x {x_sign}"
        );
        let want = 2.0 * (-tau).exp();
        let (mean, se) = mean_and_se(&contrasts);
        eprintln!("x_sign {x_sign}: τ {tau:.4}, C {mean:.4} ± {se:.4}, Koschmieder {want:.4}");
        assert!(
            (mean - want).abs() <= 4.0 * se + 0.01 * want,
            "sign at {x_sign} m into the smoke: C = {mean} ± {se}, Koschmieder {want}"
        );
    }
}

#[test]
fn bad_keys_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::write_box(d, "box.vdb", 0.1, [0.0; 3], [0; 3], [4; 3], 1e-4);
    let quad = "[[quad]]\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\n";
    for (text, want) in [
        (
            "[[volume]]\nfile = \"box.vdb\"\nsoot_density = true\ndensity_scale = 3\n".to_string(),
            "density_scale cannot be given with it",
        ),
        (
            "[[volume]]\nfile = \"box.vdb\"\nmass_extinction = 8000\n".to_string(),
            "set soot_density = true",
        ),
        (
            "[[volume]]\nfile = \"box.vdb\"\nsoot_density = true\nmass_extinction = -1\n"
                .to_string(),
            "mass_extinction must be within (0, 1e6]",
        ),
        ("[legibility]\n".to_string(), "[legibility] needs a sign"),
        (
            format!("{quad}[legibility]\nsign = \"Exit\"\n"),
            "legibility.sign = \"Exit\": no material or mesh",
        ),
        (
            format!("{quad}sign = true\n{quad}sign = true\n"),
            "sign = true on 2 quads",
        ),
        (
            format!("{quad}sign = true\n[legibility]\nthreshold = -0.1\n"),
            "legibility.threshold must be",
        ),
        (
            "[visibility]\nslice_at = 1.8\n".to_string(),
            "give slice_axis",
        ),
        (
            "[visibility]\nmax_visibility = 0\n".to_string(),
            "visibility.max_visibility must be",
        ),
        (
            "[visibility]\nslice_axis = \"w\"\n".to_string(),
            "unknown variant `w`",
        ),
        (
            "[visibility]\nrange = 3\n".to_string(),
            "unknown field `range`",
        ),
    ] {
        let e = load(d, &text).unwrap_err();
        assert!(
            e.contains("scene.toml") && e.contains(want),
            "{text}\n→ {e}"
        );
    }
}

/// `fumee visibility` writes the EXR (RGB = S, the visibility layer), the PNG and the
/// slice, and refuses bad input with exit code 2 and no file.
#[test]
fn the_visibility_command_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::write_box(d, "box.vdb", 0.1, [0.0; 3], [0; 3], [20; 3], 1.0);
    let scene = write_scene(
        d,
        "[camera]\nposition = [-1, 1, 1]\nlook_at = [1, 1, 1]\nresolution = [17, 13]\n\
         [[volume]]\nfile = \"box.vdb\"\ndensity_scale = 0.5\n",
    );
    let out = d.join("vis.exr");
    let o = common::fumee(&[
        "visibility",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--slice-axis",
        "z",
        "--slice-at",
        "1",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    for f in ["vis.exr", "vis.png", "vis_slice.exr", "vis_slice.png"] {
        assert!(d.join(f).is_file(), "{f}");
    }
    let img = fumee::film::read_exr(&out).unwrap();
    let layer = img.aov("visibility").expect("visibility layer");
    let ch = |name: &str| {
        let c = layer.channels.iter().position(|c| c == name).unwrap();
        layer.pixel(6 * 17 + 8)[c]
    };
    // The centre ray crosses the whole box, whose smoke ends at x = 2.05 (the trilinear
    // field falls to 0 over the last voxel): τ = 0.5 × 2.1 m, ℓ = 3.05 m (+1 voxel).
    let (tau, len) = (ch("tau"), ch("length"));
    assert!((tau - 1.05).abs() < 1e-5, "τ {tau}");
    assert!((3.05..=3.16).contains(&len), "ℓ {len}");
    assert!((ch("K") - tau / len).abs() < 1e-6);
    assert_eq!(img.get(8, 6)[0], ch("S_emitting"));
    let bad = common::fumee(&[
        "visibility",
        scene.to_str().unwrap(),
        "-o",
        d.join("x.exr").to_str().unwrap(),
        "--slice-axis",
        "z",
        "--slice-at",
        "7",
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(common::stderr(&bad).contains("misses the smoke"));
    assert!(!d.join("x.exr").exists() && !d.join("x.png").exists());
}

/// `fumee sequence` writes each frame's legibility sidecar and, from them, the CSV and
/// chart of the sign's contrast per frame. The smoke only absorbs and the sign (4) and
/// the wall behind it (1) only emit, so there is no airlight: both dim by the same
/// e^{−τ} (τ = ρ · 2.1 m, the rays within 6° of the axis: equal to 0.6 %), the
/// luminances fall by e^{−(ρ₂−ρ₁)·2.1} from one step to the next and the Weber contrast
/// stays (4 − 1)/1 = 3. Tolerance 10 %: with 64 spp, a pixel's estimate is binomial
/// with relative error √((1 − T)/(64 T)) ≤ 0.17 at T = e^{−1.05}, 1.7 % over ≥ 60 sign
/// pixels.
#[test]
fn a_sequence_writes_the_legibility_curve() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (n, rho) in [(1, 0.2f32), (2, 0.5)] {
        let g =
            fumee::samples::constant_box("density", 0.1, [0.0, -1.0, -1.0], [0; 3], [20; 3], rho);
        fumee::vdb::write_float_grids(d.join(format!("step_{n:04}.vdb")), &[g]).unwrap();
    }
    let scene = write_scene(
        d,
        "[camera]\nposition = [-1, 0, 0]\nlook_at = [1, 0, 0]\nfov = 12\nresolution = [24, 24]\n\
         [render]\nspp = 64\n\
         [[volume]]\nfile = \"step_####.vdb\"\ndensity_scale = 1\nalbedo = 0\n\
         [[light]]\ntype = \"environment\"\nradiance = 0\n\
         [[quad]]\ncorner = [2.5, -0.15, -0.15]\nedge_u = [0, 0.3, 0]\nedge_v = [0, 0, 0.3]\nemission = 4\nalbedo = 0\nsign = true\n\
         [[quad]]\ncorner = [2.6, -2, -2]\nedge_u = [0, 4, 0]\nedge_v = [0, 0, 4]\nemission = 1\nalbedo = 0\n\
         [sequence]\noutput = \"out/f_####.exr\"\n",
    );
    let o = common::fumee_in(d, &["sequence", scene.to_str().unwrap()]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    for f in [
        "f_0001_legibility.json",
        "f_0002_legibility.json",
        "legibility.png",
    ] {
        assert!(d.join("out").join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(d.join("out/legibility.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2, "{csv}");
    assert_eq!((rows[0][0], rows[1][0]), ("1", "2"));
    let num = |r: usize, c: usize| rows[r][c].parse::<f64>().unwrap();
    for r in 0..2 {
        assert!((num(r, 1) - 3.0).abs() < 0.3, "contrast, {csv}");
        assert!(num(r, 7) >= 60.0, "sign pixels, {csv}");
    }
    let want = (-(0.5f64 - 0.2) * 2.1).exp();
    for c in [5, 6] {
        let ratio = num(1, c) / num(0, c);
        assert!(
            (ratio / want - 1.0).abs() < 0.1,
            "column {c}: {ratio} against {want}, {csv}"
        );
    }
}

/// A sign the camera does not see is refused before rendering: exit code 2, no file.
#[test]
fn a_sign_out_of_view_is_refused_before_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = write_scene(
        d,
        "[camera]\nposition = [-1, 0, 0]\nlook_at = [1, 0, 0]\nresolution = [16, 16]\n\
         [[quad]]\ncorner = [-3, -0.1, -0.1]\nedge_u = [0, 0.2, 0]\nedge_v = [0, 0, 0.2]\nemission = 1\nsign = true\n",
    );
    let out = d.join("r.exr");
    let o = common::fumee(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", common::stderr(&o));
    let e = common::stderr(&o);
    assert!(
        e.contains("scene.toml") && e.contains("quad[0] covers no whole pixel"),
        "{e}"
    );
    assert!(
        std::fs::read_dir(d).unwrap().count() == 1,
        "only the scene file"
    );
}
