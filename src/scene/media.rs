//! The participating media of `[[volume]]` tables: the grid read from the VDB file, its
//! transform, extinction and albedo (given, or chosen from the grid), phase and emission.

use super::file::{Rgb, VolumeSpec, VoxelCentreSpec};
use super::transform::object_transform;
use super::validate::{check_precision, check_rgb};
use super::{SceneError, auto, invalid};
use crate::medium::{Emission, Medium};
use crate::vdb::{GridClass, VdbFile};
use crate::volume::{self, NonFinitePolicy, VoxelCentre};
use glam::Vec3;
use std::path::Path;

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
/// Mass-specific extinction coefficient K_m of smoke soot, m²/kg: FDS' default
/// (`MASS_EXTINCTION_COEFFICIENT`, FDS User's Guide), the value Mulholland and Croarkin
/// measured for post-flame soot of many fuels (Fire and Materials 24 (2000) 227–230:
/// 8700 ± 1100 m²/kg at 633 nm).
pub const SOOT_MASS_EXTINCTION: f32 = 8700.0;
/// Single-scattering albedo σ_s/σ_t of flaming soot: the middle of the 0.2–0.3 that Bond
/// and Bergstrom give for freshly emitted light-absorbing carbon at 550 nm (Aerosol
/// Science and Technology 40 (2006) 27–67).
pub const SOOT_ALBEDO: f32 = 0.25;
/// A soot density above this (kg/m³; σ_t = 87 /m at K_m = 8700 m²/kg, a visibility
/// under 0.1 m) is far beyond any fire's smoke: the grid is likely not in kg/m³.
const SOOT_DENSITY_PLAUSIBLE: f32 = 0.01;
/// Largest accepted σ_t·voxel: beyond it a voxel is opaque to 4000 orders of magnitude.
const MAX_OPTICAL_DEPTH_PER_VOXEL: f32 = 1e4;

/// The medium of `[[volume]]` table `v`, read from `file` (its resolved path); `what`
/// names the table in messages, which name `source` (the scene file). Non-fatal remarks
/// go to `warnings`, choices made for the user (an automatic extinction scale, the grid
/// picked) to `notes`.
pub(super) fn build_medium(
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

    let soot = v.soot_density.unwrap_or(false);
    if soot {
        for (given, key) in [
            (v.density_scale.is_some(), "density_scale"),
            (v.sigma_s.is_some(), "sigma_s"),
            (v.sigma_a.is_some(), "sigma_a"),
        ] {
            if given {
                return Err(invalid(
                    source,
                    format!(
                        "{what}: soot_density = true sets σ_t = mass_extinction × ρ_soot; {key} cannot be given with it (set mass_extinction and albedo instead)"
                    ),
                ));
            }
        }
    } else if let Some(k) = v.mass_extinction {
        return Err(invalid(
            source,
            format!(
                "{what}.mass_extinction = {k} applies to a soot density grid: set soot_density = true (or give density_scale for a dimensionless grid)"
            ),
        ));
    }
    let (sigma_t, sigma_s) = match (v.sigma_s, v.sigma_a) {
        _ if soot => {
            let k = v.mass_extinction.unwrap_or(SOOT_MASS_EXTINCTION);
            if !k.is_finite() || !(0.0..=1e6).contains(&k) || k == 0.0 {
                return Err(invalid(
                    source,
                    format!("{what}.mass_extinction must be within (0, 1e6] m²/kg (got {k})"),
                ));
            }
            let albedo = check_rgb(
                source,
                &format!("{what}.albedo"),
                v.albedo.map(Rgb::vec3).unwrap_or(Vec3::splat(SOOT_ALBEDO)),
                0.0,
                1.0,
            )?;
            if let Some((_, vmax)) = density.active_range()
                && vmax > SOOT_DENSITY_PLAUSIBLE
            {
                warnings.push(format!(
                    "{what}: soot_density = true but grid '{grid_name}' reaches {vmax:e} kg/m³ (σ_t {:e} /m): fire smoke stays below {SOOT_DENSITY_PLAUSIBLE} kg/m³; is the grid a dimensionless density (Mantaflow, Houdini, EmberGen)? Then use density_scale",
                    vmax * k
                ));
            }
            notes.push(format!(
                "{what}: soot density grid: σ_t = {} m²/kg × ρ_soot, albedo {:?}",
                format_scale(k),
                albedo.to_array()
            ));
            (Vec3::splat(k), albedo * k)
        }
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
