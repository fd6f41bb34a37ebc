//! Writing grids with known values and transforms, then reading them back.
#![allow(clippy::needless_range_loop)] // matrices are compared entry by entry

mod common;

use fumee::vdb::{FloatGridSpec, GridClass, GridTransform, VdbFile, write_float_grids};
use fumee::volume::{self, NonFinitePolicy, VoxelCentre};
use std::collections::HashMap;

/// Row-vector matrix: uniform scale s, rotation Rz(az)·Rx(ax) (applied as rows), translation t.
fn rotated(s: f64, az: f64, ax: f64, t: [f64; 3]) -> [[f64; 4]; 4] {
    let (cz, sz) = (az.cos(), az.sin());
    let (cx, sx) = (ax.cos(), ax.sin());
    // Row-vector form: v·Rz·Rx.
    let rz = [[cz, sz, 0.0], [-sz, cz, 0.0], [0.0, 0.0, 1.0]];
    let rx = [[1.0, 0.0, 0.0], [0.0, cx, sx], [0.0, -sx, cx]];
    let mut m = [[0.0; 4]; 4];
    for r in 0..3 {
        for c in 0..3 {
            m[r][c] = s * (0..3).map(|k| rz[r][k] * rx[k][c]).sum::<f64>();
        }
    }
    m[3] = [t[0], t[1], t[2], 1.0];
    m
}

fn spec(name: &str, m: [[f64; 4]; 4], voxels: Vec<([i32; 3], f32)>) -> FloatGridSpec {
    FloatGridSpec {
        name: name.into(),
        grid_class: GridClass::FogVolume,
        background: 0.0,
        index_to_world: m,
        save_as_half: false,
        voxels,
        boxes: Vec::new(),
    }
}

/// A deterministic pseudo-random field over a scattered set of voxels, some negative indices.
fn scattered_voxels(n: usize, seed: u64) -> Vec<([i32; 3], f32)> {
    let mut state = seed;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as u32
    };
    let mut seen = HashMap::new();
    while seen.len() < n {
        let ijk = [
            (next() % 200) as i32 - 100,
            (next() % 60) as i32 - 20,
            (next() % 90) as i32 - 45,
        ];
        let v = (next() % 100_000) as f32 / 1000.0 + 0.001;
        seen.insert(ijk, v);
    }
    seen.into_iter().collect()
}

#[test]
fn values_and_matrices_survive_a_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("round.vdb");
    let translated = FloatGridSpec::fog("translated", 0.1, [1.5, -2.0, 0.25]).index_to_world;
    let rot = rotated(
        0.05,
        30f64.to_radians(),
        45f64.to_radians(),
        [1.0, 2.0, 3.0],
    );
    let aniso = [
        [0.1, 0.0, 0.0, 0.0],
        [0.0, 0.05, 0.0, 0.0],
        [0.0, 0.0, 0.2, 0.0],
        [-0.5, 0.25, 0.0, 1.0],
    ];
    let grids = vec![
        spec("translated", translated, scattered_voxels(3000, 1)),
        spec("rotated", rot, scattered_voxels(2000, 2)),
        spec("anisotropic", aniso, scattered_voxels(1000, 3)),
    ];
    write_float_grids(&path, &grids).unwrap();

    let file = VdbFile::open(&path).unwrap();
    assert_eq!(file.grids().len(), 3);
    for g in &grids {
        let d = file.find_grid(&g.name).unwrap();
        match &d.transform {
            GridTransform::Affine { index_to_world } => {
                for r in 0..4 {
                    for c in 0..4 {
                        assert!(
                            (index_to_world[r][c] - g.index_to_world[r][c]).abs() < 1e-12,
                            "{}: matrix [{r}][{c}] {} != {}",
                            g.name,
                            index_to_world[r][c],
                            g.index_to_world[r][c]
                        );
                    }
                }
            }
            other => panic!("{}: transform {other:?}", g.name),
        }
        let grid = volume::load_scalar(
            &file,
            &g.name,
            VoxelCentre::OpenVdb,
            NonFinitePolicy::Refuse,
        )
        .unwrap();
        assert_eq!(grid.active_voxels(), g.voxels.len() as u64, "{}", g.name);
        // The open's check counts the leaves the reader then decodes: the distinct 8³
        // bricks holding the written voxels.
        let bricks: std::collections::HashSet<[i32; 3]> = (g.voxels.iter())
            .map(|(ijk, _)| ijk.map(|c| c.div_euclid(8)))
            .collect();
        assert_eq!(d.leaf_count, Some(bricks.len() as u64), "{}", g.name);
        assert_eq!(grid.brick_count(), bricks.len(), "{}", g.name);
        let mut read = HashMap::new();
        grid.for_each_active(|ijk, edge, v| {
            assert_eq!(edge, 1);
            read.insert(ijk.to_array(), v);
        });
        for (ijk, v) in &g.voxels {
            assert_eq!(read.get(ijk), Some(v), "{} at {ijk:?}", g.name);
            assert_eq!(grid.value(glam::IVec3::from_array(*ijk)), *v);
        }
        // The world position of a voxel follows the matrix: p = [i j k 1]·M.
        let (ijk, _) = g.voxels[0];
        let m = &g.index_to_world;
        let expect: Vec<f64> = (0..3)
            .map(|c| {
                ijk[0] as f64 * m[0][c]
                    + ijk[1] as f64 * m[1][c]
                    + ijk[2] as f64 * m[2][c]
                    + m[3][c]
            })
            .collect();
        let got = grid
            .transform()
            .index_to_world()
            .transform_point3(glam::IVec3::from_array(ijk).as_dvec3());
        for c in 0..3 {
            assert!((got[c] - expect[c]).abs() < 1e-9);
        }
    }
}

