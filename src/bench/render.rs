//! `fumee bench render`: path-tracer throughput and time to a relative RMSE against a
//! high-spp reference rendered in the same run (with a 1/√spp fit); the
//! single-scattering preview against OpenVDB's `vdb_render` on the same grid, view and
//! step.

use super::{BenchError, load_bench_scene, render_image, scene_or_bundled_frame, which};
use crate::film::compare;
use crate::scene::{Light, Method};
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// Options of `fumee bench render`.
#[derive(Clone, Debug, clap::Args)]
pub struct RenderBench {
    /// Scene file or .vdb (default: volumes/fluid_data_0040.vdb).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Image size WxH.
    #[arg(long, default_value = "256x256", value_parser = crate::args::resolution_arg)]
    pub resolution: (u32, u32),
    /// Samples per pixel of the path-traced reference.
    #[arg(long, default_value_t = 1024)]
    pub reference_spp: u32,
    /// Largest spp of the measured series 1, 2, 4, ...
    #[arg(long, default_value_t = 64)]
    pub max_spp: u32,
    /// March step of the preview comparison, voxels.
    #[arg(value_parser = crate::args::finite_f32, long, default_value_t = 1.0)]
    pub step: f32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Relative RMSE targets of the time-to-error lines.
    #[arg(skip = vec![0.05, 0.02])]
    pub targets: Vec<f64>,
}

impl Default for RenderBench {
    fn default() -> Self {
        Self {
            scene: None,
            resolution: (256, 256),
            reference_spp: 1024,
            max_spp: 64,
            step: 1.0,
            threads: None,
            targets: vec![0.05, 0.02],
        }
    }
}

