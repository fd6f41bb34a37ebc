//! The integral along a ray from the volume records (the render pass).
//!
//! **Render pass**: per sample, `L = ∫ T (σ_s E/4π + ε) dx + T(x_e, x_s) L_behind`, with
//! E interpolated from the records (0 where no zone covers the point, as the thesis),
//! integrated at voxel resolution (default) or by the trapezoid rule on control points
//! (entry, middle, exit of every zone the ray crosses, with trapezoids across the gaps
//! between zones, as the thesis draws them). The surface behind is shaded by the
//! path tracer's estimator unless `[cache] surfaces` names a surface cache.

use super::coverage;
use super::surface::{SegmentSmoke, SmokeSegments};
use super::volume::CachedVolume;
use crate::medium::Walk;
use crate::medium::march::{Steps, march};
use crate::sampling::Rng;
use crate::scene::Integration;
use crate::surface::luminance;
use glam::Vec3;
use std::f32::consts::PI;

/// One step of a ray's voxel-step profile, coefficients held at its sample point.
#[derive(Clone, Copy, Debug)]
pub(super) struct ProfilePoint {
    /// The step's sample point (at the fraction u of its length, `Steps::Dense`).
    pub(super) x: Vec3,
    pub(super) t: f32,
    pub(super) dt: f32,
    /// `∫_step T(x_e, x) dx` per channel, exact for constant coefficients:
    /// `T(x_e, step start) · (1 − e^{−σ_t dt})/σ_t` (→ `T·dt` as σ_t → 0).
    pub(super) tr: Vec3,
    pub(super) sigma_s: Vec3,
    pub(super) emission: Vec3,
}

impl<'a> CachedVolume<'a> {
    /// The render pass over the part `[t_e, t_s]` of a camera ray inside the media:
    /// `L = ∫ T (σ_s E/4π + ε) dx` with E from the records ([`lookup`](Self::lookup)),
    /// integrated at voxel resolution (`[cache] integration = "voxel"`) or by the
    /// thesis' trapezoid rule on the entry, middle and exit of every zone the ray crosses,
    /// gaps between zones bridged (`"trapezoid"`), and the transmittance `T(x_e, x_s)`
    /// across the span.
    pub fn camera_segment(
        &self,
        o: Vec3,
        d: Vec3,
        (te, ts): (f32, f32),
        rng: &mut Rng,
    ) -> (Vec3, Vec3) {
        let mut l = Vec3::ZERO;
        let (pts, tr) = self.profile(o, d, te, ts, rng.uniform());
        for p in &pts {
            l += p.tr * p.emission;
        }
        match self.settings.integration {
            Integration::Voxel => {
                for p in &pts {
                    if p.sigma_s != Vec3::ZERO {
                        l += p.tr * p.sigma_s * self.lookup(p.x, rng) / (4.0 * PI);
                    }
                }
            }
            Integration::Trapezoid => {
                // The thesis' rule: control points at the entry, middle and exit of every
                // zone the ray crosses, one trapezoid between each pair of neighbours (so
                // across the gaps between zones too), T accumulated from one point to the
                // next.
                let mut at: Vec<f32> = Vec::new();
                let zones = (self.cache).zone_intervals(o, d, te, ts, self.settings.bisections);
                for (a, b) in zones {
                    at.extend([a, 0.5 * (a + b), b]);
                }
                at.sort_by(f32::total_cmp);
                at.dedup();
                let (mut tau, mut prev) = (Vec3::ZERO, te);
                let ctrl: Vec<(f32, Vec3)> = at
                    .into_iter()
                    .map(|t| {
                        tau += self.tau_between(o, d, prev, t).0;
                        prev = t;
                        let x = o + d * t;
                        let ss = crate::medium::march::coefficients_at(&self.scene.media, x).1;
                        (t, (-tau).exp() * ss * self.lookup(x, rng) / (4.0 * PI))
                    })
                    .collect();
                l += coverage::trapezoid(&ctrl);
            }
        }
        (l, tr)
    }

    /// Optical depth (luminance) of all media along `[0, t]` (t clipped to the media
    /// box) toward a light, by `medium::march::shadow_depth` (steps of a voxel, finer
    /// where a voxel is optically deep, each read at the fraction `u` of its length; the
    /// march ends past τ = 30, where `e^{−τ}` < 1e−13), and the length it spans.
    pub(super) fn tau(&self, o: Vec3, d: Vec3, t: f32, u: f32) -> (f32, f32) {
        let Some((a, b)) = self.medium_span(o, d, t) else {
            return (0.0, t.min(1e30));
        };
        let tau = luminance(self.shadow_depth(o, d, (a, b), u));
        (tau, if t.is_finite() { t } else { b })
    }

