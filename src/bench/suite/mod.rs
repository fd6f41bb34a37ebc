//! `fumee bench suite`: every fumee method and Cycles 5.0 (without and with its OIDN
//! denoiser) on a fixed set of scene families, each measured against a path-traced
//! reference made in the same run.
//!
//! For each family ([`families::families`]) the scene is written into
//! `OUT/scenes/FAMILY/`, then:
//!
//! - a reference: fumee's path tracer as two independent halves A and B; the reference
//!   is (A + B)/2 and its own relative RMSE is `relrmse(A, B)/2`, removed in quadrature
//!   from every error (`sqrt(max(0, e² − n²))`, as `fumee sweep` does);
//! - a no-smoke background (the same scene without its volumes, path traced), which
//!   defines the **smoke pixels** ([`smoke_mask`]);
//! - every method over an spp ladder at its default settings ([`Ladders`]): `path`,
//!   `path_oidn` (the path tracer denoised by fumee's OIDN, `render.denoise`; reported
//!   unavailable without the library), `single`, `cached` (fumee; a method that refuses
//!   the scene is reported with its message), `cycles5` and `cycles5_oidn` (the sweep's Cycles 5.0 methods, looked up
//!   by name: reported unavailable when this build has no such method or the method
//!   finds no bpy, with its message).
//!
//! Per render ([`Errors`]): the relative RMSE per pixel, the relative RMSE of 4×4 block
//! means (blotches a denoiser leaves), the relative bias of the mean over the smoke
//! pixels, and the time: for fumee the scene's load plus the render (its cache built
//! included), for Cycles the whole Blender process (start-up, scene load, render).
//!
//! Outputs: `suite.csv` (a row per render), `chart_FAMILY.png/.svg` (error against time,
//! log-log, `fumee sweep`'s chart) and `suite.md` (per family the equal-error speed
//! ratios at the errors Cycles + OIDN reaches at 16, 64 and 256 spp, [`table`]).

pub mod families;
pub mod table;

use super::BenchError;
use crate::film::{Image, Metrics, compare, luminance};
use crate::scene::Scene;
use crate::sweep::{
    MethodInfo, RenderContext, Row, Setting, SweepMethod, SweepReport, average, chart,
    path_reference_halves, registry,
};
use families::Family;
use glam::Vec3;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use table::{Curve, EqualError, TARGET_SPP, efficiency, equal_error, ratio};

/// How long the suite runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Scale {
    /// Each family in well under a minute (Cycles excepted).
    Quick,
    /// Twice the image edge, twice the reference, longer ladders: minutes per family.
    Full,
}

impl Scale {
    fn name(self) -> &'static str {
        match self {
            Scale::Quick => "quick",
            Scale::Full => "full",
        }
    }
}

/// Options of `fumee bench suite`.
#[derive(Clone, Debug, clap::Args)]
pub struct SuiteBench {
    /// Families to run, comma separated (default: all: a,b1,b2,c,d,e,f,g,h).
    #[arg(long, value_delimiter = ',')]
    pub families: Vec<String>,
    /// Output folder (suite.csv, suite.md, chart_FAMILY.png/.svg, scenes/).
    #[arg(long, default_value = "suite")]
    pub out: PathBuf,
    /// quick: small images and short ladders; full: twice the image edge, longer ladders.
    #[arg(long, value_enum, default_value_t = Scale::Quick)]
    pub scale: Scale,
    /// Worker threads of fumee's renders (default: all cores; Cycles uses its own).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// The spp ladders of a scale.
#[derive(Clone, Debug)]
pub struct Ladders {
    pub path: Vec<u32>,
    /// The denoised path tracer: a biased method, so its curve is not extrapolated and
    /// its ladder goes four times further than the path tracer's.
    pub path_oidn: Vec<u32>,
    pub single: Vec<u32>,
    pub cached: Vec<u32>,
    pub cycles: Vec<u32>,
}

impl Ladders {
    pub fn of(scale: Scale) -> Self {
        match scale {
            Scale::Quick => Self {
                path: crate::sweep::methods::doubling(64),
                path_oidn: vec![1, 4, 16, 64, 256],
                single: vec![1, 4],
                cached: vec![4, 16],
                cycles: vec![4, 16, 64],
            },
            Scale::Full => Self {
                path: crate::sweep::methods::doubling(256),
                path_oidn: vec![1, 4, 16, 64, 256, 1024],
                single: vec![1, 4, 16],
                cached: vec![4, 16, 64],
                cycles: vec![1, 4, 16, 64, 256],
            },
        }
    }

