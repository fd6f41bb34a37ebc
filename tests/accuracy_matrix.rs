//! Every method and cache preset on the analytic cases, with one tolerance rule
//! (as pbrt-v4's `integrators_test` runs every integrator on the same scenes).
//!
//! `cargo test --release --test accuracy_matrix -- --nocapture` prints the matrix.
//!
//! **Rows**: `path`; `single`; `cached` with `[cache] preset = "default"` and with
//! `preset = "thesis"` (which shades surfaces by ARIC); `cached` with
//! `surfaces = "aric"`, `"mdic"`, `"hmdic"`, `"hessian"` (default preset otherwise; the
//! Hessian's ε is `surface_threshold`, its records hold indirect light) on the cases with
//! surfaces. Cache settings are the presets' own (128 directions per volume record,
//! 512 paths per surface record), 4 spp; path 512–1024 spp, single 16 spp (every row 1
//! spp on the Lambert plane). Not fewer directions: at 32 the furnace cube (σ_t = 8/m,
//! one seed) read 2.6 % low, at 128 0.5 % high, at 512 0.13 % low, a bias that grows as
//! the directions shrink.
//!
//! **Columns** (16 × 16 pixels, point pixel filter, so each pixel is one known ray; the
//! expected value is per pixel and the cell's figure is the mean over pixels of
//! rendered / expected − 1):
//! - *furnace, environment*: the 1 m cube of σ_t = 4/m, albedo 1, in an environment of
//!   0.7: every pixel reads 0.7.
//! - *furnace, emissive box*: the same cube inside a closed 8 m box of Lambert walls of
//!   albedo 0.5 emitting 0.35, no other light: the walls' radiance L solves
//!   L = 0.35 + 0.5 L, so every pixel (smoke and walls, 40° view) reads 0.7.
//! - *slab transmittance*: an absorbing slab (τ = 1 at normal incidence) in front of an
//!   environment of 2: `2 e^{−τ/cos θ}` per pixel.
//! - *single-scatter slab*: the slab with albedo 1 under a sun at 60° (E = 3), seen from
//!   above, `volume_bounces = 0` for every row so that single scattering is the exact
//!   answer: `single_scatter_reference` (numerical integral over the slab's tent profile;
//!   rays within 0.7° of the vertical, a 7.5e-5 effect).
//! - *Lambert plane, sun* (ρ E cos θ/π) and *point light* (ρ/π · I cos θ/r² per pixel),
//!   albedo 0.8, no smoke.
//! - *point light in smoke*: a point light 4 cm from the rays in the σ_t = 3/m, albedo
//!   0.9 cube, `volume_bounces = 0`; per pixel the single-scattering integral
//!   `point_light_single_scatter` on 1000 × 200 steps (within 7e-5 of 4000 × 800).
//!
//! `single` runs only where single scattering is the exact answer: not in the two
//! furnaces, whose answer is all orders of scattering.
//!
//! **Tolerance**, one rule for every cell: `|mean − 1| ≤ B + 4 SE + ε`, B the row's stated
//! bias bound on the case (0 for `path`), SE the standard error estimated from the
//! render, ε = 2e-4 (f32 sums and the references' quadratures).
//! - SE: `path` and `single` pixels are independent estimates, so SE is the spread of the
//!   pixel ratios over √256. The caches' pixels share records (correlated), so each cache
//!   cell renders 8 independent seeds and SE is the larger of the seeds' spread over √8
//!   and the pixel SE over √8 (the seeds' spread alone, with 7 degrees of freedom, can
//!   come out small by chance).
//! - Why 4σ: a normal deviate exceeds 4σ with probability 6.3e-5, so the matrix's 35
//!   cells give a false failure in about 0.2 % of seed choices, while a bias of 5 SE is
//!   caught with probability 0.84 (the SEs are 0.1–0.4 %, so biases of 1–2 % show). The
//!   cache cells' SE has 7 degrees of freedom (P(|t₇| > 4) = 0.005), but their
//!   tolerances are mostly B. The seeds are fixed, so a passing matrix stays passing
//!   until the code changes.
//!
//! **Stated bias bounds** B (relative; σ_t the case's extinction, h = 1/32 m the voxel):
//!
//! | term | bound | applies to | justification |
//! | --- | --- | --- | --- |
//! | march | (σ_t h)²/2 | `single` and the caches in smoke | jittered march (every step's point uniform in it, `medium::march::Steps::Jittered` for the caches): E[τ̂] = τ, Jensen's `e^{−τ}Var(τ̂)/2`; the slab's source decay within a stratum, σ_t²h²(1 + 1/cos θ)/12, is below it (integrator::single) |
//! | ρ volume | 0.05 | caches where the records carry light | `threshold` ρ: the zone axes are shortened until the interpolation error relative to the record stays below ρ (at most `max_halvings` = 4 halvings, so ρ is the design target more than a guarantee). Points no zone covers read E = 0; the fill's stopping rule keeps them few and no term is stated for them, so a coverage loss beyond the bound fails the cell. Records carry the environment's and emitters' light always, the sun's and point lights' only with `direct = "records"` (thesis); with `volume_bounces = 0` and exact direct light (default) they carry nothing |
//! | trapezoid | (κℓ/2) coth(κℓ/2) − 1 | thesis (`integration = "trapezoid"`) where T σ_s E decays as e^{−κt} along the ray | relative error of the trapezoid rule on an exponential with control points ℓ apart; ℓ = `max_radius_voxels` · h = 6h (entry, middle and exit of a zone ≤ 6 voxels in radius). Furnace κ = σ_t = 4/m: 4.6 %; sun slab κ = σ_t(1 + 1/cos 60°) = 12/m: 39 %. No term for the point light's 1/r² peak (no exponential rate; only ρ is stated there) |
//! | ρ surface | 0.05 | surface caches where their records carry light | `surface_threshold` ρ_min, the surface records' interpolation-error threshold. ARIC records carry direct and reflected light, MDIC and HMDIC records reflected light only: none on the lone Lambert plane |
//!
//! **Findings** (measured by this test):
//! - The caches' camera-ray march once took its first step `[t_e, t_e + u h]` at that
//!   step's own midpoint, which is not uniform in it: where a face of the media box meets
//!   the trilinear ramp, τ̂ came out σ_t h/24 high (slab transmittance 0.51 % low at
//!   τ = 1, point light in smoke 0.34 % low). With every step's point uniform in its step
//!   the bias is gone (−0.001 % and +0.04 %) and the caches share `single`'s bound.
//! - Thesis preset on the sun-lit slab: the 5 cm view reads 1–5 records, and the
//!   trapezoid rule over their few control points gives 0.78–1.35 of the closed form per
//!   seed (mean +9 %, SE 6 %); the same records with `integration = "voxel"` give
//!   1.003–1.004. The cell holds only because its trapezoid bound is 39 %: it is not a
//!   useful check of the thesis' integration on thin bright slabs.
//! - Thesis preset in the furnace: +2.1 % (SE 0.16 %), the sign and size of the
//!   trapezoid rule's overestimate of a convex integrand (bound 4.6 %); the default
//!   preset's voxel rule: −0.26 % (SE 0.10 %).

