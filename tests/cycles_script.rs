//! `fumee cycles`: the generated script carries every override CYCLES.md requires.

mod common;
use common::{fumee_in, repo, stderr, stdout};
use serde_json::Value;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

const SCENE: &str = r#"
[camera]
position = [0, -3, 1]
look_at = [0, 0, 0.1]
fov = 30
resolution = [48, 32]
pixel_filter = "point"

[render]
spp = 77
seed = 5
max_bounces = 12
volume_bounces = 3
surface_bounces = 2

[[light]]
type = "sun"
direction_to_sun = [0, 0, 2]
irradiance = [1.0, 2.0, 4.0]

[[light]]
type = "point"
position = [1, 0, 2]
intensity = 2.5
radius = 0.1

[[light]]
type = "spot"
position = [0, 0, 3]
direction = [0, 0, -1]
power = 100
cone_deg = 60
blend = 0.2

[[light]]
type = "environment"
radiance = [0.1, 0.2, 0.3]

[[volume]]
file = "VOLUMES/slab.vdb"
density_scale = 4
albedo = 0.75
anisotropy = 0.4
voxel_centre = "cycles"
transform = { translate = [0, 0, 0.5] }

[[quad]]
corner = [-1, -1, 0]
edge_u = [2, 0, 0]
edge_v = [0, 2, 0]
albedo = 0.5
emission = [0, 0.5, 0]
"#;

fn scene_dir() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    let text = SCENE.replace("VOLUMES", repo().join("volumes").to_str().unwrap());
    std::fs::write(d.path().join("scene.toml"), text).unwrap();
    d
}

/// The SCENE JSON literal embedded in a script.
fn description(script: &str) -> Value {
    let start = script.find("json.loads(r'''").expect("SCENE literal") + "json.loads(r'''".len();
    let end = start + script[start..].find("''')").unwrap();
    serde_json::from_str(&script[start..end]).unwrap()
}

fn setting<'a>(d: &'a Value, path: &str) -> &'a Value {
    for s in d["settings"].as_array().unwrap() {
        if s[0] == path {
            return &s[1];
        }
    }
    panic!("no setting {path}");
}

fn close(a: &Value, b: f64) -> bool {
    (a.as_f64().unwrap() - b).abs() <= 1e-5 * b.abs().max(1.0)
}

fn generate(dir: &Path, extra: &[&str]) -> (String, String) {
    let mut args = vec!["cycles", "scene.toml", "-o", "s.py"];
    args.extend_from_slice(extra);
    let o = fumee_in(dir, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("wrote s.py"));
    (
        std::fs::read_to_string(dir.join("s.py")).unwrap(),
        stderr(&o),
    )
}

