//! Outputs never destroy a user's file: no output may be a file the run reads (same path
//! or same inode), a folder, a FIFO or a device; two outputs never share a path; a run
//! whose outputs cannot all be written writes none of them, and says so before rendering.

mod common;

use common::{fumee_in, stderr, write_scene};
use std::path::Path;
use std::process::Command;

/// A scratch folder holding `smoke.vdb` (the bundled Gaussian blob).
fn folder_with_smoke() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("blob.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    dir
}

/// The folder's entries (name, size), sorted.
fn listing(dir: &Path) -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let len = std::fs::symlink_metadata(e.path()).unwrap().len();
            (e.file_name().to_string_lossy().into_owned(), len)
        })
        .collect();
    v.sort();
    v
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap()
}

/// Runs `fumee render` at a tiny size in `dir`.
fn render_in(dir: &Path, args: &[&str]) -> std::process::Output {
    let mut all = vec!["render"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--spp", "1", "--resolution", "16x12"]);
    fumee_in(dir, &all)
}

/// Asserts exit 2, an error naming every needle, no render started, and `dir` unchanged.
fn assert_refused_before_work(
    dir: &Path,
    before: &[(String, u64)],
    out: &std::process::Output,
    needles: &[&str],
) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "'{n}' missing from: {err}");
    }
    assert!(
        !err.contains("rendered"),
        "refused before rendering, got: {err}"
    );
    assert_eq!(listing(dir), before, "nothing is written or removed");
}

#[test]
fn render_output_equal_to_its_vdb_is_refused() {
    let dir = folder_with_smoke();
    let vdb = bytes(&dir.path().join("smoke.vdb"));
    let before = listing(dir.path());
    let out = render_in(dir.path(), &["smoke.vdb", "-o", "smoke.vdb"]);
    assert_refused_before_work(dir.path(), &before, &out, &["smoke.vdb"]);
    assert_eq!(bytes(&dir.path().join("smoke.vdb")), vdb);
}

#[test]
fn render_output_hard_linked_to_its_vdb_is_refused() {
    let dir = folder_with_smoke();
    std::fs::hard_link(dir.path().join("smoke.vdb"), dir.path().join("link.exr")).unwrap();
    let vdb = bytes(&dir.path().join("smoke.vdb"));
    let before = listing(dir.path());
    let out = render_in(dir.path(), &["smoke.vdb", "-o", "link.exr"]);
    assert_refused_before_work(
        dir.path(),
        &before,
        &out,
        &["link.exr", "smoke.vdb", "this run reads"],
    );
    assert_eq!(bytes(&dir.path().join("smoke.vdb")), vdb);
}

#[test]
fn render_output_equal_to_its_scene_file_is_refused() {
    let dir = folder_with_smoke();
    let scene = write_scene(dir.path(), "[[volume]]\nfile = \"smoke.vdb\"\n");
    let text = bytes(&scene);
    let before = listing(dir.path());
    let out = render_in(dir.path(), &["scene.toml", "-o", "scene.toml"]);
    assert_refused_before_work(dir.path(), &before, &out, &["scene.toml"]);
    assert_eq!(bytes(&scene), text);
}

#[test]
fn scene_output_naming_its_own_vdb_is_refused() {
    let dir = folder_with_smoke();
    std::fs::hard_link(dir.path().join("smoke.vdb"), dir.path().join("same.exr")).unwrap();
    for output in ["smoke.vdb", "same.exr"] {
        write_scene(
            dir.path(),
            &format!("[[volume]]\nfile = \"smoke.vdb\"\n[render]\noutput = \"{output}\"\n"),
        );
        let vdb = bytes(&dir.path().join("smoke.vdb"));
        let before = listing(dir.path());
        let out = render_in(dir.path(), &["scene.toml"]);
        assert_refused_before_work(dir.path(), &before, &out, &[output, "render.output"]);
        assert_eq!(bytes(&dir.path().join("smoke.vdb")), vdb);
    }
}

/// A glTF triangle whose vertices sit in `floor.bin` and which references `wall.png`.
fn write_textured_gltf(dir: &Path) {
    let positions: [f32; 9] = [-1.0, 0.0, -1.0, 1.0, 0.0, -1.0, 0.0, 0.0, 1.0];
    let bin: Vec<u8> = positions.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(dir.join("floor.bin"), &bin).unwrap();
    let png = fumee::film::Image8 {
        width: 2,
        height: 2,
        pixels: vec![[200, 100, 50]; 4],
    };
    fumee::film::write_png8(dir.join("wall.png"), &png).unwrap();
    let json = r#"{"asset":{"version":"2.0"},
      "buffers":[{"uri":"floor.bin","byteLength":36}],
      "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36}],
      "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",
                    "min":[-1,0,-1],"max":[1,0,1]}],
      "images":[{"uri":"wall.png"}],
      "samplers":[{}],
      "textures":[{"source":0,"sampler":0}],
      "materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":0}}}],
      "meshes":[{"primitives":[{"attributes":{"POSITION":0},"material":0}]}],
      "nodes":[{"mesh":0,"translation":[0,-3,0]}],
      "scenes":[{"nodes":[0]}],"scene":0}"#;
    std::fs::write(dir.join("room.gltf"), json).unwrap();
}