    /// Optical depth (RGB) of all media along `[0, t]` (t clipped to the media box):
    /// [`tau`](Self::tau) per channel, for chromatic extinction.
    pub(super) fn tau_rgb(&self, o: Vec3, d: Vec3, t: f32, u: f32) -> Vec3 {
        let Some((a, b)) = self.medium_span(o, d, t) else {
            return Vec3::ZERO;
        };
        self.shadow_depth(o, d, (a, b), u)
    }

    /// An RGB optical depth as the cache uses it: per channel with chromatic extinction,
    /// otherwise its luminance in every channel (one exponential's worth of colour).
    pub(super) fn grey(&self, tau: Vec3) -> Vec3 {
        if self.chromatic {
            tau
        } else {
            Vec3::splat(luminance(tau))
        }
    }

    /// Optical depth (per channel; grey, the luminance, without chromatic extinction)
    /// from `x` toward a sun in direction `wi`, split at `near`: `(τ(x → x + near·wi),
    /// τ(x + near·wi → ∞))`, each by `medium::march::shadow_depth` at the midpoint.
    pub(super) fn sun_depths(&self, x: Vec3, wi: Vec3, near: f32) -> (Vec3, Vec3) {
        let Some((a, b)) = self.medium_span(x, wi, f32::INFINITY) else {
            return (Vec3::ZERO, Vec3::ZERO);
        };
        let cut = near.clamp(a, b);
        let near = if cut > a {
            self.grey(self.shadow_depth(x, wi, (a, cut), 0.5))
        } else {
            Vec3::ZERO
        };
        let far = if b > cut {
            self.grey(self.shadow_depth(x, wi, (cut, b), 0.5))
        } else {
            Vec3::ZERO
        };
        (near, far)
    }

    /// `medium::march::shadow_depth` over the scene's media with steps of [`step`](
    /// Self::step) (the smallest voxel).
    pub(super) fn shadow_depth(&self, o: Vec3, d: Vec3, span: (f32, f32), u: f32) -> Vec3 {
        let h = self.step / d.length();
        let media = &self.scene.media;
        if self.deep_voxels {
            crate::medium::march::shadow_depth(media, o, d, span, h, u, 30.0)
        } else {
            let mut tau = Vec3::ZERO;
            march(media, o, d, span, Steps::Jittered { h, u }, |s| {
                tau += s.sigma_t * s.dt;
                Walk::Continue
            });
            tau
        }
    }

    /// Optical depth (RGB) over `[t0, t1]` of the ray, one point per voxel.
    pub(super) fn tau_between(&self, o: Vec3, d: Vec3, t0: f32, t1: f32) -> (Vec3, f32) {
        let mut tau = Vec3::ZERO;
        if t1 > t0 {
            for m in &self.scene.media {
                tau += m.optical_depth(o, d, t0, t1, 1.0);
            }
        }
        (tau, t1 - t0)
    }

    /// Voxel-step profile of `[t_e, t_s]` (steps of a voxel, finer where a voxel is
    /// optically deep, none through empty majorant cells: `Steps::Dense`), each step's
    /// coefficients taken at the fraction `u` ∈ [0, 1) of its length, and the
    /// transmittance through the whole span (0 once it falls below 1e−9).
    pub(super) fn profile(
        &self,
        o: Vec3,
        d: Vec3,
        te: f32,
        ts: f32,
        u: f32,
    ) -> (Vec<ProfilePoint>, Vec3) {
        let mut pts = Vec::with_capacity(((ts - te) / self.step) as usize + 2);
        let tr = self.profile_each(o, d, (te, ts), u, self.step, |p| pts.push(p));
        (pts, tr)
    }

    /// [`profile`](Self::profile)'s steps (of length `h`) handed to `f` in order instead of
    /// collected; returns the span's transmittance.
    pub(super) fn profile_each(
        &self,
        o: Vec3,
        d: Vec3,
        (te, ts): (f32, f32),
        u: f32,
        h: f32,
        mut f: impl FnMut(ProfilePoint),
    ) -> Vec3 {
        let mut tr = Vec3::ONE;
        let media = &self.scene.media;
        let steps = if self.deep_voxels {
            Steps::Dense { h, u }
        } else {
            Steps::Jittered { h, u }
        };
        march(media, o, d, (te, ts), steps, |s| {
            let (st, dt) = (s.sigma_t, s.dt);
            // Grey extinction (smoke usually is): one exponential, not three.
            let step_tr = if st.x == st.y && st.y == st.z {
                Vec3::splat((-st.x * dt).exp())
            } else {
                (-st * dt).exp()
            };
            let integral = Vec3::select(
                st.cmpgt(Vec3::splat(1e-6)),
                (Vec3::ONE - step_tr) / st,
                Vec3::splat(dt),
            );
            f(ProfilePoint {
                x: s.x,
                t: s.t,
                dt,
                tr: tr * integral,
                sigma_s: s.sigma_s,
                emission: s.emission,
            });
            tr *= step_tr;
            // Past T = 1e−9 nothing further along the ray can show.
            if tr.max_element() < 1e-9 {
                tr = Vec3::ZERO;
                Walk::Stop
            } else {
                Walk::Continue
            }
        });
        tr
    }

