//! False-colour maps (log luminance, relative difference) with a drawn legend, and an
//! A | B | difference figure.
//!
//! Layout of a false-colour map of a `w x h` image: the map occupies the top-left
//! `w x h` pixels; a legend strip [`legend_width`]`(h)` pixels wide is appended on the
//! right (a vertical viridis bar, high values at the top, with tick marks and labels);
//! the output height is `max(h, minimum legend height)`, padding filled with dark grey.

use super::colour_map::viridis;
use super::error::FilmError;
use super::font::{GLYPH_HEIGHT, draw_text, text_width};
use super::image::Image;
use super::image8::Image8;
use super::png_io::tonemap_srgb8;

const BACKGROUND: [u8; 3] = [32, 32, 32];
const INK: [u8; 3] = [235, 235, 235];
/// Longest label the legend makes room for, in characters ("1.0e-10").
const LABEL_CHARS: usize = 7;

/// Font scale for an image of height `h`: `clamp(h / 256, 1, 3)`.
fn font_scale(h: usize) -> usize {
    (h / 256).clamp(1, 3)
}

/// Geometry of the legend strip for an image of height `h`, all in pixels.
struct Legend {
    scale: usize,
    margin: usize,
    bar: usize,
    /// Space between the bar and the labels.
    gap: usize,
}

impl Legend {
    fn new(h: usize) -> Self {
        let s = font_scale(h);
        Legend {
            scale: s,
            margin: 4 * s,
            bar: 12 * s,
            gap: 4 * s,
        }
    }
    fn width(&self) -> usize {
        let label = text_width(&"0".repeat(LABEL_CHARS), self.scale);
        self.margin + self.bar + self.gap + label + self.margin
    }
    fn min_height(&self) -> usize {
        80 * self.scale
    }
}

/// Width of the legend strip appended to a false-colour map of an image of height `h`.
/// The output of [`false_colour_luminance`] is `w + legend_width(h)` wide.
pub fn legend_width(h: usize) -> usize {
    Legend::new(h).width()
}

/// Draws the legend into `out` starting at column `x0`: a vertical bar whose row at
/// fraction `t` (0 = bottom, 1 = top) has `viridis(t)`, and for each `(t, label)` a tick
/// across the bar and the label; labels that would overlap an already drawn one are skipped.
fn draw_legend(out: &mut Image8, x0: usize, labels: &[(f32, String)], h: usize) {
    let g = Legend::new(h);
    let s = g.scale;
    let half_text = GLYPH_HEIGHT * s / 2 + 1;
    let y_top = g.margin + half_text;
    let y_bot = out
        .height
        .saturating_sub(g.margin + half_text + 1)
        .max(y_top + 1);
    let bar_x = x0 + g.margin;
    let span = (y_bot - y_top) as f32;
    for y in y_top..=y_bot {
        let t = (y_bot - y) as f32 / span;
        out.fill_rect(bar_x, y, g.bar, 1, viridis(t));
    }
    let mut drawn: Vec<usize> = Vec::new();
    let min_gap = (GLYPH_HEIGHT + 2) * s;
    for (t, label) in labels {
        let y = y_bot - (t.clamp(0.0, 1.0) * span).round() as usize;
        if drawn.iter().any(|&d| d.abs_diff(y) < min_gap) {
            continue;
        }
        drawn.push(y);
        // The tick crosses the bar (so it cannot be read as a minus sign), black on the
        // bright half of the map and white on the dark half.
        let c = viridis(*t);
        let bright =
            0.2126 * f32::from(c[0]) + 0.7152 * f32::from(c[1]) + 0.0722 * f32::from(c[2]) > 110.0;
        let tick_colour = if bright { [0, 0, 0] } else { [255, 255, 255] };
        out.fill_rect(bar_x, y.saturating_sub(s / 2), g.bar, s, tick_colour);
        let tx = bar_x + g.bar + g.gap;
        draw_text(
            out,
            tx,
            y.saturating_sub(GLYPH_HEIGHT * s / 2),
            label,
            s,
            INK,
        );
    }
}

