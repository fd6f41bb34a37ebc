//! Creating a surface record (ARIC, MDIC, HMDIC, Hessian): its hemisphere paths, light
//! samples (`lights`), equivalent sources and zone (ARIC's shape test: `shadow`; the
//! Hessian's ellipse: `super::surface_hessian`).

mod lights;
mod shadow;

pub use shadow::shadow_subsets;

use super::surface::{CachedSurfaces, SegmentSmoke, SmokeSegments, frame, leave_origin};
use super::surface_guide::cosine_stratum;
use super::surface_hessian::{self, HemisphereSample};
use super::surface_record::{LightShares, ShapeParams, SurfaceRecord, SurfaceSource};
use super::surface_zone::{SECTORS, sector};
use crate::sampling::{Rng, basis, cosine_hemisphere};
use crate::scene::SurfaceMethod;
use crate::surface::{Hit, luminance};
use crate::transport::Prior;
use glam::Vec3;
use lights::ShadingPoint;
use shadow::ShadowTest;
use std::f32::consts::PI;

/// Where a surface record is made: the point x, its geometric and shading normals
/// (facing the viewer), the direction x was reached along (rays leave from
/// [`leave_origin`]`(x, ng, view)`) and the surface's albedo (for the threshold).
#[derive(Clone, Copy, Debug)]
pub struct RecordSite {
    pub x: Vec3,
    pub ng: Vec3,
    pub ns: Vec3,
    pub view: Vec3,
    pub albedo: Vec3,
}

/// What a record's N hemisphere paths gathered.
struct PathGather {
    /// The paths' equivalent sources, and the sources of the smoke's light along their
    /// first segments, in the order they were traced.
    sources: Vec<SurfaceSource>,
    /// `E = Σ_k π L_k / N` (smoke's light included).
    irradiance: Vec3,
    /// Per sector, the nearest hit of the rays within ±22.5° of its axis (unclamped;
    /// `max_r` where no ray hit).
    lengths: [f32; SECTORS],
    /// The nearest hit distance of all rays.
    d_min: f32,
    /// `Σ 1/d_k` over the rays that hit a surface.
    inv_sum: f32,
    /// Luminance through each of the smoke test's 16 strata (`LightShares`).
    strata: [f32; 16],
    /// N, the number of directions (⌈√surface_directions⌉²).
    n: usize,
    /// The strata's samples (`i + side·j`, `None` below the geometric tangent plane):
    /// direction, distance to the path's first vertex, its surface normal and the
    /// path's contribution (the Hessian's patches).
    samples: Vec<Option<HemisphereSample>>,
    /// √N.
    side: usize,
}

impl PathGather {
    /// Adds contribution `e` through `stratum` with its equivalent source.
    fn add(&mut self, e: Vec3, stratum: usize, source: SurfaceSource) {
        self.irradiance += e;
        self.strata[stratum] += luminance(e);
        self.sources.push(source);
    }
}

impl<'a> CachedSurfaces<'a> {
    /// Computes one record at `site`; its rays leave from [`leave_origin`].
    pub fn create_record(&self, site: RecordSite, seed: u64, index: u64) -> SurfaceRecord {
        self.create_record_with(site, seed, index, None)
    }

    /// [`create_record`](Self::create_record), the hemisphere rays' first segments taking
    /// their smoke from `smoke` where it holds it ([`fill_with`](Self::fill_with)): the
    /// hemisphere paths (`gather_paths`), then MDIC's and HMDIC's circular record
    /// (`circular_record`), the Hessian-spaced ellipse (`hessian_record`) or ARIC's light
    /// samples and shaped zone (`aric_record`).
    pub fn create_record_with(
        &self,
        site: RecordSite,
        seed: u64,
        index: u64,
        smoke: Option<&dyn SmokeSegments>,
    ) -> SurfaceRecord {
        let mut rng = Rng::for_sample(seed ^ 0x5EF_ACE5, u64::MAX - 11, index);
        let origin = leave_origin(site.x, site.ng, site.view);
        let paths = self.gather_paths(&site, origin, smoke, &mut rng);
        if let Some(r) = self.circular_record(&site, &paths) {
            return r;
        }
        if self.method == SurfaceMethod::Hessian {
            return self.hessian_record(&site, &paths);
        }
        self.aric_record(&site, origin, paths, &mut rng)
    }

