//! `[[light]]` tables to [`Light`]s: radiometric keys (W, W/sr, W/m², W/(m²·sr)) or
//! photometric ones (lm, cd, lx, cd/m²) with a colour ([`crate::photometry`]), and IES
//! profiles ([`super::ies`]).
//!
//! Photometric values of lights:
//! - point: `lumens` Φ gives `I_v = Φ/(4π)` cd; `candela` gives `I_v`;
//! - spot: `lumens` is the flux emitted inside the cone with its blend,
//!   `I_v = Φ / Ω`, `Ω = 2π((1 − cos θ_o) − s/2)` (`s` the blend width in `cos θ`, the
//!   smoothstep integrating to one half of it); `candela` is the intensity on the axis.
//!   (`power` keeps Cycles' convention, `I = P/(4π)` whatever the cone.)
//! - with `ies`: the file's candela values as they are (absolute intensities), or scaled
//!   so that the peak is `candela`, or so that the flux `∫ I dω` emitted (inside a spot's
//!   cone, when `cone_deg` is given) is `lumens`. Radiometric keys are refused beside a
//!   profile: a profile is photometric.
//!
//! `I_v` becomes the radiometric intensity [`radiometric`]`(I_v, colour)`.

use super::file::{LightSpec, Rgb};
use super::ies::{IesProfile, OrientedProfile};
use super::validate::{check_dir, check_point, check_rgb};
use super::{Light, SceneError, invalid};
use crate::photometry::radiometric;
use glam::Vec3;
use std::f32::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Largest accepted photometric value of each unit, by the key's suffix: far above any
/// real light (stadium floodlights are ~1e6 lm, noon sunlight ~1.2e5 lx, the sun's disc
/// ~1.6e9 cd/m²) and below f32 overflow in the renderer's sums.
fn unit_of(key: &str) -> (&'static str, f32) {
    match key.rsplit('.').next().unwrap_or(key) {
        "lumens" => ("lm", 1e10),
        "candela" => ("cd", 1e10),
        "lux" => ("lx", 1e7),
        _ => ("cd/m²", 1e11),
    }
}

/// The radiometric RGB of the photometric value `q` given as `key` (its unit from the key's
/// name: `lumens`, `candela`, `lux`, or `luminance`), with the colour `colour` (key
/// `colour_key`; default white): [`radiometric`]`(q, colour)`. Errors name the file and
/// the key: `q` not finite or outside `[0, max]` of its unit, a colour with a negative
/// channel or no luminance.
pub(super) fn photometric_value(
    source: &Path,
    key: &str,
    q: f32,
    colour: Option<Rgb>,
    colour_key: &str,
) -> Result<Vec3, SceneError> {
    let (unit, max) = unit_of(key);
    if !q.is_finite() || !(0.0..=max).contains(&q) {
        return Err(invalid(
            source,
            format!("{key} must be finite and within [0, {max:e}] {unit} (got {q})"),
        ));
    }
    let c = colour.map_or(Vec3::ONE, Rgb::vec3);
    radiometric(q, c).map_err(|e| invalid(source, format!("{colour_key}: {e}")))
}

/// `colour` is only for photometric values: an error when it is given beside radiometric
/// keys (`what.colour` names it).
fn no_colour(source: &Path, what: &str, colour: Option<Rgb>, keys: &str) -> Result<(), SceneError> {
    if colour.is_some() {
        return Err(invalid(
            source,
            format!(
                "{what}.colour is the colour of a photometric value ({keys}); the radiometric keys are RGB already"
            ),
        ));
    }
    Ok(())
}

/// The strength keys of a point or spot light.
struct Strength {
    power: Option<Rgb>,
    intensity: Option<Rgb>,
    lumens: Option<f32>,
    candela: Option<f32>,
    colour: Option<Rgb>,
}

/// Which strength a point or spot light was given.
enum Given {
    /// Radiometric intensity, W/sr.
    Intensity(Vec3),
    /// Luminous flux, lm.
    Lumens(f32),
    /// Luminous intensity, cd.
    Candela(f32),
    /// Nothing (a profile's own candela values).
    None,
}

