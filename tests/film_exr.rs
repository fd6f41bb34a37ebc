//! EXR round trip, metadata, and reading RGBA / Blender-style files made with the exr crate.

use std::path::PathBuf;

use exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Encoding, FlatSamples, Layer, LayerAttributes,
    SmallVec, Text, WritableImage, f16,
};
use fumee::film::{Aov, FilmError, Image, read_exr, read_exr_metadata, write_exr};

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("film_exr")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn test_image() -> Image {
    let (w, h) = (7, 5);
    let special = [1e5_f32, 70000.0, 1e-30, 1e-40, 3.5, 0.0, -0.25, 1.0 / 3.0];
    let mut img = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            img.set(
                x,
                y,
                [
                    special[i % special.len()],
                    i as f32 * 0.1 + 0.01,
                    special[(i * 3 + 1) % special.len()],
                ],
            );
        }
    }
    let depth: Vec<f32> = (0..w * h).map(|i| 2.0 + i as f32 * 0.5).collect();
    img.add_aov(Aov::new("depth", &["Z"], depth)).unwrap();
    let normal: Vec<f32> = (0..w * h * 3).map(|i| (i as f32 * 0.37).sin()).collect();
    img.add_aov(Aov::new("normal", &["X", "Y", "Z"], normal))
        .unwrap();
    img
}

fn metadata() -> Vec<(String, String)> {
    [
        ("camera", "cam0 pos=(1,2,3)"),
        ("spp", "1024"),
        ("seed", "42"),
        ("renderTime", "12.5 s"),
        ("comments", "smoke test é"),
    ]
    .iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect()
}

#[test]
fn exr_round_trip_is_bit_exact_with_aovs_and_metadata() {
    let dir = scratch("round_trip");
    let path = dir.join("out.exr");
    let img = test_image();
    write_exr(&path, &img, &metadata()).unwrap();

    let back = read_exr(&path).unwrap();
    assert_eq!(back.size(), (7, 5));
    for (a, b) in img.pixels.iter().zip(&back.pixels) {
        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "{a:?} vs {b:?}");
    }
    let depth = back.aov("depth").expect("depth AOV read back");
    assert_eq!(depth.channels, vec!["Z"]);
    assert_eq!(depth.data, img.aov("depth").unwrap().data);
    let normal = back.aov("normal").expect("normal AOV read back");
    assert_eq!(normal.channels, vec!["X", "Y", "Z"]);
    assert_eq!(normal.data, img.aov("normal").unwrap().data);
    assert_eq!(back.aovs.len(), 2);

    // Read the header with the exr crate itself: layer.channel names and attributes.
    let meta = exr::meta::MetaData::read_from_file(&path, false).unwrap();
    assert_eq!(meta.headers.len(), 1, "single-part file");
    let header = &meta.headers[0];
    let names: Vec<String> = header
        .channels
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    for expected in ["R", "G", "B", "depth.Z", "normal.X", "normal.Y", "normal.Z"] {
        assert!(
            names.contains(&expected.to_string()),
            "{expected} in {names:?}"
        );
    }
    let other = &header.own_attributes.other;
    assert_eq!(
        other.get(&Text::from("spp")),
        Some(&AttributeValue::Text(Text::from("1024")))
    );
    assert_eq!(
        other.get(&Text::from("camera")),
        Some(&AttributeValue::Text(Text::from("cam0 pos=(1,2,3)")))
    );
    assert!(header.own_attributes.comments.is_some());

    // And with our own reader, UTF-8 intact.
    let md = read_exr_metadata(&path).unwrap();
    for (k, v) in metadata() {
        assert!(md.contains(&(k.clone(), v.clone())), "{k}={v} in {md:?}");
    }
}

#[test]
fn exr_reads_rgba_layout_ignoring_alpha() {
    let dir = scratch("rgba");
    let path = dir.join("rgba.exr");
    let (w, h) = (6, 4);
    let value = |x: usize, y: usize| (x as f32 * 0.5, y as f32 * 2.0, 10.0 + x as f32, 0.25);
    exr::prelude::write_rgba_file(&path, w, h, value).unwrap();
    let img = read_exr(&path).unwrap();
    assert_eq!(img.size(), (w, h));
    for y in 0..h {
        for x in 0..w {
            let (r, g, b, _) = value(x, y);
            assert_eq!(img.get(x, y), [r, g, b], "pixel ({x}, {y})");
        }
    }
    assert!(img.aovs.is_empty(), "alpha is ignored, not an AOV");
}