    /// The ladder of a method of the suite.
    fn of_method(&self, name: &str) -> &[u32] {
        match name {
            "path" => &self.path,
            "path_oidn" => &self.path_oidn,
            "single" => &self.single,
            "cached" => &self.cached,
            _ => &self.cycles,
        }
    }
}

/// fumee's methods, then Cycles 5.0's, in chart order.
pub const FUMEE_METHODS: [&str; 4] = ["path", "path_oidn", "single", "cached"];
pub const CYCLES_METHODS: [&str; 2] = ["cycles5", "cycles5_oidn"];

/// The image size of a family at a scale.
pub fn resolution(f: &Family, scale: Scale) -> (u32, u32) {
    let (w, h) = f.quick_resolution;
    match scale {
        Scale::Quick => (w, h),
        Scale::Full => (2 * w, 2 * h),
    }
}

/// The reference spp of a family at a scale.
pub fn reference_spp(f: &Family, scale: Scale) -> u32 {
    f.reference_spp[match scale {
        Scale::Quick => 0,
        Scale::Full => 1,
    }]
}

/// Edge of the blocks whose means the block error compares, pixels.
pub const BLOCK: usize = 4;

pub use crate::film::block_means;

/// Relative threshold of [`smoke_mask`].
pub const SMOKE_THRESHOLD: f64 = 0.02;

/// The smoke pixels: those whose reference differs from the no-smoke background, i.e.
/// `|L̄_r − L̄_b| > 0.02 · max(L̄_r, L̄_b)` with `L̄` the luminance averaged over the pixel's
/// 3 × 3 neighbourhood (which keeps the two images' own noise from deciding), `r` the
/// reference and `b` the background.
pub fn smoke_mask(reference: &Image, background: &Image) -> Vec<bool> {
    let smooth = |img: &Image| -> Vec<f64> {
        let (w, h) = (img.width as i64, img.height as i64);
        let lum: Vec<f64> = img.pixels.iter().map(|&p| luminance(p) as f64).collect();
        let mut out = vec![0.0; lum.len()];
        for y in 0..h {
            for x in 0..w {
                let (mut s, mut n) = (0.0, 0.0);
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (xx, yy) = (x + dx, y + dy);
                        if xx >= 0 && yy >= 0 && xx < w && yy < h {
                            s += lum[(yy * w + xx) as usize];
                            n += 1.0;
                        }
                    }
                }
                out[(y * w + x) as usize] = s / n;
            }
        }
        out
    };
    let (r, b) = (smooth(reference), smooth(background));
    r.iter()
        .zip(&b)
        .map(|(&r, &b)| (r - b).abs() > SMOKE_THRESHOLD * r.max(b))
        .collect()
}

/// Relative bias of the mean over the smoke pixels `S`:
/// `Σ_{p∈S} (L_t(p) − L_r(p)) / Σ_{p∈S} L_r(p)` (0 without smoke pixels).
pub fn smoke_bias(test: &Image, reference: &Image, mask: &[bool]) -> f64 {
    let (mut d, mut s) = (0.0f64, 0.0f64);
    for ((t, r), &m) in test.pixels.iter().zip(&reference.pixels).zip(mask) {
        if m {
            let lr = luminance(*r) as f64;
            d += luminance(*t) as f64 - lr;
            s += lr;
        }
    }
    if s > 0.0 { d / s } else { 0.0 }
}

