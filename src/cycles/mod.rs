//! Side by side with Blender Cycles.
//!
//! * [`generate`] writes a Blender Python script that builds a fumee scene in Cycles with
//!   every default that biases a comparison overridden (see `shared/docs/CYCLES.md`): the
//!   scene is described by a JSON literal `SCENE` at the top of the script (camera, lights,
//!   volumes, surfaces, and the list of `[setting path, value, required]` overrides), and a
//!   fixed Python body (`script_body.py`) builds and renders it into a linear float EXR.
//! * [`run`] runs the script with `blender -b` or with the `bpy` Python module (found by
//!   [`find_bpy_runner`]: `$FUMEE_BPY_PYTHON`, the venv of `scripts/install-deps --bpy`,
//!   `python3`). With [`ScriptOptions::denoise`] the image is Cycles' OpenImageDenoise
//!   output ([`DENOISER`]); a Blender built without it stops before rendering
//!   ([`CyclesError::Unsupported`]).
//! * [`compare`] is `fumee compare`: metrics, masks, difference pictures.
//!
//! Conventions that map 1:1 (measured in CYCLES.md): sun `energy = E`, point/spot
//! `energy = 4π·I`, `shadow_soft_size = radius` with soft falloff on (Blender 4+: a disk
//! facing the shaded point, as fumee and Cycles 3.4; without it a sphere, `E = I/d²`
//! instead of `I/(d² + r²)` on axis), environment = world background radiance, Lambert =
//! Diffuse BSDF with roughness 0, emission = Emission shader, camera with
//! `sensor_fit = VERTICAL` and `angle_y = vfov`, `σ_s = C_s·D_s`, `σ_a = (1−C_a)·D_a` with
//! the density wired from an Attribute node reading the grid and the volume's render space
//! `WORLD` (densities per metre whatever the object's scale), bounce limits with the same
//! meaning. Voxel centres: Cycles 3.4 samples voxel i at i+½ (fumee `voxel_centre =
//! "cycles"`), Cycles 5.0 at i (fumee's default `"openvdb"`).

pub mod cli;
pub mod compare;

use crate::scene::file::{Rgb, VoxelCentreSpec};
use crate::scene::{Light, Method, PixelFilter, Scene, SceneError, SceneFile, object_transform};
use glam::{DAffine3, Vec3};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The fixed Python part of every generated script.
pub const SCRIPT_BODY: &str = include_str!("script_body.py");

/// Cycles' upper limit of every bounce setting.
const CYCLES_MAX_BOUNCES: u32 = 1024;

/// Why a script cannot be generated or run.
#[derive(Debug, thiserror::Error)]
pub enum CyclesError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
    #[error("{0}")]
    Run(String),
    /// The Blender that ran lacks something the options ask for (e.g. `--denoise` on a
    /// Blender built without OpenImageDenoise): the script stopped before rendering.
    #[error("{0}")]
    Unsupported(String),
}

/// Options of `fumee cycles`.
#[derive(Clone, Debug, Default)]
pub struct ScriptOptions {
    /// Samples per pixel (default: the scene's).
    pub spp: Option<u32>,
    /// Seed (default: the scene's).
    pub seed: Option<u64>,
    /// The EXR Cycles writes (default `<stem>_cycles.exr` in the current folder).
    pub output: Option<PathBuf>,
    /// Denoise the beauty with OpenImageDenoise ([`DENOISER`]); the script refuses to run
    /// on a Blender built without it (Debian's 3.4).
    pub denoise: bool,
}

/// The denoiser `--denoise` asks Cycles for: OpenImageDenoise fed the albedo and normal
/// passes (`RGB_ALBEDO_NORMAL`), with the auxiliary passes prefiltered (`ACCURATE`,
/// Blender's default: they are denoised first so that their own noise does not pass into
/// the image). Each entry is `[setting path under scene, value]`; the script sets and
/// reads back every one and refuses to run when one is missing.
pub const DENOISER: [(&str, &str); 3] = [
    ("cycles.denoiser", "OPENIMAGEDENOISE"),
    ("cycles.denoising_input_passes", "RGB_ALBEDO_NORMAL"),
    ("cycles.denoising_prefilter", "ACCURATE"),
];

