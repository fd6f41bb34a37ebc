//! Every analytic file of shared/data/analytic matches its manifest.json, and the
#![allow(clippy::needless_range_loop)] // matrices are compared entry by entry
//! Mantaflow frames match what OpenVDB's own `vdb_print -l` reports.

mod common;

use fumee::vdb::{GridClass, GridTransform, ValueType, VdbFile};
use fumee::volume::{self, NonFinitePolicy, NonFiniteReport, VoxelCentre};
use glam::IVec3;
use serde_json::Value;

fn class_name(c: GridClass) -> &'static str {
    match c {
        GridClass::FogVolume => "fog volume",
        GridClass::LevelSet => "level set",
        GridClass::Staggered => "staggered",
        GridClass::Unknown => "unknown",
    }
}

#[test]
fn analytic_files_match_the_manifest() {
    let Some(shared) = common::shared() else {
        return;
    };
    let dir = shared.join("data/analytic");
    // Python's json writes ±Infinity, which is not JSON: make them strings first.
    let text = std::fs::read_to_string(dir.join("manifest.json"))
        .unwrap()
        .replace("-Infinity", "\"-inf\"")
        .replace("Infinity", "\"inf\"");
    let manifest: Value = serde_json::from_str(&text).unwrap();
    let mut checked = 0;
    for (file_name, entry) in manifest.as_object().unwrap() {
        let file = VdbFile::open(dir.join(file_name)).unwrap_or_else(|e| panic!("{e}"));
        let grids = entry["grids"].as_array().unwrap();
        assert_eq!(file.grids().len(), grids.len(), "{file_name}: grid count");
        for g in grids {
            let name = g["name"].as_str().unwrap();
            let d = file.find_grid(name).unwrap();
            let what = format!("{file_name}:{name}");
            assert_eq!(
                class_name(d.grid_class),
                g["class"].as_str().unwrap(),
                "{what} class"
            );
            assert_eq!(d.saved_as_half, g["half"].as_bool().unwrap(), "{what} half");
            let active = g["active_voxels"].as_u64().unwrap();
            let leaf_voxels = g["leaf_voxels"].as_u64().unwrap();
            if d.value_type == ValueType::Vec3f {
                let v =
                    volume::load_vec3(&file, name, VoxelCentre::OpenVdb, NonFinitePolicy::Refuse)
                        .unwrap();
                assert_eq!(v.active_voxels(), active, "{what} active voxels");
                checked += 1;
                continue;
            }
            assert_eq!(g["type"].as_str().unwrap(), "float", "{what}");
            let grid =
                volume::load_scalar(&file, name, VoxelCentre::OpenVdb, NonFinitePolicy::Keep)
                    .unwrap();
            assert_eq!(grid.active_voxels(), active, "{what} active voxels");
            let mut in_leaves = 0u64;
            grid.for_each_active(|_, edge, _| {
                if edge == 1 {
                    in_leaves += 1
                }
            });
            assert_eq!(
                in_leaves, leaf_voxels,
                "{what} voxels in leaves (the rest are tiles)"
            );
            assert!(
                (grid.background() as f64 - g["background"].as_f64().unwrap()).abs() < 1e-7,
                "{what} background"
            );
            match &g["bbox_index"] {
                Value::Null => assert_eq!(grid.active_index_bounds(), None, "{what}"),
                b => {
                    let corner = |i: usize| {
                        let a = b[i].as_array().unwrap();
                        IVec3::new(
                            a[0].as_i64().unwrap() as i32,
                            a[1].as_i64().unwrap() as i32,
                            a[2].as_i64().unwrap() as i32,
                        )
                    };
                    assert_eq!(
                        grid.active_index_bounds(),
                        Some((corner(0), corner(1))),
                        "{what} bbox"
                    );
                }
            }
            if let (Some(lo), Some(hi)) = (
                g.get("min").and_then(Value::as_f64),
                g.get("max").and_then(Value::as_f64),
            ) {
                let (a, b) = grid.active_range().unwrap();
                assert!(
                    (a as f64 - lo).abs() <= 1e-6 * lo.abs().max(1.0),
                    "{what} min {a} vs {lo}"
                );
                assert!(
                    (b as f64 - hi).abs() <= 1e-6 * hi.abs().max(1.0),
                    "{what} max {b} vs {hi}"
                );
            }
            if file_name == "nan_inf.vdb" {
                let r = NonFiniteReport::of(&grid);
                assert_eq!((r.nan, r.pos_inf, r.neg_inf), (1, 1, 1));
                let e = &entry["expect"];
                let ijk = |k: &str| {
                    let a = e[k].as_array().unwrap();
                    [0, 1, 2].map(|i| a[i].as_i64().unwrap() as i32)
                };
                assert_eq!(r.first_nan, Some(ijk("nan_ijk")));
                assert_eq!(r.first_pos_inf, Some(ijk("posinf_ijk")));
                assert_eq!(r.first_neg_inf, Some(ijk("neginf_ijk")));
                assert_eq!(grid.value(IVec3::from_array(ijk("negative_ijk"))), -1.0);
                assert_eq!(grid.value(IVec3::from_array(ijk("huge_ijk"))), 1e30);
            }
            if file_name == "rotated_translated.vdb" {
                let GridTransform::Affine { index_to_world } = &d.transform else {
                    panic!()
                };
                let m = entry["expect"]["index_to_world_4x4_row_major"]
                    .as_array()
                    .unwrap();
                for r in 0..4 {
                    for c in 0..4 {
                        assert!((index_to_world[r][c] - m[r][c].as_f64().unwrap()).abs() < 1e-12);
                    }
                }
                let w = grid
                    .transform()
                    .index_to_world()
                    .transform_point3(glam::DVec3::new(19.0, 9.0, 3.0));
                let e = entry["expect"]["world_of_ijk_19_9_3"].as_array().unwrap();
                for c in 0..3 {
                    assert!((w[c] - e[c].as_f64().unwrap()).abs() < 1e-9);
                }
            }
            if file_name == "box_constant.vdb" {
                let (lo, hi) = grid.world_bounds().unwrap();
                let e = entry["expect"]["world_extent_box_filter"]
                    .as_array()
                    .unwrap();
                assert!(
                    (lo.x - e[0].as_f64().unwrap()).abs() < 1e-12
                        && (hi.x - e[1].as_f64().unwrap()).abs() < 1e-12
                );
            }
            if file_name == "box_tiles.vdb" {
                // Tiles-only: a reader that walks leaves sees nothing; lookups must see 1.0.
                assert_eq!(grid.brick_count(), 0);
                assert_eq!(grid.value(IVec3::new(33, 7, 60)), 1.0);
                assert_eq!(grid.trilinear_index(glam::Vec3::new(20.3, 40.7, 1.5)), 1.0);
            }
            checked += 1;
        }
    }
    assert!(checked >= 16, "checked {checked} grids");
}

