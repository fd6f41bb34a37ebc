//! Temporal flicker of a frame sequence: the mean frame-to-frame relative difference
//! over a static region,
//! `flicker = mean over pairs (t, t+1) of Σ_mask |Y_{t+1} − Y_t| / Σ_mask ½(Y_t + Y_{t+1})`
//! with `Y` the luminance. The region is a ROI, or the pixels whose transmittance AOV
//! stays at or above a threshold in every frame (the background seen through no
//! smoke), or the whole image when the frames have no transmittance layer.

use super::pattern::Pattern;
use crate::film::{Image, luminance, read_exr};
use std::path::PathBuf;

/// The static region.
#[derive(Clone, Copy, Debug)]
pub enum Region {
    /// Pixels with transmittance ≥ T in every frame (whole image without the AOV).
    TransmittanceAbove(f32),
    /// x, y, w, h (row 0 at the top).
    Roi(usize, usize, usize, usize),
}

/// Options of `fumee flicker`.
#[derive(Clone, Debug, clap::Args)]
pub struct FlickerArgs {
    /// Frame pattern, e.g. 'frames/frame_####.exr' (or %04d, or a glob).
    pub pattern: String,
    /// A reference frame set (e.g. independently converged frames), same region.
    #[arg(long, value_name = "PATTERN")]
    pub reference: Option<String>,
    /// Static region: pixels whose transmittance AOV stays >= T in every frame.
    #[arg(value_parser = crate::args::finite_f32, long, value_name = "T", default_value_t = 0.99, conflicts_with = "roi")]
    pub mask_transmittance_above: f32,
    /// Static region: x,y,w,h (row 0 at the top).
    #[arg(long, value_name = "X,Y,W,H")]
    pub roi: Option<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Leave out the pixels that are NaN or infinite in some frame (counted) instead of refusing.
    #[arg(long)]
    pub skip_non_finite: bool,
}

impl FlickerArgs {
    /// The static region asked for: `--roi`, else the transmittance threshold (within
    /// [0, 1]); the message of a malformed one otherwise.
    pub fn region(&self) -> Result<Region, String> {
        match &self.roi {
            Some(r) => {
                let v: Vec<Option<usize>> = r.split(',').map(|x| x.trim().parse().ok()).collect();
                match v.as_slice() {
                    [Some(x), Some(y), Some(w), Some(h)] => Ok(Region::Roi(*x, *y, *w, *h)),
                    _ => Err(format!("--roi must look like x,y,w,h (got '{r}')")),
                }
            }
            None => {
                let t = self.mask_transmittance_above;
                if !t.is_finite() || !(0.0..=1.0).contains(&t) {
                    return Err(format!(
                        "--mask-transmittance-above must be within [0, 1] (got {t})"
                    ));
                }
                Ok(Region::TransmittanceAbove(t))
            }
        }
    }
}

/// The metric of one sequence.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Flicker {
    pub frames: usize,
    pub pixels_in_mask: usize,
    /// Mean over pairs, as a fraction (0.01 = 1 %).
    pub mean: f64,
    pub max_pair: f64,
    pub per_pair: Vec<f64>,
    pub mask: String,
    /// Pixels of the region left out because some frame has a NaN or infinite value there.
    pub non_finite_pixels: usize,
}

/// Clears the pixels of `mask` where a frame of `sets` has a non-finite channel; returns
/// how many were cleared.
pub fn drop_non_finite(sets: &[&[Image]], mask: &mut [bool]) -> usize {
    let mut n = 0;
    for (k, m) in mask.iter_mut().enumerate() {
        if *m
            && sets
                .iter()
                .flat_map(|s| s.iter())
                .any(|img| img.pixels[k].iter().any(|c| !c.is_finite()))
        {
            *m = false;
            n += 1;
        }
    }
    n
}

/// The frames of a pattern, sorted by number.
pub fn frame_files(pattern: &str) -> Result<Vec<PathBuf>, String> {
    let p = Pattern::parse(pattern).map_err(|e| e.to_string())?;
    if !p.is_series() {
        return Err(format!(
            "'{pattern}' is not a frame pattern (use frame_####.exr, %04d or a glob)"
        ));
    }
    let files: Vec<PathBuf> = p
        .scan(pattern)
        .map_err(|e| e.to_string())?
        .into_values()
        .collect();
    if files.len() < 2 {
        return Err(format!(
            "'{pattern}': found {} frame(s); the flicker metric needs at least 2",
            files.len()
        ));
    }
    Ok(files)
}

/// Reads the frames (all of one size).
pub fn read_frames(files: &[PathBuf]) -> Result<Vec<Image>, String> {
    let mut out: Vec<Image> = Vec::new();
    for f in files {
        let img = read_exr(f).map_err(|e| e.to_string())?;
        if let Some(first) = out.first()
            && first.size() != img.size()
        {
            return Err(format!(
                "{}: {}x{} differs from {}: {}x{}",
                f.display(),
                img.width,
                img.height,
                files[0].display(),
                first.width,
                first.height
            ));
        }
        out.push(img);
    }
    Ok(out)
}

