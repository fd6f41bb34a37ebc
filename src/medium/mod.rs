//! Participating media: density grids turned into optical coefficients, the
//! majorant grid with its 3D DDA, and the tracking estimators built on one walk.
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

pub mod march;
pub mod phase;

use crate::sampling::Rng;
use crate::volume::ScalarGrid;
use glam::{IVec3, Vec3};

/// Emission from a second grid (flame, temperature) sharing the density grid's transform.
#[derive(Clone, Debug)]
pub struct Emission {
    pub grid: ScalarGrid,
    /// `ε = scale · max(e, 0)`, W/(m³·sr) per unit grid value, RGB.
    pub scale: Vec3,
}

/// A heterogeneous medium with its majorant grid.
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
    majorant: MajorantGrid,
}

/// Coefficients at a point.
#[derive(Clone, Copy, Debug, Default)]
pub struct Coefficients {
    pub sigma_a: Vec3,
    pub sigma_s: Vec3,
    pub emission: Vec3,
}

/// A coarse grid of upper bounds of σ_t (max over channels), in the density
/// grid's lookup index space (after the voxel-centre shift).
#[derive(Clone, Debug)]
struct MajorantGrid {
    /// Lookup index of cell (0,0,0)'s low corner.
    base: IVec3,
    /// Edge of a cell in voxels.
    cell: i32,
    dims: IVec3,
    values: Vec<f32>,
    /// The control extinction σ_c of residual ratio tracking per cell: the mean of σ_t
    /// (over the channels and the voxels trilinear interpolation reads in the cell),
    /// clamped to the cell's bounds.
    controls: Vec<f32>,
    /// The bound μ of the residual per cell: `max(σ_max − σ_c, σ_c − σ_min)`, σ_max and
    /// σ_min the density's bounds of σ_t in the cell (over channels and voxels).
    residuals: Vec<f32>,
}

/// How a tentative-collision callback wants the walk to go on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Walk {
    Continue,
    Stop,
}