mod common;

use common::analytic::{
    CubeSmoke, lambert_plane_point, lum, point_light_single_scatter, ray_dir,
    single_scatter_reference, write_slab, write_unit_cube,
};
use common::{mean_and_se, render, write_scene};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// Image size of every case.
const W: u32 = 16;
const H: u32 = 16;
/// Multiple of the standard error a cell may be off.
const K_SIGMA: f64 = 4.0;
/// Relative error of f32 sums and of the references' quadratures.
const EPS: f64 = 2e-4;
/// Independent renders (seeds) per cache cell.
const CACHE_SEEDS: u64 = 8;
/// Voxel edge of the cube and the slab.
const VOXEL: f64 = 1.0 / 32.0;
/// The presets' `threshold` and `surface_threshold` (ρ) and `max_radius_voxels`.
const RHO_VOLUME: f64 = 0.05;
const RHO_SURFACE: f64 = 0.05;
const MAX_RADIUS_VOXELS: f64 = 6.0;

/// A method with its settings.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Row {
    Path,
    Single,
    Default,
    Thesis,
    Aric,
    Mdic,
    Hmdic,
    Hessian,
}

impl Row {
    const ALL: [Row; 8] = [
        Row::Path,
        Row::Single,
        Row::Default,
        Row::Thesis,
        Row::Aric,
        Row::Mdic,
        Row::Hmdic,
        Row::Hessian,
    ];

