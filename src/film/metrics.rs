//! Error metrics of a rendered image against a reference.

use serde::Serialize;

use super::error::FilmError;
use super::image::{Image, luminance};

/// Error metrics of a test image `t` against a reference `r`, over a pixel set `P` (all
/// pixels, or those selected by a mask). Sums are accumulated in f64. `L(p)` is the
/// Rec.709 luminance of pixel `p` ([`luminance`]); `P+ = { p ∈ P : L_r(p) > 0 }` are the
/// pixels where a relative difference is defined. A quantity whose denominator is zero
/// (or whose set is empty) is NaN, which serde_json writes as `null`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// Root-mean-square error over all channels `c ∈ {R,G,B}` of all pixels in `P`:
    /// `sqrt( Σ_{p∈P} Σ_c (t_pc − r_pc)² / (3 |P|) )`.
    pub rmse: f64,
    /// `rmse / mean_r`, with `mean_r = Σ_{p∈P} Σ_c r_pc / (3 |P|)` the mean of the
    /// reference over the same pixels and channels.
    pub relative_rmse: f64,
    /// Mean luminance relative difference: `(1/|P+|) Σ_{p∈P+} |L_t(p) − L_r(p)| / L_r(p)`.
    pub mean_relative_difference: f64,
    /// 95th percentile (nearest rank: the `ceil(0.95 |P+|)`-th smallest) of
    /// `|L_t(p) − L_r(p)| / L_r(p)` over `P+`.
    pub p95_relative_difference: f64,
    /// `max_{p∈P, c} |t_pc − r_pc|`.
    pub max_abs_difference: f64,
    /// `max_{p∈P+} |L_t(p) − L_r(p)| / L_r(p)`.
    pub max_relative_difference: f64,
    /// Ratio of mean luminances: `Σ_{p∈P} L_t(p) / Σ_{p∈P} L_r(p)` (1 = same exposure).
    pub mean_ratio: f64,
    /// `|P|`: number of pixels compared.
    pub pixels: usize,
    /// `|P+|`: number of those pixels whose reference luminance is > 0.
    pub relative_pixels: usize,
    /// Pixels left out of `P` because a channel of the test or the reference is NaN or
    /// infinite ([`compare_skipping_non_finite`]; [`compare`] refuses them instead).
    pub non_finite_pixels: usize,
}

/// Counts the pixels (among those `mask` selects) where `test` or `reference` has a
/// non-finite channel; returns the count and the first such pixel's (x, y).
fn non_finite(
    test: &Image,
    reference: &Image,
    mask: Option<&[bool]>,
) -> (usize, Option<(usize, usize)>) {
    let w = reference.width.max(1);
    let mut count = 0;
    let mut first = None;
    for (i, (t, r)) in test.pixels.iter().zip(&reference.pixels).enumerate() {
        if mask.is_some_and(|m| !m[i]) {
            continue;
        }
        if t.iter().chain(r).any(|c| !c.is_finite()) {
            count += 1;
            first = first.or(Some((i % w, i / w)));
        }
    }
    (count, first)
}

/// As [`compare`], but pixels where either image has a NaN or infinite channel are left
/// out of `P` and counted in [`Metrics::non_finite_pixels`].
pub fn compare_skipping_non_finite(
    test: &Image,
    reference: &Image,
    mask: Option<&[bool]>,
) -> Result<Metrics, FilmError> {
    compare_impl(test, reference, mask, true)
}

/// Compares `test` with `reference` (see [`Metrics`] for every formula).
///
/// `mask`, when given, has one entry per pixel (row-major) and restricts `P` to the pixels
/// where it is `true`. Fails if the sizes differ (the message gives both sizes), if the
/// mask length is not `width * height`, if `P` is empty, or if a pixel of `P` has a NaN
/// or infinite channel in either image (the message gives their count and the first).
pub fn compare(
    test: &Image,
    reference: &Image,
    mask: Option<&[bool]>,
) -> Result<Metrics, FilmError> {
    compare_impl(test, reference, mask, false)
}