#[test]
fn overrides_and_units() {
    let d = scene_dir();
    let (script, err) = generate(d.path(), &[]);
    let j = description(&script);
    // Biasing Blender defaults, all overridden.
    assert!(close(setting(&j, "cycles.sample_clamp_indirect"), 0.0));
    assert!(close(setting(&j, "cycles.sample_clamp_direct"), 0.0));
    assert!(close(setting(&j, "cycles.light_sampling_threshold"), 0.0));
    assert_eq!(setting(&j, "cycles.use_adaptive_sampling"), false);
    assert_eq!(setting(&j, "cycles.use_denoising"), false);
    assert_eq!(setting(&j, "render.film_transparent"), false);
    assert_eq!(setting(&j, "view_settings.view_transform"), "Standard");
    assert_eq!(setting(&j, "render.image_settings.file_format"), "OPEN_EXR");
    assert_eq!(setting(&j, "render.image_settings.color_depth"), "32");
    assert_eq!(setting(&j, "render.resolution_percentage"), 100);
    // Point filter = Gaussian of width 0.01.
    assert_eq!(setting(&j, "cycles.pixel_filter_type"), "GAUSSIAN");
    assert!(close(setting(&j, "cycles.filter_width"), 0.01));
    // Samples, seed and bounces from the scene.
    assert_eq!(setting(&j, "cycles.samples"), 77);
    assert_eq!(setting(&j, "cycles.seed"), 5);
    assert_eq!(setting(&j, "cycles.max_bounces"), 12);
    assert_eq!(setting(&j, "cycles.volume_bounces"), 3);
    assert_eq!(setting(&j, "cycles.diffuse_bounces"), 2);
    assert_eq!(setting(&j, "cycles.transparent_max_bounces"), 1024);
    assert_eq!(setting(&j, "render.resolution_x"), 48);
    assert_eq!(setting(&j, "render.resolution_y"), 32);
    // Camera: vertical fit, angle_y = vfov, clip_start 1e-4, looking from -Y.
    let c = &j["camera"];
    assert!(close(&c["angle_y"], 30f64.to_radians()));
    assert!(close(&c["clip_start"], 1e-4));
    assert!(script.contains("cd.sensor_fit = \"VERTICAL\""));
    let m = &c["matrix_world"];
    assert!(close(&m[0][3], 0.0) && close(&m[1][3], -3.0) && close(&m[2][3], 1.0));
    // Column 2 (local +Z) points away from the view direction.
    let f: [f64; 3] = [0.0, 3.0, -0.9];
    let n = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    for (k, fk) in f.iter().enumerate() {
        assert!(close(&m[k][2], -fk / n), "{m}");
    }
    // Lights in Cycles' units.
    let l = j["lights"].as_array().unwrap();
    assert_eq!(l.len(), 3);
    assert_eq!(l[0]["type"], "SUN");
    assert!(close(&l[0]["energy"], 4.0));
    assert!(close(&l[0]["color"][0], 0.25) && close(&l[0]["color"][1], 0.5));
    assert!(close(&l[0]["angle"], 0.0));
    assert!(
        close(&l[0]["matrix_world"][2][2], 1.0),
        "sun's local +Z points to the sun"
    );
    assert_eq!(l[1]["type"], "POINT");
    assert!(close(&l[1]["energy"], 4.0 * PI * 2.5), "{}", l[1]);
    assert!(close(&l[1]["radius"], 0.1));
    assert_eq!(l[2]["type"], "SPOT");
    assert!(close(&l[2]["energy"], 100.0));
    assert!(close(&l[2]["spot_size"], 60f64.to_radians()));
    assert!(close(&l[2]["spot_blend"], 0.2));
    assert!(
        close(&l[2]["matrix_world"][2][2], 1.0),
        "spot shines along local -Z = down"
    );
    // Environment = world background.
    assert!(close(&j["world"]["strength"], 0.3));
    assert!(close(&j["world"]["color"][0], 1.0 / 3.0));
    // Volume: σ_s = 3, σ_a = 1 per unit density, HG 0.4, the object transform, the grid.
    let v = &j["volumes"][0];
    assert_eq!(v["grid"], "density");
    assert!(v["file"].as_str().unwrap().ends_with("volumes/slab.vdb"));
    assert!(close(&v["sigma_s"][0], 3.0) && close(&v["sigma_a"][2], 1.0));
    assert!(close(&v["anisotropy"], 0.4));
    assert!(close(&v["matrix_world"][2][3], 0.5));
    assert_eq!(j["voxel_centre"], "cycles");
    assert!(script.contains("ShaderNodeAttribute") && script.contains("ShaderNodeVolumeScatter"));
    // Quad: Lambert + emission.
    let q = &j["quads"][0];
    assert!(close(&q["albedo"][0], 0.5) && close(&q["emission"][1], 0.5));
    assert!(script.contains("diff.inputs[\"Roughness\"].default_value = 0.0"));
    // Output is absolute; the note names the Blender version the scene matches.
    assert!(Path::new(j["output"].as_str().unwrap()).is_absolute());
    assert!(err.contains("matches Blender 3.4"), "{err}");
    // A point light's radius is a disk facing the shaded point in Blender 4+ too (soft
    // falloff on), and volume densities are per metre of the world.
    assert!(script.contains("ld.use_soft_falloff = True"));
    assert!(script.contains("vol.render.space = \"WORLD\""));
    assert!(script.contains("numpy.bool = bool"));
}

