//! `fumee bench surface`: the thesis' table 2.1 for the surface cache (ARIC, MDIC, HMDIC,
//! and Hessian-based spacing with its occlusion-aware bound, "hessian", and its
//! radiometric one, "hessian-r") against the path tracer, at equal error, on two generated scenes:
//!
//! - **cornell**: a Cornell-like box written as glTF (white floor, ceiling and back wall,
//!   red and green side walls, a white box, a one-sided emissive ceiling panel, open
//!   front, no other light);
//! - **corridor**: the bundled Mantaflow frame (`volumes/fluid_data_0040.vdb`) inside a
//!   simple glTF room (floor, ceiling, three walls, a one-sided ceiling panel), rendered
//!   with `method = "cached"` (volume cache for the smoke, surface cache for the walls);
//!   the error is taken over the pixels whose reference transmittance is ≥ 0.9 (surfaces
//!   seen past little smoke, lit through it). The volume cache runs at its tight rung
//!   (zones of at most 0.25 mean free path and 4 voxels: the default 1 mfp is +6 % in
//!   this room's smoke) and every surface method's record rays take their first
//!   segment's smoke from it (`surface_smoke`); ARIC also reuses the cache in its record
//!   paths (`surface_reuse`: cache reuse while computing new records).
//!
//! **Error**: mean relative luminance difference `(1/|P|) Σ |L − L_ref|/L_ref`
//! ([`crate::film::Metrics`]) against a path-traced reference rendered as two independent
//! halves. The reference's own error is estimated as half the halves' difference (the
//! mean of two halves has 1/2 the noise of their difference) and removed in quadrature,
//! `e_net = sqrt(max(0, e² − e_ref²))` (an approximation for an L1 metric, stated).
//!
//! **Equal error**: the path tracer's net error follows `c/√spp` (c fitted on its ladder
//! 4, 16, 64 spp), so its time to reach e is `(c/e)² · seconds per spp`. Each cache method
//! runs a ladder of settings (more record paths and light samples; for MDIC/HMDIC also
//! more pixel samples, which carry their per-pixel direct light); its time and records at
//! an error e are interpolated log-log between the rungs that bracket e, "not reached"
//! when no rung gets below e. "aric-pd" is ARIC with `surface_pixel_direct = true`
//! (indirect-only records, direct light per pixel sample). Times are wall-clock seconds of
//! the whole render in this process (fill included). On a shared machine the load moves
//! during a run, so each cache rung is followed by a 64-spp path-traced render, and the
//! rung's time is reported (and compared) in the path tracer's seconds per spp measured
//! at the start: `t = t_raw · s_path / s_now` (the raw time is printed beside it).

use super::BenchError;
use super::room::write_scene;
use crate::film::{Image, compare};
use crate::scene::{Method, Scene};
use crate::sweep::average;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of `fumee bench surface`.
#[derive(Clone, Debug, clap::Args)]
pub struct SurfaceBench {
    /// Scenes, comma-separated: cornell, corridor (the Mantaflow frame in a glTF room).
    #[arg(long, value_delimiter = ',', default_value = "cornell,corridor")]
    pub scenes: Vec<String>,
    /// Image size WxH (default: 64x64 cornell, 64x48 corridor).
    #[arg(long, value_parser = crate::args::resolution_arg)]
    pub resolution: Option<(u32, u32)>,
    /// Samples per pixel of the path-traced reference (two halves).
    #[arg(long, default_value_t = 2048)]
    pub reference_spp: u32,
    /// Mean relative differences at which the methods are compared, comma-separated.
    #[arg(value_parser = crate::args::finite_f64, long, value_delimiter = ',', default_value = "0.05,0.02,0.01")]
    pub targets: Vec<f64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Climb only the first N rungs of every cache method's ladder (a quick look; the
    /// ladders have 9).
    #[arg(long, default_value_t = 9, value_parser = clap::value_parser!(u32).range(1..=9))]
    pub rungs: u32,
    /// Keep the scenes and write every image (EXR) into this folder.
    #[arg(long, value_name = "DIR")]
    pub keep: Option<PathBuf>,
}

impl Default for SurfaceBench {
    fn default() -> Self {
        Self {
            scenes: vec!["cornell".into(), "corridor".into()],
            resolution: None,
            reference_spp: 2048,
            targets: vec![0.05, 0.02, 0.01],
            threads: None,
            rungs: 9,
            keep: None,
        }
    }
}

