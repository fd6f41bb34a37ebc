//! `fumee compare A B`: error metrics of image A against the reference B
//! ([`crate::film::compare`]), optionally restricted to a region or to the smoke pixels
//! (a transmittance AOV below a threshold), plus a false-colour relative-difference PNG
//! and an `A | B | diff` PNG.
//!
//! Images: OpenEXR (fumee's files, or any layout Blender writes: the main RGB layer is
//! chosen by [`crate::film::read_exr`]) or PNG (sRGB decoded to linear).

use crate::film::{self, FilmError, Image, Metrics};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Which pixels to compare.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    All,
    /// Pixels whose transmittance (from the `transmittance` AOV of B, or else of A) is below T.
    TransmittanceBelow(f32),
    /// Pixels whose transmittance is at least T (surfaces and sky seen past little smoke).
    TransmittanceAtLeast(f32),
    /// The rectangle x, y, w, h (row 0 at the top).
    Roi(usize, usize, usize, usize),
}

/// Options of `fumee compare`.
#[derive(Clone, Debug)]
pub struct CompareOptions {
    pub selection: Selection,
    pub diff: Option<PathBuf>,
    pub side_by_side: Option<PathBuf>,
    /// Relative difference (%) at the top of the false-colour scale.
    pub max_pct: f32,
    /// Exposure (stops) of A and B in the side-by-side picture.
    pub exposure: f32,
    /// Leave out (and count) pixels that are NaN or infinite in A or B instead of failing.
    pub skip_non_finite: bool,
    /// Also compare the means of `k × k` pixel blocks (all pixels; a partial last row or
    /// column of blocks left out): blotches at the scale of `k` pixels.
    pub block: Option<usize>,
}

/// What `fumee compare` reports.
#[derive(Clone, Debug, Serialize)]
pub struct CompareReport {
    pub a: String,
    pub b: String,
    pub width: usize,
    pub height: usize,
    pub selection: Selection,
    /// Where the mask came from ("B", "A") when the selection is a transmittance mask.
    pub mask_source: Option<String>,
    pub metrics: Metrics,
    /// The metrics of the `k × k` block means (`--block k`): (k, metrics).
    pub block_metrics: Option<(usize, Metrics)>,
    pub written: Vec<String>,
}

/// Why a comparison cannot be made (all of them are bad input: exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error(transparent)]
    Film(#[from] FilmError),
    #[error("{0}")]
    Invalid(String),
}

/// Reads an EXR or PNG image by its extension.
pub fn read_image(path: &Path) -> Result<Image, CompareError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if !path.is_file() {
        return Err(CompareError::Invalid(format!(
            "{}: no such file",
            path.display()
        )));
    }
    match ext.as_str() {
        "exr" => Ok(film::read_exr(path)?),
        "png" => Ok(film::read_png(path)?),
        _ => Err(CompareError::Invalid(format!(
            "{}: unknown image type (expected .exr or .png)",
            path.display()
        ))),
    }
}

/// Parses `x,y,w,h`.
pub fn parse_roi(text: &str) -> Option<Selection> {
    let v: Vec<usize> = text
        .split(',')
        .map(|s| s.trim().parse().ok())
        .collect::<Option<Vec<_>>>()?;
    match v[..] {
        [x, y, w, h] if w > 0 && h > 0 => Some(Selection::Roi(x, y, w, h)),
        _ => None,
    }
}

fn transmittance(image: &Image) -> Option<Vec<f32>> {
    let aov = image.aov("transmittance")?;
    let c = aov
        .channels
        .iter()
        .position(|c| c == "T" || c == "Y" || c == "R")
        .unwrap_or(0);
    Some(aov.channel(c))
}

