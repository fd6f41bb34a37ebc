//! The volume cache's geometry, each against brute force.

use fumee::cache::coverage::{complement, contains, dichotomic_interval, insert, trapezoid, union};
use fumee::cache::record::ZoneParams;
use fumee::cache::sources::{eval_fit, fit};
use fumee::cache::tree::SphereTree;
use fumee::cache::zone::{AXES, AXIS_DIRECTIONS, BorderPlanes, all_triangles, border, weight};
use fumee::cache::{VolumeCache, VolumeRecord};
use fumee::ray::sphere_span;
use fumee::sampling::{Rng, uniform_sphere};
use fumee::scene::ZoneShape;
use glam::Vec3;

fn random_lengths(rng: &mut Rng) -> [f32; AXES] {
    let mut l = [0.0; AXES];
    for v in l.iter_mut() {
        *v = 0.2 + 1.8 * rng.uniform();
    }
    l
}

/// Brute force border: intersect the ray t·v with all 32 flat sub-triangles (Möller–Trumbore
/// with barycentric bounds, no cone test) and keep the nearest hit.
fn brute_border(lengths: &[f32; AXES], v: Vec3) -> f32 {
    let mut best = f32::INFINITY;
    for tri in all_triangles() {
        let p = tri.map(|k| AXIS_DIRECTIONS[k] * lengths[k]);
        let e1 = p[1] - p[0];
        let e2 = p[2] - p[0];
        let h = v.cross(e2);
        let det = e1.dot(h);
        if det.abs() < 1e-12 {
            continue;
        }
        let s = -p[0];
        let u = s.dot(h) / det;
        let q = s.cross(e1);
        let w = v.dot(q) / det;
        let t = e2.dot(q) / det;
        let eps = 1e-5;
        if u >= -eps && w >= -eps && u + w <= 1.0 + eps && t > 0.0 {
            best = best.min(t);
        }
    }
    best
}

#[test]
fn the_32_sub_triangles_tile_the_sphere_of_directions() {
    let tris = all_triangles();
    assert_eq!(tris.len(), 32);
    let mut rng = Rng::new(5);
    for _ in 0..20_000 {
        let v = uniform_sphere(rng.uniform(), rng.uniform());
        let inside = tris
            .iter()
            .filter(|t| {
                let [a, b, c] = t.map(|k| AXIS_DIRECTIONS[k]);
                let n = a.cross(b).dot(c).signum();
                n * v.dot(a.cross(b)) > 1e-4
                    && n * v.dot(b.cross(c)) > 1e-4
                    && n * v.dot(c.cross(a)) > 1e-4
            })
            .count();
        assert!(inside <= 1, "direction {v} in {inside} sub-triangles");
    }
}

#[test]
fn inside_test_and_border_distance_match_brute_force() {
    let mut rng = Rng::new(1);
    let mut inside_count = 0;
    for _ in 0..200 {
        let l = random_lengths(&mut rng);
        let max = l.iter().copied().fold(0.0, f32::max);
        for _ in 0..200 {
            let v = uniform_sphere(rng.uniform(), rng.uniform());
            let r = 2.2 * rng.uniform();
            let border = brute_border(&l, v);
            let got = weight(&l, max, v * r);
            let expect_inside = r < border;
            // Points within 1e-4 of the border may go either way.
            if (r - border).abs() > 1e-4 * border.max(1.0) {
                assert_eq!(
                    got.is_some(),
                    expect_inside,
                    "r {r} border {border} dir {v}"
                );
            }
            if let Some((w, b)) = got {
                inside_count += 1;
                assert!(
                    (b.distance - border).abs() < 1e-4 * border,
                    "border {} vs {border}",
                    b.distance
                );
                assert!((w - (border / r - 1.0)).abs() < 1e-3 * (1.0 + w));
                let s: f32 = b.bary.iter().sum();
                assert!((s - 1.0).abs() < 1e-5 && b.bary.iter().all(|&x| x >= 0.0));
            }
        }
    }
    assert!(inside_count > 5_000);
}

