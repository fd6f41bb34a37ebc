//! Creating a surface record (ARIC, MDIC, HMDIC): its hemisphere paths, light samples,
//! equivalent sources and zone.

use super::surface::{CachedSurfaces, SmokeSegments, frame, leave_origin};
use super::surface_record::{LightShares, ShapeParams, SurfaceRecord, SurfaceSource};
use super::surface_zone::{SECTORS, sector};
use crate::sampling::{Rng, basis, cosine_hemisphere};
use crate::scene::{Light, LightSample, SurfaceMethod};
use crate::surface::luminance;
use crate::transport::Prior;
use glam::Vec3;
use std::f32::consts::PI;

/// One light sample's irradiance contribution at x.
pub(super) struct DirectSample {
    /// `L T cos/(p_sel p)`, the contribution without the surface visibility V.
    pub(super) e: Vec3,
    /// V: no surface between x and the sampled point.
    pub(super) visible: bool,
    pub(super) wi: Vec3,
    pub(super) dist: f32,
    pub(super) cos: f32,
    pub(super) delta: bool,
}

impl<'a> CachedSurfaces<'a> {
    /// One light sample (light chosen by the scene's light selection) of the irradiance at
    /// x; `None` when the sample cannot contribute whatever the occluders (behind the
    /// surface, zero pdf). An occluded sample is returned with `visible = false` and its
    /// unoccluded contribution: ARIC keeps it as an equivalent source with V = 0 at the
    /// record, so that the shortening test sees the light reaching the record's lit
    /// neighbours (a record in a shadow with only its visible samples as sources would
    /// predict the shadow's level across the shadow edge).
    pub(super) fn direct_sample(
        &self,
        x: Vec3,
        origin: Vec3,
        ns: Vec3,
        ng: Vec3,
        rng: &mut Rng,
    ) -> Option<DirectSample> {
        let lights = &self.scene.lights;
        let (index, light) = lights.pick(rng)?;
        let sel = lights.select_pdf(index);
        let s = light.sample(x, &self.scene.surfaces, rng)?;
        self.weigh_light_sample(x, origin, ns, ng, &s, sel, rng)
    }

