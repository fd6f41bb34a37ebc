//! The fire-safety outputs of a scene, as read from `[visibility]`, `[legibility]` and
//! the `sign` key of `[[quad]]`: their settings checked, and the sign resolved to the
//! triangles that show it. The computations are in [`crate::visibility`].

use super::file::{Axis, SceneFile, SignKind, VisibilitySpec};
use super::{SceneError, invalid};
use crate::surface::Surfaces;
use std::path::Path;

/// Jin's visibility constant for a light-emitting sign: S = 8/K (T. Jin, "Visibility
/// through fire smoke", Journal of Fire & Flammability 9 (1978) 135–155; the FDS
/// Technical Reference Guide's `VISIBILITY_FACTOR` default).
pub const C_EMITTING: f32 = 8.0;
/// Jin's visibility constant for a light-reflecting sign: S = 3/K.
pub const C_REFLECTING: f32 = 3.0;
/// Cap of the visibility distance, m: FDS' `MAXIMUM_VISIBILITY` default.
pub const DEFAULT_MAX_VISIBILITY: f32 = 30.0;
/// Height of the default slice plane, m: the eye height at which FDS users read
/// visibility slices.
pub const DEFAULT_SLICE_AT: f32 = 1.8;
/// Default legibility threshold of the Weber contrast: the 5 % contrast threshold with
/// which the WMO defines the meteorological optical range (WMO Guide to Instruments and
/// Methods of Observation, WMO-No. 8, ch. 9), a more conservative value than
/// Koschmieder's 2 %.
pub const DEFAULT_CONTRAST_THRESHOLD: f32 = 0.05;
/// Default width of the surround ring, pixels.
pub const DEFAULT_RING_PX: u32 = 4;
/// Default gap between the sign's outline and the ring, pixels.
pub const DEFAULT_GAP_PX: u32 = 1;

impl SignKind {
    /// Jin's constant C of this sign kind ([`C_EMITTING`], [`C_REFLECTING`]).
    pub fn constant(self) -> f32 {
        match self {
            SignKind::Emitting => C_EMITTING,
            SignKind::Reflecting => C_REFLECTING,
        }
    }
}

impl Axis {
    /// 0, 1, 2 for x, y, z.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// An axis-aligned plane `x[axis] = at`, sampled every `step` metres.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SlicePlane {
    pub axis: Axis,
    pub at: f32,
    /// Pixel size, m; `None`: the finest voxel of the media.
    pub step: Option<f32>,
}

/// The settings of `[visibility]`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct VisibilitySettings {
    /// Write the per-pixel visibility map.
    pub map: bool,
    /// The sign kind whose S the false-colour PNG shows.
    pub sign_kind: SignKind,
    /// Cap of S, m.
    pub max_visibility: f32,
    /// The slice of C/K(x), if any.
    pub slice: Option<SlicePlane>,
    /// Coordinate of the slice when `slice_axis` is given without `slice_at` (for the
    /// reference of defaults).
    pub slice_at: f32,
}

/// The settings of `[legibility]`, with the sign resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct LegibilitySettings {
    /// What the sign is, for messages and the sidecar (`quad[2]`, `material 'Exit'`).
    pub sign: String,
    /// `is_sign[t]`: triangle `t` of the scene's surfaces shows the sign.
    pub is_sign: Vec<bool>,
    pub threshold: f32,
    pub ring_px: u32,
    pub gap_px: u32,
}

/// The `[visibility]` settings of `spec` (`None` without the table); errors name `source`.
pub(super) fn visibility_settings(
    source: &Path,
    spec: Option<&VisibilitySpec>,
) -> Result<Option<VisibilitySettings>, SceneError> {
    let Some(v) = spec else {
        return Ok(None);
    };
    let max_visibility = v.max_visibility.unwrap_or(DEFAULT_MAX_VISIBILITY);
    if !max_visibility.is_finite() || !(0.1..=1e5).contains(&max_visibility) {
        return Err(invalid(
            source,
            format!("visibility.max_visibility must be within [0.1, 1e5] m (got {max_visibility})"),
        ));
    }
    let at = v.slice_at.unwrap_or(DEFAULT_SLICE_AT);
    if !at.is_finite() {
        return Err(invalid(
            source,
            format!("visibility.slice_at must be finite (got {at})"),
        ));
    }
    if let Some(s) = v.slice_step
        && (!s.is_finite() || s <= 0.0)
    {
        return Err(invalid(
            source,
            format!("visibility.slice_step must be a positive length in m (got {s})"),
        ));
    }
    if v.slice_axis.is_none() && (v.slice_at.is_some() || v.slice_step.is_some()) {
        return Err(invalid(
            source,
            "visibility: slice_at and slice_step place a slice: give slice_axis (\"x\", \"y\" or \"z\") too",
        ));
    }
    let map = v.map.unwrap_or(true);
    if !map && v.slice_axis.is_none() {
        return Err(invalid(
            source,
            "visibility: map = false and no slice_axis: the table asks for no output",
        ));
    }
    Ok(Some(VisibilitySettings {
        map,
        sign_kind: v.sign_kind.unwrap_or_default(),
        max_visibility,
        slice: v.slice_axis.map(|axis| SlicePlane {
            axis,
            at,
            step: v.slice_step,
        }),
        slice_at: at,
    }))
}

