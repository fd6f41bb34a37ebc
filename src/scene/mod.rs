//! A renderable scene: camera, media, lights and surfaces, built from a TOML
//! scene file (see [`file`]) or from a bare `.vdb` with defaults.
//!
//! Defaults ("model no more than a scene needs"): the camera frames the volumes'
//! bounds from a three-quarter view ([`auto::three_quarter_view`]) so that they fill the
//! image up to a small margin ([`Camera::framing`]), vertical fov 40°, 512×384 pixels,
//! box filter; lights are a sun of 3 W/m² from (0.3, −0.4, 0.87) and a dim sky of
//! radiance 0.03 W/(m²·sr); smoke has the σ_t per unit density that gives a median
//! optical depth of 1 through it ([`auto::auto_density_scale`]; 10 /m for a grid with
//! nothing to scale), grey, albedo 0.8, isotropic; 64 spp, seed 1; full multiple scattering (limits of 1024);
//! output `<stem>.exr` and `<stem>.png` in the current folder.

pub mod auto;
pub mod camera;
pub mod file;
pub mod light;
pub mod sequence_spec;

pub use camera::Camera;
pub use file::{Method, PixelFilter, SceneFile};
pub use light::{Light, LightSample, Lights};

use crate::medium::{Emission, Medium};
use crate::surface::{Material, SurfaceError, Surfaces, quad};
use crate::vdb::{GridClass, VdbFile};
use crate::volume::{self, NonFinitePolicy, VoxelCentre};
use file::{LightSpec, Rgb, ScaleSpec, TransformSpec, VolumeSpec, VoxelCentreSpec};
use glam::{Affine3A, DAffine3, DMat4, DQuat, DVec3, Vec3};
use std::path::{Path, PathBuf};

/// Why a scene cannot be built; every message names the file and the problem.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{path}: cannot read the scene file: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
    #[error(transparent)]
    Volume(#[from] volume::LoadError),
    #[error(transparent)]
    Surface(#[from] SurfaceError),
}

/// Which AOV layers to write beside the beauty image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AovKind {
    /// Distance along the camera ray to the first surface (∞ when none).
    Depth,
    /// Transmittance of the media along the camera ray up to the first surface.
    Transmittance,
    /// Lambert albedo of the first surface.
    Albedo,
    /// Shading normal of the first surface.
    Normal,
}

/// How to render.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RenderSettings {
    pub method: Method,
    pub spp: u32,
    /// Samples in pixels that straddle a geometric edge (0 = `spp` everywhere):
    /// `integrator::is_edge_pixel`.
    pub edge_spp: u32,
    pub seed: u64,
    /// Cycles-style limits: a limit of N allows N+1 scattering vertices of that kind.
    pub max_bounces: u32,
    pub volume_bounces: u32,
    pub surface_bounces: u32,
    pub threads: Option<usize>,
    /// `method = "single"`: camera-ray march step, voxels.
    pub step_voxels: f32,
    /// `method = "single"`: shadow-ray march step, voxels.
    pub shadow_step_voxels: f32,
    /// Settings of the cached method.
    pub cache: crate::cache::CacheSettings,
}

/// Where and how to write the result.
#[derive(Clone, Debug)]
pub struct OutputSettings {
    pub exr: PathBuf,
    pub png: bool,
    pub exposure: f32,
    pub false_colour: bool,
    pub aovs: Vec<AovKind>,
}

impl OutputSettings {
    /// Points the outputs at `path`, by its extension (case-insensitive): `X.exr` writes
    /// the EXR there and, when `png` is on, the PNG beside it as `X.png`; `X.png` writes
    /// the PNG there and the EXR beside it as `X.exr` (the HDR result is always written).
    /// Any other extension is refused, so the EXR and the PNG never share a path.
    pub fn set_path(&mut self, path: &Path) -> Result<(), String> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("exr") => self.exr = path.to_path_buf(),
            Some("png") => {
                self.exr = path.with_extension("exr");
                self.png = true;
            }
            _ => {
                return Err(format!(
                    "{}: an output must end in .exr (EXR, and a PNG beside it) or .png (PNG, and the EXR beside it)",
                    path.display()
                ));
            }
        }
        Ok(())
    }

    /// The stem-derived path `<stem><suffix>` beside the EXR (e.g. `_false.png`).
    fn beside(&self, suffix: &str) -> PathBuf {
        let stem = self
            .exr
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        self.exr.with_file_name(format!("{stem}{suffix}"))
    }

    /// Every file a render with `settings` writes: the EXR; the PNG (same stem) when
    /// `png` is on; `<stem>_records.png` and `<stem>_surface_records.png` (the cached
    /// method's record pictures, when asked for); `<stem>_false.png` (false-colour
    /// luminance) when `false_colour` is on.
    pub fn files(&self, settings: &RenderSettings) -> Vec<(OutputKind, PathBuf)> {
        let mut v = vec![(OutputKind::Exr, self.exr.clone())];
        if self.png {
            v.push((OutputKind::Png, self.exr.with_extension("png")));
        }
        if settings.method == Method::Cached && settings.cache.record_image {
            v.push((OutputKind::Records, self.beside("_records.png")));
            if settings.cache.surfaces != crate::cache::SurfaceMethod::Path {
                v.push((
                    OutputKind::SurfaceRecords,
                    self.beside("_surface_records.png"),
                ));
            }
        }
        if self.false_colour {
            v.push((OutputKind::FalseColour, self.beside("_false.png")));
        }
        v
    }

    /// [`OutputSettings::files`], each with `key` (where the output path came from, e.g.
    /// `-o`), for [`crate::film::check_outputs`].
    pub fn keyed_files(&self, settings: &RenderSettings, key: &str) -> Vec<(String, PathBuf)> {
        self.files(settings)
            .into_iter()
            .map(|(_, p)| (key.to_string(), p))
            .collect()
    }
}