/// The optical depth `∫σ_t dt` along the camera's central ray (position → look-at
/// point) through every medium, from its grids (midpoint rule at 4 points per voxel
/// over each medium's world bounds); grey (the mean of the RGB channels).
pub fn central_optical_depth(scene: &Scene) -> f64 {
    let o = scene.camera.position;
    let d = (scene.camera.look_at - o).normalize();
    let mut tau = 0.0;
    for m in &scene.media {
        let Some((lo, hi)) = m.world_bounds() else {
            continue;
        };
        let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
        for k in 0..3 {
            let inv = 1.0 / d[k];
            let (a, b) = ((lo[k] - o[k]) * inv, (hi[k] - o[k]) * inv);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        if t0 < t1 {
            let od: Vec3 = m.optical_depth(o, d, t0, t1, 4.0);
            tau += ((od.x + od.y + od.z) / 3.0) as f64;
        }
    }
    tau
}

/// The errors of one render against the reference.
#[derive(Clone, Debug)]
pub struct Errors {
    pub metrics: Metrics,
    /// Relative RMSE per pixel with the reference's noise removed in quadrature.
    pub pixel: f64,
    /// Relative RMSE of 4×4 block means, the reference's block noise removed.
    pub block: f64,
    pub block_raw: f64,
    /// [`smoke_bias`].
    pub bias: f64,
}

/// The reference of a family and what is measured against it.
pub struct Reference {
    pub image: Image,
    pub blocks: Image,
    /// `relrmse(A, B)/2` per pixel and of the block means.
    pub noise: f64,
    pub block_noise: f64,
    pub mask: Vec<bool>,
    pub spp: u32,
    pub seconds: f64,
}

/// An error `e` with a reference's own noise `n` removed in quadrature:
/// `sqrt(max(0, e² − n²))`.
pub fn quadrature(e: f64, n: f64) -> f64 {
    (e * e - n * n).max(0.0).sqrt()
}

impl Reference {
    /// The errors of `img`; `Err` when it cannot be compared (size, non-finite pixels).
    pub fn errors(&self, img: &Image) -> Result<Errors, String> {
        let metrics = compare(img, &self.image, None).map_err(|e| e.to_string())?;
        let b = compare(&block_means(img, BLOCK), &self.blocks, None).map_err(|e| e.to_string())?;
        Ok(Errors {
            pixel: quadrature(metrics.relative_rmse, self.noise),
            block: quadrature(b.relative_rmse, self.block_noise),
            block_raw: b.relative_rmse,
            bias: smoke_bias(img, &self.image, &self.mask),
            metrics,
        })
    }
}

/// One render of the suite.
#[derive(Clone, Debug)]
pub struct SuiteRow {
    pub family: String,
    pub method: String,
    pub spp: u32,
    /// Whole time: fumee's scene load + render, or Cycles' whole process.
    pub seconds: f64,
    /// The render alone (Cycles: the same as `seconds`).
    pub render_seconds: f64,
    pub errors: Errors,
}

/// What became of a method on a family.
#[derive(Clone, Debug)]
pub enum MethodStatus {
    Measured,
    /// The method refused the scene (its message).
    Refused(String),
    /// Not here: no such method in this build, or no bpy.
    Unavailable(String),
    /// Its render failed at a rung (the message); the rungs before it are kept.
    Failed(String),
}

/// One family's results.
pub struct FamilyResult {
    pub name: String,
    pub what: String,
    pub scene: PathBuf,
    pub resolution: (u32, u32),
    pub reference_spp: u32,
    pub reference_seconds: f64,
    pub reference_noise: f64,
    pub reference_block_noise: f64,
    pub smoke_pixels: f64,
    pub optical_depth: f64,
    pub load_seconds: f64,
    pub rows: Vec<SuiteRow>,
    pub status: Vec<(String, MethodStatus)>,
}

fn say(msg: &str) {
    eprintln!("suite: {msg}");
}

/// Looks up a method of the sweep's registry by name.
fn lookup(name: &str) -> Option<Box<dyn SweepMethod>> {
    registry().into_iter().find(|m| m.name() == name)
}

/// Runs one family; the scene is written into `dir`.
pub fn run_family(
    f: &Family,
    scale: Scale,
    threads: Option<usize>,
    dir: &Path,
) -> Result<FamilyResult, BenchError> {
    let res = resolution(f, scale);
    let path = f.write(dir, res)?;
    let t = Instant::now();
    let mut scene = Scene::load(&path)?;
    let load_seconds = t.elapsed().as_secs_f64();
    for w in &scene.warnings {
        eprintln!("warning: {}: {w}", path.display());
    }
    scene.settings.threads = threads;
    let optical_depth = central_optical_depth(&scene);
    let ref_spp = reference_spp(f, scale);
    say(&format!(
        "{}: {} ({}x{}), optical depth along the central ray {optical_depth:.2}; reference: path tracer {ref_spp} spp as two halves…",
        f.name, f.what, res.0, res.1
    ));
    let render_err = |e: crate::sweep::SweepError| BenchError::Input(format!("{}: {e}", f.name));
    let (a, b, reference_seconds) =
        path_reference_halves(&mut scene, ref_spp, |_| {}).map_err(render_err)?;
    let pixel_noise = compare(&a, &b, None)
        .map(|m| m.relative_rmse)
        .map_err(|e| BenchError::Input(format!("{}: reference: {e}", f.name)))?;
    let block_noise = compare(&block_means(&a, BLOCK), &block_means(&b, BLOCK), None)
        .map(|m| m.relative_rmse)
        .map_err(|e| BenchError::Input(format!("{}: reference: {e}", f.name)))?;
    let image = average(&a, &b);
    if image.mean().iter().all(|&v| v == 0.0) {
        return Err(BenchError::Input(format!(
            "{}: the reference is black: nothing to measure relative errors against",
            f.name
        )));
    }
    // The no-smoke background, path traced at a quarter of the reference's spp.
    let media = std::mem::take(&mut scene.media);
    let mut ctx = RenderContext {
        scene: &mut scene,
        scene_path: path.clone(),
        work_dir: dir.join("work"),
        resolution_overridden: false,
    };
    let background = ctx
        .render_fumee(
            crate::scene::Method::Path,
            (ref_spp / 4).max(16),
            3_000_017,
            |_| {},
        )
        .map_err(render_err)?;
    ctx.scene.media = media;
    let mask = smoke_mask(&image, &background.image);
    let smoke_pixels = mask.iter().filter(|&&m| m).count() as f64 / mask.len().max(1) as f64;
    let reference = Reference {
        blocks: block_means(&image, BLOCK),
        image,
        noise: pixel_noise / 2.0,
        block_noise: block_noise / 2.0,
        mask,
        spp: 2 * (ref_spp / 2).max(1),
        seconds: reference_seconds,
    };
    say(&format!(
        "{}: reference {} spp in {:.1} s, its own relative RMSE {:.2} % per pixel, {:.2} % on {BLOCK}×{BLOCK} blocks; smoke pixels {:.0} %",
        f.name,
        reference.spp,
        reference.seconds,
        100.0 * reference.noise,
        100.0 * reference.block_noise,
        100.0 * smoke_pixels
    ));
    std::fs::create_dir_all(&ctx.work_dir).map_err(|e| {
        BenchError::Input(format!("{}: cannot create: {e}", ctx.work_dir.display()))
    })?;
    let ladders = Ladders::of(scale);
    let mut rows = Vec::new();
    let mut status = Vec::new();
    for (mi, &name) in FUMEE_METHODS.iter().chain(&CYCLES_METHODS).enumerate() {
        let is_cycles = CYCLES_METHODS.contains(&name);
        let Some(m) = lookup(name) else {
            let why = "this build's sweep registry has no such method".to_string();
            say(&format!("{}: {name} unavailable: {why}", f.name));
            status.push((name.to_string(), MethodStatus::Unavailable(why)));
            continue;
        };
        if let Some(why) = m.unavailable(&ctx) {
            say(&format!(
                "{}: {name} {}: {why}",
                f.name,
                if is_cycles || name == "path_oidn" {
                    "unavailable"
                } else {
                    "refused"
                }
            ));
            status.push((
                name.to_string(),
                if is_cycles || name == "path_oidn" {
                    MethodStatus::Unavailable(why)
                } else {
                    MethodStatus::Refused(why)
                },
            ));
            continue;
        }
        let mut st = MethodStatus::Measured;
        for (i, &spp) in ladders.of_method(name).iter().enumerate() {
            let seed = 17 + 7919 * i as u64 + 104_729 * mi as u64;
            let r = match m.render(&mut ctx, &Setting::new(spp), seed) {
                Ok(r) => r,
                Err(e) => {
                    say(&format!("{}: {name} spp={spp} failed: {e}", f.name));
                    st = MethodStatus::Failed(format!("spp={spp}: {e}"));
                    break;
                }
            };
            let errors = match reference.errors(&r.image) {
                Ok(e) => e,
                Err(e) => {
                    say(&format!("{}: {name} spp={spp}: {e}", f.name));
                    st = MethodStatus::Failed(format!("spp={spp}: {e}"));
                    break;
                }
            };
            let seconds = if is_cycles {
                r.seconds
            } else {
                load_seconds + r.seconds
            };
            say(&format!(
                "{}: {name:<12} spp={spp:<4} {seconds:>8.2} s  relative RMSE {:>7.3} % ({:.3} % without the reference's noise), 4×4 blocks {:.3} %, smoke bias {:+.2} %",
                f.name,
                100.0 * errors.metrics.relative_rmse,
                100.0 * errors.pixel,
                100.0 * errors.block,
                100.0 * errors.bias
            ));
            rows.push(SuiteRow {
                family: f.name.to_string(),
                method: name.to_string(),
                spp,
                seconds,
                render_seconds: r.seconds,
                errors,
            });
        }
        status.push((name.to_string(), st));
    }
    let _ = std::fs::remove_dir_all(&ctx.work_dir);
    Ok(FamilyResult {
        name: f.name.to_string(),
        what: f.what.to_string(),
        scene: path,
        resolution: res,
        reference_spp: reference.spp,
        reference_seconds: reference.seconds,
        reference_noise: reference.noise,
        reference_block_noise: reference.block_noise,
        smoke_pixels,
        optical_depth,
        load_seconds,
        rows,
        status,
    })
}

/// Which error a table or curve uses (each without the reference's noise).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    /// Relative RMSE per pixel.
    Pixel,
    /// Relative RMSE of 4×4 block means.
    Block,
}

