//! Bad scene values and command-line arguments: each is a clear exit-2 error naming what
//! is wrong (or renders correctly), never a panic, an unbounded request or a silently
//! wrong answer.

mod common;

use common::{fumee_in, stderr, stdout, write_scene};
use fumee::film::{Image, write_exr};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A scene of the bundled Gaussian blob at 8×6, 1 spp, with `extra` appended.
fn blob_scene(dir: &Path, extra: &str) -> std::path::PathBuf {
    let vdb = common::volumes().join("blob.vdb");
    write_scene(
        dir,
        &format!(
            "[camera]\nresolution = [8, 6]\n[render]\nspp = 1\npng = false\n{extra}\n[[volume]]\nfile = {:?}\n",
            vdb.to_str().unwrap()
        ),
    )
}

/// Like [`blob_scene`] but the `[render]` table is left open for `render_keys`.
fn blob_scene_render(dir: &Path, render_keys: &str) -> std::path::PathBuf {
    blob_scene(dir, render_keys)
}

fn render(dir: &Path, args: &[&str]) -> std::process::Output {
    let mut a = vec!["render", "scene.toml"];
    a.extend_from_slice(args);
    fumee_in(dir, &a)
}

fn assert_exit2(o: &std::process::Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "expected '{n}' in: {err}");
    }
}

#[test]
fn duplicate_aovs_are_refused_naming_the_key() {
    let d = tempfile::tempdir().unwrap();
    blob_scene_render(d.path(), "aovs = [\"depth\", \"depth\"]");
    let o = render(d.path(), &[]);
    assert_exit2(&o, &["render.aovs", "'depth'", "twice"]);
    assert!(!d.path().join("scene.exr").exists());
}

#[test]
fn threads_beyond_the_maximum_are_refused() {
    let d = tempfile::tempdir().unwrap();
    blob_scene(d.path(), "");
    let o = render(d.path(), &["--threads", "2000"]);
    assert_exit2(&o, &["--threads", "1024"]);
    blob_scene_render(d.path(), "threads = 100000");
    let o = render(d.path(), &[]);
    assert_exit2(&o, &["render.threads", "1024"]);
}

