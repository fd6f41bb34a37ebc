//! `fumee sweep`: speed against accuracy.
//!
//! Every method of [`methods::registry`] renders the scene over its ladder of quality
//! settings; each render's wall time and its error against a reference are written to
//! `sweep.csv` and charted (`sweep.png`, `sweep.svg`: relative RMSE against time, both
//! log), and the equal-error / equal-time readings are printed ([`readings`]).
//!
//! The reference is `--reference REF.exr`, or a path-traced render made on the spot as
//! two independent halves A and B of `reference_spp / 2` each: the reference is
//! (A + B)/2 and its own relative RMSE is estimated as `relrmse(A, B) / 2` (A − B has
//! twice the variance of a half, the average half the variance of a half). That noise
//! adds in quadrature to every measured error; the column
//! `relative_rmse_minus_reference_noise = sqrt(max(0, e² − n_ref²))` removes it, and the
//! chart and readings use it.
//!
//! [`stability`] is the suite of scenes built to break methods (`--suite stability`).

pub mod chart;
mod cli;
pub mod methods;
mod report;
pub mod stability;

use crate::film::{Image, Metrics, compare};
use crate::scene::{Camera, Scene};
pub use cli::{SweepArgs, command};
pub use methods::{LadderOptions, RenderContext, Rendered, Setting, SweepMethod, registry};
use report::*;
pub use report::{curve, time_to};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why a sweep failed. `Input` is bad input (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("{0}")]
    Input(String),
    #[error("{0}")]
    Output(String),
    #[error("{0}")]
    Render(String),
}

/// Options of `fumee sweep SCENE`.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    pub scene: PathBuf,
    pub reference: Option<PathBuf>,
    /// Method names (of [`methods::registry`]); empty: those in the default set.
    pub methods: Vec<String>,
    /// Time budget per method, seconds: a rung is skipped when the time spent plus the
    /// predicted time of the next rung exceeds it.
    pub budget_seconds: Option<f64>,
    pub out_dir: PathBuf,
    pub resolution: Option<(u32, u32)>,
    pub max_spp: u32,
    /// spp of the on-the-spot reference (default 16 × max_spp).
    pub reference_spp: Option<u32>,
    pub single_spp: u32,
    pub threads: Option<usize>,
    /// Relative-RMSE targets of the equal-error readings.
    pub targets: Vec<f64>,
    /// Progress on stderr.
    pub progress: bool,
}

impl Default for SweepOptions {
    fn default() -> Self {
        Self {
            scene: PathBuf::new(),
            reference: None,
            methods: Vec::new(),
            budget_seconds: None,
            out_dir: PathBuf::from("sweep"),
            resolution: None,
            max_spp: 256,
            reference_spp: None,
            single_spp: 4,
            threads: None,
            targets: vec![0.1, 0.05, 0.02],
            progress: true,
        }
    }
}

/// One measured render of the sweep.
#[derive(Clone, Debug)]
pub struct Row {
    pub method: String,
    pub setting: String,
    pub spp: u32,
    pub seconds: f64,
    pub metrics: Metrics,
    /// `relative_rmse` with the reference's own noise removed in quadrature.
    pub corrected: f64,
}

/// A measured method: its name, whether unbiased, whether its time may be extrapolated.
#[derive(Clone, Debug)]
pub struct MethodInfo {
    pub name: String,
    pub unbiased: bool,
    pub extrapolates: bool,
}

/// The result of a sweep.
#[derive(Clone, Debug)]
pub struct SweepReport {
    pub rows: Vec<Row>,
    /// Methods skipped, with why.
    pub skipped: Vec<(String, String)>,
    /// How the reference was made.
    pub reference_note: String,
    /// Estimated relative RMSE of the reference (0 when given as a file).
    pub reference_noise: f64,
    /// Methods in chart order that produced rows.
    pub methods: Vec<MethodInfo>,
    pub readings: Vec<String>,
    pub written: Vec<PathBuf>,
}

fn say(progress: bool, msg: &str) {
    if progress {
        eprintln!("{msg}");
    }
}

/// Checks the options and resolves the method list (bad input → `SweepError::Input`).
pub fn select_methods(names: &[String]) -> Result<Vec<Box<dyn SweepMethod>>, SweepError> {
    let all = registry();
    if names.is_empty() {
        return Ok(all.into_iter().filter(|m| m.in_default_set()).collect());
    }
    let known = methods::method_names();
    for n in names {
        if !known.contains(&n.as_str()) {
            return Err(SweepError::Input(format!(
                "--methods: unknown method '{n}' (known: {})",
                known.join(", ")
            )));
        }
    }
    Ok(all
        .into_iter()
        .filter(|m| names.iter().any(|n| n == m.name()))
        .collect())
}

