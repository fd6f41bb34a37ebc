//! The translational Hessian of a surface record's irradiance from its hemisphere samples,
//! and the elliptical valid region it gives (Schwarzhaupt, Jensen, Jarosz, "Practical
//! Hessian-based error control for irradiance caching", SIGGRAPH Asia 2012).
//!
//! **Per-sample patch.** Sample j leaves the record x (normal n) along ω_j and first hits
//! a surface at `y_j = x + r_j ω_j` (normal m_j), carrying `e_j = π L_j / N` of the
//! record's irradiance. Seen as a small flat patch of fixed area at y_j, its irradiance at
//! `x + Δ` (Δ in the tangent plane, the normal kept) is, with `v = y_j − x − Δ`,
//!
//! `E_j(Δ) = e_j g(v)/g(v₀)`, `g(v) = (n·v) |m_j·v| / |v|⁴`
//!
//! (`g(v) = (n·v)/|v|³` for a vertex without a surface normal), the equivalent source of
//! [`crate::cache::surface_record::SurfaceSource`]. Because n is orthogonal to the tangent
//! directions u, w ∈ {t, b}, with `a = n·v`, `b = m'·v` (m' = ±m_j, b > 0) and
//! `s = |v|^{-k}`:
//!
//! - k = 4 (patch): `∂²g/∂u∂w = a [(m'·u) ∂_w s + (m'·w) ∂_u s] + a b ∂²_{uw} s`,
//!   `∂g/∂u = −a [s (m'·u) + b ∂_u s]`;
//! - k = 3 (no normal): `∂²g/∂u∂w = a ∂²_{uw} s`, `∂g/∂u = −a ∂_u s`;
//!
//! with `∂_u s = −k |v|^{−k−2} (v·u)` and
//! `∂²_{uw} s = −k |v|^{−k−2} (u·w) + k (k + 2) |v|^{−k−4} (v·u)(v·w)` (a derivative with
//! respect to Δ is minus the one with respect to v; the second derivative is the same).
//!
//! **Radiometric Hessian** (`surface_hessian = "radiometric"`, the default; the sum of
//! the patches' Hessians, luminance):
//! `H = Σ_j lum(e_j) ∇²g(v_j)/g(v_j)`. It is an unbiased estimate of the Hessian of the
//! irradiance from unoccluded surfaces: each term is the estimator of `∫ L ∇² (cos cos/d²) dA`
//! for a cosine-distributed direction.
//!
//! **Occlusion-aware Hessian** (`surface_hessian = "occlusion"`). The radiometric sum ignores the occlusion changes a move
//! brings (near geometry sliding over far geometry) and cancels between patches of
//! different sign; a black occluder contributes nothing. The occlusion-aware bound takes
//! every sample with the record's mean share `ē = lum(E)/N` (so a black occluder counts
//! like any other surface), at the nearest hit distance of its stratum and the four
//! neighbouring strata of the stratified grid, `r'_j = min(r_j, r_neighbours)` (the
//! nearest occluding edge next to it), and sums the matrix absolute values (no
//! cancellation): `H_occ = Σ_j ē |∇²g(ω_j r'_j)/g(ω_j r'_j)|`, `|A| = Q |Λ| Qᵀ`.
//!
//! **Valid region.** Records extrapolate to first order, `E(Δ) ≈ E + ∇E·Δ`, whose error is
//! the second-order term `½ ΔᵀHΔ`. Along the eigenvectors q_i of H (eigenvalues λ_i) the
//! region is an ellipse of semi-axes R_i; over an ellipse the mean of x_i² is R_i²/4, so
//! the mean error is `(|λ₁| R₁² + |λ₂| R₂²)/8`. Asking each axis for half the tolerance
//! `ε E` (ε relative, `surface_threshold`, E the record's luminance):
//!
//! `|λ_i| R_i² / 8 ≤ ε E / 2  ⇔  R_i = sqrt(4 ε E / |λ_i|)`,
//!
//! clamped to `[surface_min_radius, surface_max_radius]` × the surfaces' diagonal.

pub use crate::scene::HessianBound as Bound;
use glam::Vec3;

