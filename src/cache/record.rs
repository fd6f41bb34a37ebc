//! A volume record: scalar irradiance E_4π at a point with its 18-axis zone and
//! per-axis second-order fits, and how it is shaped from its equivalent sources.

use super::sources;
use super::zone::{self, AXES, AXIS_DIRECTIONS};
use crate::scene::ZoneShape;
use crate::surface::luminance;
use glam::Vec3;

/// A volume irradiance record.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeRecord {
    pub position: Vec3,
    /// E_4π (RGB), W/m².
    pub irradiance: Vec3,
    pub lengths: [f32; AXES],
    pub max_length: f32,
    pub g1: [Vec3; AXES],
    pub g2: [Vec3; AXES],
    /// A spherical zone of radius `max_length` (`zone = "spherical"`) instead of the
    /// polyhedron of the 18 axis ends.
    pub sphere: bool,
}

/// Relative difference of two RGB values by luminance.
fn rel_err(fit: Vec3, truth: Vec3) -> f32 {
    let t = luminance(truth).abs();
    let f = luminance(fit);
    (f - t).abs() / t.max(1e-12)
}

/// How a volume record's zone is shaped ([`VolumeRecord::shape`]).
#[derive(Clone, Copy, Debug)]
pub struct ZoneParams {
    /// The interpolation-error test's threshold (relative, luminance).
    pub threshold: f32,
    /// At most this many halvings of an axis.
    pub max_halvings: u32,
    /// Adaptive (one length per axis) or spherical (one length for all).
    pub shape: ZoneShape,
}

impl VolumeRecord {
    /// Shapes a record from its sources: axis k starts at `initial[k]` and is halved
    /// (at most `p.max_halvings` times) while the second-order fit from d/2 and d misses
    /// the equivalent-source value at d/4 or 3d/4 by more than `p.threshold` (relative,
    /// luminance). Spherical zones use one length for all axes, min of `initial`,
    /// shortened until every axis passes.
    /// `e_at(p)` re-estimates E at p (equivalent sources, and exact transmittance for
    /// delta lights).
    ///
    /// With `gradient = Some(g)` (`[cache] gradients = "analytic"`), the lengths are chosen
    /// by the same test (where the sources' model stops being quadratic), but the values
    /// inside follow the first-order `E_R + g(k) Δ` with the sources' analytic gradient at
    /// the centre (`sources::gradient_along`) instead of the second-order fit: the fit
    /// through d/2 and d carries the model's convexity away from the centre.
    pub fn shape(
        position: Vec3,
        irradiance: Vec3,
        e_at: impl Fn(Vec3) -> Vec3,
        gradient: Option<&dyn Fn(usize) -> Vec3>,
        initial: [f32; AXES],
        p: &ZoneParams,
    ) -> VolumeRecord {
        let ZoneParams {
            threshold,
            max_halvings,
            shape,
        } = *p;
        let e_at = |k: usize, d: f32| e_at(position + AXIS_DIRECTIONS[k] * d);
        let axis_ok = |k: usize, d: f32| -> (bool, Vec3, Vec3) {
            let (ea, eb) = (e_at(k, 0.5 * d), e_at(k, d));
            let (g1, g2) = sources::fit(irradiance, ea, eb, d);
            let ok = [0.25f32, 0.75].iter().all(|&f| {
                let truth = e_at(k, f * d);
                rel_err(sources::eval_fit(irradiance, g1, g2, f * d), truth) <= threshold
            });
            match gradient {
                Some(g) => (ok, g(k), Vec3::ZERO),
                None => (ok, g1, g2),
            }
        };
        let mut lengths = initial;
        let mut g1 = [Vec3::ZERO; AXES];
        let mut g2 = [Vec3::ZERO; AXES];
        match shape {
            ZoneShape::Adaptive => {
                // Halving d reuses two of the four values: the new d is the old d/2 and
                // the new d/2 the old d/4 (the same points, so the same values).
                for k in 0..AXES {
                    let mut d = lengths[k];
                    let (mut e_half, mut e_full) = (e_at(k, 0.5 * d), e_at(k, d));
                    let mut passed = false;
                    for h in 0..=max_halvings {
                        let (e_q1, e_q3) = (e_at(k, 0.25 * d), e_at(k, 0.75 * d));
                        let (a, b) = sources::fit(irradiance, e_half, e_full, d);
                        let ok = [(0.25f32, e_q1), (0.75, e_q3)].iter().all(|&(f, truth)| {
                            rel_err(sources::eval_fit(irradiance, a, b, f * d), truth) <= threshold
                        });
                        if ok {
                            (g1[k], g2[k]) = (a, b);
                            passed = true;
                            break;
                        }
                        if h == max_halvings {
                            break;
                        }
                        d *= 0.5;
                        (e_full, e_half) = (e_half, e_q1);
                    }
                    lengths[k] = d;
                    if !passed {
                        // The fit is not trusted even at the shortest length: hold E constant.
                        (g1[k], g2[k]) = (Vec3::ZERO, Vec3::ZERO);
                    } else if let Some(g) = gradient {
                        (g1[k], g2[k]) = (g(k), Vec3::ZERO);
                    }
                }
            }
            ZoneShape::Spherical => {
                let mut d = initial.iter().copied().fold(f32::INFINITY, f32::min);
                for h in 0..=max_halvings {
                    let mut all = true;
                    for k in 0..AXES {
                        let (ok, a, b) = axis_ok(k, d);
                        g1[k] = a;
                        g2[k] = b;
                        all &= ok;
                    }
                    if all || h == max_halvings {
                        break;
                    }
                    d *= 0.5;
                }
                lengths = [d; AXES];
            }
        }
        let max_length = lengths.iter().copied().fold(0.0, f32::max);
        VolumeRecord {
            position,
            irradiance,
            lengths,
            max_length,
            g1,
            g2,
            sphere: shape == ZoneShape::Spherical,
        }
    }

