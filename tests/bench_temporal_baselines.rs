//! The baselines of `fumee bench temporal`: the sequence figures on frames of known
//! error and flicker, the reference cache (hits read what is stored, a damaged entry is
//! rendered again, a change of spp is a miss), and the frame scene files written for
//! Cycles (they build the frame back; a different frame is refused).

mod common;

use clap::Parser;
use fumee::bench::temporal_baselines::{
    BaselineOptions, DEFAULT_REFERENCE_SPP, check_frame_scene, frame_scene_toml, reference_frames,
    reference_halves, sequence_figures,
};
use fumee::film::{Image, write_exr};
use fumee::scene::{Camera, Scene};
use std::path::Path;

/// Grey frames `ref_k = 1 + 0.1 k`; test frames on the mask (the left half)
/// `t_k = ref_k (1 + b + a s σ_k)` with `s = ±1` a checkerboard (as many of each on the
/// mask) and `σ_k = (−1)^k`, and `t_k = ref_k` on the right half. Then per frame the
/// relative RMSE over the mask is `sqrt(a² + b²)` (the cross term cancels over the
/// checkerboard), `sqrt(a² + b² − n²)` with the reference's noise n removed; the bias is
/// b; the flicker over the mask is `2a/(1 + b)` per pair (|ΔY| = a·R ± 0.1(1 + b) with
/// R = ref_k + ref_{k+1}, when a·R > 0.1(1 + b), averaging to a·R over the checkerboard;
/// the level is ½(1 + b)R); over the whole image `2(aR + 0.1)/(R(2 + b))` per pair; the
/// reference's flicker `0.2/R` per pair. Tolerance 1e-5: f32 pixels and a luminance
/// whose weights sum to 1 in f32.
#[test]
fn sequence_figures_match_frames_of_known_error_and_flicker() {
    let (w, h, frames) = (8usize, 6usize, 6usize);
    let (a, b, n) = (0.1f64, 0.03f64, 0.05f64);
    let mask: Vec<bool> = (0..w * h).map(|p| p % w < w / 2).collect();
    let mut refs = Vec::new();
    let mut tests = Vec::new();
    for k in 0..frames {
        let r = 1.0 + 0.1 * k as f64;
        let sigma = if k % 2 == 0 { 1.0 } else { -1.0 };
        refs.push(Image::filled(w, h, [r as f32; 3]));
        let px: Vec<[f32; 3]> = (0..w * h)
            .map(|p| {
                let (x, y) = (p % w, p / w);
                let s = if (x + y) % 2 == 0 { 1.0 } else { -1.0 };
                let v = if mask[p] {
                    r * (1.0 + b + a * s * sigma)
                } else {
                    r
                };
                [v as f32; 3]
            })
            .collect();
        tests.push(Image::from_pixels(w, h, px).unwrap());
    }
    let noise = vec![n; frames];
    let f = sequence_figures(&tests, Some((&refs, &noise)), &mask).unwrap();
    let tol = 1e-5;
    let e = (a * a + b * b - n * n).sqrt();
    assert_eq!(f.errors.len(), frames);
    for &x in &f.errors {
        assert!((x - e).abs() < tol, "error {x}, expected {e}");
    }
    assert!((f.mean_error - e).abs() < tol && (f.max_error - e).abs() < tol);
    assert!((f.bias - b).abs() < tol, "bias {}, expected {b}", f.bias);
    let pairs = (0..frames - 1).map(|k| 2.0 + 0.1 * (2 * k + 1) as f64);
    let mean = |g: &dyn Fn(f64) -> f64| pairs.clone().map(g).sum::<f64>() / (frames - 1) as f64;
    let fl_mask = 2.0 * a / (1.0 + b);
    let fl_image = mean(&|r| 2.0 * (a * r + 0.1) / (r * (2.0 + b)));
    let floor = mean(&|r| 0.2 / r);
    assert!(
        (f.flicker_mask - fl_mask).abs() < tol,
        "flicker over the mask {}, expected {fl_mask}",
        f.flicker_mask
    );
    assert!(
        (f.flicker_image - fl_image).abs() < tol,
        "flicker over the image {}, expected {fl_image}",
        f.flicker_image
    );
    for got in [f.floor_mask.unwrap(), f.floor_image.unwrap()] {
        assert!(
            (got - floor).abs() < tol,
            "reference flicker {got}, expected {floor}"
        );
    }
    // Without a reference: no errors, the same flicker.
    let g = sequence_figures(&tests, None, &mask).unwrap();
    assert!(g.errors.is_empty() && g.mean_error.is_nan() && g.floor_mask.is_none());
    assert_eq!(g.flicker_mask, f.flicker_mask);
    // An empty mask cannot be measured.
    assert!(sequence_figures(&tests, None, &vec![false; w * h]).is_err());
}

/// A small smoke box seen by an 8×6 camera.
fn small_scene(dir: &Path) -> Scene {
    common::write_box(dir, "box.vdb", 0.05, [0.0; 3], [-4; 3], [3; 3], 1.0);
    let p = common::write_scene(
        dir,
        "[camera]\nposition = [0.0, -1.5, 0.2]\nlook_at = [0.0, 0.0, 0.0]\nfov = 30\nresolution = [8, 6]\n\n\
         [[volume]]\nfile = \"box.vdb\"\ndensity_scale = 8.0\n",
    );
    Scene::load(&p).unwrap()
}