impl Metric {
    fn of(self, e: &Errors) -> f64 {
        match self {
            Metric::Pixel => e.pixel,
            Metric::Block => e.block,
        }
    }
}

/// The curve of `method`: (seconds, error without the reference's noise).
fn curve_of(r: &FamilyResult, method: &str, metric: Metric) -> Curve {
    Curve {
        name: method.to_string(),
        points: r
            .rows
            .iter()
            .filter(|x| x.method == method)
            .map(|x| (x.seconds.max(1e-6), metric.of(&x.errors).max(1e-9)))
            .collect(),
        // Only fumee's path tracer is unbiased without a start-up cost.
        extrapolates: method == "path",
    }
}

/// The family's equal-error rows in `metric` (empty without Cycles 5.0 + OIDN rows).
pub fn family_table(r: &FamilyResult, metric: Metric) -> Vec<EqualError> {
    let oidn: Vec<(u32, f64, f64)> = r
        .rows
        .iter()
        .filter(|x| x.method == "cycles5_oidn")
        .map(|x| (x.spp, x.seconds, metric.of(&x.errors)))
        .collect();
    let cycles = curve_of(r, "cycles5", metric);
    let fumee: Vec<Curve> = FUMEE_METHODS
        .iter()
        .map(|m| curve_of(r, m, metric))
        .filter(|c| !c.points.is_empty())
        .collect();
    equal_error(
        &oidn,
        (!cycles.points.is_empty()).then_some(&cycles),
        &fumee,
        "path",
    )
}