#[test]
fn command_line_overrides_and_valid_python() {
    let d = scene_dir();
    let (script, _) = generate(
        d.path(),
        &["--spp", "9", "--seed", "3", "--output", "x.exr"],
    );
    let j = description(&script);
    assert_eq!(setting(&j, "cycles.samples"), 9);
    assert_eq!(setting(&j, "cycles.seed"), 3);
    assert!(j["output"].as_str().unwrap().ends_with("/x.exr"));
    // The script is valid Python (when python3 is around).
    if let Ok(o) = std::process::Command::new("python3")
        .args(["-c", "import ast,sys; ast.parse(open(sys.argv[1]).read())"])
        .arg(d.path().join("s.py"))
        .output()
    {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
}

#[test]
fn chromatic_extinction_is_warned_about() {
    let d = scene_dir();
    let text = std::fs::read_to_string(d.path().join("scene.toml"))
        .unwrap()
        .replace(
            "density_scale = 4\nalbedo = 0.75",
            "sigma_s = [1, 2, 3]\nsigma_a = 0.5",
        );
    std::fs::write(d.path().join("scene.toml"), text).unwrap();
    let (script, err) = generate(d.path(), &[]);
    assert!(
        err.contains("chromatic") && err.contains("same factor in every channel"),
        "{err}"
    );
    let v = &description(&script)["volumes"][0];
    assert!(close(&v["sigma_s"][2], 3.0) && close(&v["sigma_a"][0], 0.5));
}

#[test]
fn default_voxel_centre_matches_blender_5() {
    let d = scene_dir();
    let text = std::fs::read_to_string(d.path().join("scene.toml"))
        .unwrap()
        .replace("voxel_centre = \"cycles\"\n", "");
    std::fs::write(d.path().join("scene.toml"), text).unwrap();
    let (script, err) = generate(d.path(), &[]);
    assert_eq!(description(&script)["voxel_centre"], "openvdb");
    assert!(err.contains("matches Blender/bpy 5.0"), "{err}");
}

#[test]
fn bad_scene_exits_2_without_a_script() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("bad.toml"), "[camera]\nfov = 500\n").unwrap();
    let o = fumee_in(d.path(), &["cycles", "bad.toml", "-o", "s.py"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.toml"), "{}", stderr(&o));
    assert!(!d.path().join("s.py").exists());
    let o = fumee_in(d.path(), &["cycles", "missing.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.toml"));
    std::fs::write(
        d.path().join("novdb.toml"),
        "[[volume]]\nfile = \"nothere.vdb\"\n",
    )
    .unwrap();
    let o = fumee_in(d.path(), &["cycles", "novdb.toml", "-o", "s.py"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nothere.vdb"), "{}", stderr(&o));
    assert!(!d.path().join("s.py").exists());
}

#[test]
fn denoise_asks_for_openimagedenoise_with_albedo_and_normal_passes() {
    let d = scene_dir();
    let (plain, _) = generate(d.path(), &[]);
    let j = description(&plain);
    assert_eq!(setting(&j, "cycles.use_denoising"), false);
    assert!(j["denoise"].is_null());
    let (script, _) = generate(d.path(), &["--denoise"]);
    let j = description(&script);
    assert_eq!(setting(&j, "cycles.use_denoising"), true);
    let want = [
        ("cycles.denoiser", "OPENIMAGEDENOISE"),
        ("cycles.denoising_input_passes", "RGB_ALBEDO_NORMAL"),
        ("cycles.denoising_prefilter", "ACCURATE"),
    ];
    let got: Vec<(String, String)> = j["denoise"]["settings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s[0].as_str().unwrap().to_string(),
                s[1].as_str().unwrap().to_string(),
            )
        })
        .collect();
    for (k, v) in want {
        assert!(
            got.iter().any(|(gk, gv)| gk == k && gv == v),
            "{k} = {v} missing from {got:?}"
        );
    }
    // The body refuses a Blender without the denoiser before building the scene, and
    // reports the denoising on its result line.
    assert!(script.contains("with_openimagedenoise"));
    let check = script.find("check_denoiser(scene)\n").unwrap();
    assert!(check < script.find("add_world(scene, SCENE").unwrap());
    assert!(script.contains("\"denoised\": denoised"));
}

fn cand(p: &str, explicit: bool) -> (PathBuf, bool) {
    (PathBuf::from(p), explicit)
}

fn order(c: &[fumee::cycles::BpyCandidate]) -> Vec<(PathBuf, bool)> {
    c.iter().map(|c| (c.python.clone(), c.explicit)).collect()
}

#[test]
fn bpy_discovery_order() {
    use fumee::cycles::bpy_candidates;
    use std::ffi::OsStr;
    let venv = "/home/u/.local/share/fumee/bpy-venv/bin/python";
    // FUMEE_BPY_PYTHON, then the venv under HOME, then python3.
    let c = bpy_candidates(
        Some(OsStr::new("/opt/py")),
        None,
        Some(OsStr::new("/home/u")),
    );
    assert_eq!(
        order(&c),
        [
            cand("/opt/py", true),
            cand(venv, false),
            cand("python3", false)
        ]
    );
    // Unset or empty FUMEE_BPY_PYTHON: the venv first.
    for unset in [None, Some(OsStr::new(""))] {
        let c = bpy_candidates(unset, None, Some(OsStr::new("/home/u")));
        assert_eq!(order(&c), [cand(venv, false), cand("python3", false)]);
    }
    // FUMEE_BPY_VENV (where scripts/install-deps --bpy put it) replaces the default venv.
    let c = bpy_candidates(
        None,
        Some(OsStr::new("/srv/v")),
        Some(OsStr::new("/home/u")),
    );
    assert_eq!(
        order(&c),
        [cand("/srv/v/bin/python", true), cand("python3", false)]
    );
    // No HOME: python3 only.
    assert_eq!(
        order(&bpy_candidates(None, None, None)),
        [cand("python3", false)]
    );
}

#[test]
fn bpy_discovery_takes_the_first_that_imports_and_stops_at_a_broken_explicit_one() {
    use fumee::cycles::{bpy_candidates, discover_bpy};
    use std::ffi::OsStr;
    let c = bpy_candidates(
        Some(OsStr::new("/opt/py")),
        None,
        Some(OsStr::new("/home/u")),
    );
    // Only python3 imports bpy: the venv is skipped, python3 found.
    let only_python3 = |p: &Path| {
        if p == Path::new("python3") {
            Ok("5.0.1".to_string())
        } else {
            Err("no such file".to_string())
        }
    };
    let found = discover_bpy(&c[1..], only_python3).unwrap();
    assert_eq!(found.python, PathBuf::from("python3"));
    assert_eq!(found.version, "5.0.1");
    // A FUMEE_BPY_PYTHON that cannot import bpy is an error, not a silent fallback.
    let e = discover_bpy(&c, only_python3).unwrap_err();
    assert!(
        e.contains("/opt/py") && e.contains("FUMEE_BPY_PYTHON") && e.contains("no such file"),
        "{e}"
    );
    // Every candidate importing bpy: FUMEE_BPY_PYTHON wins.
    let found = discover_bpy(&c, |_| Ok("5.0.1".to_string())).unwrap();
    assert_eq!(found.python, PathBuf::from("/opt/py"));
    // None: the error lists what was tried and how to install bpy.
    let e = discover_bpy(&c[1..], |_| Err("cannot import bpy".to_string())).unwrap_err();
    assert!(
        e.contains("bpy-venv/bin/python") && e.contains("python3"),
        "{e}"
    );
    assert!(e.contains("scripts/install-deps --bpy"), "{e}");
}

/// A Python interpreter script whose `bpy` is a minimal stand-in for a Blender built
/// without OpenImageDenoise (only what the script touches before its denoiser check).
fn python_without_oidn(dir: &Path) -> Option<PathBuf> {
    let ok = std::process::Command::new("python3")
        .args(["-c", "pass"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        return None;
    }
    let lib = dir.join("fakelib");
    std::fs::create_dir_all(lib.join("bpy")).unwrap();
    std::fs::write(
        lib.join("bpy/__init__.py"),
        r#"from types import SimpleNamespace as N
app = N(version=(3, 4, 1), version_string="3.4.1", binary_path="/fake/blender-3.4")
ops = N(wm=N(read_factory_settings=lambda **k: None))
context = N(scene=N(render=N(engine="BLENDER_EEVEE")))
"#,
    )
    .unwrap();
    std::fs::write(lib.join("mathutils.py"), "Matrix = list\n").unwrap();
    std::fs::write(lib.join("_cycles.py"), "with_openimagedenoise = False\n").unwrap();
    let py = dir.join("python-without-oidn");
    std::fs::write(
        &py,
        format!(
            "#!/bin/sh\nPYTHONPATH='{}' exec python3 \"$@\"\n",
            lib.display()
        ),
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&py, std::fs::Permissions::from_mode(0o755)).unwrap();
    Some(py)
}

#[test]
fn denoise_without_openimagedenoise_exits_2_without_an_image() {
    let d = scene_dir();
    let Some(py) = python_without_oidn(d.path()) else {
        eprintln!("skipped: no python3");
        return;
    };
    let run = |python: &Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_fumee"))
            .current_dir(d.path())
            .env("FUMEE_BPY_PYTHON", python)
            .args([
                "cycles",
                "scene.toml",
                "-o",
                "s.py",
                "--run",
                "--bpy",
                "--denoise",
                "--output",
                "out.exr",
            ])
            .output()
            .unwrap()
    };
    let o = run(&py);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("OpenImageDenoise") && e.contains("3.4.1") && e.contains("--bpy"),
        "{e}"
    );
    assert!(!d.path().join("out.exr").exists());
    // FUMEE_BPY_PYTHON naming nothing: exit 2 with how to install bpy.
    let o = run(&d.path().join("no-such-python"));
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("FUMEE_BPY_PYTHON")
            && e.contains("no such file")
            && e.contains("scripts/install-deps --bpy"),
        "{e}"
    );
}
