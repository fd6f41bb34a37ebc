//! ARIC's shape test: the equivalent sources' irradiance away from the record, the
//! light sources re-estimated by shadow rays, and the shadow-ray subsets.

use super::lights::LightSources;
use crate::cache::surface::{CachedSurfaces, leave_origin};
use crate::cache::surface_record::{self, SurfaceSource};
use crate::surface::luminance;
use glam::Vec3;

/// ARIC's shape-test estimate `E(p, n)` away from the record: the path sources as they
/// are, the light sources (visible from the record or not) re-estimated with shadow rays
/// (V tested: sharp shadows are where direct light varies fastest). Per light, a subset
/// of `surface_shape_shadow_rays` of its samples (spread over its stratified order:
/// stride coprime with the count, [`shadow_subsets`]) is tested and its visible fraction
/// (luminance-weighted) scales the light's unoccluded sum: exact where the light is
/// wholly visible or hidden, a ratio estimate in penumbrae (which shorten the axes
/// anyway); a shadow ray per sample cost 8–16× more than the record's paths.
///
/// In smoke, a light sample's contribution holds the transmittance from the record to
/// the light: its re-estimate at p is scaled by `e^{−(τ(p) − τ(x))}` (luminance optical
/// depths on 3-voxel steps, `smoke_depth`) for the tested samples, so that the gradients
/// see the smoke's shadow. (Without it the corridor room's records predicted ~half of
/// the change of E over 2 cm and ~10 % of it over 8 cm where the plume's shadow lies.)
pub(super) struct ShadowTest<'c, 'a> {
    surfaces: &'c CachedSurfaces<'a>,
    /// The record's position.
    x: Vec3,
    paths: &'c [SurfaceSource],
    lights: &'c LightSources,
    /// Per light: its samples' indices and the tested subset ([`shadow_subsets`]).
    groups: Vec<(Vec<usize>, Vec<usize>)>,
    /// Whether the scene has media (smoke ratios apply).
    smoky: bool,
    /// Per light sample: the optical depth τ(x) from the record's origin toward it
    /// (tested samples in smoke; 0 otherwise).
    tau_x: Vec<f32>,
}

impl<'c, 'a> ShadowTest<'c, 'a> {
    /// The test for a record at `x` (rays leaving from `origin`) with path sources
    /// `paths` and light sources `lights`; in smoke, τ(x) of every tested light sample.
    pub(super) fn new(
        surfaces: &'c CachedSurfaces<'a>,
        x: Vec3,
        origin: Vec3,
        paths: &'c [SurfaceSource],
        lights: &'c LightSources,
    ) -> Self {
        let k = surfaces.settings.surface_shape_shadow_rays;
        let mut test = ShadowTest {
            surfaces,
            x,
            paths,
            lights,
            groups: shadow_subsets(&lights.light_of, k),
            smoky: !surfaces.scene.media.is_empty(),
            tau_x: vec![0.0; lights.sources.len()],
        };
        if test.smoky {
            for (members, subset) in &test.groups {
                let tested: Vec<usize> = if subset.len() == members.len() {
                    members.clone()
                } else {
                    subset.iter().map(|&i| members[i]).collect()
                };
                for j in tested {
                    test.tau_x[j] = test.tau_from(origin, &lights.sources[j]);
                }
            }
        }
        test
    }

    /// The shadow ray from `o` toward a light source: direction and length (`None` for
    /// a constant source, which no surface hides).
    fn source_ray(o: Vec3, src: &SurfaceSource) -> Option<(Vec3, f32)> {
        match *src {
            SurfaceSource::Near { position, .. } => {
                let v = position - o;
                let dist = v.length();
                (dist > 0.0).then(|| (v / dist, dist * (1.0 - 1e-3)))
            }
            SurfaceSource::Distant { direction, .. } => Some((direction, f32::INFINITY)),
            SurfaceSource::Constant { .. } => None,
        }
    }

    /// τ from `o` along the shadow ray toward `src` (0 for a constant source).
    fn tau_from(&self, o: Vec3, src: &SurfaceSource) -> f32 {
        Self::source_ray(o, src).map_or(0.0, |(d, t)| self.surfaces.smoke_depth(o, d, t))
    }