/// Writes the family's chart (`chart_NAME.png`, `.svg`) with `fumee sweep`'s chart:
/// per-pixel error without the reference's noise against time, dashed lines at the
/// Cycles 5.0 + OIDN targets (10, 5, 2 % without them).
fn write_chart(r: &FamilyResult, out: &Path) -> Result<Vec<PathBuf>, BenchError> {
    let mut methods = Vec::new();
    let mut rows = Vec::new();
    for name in FUMEE_METHODS.iter().chain(&CYCLES_METHODS) {
        let mine: Vec<&SuiteRow> = r.rows.iter().filter(|x| x.method == *name).collect();
        if mine.is_empty() {
            continue;
        }
        methods.push(MethodInfo {
            name: name.to_string(),
            unbiased: *name == "path" || *name == "cycles5",
            extrapolates: *name == "path",
        });
        rows.extend(mine.into_iter().map(|x| Row {
            method: x.method.clone(),
            setting: format!("spp={}", x.spp),
            spp: x.spp,
            seconds: x.seconds,
            metrics: x.errors.metrics,
            corrected: x.errors.pixel,
        }));
    }
    let mut targets: Vec<f64> = family_table(r, Metric::Pixel)
        .iter()
        .map(|e| e.error)
        .collect();
    if targets.is_empty() {
        targets = vec![0.1, 0.05, 0.02];
    }
    let report = SweepReport {
        rows,
        skipped: Vec::new(),
        reference_note: String::new(),
        reference_noise: r.reference_noise,
        methods,
        readings: Vec::new(),
        written: Vec::new(),
    };
    let png = out.join(format!("chart_{}.png", r.name));
    let svg = out.join(format!("chart_{}.svg", r.name));
    let title = format!(
        "suite {}: {} ({}x{})",
        r.name,
        r.what.split(" (").next().unwrap_or(&r.what),
        r.resolution.0,
        r.resolution.1
    );
    if let Some(w) = chart::write_charts(&report, &title, &targets, &png, &svg)
        .map_err(|e| BenchError::Input(e.to_string()))?
    {
        eprintln!("warning: {w}");
    }
    Ok(vec![png, svg])
}

