//! Lambert materials: albedo and emitted radiance, with optional textures, and the
//! checks of their values.

use super::TextureId;

/// A Lambert material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name (glTF material name, or a generated one).
    pub name: String,
    /// Linear RGB albedo factor in [0, 1] (glTF `baseColorFactor.rgb`).
    pub albedo: [f32; 3],
    /// Albedo texture multiplied with `albedo`, if any.
    pub albedo_texture: Option<TextureId>,
    /// Emitted radiance in W/(m² sr) per unit, linear RGB (`emissiveFactor × emissive_strength`).
    pub emission: [f32; 3],
    /// Emission texture multiplied with `emission`, if any.
    pub emission_texture: Option<TextureId>,
    /// Whether emission leaves both sides (else only the front side). Reflection is always two-sided.
    pub double_sided: bool,
}

/// Largest accepted emitted radiance of a surface per channel, W/(m²·sr).
pub const MAX_EMISSION: f32 = 1e9;

impl Material {
    /// Checks the values a scene file or a glTF file gives: every albedo channel finite
    /// within [0, 1], every emission channel finite within [0, [`MAX_EMISSION`]]. The
    /// error is the field (`"albedo"` or `"emission"`) and what is wrong with it.
    pub fn check_values(
        albedo: [f32; 3],
        emission: [f32; 3],
    ) -> Result<(), (&'static str, String)> {
        for (field, v, hi) in [
            ("albedo", albedo, 1.0),
            ("emission", emission, MAX_EMISSION),
        ] {
            if v.iter().any(|c| !c.is_finite() || !(0.0..=hi).contains(c)) {
                return Err((
                    field,
                    format!("must be finite and within [0, {hi}] (got {v:?})"),
                ));
            }
        }
        Ok(())
    }

    /// A non-emissive grey-or-coloured Lambert material.
    pub fn diffuse(name: impl Into<String>, albedo: [f32; 3]) -> Material {
        Material {
            name: name.into(),
            albedo,
            albedo_texture: None,
            emission: [0.0; 3],
            emission_texture: None,
            double_sided: false,
        }
    }

    /// An emissive Lambert material with radiance `emission` in W/(m² sr).
    pub fn emissive(
        name: impl Into<String>,
        albedo: [f32; 3],
        emission: [f32; 3],
        double_sided: bool,
    ) -> Material {
        Material {
            emission,
            double_sided,
            ..Material::diffuse(name, albedo)
        }
    }

    /// Whether the emission factor is non-zero.
    pub fn is_emissive(&self) -> bool {
        self.emission.iter().any(|&e| e > 0.0)
    }
}