    fn name(self) -> &'static str {
        match self {
            Row::Path => "path",
            Row::Single => "single",
            Row::Default => "cached, default",
            Row::Thesis => "cached, thesis",
            Row::Aric => "cached + aric",
            Row::Mdic => "cached + mdic",
            Row::Hmdic => "cached + hmdic",
            Row::Hessian => "cached + hessian",
        }
    }

    fn is_cache(self) -> bool {
        !matches!(self, Row::Path | Row::Single)
    }

    /// Rows that exist only to shade surfaces.
    fn surface_row(self) -> bool {
        matches!(self, Row::Aric | Row::Mdic | Row::Hmdic | Row::Hessian)
    }

    /// Whether the row shades surfaces from a surface cache.
    fn surface_cache(self) -> bool {
        self.surface_row() || self == Row::Thesis
    }

    /// `[render] method` and the `[cache]` table.
    fn toml(self) -> &'static str {
        match self {
            Row::Path => "method = \"path\"\n",
            Row::Single => "method = \"single\"\n",
            Row::Default => "method = \"cached\"\n[cache]\npreset = \"default\"\n",
            Row::Thesis => "method = \"cached\"\n[cache]\npreset = \"thesis\"\n",
            Row::Aric => "method = \"cached\"\n[cache]\nsurfaces = \"aric\"\n",
            Row::Mdic => "method = \"cached\"\n[cache]\nsurfaces = \"mdic\"\n",
            Row::Hmdic => "method = \"cached\"\n[cache]\nsurfaces = \"hmdic\"\n",
            Row::Hessian => "method = \"cached\"\n[cache]\nsurfaces = \"hessian\"\n",
        }
    }
}

/// Which light a case's records carry.
#[derive(Clone, Copy, PartialEq, Eq)]
enum RecordLight {
    /// None (no scattering smoke; no surfaces, or surfaces that see nothing but the lights).
    Nothing,
    /// Light every cache stores: the environment's or emitters' in volume records,
    /// reflected light in surface records.
    All,
    /// Only the sun's or point lights' direct light: in volume records with
    /// `direct = "records"` (thesis), in surface records by ARIC (MDIC and HMDIC store
    /// indirect light only).
    Delta,
}

/// An analytic case: its scene and the expected radiance of each pixel.
struct Case {
    name: &'static str,
    /// Top-level keys, before any table.
    top: &'static str,
    /// `[render]` keys beyond the method, samples, seed and threads.
    render: &'static str,
    /// Camera, volumes, lights and quads.
    body: String,
    /// Radiance along each pixel's centre ray, row-major.
    expected: Vec<f64>,
    surfaces: bool,
    /// Why `method = "single"` is not exact here (`None`: it is).
    single_skip: Option<&'static str>,
    /// Samples per pixel: path, single, cached.
    spp: [u32; 3],
    /// Largest extinction, 1/m (0: no smoke).
    sigma_t: f64,
    records: RecordLight,
    surface_records: RecordLight,
    /// Exponential rate of T σ_s E along the camera rays, 1/m, where it has one.
    kappa: Option<f64>,
}

fn camera((pos, look, up, fov): View) -> String {
    format!(
        "[camera]\nposition = {pos:?}\nlook_at = {look:?}\nup = {up:?}\nfov = {fov}\nresolution = [{W}, {H}]\npixel_filter = \"point\"\n"
    )
}

/// Position, look-at point, up and vertical field of view.
type View = ([f64; 3], [f64; 3], [f64; 3], f64);

/// `f` of each pixel's centre ray direction, row-major.
fn per_pixel((pos, look, up, fov): View, f: impl Fn([f64; 3]) -> f64) -> Vec<f64> {
    let mut v = Vec::new();
    for j in 0..H {
        for i in 0..W {
            v.push(f(ray_dir(pos, look, up, fov, (W, H), (i, j))));
        }
    }
    v
}

