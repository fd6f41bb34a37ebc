//! `fumee info` on good and bad input: tables, JSON, clear errors, exit code 2.

mod common;

use common::{fumee, stderr, stdout};

#[test]
fn info_prints_a_table_and_json() {
    let f = common::volumes().join("fluid_data_0040.vdb");
    let out = fumee(&["info", f.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    for name in ["density", "flame", "temperature", "velocity", "shadow"] {
        assert!(text.contains(name), "{text}");
    }
    assert!(
        text.contains("23334"),
        "density's active voxel count: {text}"
    );
    assert!(
        text.contains("constant -1"),
        "the shadow grid shows as constant -1: {text}"
    );
    let out = fumee(&["info", "--json", f.to_str().unwrap()]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let grids = v[0]["grids"].as_array().unwrap();
    let density = grids.iter().find(|g| g["name"] == "density").unwrap();
    assert_eq!(density["active_voxels"], 23334);
    assert_eq!(density["class"], "fog_volume");
    let b = &density["world_bounds"];
    // Index bbox (1,8,1)-(31,39,46) at 0.0625 m, cells ±½ voxel.
    assert!((b[0][0].as_f64().unwrap() - 0.5 * 0.0625).abs() < 1e-9);
    assert!((b[1][2].as_f64().unwrap() - 46.5 * 0.0625).abs() < 1e-9);
}

fn assert_bad(args: &[&str], needles: &[&str]) {
    let out = fumee(args);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
    let err = stderr(&out);
    for n in needles {
        assert!(err.contains(n), "{args:?}: '{n}' missing from: {err}");
    }
}

#[test]
fn bad_files_give_clear_errors_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.vdb");
    assert_bad(
        &["info", missing.to_str().unwrap()],
        &["missing.vdb", "no such file"],
    );

    let text = dir.path().join("notes.vdb");
    std::fs::write(&text, "this is not a VDB\n").unwrap();
    assert_bad(
        &["info", text.to_str().unwrap()],
        &["notes.vdb", "not an OpenVDB file"],
    );

    // A real frame cut in half, and one missing only its last bytes.
    let real = std::fs::read(common::volumes().join("fluid_data_0040.vdb")).unwrap();
    for (name, len) in [("half.vdb", real.len() / 2), ("tail.vdb", real.len() - 64)] {
        let p = dir.path().join(name);
        std::fs::write(&p, &real[..len]).unwrap();
        assert_bad(
            &["info", p.to_str().unwrap()],
            &[name, "truncated or corrupt"],
        );
    }

    let f = common::volumes().join("fluid_data_0040.vdb");
    assert_bad(
        &["info", "--grid", "smoke", f.to_str().unwrap()],
        &[
            "no grid named 'smoke'",
            "density (float)",
            "velocity (vec3s)",
        ],
    );
}

#[test]
fn non_finite_voxels_are_counted_refused_and_sanitized() {
    let Some(shared) = common::shared() else {
        return;
    };
    let f = shared.join("data/analytic/nan_inf.vdb");
    assert_bad(
        &["info", f.to_str().unwrap()],
        &[
            "nan_inf.vdb",
            "1 NaN voxel(s) (first at ijk 8,8,8)",
            "1 +inf",
            "1 -inf",
            "--sanitize",
        ],
    );
    let out = fumee(&["info", "--sanitize", "--json", f.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let g = &v[0]["grids"][0];
    // After zeroing: the remaining extremes are the −1 and 1e30 voxels.
    assert_eq!(g["value_range"][0], -1.0);
    assert!((g["value_range"][1].as_f64().unwrap() - 1e30).abs() < 1e24);
}

#[test]
fn every_shared_file_gives_a_table_or_a_clear_error() {
    let Some(shared) = common::shared() else {
        return;
    };
    let mut files = Vec::new();
    for sub in [
        "data/analytic",
        "data/mantaflow_corridor",
        "vdb_public/openusd",
        "vdb_public/gaffer",
        "vdb_public/arnold-usd",
    ] {
        for e in std::fs::read_dir(shared.join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "vdb") {
                files.push(p);
            }
        }
    }
    assert!(files.len() >= 60);
    for f in files {
        let out = fumee(&["info", f.to_str().unwrap()]);
        let name = f.file_name().unwrap().to_str().unwrap();
        if name == "nan_inf.vdb" {
            assert_eq!(out.status.code(), Some(2));
        } else {
            assert!(out.status.success(), "{name}: {}", stderr(&out));
            assert!(stdout(&out).contains(name));
        }
    }
}