impl Strength {
    /// Reads the keys: exactly one of them (or none with a profile), in range.
    fn read(&self, source: &Path, what: &str, has_profile: bool) -> Result<Given, SceneError> {
        let given: Vec<&str> = [
            ("power", self.power.is_some()),
            ("intensity", self.intensity.is_some()),
            ("lumens", self.lumens.is_some()),
            ("candela", self.candela.is_some()),
        ]
        .iter()
        .filter(|k| k.1)
        .map(|k| k.0)
        .collect();
        if given.len() > 1 {
            return Err(invalid(
                source,
                format!(
                    "{what}: {} are given; give exactly one of power (W), intensity (W/sr), lumens (lm) or candela (cd)",
                    given.join(" and ")
                ),
            ));
        }
        if has_profile && (self.power.is_some() || self.intensity.is_some()) {
            return Err(invalid(
                source,
                format!(
                    "{what}: {} beside ies: an IES profile is photometric; scale it with lumens (its flux) or candela (its peak), or give neither for the file's own candela values",
                    given[0]
                ),
            ));
        }
        let check = |key: &str, q: f32| -> Result<f32, SceneError> {
            let (unit, max) = unit_of(key);
            if !q.is_finite() || !(0.0..=max).contains(&q) {
                return Err(invalid(
                    source,
                    format!("{what}.{key} must be finite and within [0, {max:e}] {unit} (got {q})"),
                ));
            }
            Ok(q)
        };
        Ok(
            match (self.power, self.intensity, self.lumens, self.candela) {
                (Some(p), ..) => {
                    no_colour(source, what, self.colour, "lumens or candela")?;
                    Given::Intensity(
                        check_rgb(source, &format!("{what}.power"), p.vec3(), 0.0, 1e12)?
                            / (4.0 * PI),
                    )
                }
                (_, Some(i), ..) => {
                    no_colour(source, what, self.colour, "lumens or candela")?;
                    Given::Intensity(check_rgb(
                        source,
                        &format!("{what}.intensity"),
                        i.vec3(),
                        0.0,
                        1e12,
                    )?)
                }
                (_, _, Some(l), _) => Given::Lumens(check("lumens", l)?),
                (_, _, _, Some(c)) => Given::Candela(check("candela", c)?),
                _ if has_profile => Given::None,
                _ => {
                    return Err(invalid(
                        source,
                        format!(
                            "{what}: give exactly one of power (W), intensity (W/sr), lumens (lm) or candela (cd)"
                        ),
                    ));
                }
            },
        )
    }

    /// The radiometric RGB of a luminous intensity `cd`, with the colour.
    fn rgb(&self, source: &Path, what: &str, cd: f32) -> Result<Vec3, SceneError> {
        let c = self.colour.map_or(Vec3::ONE, Rgb::vec3);
        radiometric(cd, c).map_err(|e| invalid(source, format!("{what}.colour: {e}")))
    }
}

/// For a point or spot light with an IES profile, what it emits: the file's peak and
/// flux, and the light's (after `lumens`, `candela` and a spot's cone), in cd and lm
/// (`683 · Y` of the RGB intensity); `None` for the other lights.
pub(super) fn profile_note(what: &str, light: &Light) -> Option<String> {
    let (Light::Point {
        intensity,
        profile: Some(p),
        ..
    }
    | Light::Spot {
        intensity,
        profile: Some(p),
        ..
    }) = light
    else {
        return None;
    };
    let peak = f64::from(crate::photometry::photometric(*intensity));
    let flux = peak * p.relative_flux(|d| f64::from(light.cone_factor(d)));
    Some(format!(
        "{what}: IES profile {}: the file gives a peak of {:.1} cd and {:.1} lm; the light emits a peak of {peak:.1} cd and {flux:.1} lm",
        p.profile.source,
        p.profile.peak_cd,
        p.profile.flux()
    ))
}