fn cache_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "exr"))
        .collect();
    v.sort();
    v
}

/// The first run stores the two halves and the background; a later run reads what is
/// stored (a planted image comes back as it is), renders a damaged entry again (the
/// same image: the seed fixes it), and a different spp misses. Without a cache the
/// frames are the cached run's, bit for bit; a frame whose scene file is gone is
/// rendered and not cached.
#[test]
fn reference_cache_hits_return_what_is_stored() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let mut scenes = vec![small_scene(dir.path())];
    let first = reference_halves(&mut scenes, 8, Some(&cache)).unwrap();
    let files = cache_files(&cache);
    assert_eq!(files.len(), 3, "{files:?}");
    let find = |kind: &str| {
        files
            .iter()
            .find(|p| p.to_string_lossy().contains(&format!("_{kind}_")))
            .unwrap()
            .clone()
    };
    let (fa, fb) = (find("a"), find("b"));
    let planted = Image::filled(8, 6, [0.25, 0.5, 0.75]);
    write_exr(&fa, &planted, &[]).unwrap();
    std::fs::write(&fb, b"not an EXR").unwrap();
    let second = reference_halves(&mut scenes, 8, Some(&cache)).unwrap();
    assert_eq!(second.halves[0].0.pixels, planted.pixels);
    assert_eq!(second.halves[0].1.pixels, first.halves[0].1.pixels);
    assert_eq!(second.backgrounds[0].pixels, first.backgrounds[0].pixels);
    assert_eq!(cache_files(&cache).len(), 3);
    // A different spp: new halves (the background's spp, max(16, spp/4), is the same).
    reference_halves(&mut scenes, 16, Some(&cache)).unwrap();
    assert_eq!(cache_files(&cache).len(), 5);
    // The settings are left as they were.
    assert_eq!(scenes[0].settings.spp, small_scene(dir.path()).settings.spp);
    assert!(!scenes[0].media.is_empty());
    let fresh = reference_frames(&mut scenes, 8, None).unwrap();
    assert_eq!(fresh[0].pixels, first.frames[0].pixels);
    // The scene file gone (a frame written to a temporary folder): rendered, not cached.
    std::fs::remove_file(dir.path().join("scene.toml")).unwrap();
    let gone = reference_frames(&mut scenes, 8, Some(&cache)).unwrap();
    assert_eq!(gone[0].pixels, first.frames[0].pixels);
    assert_eq!(cache_files(&cache).len(), 5);
}

/// The scene file of a moved frame of a bare .vdb builds that frame back (camera, σ,
/// lights) and converts to a Cycles script; checked against another frame it is refused.
#[test]
fn frame_scene_file_builds_the_frame_back() {
    let dir = tempfile::tempdir().unwrap();
    let vdb = common::write_box(dir.path(), "step.vdb", 0.05, [0.0; 3], [-4; 3], [3; 3], 1.0);
    let mut scene = fumee::bench::load_bench_scene(&vdb).unwrap();
    let c = scene.camera.clone();
    let a = 7f32.to_radians();
    let v = c.position - c.look_at;
    let moved = c.look_at
        + glam::Vec3::new(
            v.x * a.cos() - v.y * a.sin(),
            v.x * a.sin() + v.y * a.cos(),
            v.z,
        );
    scene.camera =
        Camera::new(moved, c.look_at, c.up, c.fov.to_degrees(), 12, 9, c.filter).unwrap();
    let text = frame_scene_toml(&scene).unwrap();
    let p = dir.path().join("frame.toml");
    std::fs::write(&p, &text).unwrap();
    check_frame_scene(&p, &scene).unwrap_or_else(|e| panic!("{e}\n{text}"));
    fumee::cycles::generate(&p, &Default::default()).unwrap();
    let other = fumee::bench::load_bench_scene(&vdb).unwrap();
    assert!(check_frame_scene(&p, &other).is_err());
}

#[derive(clap::Parser)]
struct Cli {
    #[command(flatten)]
    b: BaselineOptions,
}

/// `--reference-spp` alone asks for the measured default; absent, no reference; the
/// Cycles sample counts are a comma-separated list; the table covers all frames unless
/// `--table-frames` says how many.
#[test]
fn baseline_flags_parse() {
    let p = |a: &[&str]| {
        Cli::try_parse_from(std::iter::once("x").chain(a.iter().copied()))
            .unwrap()
            .b
    };
    assert_eq!(p(&[]).reference_spp, 0);
    assert_eq!(p(&["--reference-spp"]).reference_spp, DEFAULT_REFERENCE_SPP);
    let o = p(&[
        "--reference-spp",
        "--reference-dir",
        "d",
        "--cycles-samples",
        "4,16",
    ]);
    assert_eq!(o.reference_spp, DEFAULT_REFERENCE_SPP);
    assert_eq!(o.reference_dir.as_deref(), Some(Path::new("d")));
    assert_eq!(o.cycles_samples, [4, 16]);
    assert_eq!(p(&["--reference-spp", "64"]).reference_spp, 64);
    assert_eq!(p(&[]).table_frames, None);
    assert_eq!(p(&["--table-frames", "10"]).table_frames, Some(10));
}
