//! A generated corpus of scene files: every numeric key of the scene format set in turn
//! to 0, −1, NaN, +inf and 1e30 in a small valid scene (the bundled blob, 8×6, 1 spp).
//! Each render must either exit 0 with a finite image, or exit 2 with a message naming
//! the key and write nothing; and finish within a time bound.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Longest a case may take (the valid base scene renders in well under a second).
const TIME_LIMIT: Duration = Duration::from_secs(20);

/// The base scene: `@KEY@` marks where each key's value goes, with its default after it.
/// Keys are (table label, key, default, shape).
#[derive(Clone, Copy)]
enum Shape {
    /// A number.
    Scalar,
    /// An RGB given as one number (grey).
    Grey,
    /// Three numbers, each set to the value.
    Vec3,
    /// Two numbers, each set to the value.
    Vec2,
    /// Four numbers (a matrix row), each set to the value.
    Vec4,
}

/// Which variant of the base scene a key lives in.
#[derive(Clone, Copy, PartialEq)]
enum Base {
    Path,
    Single,
    Cached,
    SigmaPair,
    Matrix,
}

struct Key {
    base: Base,
    /// The line in the base scene, `key = default`.
    line: &'static str,
    name: &'static str,
    shape: Shape,
}

const fn key(base: Base, line: &'static str, name: &'static str, shape: Shape) -> Key {
    Key {
        base,
        line,
        name,
        shape,
    }
}

use Base::*;
use Shape::*;

/// Every numeric key of the format read by `fumee render` (the `[sequence]` table is
/// read by `fumee sequence` only and is left out).
const KEYS: &[Key] = &[
    key(Path, "position = [0, -3.5, 0.5]", "position", Vec3),
    key(Path, "look_at = [0, 0, 0]", "look_at", Vec3),
    key(Path, "up = [0, 0, 1]", "up", Vec3),
    key(Path, "fov = 40", "fov", Scalar),
    key(Path, "resolution = [8, 6]", "resolution", Vec2),
    key(Path, "spp = 1", "spp", Scalar),
    key(Path, "edge_spp = 2", "edge_spp", Scalar),
    key(Path, "seed = 1", "seed", Scalar),
    key(Path, "max_bounces = 8", "max_bounces", Scalar),
    key(Path, "volume_bounces = 8", "volume_bounces", Scalar),
    key(Path, "surface_bounces = 8", "surface_bounces", Scalar),
    key(Path, "exposure = 0", "exposure", Scalar),
    key(Path, "threads = 1", "threads", Scalar),
    key(Single, "step_voxels = 1", "step_voxels", Scalar),
    key(
        Single,
        "shadow_step_voxels = 1",
        "shadow_step_voxels",
        Scalar,
    ),
    key(Path, "density_scale = 10", "density_scale", Scalar),
    key(Path, "albedo = 0.8", "albedo", Grey),
    key(SigmaPair, "sigma_s = 8", "sigma_s", Grey),
    key(SigmaPair, "sigma_a = 2", "sigma_a", Grey),
    key(Path, "anisotropy = 0.2", "anisotropy", Scalar),
    key(Path, "translate = [0, 0, 0]", "translate", Vec3),
    key(Path, "rotate_deg = [0, 0, 10]", "rotate_deg", Vec3),
    key(Path, "scale = 1", "scale", Scalar),
    key(Path, "scale_axes = [1, 1, 1]", "scale", Vec3),
    key(Matrix, "matrix_row = [1, 0, 0, 0]", "matrix", Vec4),
    key(Path, "emission_scale = 0.1", "scale", Scalar),
    key(Path, "emission_colour = 1", "colour", Grey),
    key(
        Path,
        "direction_to_sun = [0.3, -0.4, 0.87]",
        "direction_to_sun",
        Vec3,
    ),
    key(Path, "irradiance = 3", "irradiance", Grey),
    key(Path, "angle_deg = 1", "angle_deg", Scalar),
    key(Path, "point_position = [1, -1, 1]", "position", Vec3),
    key(Path, "point_power = 10", "power", Grey),
    key(Path, "point_radius = 0.1", "radius", Scalar),
    key(Path, "spot_position = [-1, -1, 1]", "position", Vec3),
    key(Path, "spot_direction = [1, 1, -1]", "direction", Vec3),
    key(Path, "spot_intensity = 1", "intensity", Grey),
    key(Path, "spot_radius = 0", "radius", Scalar),
    key(Path, "cone_deg = 45", "cone_deg", Scalar),
    key(Path, "blend = 0.15", "blend", Scalar),
    key(Path, "radiance = 0.03", "radiance", Grey),
    key(Path, "corner = [-2, -2, -1]", "corner", Vec3),
    key(Path, "edge_u = [4, 0, 0]", "edge_u", Vec3),
    key(Path, "edge_v = [0, 4, 0]", "edge_v", Vec3),
    key(Path, "quad_albedo = 0.5", "albedo", Grey),
    key(Path, "quad_emission = 0", "emission", Grey),
    key(Cached, "records_per_step = 1", "records_per_step", Scalar),
    key(Cached, "max_iterations = 4", "max_iterations", Scalar),
    key(Cached, "variability = 0.05", "variability", Scalar),
    key(Cached, "bisections = 4", "bisections", Scalar),
    key(Cached, "directions = 16", "directions", Scalar),
    key(Cached, "threshold = 0.1", "threshold", Scalar),
    key(
        Cached,
        "temporal_tolerance = 0.05",
        "temporal_tolerance",
        Scalar,
    ),
    key(Cached, "max_halvings = 4", "max_halvings", Scalar),
    key(Cached, "max_radius_voxels = 8", "max_radius_voxels", Scalar),
    key(
        Cached,
        "anisotropic_radius_voxels = 3",
        "anisotropic_radius_voxels",
        Scalar,
    ),
    key(
        Cached,
        "emission_radius_voxels = 3",
        "emission_radius_voxels",
        Scalar,
    ),
    key(
        Cached,
        "max_optical_radius = 1",
        "max_optical_radius",
        Scalar,
    ),
    key(Cached, "max_records = 10000", "max_records", Scalar),
    key(
        Cached,
        "surface_directions = 16",
        "surface_directions",
        Scalar,
    ),
    key(
        Cached,
        "surface_light_samples = 4",
        "surface_light_samples",
        Scalar,
    ),
    key(
        Cached,
        "surface_threshold = 0.1",
        "surface_threshold",
        Scalar,
    ),
    key(
        Cached,
        "surface_alpha_max = 20",
        "surface_alpha_max",
        Scalar,
    ),
    key(
        Cached,
        "surface_min_radius = 0.005",
        "surface_min_radius",
        Scalar,
    ),
    key(
        Cached,
        "surface_max_radius = 0.2",
        "surface_max_radius",
        Scalar,
    ),
    key(
        Cached,
        "surface_shape_shadow_rays = 4",
        "surface_shape_shadow_rays",
        Scalar,
    ),
];

