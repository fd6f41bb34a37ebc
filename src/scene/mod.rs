//! A renderable scene: camera, media, lights and surfaces, built from a TOML
//! scene file (see [`file`](mod@file)) or from a bare `.vdb` with defaults.
//!
//! Defaults ("model no more than a scene needs"): the camera frames the volumes'
//! bounds from a three-quarter view ([`auto::three_quarter_view`]) so that they fill the
//! image up to a small margin ([`Camera::framing`]), vertical fov 40°, about 512×384 pixels
//! in the shape nearest the smoke's ([`auto::default_resolution`]),
//! box filter; lights are a sun of 3 W/m² from (0.3, −0.4, 0.87) and a dim sky of
//! radiance 0.03 W/(m²·sr); smoke has the σ_t per unit density that gives a median
//! optical depth of 1 through it ([`auto::auto_density_scale`]; 10 /m for a grid with
//! nothing to scale), grey, albedo 0.8, isotropic; 64 spp, seed 1; full multiple scattering (limits of 1024);
//! output `<stem>.exr` and `<stem>.png` in the current folder.

pub mod auto;
pub mod cache_auto;
pub mod cache_settings;
pub mod camera;
pub mod file;
pub mod fire;
pub mod ies;
pub mod light;
mod light_spec;
pub mod light_tree;
mod load;
mod media;
pub use media::{SOOT_ALBEDO, SOOT_MASS_EXTINCTION};
mod output;
pub mod receiver;
mod settings;
mod transform;
mod validate;

pub use cache_settings::{
    CachePreset, CacheSettings, DirectLight, FirstRecords, Gradients, HessianBound, InitialAxes,
    Integration, SourceExtinction, SurfaceMethod, ZoneShape,
};
pub use camera::Camera;
pub use file::{CacheTable, PixelFilter, SceneFile};
pub use light::{Light, LightSample, Lights, Receiver};
pub use load::read_scene_file;
pub use output::{OutputKind, OutputSettings, fire_outputs};
pub use settings::{
    AovKind, DEFAULT_AUTO_TARGET, DEFAULT_MAX_SPP, DEFAULT_STEP_VOXELS, FIRST_ROUND_SPP,
    MAX_THREADS, MIN_STEP_VOXELS, Method, MethodSpec, RenderSettings, TARGET_ERROR_RANGE,
    capped_threads, check_max_spp, check_target_error, check_threads, named_aovs, threads_warning,
};
pub use transform::object_transform;
pub use validate::{
    check_input_file, check_render_memory, memory_limit_bytes, render_memory_bytes,
};

use crate::medium::Medium;
use crate::surface::{SurfaceError, Surfaces};
use crate::volume;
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
    /// The camera was framed automatically on these points, seen from this direction
    /// (no `[camera] position`): [`Scene::set_resolution`] frames them again.
    pub framing: Option<(Vec<glam::Vec3>, glam::Vec3)>,
    /// The keys the scene file writes in `[cache]`: [`Scene::derive_cache_settings`]
    /// leaves them as written.
    pub cache_keys: Vec<String>,
    /// `[visibility]`: the visibility map and slice written with every render.
    pub visibility: Option<fire::VisibilitySettings>,
    /// `[legibility]`: the sign whose contrast every render measures.
    pub legibility: Option<fire::LegibilitySettings>,
}

/// The start of the note saying the image size was chosen from the smoke's shape.
pub(crate) const SHAPE_NOTE: &str = "camera: image ";

impl Scene {
    /// Sets the image size: an automatically framed camera is framed again for the new
    /// shape ([`Camera::framing_points`]), a given camera keeps its position, look-at
    /// point and vertical field of view.
    pub fn set_resolution(&mut self, width: u32, height: u32) -> Result<(), camera::CameraError> {
        let c = &self.camera;
        self.camera = match &self.framing {
            Some((points, from)) => {
                Camera::framing_points(points, *from, c.fov.to_degrees(), width, height, c.filter)?
            }
            None => c.with_resolution(width, height)?,
        };
        self.notes.retain(|n| !n.starts_with(SHAPE_NOTE));
        self.derive_cache_settings();
        Ok(())
    }
}

/// A [`SceneError::Invalid`] for scene file `path` with `message`.
fn invalid(path: &Path, message: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        path: path.display().to_string(),
        message: message.into(),
    }
}
