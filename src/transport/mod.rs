//! The reference estimator: unbiased unidirectional volumetric path tracing, shared by
//! every method (`method = "path"` is this estimator per camera sample; the caches
//! trace their records' paths with it).
//!
//! - Free flight: delta tracking against each medium's majorant grid, with
//!   null-collision weights so that chromatic σ_t stays unbiased (pbrt-v4's
//!   scheme with probabilities from the channel means): at a tentative collision
//!   with majorant σ̄, a real collision with p_t = mean(σ_t)/σ̄ scatters with
//!   β ← β σ_s/(σ̄ p_t) (absorption as a weight), else null (β ← β σ_n/(σ̄ (1 − p_t))).
//!   Emission ε is collected at every tentative collision as β ε/σ̄.
//! - Several media superpose: each medium's tentative collisions are a Poisson
//!   process; the earliest one across media is processed, then all restart there
//!   (memoryless), which samples the summed process exactly.
//! - Next-event estimation at every scattering vertex (medium or surface) for every
//!   light kind, the light chosen by its importance at that vertex (distance, spot
//!   cone, the surface's orientation: [`crate::scene::Lights`]), shadow rays through
//!   media by ratio tracking, MIS (power heuristic) with phase/BSDF sampling for lights
//!   that rays can hit, weighed with the light choice of the vertex the ray left.
//! - Lambert surfaces (cosine sampling), HG phase (exact sampling).
//! - Bounce limits counted like Cycles: a limit of N on a kind of vertex lets the
//!   path continue after at most N vertices of that kind, so N+1 vertices get NEE.
//!   At the last allowed vertex, NEE takes full weight (no MIS partner follows).
//! - Russian roulette after 3 vertices with survival q = min(0.95, max β), β ← β/q.

use crate::medium::{Medium, Walk, phase};
use crate::sampling::{Rng, cosine_hemisphere, power_heuristic};
use crate::scene::{Receiver, Scene};
use glam::Vec3;
use std::f32::consts::PI;

/// What the camera ray saw first, for AOVs.
/// Scattering vertices on a path before the point a [`PathTracer::radiance_ex`] call
/// starts from: none for a camera ray, one for a cache record's own vertex.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Prior {
    pub volume: u32,
    pub surface: u32,
}

impl Prior {
    /// A camera ray.
    pub const CAMERA: Prior = Prior {
        volume: 0,
        surface: 0,
    };
    /// A path leaving a volume record (a scattering vertex in the medium).
    pub const VOLUME_VERTEX: Prior = Prior {
        volume: 1,
        surface: 0,
    };
    /// A path leaving a surface record (a diffuse bounce).
    pub const SURFACE_VERTEX: Prior = Prior {
        volume: 0,
        surface: 1,
    };

    /// Whether the last of these vertices may scatter on (Cycles' limits: N bounces of a
    /// kind allow N + 1 vertices of it); always true for a camera ray.
    pub fn continues(self, settings: &crate::scene::RenderSettings) -> bool {
        let total = self.volume + self.surface;
        if total == 0 {
            return true;
        }
        let kind_ok = if self.volume > 0 {
            self.volume - 1 < settings.volume_bounces
        } else {
            self.surface - 1 < settings.surface_bounces
        };
        kind_ok && total - 1 < settings.max_bounces
    }
}

#[derive(Clone, Copy, Debug, Default)]
pub struct FirstHit {
    pub depth: f32,
    pub albedo: Vec3,
    pub normal: Vec3,
    /// Position of the path's first scattering vertex (medium or surface), if any.
    pub vertex: Option<Vec3>,
}

/// Outcome of tracking a ray segment through the media.
enum MediumEvent {
    /// No real collision before `t_max`.
    Pass,
    /// Absorbed: the path ends.
    Absorbed,
    /// Real scattering at `t` in medium `m`.
    Scatter { t: f32, medium: usize },
}