#[test]
fn dichotomic_entry_and_exit_are_within_the_bisection_bound() {
    let mut rng = Rng::new(2);
    let l = random_lengths(&mut rng);
    let rec = VolumeRecord {
        position: Vec3::ZERO,
        irradiance: Vec3::ONE,
        lengths: l,
        max_length: l.iter().copied().fold(0.0, f32::max),
        g1: [Vec3::ZERO; AXES],
        g2: [Vec3::ZERO; AXES],
        sphere: false,
    };
    let mut tested = 0;
    for _ in 0..2000 {
        let o = uniform_sphere(rng.uniform(), rng.uniform()) * 3.0;
        let target = uniform_sphere(rng.uniform(), rng.uniform()) * 0.3 * rng.uniform();
        let d = (target - o).normalize();
        let Some((t1, t2)) = sphere_span(o, d, rec.position, rec.max_length, 0.0, 10.0) else {
            continue;
        };
        let inside = |t: f32| rec.contains(o + d * t);
        let Some((a, b)) = dichotomic_interval(t1, t2, 5, inside) else {
            continue;
        };
        // Fine scan of the chord: the inside runs.
        let n = 20_000;
        let h = (t2 - t1) / n as f32;
        let flags: Vec<bool> = (0..=n).map(|i| inside(t1 + i as f32 * h)).collect();
        let runs = flags.windows(2).filter(|w| w[0] != w[1]).count();
        // Each bisection halves the bracket: 5 of them leave (t2 − t1)/2/2⁵.
        let bound = (t2 - t1) / 2.0 / 32.0 + 2.0 * h;
        assert!(inside(a) && inside(b), "returned ends are inside");
        // Just outside each end (within the bound) there is a point outside or the chord's end.
        let out_before = (1..=64).any(|i| {
            let t = a - bound * i as f32 / 64.0;
            t <= t1 || !inside(t)
        });
        let out_after = (1..=64).any(|i| {
            let t = b + bound * i as f32 / 64.0;
            t >= t2 || !inside(t)
        });
        assert!(
            out_before && out_after,
            "ends {a}, {b} are within {bound} of the border"
        );
        if runs <= 2 {
            // One inside run (convex along this ray): the ends match the scan.
            let first = flags.iter().position(|&f| f).unwrap();
            let last = flags.iter().rposition(|&f| f).unwrap();
            let (entry, exit) = (t1 + first as f32 * h, t1 + last as f32 * h);
            assert!(
                a >= entry - 2.0 * h && a - entry <= bound,
                "entry {a} vs {entry} (bound {bound})"
            );
            assert!(
                b <= exit + 2.0 * h && exit - b <= bound,
                "exit {b} vs {exit}"
            );
        }
        tested += 1;
    }
    assert!(tested > 500, "{tested}");
}

#[test]
fn tree_queries_find_exactly_what_a_linear_scan_finds() {
    let mut rng = Rng::new(3);
    let mut cache = VolumeCache::default();
    let recs: Vec<VolumeRecord> = (0..3000)
        .map(|_| {
            let l = random_lengths(&mut rng).map(|v| v * 0.3);
            record_in_box(&mut rng, l)
        })
        .collect();
    cache.extend(recs.clone());
    for _ in 0..500 {
        let p = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 10.0;
        let brute: Vec<u32> = (0..recs.len() as u32)
            .filter(|&i| recs[i as usize].contains(p))
            .collect();
        assert_eq!(cache.covering(p), brute);
        let (o, d) = random_ray(&mut rng);
        let brute: Vec<u32> = (0..recs.len() as u32)
            .filter(|&i| {
                let r = &recs[i as usize];
                let (lo, hi) = r.bounding_box();
                let (p, q) = ((lo - o) / d, (hi - o) / d);
                let (a, b) = (p.min(q).max_element(), p.max(q).min_element());
                sphere_span(o, d, r.position, r.max_length, 0.0, 5.0)
                    .is_some_and(|(s0, s1)| a.max(s0) < b.min(s1))
            })
            .collect();
        assert_eq!(cache.crossing(o, d, 0.0, 5.0), brute);
    }
    let empty = SphereTree::build(&[], &[]);
    empty.point(Vec3::ZERO, |_| panic!("empty tree"));
}

#[test]
fn trapezoid_rule_is_exact_for_piecewise_linear_integrands() {
    // f(t) piecewise linear with kinks at the control points: exact integral by pieces.
    let pts = [
        (0.0f32, 1.0f32),
        (0.5, 3.0),
        (1.25, -1.0),
        (2.0, 0.5),
        (4.0, 0.5),
    ];
    let exact =
        0.5 * (1.0 + 3.0) * 0.5 + 0.75 * (3.0 - 1.0) * 0.5 + 0.75 * (-1.0 + 0.5) * 0.5 + 2.0 * 0.5;
    let got = trapezoid(&pts.map(|(t, f)| (t, Vec3::splat(f))));
    assert!((got.x - exact).abs() < 1e-6, "{} vs {exact}", got.x);
    let u = union(vec![(0.0, 1.0), (0.5, 2.0), (3.0, 4.0), (3.5, 3.6)]);
    assert_eq!(u, vec![(0.0, 2.0), (3.0, 4.0)]);
    assert_eq!(
        complement(&u, -1.0, 5.0),
        vec![(-1.0, 0.0), (2.0, 3.0), (4.0, 5.0)]
    );
}