/// The mask of `region` over every image of `sets` (all of one size).
pub fn mask(sets: &[&[Image]], region: Region) -> Result<(Vec<bool>, String), String> {
    let (w, h) = sets[0][0].size();
    match region {
        Region::Roi(x, y, rw, rh) => {
            if rw == 0 || rh == 0 || x + rw > w || y + rh > h {
                return Err(format!(
                    "--roi {x},{y},{rw},{rh} does not fit the {w}x{h} frames"
                ));
            }
            let mut m = vec![false; w * h];
            for j in y..y + rh {
                for i in x..x + rw {
                    m[j * w + i] = true;
                }
            }
            Ok((m, format!("ROI {x},{y},{rw},{rh}")))
        }
        Region::TransmittanceAbove(t) => {
            let mut m = vec![true; w * h];
            let mut any = false;
            for img in sets.iter().flat_map(|s| s.iter()) {
                if let Some(a) = img.aov("transmittance") {
                    any = true;
                    for (k, v) in a.data.iter().enumerate() {
                        if *v < t {
                            m[k] = false;
                        }
                    }
                }
            }
            let label = if any {
                format!("transmittance >= {t} in every frame")
            } else {
                "whole image (no transmittance layer)".into()
            };
            Ok((m, label))
        }
    }
}

/// The flicker of `frames` over `mask`; fails when the region is empty or a frame has a
/// NaN or infinite value in it.
pub fn flicker(frames: &[Image], mask: &[bool], label: &str) -> Result<Flicker, String> {
    let n = mask.iter().filter(|&&b| b).count();
    if n == 0 {
        return Err(format!("the static region ({label}) is empty"));
    }
    let mut check = mask.to_vec();
    let bad = drop_non_finite(&[frames], &mut check);
    if bad > 0 {
        return Err(format!(
            "{bad} pixel(s) of the static region ({label}) are non-finite (NaN or infinite) in some frame; the flicker over them would be meaningless"
        ));
    }
    let lum: Vec<Vec<f32>> = frames
        .iter()
        .map(|f| f.pixels.iter().map(|p| luminance(*p)).collect())
        .collect();
    let mut per_pair = Vec::new();
    for pair in lum.windows(2) {
        let (mut diff, mut level) = (0f64, 0f64);
        for (k, &m) in mask.iter().enumerate() {
            if m {
                diff += (pair[1][k] - pair[0][k]).abs() as f64;
                level += 0.5 * (pair[0][k] + pair[1][k]) as f64;
            }
        }
        per_pair.push(if level > 0.0 { diff / level } else { 0.0 });
    }
    let mean = per_pair.iter().sum::<f64>() / per_pair.len() as f64;
    let max_pair = per_pair.iter().cloned().fold(0.0, f64::max);
    Ok(Flicker {
        frames: frames.len(),
        pixels_in_mask: n,
        mean,
        max_pair,
        per_pair,
        mask: label.to_string(),
        non_finite_pixels: 0,
    })
}

/// `fumee flicker`: the metric of `args.pattern` and, if given, of `args.reference`
/// (same mask, [`FlickerArgs::region`]), printed as text or JSON. Pixels with a
/// non-finite value in some frame fail the run, or with `args.skip_non_finite` are left
/// out of the region (and counted).
pub fn run(args: &FlickerArgs) -> Result<(), String> {
    let region = args.region()?;
    let (pattern, reference) = (args.pattern.as_str(), args.reference.as_deref());
    let (json, skip_non_finite) = (args.json, args.skip_non_finite);
    let a = read_frames(&frame_files(pattern)?)?;
    let b = match reference {
        Some(r) => Some(read_frames(&frame_files(r)?)?),
        None => None,
    };
    if let Some(b) = &b
        && b[0].size() != a[0].size()
    {
        return Err(format!(
            "the reference frames are {}x{}, the frames {}x{}",
            b[0].width, b[0].height, a[0].width, a[0].height
        ));
    }
    let sets: Vec<&[Image]> = std::iter::once(a.as_slice()).chain(b.as_deref()).collect();
    let (mut m, mut label) = mask(&sets, region)?;
    let mut skipped = 0;
    if skip_non_finite {
        skipped = drop_non_finite(&sets, &mut m);
        if skipped > 0 {
            label += &format!(", less {skipped} non-finite pixel(s)");
        }
    }
    let hint = |e: String| {
        if e.contains("non-finite") {
            format!("{e}; pass --skip-non-finite to leave them out")
        } else {
            e
        }
    };
    let mut fa = flicker(&a, &m, &label).map_err(hint)?;
    fa.non_finite_pixels = skipped;
    let fb = match &b {
        Some(b) => Some(flicker(b, &m, &label).map_err(hint)?),
        None => None,
    };
    if json {
        crate::outln!("{}", serde_json::json!({ "frames": fa, "reference": fb }));
        return Ok(());
    }
    let line = |name: &str, f: &Flicker| {
        crate::outln!(
            "{name}: {} frames, {} px in the static region ({}): mean frame-to-frame relative difference {:.3} % (max pair {:.3} %)",
            f.frames,
            f.pixels_in_mask,
            f.mask,
            100.0 * f.mean,
            100.0 * f.max_pair
        );
    };
    line(pattern, &fa);
    if let (Some(r), Some(fb)) = (reference, &fb) {
        line(r, fb);
        if fb.mean > 0.0 {
            crate::outln!("ratio frames / reference: {:.3}", fa.mean / fb.mean);
        }
    }
    Ok(())
}