/// One kind of file a render writes ([`OutputSettings::files`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputKind {
    /// The linear HDR image with its AOV layers and metadata.
    Exr,
    /// The image tone-mapped to 8-bit sRGB.
    Png,
    /// The volume records' positions over the render in grey.
    Records,
    /// The surface records' positions over the render in grey.
    SurfaceRecords,
    /// False-colour luminance with a legend.
    FalseColour,
}

/// Everything the integrators need.
#[derive(Debug)]
pub struct Scene {
    pub camera: Camera,
    pub media: Vec<Medium>,
    pub lights: Lights,
    pub surfaces: Surfaces,
    pub settings: RenderSettings,
    pub output: OutputSettings,
    /// Every file the scene was built from: the scene file, its VDBs, its glTF files and
    /// the buffers and images they reference. No output may be one of them.
    pub inputs: Vec<PathBuf>,
    /// Non-fatal remarks (empty grids, skipped primitives...).
    pub warnings: Vec<String>,
    /// Choices made for the user, with the reason (each volume's extinction scale and
    /// where it came from); printed in the log and recorded in the EXR metadata.
    pub notes: Vec<String>,
}

/// σ_t per unit density of a grid [`auto::auto_density_scale`] cannot scale (no positive
/// value on any probe ray).
const DEFAULT_DENSITY_SCALE: f32 = 10.0;
/// Smallest automatic σ_t per unit density, 1/m.
const MIN_AUTO_DENSITY_SCALE: f32 = 1e-6;

/// The grid a volume without a `grid` key renders: `density` if the file has one; else
/// the only scalar (float or double) grid that is not a level set and whose name contains
/// "density" (any case, e.g. Bifrost's `voxel_fog_density`); else the file's only such
/// scalar grid whatever its name. Otherwise `density` (whose absence is then reported
/// with the list of grids).
fn density_like_grid(vdb: &VdbFile) -> String {
    use crate::vdb::ValueType;
    if vdb.find_grid("density").is_ok() {
        return "density".into();
    }
    let scalars: Vec<_> = vdb
        .grids()
        .iter()
        .filter(|g| {
            matches!(g.value_type, ValueType::Float | ValueType::Double)
                && g.grid_class != GridClass::LevelSet
        })
        .collect();
    let named: Vec<_> = scalars
        .iter()
        .filter(|g| g.name.to_ascii_lowercase().contains("density"))
        .collect();
    match (named.as_slice(), scalars.as_slice()) {
        ([g], _) => g.unique_name.clone(),
        ([], [g]) => g.unique_name.clone(),
        _ => "density".into(),
    }
}

/// A scale with three significant digits (`0.312`, `41.7`, `1.25e-5`).
fn format_scale(k: f32) -> String {
    if (1e-3..1e5).contains(&k.abs()) {
        let digits = (2 - k.abs().log10().floor() as i32).max(0) as usize;
        format!("{k:.digits$}")
    } else {
        format!("{k:.2e}")
    }
}
const DEFAULT_ALBEDO: f32 = 0.8;
/// Largest accepted σ_t·voxel: beyond it a voxel is opaque to 4000 orders of magnitude.
const MAX_OPTICAL_DEPTH_PER_VOXEL: f32 = 1e4;

/// Default march step of `method = "single"` along camera rays, in voxels.
pub const DEFAULT_STEP_VOXELS: f32 = 1.0;

/// Smallest march step of `method = "single"`, in voxels: ten samples per voxel already
/// resolve the trilinear density; finer steps only cost time.
pub const MIN_STEP_VOXELS: f32 = 0.1;

/// Largest accepted worker-thread count (`render.threads`, `--threads`).
pub const MAX_THREADS: usize = 1024;

/// Checks a requested worker-thread count: within `[1, MAX_THREADS]`; the message names `key`.
pub fn check_threads(key: &str, threads: usize) -> Result<(), String> {
    if !(1..=MAX_THREADS).contains(&threads) {
        return Err(format!(
            "{key} must be within [1, {MAX_THREADS}] (got {threads})"
        ));
    }
    Ok(())
}

/// The worker threads a render uses for a requested count: at most 4 per available core
/// (more only adds scheduling and per-thread memory; the image does not depend on it).
pub fn capped_threads(threads: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    threads.clamp(1, 4 * cores)
}

/// A warning when [`capped_threads`] lowers the requested count, naming `key`.
pub fn threads_warning(key: &str, threads: usize) -> Option<String> {
    let used = capped_threads(threads);
    (used < threads).then(|| {
        format!("{key} = {threads} is more than 4 per available core: using {used} threads")
    })
}

