//! `[cache]`: the settings of `method = "cached"` (the volume and surface irradiance
//! caches, `crate::cache`), with the defaults used when the section or a key is absent.

use serde::Deserialize;

/// The shape of a record's zone.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ZoneShape {
    /// The thesis' 18 axes, each shortened on its own.
    #[default]
    Adaptive,
    /// The classic baseline: a sphere of radius min_k d_k (the minimum distance),
    /// shortened as one while any axis fails the interpolation-error test; weight
    /// `r/|RP| − 1`, values the same per-axis fits as adaptive zones.
    Spherical,
}

/// `[cache] preset`: the values the keys absent from `[cache]` take.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CachePreset {
    /// The measured best choices ([`CacheSettings::default`]).
    #[default]
    Default,
    /// Every choice as the thesis describes it, with METHOD.md's readings where its text
    /// is missing ([`CacheSettings::thesis`]).
    Thesis,
}

/// Where the fill places a ray's first records (Algorithm 1's "if none").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FirstRecords {
    /// With density ∝ `T(x_e, x) σ_s(x)`, like the later records (default).
    #[default]
    Importance,
    /// At uniform random positions on `[x_e, x_s]`, as the thesis writes it.
    Uniform,
}

/// How a volume record's axes get their starting lengths from the surfaces around it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitialAxes {
    /// One ray along each axis: its distance to the nearest surface (default).
    #[default]
    Axis,
    /// The thesis' minimum distance to solid objects near each axis: the nearest surface
    /// hit of the record's own sample directions, each assigned to its nearest axis.
    Samples,
}

/// The extinction κ of a record's equivalent sources, in `E_i(p) ∝ e^{−κ·Δs}` where Δs
/// is how much farther p is from the source than the record centre.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SourceExtinction {
    /// Mean σ_t over one voxel centred on the record along the source's direction: the
    /// derivative of the source's transmittance as the lookup point moves toward or away
    /// from it (default; four σ_t lookups per source).
    #[default]
    Local,
    /// The thesis' average extinction, τ/d over the whole path to the source (to the
    /// smoke's exit for distant sources): one march per source, and a slope that belongs
    /// to the far smoke rather than the zone's.
    Path,
}

/// How a volume record's E_4π varies inside its zone.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Gradients {
    /// First order, `E_R + G1·Δ`, with `G1` the analytic derivative of the equivalent
    /// sources at the record centre (`sources::gradient_along`). Default: on heterogeneous
    /// smoke the second-order fit through d/2 and d carries the sources' convexity
    /// (1/d² and exponentials extrapolated away from the centre) and biased E up.
    #[default]
    Analytic,
    /// The thesis' second-order fit per axis from the sources' E at d/2 and d.
    Fit,
}

/// How the cached method integrates along camera rays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integration {
    /// Interpolate only L_i from the records; integrate T σ_s at voxel resolution (default:
    /// heterogeneous smoke varies at voxel scale: on the Mantaflow frame 3.0 % smoke-pixel
    /// relative RMSE against the trapezoid rule's 3.6 %, `tests/cache_accuracy.rs`).
    #[default]
    Voxel,
    /// The thesis' trapezoid rule on T σ_s L_i over control points at the entry, middle and
    /// exit of every zone the ray crosses, with trapezoids across the gaps between zones.
    Trapezoid,
}

/// Where the direct light of point, spot and sun lights comes from in the cached method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DirectLight {
    /// Stored in the records with the indirect light (the thesis' volume records).
    Records,
    /// Computed exactly at every integration point (records hold indirect light only, as
    /// the MDIC/HMDIC surface baselines do): sharp smoke self-shadowing and point lights in
    /// the smoke, at the cost of one shadow march per light per point. The default:
    /// `fumee bench presets` measures both (docs/METHODS.md, "The thesis preset").
    #[default]
    Exact,
}

