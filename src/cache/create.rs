//! Creating a volume record: its estimate, equivalent sources and zone.
//!
//! **Records**: E_4π from (a) every delta light (point, spot, sun) with its
//! transmittance (voxel-step quadrature) and (b) `directions` stratified uniform
//! sphere directions, each one path of the reference path tracer (so multiple
//! scattering, surfaces and non-delta lights are included): `E = Σ e_i`,
//! `e_i = 4π L_i / N`. Each contribution becomes an equivalent source; axes start at
//! the distance to surfaces along them (`initial_axes = "axis"`: one ray per axis;
//! `"samples"`: the nearest surface hit of the sample directions whose nearest axis it
//! is), capped at `max_radius_voxels`, and are halved by the interpolation-error test.

use super::record::ZoneParams;
use super::sources::{Source, SourceSet};
use super::volume::CachedVolume;
use super::{VolumeRecord, zone};
use crate::medium::Walk;
use crate::medium::march::{Steps, march};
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
        let scene = self.scene;
        let s = &self.settings;
        let mut rng = Rng::for_sample(seed ^ 0x05EC_04D5, u64::MAX - 7, index);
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
        let (scattered, srcs, directions) = self.incident(x, &mut rng, true);
        e += scattered;
        // Initial axes: distance to surfaces along each axis, capped by max_radius and by
        // half the distance to every point or spot light (a zone never reaches a light,
        // so 1/d² varies by at most 4× across it).
        let mut cap = s.max_radius_voxels * self.step;
        for light in &scene.lights.lights {
            if let Some(position) = light.position() {
                cap = cap.min(0.5 * (position - x).length());
            }
        }
        // A light within two maximal radii is what shortened the cap.
        let near_light = cap < s.max_radius_voxels * self.step;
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
        let set = SourceSet::new(x, &srcs);
        let e_at = |p: Vec3| {
            let mut r = Rng::new(index);
            direct(p, &mut r) + set.irradiance(p)
        };
        let analytic = |k: usize| set.gradient_along(zone::AXIS_DIRECTIONS[k]);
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
        VolumeRecord::shape(x, e, e_at, gradient, initial, &params)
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

    /// The Monte Carlo estimate of E_4π at `x` from `directions` stratified reference
    /// paths (all light but the delta lights' direct part when `direct = "exact"`), and,
    /// with `sources`, each path's equivalent point source (METHOD.md §3); last, the
    /// sampled directions.
    pub(super) fn incident(
        &self,
        x: Vec3,
        rng: &mut Rng,
        sources: bool,
    ) -> (Vec3, Vec<Source>, Vec<Vec3>) {
        let s = &self.settings;
        let mut e = Vec3::ZERO;
        let mut srcs: Vec<Source> = Vec::new();
        let near_limit = NEAR_SOURCE_VOXELS * self.step;
        let local = s.source_extinction == SourceExtinction::Local;
        // Stratified directions, one reference path each.
        // Stratified: `rows` bands of u2, each cut into its own number of cells of u1 (the
        // last band may hold fewer); each sample weighs 4π/(rows·cells in its band), so
        // the weights sum to 4π and the estimate stays unbiased for any N.
        let n = s.directions.max(1);
        let mut directions = Vec::with_capacity(n);
        let side = (n as f32).sqrt().ceil() as usize;
        let rows = n.div_ceil(side);
        for k in 0..n {
            let (a, b) = (k % side, k / side);
            let cells = side.min(n - b * side);
            let weight = 4.0 * PI / (rows * cells) as f32;
            let u1 = ((a as f32) + rng.uniform()) / cells as f32;
            let u2 = ((b as f32 + rng.uniform()) / rows as f32).min(0.999_999);
            let w = uniform_sphere(u1, u2);
            directions.push(w);
            let (l, first, _) = self
                .path
                .radiance_ex(x, w, rng, false, true, Prior::VOLUME_VERTEX);
            if !l.is_finite() || l == Vec3::ZERO {
                continue;
            }
            let ek = l * weight;
            e += ek;
            if !sources {
                continue;
            }
            match first.vertex {
                Some(v) if (v - x).length() < near_limit => {
                    srcs.push(Source::Constant { irradiance: ek })
                }
                Some(v) => {
                    let dist = (v - x).length();
                    let kappa = if local {
                        self.local_kappa(x, w)
                    } else {
                        let (tau, _) = self.tau(x, w, dist);
                        tau / dist.max(1e-6)
                    };
                    srcs.push(Source::near(x, v, ek, kappa));
                }
                None => {
                    let kappa = if local {
                        self.local_kappa(x, w)
                    } else {
                        let len = self.exit_distance(x, w);
                        let (tau, _) = self.tau(x, w, len);
                        tau / len.max(1e-6)
                    };
                    srcs.push(Source::Distant {
                        direction: w,
                        irradiance: ek,
                        kappa,
                    });
                }
            }
        }
        (e, srcs, directions)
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
