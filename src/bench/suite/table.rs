//! Equal-error readings of `fumee bench suite`: the time each curve needs to reach the
//! errors Cycles 5.0 + OIDN reaches at 16, 64 and 256 spp, and the speed ratios between
//! them.

use crate::sweep::time_to;

/// The spp of Cycles 5.0 + OIDN whose errors are the table's targets.
pub const TARGET_SPP: [u32; 3] = [16, 64, 256];

/// One method's measured curve: (seconds, error) in ladder order (increasing quality).
#[derive(Clone, Debug)]
pub struct Curve {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Beyond its last point the error falls as 1/√t (unbiased, no fixed start-up cost),
    /// so a time to a lower error may be extrapolated as `t_last · (e_last / e)²`.
    pub extrapolates: bool,
}

/// The time a curve needs to reach an error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    pub seconds: f64,
    /// Beyond the curve's last point (1/√t extrapolation).
    pub extrapolated: bool,
}

/// The time `curve` first reaches `error`: between the two points that straddle it, by
/// log-log interpolation, `t = t_a (e / e_a)^(ln(t_b / t_a) / ln(e_b / e_a))`; at its
/// first point when that is already below; beyond its last point by
/// `t_last (e_last / e)²` when it extrapolates; else `None` (never reached).
pub fn reach(curve: &Curve, error: f64) -> Option<Reach> {
    time_to(&curve.points, error, curve.extrapolates)
        .ok()
        .map(|(seconds, extrapolated)| Reach {
            seconds,
            extrapolated,
        })
}

/// One row of a family's equal-error table.
#[derive(Clone, Debug)]
pub struct EqualError {
    /// The rung (of Cycles 5.0 + OIDN, or of the path tracer) whose error is the target.
    pub spp: u32,
    pub error: f64,
    /// The time of that rung.
    pub target_seconds: f64,
    pub cycles: Option<Reach>,
    pub path: Option<Reach>,
    /// The fumee method that reaches the error first, and when.
    pub best: Option<(String, Reach)>,
}

impl EqualError {
    /// The target rung's own time, as a [`Reach`].
    pub fn target(&self) -> Option<Reach> {
        Some(Reach {
            seconds: self.target_seconds,
            extrapolated: false,
        })
    }

    /// The fastest fumee method's time.
    pub fn best_reach(&self) -> Option<Reach> {
        self.best.as_ref().map(|b| b.1)
    }
}

/// `a / b` (how many times faster b is than a), when both are reached.
pub fn ratio(a: Option<Reach>, b: Option<Reach>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) if b.seconds > 0.0 => Some(a.seconds / b.seconds),
        _ => None,
    }
}

/// The equal-error rows: for each rung of `oidn` (spp, seconds, error) whose spp is in
/// [`TARGET_SPP`], the time `cycles` (Cycles 5.0 without a denoiser) and every fumee
/// curve need to reach its error; `path` names the fumee path tracer among `fumee`.
pub fn equal_error(
    oidn: &[(u32, f64, f64)],
    cycles: Option<&Curve>,
    fumee: &[Curve],
    path: &str,
) -> Vec<EqualError> {
    let mut out = Vec::new();
    for &(spp, seconds, error) in oidn {
        if !TARGET_SPP.contains(&spp) {
            continue;
        }
        let mut best: Option<(String, Reach)> = None;
        for c in fumee {
            if let Some(r) = reach(c, error)
                && best.as_ref().is_none_or(|b| r.seconds < b.1.seconds)
            {
                best = Some((c.name.clone(), r));
            }
        }
        out.push(EqualError {
            spp,
            error,
            target_seconds: seconds,
            cycles: cycles.and_then(|c| reach(c, error)),
            path: fumee
                .iter()
                .find(|c| c.name == path)
                .and_then(|c| reach(c, error)),
            best,
        });
    }
    out
}

/// Efficiency `1 / (e² t)` of a curve's last (best) point: for an unbiased Monte Carlo
/// method e² t is constant once start-up costs are amortised, so the ratio of two
/// efficiencies is their speed ratio at any equal error.
pub fn efficiency(curve: &Curve) -> Option<f64> {
    let &(t, e) = curve.points.last()?;
    (t > 0.0 && e > 0.0).then(|| 1.0 / (e * e * t))
}
