//! The stability suite (`fumee sweep --suite stability`): scenes built to break
//! methods, generated with fumee's own VDB writer into a folder, each rendered by every
//! fumee method and compared with a high-spp path-traced reference.
//!
//! For each scene and method: whether the output is finite (and how many samples the
//! integrator dropped as non-finite), the time, the relative RMSE against the full
//! reference, and for the single-scattering preview also against the path tracer
//! with `max_bounces = 0` (single scattering with next-event estimation, the quantity
//! the preview estimates: its error against the full reference is mostly the missing
//! multiple scattering, a bias by design). A verdict: `ok` (finite, error within the
//! method's bound [`bound`]), `degraded` (finite, error above it), `broken` (NaN/inf,
//! dropped samples or a failed render).

use super::{SweepError, all_finite, methods::write_text, path_reference};
use crate::film::{Image, compare};
use crate::samples::{constant_box, gaussian_blob};
use crate::scene::{Method, Scene};
use crate::vdb::{FloatGridSpec, write_float_grids};
use std::path::{Path, PathBuf};

/// One scene of the suite: a name, what it tests, its grid and its TOML (volume file
/// `grid.vdb` beside it).
pub struct StabilityScene {
    pub name: &'static str,
    pub what: &'static str,
    pub grids: Vec<FloatGridSpec>,
    /// The scene file without `[camera] resolution` (added by [`write_scenes`]).
    pub toml: String,
}

const CAMERA_FRONT: &str =
    "[camera]\nposition = [0.0, -3.0, 0.9]\nlook_at = [0.0, 0.0, 0.0]\nfov = 35\n";
const SUN: &str = "[[light]]\ntype = \"sun\"\ndirection_to_sun = [0.4, -0.5, 0.8]\nirradiance = 3.0\n\n[[light]]\ntype = \"environment\"\nradiance = 0.03\n";

fn volume(extra: &str) -> String {
    format!("[[volume]]\nfile = \"grid.vdb\"\n{extra}")
}

