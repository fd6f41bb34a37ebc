//! Equivalent point sources and the second-order fits (METHOD.md §§2–3).
//!
//! A record's Monte Carlo estimate of the scalar irradiance `E_4π(x_R)` is a sum of
//! contributions `e_i`. Each becomes a source that re-estimates E near the record
//! without new paths:
//! - a **near source** at `x_i` (a scattering event in the medium, a surface hit, or a
//!   point light), at distance `d_i`, with the average extinction of its segment
//!   `κ_i = τ(x_R, x_i)/d_i`: `E_i(p) = I_i e^{−κ_i |x_i p|} / |x_i p|²`, with
//!   `I_i = e_i d_i² e^{κ_i d_i}` so that `E_i(x_R) = e_i`;
//! - a **distant source** in direction `ω_i` (environment, sun, escaped paths), with the
//!   average extinction κ_i of the escape path: moving p by δ shortens that path by δ·ω_i,
//!   so `E_i(p) = e_i e^{κ_i (p − x_R)·ω_i}`.
//!
//! Volume sources have no cosine term. Visibility between sources and p is not retested
//! (the axes are already limited by the distance to surfaces): a documented approximation.
//!
//! Second-order fit along an axis from `E_R`, `E_a = E(d/2)`, `E_b = E(d)`:
//! `E(Δ) = E_R + G1 Δ + G2 Δ²/2` with `G2 = 4(E_b − 2E_a + E_R)/d²` and
//! `G1 = (4E_a − E_b − 3E_R)/d` (the solution of the thesis' system 2.12).

use glam::Vec3;

/// One equivalent source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Source {
    /// A contribution held constant near the record (from events closer than the
    /// model's validity: a 1/d² source at d ≪ zone size would dominate the fits).
    Constant { irradiance: Vec3 },
    Near {
        position: Vec3,
        intensity: Vec3,
        kappa: f32,
    },
    Distant {
        direction: Vec3,
        irradiance: Vec3,
        kappa: f32,
    },
}

impl Source {
    /// A near source reproducing contribution `e` at the record centre `r`.
    pub fn near(r: Vec3, position: Vec3, e: Vec3, kappa: f32) -> Source {
        let d = (position - r).length().max(1e-6);
        Source::Near {
            position,
            intensity: e * d * d * (kappa * d).min(80.0).exp(),
            kappa,
        }
    }

    /// This source's irradiance at `p` (record centre `r`).
    #[inline]
    pub fn irradiance(&self, r: Vec3, p: Vec3) -> Vec3 {
        match *self {
            Source::Constant { irradiance } => irradiance,
            Source::Near {
                position,
                intensity,
                kappa,
            } => {
                let d2 = (position - p).length_squared().max(1e-12);
                intensity * ((-kappa * d2.sqrt()).exp() / d2)
            }
            Source::Distant {
                direction,
                irradiance,
                kappa,
            } => irradiance * (kappa * (p - r).dot(direction)).min(80.0).exp(),
        }
    }
}

impl Source {
    /// `∇E_i` at the record centre `r` as `(E_i(r), v)` with `∇E_i = E_i(r) ⊗ v`:
    /// a near source at unit direction u, distance d: `v = (κ + 2/d) u`
    /// (from `E_i(p) = I e^{−κ|x_i p|}/|x_i p|²`); a distant one in direction ω: `v = κ ω`;
    /// a constant one: `v = 0`.
    pub fn gradient_at_centre(&self, r: Vec3) -> (Vec3, Vec3) {
        match *self {
            Source::Constant { irradiance } => (irradiance, Vec3::ZERO),
            Source::Near {
                position, kappa, ..
            } => {
                let e = self.irradiance(r, r);
                let to = position - r;
                let d = to.length().max(1e-6);
                (e, to / d * (kappa + 2.0 / d))
            }
            Source::Distant {
                direction,
                irradiance,
                kappa,
            } => (irradiance, direction * kappa),
        }
    }
}

/// `G1` along unit axis `a`: `Σ_i E_i(r) (v_i · a)` ([`Source::gradient_at_centre`]).
pub fn gradient_along(sources: &[Source], r: Vec3, a: Vec3) -> Vec3 {
    sources
        .iter()
        .map(|s| {
            let (e, v) = s.gradient_at_centre(r);
            e * v.dot(a)
        })
        .sum()
}

/// Re-estimated irradiance at `p` from all sources of the record at `r`.
pub fn irradiance(sources: &[Source], r: Vec3, p: Vec3) -> Vec3 {
    sources.iter().map(|s| s.irradiance(r, p)).sum()
}

/// Second-order coefficients (G1, G2) along an axis of length `d` from E at 0, d/2 and d.
#[inline]
pub fn fit(e_r: Vec3, e_a: Vec3, e_b: Vec3, d: f32) -> (Vec3, Vec3) {
    let g2 = (e_b - 2.0 * e_a + e_r) * (4.0 / (d * d));
    let g1 = (4.0 * e_a - e_b - 3.0 * e_r) / d;
    (g1, g2)
}

/// The fitted value `E_R + G1 Δ + G2 Δ²/2`, clamped at 0.
#[inline]
pub fn eval_fit(e_r: Vec3, g1: Vec3, g2: Vec3, delta: f32) -> Vec3 {
    (e_r + g1 * delta + g2 * (0.5 * delta * delta)).max(Vec3::ZERO)
}
