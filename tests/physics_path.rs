//! The path tracer against closed forms and independent computations. Tolerances
//! come from the Monte Carlo error: pixels are independent estimates, so their
//! spread gives a standard error (SE), and a mean must agree within 4.5 SE (a
//! false failure about once in 10⁵ runs), plus any stated discretisation bound.

mod common;

use common::analytic::{
    CubeSmoke, at, hg, integrate_toward, lambert_plane_point, lum, point_light_single_scatter,
    ray_dir, single_scatter_reference, write_slab, write_unit_cube,
};
use common::{mean_and_se, render, write_box, write_scene};
use std::f64::consts::PI;

/// The single-scattering quadrature tests' scene: `lights` (TOML, placed first so a
/// `light = []` line stays top-level), a `w × h` pinhole view from (0, −3, 0) at 0.6°
/// with point pixel samples, no volume bounce, and `cube.vdb` with σ_t = k, albedo a.
fn single_scatter_scene((w, h): (u32, u32), spp: u32, (k, a): (f64, f64), lights: &str) -> String {
    format!(
        "{lights}[camera]\nposition = [0, -3, 0]\nlook_at = [0, 0, 0]\nup = [0, 0, 1]\nfov = 0.6\nresolution = [{w}, {h}]\npixel_filter = \"point\"\n\
         [render]\nspp = {spp}\nvolume_bounces = 0\n[[volume]]\nfile = \"cube.vdb\"\ndensity_scale = {k}\nalbedo = {a}\n"
    )
}

#[test]
fn transmittance_through_a_slab_is_exp_minus_sigma_t_d() {
    let dir = tempfile::tempdir().unwrap();
    write_slab(dir.path());
    let k = 4.0; // σ_t per unit density → τ = 1 at normal incidence
    let scene = write_scene(
        dir.path(),
        &format!(
            r#"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 8
resolution = [12, 12]
pixel_filter = "point"
[render]
spp = 256
[[volume]]
file = "slab.vdb"
density_scale = {k}
albedo = 0
[[light]]
type = "environment"
radiance = 2.0
"#
        ),
    );
    let (img, _) = render(&scene);
    let mut ratios = Vec::new();
    for j in 0..12 {
        for i in 0..12 {
            let d = ray_dir(
                [0.0, 0.0, 3.0],
                [0.0; 3],
                [0.0, 1.0, 0.0],
                8.0,
                (12, 12),
                (i, j),
            );
            let expected = 2.0 * (-k * 0.25 / d[2].abs()).exp();
            ratios.push(lum(img.get(i as usize, j as usize)) / expected);
        }
    }
    let (m, se) = mean_and_se(&ratios);
    assert!((m - 1.0).abs() < 4.5 * se + 1e-3, "mean ratio {m} ± {se}");
    assert!(se < 0.02, "noise {se}");
}

