//! Reading the volume records: E_4π at a point, through the render lattice and the
//! records' memo, plus the exact direct light of the delta lights when the records hold
//! indirect light only (`[cache] direct = "exact"`).

use super::lattice::{
    CornerValue, Lattice, LatticeSample, OCCLUDED_DEPTH, POINT_LIGHTS, SUN_LIGHTS, SUN_NEAR_VOXELS,
    SUN_SPREAD_LIMIT,
};
use super::volume::CachedVolume;
use crate::sampling::Rng;
use crate::scene::{DirectLight, Light};
use crate::surface::luminance;
use glam::{Vec2, Vec3, Vec4};
use std::sync::atomic::Ordering;

impl<'a> CachedVolume<'a> {
    /// The records' interpolated E_4π at x (through the memo of a sequence frame,
    /// `cache::memo`); `None` where no zone covers x.
    pub(super) fn records_at(&self, x: Vec3) -> Option<Vec3> {
        match &self.memo {
            Some(m) => m
                .interpolate(x, &self.cache)
                .unwrap_or_else(|()| self.cache.interpolate(x)),
            None => self.cache.interpolate(x),
        }
    }

    /// Interpolated E_4π at x, counting lookups (0 where uncovered).
    pub(super) fn irradiance_at(&self, x: Vec3) -> Vec3 {
        self.lookups.fetch_add(1, Ordering::Relaxed);
        match self.records_at(x) {
            Some(e) => e,
            None => {
                self.uncovered.fetch_add(1, Ordering::Relaxed);
                Vec3::ZERO
            }
        }
    }

    /// Irradiance E_4π at `p` from the point, spot and delta-sun lights, with exact
    /// (voxel-step quadrature) transmittance and surface occlusion.
    pub(super) fn direct(&self, p: Vec3, rng: &mut Rng) -> Vec3 {
        self.direct_from(p, rng, |_| true)
    }

    /// [`direct`](Self::direct) from the delta lights `which` accepts.
    pub(super) fn direct_from(
        &self,
        p: Vec3,
        rng: &mut Rng,
        which: impl Fn(&Light) -> bool,
    ) -> Vec3 {
        (self.scene.lights.lights.iter())
            .filter(|l| l.is_delta() && which(l))
            .map(|l| self.direct_of(l, p, rng))
            .sum()
    }

    /// One delta light's direct E at `p`: `L/pdf · e^{−τ}` (0 when a surface occludes it;
    /// τ per channel for chromatic extinction),
    /// times `4π p(wi → ω_o)` in anisotropic smoke (its share of the view-weighted
    /// irradiance, `cache::view_phase`).
    pub(super) fn direct_of(&self, light: &Light, p: Vec3, rng: &mut Rng) -> Vec3 {
        let scene = self.scene;
        let Some(ls) = light.sample(p, &scene.surfaces, rng) else {
            return Vec3::ZERO;
        };
        let t_occ = if ls.dist.is_finite() {
            ls.dist * (1.0 - 1e-4)
        } else {
            f32::INFINITY
        };
        if scene.surfaces.occluded(p, ls.wi, 0.0, t_occ) {
            return Vec3::ZERO;
        }
        let e = if self.chromatic {
            ls.li * (-self.tau_rgb(p, ls.wi, ls.dist, rng.uniform())).exp() / ls.pdf
        } else {
            let (tau, _) = self.tau(p, ls.wi, ls.dist, rng.uniform());
            ls.li * ((-tau).exp() / ls.pdf)
        };
        match self.phase_weight(p, ls.wi) {
            Some(w) => e * w,
            None => e,
        }
    }

    /// E_4π at `p`: interpolated from the records, plus the exact direct light when the
    /// records hold indirect light only. Through the lattice, point and spot lights give
    /// `Σ_l L_l(p)/pdf · V̄_l e^{−κ̄_l r}`: their exact falloff and distance r at `p`
    /// (`Light::sample`) with the trilinear blends of the corners' visibility V and mean
    /// extinction κ toward them.
    pub(super) fn lookup(&self, p: Vec3, rng: &mut Rng) -> Vec3 {
        if let Some(lattice) = &self.lattice
            && let Some(s) = self.lattice_blend(lattice, p)
        {
            return self.lattice_value(&s, p, rng);
        }
        let e = self.irradiance_at(p);
        if self.settings.direct == DirectLight::Exact {
            e + self.direct(p, rng)
        } else {
            e
        }
    }