#[test]
fn threads_above_four_per_core_are_capped_with_a_warning() {
    let d = tempfile::tempdir().unwrap();
    blob_scene(d.path(), "");
    let cores = std::thread::available_parallelism().unwrap().get();
    let asked = (4 * cores + 1).min(1024);
    if asked <= 4 * cores {
        return; // a machine with 256+ cores: nothing above the cap to ask for
    }
    let o = render(d.path(), &["--threads", &asked.to_string(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: "), "{}", stderr(&o));
    let stats: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(stats["threads"].as_u64(), Some(4 * cores as u64));
}

#[test]
fn an_oversized_resolution_is_refused_with_its_memory_figure() {
    let d = tempfile::tempdir().unwrap();
    blob_scene(d.path(), "");
    let t = Instant::now();
    // 16384² pixels with the default AOVs need tens of GB: more than the memory limit
    // here unless the machine has over 100 GB.
    let o = render(d.path(), &["--resolution", "16384x16384"]);
    let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
    let kib: u64 = meminfo
        .lines()
        .find_map(|l| l.strip_prefix("MemTotal:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0);
    if kib > 100 << 20 {
        return;
    }
    assert_exit2(&o, &["16384x16384", "GB"]);
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    assert!(!d.path().join("scene.exr").exists());
}

#[test]
fn an_oversized_sequence_resolution_is_refused_before_any_frame() {
    let d = tempfile::tempdir().unwrap();
    let data = d.path().join("data");
    std::fs::create_dir(&data).unwrap();
    let name = "fluid_data_0040.vdb";
    std::fs::copy(common::volumes().join(name), data.join(name)).unwrap();
    std::fs::write(
        d.path().join("s.toml"),
        "[camera]\nresolution = [8, 6]\n[render]\nspp = 1\n[[volume]]\nfile = \"data/fluid_data_####.vdb\"\n",
    )
    .unwrap();
    // 65536² pixels need terabytes: refused on any machine.
    let o = fumee_in(
        d.path(),
        &["sequence", "s.toml", "--resolution", "65536x65536"],
    );
    assert_exit2(&o, &["65536x65536", "GB"]);
    assert!(!stderr(&o).contains("frame 1/"), "{}", stderr(&o));
    assert!(!d.path().join("frames").exists());
}

#[test]
fn tiny_march_steps_are_refused() {
    let d = tempfile::tempdir().unwrap();
    blob_scene_render(d.path(), "method = \"single\"\nstep_voxels = 0.01");
    let o = render(d.path(), &[]);
    assert_exit2(&o, &["render.step_voxels", "0.1"]);
}

#[test]
fn a_million_cache_directions_are_refused() {
    let d = tempfile::tempdir().unwrap();
    blob_scene(
        d.path(),
        "method = \"cached\"\n[cache]\ndirections = 1000000",
    );
    let o = render(d.path(), &[]);
    assert_exit2(&o, &["cache.directions"]);
}

#[test]
fn extra_array_elements_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let vdb = common::volumes().join("blob.vdb");
    write_scene(
        d.path(),
        &format!(
            "[camera]\nresolution = [32, 24, 7]\n[render]\nspp = 1\n[[volume]]\nfile = {:?}\n",
            vdb.to_str().unwrap()
        ),
    );
    let o = render(d.path(), &[]);
    assert_exit2(&o, &["resolution", "exactly 2"]);
    write_scene(
        d.path(),
        &format!(
            "[camera]\nresolution = [8, 6]\nposition = [0, -3, 0, 1]\nlook_at = [0, 0, 0]\n[render]\nspp = 1\n[[volume]]\nfile = {:?}\n",
            vdb.to_str().unwrap()
        ),
    );
    let o = render(d.path(), &[]);
    assert_exit2(&o, &["position", "exactly 3"]);
}

#[test]
fn an_empty_volume_file_key_is_named() {
    let d = tempfile::tempdir().unwrap();
    write_scene(
        d.path(),
        "[camera]\nresolution = [8, 6]\n[[volume]]\nfile = \"\"\n",
    );
    let o = render(d.path(), &[]);
    assert_exit2(&o, &["volume[0].file", "empty"]);
}

#[test]
fn a_symlink_loop_is_reported_as_a_loop() {
    let d = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink("b.vdb", d.path().join("a.vdb")).unwrap();
    std::os::unix::fs::symlink("a.vdb", d.path().join("b.vdb")).unwrap();
    write_scene(
        d.path(),
        "[camera]\nresolution = [8, 6]\n[[volume]]\nfile = \"a.vdb\"\n",
    );
    let o = render(d.path(), &[]);
    assert_exit2(&o, &["volume[0].file", "symlink loop"]);
}

#[test]
fn non_finite_cli_numbers_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a.exr"), d.path().join("b.exr"));
    write_exr(&a, &Image::filled(4, 4, [1.0; 3]), &[]).unwrap();
    write_exr(&b, &Image::filled(4, 4, [1.0; 3]), &[]).unwrap();
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    for args in [
        vec!["compare", a, b, "--exposure", "nan"],
        vec!["compare", a, b, "--max-pct", "inf"],
        vec!["compare", a, b, "--mask-transmittance-below", "NaN"],
        vec!["flicker", "x_####.exr", "--mask-transmittance-above", "nan"],
    ] {
        let o = fumee_in(d.path(), &args);
        assert_exit2(&o, &["finite"]);
    }
}

#[test]
fn compare_refuses_non_finite_pixels_unless_skipped() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a.exr"), d.path().join("b.exr"));
    let mut img = Image::filled(4, 4, [1.0; 3]);
    img.pixels[5] = [f32::NAN; 3];
    write_exr(&a, &Image::filled(4, 4, [f32::NAN; 3]), &[]).unwrap();
    write_exr(&b, &Image::filled(4, 4, [1.0; 3]), &[]).unwrap();
    let (sa, sb) = (a.to_str().unwrap(), b.to_str().unwrap());
    let o = fumee_in(d.path(), &["compare", sa, sb]);
    assert_exit2(&o, &["16 non-finite", "--skip-non-finite"]);
    // One NaN pixel among 16, skipped: the other 15 compare exactly.
    write_exr(&a, &img, &[]).unwrap();
    let o = fumee_in(
        d.path(),
        &["compare", sa, sb, "--skip-non-finite", "--json"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(r["metrics"]["pixels"].as_u64(), Some(15), "{r}");
    assert_eq!(r["metrics"]["non_finite_pixels"].as_u64(), Some(1), "{r}");
    assert_eq!(
        r["metrics"]["max_abs_difference"].as_f64(),
        Some(0.0),
        "{r}"
    );
}

#[test]
fn flicker_refuses_non_finite_frames_unless_skipped() {
    let d = tempfile::tempdir().unwrap();
    for f in 0..4 {
        let v = if f % 2 == 0 { f32::NAN } else { 1.0 };
        write_exr(
            d.path().join(format!("f_{f:04}.exr")),
            &Image::filled(4, 4, [v; 3]),
            &[],
        )
        .unwrap();
    }
    let o = fumee_in(d.path(), &["flicker", "f_####.exr", "--roi", "0,0,4,4"]);
    assert_exit2(&o, &["non-finite", "--skip-non-finite"]);
    // Skipped, every pixel of the region is non-finite in some frame: nothing to measure.
    let o = fumee_in(
        d.path(),
        &[
            "flicker",
            "f_####.exr",
            "--roi",
            "0,0,4,4",
            "--skip-non-finite",
        ],
    );
    assert_exit2(&o, &["non-finite"]);
}

#[test]
fn an_empty_shard_has_nothing_to_do() {
    let d = tempfile::tempdir().unwrap();
    let data = d.path().join("data");
    std::fs::create_dir(&data).unwrap();
    for s in [39, 40] {
        let name = format!("fluid_data_{s:04}.vdb");
        std::fs::copy(common::volumes().join(&name), data.join(&name)).unwrap();
    }
    std::fs::write(
        d.path().join("s.toml"),
        "[camera]\nresolution = [8, 6]\n[render]\nspp = 1\n[[volume]]\nfile = \"data/fluid_data_####.vdb\"\n",
    )
    .unwrap();
    // Two frames over four shards: round-robin shard 3 and blocks shard 2 (positions
    // [⌊2·2/4⌋, ⌊3·2/4⌋) = [1, 1)) get none.
    for (shard, mode) in [("3/4", "round-robin"), ("2/4", "blocks")] {
        let o = fumee_in(
            d.path(),
            &["sequence", "s.toml", "--shard", shard, "--shard-mode", mode],
        );
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(0), "{mode}: {err}");
        assert!(err.contains("nothing to do"), "{mode}: {err}");
        assert!(!d.path().join("frames").exists(), "{mode}");
    }
}

#[test]
fn printing_into_a_closed_pipe_exits_quietly() {
    // Enough output to fill a pipe buffer (64 KiB) with nobody reading it: the writes
    // must meet a closed pipe.
    let vdb = common::volumes().join("blob.vdb");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_fumee"));
    cmd.arg("info");
    for _ in 0..400 {
        cmd.arg(&vdb);
    }
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(0), "{err}");
}

#[test]
fn cycles_warns_about_what_the_script_does_not_carry_over() {
    let d = tempfile::tempdir().unwrap();
    blob_scene_render(d.path(), "method = \"single\"\nedge_spp = 16");
    let o = fumee_in(d.path(), &["cycles", "scene.toml", "-o", "s.py"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("warning:") && err.contains("\"single\""),
        "{err}"
    );
    assert!(err.contains("edge_spp"), "{err}");
}

/// A glTF file holding one triangle with the given material JSON.
fn one_triangle_gltf(dir: &Path, material: &str) -> std::path::PathBuf {
    let pos: [f32; 9] = [-1.0, 0.0, -1.0, 1.0, 0.0, -1.0, 0.0, 0.0, 1.0];
    let bytes: Vec<u8> = pos.iter().flat_map(|v| v.to_le_bytes()).collect();
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut b64 = String::new();
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            b64.push(if k <= c.len() {
                T[(n >> (18 - 6 * k) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"name":"T","primitives":[{{"attributes":{{"POSITION":0}},"material":0}}]}}],
"materials":[{material}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[-1,0,-1],"max":[1,0,1]}}],
"bufferViews":[{{"buffer":0,"byteLength":36}}],
"buffers":[{{"byteLength":36,"uri":"data:application/octet-stream;base64,{b64}"}}]}}"#
    );
    let p = dir.join("t.gltf");
    std::fs::write(&p, json).unwrap();
    p
}