#[test]
fn render_outputs_over_gltf_buffers_and_textures_are_refused() {
    let dir = folder_with_smoke();
    write_textured_gltf(dir.path());
    write_scene(
        dir.path(),
        "[[volume]]\nfile = \"smoke.vdb\"\n[[surface]]\nfile = \"room.gltf\"\n",
    );
    // The scene renders with its glTF (so the refusals below are about the outputs).
    let ok = render_in(dir.path(), &["scene.toml", "-o", "render.exr"]);
    assert!(ok.status.success(), "{}", stderr(&ok));
    let png = bytes(&dir.path().join("wall.png"));
    // `-o wall.exr` writes its PNG beside it as wall.png: the glTF's texture; buf.exr is
    // a hard link to the glTF's vertex buffer.
    std::fs::hard_link(dir.path().join("floor.bin"), dir.path().join("buf.exr")).unwrap();
    for (target, needle) in [("wall.exr", "wall.png"), ("buf.exr", "floor.bin")] {
        let before = listing(dir.path());
        let out = render_in(dir.path(), &["scene.toml", "-o", target]);
        assert_refused_before_work(dir.path(), &before, &out, &[needle, "this run reads"]);
    }
    assert_eq!(bytes(&dir.path().join("wall.png")), png);
}

#[test]
fn png_output_writes_the_png_there_and_the_exr_beside_it() {
    let dir = folder_with_smoke();
    let out = render_in(dir.path(), &["smoke.vdb", "-o", "x.png"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let png = bytes(&dir.path().join("x.png"));
    let exr = bytes(&dir.path().join("x.exr"));
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "x.png is a PNG");
    assert_eq!(
        &exr[..4],
        &[0x76, 0x2f, 0x31, 0x01],
        "x.exr is an OpenEXR file"
    );
    let stdout = common::stdout(&out);
    assert!(stdout.contains("wrote x.exr") && stdout.contains("wrote x.png"));
}

#[test]
fn outputs_with_other_extensions_are_refused() {
    let dir = folder_with_smoke();
    let before = listing(dir.path());
    let out = render_in(dir.path(), &["smoke.vdb", "-o", "x.tiff"]);
    assert_refused_before_work(dir.path(), &before, &out, &["x.tiff", ".exr", ".png"]);
}

#[test]
fn a_directory_in_the_way_fails_before_rendering_and_writes_nothing() {
    let dir = folder_with_smoke();
    std::fs::create_dir(dir.path().join("y.png")).unwrap();
    let before = listing(dir.path());
    let out = render_in(dir.path(), &["smoke.vdb", "-o", "y.exr"]);
    assert_refused_before_work(dir.path(), &before, &out, &["y.png", "is a directory"]);
    assert!(!dir.path().join("y.exr").exists());
}

#[test]
fn a_missing_output_folder_is_named_before_rendering() {
    let dir = folder_with_smoke();
    let before = listing(dir.path());
    let out = render_in(dir.path(), &["smoke.vdb", "-o", "nowhere/a.exr"]);
    assert_refused_before_work(dir.path(), &before, &out, &["nowhere", "does not exist"]);
    assert!(!stderr(&out).contains(".tmp"), "no temp file is named");
}

#[test]
fn an_empty_output_path_is_refused_by_name() {
    let dir = folder_with_smoke();
    write_scene(
        dir.path(),
        "[[volume]]\nfile = \"smoke.vdb\"\n[render]\noutput = \"\"\n",
    );
    let before = listing(dir.path());
    let out = render_in(dir.path(), &["scene.toml"]);
    assert_refused_before_work(dir.path(), &before, &out, &["render.output", "empty"]);
}

#[test]
fn fifos_and_devices_are_never_replaced() {
    let dir = folder_with_smoke();
    let fifo = dir.path().join("pipe.exr");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    std::os::unix::fs::symlink("/dev/null", dir.path().join("null.exr")).unwrap();
    for (target, kind) in [("pipe.exr", "FIFO"), ("null.exr", "character device")] {
        let before = listing(dir.path());
        let out = render_in(dir.path(), &["smoke.vdb", "-o", target]);
        assert_refused_before_work(dir.path(), &before, &out, &[target, kind]);
    }
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    assert!(
        std::fs::symlink_metadata(dir.path().join("null.exr"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
}

/// Two tiny EXRs `a.exr`, `b.exr` in a scratch folder.
fn folder_with_two_images() -> tempfile::TempDir {
    let dir = folder_with_smoke();
    for (name, seed) in [("a", "1"), ("b", "2")] {
        let out = render_in(
            dir.path(),
            &["smoke.vdb", "-o", &format!("{name}.exr"), "--seed", seed],
        );
        assert!(out.status.success(), "{}", stderr(&out));
    }
    dir
}

#[test]
fn compare_pictures_over_its_inputs_are_refused() {
    let dir = folder_with_two_images();
    let (a, b) = (
        bytes(&dir.path().join("a.exr")),
        bytes(&dir.path().join("b.exr")),
    );
    for args in [
        vec!["compare", "a.exr", "b.exr", "--diff", "a.exr"],
        vec!["compare", "a.exr", "b.exr", "--side-by-side", "b.exr"],
        vec!["compare", "a.exr", "b.exr", "--diff", "./b.exr"],
    ] {
        let before = listing(dir.path());
        let out = fumee_in(dir.path(), &args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("this run reads"), "{args:?}: {err}");
        assert_eq!(listing(dir.path()), before, "{args:?}");
    }
    assert_eq!(bytes(&dir.path().join("a.exr")), a);
    assert_eq!(bytes(&dir.path().join("b.exr")), b);
}

#[test]
fn compare_pictures_sharing_a_path_are_refused() {
    let dir = folder_with_two_images();
    let before = listing(dir.path());
    let out = fumee_in(
        dir.path(),
        &[
            "compare",
            "a.exr",
            "b.exr",
            "--diff",
            "d.png",
            "--side-by-side",
            "./d.png",
        ],
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("same file"), "{err}");
    assert_eq!(listing(dir.path()), before);
}

#[test]
fn compare_writes_both_pictures_or_neither() {
    let dir = folder_with_two_images();
    std::fs::create_dir(dir.path().join("taken.png")).unwrap();
    let before = listing(dir.path());
    let out = fumee_in(
        dir.path(),
        &[
            "compare",
            "a.exr",
            "b.exr",
            "--diff",
            "d.png",
            "--side-by-side",
            "taken.png",
        ],
    );
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert_eq!(listing(dir.path()), before, "d.png is not written either");
    let ok = fumee_in(
        dir.path(),
        &[
            "compare",
            "a.exr",
            "b.exr",
            "--diff",
            "d.png",
            "--side-by-side",
            "s.png",
        ],
    );
    assert!(ok.status.success(), "{}", stderr(&ok));
    assert!(dir.path().join("d.png").is_file() && dir.path().join("s.png").is_file());
}

#[test]
fn cycles_script_over_its_scene_is_refused() {
    let dir = folder_with_smoke();
    let scene = write_scene(dir.path(), "[[volume]]\nfile = \"smoke.vdb\"\n");
    let text = bytes(&scene);
    for args in [
        vec!["cycles", "scene.toml", "-o", "scene.toml"],
        vec!["cycles", "scene.toml", "--output", "smoke.vdb"],
    ] {
        let before = listing(dir.path());
        let out = fumee_in(dir.path(), &args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("this run reads"), "{args:?}: {err}");
        assert_eq!(listing(dir.path()), before, "{args:?}");
    }
    assert_eq!(bytes(&scene), text);
}

#[test]
fn sequence_frames_over_its_steps_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for n in 1..=2 {
        std::fs::copy(
            common::volumes().join("blob.vdb"),
            dir.path().join(format!("smoke_{n:04}.vdb")),
        )
        .unwrap();
    }
    std::fs::create_dir(dir.path().join("frames")).unwrap();
    // frames/frame_0002.exr is the same file (inode) as step 1.
    std::fs::hard_link(
        dir.path().join("smoke_0001.vdb"),
        dir.path().join("frames/frame_0002.exr"),
    )
    .unwrap();
    write_scene(
        dir.path(),
        "[[volume]]\nfile = \"smoke_####.vdb\"\n[camera]\nresolution = [8, 6]\n[render]\nspp = 1\n",
    );
    let step = bytes(&dir.path().join("smoke_0001.vdb"));
    let before = listing(&dir.path().join("frames"));
    let out = fumee_in(dir.path(), &["sequence", "scene.toml"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("frame_0002.exr") && err.contains("smoke_0001.vdb"),
        "{err}"
    );
    assert_eq!(
        listing(&dir.path().join("frames")),
        before,
        "no frame written"
    );
    assert_eq!(bytes(&dir.path().join("smoke_0001.vdb")), step);
}

#[test]
fn an_output_folder_that_is_a_file_is_named() {
    let dir = folder_with_smoke();
    std::fs::write(dir.path().join("notadir"), b"x").unwrap();
    let before = listing(dir.path());
    let out = render_in(dir.path(), &["smoke.vdb", "-o", "notadir/a.exr"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("notadir"), "{err}");
    assert_eq!(listing(dir.path()), before);
}
