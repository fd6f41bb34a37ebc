//! The deterministic march: the media's coefficients at the steps of a ray, the
//! quadrature counterpart of the majorant walk ([`Medium::walk_majorants`]) used
//! wherever a method needs a σ_t profile or an optical depth (the cache's profiles,
//! zone lengths, shadow depths, temporal tests; the single-scattering preview).
//!
//! Two ways to lay the steps on a ray:
//! - over a span `[t0, t1]` ([`march`], [`Steps`]): `n = ⌈(t1 − t0)/h⌉` equal steps
//!   visited at their midpoints (the midpoint rule, [`Steps::Even`]), or steps of `h`
//!   from `t0` each visited at the fraction `u` of its length ([`Steps::Jittered`]:
//!   with u uniform, every step's point is uniform in it, so `Σ f(t_k) dt_k` is an
//!   unbiased estimate of `∫ f`), with every medium's coefficients summed;
//! - over the media's support ([`support_intervals`], [`grid_points`]): the points
//!   `t_a + (k + u) h` that lie where some majorant cell is non-zero, skipping empty
//!   space, for estimators that stratify the ray by steps of `h`.

use super::{Medium, Walk};
use glam::Vec3;

/// How [`march`] cuts `[t0, t1]` into steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Steps {
    /// `n = ⌈(t1 − t0)/h⌉` equal steps of `(t1 − t0)/n` (at least one).
    Even(f32),
    /// Steps `[t0 + k h, t0 + (k + 1) h]`, the last one clipped at `t1`, each visited at
    /// `start + u · dt` (stratified sampling with one jitter `u` ∈ [0, 1) shared by the
    /// steps: unbiased for `∫ f` when u is uniform; `u = ½` is the midpoint rule).
    Jittered { h: f32, u: f32 },
    /// [`Steps::Jittered`]'s steps of `h` from `t0`, each cut into `n = ⌈σ̄ h / δ⌉` ∈
    /// [1, [`MAX_SUBSTEPS`]] steps of `h / n` by the media's summed majorant σ̄ where it
    /// starts (δ = [`STEP_DEPTH`]), and none over majorant cells that are empty in every
    /// medium (no coefficient there); every step visited at the fraction `u` of its
    /// length. A step runs on across the majorant cells' borders, so short cells add no
    /// readings. One reading per voxel is enough where a voxel is optically thin; where
    /// it is several mean free paths deep, a step's single reading (σ_t held over the
    /// step, the light read at one point of it) errs by O(1) in the optical depth and in
    /// where along the step the light is seen: 3 % of the single scattering of a plume
    /// whose voxels are up to 6.8 mean free paths deep, each way (camera march and
    /// shadow rays).
    Dense { h: f32, u: f32 },
}

/// Optical depth of a [`Steps::Dense`] step, at most, at the majorant (up to
/// [`MAX_SUBSTEPS`] per step of `h`).
pub const STEP_DEPTH: f32 = 1.0;

/// Most steps a [`Steps::Dense`] step of `h` is cut into.
pub const MAX_SUBSTEPS: f32 = 8.0;

/// The media's summed majorant along `o + t d` over `[t0, t1]`, as intervals
/// `(a, b, Σ σ̄)` in order with the empty ones left out.
fn majorant_intervals(
    media: &[Medium],
    o: Vec3,
    d: Vec3,
    t0: f32,
    t1: f32,
) -> Vec<(f32, f32, f32)> {
    let mut lists: Vec<Vec<(f32, f32, f32)>> = Vec::with_capacity(media.len());
    for m in media {
        let mut list = Vec::new();
        m.walk_majorants(o, d, t0, t1, |a, b, sigma| {
            if sigma > 0.0 && b > a {
                list.push((a, b, sigma));
            }
            Walk::Continue
        });
        lists.push(list);
    }
    // Several media: cut at every border and sum the majorants that hold each piece.
    let mut cuts: Vec<f32> = lists
        .iter()
        .flatten()
        .flat_map(|&(a, b, _)| [a, b])
        .collect();
    cuts.sort_by(f32::total_cmp);
    cuts.dedup();
    let mut out: Vec<(f32, f32, f32)> = Vec::new();
    let mut next = vec![0usize; lists.len()];
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let mid = 0.5 * (a + b);
        let mut sigma = 0.0;
        for (list, k) in lists.iter().zip(next.iter_mut()) {
            while *k < list.len() && list[*k].1 <= mid {
                *k += 1;
            }
            if *k < list.len() && list[*k].0 <= mid {
                sigma += list[*k].2;
            }
        }
        if sigma > 0.0 {
            out.push((a, b, sigma));
        }
    }
    out
}