impl Medium {
    /// Builds the medium and its majorant grid (cells of `cell` voxels; 4 is a good default).
    ///
    /// The majorant of a cell is `max_c k_t[c] · max(v, 0)` over every voxel that
    /// trilinear interpolation reads inside the cell (the cell dilated by one voxel on
    /// the high side), so it bounds σ_t everywhere in the cell. Where the emission grid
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
        let k = sigma_t_scale.max_element().max(0.0);
        let mut lo = IVec3::splat(i32::MAX);
        let mut hi = IVec3::splat(i32::MIN);
        for (a, b) in [
            density.active_index_bounds(),
            emission.as_ref().and_then(|e| e.grid.active_index_bounds()),
        ]
        .into_iter()
        .flatten()
        {
            lo = lo.min(a);
            hi = hi.max(b);
        }
        let majorant = if lo.x > hi.x {
            MajorantGrid {
                base: IVec3::ZERO,
                cell: 1,
                dims: IVec3::ZERO,
                values: Vec::new(),
                controls: Vec::new(),
                residuals: Vec::new(),
            }
        } else {
            // The field is non-zero for lookup index u in (lo − 1, hi + 1).
            let lo = lo - IVec3::ONE;
            let hi = hi + IVec3::ONE;
            let extent = hi - lo;
            let mut cell = 4;
            while {
                let d = (extent + IVec3::splat(cell - 1)) / cell;
                (d.x as i64) * (d.y as i64) * (d.z as i64) > 8_000_000
            } {
                cell *= 2;
            }
            let dims = (extent + IVec3::splat(cell - 1)) / cell;
            let voxel = density.transform().voxel_size().min_element() as f32;
            let emission_floor = 2.0 / voxel;
            let mut values = vec![0.0f32; (dims.x * dims.y * dims.z) as usize];
            let mut controls = vec![0.0f32; values.len()];
            let mut residuals = vec![0.0f32; values.len()];
            let k_min = sigma_t_scale.min_element().max(0.0);
            let k_mean = (sigma_t_scale.max(Vec3::ZERO)).element_sum() / 3.0;
            for z in 0..dims.z {
                for y in 0..dims.y {
                    for x in 0..dims.x {
                        let c0 = lo + IVec3::new(x, y, z) * cell;
                        let mut vmax = 0.0f32;
                        let mut vmin = f32::INFINITY;
                        let mut vsum = 0.0f64;
                        let mut emissive = false;
                        for k2 in c0.z..=c0.z + cell {
                            for j in c0.y..=c0.y + cell {
                                for i in c0.x..=c0.x + cell {
                                    let ijk = IVec3::new(i, j, k2);
                                    let v = density.value(ijk);
                                    vmax = vmax.max(v);
                                    vmin = vmin.min(v);
                                    vsum += v.max(0.0) as f64;
                                    if let Some(e) = &emission
                                        && e.grid.value(ijk) > 0.0
                                    {
                                        emissive = true;
                                    }
                                }
                            }
                        }
                        let sigma_max = k * vmax.max(0.0);
                        let sigma_min = (k_min * vmin.max(0.0)).min(sigma_max);
                        let reads = ((cell + 1) as f64).powi(3);
                        let control =
                            ((k_mean as f64 * vsum / reads) as f32).clamp(sigma_min, sigma_max);
                        let mut m = sigma_max;
                        if emissive
                            && emission
                                .as_ref()
                                .is_some_and(|e| e.scale.max_element() > 0.0)
                        {
                            m = m.max(emission_floor);
                        }
                        let at = ((z * dims.y + y) * dims.x + x) as usize;
                        values[at] = m;
                        controls[at] = control;
                        residuals[at] = (sigma_max - control).max(control - sigma_min);
                    }
                }
            }
            MajorantGrid {
                base: lo,
                cell,
                dims,
                values,
                controls,
                residuals,
            }
        };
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
        self.majorant.values.iter().all(|&v| v <= 0.0)
    }

    /// World-space box outside which σ_t = 0, if any.
    pub fn world_bounds(&self) -> Option<(Vec3, Vec3)> {
        let m = &self.majorant;
        if m.values.is_empty() {
            return None;
        }
        let off = self.density.voxel_centre().offset() as f64;
        let lo = m.base.as_dvec3() + glam::DVec3::splat(off);
        let hi = (m.base + m.dims * m.cell).as_dvec3() + glam::DVec3::splat(off);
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
    /// A 3D DDA (Amanatides & Woo 1987) over the majorant cells; the ray parameter
    /// is the same in world and index space because the map is affine.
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
        mut f: impl FnMut(f32, f32, f32, f32, f32) -> Walk,
    ) {
        let m = &self.majorant;
        if m.values.is_empty() || t1 <= t0 {
            return;
        }
        let cell = m.cell as f32;
        // Ray in cell coordinates: g(t) = (u(t) − base)/cell.
        let go = (self.density.index_of_world(o) - m.base.as_vec3()) / cell;
        let gd = self.density.transform().world_to_index_vector(d) / cell;
        let dims = m.dims.as_vec3();
        let mut ta = t0;
        let mut tb = t1;
        for a in 0..3 {
            if gd[a].abs() < 1e-30 {
                if go[a] < 0.0 || go[a] >= dims[a] {
                    return;
                }
            } else {
                let inv = 1.0 / gd[a];
                let (mut n, mut x) = ((0.0 - go[a]) * inv, (dims[a] - go[a]) * inv);
                if n > x {
                    std::mem::swap(&mut n, &mut x);
                }
                ta = ta.max(n);
                tb = tb.min(x);
            }
        }
        if ta >= tb {
            return;
        }
        let p = go + gd * ta;
        let mut c = p.floor().as_ivec3().clamp(IVec3::ZERO, m.dims - IVec3::ONE);
        let step = IVec3::new(
            if gd.x >= 0.0 { 1 } else { -1 },
            if gd.y >= 0.0 { 1 } else { -1 },
            if gd.z >= 0.0 { 1 } else { -1 },
        );
        let mut t_next = Vec3::ZERO;
        let mut t_delta = Vec3::ZERO;
        for a in 0..3 {
            if gd[a].abs() < 1e-30 {
                t_next[a] = f32::INFINITY;
                t_delta[a] = f32::INFINITY;
            } else {
                let boundary = if step[a] > 0 { c[a] + 1 } else { c[a] } as f32;
                t_next[a] = (boundary - go[a]) / gd[a];
                t_delta[a] = (1.0 / gd[a]).abs();
            }
        }
        let mut t = ta;
        loop {
            let axis = if t_next.x < t_next.y && t_next.x < t_next.z {
                0
            } else if t_next.y < t_next.z {
                1
            } else {
                2
            };
            let t_exit = t_next[axis].min(tb);
            let at = ((c.z * m.dims.y + c.y) * m.dims.x + c.x) as usize;
            if t_exit > t
                && f(t, t_exit, m.values[at], m.controls[at], m.residuals[at]) == Walk::Stop
            {
                return;
            }
            if t_exit >= tb {
                return;
            }
            t = t_exit;
            c[axis] += step[axis];
            if c[axis] < 0 || c[axis] >= m.dims[axis] {
                return;
            }
            t_next[axis] += t_delta[axis];
        }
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
