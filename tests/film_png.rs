//! PNG encoding: exact sRGB curve, rounding, exposure, and read_png inverting write_png.

use std::path::PathBuf;

use fumee::film::{Image, linear_to_srgb, read_png, srgb_to_linear, write_png};

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("film_png")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Reference encoder written independently of the crate (f64, IEC 61966-2-1).
fn expected_byte(linear: f64) -> u8 {
    let x = linear.clamp(0.0, 1.0);
    let s = if x <= 0.0031308 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5).floor() as u8
}

/// Raw RGB bytes of a PNG, decoded by the image crate directly.
fn raw_bytes(path: &std::path::Path) -> (u32, u32, Vec<u8>) {
    let img = image::open(path).unwrap();
    assert_eq!(img.color(), image::ColorType::Rgb8);
    let rgb = img.to_rgb8();
    (rgb.width(), rgb.height(), rgb.into_raw())
}

#[test]
fn png_half_is_188_and_boundary_and_clamping() {
    assert_eq!(expected_byte(0.5), 188); // 0.735357... * 255 = 187.52
    let dir = scratch("values");
    let path = dir.join("values.png");
    let mut img = Image::new(3, 2);
    img.set(0, 0, [0.5, 0.0031308, 0.0031309]);
    img.set(1, 0, [1.0, 5.0, -1.0]);
    img.set(2, 0, [0.0, f32::NAN, 0.2]);
    img.set(0, 1, [0.001, 0.01, 0.9]);
    write_png(&path, &img, 0.0).unwrap();
    let (w, h, bytes) = raw_bytes(&path);
    assert_eq!((w, h), (3, 2));
    assert_eq!(bytes[0], 188);
    assert_eq!(bytes[1], expected_byte(0.0031308)); // 12.92 * 0.0031308 * 255 = 10.31 → 10
    assert_eq!(bytes[1], 10);
    assert_eq!(bytes[2], 10);
    assert_eq!(&bytes[3..6], &[255, 255, 0], "clamped to [0, 1]");
    assert_eq!(
        &bytes[6..9],
        &[0, 0, expected_byte(0.2)],
        "NaN becomes black"
    );
    for (i, v) in [0.001, 0.01, 0.9].iter().enumerate() {
        assert_eq!(bytes[9 + i], expected_byte(*v), "value {v}");
    }
}

#[test]
fn srgb_curve_is_continuous_at_the_boundary() {
    let below = linear_to_srgb(0.0031308);
    let above = linear_to_srgb(0.003_130_81);
    assert!((below - 0.04045).abs() < 1e-5, "{below}");
    assert!((above - below).abs() < 1e-5, "{above} vs {below}");
    assert!((srgb_to_linear(0.04045) - 0.0031308).abs() < 1e-7);
    assert!((srgb_to_linear(linear_to_srgb(0.5)) - 0.5).abs() < 1e-6);
}

#[test]
fn png_exposure_plus_one_doubles_before_encoding() {
    let dir = scratch("exposure");
    let img = Image::from_pixels(2, 1, vec![[0.25, 0.1, 0.6], [0.0015, 0.02, 0.003]]).unwrap();
    let path = dir.join("plus1.png");
    write_png(&path, &img, 1.0).unwrap();
    let (_, _, bytes) = raw_bytes(&path);
    assert_eq!(bytes[0], 188, "0.25 at +1 stop encodes like 0.5");
    let doubled: Vec<u8> = [0.25, 0.1, 0.6, 0.0015, 0.02, 0.003]
        .iter()
        .map(|v| expected_byte(2.0 * v))
        .collect();
    assert_eq!(bytes, doubled);
    assert_eq!(bytes[2], 255, "0.6 doubled clamps");

    let minus = dir.join("minus1.png");
    write_png(&minus, &img, -1.0).unwrap();
    assert_eq!(raw_bytes(&minus).2[0], expected_byte(0.125));
}

#[test]
fn read_png_inverts_write_png() {
    let dir = scratch("inverse");
    let (w, h) = (64, 4);
    let mut img = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let t = x as f32 / (w - 1) as f32;
            img.set(x, y, [t, t * t, t.powi(4) * (y as f32 + 1.0) / 4.0]);
        }
    }
    let path = dir.join("ramp.png");
    write_png(&path, &img, 0.0).unwrap();
    let back = read_png(&path).unwrap();
    assert_eq!(back.size(), (w, h));
    for (a, b) in img.pixels.iter().zip(&back.pixels) {
        for c in 0..3 {
            let err = (linear_to_srgb(a[c]) - linear_to_srgb(b[c])).abs();
            assert!(err <= 0.5 / 255.0 + 1e-4, "{a:?} vs {b:?}: {err}");
        }
    }
    // Re-encoding what was read gives the same bytes.
    let again = dir.join("again.png");
    write_png(&again, &back, 0.0).unwrap();
    assert_eq!(raw_bytes(&path).2, raw_bytes(&again).2);
}

#[test]
fn png_errors_name_the_file() {
    let dir = scratch("errors");
    let err = read_png(dir.join("nope.png")).unwrap_err();
    assert!(err.to_string().contains("nope.png"), "{err}");
    let err = write_png(
        dir.join("no_such_dir").join("x.png"),
        &Image::new(2, 2),
        0.0,
    )
    .unwrap_err();
    assert!(err.to_string().contains("no_such_dir"), "{err}");
}
