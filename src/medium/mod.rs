//! Participating media: density grids turned into optical coefficients, the
//! majorant octree and its walk ([`majorant`]), and the tracking estimators built on
//! one walk.
//!
//! A medium is `σ_t(x) = k_t · max(v(x), 0)` and `σ_s(x) = k_s · max(v(x), 0)` (RGB
//! scales `k`, 1/m per unit grid value) with `v` the trilinear density lookup, plus an
//! optional emission coefficient `ε(x) = k_e · max(e(x), 0)` (W/(m³·sr), the source
//! term added to dL/ds, as Cycles' volume emission). Outside the density grid's
//! support box (active voxels dilated by one voxel) the medium is empty: a non-zero
//! background counts only inside that box.
//!
//! Tracking follows pbrt-v4's design: [`Medium::walk_majorants`] visits the
//! constant-majorant segments of a ray, and free-flight sampling (delta tracking)
//! and transmittance (ratio tracking) are both built on [`Medium::sample_tentative`],
//! which calls back at each tentative collision.

pub mod majorant;
pub mod march;
pub mod phase;

pub use majorant::{MajorantTree, Walk};

use crate::sampling::Rng;
use crate::volume::ScalarGrid;
use glam::Vec3;
use majorant::Scales;

/// Emission from a second grid (flame, temperature) sharing the density grid's transform.
#[derive(Clone, Debug)]
pub struct Emission {
    pub grid: ScalarGrid,
    /// `ε = scale · max(e, 0)`, W/(m³·sr) per unit grid value, RGB.
    pub scale: Vec3,
}

/// A heterogeneous medium with its majorant octree.
#[derive(Clone, Debug)]
pub struct Medium {
    pub name: String,
    pub density: ScalarGrid,
    /// σ_t per unit density (1/m), RGB.
    pub sigma_t_scale: Vec3,
    /// σ_s per unit density (1/m), RGB; σ_a = σ_t − σ_s.
    pub sigma_s_scale: Vec3,
    /// Henyey–Greenstein anisotropy.
    pub g: f32,
    pub emission: Option<Emission>,
    majorant: MajorantTree,
}

/// Coefficients at a point.
#[derive(Clone, Copy, Debug, Default)]
pub struct Coefficients {
    pub sigma_a: Vec3,
    pub sigma_s: Vec3,
    pub emission: Vec3,
}

impl Medium {
    /// Builds the medium and its majorant octree ([`MajorantTree::build`]).
    ///
    /// The majorant of a node is `max_c k_t[c] · max(v, 0)` over every voxel that
    /// trilinear interpolation reads inside the node (the node dilated by one voxel on
    /// the high side), so it bounds σ_t everywhere in the node. Where the emission grid
    /// is non-zero, the majorant is raised to at least 2 per voxel length, so that
    /// tentative collisions sample the emission even where density is near 0.
    pub fn new(
        name: String,
        density: ScalarGrid,
        sigma_t_scale: Vec3,
        sigma_s_scale: Vec3,
        g: f32,
        emission: Option<Emission>,
    ) -> Self {
        let voxel = density.transform().voxel_size().min_element() as f32;
        let scales = Scales {
            k_max: sigma_t_scale.max_element().max(0.0),
            k_min: sigma_t_scale.min_element().max(0.0),
            k_mean: sigma_t_scale.max(Vec3::ZERO).element_sum() / 3.0,
            emission_floor: match &emission {
                Some(e) if e.scale.max_element() > 0.0 => 2.0 / voxel,
                _ => 0.0,
            },
        };
        let majorant = MajorantTree::build(&density, emission.as_ref().map(|e| &e.grid), &scales);
        Medium {
            name,
            density,
            sigma_t_scale,
            sigma_s_scale,
            g,
            emission,
            majorant,
        }
    }

    /// True when the medium has no active voxel at all.
    pub fn is_empty(&self) -> bool {
        self.majorant.is_empty()
    }

    /// The majorant structure (for diagnostics and tests).
    pub fn majorants(&self) -> &MajorantTree {
        &self.majorant
    }

    /// World-space box outside which σ_t = 0, if any.
    pub fn world_bounds(&self) -> Option<(Vec3, Vec3)> {
        let (lo, hi) = self.majorant.index_box()?;
        let off = self.density.voxel_centre().offset() as f64;
        let lo = lo.as_dvec3() + glam::DVec3::splat(off);
        let hi = hi.as_dvec3() + glam::DVec3::splat(off);
        let (a, b) = self.density.transform().world_box_of_index_box(lo, hi);
        Some((a.as_vec3(), b.as_vec3()))
    }

    /// σ_a, σ_s and ε at world point `p`.
    #[inline]
    pub fn coefficients(&self, p: Vec3) -> Coefficients {
        let u = self.density.index_of_world(p);
        let v = self.density.trilinear_index(u).max(0.0);
        let sigma_t = self.sigma_t_scale * v;
        let sigma_s = self.sigma_s_scale * v;
        let emission = match &self.emission {
            Some(e) => e.scale * e.grid.trilinear_index(u).max(0.0),
            None => Vec3::ZERO,
        };
        Coefficients {
            sigma_a: (sigma_t - sigma_s).max(Vec3::ZERO),
            sigma_s,
            emission,
        }
    }

