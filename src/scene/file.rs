//! The TOML scene file. Every table and key is optional except where noted; an
//! unknown key is an error naming the key and its line (serde `deny_unknown_fields`).
//! See `examples/*.toml` for commented examples and `docs/SCENE.md` for every key with its
//! default, unit and meaning.
//!
//! Units: metres, W/m² for sun irradiance, W for light power, W/sr for intensity,
//! W/(m²·sr) for radiance, 1/m for σ per unit grid value. World: Z up, right-handed.
//! Lights and emitters may instead be given in photometric units (lm, cd, lx, cd/m²) with
//! a colour; [`crate::photometry`] states the conversion.

use super::settings::MethodSpec;
use serde::Deserialize;
use std::path::PathBuf;

/// Fixed-size arrays read exactly: TOML arrays with more or fewer elements than the
/// Rust array are an error ("invalid length 4, expected exactly 2 elements"), where
/// serde's own array impl would ignore extra elements.
pub mod exact {
    use serde::{Deserialize, Deserializer, de::Error};

    /// `[T; N]` deserialised from a sequence of exactly `N` elements.
    pub struct Array<T, const N: usize>(pub [T; N]);

    impl<'de, T: Deserialize<'de>, const N: usize> Deserialize<'de> for Array<T, N> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            let v = Vec::<T>::deserialize(d)?;
            let len = v.len();
            v.try_into().map(Array).map_err(|_| {
                D::Error::invalid_length(len, &format!("exactly {N} elements").as_str())
            })
        }
    }

    /// A field `[T; N]` of exactly `N` elements.
    pub fn array<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
        d: D,
    ) -> Result<[T; N], D::Error> {
        Array::deserialize(d).map(|a| a.0)
    }

    /// An optional field `[T; N]` of exactly `N` elements (with `#[serde(default)]`).
    pub fn option<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
        d: D,
    ) -> Result<Option<[T; N]>, D::Error> {
        Option::<Array<T, N>>::deserialize(d).map(|o| o.map(|a| a.0))
    }

    /// An optional 4×4 matrix: exactly four rows of exactly four numbers.
    pub fn matrix<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[[f64; 4]; 4]>, D::Error> {
        Option::<Array<Array<f64, 4>, 4>>::deserialize(d).map(|o| o.map(|m| m.0.map(|r| r.0)))
    }
}

/// RGB given as one number (grey) or three.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Rgb {
    Grey(f32),
    Colour(#[serde(deserialize_with = "exact::array")] [f32; 3]),
}

impl Rgb {
    pub fn vec3(self) -> glam::Vec3 {
        match self {
            Rgb::Grey(v) => glam::Vec3::splat(v),
            Rgb::Colour(c) => glam::Vec3::from_array(c),
        }
    }
}

/// The whole scene file.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub camera: Option<CameraSpec>,
    pub render: Option<RenderSpec>,
    #[serde(default, rename = "volume")]
    pub volumes: Vec<VolumeSpec>,
    /// `[[light]]` tables; when none is given, a sun and a dim sky are used.
    #[serde(rename = "light")]
    pub lights: Option<Vec<LightSpec>>,
    #[serde(default, rename = "surface")]
    pub surfaces: Vec<SurfaceSpec>,
    #[serde(default, rename = "quad")]
    pub quads: Vec<QuadSpec>,
    /// `[cache]`: settings of `method = "cached"` (see `cache::CacheSettings`); its
    /// `preset` gives the values of the keys it leaves out.
    #[serde(default, deserialize_with = "cache_table")]
    pub cache: Option<CacheTable>,
    /// `[sequence]`: frames, time mapping, camera and light keyframes (`fumee sequence`;
    /// ignored by `fumee render`). See [`SequenceSpec`].
    pub sequence: Option<SequenceSpec>,
    /// `[visibility]`: the visibility map (S = C/K along the view rays) and the FDS-style
    /// slice of C/K(x). See [`VisibilitySpec`].
    pub visibility: Option<VisibilitySpec>,
    /// `[legibility]`: the luminance contrast of a marked sign. See [`LegibilitySpec`].
    pub legibility: Option<LegibilitySpec>,
}

impl SceneFile {
    /// Whether renders of this scene write the visibility outputs (`[visibility]` given).
    pub fn visibility_on(&self) -> bool {
        self.visibility.is_some()
    }

