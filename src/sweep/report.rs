//! A sweep's results: the CSV, the log-log error curves, the time each method needs to
//! reach an error, and the table printed at the end.

use super::*;

/// Writes the rows as CSV.
pub fn write_csv(path: &Path, rows: &[Row]) -> Result<(), SweepError> {
    let mut s = String::from(
        "method,setting,seconds,relative_rmse,mean_relative_difference,mean_ratio,relative_rmse_minus_reference_noise,spp\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{},{},{:.6},{:.6e},{:.6e},{:.6},{:.6e},{}\n",
            r.method,
            r.setting,
            r.seconds,
            r.metrics.relative_rmse,
            r.metrics.mean_relative_difference,
            r.metrics.mean_ratio,
            r.corrected,
            r.spp
        ));
    }
    methods::write_text(path, &s)
}

/// (seconds, error) of one method's rows, in ladder order.
pub fn curve(rows: &[Row], method: &str) -> Vec<(f64, f64)> {
    rows.iter()
        .filter(|r| r.method == method)
        .map(|r| (r.seconds.max(1e-6), r.corrected.max(1e-9)))
        .collect()
}

/// Log-log interpolation of y at x between (x0,y0) and (x1,y1).
pub(super) fn loglog(x0: f64, y0: f64, x1: f64, y1: f64, x: f64) -> f64 {
    if (x1 / x0).ln().abs() < 1e-12 {
        return y0;
    }
    let t = (x / x0).ln() / (x1 / x0).ln();
    (y0.ln() + t * (y1 / y0).ln()).exp()
}

/// Time at which the curve (in ladder order) first reaches `target`: `Ok(seconds,
/// extrapolated)` or `Err(best error)` when never reached.
pub fn time_to(curve: &[(f64, f64)], target: f64, unbiased: bool) -> Result<(f64, bool), f64> {
    let Some(&(t0, e0)) = curve.first() else {
        return Err(f64::NAN);
    };
    if e0 <= target {
        return Ok((t0, false));
    }
    for w in curve.windows(2) {
        let ((ta, ea), (tb, eb)) = (w[0], w[1]);
        if ea > target && eb <= target {
            // Interpolate error against time in log-log: t = ta (target/ea)^(ln(tb/ta)/ln(eb/ea)).
            return Ok((loglog(ea, ta, eb, tb, target), false));
        }
    }
    let (tl, el) = *curve.last().unwrap();
    if unbiased {
        // e ∝ 1/√t beyond the last point.
        Ok((tl * (el / target).powi(2), true))
    } else {
        Err(curve.iter().map(|p| p.1).fold(f64::INFINITY, f64::min))
    }
}

/// Error of the curve at time `t` (None before its first point).
pub fn error_at(curve: &[(f64, f64)], t: f64, unbiased: bool) -> Option<(f64, bool)> {
    let mut pts = curve.to_vec();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let &(t0, e0) = pts.first()?;
    if t < t0 * 0.999 {
        return None;
    }
    // The best error reached by time t (a user stops at the best setting affordable).
    let mut best: Option<f64> = Some(e0);
    for w in pts.windows(2) {
        let ((ta, ea), (tb, eb)) = (w[0], w[1]);
        if t >= tb {
            best = Some(best.unwrap().min(eb));
        } else if t >= ta {
            best = Some(best.unwrap().min(loglog(ta, ea, tb, eb, t).max(ea.min(eb))));
        }
    }
    let (tl, el) = *pts.last().unwrap();
    if t > tl && unbiased {
        return Some((el * (tl / t).sqrt(), true));
    }
    best.map(|b| (b, false))
}

pub(super) fn fmt_s(s: f64) -> String {
    if s >= 100.0 {
        format!("{s:.0} s")
    } else if s >= 10.0 {
        format!("{s:.1} s")
    } else if s >= 0.1 {
        format!("{s:.2} s")
    } else {
        format!("{:.1} ms", 1e3 * s)
    }
}

