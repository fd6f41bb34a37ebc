//! The sweep chart (plotters): relative RMSE (log) against wall time (log), one curve per
//! method, dashed grey lines at the targets; written as PNG (plotters' bitmap backend
//! into a buffer, encoded by fumee's PNG writer) and SVG.
//!
//! Text: plotters is built without `ttf` (font-kit, which looks fonts up through
//! fontconfig) and with `ab_glyph`, which needs a font registered from bytes. fumee
//! reads DejaVu Sans from the Debian package `fonts-dejavu-core` (installed by
//! `scripts/install-deps`), or the TTF named by `FUMEE_CHART_FONT`. Without a font
//! (or with `FUMEE_CHART_FONT=none`) the charts are drawn without text and a warning
//! says so; the CSV and the printed readings carry the numbers anyway.

use super::{SweepError, SweepReport, curve};
use crate::film::Image8;
use plotters::prelude::*;
use std::path::Path;

/// The chart font, registered once ([`crate::film::chart_font`]).
pub(crate) use crate::film::chart_font as font;

/// Curve colours, in method order.
const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
];

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    report: &SweepReport,
    title: &str,
    targets: &[f64],
    text: bool,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let curves: Vec<(String, Vec<(f64, f64)>)> = report
        .methods
        .iter()
        .map(|mi| {
            let m = &mi.name;
            let c = curve(&report.rows, m)
                .into_iter()
                .map(|(t, err)| (t, 100.0 * err))
                .collect();
            (m.clone(), c)
        })
        .collect();
    let all: Vec<(f64, f64)> = curves.iter().flat_map(|c| c.1.iter().copied()).collect();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for &(x, y) in &all {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    for &t in targets {
        y0 = y0.min(100.0 * t);
        y1 = y1.max(100.0 * t);
    }
    if all.is_empty() {
        (x0, x1, y0, y1) = (0.01, 1.0, 0.1, 100.0);
    }
    let (x0, x1) = (x0 / 1.5, x1 * 1.5);
    let (y0, y1) = (y0 / 1.5, y1 * 1.5);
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
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(e)?;
    if text {
        chart
            .configure_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc("wall time, s (log)")
            .y_desc("relative RMSE, % (log)")
            .label_style(("sans-serif", 14))
            .x_label_formatter(&|v| format!("{v}"))
            .y_label_formatter(&|v| format!("{v}"))
            .draw()
            .map_err(e)?;
    } else {
        // plotters' mesh always lays out label text: draw decade lines and a frame instead.
        let line = RGBColor(215, 215, 215);
        let decades = |lo: f64, hi: f64| {
            (lo.log10().floor() as i32..=hi.log10().ceil() as i32)
                .map(|k| 10f64.powi(k))
                .filter(move |v| *v >= lo && *v <= hi)
                .collect::<Vec<_>>()
        };
        for x in decades(x0, x1) {
            chart
                .draw_series(LineSeries::new(vec![(x, y0), (x, y1)], line))
                .map_err(e)?;
        }
        for y in decades(y0, y1) {
            chart
                .draw_series(LineSeries::new(vec![(x0, y), (x1, y)], line))
                .map_err(e)?;
        }
        chart
            .draw_series(LineSeries::new(
                vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)],
                BLACK,
            ))
            .map_err(e)?;
    }
    let grey = RGBColor(150, 150, 150);
    for &t in targets {
        let y = 100.0 * t;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x0, y), (x1, y)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(e)?;
    }
    for (i, (name, pts)) in curves.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        let s = chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
            .map_err(e)?;
        if text {
            s.label(name.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
            });
        }
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(e)?;
    }
    if text && !curves.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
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
pub const CHART_SIZE: (u32, u32) = (800, 520);

/// Writes the chart as PNG and SVG; `Ok(Some(warning))` when drawn without text.
pub fn write_charts(
    report: &SweepReport,
    title: &str,
    targets: &[f64],
    png: &Path,
    svg: &Path,
) -> Result<Option<String>, SweepError> {
    let (text, warning) = match font() {
        Ok(()) => (true, None),
        Err(w) => (false, Some(w)),
    };
    let (w, h) = CHART_SIZE;
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(root, report, title, targets, text)
            .map_err(|m| SweepError::Output(format!("{}: chart: {m}", png.display())))?;
    }
    let img = Image8 {
        width: w as usize,
        height: h as usize,
        pixels: buf.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect(),
    };
    crate::film::write_png8(png, &img).map_err(|e| SweepError::Output(e.to_string()))?;
    let mut svg_text = String::new();
    {
        let root = SVGBackend::with_string(&mut svg_text, (w, h)).into_drawing_area();
        draw(root, report, title, targets, text)
            .map_err(|m| SweepError::Output(format!("{}: chart: {m}", svg.display())))?;
    }
    super::methods::write_text(svg, &svg_text)?;
    Ok(warning)
}