    /// Visits the constant-majorant segments of the ray `o + t·d` over `[t0, t1]`
    /// in order: `f(t_start, t_end, σ̄)`; stops early when `f` returns [`Walk::Stop`].
    /// The segments are the leaves of the majorant octree the ray crosses
    /// ([`MajorantTree::walk`]); the ray parameter is the same in world and index space
    /// because the map is affine.
    pub fn walk_majorants(
        &self,
        o: Vec3,
        d: Vec3,
        t0: f32,
        t1: f32,
        mut f: impl FnMut(f32, f32, f32) -> Walk,
    ) {
        self.walk_bounds(o, d, t0, t1, |a, b, sigma, _, _| f(a, b, sigma));
    }

    /// [`walk_majorants`](Self::walk_majorants) with each cell's control extinction and
    /// residual bound as well: `f(t_start, t_end, σ̄, σ_c, μ)`.
    pub fn walk_bounds(
        &self,
        o: Vec3,
        d: Vec3,
        t0: f32,
        t1: f32,
        f: impl FnMut(f32, f32, f32, f32, f32) -> Walk,
    ) {
        let uo = self.density.index_of_world(o);
        let ud = self.density.transform().world_to_index_vector(d);
        self.majorant.walk(uo, ud, t0, t1, f);
    }

    /// Samples tentative collisions with the majorant process along `[t0, t1]`:
    /// exponential steps of rate σ̄ within each segment; calls `f(t, σ̄)` at each,
    /// in order, until it returns [`Walk::Stop`]. Returns true if stopped by `f`.
    pub fn sample_tentative(
        &self,
        o: Vec3,
        d: Vec3,
        t0: f32,
        t1: f32,
        rng: &mut Rng,
        mut f: impl FnMut(f32, f32, &mut Rng) -> Walk,
    ) -> bool {
        let mut stopped = false;
        let mut budget = -(1.0 - rng.uniform()).ln();
        self.walk_majorants(o, d, t0, t1, |s0, s1, sigma| {
            if sigma <= 0.0 {
                return Walk::Continue;
            }
            let mut s = s0;
            loop {
                let room = sigma * (s1 - s);
                if budget >= room {
                    budget -= room;
                    return Walk::Continue;
                }
                s += budget / sigma;
                if f(s, sigma, rng) == Walk::Stop {
                    stopped = true;
                    return Walk::Stop;
                }
                budget = -(1.0 - rng.uniform()).ln();
            }
        });
        stopped
    }

    /// Residual ratio-tracking estimate of the transmittance `T = exp(−∫σ_t)` along
    /// `[t0, t1]` (Novák, Selle & Jarosz 2014): per majorant cell a control extinction
    /// σ_c is integrated exactly and only the residual is tracked,
    /// `T ≈ Π_cells e^{−σ_c Δt} · Π_i (1 − (σ_t(x_i) − σ_c)/μ)` over tentative collisions
    /// of rate μ = max(σ_max − σ_c, σ_c − σ_min), per channel, with unbiased Russian
    /// roulette once the largest channel drops below 0.1. Each factor lies in [0, 2].
    ///
    /// σ_c is the cell's mean σ_t: the estimate's relative second moment is
    /// `exp(∫(σ_t − σ_c)²/μ dt)`, and the mean makes the cell's `Var(σ_t)/μ` no larger than
    /// either bound would (a cell that is mostly smoke with an edge through it is nearly
    /// exact, where the lower bound 0 made it plain ratio tracking, whose factors are 0
    /// wherever σ_t reaches the majorant: a 0-or-1 answer). Where the cell is homogeneous
    /// (σ_min = σ_max, grey) the estimate is exact with no lookup.
    pub fn transmittance(&self, o: Vec3, d: Vec3, t0: f32, t1: f32, rng: &mut Rng) -> Vec3 {
        let mut tr = Vec3::ONE;
        self.walk_bounds(o, d, t0, t1, |s0, s1, _, control, residual| {
            if control > 0.0 {
                tr *= (-control * (s1 - s0)).exp();
            }
            if residual <= 0.0 {
                return Walk::Continue;
            }
            let mut s = s0;
            loop {
                s += -(1.0 - rng.uniform()).ln() / residual;
                if s >= s1 {
                    return Walk::Continue;
                }
                let c = self.coefficients(o + d * s);
                let sigma_t = c.sigma_a + c.sigma_s;
                tr *= (Vec3::ONE - (sigma_t - Vec3::splat(control)) / residual).max(Vec3::ZERO);
                let m = tr.max_element();
                if m <= 0.0 {
                    return Walk::Stop;
                }
                if m < 0.1 {
                    let q = m / 0.1;
                    if rng.uniform() >= q {
                        tr = Vec3::ZERO;
                        return Walk::Stop;
                    }
                    tr /= q;
                }
            }
        });
        tr
    }

    /// The optical depth `∫σ_t dt` along `[t0, t1]` by the midpoint rule at
    /// `steps_per_voxel` points per voxel ([`march::optical_depth`]).
    pub fn optical_depth(&self, o: Vec3, d: Vec3, t0: f32, t1: f32, steps_per_voxel: f32) -> Vec3 {
        let voxel = self.density.transform().voxel_size().min_element() as f32;
        let h = voxel / steps_per_voxel / d.length();
        march::optical_depth(std::slice::from_ref(self), o, d, t0, t1, h)
    }
}
