//! Surface irradiance records (METHOD.md §2): ARIC's adaptive 8-sector records with
//! second-order translation and rotation gradients, the circular MDIC/HMDIC baselines
//! with Ward's weight, and the elliptical Hessian-spaced baseline
//! ([`SurfaceShape::Elliptic`], its Hessian in [`super::surface_hessian`]). The
//! second-order fits are [`sources::fit`] and [`sources::eval_fit`], shared with the
//! volume records; the tree is [`SphereTree`].
//!
//! **Equivalent sources on surfaces.** Each contribution `e_i` of a record's estimate
//! (a hemisphere path, or a light sample) whose first vertex is `x_i`, at distance `d_i`
//! in direction `ω_i`, becomes a point source `I_i = e_i d_i² / (n_R·ω_i)`. At a point p
//! with normal n: `E_i(p, n) = I_i ρ_i (n·ω'_i) / d'_i²` (0 if `n·ω'_i ≤ 0`), with
//! `ρ_i = cos α'/cos α` the change of the cosine at the source's own surface normal
//! (diffuse reflector, seen from either side, or Lambertian emitter, dark behind; 1 for
//! a medium vertex).
//! Sources closer than the record's minimum radius are held constant (their 1/d² would
//! dominate the fits), and distant ones (escaped paths, sun) keep their direction:
//! `E_i = e_i (n·ω_i)/(n_R·ω_i)`. Visibility between the sources and p is **not**
//! retested (V = 1): the axes are already limited by the nearest hits in their sector,
//! a documented approximation (the thesis tests V; shadows cast by occluders farther
//! than the axis length but between p and a source are missed by the fits, and caught
//! only by the shortening test's own samples, which share the approximation).

use super::sources;
use super::surface_zone::{self, SECTORS};
use super::tree::SphereTree;
use crate::surface::luminance;
use glam::Vec3;

/// One equivalent source of a surface record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SurfaceSource {
    Constant {
        irradiance: Vec3,
    },
    Near {
        position: Vec3,
        intensity: Vec3,
        /// The source's surface normal, oriented toward the record, and `cos α` toward it.
        normal: Option<(Vec3, f32)>,
        /// A point sampled on a one-sided Lambertian emitter ([`SurfaceSource::emitter`]):
        /// dark seen from behind. A diffuse reflector's patch has the same radiance in
        /// every direction and is seen from either side.
        emitter: bool,
    },
    Distant {
        direction: Vec3,
        irradiance: Vec3,
        /// `n_R·ω` at the record.
        cos_r: f32,
    },
}

impl SurfaceSource {
    /// The source reproducing `e` at record `(r, n_r)` from a first vertex at `position`
    /// (with surface normal `normal`, if on a surface); constant closer than `near`.
    pub fn new(
        r: Vec3,
        n_r: Vec3,
        position: Vec3,
        normal: Option<Vec3>,
        e: Vec3,
        near: f32,
    ) -> Self {
        let v = position - r;
        let d = v.length();
        let w = v / d.max(1e-12);
        let c = n_r.dot(w);
        if d < near || c <= 1e-3 {
            return SurfaceSource::Constant { irradiance: e };
        }
        // The normal is oriented along ω (record → source): m'·ω = |cos α| > 0, and a
        // point p sees the side the record saw iff m'·(p → source) > 0.
        SurfaceSource::Near {
            position,
            intensity: e * (d * d / c),
            normal: normal.map(|m| {
                let m = if m.dot(w) < 0.0 { -m } else { m };
                (m, m.dot(w).max(1e-3))
            }),
            emitter: false,
        }
    }

    /// A source for a point sampled on a Lambertian emitter (normal `normal`) seen from
    /// the record: as [`SurfaceSource::new`], and 0 on the side the emitter does not
    /// face as seen from the record (one-sided emitters: the record saw its emitting
    /// side). Neither kind clamps `ρ = cos α'/cos α`: a clamp at 4 capped the rise of the
    /// light on a wall below a ceiling panel (cos α' grows from ≈ 0 at the ceiling; the
    /// records at the top of the Cornell box's walls predicted 0.4 where the truth is
    /// 1.1), and on reflectors it darkened records next to concave edges, where the
    /// neighbouring wall is seen at grazing angles (128×128 box, ARIC rungs: 4.09 →
    /// 3.46 %, 2.11 → 1.84 %, 1.45 → 1.29 % mean relative difference unclamped).
    pub fn emitter(
        r: Vec3,
        n_r: Vec3,
        position: Vec3,
        normal: Option<Vec3>,
        e: Vec3,
        near: f32,
    ) -> Self {
        let mut source = Self::new(r, n_r, position, normal, e, near);
        if let SurfaceSource::Near { emitter, .. } = &mut source {
            *emitter = true;
        }
        source
    }