pub(super) fn fmt_pct(e: f64) -> String {
    if e >= 0.1 {
        format!("{:.1} %", 100.0 * e)
    } else {
        format!("{:.2} %", 100.0 * e)
    }
}

/// The lowest error a method reaches (its floor when biased).
pub fn floor(curve: &[(f64, f64)]) -> f64 {
    curve.iter().map(|p| p.1).fold(f64::INFINITY, f64::min)
}

/// Equal-error ("to reach 2 %: path 41 s, single 3 s (biased floor 1.2 %)") and
/// equal-time readings.
pub fn readings(rows: &[Row], methods: &[MethodInfo], targets: &[f64]) -> Vec<String> {
    let mut out = Vec::new();
    for &target in targets {
        let mut parts = Vec::new();
        for mi in methods {
            let m = &mi.name;
            let c = curve(rows, m);
            let fl = floor(&c);
            let note = if mi.unbiased {
                String::new()
            } else {
                format!(" (biased floor {})", fmt_pct(fl))
            };
            match time_to(&c, target, mi.extrapolates) {
                Ok((t, false)) => parts.push(format!("{m} {}{note}", fmt_s(t))),
                Ok((t, true)) => parts.push(format!("{m} ≈{} (extrapolated ∝ 1/√t)", fmt_s(t))),
                Err(best) if !mi.unbiased => {
                    parts.push(format!("{m} not reached (biased floor {})", fmt_pct(best)))
                }
                Err(best) => parts.push(format!(
                    "{m} not reached (best {} at its largest setting)",
                    fmt_pct(best)
                )),
            }
        }
        out.push(format!(
            "to reach {}: {}",
            fmt_pct(target),
            parts.join(", ")
        ));
    }
    // Equal time: at each method's time to its best setting.
    let mut times: Vec<(String, f64)> = Vec::new();
    for mi in methods {
        let c = curve(rows, &mi.name);
        if let Some(&(t, _)) = c.iter().min_by(|a, b| a.1.total_cmp(&b.1)) {
            times.push((mi.name.clone(), t));
        }
    }
    for (who, t) in times {
        let mut parts = Vec::new();
        for mi in methods {
            let m = &mi.name;
            let c = curve(rows, m);
            match error_at(&c, t, mi.extrapolates) {
                Some((e, false)) => parts.push(format!("{m} {}", fmt_pct(e))),
                Some((e, true)) => parts.push(format!("{m} ≈{} (extrapolated)", fmt_pct(e))),
                None => parts.push(format!("{m} — (its fastest setting takes longer)")),
            }
        }
        out.push(format!(
            "in {} ({who}'s best setting): {}",
            fmt_s(t),
            parts.join(", ")
        ));
    }
    out
}

/// Prints the report's summary to stdout.
pub fn print_report(r: &SweepReport, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "{}", r.reference_note)?;
    // The method column fits the longest name (e.g. cycles5_oidn).
    let w = r
        .rows
        .iter()
        .map(|row| row.method.len())
        .fold(8, usize::max);
    writeln!(
        out,
        "{:<w$} {:<26} {:>10} {:>10} {:>10} {:>10} {:>9}",
        "method", "setting", "seconds", "rel RMSE", "−ref noise", "mean rel", "ratio"
    )?;
    for row in &r.rows {
        writeln!(
            out,
            "{:<w$} {:<26} {:>10.3} {:>9.3}% {:>9.3}% {:>9.3}% {:>9.4}",
            row.method,
            row.setting,
            row.seconds,
            100.0 * row.metrics.relative_rmse,
            100.0 * row.corrected,
            100.0 * row.metrics.mean_relative_difference,
            row.metrics.mean_ratio
        )?;
    }
    for (m, why) in &r.skipped {
        writeln!(out, "skipped {m}: {why}")?;
    }
    for l in &r.readings {
        writeln!(out, "{l}")?;
    }
    for p in &r.written {
        writeln!(out, "wrote {}", p.display())?;
    }
    Ok(())
}