/// One hemisphere sample of a record as the Hessian sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HemisphereSample {
    /// Unit direction from the record.
    pub direction: Vec3,
    /// Distance to the first hit, `f32::INFINITY` for a ray that left the scene.
    pub distance: f32,
    /// The hit surface's normal (either orientation), `None` for a vertex in a medium.
    pub normal: Option<Vec3>,
    /// The sample's contribution to the record's irradiance, `π L / N` (RGB).
    pub e: Vec3,
}

/// A symmetric 2×2 matrix `[[xx, xy], [xy, yy]]` in a record's tangent frame (t, b).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sym2 {
    pub xx: f64,
    pub xy: f64,
    pub yy: f64,
}

impl Sym2 {
    fn add(self, o: Sym2) -> Sym2 {
        Sym2 {
            xx: self.xx + o.xx,
            xy: self.xy + o.xy,
            yy: self.yy + o.yy,
        }
    }

    fn scale(self, k: f64) -> Sym2 {
        Sym2 {
            xx: k * self.xx,
            xy: k * self.xy,
            yy: k * self.yy,
        }
    }

    /// Eigenvalues `λ± = (xx + yy)/2 ± sqrt(((xx − yy)/2)² + xy²)` and the angle θ of λ+'s
    /// eigenvector `(cos θ, sin θ)`, `θ = ½ atan2(2 xy, xx − yy)`.
    pub fn eigen(self) -> ([f64; 2], f64) {
        let m = 0.5 * (self.xx + self.yy);
        let d = (0.25 * (self.xx - self.yy).powi(2) + self.xy * self.xy).sqrt();
        let theta = 0.5 * (2.0 * self.xy).atan2(self.xx - self.yy);
        ([m + d, m - d], theta)
    }

    /// The matrix absolute value `Q |Λ| Qᵀ`.
    pub fn abs(self) -> Sym2 {
        let ([l1, l2], th) = self.eigen();
        let (s, c) = th.sin_cos();
        let (a1, a2) = (l1.abs(), l2.abs());
        Sym2 {
            xx: a1 * c * c + a2 * s * s,
            xy: (a1 - a2) * c * s,
            yy: a1 * s * s + a2 * c * c,
        }
    }
}

/// The normalised derivatives of one patch at `v₀ = y − x` (record normal `n`, tangent
/// frame `t`, `b`): `(∇g/g, ∇²g/g)` with respect to the tangent offset Δ (see the module
/// documentation); `None` when the patch is behind the record or seen edge-on.
pub fn patch_derivatives(
    v0: Vec3,
    m: Option<Vec3>,
    n: Vec3,
    t: Vec3,
    b: Vec3,
) -> Option<([f64; 2], Sym2)> {
    let (v, n, t, b) = (v0.as_dvec3(), n.as_dvec3(), t.as_dvec3(), b.as_dvec3());
    let l2 = v.length_squared();
    let a = n.dot(v);
    if !(l2 > 1e-24 && a > 1e-9 * l2.sqrt()) {
        return None;
    }
    let u = [t, b];
    let vu = [v.dot(t), v.dot(b)];
    let (k, mm) = match m {
        Some(m) => {
            let m = m.as_dvec3();
            let m = if m.dot(v) < 0.0 { -m } else { m };
            if m.dot(v) <= 1e-9 * l2.sqrt() {
                return None;
            }
            (4.0, Some(m))
        }
        None => (3.0, None),
    };
    // s = |v|^{-k} and its derivatives with respect to v along the tangent directions.
    let s = l2.powf(-0.5 * k);
    let ds = |i: usize| -k * s / l2 * vu[i];
    let dds = |i: usize, j: usize| {
        -k * s / l2 * u[i].dot(u[j]) + k * (k + 2.0) * s / (l2 * l2) * vu[i] * vu[j]
    };
    let (g, grad, hess): (f64, [f64; 2], [[f64; 2]; 2]) = match mm {
        Some(m) => {
            let bm = m.dot(v);
            let mu = [m.dot(t), m.dot(b)];
            let h = |i: usize, j: usize| a * (mu[i] * ds(j) + mu[j] * ds(i)) + a * bm * dds(i, j);
            (
                a * bm * s,
                [0, 1].map(|i| -a * (s * mu[i] + bm * ds(i))),
                [[h(0, 0), h(0, 1)], [h(1, 0), h(1, 1)]],
            )
        }
        None => (
            a * s,
            [0, 1].map(|i| -a * ds(i)),
            [
                [a * dds(0, 0), a * dds(0, 1)],
                [a * dds(1, 0), a * dds(1, 1)],
            ],
        ),
    };
    Some((
        [grad[0] / g, grad[1] / g],
        Sym2 {
            xx: hess[0][0] / g,
            xy: hess[0][1] / g,
            yy: hess[1][1] / g,
        },
    ))
}