#[test]
fn transmittance_through_tiles_and_a_rotated_translated_grid() {
    let dir = tempfile::tempdir().unwrap();
    // A 1 m cube of density 1 stored only as tiles (16³ tiles of 8³ voxels of 1/64 m).
    let mut tiles = fumee::vdb::FloatGridSpec::fog("density", 1.0 / 64.0, [0.0; 3]);
    tiles.boxes.push(([0, 0, 0], [63, 63, 63], 1.0));
    fumee::vdb::write_float_grids(dir.path().join("tiles.vdb"), &[tiles]).unwrap();
    // A box of 20×10×4 voxels of 0.05 m, rotated Rz 30° · Rx 45° and translated (1, 2, 3).
    let (cz, sz) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let (cx, sx) = (45f64.to_radians().cos(), 45f64.to_radians().sin());
    let rz = [[cz, sz, 0.0], [-sz, cz, 0.0], [0.0, 0.0, 1.0]];
    let rx = [[1.0, 0.0, 0.0], [0.0, cx, sx], [0.0, -sx, cx]];
    let mut m = [[0.0; 4]; 4];
    for (r, row) in m.iter_mut().enumerate().take(3) {
        for (c, v) in row.iter_mut().enumerate().take(3) {
            *v = 0.05 * (0..3).map(|q| rz[r][q] * rx[q][c]).sum::<f64>();
        }
    }
    m[3] = [1.0, 2.0, 3.0, 1.0];
    let mut rot =
        fumee::samples::constant_box("density", 1.0, [0.0; 3], [0, 0, 0], [19, 9, 3], 1.0);
    rot.index_to_world = m;
    fumee::vdb::write_float_grids(dir.path().join("rot.vdb"), &[rot]).unwrap();

    // Tiles: a ray along +x through the middle crosses 64 voxels of value 1 (tile borders
    // ramp like voxels do): τ = k · 64/64 m.
    let k = 1.5;
    let case = |file: &str, pos: [f64; 3], look: [f64; 3], up: [f64; 3], tau: f64| {
        let scene = write_scene(
            dir.path(),
            &format!(
                r#"
[camera]
position = {pos:?}
look_at = {look:?}
up = {up:?}
fov = 0.5
resolution = [4, 4]
pixel_filter = "point"
[render]
spp = 1024
[[volume]]
file = "{file}"
density_scale = {k}
albedo = 0
[[light]]
type = "environment"
radiance = 1.0
"#
            ),
        );
        let (img, _) = render(&scene);
        let v: Vec<f64> = img.pixels.iter().map(|p| lum(*p)).collect();
        let (mean, se) = mean_and_se(&v);
        let expected = (-tau).exp();
        assert!(
            (mean - expected).abs() < 4.5 * se + 2e-3,
            "{file}: T {mean} ± {se} vs {expected}"
        );
    };
    case(
        "tiles.vdb",
        [-1.0, 0.5, 0.5],
        [2.0, 0.5, 0.5],
        [0.0, 0.0, 1.0],
        k * 1.0,
    );
    // Rotated grid: look along the index z axis (third row of M, normalised) through the
    // centre of the box (index (9.5, 4.5, 1.5)): 4 voxels of 0.05 m → τ = k · 0.2.
    let world = |i: f64, j: f64, kk: f64| {
        [0, 1, 2].map(|c| i * m[0][c] + j * m[1][c] + kk * m[2][c] + m[3][c])
    };
    let a = world(9.5, 4.5, 1.5);
    let b = world(9.5, 4.5, 41.5);
    let up = [m[0][0], m[0][1], m[0][2]];
    case("rot.vdb", b, a, up, k * 0.2);
}

#[test]
fn white_furnace_albedo_one_medium_is_invisible() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("blob.vdb"),
        dir.path().join("blob.vdb"),
    )
    .unwrap();
    let scene = write_scene(
        dir.path(),
        r#"
[camera]
position = [0, -2.5, 0.3]
look_at = [0, 0, 0]
fov = 30
resolution = [16, 16]
[render]
spp = 64
[[volume]]
file = "blob.vdb"
density_scale = 12
albedo = 1
anisotropy = 0.3
[[light]]
type = "environment"
radiance = 0.7
"#,
    );
    let (img, stats) = render(&scene);
    assert_eq!(stats.invalid_samples, 0);
    let v: Vec<f64> = img.pixels.iter().map(|p| lum(*p)).collect();
    let (mean, se) = mean_and_se(&v);
    assert!(
        (mean - 0.7).abs() < 4.5 * se + 1e-4,
        "furnace mean {mean} ± {se}"
    );
    for p in &v {
        assert!(
            (p - 0.7).abs() < 0.7 * 0.25,
            "pixel {p} far from 0.7 (64 spp)"
        );
    }
}

