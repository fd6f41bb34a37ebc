//! `fumee render`: defaults on a bare .vdb, bad scene input (clear error, exit 2,
//! nothing written), and the command line's overrides of the scene's settings.

mod common;

use common::{fumee_in, stderr, write_box, write_scene};
use std::path::Path;

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_bare_vdb_renders_with_defaults() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::volumes().join("fluid_data_0040.vdb"),
        dir.path().join("smoke.vdb"),
    )
    .unwrap();
    let out = fumee_in(
        dir.path(),
        &["render", "smoke.vdb", "--spp", "2", "--resolution", "64x48"],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let files = files_in(dir.path());
    assert_eq!(files, vec!["smoke.exr", "smoke.png", "smoke.vdb"]);
    let img = fumee::film::read_exr(dir.path().join("smoke.exr")).unwrap();
    assert_eq!((img.width, img.height), (64, 48));
    // The smoke is framed: the centre pixel's camera ray crosses the smoke (T < 1).
    let t = img.aov("transmittance").expect("transmittance AOV");
    let centre = t.data[24 * 64 + 32];
    assert!(centre < 0.9, "centre transmittance {centre}");
    let meta = fumee::film::read_exr_metadata(dir.path().join("smoke.exr")).unwrap();
    assert!(meta.iter().any(|(k, v)| k == "fumee.spp" && v == "2"));
}

fn assert_refused(dir: &Path, scene: &str, needles: &[&str]) {
    let path = write_scene(dir, scene);
    let before = files_in(dir);
    let out = fumee_in(dir, &["render", path.to_str().unwrap(), "--spp", "1"]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "expected a refusal for:\n{scene}\nstderr: {}",
        stderr(&out)
    );
    let err = stderr(&out);
    for n in needles {
        assert!(err.contains(n), "'{n}' missing from: {err}");
    }
    assert_eq!(files_in(dir), before, "nothing is written");
}

#[test]
fn bad_scenes_are_refused_with_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_box(d, "box.vdb", 0.1, [0.0; 3], [0, 0, 0], [7, 7, 7], 1.0);
    assert_refused(
        d,
        "[[volume]]\nfile = \"box.vdb\"\ndensity_scael = 3\n",
        &["scene.toml", "density_scael", "line 3"],
    );
    assert_refused(
        d,
        "[[volume]]\nfile = \"box.vdb\"\ndensity_scale = -1\n",
        &["scene.toml", "density_scale", "-1"],
    );
    assert_refused(
        d,
        "[[volume]]\nfile = \"box.vdb\"\ngrid = \"smoke\"\n",
        &["box.vdb", "no grid named 'smoke'", "density (float)"],
    );
    assert_refused(
        d,
        "[[volume]]\nfile = \"nothere.vdb\"\n",
        &["nothere.vdb", "no such file"],
    );
    assert_refused(d, "[[surface]]\nfile = \"room.gltf\"\n", &["room.gltf"]);
    assert_refused(
        d,
        "[[quad]]\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [2, 0, 0]\n",
        &["scene.toml", "degenerate"],
    );
    assert_refused(
        d,
        "[camera]\nposition = [0, 0, 0]\nlook_at = [0, 0, 0]\n",
        &["camera", "coincide"],
    );
    assert_refused(
        d,
        "[render]\nspp = 0\n[[volume]]\nfile = \"box.vdb\"\n",
        &["render.spp"],
    );
    assert_refused(
        d,
        "[[light]]\ntype = \"point\"\nposition = [0, 0, 1]\n[[volume]]\nfile = \"box.vdb\"\n",
        &["light[0]", "power", "intensity"],
    );
    assert_refused(d, "[[light]]\ntype = \"laser\"\n", &["scene.toml", "laser"]);
    // A camera inside a closed box (a wall) whose faces point outwards.
    let mut walls = String::new();
    let faces = [
        ([-1, -1, -1], [0, 2, 0], [2, 0, 0]),
        ([-1, -1, 1], [2, 0, 0], [0, 2, 0]),
        ([-1, -1, -1], [2, 0, 0], [0, 0, 2]),
        ([-1, 1, -1], [0, 0, 2], [2, 0, 0]),
        ([-1, -1, -1], [0, 0, 2], [0, 2, 0]),
        ([1, -1, -1], [0, 2, 0], [0, 0, 2]),
    ];
    for (c, u, v) in faces {
        walls.push_str(&format!(
            "[[quad]]\ncorner = {c:?}\nedge_u = {u:?}\nedge_v = {v:?}\n"
        ));
    }
    assert_refused(
        d,
        &format!("[camera]\nposition = [0, 0, 0]\nlook_at = [1, 0, 0]\n{walls}"),
        &["camera", "inside a closed solid"],
    );
    // NaN voxels are refused unless sanitize = true; far coordinates lose precision.
    if let Some(shared) = common::shared() {
        std::fs::copy(shared.join("data/analytic/nan_inf.vdb"), d.join("nan.vdb")).unwrap();
        assert_refused(
            d,
            "[[volume]]\nfile = \"nan.vdb\"\n",
            &["nan.vdb", "NaN", "sanitize"],
        );
        std::fs::copy(
            shared.join("data/analytic/far_coordinates.vdb"),
            d.join("far.vdb"),
        )
        .unwrap();
        assert_refused(
            d,
            "[[volume]]\nfile = \"far.vdb\"\n",
            &["far.vdb", "float precision"],
        );
        std::fs::copy(
            shared.join("data/analytic/levelset_sphere.vdb"),
            d.join("ls.vdb"),
        )
        .unwrap();
        assert_refused(
            d,
            "[[volume]]\nfile = \"ls.vdb\"\ngrid = \"ls_sphere\"\n",
            &["ls.vdb", "level set"],
        );
        std::fs::copy(
            shared.join("data/analytic/no_grids.vdb"),
            d.join("none.vdb"),
        )
        .unwrap();
        assert_refused(
            d,
            "[[volume]]\nfile = \"none.vdb\"\n",
            &["none.vdb", "the file has no grids"],
        );
        std::fs::copy(
            shared.join("data/analytic/velocity_vortex.vdb"),
            d.join("vortex.vdb"),
        )
        .unwrap();
        assert_refused(
            d,
            "[[volume]]\nfile = \"vortex.vdb\"\ngrid = \"velocity\"\n",
            &["vortex.vdb", "velocity", "vec3s", "scalar"],
        );
        // With sanitize the NaN and ±inf voxels become 0, but its 1e30 voxel is absurd.
        assert_refused(
            d,
            "[[volume]]\nfile = \"nan.vdb\"\nsanitize = true\n",
            &["nan.vdb", "1e30", "absurd"],
        );
    }
}