/// `fumee bench render`: see the module documentation.
pub fn render(opts: &RenderBench) -> Result<(), BenchError> {
    if opts.threads == Some(0)
        || opts.max_spp == 0
        || !(opts.step.is_finite() && (0.01..=64.0).contains(&opts.step))
    {
        return Err(BenchError::Input(
            "--threads and --max-spp must be at least 1 and --step within [0.01, 64]".into(),
        ));
    }
    let (width, height) = opts.resolution;
    let path = scene_or_bundled_frame(opts.scene.as_deref())?;
    if opts.reference_spp < 4 * opts.max_spp {
        return Err(BenchError::Input(format!(
            "--reference-spp ({}) must be at least 4 × --max-spp ({})",
            opts.reference_spp, opts.max_spp
        )));
    }
    let mut scene = load_bench_scene(&path)?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    scene.camera = scene
        .camera
        .with_resolution(width, height)
        .map_err(|e| BenchError::Input(e.to_string()))?;
    scene.settings.threads = opts.threads;
    let threads = opts.threads.unwrap_or_else(rayon::current_num_threads);
    let pixels = (width * height) as f64;
    crate::outln!(
        "bench render: {} at {}x{}, {threads} threads",
        path.display(),
        width,
        height
    );

    // Path tracer: reference, then a series of spp with other seeds.
    let (reference, ref_s) = render_image(&mut scene, Method::Path, opts.reference_spp, 1_000_003);
    let sps = pixels * opts.reference_spp as f64 / ref_s;
    crate::outln!();
    crate::outln!(
        "path tracer: reference {} spp in {:.2} s: {:.3} M samples/s ({:.0} samples/s per thread)",
        opts.reference_spp,
        ref_s,
        sps / 1e6,
        sps / threads as f64
    );
    let mut series = Vec::new();
    let mut spp = 1u32;
    while spp <= opts.max_spp {
        let (img, s) = render_image(&mut scene, Method::Path, spp, 17 + spp as u64);
        let m = compare(&img, &reference, None).map_err(|e| BenchError::Input(e.to_string()))?;
        series.push((spp, s, m.relative_rmse));
        spp *= 2;
    }
    // The reference's own noise adds in quadrature: measured² = c² (1/n + 1/N).
    let n_ref = opts.reference_spp as f64;
    let a = |n: u32| 1.0 / n as f64 + 1.0 / n_ref;
    let c2 = series.iter().map(|&(n, _, e)| e * e / a(n)).sum::<f64>() / series.len() as f64;
    let c = c2.sqrt();
    // Free-exponent fit of the corrected errors: log e = log c' − α log n.
    let pts: Vec<(f64, f64)> = series
        .iter()
        .filter_map(|&(n, _, e)| {
            let corr2 = e * e - c2 / n_ref;
            (corr2 > 0.0).then(|| ((n as f64).ln(), corr2.sqrt().ln()))
        })
        .collect();
    let (alpha, c_free) = if pts.len() >= 2 {
        let k = pts.len() as f64;
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / k;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / k;
        let sxy = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>();
        let sxx = pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        let slope = sxy / sxx;
        (-slope, (my - slope * mx).exp())
    } else {
        (f64::NAN, f64::NAN)
    };
    crate::outln!(
        "  {:>5} {:>9} {:>14} {:>14} {:>10}",
        "spp",
        "seconds",
        "rel RMSE",
        "minus ref",
        "fit c/√n"
    );
    for &(n, s, e) in &series {
        let corr = (e * e - c2 / n_ref).max(0.0).sqrt();
        crate::outln!(
            "  {:>5} {:>9.3} {:>13.2}% {:>13.2}% {:>9.2}%",
            n,
            s,
            100.0 * e,
            100.0 * corr,
            100.0 * c / (n as f64).sqrt()
        );
    }
    crate::outln!(
        "  fit: relative RMSE = {:.3} / √spp (reference noise {:.2}% removed in quadrature); free fit {:.3} · spp^-{:.3}",
        c,
        100.0 * c / n_ref.sqrt(),
        c_free,
        alpha
    );
    for &t in &opts.targets {
        let n = c2 / (t * t);
        crate::outln!(
            "  time to {:.1}% relative RMSE: {:.0} spp → {:.2} s at {:.3} M samples/s",
            100.0 * t,
            n,
            n * pixels / sps,
            sps / 1e6
        );
    }

    // Preview against vdb_render: sun only, same view, step and shadow step.
    let sun = scene
        .lights
        .lights
        .iter()
        .find_map(|l| match l {
            Light::Sun {
                to_sun, irradiance, ..
            } => Some((*to_sun, *irradiance)),
            _ => None,
        })
        .ok_or_else(|| BenchError::Input("the preview comparison needs a sun light".into()))?;
    let Some(medium) = scene.media.first() else {
        return Err(BenchError::Input(format!(
            "{}: no volume to render",
            path.display()
        )));
    };
    let sigma_s = medium.sigma_s_scale;
    let sigma_a = medium.sigma_t_scale - medium.sigma_s_scale;
    let grid_name = medium
        .name
        .rsplit(':')
        .next()
        .unwrap_or("density")
        .to_string();
    let vdb_file = medium
        .name
        .rsplit_once(':')
        .map(|(f, _)| PathBuf::from(f))
        .unwrap_or_else(|| path.clone());
    scene
        .lights
        .lights
        .retain(|l| matches!(l, Light::Sun { .. }));
    scene.settings.step_voxels = opts.step;
    scene.settings.shadow_step_voxels = opts.step;
    let _ = render_image(&mut scene, Method::Single, 1, 1); // warm-up
    let mut single_s = f64::INFINITY;
    for r in 0..3 {
        let (_, s) = render_image(&mut scene, Method::Single, 1, 2 + r);
        single_s = single_s.min(s);
    }
    crate::outln!();
    crate::outln!(
        "single-scattering preview (sun only, step {} voxel, shadow step {} voxel, 1 spp): {:.3} s ({:.3} M camera rays/s)",
        opts.step,
        opts.step,
        single_s,
        pixels / single_s / 1e6
    );
    let cam = &scene.camera;
    let Some(vr) = which("vdb_render") else {
        eprintln!("warning: vdb_render not found (Debian: libopenvdb-tools); no comparison");
        return Ok(());
    };
    let out = std::env::temp_dir().join(format!("fumee_bench_{}.exr", std::process::id()));
    let v3 = |v: glam::Vec3| format!("{},{},{}", v.x, v.y, v.z);
    let mut cmd = Command::new(&vr);
    cmd.arg(&vdb_file)
        .arg(&out)
        .args(["-name", &grid_name])
        .args(["-res", &format!("{}x{}", width, height)])
        .args(["-translate", &v3(cam.position)])
        .args(["-lookat", &v3(cam.look_at)])
        .args(["-up", &v3(cam.up)])
        // vdb_render's fov is horizontal; match the horizontal extent.
        .args([
            "-fov",
            &format!(
                "{}",
                (2.0 * ((cam.fov / 2.0).tan() * width as f32 / height as f32).atan()).to_degrees()
            ),
        ])
        .args(["-step", &opts.step.to_string()])
        .args(["-shadowstep", &opts.step.to_string()])
        .args(["-scatter", &v3(sigma_s)])
        .args(["-absorb", &v3(sigma_a)])
        .args(["-light", &format!("{},{}", v3(sun.0), v3(sun.1))])
        .args(["-cpus", &threads.to_string()])
        .arg("-v");
    crate::outln!("  vdb_render command: {cmd:?}");
    let mut best_render = f64::INFINITY;
    let mut best_wall = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        let o = cmd
            .output()
            .map_err(|e| BenchError::Input(format!("cannot run vdb_render: {e}")))?;
        let wall = t.elapsed().as_secs_f64();
        if !o.status.success() {
            eprintln!(
                "warning: vdb_render failed: {}",
                String::from_utf8_lossy(&o.stderr).trim()
            );
            return Ok(());
        }
        best_wall = best_wall.min(wall);
        // "-v" prints "ray-tracing <grid>..." then "...completed in S sec".
        let text =
            String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
        let mut lines = text.lines();
        while let Some(l) = lines.next() {
            if l.contains("ray-tracing") {
                if let Some(s) = lines
                    .next()
                    .and_then(|n| n.split("completed in ").nth(1))
                    .and_then(|r| r.split_whitespace().next())
                    .and_then(|x| x.parse::<f64>().ok())
                {
                    best_render = best_render.min(s);
                }
                break;
            }
        }
    }
    let _ = std::fs::remove_file(&out);
    crate::outln!(
        "  vdb_render: ray tracing {:.3} s (its -v timing), whole process {:.3} s",
        best_render,
        best_wall
    );
    crate::outln!(
        "  time ratio fumee single / vdb_render: {:.2}x (render only)",
        single_s / best_render
    );
    Ok(())
}