/// The furnace with the light coming from emissive walls instead of an environment: a
/// closed 6 m box of emitters (albedo 0) around an albedo-1 anisotropic blob.
/// Every ray must read the walls' radiance, which checks the emitters' in-scattering
/// estimated along segments against the phase-sampled rays that hit the walls (their
/// MIS weights must sum to one at every vertex) and the skipped next-event estimate at
/// collisions.
#[test]
fn white_furnace_inside_emissive_walls_medium_is_invisible() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("blob.vdb"),
        dir.path().join("blob.vdb"),
    )
    .unwrap();
    let mut text = String::from(
        r#"
[camera]
position = [0, -2.5, 0.3]
look_at = [0, 0, 0]
fov = 30
resolution = [16, 16]
[render]
spp = 64
[[volume]]
file = "blob.vdb"
density_scale = 12
albedo = 1
anisotropy = 0.3
# Outside the closed box: its next-event samples are all blocked, but it takes half of
# the light selection, so the emitters' selection probability (which the MIS weights
# at surface vertices use and those at medium vertices must not) is not 1.
[[light]]
type = "environment"
radiance = 0.7
"#,
    );
    let walls = [
        ([-3, -3, -3], [6, 0, 0], [0, 6, 0]),
        ([-3, -3, 3], [6, 0, 0], [0, 6, 0]),
        ([-3, -3, -3], [6, 0, 0], [0, 0, 6]),
        ([-3, 3, -3], [6, 0, 0], [0, 0, 6]),
        ([-3, -3, -3], [0, 6, 0], [0, 0, 6]),
        ([3, -3, -3], [0, 6, 0], [0, 0, 6]),
    ];
    for (c, u, v) in walls {
        text += &format!(
            "[[quad]]\ncorner = {c:?}\nedge_u = {u:?}\nedge_v = {v:?}\nalbedo = 0\nemission = 0.7\n"
        );
    }
    let scene = write_scene(dir.path(), &text);
    let (img, stats) = render(&scene);
    assert_eq!(stats.invalid_samples, 0);
    let v: Vec<f64> = img.pixels.iter().map(|p| lum(*p)).collect();
    {
        let (m, e) = mean_and_se(&v);
        let mut w = v.clone();
        w.sort_by(|a, b| a.partial_cmp(b).unwrap());
        eprintln!(
            "DBG mean {m} se {e} min {} p10 {} p90 {} max {}",
            w[0], w[25], w[230], w[255]
        );
    }
    let (mean, se) = mean_and_se(&v);
    assert!(
        (mean - 0.7).abs() < 4.5 * se + 1e-4,
        "furnace mean {mean} ± {se}"
    );
    for p in &v {
        assert!(
            (p - 0.7).abs() < 0.7 * 0.25,
            "pixel {p} far from 0.7 (64 spp)"
        );
    }
}

/// Independent analog Monte Carlo for a homogeneous cube [−h, h]³ of extinction σ and
/// albedo a, isotropic, in a uniform environment L: radiance along one ray.
fn analog_cube(
    o: [f64; 3],
    d: [f64; 3],
    h: f64,
    sigma: f64,
    albedo: f64,
    l_env: f64,
    n: usize,
) -> (f64, f64) {
    let mut state = 12345u64;
    let mut u = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64) / (1u64 << 53) as f64
    };
    let exit = |p: [f64; 3], d: [f64; 3]| -> f64 {
        let mut t = f64::INFINITY;
        for a in 0..3 {
            if d[a] > 0.0 {
                t = t.min((h - p[a]) / d[a]);
            } else if d[a] < 0.0 {
                t = t.min((-h - p[a]) / d[a]);
            }
        }
        t
    };
    // Enter the cube.
    let mut t_in = 0.0f64;
    for a in 0..3 {
        if d[a] != 0.0 {
            let (t0, t1) = ((-h - o[a]) / d[a], (h - o[a]) / d[a]);
            t_in = t_in.max(t0.min(t1));
        }
    }
    let p0 = [o[0] + d[0] * t_in, o[1] + d[1] * t_in, o[2] + d[2] * t_in];
    let mut sum = 0.0;
    let mut sum2 = 0.0;
    for _ in 0..n {
        let (mut p, mut dir) = (p0, d);
        let v = loop {
            let s = -(1.0 - u()).ln() / sigma;
            let te = exit(p, dir);
            if s >= te {
                break l_env;
            }
            p = [p[0] + dir[0] * s, p[1] + dir[1] * s, p[2] + dir[2] * s];
            if u() >= albedo {
                break 0.0;
            }
            let z = 1.0 - 2.0 * u();
            let r = (1.0 - z * z).sqrt();
            let phi = 2.0 * PI * u();
            dir = [r * phi.cos(), r * phi.sin(), z];
        };
        sum += v;
        sum2 += v * v;
    }
    let mean = sum / n as f64;
    (mean, ((sum2 / n as f64 - mean * mean) / n as f64).sqrt())
}

