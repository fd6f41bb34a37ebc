//! The thesis' 18-axis adaptive influence zone of a volume record (METHOD.md §3).
//!
//! Axes (world frame): the 8 directions of the (x, y) plane 45° apart, ±z, the four
//! (±1, 0, ±1)/√2 and the four (0, ±1, ±1)/√2. The 6 principal axes cut space into 8
//! octants; each octant's spherical triangle (X, Y, Z) is cut into 4 sub-triangles by
//! the octant's three diagonal axes XY, XZ, YZ: (X, XY, XZ), (Y, YZ, XY), (Z, XZ, YZ)
//! and (XY, YZ, XZ). Axis k has a length d_k; its end point is `S_k = R + a_k d_k`.
//!
//! For a point P: the sub-triangle (S_1, S_2, S_3) crossed by the ray R→P gives the
//! crossing point P' on the flat triangle, the barycentric coordinates (U, V, W) of P'
//! and the border distance |RP'|. P is inside iff |RP| < |RP'|; the weight is
//! `w = |RP'|/|RP| − 1`.

use glam::{Vec3, Vec4};

/// Number of axes of a volume record's zone.
pub const AXES: usize = 18;

const S: f32 = std::f32::consts::FRAC_1_SQRT_2;

/// The 18 unit axes. Indices: 0..8 in the (x, y) plane starting at +x, counter-clockwise
/// (0 = +x, 1 = (+x+y), 2 = +y, 3 = (−x+y), 4 = −x, 5 = (−x−y), 6 = −y, 7 = (+x−y)),
/// 8 = +z, 9 = −z, 10..14 = (±1, 0, ±1)/√2, 14..18 = (0, ±1, ±1)/√2.
pub const AXIS_DIRECTIONS: [Vec3; AXES] = [
    Vec3::new(1.0, 0.0, 0.0),
    Vec3::new(S, S, 0.0),
    Vec3::new(0.0, 1.0, 0.0),
    Vec3::new(-S, S, 0.0),
    Vec3::new(-1.0, 0.0, 0.0),
    Vec3::new(-S, -S, 0.0),
    Vec3::new(0.0, -1.0, 0.0),
    Vec3::new(S, -S, 0.0),
    Vec3::new(0.0, 0.0, 1.0),
    Vec3::new(0.0, 0.0, -1.0),
    Vec3::new(S, 0.0, S),
    Vec3::new(S, 0.0, -S),
    Vec3::new(-S, 0.0, S),
    Vec3::new(-S, 0.0, -S),
    Vec3::new(0.0, S, S),
    Vec3::new(0.0, S, -S),
    Vec3::new(0.0, -S, S),
    Vec3::new(0.0, -S, -S),
];

fn principal(sign: f32, axis: usize) -> usize {
    match (axis, sign > 0.0) {
        (0, true) => 0,
        (0, false) => 4,
        (1, true) => 2,
        (1, false) => 6,
        (2, true) => 8,
        _ => 9,
    }
}

fn diagonal_xy(sx: f32, sy: f32) -> usize {
    match (sx > 0.0, sy > 0.0) {
        (true, true) => 1,
        (false, true) => 3,
        (false, false) => 5,
        (true, false) => 7,
    }
}

fn diagonal_xz(sx: f32, sz: f32) -> usize {
    match (sx > 0.0, sz > 0.0) {
        (true, true) => 10,
        (true, false) => 11,
        (false, true) => 12,
        (false, false) => 13,
    }
}

fn diagonal_yz(sy: f32, sz: f32) -> usize {
    match (sy > 0.0, sz > 0.0) {
        (true, true) => 14,
        (true, false) => 15,
        (false, true) => 16,
        (false, false) => 17,
    }
}

/// The four sub-triangles (axis indices) of the octant with signs (sx, sy, sz) = ±1.
pub fn octant_triangles(sx: f32, sy: f32, sz: f32) -> [[usize; 3]; 4] {
    let (x, y, z) = (principal(sx, 0), principal(sy, 1), principal(sz, 2));
    let (xy, xz, yz) = (
        diagonal_xy(sx, sy),
        diagonal_xz(sx, sz),
        diagonal_yz(sy, sz),
    );
    [[x, xy, xz], [y, yz, xy], [z, xz, yz], [xy, yz, xz]]
}

/// All 32 sub-triangles.
pub fn all_triangles() -> Vec<[usize; 3]> {
    let mut v = Vec::with_capacity(32);
    for n in 0..8 {
        let s = |b: usize| if n >> b & 1 == 0 { 1.0 } else { -1.0 };
        v.extend(octant_triangles(s(0), s(1), s(2)));
    }
    v
}

/// The axis closest in angle to the unit direction `w` (largest `a_k·w`).
pub fn nearest_axis(w: Vec3) -> usize {
    (0..AXES)
        .max_by(|&a, &b| {
            AXIS_DIRECTIONS[a]
                .dot(w)
                .total_cmp(&AXIS_DIRECTIONS[b].dot(w))
        })
        .unwrap_or(0)
}

/// Where the ray from the record centre in direction `v` crosses the zone border.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BorderHit {
    /// Axis indices of the sub-triangle.
    pub axes: [usize; 3],
    /// Barycentric coordinates of the crossing on (S_1, S_2, S_3).
    pub bary: [f32; 3],
    /// Border distance |RP'| along `v` (unit).
    pub distance: f32,
}