    /// Irradiance at `p` with normal `n`.
    #[inline]
    pub fn irradiance(&self, p: Vec3, n: Vec3) -> Vec3 {
        match *self {
            SurfaceSource::Constant { irradiance } => irradiance,
            SurfaceSource::Near {
                position,
                intensity,
                normal,
                emitter,
            } => {
                let v = position - p;
                let d2 = v.length_squared().max(1e-12);
                let w = v / d2.sqrt();
                let c = n.dot(w);
                if c <= 0.0 {
                    return Vec3::ZERO;
                }
                let rho = match normal {
                    None => 1.0,
                    // An emitter point: its back side (as seen from the record) is dark.
                    Some((m, c0)) if emitter => m.dot(w).max(0.0) / c0,
                    Some((m, c0)) => m.dot(w).abs() / c0,
                };
                intensity * (rho * c / d2)
            }
            SurfaceSource::Distant {
                direction,
                irradiance,
                cos_r,
            } => irradiance * (n.dot(direction).max(0.0) / cos_r.max(1e-3)),
        }
    }
}

/// Re-estimated irradiance at `(p, n)` from all sources.
pub fn irradiance(srcs: &[SurfaceSource], p: Vec3, n: Vec3) -> Vec3 {
    srcs.iter().map(|s| s.irradiance(p, n)).sum()
}

/// The zone model of a surface record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SurfaceShape {
    /// ARIC: 8 axes, translation and rotation gradients, `w = (|RP''|/|Rp| − 1)(1 − α/α_max)`.
    Adaptive,
    /// MDIC/HMDIC: a disc of radius `lengths[0]`, constant E, Ward's weight
    /// `w = 1/(|Rp|/R + sqrt(1 − n·n_R))`, used when `w > 1/a`.
    Circular { a: f32 },
    /// Hessian-based spacing (`cache::surface_hessian`): an ellipse of semi-axes
    /// `radii` along `tangent` and `bitangent` (the Hessian's eigenvectors), first-order
    /// extrapolation `E + gradient[0] x + gradient[1] y` (x, y the tangent offsets along
    /// them, clamped at 0), and the error-controlled weight
    /// `w = (1 − ε̂(p)/ε̂_border)(1 − α/α_max)`, where the predicted error
    /// `ε̂(p) = ½ ΔᵀHΔ ∝ (x/R₁)² + (y/R₂)²` on the ellipse `R_i = sqrt(4 ε E/|λ_i|)`, so
    /// `w = (1 − (x/R₁)² − (y/R₂)²)(1 − α/α_max)`, used when positive.
    Elliptic {
        radii: [f32; 2],
        gradient: [Vec3; 2],
    },
}

/// Probe rays of a surface record's smoke test (temporal reuse): the centres of a 4×4
/// stratification of the cosine-weighted hemisphere (stratum `i + 4 j` holds
/// `u1 ∈ [i/4, (i+1)/4)`, `u2 ∈ [j/4, (j+1)/4)` of `sampling::cosine_hemisphere` in the
/// record's frame), then one toward its lights.
pub const SMOKE_PROBES: usize = 17;

/// Where a record's light came from, for the smoke test of temporal reuse: the share of
/// its irradiance (luminance) that arrived through each probe's stratum (the indirect
/// part) and from its lights (the direct part, probe 16, along `light_direction`, the
/// mean direction of the light samples weighted by their irradiance). The shares sum to
/// 1; a record without this knowledge spreads it evenly over the 16 strata.
#[derive(Clone, Copy, Debug)]
pub struct LightShares {
    pub shares: [f32; SMOKE_PROBES],
    pub light_direction: Vec3,
}

impl Default for LightShares {
    fn default() -> Self {
        let mut shares = [1.0 / 16.0; SMOKE_PROBES];
        shares[16] = 0.0;
        LightShares {
            shares,
            light_direction: Vec3::Z,
        }
    }
}

impl LightShares {
    /// Shares from the luminance that came through each stratum (`indirect`) and from
    /// the lights (`direct`, mean direction `toward`); even spread when all is 0.
    pub fn new(indirect: [f32; 16], direct: f32, toward: Vec3) -> Self {
        let total = indirect.iter().sum::<f32>() + direct;
        if !(total > 0.0 && total.is_finite()) {
            return LightShares::default();
        }
        let mut shares = [0.0; SMOKE_PROBES];
        for (s, e) in shares.iter_mut().zip(indirect) {
            *s = e / total;
        }
        shares[16] = direct / total;
        LightShares {
            shares,
            light_direction: toward.try_normalize().unwrap_or(Vec3::Z),
        }
    }
}