#[test]
fn albedo_08_cube_matches_an_independent_random_walk() {
    let dir = tempfile::tempdir().unwrap();
    // Cube of 32³ voxels of 1/32 m: with the tent field, density 1 on [−15.5, 15.5]/32 and
    // ramps to 0 over one voxel; the analog walk uses the box-filter cube [−0.5, 0.5]³
    // (same optical depth along axis rays), a difference measured below 0.5 %.
    write_box(
        dir.path(),
        "cube.vdb",
        1.0 / 32.0,
        [-0.5 + 1.0 / 64.0; 3],
        [0, 0, 0],
        [31, 31, 31],
        1.0,
    );
    let scene = write_scene(
        dir.path(),
        r#"
[camera]
position = [0, -3, 0]
look_at = [0, 0, 0]
fov = 2
resolution = [4, 4]
pixel_filter = "point"
[render]
spp = 4096
[[volume]]
file = "cube.vdb"
density_scale = 3
albedo = 0.8
[[light]]
type = "environment"
radiance = 1.0
"#,
    );
    let (img, _) = render(&scene);
    let v: Vec<f64> = img.pixels.iter().map(|p| lum(*p)).collect();
    let (mean, se) = mean_and_se(&v);
    let (reference, rse) = analog_cube(
        [0.0, -3.0, 0.0],
        [0.0, 1.0, 0.0],
        0.5,
        3.0,
        0.8,
        1.0,
        400_000,
    );
    let tol = 4.5 * (se * se + rse * rse).sqrt() + 0.005 * reference;
    assert!(
        (mean - reference).abs() < tol,
        "fumee {mean} ± {se}, analog walk {reference} ± {rse}"
    );
    assert!(
        reference < 0.95 && reference > 0.3,
        "the albedo-0.8 answer {reference} is not trivial"
    );
}

#[test]
fn single_scattering_slab_matches_the_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    write_slab(dir.path());
    let (e, k, albedo) = (3.0, 4.0, 1.0);
    for (sun, g) in [(0.0, 0.0), (60.0, 0.0), (30.0, 0.5), (30.0, -0.5)] {
        let th = f64::to_radians(sun);
        let scene = write_scene(
            dir.path(),
            &format!(
                r#"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov = 1
resolution = [4, 4]
pixel_filter = "point"
[render]
spp = 2048
volume_bounces = 0
[[volume]]
file = "slab.vdb"
density_scale = {k}
albedo = {albedo}
anisotropy = {g}
[[light]]
type = "sun"
direction_to_sun = [{}, 0, {}]
irradiance = {e}
"#,
                th.sin(),
                th.cos()
            ),
        );
        let (img, _) = render(&scene);
        let v: Vec<f64> = img.pixels.iter().map(|p| lum(*p)).collect();
        let (mean, se) = mean_and_se(&v);
        let reference = single_scatter_reference(e, k, albedo, g, sun);
        assert!(
            (mean - reference).abs() < 4.5 * se + 1e-4 * reference,
            "sun {sun}° g {g}: {mean} ± {se} vs {reference}"
        );
        // The closed form for a sharp slab of D = 0.25 m differs from the tent profile by
        // O((σ_t h)²): within 1 % here.
        let (st, d, cs) = (k, 0.25, th.cos());
        let kk = st * (1.0 + 1.0 / cs);
        let closed = e * albedo * st * hg(-cs, g) * (1.0 - (-kk * d).exp()) / kk;
        assert!(
            (reference - closed).abs() < 0.01 * closed,
            "profile {reference} vs closed form {closed}"
        );
    }
}

#[test]
fn lambert_plane_under_sun_and_point_light() {
    let dir = tempfile::tempdir().unwrap();
    let rho = 0.8;
    let common = r#"
[camera]
position = [0.3, -4, 3]
look_at = [0, 0, 0]
fov = 30
resolution = [24, 18]
pixel_filter = "point"
[render]
spp = 1
surface_bounces = 0
[[quad]]
corner = [-10, -10, 0]
edge_u = [20, 0, 0]
edge_v = [0, 20, 0]
albedo = 0.8
"#;
    // Sun at 60° with E = 2: ρ E cos θ / π everywhere on the plane.
    let scene = write_scene(
        dir.path(),
        &format!(
            "{common}[[light]]\ntype = \"sun\"\ndirection_to_sun = [0, {}, {}]\nirradiance = 2.0\n",
            60f64.to_radians().sin(),
            60f64.to_radians().cos()
        ),
    );
    let (img, _) = render(&scene);
    let expected = rho * 2.0 * 0.5 / PI;
    for p in &img.pixels {
        assert!(
            (lum(*p) - expected).abs() < 1e-5 * expected,
            "{} vs {expected}",
            lum(*p)
        );
    }
    // Point light P = 100 W at (0.5, 0.2, 2): E = P/(4π) cosθ / d² at the ray's hit point.
    let scene = write_scene(
        dir.path(),
        &format!("{common}[[light]]\ntype = \"point\"\nposition = [0.5, 0.2, 2]\npower = 100\n"),
    );
    let (img, _) = render(&scene);
    for j in 0..18 {
        for i in 0..24 {
            let d = ray_dir(
                [0.3, -4.0, 3.0],
                [0.0; 3],
                [0.0, 0.0, 1.0],
                30.0,
                (24, 18),
                (i, j),
            );
            let expected = lambert_plane_point([0.3, -4.0, 3.0], d, ([0.5, 0.2, 2.0], 100.0), rho);
            let got = lum(img.get(i as usize, j as usize));
            assert!(
                (got - expected).abs() < 2e-5 * expected,
                "pixel ({i},{j}) {got} vs {expected}"
            );
        }
    }
}

