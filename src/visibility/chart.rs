//! The legibility curve of a sequence: the sign's Weber contrast (log scale) per frame,
//! the threshold as a dashed line, legible frames as filled dots and the others as open
//! circles, ± one standard error as bars; drawn with plotters as the sweep charts are,
//! with their font ([`crate::film::chart_font`]), and its CSV.

use super::legibility::Legibility;
use crate::film::Image8;
use plotters::prelude::*;

/// One frame's row: the frame number and its legibility.
pub type Row = (i64, Legibility);

/// The CSV of the rows: `frame,contrast,contrast_se,threshold,legible,luminance_sign,
/// luminance_surround,sign_pixels,surround_pixels,distance_m,mean_extinction_per_m,
/// jin_visibility_m` (an infinite contrast written `inf`).
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "frame,contrast,contrast_se,threshold,legible,luminance_sign,luminance_surround,sign_pixels,surround_pixels,distance_m,mean_extinction_per_m,jin_visibility_m\n",
    );
    for (f, l) in rows {
        s.push_str(&format!(
            "{f},{},{},{},{},{},{},{},{},{},{},{}\n",
            l.contrast.map_or("inf".to_string(), |c| format!("{c:.6}")),
            l.contrast_se.map_or(String::new(), |e| format!("{e:.6}")),
            l.threshold,
            l.legible,
            l.luminance_sign,
            l.luminance_surround,
            l.sign_pixels,
            l.surround_pixels,
            l.distance,
            l.mean_extinction,
            l.jin_visibility
        ));
    }
    s
}

const BLUE: RGBColor = RGBColor(31, 119, 180);
const RED: RGBColor = RGBColor(214, 39, 40);

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    rows: &[Row],
    title: &str,
    text: bool,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let threshold = rows.first().map_or(0.05, |r| r.1.threshold);
    let finite: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.1.contrast)
        .filter(|c| *c > 0.0)
        .collect();
    let y0 = finite.iter().copied().fold(threshold, f64::min) / 2.0;
    let y1 = finite.iter().copied().fold(threshold, f64::max) * 2.0;
    // An infinite contrast (black surround) is drawn at the top of the chart.
    let value = |l: &Legibility| l.contrast.unwrap_or(y1).max(y0);
    let (x0, x1) = rows
        .iter()
        .fold((i64::MAX, i64::MIN), |(a, b), r| (a.min(r.0), b.max(r.0)));
    let (x0, x1) = if rows.is_empty() {
        (0.0, 1.0)
    } else {
        (x0 as f64 - 0.5, x1 as f64 + 0.5)
    };
    let mut b = ChartBuilder::on(&root);
    b.margin(12);
    if text {
        b.caption(title, ("sans-serif", 20))
            .x_label_area_size(42)
            .y_label_area_size(64);
    } else {
        b.x_label_area_size(4).y_label_area_size(4);
    }
    let mut chart = b
        .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
        .map_err(e)?;
    if text {
        chart
            .configure_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc("frame")
            .y_desc("Weber contrast of the sign (log)")
            .label_style(("sans-serif", 14))
            .x_labels(((x1 - x0).round() as usize + 1).min(12))
            .x_label_formatter(&|v| {
                if (v - v.round()).abs() < 1e-6 {
                    format!("{}", v.round())
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| format!("{v}"))
            .draw()
            .map_err(e)?;
    } else {
        chart
            .draw_series(LineSeries::new(
                vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)],
                BLACK,
            ))
            .map_err(e)?;
    }
    let s = chart
        .draw_series(DashedLineSeries::new(
            vec![(x0, threshold), (x1, threshold)],
            6,
            4,
            RED.stroke_width(2),
        ))
        .map_err(e)?;
    if text {
        s.label(format!("threshold {threshold}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    }
    let pts: Vec<(f64, f64)> = rows.iter().map(|(f, l)| (*f as f64, value(l))).collect();
    let s = chart
        .draw_series(LineSeries::new(pts.iter().copied(), BLUE.stroke_width(2)))
        .map_err(e)?;
    if text {
        s.label("contrast ± s.e. (filled: legible)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    }
    // ± one standard error.
    chart
        .draw_series(rows.iter().zip(&pts).filter_map(|((_, l), &(x, y))| {
            let e = l.contrast_se?;
            l.contrast?;
            Some(PathElement::new(
                vec![(x, (y - e).max(y0)), (x, (y + e).min(y1))],
                BLUE.stroke_width(1),
            ))
        }))
        .map_err(e)?;
    chart
        .draw_series(rows.iter().zip(&pts).map(|((_, l), &p)| {
            if l.legible {
                Circle::new(p, 4, BLUE.filled())
            } else {
                Circle::new(p, 4, BLUE.stroke_width(2))
            }
        }))
        .map_err(e)?;
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::MiddleRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Chart size, pixels.
pub const CHART_SIZE: (u32, u32) = (800, 480);

/// The legibility chart of `rows` as an image, and a warning when it is drawn without
/// text (no font, see [`crate::sweep::chart`]).
pub fn chart(rows: &[Row], title: &str) -> Result<(Image8, Option<String>), String> {
    let (text, warning) = match crate::film::chart_font() {
        Ok(()) => (true, None),
        Err(w) => (false, Some(w)),
    };
    let (w, h) = CHART_SIZE;
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(root, rows, title, text)?;
    }
    let img = Image8 {
        width: w as usize,
        height: h as usize,
        pixels: buf.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect(),
    };
    Ok((img, warning))
}