#[test]
fn second_order_fit_is_exact_for_quadratics() {
    let (a, b, c) = (
        Vec3::new(2.0, 1.0, 0.5),
        Vec3::new(-0.7, 0.3, 0.1),
        Vec3::new(0.2, 0.05, 0.4),
    );
    let q = |x: f32| a + b * x + c * x * x;
    let d = 1.7;
    let (g1, g2) = fit(q(0.0), q(0.5 * d), q(d), d);
    for x in [0.0, 0.3, 0.85, 1.2, 1.7] {
        assert!((eval_fit(q(0.0), g1, g2, x) - q(x)).abs().max_element() < 1e-5);
    }
    assert!((g1 - b).abs().max_element() < 1e-5 && (g2 - 2.0 * c).abs().max_element() < 1e-5);
    // A record shaped on a quadratic field keeps its full axes (the fit passes the test)
    // and its lookups reproduce the field along the axes.
    let field = |p: Vec3| Vec3::splat(3.0 + 0.4 * p.x - 0.2 * p.y + 0.3 * p.z * p.z);
    let rec = VolumeRecord::shape(
        Vec3::ZERO,
        field(Vec3::ZERO),
        field,
        None,
        [1.0; AXES],
        &ZoneParams {
            threshold: 0.01,
            max_halvings: 4,
            shape: ZoneShape::Adaptive,
        },
    );
    assert!(rec.lengths.iter().all(|&l| l == 1.0));
    for (k, a) in AXIS_DIRECTIONS.iter().enumerate() {
        let p = *a * 0.6;
        let (_, e) = rec.lookup(p).unwrap();
        assert!(
            (e - field(p)).abs().max_element() < 1e-4,
            "axis {k}: {e} vs {}",
            field(p)
        );
    }
    // A field the fit cannot follow (a step) shortens the axes that cross the step.
    let step = |p: Vec3| Vec3::splat(if p.x > 0.3 { 10.0 } else { 1.0 });
    let rec = VolumeRecord::shape(
        Vec3::ZERO,
        step(Vec3::ZERO),
        step,
        None,
        [1.0; AXES],
        &ZoneParams {
            threshold: 0.05,
            max_halvings: 4,
            shape: ZoneShape::Adaptive,
        },
    );
    assert!(rec.lengths[0] <= 0.3, "+x axis {}", rec.lengths[0]);
    assert_eq!(rec.lengths[4], 1.0, "-x axis keeps its length");
    let sph = VolumeRecord::shape(
        Vec3::ZERO,
        step(Vec3::ZERO),
        step,
        None,
        [1.0; AXES],
        &ZoneParams {
            threshold: 0.05,
            max_halvings: 4,
            shape: ZoneShape::Spherical,
        },
    );
    assert!(sph.lengths.iter().all(|&l| l == sph.lengths[0] && l <= 0.3));
}

#[test]
fn the_fill_order_visits_every_pixel_once_coarse_first() {
    let levels = fumee::cache::fill::coarse_to_fine_levels(37, 21);
    let mut seen = std::collections::HashSet::new();
    for l in &levels {
        for p in l {
            assert!(seen.insert(*p), "pixel {p:?} twice");
        }
    }
    assert_eq!(seen.len(), 37 * 21);
    assert!(levels[0].iter().all(|(i, j)| i % 16 == 0 && j % 16 == 0));
    assert_eq!(levels[0].len(), 3 * 2);
}