#[test]
fn error_falls_as_one_over_sqrt_spp_and_threads_do_not_change_the_image() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("blob.vdb"),
        dir.path().join("blob.vdb"),
    )
    .unwrap();
    let make = |spp: u32, seed: u64, threads: usize| {
        let scene = write_scene(
            dir.path(),
            &format!(
                r#"
[camera]
position = [0, -2.5, 0.3]
look_at = [0, 0, 0]
fov = 35
resolution = [16, 16]
[render]
spp = {spp}
seed = {seed}
threads = {threads}
[[volume]]
file = "blob.vdb"
density_scale = 8
albedo = 0.9
"#
            ),
        );
        render(&scene).0
    };
    let reference = make(2048, 99, 2);
    let rmse = |spp: u32| {
        let img = make(spp, 7, 2);
        let m = fumee::film::compare(&img, &reference, None).unwrap();
        m.rmse
    };
    let (e4, e64) = (rmse(4), rmse(64));
    // 1/√spp: the ratio is √16 = 4 (the reference's own noise adds ≤ 1 % at 64 spp).
    let ratio = e4 / e64;
    assert!(
        (3.0..5.3).contains(&ratio),
        "RMSE ratio 4→64 spp = {ratio} ({e4} / {e64})"
    );
    // Determinism: bit-identical at 1 and 2 threads.
    let a = make(8, 3, 1);
    let b = make(8, 3, 2);
    assert_eq!(a.pixels, b.pixels);
    let c = make(8, 4, 2);
    assert_ne!(a.pixels, c.pixels, "another seed gives another image");
}

/// Single scattering of a point light 4 cm from the camera rays, inside a cube of
/// homogeneous smoke (the case where next-event estimation from distance-sampled
/// collisions has unbounded variance, and the path tracer samples distances
/// equiangularly toward the light): each pixel against the integral
/// `L = ∫ σ_s ρ T_cam(t) (1/4π) I/r² T_light dt`, computed here with the substitution
/// `t = Δ + h tan θ` on 4000 θ steps and midpoint optical depths (independent of fumee).
#[test]
fn point_light_in_smoke_single_scattering_matches_quadrature() {
    let dir = tempfile::tempdir().unwrap();
    let h = write_unit_cube(dir.path());
    let (k, albedo, power) = (3.0f64, 0.9f64, 10.0f64);
    let light = [0.0, 0.1, 0.04];
    let (w, hh) = (6u32, 6u32);
    let cam = [0.0, -3.0, 0.0];
    let light_text =
        format!("[[light]]\ntype = \"point\"\nposition = {light:?}\npower = {power}\n");
    let scene = write_scene(
        dir.path(),
        &single_scatter_scene((w, hh), 256, (k, albedo), &light_text),
    );
    let (img, _) = render(&scene);
    let cube = CubeSmoke { h, k };
    let mut ratios = Vec::new();
    for j in 0..hh {
        for i in 0..w {
            let d = ray_dir(cam, [0.0; 3], [0.0, 0.0, 1.0], 0.6, (w, hh), (i, j));
            // The ray meets the smoke on t ∈ [2.45, 3.55].
            let l = point_light_single_scatter(
                &cube,
                albedo,
                (light, power),
                (cam, d),
                (2.45, 3.55),
                (4000, 400),
            );
            ratios.push(lum(img.get(i as usize, j as usize)) / l);
        }
    }
    let (mean, se) = mean_and_se(&ratios);
    assert!(
        (mean - 1.0).abs() < 4.5 * se + 2e-3,
        "mean ratio to quadrature {mean} ± {se}"
    );
    // Equiangular sampling cancels the 1/r² (measured: SE 0.0055; next-event estimation
    // at distance-sampled collisions gave 0.026 with residual ratio tracking, 0.040 with
    // plain ratio tracking, i.e. 22–50× the variance).
    assert!(se < 0.01, "standard error {se}");
}