/// A dense smoke box (optical depth 16 across) in `dir`, and its scene file with `extra`
/// lines in `[render]` and `[[volume]]` keys `volume`.
fn smoke_scene(dir: &Path, extra: &str, volume: &str) -> std::path::PathBuf {
    write_box(dir, "box.vdb", 0.1, [0.0; 3], [0, 0, 0], [7, 7, 7], 1.0);
    write_scene(
        dir,
        &format!(
            "[render]\nspp = 4\n{extra}[camera]\nresolution = [32, 24]\n[[volume]]\nfile = \"box.vdb\"\ndensity_scale = 20\n{volume}"
        ),
    )
}

/// Renders `scene` in `dir` with `args` into `out` and reads the EXR back.
fn render_to(dir: &Path, scene: &Path, out: &str, args: &[&str]) -> fumee::film::Image {
    let mut all = vec!["render", scene.to_str().unwrap(), "-o", out];
    all.extend_from_slice(args);
    let o = fumee_in(dir, &all);
    assert!(o.status.success(), "{}", stderr(&o));
    fumee::film::read_exr(dir.join(out)).unwrap()
}

#[test]
fn method_flag_overrides_the_scene_method() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = smoke_scene(d, "", "");
    let path = render_to(d, &scene, "path.exr", &[]);
    let single = render_to(d, &scene, "single.exr", &["--method", "single"]);
    assert_ne!(
        path.pixels, single.pixels,
        "single scattering is not the path tracer"
    );
    // `--method path` on a scene that says "single" is the scene without a method.
    let single_scene = smoke_scene(d, "method = \"single\"\n", "");
    let again = render_to(d, &single_scene, "again.exr", &["--method", "path"]);
    assert_eq!(path.pixels, again.pixels);
    let meta = fumee::film::read_exr_metadata(d.join("single.exr")).unwrap();
    assert!(
        meta.iter()
            .any(|(k, v)| k == "fumee.method" && v == "single"),
        "the EXR records the method used: {meta:?}"
    );
}

#[test]
fn bounce_and_exposure_overrides() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = smoke_scene(d, "", "");
    let full = render_to(d, &scene, "full.exr", &[]);
    let once = render_to(d, &scene, "once.exr", &["--max-bounces", "0"]);
    assert!(
        once.mean()[1] < full.mean()[1],
        "fewer bounces, less light: {:?} vs {:?}",
        once.mean(),
        full.mean()
    );
    let bright = render_to(d, &scene, "bright.exr", &["--exposure", "-1.5"]);
    assert_eq!(full.pixels, bright.pixels, "exposure is the PNG's only");
    let png = |n: &str| std::fs::read(d.join(n)).unwrap();
    assert_ne!(png("full.png"), png("bright.png"));
    let out = fumee_in(d, &["render", scene.to_str().unwrap(), "--exposure", "80"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("--exposure must be within"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn help_lists_the_overrides() {
    let out = common::fumee(&["render", "--help"]);
    assert!(out.status.success());
    let help = common::stdout(&out);
    for n in [
        "--method <METHOD>",
        "[possible values: path, single, cached, auto]",
        "--target-error <ERROR>",
        "--max-spp <SPP>",
        "--max-bounces <N>",
        "--exposure <STOPS>",
        "--spp <SPP>",
        "--resolution <RESOLUTION>",
    ] {
        assert!(help.contains(n), "'{n}' missing from: {help}");
    }
}
