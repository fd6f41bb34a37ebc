//! The Hessian-based surface baseline (`[cache] surfaces = "hessian"`,
//! `fumee::cache::surface_hessian`): the patch Hessian against finite differences of the
//! equivalent source it differentiates, the Monte Carlo Hessian and gradient of a square
//! emitter against its closed form, and the ellipse's radii.

use fumee::cache::surface_hessian::{
    Bound, HemisphereSample, Sym2, estimate, patch_derivatives, radii,
};
use fumee::cache::surface_record::SurfaceSource;
use fumee::sampling::{Rng, basis, cosine_hemisphere};
use glam::Vec3;

/// The patch Hessian and gradient are the derivatives of the equivalent source
/// `SurfaceSource::new` (a reflector's patch, and a vertex without normal) along the
/// tangent plane: central differences of its irradiance with step h = 0.01 d. Their
/// truncation error is O(h²/d²) ≈ 1e-4 of the derivatives and f32 rounding ≈ 6e-8/1e-4
/// ≈ 6e-4 of E/h² ≈ E/d²: within 1 % of the Hessian's size.
#[test]
fn patch_derivatives_are_those_of_the_equivalent_source() {
    let mut rng = Rng::new(11);
    let n = Vec3::Z;
    let (t, b) = basis(n);
    for case in 0..40 {
        let dir = cosine_hemisphere(n, 0.05 + 0.9 * rng.uniform(), rng.uniform());
        let d = 0.2 + 2.0 * rng.uniform();
        let y = dir * d;
        let normal = (case % 2 == 0).then(|| {
            let m = Vec3::new(
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
            )
            .normalize();
            if m.dot(dir).abs() < 0.2 { -dir } else { m }
        });
        let Some((g, h)) = patch_derivatives(y, normal, n, t, b) else {
            panic!("case {case}: no derivatives");
        };
        let src = SurfaceSource::new(Vec3::ZERO, n, y, normal, Vec3::ONE, 0.0);
        let e = |x: f32, z: f32| src.irradiance(t * x + b * z, n).x as f64;
        let s = 0.01 * d;
        let e0 = e(0.0, 0.0);
        assert!((e0 - 1.0).abs() < 1e-4, "case {case}: E {e0}");
        let sd = s as f64;
        let fxx = (e(s, 0.0) - 2.0 * e0 + e(-s, 0.0)) / (sd * sd);
        let fyy = (e(0.0, s) - 2.0 * e0 + e(0.0, -s)) / (sd * sd);
        let fxy = (e(s, s) - e(s, -s) - e(-s, s) + e(-s, -s)) / (4.0 * sd * sd);
        let gx = (e(s, 0.0) - e(-s, 0.0)) / (2.0 * sd);
        let gy = (e(0.0, s) - e(0.0, -s)) / (2.0 * sd);
        let size = (h.xx * h.xx + 2.0 * h.xy * h.xy + h.yy * h.yy).sqrt();
        let tol = 0.01 * size + 1e-3;
        for (what, got, want) in [("xx", h.xx, fxx), ("xy", h.xy, fxy), ("yy", h.yy, fyy)] {
            assert!(
                (got - want).abs() < tol,
                "case {case} ({normal:?}): H_{what} {got} against {want} (tolerance {tol})"
            );
        }
        let gsize = (g[0] * g[0] + g[1] * g[1]).sqrt();
        for (got, want) in [(g[0], gx), (g[1], gy)] {
            assert!(
                (got - want).abs() < 0.01 * gsize + 1e-3,
                "case {case}: gradient {got} against {want}"
            );
        }
    }
}

/// The irradiance at `(px, py, 0)`, normal +z, from a Lambertian rectangle of radiance 1
/// over `[x1, x2] × [y1, y2]` at height c, facing down: `E = ½ Σ ± F(a/c, b/c)` over its
/// corners, `F(A, B) = A/√(1+A²) atan(B/√(1+A²)) + B/√(1+B²) atan(A/√(1+B²))` (the
/// point-to-parallel-rectangle form factor times π, odd in A and in B).
fn rectangle_irradiance(px: f64, py: f64, rect: [f64; 4], c: f64) -> f64 {
    let f = |a: f64, b: f64| {
        let (a, b) = (a / c, b / c);
        let (sa, sb) = ((1.0 + a * a).sqrt(), (1.0 + b * b).sqrt());
        a / sa * (b / sa).atan() + b / sb * (a / sb).atan()
    };
    let [x1, x2, y1, y2] = rect;
    let (x1, x2, y1, y2) = (x1 - px, x2 - px, y1 - py, y2 - py);
    0.5 * (f(x2, y2) - f(x1, y2) - f(x2, y1) + f(x1, y1))
}

