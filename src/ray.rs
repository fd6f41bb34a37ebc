//! Clipping a ray segment `o + t d` to a sphere or an axis-aligned box.

use glam::Vec3;

/// Entry and exit parameters of the segment `o + t d` (unit d) with a sphere, clipped to [t0, t1].
#[inline]
pub fn sphere_span(
    o: Vec3,
    d: Vec3,
    centre: Vec3,
    radius: f32,
    t0: f32,
    t1: f32,
) -> Option<(f32, f32)> {
    let oc = o - centre;
    let b = oc.dot(d);
    let c = oc.length_squared() - radius * radius;
    let disc = b * b - c;
    if disc <= 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let (a, z) = ((-b - s).max(t0), (-b + s).min(t1));
    (a < z).then_some((a, z))
}

/// `[max(t0, t_in), min(t1, t_out)]`: the segment `o + t d`, t ∈ [t0, t1], clipped to
/// the box [lo, hi] by the slab method (`inv_d = 1/d` per component). The segment meets
/// the box where the first end is below the second (or equal, touching).
#[inline]
pub fn box_span(o: Vec3, inv_d: Vec3, lo: Vec3, hi: Vec3, t0: f32, t1: f32) -> (f32, f32) {
    let a = (lo - o) * inv_d;
    let b = (hi - o) * inv_d;
    (
        a.min(b).max_element().max(t0),
        a.max(b).min_element().min(t1),
    )
}