/// A surface irradiance record.
#[derive(Clone, Debug)]
pub struct SurfaceRecord {
    pub position: Vec3,
    pub normal: Vec3,
    pub tangent: Vec3,
    pub bitangent: Vec3,
    /// Irradiance (RGB), W/m²: direct + indirect (ARIC) or indirect only (MDIC, HMDIC,
    /// Hessian).
    pub irradiance: Vec3,
    pub lengths: [f32; SECTORS],
    /// Bounding radius: longest axis (adaptive) or a·R (circular).
    pub max_length: f32,
    pub g1: [Vec3; SECTORS],
    pub g2: [Vec3; SECTORS],
    /// Rotation fits per axis, in radians of tilt toward the axis.
    pub r1: [Vec3; SECTORS],
    pub r2: [Vec3; SECTORS],
    /// Largest normal difference accepted, radians.
    pub alpha_max: f32,
    pub shape: SurfaceShape,
    /// Where its light came from (temporal reuse's smoke test).
    pub light_shares: LightShares,
}

fn rel_err(fit: Vec3, truth: Vec3) -> f32 {
    let t = luminance(truth).abs();
    (luminance(fit) - t).abs() / t.max(1e-12)
}

/// Inputs of [`SurfaceRecord::shape`].
pub struct ShapeParams {
    pub threshold: f32,
    pub max_halvings: u32,
    pub alpha_max: f32,
    /// Fit rotation gradients (ARIC).
    pub rotation: bool,
}

impl SurfaceRecord {
    /// An ARIC record: axis k starts at `initial[k]` and is halved (at most `max_halvings`
    /// times) while the second-order fit from d/2 and d misses the equivalent-source value
    /// at d/4 or 3d/4 by more than `threshold` (relative, luminance); after the last
    /// halving the axis holds E constant. Rotation fits from tilts α_max/2 and α_max.
    /// `e_at(p, n)` is called once per distinct point of each axis.
    pub fn shape(
        position: Vec3,
        normal: Vec3,
        irradiance: Vec3,
        e_at: impl Fn(Vec3, Vec3) -> Vec3,
        initial: [f32; SECTORS],
        p: &ShapeParams,
    ) -> SurfaceRecord {
        let (tangent, bitangent) = crate::sampling::basis(normal);
        let dir = |k: usize| {
            let (c, s) = surface_zone::axis(k);
            tangent * c + bitangent * s
        };
        let mut lengths = initial;
        let mut g1 = [Vec3::ZERO; SECTORS];
        let mut g2 = [Vec3::ZERO; SECTORS];
        let mut r1 = [Vec3::ZERO; SECTORS];
        let mut r2 = [Vec3::ZERO; SECTORS];
        for k in 0..SECTORS {
            let a = dir(k);
            // Values along the axis, memoised: a halving reuses E(d/2) and E(d/4) as the
            // new E(d') and E(d'/2) (power-of-two scalings are exact in floating point).
            let memo = std::cell::RefCell::new(Vec::<(f32, Vec3)>::new());
            let at = |d: f32| {
                if let Some(&(_, v)) = memo.borrow().iter().find(|(t, _)| *t == d) {
                    return v;
                }
                let v = e_at(position + a * d, normal);
                memo.borrow_mut().push((d, v));
                v
            };
            let mut d = lengths[k];
            for h in 0..=p.max_halvings {
                let (ea, eb) = (at(0.5 * d), at(d));
                let (x, y) = sources::fit(irradiance, ea, eb, d);
                let ok = [0.25f32, 0.75].iter().all(|&f| {
                    rel_err(sources::eval_fit(irradiance, x, y, f * d), at(f * d)) <= p.threshold
                });
                g1[k] = x;
                g2[k] = y;
                if ok {
                    break;
                }
                if h == p.max_halvings {
                    g1[k] = Vec3::ZERO;
                    g2[k] = Vec3::ZERO;
                    break;
                }
                d *= 0.5;
            }
            lengths[k] = d;
            if p.rotation && p.alpha_max > 0.0 {
                let tilt = |al: f32| e_at(position, (normal * al.cos() + a * al.sin()).normalize());
                let (x, y) = sources::fit(
                    irradiance,
                    tilt(0.5 * p.alpha_max),
                    tilt(p.alpha_max),
                    p.alpha_max,
                );
                r1[k] = x;
                r2[k] = y;
            }
        }
        let max_length = lengths.iter().copied().fold(0.0, f32::max);
        SurfaceRecord {
            position,
            normal,
            tangent,
            bitangent,
            irradiance,
            lengths,
            max_length,
            g1,
            g2,
            r1,
            r2,
            alpha_max: p.alpha_max,
            shape: SurfaceShape::Adaptive,
            light_shares: LightShares::default(),
        }
    }