    /// Whether renders of this scene write the sign legibility (`[legibility]` given, or
    /// a `[[quad]]` with `sign = true`).
    pub fn legibility_on(&self) -> bool {
        self.legibility.is_some() || self.quads.iter().any(|q| q.sign == Some(true))
    }
}

/// Which sign Jin's visibility constant is for: C = 8 for a light-emitting sign, 3 for a
/// light-reflecting one.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SignKind {
    #[default]
    Emitting,
    Reflecting,
}

/// A world axis.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

/// `[visibility]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisibilitySpec {
    /// Write the per-pixel visibility map (default true).
    pub map: Option<bool>,
    /// The sign kind whose visibility S = C/K the PNG shows (default "emitting").
    pub sign_kind: Option<SignKind>,
    /// Cap of S, m (default 30, FDS' `MAXIMUM_VISIBILITY`).
    pub max_visibility: Option<f32>,
    /// Normal axis of the slice of C/K(x) (default: no slice).
    pub slice_axis: Option<Axis>,
    /// Coordinate of the slice plane along `slice_axis`, m (default 1.8: eye height).
    pub slice_at: Option<f32>,
    /// Pixel size of the slice, m (default: the finest voxel of the media).
    pub slice_step: Option<f32>,
}

/// `[legibility]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegibilitySpec {
    /// The glTF material or mesh that is the sign (else the `[[quad]]` with `sign = true`).
    pub sign: Option<String>,
    /// Weber contrast at or above which the sign is legible (default 0.05).
    pub threshold: Option<f32>,
    /// Width of the surround ring, pixels (default 4).
    pub ring_px: Option<u32>,
    /// Pixels left out between the sign's outline and the ring (default 1).
    pub gap_px: Option<u32>,
}

/// A `[cache]` table read: the settings and the keys it writes.
#[derive(Clone, Debug, Default)]
pub struct CacheTable {
    pub settings: crate::scene::CacheSettings,
    /// The keys written in the table (kept as written by `scene::cache_auto`).
    pub keys: Vec<String>,
}

/// `[cache]` through [`CacheSettings::from_table_with_keys`](crate::scene::CacheSettings::from_table_with_keys):
/// the preset's values under the table's own keys.
fn cache_table<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<CacheTable>, D::Error> {
    let table = toml::Value::deserialize(d)?;
    crate::scene::CacheSettings::from_table_with_keys(table)
        .map(|(settings, keys)| Some(CacheTable { settings, keys }))
        .map_err(serde::de::Error::custom)
}

/// Pixel filter: `box` (uniform jitter over the pixel, Cycles' BOX) or `point` (pixel centres).
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PixelFilter {
    #[default]
    Box,
    Point,
}

/// `[camera]`: a look-at pinhole. Missing position/look_at are framed on the volumes.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    #[serde(default, deserialize_with = "exact::option")]
    pub position: Option<[f32; 3]>,
    #[serde(default, deserialize_with = "exact::option")]
    pub look_at: Option<[f32; 3]>,
    #[serde(default, deserialize_with = "exact::option")]
    pub up: Option<[f32; 3]>,
    /// Vertical field of view, degrees (default 40).
    pub fov: Option<f32>,
    /// [width, height] in pixels (default [512, 384]).
    #[serde(default, deserialize_with = "exact::option")]
    pub resolution: Option<[u32; 2]>,
    pub pixel_filter: Option<PixelFilter>,
}

/// `[render]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderSpec {
    /// `"path"`, `"single"`, `"cached"` or `"auto"`.
    pub method: Option<MethodSpec>,
    /// Render until the estimated relative error of the smoke pixels is at most this.
    pub target_error: Option<f32>,
    /// Cap of a `target_error` render, samples per pixel (default 4096).
    pub max_spp: Option<u32>,
    /// Samples per pixel (default 64).
    pub spp: Option<u32>,
    /// Samples per pixel where the pixel straddles a geometric edge (a silhouette, a
    /// crease, a change of material or depth), when above `spp` (default 0: off).
    pub edge_spp: Option<u32>,
    pub seed: Option<u64>,
    /// Limits counted like Cycles': N allows N+1 scattering vertices of that kind.
    pub max_bounces: Option<u32>,
    pub volume_bounces: Option<u32>,
    pub surface_bounces: Option<u32>,
    /// Output EXR path (relative to the current directory); PNG beside it.
    pub output: Option<PathBuf>,
    pub png: Option<bool>,
    /// PNG exposure in stops.
    pub exposure: Option<f32>,
    /// Also write a false-colour luminance PNG (`*_false.png`).
    pub false_colour: Option<bool>,
    /// Also write the luminance in cd/m² (`683 · Y` of the radiance): a `luminance.Y` layer
    /// in the EXR and a false-colour log map with a legend in cd/m² (`*_luminance.png`).
    pub luminance: Option<bool>,
    /// AOV layers: any of "depth", "transmittance", "albedo", "normal".
    pub aovs: Option<Vec<String>>,
    pub threads: Option<usize>,
    /// `method = "single"`: march step along camera rays, in voxels (default 1).
    pub step_voxels: Option<f32>,
    /// `method = "single"`: march step along shadow rays, in voxels (default: step_voxels).
    pub shadow_step_voxels: Option<f32>,
    /// Denoise the beauty with Intel Open Image Denoise (default false); the undenoised
    /// image is written beside it as `<stem>_noisy.exr`.
    #[serde(default, deserialize_with = "denoise_flag")]
    pub denoise: Option<bool>,
}