/// Compares A (test) with B (reference) and writes the requested pictures. Nothing is
/// written when any input is bad; every picture is written atomically.
pub fn compare_files(
    a_path: &Path,
    b_path: &Path,
    opts: &CompareOptions,
) -> Result<CompareReport, CompareError> {
    let mut outputs = Vec::new();
    if let Some(p) = &opts.diff {
        outputs.push(("--diff".to_string(), p.clone()));
    }
    if let Some(p) = &opts.side_by_side {
        outputs.push(("--side-by-side".to_string(), p.clone()));
    }
    film::check_outputs(&outputs, &[a_path.to_path_buf(), b_path.to_path_buf()])?;
    let a = read_image(a_path)?;
    let b = read_image(b_path)?;
    if a.size() != b.size() {
        return Err(CompareError::Invalid(format!(
            "image size mismatch: {} is {}x{} but {} is {}x{}; render both at the same resolution",
            a_path.display(),
            a.width,
            a.height,
            b_path.display(),
            b.width,
            b.height
        )));
    }
    if !(opts.max_pct > 0.0 && opts.max_pct.is_finite()) {
        return Err(CompareError::Invalid(format!(
            "--max-pct must be positive (got {})",
            opts.max_pct
        )));
    }
    let (w, h) = a.size();
    let mut mask_source = None;
    let mask: Option<Vec<bool>> = match opts.selection {
        Selection::All => None,
        Selection::Roi(x, y, rw, rh) => {
            if x + rw > w || y + rh > h {
                return Err(CompareError::Invalid(format!(
                    "--roi {x},{y},{rw},{rh} does not fit in the {w}x{h} images"
                )));
            }
            Some(
                (0..w * h)
                    .map(|i| {
                        let (px, py) = (i % w, i / w);
                        px >= x && px < x + rw && py >= y && py < y + rh
                    })
                    .collect(),
            )
        }
        Selection::TransmittanceBelow(t) | Selection::TransmittanceAtLeast(t) => {
            let below = matches!(opts.selection, Selection::TransmittanceBelow(_));
            let flag = if below {
                "--mask-transmittance-below"
            } else {
                "--mask-transmittance-above"
            };
            if !t.is_finite() {
                return Err(CompareError::Invalid(format!(
                    "{flag} must be finite (got {t})"
                )));
            }
            let (tr, src) = match (transmittance(&b), transmittance(&a)) {
                (Some(tr), _) => (tr, b_path),
                (None, Some(tr)) => (tr, a_path),
                (None, None) => {
                    return Err(CompareError::Invalid(format!(
                        "{flag}: neither {} nor {} has a 'transmittance' layer (fumee writes 'transmittance.T' when render.aovs includes \"transmittance\", the default)",
                        a_path.display(),
                        b_path.display()
                    )));
                }
            };
            mask_source = Some(src.display().to_string());
            let m: Vec<bool> = tr.iter().map(|&v| (v < t) == below).collect();
            if !m.iter().any(|&x| x) {
                let what = if below { "below" } else { "of at least" };
                return Err(CompareError::Invalid(format!(
                    "{flag} {t}: no pixel of {} has a transmittance {what} {t}",
                    src.display()
                )));
            }
            Some(m)
        }
    };
    let metrics = if opts.skip_non_finite {
        film::compare_skipping_non_finite(&a, &b, mask.as_deref())?
    } else {
        film::compare(&a, &b, mask.as_deref()).map_err(|e| match e {
            FilmError::Invalid(m) if m.contains("non-finite") => CompareError::Invalid(format!(
                "{m}; pass --skip-non-finite to compare only the finite pixels"
            )),
            e => e.into(),
        })?
    };

    let block_metrics = match opts.block {
        None => None,
        Some(k) if k == 0 || k > w.min(h) => {
            return Err(CompareError::Invalid(format!(
                "--block must be within [1, {}] pixels for {w}x{h} images (got {k})",
                w.min(h)
            )));
        }
        Some(k) => {
            if !matches!(opts.selection, Selection::All) {
                return Err(CompareError::Invalid(
                    "--block compares all pixels' blocks: give no mask or region with it".into(),
                ));
            }
            let (ba, bb) = (film::block_means(&a, k), film::block_means(&b, k));
            Some((k, film::compare(&ba, &bb, None)?))
        }
    };

    // Build every picture first, then write them.
    let diff = if opts.diff.is_some() || opts.side_by_side.is_some() {
        Some(film::false_colour_relative_difference(
            &a,
            &b,
            opts.max_pct,
        )?)
    } else {
        None
    };
    let sbs = match (&opts.side_by_side, &diff) {
        (Some(_), Some(d)) => Some(film::side_by_side(&a, &b, d, opts.exposure)?),
        _ => None,
    };
    let mut batch = film::OutputBatch::new();
    if let (Some(p), Some(d)) = (&opts.diff, &diff) {
        batch.add(p, film::encode_png8(p, d)?);
    }
    if let (Some(p), Some(s)) = (&opts.side_by_side, &sbs) {
        batch.add(p, film::encode_png8(p, s)?);
    }
    let written: Vec<String> = batch
        .commit()?
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    Ok(CompareReport {
        a: a_path.display().to_string(),
        b: b_path.display().to_string(),
        width: w,
        height: h,
        selection: opts.selection,
        mask_source,
        metrics,
        block_metrics,
        written,
    })
}

fn pct(v: f64) -> String {
    if v.is_nan() {
        "n/a".into()
    } else {
        format!("{:.4} %", 100.0 * v)
    }
}

/// The report as a text table.
pub fn format_report(r: &CompareReport) -> String {
    let m = &r.metrics;
    let sel = match r.selection {
        Selection::All => "all pixels".to_string(),
        Selection::Roi(x, y, w, h) => format!("region x={x} y={y} {w}x{h}"),
        Selection::TransmittanceBelow(t) => format!(
            "smoke pixels: transmittance < {t} in {}",
            r.mask_source.as_deref().unwrap_or("?")
        ),
        Selection::TransmittanceAtLeast(t) => format!(
            "pixels past little smoke: transmittance ≥ {t} in {}",
            r.mask_source.as_deref().unwrap_or("?")
        ),
    };
    let mut s = String::new();
    s += &format!("A (test):      {}\n", r.a);
    s += &format!("B (reference): {}\n", r.b);
    s += &format!(
        "size {}x{}; compared {} pixels ({sel}), {} with B > 0\n",
        r.width, r.height, m.pixels, m.relative_pixels
    );
    if m.non_finite_pixels > 0 {
        s += &format!(
            "left out {} non-finite pixel(s) (NaN or infinite in A or B)\n",
            m.non_finite_pixels
        );
    }
    s += &format!("RMSE                      {:.6e}\n", m.rmse);
    s += &format!("relative RMSE             {}\n", pct(m.relative_rmse));
    s += &format!(
        "mean relative difference  {}\n",
        pct(m.mean_relative_difference)
    );
    s += &format!(
        "p95 relative difference   {}\n",
        pct(m.p95_relative_difference)
    );
    s += &format!("max abs difference        {:.6e}\n", m.max_abs_difference);
    s += &format!(
        "max relative difference   {}\n",
        pct(m.max_relative_difference)
    );
    s += &format!("mean ratio A/B            {:.6}\n", m.mean_ratio);
    if let Some((k, bm)) = &r.block_metrics {
        s += &format!(
            "{k}x{k} block means: relative RMSE {}, mean ratio {:.6}\n",
            pct(bm.relative_rmse),
            bm.mean_ratio
        );
    }
    s
}