/// How `method = "cached"` shades the surfaces (METHOD.md §2, `cache::surface`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SurfaceMethod {
    /// The path tracer's estimator at every surface hit (no surface cache).
    #[default]
    Path,
    /// Adaptive 8-sector records storing direct + indirect light.
    Aric,
    /// Circular records, radius = minimum hit distance, a = 1, indirect only.
    Mdic,
    /// Circular records, harmonic mean distance, a = 0.4, indirect only.
    Hmdic,
    /// Elliptical records spaced by the irradiance Hessian (Schwarzhaupt, Jensen, Jarosz
    /// 2012): semi-axes `R_i = sqrt(4 ε E/|λ_i|)` along the Hessian's eigenvectors, ε =
    /// `surface_threshold` (relative error), first-order extrapolation with the
    /// irradiance gradient, indirect only (`cache::surface_hessian`).
    Hessian,
}

/// Which Hessian bounds a `surfaces = "hessian"` record (`cache::surface_hessian`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HessianBound {
    /// The sum of the samples' patch Hessians, each with its own radiance (signed). The
    /// default: on the bench's Cornell box (64×64, equal ladders) it reaches 2 % and 1 %
    /// in 4.5 s and 11.7 s with about 1050 records, the occlusion-aware bound in 6.5 s and
    /// 15.3 s with about 1690 (floors 0.64 % and 0.85 %).
    #[default]
    Radiometric,
    /// Occlusion-aware: every hemisphere sample with the record's mean share of E, at
    /// the nearest hit distance of its stratum and the four next to it, matrix absolute
    /// values summed (no cancellation; black occluders count).
    Occlusion,
}