/// One step of a march: the media's summed coefficients at its midpoint.
#[derive(Clone, Copy, Debug)]
pub struct MarchStep {
    /// Where the step starts.
    pub start: f32,
    /// Midpoint parameter and world position.
    pub t: f32,
    pub x: Vec3,
    /// Step length.
    pub dt: f32,
    /// `Σ_media σ_t`, `σ_s`, `ε` at `x`.
    pub sigma_t: Vec3,
    pub sigma_s: Vec3,
    pub emission: Vec3,
}

/// Every medium's σ_t, σ_s and ε at `x`, summed: `(σ_t, σ_s, ε)`.
#[inline]
pub fn coefficients_at(media: &[Medium], x: Vec3) -> (Vec3, Vec3, Vec3) {
    let (mut st, mut ss, mut em) = (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
    for m in media {
        let c = m.coefficients(x);
        st += c.sigma_a + c.sigma_s;
        ss += c.sigma_s;
        em += c.emission;
    }
    (st, ss, em)
}

/// Visits the steps of `o + t d` over `[t0, t1]` laid out by `steps`, in order, until
/// `f` returns [`Walk::Stop`]; steps of zero length are skipped.
pub fn march(
    media: &[Medium],
    o: Vec3,
    d: Vec3,
    (t0, t1): (f32, f32),
    steps: Steps,
    mut f: impl FnMut(&MarchStep) -> Walk,
) {
    let mut visit = |a: f32, b: f32, u: f32| {
        let dt = b - a;
        if dt <= 0.0 {
            return Walk::Continue;
        }
        let t = a + u * dt;
        let x = o + d * t;
        let (sigma_t, sigma_s, emission) = coefficients_at(media, x);
        f(&MarchStep {
            start: a,
            t,
            x,
            dt,
            sigma_t,
            sigma_s,
            emission,
        })
    };
    match steps {
        Steps::Even(h) => {
            let n = ((t1 - t0) / h).ceil().max(1.0) as usize;
            let h = (t1 - t0) / n as f32;
            for i in 0..n {
                // The step's midpoint is `t0 + (i + ½) h`, as the midpoint rule reads it.
                let t = t0 + (i as f32 + 0.5) * h;
                let x = o + d * t;
                let (sigma_t, sigma_s, emission) = coefficients_at(media, x);
                let step = MarchStep {
                    start: t0 + i as f32 * h,
                    t,
                    x,
                    dt: h,
                    sigma_t,
                    sigma_s,
                    emission,
                };
                if f(&step) == Walk::Stop {
                    return;
                }
            }
        }
        Steps::Jittered { h, u } => {
            let mut a = t0;
            loop {
                let b = (a + h).min(t1);
                if visit(a, b, u) == Walk::Stop || b >= t1 {
                    return;
                }
                a = b;
            }
        }
        Steps::Dense { h, u } => {
            let mut a = t0;
            let mut interval = |start: f32, end: f32, sigma: f32| {
                a = a.max(start);
                let step = h / (sigma * h / STEP_DEPTH).ceil().clamp(1.0, MAX_SUBSTEPS);
                while a < end {
                    let b = (a + step).min(t1);
                    if b <= a || visit(a, b, u) == Walk::Stop {
                        return Walk::Stop;
                    }
                    a = b;
                }
                Walk::Continue
            };
            if let [m] = media {
                // One medium (the usual case): its majorant cells as they come.
                m.walk_majorants(o, d, t0, t1, |start, end, sigma| {
                    if sigma > 0.0 && end > start {
                        interval(start, end, sigma)
                    } else {
                        Walk::Continue
                    }
                });
            } else {
                for (start, end, sigma) in majorant_intervals(media, o, d, t0, t1) {
                    if interval(start, end, sigma) == Walk::Stop {
                        return;
                    }
                }
            }
        }
    }
}

/// The optical depth `∫ σ_t dt` of all media along `[t0, t1]` toward a light, for the
/// transmittance `e^{−τ}` of a shadow ray: `Σ_k σ_t(x_k) Δ_k` over the steps of
/// [`Steps::Dense`] (one per voxel `h` where a voxel is optically thin, finer where it is
/// deep; `e^{−τ}` is convex, so an error of O(1) in τ turns into a bright bias), ending
/// once τ (luminance) exceeds `tau_max`, where the transmittance no longer matters.
pub fn shadow_depth(
    media: &[Medium],
    o: Vec3,
    d: Vec3,
    span: (f32, f32),
    h: f32,
    u: f32,
    tau_max: f32,
) -> Vec3 {
    let mut tau = Vec3::ZERO;
    march(media, o, d, span, Steps::Dense { h, u }, |s| {
        tau += s.sigma_t * s.dt;
        if crate::surface::luminance(tau) > tau_max {
            Walk::Stop
        } else {
            Walk::Continue
        }
    });
    tau
}

/// The optical depth `∫ σ_t dt` of all media along `[t0, t1]` by the midpoint rule on
/// steps of at most `h` ([`Steps::Even`]).
pub fn optical_depth(media: &[Medium], o: Vec3, d: Vec3, t0: f32, t1: f32, h: f32) -> Vec3 {
    let mut tau = Vec3::ZERO;
    march(media, o, d, (t0, t1), Steps::Even(h), |s| {
        tau += s.sigma_t * s.dt;
        Walk::Continue
    });
    tau
}

/// The σ̄ > 0 intervals of `m` along `o + t d` within `[t0, t1]`, appended to `out`
/// (contiguous cells merged): where the medium may be non-empty.
pub fn support_intervals(
    m: &Medium,
    o: Vec3,
    d: Vec3,
    t0: f32,
    t1: f32,
    out: &mut Vec<(f32, f32)>,
) {
    m.walk_majorants(o, d, t0, t1, |a, b, sigma| {
        if sigma > 0.0 {
            match out.last_mut() {
                Some(last) if a <= last.1 => last.1 = last.1.max(b),
                _ => out.push((a, b)),
            }
        }
        Walk::Continue
    });
}

/// Calls `f(t)` at every `t = t_a + (k + u)·h` (integer `k ≥ 0`, `t_a` the first
/// interval's start) that lies in one of the sorted, disjoint `intervals`, in order,
/// until `f` returns false.
pub fn grid_points(intervals: &[(f32, f32)], h: f32, u: f32, mut f: impl FnMut(f32) -> bool) {
    let Some(&(t_a, _)) = intervals.first() else {
        return;
    };
    let (t_a, h, u) = (t_a as f64, h as f64, u as f64);
    for &(a, b) in intervals {
        let mut k = ((a as f64 - t_a) / h - u).ceil().max(0.0);
        loop {
            let t = (t_a + (k + u) * h) as f32;
            if t >= b {
                break;
            }
            if t >= a && !f(t) {
                return;
            }
            k += 1.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_points_visit_the_jittered_grid_inside_the_intervals() {
        let mut seen = Vec::new();
        grid_points(&[(1.0, 2.0), (3.0, 3.6)], 0.25, 0.5, |t| {
            seen.push(t);
            true
        });
        let want = [1.125, 1.375, 1.625, 1.875, 3.125, 3.375];
        assert_eq!(seen.len(), want.len(), "{seen:?}");
        for (a, b) in seen.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{seen:?}");
        }
    }

    /// `Jittered` lays steps of `h` from `t0`, clipped to the span, each visited at the
    /// fraction `u` of its length; `Even` cuts the span into equal steps; both cover it
    /// exactly, in order.
    #[test]
    fn steps_cover_the_span_in_order() {
        let d = Vec3::X;
        let mut seen = Vec::new();
        let steps = Steps::Jittered { h: 0.5, u: 0.3 };
        march(&[], Vec3::ZERO, d, (1.0, 2.4), steps, |s| {
            seen.push((s.start, s.start + s.dt));
            assert!((s.t - (s.start + 0.3 * s.dt)).abs() < 1e-6);
            Walk::Continue
        });
        let want = [(1.0, 1.5), (1.5, 2.0), (2.0, 2.4)];
        assert_eq!(seen.len(), want.len(), "{seen:?}");
        for (a, b) in seen.iter().zip(want) {
            assert!(
                (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6,
                "{seen:?}"
            );
        }
        let mut n = 0;
        let mut total = 0.0;
        march(&[], Vec3::ZERO, d, (0.0, 1.0), Steps::Even(0.3), |s| {
            n += 1;
            total += s.dt;
            assert!((s.dt - 0.25).abs() < 1e-6);
            Walk::Continue
        });
        assert_eq!(n, 4);
        assert!((total - 1.0f32).abs() < 1e-6);
    }
}