    /// The lattice's blend at `p` of the corners around it (`Lattice::sample`) with the
    /// suns and point lights the corners hold, corners computed on first use.
    fn lattice_blend(&self, lattice: &Lattice, p: Vec3) -> Option<LatticeSample> {
        let lights = (self.lattice_suns, self.lattice_points, self.deep_voxels);
        lattice.sample(p, lights, &|x, index| self.corner_value(x, index))
    }

    /// How many of the first point and spot lights the lattice corners carry (visibility
    /// and mean extinction): [`POINT_LIGHTS`], or none with chromatic extinction, whose
    /// one mean extinction per light would grey the light's transmittance (those lights
    /// are then computed at each lookup point).
    fn lattice_point_lights(&self) -> usize {
        if self.chromatic { 0 } else { POINT_LIGHTS }
    }

    /// [`lookup`](Self::lookup)'s value at `p` from its lattice blend `s`.
    pub(super) fn lattice_value(&self, s: &LatticeSample, p: Vec3, rng: &mut Rng) -> Vec3 {
        let mut near = Vec3::ZERO;
        if self.settings.direct == DirectLight::Exact {
            let suns = self.lattice_suns().zip(s.suns.iter().zip(&s.sun_spread));
            for (k, (light, (&blend, &spread))) in suns.enumerate() {
                let Some(ls) = light.sample(p, &self.scene.surfaces, rng) else {
                    continue;
                };
                let transmittance = if self.deep_voxels && spread > SUN_SPREAD_LIMIT {
                    self.sun_transmittance_near(p, ls.wi, rng) * s.sun_far[k]
                } else {
                    blend
                };
                if transmittance.max_element() > 0.0 {
                    let e = ls.li * transmittance / ls.pdf;
                    near += match self.phase_weight(p, ls.wi) {
                        Some(w) => e * w,
                        None => e,
                    };
                }
            }
            let points = (self.scene.lights.lights.iter()).filter(|l| l.position().is_some());
            for (k, light) in points.enumerate() {
                if k >= self.lattice_point_lights() {
                    near += self.direct_of(light, p, rng);
                } else if s.points[k].x > 0.0
                    && let Some(ls) = light.sample(p, &self.scene.surfaces, rng)
                {
                    let [visibility, kappa] = s.points[k].to_array();
                    let e = ls.li * (visibility * (-kappa * ls.dist).exp() / ls.pdf);
                    near += match self.phase_weight(p, ls.wi) {
                        Some(w) => e * w,
                        None => e,
                    };
                }
            }
        }
        s.direct + s.indirect.unwrap_or(Vec3::ZERO) + near
    }

    /// [`lookup`](Self::lookup) where records cover `p` (some lattice corner around it
    /// covered, or a zone holding it without the lattice); `None` elsewhere.
    pub(super) fn lookup_covered(&self, p: Vec3, rng: &mut Rng) -> Option<Vec3> {
        if let Some(lattice) = &self.lattice {
            let s = self.lattice_blend(lattice, p)?;
            s.indirect?;
            return Some(self.lattice_value(&s, p, rng));
        }
        self.records_at(p)?;
        Some(self.lookup(p, rng))
    }

    /// A sun's `V T` from `p` over the first [`SUN_NEAR_VOXELS`] of the path toward it
    /// (direction `wi`), marched exactly (`medium::march::shadow_depth`): the near factor
    /// of `T(p) = T(p → p + ℓ ω) · T̄_far(p)` where the lattice corners around `p`
    /// disagree (spread of τ̂ > [`SUN_SPREAD_LIMIT`]).
    fn sun_transmittance_near(&self, p: Vec3, wi: Vec3, rng: &mut Rng) -> Vec3 {
        let near = SUN_NEAR_VOXELS * self.step;
        if self.scene.surfaces.occluded(p, wi, 0.0, near) {
            return Vec3::ZERO;
        }
        let Some((a, b)) = self.medium_span(p, wi, near) else {
            return Vec3::ONE;
        };
        (-self.grey(self.shadow_depth(p, wi, (a, b), rng.uniform()))).exp()
    }

