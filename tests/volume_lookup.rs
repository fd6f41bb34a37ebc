//! Nearest and trilinear lookups, and the two voxel-centre conventions.

use fumee::vdb::{FloatGridSpec, SparseData};
use fumee::volume::{IndexTransform, ScalarGrid, SparseGrid, VoxelCentre};
use glam::{DVec3, IVec3, Vec3};

/// A linear field f(i,j,k) = 0.5 + 0.25 i − 0.125 j + 0.0625 k on index box [-12, 19]³,
/// stored as OpenVDB would: leaves of 8³, values outside the box = background 0.
fn linear_grid(centre: VoxelCentre) -> ScalarGrid {
    let f = |i: i32, j: i32, k: i32| 0.5 + 0.25 * i as f32 - 0.125 * j as f32 + 0.0625 * k as f32;
    let mut data = SparseData {
        background: 0.0f32,
        leaf_origins: Vec::new(),
        leaf_values: Vec::new(),
        leaf_masks: Vec::new(),
        tiles: Vec::new(),
    };
    for bx in (-16..24).step_by(8) {
        for by in (-16..24).step_by(8) {
            for bz in (-16..24).step_by(8) {
                data.leaf_origins.push([bx, by, bz]);
                let mut mask = [0u64; 8];
                for n in 0..512 {
                    let (x, y, z) = (
                        bx + (n >> 6) as i32,
                        by + ((n >> 3) & 7) as i32,
                        bz + (n & 7) as i32,
                    );
                    let inside = [x, y, z].iter().all(|c| (-12..=19).contains(c));
                    data.leaf_values.push(if inside { f(x, y, z) } else { 0.0 });
                    if inside {
                        mask[n / 64] |= 1 << (n % 64);
                    }
                }
                data.leaf_masks.push(mask);
            }
        }
    }
    let transform = IndexTransform::uniform(0.1, DVec3::new(0.3, -0.2, 1.0));
    SparseGrid::from_sparse("linear", data, transform, centre)
}

fn field(u: Vec3) -> f32 {
    0.5 + 0.25 * u.x - 0.125 * u.y + 0.0625 * u.z
}

fn lcg(state: &mut u64) -> f32 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 40) as f32) / (1u64 << 24) as f32
}

#[test]
fn trilinear_is_exact_for_a_linear_field() {
    let g = linear_grid(VoxelCentre::OpenVdb);
    let mut s = 7u64;
    for _ in 0..20_000 {
        // Interior points: all 8 neighbours inside the box, across brick borders too.
        let u = Vec3::new(
            -12.0 + 31.0 * lcg(&mut s),
            -12.0 + 31.0 * lcg(&mut s),
            -12.0 + 31.0 * lcg(&mut s),
        );
        let got = g.trilinear_index(u);
        assert!(
            (got - field(u)).abs() < 2e-5,
            "at {u}: {got} vs {}",
            field(u)
        );
        // Through the world transform too.
        let p = g.transform().index_to_world_point(u);
        assert!((g.trilinear(p) - field(u)).abs() < 1e-4);
    }
}

#[test]
fn nearest_returns_the_voxel_values() {
    let g = linear_grid(VoxelCentre::OpenVdb);
    let mut s = 3u64;
    for _ in 0..5000 {
        let ijk = IVec3::new(
            -12 + (lcg(&mut s) * 32.0) as i32,
            -12 + (lcg(&mut s) * 32.0) as i32,
            -12 + (lcg(&mut s) * 32.0) as i32,
        );
        // Anywhere inside the voxel's cell [i − ½, i + ½) the nearest lookup gives its value.
        let jitter = Vec3::new(lcg(&mut s) - 0.5, lcg(&mut s) - 0.5, lcg(&mut s) - 0.5) * 0.98;
        let p = g.transform().index_to_world_point(ijk.as_vec3() + jitter);
        assert_eq!(g.nearest(p), g.value(ijk));
        assert!((g.value(ijk) - field(ijk.as_vec3())).abs() < 1e-6);
    }
    // Outside the active box: the background.
    assert_eq!(g.value(IVec3::new(40, 0, 0)), 0.0);
    assert_eq!(g.value(IVec3::new(-13, 0, 0)), 0.0);
}

#[test]
fn cycles_convention_shifts_by_half_a_voxel() {
    let a = linear_grid(VoxelCentre::OpenVdb);
    let b = linear_grid(VoxelCentre::Cycles);
    let mut s = 11u64;
    for _ in 0..5000 {
        let u = Vec3::new(
            -10.0 + 27.0 * lcg(&mut s),
            -10.0 + 27.0 * lcg(&mut s),
            -10.0 + 27.0 * lcg(&mut s),
        );
        let p = a.transform().index_to_world_point(u);
        // Cycles: density(p) = trilinear_OpenVDB(M⁻¹p − ½).
        let shifted = a.transform().index_to_world_point(u - Vec3::splat(0.5));
        assert!((b.trilinear(p) - a.trilinear(shifted)).abs() < 1e-4);
        assert!((b.trilinear(p) - field(u - Vec3::splat(0.5))).abs() < 1e-4);
    }
    // Bounds move by half a voxel (0.05 m) along every axis.
    let (a0, a1) = a.world_bounds().unwrap();
    let (b0, b1) = b.world_bounds().unwrap();
    assert!((b0 - a0 - DVec3::splat(0.05)).abs().max_element() < 1e-9);
    assert!((b1 - a1 - DVec3::splat(0.05)).abs().max_element() < 1e-9);
    // OpenVDB bounds of index box [-12, 19]: [-12.5, 19.5] voxels from the origin (0.3, -0.2, 1.0).
    assert!(
        (a0 - (DVec3::new(0.3, -0.2, 1.0) - DVec3::splat(1.25)))
            .abs()
            .max_element()
            < 1e-9
    );
    assert!(
        (a1 - (DVec3::new(0.3, -0.2, 1.0) + DVec3::splat(1.95)))
            .abs()
            .max_element()
            < 1e-9
    );
}