    /// A radius clamped to `[min_r, max_r]`.
    fn clamp_radius(&self, r: f32) -> f32 {
        r.clamp(self.min_r, self.max_r)
    }

    /// The record's indirect part: N = ⌈√surface_directions⌉² stratified cosine-weighted
    /// hemisphere paths from `origin` (directions below the geometric tangent plane
    /// skipped), `E = Σ_k π L_k / N`, each contribution an equivalent source (a point
    /// source at the path's first vertex, a distant one for a path leaving the scene);
    /// the smoke's light along a first segment taken from `smoke` is a source of its own
    /// at the centroid of that light, and its transmittance weighs the rest of the path.
    /// Also the per-sector nearest hits (ARIC's initial axes), the nearest hit (MDIC) and
    /// `Σ 1/d_k` (HMDIC).
    fn gather_paths(
        &self,
        site: &RecordSite,
        origin: Vec3,
        smoke: Option<&dyn SmokeSegments>,
        rng: &mut Rng,
    ) -> PathGather {
        let (ng, ns) = (site.ng, site.ns);
        let guide = (self.guide.as_ref()).and_then(|g| g.at(site.x, ns, ng));
        let total = self.settings.surface_directions;
        let guided = guide.as_ref().map_or(0, |_| {
            (total as f32 * self.settings.surface_guide).round() as usize
        });
        let side = ((total - guided.min(total - 1)) as f32)
            .sqrt()
            .ceil()
            .max(1.0) as usize;
        let n = side * side;
        let (t, b) = basis(ns);
        let mut g = PathGather {
            sources: Vec::with_capacity(n + self.settings.surface_light_samples),
            irradiance: Vec3::ZERO,
            lengths: [self.max_r; SECTORS],
            d_min: f32::INFINITY,
            inv_sum: 0.0,
            strata: [0.0; 16],
            n,
            samples: vec![None; n],
            side,
        };
        for k in 0..n + guided {
            let (w, stratum) = if k < n {
                let (i, j) = (k % side, k / side);
                let u1 = (i as f32 + rng.uniform()) / side as f32;
                let u2 = (j as f32 + rng.uniform()) / side as f32;
                let stratum = (4 * i / side).min(3) + 4 * (4 * j / side).min(3);
                (cosine_hemisphere(ns, u1, u2), stratum)
            } else {
                let u0 = ((k - n) as f32 + rng.uniform()) / guided as f32;
                let g = guide.as_ref().expect("guided paths have a guide");
                let w = g.sample(u0, rng.uniform(), rng.uniform());
                (w, cosine_stratum(ns, w))
            };
            let cos = ns.dot(w);
            if ng.dot(w) <= 0.0 || cos <= 0.0 {
                continue;
            }
            // The combined density's weight `cos θ / (N_c cos θ/π + N_g p_g(ω))`:
            // `π/N_c` without a guide.
            let weight = match &guide {
                Some(g) => cos / g.combined_density(w, cos, n as f32, guided as f32),
                None => PI / n as f32,
            };
            let hit = self
                .scene
                .surfaces
                .closest_hit(origin, w, 0.0, f32::INFINITY);
            if let Some(h) = &hit {
                g.d_min = g.d_min.min(h.t);
                g.inv_sum += 1.0 / h.t.max(1e-6);
                let (ks, _) = sector(w.dot(b).atan2(w.dot(t)) + PI / 8.0);
                g.lengths[ks] = g.lengths[ks].min(h.t);
            }
            // The first segment's smoke from the volume cache, when it holds it.
            let t_hit = hit.as_ref().map_or(f32::INFINITY, |h| h.t);
            let segment = smoke.and_then(|sm| sm.segment(origin, w, t_hit, rng));
            let (l, vertex) = self.path_radiance(origin, w, hit.as_ref(), segment.is_some(), rng);
            let mut sample = HemisphereSample {
                direction: w,
                distance: t_hit,
                normal: hit.as_ref().map(|h| h.geometric_normal),
                e: Vec3::ZERO,
            };
            // A first vertex in the smoke before the hit: the patch is that vertex.
            if let Some(v) = vertex
                && hit
                    .as_ref()
                    .is_none_or(|h| (v - h.position).length() > 1e-3 * h.t.max(1e-3))
            {
                sample.distance = (v - origin).length();
                sample.normal = None;
            }
            if k < n {
                g.samples[k] = Some(sample);
            }
            // The first segment's smoke: its light (an equivalent source of its own, at
            // the centroid of the in-scattered light along the ray: the shape tests see
            // the smoke's glow where it is, not on the surface behind it), and its
            // transmittance on the rest.
            if let Some(sg) = segment
                && sg.light.is_finite()
                && sg.light != Vec3::ZERO
            {
                let eg = sg.light * weight;
                let at = origin + w * sg.centroid;
                let source = SurfaceSource::new(site.x, ns, at, None, eg, self.min_r);
                g.add(eg, stratum, source);
            }
            let l = segment.map_or(l, |sg: SegmentSmoke| sg.transmittance * l);
            if !l.is_finite() || l == Vec3::ZERO {
                continue;
            }
            let ek = l * weight;
            if let Some(sm) = g.samples.get_mut(k).and_then(Option::as_mut) {
                sm.e = ek;
            }
            g.add(
                ek,
                stratum,
                self.path_source(site, w, vertex, hit.as_ref(), ek),
            );
        }
        g
    }