/// Single scattering of a small emissive quad (8 × 8 cm, 4 cm above the camera rays)
/// inside a cube of homogeneous smoke: the emitters' light reaches the camera rays only
/// through next-event estimation at distance-sampled collisions (MIS with the phase
/// function does not apply: no bounce follows). Each pixel against
/// `L = ∫ σ_s T_cam(t) ∫_quad (1/4π) L_e |cos θ_y|/r² T(x, y) dA dt`, computed here on
/// 1000 θ steps of `t = Δ + h tan θ` (toward the quad's centre) × 16 × 16 midpoints of
/// the quad, midpoint optical depths (independent of fumee; 48 × 48 midpoints change
/// it by 0.04 %).
#[test]
fn emissive_quad_in_smoke_single_scattering_matches_quadrature() {
    let dir = tempfile::tempdir().unwrap();
    let h = write_unit_cube(dir.path());
    let (k, albedo, emission) = (3.0f64, 0.9f64, 5.0f64);
    let (corner, side) = ([-0.04, 0.06, 0.04], 0.08);
    let (w, hh) = (4u32, 4u32);
    let cam = [0.0, -3.0, 0.0];
    let quad_text = format!(
        "light = []\n[[quad]]\ncorner = {corner:?}\nedge_u = [{side}, 0, 0]\nedge_v = [0, {side}, 0]\nalbedo = 0\nemission = {emission}\n"
    );
    let scene = write_scene(
        dir.path(),
        &single_scatter_scene((w, hh), 16384, (k, albedo), &quad_text),
    );
    let (img, _) = render(&scene);
    let cube = CubeSmoke { h, k };
    let centre = [corner[0] + side / 2.0, corner[1] + side / 2.0, corner[2]];
    let cells = 16;
    let da = (side / cells as f64).powi(2);
    let mut ratios = Vec::new();
    for j in 0..hh {
        for i in 0..w {
            let d = ray_dir(cam, [0.0; 3], [0.0, 0.0, 1.0], 0.6, (w, hh), (i, j));
            let entry = at(cam, d, 2.45);
            let l = integrate_toward(cam, d, centre, (2.45, 3.55), 1000, |_, x| {
                let t_cam = (-cube.depth(entry, x, 200)).exp();
                let mut e = 0.0;
                for a in 0..cells {
                    for b in 0..cells {
                        let y = [
                            corner[0] + side * (a as f64 + 0.5) / cells as f64,
                            corner[1] + side * (b as f64 + 0.5) / cells as f64,
                            corner[2],
                        ];
                        let r2 =
                            (y[0] - x[0]).powi(2) + (y[1] - x[1]).powi(2) + (y[2] - x[2]).powi(2);
                        let cos_y = (y[2] - x[2]).abs() / r2.sqrt();
                        e += emission * cos_y / r2 * (-cube.depth(x, y, 8)).exp() * da;
                    }
                }
                k * albedo * cube.rho(x) * t_cam * e / (4.0 * PI)
            });
            ratios.push(lum(img.get(i as usize, j as usize)) / l);
        }
    }
    let (mean, se) = mean_and_se(&ratios);
    assert!(
        (mean - 1.0).abs() < 4.5 * se + 3e-3,
        "mean ratio to quadrature {mean} ± {se}"
    );
    // Measured: SE 0.0096 at 16384 spp (mean 1.012). (An equiangular estimate toward a sampled quad
    // point along every segment, tried, gave SE 0.012 at 256 spp and a mean ratio of
    // 0.9987 ± 0.0005 at 131072 spp, but no gain on the corridor room at 1.8× the
    // time: not kept.)
    assert!(se < 0.02, "standard error {se}");
}

