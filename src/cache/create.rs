//! Creating a volume record: its estimate, equivalent sources and zone.
//!
//! **Records**: E_4π from (a) every delta light (point, spot, sun) with its
//! transmittance (voxel-step quadrature) and (b) `directions` stratified uniform
//! sphere directions, each one path of the reference path tracer (so multiple
//! scattering, surfaces and non-delta lights are included): `E = Σ e_i`,
//! `e_i = 4π L_i / N`. Each contribution becomes an equivalent source; axes start at
//! the distance to surfaces along them (`initial_axes = "axis"`: one ray per axis;
//! `"samples"`: the nearest surface hit of the sample directions whose nearest axis it
//! is), capped at `max_radius_voxels` (in anisotropic smoke also at
//! `anisotropic_radius_voxels`, near emitting smoke at `emission_radius_voxels`), and
//! are halved by the interpolation-error test.

use super::record::ZoneParams;
use super::sources::{Source, SourceSet};
use super::view_phase::ViewPhase;
use super::volume::CachedVolume;
use super::{VolumeRecord, zone};
use crate::medium::Walk;
use crate::medium::march::{Steps, march};
use crate::medium::phase::{hg, sample_hg};
use crate::sampling::{Rng, uniform_sphere};
use crate::scene::{DirectLight, Gradients, InitialAxes, SourceExtinction};
use crate::surface::luminance;
use crate::transport::Prior;
use glam::Vec3;
use std::f32::consts::PI;

/// Path vertices closer than this many voxels to a record are held constant in its
/// equivalent-source model (their 1/d² would dominate the fits).
const NEAR_SOURCE_VOXELS: f32 = 2.0;

impl<'a> CachedVolume<'a> {
    /// Computes one record at `x`: its estimate, equivalent sources and zone.
    pub fn create_record(&self, x: Vec3, seed: u64, index: u64) -> VolumeRecord {
        self.create_record_with_error(x, seed, index).record
    }

