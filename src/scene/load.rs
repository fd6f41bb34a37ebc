//! Building a [`Scene`] from a scene file, or from a bare `.vdb` with every default:
//! volumes, surfaces, lights, render and output settings, then the camera.

use super::file::{self, Rgb, SceneFile, VolumeSpec};
use super::light_spec::{build_light, photometric_value, profile_note};
use super::media::build_medium;
use super::transform::object_transform;
use super::validate::{check_camera_outside_solids, check_input_file, check_point};
use super::{
    AovKind, Camera, DEFAULT_AUTO_TARGET, DEFAULT_MAX_SPP, DEFAULT_STEP_VOXELS, Light, Lights,
    MIN_STEP_VOXELS, Method, MethodSpec, OutputSettings, RenderSettings, Scene, SceneError, auto,
    camera, check_max_spp, check_target_error, check_threads, invalid, threads_warning,
};
use crate::surface::{Material, Surfaces, quad};
use glam::{Affine3A, DAffine3, Vec3};
use std::path::{Path, PathBuf};

impl Scene {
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
            media.push(build_medium(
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
            let mut loaded = Surfaces::load(&file)?;
            if s.emission_unit.unwrap_or_default() == file::EmissionUnit::Luminance {
                loaded.scale_emission(1.0 / crate::photometry::LUMENS_PER_WATT);
            }
            parts.push((
                loaded,
                Affine3A::from_mat3_translation(m.matrix3.as_mat3(), m.translation.as_vec3()),
            ));
        }
        if !spec.quads.is_empty() {
            let mut tris = Vec::new();
            let mut mats = Vec::new();
            for (n, q) in spec.quads.iter().enumerate() {
                let what = format!("quad[{n}]");
                let albedo = q.albedo.map(Rgb::vec3).unwrap_or(Vec3::splat(0.8));
                let emission = match (q.emission, q.luminance) {
                    (Some(_), Some(_)) => {
                        return Err(invalid(
                            source,
                            format!(
                                "{what}: give emission (W/(m²·sr)) or luminance (cd/m²), not both"
                            ),
                        ));
                    }
                    (e, None) => {
                        if q.emission_colour.is_some() {
                            return Err(invalid(
                                source,
                                format!(
                                    "{what}.emission_colour is the colour of luminance (cd/m²), which is not given; emission is already RGB"
                                ),
                            ));
                        }
                        e.map(Rgb::vec3).unwrap_or(Vec3::ZERO)
                    }
                    (None, Some(l)) => photometric_value(
                        source,
                        &format!("{what}.luminance"),
                        l,
                        q.emission_colour,
                        &format!("{what}.emission_colour"),
                    )?,
                };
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
                    let what = format!("light[{n}]");
                    let (light, files) = build_light(source, &base, &what, l)?;
                    inputs.extend(files);
                    notes.extend(profile_note(&what, &light));
                    lights.lights.push(light);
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
        let step_voxels = r.step_voxels.unwrap_or(DEFAULT_STEP_VOXELS);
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
        let (target_error, max_spp) = target_settings(&r).map_err(|m| invalid(source, m))?;
        let settings = RenderSettings {
            method: match r.method {
                None | Some(MethodSpec::Path) | Some(MethodSpec::Auto) => Method::Path,
                Some(MethodSpec::Single) => Method::Single,
                Some(MethodSpec::Cached) => Method::Cached,
            },
            target_error,
            max_spp,
            auto_method: r.method == Some(MethodSpec::Auto),
            spp,
            edge_spp,
            seed: r.seed.unwrap_or(1),
            max_bounces: r.max_bounces.unwrap_or(1024),
            volume_bounces: r.volume_bounces.unwrap_or(1024),
            surface_bounces: r.surface_bounces.unwrap_or(1024),
            threads: r.threads,
            cache: {
                let c = spec.cache.clone().unwrap_or_default().settings;
                c.validate()
                    .map_err(|m| invalid(source, format!("cache.{m}")))?;
                c
            },
            step_voxels,
            shadow_step_voxels,
            denoise: r.denoise.unwrap_or(false),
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
            luminance: r.luminance.unwrap_or(false),
            aovs,
            visibility_map: false,
            slice: false,
            legibility: false,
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
        let mut framing = None;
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
                let from = auto::default_view(&points);
                let (w, h) = match c.resolution {
                    Some(_) => (w, h),
                    None => {
                        let (w, h) =
                            auto::default_resolution(auto::projected_aspect(&points, from));
                        if (w, h) != (512, 384) {
                            notes.push(format!(
                                "{}{w}x{h} chosen to fit the smoke's shape; set [camera] resolution (or --resolution) to override",
                                super::SHAPE_NOTE
                            ));
                        }
                        (w, h)
                    }
                };
                let cam =
                    Camera::framing_points(&points, from, fov, w, h, filter).map_err(cam_err)?;
                framing = Some((points, from));
                cam
            }
            _ => {
                return Err(invalid(
                    source,
                    "camera: give both position and look_at, or neither (to frame the volumes)",
                ));
            }
        };
        check_camera_outside_solids(source, &camera, &surfaces)?;

        let visibility = super::fire::visibility_settings(source, spec.visibility.as_ref())?;
        let legibility = super::fire::legibility_settings(source, &spec, &surfaces)?;
        output.visibility_map = visibility.as_ref().is_some_and(|v| v.map);
        output.slice = visibility.as_ref().is_some_and(|v| v.slice.is_some());
        output.legibility = legibility.is_some();
        let cache_keys = spec.cache.as_ref().map_or(Vec::new(), |c| c.keys.clone());
        let mut scene = Scene {
            camera,
            media,
            lights,
            surfaces,
            settings,
            output,
            inputs,
            warnings,
            notes,
            framing,
            cache_keys,
            visibility,
            legibility,
        };
        scene.check_memory().map_err(|m| invalid(source, m))?;
        scene.derive_cache_settings();
        Ok(scene)
    }
}

/// `render.target_error` and `render.max_spp` of `[render]` table `r`, checked: the
/// target within range (`method = "auto"` without one gets [`DEFAULT_AUTO_TARGET`]),
/// `max_spp` even and only with a target, and neither `spp` nor `edge_spp` beside a
/// target (a target render chooses its own sample count, the same in every pixel).
fn target_settings(r: &file::RenderSpec) -> Result<(Option<f32>, u32), String> {
    let auto = r.method == Some(MethodSpec::Auto);
    let target = match r.target_error {
        Some(t) => {
            check_target_error("render.target_error", t)?;
            Some(t)
        }
        None if auto => Some(DEFAULT_AUTO_TARGET),
        None => None,
    };
    if let Some(n) = r.max_spp {
        if target.is_none() {
            return Err(format!(
                "render.max_spp = {n} caps a target_error render, but there is no render.target_error; give target_error (e.g. 0.02), or spp for a fixed sample count"
            ));
        }
        check_max_spp("render.max_spp", n)?;
    }
    if target.is_some() {
        let why = if r.target_error.is_some() {
            "render.target_error"
        } else {
            "method = \"auto\" (which renders to render.target_error, 0.02 by default)"
        };
        if let Some(n) = r.spp {
            return Err(format!(
                "render.spp = {n} and {why} cannot both be given: a target renders in rounds until the error estimate meets it (cap: render.max_spp)"
            ));
        }
        if let Some(n) = r.edge_spp.filter(|&n| n > 0) {
            return Err(format!(
                "render.edge_spp = {n} and {why} cannot both be given: a target render takes the same samples in every pixel"
            ));
        }
    }
    Ok((target, r.max_spp.unwrap_or(DEFAULT_MAX_SPP)))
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
                soot_density: None,
                mass_extinction: None,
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