/// The suite's scenes.
pub fn scenes() -> Vec<StabilityScene> {
    let blob = || vec![gaussian_blob("density", 0.25, 1.0 / 16.0, 1e-3)];
    let mut v = Vec::new();
    v.push(StabilityScene {
        name: "tiny_bright_light",
        what: "point light of radius 1 mm, 2000 W/sr, blob casting a sharp shadow on a floor",
        grids: blob(),
        toml: format!(
            "[camera]\nposition = [0.0, -3.0, 1.6]\nlook_at = [0.0, 0.0, 0.0]\nfov = 45\n\n{}density_scale = 6.0\n[volume.transform]\ntranslate = [0.0, 0.0, 0.1]\n\n[[light]]\ntype = \"point\"\nposition = [0.2, 0.1, 1.4]\nintensity = 2000.0\nradius = 0.001\n\n[[quad]]\ncorner = [-1.5, -1.5, -0.5]\nedge_u = [3.0, 0.0, 0.0]\nedge_v = [0.0, 3.0, 0.0]\nalbedo = 0.5\n",
            volume("")
        ),
    });
    v.push(StabilityScene {
        name: "thick_plume",
        what: "Gaussian plume, optical depth 31 through the centre, albedo 0.95",
        grids: blob(),
        toml: format!(
            "{CAMERA_FRONT}\n{}density_scale = 50.0\nalbedo = 0.95\n\n{SUN}",
            volume("")
        ),
    });
    v.push(StabilityScene {
        name: "thin_sheet",
        what: "one-voxel-thin sheet (1 m × 1 m × 1/32 m), optical depth 1 across",
        grids: vec![constant_box(
            "density",
            1.0 / 32.0,
            [-0.5 + 1.0 / 64.0, -0.5 + 1.0 / 64.0, 0.0],
            [0, 0, 0],
            [31, 31, 0],
            1.0,
        )],
        toml: format!(
            "[camera]\nposition = [0.3, -2.0, 1.5]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40\n\n{}density_scale = 32.0\n\n{SUN}",
            volume("")
        ),
    });
    v.push(StabilityScene {
        name: "light_inside",
        what: "point light (5 W/sr) at the centre of the plume (optical depth 2.5 to the centre)",
        grids: blob(),
        toml: format!(
            "{CAMERA_FRONT}\n{}density_scale = 8.0\n\n[[light]]\ntype = \"point\"\nposition = [0.0, 0.0, 0.0]\nintensity = 5.0\n",
            volume("")
        ),
    });
    v.push(StabilityScene {
        name: "grazing_camera",
        what: "camera rays almost parallel to the top of a 1 × 1 × 0.25 m slab (1° below the horizon)",
        grids: vec![constant_box(
            "density",
            1.0 / 32.0,
            [-0.5 + 1.0 / 64.0, -0.5 + 1.0 / 64.0, 1.0 / 64.0],
            [0, 0, 0],
            [31, 31, 7],
            1.0,
        )],
        toml: format!(
            "[camera]\nposition = [-2.0, 0.0, 0.27]\nlook_at = [0.0, 0.0, 0.235]\nfov = 20\n\n{}density_scale = 4.0\n\n{SUN}",
            volume("")
        ),
    });
    v.push(StabilityScene {
        name: "surface_cut",
        what: "a Lambert quad (albedo 0.5) cutting through the middle of the plume",
        grids: blob(),
        toml: format!(
            "{CAMERA_FRONT}\n{}density_scale = 6.0\n\n{SUN}\n[[quad]]\ncorner = [-1.0, 0.1, -1.0]\nedge_u = [2.0, 0.0, 0.0]\nedge_v = [0.0, -0.2, 2.0]\nalbedo = 0.5\n",
            volume("")
        ),
    });
    let mut range = FloatGridSpec::fog("density", 1.0 / 32.0, [-0.5, -0.125, -0.125]);
    for i in 0..32 {
        let value = 10f32.powf(-4.0 + 7.0 * i as f32 / 31.0);
        for j in 0..8 {
            for k in 0..8 {
                range.voxels.push(([i, j, k], value));
            }
        }
    }
    v.push(StabilityScene {
        name: "density_range",
        what: "density from 1e-4 to 1e3 along one grid (σ_t 1e-4 to 1e3 /m, up to 31 per voxel)",
        grids: vec![range],
        toml: format!("{CAMERA_FRONT}\n{}density_scale = 1.0\n\n{SUN}", volume("")),
    });
    let mut nan = gaussian_blob("density", 0.25, 1.0 / 16.0, 1e-3);
    let n = nan.voxels.len();
    for (idx, (_, val)) in nan.voxels.iter_mut().enumerate() {
        if idx % 97 == 0 {
            *val = f32::NAN;
        } else if idx % 101 == 0 {
            *val = if idx % 2 == 0 {
                f32::INFINITY
            } else {
                f32::NEG_INFINITY
            };
        }
    }
    debug_assert!(n > 200);
    v.push(StabilityScene {
        name: "nan_voxels",
        what: "plume with ~2 % NaN / ±inf voxels, loaded with sanitize = true (set to 0)",
        grids: vec![nan],
        toml: format!(
            "{CAMERA_FRONT}\n{}density_scale = 6.0\nsanitize = true\n\n{SUN}",
            volume("")
        ),
    });
    v.push(StabilityScene {
        name: "empty_frame",
        what: "a density grid with no active voxel (only the sky is seen)",
        grids: vec![FloatGridSpec::fog("density", 1.0 / 16.0, [0.0; 3])],
        toml: format!("{CAMERA_FRONT}\n{}\n{SUN}", volume("")),
    });
    v
}