/// `[cache]`: settings of `method = "cached"`, with the defaults used when absent.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CacheSettings {
    /// Which values the absent keys take: `default` or `thesis`.
    pub preset: CachePreset,
    /// Derive the keys the scene file leaves out from the scene itself (walls around the
    /// smoke, lamps, mean free path, room size, image; `scene::cache_auto`), each derived
    /// value printed with its reason. Default true; false in the thesis preset.
    pub auto: bool,
    /// Records created per ray per fill iteration (the thesis' n, which it leaves open;
    /// default 1).
    pub records_per_step: usize,
    /// Fill iterations per ray (Algorithm 1's loop), at most.
    pub max_iterations: usize,
    /// Stop filling a ray when its estimate changes by at most this fraction.
    pub variability: f32,
    /// Bisections of the dichotomic zone search.
    pub bisections: u32,
    /// Stratified sphere directions per record (each one path).
    pub directions: usize,
    /// Interpolation-error threshold ρ of the axis shortening.
    pub threshold: f32,
    /// Temporal reuse in sequences: seed each frame's fill with the previous frame's
    /// still-valid records (`cache::temporal`).
    pub temporal: bool,
    /// Largest relative change of a record zone's optical depth for it to be kept.
    pub temporal_tolerance: f32,
    /// Temporal reuse: sequence frames read the records' irradiance from a lattice at the
    /// voxel centres, carried from frame to frame where no record changed (`lattice`).
    /// The temporal radiance cache's frames (`temporal_span` > 1) read their records
    /// directly.
    pub temporal_lattice: bool,
    /// Temporal radiance caching in sequences (`cache::lifespan`): the longest lifespan of
    /// a record, in frames. Records are created at key frames this far apart, evaluated at
    /// the neighbouring keys and, where their estimate is not linear in time, at the
    /// frames between (halving the interval), and interpolated in time for every frame.
    /// 1: every frame builds its own cache (with `temporal` reuse of the previous one).
    pub temporal_span: u32,
    /// Temporal radiance caching: largest relative difference (luminance) between a
    /// record's estimate at the middle of an interval and the linear interpolation of its
    /// ends for the interval to be interpolated without another key.
    pub temporal_error: f32,
    /// Halvings of an axis, at most.
    pub max_halvings: u32,
    /// Longest axis before shortening, in voxels of the density grid.
    pub max_radius_voxels: f32,
    /// Longest axis in anisotropic smoke (HG g ≠ 0), in voxels: a record holds the
    /// anisotropy ratio Ẽ/E_4π of its scattered light across its zone
    /// (`cache::view_phase`), which the equivalent sources do not model. Sun-lit plume,
    /// 72×96, against 2 × 1024-spp path references: 6 voxels gave a mean bias of
    /// −2.6 % (g = 0.6) and +0.7 % (g = 0.3), 2 voxels +0.04 % and +0.10 %, at 1.1–1.4×
    /// the time.
    pub anisotropic_radius_voxels: f32,
    /// Longest axis of a record with emitting smoke at its centre or at one of its 18
    /// axis ends (at `max_radius_voxels`), in voxels: a path's emitted light becomes a
    /// source at the path's first scattering, not where the smoke glows, so the sources
    /// misread E's variation near a flame. Flame family (`fumee bench suite` d), 72×96,
    /// 16 spp, against 2 × 1024-spp path references: 6 voxels +1.84 % mean bias, 3.85 %
    /// per pixel; 2 voxels here +0.07 %, 2.46 %, at 0.9× the time (fewer fill
    /// iterations); 2 voxels everywhere −0.42 %, 1.89 %, at 2.7× the time.
    pub emission_radius_voxels: f32,
    /// Longest axis in optical depth (σ_t along the axis, luminance; default 1 mean
    /// free path): in dense smoke, self-shadowing makes E vary at the scale of one mean
    /// free path, which the equivalent sources do not see. It sets the error floor on
    /// heterogeneous smoke (`fumee bench cache` climbs 1, 0.5, 0.35, 0.25). `inf` turns
    /// it off.
    pub max_optical_radius: f32,
    /// Stop creating records beyond this count.
    pub max_records: usize,
    /// Where a ray's first records go: `importance` (default) or `uniform`.
    pub first_records: FirstRecords,
    /// Starting axis lengths: `axis` (one ray per axis, default) or `samples`.
    pub initial_axes: InitialAxes,
    pub zone: ZoneShape,
    /// How a record's E varies along its axes: `analytic` (default) or `fit`.
    pub gradients: Gradients,
    /// The equivalent sources' extinction: `local` (default) or `path`.
    pub source_extinction: SourceExtinction,
    pub integration: Integration,
    pub direct: DirectLight,
    /// Fill pass: skip a finest-level pixel's ray when the already-filled rays around it
    /// all ended fully covered (`cache::fill`, `CachedVolume::neighbours_complete`).
    pub fill_skip_covered: bool,
    /// Render pass: evaluate E once per corner of a voxel lattice and blend trilinearly
    /// (`cache::lattice`) instead of at every sample's every step.
    pub lattice: bool,
    /// Write an image of the record positions projected on the view (`*_records.png`).
    pub record_image: bool,
    /// Surface shading: "path" (default), "aric", "mdic", "hmdic", "hessian".
    pub surfaces: SurfaceMethod,
    /// Stratified cosine-weighted hemisphere paths per surface record.
    pub surface_directions: usize,
    /// Light samples per ARIC surface record (its direct part).
    pub surface_light_samples: usize,
    /// ρ_min of the surface axes' shortening (the automatic threshold raises it for dark
    /// records); for `surfaces = "hessian"` the relative error ε of `R_i = sqrt(4 ε E/|λ_i|)`.
    pub surface_threshold: f32,
    /// α_max, degrees: largest normal difference a surface record accepts.
    pub surface_alpha_max: f32,
    /// Axis length bounds of surface records, as fractions of the surfaces' bounding diagonal.
    pub surface_min_radius: f32,
    pub surface_max_radius: f32,
    /// ARIC: record paths stop at surfaces already covered by records (in smoke only with
    /// `surface_smoke`; with `surface_pixel_direct`, whose records miss the direct part,
    /// adding one sample of every light there): the thesis' cache reuse while records are
    /// built (default true).
    pub surface_reuse: bool,
    /// Surface records' hemisphere rays take their first segment's smoke from the volume
    /// cache (in-scattered light integrated along it, transmittance as a weight) where the
    /// volume records cover it, instead of delta tracking it.
    pub surface_smoke: bool,
    /// ARIC with indirect light only in the records and the direct light sampled per pixel
    /// sample (as MDIC/HMDIC do); default false (the thesis' ARIC stores both).
    pub surface_pixel_direct: bool,
    /// ARIC: shadow rays per light (a stratified subset of the record's light samples)
    /// when the shortening and rotation tests re-estimate E away from the record: the
    /// subset's visible fraction scales the light's unoccluded irradiance (ratio
    /// estimator). 0 = a shadow ray to every light sample.
    pub surface_shape_shadow_rays: usize,
    /// `surfaces = "hessian"`: the radiometric Hessian (default) or the occlusion-aware
    /// bound.
    pub surface_hessian: HessianBound,
    /// ARIC: the share of a record's hemisphere paths aimed at the surfaces that point
    /// and spot lights light brightly (`cache::surface_guide`), the rest cosine-weighted;
    /// 0 = all cosine-weighted.
    pub surface_guide: f32,
}