fn cube_volume(k: f64, albedo: f64) -> String {
    format!("[[volume]]\nfile = \"cube.vdb\"\ndensity_scale = {k}\nalbedo = {albedo}\n")
}

/// The closed box of emissive Lambert walls (albedo 0.5, emission 0.35) of half-size 4 m.
fn emissive_walls() -> String {
    let s = 4;
    let mut walls = String::new();
    for (c, u, v) in [
        ([-s, -s, -s], [2 * s, 0, 0], [0, 2 * s, 0]),
        ([-s, -s, s], [2 * s, 0, 0], [0, 2 * s, 0]),
        ([-s, -s, -s], [2 * s, 0, 0], [0, 0, 2 * s]),
        ([-s, s, -s], [2 * s, 0, 0], [0, 0, 2 * s]),
        ([-s, -s, -s], [0, 2 * s, 0], [0, 0, 2 * s]),
        ([s, -s, -s], [0, 2 * s, 0], [0, 0, 2 * s]),
    ] {
        let _ = write!(
            walls,
            "[[quad]]\ncorner = {c:?}\nedge_u = {u:?}\nedge_v = {v:?}\nalbedo = 0.5\nemission = 0.35\n"
        );
    }
    walls
}

/// The cases, their files written into `dir`.
fn cases(dir: &Path) -> Vec<Case> {
    let h = write_unit_cube(dir);
    write_slab(dir);
    let n = (W * H) as usize;
    let mut out = Vec::new();

    let k_furnace = 4.0;
    let cube_view = ([0.0, -3.0, 0.0], [0.0; 3], [0.0, 0.0, 1.0], 16.0);
    // The albedo-1 cube in a uniform light field of 0.7 (`body`: camera, light, walls).
    let furnace = |name, top, body: String, walls: bool| Case {
        name,
        top,
        render: "",
        body: format!("{body}{}", cube_volume(k_furnace, 1.0)),
        expected: vec![0.7; n],
        surfaces: walls,
        single_skip: Some("all orders of scattering"),
        spp: [512, 0, 4],
        sigma_t: k_furnace,
        records: RecordLight::All,
        surface_records: if walls {
            RecordLight::All
        } else {
            RecordLight::Nothing
        },
        kappa: Some(k_furnace),
    };
    out.push(furnace(
        "furnace, environment",
        "",
        format!(
            "{}[[light]]\ntype = \"environment\"\nradiance = 0.7\n",
            camera(cube_view)
        ),
        false,
    ));
    out.push(furnace(
        "furnace, emissive box",
        "light = []\n",
        format!(
            "{}{}",
            camera((cube_view.0, cube_view.1, cube_view.2, 40.0)),
            emissive_walls()
        ),
        true,
    ));

    let k_slab = 4.0;
    let slab_view = ([0.0, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0], 8.0);
    out.push(Case {
        name: "slab transmittance",
        top: "",
        render: "",
        body: format!(
            "{}[[volume]]\nfile = \"slab.vdb\"\ndensity_scale = {k_slab}\nalbedo = 0\n[[light]]\ntype = \"environment\"\nradiance = 2.0\n",
            camera(slab_view)
        ),
        expected: per_pixel(slab_view, |d| 2.0 * (-k_slab * 0.25 / d[2].abs()).exp()),
        surfaces: false,
        single_skip: None,
        spp: [1024, 16, 4],
        sigma_t: k_slab,
        records: RecordLight::Nothing,
        surface_records: RecordLight::Nothing,
        kappa: None,
    });

    let (sun_e, sun) = (3.0, 60.0f64.to_radians());
    out.push(Case {
        name: "single-scatter slab",
        top: "",
        render: "volume_bounces = 0\n",
        body: format!(
            "{}[[volume]]\nfile = \"slab.vdb\"\ndensity_scale = {k_slab}\nalbedo = 1\n[[light]]\ntype = \"sun\"\ndirection_to_sun = [{}, 0, {}]\nirradiance = {sun_e}\n",
            camera((slab_view.0, slab_view.1, slab_view.2, 1.0)),
            sun.sin(),
            sun.cos()
        ),
        expected: vec![single_scatter_reference(sun_e, k_slab, 1.0, 0.0, 60.0); n],
        surfaces: false,
        single_skip: None,
        spp: [1024, 16, 4],
        sigma_t: k_slab,
        records: RecordLight::Delta,
        surface_records: RecordLight::Nothing,
        kappa: Some(k_slab * (1.0 + 1.0 / sun.cos())),
    });

    let rho = 0.8;
    let plane_view = ([0.3, -4.0, 3.0], [0.0; 3], [0.0, 0.0, 1.0], 30.0);
    let plane = format!(
        "{}[[quad]]\ncorner = [-10, -10, 0]\nedge_u = [20, 0, 0]\nedge_v = [0, 20, 0]\nalbedo = {rho}\n",
        camera(plane_view)
    );
    // The plane under one light (`light`, TOML), no smoke: only ARIC stores direct light.
    let lambert = |name, light: String, expected| Case {
        name,
        top: "",
        render: "",
        body: format!("{plane}{light}"),
        expected,
        surfaces: true,
        single_skip: None,
        spp: [1, 1, 1],
        sigma_t: 0.0,
        records: RecordLight::Nothing,
        surface_records: RecordLight::Delta,
        kappa: None,
    };
    out.push(lambert(
        "Lambert plane, sun",
        format!(
            "[[light]]\ntype = \"sun\"\ndirection_to_sun = [0, {}, {}]\nirradiance = 2.0\n",
            sun.sin(),
            sun.cos()
        ),
        vec![rho * 2.0 * sun.cos() / PI; n],
    ));
    let (light, power) = ([0.5, 0.2, 2.0], 100.0);
    out.push(lambert(
        "Lambert plane, point light",
        format!("[[light]]\ntype = \"point\"\nposition = {light:?}\npower = {power}\n"),
        per_pixel(plane_view, |d| {
            lambert_plane_point(plane_view.0, d, (light, power), rho)
        }),
    ));

    let (k, albedo, light, power) = (3.0, 0.9, [0.0, 0.1, 0.04], 10.0);
    let view = ([0.0, -3.0, 0.0], [0.0; 3], [0.0, 0.0, 1.0], 0.6);
    let cube = CubeSmoke { h, k };
    out.push(Case {
        name: "point light in smoke",
        top: "",
        render: "volume_bounces = 0\n",
        body: format!(
            "{}{}[[light]]\ntype = \"point\"\nposition = {light:?}\npower = {power}\n",
            camera(view),
            cube_volume(k, albedo)
        ),
        // The rays meet the smoke on t ∈ [2.45, 3.55].
        expected: per_pixel(view, |d| {
            point_light_single_scatter(
                &cube,
                albedo,
                (light, power),
                (view.0, d),
                (2.45, 3.55),
                (1000, 200),
            )
        }),
        surfaces: false,
        single_skip: None,
        spp: [1024, 16, 4],
        sigma_t: k,
        records: RecordLight::Delta,
        surface_records: RecordLight::Nothing,
        kappa: None,
    });
    out
}

