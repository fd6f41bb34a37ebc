//! Metrics on synthetic images with known answers.

use fumee::film::{FilmError, Image, compare};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * b.abs().max(1.0)
}

fn ramp(w: usize, h: usize) -> Image {
    let mut img = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let v = 0.1 + (x + y * w) as f32 * 0.05;
            img.set(x, y, [v, 2.0 * v, 0.5 * v]);
        }
    }
    img
}

#[test]
fn identical_images_give_zero() {
    let img = ramp(8, 6);
    let m = compare(&img, &img, None).unwrap();
    assert_eq!(m.rmse, 0.0);
    assert_eq!(m.relative_rmse, 0.0);
    assert_eq!(m.mean_relative_difference, 0.0);
    assert_eq!(m.p95_relative_difference, 0.0);
    assert_eq!(m.max_abs_difference, 0.0);
    assert_eq!(m.max_relative_difference, 0.0);
    assert!(close(m.mean_ratio, 1.0));
    assert_eq!(m.pixels, 48);
    assert_eq!(m.relative_pixels, 48);
}

#[test]
fn ten_percent_brighter_constant_reference() {
    let reference = Image::filled(5, 4, [0.2, 0.4, 0.8]);
    let test = Image::filled(5, 4, [0.22, 0.44, 0.88]);
    let m = compare(&test, &reference, None).unwrap();
    assert!(close(m.mean_ratio, 1.1), "{m:?}");
    assert!(close(m.mean_relative_difference, 0.1), "{m:?}");
    assert!(close(m.p95_relative_difference, 0.1), "{m:?}");
    assert!(close(m.max_relative_difference, 0.1), "{m:?}");
    // rmse = 0.1 * sqrt((0.2² + 0.4² + 0.8²) / 3); mean ref = 1.4 / 3.
    let rmse = 0.1 * ((0.04f64 + 0.16 + 0.64) / 3.0).sqrt();
    assert!(close(m.rmse, rmse), "{m:?}");
    assert!(close(m.max_abs_difference, 0.08), "{m:?}");
    assert!(close(m.relative_rmse, rmse / (1.4 / 3.0)), "{m:?}");

    // Grey constant reference: relative_rmse is exactly the 10 %.
    let reference = Image::filled(3, 3, [0.5; 3]);
    let test = Image::filled(3, 3, [0.55; 3]);
    let m = compare(&test, &reference, None).unwrap();
    assert!(close(m.relative_rmse, 0.1), "{m:?}");
}

#[test]
fn mask_restricts_to_masked_pixels() {
    let (w, h) = (4, 4);
    let reference = Image::filled(w, h, [1.0; 3]);
    let mut test = reference.clone();
    // Unmasked pixels are wildly wrong; masked ones are 20 % too bright.
    let mask: Vec<bool> = (0..w * h).map(|i| i % 3 == 0).collect();
    for (p, &m) in test.pixels.iter_mut().zip(&mask) {
        *p = if m { [1.2; 3] } else { [50.0; 3] };
    }
    let m = compare(&test, &reference, Some(&mask)).unwrap();
    assert_eq!(m.pixels, mask.iter().filter(|&&b| b).count());
    assert!(close(m.mean_relative_difference, 0.2), "{m:?}");
    assert!(close(m.max_abs_difference, 0.2), "{m:?}");
    assert!(close(m.mean_ratio, 1.2), "{m:?}");
    let unmasked = compare(&test, &reference, None).unwrap();
    assert!(unmasked.max_abs_difference > 40.0);

    let err = compare(&test, &reference, Some(&[true; 3])).unwrap_err();
    assert!(err.to_string().contains("mask"), "{err}");
    let err = compare(&test, &reference, Some(&[false; 16])).unwrap_err();
    assert!(matches!(err, FilmError::Invalid(_)));
}

#[test]
fn relative_metrics_skip_black_reference_pixels_and_p95_is_a_rank() {
    // 20 pixels: 1 black reference pixel, 19 with relative differences 0.01 .. 0.19.
    let mut reference = Image::filled(20, 1, [1.0; 3]);
    let mut test = reference.clone();
    reference.pixels[0] = [0.0; 3];
    test.pixels[0] = [0.3; 3];
    for i in 1..20 {
        test.pixels[i] = [1.0 + 0.01 * i as f32; 3];
    }
    let m = compare(&test, &reference, None).unwrap();
    assert_eq!(m.pixels, 20);
    assert_eq!(m.relative_pixels, 19);
    assert!((m.max_relative_difference - 0.19).abs() < 1e-6, "{m:?}");
    // nearest rank: ceil(0.95 * 19) = 19th smallest = 0.19; the mean is 0.10.
    assert!((m.p95_relative_difference - 0.19).abs() < 1e-6, "{m:?}");
    assert!((m.mean_relative_difference - 0.10).abs() < 1e-6, "{m:?}");
}

#[test]
fn different_sizes_are_refused_naming_both() {
    let err = compare(&Image::new(640, 480), &Image::new(320, 240), None).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("640x480") && msg.contains("320x240"), "{msg}");
}

#[test]
fn metrics_serialise_to_json_with_every_field() {
    let a = Image::filled(2, 2, [0.0; 3]);
    let m = compare(&a, &a, None).unwrap();
    let json = serde_json::to_value(m).unwrap();
    for key in [
        "rmse",
        "relative_rmse",
        "mean_relative_difference",
        "p95_relative_difference",
        "max_abs_difference",
        "max_relative_difference",
        "mean_ratio",
        "pixels",
        "relative_pixels",
    ] {
        assert!(json.get(key).is_some(), "{key} missing in {json}");
    }
    // Black reference: undefined ratios become NaN → null.
    assert!(json["mean_ratio"].is_null());
    assert_eq!(json["pixels"], 4);
}

#[test]
fn image_mean_and_rec709_luminance() {
    let img = Image::from_pixels(2, 1, vec![[1.0, 0.0, 0.0], [0.0, 2.0, 4.0]]).unwrap();
    assert_eq!(img.mean(), [0.5, 1.0, 2.0]);
    assert!((fumee::film::luminance([1.0f32, 0.0, 0.0]) - 0.2126).abs() < 1e-7);
    assert!((fumee::film::luminance([0.0f32, 1.0, 0.0]) - 0.7152).abs() < 1e-7);
    assert!((fumee::film::luminance([0.0f32, 0.0, 1.0]) - 0.0722).abs() < 1e-7);
    assert!((fumee::film::luminance([1.0f32; 3]) - 1.0).abs() < 1e-6);
    assert!(Image::from_pixels(2, 2, vec![[0.0; 3]; 3]).is_err());
}