/// Bytes the renderer may allocate: half of the smaller of the physical memory
/// (`MemTotal` of /proc/meminfo) and the cgroup memory limit, or 8 GiB when neither can
/// be read.
pub fn memory_limit_bytes() -> u64 {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let mut limit = read("/proc/meminfo").and_then(|m| {
        m.lines()
            .find_map(|l| l.strip_prefix("MemTotal:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            .map(|kib| kib * 1024)
    });
    for p in [
        "/sys/fs/cgroup/memory.max",
        "/sys/fs/cgroup/memory/memory.limit_in_bytes",
    ] {
        if let Some(v) = read(p).and_then(|t| t.trim().parse::<u64>().ok()) {
            limit = Some(limit.map_or(v, |l| l.min(v)));
        }
    }
    limit.map_or(8 << 30, |l| l / 2)
}

/// The AOVs a `[render] aovs` list names (unknown names left out: [`Scene::build`]
/// refuses them), or the default depth and transmittance when there is no list.
pub fn named_aovs(names: Option<&[String]>) -> Vec<AovKind> {
    let Some(names) = names else {
        return vec![AovKind::Depth, AovKind::Transmittance];
    };
    names
        .iter()
        .filter_map(|n| match n.as_str() {
            "depth" => Some(AovKind::Depth),
            "transmittance" => Some(AovKind::Transmittance),
            "albedo" => Some(AovKind::Albedo),
            "normal" => Some(AovKind::Normal),
            _ => None,
        })
        .collect()
}

/// Refuses a `width`×`height` render with `aovs` that would allocate more than
/// [`memory_limit_bytes`] (estimated by [`render_memory_bytes`]), with both figures.
pub fn check_render_memory(width: u32, height: u32, aovs: &[AovKind]) -> Result<(), String> {
    let need = render_memory_bytes(width, height, aovs);
    let limit = memory_limit_bytes();
    if need > limit {
        let gb = |b: u64| b as f64 / 1e9;
        return Err(format!(
            "a {width}x{height} render needs at least {:.1} GB, more than the {:.1} GB allowed (half of this machine's memory limit); lower the resolution",
            gb(need),
            gb(limit)
        ));
    }
    Ok(())
}

/// Bytes a render of `width`×`height` pixels with `aovs` allocates, at least: per pixel,
/// the tiles' beauty and first-hit buffers (44 B), the assembled copies (44 B), the AOV
/// layers copied into the image and encoded (2 × 4 B per channel) and the beauty's EXR
/// and PNG encodings (16 B).
pub fn render_memory_bytes(width: u32, height: u32, aovs: &[AovKind]) -> u64 {
    let channels: u64 = aovs
        .iter()
        .map(|a| match a {
            AovKind::Depth | AovKind::Transmittance => 1,
            AovKind::Albedo | AovKind::Normal => 3,
        })
        .sum();
    u64::from(width) * u64::from(height) * (44 + 44 + 8 * channels + 16)
}

/// Checks an input file named by scene key `key` (`given` as written, `path` resolved):
/// the error names the key and says what is wrong — empty, missing, a symlink loop, a
/// directory, or unreadable.
pub fn check_input_file(key: &str, given: &Path, path: &Path) -> Result<(), String> {
    if given.as_os_str().is_empty() {
        return Err(format!("{key} is empty: give the path of a file"));
    }
    let shown = path.display();
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => Err(format!("{key} = {shown} is a directory, not a file")),
        Ok(_) => Ok(()),
        Err(e) if is_symlink_loop(&e) => Err(format!(
            "{key} = {shown}: symlink loop (too many levels of symbolic links)"
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(format!("{key} = {shown}: no such file"))
        }
        Err(e) => Err(format!("{key} = {shown}: {e}")),
    }
}

/// Whether `e` is ELOOP (a symlink loop).
fn is_symlink_loop(e: &std::io::Error) -> bool {
    // ELOOP: 40 on Linux, 62 on macOS and the BSDs.
    let eloop = if cfg!(target_os = "linux") { 40 } else { 62 };
    e.raw_os_error() == Some(eloop)
}

fn invalid(path: &Path, message: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        path: path.display().to_string(),
        message: message.into(),
    }
}

fn check_rgb(path: &Path, what: &str, v: Vec3, lo: f32, hi: f32) -> Result<Vec3, SceneError> {
    if !v.is_finite() || v.min_element() < lo || v.max_element() > hi {
        return Err(invalid(
            path,
            format!(
                "{what} must be finite and within [{lo}, {hi}] (got {:?})",
                v.to_array()
            ),
        ));
    }
    Ok(v)
}

fn check_dir(path: &Path, what: &str, v: [f32; 3]) -> Result<Vec3, SceneError> {
    let v = Vec3::from_array(v);
    if !v.is_finite() || v.length() < 1e-12 {
        return Err(invalid(
            path,
            format!(
                "{what} must be a non-zero finite vector (got {:?})",
                v.to_array()
            ),
        ));
    }
    Ok(v.normalize())
}

fn check_point(path: &Path, what: &str, v: [f32; 3]) -> Result<Vec3, SceneError> {
    let v = Vec3::from_array(v);
    if !v.is_finite() || v.abs().max_element() > 1e7 {
        return Err(invalid(
            path,
            format!(
                "{what} must be finite and within ±1e7 m (got {:?})",
                v.to_array()
            ),
        ));
    }
    Ok(v)
}

/// Object-to-world map of a transform table: `T · R_z R_y R_x · S`, or the given matrix.
pub fn object_transform(
    path: &Path,
    what: &str,
    t: Option<&TransformSpec>,
) -> Result<DAffine3, SceneError> {
    let Some(t) = t else {
        return Ok(DAffine3::IDENTITY);
    };
    // Each given part finite and of a sane size, so that errors name the key.
    let bad = |key: &str, rule: &str, got: String| {
        Err(invalid(
            path,
            format!("{what}.transform.{key} must be {rule} (got {got})"),
        ))
    };
    if let Some(v) = t.translate
        && v.iter().any(|c| !c.is_finite() || c.abs() > 1e7)
    {
        return bad("translate", "finite and within ±1e7 m", format!("{v:?}"));
    }
    if let Some(v) = t.rotate_deg
        && v.iter().any(|c| !c.is_finite())
    {
        return bad("rotate_deg", "finite", format!("{v:?}"));
    }
    let scale = match t.scale {
        None => None,
        Some(ScaleSpec::Uniform(s)) => Some([s; 3]),
        Some(ScaleSpec::Axes(a)) => Some(a),
    };
    if let Some(v) = scale
        && v.iter()
            .any(|c| !c.is_finite() || c.abs() < 1e-9 || c.abs() > 1e9)
    {
        return bad(
            "scale",
            "finite and within 1e-9 to 1e9 in magnitude",
            format!("{v:?}"),
        );
    }
    if let Some(m) = t.matrix
        && m.iter().flatten().any(|c| !c.is_finite() || c.abs() > 1e9)
    {
        return bad(
            "matrix",
            "finite, every entry within ±1e9",
            format!("{m:?}"),
        );
    }
    let m = if let Some(m) = t.matrix {
        if t.translate.is_some() || t.rotate_deg.is_some() || t.scale.is_some() {
            return Err(invalid(
                path,
                format!(
                    "{what}.transform: give either matrix or translate/rotate_deg/scale, not both"
                ),
            ));
        }
        if m[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err(invalid(
                path,
                format!("{what}.transform.matrix: the last row must be [0, 0, 0, 1] (affine)"),
            ));
        }
        let cols = DMat4::from_cols_array_2d(&m).transpose();
        DAffine3::from_mat4(cols)
    } else {
        let s = match t.scale {
            None => DVec3::ONE,
            Some(ScaleSpec::Uniform(s)) => DVec3::splat(s),
            Some(ScaleSpec::Axes(a)) => DVec3::from_array(a),
        };
        let r = t.rotate_deg.unwrap_or([0.0; 3]);
        let q = DQuat::from_euler(
            glam::EulerRot::ZYX,
            r[2].to_radians(),
            r[1].to_radians(),
            r[0].to_radians(),
        );
        DAffine3::from_scale_rotation_translation(
            s,
            q,
            DVec3::from_array(t.translate.unwrap_or([0.0; 3])),
        )
    };
    let det = m.matrix3.determinant();
    if !det.is_finite() || det.abs() < 1e-18 || !m.translation.is_finite() {
        return Err(invalid(
            path,
            format!(
                "{what}.transform.{} is singular or not finite (determinant {det:e})",
                if t.matrix.is_some() {
                    "matrix"
                } else {
                    "scale"
                }
            ),
        ));
    }
    Ok(m)
}

impl Scene {
    /// Checks, before any work, that every output of rendering this scene may be written
    /// ([`crate::film::check_outputs`]): none is one of [`Scene::inputs`], a folder or a
    /// special file, two never coincide, and each folder exists and is writable. `key`
    /// names where the output path came from (e.g. `-o`, `render.output`).
    pub fn check_outputs(&self, key: &str) -> Result<(), crate::film::FilmError> {
        crate::film::check_outputs(&self.output.keyed_files(&self.settings, key), &self.inputs)
    }

    /// Refuses a resolution whose render would allocate more than [`memory_limit_bytes`]
    /// (estimated by [`render_memory_bytes`]), with both figures.
    pub fn check_memory(&self) -> Result<(), String> {
        check_render_memory(self.camera.width, self.camera.height, &self.output.aovs)
    }

    /// Loads a scene: a `.toml` scene file, or a `.vdb` rendered with every default.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        Self::build(read_scene_file(path)?, path)
    }

    /// Builds a scene from a parsed file; relative paths are relative to `source`'s folder.
    pub fn build(spec: SceneFile, source: &Path) -> Result<Scene, SceneError> {
        let base = source.parent().map(Path::to_path_buf).unwrap_or_default();
        let resolve = |p: &Path| {
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base.join(p)
            }
        };
        let mut warnings = Vec::new();
        let mut notes = Vec::new();
        let mut inputs = vec![source.to_path_buf()];

        // Volumes.
        let mut media = Vec::new();
        for (n, v) in spec.volumes.iter().enumerate() {
            let what = format!("volume[{n}]");
            check_input_file(&format!("{what}.file"), &v.file, &resolve(&v.file))
                .map_err(|m| invalid(source, m))?;
            inputs.push(resolve(&v.file));
            media.push(Self::build_medium(
                source,
                &what,
                v,
                &resolve(&v.file),
                &mut warnings,
                &mut notes,
            )?);
        }

        // Surfaces: glTF files and quads.
        let mut parts = Vec::new();
        for (n, s) in spec.surfaces.iter().enumerate() {
            let what = format!("surface[{n}]");
            let mut m = object_transform(source, &what, s.transform.as_ref())?;
            if s.up_axis.unwrap_or_default() == file::UpAxis::Z {
                // The loader turns glTF's Y-up into Z-up (`gltf_to_world`); a Z-up file
                // must stay as it is, so that rotation is undone first.
                let g = crate::surface::gltf_to_world();
                m *= DAffine3::from_mat3(g.matrix3.as_dmat3()).inverse();
            }
            let file = resolve(&s.file);
            check_input_file(&format!("{what}.file"), &s.file, &file)
                .map_err(|m| invalid(source, m))?;
            inputs.push(file.clone());
            inputs.extend(crate::surface::referenced_files(&file));
            parts.push((
                Surfaces::load(&file)?,
                Affine3A::from_mat3_translation(m.matrix3.as_mat3(), m.translation.as_vec3()),
            ));
        }
        if !spec.quads.is_empty() {
            let mut tris = Vec::new();
            let mut mats = Vec::new();
            for (n, q) in spec.quads.iter().enumerate() {
                let what = format!("quad[{n}]");
                let albedo = q.albedo.map(Rgb::vec3).unwrap_or(Vec3::splat(0.8));
                let emission = q.emission.map(Rgb::vec3).unwrap_or(Vec3::ZERO);
                Material::check_values(albedo.to_array(), emission.to_array()).map_err(
                    |(field, reason)| invalid(source, format!("{what}.{field} {reason}")),
                )?;
                let corner = check_point(source, &format!("{what}.corner"), q.corner)?;
                let edge_u = check_point(source, &format!("{what}.edge_u"), q.edge_u)?;
                let edge_v = check_point(source, &format!("{what}.edge_v"), q.edge_v)?;
                if edge_u.cross(edge_v).length() <= 1e-12 {
                    return Err(invalid(
                        source,
                        format!(
                            "{what} is degenerate: edge_u and edge_v must be non-zero and not parallel (got {:?} and {:?})",
                            q.edge_u, q.edge_v
                        ),
                    ));
                }
                let mut mat = Material::diffuse(what.clone(), albedo.to_array());
                mat.emission = emission.to_array();
                mat.double_sided = true;
                mats.push(mat);
                tris.extend(quad(corner, edge_u, edge_v, n as u32));
            }
            let quads = Surfaces::from_triangles(tris, mats)
                .map_err(|e| invalid(source, format!("quads: {e}")))?;
            parts.push((quads, Affine3A::IDENTITY));
        }
        let surfaces = if parts.is_empty() {
            Surfaces::empty()
        } else {
            Surfaces::merge(parts)?
        };
        warnings.extend(surfaces.warnings().iter().cloned());

        // Lights.
        let mut lights = Lights::default();
        match &spec.lights {
            None => {
                lights.lights.push(Light::Sun {
                    to_sun: Vec3::new(0.3, -0.4, 0.866).normalize(),
                    irradiance: Vec3::splat(3.0),
                    cos_half: 1.0,
                });
                lights.lights.push(Light::Environment {
                    radiance: Vec3::splat(0.03),
                });
            }
            Some(list) => {
                for (n, l) in list.iter().enumerate() {
                    lights
                        .lights
                        .push(Self::build_light(source, &format!("light[{n}]"), l)?);
                }
            }
        }
        if !surfaces.emitters().is_empty() {
            lights.lights.push(Light::EmissiveSurfaces);
        }
        lights.finalize(&surfaces);

        // Render and output settings.
        let r = spec.render.clone().unwrap_or_default();
        let spp = r.spp.unwrap_or(64);
        if spp == 0 || spp > 1_000_000 {
            return Err(invalid(
                source,
                format!("render.spp must be in [1, 1000000] (got {spp})"),
            ));
        }
        let edge_spp = r.edge_spp.unwrap_or(0);
        if edge_spp > 1_000_000 {
            return Err(invalid(
                source,
                format!("render.edge_spp must be in [0, 1000000] (got {edge_spp})"),
            ));
        }
        if let Some(t) = r.threads {
            check_threads("render.threads", t).map_err(|m| invalid(source, m))?;
            warnings.extend(threads_warning("render.threads", t));
        }
        let step_voxels = r
            .step_voxels
            .unwrap_or(DEFAULT_STEP_VOXELS);
        let shadow_step_voxels = r.shadow_step_voxels.unwrap_or(step_voxels);
        for (key, v) in [
            ("render.step_voxels", step_voxels),
            ("render.shadow_step_voxels", shadow_step_voxels),
        ] {
            if !v.is_finite() || !(MIN_STEP_VOXELS..=64.0).contains(&v) {
                return Err(invalid(
                    source,
                    format!("{key} must be within [{MIN_STEP_VOXELS}, 64] voxels (got {v})"),
                ));
            }
        }
        let settings = RenderSettings {
            method: r.method.unwrap_or_default(),
            spp,
            edge_spp,
            seed: r.seed.unwrap_or(1),
            max_bounces: r.max_bounces.unwrap_or(1024),
            volume_bounces: r.volume_bounces.unwrap_or(1024),
            surface_bounces: r.surface_bounces.unwrap_or(1024),
            threads: r.threads,
            cache: {
                let c = spec.cache.clone().unwrap_or_default();
                c.validate()
                    .map_err(|m| invalid(source, format!("cache.{m}")))?;
                c
            },
            step_voxels,
            shadow_step_voxels,
        };
        let stem = source
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "render".into());
        let mut aovs = Vec::new();
        for a in r
            .aovs
            .clone()
            .unwrap_or_else(|| vec!["depth".into(), "transmittance".into()])
        {
            let kind = match a.as_str() {
                "depth" => AovKind::Depth,
                "transmittance" => AovKind::Transmittance,
                "albedo" => AovKind::Albedo,
                "normal" => AovKind::Normal,
                other => {
                    return Err(invalid(
                        source,
                        format!(
                            "render.aovs: unknown AOV '{other}' (known: depth, transmittance, albedo, normal)"
                        ),
                    ));
                }
            };
            if aovs.contains(&kind) {
                return Err(invalid(
                    source,
                    format!("render.aovs: '{a}' is listed twice; list each AOV once"),
                ));
            }
            aovs.push(kind);
        }
        let exposure = r.exposure.unwrap_or(0.0);
        if !exposure.is_finite() || exposure.abs() > 64.0 {
            return Err(invalid(
                source,
                format!("render.exposure must be within ±64 stops (got {exposure})"),
            ));
        }
        let mut output = OutputSettings {
            exr: PathBuf::from(format!("{stem}.exr")),
            png: r.png.unwrap_or(true),
            exposure,
            false_colour: r.false_colour.unwrap_or(false),
            aovs,
        };
        if let Some(o) = &r.output {
            if o.as_os_str().is_empty() {
                return Err(invalid(
                    source,
                    "render.output is empty: give a file path such as render.exr",
                ));
            }
            output
                .set_path(o)
                .map_err(|m| invalid(source, format!("render.output: {m}")))?;
        }

        // Camera.
        let c = spec.camera.clone().unwrap_or_default();
        let [w, h] = c.resolution.unwrap_or([512, 384]);
        let fov = c.fov.unwrap_or(40.0);
        let filter = c.pixel_filter.unwrap_or_default();
        let cam_err = |e: camera::CameraError| invalid(source, e.to_string());
        let camera = match (c.position, c.look_at) {
            (Some(p), Some(l)) => Camera::new(
                check_point(source, "camera.position", p)?,
                check_point(source, "camera.look_at", l)?,
                Vec3::from_array(c.up.unwrap_or([0.0, 0.0, 1.0])),
                fov,
                w,
                h,
                filter,
            )
            .map_err(cam_err)?,
            (None, None) => {
                let mut points: Vec<Vec3> = media
                    .iter()
                    .flat_map(|m| auto::visible_points(&m.density))
                    .collect();
                if points.is_empty() {
                    let (lo, hi) = surfaces
                        .bounds()
                        .unwrap_or((Vec3::splat(-1.0), Vec3::splat(1.0)));
                    points = camera::box_corners(lo, hi).to_vec();
                }
                Camera::framing_points(&points, auto::three_quarter_view(), fov, w, h, filter)
                    .map_err(cam_err)?
            }
            _ => {
                return Err(invalid(
                    source,
                    "camera: give both position and look_at, or neither (to frame the volumes)",
                ));
            }
        };
        check_camera_outside_solids(source, &camera, &surfaces)?;

        let scene = Scene {
            camera,
            media,
            lights,
            surfaces,
            settings,
            output,
            inputs,
            warnings,
            notes,
        };
        scene.check_memory().map_err(|m| invalid(source, m))?;
        if scene.settings.method == Method::Cached {
            crate::integrator::cached::CachedTracer::check(&scene)
                .map_err(|m| invalid(source, m))?;
        }
        Ok(scene)
    }

    fn build_medium(
        source: &Path,
        what: &str,
        v: &VolumeSpec,
        file: &Path,
        warnings: &mut Vec<String>,
        notes: &mut Vec<String>,
    ) -> Result<Medium, SceneError> {
        let what = &format!("{what} ({})", file.display());
        let vdb = VdbFile::open(file).map_err(volume::LoadError::from)?;
        let grid_name = match &v.grid {
            Some(g) => g.clone(),
            None => {
                let name = density_like_grid(&vdb);
                if name != "density" {
                    notes.push(format!(
                        "{what}: no grid named 'density'; using '{name}', the file's density-like grid (set [[volume]] grid to choose another)"
                    ));
                }
                name
            }
        };
        let centre = match v.voxel_centre.unwrap_or_default() {
            VoxelCentreSpec::Openvdb => VoxelCentre::OpenVdb,
            VoxelCentreSpec::Cycles => VoxelCentre::Cycles,
        };
        let policy = if v.sanitize.unwrap_or(false) {
            NonFinitePolicy::Sanitize
        } else {
            NonFinitePolicy::Refuse
        };
        let d = vdb.find_grid(&grid_name).map_err(volume::LoadError::from)?;
        let fp = file.display();
        if d.grid_class == GridClass::LevelSet {
            return Err(invalid(
                source,
                format!(
                    "{what}: grid '{grid_name}' is a level set (signed distance), not a density; convert it to a fog volume first"
                ),
            ));
        }
        if d.name == "shadow" {
            warnings.push(format!(
                "{what}: grid 'shadow' is Blender's constant -1 shadow grid, not a density"
            ));
        }
        let object = object_transform(source, what, v.transform.as_ref())?;
        let mut density = volume::load_scalar(&vdb, &grid_name, centre, policy)?;
        let xf = density
            .transform()
            .then(object)
            .map_err(|e| invalid(source, format!("{what}: {e}")))?;
        density.set_transform(xf);
        if density.active_voxels() == 0 {
            warnings.push(format!(
                "{what}: grid '{grid_name}' has no active voxels: no smoke"
            ));
        }
        check_precision(source, what, &density)?;

        let (sigma_t, sigma_s) = match (v.sigma_s, v.sigma_a) {
            (Some(s), Some(a)) => {
                if v.density_scale.is_some() || v.albedo.is_some() {
                    return Err(invalid(
                        source,
                        format!(
                            "{what}: give sigma_s and sigma_a, or density_scale and albedo, not both"
                        ),
                    ));
                }
                let s = check_rgb(source, &format!("{what}.sigma_s"), s.vec3(), 0.0, 1e6)?;
                let a = check_rgb(source, &format!("{what}.sigma_a"), a.vec3(), 0.0, 1e6)?;
                (s + a, s)
            }
            (None, None) => {
                let k = match v.density_scale {
                    Some(k) => k,
                    None => match auto::auto_density_scale(&density) {
                        Some(a) => {
                            let k = a.density_scale.clamp(MIN_AUTO_DENSITY_SCALE, 1e6);
                            notes.push(format!(
                                "{what}: density_scale = {} /m chosen from the grid: median optical depth {} through the smoke along {} probe rays (median integral {:.4} grid units·m); set [[volume]] density_scale to override",
                                format_scale(k),
                                auto::TARGET_MEDIAN_OPTICAL_DEPTH,
                                a.rays,
                                a.median_unit_depth
                            ));
                            k
                        }
                        None => DEFAULT_DENSITY_SCALE,
                    },
                };
                if !k.is_finite() || !(0.0..=1e6).contains(&k) {
                    return Err(invalid(
                        source,
                        format!("{what}.density_scale must be within [0, 1e6] 1/m (got {k})"),
                    ));
                }
                let albedo = check_rgb(
                    source,
                    &format!("{what}.albedo"),
                    v.albedo
                        .map(Rgb::vec3)
                        .unwrap_or(Vec3::splat(DEFAULT_ALBEDO)),
                    0.0,
                    1.0,
                )?;
                (Vec3::splat(k), albedo * k)
            }
            _ => {
                return Err(invalid(
                    source,
                    format!("{what}: sigma_s and sigma_a go together; give both"),
                ));
            }
        };
        // Absurd densities: an optical depth of more than 1e4 per voxel is opaque anyway
        // and would make tracking through its majorant cell arbitrarily slow.
        if let Some((_, vmax)) = density.active_range() {
            let voxel = density.transform().voxel_size().min_element() as f32;
            let tau = vmax * sigma_t.max_element() * voxel;
            if tau > MAX_OPTICAL_DEPTH_PER_VOXEL {
                return Err(invalid(
                    source,
                    format!(
                        "{what}: grid '{grid_name}' reaches {vmax:e}, an optical depth of {tau:e} per voxel (σ_t scale {:?} 1/m, voxel {voxel} m); more than {MAX_OPTICAL_DEPTH_PER_VOXEL:e} per voxel is refused as absurd: check the grid's units or density_scale",
                        sigma_t.to_array()
                    ),
                ));
            }
        }
        let g = v.anisotropy.unwrap_or(0.0);
        if !g.is_finite() || g <= -1.0 || g >= 1.0 {
            return Err(invalid(
                source,
                format!("{what}.anisotropy must be in (-1, 1) (got {g})"),
            ));
        }
        let emission = match &v.emission {
            None => None,
            Some(e) => {
                let mut grid = volume::load_scalar(&vdb, &e.grid, centre, policy)?;
                let dt = vdb.find_grid(&grid_name).map_err(volume::LoadError::from)?;
                let et = vdb.find_grid(&e.grid).map_err(volume::LoadError::from)?;
                if dt.transform != et.transform {
                    return Err(invalid(
                        source,
                        format!(
                            "{what}.emission: grid '{}' does not share the density grid's transform",
                            e.grid
                        ),
                    ));
                }
                grid.set_transform(xf);
                let scale = e.scale.unwrap_or(1.0);
                let colour = e.colour.map(Rgb::vec3).unwrap_or(Vec3::ONE);
                let k = check_rgb(
                    source,
                    &format!("{what}.emission scale × colour"),
                    colour * scale,
                    0.0,
                    1e9,
                )?;
                Some(Emission { grid, scale: k })
            }
        };
        Ok(Medium::new(
            format!("{}:{grid_name}", fp),
            density,
            sigma_t,
            sigma_s,
            g,
            emission,
        ))
    }

    fn build_light(source: &Path, what: &str, l: &LightSpec) -> Result<Light, SceneError> {
        let intensity = |power: Option<Rgb>, intensity: Option<Rgb>| -> Result<Vec3, SceneError> {
            match (power, intensity) {
                (Some(p), None) => {
                    Ok(
                        check_rgb(source, &format!("{what}.power"), p.vec3(), 0.0, 1e12)?
                            / (4.0 * std::f32::consts::PI),
                    )
                }
                (None, Some(i)) => {
                    check_rgb(source, &format!("{what}.intensity"), i.vec3(), 0.0, 1e12)
                }
                _ => Err(invalid(
                    source,
                    format!("{what}: give exactly one of power (W) or intensity (W/sr)"),
                )),
            }
        };
        let radius = |r: Option<f32>| -> Result<f32, SceneError> {
            let r = r.unwrap_or(0.0);
            if !r.is_finite() || !(0.0..=1e4).contains(&r) {
                return Err(invalid(
                    source,
                    format!("{what}.radius must be within [0, 1e4] m (got {r})"),
                ));
            }
            Ok(r)
        };
        Ok(match l {
            LightSpec::Sun(s) => {
                let angle = s.angle_deg.unwrap_or(0.0);
                if !angle.is_finite() || !(0.0..=90.0).contains(&angle) {
                    return Err(invalid(
                        source,
                        format!("{what}.angle_deg must be within [0, 90] (got {angle})"),
                    ));
                }
                Light::Sun {
                    to_sun: check_dir(
                        source,
                        &format!("{what}.direction_to_sun"),
                        s.direction_to_sun,
                    )?,
                    irradiance: check_rgb(
                        source,
                        &format!("{what}.irradiance"),
                        s.irradiance.vec3(),
                        0.0,
                        1e9,
                    )?,
                    cos_half: if angle > 0.0 {
                        (angle.to_radians() / 2.0).cos()
                    } else {
                        1.0
                    },
                }
            }
            LightSpec::Point(p) => Light::Point {
                position: check_point(source, &format!("{what}.position"), p.position)?,
                intensity: intensity(p.power, p.intensity)?,
                radius: radius(p.radius)?,
            },
            LightSpec::Spot(s) => {
                let cone = s.cone_deg.unwrap_or(45.0);
                if !cone.is_finite() || cone <= 0.0 || cone > 180.0 {
                    return Err(invalid(
                        source,
                        format!("{what}.cone_deg must be in (0, 180] (got {cone})"),
                    ));
                }
                let blend = s.blend.unwrap_or(0.15);
                if !blend.is_finite() || !(0.0..=1.0).contains(&blend) {
                    return Err(invalid(
                        source,
                        format!("{what}.blend must be in [0, 1] (got {blend})"),
                    ));
                }
                let cos_outer = (cone.to_radians() / 2.0).cos();
                Light::Spot {
                    position: check_point(source, &format!("{what}.position"), s.position)?,
                    axis: check_dir(source, &format!("{what}.direction"), s.direction)?,
                    intensity: intensity(s.power, s.intensity)?,
                    radius: radius(s.radius)?,
                    cos_outer,
                    smooth: (1.0 - cos_outer) * blend,
                }
            }
            LightSpec::Environment(e) => Light::Environment {
                radiance: check_rgb(
                    source,
                    &format!("{what}.radiance"),
                    e.radiance.vec3(),
                    0.0,
                    1e9,
                )?,
            },
        })
    }
}

