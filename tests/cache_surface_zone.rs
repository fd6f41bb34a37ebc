//! The surface records' 8-sector zone and equivalent sources against brute force.

use fumee::cache::surface_record::{ShapeParams, SurfaceRecord, SurfaceSource, irradiance};
use fumee::cache::surface_zone::{SECTORS, axis, border, weight};
use fumee::sampling::Rng;
use glam::Vec3;
use std::f32::consts::{FRAC_PI_4, TAU};

/// Brute force: the point of segment [P1, P2] at the direction's angle, by bisection on t.
fn brute_t(lengths: &[f32; SECTORS], phi: f32) -> (usize, f32) {
    let k1 = ((phi.rem_euclid(TAU) / FRAC_PI_4).floor() as usize).min(7);
    let k2 = (k1 + 1) % 8;
    let (c1, s1) = axis(k1);
    let (c2, s2) = axis(k2);
    let p1 = Vec3::new(lengths[k1] * c1, lengths[k1] * s1, 0.0);
    let p2 = Vec3::new(lengths[k2] * c2, lengths[k2] * s2, 0.0);
    let target = phi.rem_euclid(TAU) - k1 as f32 * FRAC_PI_4;
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        let q = p1 + (p2 - p1) * m;
        let ang = (q.y.atan2(q.x) - k1 as f32 * FRAC_PI_4).rem_euclid(TAU);
        if ang < target { lo = m } else { hi = m }
    }
    (k1, 0.5 * (lo + hi))
}

#[test]
fn eight_sector_border_and_inside_test_match_brute_force() {
    let mut rng = Rng::new(3);
    for _ in 0..200 {
        let lengths: [f32; SECTORS] = std::array::from_fn(|_| 0.05 + rng.uniform());
        let max = lengths.iter().copied().fold(0.0, f32::max);
        for _ in 0..50 {
            let phi = rng.uniform() * TAU;
            let b = border(&lengths, phi.cos(), phi.sin());
            let (k1, t) = brute_t(&lengths, phi);
            assert_eq!(b.k1, k1);
            assert!((b.t - t).abs() < 1e-3, "t {} vs brute {t}", b.t);
            let radius = (1.0 - t) * lengths[k1] + t * lengths[(k1 + 1) % 8];
            assert!((b.radius - radius).abs() < 1e-3 * radius.max(1e-3));
            // Inside test and weight at a random radius.
            let r = rng.uniform() * 1.2 * max;
            let got = weight(&lengths, max, r * phi.cos(), r * phi.sin());
            let inside = r < radius;
            if (r - radius).abs() > 1e-3 {
                assert_eq!(got.is_some(), inside, "r {r} border {radius}");
            }
            if let Some((w, _)) = got {
                assert!((w - (radius / r - 1.0)).abs() < 2e-3 * (1.0 + w));
            }
        }
        // On the axes the border is the axis end.
        for (k, &len) in lengths.iter().enumerate() {
            let (c, s) = axis(k);
            let b = border(&lengths, c, s);
            assert!((b.radius - len).abs() < 1e-4 * len.max(1.0), "axis {k}");
        }
    }
}

#[test]
fn sources_reproduce_the_record_and_fits_are_exact_on_quadratics() {
    let (r, n) = (Vec3::ZERO, Vec3::Z);
    let mut rng = Rng::new(5);
    let mut srcs = Vec::new();
    let mut e = Vec3::ZERO;
    for _ in 0..50 {
        let p = Vec3::new(
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
            0.2 + rng.uniform(),
        );
        let ei = Vec3::splat(rng.uniform());
        let m = Vec3::new(rng.uniform(), rng.uniform(), -1.0).normalize();
        srcs.push(SurfaceSource::new(r, n, p, Some(m), ei, 0.01));
        e += ei;
    }
    let back = irradiance(&srcs, r, n);
    assert!((back - e).abs().max_element() < 1e-4 * e.max_element());
    // A quadratic E(x, y) = 1 + 0.3 x − 0.8 x² + 0.2 y²: the record's fits reproduce it on every axis.
    let q = |p: Vec3, _n: Vec3| Vec3::splat(1.0 + 0.3 * p.x - 0.8 * p.x * p.x + 0.2 * p.y * p.y);
    let params = ShapeParams {
        threshold: 1e-3,
        max_halvings: 0,
        alpha_max: 0.3,
        rotation: false,
    };
    let rec = SurfaceRecord::shape(r, n, q(r, n), q, [0.5; SECTORS], &params);
    assert!(rec.lengths.iter().all(|&l| l == 0.5), "{:?}", rec.lengths);
    for k in 0..SECTORS {
        let (c, s) = axis(k);
        let dir = rec.tangent * c + rec.bitangent * s;
        let p = dir * 0.3;
        let (_, got) = rec.lookup(p, n).expect("inside");
        assert!(
            (got.x - q(p, n).x).abs() < 1e-4,
            "axis {k}: {} vs {}",
            got.x,
            q(p, n).x
        );
    }
}

#[test]
fn rotation_gradients_follow_a_tilted_normal_and_reject_beyond_alpha_max() {
    let (r, n) = (Vec3::ZERO, Vec3::Z);
    let light = Vec3::new(1.0, 0.3, 1.0).normalize();
    let e = |_p: Vec3, nn: Vec3| Vec3::splat(1.0 + 2.0 * nn.dot(light).max(0.0));
    let params = ShapeParams {
        threshold: 0.05,
        max_halvings: 2,
        alpha_max: 20f32.to_radians(),
        rotation: true,
    };
    let rec = SurfaceRecord::shape(r, n, e(r, n), e, [0.5; SECTORS], &params);
    for k in 0..16 {
        let phi = k as f32 * TAU / 16.0;
        let t = rec.tangent * phi.cos() + rec.bitangent * phi.sin();
        for alpha in [5f32, 12.0, 18.0] {
            let a = alpha.to_radians();
            let nn = (n * a.cos() + t * a.sin()).normalize();
            let (w, got) = rec.lookup(r, nn).expect("within alpha_max");
            assert!(w > 0.0);
            let truth = e(r, nn).x;
            // On the axes the fit is second order; between them the angular blend adds
            // O(α²) error: within 2 % of E here.
            assert!(
                (got.x - truth).abs() < 0.02 * truth,
                "phi {phi} alpha {alpha}: {} vs {truth}",
                got.x
            );
        }
        let a = 21f32.to_radians();
        let nn = (n * a.cos() + t * a.sin()).normalize();
        assert!(rec.lookup(r, nn).is_none(), "beyond alpha_max");
    }
}