/// Names, types, active voxel counts, tiles and index bounds as printed by
/// `vdb_print -l volumes/fluid_data_0039.vdb` and `..._0040.vdb` (OpenVDB 10.0.1).
/// (grid, type, active voxels, active tiles, bbox min, bbox max).
type PrintedGrid = (&'static str, ValueType, u64, u64, [i32; 3], [i32; 3]);
const VDB_PRINT: &[(&str, &[PrintedGrid])] = &[
    (
        "fluid_data_0039.vdb",
        &[
            (
                "color_b",
                ValueType::Float,
                21_146,
                0,
                [1, 8, 1],
                [30, 39, 46],
            ),
            (
                "color_g",
                ValueType::Float,
                21_185,
                0,
                [1, 8, 1],
                [30, 39, 46],
            ),
            (
                "color_r",
                ValueType::Float,
                21_251,
                0,
                [1, 8, 1],
                [30, 39, 46],
            ),
            (
                "density",
                ValueType::Float,
                22_421,
                0,
                [1, 8, 1],
                [31, 39, 46],
            ),
            (
                "flame",
                ValueType::Float,
                2_549,
                0,
                [9, 16, 1],
                [23, 30, 38],
            ),
            (
                "shadow",
                ValueType::Float,
                147_456,
                288,
                [0, 0, 0],
                [63, 47, 47],
            ),
            (
                "temperature",
                ValueType::Float,
                22_233,
                0,
                [1, 8, 1],
                [31, 39, 46],
            ),
            (
                "velocity",
                ValueType::Vec3f,
                22_421,
                0,
                [1, 8, 1],
                [31, 39, 46],
            ),
        ],
    ),
    (
        "fluid_data_0040.vdb",
        &[
            (
                "color_b",
                ValueType::Float,
                22_026,
                0,
                [1, 8, 1],
                [31, 39, 46],
            ),
            (
                "color_g",
                ValueType::Float,
                22_092,
                0,
                [1, 8, 1],
                [31, 39, 46],
            ),
            (
                "color_r",
                ValueType::Float,
                22_140,
                0,
                [1, 8, 1],
                [31, 39, 46],
            ),
            (
                "density",
                ValueType::Float,
                23_334,
                0,
                [1, 8, 1],
                [31, 39, 46],
            ),
            (
                "flame",
                ValueType::Float,
                2_526,
                0,
                [8, 17, 1],
                [23, 30, 32],
            ),
            (
                "shadow",
                ValueType::Float,
                147_456,
                288,
                [0, 0, 0],
                [63, 47, 47],
            ),
            (
                "temperature",
                ValueType::Float,
                23_142,
                0,
                [1, 8, 1],
                [31, 39, 46],
            ),
            (
                "velocity",
                ValueType::Vec3f,
                23_334,
                0,
                [1, 8, 1],
                [31, 39, 46],
            ),
        ],
    ),
];

#[test]
fn mantaflow_frames_match_vdb_print() {
    for (file_name, grids) in VDB_PRINT {
        let file = VdbFile::open(common::volumes().join(file_name)).unwrap();
        assert_eq!(file.version().0, 224);
        assert_eq!(file.grids().len(), grids.len());
        for (name, ty, active, tiles, lo, hi) in grids.iter() {
            let d = file.find_grid(name).unwrap();
            assert_eq!(d.value_type, *ty, "{file_name}:{name}");
            assert!(d.saved_as_half, "{file_name}:{name} is half on disk");
            let (count, ntiles, bounds) = if *ty == ValueType::Vec3f {
                assert_eq!(d.grid_class, GridClass::Staggered);
                let g =
                    volume::load_vec3(&file, name, VoxelCentre::OpenVdb, NonFinitePolicy::Refuse)
                        .unwrap();
                (g.active_voxels(), g.tiles().len(), g.active_index_bounds())
            } else {
                let g =
                    volume::load_scalar(&file, name, VoxelCentre::OpenVdb, NonFinitePolicy::Refuse)
                        .unwrap();
                if *name == "shadow" {
                    assert_eq!(
                        g.active_range(),
                        Some((-1.0, -1.0)),
                        "shadow is constant -1"
                    );
                }
                (g.active_voxels(), g.tiles().len(), g.active_index_bounds())
            };
            assert_eq!(count, *active, "{file_name}:{name} active voxels");
            assert_eq!(ntiles as u64, *tiles, "{file_name}:{name} tiles");
            assert_eq!(
                bounds,
                Some((IVec3::from_array(*lo), IVec3::from_array(*hi))),
                "{file_name}:{name}"
            );
        }
        // Transform: diag(0.0625) with no translation.
        let GridTransform::Affine { index_to_world } =
            &file.find_grid("density").unwrap().transform
        else {
            panic!()
        };
        assert_eq!(index_to_world[0][0], 0.0625);
        assert_eq!(index_to_world[3], [0.0, 0.0, 0.0, 1.0]);
    }
}

#[test]
fn public_files_load_or_fail_clearly() {
    let Some(shared) = common::shared() else {
        return;
    };
    let dir = shared.join("vdb_public");
    // Duplicate names: three grids named density, reachable as density, density[1], density[2].
    let f = VdbFile::open(dir.join("arnold-usd/grids.vdb")).unwrap();
    let counts: Vec<u64> = ["density", "density[1]", "density[2]"]
        .iter()
        .map(|n| {
            volume::load_scalar(&f, n, VoxelCentre::OpenVdb, NonFinitePolicy::Refuse)
                .unwrap()
                .active_voxels()
        })
        .collect();
    let mut sorted = counts.clone();
    sorted.sort();
    assert_eq!(sorted, vec![491, 803, 2222]);
    // Old format 222 with half floats (Houdini, OpenVDB 1.1).
    let f = VdbFile::open(dir.join("gaffer/smoke.vdb")).unwrap();
    assert_eq!(f.version().0, 222);
    let g =
        volume::load_scalar(&f, "density", VoxelCentre::OpenVdb, NonFinitePolicy::Refuse).unwrap();
    assert_eq!(g.active_voxels(), 1_049_275);
    // Points grids are listed but refused as scalars with a type error naming the file.
    let f = VdbFile::open(dir.join("gaffer/points.vdb")).unwrap();
    let e = volume::load_scalar(&f, "points", VoxelCentre::OpenVdb, NonFinitePolicy::Refuse)
        .unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("points.vdb") && msg.contains("points") && msg.contains("scalar"),
        "{msg}"
    );
    // Empty first frame of a sequence: loads, with no active voxels.
    let f = VdbFile::open(dir.join("openusd/smoke_000001.vdb")).unwrap();
    let g =
        volume::load_scalar(&f, "density", VoxelCentre::OpenVdb, NonFinitePolicy::Refuse).unwrap();
    assert_eq!(g.active_voxels(), 0);
    assert_eq!(g.world_bounds(), None);
}