    /// A circular record (MDIC/HMDIC) of radius `radius` and Ward parameter `a`.
    pub fn circular(position: Vec3, normal: Vec3, irradiance: Vec3, radius: f32, a: f32) -> Self {
        let (tangent, bitangent) = crate::sampling::basis(normal);
        SurfaceRecord {
            position,
            normal,
            tangent,
            bitangent,
            irradiance,
            lengths: [radius; SECTORS],
            // w > 1/a ⇔ |Rp|/R + sqrt(1 − n·n_R) < a: at most a·R away.
            max_length: a * radius,
            g1: [Vec3::ZERO; SECTORS],
            g2: [Vec3::ZERO; SECTORS],
            r1: [Vec3::ZERO; SECTORS],
            r2: [Vec3::ZERO; SECTORS],
            alpha_max: std::f32::consts::FRAC_PI_2,
            shape: SurfaceShape::Circular { a },
            light_shares: LightShares::default(),
        }
    }

    /// A Hessian-spaced record (`SurfaceShape::Elliptic`): semi-axis `radii[0]` along the
    /// tangent direction at angle `theta` in the frame `sampling::basis(normal)`,
    /// `radii[1]` across it, `gradient` the irradiance gradient along that frame's t and b
    /// (rotated into the ellipse's axes), normals accepted up to `alpha_max` radians.
    pub fn elliptic(
        position: Vec3,
        normal: Vec3,
        irradiance: Vec3,
        (radii, theta): ([f32; 2], f32),
        gradient: [Vec3; 2],
        alpha_max: f32,
    ) -> Self {
        let (t, b) = crate::sampling::basis(normal);
        let (s, c) = theta.sin_cos();
        let tangent = t * c + b * s;
        let bitangent = normal.cross(tangent).normalize();
        // Components of ∇E along the new axes: ∂E/∂q = ∇E·q with q in the (t, b) frame.
        let along = |q: Vec3| gradient[0] * q.dot(t) + gradient[1] * q.dot(b);
        let gradient = [along(tangent), along(bitangent)];
        SurfaceRecord {
            position,
            normal,
            tangent,
            bitangent,
            irradiance,
            lengths: [radii[0].max(radii[1]); SECTORS],
            max_length: radii[0].max(radii[1]),
            g1: [Vec3::ZERO; SECTORS],
            g2: [Vec3::ZERO; SECTORS],
            r1: [Vec3::ZERO; SECTORS],
            r2: [Vec3::ZERO; SECTORS],
            alpha_max,
            shape: SurfaceShape::Elliptic { radii, gradient },
            light_shares: LightShares::default(),
        }
    }

    /// Sets a circular record's radius R (`lengths`, `max_length = a·R`).
    fn set_radius(&mut self, radius: f32, a: f32) {
        self.lengths = [radius; SECTORS];
        self.max_length = a * radius;
    }