/// The stated bias bound of `row` on `case` (relative) as its named terms (module doc).
fn bias_terms(row: Row, case: &Case) -> Vec<(&'static str, f64)> {
    let sh = case.sigma_t * VOXEL;
    let mut terms = Vec::new();
    // Every march (single and the caches' camera rays) has the jittered march's bound.
    if row != Row::Path && sh > 0.0 {
        terms.push(("march", sh * sh / 2.0));
    }
    match row {
        Row::Path | Row::Single => {}
        _ => {
            let records = match case.records {
                RecordLight::Nothing => false,
                RecordLight::All => true,
                RecordLight::Delta => row == Row::Thesis,
            };
            if records {
                terms.push(("ρ volume", RHO_VOLUME));
                if row == Row::Thesis
                    && let Some(kappa) = case.kappa
                {
                    let x = kappa * MAX_RADIUS_VOXELS * VOXEL / 2.0;
                    terms.push(("trapezoid", x / x.tanh() - 1.0));
                }
            }
            let surface_records = match case.surface_records {
                RecordLight::Nothing => false,
                RecordLight::All => row.surface_cache(),
                RecordLight::Delta => matches!(row, Row::Aric | Row::Thesis),
            };
            if surface_records {
                terms.push(("ρ surface", RHO_SURFACE));
            }
        }
    }
    terms
}