/// Loads the scene with an optional resolution override.
pub fn load_scene(path: &Path, resolution: Option<(u32, u32)>) -> Result<Scene, SweepError> {
    if !path.is_file() {
        return Err(SweepError::Input(format!(
            "{}: no such file",
            path.display()
        )));
    }
    let mut scene = Scene::load(path).map_err(|e| SweepError::Input(e.to_string()))?;
    if let Some((w, h)) = resolution {
        let c = &scene.camera;
        scene.camera = Camera::new(
            c.position,
            c.look_at,
            c.up,
            c.fov.to_degrees(),
            w,
            h,
            c.filter,
        )
        .map_err(|e| SweepError::Input(e.to_string()))?;
    }
    Ok(scene)
}

/// Average of two images of one size.
pub fn average(a: &Image, b: &Image) -> Image {
    let mut out = a.clone();
    out.aovs.clear();
    for (o, q) in out.pixels.iter_mut().zip(&b.pixels) {
        for c in 0..3 {
            o[c] = 0.5 * (o[c] + q[c]);
        }
    }
    out
}

/// Whether every pixel of the image is finite.
pub fn all_finite(img: &Image) -> bool {
    img.pixels.iter().all(|p| p.iter().all(|v| v.is_finite()))
}

/// Two independent path-traced halves A and B of `spp / 2` samples each (seeds
/// 1000003 and 2000029); returns (A, B, seconds of both).
pub fn path_reference_halves(
    scene: &mut Scene,
    spp: u32,
    tweak: impl Fn(&mut crate::scene::RenderSettings),
) -> Result<(Image, Image, f64), SweepError> {
    let half = (spp / 2).max(1);
    let mut ctx = RenderContext {
        scene,
        scene_path: PathBuf::new(),
        work_dir: PathBuf::new(),
        resolution_overridden: false,
    };
    let a = ctx.render_fumee(crate::scene::Method::Path, half, 1_000_003, &tweak)?;
    let b = ctx.render_fumee(crate::scene::Method::Path, half, 2_000_029, &tweak)?;
    Ok((a.image, b.image, a.seconds + b.seconds))
}

/// A path-traced reference of `spp` as two halves ([`path_reference_halves`]); returns
/// (reference (A + B)/2, its relative RMSE `relrmse(A, B) / 2`, seconds).
pub fn path_reference(
    scene: &mut Scene,
    spp: u32,
    tweak: impl Fn(&mut crate::scene::RenderSettings),
) -> Result<(Image, f64, f64), SweepError> {
    let (a, b, seconds) = path_reference_halves(scene, spp, tweak)?;
    let m = compare(&a, &b, None).map_err(|e| SweepError::Render(e.to_string()))?;
    // relrmse(A,B) is relative to B's mean; the reference's mean is the same to noise.
    let noise = if m.relative_rmse.is_finite() {
        m.relative_rmse / 2.0
    } else {
        0.0
    };
    Ok((average(&a, &b), noise, seconds))
}

