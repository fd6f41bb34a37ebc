//! Ray queries: a compressed-wide BVH (obvhs `CwBvh`) over the world-space triangles and a
//! Möller–Trumbore ray/triangle test.

use glam::{Vec3, Vec3A};
use obvhs::{
    BvhBuildParams,
    cwbvh::{CwBvh, builder::build_cwbvh_from_tris},
    ray::{Ray, RayHit},
};
use std::time::Duration;

/// Tolerance on the barycentric coordinates: points up to this far (relative to the triangle)
/// outside an edge still count as hits, so rays through a shared edge never fall in a gap.
pub const EDGE_EPSILON: f32 = 1.0e-7;

/// A triangle prepared for intersection: first vertex and the two edges from it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PreparedTriangle {
    p0: Vec3A,
    e1: Vec3A,
    e2: Vec3A,
    /// Index in [`super::Surfaces::triangles`].
    index: u32,
}

impl PreparedTriangle {
    pub(crate) fn new(p: [Vec3; 3], index: u32) -> Self {
        let p0 = Vec3A::from(p[0]);
        PreparedTriangle {
            p0,
            e1: Vec3A::from(p[1]) - p0,
            e2: Vec3A::from(p[2]) - p0,
            index,
        }
    }
}

/// Möller–Trumbore ray/triangle intersection in f32.
///
/// Returns `(t, u, v)` with the hit at `origin + t·dir = (1−u−v)·p0 + u·p1 + v·p2`, for
/// `t_min ≤ t < t_max`, both faces accepted. Barycentrics may undershoot 0 by
/// [`EDGE_EPSILON`] (they are not clamped here). Rays parallel to the plane miss.
#[inline]
pub fn intersect_triangle(
    p: [Vec3; 3],
    origin: Vec3,
    dir: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<(f32, f32, f32)> {
    let tri = PreparedTriangle::new(p, 0);
    intersect_prepared(&tri, origin.into(), dir.into(), t_min, t_max)
}

#[inline(always)]
fn intersect_prepared(
    tri: &PreparedTriangle,
    origin: Vec3A,
    dir: Vec3A,
    t_min: f32,
    t_max: f32,
) -> Option<(f32, f32, f32)> {
    let pvec = dir.cross(tri.e2);
    let det = tri.e1.dot(pvec);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv_det = 1.0 / det;
    let tvec = origin - tri.p0;
    let u = tvec.dot(pvec) * inv_det;
    if !(-EDGE_EPSILON..=1.0 + EDGE_EPSILON).contains(&u) {
        return None;
    }
    let qvec = tvec.cross(tri.e1);
    let v = dir.dot(qvec) * inv_det;
    if !(v >= -EDGE_EPSILON && u + v <= 1.0 + EDGE_EPSILON) {
        return None;
    }
    let t = tri.e2.dot(qvec) * inv_det;
    (t >= t_min && t < t_max).then_some((t, u, v))
}

/// The BVH and the triangles in BVH leaf order.
pub(crate) struct Bvh {
    bvh: CwBvh,
    /// `tris[i]` is the triangle for BVH primitive slot `i`.
    tris: Vec<PreparedTriangle>,
    /// Triangles left out because they coincide with an earlier one.
    pub(crate) coincident: usize,
}

/// The indices of `positions` that do not coincide with an earlier triangle (the same
/// three vertices, bit for bit, in any order): only the first of a coincident set is kept.
/// Coincident triangles make every BVH box overlap, which turns the build's reinsertion
/// search and every ray query linear in their number; the first of them is the one a
/// ray would report anyway (same distance, lowest index on ties).
fn distinct_triangles(positions: &[[Vec3; 3]]) -> Vec<u32> {
    let mut seen = std::collections::HashSet::with_capacity(positions.len());
    (0..positions.len() as u32)
        .filter(|&i| {
            let mut key = positions[i as usize].map(|p| p.to_array().map(f32::to_bits));
            key.sort_unstable();
            seen.insert(key)
        })
        .collect()
}

/// Result of a closest-hit traversal: the triangle index and Möller–Trumbore's (t, u, v).
#[derive(Clone, Copy, Debug)]
pub(crate) struct RawHit {
    pub triangle: u32,
    pub t: f32,
    pub u: f32,
    pub v: f32,
}

impl Bvh {
    /// Builds the BVH over `positions` (world space), leaving out the triangles that
    /// coincide with an earlier one ([`distinct_triangles`]). `None` for an empty list.
    pub(crate) fn build(positions: &[[Vec3; 3]]) -> Option<Bvh> {
        if positions.is_empty() {
            return None;
        }
        let kept = distinct_triangles(positions);
        let obvhs_tris: Vec<obvhs::triangle::Triangle> = kept
            .iter()
            .map(|&i| positions[i as usize])
            .map(|p| obvhs::triangle::Triangle {
                v0: p[0].into(),
                v1: p[1].into(),
                v2: p[2].into(),
            })
            .collect();
        let bvh = build_cwbvh_from_tris(
            &obvhs_tris,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let tris = bvh
            .primitive_indices
            .iter()
            .map(|&slot| {
                let i = kept[slot as usize];
                PreparedTriangle::new(positions[i as usize], i)
            })
            .collect();
        Some(Bvh {
            bvh,
            tris,
            coincident: positions.len() - kept.len(),
        })
    }

    /// Closest intersection with `t_min ≤ t < t_max`. Inputs must be finite (checked by the caller).
    ///
    /// The traversal runs on [`traversal_ray`] (the origin moved back by
    /// [`TRAVERSAL_MARGIN`]) and tests the triangles from the true origin, so hits closer
    /// than obvhs' box epsilon are found.
    pub(crate) fn closest(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_min: f32,
        t_max: f32,
    ) -> Option<RawHit> {
        let (o, d) = (Vec3A::from(origin), positive_zeros(dir));
        let ray = traversal_ray(o, d, t_min, t_max);
        let mut hit = RayHit::none();
        let mut best: Option<RawHit> = None;
        self.bvh.ray_traverse(ray, &mut hit, |_, slot| {
            let tri = &self.tris[slot];
            let t_hi = best.map_or(t_max, |b| b.t);
            match intersect_prepared(tri, o, d, t_min, t_hi) {
                Some((t, u, v)) => {
                    // Accepted hits have t below the current closest: each is the new closest.
                    best = Some(RawHit {
                        triangle: tri.index,
                        t,
                        u,
                        v,
                    });
                    t + TRAVERSAL_MARGIN
                }
                None => f32::INFINITY,
            }
        });
        best
    }

    /// Whether any triangle is hit with `t_min ≤ t < t_max` (same traversal as [`closest`](Self::closest)).
    pub(crate) fn any(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> bool {
        let (o, d) = (Vec3A::from(origin), positive_zeros(dir));
        let ray = traversal_ray(o, d, t_min, t_max);
        !self.bvh.ray_traverse_miss(ray, |_, slot| {
            intersect_prepared(&self.tris[slot], o, d, t_min, t_max)
                .map_or(f32::INFINITY, |(t, _, _)| t + TRAVERSAL_MARGIN)
        })
    }
}

/// How far back (in units of the ray's `t`) the BVH traversal starts. obvhs' compressed
/// wide BVH raises every child box's entry distance to 1e-4 (`cwbvh::node::EPSILON`), so
/// a box the ray leaves before t = 1e-4 is skipped: a wall 1e-4 ahead of a ray that
/// starts on a surface was missed (a camera ray re-cast from just before the wall it hit
/// saw nothing; hemisphere rays in a concave corner left through the other wall).
/// Starting the traversal 2e-4 earlier puts every box the true ray meets past that epsilon.
const TRAVERSAL_MARGIN: f32 = 2.0e-4;

/// The ray obvhs traverses: `origin − margin·dir`, its interval shifted by the margin.
fn traversal_ray(o: Vec3A, d: Vec3A, t_min: f32, t_max: f32) -> Ray {
    Ray::new(
        o - d * TRAVERSAL_MARGIN,
        d,
        t_min + TRAVERSAL_MARGIN,
        t_max + TRAVERSAL_MARGIN,
    )
}

/// `dir` with every −0.0 component replaced by +0.0 (`x + 0.0`). obvhs 0.4.0's CWBVH
/// traversal picks the ray octant with `d < 0` but inverts the direction with `signum`, which
/// disagree on −0.0: an axis-aligned ray such as `-Vec3::Z` (= (−0, −0, −1)) would miss
/// everything.
#[inline(always)]
fn positive_zeros(dir: Vec3) -> Vec3A {
    Vec3A::from(dir) + Vec3A::ZERO
}