/// The analytic gradient of the equivalent sources at a record centre equals the
/// central finite difference of their summed irradiance (near, distant and constant
/// sources), and a record shaped with it on a linear field keeps its axes and
/// reproduces the field.
#[test]
fn analytic_source_gradients_match_finite_differences() {
    use fumee::cache::sources::{Source, gradient_along, irradiance};
    let mut rng = Rng::new(9);
    let r = Vec3::new(0.3, -0.2, 1.1);
    let mut srcs = Vec::new();
    for _ in 0..40 {
        let dir = Vec3::new(
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
            rng.uniform() - 0.5,
        )
        .normalize();
        let e = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform());
        srcs.push(Source::near(
            r,
            r + dir * (0.5 + rng.uniform()),
            e,
            2.0 * rng.uniform(),
        ));
        srcs.push(Source::Distant {
            direction: dir,
            irradiance: e,
            kappa: 3.0 * rng.uniform(),
        });
    }
    srcs.push(Source::Constant {
        irradiance: Vec3::ONE,
    });
    // f32 sums of ~80 sources of E ≈ 40 round to ~4e-6 each; over 2h = 8e-3 that is a
    // ~1e-3 absolute error of the difference quotient, and h² truncation is smaller.
    let h = 4e-3;
    for a in AXIS_DIRECTIONS {
        let g = gradient_along(&srcs, r, a);
        let fd = (irradiance(&srcs, r, r + a * h) - irradiance(&srcs, r, r - a * h)) / (2.0 * h);
        assert!(
            (g - fd).abs().max_element() < 5e-3 * fd.abs().max_element().max(1.0),
            "axis {a}: analytic {g} vs finite difference {fd}"
        );
    }
    let field = |p: Vec3| Vec3::splat(3.0 + 0.4 * p.x - 0.2 * p.y + 0.3 * p.z);
    let grad = |k: usize| Vec3::splat(Vec3::new(0.4, -0.2, 0.3).dot(AXIS_DIRECTIONS[k]));
    let rec = VolumeRecord::shape(
        Vec3::ZERO,
        field(Vec3::ZERO),
        field,
        Some(&grad),
        [1.0; AXES],
        &ZoneParams {
            threshold: 0.01,
            max_halvings: 4,
            shape: ZoneShape::Adaptive,
        },
    );
    assert!(rec.lengths.iter().all(|&l| l == 1.0));
    for a in AXIS_DIRECTIONS {
        let p = a * 0.7;
        let (_, e) = rec.lookup(p).unwrap();
        assert!(
            (e - field(p)).abs().max_element() < 1e-4,
            "{e} vs {}",
            field(p)
        );
    }
}

/// A ray from a uniform point of [−1, 11]³ in a uniform direction.
fn random_ray(rng: &mut Rng) -> (Vec3, Vec3) {
    let o = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 12.0 - Vec3::ONE;
    (o, uniform_sphere(rng.uniform(), rng.uniform()))
}

fn random_record(rng: &mut Rng, scale: f32) -> VolumeRecord {
    let mut l = random_lengths(rng);
    // Some zones with one long axis, as records next to empty space get.
    if rng.uniform() < 0.5 {
        l[(rng.uniform() * AXES as f32) as usize % AXES] *= 4.0;
    }
    record_in_box(rng, l.map(|v| v * scale))
}

/// A record with axis lengths `l` at a random position in the 10 m box (E = 1, no
/// gradients).
fn record_in_box(rng: &mut Rng, l: [f32; AXES]) -> VolumeRecord {
    VolumeRecord {
        position: Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 10.0,
        irradiance: Vec3::ONE,
        lengths: l,
        max_length: l.iter().copied().fold(0.0, f32::max),
        g1: [Vec3::ZERO; AXES],
        g2: [Vec3::ZERO; AXES],
        sphere: false,
    }
}

#[test]
fn the_zone_box_holds_the_zone_and_touches_its_axis_ends() {
    let mut rng = Rng::new(11);
    for _ in 0..200 {
        let r = random_record(&mut rng, 1.0);
        let (lo, hi) = r.bounding_box();
        // Every inside point (rejection sampling in the longest axis' ball) is in the box.
        let mut inside = 0;
        for _ in 0..2000 {
            let p = r.position
                + uniform_sphere(rng.uniform(), rng.uniform()) * r.max_length * rng.uniform();
            if r.contains(p) {
                inside += 1;
                assert!(
                    p.cmpge(lo).all() && p.cmple(hi).all(),
                    "{p} outside {lo}..{hi}"
                );
            }
        }
        assert!(inside > 0);
        // Tight: each face of the box is reached by an axis end (or the centre), and
        // points just inside the axis ends are inside the zone.
        let ends: Vec<Vec3> = (0..AXES)
            .map(|k| r.position + AXIS_DIRECTIONS[k] * r.lengths[k])
            .chain(std::iter::once(r.position))
            .collect();
        for c in 0..3 {
            let max = ends.iter().map(|e| e[c]).fold(f32::MIN, f32::max);
            let min = ends.iter().map(|e| e[c]).fold(f32::MAX, f32::min);
            assert!((max - hi[c]).abs() < 1e-5 && (min - lo[c]).abs() < 1e-5);
        }
        for (k, (dir, l)) in AXIS_DIRECTIONS.iter().zip(&r.lengths).enumerate() {
            let p = r.position + *dir * (0.999 * l);
            assert!(r.contains(p), "axis {k} end inside");
        }
    }
}

