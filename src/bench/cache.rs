//! `fumee bench cache`: the volume cache against the path tracer at equal error, and
//! adaptive against spherical zones at equal settings.

use super::{BenchError, load_bench_scene, median, render_image, scene_or_bundled_frame};
use crate::film::{Image, compare};
use crate::scene::Method;
use crate::sweep::methods::CACHED_SPP;
use std::path::PathBuf;

/// Options of `fumee bench cache`.
#[derive(Clone, Debug, clap::Args)]
pub struct CacheBench {
    /// Scene file or .vdb (default: volumes/fluid_data_0040.vdb).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Image size WxH.
    #[arg(long, default_value = "128x96", value_parser = crate::args::resolution_arg)]
    pub resolution: (u32, u32),
    /// Samples per pixel of the path-traced reference.
    #[arg(long, default_value_t = 2048)]
    pub reference_spp: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Seeds of each cached rung in `fumee bench cache`.
const CACHE_SEEDS: [u64; 3] = [3, 4, 5];

/// `fumee bench cache`: the volume cache against the path tracer at equal error, and
/// adaptive against spherical zones at equal settings.
///
/// Errors are relative RMSE over smoke pixels (reference transmittance < 0.95), with the
/// reference's own noise removed in quadrature. The path tracer's error follows
/// `c/√spp` (fitted on 4, 16, 64, 256 spp), so its time to reach an error e is
/// `(c/e)² · seconds per spp`, its seconds per spp timed at 64 spp right after each of
/// the rung's cached renders (same load); the speed-up is that time over the cached
/// render's (medians over the seeds).
pub fn cache(opts: &CacheBench) -> Result<(), BenchError> {
    if opts.threads == Some(0) || opts.reference_spp < 64 {
        return Err(BenchError::Input(
            "--threads must be at least 1 and --reference-spp at least 64".into(),
        ));
    }
    let (width, height) = opts.resolution;
    let path = scene_or_bundled_frame(opts.scene.as_deref())?;
    let mut scene = load_bench_scene(&path)?;
    scene.camera = scene
        .camera
        .with_resolution(width, height)
        .map_err(|e| BenchError::Input(e.to_string()))?;
    scene.settings.threads = opts.threads;
    crate::outln!("bench cache: {} at {}x{}", path.display(), width, height);
    let (reference, t_ref) = render_image(&mut scene, Method::Path, opts.reference_spp, 1);
    let mask: Vec<bool> = reference
        .aov("transmittance")
        .map(|a| a.data.iter().map(|&t| t < 0.95).collect())
        .unwrap_or_else(|| vec![true; reference.pixels.len()]);
    crate::outln!(
        "  reference: path tracer {} spp in {t_ref:.1} s; {} smoke pixels",
        opts.reference_spp,
        mask.iter().filter(|&&m| m).count()
    );
    let err = |img: &Image| {
        compare(img, &reference, Some(&mask))
            .map(|m| m.relative_rmse)
            .unwrap_or(f64::NAN)
    };
    let mut fit = Vec::new();
    for spp in [4u32, 16, 64, 256] {
        let (img, t) = render_image(&mut scene, Method::Path, spp, 2);
        let e = err(&img);
        fit.push(e * (spp as f64).sqrt());
        crate::outln!(
            "  path {spp:>3} spp: relative RMSE {:.2} % in {t:.2} s",
            100.0 * e
        );
    }
    let c = fit.iter().sum::<f64>() / fit.len() as f64;
    let ref_noise = c / (opts.reference_spp as f64).sqrt();
    crate::outln!(
        "  path error ≈ {:.3}/√spp; the reference's own noise ≈ {:.2} %",
        c,
        100.0 * ref_noise
    );
    crate::outln!(
        "  zone       threshold  radius  opt.radius  records  seconds (fill)  rel.RMSE  (−ref noise)  path time to it  speed-up"
    );
    for zone in [
        crate::scene::ZoneShape::Adaptive,
        crate::scene::ZoneShape::Spherical,
    ] {
        for &(threshold, radius, optical) in &crate::sweep::methods::CACHED_RUNGS {
            scene.settings.cache.zone = zone;
            scene.settings.cache.threshold = threshold as f32;
            scene.settings.cache.max_radius_voxels = radius as f32;
            scene.settings.cache.max_optical_radius = optical as f32;
            scene.settings.method = Method::Cached;
            scene.settings.spp = CACHED_SPP;
            // The cache's error varies from seed to seed by a few tenths of a point (its
            // records are Monte Carlo estimates): RMS error over seeds. Each seed's cached
            // render is followed by a path-traced 64-spp render, so that both times are
            // taken under the same machine load; times are the medians of the seeds'.
            let (mut e2, mut fill, mut records) = (0.0, 0.0, 0usize);
            let (mut cached_t, mut path_t) = (Vec::new(), Vec::new());
            for &seed in &CACHE_SEEDS {
                scene.settings.method = Method::Cached;
                scene.settings.spp = CACHED_SPP;
                scene.settings.seed = seed;
                let (img, stats) = crate::integrator::render(&scene, false);
                e2 += err(&img).powi(2);
                cached_t.push(stats.seconds);
                fill += stats.cache.as_ref().map_or(0.0, |s| s.fill_seconds);
                records += stats.cache.as_ref().map_or(0, |s| s.records);
                let (_, t) = render_image(&mut scene, Method::Path, 64, 100 + seed);
                path_t.push(t / 64.0);
            }
            let n = CACHE_SEEDS.len() as f64;
            let e = (e2 / n).sqrt();
            let (fill, records) = (fill / n, records / CACHE_SEEDS.len());
            let seconds = median(&mut cached_t);
            let per_spp = median(&mut path_t);
            let e_net = (e * e - ref_noise * ref_noise).max(0.0).sqrt();
            let t_path = (c / e_net.max(1e-6)).powi(2) * per_spp;
            crate::outln!(
                "  {:<10} {threshold:>9} {radius:>7} {optical:>11} {records:>8} {:>8.2} ({fill:>4.2}) {:>8.2} % {:>10.2} % {:>14.1} s {:>8.1}x",
                format!("{zone:?}").to_lowercase(),
                seconds,
                100.0 * e,
                100.0 * e_net,
                t_path,
                t_path / seconds
            );
        }
    }
    Ok(())
}