/// A generated script and what the user must know about it.
#[derive(Clone, Debug)]
pub struct Script {
    pub text: String,
    /// Every approximation made (features without an exact Cycles equivalent).
    pub warnings: Vec<String>,
    /// The voxel-centre convention of the scene's volumes (None without volumes; the first
    /// volume's when they differ, with a warning).
    pub voxel_centre: Option<VoxelCentreSpec>,
    /// The EXR the script writes (absolute).
    pub output: PathBuf,
    /// The `SCENE` description embedded in the script.
    pub description: Value,
    /// Every file the scene reads ([`Scene::inputs`]).
    pub inputs: Vec<PathBuf>,
}

fn invalid(path: &Path, message: impl Into<String>) -> CyclesError {
    CyclesError::Invalid {
        path: path.display().to_string(),
        message: message.into(),
    }
}

/// Row-major 4×4 of an affine map (Blender's `Matrix(rows)`).
fn rows(m: DAffine3) -> Value {
    let c = [m.matrix3.x_axis, m.matrix3.y_axis, m.matrix3.z_axis];
    let t = m.translation;
    json!([
        [c[0].x, c[1].x, c[2].x, t.x],
        [c[0].y, c[1].y, c[2].y, t.y],
        [c[0].z, c[1].z, c[2].z, t.z],
        [0.0, 0.0, 0.0, 1.0]
    ])
}

/// A frame whose local +Z is `z` (unit), at `origin`.
fn frame_z(z: Vec3, origin: Vec3) -> DAffine3 {
    let z = z.as_dvec3().normalize();
    let helper = if z.x.abs() < 0.9 {
        glam::DVec3::X
    } else {
        glam::DVec3::Y
    };
    let x = helper.cross(z).normalize();
    let y = z.cross(x);
    DAffine3::from_cols(x, y, z, origin.as_dvec3())
}

/// Blender colour + energy of an RGB quantity: `energy = max`, `color = rgb / max`.
fn colour_energy(v: Vec3) -> (Vec3, f32) {
    let m = v.max_element();
    if m > 0.0 {
        (v / m, m)
    } else {
        (Vec3::ONE, 0.0)
    }
}

fn is_grey(v: Vec3) -> bool {
    v.max_element() - v.min_element() <= 1e-6 * v.max_element().abs()
}

pub(crate) fn vc_name(v: VoxelCentreSpec) -> &'static str {
    match v {
        VoxelCentreSpec::Openvdb => "openvdb",
        VoxelCentreSpec::Cycles => "cycles",
    }
}

/// The fumee voxel-centre convention a Blender version needs (measured for 3.4 and 5.0).
pub fn voxel_centre_for_blender(major: u32, minor: u32) -> VoxelCentreSpec {
    if (major, minor) >= (5, 0) {
        VoxelCentreSpec::Openvdb
    } else {
        VoxelCentreSpec::Cycles
    }
}

/// A human sentence on which Blender a convention matches.
pub fn voxel_centre_note(v: Option<VoxelCentreSpec>) -> String {
    match v {
        None => "the scene has no volume: the voxel-centre convention does not matter".into(),
        Some(VoxelCentreSpec::Openvdb) => "the scene's volumes use voxel_centre = \"openvdb\" (voxel i at index i): this matches Blender/bpy 5.0; for Debian's Blender 3.4 set voxel_centre = \"cycles\" in every [[volume]]".into(),
        Some(VoxelCentreSpec::Cycles) => "the scene's volumes use voxel_centre = \"cycles\" (voxel i at index i+1/2): this matches Blender 3.4; for Blender/bpy 5.0 remove it (default \"openvdb\")".into(),
    }
}

/// Parses the scene file again (the script needs file names, grid names and object
/// transforms, which [`Scene`] does not keep).
fn parse_spec(path: &Path) -> Result<SceneFile, CyclesError> {
    Ok(crate::scene::read_scene_file(path)?)
}