    /// Radiance leaving an uncovered diffuse camera hit `h` toward the camera (ARIC with
    /// cache reuse), as one record path would see it: `L_e + ρ/π (E_d + L(ω) cos θ / p(ω))`, E_d one sample of every
    /// light ([`pixel_direct`](Self::pixel_direct)), ω one direction of the records'
    /// density (cosine-weighted, or with probability `surface_guide` toward the lamps'
    /// lit patches: the mixture `p = (1 − α) cos θ/π + α p_g`), and `L` that ray's
    /// radiance with the first segment's smoke from `smoke` and the cache where it
    /// reaches a covered surface ([`path_radiance`](Self::path_radiance)). Against one
    /// path of the path tracer it removes the light choice's noise, finds the lamps'
    /// lit spots and takes the records' light past the first bounce; `None` where it does
    /// not apply (another method, a non-diffuse hit).
    pub fn shade_uncovered(
        &self,
        h: &Hit,
        d: Vec3,
        smoke: Option<&dyn SmokeSegments>,
        rng: &mut Rng,
    ) -> Option<Vec3> {
        if !self.reuse || self.method != SurfaceMethod::Aric {
            return None;
        }
        let surfaces = &self.scene.surfaces;
        let albedo = surfaces.albedo_at(h);
        if albedo == Vec3::ZERO {
            return None;
        }
        let (x, ng, ns, origin) = frame(h, d);
        let mut e = self.pixel_direct(x, origin, ns, ng, rng);
        let guide = (self.guide.as_ref()).and_then(|g| g.at(x, ns, ng));
        let alpha = guide.as_ref().map_or(0.0, |_| self.settings.surface_guide);
        let w = match &guide {
            Some(g) if rng.uniform() < alpha => {
                g.sample(rng.uniform(), rng.uniform(), rng.uniform())
            }
            _ => cosine_hemisphere(ns, rng.uniform(), rng.uniform()),
        };
        let cos = ns.dot(w);
        if ng.dot(w) > 0.0 && cos > 0.0 {
            let pdf = guide
                .as_ref()
                .map_or(cos / PI, |g| g.combined_density(w, cos, 1.0 - alpha, alpha));
            let hit = surfaces.closest_hit(origin, w, 0.0, f32::INFINITY);
            let t_hit = hit.as_ref().map_or(f32::INFINITY, |h| h.t);
            let segment = smoke.and_then(|sm| sm.segment(origin, w, t_hit, rng));
            let (l, _) = self.path_radiance(origin, w, hit.as_ref(), segment.is_some(), rng);
            let l = segment.map_or(l, |sg| sg.light + sg.transmittance * l);
            let ei = l * (cos / pdf);
            if ei.is_finite() {
                e += ei;
            }
        }
        Some(self.leaving(h, albedo, e))
    }