    /// [`create_record`](Self::create_record) with the figures of its estimate
    /// ([`RecordEstimate`]).
    pub fn create_record_with_error(&self, x: Vec3, seed: u64, index: u64) -> RecordEstimate {
        let scene = self.scene;
        let s = &self.settings;
        let mut rng = Rng::for_sample(seed ^ 0x05EC_04D5, u64::MAX - 7, index);
        // Paired streams: direction k's path draws from its own stream, so two estimates
        // of one record over different smoke share each path until the smoke makes it
        // differ.
        let paired = self.paired_streams.then_some((seed ^ 0x9A1E_D5EE, index));
        let mut e = Vec3::ZERO;
        // (a) Delta lights, with their exact transmittance (also when shaping the zone:
        // self-shadowing of smoke varies at voxel scale, which average extinction misses).
        let with_direct = s.direct == DirectLight::Records;
        let direct = |p: Vec3, rng: &mut Rng| {
            if with_direct {
                self.direct(p, rng)
            } else {
                Vec3::ZERO
            }
        };
        e += direct(x, &mut rng);
        let Incident {
            view: scattered,
            isotropic,
            sources: srcs,
            channels,
            directions,
            variance,
            per_direction,
        } = self.incident(x, &mut rng, true, paired);
        e += scattered;
        // Anisotropic smoke: the sources model E_4π's variation (the model that holds in
        // isotropic smoke), and the scattered light's anisotropy ratio Ẽ/E_4π is held
        // across the zone (`cache::view_phase`). A source model of Ẽ itself would gather
        // its sources in the forward peak and read a spurious gradient toward them.
        let ratio = self.phase.as_ref().map(|_| {
            Vec3::select(
                isotropic.cmpgt(Vec3::ZERO),
                scattered / isotropic,
                Vec3::ZERO,
            )
        });
        // Initial axes: distance to surfaces along each axis, capped by max_radius and by
        // half the distance to every point or spot light (a zone never reaches a light,
        // so 1/d² varies by at most 4× across it).
        // Where the sources' model is known to miss: the anisotropy ratio (held across
        // the zone) and emitting smoke within the zone's reach (the flame's light, whose
        // paths' sources sit at their first scattering, not where it glows).
        let mut radius_voxels = s.max_radius_voxels;
        if self.phase.is_some() {
            radius_voxels = radius_voxels.min(s.anisotropic_radius_voxels);
        }
        if self.emissive && self.emission_within(x, radius_voxels * self.step) {
            radius_voxels = radius_voxels.min(s.emission_radius_voxels);
        }
        let mut cap = radius_voxels * self.step;
        for light in &scene.lights.lights {
            if let Some(position) = light.position() {
                cap = cap.min(0.5 * (position - x).length());
            }
        }
        // A light within two maximal radii is what shortened the cap.
        let near_light = cap < radius_voxels * self.step;
        let mut initial = [cap; zone::AXES];
        let surface_distance = |w: Vec3| {
            scene
                .surfaces
                .closest_hit(x, w, 0.0, cap)
                .map(|h| h.t.max(0.25 * self.step).min(cap))
        };
        match s.initial_axes {
            InitialAxes::Axis => {
                for (k, len) in initial.iter_mut().enumerate() {
                    if let Some(t) = surface_distance(zone::AXIS_DIRECTIONS[k]) {
                        *len = t;
                    }
                }
            }
            InitialAxes::Samples => {
                for &w in &directions {
                    if let Some(t) = surface_distance(w) {
                        let k = zone::nearest_axis(w);
                        initial[k] = initial[k].min(t);
                    }
                }
            }
        }
        if s.max_optical_radius.is_finite() {
            for (k, len) in initial.iter_mut().enumerate() {
                *len = self.optical_reach(x, zone::AXIS_DIRECTIONS[k], s.max_optical_radius, *len);
            }
        }
        let set = match channels {
            None => RecordSources::Grey(Box::new(SourceSet::new(x, &srcs))),
            Some(c) => RecordSources::Chromatic(Box::new(c.map(|s| SourceSet::new(x, &s)))),
        };
        let e_at = |p: Vec3| {
            let mut r = Rng::new(index);
            match ratio {
                None => direct(p, &mut r) + set.irradiance(p),
                Some(ratio) => direct(p, &mut r) + ratio * set.irradiance(p),
            }
        };
        let analytic = |k: usize| {
            let g = set.gradient_along(zone::AXIS_DIRECTIONS[k]);
            ratio.map_or(g, |ratio| ratio * g)
        };
        // Near a point or spot light E really curves (1/d² of the light's first
        // scatterings): there the second-order fit is kept (tests: light inside the smoke).
        let gradient: Option<&dyn Fn(usize) -> Vec3> = match s.gradients {
            Gradients::Analytic if !near_light => Some(&analytic),
            _ => None,
        };
        let params = ZoneParams {
            threshold: s.threshold,
            max_halvings: s.max_halvings,
            shape: s.zone,
        };
        RecordEstimate {
            record: VolumeRecord::shape(x, e, e_at, gradient, initial, &params),
            sigma: variance.max(0.0).sqrt(),
            per_direction,
        }
    }

    /// Whether any medium emits at `x` or at the 18 axis ends at distance `r`.
    fn emission_within(&self, x: Vec3, r: f32) -> bool {
        std::iter::once(x)
            .chain(zone::AXIS_DIRECTIONS.iter().map(|a| x + *a * r))
            .any(|p| crate::medium::march::coefficients_at(&self.scene.media, p).2 != Vec3::ZERO)
    }

    /// `[cache] source_extinction = "local"`: mean σ_t over `x + t d`, t within half a
    /// voxel of the record (midpoint rule, 4 points).
    pub(super) fn local_kappa(&self, x: Vec3, d: Vec3) -> f32 {
        let h = 0.5 * self.step;
        (0..4)
            .map(|i| self.sigma_t(x + d * (h * ((i as f32 + 0.5) / 2.0 - 1.0))))
            .sum::<f32>()
            / 4.0
    }