/// The one tolerance rule: stated bias bound + 4 SE + float error.
fn tolerance(bias: f64, se: f64) -> f64 {
    bias + K_SIGMA * se + EPS
}

/// One cell: mean relative error, its standard error, the stated bias bound.
struct Cell {
    rel: f64,
    se: f64,
    bias: f64,
    terms: String,
    seconds: f64,
}

impl Cell {
    fn tol(&self) -> f64 {
        tolerance(self.bias, self.se)
    }
}

fn measure(dir: &Path, case: &Case, row: Row) -> Cell {
    let spp = match row {
        Row::Path => case.spp[0],
        Row::Single => case.spp[1],
        _ => case.spp[2],
    };
    let seeds = if row.is_cache() { CACHE_SEEDS } else { 1 };
    let start = Instant::now();
    let (mut means, mut ses) = (Vec::new(), Vec::new());
    for seed in 1..=seeds {
        let text = format!(
            "{}[render]\nspp = {spp}\nseed = {seed}\nthreads = 2\n{}{}\n{}",
            case.top,
            case.render,
            row.toml(),
            case.body
        );
        let (img, stats) = render(&write_scene(dir, &text));
        assert_eq!(stats.invalid_samples, 0, "{} / {}", row.name(), case.name);
        let ratios: Vec<f64> = (img.pixels.iter().zip(&case.expected))
            .map(|(p, e)| lum(*p) / e)
            .collect();
        let (m, s) = mean_and_se(&ratios);
        means.push(m);
        ses.push(s);
    }
    let r = means.len() as f64;
    let pixel_se = ses.iter().sum::<f64>() / r / r.sqrt();
    let (mean, se) = if means.len() > 1 {
        let (m, s) = mean_and_se(&means);
        (m, s.max(pixel_se))
    } else {
        (means[0], pixel_se)
    };
    let terms = bias_terms(row, case);
    Cell {
        rel: mean - 1.0,
        se,
        bias: terms.iter().fold(0.0, |b, t| b + t.1),
        terms: (terms.iter())
            .map(|(n, v)| format!("{n} {:.2} %", 100.0 * v))
            .collect::<Vec<_>>()
            .join(" + "),
        seconds: start.elapsed().as_secs_f64(),
    }
}

#[test]
fn every_method_on_every_analytic_case() {
    let dir = tempfile::tempdir().unwrap();
    let cases = cases(dir.path());
    let mut matrix = format!(
        "| method | {} |\n| --- |{}\n",
        cases.iter().map(|c| c.name).collect::<Vec<_>>().join(" | "),
        " --- |".repeat(cases.len())
    );
    let mut details = String::new();
    let mut failures = Vec::new();
    for row in Row::ALL {
        let _ = write!(matrix, "| {} |", row.name());
        for case in &cases {
            if row.surface_row() && !case.surfaces {
                matrix += " |";
                continue;
            }
            if let (Row::Single, Some(why)) = (row, case.single_skip) {
                let _ = write!(matrix, " skip ({why}) |");
                continue;
            }
            let c = measure(dir.path(), case, row);
            let ok = c.rel.abs() <= c.tol();
            let _ = write!(
                matrix,
                " {:+.2} % / {:.2} %{} |",
                100.0 * c.rel,
                100.0 * c.tol(),
                if ok { "" } else { " **FAIL**" }
            );
            let _ = writeln!(
                details,
                "{:16} {:28} {:+.3} % ± {:.3} %, tolerance {:.3} % = B {:.2} % [{}] + 4 SE + ε ({:.1} s)",
                row.name(),
                case.name,
                100.0 * c.rel,
                100.0 * c.se,
                100.0 * c.tol(),
                100.0 * c.bias,
                if c.terms.is_empty() { "0" } else { &c.terms },
                c.seconds
            );
            if !ok {
                failures.push(format!("{} / {}", row.name(), case.name));
            }
        }
        matrix += "\n";
    }
    println!(
        "Mean relative error / tolerance per cell (blank: no surfaces to shade):\n\n{matrix}\n{details}"
    );
    assert!(failures.is_empty(), "cells beyond tolerance: {failures:?}");
}
