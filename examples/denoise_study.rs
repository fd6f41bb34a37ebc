//! Denoising study (docs/METHODS.md, "Denoising"): a scene rendered by the path tracer at
//! several sample counts, each image denoised with each kind of feature images
//! ([`VolumeFeatures`]), and the per-pixel relative RMSE of the luminance against a
//! high-spp reference, printed as a Markdown table with the bias of the mean and the
//! denoiser's time.
//!
//! The reference is the mean of two renders `A`, `B` with other seeds; its own variance
//! at pixel p is estimated by `v_p = (L_A − L_B)²/4` (unbiased for Var((L_A + L_B)/2)) and
//! subtracted from the squared error, so the figures estimate the error against the
//! converged image:
//!
//! `e = sqrt( mean_{p: L_r > 0} ((L_t − L_r)² − v_p) / L_r² )`,
//!
//! printed as `e / MRD / median` with the mean relative difference
//! `MRD = mean_p |L_t − L_r|/L_r` and the median of `|L_t − L_r|/L_r`.
//!
//! Usage:
//! `cargo run --release --example denoise_study -- SCENE REF_A.exr REF_B.exr [SPP...]`
//! (default 4 16 64), with the references from `fumee render SCENE --spp N --seed S`
//! (seeds other than the scene's).

use fumee::denoise::{VolumeFeatures, denoise_with};
use fumee::film::{Image, luminance, read_exr};
use fumee::scene::Scene;

/// Per-pixel relative RMSE of `t` against the reference `r` (luminance), with the
/// reference's variance `v` subtracted, the mean relative difference
/// `mean_p |L_t − L_r| / L_r` and its median (robust to the rare very bright pixels
/// that dominate the other two at low spp).
fn rel_errors(t: &Image, r: &[f64], v: &[f64]) -> (f64, f64, f64) {
    let (mut corrected, mut mrd, mut n) = (0.0, 0.0, 0usize);
    let mut rel = Vec::new();
    for ((p, &lr), &vp) in t.pixels.iter().zip(r).zip(v) {
        if lr <= 0.0 {
            continue;
        }
        let d = f64::from(luminance(*p)) - lr;
        corrected += (d * d - vp) / (lr * lr);
        mrd += d.abs() / lr;
        rel.push(d.abs() / lr);
        n += 1;
    }
    rel.sort_by(f64::total_cmp);
    let median = rel.get(rel.len() / 2).copied().unwrap_or(f64::NAN);
    let n = n.max(1) as f64;
    ((corrected / n).max(0.0).sqrt(), mrd / n, median)
}

/// Mean luminance.
fn mean_lum(img: &Image) -> f64 {
    img.pixels
        .iter()
        .map(|p| f64::from(luminance(*p)))
        .sum::<f64>()
        / img.pixels.len().max(1) as f64
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        return Err(
            "usage: denoise_study SCENE REF_A.exr REF_B.exr [SPP...] (default 4 16 64)".into(),
        );
    }
    let spps: Vec<u32> = if args.len() > 3 {
        args[3..]
            .iter()
            .map(|s| s.parse().map_err(|_| format!("bad spp {s}")))
            .collect::<Result<_, _>>()?
    } else {
        vec![4, 16, 64]
    };
    let a = read_exr(&args[1]).map_err(|e| e.to_string())?;
    let b = read_exr(&args[2]).map_err(|e| e.to_string())?;
    if a.size() != b.size() {
        return Err("the two references differ in size".into());
    }
    let la: Vec<f64> = a.pixels.iter().map(|p| f64::from(luminance(*p))).collect();
    let lb: Vec<f64> = b.pixels.iter().map(|p| f64::from(luminance(*p))).collect();
    let r: Vec<f64> = la.iter().zip(&lb).map(|(x, y)| 0.5 * (x + y)).collect();
    let v: Vec<f64> = la
        .iter()
        .zip(&lb)
        .map(|(x, y)| 0.25 * (x - y).powi(2))
        .collect();
    let mean_r = r.iter().sum::<f64>() / r.len() as f64;
    let lib = fumee::denoise::library()?;
    println!(
        "{}: reference mean luminance {mean_r:.5}; Open Image Denoise {} ({})",
        args[0], lib.version, lib.source
    );
    println!(
        "| spp | noisy | first interaction | surface | none | bias (first int.) vs noisy | vs reference | filter s | features s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let cell = |(e, m, q): (f64, f64, f64)| {
        format!("{:.1} / {:.1} / {:.1} %", 100.0 * e, 100.0 * m, 100.0 * q)
    };
    for spp in spps {
        let mut scene = Scene::load(std::path::Path::new(&args[0])).map_err(|e| e.to_string())?;
        if scene.camera.width as usize != a.width || scene.camera.height as usize != a.height {
            return Err("the references' size is not the scene's".into());
        }
        scene.settings.spp = spp;
        let (noisy, _) = fumee::integrator::render(&scene, false);
        let e_noisy = rel_errors(&noisy, &r, &v);
        let mut cells = Vec::new();
        let mut first = None;
        for kind in [
            VolumeFeatures::FirstInteraction,
            VolumeFeatures::Surface,
            VolumeFeatures::None,
        ] {
            let d = denoise_with(&scene, &noisy, kind)?;
            cells.push(cell(rel_errors(&d.image, &r, &v)));
            if kind == VolumeFeatures::FirstInteraction {
                first = Some(d);
            }
        }
        let d = first.expect("first-interaction run");
        let vs_ref = mean_lum(&d.image) / mean_r - 1.0;
        println!(
            "| {spp} | {} | {} | {:+.2} % | {:+.2} % | {:.3} | {:.3} |",
            cell(e_noisy),
            cells.join(" | "),
            100.0 * d.relative_bias(),
            100.0 * vs_ref,
            d.filter_seconds,
            d.feature_seconds
        );
    }
    Ok(())
}