    /// The Monte Carlo estimate of E_4π (in anisotropic smoke also of the view-weighted
    /// Ẽ) at `x` from `directions` stratified reference paths (all light but the delta
    /// lights' direct part when `direct = "exact"`), and, with `sources`, each path's
    /// equivalent point source of E_4π (METHOD.md §3); last, the sampled directions.
    /// With `paired = Some((seed, index))` direction k's path draws from the stream
    /// `(seed, index, k)` and each direction's contribution Y(e_k) is returned.
    pub(super) fn incident(
        &self,
        x: Vec3,
        rng: &mut Rng,
        sources: bool,
        paired: Option<(u64, u64)>,
    ) -> Incident {
        let s = &self.settings;
        let mut e = Vec3::ZERO;
        let mut e_iso = Vec3::ZERO;
        let mut y2 = 0.0f64;
        let mut channels: Option<[Vec<Source>; 3]> = self.chromatic.then(Default::default);
        let mut srcs: Vec<Source> = Vec::new();
        let near_limit = NEAR_SOURCE_VOXELS * self.step;
        let local = s.source_extinction == SourceExtinction::Local;
        // Stratified directions, one reference path each ([`stratum`]; in anisotropic
        // smoke the view-weighted mixture of [`view_direction`](Self::view_direction)).
        let n = s.directions.max(1);
        let mut directions = Vec::with_capacity(n);
        let mut per_direction = Vec::new();
        let mut own;
        for k in 0..n {
            let rng: &mut Rng = match paired {
                Some((seed, index)) => {
                    own = Rng::for_sample(seed, index, k as u64);
                    per_direction.push(0.0);
                    &mut own
                }
                None => &mut *rng,
            };
            let (w, weight, weight_iso) = match &self.phase {
                None => {
                    let (u1, u2, cells) = stratum(k, n, rng);
                    let weight = 4.0 * PI / cells as f32;
                    (uniform_sphere(u1, u2), weight, weight)
                }
                Some(view) => self.view_direction(view, x, k, n, rng),
            };
            directions.push(w);
            let (l, first, _) = self
                .path
                .radiance_ex(x, w, rng, false, true, Prior::VOLUME_VERTEX);
            if !l.is_finite() || l == Vec3::ZERO {
                continue;
            }
            e += l * weight;
            y2 += (luminance(l * weight) as f64).powi(2);
            if let Some(last) = per_direction.last_mut() {
                *last = luminance(l * weight);
            }
            let ek = l * weight_iso;
            e_iso += ek;
            if !sources {
                continue;
            }
            // The path's source: held constant (first vertex closer than
            // NEAR_SOURCE_VOXELS), near (at its first vertex) or distant (escaped).
            let vertex = match first.vertex {
                Some(v) if (v - x).length() < near_limit => {
                    let constant = Source::Constant { irradiance: ek };
                    match &mut channels {
                        Some(lists) => lists.iter_mut().for_each(|l| l.push(constant)),
                        None => srcs.push(constant),
                    }
                    continue;
                }
                vertex => vertex,
            };
            let source = |kappa: f32| match vertex {
                Some(v) => Source::near(x, v, ek, kappa),
                None => Source::Distant {
                    direction: w,
                    irradiance: ek,
                    kappa,
                },
            };
            let reach = vertex.map_or_else(|| self.exit_distance(x, w), |v| (v - x).length());
            match &mut channels {
                // Chromatic extinction: one source per channel with that channel's κ.
                Some(lists) => {
                    let kappa = if local {
                        self.local_kappa_rgb(x, w)
                    } else {
                        self.tau_rgb(x, w, reach, 0.5) / reach.max(1e-6)
                    };
                    for (c, list) in lists.iter_mut().enumerate() {
                        list.push(source(kappa[c]));
                    }
                }
                None => {
                    let kappa = if local {
                        self.local_kappa(x, w)
                    } else {
                        self.tau(x, w, reach, 0.5).0 / reach.max(1e-6)
                    };
                    srcs.push(source(kappa));
                }
            }
        }
        let y = luminance(e) as f64;
        Incident {
            view: e,
            isotropic: e_iso,
            sources: srcs,
            channels,
            directions,
            variance: (y2 - y * y / n as f64).max(0.0) as f32,
            per_direction,
        }
    }