/// The `[legibility]` settings of `spec` with its sign found among `surfaces` (`None`
/// when the scene asks for no legibility); errors name `source`.
pub(super) fn legibility_settings(
    source: &Path,
    spec: &SceneFile,
    surfaces: &Surfaces,
) -> Result<Option<LegibilitySettings>, SceneError> {
    if !spec.legibility_on() {
        return Ok(None);
    }
    let l = spec.legibility.clone().unwrap_or_default();
    let marked: Vec<usize> = spec
        .quads
        .iter()
        .enumerate()
        .filter(|(_, q)| q.sign == Some(true))
        .map(|(n, _)| n)
        .collect();
    let tris = surfaces.triangles();
    let mats = surfaces.materials();
    let (sign, is_sign) = match (&l.sign, marked.as_slice()) {
        (Some(name), []) => {
            let mut is_sign: Vec<bool> = tris
                .iter()
                .map(|t| mats[t.material as usize].name == *name)
                .collect();
            for m in surfaces.meshes().iter().filter(|m| m.name == *name) {
                for t in m.triangles.clone() {
                    is_sign[t as usize] = true;
                }
            }
            if !is_sign.iter().any(|&b| b) {
                let mut names: Vec<String> = mats
                    .iter()
                    .map(|m| format!("material '{}'", m.name))
                    .chain(
                        surfaces
                            .meshes()
                            .iter()
                            .map(|m| format!("mesh '{}'", m.name)),
                    )
                    .collect();
                names.dedup();
                let more = names.len().saturating_sub(20);
                names.truncate(20);
                return Err(invalid(
                    source,
                    format!(
                        "legibility.sign = \"{name}\": no material or mesh of the surfaces has this name (the scene has: {}{})",
                        if names.is_empty() {
                            "no surfaces".to_string()
                        } else {
                            names.join(", ")
                        },
                        if more > 0 {
                            format!(" and {more} more")
                        } else {
                            String::new()
                        }
                    ),
                ));
            }
            (format!("'{name}'"), is_sign)
        }
        (None, [n]) => {
            let name = format!("quad[{n}]");
            let is_sign = tris
                .iter()
                .map(|t| mats[t.material as usize].name == name)
                .collect();
            (name, is_sign)
        }
        (None, []) => {
            return Err(invalid(
                source,
                "[legibility] needs a sign: set legibility.sign to the glTF material or mesh name, or sign = true on one [[quad]]",
            ));
        }
        (Some(name), _) => {
            return Err(invalid(
                source,
                format!(
                    "legibility.sign = \"{name}\" and sign = true on quad[{}]: mark one sign only",
                    marked[0]
                ),
            ));
        }
        (None, many) => {
            return Err(invalid(
                source,
                format!(
                    "sign = true on {} quads ({}): mark one sign only",
                    many.len(),
                    many.iter()
                        .map(|n| format!("quad[{n}]"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
    };
    let threshold = l.threshold.unwrap_or(DEFAULT_CONTRAST_THRESHOLD);
    if !threshold.is_finite() || !(0.0..=100.0).contains(&threshold) || threshold == 0.0 {
        return Err(invalid(
            source,
            format!("legibility.threshold must be a contrast within (0, 100] (got {threshold})"),
        ));
    }
    let ring_px = l.ring_px.unwrap_or(DEFAULT_RING_PX);
    if !(1..=256).contains(&ring_px) {
        return Err(invalid(
            source,
            format!("legibility.ring_px must be within [1, 256] pixels (got {ring_px})"),
        ));
    }
    let gap_px = l.gap_px.unwrap_or(DEFAULT_GAP_PX);
    if gap_px > 256 {
        return Err(invalid(
            source,
            format!("legibility.gap_px must be within [0, 256] pixels (got {gap_px})"),
        ));
    }
    Ok(Some(LegibilitySettings {
        sign,
        is_sign,
        threshold,
        ring_px,
        gap_px,
    }))
}