/// Generates the Blender script for the scene file (or bare `.vdb`) at `path`.
/// The scene is fully loaded first, so every error fumee would report is reported here.
pub fn generate(path: &Path, opts: &ScriptOptions) -> Result<Script, CyclesError> {
    let scene = Scene::load(path)?;
    let spec = parse_spec(path)?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let resolve = |p: &Path| -> PathBuf {
        let p = if p.is_absolute() {
            p.to_path_buf()
        } else {
            base.join(p)
        };
        std::path::absolute(&p).unwrap_or(p)
    };
    let mut warnings: Vec<String> = scene.warnings.clone();

    // Render settings.
    let spp = opts.spp.unwrap_or(scene.settings.spp);
    if spp == 0 || spp > 1_000_000 {
        return Err(invalid(
            path,
            format!("--spp must be in [1, 1000000] (got {spp})"),
        ));
    }
    let seed = opts.seed.unwrap_or(scene.settings.seed) % 2_147_483_647;
    let s = &scene.settings;
    match s.method {
        Method::Path => {}
        Method::Single => warnings.push(
            "render.method = \"single\" is not carried over: the script renders full multiple scattering (Cycles path tracing), not the single-scattering preview".into(),
        ),
        Method::Cached => warnings.push(
            "render.method = \"cached\" is not carried over: the script renders Cycles path tracing, the unbiased reference the cache approximates".into(),
        ),
    }
    if s.edge_spp > spp {
        warnings.push(format!(
            "render.edge_spp = {} is not carried over: Cycles renders {spp} samples in every pixel",
            s.edge_spp
        ));
    }
    let mut bounce = |what: &str, n: u32| -> u32 {
        if n > CYCLES_MAX_BOUNCES {
            warnings.push(format!(
                "render.{what} = {n} is above Cycles' limit; Cycles uses {CYCLES_MAX_BOUNCES}"
            ));
        }
        n.min(CYCLES_MAX_BOUNCES)
    };
    let max_b = bounce("max_bounces", s.max_bounces);
    let vol_b = bounce("volume_bounces", s.volume_bounces);
    let surf_b = bounce("surface_bounces", s.surface_bounces);
    let cam = &scene.camera;
    let (filter, width) = match cam.filter {
        PixelFilter::Box => ("BOX", 1.0),
        PixelFilter::Point => ("GAUSSIAN", 0.01),
    };
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    let output = opts
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{stem}_cycles.exr")));
    let output = std::path::absolute(&output).unwrap_or(output);
    let settings = json!([
        ["cycles.device", "CPU", true],
        ["cycles.samples", spp, true],
        ["cycles.seed", seed, true],
        ["cycles.use_animated_seed", false, false],
        ["cycles.use_adaptive_sampling", false, true],
        ["cycles.light_sampling_threshold", 0.0, true],
        ["cycles.sample_clamp_direct", 0.0, true],
        ["cycles.sample_clamp_indirect", 0.0, true],
        ["cycles.max_bounces", max_b, true],
        ["cycles.volume_bounces", vol_b, true],
        ["cycles.diffuse_bounces", surf_b, true],
        ["cycles.glossy_bounces", surf_b, true],
        ["cycles.transmission_bounces", surf_b, true],
        ["cycles.transparent_max_bounces", CYCLES_MAX_BOUNCES, true],
        ["cycles.min_light_bounces", 0, false],
        ["cycles.min_transparent_bounces", 0, false],
        ["cycles.caustics_reflective", true, false],
        ["cycles.caustics_refractive", true, false],
        ["cycles.blur_glossy", 0.0, false],
        ["cycles.use_denoising", opts.denoise, true],
        ["cycles.use_preview_denoising", false, false],
        ["cycles.use_guiding", false, false],
        ["cycles.pixel_filter_type", filter, true],
        ["cycles.filter_width", width, true],
        ["cycles.volume_step_rate", 1.0, false],
        ["cycles.volume_max_steps", 1024, false],
        ["cycles.film_exposure", 1.0, false],
        ["render.resolution_x", cam.width, true],
        ["render.resolution_y", cam.height, true],
        ["render.resolution_percentage", 100, true],
        ["render.pixel_aspect_x", 1.0, true],
        ["render.pixel_aspect_y", 1.0, true],
        ["render.use_border", false, true],
        ["render.use_motion_blur", false, false],
        ["render.film_transparent", false, true],
        ["render.dither_intensity", 0.0, false],
        ["view_settings.view_transform", "Standard", true],
        ["view_settings.look", "None", false],
        ["view_settings.exposure", 0.0, true],
        ["view_settings.gamma", 1.0, true],
        ["render.image_settings.file_format", "OPEN_EXR", true],
        ["render.image_settings.color_mode", "RGB", true],
        ["render.image_settings.color_depth", "32", true],
        ["render.image_settings.exr_codec", "ZIP", false]
    ]);

    // Camera: matrix columns (r, u, −f) at the camera position.
    let f = (cam.look_at - cam.position).normalize();
    let r = f.cross(cam.up).normalize();
    let u = r.cross(f);
    let cam_m = DAffine3::from_cols(
        r.as_dvec3(),
        u.as_dvec3(),
        (-f).as_dvec3(),
        cam.position.as_dvec3(),
    );
    let camera = json!({
        "matrix_world": rows(cam_m),
        "angle_y": cam.fov,
        "vfov_deg": cam.fov.to_degrees(),
        "resolution": [cam.width, cam.height],
        "clip_start": 1e-4,
        "clip_end": 1e8,
        "pixel_filter": filter,
    });

    // Lights.
    let mut world = Vec3::ZERO;
    let mut lights = Vec::new();
    let four_pi = 4.0 * std::f32::consts::PI;
    for (n, l) in scene.lights.lights.iter().enumerate() {
        if let Light::Point {
            profile: Some(p), ..
        }
        | Light::Spot {
            profile: Some(p), ..
        } = l
        {
            return Err(invalid(
                path,
                format!(
                    "light[{n}] has the IES profile {}: IES lights are not exported to Cycles (fumee does not reproduce Blender's IES texture normalisation); compare without the profile",
                    p.profile.source
                ),
            ));
        }
        match *l {
            Light::Sun {
                to_sun,
                irradiance,
                cos_half,
            } => {
                let (color, energy) = colour_energy(irradiance);
                lights.push(json!({
                    "type": "SUN", "energy": energy, "color": color.to_array(),
                    "angle": 2.0 * cos_half.clamp(-1.0, 1.0).acos(),
                    "irradiance": irradiance.to_array(),
                    "matrix_world": rows(frame_z(to_sun, Vec3::ZERO)),
                }));
            }
            Light::Point {
                position,
                intensity,
                radius,
                ..
            } => {
                let (color, energy) = colour_energy(intensity * four_pi);
                lights.push(json!({
                    "type": "POINT", "energy": energy, "color": color.to_array(),
                    "radius": radius, "intensity": intensity.to_array(),
                    "matrix_world": rows(DAffine3::from_translation(position.as_dvec3())),
                }));
            }
            Light::Spot {
                position,
                axis,
                intensity,
                radius,
                cos_outer,
                smooth,
                ..
            } => {
                let (color, energy) = colour_energy(intensity * four_pi);
                let blend = if cos_outer < 1.0 {
                    smooth / (1.0 - cos_outer)
                } else {
                    0.0
                };
                lights.push(json!({
                    "type": "SPOT", "energy": energy, "color": color.to_array(),
                    "radius": radius, "intensity": intensity.to_array(),
                    "spot_size": 2.0 * cos_outer.clamp(-1.0, 1.0).acos(),
                    "spot_blend": blend,
                    // Blender lights shine along local −Z.
                    "matrix_world": rows(frame_z(-axis, position)),
                }));
            }
            Light::Environment { radiance } => world += radiance,
            Light::EmissiveSurfaces => {}
        }
        let _ = n;
    }
    let (wc, ws) = colour_energy(world);
    let world = json!({ "color": wc.to_array(), "strength": ws });

    // Volumes.
    let mut volumes = Vec::new();
    let mut voxel_centre = None;
    for (n, (v, m)) in spec.volumes.iter().zip(&scene.media).enumerate() {
        let what = format!("volume[{n}]");
        let vc = v.voxel_centre.unwrap_or_default();
        match voxel_centre {
            None => voxel_centre = Some(vc),
            Some(first) if first != vc => warnings.push(format!(
                "{what}: voxel_centre = \"{}\" differs from volume[0]'s \"{}\": one of them is half a voxel off in Cycles",
                vc_name(vc),
                vc_name(first)
            )),
            _ => {}
        }
        let obj = object_transform(path, &what, v.transform.as_ref())?;
        let st = m.sigma_t_scale;
        let ss = m.sigma_s_scale;
        let sa = (st - ss).max(Vec3::ZERO);
        if !is_grey(st) {
            warnings.push(format!(
                "{what}: σ_t = {:?}/m per unit density is chromatic. The script sets σ_s and σ_a exactly (Volume Scatter + Volume Absorption), but Cycles 3.4's ray marching then over-estimates the transmittance by the same factor in every channel (+1.3% to +2.4% measured, CYCLES.md); use grey σ_t for a quantitative comparison",
                st.to_array()
            ));
        }
        if v.sanitize.unwrap_or(false) {
            warnings.push(format!(
                "{what}: sanitize = true: fumee replaces NaN/inf voxels by 0, but Blender reads the file as it is"
            ));
        }
        let emission = m.emission.as_ref().map(|e| {
            warnings.push(format!(
                "{what}.emission: approximated by a volume Emission shader of strength scale·colour·grid (W/(m³·sr)); this mapping is not verified against Cycles"
            ));
            json!({
                "grid": v.emission.as_ref().map(|s| s.grid.clone()).unwrap_or_default(),
                "scale": e.scale.to_array(),
            })
        });
        volumes.push(json!({
            "file": resolve(&v.file).display().to_string(),
            "grid": v.grid.clone().unwrap_or_else(|| "density".into()),
            "matrix_world": rows(obj),
            "sigma_s": ss.to_array(),
            "sigma_a": sa.to_array(),
            "sigma_t": st.to_array(),
            "anisotropy": m.g,
            "emission": emission,
            "voxel_centre": vc_name(vc),
        }));
    }

    // Surfaces.
    let mut gltf = Vec::new();
    for (n, s) in spec.surfaces.iter().enumerate() {
        let m = object_transform(path, &format!("surface[{n}]"), s.transform.as_ref())?;
        gltf.push(json!({
            "file": resolve(&s.file).display().to_string(),
            "matrix_world": rows(m),
        }));
    }
    if !spec.surfaces.is_empty() {
        warnings.push("glTF surfaces: every imported material becomes a Diffuse BSDF (roughness 0) of its base colour (texture links kept) plus an Emission shader; Cycles emits from both sides of a surface, fumee only from the front of single-sided glTF materials".into());
    }
    let quads: Vec<Value> = spec
        .quads
        .iter()
        .map(|q| {
            json!({
                "corner": q.corner, "edge_u": q.edge_u, "edge_v": q.edge_v,
                "albedo": q.albedo.map(Rgb::vec3).unwrap_or(Vec3::splat(0.8)).to_array(),
                "emission": q.emission.map(Rgb::vec3).unwrap_or(Vec3::ZERO).to_array(),
            })
        })
        .collect();

    let description = json!({
        "fumee": env!("CARGO_PKG_VERSION"),
        "scene_file": std::path::absolute(path).unwrap_or(path.to_path_buf()).display().to_string(),
        "output": output.display().to_string(),
        "voxel_centre": voxel_centre.map(vc_name),
        "settings": settings,
        "camera": camera,
        "world": world,
        "lights": lights,
        "volumes": volumes,
        "gltf": gltf,
        "quads": quads,
        "denoise": opts.denoise.then(|| json!({
            "settings": DENOISER.iter().map(|(k, v)| json!([k, v])).collect::<Vec<_>>(),
            // Blender 4.1+ only (set when present): the highest quality (the default) and
            // the CPU, the device every fumee script renders on.
            "optional": [["cycles.denoising_quality", "HIGH"], ["cycles.denoising_use_gpu", false]],
        })),
    });
    let body = serde_json::to_string_pretty(&description).expect("JSON serialises");
    if body.contains("'''") {
        return Err(invalid(
            path,
            "a file name contains ''' which cannot be embedded in the script",
        ));
    }
    let text = format!(
        "# Blender Cycles version of {scene}, written by fumee {ver} (`fumee cycles`).\n\
         # Run: blender -b --factory-startup --python-exit-code 2 -P THIS.py [-- --seed N --samples N --output OUT.exr]\n\
         #  or: python3 THIS.py [-- ...]   (with the bpy module, e.g. pip install bpy==5.0.1)\n\
         # Denoised with OpenImageDenoise: {denoised}\n\
         import json\n\n\
         SCENE = json.loads(r'''\n{body}\n''')\n\n{SCRIPT_BODY}",
        scene = path.display(),
        ver = env!("CARGO_PKG_VERSION"),
        denoised = if opts.denoise {
            "yes (needs a Blender built with it, e.g. bpy 5.0.1)"
        } else {
            "no"
        },
    );
    Ok(Script {
        text,
        warnings,
        voxel_centre,
        output,
        description,
        inputs: scene.inputs.clone(),
    })
}