    /// `Some((w, E))` when `p` is inside the zone: the weight `|RP'|/|RP| − 1` (a
    /// sphere's: `r/|RP| − 1`) and the barycentric blend of the three axes' fits, each evaluated at the same relative
    /// position `|RP|/|RP'|` of its own length.
    #[inline]
    pub fn lookup(&self, p: Vec3) -> Option<(f32, Vec3)> {
        let rp = p - self.position;
        let (w, b, rel) = if self.sphere {
            // Sphere of radius r: weight r/|RP| − 1; the sub-triangle's barycentrics
            // still blend the axes' fits.
            let r = self.max_length;
            let d = rp.length();
            if d >= r {
                return None;
            }
            let dir = if d < 1e-12 { Vec3::Z } else { rp / d };
            let b = zone::border(&self.lengths, dir);
            ((r / d.max(1e-12) - 1.0).min(1e12), b, d / r.max(1e-12))
        } else {
            let (w, b) = zone::weight(&self.lengths, self.max_length, rp)?;
            (w, b, rp.length() / b.distance.max(1e-12))
        };
        let mut e = Vec3::ZERO;
        for i in 0..3 {
            let k = b.axes[i];
            e += b.bary[i]
                * sources::eval_fit(
                    self.irradiance,
                    self.g1[k],
                    self.g2[k],
                    rel * self.lengths[k],
                );
        }
        Some((w, e))
    }

    /// The zone's axis-aligned bounding box. Inside each sub-triangle's cone the border
    /// is the flat triangle through three axis ends `S_k = R + a_k d_k`, so the zone is
    /// the union of the tetrahedra (R, S_i, S_j, S_k) and lies in the box of R and the
    /// 18 ends: `[R + min(0, min_k a_k d_k), R + max(0, max_k a_k d_k)]` per coordinate
    /// (much tighter than the sphere of the longest axis when one axis is long).
    pub fn bounding_box(&self) -> (Vec3, Vec3) {
        if self.sphere {
            let r = Vec3::splat(self.max_length);
            return (self.position - r, self.position + r);
        }
        let (mut lo, mut hi) = (Vec3::ZERO, Vec3::ZERO);
        for (dir, &l) in zone::AXIS_DIRECTIONS.iter().zip(&self.lengths) {
            lo = lo.min(*dir * l);
            hi = hi.max(*dir * l);
        }
        (self.position + lo, self.position + hi)
    }

    /// Whether `p` is inside the zone.
    #[inline]
    pub fn contains(&self, p: Vec3) -> bool {
        if self.sphere {
            return (p - self.position).length_squared() < self.max_length * self.max_length;
        }
        zone::weight(&self.lengths, self.max_length, p - self.position).is_some()
    }
}