/// How a path starts ([`PathTracer::radiance_ex`], [`PathTracer::radiance_past_first_segment`]).
#[derive(Clone, Copy, Debug)]
struct PathStart {
    /// Estimate the camera ray's transmittance to the first surface (the AOV).
    want_transmittance: bool,
    /// Count the light seen without any scattering (emitters hit, escaped radiance on
    /// the first segment).
    first_emission: bool,
    /// Scattering vertices already on the path before its origin.
    prior: Prior,
    /// Track the media along the first segment (false: the caller integrates them).
    first_segment_media: bool,
}

/// Relative offset for rays leaving a surface.
pub fn surface_epsilon(p: Vec3) -> f32 {
    1e-4 * p.abs().max_element().max(1.0)
}

/// The path tracer over one scene.
pub struct PathTracer<'a> {
    pub scene: &'a Scene,
    /// Whether the scene has point or spot lights (equiangular in-scattering).
    has_points: bool,
    /// The union of the media's boxes (σ_t = 0 outside), if any medium.
    media_box: Option<(Vec3, Vec3)>,
}

impl<'a> PathTracer<'a> {
    pub fn new(scene: &'a Scene) -> Self {
        let has_points = scene.lights.has_points();
        let mut media_box: Option<(Vec3, Vec3)> = None;
        for m in &scene.media {
            if let Some((a, b)) = m.world_bounds() {
                media_box = Some(media_box.map_or((a, b), |(lo, hi)| (lo.min(a), hi.max(b))));
            }
        }
        Self {
            scene,
            has_points,
            media_box,
        }
    }

    /// The union of the media's world boxes (σ_t = 0 outside), if any medium.
    pub fn media_box(&self) -> Option<(Vec3, Vec3)> {
        self.media_box
    }

    /// Light of the point and spot lights scattered once along the segment `o + t d`,
    /// `t ∈ (0, t_max)`, toward `−d`: `∫ T(o, x) Σ_m σ_s,m p_m(d, ω_l) L_l(x) T(x, l) dt`,
    /// estimated with one light ([`crate::scene::Lights::pick_for_segment`]: ∝ intensity ×
    /// ∫dt/r² along the segment) and one **equiangular**
    /// distance sample (Kulla & Fajardo 2012) over the part of the segment inside the
    /// media: with `Δ = (c − o)·d` and `h` the light's distance to the ray line,
    /// `t = Δ + h tan θ`, θ uniform in `[θ_a, θ_b]`, `pdf(t) = h / ((θ_b − θ_a)(h² + (t − Δ)²))`,
    /// which cancels the 1/r² of the light. Both transmittances are ratio-tracked. This
    /// replaces the point lights' share of next-event estimation at the delta-tracking
    /// collisions of the segment (an estimator of the same integral), whose variance
    /// near a light is unbounded in 3D.
    fn point_in_scattering(&self, o: Vec3, d: Vec3, t_max: f32, rng: &mut Rng) -> Vec3 {
        let Some((lo, hi)) = self.media_box else {
            return Vec3::ZERO;
        };
        let (a, b) = crate::ray::box_span(o, Vec3::ONE / d, lo, hi, 0.0, t_max);
        if a.is_nan() || a >= b || !b.is_finite() {
            return Vec3::ZERO;
        }
        // One light, picked ∝ its intensity times the unattenuated integral of 1/r² along
        // the segment, `∫_a^b dt/(h² + (t − Δ)²) = (θ_b − θ_a)/h` (the lights the
        // segment passes close to are picked most), mixed defensively.
        let geometry = |c: Vec3| {
            let delta = (c - o).dot(d);
            let h = (c - (o + d * delta)).length().max(1e-6);
            let (th_a, th_b) = (((a - delta) / h).atan(), ((b - delta) / h).atan());
            (delta, h, th_a, th_b)
        };
        let lights = &self.scene.lights;
        let Some((index, sel)) = lights.pick_for_segment(o, d, (a, b), rng) else {
            // Every light's ∫dt/r² underflowed: nothing reaches this segment.
            return Vec3::ZERO;
        };
        let light = &lights.lights[index];
        let Some(c) = light.position() else {
            return Vec3::ZERO;
        };
        let (delta, h, th_a, th_b) = geometry(c);
        if th_a.is_nan() || th_b.is_nan() || th_b <= th_a {
            return Vec3::ZERO;
        }
        let theta = th_a + rng.uniform() * (th_b - th_a);
        let t = (delta + h * theta.tan()).clamp(a, b);
        let pdf = h / ((th_b - th_a) * (h * h + (t - delta) * (t - delta)));
        let x = o + d * t;
        let mut sigma_p = Vec3::ZERO;
        let Some(ls) = light.sample(x, &self.scene.surfaces, rng) else {
            return Vec3::ZERO;
        };
        for m in &self.scene.media {
            let cs = m.coefficients(x).sigma_s;
            if cs != Vec3::ZERO {
                sigma_p += cs * phase::hg(d.dot(ls.wi), m.g);
            }
        }
        if sigma_p == Vec3::ZERO || ls.li == Vec3::ZERO || ls.pdf <= 0.0 {
            return Vec3::ZERO;
        }
        let t_occ = ls.dist * (1.0 - 1e-4);
        if self.scene.surfaces.occluded(x, ls.wi, 0.0, t_occ) {
            return Vec3::ZERO;
        }
        let tr_in = self.transmittance(o, d, t, rng);
        if tr_in == Vec3::ZERO {
            return Vec3::ZERO;
        }
        let tr_out = self.transmittance(x, ls.wi, t_occ, rng);
        tr_in * sigma_p * ls.li * tr_out / (pdf * sel * ls.pdf)
    }