/// How to run a generated script.
#[derive(Clone, Debug)]
pub enum Runner {
    /// A Blender executable: `PATH -b --factory-startup --python-exit-code 2 -P script`.
    Blender(PathBuf),
    /// A Python interpreter with the `bpy` module: `python3 script`.
    Bpy(PathBuf),
}

pub(crate) fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// Where `scripts/install-deps --bpy` puts the bpy venv, below `$HOME`.
pub const BPY_VENV_UNDER_HOME: &str = ".local/share/fumee/bpy-venv";

/// How to install the bpy module fumee looks for.
pub const BPY_INSTALL_HINT: &str = "install Blender 5.0's bpy module with `scripts/install-deps --bpy` (a Python 3.11 venv at ~/.local/share/fumee/bpy-venv, about 1 GB), or set FUMEE_BPY_PYTHON to a Python interpreter that can `import bpy`";

/// One interpreter to try for the bpy module, and why it is tried.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BpyCandidate {
    pub python: PathBuf,
    /// Where the path came from, e.g. `FUMEE_BPY_PYTHON`.
    pub origin: String,
    /// Named by the user: when it cannot import bpy the search stops with that error
    /// instead of silently using another interpreter.
    pub explicit: bool,
}

/// A Python interpreter that imports bpy.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BpyInterpreter {
    pub python: PathBuf,
    /// `bpy.app.version_string`, e.g. `5.0.1`.
    pub version: String,
    pub origin: String,
}