/// The radiometric estimate (`estimate`) from N = 128² stratified cosine-weighted samples
/// of a record at the origin (normal +z) below the rectangle `rect` at height c
/// (radiance 1), with seed `seed`: `(H, ∇E)`.
fn rectangle_estimate(rect: [f64; 4], c: f64, seed: u64) -> (Sym2, [f64; 2]) {
    let n = Vec3::Z;
    let side = 128usize;
    let count = side * side;
    let mut rng = Rng::new(seed);
    let mut samples = vec![None; count];
    let e = Vec3::splat(std::f32::consts::PI / count as f32);
    for (k, s) in samples.iter_mut().enumerate() {
        let (i, j) = (k % side, k / side);
        let w = cosine_hemisphere(
            n,
            (i as f32 + rng.uniform()) / side as f32,
            (j as f32 + rng.uniform()) / side as f32,
        );
        let dist = c as f32 / w.z;
        let p = w * dist;
        let inside = (rect[0] as f32..rect[1] as f32).contains(&p.x)
            && (rect[2] as f32..rect[3] as f32).contains(&p.y);
        *s = Some(HemisphereSample {
            direction: w,
            distance: if inside { dist } else { f32::INFINITY },
            normal: Some(Vec3::NEG_Z),
            e: if inside { e } else { Vec3::ZERO },
        });
    }
    let est = estimate(&samples, side, n, basis(n), Bound::Radiometric, 0.0, 0.0);
    (
        est.hessian,
        [est.gradient[0].x as f64, est.gradient[1].x as f64],
    )
}

/// A record at the origin (normal +z) below a square emitter off to its side: the
/// radiometric Hessian and the gradient of the patch model from stratified
/// cosine-weighted samples match those of the closed-form irradiance (central differences
/// in f64, step 1e-3: error ≈ 1e-7 of the Hessian). Over 8 independent estimates (seeds)
/// of 128² samples, the mean is within 4 standard errors of the mean (the seeds' spread /
/// √8) of the closed form, and that standard error is under 1 % of the Hessian's size (so
/// that the comparison can fail).
#[test]
fn the_hessian_of_a_square_emitter_matches_its_closed_form() {
    let (c, rect) = (0.5f64, [-0.1f64, 0.5, 0.2, 0.6]);
    let (t, b) = basis(Vec3::Z);
    // The closed form's derivatives along the record's tangent frame.
    let at = |x: f64, y: f64| {
        let q = t.as_dvec3() * x + b.as_dvec3() * y;
        rectangle_irradiance(q.x, q.y, rect, c)
    };
    let s = 1e-3;
    let e0 = at(0.0, 0.0);
    let exact = [
        (at(s, 0.0) - 2.0 * e0 + at(-s, 0.0)) / (s * s),
        (at(s, s) - at(s, -s) - at(-s, s) + at(-s, -s)) / (4.0 * s * s),
        (at(0.0, s) - 2.0 * e0 + at(0.0, -s)) / (s * s),
        (at(s, 0.0) - at(-s, 0.0)) / (2.0 * s),
        (at(0.0, s) - at(0.0, -s)) / (2.0 * s),
    ];
    let runs: Vec<[f64; 5]> = (0..8)
        .map(|seed| {
            let (h, g) = rectangle_estimate(rect, c, 100 + seed);
            [h.xx, h.xy, h.yy, g[0], g[1]]
        })
        .collect();
    let size = (exact[0].powi(2) + 2.0 * exact[1].powi(2) + exact[2].powi(2)).sqrt();
    let gsize = (exact[3].powi(2) + exact[4].powi(2)).sqrt();
    for (k, what) in ["H_xx", "H_xy", "H_yy", "dE/dx", "dE/dy"]
        .iter()
        .enumerate()
    {
        let m = runs.iter().map(|r| r[k]).sum::<f64>() / runs.len() as f64;
        let var = runs.iter().map(|r| (r[k] - m).powi(2)).sum::<f64>() / (runs.len() - 1) as f64;
        let se = (var / runs.len() as f64).sqrt();
        let scale = if k < 3 { size } else { gsize };
        println!(
            "{what}: estimated {m:.5} ± {se:.5}, closed form {:.5} (E {e0:.5})",
            exact[k]
        );
        assert!(se < 0.01 * scale, "{what}: standard error {se} too large");
        assert!(
            (m - exact[k]).abs() < 4.0 * se,
            "{what}: estimated {m} ± {se}, closed form {}",
            exact[k]
        );
    }
}