    /// `∫ T σ_s E/(4π)` over a profile, from each point's interpolation sums
    /// `(Σ w_R, Σ w_R E_R)` (0 where no zone covers the point).
    pub(super) fn estimate(pts: &[ProfilePoint], sums: &[(f32, Vec3)]) -> Vec3 {
        pts.iter()
            .zip(sums)
            .filter(|(p, s)| p.sigma_s != Vec3::ZERO && s.0 > 0.0)
            .map(|(p, s)| p.tr * p.sigma_s * (s.1 / s.0) / (4.0 * PI))
            .sum()
    }

    /// Extends a profile's interpolation sums with the records of `chords` (records new
    /// since the sums were last extended): a record adds terms only at the points of its
    /// chord through its bounding sphere and box, which hold its whole zone on the ray.
    pub(super) fn extend_sums(
        &self,
        pts: &[ProfilePoint],
        sums: &mut [(f32, Vec3)],
        chords: &[(u32, f32, f32)],
    ) {
        for &(i, a, b) in chords {
            let start = pts.partition_point(|p| p.t < a);
            for (p, s) in pts[start..].iter().zip(&mut sums[start..]) {
                if p.t > b {
                    break;
                }
                if p.sigma_s != Vec3::ZERO {
                    self.cache.accumulate(i as usize, p.x, s);
                }
            }
        }
    }
}

/// Share of a segment's `∫ T σ_s` that may lie outside the records' zones for the volume
/// cache to take the segment (the uncovered part counts no in-scattered light).
const SEGMENT_UNCOVERED_SHARE: f32 = 0.05;

/// Profile step of a surface record's segment, in voxels: each record averages thousands
/// of rays, so 3-voxel steps (random offset per ray) lose nothing measurable. Corridor
/// room, 128×96, 4096 + 2048 samples at 1024 spp against the 2 × 65536-spp reference:
/// 2.14 % net at 1 voxel (25.7–31.4 s), 2.09 % at 2, 2.14 % at 3 (20.7–21.1 s); mean ratio
/// 1.0006 / 1.0002 / 1.0003.
const RECORD_SEGMENT_STEP_VOXELS: f32 = 3.0;

impl SmokeSegments for CachedVolume<'_> {
    /// The render pass's integral on a surface record's ray: a profile of
    /// [`RECORD_SEGMENT_STEP_VOXELS`]-voxel steps,
    /// `Σ_steps ∫T (σ_s E/4π + ε)` with E from the records (through the lattice) and the
    /// span's transmittance; `None` when more than [`SEGMENT_UNCOVERED_SHARE`] of the
    /// segment's `∫ T σ_s` (luminance) is outside every zone, and always in anisotropic
    /// smoke (`cache::view_phase`).
    fn segment(&self, o: Vec3, d: Vec3, t_max: f32, rng: &mut Rng) -> Option<SegmentSmoke> {
        // In anisotropic smoke the records hold the light scattered toward the camera,
        // not along this ray: the path tracer integrates the segment.
        if self.phase.is_some() {
            return None;
        }
        let Some((te, ts)) = self.medium_span(o, d, t_max) else {
            return Some(SegmentSmoke {
                light: Vec3::ZERO,
                transmittance: Vec3::ONE,
                centroid: 0.0,
            });
        };
        let (mut l, mut all, mut missing) = (Vec3::ZERO, 0.0f32, 0.0f32);
        let (mut t_sum, mut w_sum) = (0.0f32, 0.0f32);
        let u = rng.uniform();
        let h = self.step * RECORD_SEGMENT_STEP_VOXELS;
        let tr = self.profile_each(o, d, (te, ts), u, h, |p| {
            let mut step = p.tr * p.emission;
            if p.sigma_s != Vec3::ZERO {
                let w = luminance(p.tr * p.sigma_s);
                all += w;
                match self.lookup_covered(p.x, rng) {
                    Some(e) => step += p.tr * p.sigma_s * e / (4.0 * PI),
                    None => missing += w,
                }
            }
            l += step;
            let ws = luminance(step);
            t_sum += ws * p.t;
            w_sum += ws;
        });
        (missing <= SEGMENT_UNCOVERED_SHARE * all).then_some(SegmentSmoke {
            light: l,
            transmittance: tr,
            centroid: if w_sum > 0.0 { t_sum / w_sum } else { 0.0 },
        })
    }
}