#[test]
fn exr_reads_blender_view_layer_names_and_half_floats() {
    let dir = scratch("blender");
    let path = dir.join("blender.exr");
    let (w, h) = (5, 3);
    let n = w * h;
    let half =
        |f: fn(usize) -> f32| FlatSamples::F16((0..n).map(|i| f16::from_f32(f(i))).collect());
    let channels = vec![
        // A decoy pass that sorts before "Combined" but must not be chosen.
        AnyChannel::new("ViewLayer.Albedo.R", half(|_| 9.0)),
        AnyChannel::new("ViewLayer.Albedo.G", half(|_| 9.0)),
        AnyChannel::new("ViewLayer.Albedo.B", half(|_| 9.0)),
        AnyChannel::new("ViewLayer.Combined.R", half(|i| i as f32)),
        AnyChannel::new("ViewLayer.Combined.G", half(|i| 0.5 * i as f32)),
        AnyChannel::new("ViewLayer.Combined.B", half(|i| 100.0 + i as f32)),
        AnyChannel::new("ViewLayer.Combined.A", half(|_| 1.0)),
        AnyChannel::new(
            "ViewLayer.Depth.Z",
            FlatSamples::F32((0..n).map(|i| 3.0 + i as f32).collect()),
        ),
        AnyChannel::new(
            "ViewLayer.IndexOB.X",
            FlatSamples::U32((0..n as u32).collect()),
        ),
    ];
    let layer = Layer::new(
        (w, h),
        LayerAttributes::default(),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    exr::prelude::Image::from_layer(layer)
        .write()
        .to_file(&path)
        .unwrap();

    let img = read_exr(&path).unwrap();
    assert_eq!(img.size(), (w, h));
    for i in 0..n {
        assert_eq!(
            img.pixels[i],
            [i as f32, 0.5 * i as f32, 100.0 + i as f32],
            "pixel {i}"
        );
    }
    let depth = img.aov("ViewLayer.Depth").expect("depth pass as AOV");
    assert_eq!(depth.channels, vec!["Z"]);
    assert_eq!(depth.data[4], 7.0);
    let index = img.aov("ViewLayer.IndexOB").expect("u32 pass as AOV");
    assert_eq!(index.data[n - 1], (n - 1) as f32);
    assert!(img.aov("ViewLayer.Albedo").is_some());
    assert!(img.aov("ViewLayer.Combined").is_none());
}

#[test]
fn exr_errors_name_the_file() {
    let dir = scratch("errors");
    let missing = dir.join("missing_file.exr");
    let err = read_exr(&missing).unwrap_err();
    assert!(err.to_string().contains("missing_file.exr"), "{err}");

    // A file with only a depth channel has no RGB layer.
    let path = dir.join("depth_only.exr");
    let layer = Layer::new(
        (2, 2),
        LayerAttributes::default(),
        Encoding::UNCOMPRESSED,
        AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
            "Z",
            FlatSamples::F32(vec![1.0; 4]),
        )])),
    );
    exr::prelude::Image::from_layer(layer)
        .write()
        .to_file(&path)
        .unwrap();
    let err = read_exr(&path).unwrap_err();
    assert!(matches!(err, FilmError::Format { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("depth_only.exr") && msg.contains("R, G and B"),
        "{msg}"
    );

    // A reserved metadata key is refused and nothing is written.
    let out = dir.join("bad_meta.exr");
    let err = write_exr(
        &out,
        &Image::new(2, 2),
        &[("channels".to_string(), "x".to_string())],
    )
    .unwrap_err();
    assert!(err.to_string().contains("bad_meta.exr"), "{err}");
    assert!(!out.exists());
}

#[test]
fn exr_write_with_bad_aov_leaves_existing_file_untouched() {
    let dir = scratch("bad_aov");
    let path = dir.join("keep.exr");
    write_exr(&path, &Image::filled(3, 2, [1.0, 2.0, 3.0]), &[]).unwrap();
    let before = std::fs::read(&path).unwrap();
    let mut bad = Image::new(3, 2);
    bad.aovs.push(Aov::new("depth", &["Z"], vec![0.0; 5])); // wrong length
    assert!(write_exr(&path, &bad, &[]).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        1,
        "no temp file left"
    );
}