/// Whether unit `v` lies in the cone of unit axes (a, b, c) (any orientation).
#[inline]
fn in_cone(v: Vec3, a: Vec3, b: Vec3, c: Vec3) -> bool {
    let n = a.cross(b).dot(c).signum();
    let e = -1e-6;
    n * v.dot(a.cross(b)) >= e && n * v.dot(b.cross(c)) >= e && n * v.dot(c.cross(a)) >= e
}

/// The border crossing in unit direction `v` for axis lengths `lengths`:
/// the sub-triangle containing `v`, and the intersection of the ray `t·v` with the
/// plane through `a_i d_i` (i over the triangle's axes).
pub fn border(lengths: &[f32; AXES], v: Vec3) -> BorderHit {
    let chosen = cone_triangle(cone_index(v));
    debug_assert!({
        let [p, q, r] = chosen.map(|k| AXIS_DIRECTIONS[k]);
        in_cone(v, p, q, r) || v.length_squared() == 0.0 || !v.is_finite()
    });
    let p = chosen.map(|k| AXIS_DIRECTIONS[k] * lengths[k]);
    // Ray t·v against the plane of (p0, p1, p2): solve t v = p0 + β(p1 − p0) + γ(p2 − p0).
    let e1 = p[1] - p[0];
    let e2 = p[2] - p[0];
    let h = v.cross(e2);
    let det = e1.dot(h);
    let (mut beta, mut gamma, mut t) = (
        1.0 / 3.0,
        1.0 / 3.0,
        (lengths[chosen[0]] + lengths[chosen[1]] + lengths[chosen[2]]) / 3.0,
    );
    if det.abs() > 1e-20 {
        let inv = 1.0 / det;
        let s = -p[0];
        beta = s.dot(h) * inv;
        let q = s.cross(e1);
        gamma = v.dot(q) * inv;
        t = e2.dot(q) * inv;
    }
    let bary = [
        (1.0 - beta - gamma).clamp(0.0, 1.0),
        beta.clamp(0.0, 1.0),
        gamma.clamp(0.0, 1.0),
    ];
    let sum = bary[0] + bary[1] + bary[2];
    BorderHit {
        axes: chosen,
        bary: bary.map(|b| b / sum.max(1e-12)),
        distance: t.max(0.0),
    }
}

/// Inside test and weight of point offset `rp = P − R`: `Some((w, border))` with
/// `w = |RP'|/|RP| − 1 > 0` when inside, `None` outside (quick reject by the longest axis).
#[inline]
pub fn weight(lengths: &[f32; AXES], max_length: f32, rp: Vec3) -> Option<(f32, BorderHit)> {
    let r2 = rp.length_squared();
    if r2 >= max_length * max_length {
        return None;
    }
    let r = r2.sqrt();
    if r < 1e-12 {
        // At the centre: inside with an infinite weight; report a large finite one.
        return Some((1e12, border(lengths, Vec3::Z)));
    }
    let b = border(lengths, rp / r);
    if r >= b.distance {
        return None;
    }
    Some((b.distance / r - 1.0, b))
}

/// Index (0..32) of the sub-triangle whose cone holds the direction of `v` (need not be
/// unit): octant bits (x < 0, y < 0, z < 0) times 4, plus the sub-triangle of
/// [`octant_triangles`]. Within an octant, with a = |v|: the cone (X, XY, XZ) is bounded
/// by the plane through XY and XZ, normal (1, −1, −1), so it holds a_x ≥ a_y + a_z;
/// likewise for Y and Z; the central triangle (XY, YZ, XZ) holds the rest.
#[inline]
fn cone_index(v: Vec3) -> usize {
    let octant = usize::from(v.x < 0.0) | usize::from(v.y < 0.0) << 1 | usize::from(v.z < 0.0) << 2;
    let a = v.abs();
    let sub = if a.x >= a.y + a.z {
        0
    } else if a.y >= a.x + a.z {
        1
    } else if a.z >= a.x + a.y {
        2
    } else {
        3
    };
    octant * 4 + sub
}

/// The axes of sub-triangle `index` of [`cone_index`].
#[inline]
fn cone_triangle(index: usize) -> [usize; 3] {
    let s = |b: usize| if index >> (2 + b) & 1 == 0 { 1.0 } else { -1.0 };
    octant_triangles(s(0), s(1), s(2))[index & 3]
}

/// A zone's 32 border planes, for a fast inside test: in the cone of sub-triangle
/// (S_1, S_2, S_3) the border is the plane `n·x = c` through the three axis ends
/// (relative to R, oriented so that c > 0), and the ray R→P crosses it at
/// `|RP'| = |RP| c/(n·RP)`. So P is inside iff `n·RP < c` (and `|RP|` is below the
/// longest axis, the quick reject): one dot product, no square root — the same
/// verdict as [`weight`] up to rounding at the border.
#[derive(Clone, Debug)]
pub struct BorderPlanes([Vec4; 32]);

impl BorderPlanes {
    pub fn new(lengths: &[f32; AXES]) -> Self {
        Self(std::array::from_fn(|i| {
            let p = cone_triangle(i).map(|k| AXIS_DIRECTIONS[k] * lengths[k]);
            let mut n = (p[1] - p[0]).cross(p[2] - p[0]);
            let mut c = n.dot(p[0]);
            if c < 0.0 {
                (n, c) = (-n, -c);
            }
            n.extend(c)
        }))
    }

    /// Whether the offset `rp = P − R` is inside the zone (`max_length`: longest axis).
    #[inline]
    pub fn contains(&self, max_length: f32, rp: Vec3) -> bool {
        if rp.length_squared() >= max_length * max_length {
            return false;
        }
        let p = self.0[cone_index(rp)];
        p.truncate().dot(rp) < p.w
    }
}