/// The scene text of `base` with the key line `line` given `value` (every other key at
/// its default). Lines of the template are written `name = default`; the helper names
/// (`point_position`, `scale_axes`, ...) map to the real key of their table.
fn scene(base: Base, line: &str, value: &str, vdb: &str) -> String {
    let method = match base {
        Single => "single",
        Cached => "cached",
        _ => "path",
    };
    let volume_optics = if base == SigmaPair {
        "sigma_s = 8\nsigma_a = 2"
    } else {
        "density_scale = 10\nalbedo = 0.8"
    };
    let transform = match base {
        Matrix => "matrix = [matrix_row, [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]".to_string(),
        _ => "translate = [0, 0, 0]\nrotate_deg = [0, 0, 10]\nscale = 1".to_string(),
    };
    let anisotropy = "0.2";
    let mut cache = String::new();
    if base == Cached {
        cache = "[cache]\nsurfaces = \"aric\"\n".to_string();
        for k in KEYS.iter().filter(|k| k.base == Cached) {
            cache += k.line;
            cache += "\n";
        }
    }
    let template = format!(
        "[camera]
position = [0, -3.5, 0.5]
look_at = [0, 0, 0]
up = [0, 0, 1]
fov = 40
resolution = [8, 6]
[render]
method = \"{method}\"
spp = 1
edge_spp = 2
seed = 1
max_bounces = 8
volume_bounces = 8
surface_bounces = 8
exposure = 0
threads = 1
step_voxels = 1
shadow_step_voxels = 1
output = \"img.exr\"
[[volume]]
file = {vdb:?}
{volume_optics}
anisotropy = {anisotropy}
[volume.transform]
{transform}
[volume.emission]
grid = \"density\"
emission_scale = 0.1
emission_colour = 1
[[light]]
type = \"sun\"
direction_to_sun = [0.3, -0.4, 0.87]
irradiance = 3
angle_deg = 1
[[light]]
type = \"point\"
point_position = [1, -1, 1]
point_power = 10
point_radius = 0.1
[[light]]
type = \"spot\"
spot_position = [-1, -1, 1]
spot_direction = [1, 1, -1]
spot_intensity = 1
spot_radius = 0
cone_deg = 45
blend = 0.15
[[light]]
type = \"environment\"
radiance = 0.03
[[quad]]
corner = [-2, -2, -1]
edge_u = [4, 0, 0]
edge_v = [0, 4, 0]
quad_albedo = 0.5
quad_emission = 0
{cache}"
    );
    let (lname, _) = line.split_once(" = ").unwrap();
    let mut out = String::new();
    for l in template.lines() {
        let name = l.split_once(" = ").map_or(l, |(n, _)| n);
        let text = if l == line {
            format!("{name} = {value}")
        } else if name == "matrix" && lname == "matrix_row" {
            l.replace("matrix_row", value)
        } else if name == "matrix" {
            l.replace("matrix_row", "[1, 0, 0, 0]")
        } else {
            l.to_string()
        };
        // Map the helper names to the keys of their tables.
        let real = match text.split_once(" = ").map(|(n, _)| n) {
            Some("point_position" | "spot_position") => Some("position"),
            Some("point_power") => Some("power"),
            Some("point_radius" | "spot_radius") => Some("radius"),
            Some("spot_direction") => Some("direction"),
            Some("spot_intensity") => Some("intensity"),
            Some("quad_albedo") => Some("albedo"),
            Some("quad_emission") => Some("emission"),
            Some("emission_scale") => Some("scale"),
            Some("emission_colour") => Some("colour"),
            Some("scale_axes") => Some("scale"),
            _ => None,
        };
        match real {
            Some(r) => {
                let (_, v) = text.split_once(" = ").unwrap();
                out += &format!("{r} = {v}\n");
            }
            None => {
                out += &text;
                out += "\n";
            }
        }
    }
    // `scale_axes` is an alternative to `scale`: keep one of them.
    if lname == "scale_axes" {
        out = out.replacen("scale = 1\n", "", 1);
        out = out.replacen(
            "rotate_deg = [0, 0, 10]\n",
            &format!("rotate_deg = [0, 0, 10]\nscale = {value}\n"),
            1,
        );
    }
    out
}