#[test]
fn chords_hold_every_inside_point_of_the_ray() {
    let mut rng = Rng::new(12);
    let recs: Vec<VolumeRecord> = (0..300).map(|_| random_record(&mut rng, 0.5)).collect();
    let mut cache = VolumeCache::default();
    cache.extend(recs.clone());
    let mut tested = 0;
    for _ in 0..300 {
        let (o, d) = random_ray(&mut rng);
        for (i, r) in recs.iter().enumerate() {
            let chord = cache.chord(i, o, d, 0.0, 12.0);
            for n in 0..400 {
                let t = 12.0 * (n as f32 + 0.5) / 400.0;
                if r.contains(o + d * t) {
                    let (a, b) = chord.expect("a ray through the zone has a chord");
                    assert!(t >= a - 1e-4 && t <= b + 1e-4, "{t} outside chord {a}..{b}");
                    tested += 1;
                }
            }
        }
    }
    assert!(tested > 1000, "{tested}");
}

#[test]
fn incremental_coverage_is_the_union_of_every_records_interval() {
    let mut rng = Rng::new(13);
    let recs: Vec<VolumeRecord> = (0..600).map(|_| random_record(&mut rng, 0.6)).collect();
    let mut all = VolumeCache::default();
    all.extend(recs.clone());
    let mut first = VolumeCache::default();
    first.extend(recs[..250].iter().cloned());
    let mut nonempty = 0;
    for _ in 0..400 {
        let (o, d) = random_ray(&mut rng);
        let (t0, t1) = (0.0, 8.0);
        // Brute force: the dichotomic interval on every record's chord, joined.
        let brute = union(
            (0..recs.len())
                .filter_map(|i| {
                    let (a, b) = all.chord(i, o, d, t0, t1)?;
                    dichotomic_interval(a, b, 5, |t| all.zone_contains(i, o + d * t))
                })
                .collect(),
        );
        assert_eq!(all.covered(o, d, t0, t1, 5), brute, "all at once");
        // The first 250 records, then the rest added on top of their coverage.
        let known = first.covered(o, d, t0, t1, 5);
        assert_eq!(
            all.cover_chords(o, d, 5, &all.chords_from(o, d, t0, t1, 250), known),
            brute,
            "incremental"
        );
        nonempty += usize::from(!brute.is_empty());
    }
    assert!(nonempty > 100, "{nonempty}");
}

/// The fill's incremental estimates: interpolation sums kept per point along a ray and
/// extended with the records of each new batch, along their chords only, equal the
/// interpolation over all records (relative 1e-5: the same terms in another order).
#[test]
fn interpolation_sums_extended_along_chords_equal_the_full_interpolation() {
    let mut rng = Rng::new(15);
    let recs: Vec<VolumeRecord> = (0..600).map(|_| random_record(&mut rng, 0.6)).collect();
    let mut cache = VolumeCache::default();
    let mut covered_points = 0;
    let rays: Vec<(Vec3, Vec3)> = (0..60).map(|_| random_ray(&mut rng)).collect();
    let ts: Vec<f32> = (0..200).map(|n| 8.0 * (n as f32 + 0.5) / 200.0).collect();
    let mut sums = vec![vec![(0.0f32, Vec3::ZERO); ts.len()]; rays.len()];
    for batch in recs.chunks(150) {
        let first = cache.records.len();
        cache.extend(batch.to_vec());
        for ((o, d), s) in rays.iter().zip(&mut sums) {
            for (i, a, b) in cache.chords_from(*o, *d, 0.0, 8.0, first) {
                for (t, acc) in ts.iter().zip(s.iter_mut()) {
                    if *t >= a && *t <= b {
                        cache.accumulate(i as usize, *o + *d * *t, acc);
                    }
                }
            }
            for (t, acc) in ts.iter().zip(s.iter()) {
                let full = cache.interpolate(*o + *d * *t);
                let inc = (acc.0 > 0.0).then(|| acc.1 / acc.0);
                match (full, inc) {
                    (None, None) => {}
                    (Some(f), Some(g)) => {
                        assert!(
                            (f - g).abs().max_element() <= 1e-5 * f.max_element().max(1e-6),
                            "{f} vs {g}"
                        );
                        covered_points += 1;
                    }
                    _ => panic!("coverage differs at t = {t}: {full:?} vs {inc:?}"),
                }
            }
        }
    }
    assert!(covered_points > 1000, "{covered_points}");
}

