//! Which parts of a ray the records' zones cover: bounding sphere, then dichotomic
//! search of the zone's entry and exit (METHOD.md §3), unions of intervals, and the
//! trapezoid rule over control points.

use glam::Vec3;

/// The zone interval on the chord `[t1, t2]`: if the chord's midpoint is inside, bisect
/// `[t1, t_mid]` for the entry and `[t_mid, t2]` for the exit, `bisections` times each,
/// keeping the last inside point (so the interval is inside the zone to within
/// `(t2 − t1)/2^(bisections+1)` at each end). `None` when the midpoint is outside.
pub fn dichotomic_interval(
    t1: f32,
    t2: f32,
    bisections: u32,
    inside: impl Fn(f32) -> bool,
) -> Option<(f32, f32)> {
    let mid = 0.5 * (t1 + t2);
    if !inside(mid) {
        return None;
    }
    let (mut out, mut inn) = (t1, mid);
    for _ in 0..bisections {
        let m = 0.5 * (out + inn);
        if inside(m) {
            inn = m;
        } else {
            out = m;
        }
    }
    let entry = inn;
    let (mut inn2, mut out2) = (mid, t2);
    for _ in 0..bisections {
        let m = 0.5 * (inn2 + out2);
        if inside(m) {
            inn2 = m;
        } else {
            out2 = m;
        }
    }
    Some((entry, inn2))
}

/// Sorted, disjoint union of intervals.
pub fn union(mut v: Vec<(f32, f32)>) -> Vec<(f32, f32)> {
    v.retain(|(a, b)| b > a);
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f32, f32)> = Vec::with_capacity(v.len());
    for (a, b) in v {
        match out.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

/// Adds `iv` to the sorted disjoint union `u`, merging the intervals it overlaps or
/// touches (the same union [`union`] returns for all intervals at once).
pub fn insert(u: &mut Vec<(f32, f32)>, iv: (f32, f32)) {
    let (mut a, mut b) = iv;
    if b <= a {
        return;
    }
    // First interval that ends at or after a: everything before stays.
    let start = u.partition_point(|&(_, e)| e < a);
    let mut end = start;
    while end < u.len() && u[end].0 <= b {
        a = a.min(u[end].0);
        b = b.max(u[end].1);
        end += 1;
    }
    u.splice(start..end, std::iter::once((a, b)));
}

/// Whether `[a, b]` lies inside one interval of the sorted disjoint union `u`.
pub fn contains(u: &[(f32, f32)], a: f32, b: f32) -> bool {
    let k = u.partition_point(|&(_, e)| e < b);
    k < u.len() && u[k].0 <= a && b <= u[k].1
}

/// The parts of [t0, t1] not covered by the sorted disjoint `covered`.
pub fn complement(covered: &[(f32, f32)], t0: f32, t1: f32) -> Vec<(f32, f32)> {
    let mut out = Vec::new();
    let mut t = t0;
    for &(a, b) in covered {
        if a > t {
            out.push((t, a.min(t1)));
        }
        t = t.max(b);
        if t >= t1 {
            break;
        }
    }
    if t < t1 {
        out.push((t, t1));
    }
    out.retain(|(a, b)| b > a);
    out
}

/// Trapezoid rule over control points `(t_i, f_i)` sorted by t:
/// `Σ (t_{i+1} − t_i)(f_i + f_{i+1})/2` (exact for piecewise-linear f with kinks at the t_i).
pub fn trapezoid(points: &[(f32, Vec3)]) -> Vec3 {
    points
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) * 0.5 * (w[0].1 + w[1].1))
        .sum()
}
