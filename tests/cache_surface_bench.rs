//! `fumee bench surface` end to end on a tiny image: the table is printed with every
//! method, the errors are finite, and bad options are refused with exit code 2.

mod common;

use common::{fumee, stderr, stdout};

/// `fumee bench surface` on one scene at a tiny size (64-spp reference, 2 threads).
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
    ])
}

#[test]
fn bench_surface_prints_the_equal_error_table() {
    let o = bench_surface("cornell", "16x16");
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    println!("{out}");
    assert!(out.contains("at equal error"), "{out}");
    // Every ladder rung of every method is a row: path 3, and every cache method (the
    // Hessian baseline with both bounds included) the same budget of 9 rungs (paths, radii
    // and samples), so that no method is compared on a shorter ladder than another.
    for (method, rows) in [
        ("path", 3),
        ("aric", 9),
        ("mdic", 9),
        ("hmdic", 9),
        ("aric-pd", 9),
        ("hessian", 9),
        ("hessian-r", 9),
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
        .filter_map(|l| l.split_whitespace().rev().nth(3)?.parse().ok())
        .collect();
    assert!(aric_records.iter().all(|&n| n > 5), "{aric_records:?}");
    // The same rungs of paths, radii and samples for ARIC and the Hessian baseline: their
    // labels differ only in ARIC's light samples and the name of the threshold.
    let labels = |m: &str| -> Vec<String> {
        out.lines()
            .filter(|l| l.trim_start().starts_with(&format!("{m} ")))
            .map(|l| {
                let l = l.trim_start().trim_start_matches(m).trim_start();
                l[..l.find(" spp").unwrap()].to_string()
            })
            .collect()
    };
    let aric_pd: Vec<String> = labels("aric-pd")
        .into_iter()
        .map(|l| l.replace('ρ', "ε"))
        .collect();
    assert_eq!(labels("hessian"), aric_pd);
    assert_eq!(labels("hessian-r"), aric_pd);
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
