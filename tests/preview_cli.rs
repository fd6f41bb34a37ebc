//! `fumee preview`: one thumbnail per density-like grid of each file, laid out in rows
//! of four with a caption band; bad input stops the run with nothing written.

mod common;

use common::{fumee_in, stderr};

/// Thumbnail size, caption band and gap of the sheet (see `src/preview.rs`).
const TW: usize = 48;
const TH: usize = 36;
const CAPTION: usize = 34;
const GAP: usize = 6;

#[test]
fn a_sheet_holds_one_thumbnail_per_density_like_grid() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["blob.vdb", "fluid_data_0040.vdb"] {
        std::fs::copy(common::volumes().join(name), dir.path().join(name)).unwrap();
    }
    let out = fumee_in(
        dir.path(),
        &[
            "preview",
            "blob.vdb",
            "fluid_data_0040.vdb",
            "-o",
            "sheet.png",
            "--size",
            "48x36",
            "--spp",
            "1",
        ],
    );
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    // blob: density; the Mantaflow frame: color_b, color_g, color_r, density, flame,
    // temperature (its constant −1 `shadow` grid is skipped).
    assert!(
        err.contains("'shadow' has no positive value; skipped"),
        "{err}"
    );
    let thumbs: usize = 7;
    let img = fumee::film::read_png(dir.path().join("sheet.png")).unwrap();
    let rows = thumbs.div_ceil(4);
    assert_eq!(
        (img.width, img.height),
        (4 * (TW + GAP) + GAP, rows * (TH + CAPTION + GAP) + GAP)
    );
    // Every thumbnail shows something: its pixels are not all one value.
    for k in 0..thumbs {
        let (x0, y0) = (
            GAP + (k % 4) * (TW + GAP),
            GAP + (k / 4) * (TH + CAPTION + GAP),
        );
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        for y in y0..y0 + TH {
            for x in x0..x0 + TW {
                let v = img.pixels[y * img.width + x][0];
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        assert!(hi > 1.5 * lo + 1e-3, "thumbnail {k} is flat ({lo}..{hi})");
    }
}

#[test]
fn bad_input_writes_no_sheet() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("blob.vdb"),
        dir.path().join("blob.vdb"),
    )
    .unwrap();
    std::fs::write(dir.path().join("broken.vdb"), b"not a vdb at all").unwrap();
    for (args, needle) in [
        (
            vec!["preview", "blob.vdb", "broken.vdb", "-o", "s.png"],
            "broken.vdb",
        ),
        (vec!["preview", "blob.vdb", "-o", "s.exr"], ".png"),
        (vec!["preview", "blob.vdb", "-o", "blob.vdb"], "blob.vdb"),
        (
            vec!["preview", "blob.vdb", "-o", "s.png", "--spp", "0"],
            "--spp",
        ),
    ] {
        let out = fumee_in(dir.path(), &args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: '{needle}' missing from {err}"
        );
        assert!(!dir.path().join("s.png").exists() && !dir.path().join("s.exr").exists());
    }
    assert_eq!(
        std::fs::read(dir.path().join("blob.vdb")).unwrap(),
        std::fs::read(common::volumes().join("blob.vdb")).unwrap()
    );
}