/// Parses a scene file: a `.toml`, or a bare `.vdb` standing for a scene with only that
/// volume and every default.
pub fn read_scene_file(path: &Path) -> Result<SceneFile, SceneError> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("vdb"))
    {
        return Ok(SceneFile {
            volumes: vec![VolumeSpec {
                file: path.file_name().map(PathBuf::from).unwrap_or_default(),
                grid: None,
                density_scale: None,
                albedo: None,
                sigma_s: None,
                sigma_a: None,
                anisotropy: None,
                voxel_centre: None,
                transform: None,
                emission: None,
                sanitize: None,
            }],
            ..Default::default()
        });
    }
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
        path: path.display().to_string(),
        source,
    })?;
    toml::from_str(&text).map_err(|e| SceneError::Parse {
        path: path.display().to_string(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Refuses grids whose coordinates are too large for f32 lookups: the spacing of
/// f32 numbers at the largest |index| or |world| coordinate must stay below 1/64 voxel.
fn check_precision(source: &Path, what: &str, grid: &volume::ScalarGrid) -> Result<(), SceneError> {
    let Some((lo, hi)) = grid.active_index_bounds() else {
        return Ok(());
    };
    let max_index = lo.abs().max(hi.abs()).max_element() as f64 + 2.0;
    let index_ulp = max_index * f32::EPSILON as f64;
    let (wlo, whi) = grid.world_bounds().expect("non-empty grid has bounds");
    let max_world = wlo.abs().max(whi.abs()).max_element();
    let voxel = grid.transform().voxel_size().min_element();
    let world_ulp = max_world * f32::EPSILON as f64 / voxel;
    let worst = index_ulp.max(world_ulp);
    if worst > 1.0 / 64.0 {
        return Err(invalid(
            source,
            format!(
                "{what}: grid '{}' has coordinates too large for float precision (index up to {max_index:.0}, world up to {max_world:.1} m with {voxel} m voxels: positions resolve only to {worst:.3} voxel); re-export it near the origin",
                grid.name()
            ),
        ));
    }
    Ok(())
}

/// Refuses a camera inside a closed solid: when rays from the camera in 14
/// directions (axes and diagonals) all hit the back face of a surface.
fn check_camera_outside_solids(
    source: &Path,
    camera: &Camera,
    surfaces: &Surfaces,
) -> Result<(), SceneError> {
    if surfaces.is_empty() {
        return Ok(());
    }
    let mut dirs = vec![Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    for n in 0..8 {
        dirs.push(
            Vec3::new(
                if n & 1 == 0 { 1.0 } else { -1.0 },
                if n & 2 == 0 { 1.0 } else { -1.0 },
                if n & 4 == 0 { 1.0 } else { -1.0 },
            )
            .normalize(),
        );
    }
    let mut first = None;
    for d in dirs {
        match surfaces.closest_hit(camera.position, d, 0.0, f32::INFINITY) {
            Some(h) if !h.front_face => first = first.or(Some(h)),
            _ => return Ok(()),
        }
    }
    let h = first.expect("14 back-face hits");
    let mesh = surfaces
        .meshes()
        .iter()
        .find(|m| m.triangles.contains(&h.triangle))
        .map(|m| format!("mesh '{}' of {}", m.name, m.source))
        .unwrap_or_else(|| "a surface".into());
    Err(invalid(
        source,
        format!(
            "camera at {:?} is inside a closed solid ({mesh}): every ray from it hits a back face; move the camera (or flip the normals if this is a room seen from inside)",
            camera.position.to_array()
        ),
    ))
}
