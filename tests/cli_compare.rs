//! `fumee compare` through the CLI, on synthetic images with known answers.

mod common;
use common::{fumee, stderr, stdout};
use fumee::film::{Aov, Image, write_exr, write_png};
use serde_json::Value;
use std::path::Path;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn exr(path: &Path, img: &Image) {
    write_exr(path, img, &[]).unwrap();
}

fn json(args: &[&str]) -> Value {
    let mut a = args.to_vec();
    a.push("--json");
    let o = fumee(&a);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&stdout(&o)).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn constant_ten_percent_brighter() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a.exr"), d.path().join("b.exr"));
    exr(&a, &Image::filled(16, 8, [1.1, 1.1, 1.1]));
    exr(&b, &Image::filled(16, 8, [1.0, 1.0, 1.0]));
    let r = json(&["compare", s(&a), s(&b)]);
    let m = &r["metrics"];
    assert!(close(m["rmse"].as_f64().unwrap(), 0.1, 1e-6), "{r}");
    assert!(close(m["relative_rmse"].as_f64().unwrap(), 0.1, 1e-6));
    assert!(close(
        m["mean_relative_difference"].as_f64().unwrap(),
        0.1,
        1e-6
    ));
    assert!(close(
        m["p95_relative_difference"].as_f64().unwrap(),
        0.1,
        1e-6
    ));
    assert!(close(m["max_abs_difference"].as_f64().unwrap(), 0.1, 1e-6));
    assert!(close(m["mean_ratio"].as_f64().unwrap(), 1.1, 1e-6));
    assert_eq!(m["pixels"].as_u64().unwrap(), 128);
    // The text table shows the same numbers.
    let o = fumee(&["compare", s(&a), s(&b)]);
    assert!(o.status.success());
    let t = stdout(&o);
    assert!(t.contains("relative RMSE             10.0000 %"), "{t}");
    assert!(t.contains("mean ratio A/B            1.100000"), "{t}");
}

#[test]
fn half_the_pixels_differ() {
    // Left half identical, right half 2x: mean relative difference 50 %, p95 100 %.
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a.exr"), d.path().join("b.exr"));
    let mut ia = Image::filled(10, 4, [0.5, 0.5, 0.5]);
    for y in 0..4 {
        for x in 5..10 {
            ia.set(x, y, [1.0, 1.0, 1.0]);
        }
    }
    exr(&a, &ia);
    exr(&b, &Image::filled(10, 4, [0.5, 0.5, 0.5]));
    let m = json(&["compare", s(&a), s(&b)])["metrics"].clone();
    assert!(close(
        m["mean_relative_difference"].as_f64().unwrap(),
        0.5,
        1e-6
    ));
    assert!(close(
        m["p95_relative_difference"].as_f64().unwrap(),
        1.0,
        1e-6
    ));
    assert!(close(
        m["max_relative_difference"].as_f64().unwrap(),
        1.0,
        1e-6
    ));
    assert!(close(m["mean_ratio"].as_f64().unwrap(), 1.5, 1e-6));
    // sqrt(mean of 0 and 0.25) = sqrt(0.125); relative to the mean 0.5.
    assert!(close(m["rmse"].as_f64().unwrap(), 0.125f64.sqrt(), 1e-6));
    assert!(close(
        m["relative_rmse"].as_f64().unwrap(),
        0.125f64.sqrt() / 0.5,
        1e-6
    ));
    // The region of the left half sees no difference, the right half sees 100 %.
    let l = json(&["compare", s(&a), s(&b), "--roi", "0,0,5,4"])["metrics"].clone();
    assert_eq!(l["rmse"].as_f64().unwrap(), 0.0);
    assert_eq!(l["pixels"].as_u64().unwrap(), 20);
    let r = json(&["compare", s(&a), s(&b), "--roi", "5,0,5,4"])["metrics"].clone();
    assert!(close(r["mean_ratio"].as_f64().unwrap(), 2.0, 1e-6));
}