#[test]
fn gltf_material_values_are_range_checked_as_quads_are() {
    let d = tempfile::tempdir().unwrap();
    for (material, needle) in [
        (
            r#"{"name":"Hot","emissiveFactor":[1,1,1],"extensions":{"KHR_materials_emissive_strength":{"emissiveStrength":3e38}}}"#,
            "emission",
        ),
        (
            r#"{"name":"Bright","pbrMetallicRoughness":{"baseColorFactor":[50,1,1,1]}}"#,
            "albedo",
        ),
        (
            r#"{"name":"Neg","pbrMetallicRoughness":{"baseColorFactor":[-1,0.5,0.5,1]}}"#,
            "albedo",
        ),
    ] {
        let p = one_triangle_gltf(d.path(), material);
        let e = fumee::surface::Surfaces::load(&p).expect_err(material);
        let m = e.to_string();
        assert!(m.contains(needle) && m.contains("within"), "{m}");
    }
    let p = one_triangle_gltf(d.path(), r#"{"name":"Ok","emissiveFactor":[1,0.5,0]}"#);
    fumee::surface::Surfaces::load(&p).unwrap();
    // The quads' message has the same form.
    blob_scene(
        d.path(),
        "[[quad]]\ncorner = [-1, -1, -1]\nedge_u = [2, 0, 0]\nedge_v = [0, 2, 0]\nalbedo = 50",
    );
    let o = render(d.path(), &[]);
    assert_exit2(&o, &["quad[0]", "albedo", "within"]);
}

#[test]
fn coincident_triangles_build_in_near_linear_time() {
    use fumee::surface::{Material, Surfaces, Triangle};
    use glam::Vec3;
    let n = 20_000;
    let tris: Vec<Triangle> = (0..n)
        .map(|i| {
            // The same triangle, with its vertices listed in rotated orders.
            let p = [Vec3::ZERO, Vec3::X, Vec3::Y];
            Triangle::new(p[i % 3], p[(i + 1) % 3], p[(i + 2) % 3], (i % 2) as u32)
        })
        .collect();
    let mats = vec![
        Material::diffuse("a".to_string(), [0.5f32; 3]),
        Material::diffuse("b".to_string(), [0.5f32; 3]),
    ];
    let t = Instant::now();
    let s = Surfaces::from_triangles(tris, mats).unwrap();
    // 200 000 distinct triangles build in about 0.6 s here; 20 000 copies of one took 12 s.
    assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
    assert!(
        s.warnings().iter().any(|w| w.contains("19999")),
        "{:?}",
        s.warnings()
    );
    // The first of the coincident triangles is the one hit.
    let h = s
        .closest_hit(Vec3::new(0.2, 0.2, 1.0), -Vec3::Z, 0.0, f32::INFINITY)
        .unwrap();
    assert_eq!(h.triangle, 0);
}

#[test]
fn a_bad_cache_preset_or_key_is_named() {
    let dir = tempfile::tempdir().unwrap();
    blob_scene(
        dir.path(),
        "method = \"cached\"\n[cache]\npreset = \"thesys\"",
    );
    let o = render(dir.path(), &[]);
    assert_exit2(&o, &["preset", "thesys"]);
    blob_scene(
        dir.path(),
        "method = \"cached\"\n[cache]\npreset = \"thesis\"\nlatice = true",
    );
    let o = render(dir.path(), &[]);
    assert_exit2(&o, &["latice"]);
    blob_scene(
        dir.path(),
        "method = \"cached\"\n[cache]\npreset = \"thesis\"\ndirections = 0",
    );
    let o = render(dir.path(), &[]);
    assert_exit2(&o, &["cache.directions"]);
}