impl Default for CacheSettings {
    fn default() -> Self {
        Self {
            preset: CachePreset::Default,
            auto: true,
            records_per_step: 1,
            max_iterations: 4,
            variability: 0.05,
            bisections: 5,
            directions: 128,
            threshold: 0.05,
            temporal: true,
            temporal_tolerance: 0.05,
            temporal_lattice: true,
            temporal_span: 8,
            temporal_error: 0.05,
            max_halvings: 4,
            max_radius_voxels: 6.0,
            anisotropic_radius_voxels: 2.0,
            emission_radius_voxels: 2.0,
            max_optical_radius: 1.0,
            max_records: 50_000,
            first_records: FirstRecords::Importance,
            initial_axes: InitialAxes::Axis,
            zone: ZoneShape::Adaptive,
            gradients: Gradients::Analytic,
            source_extinction: SourceExtinction::Local,
            integration: Integration::Voxel,
            direct: DirectLight::Exact,
            lattice: true,
            fill_skip_covered: true,
            record_image: false,
            surfaces: SurfaceMethod::Path,
            surface_directions: 512,
            surface_light_samples: 256,
            surface_threshold: 0.05,
            surface_alpha_max: 20.0,
            surface_min_radius: 0.005,
            surface_max_radius: 0.1,
            surface_reuse: true,
            surface_smoke: false,
            surface_pixel_direct: false,
            surface_shape_shadow_rays: 32,
            surface_hessian: HessianBound::Radiometric,
            surface_guide: 0.25,
        }
    }
}

/// Largest `directions` per volume record (128× the default; each direction is a path).
pub const MAX_DIRECTIONS: usize = 16_384;
/// Largest `surface_directions` and `surface_light_samples` per surface record.
pub const MAX_SURFACE_SAMPLES: usize = 65_536;