/// The profile of `ies` (relative to `base`) oriented with nadir `nadir`, turned by
/// `rotate` degrees; `what` names the light.
fn load_profile(
    source: &Path,
    base: &Path,
    what: &str,
    ies: &Path,
    nadir: Vec3,
    rotate: Option<f32>,
) -> Result<(OrientedProfile, PathBuf), SceneError> {
    let file = if ies.is_absolute() {
        ies.to_path_buf()
    } else {
        base.join(ies)
    };
    super::check_input_file(&format!("{what}.ies"), ies, &file).map_err(|m| invalid(source, m))?;
    let rotate = rotate.unwrap_or(0.0);
    if !rotate.is_finite() || rotate.abs() > 360.0 {
        return Err(invalid(
            source,
            format!("{what}.ies_rotate_deg must be within [-360, 360] (got {rotate})"),
        ));
    }
    let profile =
        IesProfile::load(&file).map_err(|m| invalid(source, format!("{what}.ies: {m}")))?;
    Ok((OrientedProfile::new(Arc::new(profile), nadir, rotate), file))
}

/// The light of `[[light]]` table `l`, and the files it reads (an IES profile); `what`
/// names the table in messages, which name `source` (the scene file); relative paths are
/// relative to `base`.
pub(super) fn build_light(
    source: &Path,
    base: &Path,
    what: &str,
    l: &LightSpec,
) -> Result<(Light, Vec<PathBuf>), SceneError> {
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
    let mut files = Vec::new();
    let light = match l {
        LightSpec::Sun(s) => {
            let angle = s.angle_deg.unwrap_or(0.0);
            if !angle.is_finite() || !(0.0..=90.0).contains(&angle) {
                return Err(invalid(
                    source,
                    format!("{what}.angle_deg must be within [0, 90] (got {angle})"),
                ));
            }
            let irradiance = match (s.irradiance, s.lux) {
                (Some(e), None) => {
                    no_colour(source, what, s.colour, "lux")?;
                    check_rgb(source, &format!("{what}.irradiance"), e.vec3(), 0.0, 1e9)?
                }
                (None, Some(lx)) => photometric_value(
                    source,
                    &format!("{what}.lux"),
                    lx,
                    s.colour,
                    &format!("{what}.colour"),
                )?,
                (Some(_), Some(_)) => {
                    return Err(invalid(
                        source,
                        format!("{what}: give irradiance (W/m²) or lux (lx), not both"),
                    ));
                }
                (None, None) => {
                    return Err(invalid(
                        source,
                        format!("{what}: a sun needs irradiance (W/m²) or lux (lx)"),
                    ));
                }
            };
            Light::Sun {
                to_sun: check_dir(
                    source,
                    &format!("{what}.direction_to_sun"),
                    s.direction_to_sun,
                )?,
                irradiance,
                cos_half: if angle > 0.0 {
                    (angle.to_radians() / 2.0).cos()
                } else {
                    1.0
                },
            }
        }
        LightSpec::Point(p) => {
            let strength = Strength {
                power: p.power,
                intensity: p.intensity,
                lumens: p.lumens,
                candela: p.candela,
                colour: p.colour,
            };
            let profile = match &p.ies {
                Some(ies) => {
                    let nadir = match p.direction {
                        Some(d) => check_dir(source, &format!("{what}.direction"), d)?,
                        None => -Vec3::Z,
                    };
                    let (prof, file) =
                        load_profile(source, base, what, ies, nadir, p.ies_rotate_deg)?;
                    files.push(file);
                    Some(prof)
                }
                None => {
                    if p.direction.is_some() || p.ies_rotate_deg.is_some() {
                        return Err(invalid(
                            source,
                            format!(
                                "{what}: direction and ies_rotate_deg orient an IES profile, and there is no ies: a point light without one shines equally everywhere"
                            ),
                        ));
                    }
                    None
                }
            };
            let intensity = match (strength.read(source, what, profile.is_some())?, &profile) {
                (Given::Intensity(i), _) => i,
                (Given::Lumens(f), None) => strength.rgb(source, what, f / (4.0 * PI))?,
                (Given::Candela(c), _) => strength.rgb(source, what, c)?,
                (Given::Lumens(f), Some(pr)) => {
                    let rel = pr.relative_flux(|_| 1.0) as f32;
                    strength.rgb(source, what, f / rel)?
                }
                (Given::None, Some(pr)) => strength.rgb(source, what, pr.profile.peak_cd as f32)?,
                (Given::None, None) => {
                    unreachable!("Strength::read requires a key without a profile")
                }
            };
            Light::Point {
                position: check_point(source, &format!("{what}.position"), p.position)?,
                intensity,
                radius: radius(p.radius)?,
                profile,
            }
        }
        LightSpec::Spot(s) => {
            let axis = check_dir(source, &format!("{what}.direction"), s.direction)?;
            let profile = match &s.ies {
                Some(ies) => {
                    let (prof, file) =
                        load_profile(source, base, what, ies, axis, s.ies_rotate_deg)?;
                    files.push(file);
                    Some(prof)
                }
                None if s.ies_rotate_deg.is_some() => {
                    return Err(invalid(
                        source,
                        format!(
                            "{what}.ies_rotate_deg orients an IES profile, and there is no ies"
                        ),
                    ));
                }
                None => None,
            };
            // A profile without cone_deg is not clipped: the cone spans the sphere.
            let (cos_outer, smooth) = if profile.is_some() && s.cone_deg.is_none() {
                if s.blend.is_some() {
                    return Err(invalid(
                        source,
                        format!(
                            "{what}.blend fades the edge of the cone, and with ies there is no cone unless cone_deg is given"
                        ),
                    ));
                }
                (-1.0, 0.0)
            } else {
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
                (cos_outer, (1.0 - cos_outer) * blend)
            };
            let strength = Strength {
                power: s.power,
                intensity: s.intensity,
                lumens: s.lumens,
                candela: s.candela,
                colour: s.colour,
            };
            let intensity = match (strength.read(source, what, profile.is_some())?, &profile) {
                (Given::Intensity(i), _) => i,
                (Given::Candela(c), _) => strength.rgb(source, what, c)?,
                (Given::Lumens(f), None) => {
                    let omega = 2.0 * PI * ((1.0 - cos_outer) - smooth / 2.0);
                    strength.rgb(source, what, f / omega)?
                }
                (Given::Lumens(f), Some(pr)) => {
                    let cone = Light::Spot {
                        position: Vec3::ZERO,
                        axis,
                        intensity: Vec3::ONE,
                        radius: 0.0,
                        cos_outer,
                        smooth,
                        profile: None,
                    };
                    let rel = pr.relative_flux(|d| f64::from(cone.cone_factor(d))) as f32;
                    if rel <= 0.0 {
                        return Err(invalid(
                            source,
                            format!(
                                "{what}: the profile {} emits nothing inside the cone, so lumens cannot be given to it",
                                pr.profile.source
                            ),
                        ));
                    }
                    strength.rgb(source, what, f / rel)?
                }
                (Given::None, Some(pr)) => strength.rgb(source, what, pr.profile.peak_cd as f32)?,
                (Given::None, None) => {
                    unreachable!("Strength::read requires a key without a profile")
                }
            };
            Light::Spot {
                position: check_point(source, &format!("{what}.position"), s.position)?,
                axis,
                intensity,
                radius: radius(s.radius)?,
                cos_outer,
                smooth,
                profile,
            }
        }
        LightSpec::Environment(e) => {
            let radiance = match (e.radiance, e.luminance) {
                (Some(r), None) => {
                    no_colour(source, what, e.colour, "luminance")?;
                    check_rgb(source, &format!("{what}.radiance"), r.vec3(), 0.0, 1e9)?
                }
                (None, Some(l)) => photometric_value(
                    source,
                    &format!("{what}.luminance"),
                    l,
                    e.colour,
                    &format!("{what}.colour"),
                )?,
                (Some(_), Some(_)) => {
                    return Err(invalid(
                        source,
                        format!("{what}: give radiance (W/(m²·sr)) or luminance (cd/m²), not both"),
                    ));
                }
                (None, None) => {
                    return Err(invalid(
                        source,
                        format!(
                            "{what}: an environment needs radiance (W/(m²·sr)) or luminance (cd/m²)"
                        ),
                    ));
                }
            };
            Light::Environment { radiance }
        }
    };
    Ok((light, files))
}