/// The interpreters to try for bpy, in order, from the values of the environment
/// variables (passed in, so that the order can be tested without touching the process
/// environment): `$FUMEE_BPY_PYTHON` (explicit), then the venv's `bin/python` at
/// `$FUMEE_BPY_VENV`, else at `$HOME/.local/share/fumee/bpy-venv` (where
/// `scripts/install-deps --bpy` puts it), then `python3` on PATH. Empty values count
/// as unset.
pub fn bpy_candidates(
    fumee_bpy_python: Option<&std::ffi::OsStr>,
    fumee_bpy_venv: Option<&std::ffi::OsStr>,
    home: Option<&std::ffi::OsStr>,
) -> Vec<BpyCandidate> {
    let set = |v: Option<&std::ffi::OsStr>| v.filter(|v| !v.is_empty()).map(PathBuf::from);
    let mut out = Vec::new();
    if let Some(p) = set(fumee_bpy_python) {
        out.push(BpyCandidate {
            python: p,
            origin: "FUMEE_BPY_PYTHON".into(),
            explicit: true,
        });
    }
    if let Some(v) = set(fumee_bpy_venv) {
        out.push(BpyCandidate {
            python: v.join("bin").join("python"),
            origin: "the venv at FUMEE_BPY_VENV".into(),
            explicit: true,
        });
    } else if let Some(h) = set(home) {
        out.push(BpyCandidate {
            python: h.join(BPY_VENV_UNDER_HOME).join("bin").join("python"),
            origin: "fumee's bpy venv (scripts/install-deps --bpy)".into(),
            explicit: false,
        });
    }
    out.push(BpyCandidate {
        python: PathBuf::from("python3"),
        origin: "python3 on PATH".into(),
        explicit: false,
    });
    out
}