/// What the record keeps from its samples: the irradiance gradient of the patch model
/// `∇E = Σ_j e_j ∇g_j/g_j` (RGB per tangent axis; patches closer than `near` are held
/// constant, their 1/d terms dominate and are noise) and the Hessian of the [`Bound`]
/// (`Radiometric`: `H = Σ_j lum(e_j) ∇²g_j/g_j`; `Occlusion`: `H_occ = Σ_j ē |∇²g_j/g_j|`
/// at the neighbourhood's nearest hit distance).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub gradient: [Vec3; 2],
    pub hessian: Sym2,
}

/// The gradient and Hessian at the record (normal `n`, frame `t`, `b`) from its samples
/// laid out on the `side × side` stratified grid (`samples[i + side·j]`, i along
/// `u1` (radius of the cosine map), j along `u2` (azimuth, wrapping); `None` for a
/// stratum without a sample). `mean_share` is ē for the occlusion bound.
pub fn estimate(
    samples: &[Option<HemisphereSample>],
    side: usize,
    n: Vec3,
    (t, b): (Vec3, Vec3),
    bound: Bound,
    mean_share: f32,
    near: f32,
) -> Estimate {
    let mut gradient = [Vec3::ZERO; 2];
    let mut hessian = Sym2::default();
    let dist = |i: usize, j: usize| {
        samples
            .get(i + side * j)
            .copied()
            .flatten()
            .map_or(f32::INFINITY, |s| s.distance)
    };
    for (k, s) in samples.iter().enumerate() {
        let Some(s) = s else { continue };
        let lum = crate::surface::luminance(s.e) as f64;
        if s.distance.is_finite()
            && let Some((g, h)) = patch_derivatives(s.direction * s.distance, s.normal, n, t, b)
        {
            if s.distance >= near {
                gradient[0] += s.e * g[0] as f32;
                gradient[1] += s.e * g[1] as f32;
            }
            if bound == Bound::Radiometric {
                hessian = hessian.add(h.scale(lum));
            }
        }
        if bound == Bound::Occlusion {
            let (i, j) = (k % side, k / side);
            let mut r = s.distance;
            if i > 0 {
                r = r.min(dist(i - 1, j));
            }
            if i + 1 < side {
                r = r.min(dist(i + 1, j));
            }
            r = r
                .min(dist(i, (j + 1) % side))
                .min(dist(i, (j + side - 1) % side));
            let normal = if r == s.distance { s.normal } else { None };
            if r.is_finite()
                && let Some((_, h)) = patch_derivatives(s.direction * r, normal, n, t, b)
            {
                hessian = hessian.add(h.abs().scale(mean_share as f64));
            }
        }
    }
    Estimate { gradient, hessian }
}

/// The ellipse's semi-axes `R_i = sqrt(4 ε E / |λ_i|)` (λ₁ ≥ λ₂ the eigenvalues of
/// `hessian`, E the record's luminance, ε `threshold`), clamped to `[min_r, max_r]`, and
/// the angle θ of the first axis `(cos θ, sin θ)` in the tangent frame.
pub fn radii(hessian: Sym2, e: f32, threshold: f32, min_r: f32, max_r: f32) -> ([f32; 2], f32) {
    let (l, theta) = hessian.eigen();
    let tol = 4.0 * threshold as f64 * e.max(0.0) as f64;
    let r = l.map(|li| {
        let li = li.abs();
        let r = if li > 0.0 {
            (tol / li).sqrt()
        } else {
            f64::INFINITY
        };
        if r.is_nan() {
            min_r
        } else {
            (r as f32).clamp(min_r, max_r)
        }
    });
    (r, theta as f32)
}