#[test]
fn inserting_intervals_one_by_one_gives_their_union() {
    let mut rng = Rng::new(14);
    for _ in 0..500 {
        let n = 1 + (rng.uniform() * 12.0) as usize;
        let v: Vec<(f32, f32)> = (0..n)
            .map(|_| {
                let a = (rng.uniform() * 20.0).floor() * 0.5;
                (a, a + (rng.uniform() * 6.0).floor() * 0.5)
            })
            .collect();
        let mut u = Vec::new();
        for &iv in &v {
            insert(&mut u, iv);
        }
        let expect = union(v.clone());
        assert_eq!(u, expect);
        for _ in 0..20 {
            let a = rng.uniform() * 12.0;
            let b = a + rng.uniform() * 3.0;
            let brute = expect.iter().any(|&(x, y)| x <= a && b <= y);
            assert_eq!(contains(&u, a, b), brute, "[{a}, {b}] in {u:?}");
        }
    }
}

#[test]
fn the_border_plane_test_agrees_with_the_border_distance() {
    let mut rng = Rng::new(15);
    let (mut inside, mut tested) = (0, 0);
    for _ in 0..300 {
        let r = random_record(&mut rng, 1.0);
        let planes = BorderPlanes::new(&r.lengths);
        for _ in 0..1000 {
            let rp =
                uniform_sphere(rng.uniform(), rng.uniform()) * r.max_length * 1.1 * rng.uniform();
            // Points within 1e-4 of the border may go either way by rounding.
            let b = border(&r.lengths, rp.normalize());
            if (rp.length() - b.distance).abs() < 1e-4 * b.distance {
                continue;
            }
            let slow = weight(&r.lengths, r.max_length, rp).is_some();
            assert_eq!(
                planes.contains(r.max_length, rp),
                slow,
                "{rp} (border {})",
                b.distance
            );
            inside += usize::from(slow);
            tested += 1;
        }
    }
    assert!(
        inside > tested / 10 && inside < tested * 9 / 10,
        "{inside} of {tested}"
    );
}

#[test]
fn a_spherical_zone_is_the_ball_of_its_radius_with_weight_r_over_distance_minus_one() {
    let mut rng = Rng::new(21);
    let r = 0.7;
    let rec = VolumeRecord {
        sphere: true,
        ..record_in_box(&mut rng, [r; AXES])
    };
    let mut cache = VolumeCache::default();
    cache.extend([rec.clone()]);
    for _ in 0..5000 {
        let w = uniform_sphere(rng.uniform(), rng.uniform());
        let d = 1.2 * r * rng.uniform();
        let p = rec.position + w * d;
        // The distance as the record sees it (p − R rounds).
        let d = (p - rec.position).length();
        let inside = d < r;
        assert_eq!(rec.contains(p), inside, "d = {d}");
        assert_eq!(cache.zone_contains(0, p), inside, "d = {d}");
        match rec.lookup(p) {
            Some((wt, e)) => {
                assert!(inside);
                assert!((wt - (r / d - 1.0)).abs() <= 1e-4 * (r / d), "{wt} at {d}");
                assert!((e - Vec3::ONE).abs().max_element() < 1e-6);
            }
            None => assert!(!inside),
        }
        let (lo, hi) = rec.bounding_box();
        if inside {
            assert!(p.cmpge(lo).all() && p.cmple(hi).all());
        }
    }
    // Off the axes the ball reaches past the polyhedron of the axis ends.
    let between = (AXIS_DIRECTIONS[0] + AXIS_DIRECTIONS[1] + AXIS_DIRECTIONS[10]).normalize();
    let p = rec.position + between * (0.97 * r);
    let polyhedron = VolumeRecord {
        sphere: false,
        ..rec.clone()
    };
    assert!(rec.contains(p) && !polyhedron.contains(p));
}
