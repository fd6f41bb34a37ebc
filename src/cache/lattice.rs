//! A lazily evaluated lattice of in-scattering values for the cached render pass.
//!
//! The render pass needs `E_4π(x)` (records' indirect light plus the exact direct light)
//! at every voxel step of every camera sample: with many samples per pixel the same
//! neighbourhood is evaluated again and again. The lattice evaluates E once per corner
//! of a world-aligned grid of spacing `h` (one voxel) and blends the eight corners
//! around a point trilinearly:
//!
//! `D(x) = Σ_c w_c D_c` (direct light, always defined), and
//! `I(x) = Σ_{c covered} w_c I_c / Σ_{c covered} w_c` (records' indirect light, over the
//! corners some zone covers; undefined when none is), with the trilinear weights
//! `w_c = Π_axis (1 − |x − c|/h)`.
//!
//! Renormalising over covered corners keeps zone borders from being darkened by the
//! zeros of uncovered corners. Corner values are pure functions of the corner index
//! (their random stream is derived from it), so the image does not depend on which
//! thread evaluated a corner first. Storage is allocated per 8³ brick on first use, so
//! memory follows the part of the volume the camera sees.

use glam::{IVec3, Vec2, Vec3};
use std::sync::OnceLock;

/// Point and spot lights whose transmittance a corner holds (the first ones of a scene;
/// any further ones are computed per sample by the caller).
pub const POINT_LIGHTS: usize = 8;

/// One corner: direct E_4π, the records' indirect E_4π when a zone covers it, and
/// toward each of the first [`POINT_LIGHTS`] point and spot lights `(V, κ)`: the
/// visibility and the mean extinction `κ = τ/r` of the path to the light. Neither 1/r²
/// nor `T = e^{−κ r}` is trilinear near a light (T has a cone-shaped kink at it, ~σh/2
/// within the voxel around it, where 1/r² puts most of the light); κ and V are smooth,
/// so the caller blends them and applies `V e^{−κ r}/r²` with the exact r of the sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CornerValue {
    pub direct: Vec3,
    pub indirect: Option<Vec3>,
    pub points: [Vec2; POINT_LIGHTS],
}

/// A lattice sample: the blends of the module doc.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatticeSample {
    /// `D(x)`, always defined.
    pub direct: Vec3,
    /// `I(x)`, over the covered corners; `None` when none is.
    pub indirect: Option<Vec3>,
    /// `Σ_c w_c (V, κ)_c,l` per point light l.
    pub points: [Vec2; POINT_LIGHTS],
}

const BRICK_LOG2: i32 = 3;
const BRICK: usize = 1 << BRICK_LOG2;
const BRICK_CORNERS: usize = BRICK * BRICK * BRICK;

type Brick = Box<[OnceLock<CornerValue>]>;

/// The lattice over a box.
pub struct Lattice {
    origin: Vec3,
    spacing: f32,
    /// Corners per axis.
    dims: IVec3,
    /// Bricks per axis.
    bricks_dims: IVec3,
    bricks: Vec<OnceLock<Brick>>,
}

impl Lattice {
    /// Largest brick count a lattice may index (≈ 2 · 10⁹ corners); beyond it the
    /// caller evaluates E directly.
    pub const MAX_BRICKS: usize = 1 << 22;

    /// A lattice of spacing `spacing` covering `[lo, hi]`, or `None` when the box is
    /// degenerate or needs more than [`Self::MAX_BRICKS`] bricks.
    pub fn new(lo: Vec3, hi: Vec3, spacing: f32) -> Option<Lattice> {
        if spacing.is_nan()
            || spacing <= 0.0
            || !lo.is_finite()
            || !hi.is_finite()
            || hi.cmplt(lo).any()
        {
            return None;
        }
        let cells = ((hi - lo) / spacing).ceil();
        if cells.max_element() > 1e6 {
            return None;
        }
        let dims = cells.as_ivec3() + IVec3::splat(2);
        let bricks_dims = (dims + IVec3::splat(BRICK as i32 - 1)) / BRICK as i32;
        let count = bricks_dims.x as usize * bricks_dims.y as usize * bricks_dims.z as usize;
        if count > Self::MAX_BRICKS {
            return None;
        }
        Some(Lattice {
            origin: lo,
            spacing,
            dims,
            bricks_dims,
            bricks: (0..count).map(|_| OnceLock::new()).collect(),
        })
    }

    /// World position of corner `c`.
    #[inline]
    pub fn corner_position(&self, c: IVec3) -> Vec3 {
        self.origin + c.as_vec3() * self.spacing
    }

    /// Linear index of corner `c` (the seed of its random stream).
    #[inline]
    pub fn corner_index(&self, c: IVec3) -> u64 {
        (c.z as u64 * self.dims.y as u64 + c.y as u64) * self.dims.x as u64 + c.x as u64
    }

    /// Bricks allocated so far (memory: 8³ corners each).
    pub fn bricks_used(&self) -> usize {
        self.bricks.iter().filter(|b| b.get().is_some()).count()
    }