impl CacheSettings {
    /// The thesis preset: every choice of [`CacheSettings::default`] that departs from
    /// the thesis set back to the thesis' (docs/METHODS.md tabulates each with its
    /// measured effect):
    /// - records store the delta lights' direct light (`direct = "records"`);
    /// - second-order fits through d/2 and d (`gradients = "fit"`);
    /// - the sources' extinction is the path's average τ/d (`source_extinction = "path"`);
    /// - camera rays integrate by trapezoids over the zones' control points
    ///   (`integration = "trapezoid"`), records read at every point (`lattice = false`,
    ///   `temporal_lattice = false`);
    /// - no optical-depth cap on the axes (`max_optical_radius = inf`), axes starting
    ///   at the nearest surface hit of the record's sample rays (`initial_axes = "samples"`);
    /// - first records uniform on the ray (`first_records = "uniform"`), every pixel's
    ///   ray filled (`fill_skip_covered = false`);
    /// - surfaces by ARIC (`surfaces = "aric"`) with a shadow ray to every light sample
    ///   when re-estimating E (`surface_shape_shadow_rays = 0`) and cosine-weighted
    ///   record paths only (`surface_guide = 0`);
    /// - nothing derived from the scene (`auto = false`).
    pub fn thesis() -> Self {
        Self {
            preset: CachePreset::Thesis,
            auto: false,
            direct: DirectLight::Records,
            gradients: Gradients::Fit,
            source_extinction: SourceExtinction::Path,
            integration: Integration::Trapezoid,
            lattice: false,
            temporal_lattice: false,
            max_optical_radius: f32::INFINITY,
            initial_axes: InitialAxes::Samples,
            first_records: FirstRecords::Uniform,
            fill_skip_covered: false,
            surfaces: SurfaceMethod::Aric,
            surface_shape_shadow_rays: 0,
            surface_guide: 0.0,
            ..Self::default()
        }
    }

    /// The settings of `preset`, every key at the preset's value.
    pub fn of_preset(preset: CachePreset) -> Self {
        match preset {
            CachePreset::Default => Self::default(),
            CachePreset::Thesis => Self::thesis(),
        }
    }

    /// Reads a `[cache]` table: its `preset` (default `"default"`) gives the values of
    /// the keys the table leaves out, the table's own keys override them; unknown keys
    /// and wrong types are errors naming the key.
    pub fn from_table(table: toml::Value) -> Result<Self, String> {
        Self::from_table_with_keys(table).map(|(s, _)| s)
    }

    /// [`from_table`](Self::from_table), also returning the keys the table writes (which
    /// `scene::cache_auto` leaves as written).
    pub fn from_table_with_keys(table: toml::Value) -> Result<(Self, Vec<String>), String> {
        let toml::Value::Table(given) = table else {
            return Err("[cache] must be a table".into());
        };
        let preset = match given.get("preset") {
            None => CachePreset::Default,
            Some(v) => CachePreset::deserialize(v.clone()).map_err(|e| {
                format!(
                    "preset: {} (expected \"default\" or \"thesis\")",
                    e.message()
                )
            })?,
        };
        let base = toml::Value::try_from(Self::of_preset(preset)).map_err(|e| e.to_string())?;
        let toml::Value::Table(base) = base else {
            unreachable!("settings serialise to a table")
        };
        let with = |keys: &mut dyn Iterator<Item = (&String, &toml::Value)>| {
            let mut merged = base.clone();
            merged.extend(keys.map(|(k, v)| (k.clone(), v.clone())));
            Self::deserialize(toml::Value::Table(merged))
        };
        let keys: Vec<String> = given.keys().cloned().collect();
        with(&mut given.iter()).map(|s| (s, keys)).map_err(|e| {
            // A value's error does not say whose it is: the first key that fails alone.
            match given
                .iter()
                .find(|&(k, v)| with(&mut std::iter::once((k, v))).is_err())
            {
                Some((k, _)) if !e.message().contains(k.as_str()) => {
                    format!("{k}: {}", e.message())
                }
                _ => e.message().to_string(),
            }
        })
    }

