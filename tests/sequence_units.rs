//! Unit-level tests of the sequence machinery: patterns, frame ranges and shards,
//! camera curves, the frame → step mapping, and blending two time steps.

mod common;

use fumee::sequence::path::{CameraKey, CameraPath, catmull_rom, linear};
use fumee::sequence::pattern::{Pattern, glob_match, last_number};
use fumee::sequence::shard::{Shard, frame_list, parse_frames};
use fumee::sequence::{TimeMap, steps_for};
use fumee::vdb::VdbFile;
use fumee::volume::{NonFinitePolicy, VoxelCentre, blend, load_scalar};
use glam::{IVec3, Vec3};
use std::path::PathBuf;

#[test]
fn hash_printf_and_glob_patterns_parse() {
    let p = Pattern::parse("data/fluid_data_####.vdb").unwrap();
    assert_eq!(
        p.path_for(7),
        Some(PathBuf::from("data/fluid_data_0007.vdb"))
    );
    assert_eq!(
        p.path_for(12345),
        Some(PathBuf::from("data/fluid_data_12345.vdb"))
    );
    assert_eq!(p.number_of("fluid_data_0040.vdb"), Some(40));
    assert_eq!(p.number_of("fluid_data_00x0.vdb"), None);
    assert_eq!(p.number_of("other_0040.vdb"), None);
    let q = Pattern::parse("data/fluid_data_%04d.vdb").unwrap();
    assert_eq!(p, q, "#### and %04d are the same pattern");
    let d = Pattern::parse("s_%d.vdb").unwrap();
    assert_eq!(d.path_for(7), Some(PathBuf::from("s_7.vdb")));
    let g = Pattern::parse("data/fluid_*.vdb").unwrap();
    assert!(matches!(g, Pattern::Glob { .. }));
    assert_eq!(g.number_of("fluid_data_0012.vdb"), Some(12));
    assert_eq!(g.number_of("fluid_data_0012.exr"), None);
    assert!(glob_match("a?c*.vdb", "abc_1.vdb"));
    assert!(!glob_match("a?c*.vdb", "ac_1.vdb"));
    assert!(glob_match("*", ""));
    assert_eq!(last_number("v2_step_0031.vdb"), Some(31));
    assert_eq!(last_number("none.vdb"), None);
    assert!(!Pattern::parse("plain.vdb").unwrap().is_series());
}

#[test]
fn bad_patterns_are_refused_with_the_reason() {
    for (text, needle) in [
        ("a_##_##.vdb", "more than one run"),
        ("a_%04d_%d.vdb", "more than one '%'"),
        ("a_%x.vdb", "%d or %04d"),
        ("a_%4d.vdb", "%d or %04d"),
        ("a_##*.vdb", "mixes"),
        ("d_##/a.vdb", "only allowed in the file name"),
        ("a_[0-9].vdb", "not supported"),
    ] {
        let e = Pattern::parse(text).unwrap_err().to_string();
        assert!(e.contains(needle), "{text}: {e}");
        assert!(e.contains(text), "names the pattern: {e}");
    }
}

#[test]
fn scanning_finds_numbered_files_and_refuses_duplicates() {
    let dir = tempfile::tempdir().unwrap();
    for n in [
        "f_0001.vdb",
        "f_0003.vdb",
        "g_0002.vdb",
        ".f_0002.vdb.tmp1.0",
    ] {
        std::fs::write(dir.path().join(n), b"x").unwrap();
    }
    let p = Pattern::parse(dir.path().join("f_####.vdb").to_str().unwrap()).unwrap();
    let found = p.scan("f").unwrap();
    assert_eq!(found.keys().copied().collect::<Vec<_>>(), vec![1, 3]);
    let g = Pattern::parse(dir.path().join("*_00*.vdb").to_str().unwrap()).unwrap();
    assert_eq!(g.scan("g").unwrap().len(), 3);
    std::fs::write(dir.path().join("f_1.vdb"), b"x").unwrap();
    let e = p.scan("f").unwrap_err().to_string();
    assert!(e.contains("two files have number 1"), "{e}");
}