    /// The radiance `L` of one hemisphere path from `origin` along `w` (first hit `hit`)
    /// and its first vertex: with cache reuse (ARIC; in smoke only when the first
    /// segment's smoke came from the volume cache, `segment_smoke`), a path reaching a
    /// covered diffuse surface stops there with the interpolated `albedo/π · E` (records
    /// of indirect light only, `surface_pixel_direct`: `albedo/π · (E + E_d)`, E_d one
    /// sample of every light there);
    /// otherwise the path tracer's path, past the first segment when its smoke is
    /// accounted for.
    fn path_radiance(
        &self,
        origin: Vec3,
        w: Vec3,
        hit: Option<&Hit>,
        segment_smoke: bool,
        rng: &mut Rng,
    ) -> (Vec3, Option<Vec3>) {
        let surfaces = &self.scene.surfaces;
        if self.reuse
            && (segment_smoke || self.scene.media.is_empty())
            && let Some(h) = hit
        {
            let albedo = surfaces.albedo_at(h);
            if albedo != Vec3::ZERO {
                let (hx, hng, hn, h_origin) = frame(h, w);
                if let Some(mut e) = self.cache.interpolate(hx, hn) {
                    if self.settings.surface_pixel_direct {
                        e += self.pixel_direct(hx, h_origin, hn, hng, rng);
                    }
                    return (albedo * e / PI, Some(hx));
                }
            }
        }
        let prior = Prior::SURFACE_VERTEX;
        let (l, first) = if segment_smoke {
            (self.path).radiance_past_first_segment(origin, w, rng, false, prior)
        } else {
            let (l, first, _) = self.path.radiance_ex(origin, w, rng, false, false, prior);
            (l, first)
        };
        (l, first.vertex)
    }

    /// The equivalent source of a hemisphere path's contribution `ek` along `w`: at its
    /// first vertex (with the surface's normal when the vertex is the ray's first hit),
    /// distant when the path left the scene.
    fn path_source(
        &self,
        site: &RecordSite,
        w: Vec3,
        vertex: Option<Vec3>,
        hit: Option<&Hit>,
        ek: Vec3,
    ) -> SurfaceSource {
        let (x, ns) = (site.x, site.ns);
        match (vertex, hit) {
            (Some(v), Some(h)) if (v - h.position).length() <= 1e-3 * h.t.max(1e-3) => {
                SurfaceSource::new(x, ns, v, Some(h.geometric_normal), ek, self.min_r)
            }
            (Some(v), _) => SurfaceSource::new(x, ns, v, None, ek, self.min_r),
            (None, _) => SurfaceSource::Distant {
                direction: w,
                irradiance: ek,
                cos_r: ns.dot(w),
            },
        }
    }

