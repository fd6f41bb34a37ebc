//! The majorant octree: its bounds hold everywhere (at voxels and between them, along
//! every walked segment), and tracking through it is unbiased at two resolutions of one
//! heterogeneous field.

use fumee::medium::{Medium, Walk};
use fumee::sampling::Rng;
use fumee::vdb::SparseData;
use fumee::volume::{IndexTransform, ScalarGrid, SparseGrid, VoxelCentre};
use glam::{DVec3, IVec3, Vec3};

/// A heterogeneous field on the unit cube: two Gaussian lumps, a thin dense sheet
/// (x ≈ 0.7, 0.03 m thick) and nothing below z = 0.15 (empty space inside the box).
fn rho(p: Vec3) -> f32 {
    if p.z < 0.15 {
        return 0.0;
    }
    let g = |c: Vec3, s: f32| (-(p - c).length_squared() / (2.0 * s * s)).exp();
    let sheet = (-((p.x - 0.7) / 0.015).powi(2)).exp() * 2.0;
    0.8 * g(Vec3::new(0.35, 0.45, 0.5), 0.15) + 0.5 * g(Vec3::new(0.6, 0.6, 0.7), 0.08) + sheet
}

/// `rho` sampled at the voxel centres of `n³` voxels over the unit cube (voxel i at world
/// `(i + ½)/n`), leaves of 8³.
fn grid(n: i32) -> ScalarGrid {
    let h = 1.0 / n as f64;
    let mut data = SparseData {
        background: 0.0f32,
        leaf_origins: Vec::new(),
        leaf_values: Vec::new(),
        leaf_masks: Vec::new(),
        tiles: Vec::new(),
    };
    for bx in (0..n).step_by(8) {
        for by in (0..n).step_by(8) {
            for bz in (0..n).step_by(8) {
                let mut mask = [0u64; 8];
                let mut values = Vec::with_capacity(512);
                for m in 0..512 {
                    let i = IVec3::new(
                        bx + (m >> 6) as i32,
                        by + ((m >> 3) & 7) as i32,
                        bz + (m & 7) as i32,
                    );
                    let v = if i.cmplt(IVec3::splat(n)).all() {
                        rho(((i.as_dvec3() + DVec3::splat(0.5)) * h).as_vec3())
                    } else {
                        0.0
                    };
                    if v > 0.0 {
                        mask[m / 64] |= 1 << (m % 64);
                    }
                    values.push(v);
                }
                if mask.iter().any(|&w| w != 0) {
                    data.leaf_origins.push([bx, by, bz]);
                    data.leaf_values.extend(values);
                    data.leaf_masks.push(mask);
                }
            }
        }
    }
    let transform = IndexTransform::uniform(h, DVec3::splat(0.5 * h));
    SparseGrid::from_sparse("density", data, transform, VoxelCentre::OpenVdb)
}

fn medium(n: i32, k: Vec3) -> Medium {
    Medium::new("m".into(), grid(n), k, k * 0.8, 0.0, None)
}

/// A ray from outside the cube through a random point of its middle.
fn random_ray(rng: &mut Rng) -> (Vec3, Vec3) {
    let target = Vec3::new(
        0.2 + 0.6 * rng.uniform(),
        0.2 + 0.6 * rng.uniform(),
        0.2 + 0.6 * rng.uniform(),
    );
    let z = 2.0 * rng.uniform() - 1.0;
    let phi = std::f32::consts::TAU * rng.uniform();
    let r = (1.0 - z * z).sqrt();
    let d = Vec3::new(r * phi.cos(), r * phi.sin(), z);
    (target - 2.0 * d, d)
}