/// Writes every scene into `dir/<name>/{grid.vdb, scene.toml}`; returns the scene files.
pub fn write_scenes(
    dir: &Path,
    resolution: u32,
) -> Result<Vec<(StabilityScene, PathBuf)>, SweepError> {
    let mut out = Vec::new();
    for s in scenes() {
        let d = dir.join(s.name);
        std::fs::create_dir_all(&d)
            .map_err(|e| SweepError::Output(format!("{}: cannot create: {e}", d.display())))?;
        write_float_grids(d.join("grid.vdb"), &s.grids)
            .map_err(|e| SweepError::Output(e.to_string()))?;
        let toml = s.toml.replacen(
            "[camera]\n",
            &format!("[camera]\nresolution = [{resolution}, {resolution}]\n"),
            1,
        );
        let path = d.join("scene.toml");
        write_text(&path, &toml)?;
        out.push((s, path));
    }
    Ok(out)
}

/// The error bound (relative RMSE against the full reference) of a method, set from the
/// measured behaviour (docs/METHODS.md, "Stability suite"; 16×16 test images, path 64 spp,
/// reference 2 × 512 spp):
///
/// - `path`: unbiased, so its error is its own noise plus the reference's. At 64 spp the
///   measured relative RMSE was 13.8–29.1 % on these scenes (largest: the one-voxel
///   sheet, whose bright edge-on pixels are few), except the light inside the smoke (see
///   below); 0.5 (50 %) leaves a margin of about 2× over the worst: a NaN-poisoned,
///   biased or exploding estimator is far above it.
/// - `single`: the error against the full reference is the missing multiple scattering,
///   up to 77 % where the albedo is 0.95 and the plume thick (the preview is darker:
///   mean ratio 0.53). Bounded by 0.9 (it must stay a picture of the right scene);
///   its consistency is checked by [`bound_single_vs_ss`].
/// - The light inside the smoke breaks both (infinite-variance next-event estimation
///   near a point light, 230–890 % at 64 spp): the suite reports it as degraded and its
///   test checks only finiteness and mean brightness.
pub fn bound(method: &str) -> f64 {
    match method {
        "path" => 0.5,
        "single" => 0.9,
        _ => f64::INFINITY,
    }
}

/// Bound of the preview against the single-scattering path tracer (`max_bounces = 0`):
/// the same estimand, so only the step bias (σ_t² h²/12 per unit optical depth, larger
/// for the 31-per-voxel density ramp and the one-voxel sheet) and the reference's noise
/// remain. Measured at most 13.8 % (density ramp, step 1, 4 spp, 16×16); bound 0.3.
pub fn bound_single_vs_ss() -> f64 {
    0.3
}

/// One row of the stability table.
#[derive(Clone, Debug)]
pub struct StabilityRow {
    pub scene: String,
    pub method: String,
    pub setting: String,
    pub finite: bool,
    pub invalid_samples: u64,
    pub seconds: f64,
    pub relative_rmse: f64,
    /// Mean relative luminance difference per pixel (robust to a few fireflies).
    pub mean_relative_difference: f64,
    pub mean_ratio: f64,
    /// `single` only: relative RMSE against the path tracer with max_bounces = 0.
    pub vs_single_scatter: Option<f64>,
    pub reference_noise: f64,
    pub verdict: String,
}

/// Options of the suite.
#[derive(Clone, Debug)]
pub struct SuiteOptions {
    pub out_dir: PathBuf,
    pub resolution: u32,
    pub path_spp: u32,
    pub reference_spp: u32,
    pub single_spp: u32,
    pub threads: Option<usize>,
    /// Only these scenes (empty: all).
    pub only: Vec<String>,
    pub progress: bool,
}

impl Default for SuiteOptions {
    fn default() -> Self {
        Self {
            out_dir: PathBuf::from("stability"),
            resolution: 32,
            path_spp: 64,
            reference_spp: 1024,
            single_spp: 4,
            threads: None,
            only: Vec::new(),
            progress: true,
        }
    }
}