/// The rows as CSV.
pub fn to_csv(results: &[FamilyResult]) -> String {
    let mut s = String::from(
        "family,method,setting,spp,seconds,render_seconds,relative_rmse,relative_rmse_minus_reference_noise,block4_relative_rmse,block4_relative_rmse_minus_reference_noise,smoke_bias,mean_ratio,reference_noise,reference_block4_noise\n",
    );
    for r in results {
        for x in &r.rows {
            let _ = writeln!(
                s,
                "{},{},spp={},{},{:.6},{:.6},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6},{:.6e},{:.6e}",
                x.family,
                x.method,
                x.spp,
                x.spp,
                x.seconds,
                x.render_seconds,
                x.errors.metrics.relative_rmse,
                x.errors.pixel,
                x.errors.block_raw,
                x.errors.block,
                x.errors.bias,
                x.errors.metrics.mean_ratio,
                r.reference_noise,
                r.reference_block_noise
            );
        }
    }
    s
}

fn pct(e: f64) -> String {
    if e >= 0.1 {
        format!("{:.1} %", 100.0 * e)
    } else {
        format!("{:.2} %", 100.0 * e)
    }
}

fn secs(t: f64) -> String {
    if t >= 100.0 {
        format!("{t:.0} s")
    } else if t >= 10.0 {
        format!("{t:.1} s")
    } else {
        format!("{t:.2} s")
    }
}

fn reach_text(r: Option<table::Reach>) -> String {
    match r {
        Some(r) if r.extrapolated => format!("≈{} (extrapolated)", secs(r.seconds)),
        Some(r) => secs(r.seconds),
        None => "not reached".into(),
    }
}

fn best_text(e: &EqualError) -> String {
    e.best.as_ref().map_or_else(
        || "not reached".into(),
        |(n, r)| format!("{n} {}", reach_text(Some(*r))),
    )
}

fn ratio_text(x: Option<f64>) -> String {
    x.map_or_else(|| "—".into(), |v| format!("{v:.2}×"))
}

/// The command line that reproduces `opts`.
pub fn command_line(opts: &SuiteBench, families: &[&Family]) -> String {
    let mut s = format!(
        "fumee bench suite --scale {} --families {} --out {}",
        opts.scale.name(),
        families
            .iter()
            .map(|f| f.name)
            .collect::<Vec<_>>()
            .join(","),
        opts.out.display()
    );
    if let Some(t) = opts.threads {
        let _ = write!(s, " --threads {t}");
    }
    s
}

/// `suite.md`: per family its settings, the methods' status, the equal-error table and
/// every render.
pub fn to_markdown(results: &[FamilyResult], opts: &SuiteBench, command: &str) -> String {
    let l = Ladders::of(opts.scale);
    let mut s = format!(
        "Produced by `{command}` ({} threads for fumee).\n\n\
         Ladders (spp): path {:?}, path_oidn {:?} (the path tracer denoised by fumee's OIDN, features and filter timed), single {:?} (step 1 voxel), cached {:?} (default preset), Cycles 5.0 and Cycles 5.0 + OIDN {:?}. \
         Times: fumee = scene load + render (cache built included); Cycles = the whole Blender process. \
         Errors are relative RMSE against the family's path-traced reference with its own noise removed in quadrature; \
         blocks = relative RMSE of 4×4 block means; smoke bias = relative bias of the mean over the pixels whose reference differs from the no-smoke background by more than 2 %. \
         Speed ratio = the other renderer's time to the error ÷ fumee's (> 1: fumee is faster), by log-log interpolation of each error-against-time curve \
         (the path tracer's extrapolated ∝ 1/√t beyond its last rung, marked ≈).\n",
        opts.threads.map_or_else(
            || rayon::current_num_threads().to_string(),
            |t| t.to_string()
        ),
        l.path,
        l.path_oidn,
        l.single,
        l.cached,
        l.cycles
    );
    for r in results {
        let _ = write!(
            s,
            "\n## {}: {}\n\n{}×{} pixels; reference: path tracer {} spp in {}, its own relative RMSE {} per pixel, {} on 4×4 blocks; smoke pixels {:.0} %; optical depth along the central ray {:.1}; scene `{}`.\n\n",
            r.name,
            r.what,
            r.resolution.0,
            r.resolution.1,
            r.reference_spp,
            secs(r.reference_seconds),
            pct(r.reference_noise),
            pct(r.reference_block_noise),
            100.0 * r.smoke_pixels,
            r.optical_depth,
            r.scene.display()
        );
        for (m, st) in &r.status {
            match st {
                MethodStatus::Measured => {}
                MethodStatus::Refused(w) => {
                    let _ = writeln!(s, "- `{m}` refused the scene: {w}");
                }
                MethodStatus::Unavailable(w) => {
                    let _ = writeln!(s, "- `{m}` unavailable: {w}");
                }
                MethodStatus::Failed(w) => {
                    let _ = writeln!(s, "- `{m}` failed at {w}");
                }
            }
        }
        for metric in [Metric::Pixel, Metric::Block] {
            equal_error_table(&mut s, r, metric);
        }
        cached_table(&mut s, r);
        s.push_str("| method | spp | time | rel. RMSE | 4×4 blocks | smoke bias | mean ratio |\n|---|---|---|---|---|---|---|\n");
        for x in &r.rows {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {:+.2} % | {:.4} |",
                x.method,
                x.spp,
                secs(x.seconds),
                pct(x.errors.pixel),
                pct(x.errors.block),
                100.0 * x.errors.bias,
                x.errors.metrics.mean_ratio
            );
        }
    }
    s
}