/// At random lookup points of the tree's box (voxel positions and between them, where
/// σ_t is trilinear), every channel's σ_t is at most the leaf's majorant and within the
/// leaf's residual bound of its control; every walked segment's majorant bounds σ_t at
/// random points of the segment, and the segments tile the ray's span through the box.
#[test]
fn majorants_bound_sigma_t_everywhere() {
    let k = Vec3::new(6.0, 8.0, 10.0);
    for n in [32, 128] {
        let m = medium(n, k);
        let tree = m.majorants();
        let (lo, hi) = tree.index_box().expect("non-empty");
        let mut rng = Rng::new(7 + n as u64);
        let (mut smallest, mut largest) = (f32::INFINITY, 0.0f32);
        for i in 0..200_000 {
            let r = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform());
            let mut u = lo.as_vec3() + r * (hi - lo).as_vec3();
            if i % 4 == 0 {
                u = u.floor(); // exactly on a voxel
            }
            let (maj, control, residual, a, b) = tree.leaf_at(u).expect("inside the box");
            assert!(
                u.cmpge(a).all() && u.cmplt(b).all(),
                "{u} outside its leaf {a}..{b}"
            );
            smallest = smallest.min((b - a).x);
            largest = largest.max((b - a).x);
            let v = m.density.trilinear_index(u).max(0.0);
            let sigma = k * v;
            let tol = 1e-5 * maj.max(1.0);
            assert!(
                sigma.max_element() <= maj + tol,
                "n={n}: σ_t {sigma} > majorant {maj} at {u}"
            );
            for c in 0..3 {
                assert!(
                    (sigma[c] - control).abs() <= residual + tol,
                    "n={n}: |σ_t − σ_c| = |{} − {control}| > μ = {residual} at {u}",
                    sigma[c]
                );
            }
        }
        // Leaves adapt: the sheet and the lumps' flanks get smaller ones than empty space.
        if n == 128 {
            assert!(smallest < largest, "n={n}: every leaf is {largest} voxels");
        }
        let (wlo, whi) = m.world_bounds().unwrap();
        for _ in 0..2000 {
            let (o, d) = random_ray(&mut rng);
            let (mut t_in, mut t_out) = (0.0f32, 10.0f32);
            for a in 0..3 {
                let (p, q) = ((wlo[a] - o[a]) / d[a], (whi[a] - o[a]) / d[a]);
                t_in = t_in.max(p.min(q));
                t_out = t_out.min(p.max(q));
            }
            let mut last = None::<f32>;
            let mut covered = 0.0f32;
            m.walk_majorants(o, d, 0.0, 10.0, |a, b, maj| {
                if let Some(l) = last {
                    assert!((a - l).abs() <= 1e-4, "gap between segments: {l} → {a}");
                }
                last = Some(b);
                covered += b - a;
                for _ in 0..4 {
                    let t = a + (b - a) * rng.uniform();
                    let s = k.max_element() * m.density.trilinear(o + d * t).max(0.0);
                    assert!(s <= maj + 1e-4 * maj.max(1.0), "σ_t {s} > σ̄ {maj} at t={t}");
                }
                Walk::Continue
            });
            if t_out > t_in {
                assert!(
                    (covered - (t_out - t_in)).abs() <= 1e-3,
                    "segments cover {covered} of the box's {}",
                    t_out - t_in
                );
            }
        }
    }
}

/// Residual ratio tracking and delta tracking through the tree give `exp(−τ)`, τ the
/// grid's optical depth by the midpoint rule at 16 steps per voxel, on rays through a
/// 32³ and a 128³ grid of the same field. Tolerance: 4.5 standard errors of the mean of
/// N estimates (the grid's quadrature error at 16 steps per voxel is below 1e-4 of τ).
#[test]
fn transmittance_matches_quadrature_at_two_resolutions() {
    let k = Vec3::splat(4.0);
    for n in [32, 128] {
        let m = medium(n, k);
        let mut rng = Rng::new(99 + n as u64);
        for _ in 0..6 {
            let (o, d) = random_ray(&mut rng);
            let tau = m.optical_depth(o, d, 0.0, 4.0, 16.0).x as f64;
            let want = (-tau).exp();
            let count = 20_000;
            let (mut s, mut s2, mut escaped) = (0.0f64, 0.0f64, 0u32);
            for _ in 0..count {
                let t = m.transmittance(o, d, 0.0, 4.0, &mut rng).x as f64;
                s += t;
                s2 += t * t;
                let stopped = m.sample_tentative(o, d, 0.0, 4.0, &mut rng, |t, sigma, rng| {
                    let c = m.coefficients(o + d * t);
                    let st = (c.sigma_a + c.sigma_s).x;
                    assert!(st <= sigma * (1.0 + 1e-5) + 1e-6, "σ_t {st} > σ̄ {sigma}");
                    if rng.uniform() < st / sigma {
                        Walk::Stop
                    } else {
                        Walk::Continue
                    }
                });
                if !stopped {
                    escaped += 1;
                }
            }
            let mean = s / count as f64;
            let se = ((s2 / count as f64 - mean * mean).max(0.0) / count as f64).sqrt();
            assert!(
                (mean - want).abs() <= 4.5 * se + 1e-4,
                "n={n}: ratio tracking {mean} ± {se} vs exp(−{tau}) = {want}"
            );
            let p = escaped as f64 / count as f64;
            let se_p = (want * (1.0 - want) / count as f64).sqrt();
            assert!(
                (p - want).abs() <= 4.5 * se_p + 1e-4,
                "n={n}: delta tracking escapes {p} vs exp(−{tau}) = {want} (se {se_p})"
            );
        }
    }
}

/// The tree is a function of the grid alone: built on 1 and on 3 threads from a grid of
/// 28 k bricks (more than one parallel batch of the gather, several z-planes of level-0
/// cells), every node's majorant, control, residual and children are bit-identical.
#[test]
fn the_tree_is_the_same_at_any_thread_count() {
    let k = Vec3::new(6.0, 8.0, 10.0);
    let g = grid(256);
    assert!(g.brick_count() > 20_000, "{} bricks", g.brick_count());
    let build = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
            .install(|| {
                Medium::new("m".into(), g.clone(), k, k * 0.8, 0.0, None)
                    .majorants()
                    .clone()
            })
    };
    let (one, three) = (build(1), build(3));
    assert!(
        one == three,
        "1 thread: {} leaves, 3 threads: {} leaves, or equal counts with different bounds",
        one.leaf_count(),
        three.leaf_count()
    );
}