#[test]
fn memory_scales_with_active_voxels_not_the_bounding_box() {
    // Two 8³ bricks 4096 voxels apart: the dense box would be ~4096·8·8 voxels.
    let mut g = FloatGridSpec::fog("sparse", 0.1, [0.0; 3]);
    for n in 0..512i32 {
        let (x, y, z) = (n >> 6, (n >> 3) & 7, n & 7);
        g.voxels.push(([x, y, z], 1.0));
        g.voxels.push(([x + 4096, y, z], 2.0));
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sparse.vdb");
    fumee::vdb::write_float_grids(&path, &[g]).unwrap();
    let file = fumee::vdb::VdbFile::open(&path).unwrap();
    let grid =
        fumee::volume::load_scalar(&file, "sparse", VoxelCentre::OpenVdb, Default::default())
            .unwrap();
    let payload = 2 * 512 * 4;
    assert!(
        grid.memory_bytes() < 4 * payload,
        "memory {} bytes for {} bytes of values",
        grid.memory_bytes(),
        payload
    );
    assert_eq!(grid.value(IVec3::new(4096 + 3, 2, 1)), 2.0);
    assert_eq!(grid.value(IVec3::new(2048, 2, 1)), 0.0);
}

/// The active range and the count of active values at least a threshold are those of
/// the field over the active box [-12, 19]³ (bricks reduced in parallel): max at
/// (19, −12, 19) = 7.9375, min at (−12, 19, −12) = −5.625; the inactive zeros around the
/// box are not counted (a threshold of 0 counts the active voxels with f ≥ 0 only).
#[test]
fn active_range_and_counts_cover_the_active_voxels_only() {
    let g = linear_grid(VoxelCentre::OpenVdb);
    let (lo, hi) = g.active_range().expect("active voxels");
    assert_eq!((lo, hi), (-5.625, 7.9375));
    for threshold in [-6.0f32, 0.0, 3.3, 7.0, 8.0] {
        let mut expected = 0usize;
        for i in -12..=19 {
            for j in -12..=19 {
                for k in -12..=19 {
                    let f = 0.5 + 0.25 * i as f32 - 0.125 * j as f32 + 0.0625 * k as f32;
                    expected += usize::from(f >= threshold);
                }
            }
        }
        assert_eq!(
            g.count_active_at_least(threshold),
            expected,
            "threshold {threshold}"
        );
    }
}

/// `trilinear_index` is `Σ_d w_d · value(i + d)` over the 8 voxels around `u`, computed
/// with the same blends (so bit for bit), at random points and at points whose corners
/// straddle bricks (local coordinate 7), tiles, missing bricks (background) and the
/// grid's edge, with the brick table dense and hashed (a far brick makes the box sparse).
#[test]
fn trilinear_is_the_blend_of_the_eight_voxel_values() {
    for far in [false, true] {
        let mut state = 7u64;
        let mut data = SparseData {
            background: 0.25f32,
            leaf_origins: Vec::new(),
            leaf_values: Vec::new(),
            leaf_masks: Vec::new(),
            tiles: vec![([24, 0, 0], 8, 3.0)],
        };
        let mut origins: Vec<[i32; 3]> = Vec::new();
        for bx in 0..3 {
            for by in 0..3 {
                for bz in 0..3 {
                    if (bx + 2 * by + bz) % 5 != 3 {
                        origins.push([8 * bx, 8 * by, 8 * bz]);
                    }
                }
            }
        }
        if far {
            origins.push([8000, 8000, 0]);
        }
        for o in origins {
            data.leaf_origins.push(o);
            data.leaf_masks.push([u64::MAX; 8]);
            for _ in 0..512 {
                data.leaf_values.push(lcg(&mut state) * 4.0 - 1.0);
            }
        }
        let g = SparseGrid::from_sparse(
            "d",
            data,
            IndexTransform::uniform(1.0, DVec3::ZERO),
            VoxelCentre::OpenVdb,
        );
        let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
        for n in 0..20_000 {
            let mut u = Vec3::new(
                lcg(&mut state) * 36.0 - 2.0,
                lcg(&mut state) * 28.0 - 2.0,
                lcg(&mut state) * 28.0 - 2.0,
            );
            if n % 3 == 0 {
                // Corners on both sides of a brick face along a random axis.
                let a = n / 3 % 3;
                u[a] = 8.0 * (u[a] / 8.0).floor() + 7.0 + lcg(&mut state);
            }
            let i = u.floor().as_ivec3();
            let f = u - u.floor();
            let v = |dx: i32, dy: i32, dz: i32| g.value(i + IVec3::new(dx, dy, dz));
            let want = lerp(
                lerp(
                    lerp(v(0, 0, 0), v(0, 0, 1), f.z),
                    lerp(v(0, 1, 0), v(0, 1, 1), f.z),
                    f.y,
                ),
                lerp(
                    lerp(v(1, 0, 0), v(1, 0, 1), f.z),
                    lerp(v(1, 1, 0), v(1, 1, 1), f.z),
                    f.y,
                ),
                f.x,
            );
            let got = g.trilinear_index(u);
            assert!(
                got.to_bits() == want.to_bits(),
                "far={far}, u={u}: {got} vs {want}"
            );
        }
    }
}
