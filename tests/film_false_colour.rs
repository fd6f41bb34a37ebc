//! False-colour maps, legends and the side-by-side figure.

use std::path::PathBuf;

use fumee::film::{
    Image, Image8, false_colour_luminance, false_colour_relative_difference, legend_width,
    log_range, read_png, side_by_side, viridis,
};

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("film_false_colour")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn area_colours(map: &Image8, w: usize, h: usize) -> Vec<[u8; 3]> {
    let mut v = Vec::new();
    for y in 0..h {
        for x in 0..w {
            v.push(map.get(x, y));
        }
    }
    v
}

/// Light legend ink (text and ticks) present in the legend strip.
fn has_ink(map: &Image8, x0: usize) -> bool {
    (0..map.height).any(|y| (x0..map.width).any(|x| map.get(x, y) == [235, 235, 235]))
}

/// A horizontal ramp over four decades of luminance.
fn decade_ramp(w: usize, h: usize) -> Image {
    let mut img = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let l = 10f32.powf(-2.0 + 4.0 * x as f32 / (w - 1) as f32);
            img.set(x, y, [l; 3]);
        }
    }
    img
}

#[test]
fn output_dimensions_include_the_legend() {
    let img = decade_ramp(300, 200);
    let map = false_colour_luminance(&img, None, None).unwrap();
    assert_eq!(map.width, 300 + legend_width(200));
    assert!(legend_width(200) > 20);
    assert_eq!(map.height, 200);
    assert!(has_ink(&map, 300), "legend labels drawn");
    // A tiny image still gets a legend tall enough to read.
    let small = false_colour_luminance(&Image::filled(8, 8, [1.0; 3]), None, None).unwrap();
    assert_eq!(small.width, 8 + legend_width(8));
    assert!(small.height >= 64);
}

#[test]
fn constant_image_maps_to_one_colour() {
    let img = Image::filled(40, 30, [0.3, 0.2, 0.1]);
    let map = false_colour_luminance(&img, None, None).unwrap();
    let colours = area_colours(&map, 40, 30);
    assert!(colours.iter().all(|c| *c == colours[0]), "single colour");
    assert_eq!(
        colours[0],
        viridis(0.5),
        "auto range centres a constant image"
    );
}

#[test]
fn log_scale_maps_lo_mid_hi() {
    let img = Image::from_pixels(3, 1, vec![[0.01; 3], [0.1; 3], [1.0; 3]]).unwrap();
    let map = false_colour_luminance(&img, Some(0.01), Some(1.0)).unwrap();
    assert_eq!(map.get(0, 0), viridis(0.0));
    assert_eq!(map.get(1, 0), viridis(0.5));
    assert_eq!(map.get(2, 0), viridis(1.0));
    assert_ne!(viridis(0.0), viridis(1.0));
    assert!(false_colour_luminance(&img, Some(-1.0), None).is_err());
}

#[test]
fn auto_range_uses_percentiles_of_nonzero_luminance() {
    let mut img = decade_ramp(101, 1);
    img.pixels[0] = [0.0; 3]; // zeros are ignored
    let (lo, hi) = log_range(&img, None, None).unwrap();
    // 100 non-zero values from 10^-1.96 to 10^2: 1st = smallest, 99th = second largest.
    assert!((lo.log10() + 1.96).abs() < 1e-3, "{lo}");
    assert!((hi.log10() - 1.96).abs() < 1e-3, "{hi}");
}

#[test]
fn relative_difference_of_identical_images_is_all_zero_colour() {
    let img = decade_ramp(50, 20);
    let map = false_colour_relative_difference(&img, &img, 8.0).unwrap();
    assert_eq!(map.width, 50 + legend_width(20));
    assert!(
        area_colours(&map, 50, 20)
            .iter()
            .all(|c| *c == viridis(0.0))
    );
    assert!(has_ink(&map, 50));
}

#[test]
fn relative_difference_scale() {
    let b = Image::filled(4, 1, [1.0; 3]);
    let mut a = b.clone();
    a.pixels[1] = [1.04; 3]; // 4 % of 8 % → mid-scale
    a.pixels[2] = [0.5; 3]; // 50 % → saturated
    a.pixels[3] = [1.08; 3]; // exactly max
    let map = false_colour_relative_difference(&a, &b, 8.0).unwrap();
    assert_eq!(map.get(0, 0), viridis(0.0));
    assert_eq!(map.get(1, 0), viridis(0.5));
    assert_eq!(map.get(2, 0), viridis(1.0));
    assert_eq!(map.get(3, 0), viridis(1.0));
    let err = false_colour_relative_difference(&a, &Image::new(3, 1), 8.0).unwrap_err();
    assert!(err.to_string().contains("4x1") && err.to_string().contains("3x1"));
}

#[test]
fn side_by_side_composes_a_b_and_difference() {
    let dir = scratch("figure");
    let reference = decade_ramp(120, 80);
    let mut test = reference.clone();
    for (i, p) in test.pixels.iter_mut().enumerate() {
        let f = 1.0 + 0.1 * ((i % 17) as f32 / 16.0 - 0.5);
        *p = p.map(|v| v * f);
    }
    let diff = false_colour_relative_difference(&test, &reference, 8.0).unwrap();
    let fig = side_by_side(&test, &reference, &diff, -3.0).unwrap();
    assert_eq!(fig.width, 120 + 4 + 120 + 4 + diff.width);
    assert_eq!(fig.height, 80.max(diff.height));
    assert_eq!(
        fig.get(2 * 124, 0),
        diff.get(0, 0),
        "diff placed after A and B"
    );
    // B's first pixel: 0.01 at -3 stops.
    let expected = fumee::film::tonemap_srgb8(&reference, -3.0).get(0, 0);
    assert_eq!(fig.get(124, 0), expected);

    let path = dir.join("figure.png");
    fig.write_png(&path).unwrap();
    assert_eq!(read_png(&path).unwrap().size(), (fig.width, fig.height));
    false_colour_luminance(&reference, None, None)
        .unwrap()
        .write_png(dir.join("luminance.png"))
        .unwrap();
}