/// The first candidate whose `probe` (the bpy version, or why not) succeeds. An explicit
/// candidate that fails ends the search with its error; when none succeeds the error
/// lists what was tried and how to install bpy ([`BPY_INSTALL_HINT`]).
pub fn discover_bpy(
    candidates: &[BpyCandidate],
    probe: impl Fn(&Path) -> Result<String, String>,
) -> Result<BpyInterpreter, String> {
    let mut tried = Vec::new();
    for c in candidates {
        match probe(&c.python) {
            Ok(version) => {
                return Ok(BpyInterpreter {
                    python: c.python.clone(),
                    version,
                    origin: c.origin.clone(),
                });
            }
            Err(why) if c.explicit => {
                return Err(format!(
                    "{} ({}) cannot be used: {why}; {BPY_INSTALL_HINT}",
                    c.python.display(),
                    c.origin
                ));
            }
            Err(why) => tried.push(format!("{} ({}): {why}", c.python.display(), c.origin)),
        }
    }
    Err(format!(
        "no Python with the bpy module found (tried {}); {BPY_INSTALL_HINT}",
        tried.join("; ")
    ))
}

/// Runs `python -c "import bpy; print(bpy.app.version_string)"`: the version, or why
/// not (absent, cannot start, cannot import bpy: the last line of its error).
pub fn probe_bpy(python: &Path) -> Result<String, String> {
    let bare = python.components().count() == 1;
    if !bare && !python.is_file() {
        return Err("no such file".into());
    }
    if bare && on_path(&python.to_string_lossy()).is_none() {
        return Err("not on PATH".into());
    }
    let out = Command::new(python)
        .args([
            "-c",
            "import bpy; print('FUMEE_BPY_VERSION', bpy.app.version_string)",
        ])
        .stdin(std::process::Stdio::null())
        .output()
        .map_err(|e| format!("cannot start: {e}"))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let version = stdout
        .lines()
        .find_map(|l| l.strip_prefix("FUMEE_BPY_VERSION "))
        .map(|v| v.trim().to_string());
    match version {
        Some(v) if out.status.success() => Ok(v),
        _ => {
            let stderr = String::from_utf8_lossy(&out.stderr);
            let last = stderr
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("no output");
            Err(format!("cannot import bpy ({})", last.trim()))
        }
    }
}