/// (relative RMSE, mean ratio, mean relative difference) against the reference.
fn rel_rmse(test: &Image, reference: &Image) -> Result<(f64, f64, f64), SweepError> {
    let m = compare(test, reference, None).map_err(|e| SweepError::Render(e.to_string()))?;
    let mrd = if m.mean_relative_difference.is_finite() {
        m.mean_relative_difference
    } else {
        0.0
    };
    if m.relative_rmse.is_finite() {
        Ok((m.relative_rmse, m.mean_ratio, mrd))
    } else if m.rmse == 0.0 {
        // A black reference matched exactly.
        Ok((0.0, 1.0, 0.0))
    } else {
        Ok((f64::INFINITY, m.mean_ratio, mrd))
    }
}

fn verdict(finite: bool, invalid: u64, err: f64, bound: f64) -> String {
    if !finite || invalid > 0 {
        "broken".into()
    } else if err <= bound {
        "ok".into()
    } else {
        "degraded".into()
    }
}

/// Renders one scene with every method; returns its rows.
pub fn run_scene(
    name: &str,
    path: &Path,
    opts: &SuiteOptions,
) -> Result<Vec<StabilityRow>, SweepError> {
    let mut scene = Scene::load(path).map_err(|e| SweepError::Input(e.to_string()))?;
    scene.settings.threads = opts.threads;
    let (reference, noise, _) = path_reference(&mut scene, opts.reference_spp, |_| {})?;
    let (ss_reference, ss_noise, _) = path_reference(&mut scene, opts.reference_spp, |r| {
        r.max_bounces = 0;
    })?;
    let mut rows = Vec::new();
    let mut ctx = super::RenderContext {
        scene: &mut scene,
        scene_path: path.to_path_buf(),
        work_dir: PathBuf::new(),
        resolution_overridden: false,
    };
    // path
    let r = ctx.render_fumee(Method::Path, opts.path_spp, 77, |_| {})?;
    let (e, ratio, mrd) = rel_rmse(&r.image, &reference)?;
    let finite = all_finite(&r.image);
    rows.push(StabilityRow {
        mean_relative_difference: mrd,
        scene: name.into(),
        method: "path".into(),
        setting: format!("spp={}", opts.path_spp),
        finite,
        invalid_samples: r.invalid_samples,
        seconds: r.seconds,
        relative_rmse: e,
        mean_ratio: ratio,
        vs_single_scatter: None,
        reference_noise: noise,
        verdict: verdict(finite, r.invalid_samples, e, bound("path")),
    });
    // single
    let r = ctx.render_fumee(Method::Single, opts.single_spp, 78, |s| {
        s.step_voxels = 1.0;
        s.shadow_step_voxels = 1.0;
    })?;
    let (e, ratio, mrd) = rel_rmse(&r.image, &reference)?;
    let (e_ss, _, _) = rel_rmse(&r.image, &ss_reference)?;
    let finite = all_finite(&r.image);
    let mut v = verdict(finite, r.invalid_samples, e, bound("single"));
    if v == "ok" && e_ss > bound_single_vs_ss() {
        v = "degraded".into();
    }
    rows.push(StabilityRow {
        scene: name.into(),
        method: "single".into(),
        mean_relative_difference: mrd,
        setting: format!("step_voxels=1 spp={}", opts.single_spp),
        finite,
        invalid_samples: r.invalid_samples,
        seconds: r.seconds,
        relative_rmse: e,
        mean_ratio: ratio,
        vs_single_scatter: Some(e_ss),
        reference_noise: ss_noise.max(noise),
        verdict: v,
    });
    Ok(rows)
}