/// `fumee sweep SCENE`: see the module documentation.
pub fn run(opts: &SweepOptions) -> Result<SweepReport, SweepError> {
    let methods = select_methods(&opts.methods)?;
    if opts.max_spp == 0 || opts.max_spp > 1_000_000 {
        return Err(SweepError::Input(format!(
            "--max-spp must be in [1, 1000000] (got {})",
            opts.max_spp
        )));
    }
    if let Some(b) = opts.budget_seconds
        && !(b.is_finite() && b > 0.0)
    {
        return Err(SweepError::Input(format!(
            "--budget-seconds must be a positive number (got {b})"
        )));
    }
    let ref_spp = opts.reference_spp.unwrap_or(16 * opts.max_spp);
    if opts.reference.is_none() && ref_spp < 2 {
        return Err(SweepError::Input(
            "--reference-spp must be at least 2".into(),
        ));
    }
    let mut scene = load_scene(&opts.scene, opts.resolution)?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    scene.settings.threads = opts.threads;
    let given_reference = match &opts.reference {
        Some(p) => Some(crate::film::read_exr(p).map_err(|e| SweepError::Input(e.to_string()))?),
        None => None,
    };
    if let Some(r) = &given_reference
        && (r.width, r.height) != (scene.camera.width as usize, scene.camera.height as usize)
    {
        return Err(SweepError::Input(format!(
            "--reference {}: {}x{} but the scene renders {}x{}",
            opts.reference.as_ref().unwrap().display(),
            r.width,
            r.height,
            scene.camera.width,
            scene.camera.height
        )));
    }
    std::fs::create_dir_all(&opts.out_dir).map_err(|e| {
        SweepError::Output(format!(
            "{}: cannot create the folder: {e}",
            opts.out_dir.display()
        ))
    })?;
    let (w, h) = (scene.camera.width, scene.camera.height);
    say(
        opts.progress,
        &format!(
            "sweep: {} at {w}x{h}, methods {}",
            opts.scene.display(),
            methods
                .iter()
                .map(|m| m.name())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    );

    let (reference, reference_noise, reference_note) = match given_reference {
        Some(r) => (
            r,
            0.0,
            format!(
                "reference {} (given; its noise is unknown and not removed)",
                opts.reference.as_ref().unwrap().display()
            ),
        ),
        None => {
            say(
                opts.progress,
                &format!(
                    "sweep: reference: path tracer, {ref_spp} spp (two halves of {})…",
                    ref_spp / 2
                ),
            );
            let t = Instant::now();
            let (r, noise, _) = path_reference(&mut scene, ref_spp, |_| {})?;
            let note = format!(
                "reference: path tracer {} spp rendered on the spot in {:.1} s; its own relative RMSE ≈ {:.2} % (half the difference of two independent halves), removed in quadrature",
                2 * (ref_spp / 2),
                t.elapsed().as_secs_f64(),
                100.0 * noise
            );
            say(opts.progress, &format!("sweep: {note}"));
            (r, noise, note)
        }
    };
    let mean = reference.mean();
    if mean.iter().all(|&v| v == 0.0) {
        return Err(SweepError::Input(format!(
            "{}: the reference is black: nothing to measure relative errors against",
            opts.scene.display()
        )));
    }

    let ladder_opts = LadderOptions {
        max_spp: opts.max_spp,
        single_spp: opts.single_spp.max(1),
    };
    let work_dir = opts.out_dir.join("work");
    let mut ctx = RenderContext {
        scene: &mut scene,
        scene_path: opts.scene.clone(),
        work_dir: work_dir.clone(),
        resolution_overridden: opts.resolution.is_some(),
    };
    let mut rows = Vec::new();
    let mut skipped = Vec::new();
    let mut used = Vec::new();
    for m in &methods {
        if let Some(why) = m.unavailable(&ctx) {
            eprintln!("sweep: skipping {}: {why}", m.name());
            skipped.push((m.name().to_string(), why));
            continue;
        }
        if m.needs_work_dir() {
            std::fs::create_dir_all(&work_dir).map_err(|e| {
                SweepError::Output(format!("{}: cannot create: {e}", work_dir.display()))
            })?;
        }
        let ladder = m.ladder(&ladder_opts);
        let mut spent = 0.0;
        let mut last: Option<(f64, f64)> = None; // (seconds, work)
        let mut any = false;
        for (i, s) in ladder.iter().enumerate() {
            let work = s.spp as f64 / s.param("step_voxels").unwrap_or(1.0);
            if let (Some(b), Some((ls, lw))) = (opts.budget_seconds, last) {
                let predicted = ls * work / lw;
                if spent + predicted > b {
                    say(
                        opts.progress,
                        &format!(
                            "sweep: {} {}: skipped, predicted {:.1} s would exceed the budget ({:.1} of {b} s spent)",
                            m.name(),
                            s.label(),
                            predicted,
                            spent
                        ),
                    );
                    break;
                }
            }
            let seed = 17 + 7919 * i as u64;
            let r = match m.render(&mut ctx, s, seed) {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("sweep: {} {} failed: {e}", m.name(), s.label());
                    break;
                }
            };
            spent += r.seconds;
            last = Some((r.seconds.max(1e-6), work));
            let metrics = compare(&r.image, &reference, None)
                .map_err(|e| SweepError::Render(format!("{} {}: {e}", m.name(), s.label())))?;
            let corrected = (metrics.relative_rmse.powi(2) - reference_noise.powi(2))
                .max(0.0)
                .sqrt();
            say(
                opts.progress,
                &format!(
                    "sweep: {:<12} {:<24} {:>9.3} s  relative RMSE {:>7.3} % ({:.3} % without the reference's noise)  mean ratio {:.4}{}",
                    m.name(),
                    s.label(),
                    r.seconds,
                    100.0 * metrics.relative_rmse,
                    100.0 * corrected,
                    metrics.mean_ratio,
                    if all_finite(&r.image) {
                        ""
                    } else {
                        "  NOT FINITE"
                    }
                ),
            );
            rows.push(Row {
                method: m.name().to_string(),
                setting: s.label(),
                spp: s.spp,
                seconds: r.seconds,
                metrics,
                corrected,
            });
            any = true;
        }
        if any {
            used.push(MethodInfo {
                name: m.name().to_string(),
                unbiased: m.unbiased(),
                extrapolates: m.extrapolates(),
            });
        }
    }
    let _ = std::fs::remove_dir(&work_dir);
    let mut report = SweepReport {
        readings: readings(&rows, &used, &opts.targets),
        rows,
        skipped,
        reference_note,
        reference_noise,
        methods: used,
        written: Vec::new(),
    };
    let csv = opts.out_dir.join("sweep.csv");
    write_csv(&csv, &report.rows)?;
    report.written.push(csv);
    let title = format!(
        "{} ({w}x{h})",
        opts.scene
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    );
    let png = opts.out_dir.join("sweep.png");
    let svg = opts.out_dir.join("sweep.svg");
    if let Some(warning) = chart::write_charts(&report, &title, &opts.targets, &png, &svg)? {
        eprintln!("warning: {warning}");
    }
    report.written.push(png);
    report.written.push(svg);
    let txt = opts.out_dir.join("readings.txt");
    let mut text = format!("{}\n", report.reference_note);
    for l in &report.readings {
        text.push_str(l);
        text.push('\n');
    }
    methods::write_text(&txt, &text)?;
    report.written.push(txt);
    Ok(report)
}