    /// `Some((w, E))` when `(p, n)` is inside the zone.
    #[inline]
    pub fn lookup(&self, p: Vec3, n: Vec3) -> Option<(f32, Vec3)> {
        let rp = p - self.position;
        let r2 = rp.length_squared();
        if r2 >= self.max_length * self.max_length {
            return None;
        }
        // Off the tangent plane (another surface, or the other side of a thin wall).
        if rp.dot(self.normal).abs() > 0.05 * self.max_length + 1e-6 {
            return None;
        }
        let cos_a = n.dot(self.normal).clamp(-1.0, 1.0);
        match self.shape {
            SurfaceShape::Circular { a } => {
                if cos_a <= 0.0 {
                    return None;
                }
                let w = 1.0 / (r2.sqrt() / self.lengths[0] + (1.0 - cos_a).max(0.0).sqrt());
                (w > 1.0 / a).then_some((w.min(1e6), self.irradiance))
            }
            SurfaceShape::Elliptic { radii, gradient } => {
                let alpha = cos_a.acos();
                if alpha >= self.alpha_max {
                    return None;
                }
                let (x, y) = (rp.dot(self.tangent), rp.dot(self.bitangent));
                let d2 = (x / radii[0]).powi(2) + (y / radii[1]).powi(2);
                let w = (1.0 - d2) * (1.0 - alpha / self.alpha_max);
                let e = (self.irradiance + gradient[0] * x + gradient[1] * y).max(Vec3::ZERO);
                (w > 0.0).then_some((w, e))
            }
            SurfaceShape::Adaptive => {
                let alpha = cos_a.acos();
                if alpha >= self.alpha_max {
                    return None;
                }
                let (x, y) = (rp.dot(self.tangent), rp.dot(self.bitangent));
                let (w, b) = surface_zone::weight(&self.lengths, self.max_length, x, y)?;
                let rel = r2.sqrt() / b.radius.max(1e-12);
                let e = self.irradiance;
                let tr = (1.0 - b.t)
                    * sources::eval_fit(e, self.g1[b.k1], self.g2[b.k1], rel * self.lengths[b.k1])
                    + b.t
                        * sources::eval_fit(
                            e,
                            self.g1[b.k2],
                            self.g2[b.k2],
                            rel * self.lengths[b.k2],
                        );
                let mut rot = Vec3::ZERO;
                if alpha > 1e-4 {
                    let (k1, tau) =
                        surface_zone::sector(n.dot(self.bitangent).atan2(n.dot(self.tangent)));
                    let k2 = (k1 + 1) % SECTORS;
                    let f = |k: usize| sources::eval_fit(e, self.r1[k], self.r2[k], alpha) - e;
                    rot = (1.0 - tau) * f(k1) + tau * f(k2);
                }
                let w = w * (1.0 - alpha / self.alpha_max);
                (w > 0.0).then_some((w.min(1e6), (tr + rot).max(Vec3::ZERO)))
            }
        }
    }
}

/// HMDIC's neighbour clamping (Křivánek et al. 2006): the radii of circular records obey
/// the triangle inequality `R_i ≤ R_j + |x_i − x_j|` for every pair, so that the radius
/// (the distance to geometry it stands for) varies by at most 1 per unit length. Records
/// `new_start..` are clamped in order against every earlier one, and each clamps the
/// earlier ones back: `R_i ← min(R_i, min_j R_j + d_ij)`, then `R_j ← min(R_j, R_i + d_ij)`
/// (`lengths` and `max_length = a·R` updated; adaptive records are left alone). A record
/// pair can only clamp when `d_ij < max(R_i, R_j)`, so a small radius near a corner now
/// shrinks its neighbours' discs too, which then cannot carry a corner-free irradiance
/// over it. The caller rebuilds the tree.
pub fn clamp_neighbours(records: &mut [SurfaceRecord], new_start: usize) {
    for i in new_start..records.len() {
        let SurfaceShape::Circular { a } = records[i].shape else {
            continue;
        };
        let xi = records[i].position;
        let mut ri = records[i].lengths[0];
        for r in &records[..i] {
            if matches!(r.shape, SurfaceShape::Circular { .. }) {
                ri = ri.min(r.lengths[0] + (r.position - xi).length());
            }
        }
        records[i].set_radius(ri, a);
        for r in &mut records[..i] {
            if let SurfaceShape::Circular { a: aj } = r.shape {
                let bound = ri + (r.position - xi).length();
                if r.lengths[0] > bound {
                    r.set_radius(bound, aj);
                }
            }
        }
    }
}

/// Surface records and their tree.
#[derive(Clone, Debug, Default)]
pub struct SurfaceCache {
    pub records: Vec<SurfaceRecord>,
    tree: SphereTree,
}

impl SurfaceCache {
    /// Adds records and rebuilds the tree.
    pub fn extend(&mut self, new: impl IntoIterator<Item = SurfaceRecord>) {
        self.extend_clamped(new, false);
    }

    /// Adds records, with HMDIC's [`clamp_neighbours`] when `clamp`, and rebuilds the tree.
    pub fn extend_clamped(&mut self, new: impl IntoIterator<Item = SurfaceRecord>, clamp: bool) {
        let start = self.records.len();
        self.records.extend(new);
        if clamp {
            clamp_neighbours(&mut self.records, start);
        }
        let c: Vec<Vec3> = self.records.iter().map(|r| r.position).collect();
        let r: Vec<f32> = self.records.iter().map(|r| r.max_length).collect();
        self.tree = SphereTree::build(&c, &r);
    }

    /// `Σ w E(p) / Σ w` over the records whose zone holds `(p, n)`; `None` when none does.
    pub fn interpolate(&self, p: Vec3, n: Vec3) -> Option<Vec3> {
        let mut sw = 0.0f32;
        let mut se = Vec3::ZERO;
        self.tree.point(p, |i| {
            if let Some((w, e)) = self.records[i as usize].lookup(p, n) {
                sw += w;
                se += w * e;
            }
        });
        (sw > 0.0).then(|| se / sw)
    }
}