    /// Processes one tentative collision of medium `m` at `x` with majorant `sigma`:
    /// adds emission `β ε/σ̄` to `l`, then decides real / null and reweights `beta`.
    /// Absorption is a weight, not an event: a real collision (probability
    /// `p_t = mean(σ_t)/σ̄`) always scatters with `β ← β σ_s/(σ̄ p_t)` (grey: β·albedo),
    /// a null one has `β ← β σ_n/(σ̄ (1 − p_t))`; Russian roulette ends weak paths. This
    /// has lower variance than terminating at absorption events (analog absorption).
    /// Returns `None` when the path carries no more energy, `Some(true)` to scatter.
    #[inline]
    fn collide(
        m: &Medium,
        x: Vec3,
        sigma: f32,
        beta: &mut Vec3,
        l: &mut Vec3,
        rng: &mut Rng,
    ) -> Option<bool> {
        let c = m.coefficients(x);
        if c.emission != Vec3::ZERO {
            *l += *beta * c.emission / sigma;
        }
        let sigma_t = c.sigma_a + c.sigma_s;
        let p_t = ((sigma_t.element_sum() / 3.0) / sigma).min(1.0);
        if rng.uniform() < p_t {
            if c.sigma_s == Vec3::ZERO {
                return None;
            }
            *beta *= c.sigma_s / (sigma * p_t);
            return Some(true);
        }
        let p_n = (1.0 - p_t).max(1e-12);
        let sigma_n = (Vec3::splat(sigma) - sigma_t).max(Vec3::ZERO);
        *beta *= sigma_n / (sigma * p_n);
        Some(false)
    }

