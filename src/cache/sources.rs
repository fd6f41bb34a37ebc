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

/// `e^x` for `x ≤ 88` (0 below −87), within 2 ulp of `f32::exp`, branch-free so that
/// loops over many sources vectorise: `e^x = 2^n e^r` with `n = round(x / ln 2)`,
/// `r = x − n ln 2` (ln 2 split in two parts, so r is exact to ~1e-10) and `e^r` on
/// `|r| ≤ ln2/2` by its degree-6 Taylor polynomial (remainder `r⁷/7! < 3e-9`). The
/// rounding adds 1.5·2²³ (so n sits in the low mantissa bits of the sum, which also
/// gives `2^n` by integer arithmetic on those bits).
#[inline(always)]
pub fn fast_exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    const SHIFTER: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 88.0);
    let y = x * LOG2E + SHIFTER;
    let n = y - SHIFTER;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // bits(y) = bits(SHIFTER) + n for |n| < 2²²; 2^n = (n + 127) << 23.
    let pow2 = y
        .to_bits()
        .wrapping_sub(SHIFTER.to_bits())
        .wrapping_add(127)
        << 23;
    p * f32::from_bits(pow2)
}

/// Lanes of [`SourceSet`]'s arrays (padded with sources of zero irradiance).
const LANES: usize = 8;

/// Block `k` of a padded array.
#[inline(always)]
fn lanes(v: &[f32], k: usize) -> [f32; LANES] {
    v[k * LANES..(k + 1) * LANES].try_into().expect("padded")
}

/// `acc_c += rgb_c[block k] · f` per channel c and lane.
#[inline(always)]
fn add_weighted(acc: &mut [[f32; LANES]; 3], rgb: &[Vec<f32>; 3], k: usize, f: &[f32; LANES]) {
    for (a, v) in acc.iter_mut().zip(rgb) {
        let w = lanes(v, k);
        for l in 0..LANES {
            a[l] += w[l] * f[l];
        }
    }
}

/// A record's equivalent sources laid out for evaluation (structure of arrays, padded
/// to [`LANES`]): the constant sources summed, the near and distant ones as separate
/// arrays, and the gradient at the centre as one matrix per channel.
#[derive(Clone, Debug, Default)]
pub struct SourceSet {
    centre: Vec3,
    constant: Vec3,
    near_pos: [Vec<f32>; 3],
    near_int: [Vec<f32>; 3],
    near_kappa: Vec<f32>,
    far_dir: [Vec<f32>; 3],
    far_irr: [Vec<f32>; 3],
    far_kappa: Vec<f32>,
    /// `M_c = Σ_i E_i,c(r) v_iᵀ` per channel c, so that `G1·a = (M_r a, M_g a, M_b a)`.
    gradient: [Vec3; 3],
}

impl SourceSet {
    /// The sources of the record at `centre`.
    pub fn new(centre: Vec3, sources: &[Source]) -> Self {
        let mut s = SourceSet {
            centre,
            ..Default::default()
        };
        for src in sources {
            let (e, v) = src.gradient_at_centre(centre);
            for c in 0..3 {
                s.gradient[c] += v * e[c];
            }
            match *src {
                Source::Constant { irradiance } => s.constant += irradiance,
                Source::Near {
                    position,
                    intensity,
                    kappa,
                } => s.push_near(position, intensity, kappa),
                Source::Distant {
                    direction,
                    irradiance,
                    kappa,
                } => s.push_far(direction, irradiance, kappa),
            }
        }
        // Padding: a unit distance and no intensity or irradiance add exactly 0.
        while !s.near_kappa.len().is_multiple_of(LANES) {
            s.push_near(centre + Vec3::X, Vec3::ZERO, 0.0);
        }
        while !s.far_kappa.len().is_multiple_of(LANES) {
            s.push_far(Vec3::X, Vec3::ZERO, 0.0);
        }
        s
    }

    fn push_near(&mut self, position: Vec3, intensity: Vec3, kappa: f32) {
        for c in 0..3 {
            self.near_pos[c].push(position[c]);
            self.near_int[c].push(intensity[c]);
        }
        self.near_kappa.push(kappa);
    }

    fn push_far(&mut self, direction: Vec3, irradiance: Vec3, kappa: f32) {
        for c in 0..3 {
            self.far_dir[c].push(direction[c]);
            self.far_irr[c].push(irradiance[c]);
        }
        self.far_kappa.push(kappa);
    }