fn compare_impl(
    test: &Image,
    reference: &Image,
    mask: Option<&[bool]>,
    skip_non_finite: bool,
) -> Result<Metrics, FilmError> {
    if test.size() != reference.size() || test.pixels.len() != reference.pixels.len() {
        return Err(FilmError::SizeMismatch {
            what_a: "test image",
            a: test.size(),
            what_b: "reference image",
            b: reference.size(),
        });
    }
    let n = reference.pixels.len();
    if let Some(m) = mask
        && m.len() != n
    {
        return Err(FilmError::Invalid(format!(
            "mask has {} entries but the {}x{} images have {n} pixels",
            m.len(),
            reference.width,
            reference.height
        )));
    }

    let (non_finite_pixels, first) = non_finite(test, reference, mask);
    if non_finite_pixels > 0 && !skip_non_finite {
        let (x, y) = first.expect("a first non-finite pixel");
        return Err(FilmError::Invalid(format!(
            "{non_finite_pixels} non-finite pixel(s) (NaN or infinite) in the pixels to compare, the first at x={x} y={y}; metrics over them would be meaningless"
        )));
    }
    let mut count = 0usize;
    let mut sq = 0.0f64;
    let mut ref_sum = 0.0f64;
    let mut max_abs = 0.0f64;
    let mut lt_sum = 0.0f64;
    let mut lr_sum = 0.0f64;
    let mut rel = Vec::new();
    for i in 0..n {
        if mask.is_some_and(|m| !m[i]) {
            continue;
        }
        let (t, r) = (test.pixels[i], reference.pixels[i]);
        if t.iter().chain(&r).any(|c| !c.is_finite()) {
            continue;
        }
        count += 1;
        for c in 0..3 {
            let d = f64::from(t[c]) - f64::from(r[c]);
            sq += d * d;
            ref_sum += f64::from(r[c]);
            max_abs = max_abs.max(d.abs());
        }
        let (lt, lr) = (f64::from(luminance(t)), f64::from(luminance(r)));
        lt_sum += lt;
        lr_sum += lr;
        if lr > 0.0 {
            rel.push((lt - lr).abs() / lr);
        }
    }
    if count == 0 {
        return Err(FilmError::Invalid(if non_finite_pixels > 0 {
            format!(
                "every one of the {non_finite_pixels} pixels to compare is non-finite (NaN or infinite)"
            )
        } else {
            "the mask selects no pixel to compare".into()
        }));
    }

    let div = |a: f64, b: f64| if b != 0.0 { a / b } else { f64::NAN };
    let samples = 3.0 * count as f64;
    let rmse = (sq / samples).sqrt();
    let mean_ref = ref_sum / samples;
    rel.sort_by(f64::total_cmp);
    let p95 = if rel.is_empty() {
        f64::NAN
    } else {
        let rank = (0.95 * rel.len() as f64).ceil() as usize;
        rel[rank.clamp(1, rel.len()) - 1]
    };
    Ok(Metrics {
        rmse,
        relative_rmse: div(rmse, mean_ref),
        mean_relative_difference: div(rel.iter().sum(), rel.len() as f64),
        p95_relative_difference: p95,
        max_abs_difference: max_abs,
        max_relative_difference: rel.last().copied().unwrap_or(f64::NAN),
        mean_ratio: div(lt_sum, lr_sum),
        pixels: count,
        relative_pixels: rel.len(),
        non_finite_pixels,
    })
}

/// The image of `k × k` block means (`⌊w/k⌋ × ⌊h/k⌋`; a partial last row or column of
/// blocks is left out).
pub fn block_means(img: &Image, k: usize) -> Image {
    let (w, h) = (img.width / k, img.height / k);
    let mut out = Image::new(w, h);
    let n = (k * k) as f32;
    for by in 0..h {
        for bx in 0..w {
            let mut s = [0.0f32; 3];
            for y in by * k..(by + 1) * k {
                for x in bx * k..(bx + 1) * k {
                    let p = img.pixels[y * img.width + x];
                    for c in 0..3 {
                        s[c] += p[c];
                    }
                }
            }
            out.pixels[by * w + bx] = s.map(|v| v / n);
        }
    }
    out
}