#[test]
fn every_frame_is_rendered_exactly_once_across_shards() {
    for (first, last, step) in [(0, 0, 1), (1, 40, 1), (3, 97, 2), (10, 11, 5), (0, 1000, 7)] {
        let frames = frame_list(first, last, step).unwrap();
        assert_eq!(frames[0], first);
        assert!(frames.iter().all(|f| (f - first) % step == 0 && *f <= last));
        for n in 1..=frames.len() as u64 + 3 {
            let mut seen = Vec::new();
            let mut sizes = Vec::new();
            for i in 0..n {
                let s = Shard::parse(&format!("{i}/{n}")).unwrap().select(&frames);
                sizes.push(s.len());
                seen.extend(s);
            }
            seen.sort();
            assert_eq!(seen, frames, "{first}-{last} step {step}, {n} shards");
            let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
            assert!(hi - lo <= 1, "balanced: {sizes:?}");
        }
    }
}

#[test]
fn bad_ranges_and_shards_are_refused() {
    assert!(frame_list(5, 4, 1).unwrap_err().contains("empty"));
    assert!(frame_list(1, 4, 0).unwrap_err().contains("step"));
    assert!(frame_list(-1, 4, 1).unwrap_err().contains("non-negative"));
    assert!(
        frame_list(0, i64::MAX / 2, 1)
            .unwrap_err()
            .contains("more than")
    );
    assert_eq!(parse_frames("3-9").unwrap(), (3, 9));
    assert_eq!(parse_frames("7").unwrap(), (7, 7));
    assert!(parse_frames("9-3").unwrap_err().contains("empty"));
    assert!(parse_frames("a-b").unwrap_err().contains("--frames"));
    assert!(Shard::parse("4/4").unwrap_err().contains("--array=0-3"));
    assert!(Shard::parse("0/0").unwrap_err().contains("count"));
    assert!(Shard::parse("1-4").unwrap_err().contains("i/n"));
    assert_eq!(Shard::parse("2/5").unwrap(), Shard { index: 2, count: 5 });
}

#[test]
fn catmull_rom_passes_through_keys_and_is_smooth() {
    let times = [0.0, 3.0, 4.0, 10.0];
    let pts = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 2.0, 0.5),
        Vec3::new(3.0, -1.0, 2.0),
        Vec3::new(4.0, 4.0, 4.0),
    ];
    for (t, p) in times.iter().zip(&pts) {
        assert_eq!(catmull_rom(&times, &pts, *t), *p, "at key {t}");
    }
    // Held outside the keys.
    assert_eq!(catmull_rom(&times, &pts, -5.0), pts[0]);
    assert_eq!(catmull_rom(&times, &pts, 50.0), pts[3]);
    // Continuous velocity at the inner keys (finite differences from both sides).
    for &t in &times[1..3] {
        let h = 1e-3;
        let left = (catmull_rom(&times, &pts, t) - catmull_rom(&times, &pts, t - h)) / h as f32;
        let right = (catmull_rom(&times, &pts, t + h) - catmull_rom(&times, &pts, t)) / h as f32;
        assert!(
            (left - right).length() < 0.02,
            "C1 at {t}: {left} vs {right}"
        );
    }
    // Collinear, evenly timed keys give uniform motion.
    let lt = [0.0, 1.0, 2.0];
    let lp = [Vec3::ZERO, Vec3::X, 2.0 * Vec3::X];
    assert!((catmull_rom(&lt, &lp, 0.5) - 0.5 * Vec3::X).length() < 1e-6);
    assert!((catmull_rom(&lt, &lp, 1.25) - 1.25 * Vec3::X).length() < 1e-6);
    assert_eq!(linear(&[0.0, 10.0], &[30.0f32, 50.0], 2.5), 35.0);
}