/// Appends the family's equal-error table in `metric` (and, per pixel, the efficiency
/// ratio) to `s`.
fn equal_error_table(s: &mut String, r: &FamilyResult, metric: Metric) {
    let what = match metric {
        Metric::Pixel => "relative RMSE per pixel",
        Metric::Block => "relative RMSE of 4×4 block means",
    };
    let t = family_table(r, metric);
    if t.is_empty() {
        fumee_table(s, r, metric, what);
        return;
    }
    let _ = write!(
        s,
        "\nEqual error, {what}:\n\n| target: Cycles+OIDN at | error | Cycles+OIDN | Cycles | fumee path | fumee best | path vs Cycles | path vs Cycles+OIDN | best vs Cycles | best vs Cycles+OIDN |\n|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for e in &t {
        let (oidn, best) = (e.target(), e.best_reach());
        let _ = writeln!(
            s,
            "| {} spp | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            e.spp,
            pct(e.error),
            secs(e.target_seconds),
            reach_text(e.cycles),
            reach_text(e.path),
            best_text(e),
            ratio_text(ratio(e.cycles, e.path)),
            ratio_text(ratio(oidn, e.path)),
            ratio_text(ratio(e.cycles, best)),
            ratio_text(ratio(oidn, best)),
        );
    }
    s.push('\n');
    let path = curve_of(r, "path", metric);
    let cycles = curve_of(r, "cycles5", metric);
    if let (Some(p), Some(c)) = (efficiency(&path), efficiency(&cycles)) {
        let _ = writeln!(
            s,
            "Efficiency 1/(error²·time) at each one's largest spp, fumee path over Cycles 5.0 ({what}): {:.2}×.\n",
            p / c
        );
    }
}

/// The cached method at its own errors: per rung, per pixel and on 4×4 blocks, the time
/// fumee's path tracer and Cycles 5.0 (undenoised) need to reach the same error, and the
/// ratios. Cycles has a start-up cost, so it is not extrapolated: where its ladder ends
/// above the error, its last rung's time gives a lower bound (`> N×`).
fn cached_table(s: &mut String, r: &FamilyResult) {
    if !r.rows.iter().any(|x| x.method == "cached") {
        return;
    }
    s.push_str("\nThe cached method at its own errors (the time the others need to reach them):\n\n| cached rung | metric | error | cached | fumee path | Cycles 5.0 | path / cached | Cycles / cached |\n|---|---|---|---|---|---|---|---|\n");
    for metric in [Metric::Pixel, Metric::Block] {
        let path = curve_of(r, "path", metric);
        let cycles = curve_of(r, "cycles5", metric);
        for x in r.rows.iter().filter(|x| x.method == "cached") {
            let error = metric.of(&x.errors);
            let own = Some(table::Reach {
                seconds: x.seconds,
                extrapolated: false,
            });
            let p = table::reach(&path, error);
            let c = table::reach(&cycles, error);
            let cycles_ratio = match (c, cycles.points.last()) {
                (Some(_), _) => ratio_text(ratio(c, own)),
                (None, Some(&(t_last, _))) => format!("> {:.1}×", t_last / x.seconds),
                (None, None) => "—".to_string(),
            };
            let _ = writeln!(
                s,
                "| {} spp | {} | {} | {} | {} | {} | {} | {} |",
                x.spp,
                match metric {
                    Metric::Pixel => "per pixel",
                    Metric::Block => "4×4 blocks",
                },
                pct(error),
                secs(x.seconds),
                reach_text(p),
                reach_text(c),
                ratio_text(ratio(p, own)),
                cycles_ratio,
            );
        }
    }
    s.push('\n');
}