#[test]
fn half_precision_and_tiles_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("half.vdb");
    let mut g = FloatGridSpec::fog("density", 0.1, [0.0; 3]);
    g.save_as_half = true;
    g.voxels = (0..8)
        .map(|i| ([i, 0, 0], 0.1 + i as f32 * 0.3331))
        .collect();
    let mut tiles = FloatGridSpec::fog("tiles", 0.1, [0.0; 3]);
    tiles.boxes.push(([0, 0, 0], [15, 15, 15], 2.5));
    write_float_grids(&path, &[g.clone(), tiles]).unwrap();
    let file = VdbFile::open(&path).unwrap();
    assert!(file.find_grid("density").unwrap().saved_as_half);
    let grid = volume::load_scalar(
        &file,
        "density",
        VoxelCentre::OpenVdb,
        NonFinitePolicy::Refuse,
    )
    .unwrap();
    for (ijk, v) in &g.voxels {
        let got = grid.value(glam::IVec3::from_array(*ijk));
        // IEEE half has an 11-bit significand: relative error ≤ 2^-11.
        assert!((got - v).abs() <= v.abs() * 2f32.powi(-11), "{got} vs {v}");
    }
    let t = volume::load_scalar(
        &file,
        "tiles",
        VoxelCentre::OpenVdb,
        NonFinitePolicy::Refuse,
    )
    .unwrap();
    assert_eq!(t.active_voxels(), 16 * 16 * 16);
    assert_eq!(
        t.brick_count(),
        0,
        "an aligned 16³ box is stored as tiles only"
    );
    assert_eq!(t.tiles().len(), 8);
    assert_eq!(t.value(glam::IVec3::new(15, 3, 9)), 2.5);
    assert_eq!(t.value(glam::IVec3::new(16, 3, 9)), 0.0);
    assert_eq!(
        t.active_index_bounds(),
        Some((glam::IVec3::ZERO, glam::IVec3::splat(15)))
    );
}

#[test]
fn written_file_is_atomic_and_replaces_the_old_one() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.vdb");
    std::fs::write(&path, b"old").unwrap();
    write_float_grids(&path, &[FloatGridSpec::fog("density", 0.1, [0.0; 3])]).unwrap();
    assert!(VdbFile::open(&path).is_ok());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(leftovers.len(), 1, "no temporary file is left behind");
    // A non-affine matrix is refused and the existing file is left untouched.
    let mut bad = FloatGridSpec::fog("density", 0.1, [0.0; 3]);
    bad.index_to_world[0][3] = 0.5;
    let before = std::fs::read(&path).unwrap();
    assert!(write_float_grids(&path, &[bad]).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), before);
}

#[test]
fn the_bundled_samples_regenerate_identically() {
    let dir = tempfile::tempdir().unwrap();
    fumee::samples::write_samples(dir.path()).unwrap();
    for (name, _) in fumee::samples::sample_files() {
        let fresh = VdbFile::open(dir.path().join(name)).unwrap();
        let shipped = VdbFile::open(common::volumes().join(name)).unwrap();
        for d in fresh.grids() {
            let a = volume::load_scalar(
                &fresh,
                &d.name,
                VoxelCentre::OpenVdb,
                NonFinitePolicy::Refuse,
            )
            .unwrap();
            let b = volume::load_scalar(
                &shipped,
                &d.name,
                VoxelCentre::OpenVdb,
                NonFinitePolicy::Refuse,
            )
            .unwrap();
            assert_eq!(
                a.active_voxels(),
                b.active_voxels(),
                "{name}: regenerate with `fumee samples volumes`"
            );
            let mut diff = 0usize;
            a.for_each_active(|ijk, _, v| {
                if b.value(ijk) != v {
                    diff += 1;
                }
            });
            assert_eq!(
                diff, 0,
                "{name}: volumes/ differs from `fumee samples` output"
            );
        }
    }
}