    /// `e^{τ(x) − τ(o)}` for light sample j (capped at e⁸⁰; 1 without smoke).
    fn smoke_ratio(&self, o: Vec3, j: usize) -> f32 {
        if self.smoky {
            (self.tau_x[j] - self.tau_from(o, &self.lights.sources[j]))
                .min(80.0)
                .exp()
        } else {
            1.0
        }
    }

    /// V from `o` toward `src`: no surface on its shadow ray.
    fn visible_from(&self, o: Vec3, src: &SurfaceSource) -> bool {
        Self::source_ray(o, src)
            .is_none_or(|(d, t)| !self.surfaces.scene.surfaces.occluded(o, d, 0.0, t))
    }

    /// `E(p, n)`: the path sources' irradiance plus each light's re-estimate
    /// ([`add_light`](Self::add_light)); at the record itself (the rotation fits tilt
    /// only the normal) V is the record's own, without new shadow rays.
    pub(super) fn irradiance(&self, p: Vec3, nn: Vec3) -> Vec3 {
        let mut sum = surface_record::irradiance(self.paths, p, nn);
        if p == self.x {
            for (src, &seen) in self.lights.sources.iter().zip(&self.lights.visible_at_x) {
                if seen {
                    sum += src.irradiance(p, nn);
                }
            }
            return sum;
        }
        // Shadow rays leave p a step toward the record (inside, as seen from x): an axis
        // end on a perpendicular wall's plane would otherwise see through it.
        let o = leave_origin(p, nn, (p - self.x).normalize_or_zero());
        for group in &self.groups {
            self.add_light(o, p, nn, group, &mut sum);
        }
        sum
    }

    /// Adds one light's re-estimate at `(p, nn)` (shadow rays from `o`) to `sum`: with
    /// every sample tested (or none of the subset contributing), `Σ_j V_j(o) r_j E_j(p)`;
    /// otherwise `(Σ_j E_j(p)) · Σ_{i∈S} l_i V_i r_i / Σ_{i∈S} l_i` with `l_i` the
    /// luminance of `E_i(p)` and `r` the smoke ratio.
    fn add_light(
        &self,
        o: Vec3,
        p: Vec3,
        nn: Vec3,
        (members, subset): &(Vec<usize>, Vec<usize>),
        sum: &mut Vec3,
    ) {
        let direct = &self.lights.sources;
        let irr: Vec<Vec3> = members
            .iter()
            .map(|&j| direct[j].irradiance(p, nn))
            .collect();
        let all_tested = subset.len() == members.len();
        let (mut num, mut den) = (0.0f32, 0.0f32);
        if !all_tested {
            for &i in subset {
                let l = luminance(irr[i]);
                if l > 0.0 {
                    den += l;
                    if self.visible_from(o, &direct[members[i]]) {
                        num += l * self.smoke_ratio(o, members[i]);
                    }
                }
            }
        }
        if all_tested || den <= 0.0 {
            for (i, &j) in members.iter().enumerate() {
                if irr[i] != Vec3::ZERO && self.visible_from(o, &direct[j]) {
                    *sum += irr[i] * self.smoke_ratio(o, j);
                }
            }
        } else {
            *sum += irr.iter().copied().sum::<Vec3>() * (num / den);
        }
    }
}

/// Groups the light samples by light (`light_of[j]` = light of sample j): per light, its
/// sample indices and a subset of at most `k` positions in that list (`k = 0`: all),
/// `{(i·step) mod n : i < k}` with `step ≥ n/k` coprime with n, so that the subset spans
/// the light's stratified sample order instead of its first strata.
pub fn shadow_subsets(light_of: &[usize], k: usize) -> Vec<(Vec<usize>, Vec<usize>)> {
    let mut groups: Vec<(usize, Vec<usize>)> = Vec::new();
    for (j, &l) in light_of.iter().enumerate() {
        match groups.iter_mut().find(|g| g.0 == l) {
            Some(g) => g.1.push(j),
            None => groups.push((l, vec![j])),
        }
    }
    let gcd = |mut a: usize, mut b: usize| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    groups
        .into_iter()
        .map(|(_, members)| {
            let n = members.len();
            let subset: Vec<usize> = if k == 0 || n <= k {
                (0..n).collect()
            } else {
                let mut step = n.div_ceil(k);
                while gcd(step, n) != 1 {
                    step += 1;
                }
                (0..k).map(|i| (i * step) % n).collect()
            };
            (members, subset)
        })
        .collect()
}
