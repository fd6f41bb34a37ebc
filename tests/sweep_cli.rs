//! `fumee sweep`: CSV, chart files, readings, the error trend of the path
//! tracer, bad input.

mod common;

use std::path::{Path, PathBuf};

/// A tiny scene: the bundled slab seen from above at an angle, lit by the default sun
/// and sky, 16×16 pixels.
fn tiny_scene(dir: &Path) -> PathBuf {
    let slab = common::volumes().join("slab.vdb");
    let text = format!(
        "[camera]\nposition = [0.8, -1.6, 1.2]\nlook_at = [0.0, 0.0, 0.1]\nfov = 40\nresolution = [16, 16]\n\n[[volume]]\nfile = \"{}\"\ndensity_scale = 8.0\n",
        slab.display()
    );
    let p = dir.join("tiny.toml");
    std::fs::write(&p, text).unwrap();
    p
}

struct CsvRow {
    method: String,
    spp: u32,
    seconds: f64,
    relative_rmse: f64,
    corrected: f64,
}

fn read_csv(path: &Path) -> Vec<CsvRow> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..6],
        &[
            "method",
            "setting",
            "seconds",
            "relative_rmse",
            "mean_relative_difference",
            "mean_ratio"
        ]
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            CsvRow {
                method: f[0].into(),
                spp: f[7].parse().unwrap(),
                seconds: f[2].parse().unwrap(),
                relative_rmse: f[3].parse().unwrap(),
                corrected: f[6].parse().unwrap(),
            }
        })
        .collect()
}

