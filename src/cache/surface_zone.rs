//! The thesis' 8-sector adaptive zone of a surface record (METHOD.md §2).
//!
//! 8 axes in the record's tangent plane, 45° apart: axis k points at angle `kπ/4` in the
//! frame (t, b) of the record. Axis k has length d_k and end point `P_k = d_k (cos, sin)`.
//! For a point p of tangent coordinates (x, y), the sector (k1, k2 = k1 + 1) is the one
//! containing p's angle; `P'` is where line (R p) crosses segment [P_k1 P_k2],
//! `t = |P_k1 P'| / |P_k1 P_k2|`, and the border radius in that direction is the linear
//! blend `|RP''| = (1 − t) d_k1 + t d_k2`. Inside iff `|Rp| < |RP''|`; the weight is
//! `w = |RP''|/|Rp| − 1`.

use std::f32::consts::{FRAC_PI_4, TAU};

/// Number of axes of a surface record's zone.
pub const SECTORS: usize = 8;

/// Unit direction (tangent coordinates) of axis k.
#[inline]
pub fn axis(k: usize) -> (f32, f32) {
    let a = k as f32 * FRAC_PI_4;
    (a.cos(), a.sin())
}

/// Sector index of angle `phi` (any value) and the blend `τ ∈ [0, 1)` from axis k1 to k1+1
/// by angle (used for the rotation term).
#[inline]
pub fn sector(phi: f32) -> (usize, f32) {
    let p = phi.rem_euclid(TAU) / FRAC_PI_4;
    let k = (p.floor() as usize).min(SECTORS - 1);
    (k, (p - k as f32).clamp(0.0, 1.0))
}

/// Border crossing in the direction of (x, y) (not both zero).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Border {
    pub k1: usize,
    pub k2: usize,
    /// Position of P' on [P_k1, P_k2], in [0, 1].
    pub t: f32,
    /// `|RP''| = (1 − t) d_k1 + t d_k2`.
    pub radius: f32,
}

/// The border in the direction of (x, y) for axis `lengths`.
#[inline]
pub fn border(lengths: &[f32; SECTORS], x: f32, y: f32) -> Border {
    let (k1, _) = sector(y.atan2(x));
    let k2 = (k1 + 1) % SECTORS;
    let (c1, s1) = axis(k1);
    let (c2, s2) = axis(k2);
    let p1 = (lengths[k1] * c1, lengths[k1] * s1);
    let p2 = (lengths[k2] * c2, lengths[k2] * s2);
    let e = (p2.0 - p1.0, p2.1 - p1.1);
    // s u = p1 + t e, u = (x, y): t = cross(p1, u) / cross(u, e).
    let cross = |a: (f32, f32), b: (f32, f32)| a.0 * b.1 - a.1 * b.0;
    let den = cross((x, y), e);
    let t = if den.abs() > 1e-30 {
        (cross(p1, (x, y)) / den).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Border {
        k1,
        k2,
        t,
        radius: (1.0 - t) * lengths[k1] + t * lengths[k2],
    }
}

/// Inside test and weight of tangent offset (x, y): `Some((w, border))` with
/// `w = |RP''|/|Rp| − 1 > 0` inside, `None` outside (quick reject by `max_length`).
#[inline]
pub fn weight(lengths: &[f32; SECTORS], max_length: f32, x: f32, y: f32) -> Option<(f32, Border)> {
    let r2 = x * x + y * y;
    if r2 >= max_length * max_length {
        return None;
    }
    let r = r2.sqrt();
    if r < 1e-12 {
        return Some((1e12, border(lengths, 1.0, 0.0)));
    }
    let b = border(lengths, x, y);
    if r >= b.radius {
        return None;
    }
    Some((b.radius / r - 1.0, b))
}