/// `render.denoise`: `true` or `false`; any other value is an error naming the key.
fn denoise_flag<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<bool>, D::Error> {
    match toml::Value::deserialize(d)? {
        toml::Value::Boolean(b) => Ok(Some(b)),
        other => Err(serde::de::Error::custom(format!(
            "render.denoise must be true or false (got {other})"
        ))),
    }
}

/// Which voxel-centre convention a volume uses.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum VoxelCentreSpec {
    #[default]
    Openvdb,
    Cycles,
}

/// An object transform: scale, then rotation (XYZ Euler, degrees), then translation;
/// or a full row-major 4×4 matrix (column-vector convention: p' = M·p).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransformSpec {
    #[serde(default, deserialize_with = "exact::option")]
    pub translate: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "exact::option")]
    pub rotate_deg: Option<[f64; 3]>,
    pub scale: Option<ScaleSpec>,
    #[serde(default, deserialize_with = "exact::matrix")]
    pub matrix: Option<[[f64; 4]; 4]>,
}

#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(untagged)]
pub enum ScaleSpec {
    Uniform(f64),
    Axes(#[serde(deserialize_with = "exact::array")] [f64; 3]),
}

/// `[volume.emission]`: `ε = scale · colour · e(x)` W/(m³·sr) from grid `grid`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmissionSpec {
    pub grid: String,
    pub scale: Option<f32>,
    pub colour: Option<Rgb>,
}

/// `[[volume]]`: one VDB file's smoke.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VolumeSpec {
    /// The `.vdb` file (relative to the scene file). Required.
    pub file: PathBuf,
    /// Density grid name (default "density"; without one, the file's density-like grid,
    /// see `density_like_grid` in `scene/media.rs`).
    pub grid: Option<String>,
    /// σ_t per unit grid value, 1/m. Grey unless sigma_s/sigma_a are given. Default:
    /// chosen from the grid so the median optical depth through the smoke is 1
    /// ([`crate::scene::auto::auto_density_scale`]), printed and recorded in the EXR.
    pub density_scale: Option<f32>,
    /// Single-scattering albedo σ_s/σ_t (default 0.8; with `soot_density`,
    /// [`crate::scene::SOOT_ALBEDO`]).
    pub albedo: Option<Rgb>,
    /// The grid is a soot mass density ρ_s in kg/m³ (as FDS writes it): σ_t =
    /// `mass_extinction` · ρ_s, grey, albedo [`crate::scene::SOOT_ALBEDO`] unless given.
    /// Not with `density_scale`, `sigma_s` or `sigma_a`.
    pub soot_density: Option<bool>,
    /// Mass-specific extinction coefficient K_m of the soot, m²/kg (default
    /// [`crate::scene::SOOT_MASS_EXTINCTION`], FDS' default); only with `soot_density`.
    pub mass_extinction: Option<f32>,
    /// Explicit σ_s and σ_a per unit grid value (1/m); replace density_scale and albedo.
    pub sigma_s: Option<Rgb>,
    pub sigma_a: Option<Rgb>,
    /// Henyey–Greenstein g in (−1, 1) (default 0, isotropic).
    pub anisotropy: Option<f32>,
    pub voxel_centre: Option<VoxelCentreSpec>,
    pub transform: Option<TransformSpec>,
    pub emission: Option<EmissionSpec>,
    /// Replace NaN/inf voxels by 0 instead of refusing the file.
    pub sanitize: Option<bool>,
}