/// Renders the Lambert plane z = 0 (ρ = 0.8, 20 × 20 m) seen from (0.3, −4, 3) at 30°,
/// 24 × 18 point-sampled pixels, direct light only, under `lights` (TOML) at `spp`, and
/// returns the mean and standard error over the pixels of the ratio of each pixel to
/// `expected(d, x)`, `d` the pixel's ray direction and `x` its hit on the plane.
fn plane_ratio_to(
    lights: &str,
    spp: u32,
    expected: impl Fn([f64; 3], [f64; 3]) -> f64,
) -> (f64, f64) {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "[camera]\nposition = [0.3, -4, 3]\nlook_at = [0, 0, 0]\nfov = 30\nresolution = [24, 18]\npixel_filter = \"point\"\n\
         [render]\nspp = {spp}\nsurface_bounces = 0\n\
         [[quad]]\ncorner = [-10, -10, 0]\nedge_u = [20, 0, 0]\nedge_v = [0, 20, 0]\nalbedo = 0.8\n{lights}"
    );
    let (img, _) = render(&write_scene(dir.path(), &text));
    let cam = [0.3, -4.0, 3.0];
    let mut ratios = Vec::new();
    for j in 0..18 {
        for i in 0..24 {
            let d = ray_dir(cam, [0.0; 3], [0.0, 0.0, 1.0], 30.0, (24, 18), (i, j));
            let x = at(cam, d, -cam[2] / d[2]);
            ratios.push(lum(img.get(i as usize, j as usize)) / expected(d, x));
        }
    }
    mean_and_se(&ratios)
}

/// A Lambert plane lit by six lights of very different reach: four point lights at
/// different distances and powers, one below the plane (it lights only the hidden
/// side), a spot whose 40° cone covers part of the view, and a sun 80° from the zenith.
/// Next-event estimation takes one light per sample, chosen by its importance at the
/// hit point, so every pixel is noisy; each pixel's mean over 512 samples must still be
/// `Σ ρ E_l/π` with `E = I cos θ / d²` (points, spot inside its cone) and `E cos θ`
/// (sun): the ratios' mean within 4.5 SE of 1. A light picked too rarely or never
/// where it contributes would bias the pixels it lights.
#[test]
fn lambert_plane_under_many_lights_matches_the_sum_of_their_irradiances() {
    let rho = 0.8;
    let points = [
        ([0.5, 0.2, 2.0], 100.0),
        ([-3.0, 2.0, 0.5], 20.0),
        ([4.0, -1.0, 1.0], 300.0),
        ([0.0, 0.0, -1.0], 500.0),
    ];
    let spot = ([0.0, 0.0, 3.0], 200.0, 20f64.to_radians());
    let (sun_zenith, sun_e) = (80f64.to_radians(), 1.0);
    let mut text = String::new();
    for (p, w) in points {
        text += &format!("[[light]]\ntype = \"point\"\nposition = {p:?}\npower = {w}\n");
    }
    text += &format!(
        "[[light]]\ntype = \"spot\"\nposition = {:?}\ndirection = [0, 0, -1]\npower = {}\ncone_deg = 40\nblend = 0\n",
        spot.0, spot.1
    );
    text += &format!(
        "[[light]]\ntype = \"sun\"\ndirection_to_sun = [0, {}, {}]\nirradiance = {sun_e}\n",
        sun_zenith.sin(),
        sun_zenith.cos()
    );
    let cam = [0.3, -4.0, 3.0];
    let (mean, se) = plane_ratio_to(&text, 512, |d, x| {
        let mut expected = rho * sun_e * sun_zenith.cos() / PI;
        for (p, w) in points.iter().copied().filter(|(p, _)| p[2] > 0.0) {
            expected += lambert_plane_point(cam, d, (p, w), rho);
        }
        let v = [spot.0[0] - x[0], spot.0[1] - x[1], spot.0[2] - x[2]];
        let dist = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        // Angle between the spot's axis (down) and the direction to x.
        if v[2] / dist > spot.2.cos() {
            expected += lambert_plane_point(cam, d, (spot.0, spot.1), rho);
        }
        expected
    });
    assert!(
        (mean - 1.0).abs() < 4.5 * se,
        "mean ratio to Σ ρE/π: {mean} ± {se}"
    );
}