    /// The contribution `L T cos/(sel · pdf)` of light sample `s` at x, with its visibility.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn weigh_light_sample(
        &self,
        x: Vec3,
        origin: Vec3,
        ns: Vec3,
        ng: Vec3,
        s: &LightSample,
        sel: f32,
        rng: &mut Rng,
    ) -> Option<DirectSample> {
        let c = ns.dot(s.wi);
        if c <= 0.0 || ng.dot(s.wi) <= 0.0 || s.pdf <= 0.0 || !s.pdf.is_finite() {
            return None;
        }
        let t_max = if s.dist.is_finite() {
            (s.dist - (origin - x).length()) * (1.0 - 1e-4)
        } else {
            f32::INFINITY
        };
        let visible = !self.scene.surfaces.occluded(origin, s.wi, 0.0, t_max);
        let tr = self.path.transmittance(origin, s.wi, t_max, rng);
        let e = s.li * tr * (c / (sel * s.pdf));
        (e.is_finite() && e != Vec3::ZERO).then_some(DirectSample {
            e,
            visible,
            wi: s.wi,
            dist: s.dist,
            cos: c,
            delta: s.delta,
        })
    }

    /// An ARIC record's light samples with their weights: every light sampled on its own
    /// (no selection noise: with a sun in the scene, selection by power gave the ceiling
    /// light of the Cornell box 14 % of the samples and the records ±15 % noise). A
    /// deterministic light (delta sun, point or spot of radius 0) takes one sample of
    /// weight 1; the `m` samples are shared among the other lights in proportion to their
    /// selection probabilities (at least 8 each), `m_l` samples of weight `1/m_l`; the
    /// emissive surfaces' uniforms are stratified (jittered ⌈√m_l⌉² grid on the triangle
    /// coordinates, the emitter choice stratified in 1D and shuffled):
    /// `E_d = Σ_l (1/m_l) Σ_j L cos/pdf`.
    pub(super) fn record_light_samples(
        &self,
        x: Vec3,
        origin: Vec3,
        ns: Vec3,
        ng: Vec3,
        m: usize,
        rng: &mut Rng,
    ) -> Vec<(DirectSample, f32, usize)> {
        let mut out = Vec::new();
        if m == 0 {
            return out;
        }
        let surfaces = &self.scene.surfaces;
        let lights = &self.scene.lights;
        let deterministic = |light: &Light| match *light {
            Light::Sun { cos_half, .. } => cos_half >= 1.0,
            Light::Point { radius, .. } | Light::Spot { radius, .. } => radius <= 0.0,
            _ => false,
        };
        let p_rest: f32 = (0..lights.lights.len())
            .filter(|&i| !deterministic(&lights.lights[i]))
            .map(|i| lights.select_pdf(i))
            .sum();
        for (index, light) in lights.lights.iter().enumerate() {
            if deterministic(light) {
                if let Some(s) = light.sample(x, surfaces, rng)
                    && let Some(ds) = self.weigh_light_sample(x, origin, ns, ng, &s, 1.0, rng)
                {
                    out.push((ds, 1.0, index));
                }
                continue;
            }
            let share = lights.select_pdf(index) / p_rest.max(1e-12);
            let m = ((m as f32 * share).round() as usize).max(8);
            let w = 1.0 / m as f32;
            if matches!(light, Light::EmissiveSurfaces) {
                let side = (m as f32).sqrt().ceil() as usize;
                let mut order: Vec<usize> = (0..m).collect();
                for i in (1..m).rev() {
                    let j = (rng.next_u32() as usize) % (i + 1);
                    order.swap(i, j);
                }
                for (k, &o) in order.iter().enumerate() {
                    let cell = k % (side * side);
                    let u = [
                        (o as f32 + rng.uniform()) / m as f32,
                        ((cell % side) as f32 + rng.uniform()) / side as f32,
                        ((cell / side) as f32 + rng.uniform()) / side as f32,
                    ];
                    if let Some(s) = Light::sample_emitters(x, surfaces, u)
                        && let Some(ds) = self.weigh_light_sample(x, origin, ns, ng, &s, 1.0, rng)
                    {
                        out.push((ds, w, index));
                    }
                }
            } else {
                for _ in 0..m {
                    if let Some(s) = light.sample(x, surfaces, rng)
                        && let Some(ds) = self.weigh_light_sample(x, origin, ns, ng, &s, 1.0, rng)
                    {
                        out.push((ds, w, index));
                    }
                }
            }
        }
        out
    }

    /// Computes one record at x seen along `view` (normals facing the viewer, albedo for
    /// the threshold); its rays leave from [`leave_origin`].
    #[allow(clippy::too_many_arguments)]
    pub fn create_record(
        &self,
        x: Vec3,
        ng: Vec3,
        ns: Vec3,
        view: Vec3,
        albedo: Vec3,
        seed: u64,
        index: u64,
    ) -> SurfaceRecord {
        self.create_record_with(x, ng, ns, view, albedo, seed, index, None)
    }

    /// [`create_record`](Self::create_record), the hemisphere rays' first segments taking
    /// their smoke from `smoke` where it holds it ([`fill_with`](Self::fill_with)).
    #[allow(clippy::too_many_arguments)] // create_record's, plus the smoke
    pub fn create_record_with(
        &self,
        x: Vec3,
        ng: Vec3,
        ns: Vec3,
        view: Vec3,
        albedo: Vec3,
        seed: u64,
        index: u64,
        smoke: Option<&dyn SmokeSegments>,
    ) -> SurfaceRecord {
        let s = &self.settings;
        let surfaces = &self.scene.surfaces;
        let mut rng = Rng::for_sample(seed ^ 0x5EF_ACE5, u64::MAX - 11, index);
        let origin = leave_origin(x, ng, view);
        let side = (s.surface_directions as f32).sqrt().ceil().max(1.0) as usize;
        let n = side * side;
        let (t, b) = basis(ns);
        let mut srcs: Vec<SurfaceSource> = Vec::with_capacity(n + s.surface_light_samples);
        let mut e = Vec3::ZERO;
        let mut lengths = [self.max_r; SECTORS];
        let (mut d_min, mut inv_sum) = (f32::INFINITY, 0.0f32);
        // Luminance through each of the smoke test's 16 strata (`LightShares`).
        let mut strata = [0.0f32; 16];
        for k in 0..n {
            let (i, j) = (k % side, k / side);
            let u1 = (i as f32 + rng.uniform()) / side as f32;
            let u2 = (j as f32 + rng.uniform()) / side as f32;
            let w = cosine_hemisphere(ns, u1, u2);
            if ng.dot(w) <= 0.0 {
                continue;
            }
            let hit = surfaces.closest_hit(origin, w, 0.0, f32::INFINITY);
            if let Some(h) = &hit {
                d_min = d_min.min(h.t);
                inv_sum += 1.0 / h.t.max(1e-6);
                let (ks, _) = sector(w.dot(b).atan2(w.dot(t)) + std::f32::consts::PI / 8.0);
                lengths[ks] = lengths[ks].min(h.t);
            }
            // The first segment's smoke from the volume cache, when it holds it.
            let segment = smoke.and_then(|sm| {
                sm.segment(
                    origin,
                    w,
                    hit.as_ref().map_or(f32::INFINITY, |h| h.t),
                    &mut rng,
                )
            });
            // Cache reuse (ARIC; in smoke only with the segment's smoke from the volume
            // cache): a path reaching a covered diffuse surface stops there with the
            // interpolated irradiance (albedo/π · E).
            let reused = if self.reuse && (segment.is_some() || self.scene.media.is_empty()) {
                hit.as_ref().and_then(|h| {
                    let albedo = surfaces.albedo_at(h);
                    if albedo == Vec3::ZERO {
                        return None;
                    }
                    let (hx, _, hn, _) = frame(h, w);
                    let e = self.cache.interpolate(hx, hn)?;
                    Some((albedo * e / PI, Some(hx)))
                })
            } else {
                None
            };
            let (l, vertex) = match reused {
                Some((l, v)) => (l, v),
                None => {
                    let (l, first) = if segment.is_some() {
                        (self.path).radiance_past_first_segment(
                            origin,
                            w,
                            &mut rng,
                            false,
                            Prior::SURFACE_VERTEX,
                        )
                    } else {
                        let (l, first, _) = self.path.radiance_ex(
                            origin,
                            w,
                            &mut rng,
                            false,
                            false,
                            Prior::SURFACE_VERTEX,
                        );
                        (l, first)
                    };
                    (l, first.vertex)
                }
            };
            // The first segment's smoke: its light (an equivalent source of its own, at
            // the centroid of the in-scattered light along the ray: the shape tests see
            // the smoke's glow where it is, not on the surface behind it), and its
            // transmittance on the rest.
            let (l, glow) = match segment {
                Some(sg) => (sg.transmittance * l, Some(sg)),
                None => (l, None),
            };
            let stratum = (4 * i / side).min(3) + 4 * (4 * j / side).min(3);
            if let Some(sg) = glow
                && sg.light.is_finite()
                && sg.light != Vec3::ZERO
            {
                let eg = sg.light * (PI / n as f32);
                e += eg;
                strata[stratum] += luminance(eg);
                let at = origin + w * sg.centroid;
                srcs.push(SurfaceSource::new(x, ns, at, None, eg, self.min_r));
            }
            if !l.is_finite() || l == Vec3::ZERO {
                continue;
            }
            let ek = l * (PI / n as f32);
            e += ek;
            strata[stratum] += luminance(ek);
            let src = match (vertex, &hit) {
                (Some(v), Some(h)) if (v - h.position).length() <= 1e-3 * h.t.max(1e-3) => {
                    SurfaceSource::new(x, ns, v, Some(h.geometric_normal), ek, self.min_r)
                }
                (Some(v), _) => SurfaceSource::new(x, ns, v, None, ek, self.min_r),
                (None, _) => SurfaceSource::Distant {
                    direction: w,
                    irradiance: ek,
                    cos_r: ns.dot(w),
                },
            };
            srcs.push(src);
        }
        let clamp = |r: f32| r.clamp(self.min_r, self.max_r);
        match self.method {
            SurfaceMethod::Mdic => {
                let mut r = SurfaceRecord::circular(x, ns, e, clamp(d_min), 1.0);
                r.light_shares = LightShares::new(strata, 0.0, ns);
                return r;
            }
            SurfaceMethod::Hmdic => {
                let hm = if inv_sum > 0.0 {
                    n as f32 / inv_sum
                } else {
                    f32::INFINITY
                };
                let mut r = SurfaceRecord::circular(x, ns, e, clamp(hm), 0.4);
                r.light_shares = LightShares::new(strata, 0.0, ns);
                return r;
            }
            _ => {}
        }
        // ARIC: direct part from the lights (none with `surface_pixel_direct`).
        let m = if s.surface_pixel_direct {
            0
        } else {
            s.surface_light_samples
        };
        let mut direct: Vec<SurfaceSource> = Vec::with_capacity(m);
        let mut visible_at_x: Vec<bool> = Vec::with_capacity(m);
        let mut light_of: Vec<usize> = Vec::with_capacity(m);
        let (mut direct_lum, mut toward) = (0.0f32, Vec3::ZERO);
        for (ds, weight, light) in self.record_light_samples(x, origin, ns, ng, m, &mut rng) {
            light_of.push(light);
            let ej = ds.e * weight;
            if ds.visible {
                e += ej;
                direct_lum += luminance(ej);
                toward += ds.wi * luminance(ej);
            }
            visible_at_x.push(ds.visible);
            direct.push(if ds.dist.is_finite() {
                let p = x + ds.wi * ds.dist;
                // The emitter's normal (for its cos α' profile): the hit at the sampled
                // point, by a short ray along ω_i through it. (A ray from the record's
                // offset origin missed it at grazing angles: the origin's ε offset moves
                // the crossing of the emitter's plane by ε/cos α, 7 mm at the Cornell
                // box's wall tops, past the search window; without the normal ρ = 1 and
                // the records saw no rise of the light below the ceiling panel.)
                let normal = if ds.delta {
                    None
                } else {
                    let delta = 1e-3 * ds.dist + 1e-5;
                    surfaces
                        .closest_hit(p - ds.wi * delta, ds.wi, 0.0, 2.0 * delta)
                        .map(|h| h.geometric_normal)
                };
                SurfaceSource::emitter(x, ns, p, normal, ej, self.min_r)
            } else {
                SurfaceSource::Distant {
                    direction: ds.wi,
                    irradiance: ej,
                    cos_r: ds.cos,
                }
            });
        }
        let lengths = lengths.map(clamp);
        let lum = luminance(albedo * e / PI).max(0.0);
        let l0 = 0.05;
        let threshold = s.surface_threshold * (1.0 + 2.0 * l0 / (lum + l0));
        let params = ShapeParams {
            threshold,
            max_halvings: s.max_halvings,
            alpha_max: s.surface_alpha_max.to_radians(),
            rotation: true,
        };
        // Light sources (visible from the record or not) are re-estimated with shadow rays
        // (V tested: sharp shadows are where direct light varies fastest); path sources
        // without. Per light, a subset of `surface_shape_shadow_rays` of its samples
        // (spread over its stratified order: stride coprime with the count) is tested and
        // its visible fraction (luminance-weighted) scales the light's unoccluded sum: exact
        // where the light is wholly visible or hidden, a ratio estimate in penumbrae (which
        // shorten the axes anyway); a shadow ray per sample cost 8–16× more than the record's
        // paths.
        //
        // In smoke, a light sample's contribution holds the transmittance from the record
        // to the light: its re-estimate at p is scaled by `e^{−(τ(p) − τ(x))}` (luminance
        // optical depths on 3-voxel steps, [`smoke_depth`](Self::smoke_depth)) for the
        // tested samples, so that the gradients see the smoke's shadow. (Without it the
        // corridor room's records predicted ~half of the change of E over 2 cm and ~10 %
        // of it over 8 cm where the plume's shadow lies.)
        let groups = shadow_subsets(&light_of, s.surface_shape_shadow_rays);
        let smoky = !self.scene.media.is_empty();
        // The shadow ray from `o` toward a light source: direction and length (`None` for
        // a constant source, which no surface hides).
        let source_ray = |o: Vec3, src: &SurfaceSource| -> Option<(Vec3, f32)> {
            match *src {
                SurfaceSource::Near { position, .. } => {
                    let v = position - o;
                    let dist = v.length();
                    (dist > 0.0).then(|| (v / dist, dist * (1.0 - 1e-3)))
                }
                SurfaceSource::Distant { direction, .. } => Some((direction, f32::INFINITY)),
                SurfaceSource::Constant { .. } => None,
            }
        };
        let tau_from = |o: Vec3, src: &SurfaceSource| -> f32 {
            source_ray(o, src).map_or(0.0, |(d, t)| self.smoke_depth(o, d, t))
        };
        let mut tau_x = vec![0.0f32; direct.len()];
        if smoky {
            for (members, subset) in &groups {
                let tested: Vec<usize> = if subset.len() == members.len() {
                    members.clone()
                } else {
                    subset.iter().map(|&i| members[i]).collect()
                };
                for j in tested {
                    tau_x[j] = tau_from(origin, &direct[j]);
                }
            }
        }
        let smoke_ratio = |o: Vec3, j: usize| -> f32 {
            if smoky {
                (tau_x[j] - tau_from(o, &direct[j])).min(80.0).exp()
            } else {
                1.0
            }
        };
        let visible_from = |o: Vec3, src: &SurfaceSource| {
            source_ray(o, src).is_none_or(|(d, t)| !surfaces.occluded(o, d, 0.0, t))
        };
        let e_at = |p: Vec3, nn: Vec3| {
            let mut sum = crate::cache::surface_record::irradiance(&srcs, p, nn);
            // At the record itself (the rotation fits tilt only the normal) V is the
            // record's own: no new shadow rays.
            if p == x {
                for (src, &seen) in direct.iter().zip(&visible_at_x) {
                    if seen {
                        sum += src.irradiance(p, nn);
                    }
                }
                return sum;
            }
            // Shadow rays leave p a step toward the record (inside, as seen from x): an
            // axis end on a perpendicular wall's plane would otherwise see through it.
            let o = leave_origin(p, nn, (p - x).normalize_or_zero());
            for (members, subset) in &groups {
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
                            if visible_from(o, &direct[members[i]]) {
                                num += l * smoke_ratio(o, members[i]);
                            }
                        }
                    }
                }
                if all_tested || den <= 0.0 {
                    for (i, &j) in members.iter().enumerate() {
                        if irr[i] != Vec3::ZERO && visible_from(o, &direct[j]) {
                            sum += irr[i] * smoke_ratio(o, j);
                        }
                    }
                } else {
                    sum += irr.iter().copied().sum::<Vec3>() * (num / den);
                }
            }
            sum
        };
        let mut r = SurfaceRecord::shape(x, ns, e, e_at, lengths, &params);
        r.light_shares = LightShares::new(strata, direct_lum, toward);
        r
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