/// One measured render.
#[derive(Clone, Debug)]
struct Rung {
    setting: String,
    records: usize,
    seconds: f64,
    /// Net mean relative difference.
    error: f64,
}

/// Seconds and records to reach `target`, log-log interpolated between the rungs that
/// bracket it (rungs in increasing cost); `None` when no rung reaches it.
fn at_error(rungs: &[Rung], target: f64) -> Option<(f64, f64)> {
    let first = rungs.iter().position(|r| r.error <= target)?;
    if first == 0 {
        let r = &rungs[0];
        return Some((r.seconds, r.records as f64));
    }
    let (a, b) = (&rungs[first - 1], &rungs[first]);
    let (la, lb) = (a.error.max(1e-9).ln(), b.error.max(1e-9).ln());
    let f = if (la - lb).abs() < 1e-12 {
        1.0
    } else {
        ((la - target.ln()) / (la - lb)).clamp(0.0, 1.0)
    };
    let lerp = |x: f64, y: f64| (x.max(1e-9).ln() * (1.0 - f) + y.max(1e-9).ln() * f).exp();
    Some((
        lerp(a.seconds, b.seconds),
        lerp(a.records as f64, b.records as f64),
    ))
}

/// One rung of a cache method's ladder.
struct LadderRung {
    label: String,
    directions: usize,
    light_samples: usize,
    /// `surface_threshold` (ρ).
    threshold: f32,
    /// `surface_max_radius` and `surface_min_radius`, fractions of the scene diagonal.
    max_radius: f32,
    min_radius: f32,
    spp: u32,
}

/// The ladder of one cache method. The finer rungs shorten the longest axis (0.1 → 0.03
/// of the diagonal: measured on the 128×128 box, the indirect part's equivalent sources,
/// V = 1, drift by ~10 % over 0.1 m near the walls, which the shortening test cannot see)
/// and render more pixel samples (edge anti-aliasing: the render pass of a cache costs one
/// camera ray and one interpolation per sample). Every cache method climbs the same nine
/// rungs of paths, radii and samples; ARIC's also lower ρ to 0.01 on the last three, and
/// the Hessian methods take the same column as their relative error ε. The
/// last three rungs lower the shortest axis to 0.002 of the diagonal (default 0.005, 2.8 cm in the
/// corridor room): near concave edges and under the panel the shortening wants shorter
/// axes than 0.005 allows (corridor room, 16384 + 8192 samples, seed 7: 1.14 % → 1.02 %
/// with the shorter axis alone, 0.99 % with ρ 0.01 too, at equal time).
fn ladder(method: &str) -> Vec<LadderRung> {
    const MIN_R: f32 = 0.005;
    // One budget for every cache method: the same nine rungs of hemisphere paths per
    // record, largest radius, smallest radius and camera samples. ARIC adds its light
    // samples and its threshold ρ (the other methods have no such parameter: MDIC's and
    // HMDIC's radius is the distance to the surfaces; ARIC-pd samples direct light per
    // pixel as they do).
    const BUDGET: [(usize, f32, f32, u32); 9] = [
        (256, 0.1, MIN_R, 16),
        (1024, 0.05, MIN_R, 16),
        (2048, 0.03, MIN_R, 64),
        (2048, 0.03, MIN_R, 256),
        (4096, 0.03, MIN_R, 256),
        (4096, 0.03, MIN_R, 1024),
        (8192, 0.03, 0.002, 1024),
        (16384, 0.03, 0.002, 1024),
        (32768, 0.03, 0.002, 1024),
    ];
    const ARIC_LIGHT: [(usize, f32); 9] = [
        (128, 0.05),
        (256, 0.03),
        (512, 0.02),
        (512, 0.02),
        (2048, 0.02),
        (2048, 0.02),
        (4096, 0.01),
        (8192, 0.01),
        (16384, 0.01),
    ];
    let rungs: Vec<(usize, usize, f32, f32, f32, u32)> = BUDGET
        .iter()
        .zip(ARIC_LIGHT)
        .map(|(&(d, r, r_min, spp), (l, t))| match method {
            "aric" => (d, l, t, r, r_min, spp),
            "aric-pd" => (d, 0, t, r, r_min, spp),
            // The Hessian's ε is a relative error threshold like ARIC's ρ: the same column.
            "hessian" | "hessian-r" => (d, 0, t, r, r_min, spp),
            _ => (d, 0, 0.05, r, r_min, spp),
        })
        .collect();
    rungs
        .iter()
        .map(|&(d, l, t, r, r_min, spp)| {
            let short = if r_min == MIN_R {
                String::new()
            } else {
                format!(" r {r_min}")
            };
            let label = if method == "aric" {
                format!("{d}+{l} light, ρ {t}, R {r}{short}, {spp} spp")
            } else if method == "aric-pd" {
                format!("{d} paths, ρ {t}, R {r}{short}, {spp} spp")
            } else if method.starts_with("hessian") {
                format!("{d} paths, ε {t}, R {r}{short}, {spp} spp")
            } else {
                format!("{d} paths, R {r}{short}, {spp} spp")
            };
            LadderRung {
                label,
                directions: d,
                light_samples: l,
                threshold: t,
                max_radius: r,
                min_radius: r_min,
                spp,
            }
        })
        .collect()
}