/// Without Cycles 5.0 + OIDN: fumee's methods at the errors its path tracer reaches at
/// 16, 64 and 256 spp.
fn fumee_table(s: &mut String, r: &FamilyResult, metric: Metric, what: &str) {
    let path_rungs: Vec<(u32, f64, f64)> = r
        .rows
        .iter()
        .filter(|x| x.method == "path")
        .map(|x| (x.spp, x.seconds, metric.of(&x.errors)))
        .collect();
    let fumee: Vec<Curve> = FUMEE_METHODS
        .iter()
        .map(|m| curve_of(r, m, metric))
        .filter(|c| !c.points.is_empty())
        .collect();
    let t = equal_error(&path_rungs, None, &fumee, "path");
    if t.is_empty() {
        return;
    }
    let _ = write!(
        s,
        "\nNo Cycles 5.0 + OIDN here: fumee's methods at the errors its path tracer reaches at {TARGET_SPP:?} spp, {what}:\n\n| target: path at | error | path | fumee best | best vs path |\n|---|---|---|---|---|\n"
    );
    for e in &t {
        let _ = writeln!(
            s,
            "| {} spp | {} | {} | {} | {} |",
            e.spp,
            pct(e.error),
            secs(e.target_seconds),
            best_text(e),
            ratio_text(ratio(e.target(), e.best_reach())),
        );
    }
    s.push('\n');
}

fn write_file(path: &Path, text: &str) -> Result<(), BenchError> {
    crate::film::write_atomic(path, |w| {
        w.write_all(text.as_bytes())
            .map_err(|e| crate::film::FilmError::io(path, "write", e))
    })
    .map_err(|e| BenchError::Input(e.to_string()))
}

/// The families `names` asks for (all when empty), or the message naming an unknown one.
pub fn select(names: &[String]) -> Result<Vec<Family>, BenchError> {
    let all = families::families();
    for n in names {
        if !all.iter().any(|f| f.name == n) {
            return Err(BenchError::Input(format!(
                "--families: unknown family '{n}' (known: {})",
                all.iter().map(|f| f.name).collect::<Vec<_>>().join(", ")
            )));
        }
    }
    Ok(all
        .into_iter()
        .filter(|f| names.is_empty() || names.iter().any(|n| n == f.name))
        .collect())
}

/// `fumee bench suite`: see the module documentation.
pub fn suite(opts: &SuiteBench) -> Result<(), BenchError> {
    if opts.threads == Some(0) {
        return Err(BenchError::Input("--threads must be at least 1".into()));
    }
    let fams = select(&opts.families)?;
    std::fs::create_dir_all(&opts.out).map_err(|e| {
        BenchError::Input(format!(
            "{}: cannot create the folder: {e}",
            opts.out.display()
        ))
    })?;
    let refs: Vec<&Family> = fams.iter().collect();
    let command = command_line(opts, &refs);
    say(&command);
    let mut results = Vec::new();
    let mut charts = Vec::new();
    for f in &fams {
        let t = Instant::now();
        let r = run_family(
            f,
            opts.scale,
            opts.threads,
            &opts.out.join("scenes").join(f.name),
        )?;
        charts.extend(write_chart(&r, &opts.out)?);
        say(&format!(
            "{}: done in {:.1} s",
            f.name,
            t.elapsed().as_secs_f64()
        ));
        results.push(r);
    }
    let csv = opts.out.join("suite.csv");
    write_file(&csv, &to_csv(&results))?;
    let md = opts.out.join("suite.md");
    let text = to_markdown(&results, opts, &command);
    write_file(&md, &text)?;
    crate::outln!("{text}");
    for p in [csv, md].iter().chain(&charts) {
        crate::outln!("wrote {}", p.display());
    }
    Ok(())
}