/// Allocates the output (image area + legend strip) and fills the image area with
/// `colour_of(i)` for pixel index `i`.
fn compose(w: usize, h: usize, colour_of: impl Fn(usize) -> [u8; 3]) -> Image8 {
    let g = Legend::new(h);
    let mut out = Image8::filled(w + g.width(), h.max(g.min_height()), BACKGROUND);
    for y in 0..h {
        for x in 0..w {
            out.pixels[y * out.width + x] = colour_of(y * w + x);
        }
    }
    out
}

/// Label of the decade `10^k`: plain decimals for `-3 <= k <= 3` ("0.001" .. "1000"),
/// else `"1e{k}"`.
fn decade_label(k: i32) -> String {
    match k {
        -3 => "0.001".into(),
        -2 => "0.01".into(),
        -1 => "0.1".into(),
        0..=3 => 10i32.pow(k as u32).to_string(),
        _ => format!("1e{k}"),
    }
}

/// Nearest-rank percentile `q` in [0, 1] of sorted values.
fn percentile(sorted: &[f32], q: f64) -> f32 {
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// The luminance range `[lo, hi]` used by [`false_colour_luminance`]: each bound given is
/// used as is; a missing `lo` is the 1st and a missing `hi` the 99th percentile (nearest
/// rank) of the positive finite luminances (`1e-3` and `1` if there are none). If then
/// `hi <= lo`, the range is widened to `[lo / √10, lo · √10]` (a constant image lands
/// mid-scale). Fails for a given bound that is not positive and finite.
pub fn log_range(image: &Image, lo: Option<f32>, hi: Option<f32>) -> Result<(f32, f32), FilmError> {
    for v in [lo, hi].into_iter().flatten() {
        if !(v > 0.0 && v.is_finite()) {
            return Err(FilmError::Invalid(format!(
                "false-colour range bound {v} must be positive and finite"
            )));
        }
    }
    let (lo, hi) = if let (Some(l), Some(h)) = (lo, hi) {
        (l, h)
    } else {
        let mut l: Vec<f32> = image
            .luminances()
            .into_iter()
            .filter(|v| *v > 0.0 && v.is_finite())
            .collect();
        l.sort_by(f32::total_cmp);
        let (auto_lo, auto_hi) = if l.is_empty() {
            (1e-3, 1.0)
        } else {
            (percentile(&l, 0.01), percentile(&l, 0.99))
        };
        (lo.unwrap_or(auto_lo), hi.unwrap_or(auto_hi))
    };
    if hi <= lo {
        let r = 10f32.sqrt();
        return Ok((lo / r, lo * r));
    }
    Ok((lo, hi))
}

/// False-colour map of luminance on a log scale, with a legend.
///
/// Each pixel of luminance `L` ([`luminance`](super::luminance)) gets `viridis(t)` with
/// `t = clamp((log10 L − log10 lo) / (log10 hi − log10 lo), 0, 1)` (`L <= 0` or NaN →
/// `t = 0`), where `[lo, hi]` comes from [`log_range`] (`None` = automatic). The legend
/// labels every decade inside the range (thinned out if crowded), plus the two ends when
/// fewer than two decades fall inside. See the module doc for the layout.
pub fn false_colour_luminance(
    image: &Image,
    lo: Option<f32>,
    hi: Option<f32>,
) -> Result<Image8, FilmError> {
    let (lo, hi) = log_range(image, lo, hi)?;
    false_colour_log(&image.luminances(), image.width, image.height, lo, hi)
}

/// False-colour map of any positive quantity `values` (row-major, `w x h`) on a log
/// scale over `[lo, hi]`, with a legend: pixel value `v` gets `viridis(t)`,
/// `t = clamp((log10 v − log10 lo) / (log10 hi − log10 lo), 0, 1)` (`v <= 0` or NaN →
/// `t = 0`; `+inf` → 1), labelled as [`false_colour_luminance`]. Fails unless
/// `0 < lo < hi` are finite and `values.len() == w·h`.
pub fn false_colour_log(
    values: &[f32],
    w: usize,
    h: usize,
    lo: f32,
    hi: f32,
) -> Result<Image8, FilmError> {
    if !(lo > 0.0 && lo.is_finite() && hi.is_finite() && hi > lo) {
        return Err(FilmError::Invalid(format!(
            "false-colour range [{lo}, {hi}] must be positive, finite and increasing"
        )));
    }
    if values.len() != w * h {
        return Err(FilmError::Invalid(format!(
            "false-colour map of {w}x{h} needs {} values, got {}",
            w * h,
            values.len()
        )));
    }
    let (a, b) = (f64::from(lo).log10(), f64::from(hi).log10());
    let t_of = |l: f64| ((l.log10() - a) / (b - a)) as f32;
    let mut out = compose(w, h, |i| {
        let l = f64::from(values[i]);
        viridis(if l > 0.0 { t_of(l) } else { 0.0 })
    });

    let mut labels: Vec<(f32, String)> = Vec::new();
    let (k0, k1) = (a.ceil() as i32, b.floor() as i32);
    let decades = (k1 - k0 + 1).max(0) as usize;
    let g = Legend::new(h);
    let room = (out.height / ((GLYPH_HEIGHT + 3) * g.scale)).max(2);
    let step = decades.div_ceil(room).max(1);
    for k in (k0..=k1).step_by(step) {
        labels.push((t_of(10f64.powi(k)), decade_label(k)));
    }
    if decades < 2 {
        labels.push((1.0, format!("{hi:.1e}")));
        labels.push((0.0, format!("{lo:.1e}")));
    }
    draw_legend(&mut out, w, &labels, h);
    Ok(out)
}

/// Formats a percentage without trailing zeros: 8 → "8", 2.5 → "2.5".
fn pct_label(v: f32) -> String {
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// False-colour map of the per-pixel relative luminance difference of `a` against `b`,
/// with a legend "0 %" .. ">= max_pct %".
///
/// `d = |L_a − L_b| / L_b` ([`luminance`](super::luminance)); where `L_b <= 0`, `d = 0` if `L_a == L_b`
/// and saturated otherwise; NaN saturates. Colour: `viridis(clamp(100 d / max_pct, 0, 1))`,
/// so identical images are uniformly `viridis(0)`. Fails if the sizes differ or
/// `max_pct` is not positive and finite.
pub fn false_colour_relative_difference(
    a: &Image,
    b: &Image,
    max_pct: f32,
) -> Result<Image8, FilmError> {
    if a.size() != b.size() {
        return Err(FilmError::SizeMismatch {
            what_a: "image A",
            a: a.size(),
            what_b: "image B",
            b: b.size(),
        });
    }
    if !(max_pct > 0.0 && max_pct.is_finite()) {
        return Err(FilmError::Invalid(format!(
            "max_pct {max_pct} must be positive and finite"
        )));
    }
    let (la, lb) = (a.luminances(), b.luminances());
    let mut out = compose(a.width, a.height, |i| {
        let (x, y) = (f64::from(la[i]), f64::from(lb[i]));
        let t = if y > 0.0 {
            (100.0 * (x - y).abs() / y / f64::from(max_pct)) as f32
        } else if x == y {
            0.0
        } else {
            1.0
        };
        viridis(if t.is_nan() { 1.0 } else { t })
    });
    let mut labels = vec![(1.0, format!(">= {} %", pct_label(max_pct)))];
    for q in [0.0f32, 0.25, 0.5, 0.75] {
        labels.push((q, format!("{} %", pct_label(q * max_pct))));
    }
    draw_legend(&mut out, a.width, &labels, a.height);
    Ok(out)
}

/// Composes the figure `A | B | diff`: `a` and `b` tone-mapped with the same
/// `exposure_stops` ([`tonemap_srgb8`]) next to `diff` (e.g. the output of
/// [`false_colour_relative_difference`]), left to right, separated by 4-pixel dark
/// gutters, top-aligned; height `max(h, diff.height)`. Fails if `a` and `b` differ in
/// size.
pub fn side_by_side(
    a: &Image,
    b: &Image,
    diff: &Image8,
    exposure_stops: f32,
) -> Result<Image8, FilmError> {
    if a.size() != b.size() {
        return Err(FilmError::SizeMismatch {
            what_a: "image A",
            a: a.size(),
            what_b: "image B",
            b: b.size(),
        });
    }
    const GAP: usize = 4;
    let (w, h) = a.size();
    let mut out = Image8::filled(2 * w + diff.width + 2 * GAP, h.max(diff.height), BACKGROUND);
    out.blit(&tonemap_srgb8(a, exposure_stops), 0, 0);
    out.blit(&tonemap_srgb8(b, exposure_stops), w + GAP, 0);
    out.blit(diff, 2 * (w + GAP), 0);
    Ok(out)
}