/// `[[light]]`, selected by `type`.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum LightSpec {
    Sun(SunSpec),
    Point(PointSpec),
    Spot(SpotSpec),
    Environment(EnvironmentSpec),
}

impl LightSpec {
    /// The IES profile a point or spot light reads, if any.
    pub fn ies_file(&self) -> Option<&std::path::Path> {
        match self {
            LightSpec::Point(p) => p.ies.as_deref(),
            LightSpec::Spot(s) => s.ies.as_deref(),
            _ => None,
        }
    }
}

/// A distant light: irradiance `irradiance` W/m² (or illuminance `lux` lx) on a surface
/// facing it.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SunSpec {
    /// Direction from the scene towards the sun (need not be unit). Required.
    #[serde(deserialize_with = "exact::array")]
    pub direction_to_sun: [f32; 3],
    pub irradiance: Option<Rgb>,
    /// Illuminance lx on a surface facing the sun (instead of `irradiance`).
    pub lux: Option<f32>,
    /// Colour of a photometric value (linear RGB, scaled to the value's luminance; default 1).
    pub colour: Option<Rgb>,
    /// Angular diameter in degrees (default 0: a delta direction).
    pub angle_deg: Option<f32>,
}

/// A point light: `power` W (intensity P/(4π) W/sr) or `intensity` W/sr; or `lumens` lm
/// or `candela` cd with a `colour`; or an IES profile `ies`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    #[serde(deserialize_with = "exact::array")]
    pub position: [f32; 3],
    pub power: Option<Rgb>,
    pub intensity: Option<Rgb>,
    /// Luminous flux, lm.
    pub lumens: Option<f32>,
    /// Luminous intensity, cd (the peak of the profile with `ies`).
    pub candela: Option<f32>,
    /// Colour of a photometric value (default 1).
    pub colour: Option<Rgb>,
    /// Radius in metres: a disk facing the shaded point, as Cycles (default 0).
    pub radius: Option<f32>,
    /// An IES LM-63 profile (relative to the scene file).
    pub ies: Option<PathBuf>,
    /// The profile's nadir (θ = 0), default [0, 0, -1]; only with `ies`.
    #[serde(default, deserialize_with = "exact::option")]
    pub direction: Option<[f32; 3]>,
    /// Turn of the profile's C-planes about the nadir, degrees (default 0); only with `ies`.
    pub ies_rotate_deg: Option<f32>,
}

/// A spot light: a point light restricted to a cone with a smooth edge.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpotSpec {
    #[serde(deserialize_with = "exact::array")]
    pub position: [f32; 3],
    /// The direction the spot points to. Required.
    #[serde(deserialize_with = "exact::array")]
    pub direction: [f32; 3],
    pub power: Option<Rgb>,
    pub intensity: Option<Rgb>,
    /// Luminous flux emitted inside the cone, lm.
    pub lumens: Option<f32>,
    /// Luminous intensity on the axis (the peak of the profile with `ies`), cd.
    pub candela: Option<f32>,
    /// Colour of a photometric value (default 1).
    pub colour: Option<Rgb>,
    pub radius: Option<f32>,
    /// An IES LM-63 profile, its nadir along `direction`.
    pub ies: Option<PathBuf>,
    /// Turn of the profile's C-planes about the nadir, degrees (default 0); only with `ies`.
    pub ies_rotate_deg: Option<f32>,
    /// Full cone angle, degrees (default 45), as Blender's spot_size.
    pub cone_deg: Option<f32>,
    /// Fraction of the cone over which intensity fades (smoothstep), as Blender's spot_blend (default 0.15).
    pub blend: Option<f32>,
}

/// A constant environment of radiance `radiance` W/(m²·sr) (or `luminance` cd/m²) in
/// every direction.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentSpec {
    pub radiance: Option<Rgb>,
    /// Luminance, cd/m² (instead of `radiance`).
    pub luminance: Option<f32>,
    /// Colour of a photometric value (default 1).
    pub colour: Option<Rgb>,
}