/// `fumee sweep --suite stability`: generates the scenes, renders them, writes
/// `stability.csv` and `stability.md` into the output folder.
pub fn run_suite(opts: &SuiteOptions) -> Result<Vec<StabilityRow>, SweepError> {
    if opts.resolution == 0
        || opts.resolution > 4096
        || opts.path_spp == 0
        || opts.reference_spp < 2
    {
        return Err(SweepError::Input(
            "stability: resolution must be in [1, 4096], path spp ≥ 1, reference spp ≥ 2".into(),
        ));
    }
    let known: Vec<&str> = scenes().iter().map(|s| s.name).collect();
    for o in &opts.only {
        if !known.contains(&o.as_str()) {
            return Err(SweepError::Input(format!(
                "stability: unknown scene '{o}' (known: {})",
                known.join(", ")
            )));
        }
    }
    let dir = opts.out_dir.join("scenes");
    let written = write_scenes(&dir, opts.resolution)?;
    let mut rows = Vec::new();
    for (s, path) in &written {
        if !opts.only.is_empty() && !opts.only.iter().any(|o| o == s.name) {
            continue;
        }
        if opts.progress {
            eprintln!("stability: {} ({})…", s.name, s.what);
        }
        let r = run_scene(s.name, path, opts)?;
        if opts.progress {
            for row in &r {
                eprintln!("  {}", format_row(row));
            }
        }
        rows.extend(r);
    }
    write_text(&opts.out_dir.join("stability.csv"), &to_csv(&rows))?;
    write_text(
        &opts.out_dir.join("stability.md"),
        &to_markdown(&rows, opts),
    )?;
    Ok(rows)
}

fn pct(e: f64) -> String {
    if e.is_finite() {
        format!("{:.2} %", 100.0 * e)
    } else {
        "∞".into()
    }
}

/// One line of the printed table.
pub fn format_row(r: &StabilityRow) -> String {
    format!(
        "{:<18} {:<7} {:<22} finite {:<3} dropped {:<3} {:>8.3} s  rel RMSE {:>9}  mean rel {:>8}  ratio {:>6.3}  vs single-scatter {:>9}  (ref noise {:>7})  {}",
        r.scene,
        r.method,
        r.setting,
        if r.finite { "yes" } else { "NO" },
        r.invalid_samples,
        r.seconds,
        pct(r.relative_rmse),
        pct(r.mean_relative_difference),
        r.mean_ratio,
        r.vs_single_scatter.map(pct).unwrap_or_else(|| "—".into()),
        pct(r.reference_noise),
        r.verdict
    )
}

/// The rows as CSV.
pub fn to_csv(rows: &[StabilityRow]) -> String {
    let mut s = String::from(
        "scene,method,setting,finite,dropped_samples,seconds,relative_rmse,mean_relative_difference,mean_ratio,relative_rmse_vs_single_scatter,reference_noise,verdict\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{:.6},{:.6e},{:.6e},{:.6},{},{:.6e},{}\n",
            r.scene,
            r.method,
            r.setting,
            r.finite,
            r.invalid_samples,
            r.seconds,
            r.relative_rmse,
            r.mean_relative_difference,
            r.mean_ratio,
            r.vs_single_scatter
                .map(|e| format!("{e:.6e}"))
                .unwrap_or_default(),
            r.reference_noise,
            r.verdict
        ));
    }
    s
}

/// The rows as a markdown table.
pub fn to_markdown(rows: &[StabilityRow], opts: &SuiteOptions) -> String {
    let mut s = format!(
        "{}×{} pixels; path {} spp; single step 1 voxel, {} spp; reference: path tracer 2 × {} spp (single-scatter reference: the same with max_bounces = 0). Error = relative RMSE against the full reference.\n\n",
        opts.resolution,
        opts.resolution,
        opts.path_spp,
        opts.single_spp,
        opts.reference_spp / 2
    );
    s.push_str("| scene | method | finite (dropped samples) | time | rel. RMSE | mean rel. diff. | mean ratio | vs single-scatter ref. | ref. noise | verdict |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} ({}) | {:.3} s | {} | {} | {:.3} | {} | {} | {} |\n",
            r.scene,
            r.method,
            if r.finite { "yes" } else { "**no**" },
            r.invalid_samples,
            r.seconds,
            pct(r.relative_rmse),
            pct(r.mean_relative_difference),
            r.mean_ratio,
            r.vs_single_scatter.map(pct).unwrap_or_else(|| "—".into()),
            pct(r.reference_noise),
            r.verdict
        ));
    }
    s
}