/// Renders `lights` (position, power) in the single-scattering cube scene at `spp` and
/// checks each pixel against the sum of the lights' quadratures (`steps` θ and
/// optical-depth steps each): the ratios' mean within 4.5 SE + 2e-3 of 1.
fn point_lights_single_scatter_match_quadratures(
    lights: &[([f64; 3], f64)],
    spp: u32,
    steps: (usize, usize),
) {
    let dir = tempfile::tempdir().unwrap();
    let h = write_unit_cube(dir.path());
    let (k, albedo) = (3.0f64, 0.9f64);
    let (w, hh) = (6u32, 6u32);
    let cam = [0.0, -3.0, 0.0];
    let light_text: String = lights
        .iter()
        .map(|(p, w)| format!("[[light]]\ntype = \"point\"\nposition = {p:?}\npower = {w}\n"))
        .collect();
    let scene = write_scene(
        dir.path(),
        &single_scatter_scene((w, hh), spp, (k, albedo), &light_text),
    );
    let (img, _) = render(&scene);
    let cube = CubeSmoke { h, k };
    let mut ratios = Vec::new();
    for j in 0..hh {
        for i in 0..w {
            let d = ray_dir(cam, [0.0; 3], [0.0, 0.0, 1.0], 0.6, (w, hh), (i, j));
            let l: f64 = lights
                .iter()
                .map(|&light| {
                    point_light_single_scatter(&cube, albedo, light, (cam, d), (2.45, 3.55), steps)
                })
                .sum();
            ratios.push(lum(img.get(i as usize, j as usize)) / l);
        }
    }
    let (mean, se) = mean_and_se(&ratios);
    assert!(
        (mean - 1.0).abs() < 4.5 * se + 2e-3,
        "mean ratio to the quadratures' sum {mean} ± {se}"
    );
}

/// Single scattering of three point lights of different powers at different distances
/// from the camera rays, inside a cube of homogeneous smoke: one light per segment,
/// chosen by intensity × ∫dt/r² along it, then an equiangular distance. Each pixel
/// against the sum of the three lights' quadratures (as in the one-light test above).
#[test]
fn three_point_lights_in_smoke_single_scattering_match_the_sum_of_quadratures() {
    let lights = [
        ([0.0, 0.1, 0.04], 10.0),
        ([0.3, -0.2, -0.3], 40.0),
        ([-0.45, 0.4, 0.2], 5.0),
    ];
    point_lights_single_scatter_match_quadratures(&lights, 512, (4000, 400));
}

/// The same plane under 40 point lights on a grid at different heights and powers, a
/// quarter of them below the plane (past 16 point lights the choice goes through the
/// light tree): each pixel's mean against `Σ ρ E_l/π`, within 4.5 SE.
#[test]
fn lambert_plane_under_forty_lamps_through_the_light_tree_matches_the_sum() {
    let rho = 0.8;
    let lamps: Vec<([f64; 3], f64)> = (0..40)
        .map(|k| {
            let z = if k % 4 == 0 {
                -0.7
            } else {
                0.5 + 0.15 * (k % 9) as f64
            };
            (
                [(k % 8) as f64 - 3.5, (k / 8) as f64 - 2.0, z],
                5.0 + 3.0 * (k % 5) as f64,
            )
        })
        .collect();
    let text: String = lamps
        .iter()
        .map(|(p, w)| format!("[[light]]\ntype = \"point\"\nposition = {p:?}\npower = {w}\n"))
        .collect();
    let cam = [0.3, -4.0, 3.0];
    let (mean, se) = plane_ratio_to(&text, 256, |d, _| {
        lamps
            .iter()
            .filter(|(p, _)| p[2] > 0.0)
            .map(|&l| lambert_plane_point(cam, d, l, rho))
            .sum()
    });
    assert!(
        (mean - 1.0).abs() < 4.5 * se,
        "mean ratio to Σ ρE/π: {mean} ± {se}"
    );
}

/// Single scattering of 24 point lights around and inside a cube of homogeneous smoke
/// (chosen per segment through the light tree): each pixel against the sum of the
/// lights' quadratures.
#[test]
fn two_dozen_point_lights_in_smoke_through_the_light_tree_match_the_quadratures() {
    let lights: Vec<([f64; 3], f64)> = (0..24)
        .map(|i| {
            let a = i as f64 * 0.9;
            let r = 0.1 + 0.04 * i as f64;
            (
                [r * a.cos(), 0.3 * (a * 0.7).sin(), r * a.sin()],
                2.0 + (i % 5) as f64,
            )
        })
        .collect();
    point_lights_single_scatter_match_quadratures(&lights, 512, (2000, 200));
}