    /// Tracks `o + t d` over `(0, t_max)` through every medium (delta tracking).
    fn track(
        &self,
        o: Vec3,
        d: Vec3,
        t_max: f32,
        beta: &mut Vec3,
        l: &mut Vec3,
        rng: &mut Rng,
    ) -> MediumEvent {
        let media = &self.scene.media;
        if media.len() == 1 {
            let m = &media[0];
            let mut event = MediumEvent::Pass;
            m.sample_tentative(o, d, 0.0, t_max, rng, |t, sigma, rng| {
                match Self::collide(m, o + d * t, sigma, beta, l, rng) {
                    None => {
                        event = MediumEvent::Absorbed;
                        Walk::Stop
                    }
                    Some(true) => {
                        event = MediumEvent::Scatter { t, medium: 0 };
                        Walk::Stop
                    }
                    Some(false) => Walk::Continue,
                }
            });
            return event;
        }
        let mut t_cur = 0.0f32;
        loop {
            let mut best: Option<(f32, f32, usize)> = None;
            for (i, m) in media.iter().enumerate() {
                let mut hit = None;
                m.sample_tentative(o, d, t_cur, t_max, rng, |t, sigma, _| {
                    hit = Some((t, sigma));
                    Walk::Stop
                });
                if let Some((t, s)) = hit
                    && best.is_none_or(|b| t < b.0)
                {
                    best = Some((t, s, i));
                }
            }
            let Some((t, sigma, i)) = best else {
                return MediumEvent::Pass;
            };
            match Self::collide(&media[i], o + d * t, sigma, beta, l, rng) {
                None => return MediumEvent::Absorbed,
                Some(true) => return MediumEvent::Scatter { t, medium: i },
                Some(false) => t_cur = t,
            }
        }
    }

    /// Transmittance of all media along `o + t d`, `t ∈ (0, t_max)` (ratio tracking).
    pub fn transmittance(&self, o: Vec3, d: Vec3, t_max: f32, rng: &mut Rng) -> Vec3 {
        let mut tr = Vec3::ONE;
        for m in &self.scene.media {
            tr *= m.transmittance(o, d, 0.0, t_max, rng);
            if tr == Vec3::ZERO {
                break;
            }
        }
        tr
    }

    /// Next-event estimation at the receiver `r` (shadow rays from `origin`): one light
    /// chosen by its importance at `r` ([`crate::scene::Lights`]),
    /// `eval(wi) = (f·cos or phase value, scatter pdf)`. With `r.skip_points` the point
    /// and spot lights are never chosen (their light is estimated by
    /// [`point_in_scattering`](Self::point_in_scattering) instead): the estimate is then
    /// that of the other lights alone, unbiased.
    fn next_event(
        &self,
        r: &Receiver,
        origin: Vec3,
        mis: bool,
        rng: &mut Rng,
        eval: impl Fn(Vec3) -> (Vec3, f32),
    ) -> Vec3 {
        let lights = &self.scene.lights;
        let x = r.x;
        let Some((_, light, sel)) = lights.pick(r, rng) else {
            return Vec3::ZERO;
        };
        let Some(s) = light.sample(x, &self.scene.surfaces, rng) else {
            return Vec3::ZERO;
        };
        let (f, pdf_scatter) = eval(s.wi);
        if f == Vec3::ZERO || s.pdf <= 0.0 || !s.pdf.is_finite() {
            return Vec3::ZERO;
        }
        let t_max = if s.dist.is_finite() {
            (s.dist - (origin - x).length()) * (1.0 - 1e-4)
        } else {
            f32::INFINITY
        };
        if self.scene.surfaces.occluded(origin, s.wi, 0.0, t_max) {
            return Vec3::ZERO;
        }
        let tr = self.transmittance(origin, s.wi, t_max, rng);
        if tr == Vec3::ZERO {
            return Vec3::ZERO;
        }
        let w = if s.delta || !mis {
            1.0
        } else {
            power_heuristic(sel * s.pdf, pdf_scatter)
        };
        f * s.li * tr * (w / (sel * s.pdf))
    }

    /// Radiance along the camera ray `o + t d` (unit `d`), and what it saw first.
    pub fn radiance(
        &self,
        o: Vec3,
        d: Vec3,
        rng: &mut Rng,
        want_transmittance: bool,
    ) -> (Vec3, FirstHit, f32) {
        self.radiance_ex(o, d, rng, want_transmittance, true, Prior::CAMERA)
    }