/// The value text of `v` for a key of `shape`.
fn value(shape: Shape, v: &str) -> String {
    match shape {
        Scalar | Grey => v.to_string(),
        Vec3 => format!("[{v}, {v}, {v}]"),
        Vec2 => format!("[{v}, {v}]"),
        Vec4 => format!("[{v}, {v}, {v}, {v}]"),
    }
}

/// Runs one case in `dir`; returns a description of what went wrong, if anything.
fn run_case(dir: &Path, k: &Key, v: &str) -> Option<String> {
    let vdb = concat!(env!("CARGO_MANIFEST_DIR"), "/volumes/blob.vdb");
    let text = scene(k.base, k.line, &value(k.shape, v), vdb);
    std::fs::write(dir.join("scene.toml"), &text).unwrap();
    let start = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_fumee"))
        .current_dir(dir)
        .args(["render", "scene.toml"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > TIME_LIMIT {
            child.kill().unwrap();
            child.wait().unwrap();
            return Some(format!(
                "{} = {v}: still running after {TIME_LIMIT:?}",
                k.line
            ));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let case = format!("{} -> {v}", k.line);
    if err.contains("panicked") {
        return Some(format!("{case}: panic: {err}"));
    }
    let mut written: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "scene.toml")
        .collect();
    written.sort();
    match status.code() {
        Some(0) => {
            let img = match fumee::film::read_exr(dir.join("img.exr")) {
                Ok(i) => i,
                Err(e) => return Some(format!("{case}: exit 0 but no image: {e}")),
            };
            if let Some(p) = img.pixels.iter().find(|p| p.iter().any(|c| !c.is_finite())) {
                return Some(format!("{case}: exit 0 with a non-finite pixel {p:?}"));
            }
            for n in written {
                std::fs::remove_file(dir.join(n)).unwrap();
            }
            None
        }
        Some(2) => {
            if !err.contains(k.name) {
                return Some(format!("{case}: exit 2 without naming '{}': {err}", k.name));
            }
            if !written.is_empty() {
                return Some(format!("{case}: exit 2 but wrote {written:?}"));
            }
            None
        }
        c => Some(format!("{case}: exit {c:?}: {err}")),
    }
}

#[test]
fn every_numeric_key_at_extreme_values_renders_or_is_refused_by_name() {
    const VALUES: [&str; 5] = ["0", "-1", "nan", "inf", "1e30"];
    // The base scenes themselves render.
    let cases: Vec<(&Key, &str)> = KEYS
        .iter()
        .flat_map(|k| VALUES.iter().map(move |v| (k, *v)))
        .collect();
    for base in [Path, Single, Cached, SigmaPair, Matrix] {
        let k = KEYS.iter().find(|k| k.base == base).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let default = k.line.split_once(" = ").unwrap().1;
        let text = scene(
            base,
            k.line,
            default,
            concat!(env!("CARGO_MANIFEST_DIR"), "/volumes/blob.vdb"),
        );
        std::fs::write(dir.path().join("scene.toml"), &text).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_fumee"))
            .current_dir(dir.path())
            .args(["render", "scene.toml"])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "base scene:\n{text}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let next = Mutex::new(0usize);
    let failures = Mutex::new(Vec::new());
    let workers = 4;
    let start = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                let dir = tempfile::tempdir().unwrap();
                loop {
                    let i = {
                        let mut n = next.lock().unwrap();
                        *n += 1;
                        *n - 1
                    };
                    let Some((k, v)) = cases.get(i) else { break };
                    if let Some(f) = run_case(dir.path(), k, v) {
                        failures.lock().unwrap().push(f);
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    eprintln!(
        "{} cases in {:.1} s",
        cases.len(),
        start.elapsed().as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}
