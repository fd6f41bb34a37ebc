//! `fumee bench surface` end to end on a tiny image: the table is printed with every
//! method, the errors are finite, and bad options are refused with exit code 2.

mod common;

use common::{fumee, stderr, stdout};

/// `fumee bench surface` on one scene at a tiny size (64-spp reference, 2 threads, the
/// first two rungs of every ladder: the full ladders take minutes even at 16×16).
fn bench_surface(scene: &str, resolution: &str) -> std::process::Output {
    fumee(&[
        "bench",
        "surface",
        "--scenes",
        scene,
        "--resolution",
        resolution,
        "--reference-spp",
        "64",
        "--threads",
        "2",
        "--rungs",
        "2",
    ])
}

/// The budget part of a ladder label: hemisphere paths, largest and smallest radius and
/// camera samples (what every method's rungs must share), without ARIC's light samples
/// and the thresholds' names.
fn budget(label: &str) -> String {
    let paths = label.split([' ', '+']).next().unwrap().to_string();
    let radii = label[label.find(", R ").unwrap()..].to_string();
    format!("{paths}{radii}")
}

#[test]
fn every_cache_method_climbs_the_same_ladder_of_paths_radii_and_samples() {
    let methods = ["aric", "mdic", "hmdic", "aric-pd", "hessian", "hessian-r"];
    let reference: Vec<String> = fumee::bench::surface_ladder("aric")
        .iter()
        .map(|l| budget(l))
        .collect();
    assert_eq!(reference.len(), 9);
    for m in methods {
        let b: Vec<String> = fumee::bench::surface_ladder(m)
            .iter()
            .map(|l| budget(l))
            .collect();
        assert_eq!(b, reference, "{m}");
    }
    // The Hessian's ε is ARIC-pd's ρ column.
    let pd: Vec<String> = fumee::bench::surface_ladder("aric-pd")
        .into_iter()
        .map(|l| l.replace('ρ', "ε"))
        .collect();
    assert_eq!(fumee::bench::surface_ladder("hessian"), pd);
    assert_eq!(fumee::bench::surface_ladder("hessian-r"), pd);
}

#[test]
fn bench_surface_prints_the_equal_error_table() {
    let o = bench_surface("cornell", "16x16");
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    println!("{out}");
    assert!(out.contains("at equal error"), "{out}");
    // Every climbed rung of every method is a row: path 3, and every cache method (the
    // Hessian baseline with both bounds included) the same first 2 rungs.
    for (method, rows) in [
        ("path", 3),
        ("aric", 2),
        ("mdic", 2),
        ("hmdic", 2),
        ("aric-pd", 2),
        ("hessian", 2),
        ("hessian-r", 2),
    ] {
        let lines: Vec<&str> = out
            .lines()
            .filter(|l| l.trim_start().starts_with(&format!("{method} ")) && l.ends_with(" %"))
            .collect();
        assert_eq!(lines.len(), rows, "{method}: {lines:?}");
        for l in lines {
            // The last column is a finite error in %, at most a few hundred.
            let e: f64 = l
                .split_whitespace()
                .rev()
                .nth(1)
                .and_then(|v| v.parse().ok())
                .unwrap_or_else(|| panic!("no error in {l}"));
            assert!(e.is_finite() && (0.0..500.0).contains(&e), "{l}");
        }
    }
    // The glTF box's one-sided ceiling panel lights the room: ARIC creates records.
    let aric_records: Vec<usize> = out
        .lines()
        .filter(|l| l.trim_start().starts_with("aric "))
        .filter_map(|l| l.split_whitespace().rev().nth(4)?.parse().ok())
        .collect();
    assert!(aric_records.iter().all(|&n| n > 5), "{aric_records:?}");
    assert!(out.contains("Hessian (records)"), "{out}");
}

#[test]
fn bench_surface_refuses_bad_options() {
    for args in [
        &[
            "bench",
            "surface",
            "--scenes",
            "nowhere",
            "--resolution",
            "8x8",
            "--reference-spp",
            "64",
        ][..],
        &["bench", "surface", "--resolution", "big"][..],
        &["bench", "surface", "--reference-spp", "8"][..],
        &["bench", "surface", "--rungs", "0"][..],
    ] {
        let o = fumee(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
}

/// The corridor scene (the bundled Mantaflow frame in a glTF room) runs from the
/// repository root: its scene file, written in a temporary folder, names the VDB by an
/// absolute path (a relative one resolved against that folder: "no such file").
#[test]
fn bench_surface_runs_the_corridor_scene() {
    let o = bench_surface("corridor", "8x6");
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("scene corridor") && out.contains("at equal error"),
        "{out}"
    );
}