    /// Checks ranges; the error names the key.
    pub fn validate(&self) -> Result<(), String> {
        let checks: [(&str, bool, String); 11] = [
            (
                "records_per_step",
                (1..=64).contains(&self.records_per_step),
                self.records_per_step.to_string(),
            ),
            (
                "max_iterations",
                (1..=64).contains(&self.max_iterations),
                self.max_iterations.to_string(),
            ),
            (
                "variability",
                self.variability.is_finite() && self.variability > 0.0,
                self.variability.to_string(),
            ),
            (
                "bisections",
                self.bisections <= 30,
                self.bisections.to_string(),
            ),
            (
                "directions",
                (1..=MAX_DIRECTIONS).contains(&self.directions),
                self.directions.to_string(),
            ),
            (
                "threshold",
                self.threshold.is_finite() && self.threshold > 0.0,
                self.threshold.to_string(),
            ),
            (
                "max_radius_voxels",
                self.max_radius_voxels.is_finite()
                    && self.max_radius_voxels > 0.0
                    && self.max_radius_voxels <= 1e4,
                self.max_radius_voxels.to_string(),
            ),
            (
                "anisotropic_radius_voxels",
                self.anisotropic_radius_voxels.is_finite()
                    && self.anisotropic_radius_voxels > 0.0
                    && self.anisotropic_radius_voxels <= 1e4,
                self.anisotropic_radius_voxels.to_string(),
            ),
            (
                "emission_radius_voxels",
                self.emission_radius_voxels.is_finite()
                    && self.emission_radius_voxels > 0.0
                    && self.emission_radius_voxels <= 1e4,
                self.emission_radius_voxels.to_string(),
            ),
            (
                "max_optical_radius",
                self.max_optical_radius > 0.0,
                self.max_optical_radius.to_string(),
            ),
            (
                "max_records",
                (1..=50_000_000).contains(&self.max_records),
                self.max_records.to_string(),
            ),
        ];
        for (key, ok, got) in checks {
            if !ok {
                return Err(format!("{key} is out of range (got {got})"));
            }
        }
        let ok_frac = |v: f32| v.is_finite() && v > 0.0 && v <= 1.0;
        let surface_checks: [(&str, bool, String); 7] = [
            (
                "surface_guide",
                (0.0..=0.9).contains(&self.surface_guide),
                format!("[0, 0.9], got {}", self.surface_guide),
            ),
            (
                "surface_directions",
                (1..=MAX_SURFACE_SAMPLES).contains(&self.surface_directions),
                format!(
                    "[1, {MAX_SURFACE_SAMPLES}], got {}",
                    self.surface_directions
                ),
            ),
            (
                "surface_light_samples",
                self.surface_light_samples <= MAX_SURFACE_SAMPLES,
                format!(
                    "[0, {MAX_SURFACE_SAMPLES}], got {}",
                    self.surface_light_samples
                ),
            ),
            (
                "surface_threshold",
                self.surface_threshold.is_finite() && self.surface_threshold > 0.0,
                format!("(0, inf), got {}", self.surface_threshold),
            ),
            (
                "surface_alpha_max",
                self.surface_alpha_max > 0.0 && self.surface_alpha_max <= 90.0,
                format!("(0, 90] degrees, got {}", self.surface_alpha_max),
            ),
            (
                "surface_min_radius",
                ok_frac(self.surface_min_radius),
                format!("(0, 1], got {}", self.surface_min_radius),
            ),
            (
                "surface_max_radius",
                ok_frac(self.surface_max_radius)
                    && self.surface_min_radius <= self.surface_max_radius,
                format!(
                    "(0, 1] and at least surface_min_radius ({}), got {}",
                    self.surface_min_radius, self.surface_max_radius
                ),
            ),
        ];
        for (key, ok, range) in surface_checks {
            if !ok {
                return Err(format!("{key} is out of range: must be within {range}"));
            }
        }
        if !(self.temporal_tolerance.is_finite() && self.temporal_tolerance >= 0.0) {
            return Err(format!(
                "temporal_tolerance is out of range (got {})",
                self.temporal_tolerance
            ));
        }
        if !(1..=1024).contains(&self.temporal_span) {
            return Err(format!(
                "temporal_span is out of range: must be within [1, 1024] frames (got {})",
                self.temporal_span
            ));
        }
        if !(self.temporal_error.is_finite() && self.temporal_error > 0.0) {
            return Err(format!(
                "temporal_error is out of range: must be a positive fraction (got {})",
                self.temporal_error
            ));
        }
        if self.max_halvings > 16 {
            return Err(format!(
                "max_halvings is out of range (got {})",
                self.max_halvings
            ));
        }
        Ok(())
    }
}