    /// [`local_kappa`](Self::local_kappa) per channel (chromatic extinction).
    fn local_kappa_rgb(&self, x: Vec3, d: Vec3) -> Vec3 {
        let h = 0.5 * self.step;
        (0..4)
            .map(|i| {
                let p = x + d * (h * ((i as f32 + 0.5) / 2.0 - 1.0));
                crate::medium::march::coefficients_at(&self.scene.media, p).0
            })
            .sum::<Vec3>()
            / 4.0
    }

    /// Direction `k` of `n` of a record at `x` in anisotropic smoke and its weights in
    /// the estimates `Ẽ ≈ Σ_k weight_k L_k` of the view-weighted irradiance
    /// `Ẽ = ∫ L(ω) 4π p(ω) dω` (`cache::view_phase`) and `E_4π ≈ Σ_k weight'_k L_k`
    /// (the same without the factor 4πp): the first `n_u = ⌈n/2⌉` directions
    /// stratified uniform, the other `n_h` stratified by the HG density `q_h` about
    /// `−ω_o` (g: [`ViewPhase::sampling_g`]), combined by the balance heuristic
    /// `w_u = (n_u/4π)/(n_u/4π + n_h q_h)`, `w_h = 1 − w_u`. A uniform direction in a cell
    /// of area fraction f weighs `4π f · 4πp · w_u`; an HG one in a cell of fraction f
    /// of the unit square `f · 4πp · w_h/q_h = f · 4πp · n_h/(n_u/4π + n_h q_h)`.
    fn view_direction(
        &self,
        view: &ViewPhase,
        x: Vec3,
        k: usize,
        n: usize,
        rng: &mut Rng,
    ) -> (Vec3, f32, f32) {
        let media = &self.scene.media;
        let n_u = n.div_ceil(2);
        let n_h = n - n_u;
        let omega_o = view.view(x);
        let g = view.sampling_g(media, x);
        let (w, fraction, uniform) = if k < n_u {
            let (u1, u2, cells) = stratum(k, n_u, rng);
            (uniform_sphere(u1, u2), 1.0 / cells as f32, true)
        } else {
            let (u1, u2, cells) = stratum(k - n_u, n_h, rng);
            (-sample_hg(omega_o, g, u1, u2).0, 1.0 / cells as f32, false)
        };
        let q_h = hg(-w.dot(omega_o), g);
        let denominator = n_u as f32 / (4.0 * PI) + n_h as f32 * q_h;
        let phase = view.weight(media, x, w);
        let weight_iso = if uniform {
            4.0 * PI * fraction * (n_u as f32 / (4.0 * PI)) / denominator
        } else {
            fraction * n_h as f32 / denominator
        };
        (w, weight_iso * phase, weight_iso)
    }

    /// Distance along `x + t d`, at most `cap`, at which the optical depth (luminance,
    /// all media; midpoint rule at quarter-voxel steps) reaches `tau_max`; at least a
    /// quarter voxel.
    pub(super) fn optical_reach(&self, x: Vec3, d: Vec3, tau_max: f32, cap: f32) -> f32 {
        let h = 0.25 * self.step;
        let (mut tau, mut reach) = (0.0, cap);
        let steps = Steps::Jittered { h, u: 0.5 };
        march(&self.scene.media, x, d, (0.0, cap), steps, |s| {
            let st = luminance(s.sigma_t);
            if tau + st * s.dt >= tau_max {
                reach = (s.start + (tau_max - tau) / st.max(1e-12)).max(h);
                return Walk::Stop;
            }
            tau += st * s.dt;
            Walk::Continue
        });
        reach
    }
}