/// The ellipse: `R_i = sqrt(4 ε E/|λ_i|)` along the eigenvectors, clamped; a flat
/// irradiance (H = 0) gets the largest radius.
#[test]
fn radii_follow_the_eigenvalues() {
    // H = Q diag(−8, 2) Qᵀ with Q a rotation by 0.3 rad.
    let (s, c) = 0.3f64.sin_cos();
    let (l1, l2) = (2.0, -8.0);
    let h = Sym2 {
        xx: l1 * c * c + l2 * s * s,
        xy: (l1 - l2) * c * s,
        yy: l1 * s * s + l2 * c * c,
    };
    let (eps, e) = (0.05f32, 2.0f32);
    let ([r1, r2], theta) = radii(h, e, eps, 1e-4, 10.0);
    let want1 = (4.0 * 0.05 * 2.0 / 2.0f64).sqrt() as f32;
    let want2 = (4.0 * 0.05 * 2.0 / 8.0f64).sqrt() as f32;
    assert!(
        (r1 - want1).abs() < 1e-5 && (r2 - want2).abs() < 1e-5,
        "{r1} {r2}"
    );
    assert!((theta - 0.3).abs() < 1e-5, "{theta}");
    // The second order error ½ λ R² at each semi-axis is 2 ε E: the mean over the
    // ellipse, (|λ₁|R₁² + |λ₂|R₂²)/8, is ε E.
    let mean = (l1.abs() * (r1 as f64).powi(2) + l2.abs() * (r2 as f64).powi(2)) / 8.0;
    assert!((mean - (eps * e) as f64).abs() < 1e-5, "{mean}");
    let ([a, b], _) = radii(Sym2::default(), e, eps, 0.01, 0.3);
    assert_eq!((a, b), (0.3, 0.3));
    let ([a, b], _) = radii(h, 0.0, eps, 0.01, 0.3);
    assert_eq!((a, b), (0.01, 0.01));
}

/// The occlusion-aware bound sees a black occluder the radiometric Hessian cannot: a
/// record under a black strip (|x| < 0.1 at height 0.2, no light) in front of a bright
/// ceiling (height 1, radiance 1). The strip's patches carry no light, so the
/// radiometric sum sees only the ceiling with a strip-shaped hole; the occlusion-aware
/// Hessian counts them with the record's mean share, at the strip's distance. Measured
/// (64² samples, ε = 0.05): radiometric semi-axes 0.36 and 14.5, occlusion-aware 0.091
/// and 0.095; asserted: both occlusion-aware semi-axes below the smaller radiometric one,
/// and below the strip's distance.
#[test]
fn the_occlusion_bound_counts_black_occluders() {
    let n = Vec3::Z;
    let frame = basis(n);
    let side = 64usize;
    let count = side * side;
    let mut samples = vec![None; count];
    let mut rng = Rng::new(3);
    let mut total = 0.0f32;
    for (k, s) in samples.iter_mut().enumerate() {
        let (i, j) = (k % side, k / side);
        let w = cosine_hemisphere(
            n,
            (i as f32 + rng.uniform()) / side as f32,
            (j as f32 + rng.uniform()) / side as f32,
        );
        // The black strip |x| < 0.1 at height 0.2; the ceiling at height 1, radiance 1.
        let (strip, ceiling) = (0.2 / w.z, 1.0 / w.z);
        let black = (w * strip).x.abs() < 0.1;
        let e = if black {
            Vec3::ZERO
        } else {
            Vec3::splat(std::f32::consts::PI / count as f32)
        };
        total += e.x;
        *s = Some(HemisphereSample {
            direction: w,
            distance: if black { strip } else { ceiling },
            normal: Some(Vec3::NEG_Z),
            e,
        });
    }
    let rad = estimate(&samples, side, n, frame, Bound::Radiometric, 0.0, 0.0).hessian;
    let occ = estimate(
        &samples,
        side,
        n,
        frame,
        Bound::Occlusion,
        total / count as f32,
        0.0,
    );
    let ([r1, r2], _) = radii(rad, total, 0.05, 1e-6, 1e6);
    let ([o1, o2], _) = radii(occ.hessian, total, 0.05, 1e-6, 1e6);
    println!("E {total:.4}; radiometric radii {r1:.4} {r2:.4}; occlusion-aware {o1:.4} {o2:.4}");
    assert!(o1.max(o2) <= r1.min(r2), "{o1} {o2} against {r1} {r2}");
    // The strip is 0.2 away: the occlusion-aware ellipse is of its order, not of the
    // ceiling's.
    assert!(o1.min(o2) < 0.2, "{o1} {o2}");
}
