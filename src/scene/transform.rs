//! Object transforms of `[[volume]]` and `[[surface]]` tables.

use super::file::{ScaleSpec, TransformSpec};
use super::{SceneError, invalid};
use glam::{DAffine3, DMat4, DQuat, DVec3};
use std::path::Path;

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