    /// MDIC's and HMDIC's circular records from the paths (indirect light only): MDIC's
    /// radius the nearest hit `min_k d_k` (a = 1), HMDIC's the harmonic mean
    /// `N / Σ_k 1/d_k` (a = 0.4), clamped to `[min_r, max_r]`. `None` for ARIC.
    fn circular_record(&self, site: &RecordSite, g: &PathGather) -> Option<SurfaceRecord> {
        let (radius, a) = match self.method {
            SurfaceMethod::Mdic => (g.d_min, 1.0),
            SurfaceMethod::Hmdic if g.inv_sum > 0.0 => (g.n as f32 / g.inv_sum, 0.4),
            SurfaceMethod::Hmdic => (f32::INFINITY, 0.4),
            _ => return None,
        };
        let radius = self.clamp_radius(radius);
        let mut r = SurfaceRecord::circular(site.x, site.ns, g.irradiance, radius, a);
        r.light_shares = LightShares::new(g.strata, 0.0, site.ns);
        Some(r)
    }

    /// The Hessian-spaced record from the paths (indirect light only): the gradient and
    /// the Hessian of `[cache] surface_hessian` from the strata's samples
    /// ([`surface_hessian::estimate`], patches closer than the smallest radius held
    /// constant in the gradient, `ē = lum(E)/N`), and the ellipse
    /// `R_i = sqrt(4 ε E/|λ_i|)` ([`surface_hessian::radii`], ε = `surface_threshold`, E
    /// the record's luminance) clamped to `[min_r, max_r]`; normals up to
    /// `surface_alpha_max`.
    fn hessian_record(&self, site: &RecordSite, g: &PathGather) -> SurfaceRecord {
        let s = &self.settings;
        let e = luminance(g.irradiance).max(0.0);
        let est = surface_hessian::estimate(
            &g.samples,
            g.side,
            site.ns,
            basis(site.ns),
            s.surface_hessian,
            e / g.n as f32,
            self.min_r,
        );
        let axes =
            surface_hessian::radii(est.hessian, e, s.surface_threshold, self.min_r, self.max_r);
        let mut r = SurfaceRecord::elliptic(
            site.x,
            site.ns,
            g.irradiance,
            axes,
            est.gradient,
            s.surface_alpha_max.to_radians(),
        );
        r.light_shares = LightShares::new(g.strata, 0.0, site.ns);
        r
    }

    /// ARIC's record: the paths' irradiance plus the visible light samples'
    /// ([`aric_light_sources`](Self::aric_light_sources)), the axes started at the
    /// sectors' nearest hits (clamped) and shortened by the fit test
    /// ([`SurfaceRecord::shape`]) against the equivalent sources with the light sources
    /// re-estimated by shadow rays ([`ShadowTest`]), at the automatic threshold
    /// `ρ = ρ_min (1 + 2 L₀/(L + L₀))`, `L = luminance(albedo E/π)`, L₀ = 0.05.
    fn aric_record(
        &self,
        site: &RecordSite,
        origin: Vec3,
        paths: PathGather,
        rng: &mut Rng,
    ) -> SurfaceRecord {
        let s = &self.settings;
        let mut e = paths.irradiance;
        let p = ShadingPoint {
            x: site.x,
            origin,
            ns: site.ns,
            ng: site.ng,
        };
        let lights = self.aric_light_sources(&p, &mut e, rng);
        let lengths = paths.lengths.map(|r| self.clamp_radius(r));
        let lum = luminance(site.albedo * e / PI).max(0.0);
        let l0 = 0.05;
        let params = ShapeParams {
            threshold: s.surface_threshold * (1.0 + 2.0 * l0 / (lum + l0)),
            max_halvings: s.max_halvings,
            alpha_max: s.surface_alpha_max.to_radians(),
            rotation: true,
        };
        let test = ShadowTest::new(self, site.x, origin, &paths.sources, &lights);
        let e_at = |q: Vec3, nn: Vec3| test.irradiance(q, nn);
        let mut r = SurfaceRecord::shape(site.x, site.ns, e, e_at, lengths, &params);
        r.light_shares = LightShares::new(paths.strata, lights.luminance, lights.toward);
        r
    }
}
