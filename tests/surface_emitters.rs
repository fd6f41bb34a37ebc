//! Emitter table: selection proportional to area × luminance, uniform points, pdfs, power.

use fumee::surface::{Material, Surfaces, luminance, quad};
use glam::Vec3;

struct Rng(u64);

impl Rng {
    fn f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// Quad A: 1 m × 1 m at z = 3, white emission 1 (single-sided, facing −Z).
/// Quad B: 2 m × 2 m at z = 2, red emission 0.5 (double-sided, facing +Z).
/// A floor that does not emit.
fn scene() -> Surfaces {
    let mut tris = Vec::new();
    tris.extend(quad(
        Vec3::new(-5.0, -5.0, 0.0),
        Vec3::X * 10.0,
        Vec3::Y * 10.0,
        0,
    ));
    tris.extend(quad(Vec3::new(0.0, 0.0, 3.0), Vec3::Y, Vec3::X, 1));
    tris.extend(quad(
        Vec3::new(2.0, 0.0, 2.0),
        Vec3::X * 2.0,
        Vec3::Y * 2.0,
        2,
    ));
    let mats = vec![
        Material::diffuse("floor", [0.5; 3]),
        Material::emissive("A", [0.8; 3], [1.0, 1.0, 1.0], false),
        Material::emissive("B", [0.8; 3], [0.5, 0.0, 0.0], true),
    ];
    Surfaces::from_triangles(tris, mats).unwrap()
}

#[test]
fn selection_frequency_matches_area_times_luminance() {
    let s = scene();
    let e = s.emitters();
    assert_eq!(e.len(), 4);
    let (wa, wb) = (
        1.0 * 1.0f64,
        4.0 * luminance(Vec3::new(0.5, 0.0, 0.0)) as f64,
    );
    let pa = wa / (wa + wb);
    let n = 200_000;
    let mut rng = Rng(1);
    let mut count_a = 0usize;
    for _ in 0..n {
        let smp = e.sample(rng.f32(), rng.f32(), rng.f32()).unwrap();
        if smp.triangle == 2 || smp.triangle == 3 {
            count_a += 1;
        } else {
            assert!(
                smp.triangle == 4 || smp.triangle == 5,
                "non-emissive triangle sampled"
            );
        }
    }
    let freq = count_a as f64 / n as f64;
    let se = (pa * (1.0 - pa) / n as f64).sqrt();
    assert!(
        (freq - pa).abs() < 4.0 * se,
        "freq {freq} vs {pa} (se {se})"
    );
    // The selection probabilities reported agree with the weights.
    let p = e.selection_probability(2) as f64 + e.selection_probability(3) as f64;
    assert!((p - pa).abs() < 1e-6);
    assert_eq!(e.selection_probability(0), 0.0);
}

#[test]
fn samples_lie_on_their_triangle_uniformly_with_consistent_pdf() {
    let s = scene();
    let e = s.emitters();
    let mut rng = Rng(2);
    let n = 100_000;
    let (mut inv_pdf_sum, mut inv_pdf_sq) = (0.0f64, 0.0f64);
    let mut centroid_a = Vec3::ZERO.as_dvec3();
    let mut n_a = 0usize;
    for _ in 0..n {
        let smp = e.sample(rng.f32(), rng.f32(), rng.f32()).unwrap();
        let t = &s.triangles()[smp.triangle as usize];
        // On the triangle: inside (barycentrics ≥ 0) and in its plane.
        let [p0, p1, p2] = t.positions;
        let nrm = t.cross();
        let b1 = (smp.position - p0).cross(p2 - p0).dot(nrm) / nrm.length_squared();
        let b2 = (p1 - p0).cross(smp.position - p0).dot(nrm) / nrm.length_squared();
        assert!(
            b1 >= -1e-6 && b2 >= -1e-6 && b1 + b2 <= 1.0 + 1e-6,
            "{b1} {b2}"
        );
        assert!((smp.position - p0).dot(t.geometric_normal()).abs() < 1e-5);
        assert_eq!(smp.normal, t.geometric_normal());
        assert_eq!(smp.pdf_area, e.pdf(smp.triangle));
        let mat = &s.materials()[t.material as usize];
        assert_eq!(smp.emission, Vec3::from(mat.emission));
        assert_eq!(smp.double_sided, mat.double_sided);
        let inv = 1.0 / smp.pdf_area as f64;
        inv_pdf_sum += inv;
        inv_pdf_sq += inv * inv;
        if t.material == 1 {
            centroid_a += smp.position.as_dvec3();
            n_a += 1;
        }
    }
    // E[1/pdf_area] = total emitting area (1 + 4 m²).
    let mean = inv_pdf_sum / n as f64;
    let se = ((inv_pdf_sq / n as f64 - mean * mean) / n as f64).sqrt();
    assert!(
        (mean - 5.0).abs() < 4.0 * se + 1e-9,
        "E[1/pdf] = {mean} (se {se})"
    );
    // Uniform on quad A: the mean point is its centre.
    let c = centroid_a / n_a as f64;
    assert!((c - glam::DVec3::new(0.5, 0.5, 3.0)).length() < 0.01, "{c}");
    // Non-emissive triangles have zero pdf.
    assert_eq!(e.pdf(0), 0.0);
    assert_eq!(e.pdf(1000), 0.0);
}

#[test]
fn single_sided_emitters_radiate_only_forwards_and_power_is_reported() {
    let s = scene();
    let e = s.emitters();
    // Quad A faces −Z (edges Y × X).
    let a = e.sample(0.0, 0.3, 0.3).unwrap();
    assert!(a.triangle == 2 || a.triangle == 3);
    assert_eq!(a.normal, -Vec3::Z);
    assert_eq!(a.radiance_toward(-Vec3::Z), Vec3::ONE);
    assert_eq!(a.radiance_toward(Vec3::Z), Vec3::ZERO);
    let b = e.sample(0.999, 0.3, 0.3).unwrap();
    assert!(b.triangle == 4 || b.triangle == 5);
    assert_eq!(b.radiance_toward(-Vec3::Z), Vec3::new(0.5, 0.0, 0.0));
    // Power: Σ area·π·L (×2 double-sided).
    let expected =
        std::f64::consts::PI * (1.0 + 2.0 * 4.0 * luminance(Vec3::new(0.5, 0.0, 0.0)) as f64);
    assert!((e.total_power() - expected).abs() < 1e-6 * expected);
    // Solid-angle pdf from a point 1 m below A's centre, looking straight up.
    let from = Vec3::new(0.5, 0.5, 2.0);
    let p = e.pdf_solid_angle(2, from, Vec3::new(0.5, 0.5, 3.0), -Vec3::Z);
    assert!((p - e.pdf(2)).abs() < 1e-6);
}