    /// The value at corner `c`, evaluated by `eval(position, index)` on first use.
    fn corner(&self, c: IVec3, eval: &impl Fn(Vec3, u64) -> CornerValue) -> CornerValue {
        let b = c >> BRICK_LOG2;
        let bi = (b.z as usize * self.bricks_dims.y as usize + b.y as usize)
            * self.bricks_dims.x as usize
            + b.x as usize;
        let brick = self.bricks[bi].get_or_init(|| {
            (0..BRICK_CORNERS)
                .map(|_| OnceLock::new())
                .collect::<Vec<_>>()
                .into_boxed_slice()
        });
        let l = c & IVec3::splat(BRICK as i32 - 1);
        let li = (l.z as usize * BRICK + l.y as usize) * BRICK + l.x as usize;
        *brick[li].get_or_init(|| eval(self.corner_position(c), self.corner_index(c)))
    }

    /// `(D(x), I(x))` by the blends of the module doc; `None` when `x` is outside the
    /// lattice.
    pub fn sample(
        &self,
        x: Vec3,
        eval: &impl Fn(Vec3, u64) -> CornerValue,
    ) -> Option<LatticeSample> {
        let u = (x - self.origin) / self.spacing;
        let base = u.floor();
        let f = u - base;
        let b = base.as_ivec3();
        if b.cmplt(IVec3::ZERO).any() || (b + IVec3::ONE).cmpge(self.dims).any() {
            return None;
        }
        let mut direct = Vec3::ZERO;
        let mut points = [Vec2::ZERO; POINT_LIGHTS];
        let (mut indirect, mut covered_weight) = (Vec3::ZERO, 0.0f32);
        for corner in 0..8 {
            let o = IVec3::new(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
            let w = (if o.x == 1 { f.x } else { 1.0 - f.x })
                * (if o.y == 1 { f.y } else { 1.0 - f.y })
                * (if o.z == 1 { f.z } else { 1.0 - f.z });
            if w <= 0.0 {
                continue;
            }
            let v = self.corner(b + o, eval);
            direct += w * v.direct;
            for (p, t) in points.iter_mut().zip(&v.points) {
                *p += w * *t;
            }
            if let Some(i) = v.indirect {
                indirect += w * i;
                covered_weight += w;
            }
        }
        let indirect = (covered_weight > 0.0).then(|| indirect / covered_weight);
        Some(LatticeSample {
            direct,
            indirect,
            points,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Trilinear blending reproduces any affine field exactly; corners are evaluated
    /// once each.
    #[test]
    fn affine_fields_are_exact_and_corners_evaluated_once() {
        let lat = Lattice::new(Vec3::new(-1.0, 0.5, 2.0), Vec3::new(3.0, 4.0, 5.0), 0.25).unwrap();
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let f = |p: Vec3| Vec3::new(2.0 * p.x - p.y + 3.0, p.z + 0.5 * p.x, 7.0 - p.y);
        let eval = |p: Vec3, _i: u64| {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            CornerValue {
                direct: f(p),
                indirect: Some(2.0 * f(p)),
                points: [f(p).truncate(); POINT_LIGHTS],
            }
        };
        let mut rng = crate::sampling::Rng::new(5);
        for _ in 0..2000 {
            let p = Vec3::new(
                -1.0 + 4.0 * rng.uniform(),
                0.5 + 3.5 * rng.uniform(),
                2.0 + 3.0 * rng.uniform(),
            );
            let LatticeSample {
                direct: d,
                indirect: i,
                points,
            } = lat.sample(p, &eval).unwrap();
            assert!((d - f(p)).abs().max_element() < 1e-4, "{p} {d} {}", f(p));
            assert!((i.unwrap() - 2.0 * f(p)).abs().max_element() < 2e-4);
            assert!((points[3] - f(p).truncate()).abs().max_element() < 1e-4);
        }
        let n = calls.load(std::sync::atomic::Ordering::Relaxed);
        let corners = 17 * 15 * 13;
        assert!(
            n <= corners,
            "{n} evaluations for at most {corners} corners"
        );
        assert!(lat.sample(Vec3::new(-2.0, 1.0, 3.0), &eval).is_none());
    }

    /// Uncovered corners do not darken the indirect blend; with no covered corner the
    /// indirect value is undefined.
    #[test]
    fn indirect_blend_renormalises_over_covered_corners() {
        let lat = Lattice::new(Vec3::ZERO, Vec3::splat(2.0), 1.0).unwrap();
        let eval = |p: Vec3, _i: u64| CornerValue {
            direct: Vec3::ONE,
            indirect: (p.x < 0.5).then_some(Vec3::splat(4.0)),
            points: [Vec2::ZERO; POINT_LIGHTS],
        };
        let s = lat.sample(Vec3::new(0.3, 0.6, 0.2), &eval).unwrap();
        let (d, i) = (s.direct, s.indirect);
        assert!((d - Vec3::ONE).abs().max_element() < 1e-6);
        assert!((i.unwrap() - Vec3::splat(4.0)).abs().max_element() < 1e-5);
        let none = |_p: Vec3, _i: u64| CornerValue {
            direct: Vec3::ZERO,
            indirect: None,
            points: [Vec2::ZERO; POINT_LIGHTS],
        };
        let lat2 = Lattice::new(Vec3::ZERO, Vec3::splat(2.0), 1.0).unwrap();
        assert_eq!(lat2.sample(Vec3::splat(0.5), &none).unwrap().indirect, None);
    }
}