/// The labels of `method`'s ladder in `fumee bench surface` (paths, light samples,
/// threshold, radii and camera samples of each rung), cheapest first.
pub fn surface_ladder(method: &str) -> Vec<String> {
    ladder(method).into_iter().map(|r| r.label).collect()
}

/// Samples per pixel of the path-traced render timed after every cache rung, which
/// measures the machine's load at that moment.
const LOAD_PROBE_SPP: u32 = 64;

/// Samples in edge pixels (`[render] edge_spp`) for a cache rung of `spp`: 16 × spp,
/// at most 8192. A cache method's render pass costs one camera ray and one lookup per
/// sample, so its pixel error is the anti-aliasing of silhouettes, creases and the open
/// side's partly covered pixels (corridor room, ARIC 4096 + 2048 at 256 spp: 2.14 →
/// 1.64 % with 4096 samples in edge pixels, for 25–40 % more time).
fn edge_spp(spp: u32) -> u32 {
    (16 * spp).min(8192)
}

fn fmt_opt(v: Option<(f64, f64)>) -> (String, String) {
    match v {
        Some((s, r)) => (format!("{s:.2} s"), format!("{r:.0}")),
        None => ("not reached".into(), "–".into()),
    }
}

/// Runs the benchmark on one scene and prints its table.
fn bench_scene(which: &str, dir: &Path, opts: &SurfaceBench) -> Result<(), BenchError> {
    let res = opts.resolution.unwrap_or(match which {
        "corridor" => (64, 48),
        _ => (64, 64),
    });
    let (path, masked) = write_scene(dir, which, res)?;
    let mut scene = Scene::load(&path)?;
    scene.settings.threads = opts.threads;
    crate::outln!("scene {which}: {}x{} ({})", res.0, res.1, path.display());
    let half = (opts.reference_spp / 2).max(1);
    let run = |scene: &mut Scene, method: Method, spp: u32, seed: u64| {
        scene.settings.method = method;
        scene.settings.spp = spp;
        scene.settings.seed = seed;
        let t0 = Instant::now();
        let (img, stats) = crate::integrator::render(scene, false);
        (img, stats, t0.elapsed().as_secs_f64())
    };
    // With `keep`, the reference halves are written as `{which}_{w}x{h}_half{1,2}_{spp}.exr`
    // and read back by a later run with the same size and spp (a converged reference at
    // 1 % takes minutes).
    let half_image = |scene: &mut Scene, k: u64| {
        let file = opts
            .keep
            .as_ref()
            .map(|_| dir.join(format!("{which}_{}x{}_half{k}_{half}.exr", res.0, res.1)));
        if let Some(img) = file
            .as_ref()
            .and_then(|f| crate::film::read_exr(f).ok())
            .filter(|img| img.size() == (res.0 as usize, res.1 as usize))
        {
            return (img, 0.0);
        }
        let (img, _, t) = run(scene, Method::Path, half, k);
        if let Some(f) = &file
            && let Err(e) = crate::film::write_exr(f, &img, &[])
        {
            eprintln!("warning: {}: {e}", f.display());
        }
        (img, t)
    };
    let (h1, t1) = half_image(&mut scene, 1);
    let (h2, t2) = half_image(&mut scene, 2);
    let reference = average(&h1, &h2);
    let save = |img: &Image, name: &str| {
        if opts.keep.is_some() {
            let p = dir.join(format!("{which}_{name}.exr"));
            if let Err(e) = crate::film::write_exr(&p, img, &[]) {
                eprintln!("warning: {}: {e}", p.display());
            }
        }
    };
    save(&reference, "reference");
    let mask: Option<Vec<bool>> = masked.then(|| {
        h1.aov("transmittance")
            .map(|a| a.data.iter().map(|&t| t >= 0.9).collect())
            .unwrap_or_else(|| vec![true; h1.pixels.len()])
    });
    let mrd = |a: &Image, b: &Image| {
        compare(a, b, mask.as_deref())
            .map(|m| m.mean_relative_difference)
            .unwrap_or(f64::NAN)
    };
    let e_ref = 0.5 * mrd(&h1, &h2);
    let pixels = mask
        .as_ref()
        .map_or(reference.pixels.len(), |m| m.iter().filter(|&&v| v).count());
    crate::outln!(
        "  reference: path tracer 2 × {half} spp {}; its own mean relative difference ≈ {:.2} % (removed in quadrature); {pixels} pixels compared{}",
        if t1 + t2 > 0.0 {
            format!("in {:.1} s", t1 + t2)
        } else {
            "read from the --keep folder".into()
        },
        100.0 * e_ref,
        if masked {
            " (transmittance ≥ 0.9)"
        } else {
            ""
        }
    );
    let net = |e: f64| (e * e - e_ref * e_ref).max(0.0).sqrt();
    // Path tracer ladder and fit.
    let mut fit = Vec::new();
    let mut per_spp = Vec::new();
    let mut path_rungs = Vec::new();
    for spp in [4u32, 16, 64] {
        let (img, _, t) = run(&mut scene, Method::Path, spp, 10 + spp as u64);
        save(&img, &format!("path_{spp}"));
        let e = net(mrd(&img, &reference));
        fit.push(e * (spp as f64).sqrt());
        per_spp.push(t / spp as f64);
        path_rungs.push(Rung {
            setting: format!("{spp} spp"),
            records: 0,
            seconds: t,
            error: e,
        });
    }
    let c = fit.iter().sum::<f64>() / fit.len() as f64;
    let sec_per_spp = per_spp[1..].iter().sum::<f64>() / (per_spp.len() - 1) as f64;
    let path_time = |e: f64| (c / e).powi(2) * sec_per_spp;
    crate::outln!(
        "  path tracer: net error ≈ {c:.3}/√spp, {:.3} s per spp",
        sec_per_spp
    );
    crate::outln!(
        "  {:<9} {:<48} {:>8} {:>9} {:>9} {:>10}",
        "method",
        "setting",
        "records",
        "seconds",
        "(raw)",
        "error"
    );
    for r in &path_rungs {
        crate::outln!(
            "  {:<9} {:<48} {:>8} {:>9.2} {:>9.2} {:>9.2} %",
            "path",
            r.setting,
            "–",
            r.seconds,
            r.seconds,
            100.0 * r.error
        );
    }
    let mut all: Vec<(&str, Vec<Rung>)> = Vec::new();
    for method in ["aric", "mdic", "hmdic", "aric-pd", "hessian", "hessian-r"] {
        let mut rungs = Vec::new();
        for (rung, step) in ladder(method)
            .into_iter()
            .take(opts.rungs as usize)
            .enumerate()
        {
            let spp = step.spp;
            let c = &mut scene.settings.cache;
            c.surface_pixel_direct = method == "aric-pd";
            c.surface_reuse = method == "aric";
            c.surfaces = match method {
                "aric" | "aric-pd" => crate::scene::SurfaceMethod::Aric,
                "mdic" => crate::scene::SurfaceMethod::Mdic,
                "hmdic" => crate::scene::SurfaceMethod::Hmdic,
                _ => crate::scene::SurfaceMethod::Hessian,
            };
            c.surface_hessian = if method == "hessian-r" {
                crate::scene::HessianBound::Radiometric
            } else {
                crate::scene::HessianBound::Occlusion
            };
            c.surface_directions = step.directions;
            c.surface_light_samples = step.light_samples.max(1);
            c.surface_threshold = step.threshold;
            c.surface_max_radius = step.max_radius;
            c.surface_min_radius = step.min_radius;
            scene.settings.edge_spp = edge_spp(spp);
            let (img, stats, raw) = run(&mut scene, Method::Cached, spp, 3);
            scene.settings.edge_spp = 0;
            // The path tracer timed right after, under the same load: the rung's time in
            // the path tracer's reference seconds, `raw · sec_per_spp / per_spp_now`.
            let (_, _, tp) = run(&mut scene, Method::Path, LOAD_PROBE_SPP, 100 + rung as u64);
            let t = raw * sec_per_spp / (tp / LOAD_PROBE_SPP as f64).max(1e-12);
            let records = stats
                .cache
                .as_ref()
                .and_then(|c| c.surface.as_ref())
                .map_or(0, |s| s.records);
            save(&img, &format!("{method}_{rung}"));
            let e = net(mrd(&img, &reference));
            crate::outln!(
                "  {method:<9} {:<48} {records:>8} {t:>9.2} {raw:>9.2} {:>9.2} %",
                step.label,
                100.0 * e
            );
            rungs.push(Rung {
                setting: step.label,
                records,
                seconds: t,
                error: e,
            });
        }
        all.push((method, rungs));
    }
    // Equal-error table: at each target and at ARIC's best error.
    let aric_best = all[0]
        .1
        .iter()
        .map(|r| r.error)
        .fold(f64::INFINITY, f64::min);
    let mut targets = opts.targets.clone();
    targets.push(aric_best);
    crate::outln!(
        "  at equal error (table 2.1 style; path time from its fit, others interpolated):"
    );
    crate::outln!(
        "  {:>9}  {:>12}  {:>22}  {:>22}  {:>22}  {:>22}  {:>22}  {:>22}  {:>12}  {:>16}",
        "error",
        "path",
        "ARIC (records)",
        "MDIC (records)",
        "HMDIC (records)",
        "ARIC-pd (records)",
        "Hessian (records)",
        "Hessian-r (records)",
        "path / ARIC",
        "path / ARIC-pd"
    );
    for e in targets {
        let cells: Vec<(String, String)> =
            all.iter().map(|(_, r)| fmt_opt(at_error(r, e))).collect();
        let aric = at_error(&all[0].1, e);
        let speed = aric.map_or("–".into(), |(s, _)| format!("{:.2}x", path_time(e) / s));
        let speed_pd = at_error(&all[3].1, e)
            .map_or("–".into(), |(s, _)| format!("{:.2}x", path_time(e) / s));
        let label = if e == aric_best {
            format!("{:.2} %*", 100.0 * e)
        } else {
            format!("{:.2} %", 100.0 * e)
        };
        crate::outln!(
            "  {label:>9}  {:>10.2} s  {:>22}  {:>22}  {:>22}  {:>22}  {:>22}  {:>22}  {speed:>12}  {speed_pd:>16}",
            path_time(e),
            format!("{} ({})", cells[0].0, cells[0].1),
            format!("{} ({})", cells[1].0, cells[1].1),
            format!("{} ({})", cells[2].0, cells[2].1),
            format!("{} ({})", cells[3].0, cells[3].1),
            format!("{} ({})", cells[4].0, cells[4].1),
            format!("{} ({})", cells[5].0, cells[5].1),
        );
    }
    crate::outln!("  (* ARIC's lowest error on its ladder)");
    Ok(())
}

/// `fumee bench surface`: see the module documentation.
pub fn surface(opts: &SurfaceBench) -> Result<(), BenchError> {
    if opts.threads == Some(0)
        || opts.reference_spp < 64
        || opts.targets.iter().any(|t| !(t.is_finite() && *t > 0.0))
    {
        return Err(BenchError::Input(
            "--threads must be at least 1, --reference-spp at least 64, --targets positive".into(),
        ));
    }
    let dir = opts.keep.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("fumee-bench-surface-{}", std::process::id()))
    });
    std::fs::create_dir_all(&dir)
        .map_err(|e| BenchError::Input(format!("{}: {e}", dir.display())))?;
    let result = opts
        .scenes
        .iter()
        .try_for_each(|s| bench_scene(s, &dir, opts));
    if opts.keep.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    result
}
