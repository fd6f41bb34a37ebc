//! BVH ray queries against brute force, thread safety, shapes and edge cases.

use fumee::surface::{Material, Surfaces, Triangle, cuboid, quad};
use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// SplitMix64: a small seeded generator for reproducible tests.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }
    fn vec(&mut self, lo: f32, hi: f32) -> Vec3 {
        Vec3::new(self.range(lo, hi), self.range(lo, hi), self.range(lo, hi))
    }
    fn dir(&mut self) -> Vec3 {
        loop {
            let v = self.vec(-1.0, 1.0);
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
}

/// A seeded soup of `n` random triangles (edge lengths up to ~2) in [−10, 10]³.
fn soup(n: usize, seed: u64) -> Surfaces {
    let mut rng = Rng(seed);
    let mut tris = Vec::with_capacity(n);
    while tris.len() < n {
        let c = rng.vec(-10.0, 10.0);
        let t = Triangle::new(
            c + rng.vec(-1.0, 1.0),
            c + rng.vec(-1.0, 1.0),
            c + rng.vec(-1.0, 1.0),
            (tris.len() % 3) as u32,
        );
        if !t.is_degenerate() && t.area() > 1e-3 {
            tris.push(t);
        }
    }
    let mats = (0..3)
        .map(|i| Material::diffuse(format!("m{i}"), [0.5; 3]))
        .collect();
    Surfaces::from_triangles(tris, mats).unwrap()
}

/// Independent reference: Möller–Trumbore in f64, both faces, t ∈ [t_min, t_max).
fn brute(tris: &[Triangle], o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Option<(u32, f64)> {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    let mut best: Option<(u32, f64)> = None;
    for (i, t) in tris.iter().enumerate() {
        let [p0, p1, p2] = t.positions.map(|p| p.as_dvec3());
        let (e1, e2) = (p1 - p0, p2 - p0);
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det == 0.0 {
            continue;
        }
        let s = o - p0;
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        if u < 0.0 || v < 0.0 || u + v > 1.0 {
            continue;
        }
        let th = e2.dot(q) / det;
        if th >= t_min as f64 && th < t_max as f64 && best.is_none_or(|(_, b)| th < b) {
            best = Some((i as u32, th));
        }
    }
    best
}

fn point_on(t: &Triangle, u: f32, v: f32) -> DVec3 {
    let [p0, p1, p2] = t.positions.map(|p| p.as_dvec3());
    p0 * (1.0 - u as f64 - v as f64) + p1 * u as f64 + p2 * v as f64
}

#[test]
fn closest_hit_and_occluded_match_brute_force_on_a_random_soup() {
    let s = soup(3000, 42);
    let tris = s.triangles();
    let mut rng = Rng(7);
    let (mut hits, mut mismatched_tri, mut occl_true) = (0, 0, 0);
    for _ in 0..4000 {
        let o = rng.vec(-12.0, 12.0);
        let d = rng.dir() * rng.range(0.5, 2.0); // non-unit directions on purpose
        let t_min = if rng.f32() < 0.5 {
            0.0
        } else {
            rng.range(0.0, 3.0)
        };
        let got = s.closest_hit(o, d, t_min, f32::INFINITY);
        let want = brute(tris, o, d, t_min, f32::INFINITY);
        match (got, want) {
            (None, None) => {}
            (Some(h), Some((wi, wt))) => {
                hits += 1;
                assert!(
                    (h.t as f64 - wt).abs() <= 1e-4 * wt.max(1e-3),
                    "t {} vs {wt}",
                    h.t
                );
                if h.triangle != wi {
                    // Only acceptable when both triangles are (numerically) at the same distance.
                    mismatched_tri += 1;
                }
                // The hit data is consistent: barycentrics reproduce the point, and the point is on the ray.
                let p = point_on(&tris[h.triangle as usize], h.u, h.v);
                assert!((p - h.position.as_dvec3()).length() < 1e-4);
                let on_ray = o.as_dvec3() + d.as_dvec3() * h.t as f64;
                assert!((p - on_ray).length() < 1e-3, "{p} vs {on_ray}");
                assert!((h.geometric_normal.length() - 1.0).abs() < 1e-5);
                assert_eq!(h.front_face, d.dot(h.geometric_normal) < 0.0);
                assert_eq!(h.material, tris[h.triangle as usize].material);
            }
            (g, w) => panic!("ray {o} {d} t_min {t_min}: bvh {g:?} brute {w:?}"),
        }
        // Shadow query over a random finite interval.
        let t_max = t_min + rng.range(0.0, 20.0);
        let occluded = s.occluded(o, d, t_min, t_max);
        let want = brute(tris, o, d, t_min, t_max).is_some();
        assert_eq!(occluded, want, "occluded ray {o} {d} [{t_min}, {t_max})");
        occl_true += occluded as usize;
    }
    assert!(hits > 1000, "only {hits} hits: the test is too weak");
    assert!(
        occl_true > 500,
        "only {occl_true} occluded: the test is too weak"
    );
    assert!(mismatched_tri <= 2, "{mismatched_tri} different triangles");
}

#[test]
fn parallel_queries_agree_with_sequential_ones() {
    let s = soup(2000, 3);
    let mut rng = Rng(99);
    let rays: Vec<(Vec3, Vec3)> = (0..5000)
        .map(|_| (rng.vec(-12.0, 12.0), rng.dir()))
        .collect();
    let seq: Vec<Option<(u32, f32)>> = rays
        .iter()
        .map(|&(o, d)| {
            s.closest_hit(o, d, 0.0, f32::INFINITY)
                .map(|h| (h.triangle, h.t))
        })
        .collect();
    let par: Vec<Option<(u32, f32)>> = rays
        .par_iter()
        .map(|&(o, d)| {
            s.closest_hit(o, d, 0.0, f32::INFINITY)
                .map(|h| (h.triangle, h.t))
        })
        .collect();
    assert_eq!(seq, par);
    assert!(seq.iter().filter(|h| h.is_some()).count() > 1000);
}

#[test]
fn axis_aligned_rays_hit_a_cuboid_from_inside_with_outward_normals() {
    let tris = cuboid(Vec3::new(-1.0, -2.0, -3.0), Vec3::new(1.0, 2.0, 3.0), 0);
    assert_eq!(tris.len(), 12);
    let s = Surfaces::from_triangles(tris, vec![Material::diffuse("box", [0.8; 3])]).unwrap();
    // −Vec3::Z has −0.0 components: this exercises the sign-of-zero handling.
    for (dir, dist) in [
        (Vec3::X, 1.0),
        (-Vec3::X, 1.0),
        (Vec3::Y, 2.0),
        (-Vec3::Y, 2.0),
        (Vec3::Z, 3.0),
        (-Vec3::Z, 3.0),
    ] {
        let h = s.closest_hit(Vec3::new(0.1, 0.2, 0.3), dir, 0.0, f32::INFINITY);
        let h = h.unwrap_or_else(|| panic!("{dir} missed"));
        let expected = dist - Vec3::new(0.1, 0.2, 0.3).dot(dir);
        assert!(
            (h.t - expected).abs() < 1e-5,
            "{dir}: {} vs {expected}",
            h.t
        );
        assert!(
            (h.geometric_normal - dir).length() < 1e-6,
            "normal {}",
            h.geometric_normal
        );
        assert!(!h.front_face, "seen from inside");
        assert!(s.occluded(Vec3::ZERO, dir, 0.0, f32::INFINITY));
        assert!(!s.occluded(Vec3::ZERO, dir, 0.0, 0.5));
    }
    // A ray exactly through the diagonal shared by a face's two triangles still hits.
    let h = s.closest_hit(Vec3::new(0.0, 0.0, 10.0), -Vec3::Z, 0.0, f32::INFINITY);
    assert!((h.unwrap().t - 7.0).abs() < 1e-5);
}

#[test]
fn t_interval_is_respected_and_bad_rays_miss() {
    let q = quad(Vec3::new(-1.0, -1.0, 0.0), Vec3::X * 2.0, Vec3::Y * 2.0, 0);
    let s = Surfaces::from_triangles(q.to_vec(), vec![Material::diffuse("q", [1.0; 3])]).unwrap();
    let o = Vec3::new(0.3, 0.2, 1.0);
    let d = Vec3::new(0.0, 0.0, -2.0);
    assert!((s.closest_hit(o, d, 0.0, 1.0).unwrap().t - 0.5).abs() < 1e-6);
    assert!(
        s.closest_hit(o, d, 0.0, 0.5).is_none(),
        "t_max is exclusive"
    );
    assert!(s.closest_hit(o, d, 0.6, 10.0).is_none());
    assert!(s.closest_hit(o, -d, 0.0, 10.0).is_none());
    assert!(s.closest_hit(Vec3::NAN, d, 0.0, 1.0).is_none());
    assert!(s.closest_hit(o, Vec3::ZERO, 0.0, 1.0).is_none());
    assert!(s.closest_hit(o, d, 1.0, 0.0).is_none());
    assert!(!s.occluded(o, Vec3::splat(f32::INFINITY), 0.0, 1.0));
    // Shading normal falls back to the geometric one; UVs come from the quad helper.
    let h = s.closest_hit(o, d, 0.0, 1.0).unwrap();
    assert_eq!(h.shading_normal, Vec3::Z);
    let uv = h.uv.unwrap();
    assert!(
        (uv.x - 0.65).abs() < 1e-6 && (uv.y - 0.6).abs() < 1e-6,
        "{uv}"
    );

    let empty = Surfaces::empty();
    assert!(empty.closest_hit(o, d, 0.0, f32::INFINITY).is_none());
    assert!(!empty.occluded(o, d, 0.0, f32::INFINITY));
    assert!(empty.emitters().sample(0.5, 0.5, 0.5).is_none());
}

#[test]
fn shading_normals_are_interpolated_and_unit() {
    let t = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y, 0).with_normals([
        Vec3::Z,
        Vec3::new(1.0, 0.0, 1.0).normalize(),
        Vec3::new(0.0, 1.0, 1.0).normalize(),
    ]);
    let s = Surfaces::from_triangles(vec![t], vec![Material::diffuse("n", [1.0; 3])]).unwrap();
    let h = s
        .closest_hit(Vec3::new(0.5, 0.0, 1.0), -Vec3::Z, 0.0, f32::INFINITY)
        .unwrap();
    assert!((h.u - 0.5).abs() < 1e-6 && h.v.abs() < 1e-6);
    assert!((h.shading_normal.length() - 1.0).abs() < 1e-6);
    let expected = (Vec3::Z + Vec3::new(1.0, 0.0, 1.0).normalize()).normalize();
    assert!((h.shading_normal - expected).length() < 1e-5);
    assert_eq!(h.geometric_normal, Vec3::Z);
}

/// A ray that starts within obvhs' box epsilon (1e-4) of a wall must still hit it: the
/// case of a camera ray re-cast from just before the wall it hit, or of a hemisphere ray
/// leaving a floor point in a concave corner toward the adjacent wall. The room is the
/// corridor's left wall (a flat BVH box) plus a floor; distances 1e-6 … 3e-4.
#[test]
fn rays_starting_next_to_a_wall_hit_it() {
    let mut tris = quad(Vec3::new(-0.5, 0.0, 0.0), Vec3::Z * 3.2, Vec3::Y * 3.5, 0).to_vec();
    tris.extend(quad(
        Vec3::new(-0.5, 0.0, 0.0),
        Vec3::Y * 3.5,
        Vec3::X * 3.0,
        0,
    ));
    let s = Surfaces::from_triangles(tris, vec![Material::diffuse("w", [0.5; 3])]).unwrap();
    let d = Vec3::new(-0.40293333, 0.90080595, -0.16184391);
    for gap in [1e-6f32, 1e-5, 4e-5, 9e-5, 1.5e-4, 3e-4] {
        // `gap` along the ray from the wall x = −0.5, at (y, z) = (0.75, 1.0).
        let o = Vec3::new(-0.5, 0.75, 1.0) - d * gap;
        let h = s.closest_hit(o, d, 0.0, f32::INFINITY);
        let h = h.unwrap_or_else(|| panic!("gap {gap}: the wall was missed"));
        assert!((h.t - gap).abs() < 2e-6, "gap {gap}: t {}", h.t);
        assert!(
            s.occluded(o, d, 0.0, 1.0),
            "gap {gap}: shadow ray missed the wall"
        );
        assert!(
            !s.occluded(o, d, 0.0, 0.5 * gap),
            "gap {gap}: t_max not respected"
        );
        assert!(s.closest_hit(o, d, 2.0 * gap, f32::INFINITY).is_none());
    }
    // A floor point 5e-5 from the wall, its ray toward the wall at 60° from the floor.
    let o = Vec3::new(-0.5 + 5e-5, 1.0, 1e-4);
    let d = Vec3::new(-0.5, 0.0, 0.75f32.sqrt());
    let h = s
        .closest_hit(o, d, 0.0, f32::INFINITY)
        .expect("corner ray hits the wall");
    assert_eq!(h.geometric_normal.x.abs(), 1.0);
    assert!((h.t - 1e-4).abs() < 2e-6, "t {}", h.t);
}