/// A record's equivalent sources laid out for evaluation: one set (grey extinction), or
/// one per channel, each with its channel's κ.
enum RecordSources {
    Grey(Box<SourceSet>),
    Chromatic(Box<[SourceSet; 3]>),
}

impl RecordSources {
    /// The re-estimated E_4π at `p` ([`SourceSet::irradiance`], channel c from set c).
    fn irradiance(&self, p: Vec3) -> Vec3 {
        match self {
            RecordSources::Grey(s) => s.irradiance(p),
            RecordSources::Chromatic(sets) => {
                let [r, g, b] = &**sets;
                Vec3::new(r.irradiance(p).x, g.irradiance(p).y, b.irradiance(p).z)
            }
        }
    }

    /// `G1` along unit axis `a` ([`SourceSet::gradient_along`], channel c from set c).
    fn gradient_along(&self, a: Vec3) -> Vec3 {
        match self {
            RecordSources::Grey(s) => s.gradient_along(a),
            RecordSources::Chromatic(sets) => {
                let [r, g, b] = &**sets;
                Vec3::new(
                    r.gradient_along(a).x,
                    g.gradient_along(a).y,
                    b.gradient_along(a).z,
                )
            }
        }
    }
}

/// A record's Monte Carlo estimates from its reference paths ([`CachedVolume::incident`]).
pub(super) struct Incident {
    /// The view-weighted irradiance Ẽ (E_4π in isotropic smoke).
    pub(super) view: Vec3,
    /// E_4π.
    pub(super) isotropic: Vec3,
    /// One equivalent source of E_4π per path (grey extinction).
    pub(super) sources: Vec<Source>,
    /// Chromatic extinction: per channel c, one source per path with channel c's κ
    /// (only channel c of their values is read); `sources` is then empty.
    pub(super) channels: Option<[Vec<Source>; 3]>,
    /// The sampled directions.
    pub(super) directions: Vec<Vec3>,
    /// Estimated variance of Y(view) over the paths taken as independent samples,
    /// `Var Y(E) ≈ Σ_k Y(e_k)² − (Σ_k Y(e_k))²/N` (conservative for the stratified
    /// directions).
    pub(super) variance: f32,
    /// With paired streams, Y(e_k) of each direction k (0 where its path brought nothing).
    pub(super) per_direction: Vec<f32>,
}

/// A record with the figures of its Monte Carlo estimate.
pub struct RecordEstimate {
    pub record: VolumeRecord,
    /// Standard error of Y(E) from the paths' spread (`Incident::variance`).
    pub sigma: f32,
    /// With paired streams (`CachedVolume::paired_streams`), each direction's Y(e_k),
    /// in direction order; empty otherwise.
    pub per_direction: Vec<f32>,
}

/// Cell `k` of `n` stratified cells of the unit square and a point in it: `rows` bands
/// of u2, each cut into its own number of cells of u1 (the last band may hold fewer).
/// Returns `(u1, u2, m)` with `1/m = 1/(rows · cells in its band)` the cell's area, so
/// that the areas sum to 1 and `Σ g(u)/m` is unbiased for `∫ g` for any n.
fn stratum(k: usize, n: usize, rng: &mut Rng) -> (f32, f32, usize) {
    let side = (n as f32).sqrt().ceil() as usize;
    let rows = n.div_ceil(side);
    let (a, b) = (k % side, k / side);
    let cells = side.min(n - b * side);
    let u1 = ((a as f32) + rng.uniform()) / cells as f32;
    let u2 = ((b as f32 + rng.uniform()) / rows as f32).min(0.999_999);
    (u1, u2, rows * cells)
}