    /// The delta suns whose visibility and optical depth the lattice corners hold
    /// (`CachedVolume::lattice_suns` of them: the first [`SUN_LIGHTS`] where some voxel
    /// is optically deep, none in thinner smoke, whose suns' direct E is in the corners'
    /// direct light, blended with no work per sample).
    fn lattice_suns(&self) -> impl Iterator<Item = &'a Light> + use<'a> {
        self.delta_suns().take(self.lattice_suns)
    }

    /// The scene's delta suns, in order.
    fn delta_suns(&self) -> impl Iterator<Item = &'a Light> + use<'a> {
        (self.scene.lights.lights.iter()).filter(|l| matches!(l, Light::Sun { .. }) && l.is_delta())
    }

    /// A lattice corner's value (`cache::lattice`): the records' indirect E_4π (counted as
    /// a lookup) and, with `direct = "exact"`, toward the first [`SUN_LIGHTS`] delta suns
    /// the visibility and the optical depth τ (per channel with chromatic extinction), the
    /// exact direct light of any further suns, and, toward the first point and spot
    /// lights, the visibility and the mean extinction `κ = τ/r` (σ_t at the light
    /// itself); r and 1/r² are applied per sample.
    pub(super) fn corner_value(&self, x: Vec3, index: u64) -> CornerValue {
        self.lookups.fetch_add(1, Ordering::Relaxed);
        let indirect = self.records_at(x);
        if indirect.is_none() {
            self.uncovered.fetch_add(1, Ordering::Relaxed);
        }
        let mut points = [Vec2::ZERO; POINT_LIGHTS];
        let mut suns = [Vec4::ZERO; SUN_LIGHTS];
        let mut sun_far = [Vec3::ZERO; SUN_LIGHTS];
        let direct = if self.settings.direct == DirectLight::Exact {
            let scene = self.scene;
            let mut rng = Rng::for_sample(self.scene.settings.seed ^ 0x1A77_1CE5, index, 0);
            for (k, (slot, light)) in suns.iter_mut().zip(self.lattice_suns()).enumerate() {
                *slot = Vec3::ZERO.extend(OCCLUDED_DEPTH);
                let Some(ls) = light.sample(x, &scene.surfaces, &mut rng) else {
                    continue;
                };
                if scene.surfaces.occluded(x, ls.wi, 0.0, f32::INFINITY) {
                    continue;
                }
                let (near, far) = self.sun_depths(x, ls.wi, SUN_NEAR_VOXELS * self.step);
                let tau = near + far;
                *slot = (-tau).exp().extend(luminance(tau).min(OCCLUDED_DEPTH));
                sun_far[k] = (-far).exp();
            }
            let point_lights = (scene.lights.lights.iter())
                .filter_map(Light::position)
                .take(self.lattice_point_lights());
            for (slot, c) in points.iter_mut().zip(point_lights) {
                let v = c - x;
                let dist = v.length();
                let kappa = if dist > 1e-6 * self.step {
                    let wi = v / dist;
                    if scene.surfaces.occluded(x, wi, 0.0, dist * (1.0 - 1e-4)) {
                        continue;
                    }
                    self.tau(x, wi, dist, 0.5).0 / dist
                } else {
                    self.sigma_t(x)
                };
                *slot = Vec2::new(1.0, kappa);
            }
            (self.delta_suns().skip(self.lattice_suns))
                .map(|l| self.direct_of(l, x, &mut rng))
                .sum()
        } else {
            Vec3::ZERO
        };
        CornerValue {
            direct,
            indirect,
            depth: if self.deep_voxels {
                self.sigma_t(x) * self.step
            } else {
                0.0
            },
            suns,
            sun_far,
            points,
        }
    }
}