    /// [`radiance`](Self::radiance); with `first_emission = false` the light seen without
    /// any scattering (emitters hit and escaped radiance on the first segment) is left out:
    /// the indirect part, for caches that sample the direct part from the lights.
    /// `prior` counts the scattering vertices already on the path before `o` (a cache
    /// record's own vertex), so that the bounce limits count the whole path.
    pub fn radiance_ex(
        &self,
        o: Vec3,
        d: Vec3,
        rng: &mut Rng,
        want_transmittance: bool,
        first_emission: bool,
        prior: Prior,
    ) -> (Vec3, FirstHit, f32) {
        let start = PathStart {
            want_transmittance,
            first_emission,
            prior,
            first_segment_media: true,
        };
        self.trace(o, d, rng, start)
    }

    /// [`radiance_ex`](Self::radiance_ex) with the media left out of the first segment
    /// (from `o` to the first surface): the light that reaches `o` from that surface and
    /// beyond, unattenuated, for callers that integrate the first segment's smoke
    /// (in-scattering and transmittance) themselves.
    pub fn radiance_past_first_segment(
        &self,
        o: Vec3,
        d: Vec3,
        rng: &mut Rng,
        first_emission: bool,
        prior: Prior,
    ) -> (Vec3, FirstHit) {
        let start = PathStart {
            want_transmittance: false,
            first_emission,
            prior,
            first_segment_media: false,
        };
        let (l, first, _) = self.trace(o, d, rng, start);
        (l, first)
    }