#[test]
fn transmittance_mask_selects_the_smoke_pixels() {
    // Reference with a transmittance layer: T = 0.2 on the top row (smoke), 1 elsewhere.
    // A differs by 20 % on smoke pixels only.
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a.exr"), d.path().join("b.exr"));
    let (w, h) = (8, 4);
    let mut ib = Image::filled(w, h, [0.4, 0.4, 0.4]);
    let t: Vec<f32> = (0..w * h).map(|i| if i < w { 0.2 } else { 1.0 }).collect();
    ib.add_aov(Aov::new("transmittance", &["T"], t)).unwrap();
    let mut ia = Image::filled(w, h, [0.4, 0.4, 0.4]);
    for x in 0..w {
        ia.set(x, 0, [0.48, 0.48, 0.48]);
    }
    exr(&a, &ia);
    exr(&b, &ib);
    let r = json(&["compare", s(&a), s(&b), "--mask-transmittance-below", "0.5"]);
    let m = &r["metrics"];
    assert_eq!(m["pixels"].as_u64().unwrap(), w as u64);
    assert!(
        close(m["mean_relative_difference"].as_f64().unwrap(), 0.2, 1e-5),
        "{r}"
    );
    assert!(close(m["mean_ratio"].as_f64().unwrap(), 1.2, 1e-5));
    assert!(r["mask_source"].as_str().unwrap().ends_with("b.exr"));
    // All pixels: 1/4 of them differ.
    let all = json(&["compare", s(&a), s(&b)])["metrics"].clone();
    assert!(close(
        all["mean_relative_difference"].as_f64().unwrap(),
        0.05,
        1e-5
    ));
    // The complement: the 24 clear pixels, identical.
    let c = json(&["compare", s(&a), s(&b), "--mask-transmittance-above", "0.5"]);
    assert_eq!(
        c["metrics"]["pixels"].as_u64().unwrap(),
        (w * (h - 1)) as u64
    );
    assert_eq!(c["metrics"]["rmse"].as_f64().unwrap(), 0.0, "{c}");
    let o = fumee(&[
        "compare",
        s(&a),
        s(&b),
        "--mask-transmittance-above",
        "0.5",
        "--mask-transmittance-below",
        "0.5",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = fumee(&["compare", s(&a), s(&b), "--mask-transmittance-above", "1.5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no pixel"), "{}", stderr(&o));
    // No transmittance layer anywhere: a clear error, exit 2.
    let o = fumee(&["compare", s(&a), s(&a), "--mask-transmittance-below", "0.5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("transmittance"), "{}", stderr(&o));
    // A threshold that selects nothing.
    let o = fumee(&["compare", s(&a), s(&b), "--mask-transmittance-below", "0.1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no pixel"), "{}", stderr(&o));
}

#[test]
fn size_mismatch_is_refused_with_both_sizes_and_no_output() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a.exr"), d.path().join("b.exr"));
    exr(&a, &Image::filled(16, 8, [1.0; 3]));
    exr(&b, &Image::filled(8, 16, [1.0; 3]));
    let diff = d.path().join("diff.png");
    let o = fumee(&["compare", s(&a), s(&b), "--diff", s(&diff)]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("a.exr is 16x8") && e.contains("b.exr is 8x16"),
        "{e}"
    );
    assert!(!diff.exists());
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 2);
}

#[test]
fn bad_input_exits_2_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("a.exr");
    exr(&a, &Image::filled(4, 4, [1.0; 3]));
    let missing = d.path().join("missing.exr");
    let o = fumee(&["compare", s(&a), s(&missing)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.exr"));
    let junk = d.path().join("junk.exr");
    std::fs::write(&junk, b"not an exr").unwrap();
    let o = fumee(&["compare", s(&junk), s(&a)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("junk.exr"), "{}", stderr(&o));
    let txt = d.path().join("x.txt");
    std::fs::write(&txt, b"x").unwrap();
    let o = fumee(&["compare", s(&txt), s(&a)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("x.txt"));
    let o = fumee(&["compare", s(&a), s(&a), "--roi", "2,2,4,4"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("does not fit"));
    let o = fumee(&["compare", s(&a), s(&a), "--roi", "1,2"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn png_inputs_and_pictures() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a.png"), d.path().join("b.exr"));
    write_png(&a, &Image::filled(20, 10, [0.5, 0.5, 0.5]), 0.0).unwrap();
    exr(&b, &Image::filled(20, 10, [0.5, 0.5, 0.5]));
    let (diff, sbs) = (d.path().join("diff.png"), d.path().join("sbs.png"));
    let r = json(&[
        "compare",
        s(&a),
        s(&b),
        "--diff",
        s(&diff),
        "--side-by-side",
        s(&sbs),
        "--max-pct",
        "4",
    ]);
    // 8-bit sRGB quantisation of 0.5: well under 1 %.
    let m = &r["metrics"];
    assert!(
        m["mean_relative_difference"].as_f64().unwrap() < 0.01,
        "{r}"
    );
    let dimg = fumee::film::read_png(&diff).unwrap();
    let simg = fumee::film::read_png(&sbs).unwrap();
    assert!(dimg.width > 20 && dimg.height >= 10, "legend appended");
    assert_eq!(simg.width, 2 * 20 + dimg.width + 8);
}