    /// Re-estimated irradiance at `p`: `Σ_i E_i(p)` ([`Source::irradiance`]), summed in
    /// [`LANES`] independent lanes.
    pub fn irradiance(&self, p: Vec3) -> Vec3 {
        let mut acc = [[0.0f32; LANES]; 3];
        for k in 0..self.near_kappa.len() / LANES {
            let [px, py, pz] = self.near_pos.each_ref().map(|v| lanes(v, k));
            let kappa = lanes(&self.near_kappa, k);
            let mut f = [0.0f32; LANES];
            for l in 0..LANES {
                let (dx, dy, dz) = (px[l] - p.x, py[l] - p.y, pz[l] - p.z);
                let d2 = (dx * dx + dy * dy + dz * dz).max(1e-12);
                f[l] = fast_exp(-kappa[l] * d2.sqrt()) / d2;
            }
            add_weighted(&mut acc, &self.near_int, k, &f);
        }
        let q = p - self.centre;
        for k in 0..self.far_kappa.len() / LANES {
            let [wx, wy, wz] = self.far_dir.each_ref().map(|v| lanes(v, k));
            let kappa = lanes(&self.far_kappa, k);
            let mut f = [0.0f32; LANES];
            for l in 0..LANES {
                let s = q.x * wx[l] + q.y * wy[l] + q.z * wz[l];
                f[l] = fast_exp((kappa[l] * s).min(80.0));
            }
            add_weighted(&mut acc, &self.far_irr, k, &f);
        }
        self.constant
            + Vec3::new(
                acc[0].iter().sum(),
                acc[1].iter().sum(),
                acc[2].iter().sum(),
            )
    }

    /// `G1` along unit axis `a` ([`gradient_along`]).
    pub fn gradient_along(&self, a: Vec3) -> Vec3 {
        Vec3::new(
            self.gradient[0].dot(a),
            self.gradient[1].dot(a),
            self.gradient[2].dot(a),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{Rng, uniform_sphere};

    /// Relative error against the f64 exponential over the whole range, at most 3e-7
    /// (2 ulp of f32 is 2.4e-7; f32::exp itself is within 1 ulp).
    #[test]
    fn fast_exp_is_within_two_ulp_of_the_exponential() {
        let mut worst = 0.0f64;
        let n = 200_000;
        for i in 0..=n {
            let x = -87.0 + 175.0 * i as f32 / n as f32;
            let truth = (x as f64).exp();
            let err = ((fast_exp(x) as f64 - truth) / truth).abs();
            worst = worst.max(err);
        }
        assert!(worst < 3e-7, "worst relative error {worst:e}");
        assert_eq!(fast_exp(0.0), 1.0);
        assert!(fast_exp(-1000.0) < 1e-37);
    }

    /// The laid-out set gives the sum of its sources' irradiances and the same gradient
    /// (relative 1e-5: f32 sums of ~100 terms in another order, and the exponential).
    #[test]
    fn source_set_matches_the_sum_of_its_sources() {
        let mut rng = Rng::new(7);
        let r = Vec3::new(0.3, -0.2, 1.1);
        for case in 0..20 {
            let mut srcs = Vec::new();
            for i in 0..(13 + case * 7) {
                let e = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) + 0.01;
                let w = uniform_sphere(rng.uniform(), rng.uniform());
                let kappa = 5.0 * rng.uniform();
                srcs.push(match i % 3 {
                    0 => Source::Constant { irradiance: e },
                    1 => Source::near(r, r + w * (0.05 + rng.uniform()), e, kappa),
                    _ => Source::Distant {
                        direction: w,
                        irradiance: e,
                        kappa,
                    },
                });
            }
            let set = SourceSet::new(r, &srcs);
            for _ in 0..10 {
                let p = r + uniform_sphere(rng.uniform(), rng.uniform()) * (0.2 * rng.uniform());
                let (a, b) = (set.irradiance(p), irradiance(&srcs, r, p));
                assert!(
                    (a - b).abs().max_element() <= 1e-5 * b.max_element(),
                    "{a} vs {b}"
                );
                let axis = uniform_sphere(rng.uniform(), rng.uniform());
                let (g, h) = (set.gradient_along(axis), gradient_along(&srcs, r, axis));
                let scale = srcs
                    .iter()
                    .map(|s| s.gradient_at_centre(r))
                    .map(|(e, v)| e.max_element() * v.length())
                    .sum::<f32>();
                assert!((g - h).abs().max_element() <= 1e-5 * scale, "{g} vs {h}");
            }
        }
    }
}