#[test]
fn sweep_tiny_scene_csv_trend_and_charts() {
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    let o = common::fumee(&[
        "sweep",
        scene.to_str().unwrap(),
        "--methods",
        "path,single",
        "--max-spp",
        "64",
        "--reference-spp",
        "4096",
        "-o",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", common::stderr(&o));
    eprintln!("{stdout}");
    // Progress on stderr, readings on stdout.
    assert!(common::stderr(&o).contains("sweep: path"));
    assert!(stdout.contains("to reach 2.00 %: path"), "{stdout}");
    assert!(stdout.contains("biased floor"), "{stdout}");
    assert!(stdout.contains("its own relative RMSE"), "{stdout}");

    let rows = read_csv(&out.join("sweep.csv"));
    let path: Vec<&CsvRow> = rows.iter().filter(|r| r.method == "path").collect();
    assert_eq!(
        path.iter().map(|r| r.spp).collect::<Vec<_>>(),
        [1, 2, 4, 8, 16, 32, 64]
    );
    assert_eq!(rows.iter().filter(|r| r.method == "single").count(), 5);
    for r in &rows {
        assert!(r.relative_rmse.is_finite() && r.relative_rmse > 0.0);
        assert!(r.seconds >= 0.0);
    }
    // Monotone trend: the path tracer's error (reference noise removed) falls as
    // c/√spp. A least-squares log-log slope over 7 points 1..64 spp: each point's error
    // estimate has a relative spread of about 1/√(3·256 pixel channels) ≈ 4 % plus the
    // heavier tails at 1–2 spp, which moves the fitted slope by a few hundredths; the
    // window [−0.65, −0.35] is ±0.15 around −½, wide enough for that and narrow enough to
    // catch an error that does not fall (slope 0) or a biased estimator (flattening).
    let pts: Vec<(f64, f64)> = path
        .iter()
        .map(|r| ((r.spp as f64).ln(), r.corrected.ln()))
        .collect();
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    eprintln!("log-log slope {slope:.3}");
    assert!((-0.65..=-0.35).contains(&slope), "slope {slope}");
    // And pairwise: every 4× more samples lowers the error (expected by 2×; at least 1.3×).
    for w in path.windows(3) {
        assert!(
            w[2].corrected < w[0].corrected / 1.3,
            "{} → {}",
            w[0].corrected,
            w[2].corrected
        );
    }

    let png = image::open(out.join("sweep.png")).expect("the chart PNG decodes");
    assert_eq!((png.width(), png.height()), (800, 520));
    let svg = std::fs::read_to_string(out.join("sweep.svg")).unwrap();
    assert!(
        svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
        "{}",
        &svg[..200.min(svg.len())]
    );
    assert!(svg.contains("path") && svg.contains("single"));
    assert!(out.join("readings.txt").is_file());
}

/// With a given reference (here: a render of the same scene), no reference is rendered.
#[test]
fn sweep_with_given_reference_and_budget() {
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene(dir.path());
    let r = dir.path().join("ref.exr");
    let o = common::fumee(&[
        "render",
        scene.to_str().unwrap(),
        "--spp",
        "256",
        "-o",
        r.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let out = dir.path().join("out");
    let o = common::fumee(&[
        "sweep",
        scene.to_str().unwrap(),
        "--reference",
        r.to_str().unwrap(),
        "--methods",
        "path",
        "--max-spp",
        "1024",
        "--budget-seconds",
        "0.05",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("(given;"), "{stdout}");
    let rows = read_csv(&out.join("sweep.csv"));
    // The budget stops the ladder before 1024 spp.
    assert!(rows.len() < 11, "{}", rows.len());
}

#[test]
fn sweep_bad_input_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene(dir.path());
    let s = scene.to_str().unwrap();
    let out = dir.path().join("o");
    let o_ = out.to_str().unwrap();
    let bad_exr = dir.path().join("bad.exr");
    std::fs::write(&bad_exr, b"not an exr").unwrap();
    let cases: Vec<Vec<&str>> = vec![
        vec!["sweep", "/nonexistent/scene.toml", "-o", o_],
        vec!["sweep", s, "--methods", "path,bogus", "-o", o_],
        vec!["sweep", s, "--max-spp", "0", "-o", o_],
        vec!["sweep", s, "--budget-seconds", "-1", "-o", o_],
        vec!["sweep", s, "--resolution", "16by16", "-o", o_],
        vec![
            "sweep",
            s,
            "--reference",
            bad_exr.to_str().unwrap(),
            "-o",
            o_,
        ],
        vec!["sweep", "-o", o_],
    ];
    for args in cases {
        let o = common::fumee(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", common::stderr(&o));
        assert!(common::stderr(&o).contains("error:"), "{args:?}");
    }
}

/// Without a font (a CI without fonts-dejavu-core) the charts are still written, without
/// text, and a warning says so.
#[test]
fn sweep_chart_without_font() {
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_fumee"))
        .env("FUMEE_CHART_FONT", "none")
        .args([
            "sweep",
            scene.to_str().unwrap(),
            "--methods",
            "path",
            "--max-spp",
            "4",
        ])
        .args(["--reference-spp", "64", "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    assert!(common::stderr(&o).contains("without text"));
    image::open(out.join("sweep.png")).expect("the chart PNG decodes");
    assert!(
        std::fs::read_to_string(out.join("sweep.svg"))
            .unwrap()
            .contains("<svg")
    );
}

/// `cycles5` and `cycles5_oidn`: in the registry beside `cycles` with its ladder, run
/// only when named; the denoised one is biased (its error has a floor, no 1/√t).
#[test]
fn cycles5_methods_in_the_registry() {
    use fumee::sweep::{LadderOptions, registry, select_methods};
    let all = registry();
    let get = |n: &str| all.iter().find(|m| m.name() == n).expect(n);
    let o = LadderOptions {
        max_spp: 256,
        single_spp: 4,
    };
    let spp = |n: &str| get(n).ladder(&o).iter().map(|s| s.spp).collect::<Vec<_>>();
    assert_eq!(spp("cycles"), [1, 4, 16, 64, 256]);
    assert_eq!(spp("cycles5"), spp("cycles"));
    assert_eq!(spp("cycles5_oidn"), spp("cycles"));
    assert!(get("cycles").unbiased() && get("cycles5").unbiased());
    assert!(!get("cycles5_oidn").unbiased());
    for n in ["cycles", "cycles5", "cycles5_oidn"] {
        assert!(!get(n).extrapolates(), "{n}: its time includes start-up");
    }
    let default: Vec<&str> = select_methods(&[])
        .unwrap()
        .iter()
        .map(|m| m.name())
        .collect();
    assert_eq!(default, ["path", "single", "cached", "cycles"]);
    let named: Vec<&str> = select_methods(&["cycles5_oidn".into(), "cycles5".into()])
        .unwrap()
        .iter()
        .map(|m| m.name())
        .collect();
    assert_eq!(named, ["cycles5", "cycles5_oidn"]);
}

/// Without bpy (FUMEE_BPY_PYTHON naming nothing), `cycles5` is skipped with the reason
/// and how to install it; the other methods run.
#[test]
fn sweep_skips_cycles5_without_bpy() {
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_fumee"))
        .env("FUMEE_BPY_PYTHON", dir.path().join("no-such-python"))
        .args([
            "sweep",
            scene.to_str().unwrap(),
            "--methods",
            "path,cycles5",
            "--max-spp",
            "4",
            "--reference-spp",
            "64",
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let e = common::stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("skipping cycles5") && e.contains("scripts/install-deps --bpy"),
        "{e}"
    );
    let rows = read_csv(&out.join("sweep.csv"));
    assert!(rows.iter().any(|r| r.method == "path"));
    assert!(!rows.iter().any(|r| r.method == "cycles5"));
}

/// With bpy: Cycles 5.0 undenoised and denoised over 1, 4, 16 spp. Undenoised it is
/// unbiased, so 16× the samples lower its error (expected 4×, at least 2×: each error
/// estimate over 768 pixel channels has a spread of a few %, and 1 spp is heavy-tailed);
/// denoised it is read as biased (its floor is printed).
#[test]
fn sweep_cycles5_and_cycles5_oidn() {
    if let Err(e) = fumee::cycles::find_bpy_runner() {
        eprintln!("skipped: bpy not found: {e}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("out");
    let o = common::fumee(&[
        "sweep",
        scene.to_str().unwrap(),
        "--methods",
        "cycles5,cycles5_oidn",
        "--max-spp",
        "16",
        "--reference-spp",
        "4096",
        "-o",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", common::stderr(&o));
    eprintln!("{stdout}");
    let rows = read_csv(&out.join("sweep.csv"));
    for m in ["cycles5", "cycles5_oidn"] {
        let spp: Vec<u32> = rows
            .iter()
            .filter(|r| r.method == m)
            .map(|r| r.spp)
            .collect();
        assert_eq!(spp, [1, 4, 16], "{m}");
    }
    let c: Vec<&CsvRow> = rows.iter().filter(|r| r.method == "cycles5").collect();
    assert!(
        c[2].corrected < c[0].corrected / 2.0,
        "cycles5: {} at 1 spp, {} at 16 spp",
        c[0].corrected,
        c[2].corrected
    );
    assert!(stdout.contains("cycles5_oidn") && stdout.contains("biased floor"));
    assert!(!dir.path().join("out/work").exists());
}