/// The bpy interpreter of this process's environment ([`bpy_candidates`] of
/// `FUMEE_BPY_PYTHON`, `FUMEE_BPY_VENV`, `HOME`, probed with [`probe_bpy`]), found once
/// and remembered.
pub fn find_bpy_runner() -> Result<BpyInterpreter, String> {
    static FOUND: std::sync::OnceLock<Result<BpyInterpreter, String>> = std::sync::OnceLock::new();
    FOUND
        .get_or_init(|| {
            let python = std::env::var_os("FUMEE_BPY_PYTHON");
            let venv = std::env::var_os("FUMEE_BPY_VENV");
            let home = std::env::var_os("HOME");
            let c = bpy_candidates(python.as_deref(), venv.as_deref(), home.as_deref());
            discover_bpy(&c, probe_bpy)
        })
        .clone()
}

/// The default runner: `blender` on PATH, else the bpy interpreter of
/// [`find_bpy_runner`].
pub fn find_runner() -> Option<Runner> {
    if let Some(b) = on_path("blender") {
        return Some(Runner::Blender(b));
    }
    find_bpy_runner().ok().map(|b| Runner::Bpy(b.python))
}

/// What a run of the script reported (its `FUMEE_CYCLES_RESULT` line) plus its messages.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub result: Value,
    /// The script's own `fumee-cycles:` lines.
    pub messages: Vec<String>,
    pub wall_seconds: f64,
}

/// Runs `script` with `runner`; `extra` goes after `--` (e.g. `--seed 2`).
pub fn run(script: &Path, runner: &Runner, extra: &[String]) -> Result<RunReport, CyclesError> {
    // Absolute: Blender resolves a relative -P path against $PWD, not the working folder.
    let script = &std::path::absolute(script).unwrap_or(script.to_path_buf());
    let mut cmd = match runner {
        Runner::Blender(b) => {
            let mut c = Command::new(b);
            c.args(["-b", "--factory-startup", "--python-exit-code", "2", "-P"]);
            c.arg(script);
            c
        }
        Runner::Bpy(py) => {
            let mut c = Command::new(py);
            c.arg(script);
            c
        }
    };
    if !extra.is_empty() {
        cmd.arg("--").args(extra);
    }
    let t0 = std::time::Instant::now();
    let out = cmd
        .output()
        .map_err(|e| CyclesError::Run(format!("cannot start {runner:?}: {e}")))?;
    let wall_seconds = t0.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let messages: Vec<String> = stdout
        .lines()
        .chain(stderr.lines())
        .filter(|l| l.starts_with("fumee-cycles:"))
        .map(str::to_string)
        .collect();
    let result = stdout
        .lines()
        .find_map(|l| l.strip_prefix("FUMEE_CYCLES_RESULT "))
        .and_then(|j| serde_json::from_str::<Value>(j).ok());
    if let Some(m) = messages
        .iter()
        .find_map(|l| l.strip_prefix("fumee-cycles: error: unsupported: "))
    {
        return Err(CyclesError::Unsupported(m.to_string()));
    }
    match (out.status.success(), result) {
        (true, Some(result)) => Ok(RunReport {
            result,
            messages,
            wall_seconds,
        }),
        _ => {
            let tail: Vec<&str> = stdout.lines().chain(stderr.lines()).collect();
            let tail = tail[tail.len().saturating_sub(25)..].join("\n");
            Err(CyclesError::Run(format!(
                "{}: the Cycles render failed ({}); last output:\n{tail}",
                script.display(),
                out.status
            )))
        }
    }
}