/// `[[surface]]`: a glTF 2.0 file (.gltf or .glb).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSpec {
    pub file: PathBuf,
    pub transform: Option<TransformSpec>,
    /// The file's up axis: `"y"` (glTF's own convention, the default) or `"z"` (as CFD
    /// and CAD tools often export); a Z-up file is taken as it is, in fumee's Z-up world.
    pub up_axis: Option<UpAxis>,
    /// The unit of the file's emission (`emissiveFactor × emissiveStrength × texture`):
    /// `"W/(m2 sr)"` (radiance, the default) or `"cd/m2"` (each channel read as cd/m², so
    /// the luminance is `Y` of the value in cd/m²; the radiance is the value / 683).
    pub emission_unit: Option<EmissionUnit>,
}

/// The unit of a glTF file's emission values.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
pub enum EmissionUnit {
    /// Radiance, W/(m²·sr).
    #[default]
    #[serde(rename = "W/(m2 sr)")]
    Radiance,
    /// Luminance, cd/m².
    #[serde(rename = "cd/m2")]
    Luminance,
}

/// The up axis of a glTF file's coordinates.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    /// +Y up (the glTF specification): rotated into fumee's +Z-up world.
    #[default]
    Y,
    /// +Z up: already in fumee's world axes.
    Z,
}

/// `[[quad]]`: a parallelogram `corner + s·edge_u + t·edge_v`, s, t ∈ [0, 1], Lambert.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadSpec {
    #[serde(deserialize_with = "exact::array")]
    pub corner: [f32; 3],
    #[serde(deserialize_with = "exact::array")]
    pub edge_u: [f32; 3],
    #[serde(deserialize_with = "exact::array")]
    pub edge_v: [f32; 3],
    /// Lambert albedo (default 0.8).
    pub albedo: Option<Rgb>,
    /// Emitted radiance W/(m²·sr) from both sides, as a Cycles emission shader on a plane (default 0).
    pub emission: Option<Rgb>,
    /// Emitted luminance, cd/m² (instead of `emission`).
    pub luminance: Option<f32>,
    /// Colour of `luminance` (default 1).
    pub emission_colour: Option<Rgb>,
    /// This quad is the sign whose legibility is measured (default false).
    pub sign: Option<bool>,
}

// The `[sequence]` section: frames, time mapping, output pattern, and camera and light
// keyframes, read by `fumee sequence` (and ignored by `fumee render`).

/// How output frames map to simulation steps.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum TimeMap {
    /// Step `⌊s⌋` (the last step at or before the frame's time).
    #[default]
    Hold,
    /// `(1−w)·step ⌊s⌋ + w·step ⌊s⌋+1`, `w = s − ⌊s⌋`.
    Linear,
}

/// `[[sequence.camera]]`: a camera keyframe.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraKeySpec {
    /// Output frame number (may be fractional).
    pub time: f64,
    #[serde(deserialize_with = "exact::array")]
    pub position: [f32; 3],
    #[serde(deserialize_with = "exact::array")]
    pub look_at: [f32; 3],
    /// Vertical fov, degrees (default: `[camera] fov`, else 40).
    pub fov: Option<f32>,
}

/// `[[sequence.light]]`: a keyframe of light `light` (index into `[[light]]`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightKeySpec {
    pub light: usize,
    pub time: f64,
    /// Point and spot lights.
    #[serde(default, deserialize_with = "exact::option")]
    pub position: Option<[f32; 3]>,
    /// W/sr for point and spot lights, W/m² (irradiance) for a sun.
    pub intensity: Option<Rgb>,
}

/// `[sequence]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceSpec {
    /// First and last output frame, inclusive (default: the steps found on disk).
    #[serde(default, deserialize_with = "exact::option")]
    pub frames: Option<[i64; 2]>,
    /// Render every `step`-th frame (default 1).
    pub step: Option<i64>,
    pub time_map: Option<TimeMap>,
    /// Simulation step shown at the first frame (default: the first frame's number).
    pub start_step: Option<f64>,
    /// Simulation steps per output frame (default 1; 0.5 = slow motion).
    pub steps_per_frame: Option<f64>,
    /// Output pattern (default `frames/frame_####.exr`, relative to the current folder).
    pub output: Option<String>,
    /// Frames per second of the `--video` (default 24).
    pub fps: Option<f64>,
    /// Seed of frame f = render.seed + f (default false: the same seed every frame).
    pub vary_seed: Option<bool>,
    /// CSV camera path `time,px,py,pz,lx,ly,lz,fov` (relative to the scene file).
    pub camera_csv: Option<PathBuf>,
    #[serde(default)]
    pub camera: Vec<CameraKeySpec>,
    #[serde(default)]
    pub light: Vec<LightKeySpec>,
}
