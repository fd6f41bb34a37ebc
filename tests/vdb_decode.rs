//! fumee's own decoder of OpenVDB leaf buffers (parallel, straight from the file)
//! gives bit for bit what OpenVDB's `io::File::readGrid` gives: the same leaves in the
//! same order with the same masks and the same 512 stored values each (inactive ones
//! included), the same active tiles and background, on every bundled and shared file
//! (float, half, double, vec3, tiles, instanced and odd-layout grids); and the grid built
//! from it does not depend on the number of threads that decoded it.

mod common;

use fumee::vdb::{SparseData, VdbFile};
use fumee::volume::{NonFinitePolicy, VoxelCentre, load_scalar};
use std::path::PathBuf;

fn files() -> Vec<PathBuf> {
    let mut dirs = vec![common::volumes()];
    if let Some(s) = common::shared() {
        dirs.push(s.join("data/analytic"));
        dirs.push(s.join("data/mantaflow_corridor"));
        if let Ok(rd) = std::fs::read_dir(s.join("vdb_public")) {
            dirs.extend(
                rd.filter_map(|e| e.ok())
                    .map(|e| e.path())
                    .filter(|p| p.is_dir()),
            );
        }
    }
    let mut out = Vec::new();
    for d in dirs {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        let mut v: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "vdb"))
            .collect();
        v.sort();
        out.extend(v);
    }
    out
}

/// Tiles as a sorted list of bit patterns, so that their order does not matter.
fn tile_bits(tiles: &[([i32; 3], i32, [f32; 3])]) -> Vec<([i32; 3], i32, [u32; 3])> {
    let mut t: Vec<_> = tiles
        .iter()
        .map(|(o, s, v)| (*o, *s, v.map(f32::to_bits)))
        .collect();
    t.sort();
    t
}

fn compare(what: &str, ours: &SparseData<[f32; 3]>, reference: &SparseData<[f32; 3]>) {
    assert_eq!(
        ours.background.map(f32::to_bits),
        reference.background.map(f32::to_bits),
        "{what}: background"
    );
    assert_eq!(
        ours.leaf_origins, reference.leaf_origins,
        "{what}: leaf origins"
    );
    assert_eq!(ours.leaf_masks, reference.leaf_masks, "{what}: leaf masks");
    assert_eq!(
        ours.leaf_values.len(),
        reference.leaf_values.len(),
        "{what}"
    );
    for (n, (a, b)) in ours
        .leaf_values
        .iter()
        .zip(&reference.leaf_values)
        .enumerate()
    {
        assert_eq!(
            a.map(f32::to_bits),
            b.map(f32::to_bits),
            "{what}: leaf {} voxel {}: {a:?} against OpenVDB's {b:?}",
            n / 512,
            n % 512
        );
    }
    assert_eq!(
        tile_bits(&ours.tiles),
        tile_bits(&reference.tiles),
        "{what}: tiles"
    );
}

#[test]
fn decoder_matches_openvdb_bit_for_bit_on_every_file() {
    let files = files();
    assert!(files.len() >= 5, "{} files", files.len());
    let (mut grids, mut leaves, mut tiles) = (0usize, 0usize, 0usize);
    for path in &files {
        let Ok(file) = VdbFile::open(path) else {
            continue; // a file fumee refuses is covered by the corrupt-file tests
        };
        for d in file.grids() {
            let what = format!("{} {}", path.display(), d.unique_name);
            let ours = if d.value_type.is_scalar() {
                file.read_scalar_grid(&d.unique_name).map(|s| SparseData {
                    background: [s.background, 0.0, 0.0],
                    leaf_origins: s.leaf_origins,
                    leaf_values: s.leaf_values.into_iter().map(|v| [v, 0.0, 0.0]).collect(),
                    leaf_masks: s.leaf_masks,
                    tiles: s
                        .tiles
                        .into_iter()
                        .map(|(o, n, v)| (o, n, [v, 0.0, 0.0]))
                        .collect(),
                })
            } else if d.value_type.is_vec3() {
                file.read_vec3_grid(&d.unique_name)
            } else {
                continue;
            };
            let reference = file.read_grid_openvdb(&d.unique_name).map(|(s, _)| s);
            match (ours, reference) {
                (Ok(a), Ok(b)) => {
                    compare(&what, &a, &b);
                    grids += 1;
                    leaves += a.leaf_origins.len();
                    tiles += a.tiles.len();
                }
                (Err(a), Err(_)) => eprintln!("{what}: both readers refuse it: {a}"),
                (a, b) => panic!(
                    "{what}: fumee {:?}, OpenVDB {:?}",
                    a.err().map(|e| e.to_string()),
                    b.err().map(|e| e.to_string())
                ),
            }
        }
    }
    eprintln!("{grids} grids, {leaves} leaves, {tiles} tiles identical");
    assert!(
        grids >= 20 && leaves > 1000 && tiles > 0,
        "{grids} {leaves} {tiles}"
    );
}

#[test]
fn grid_does_not_depend_on_the_decoding_threads() {
    let path = common::volumes().join("fluid_data_0040.vdb");
    let load = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let file = VdbFile::open(&path).unwrap();
                load_scalar(
                    &file,
                    "density",
                    VoxelCentre::OpenVdb,
                    NonFinitePolicy::Refuse,
                )
                .unwrap()
            })
    };
    let one = load(1);
    let three = load(3);
    assert_eq!(one.brick_count(), three.brick_count());
    assert!(one.brick_count() > 64, "{} bricks", one.brick_count());
    for b in 0..one.brick_count() {
        assert_eq!(one.brick_origin(b), three.brick_origin(b));
        assert_eq!(one.brick_mask(b), three.brick_mask(b));
        let (a, c) = (one.brick_values(b), three.brick_values(b));
        assert!(a.iter().zip(c).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    assert_eq!(one.active_voxels(), three.active_voxels());
    assert_eq!(one.active_index_bounds(), three.active_index_bounds());
}