    /// The path from `o` along `d`, started as `start` says.
    fn trace(&self, o: Vec3, d: Vec3, rng: &mut Rng, start: PathStart) -> (Vec3, FirstHit, f32) {
        let PathStart {
            want_transmittance,
            first_emission,
            prior,
            first_segment_media,
        } = start;
        let scene = &self.scene;
        let settings = &scene.settings;
        let mut l = Vec3::ZERO;
        let mut beta = Vec3::ONE;
        let (mut o, mut d) = (o, d);
        let mut first = FirstHit {
            depth: f32::INFINITY,
            ..Default::default()
        };
        let mut camera_tr = 1.0;
        // Counts of scattering vertices so far on the whole path (limits), and on this
        // call's part of it (`n_here`: first-hit bookkeeping, first-segment emission).
        let (mut n_vol, mut n_surf) = (prior.volume, prior.surface);
        let mut n_total = n_vol + n_surf;
        let mut n_here = 0u32;
        // Whether the vertex before `o` may continue the path at all: if not, only the
        // light reaching `o` unscattered counts (first-segment emission).
        let prior_continues = prior.continues(settings);
        // Solid-angle pdf of the last scattering direction (None: camera ray, count emitters
        // fully), and the vertex it left, whose light choice MIS weighs against.
        let mut prev_pdf: Option<f32> = None;
        let mut prev_vertex = Receiver::medium(o, false);
        loop {
            let hit = scene.surfaces.closest_hit(o, d, 0.0, f32::INFINITY);
            let t_max = hit.map_or(f32::INFINITY, |h| h.t);
            if n_here == 0 {
                if let Some(h) = &hit {
                    first.depth = h.t;
                    first.albedo = scene.surfaces.albedo_at(h);
                    first.normal = h.shading_normal;
                }
                if want_transmittance {
                    camera_tr = self.transmittance(o, d, t_max, rng).element_sum() / 3.0;
                }
            }
            // Point and spot lights scattered once along this segment (equiangular),
            // where a collision of the segment would take next-event estimation.
            let media_here = n_here > 0 || first_segment_media;
            let equiangular = media_here && self.has_points && (n_here > 0 || prior_continues);
            if equiangular {
                l += beta * self.point_in_scattering(o, d, t_max, rng);
            }
            let event = if media_here {
                self.track(o, d, t_max, &mut beta, &mut l, rng)
            } else {
                MediumEvent::Pass
            };
            match event {
                MediumEvent::Absorbed => break,
                MediumEvent::Scatter { t, medium } => {
                    let x = o + d * t;
                    if n_here == 0 {
                        first.vertex = Some(x);
                        if !prior_continues {
                            break;
                        }
                    }
                    let g = scene.media[medium].g;
                    let can_continue =
                        n_vol < settings.volume_bounces && n_total < settings.max_bounces;
                    n_vol += 1;
                    n_total += 1;
                    n_here += 1;
                    let wo = d;
                    let vertex = Receiver::medium(x, equiangular);
                    l += beta
                        * self.next_event(&vertex, x, can_continue, rng, |wi| {
                            let p = phase::hg(wo.dot(wi), g);
                            (Vec3::splat(p), p)
                        });
                    if !can_continue {
                        break;
                    }
                    let (wi, pdf) = phase::sample_hg(wo, g, rng.uniform(), rng.uniform());
                    prev_pdf = Some(pdf);
                    prev_vertex = vertex;
                    o = x;
                    d = wi;
                }
                MediumEvent::Pass => {
                    let Some(h) = hit else {
                        if n_here == 0 && !first_emission {
                            break;
                        }
                        // Escaped: environment and sun discs.
                        for (i, light) in scene.lights.lights.iter().enumerate() {
                            let le = light.escaped_radiance(d);
                            if le == Vec3::ZERO {
                                continue;
                            }
                            let w = match prev_pdf {
                                None => 1.0,
                                Some(p) => power_heuristic(
                                    p,
                                    scene.lights.select_pdf(i, &prev_vertex) * light.escaped_pdf(d),
                                ),
                            };
                            l += beta * le * w;
                        }
                        break;
                    };
                    let mat = &scene.surfaces.materials()[h.material as usize];
                    // Emission, on the front side or both.
                    if (mat.double_sided || h.front_face)
                        && mat.is_emissive()
                        && (n_here > 0 || first_emission)
                    {
                        let le = scene.surfaces.emission_at(&h);
                        let w = match prev_pdf {
                            None => 1.0,
                            Some(p) => {
                                let pl = scene.surfaces.emitters().pdf_solid_angle(
                                    h.triangle,
                                    prev_vertex.x,
                                    h.position,
                                    h.geometric_normal,
                                );
                                let sel = scene
                                    .lights
                                    .emissive_surfaces()
                                    .map_or(0.0, |i| scene.lights.select_pdf(i, &prev_vertex));
                                power_heuristic(p, sel * pl)
                            }
                        };
                        l += beta * le * w;
                    }
                    let albedo = scene.surfaces.albedo_at(&h);
                    if albedo == Vec3::ZERO || (n_here == 0 && !prior_continues) {
                        break;
                    }
                    let (ng, ns) = h.facing_normals(d);
                    let x = h.position;
                    if n_here == 0 {
                        first.vertex = Some(x);
                    }
                    let origin = x + ng * surface_epsilon(x);
                    let can_continue =
                        n_surf < settings.surface_bounces && n_total < settings.max_bounces;
                    n_surf += 1;
                    n_total += 1;
                    n_here += 1;
                    let f = albedo / PI;
                    let vertex = Receiver::surface(x, ng, ns);
                    l += beta
                        * self.next_event(&vertex, origin, can_continue, rng, |wi| {
                            let c = ns.dot(wi);
                            if c <= 0.0 || ng.dot(wi) <= 0.0 {
                                (Vec3::ZERO, 0.0)
                            } else {
                                (f * c, c / PI)
                            }
                        });
                    if !can_continue {
                        break;
                    }
                    let wi = cosine_hemisphere(ns, rng.uniform(), rng.uniform());
                    if ng.dot(wi) <= 0.0 {
                        break;
                    }
                    beta *= albedo;
                    prev_pdf = Some(ns.dot(wi) / PI);
                    prev_vertex = vertex;
                    o = origin;
                    d = wi;
                }
            }
            if n_here >= 3 {
                let q = beta.max_element().min(0.95);
                if q <= 0.0 || rng.uniform() >= q {
                    break;
                }
                beta /= q;
            }
            if beta == Vec3::ZERO {
                break;
            }
        }
        (l, first, camera_tr)
    }
}