#[test]
fn camera_path_from_keys_and_csv() {
    let csv = "# path\ntime,px,py,pz,lx,ly,lz,fov\n0,0,-5,1,0,0,0,40\n10,5,-5,1,0,0,0,30\n";
    let p = CameraPath::from_csv(csv, "cam.csv").unwrap();
    let (pos, look, fov) = p.at(10.0);
    assert_eq!(
        (pos, look, fov),
        (Vec3::new(5.0, -5.0, 1.0), Vec3::ZERO, 30.0)
    );
    assert_eq!(p.at(5.0).2, 35.0);
    for (text, needle) in [
        ("t,px\n", "header"),
        ("time,px,py,pz,lx,ly,lz,fov\n0,1,2\n", "expected 8"),
        (
            "time,px,py,pz,lx,ly,lz,fov\n0,1,2,3,4,5,6,x\n",
            "not a number",
        ),
        ("time,px,py,pz,lx,ly,lz,fov\n", "no keyframes"),
        (
            "time,px,py,pz,lx,ly,lz,fov\n1,0,0,0,1,1,1,40\n1,0,0,0,1,1,1,40\n",
            "increase",
        ),
        ("time,px,py,pz,lx,ly,lz,fov\n1,0,0,0,1,1,1,400\n", "fov"),
        ("time,px,py,pz,lx,ly,lz,fov\n1,0,0,0,0,0,0,40\n", "coincide"),
    ] {
        let e = CameraPath::from_csv(text, "cam.csv").unwrap_err();
        assert!(e.contains(needle) && e.contains("cam.csv"), "{text}: {e}");
    }
    let k = CameraKey {
        time: 0.0,
        position: Vec3::new(f32::NAN, 0.0, 0.0),
        look_at: Vec3::ZERO,
        fov: 40.0,
    };
    assert!(CameraPath::new(&[k]).unwrap_err().contains("finite"));
}

#[test]
fn frames_map_to_steps() {
    let hold = steps_for(12, 10, 10.0, 0.5, TimeMap::Hold);
    assert_eq!((hold.a, hold.b), (11, None));
    let lin = steps_for(13, 10, 10.0, 0.5, TimeMap::Linear);
    assert_eq!((lin.a, lin.b), (11, Some((12, 0.5))));
    let on_step = steps_for(14, 10, 10.0, 0.5, TimeMap::Linear);
    assert_eq!(
        (on_step.a, on_step.b),
        (12, None),
        "w = 0 needs one step only"
    );
    let one = steps_for(7, 1, 1.0, 1.0, TimeMap::Linear);
    assert_eq!((one.a, one.b), (7, None));
}

fn load(name: &str) -> fumee::volume::ScalarGrid {
    let f = VdbFile::open(common::volumes().join(name)).unwrap();
    load_scalar(&f, "density", VoxelCentre::OpenVdb, NonFinitePolicy::Refuse).unwrap()
}

#[test]
fn linear_blend_reproduces_the_steps_and_averages_between() {
    let a = load("fluid_data_0039.vdb");
    let b = load("fluid_data_0040.vdb");
    let b0 = blend(&a, &b, 0.0).unwrap();
    let b1 = blend(&a, &b, 1.0).unwrap();
    let bh = blend(&a, &b, 0.5).unwrap();
    // Every voxel of the union of both grids' bricks, plus a margin.
    let (alo, ahi) = a.active_index_bounds().unwrap();
    let (blo, bhi) = b.active_index_bounds().unwrap();
    let lo = alo.min(blo) - IVec3::splat(2);
    let hi = ahi.max(bhi) + IVec3::splat(2);
    let mut checked = 0u64;
    let mut differ = 0u64;
    for x in lo.x..=hi.x {
        for y in lo.y..=hi.y {
            for z in lo.z..=hi.z {
                let p = IVec3::new(x, y, z);
                let (va, vb) = (a.value(p), b.value(p));
                assert_eq!(b0.value(p), va, "w=0 at {p}");
                assert_eq!(b1.value(p), vb, "w=1 at {p}");
                let avg = 0.5 * (va + vb);
                assert!(
                    (bh.value(p) - avg).abs() <= 1e-6 * avg.abs().max(1e-6),
                    "w=½ at {p}"
                );
                checked += 1;
                differ += (va != vb) as u64;
            }
        }
    }
    assert!(
        differ > 1000,
        "the two steps differ ({differ} of {checked} voxels)"
    );
    // Trilinear lookups agree too.
    for k in 0..500 {
        let t = k as f32 / 500.0;
        let u =
            lo.as_vec3() + (hi - lo).as_vec3() * Vec3::new(t, (t * 7.3).fract(), (t * 3.1).fract());
        assert_eq!(b0.trilinear_index(u), a.trilinear_index(u));
        assert_eq!(b1.trilinear_index(u), b.trilinear_index(u));
    }
    assert!(bh.active_voxels() >= a.active_voxels().max(b.active_voxels()));
    assert!(
        blend(&a, &b, 1.5)
            .unwrap_err()
            .to_string()
            .contains("[0, 1]")
    );
}
