//! Ray queries on the surfaces (closest hit, occlusion) and what they return: the hit
//! with its normals, texture coordinates and material, and the albedo and emission there.

use super::{Surfaces, TextureId};
use glam::{Vec2, Vec3};

/// A ray/surface intersection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter: the hit is at `origin + t·dir` (in units of `|dir|`).
    pub t: f32,
    /// Index into [`Surfaces::triangles`].
    pub triangle: u32,
    /// Barycentric coordinate of vertex 1: `position = (1−u−v)·p0 + u·p1 + v·p2`.
    pub u: f32,
    /// Barycentric coordinate of vertex 2.
    pub v: f32,
    /// The hit point, interpolated from the vertices.
    pub position: Vec3,
    /// Unit geometric normal as stored (front side), regardless of the ray direction.
    pub geometric_normal: Vec3,
    /// Unit interpolated vertex normal (the geometric normal when there are none).
    pub shading_normal: Vec3,
    /// Interpolated texture coordinates, if the triangle has them.
    pub uv: Option<Vec2>,
    /// Index into [`Surfaces::materials`].
    pub material: u32,
    /// Whether the ray arrived on the front side (`dir · geometric_normal < 0`).
    pub front_face: bool,
}

impl Hit {
    /// `(n_g, n_s)`: the geometric and shading normals turned to the side the ray along
    /// `d` arrived from; a shading normal on the other side of the surface is replaced
    /// by the geometric one.
    pub fn facing_normals(&self, d: Vec3) -> (Vec3, Vec3) {
        let flip = if self.geometric_normal.dot(d) > 0.0 {
            -1.0
        } else {
            1.0
        };
        let ng = self.geometric_normal * flip;
        let ns = self.shading_normal * flip;
        (ng, if ns.dot(ng) <= 0.0 { ng } else { ns })
    }
}

impl Surfaces {
    /// The closest intersection of the ray `origin + t·dir` with `t_min ≤ t < t_max`
    /// (`dir` need not be unit; `t` is in units of `|dir|`). Both faces are hit. `None` on a
    /// miss or for non-finite / zero-direction rays.
    pub fn closest_hit(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        let bvh = self.bvh.as_ref()?;
        if !ray_ok(origin, dir, t_min, t_max) {
            return None;
        }
        let raw = bvh.closest(origin, dir, t_min, t_max)?;
        Some(self.make_hit(raw.triangle, raw.t, raw.u, raw.v, dir))
    }

    /// Whether the ray `origin + t·dir` hits any triangle with `t_min ≤ t < t_max`
    /// (shadow rays; stops at the first hit found).
    pub fn occluded(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> bool {
        match &self.bvh {
            Some(bvh) if ray_ok(origin, dir, t_min, t_max) => bvh.any(origin, dir, t_min, t_max),
            _ => false,
        }
    }

    /// Builds the [`Hit`] for triangle `triangle` at barycentrics `(u, v)` (clamped into the
    /// triangle) reached by a ray along `dir`.
    pub fn make_hit(&self, triangle: u32, t: f32, u: f32, v: f32, dir: Vec3) -> Hit {
        let tri = &self.triangles[triangle as usize];
        let (mut u, mut v) = (u.max(0.0), v.max(0.0));
        if u + v > 1.0 {
            let s = u + v;
            u /= s;
            v /= s;
        }
        let w = 1.0 - u - v;
        let [p0, p1, p2] = tri.positions;
        let position = w * p0 + u * p1 + v * p2;
        let geometric_normal = tri.geometric_normal();
        let shading_normal = tri
            .normals
            .map(|[n0, n1, n2]| (w * n0 + u * n1 + v * n2).normalize_or_zero())
            .filter(|n| *n != Vec3::ZERO)
            .unwrap_or(geometric_normal);
        let uv = tri.uvs.map(|[a, b, c]| w * a + u * b + v * c);
        Hit {
            t,
            triangle,
            u,
            v,
            position,
            geometric_normal,
            shading_normal,
            uv,
            material: tri.material,
            front_face: dir.dot(geometric_normal) < 0.0,
        }
    }

    /// Linear RGB albedo at the hit: the material's factor times its texture at the hit's UV
    /// (the factor alone when there is no texture or no UV).
    pub fn albedo_at(&self, hit: &Hit) -> Vec3 {
        let Some(m) = self.materials.get(hit.material as usize) else {
            return Vec3::ZERO;
        };
        Vec3::from(m.albedo) * self.texture_factor(m.albedo_texture, hit.uv)
    }

    /// Emitted radiance (W/(m² sr), linear RGB) leaving the hit point back along the ray:
    /// factor × texture, and zero on the back side of a single-sided material.
    pub fn emission_at(&self, hit: &Hit) -> Vec3 {
        let Some(m) = self.materials.get(hit.material as usize) else {
            return Vec3::ZERO;
        };
        if !m.is_emissive() || (!m.double_sided && !hit.front_face) {
            return Vec3::ZERO;
        }
        Vec3::from(m.emission) * self.texture_factor(m.emission_texture, hit.uv)
    }

    fn texture_factor(&self, id: Option<TextureId>, uv: Option<Vec2>) -> Vec3 {
        match (id.and_then(|id| self.texture(id)), uv) {
            (Some(tex), Some(uv)) => tex.sample(uv),
            _ => Vec3::ONE,
        }
    }
}

/// Whether a ray can be traced: finite origin and direction, non-zero direction, and a
/// non-empty, non-NaN interval.
fn ray_ok(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> bool {
    origin.is_finite() && dir.is_finite() && dir != Vec3::ZERO && t_min < t_max && !t_min.is_nan()
}
