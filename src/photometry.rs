//! Photometric units and their conversion to the renderer's radiometric RGB.
//!
//! fumee renders linear RGB with Rec.709 primaries; its radiometric units are W/sr
//! (intensity), W/m² (irradiance), W (power) and W/(m²·sr) (radiance), one value per
//! channel. A photometric quantity is 683 lm/W (the luminous efficacy of 555 nm light,
//! [`LUMENS_PER_WATT`]) times the **luminance Y** of the RGB value,
//!
//! `Y = 0.2126 R + 0.7152 G + 0.0722 B` ([`Y_WEIGHTS`], the Rec.709 luminance row),
//!
//! so that an RGB radiometric value `v` has the photometric value `683 · Y(v)`:
//!
//! | photometric                  | radiometric            |
//! |------------------------------|------------------------|
//! | luminous flux Φ_v, lm        | power, W               |
//! | luminous intensity I_v, cd   | intensity, W/sr        |
//! | illuminance E_v, lx = lm/m²  | irradiance, W/m²       |
//! | luminance L_v, cd/m²         | radiance, W/(m²·sr)    |
//!
//! A light given photometrically with a colour `c` (linear RGB, default white `[1,1,1]`)
//! gets the radiometric RGB `v = (Q / 683) · c / Y(c)` ([`radiometric`]): its colour is
//! `c`'s chromaticity and `683 · Y(v) = Q` exactly. White light of 683 lm is 1 W in each
//! of R, G and B.

use glam::Vec3;

/// Luminous efficacy of the renderer's radiometric unit: 683 lm/W (the definition of the
/// candela, at 540 THz ≈ 555 nm).
pub const LUMENS_PER_WATT: f32 = 683.0;

/// Weights of the luminance `Y = 0.2126 R + 0.7152 G + 0.0722 B` of linear Rec.709 RGB.
pub const Y_WEIGHTS: [f32; 3] = [0.2126, 0.7152, 0.0722];

/// A linear RGB triple whose luminance [`luminance`] computes.
pub trait LinearRgb: Copy {
    /// The scalar type of the channels.
    type Scalar;
    /// `0.2126 R + 0.7152 G + 0.0722 B`.
    fn y(self) -> Self::Scalar;
}

impl LinearRgb for Vec3 {
    type Scalar = f32;
    fn y(self) -> f32 {
        Y_WEIGHTS[0] * self.x + Y_WEIGHTS[1] * self.y + Y_WEIGHTS[2] * self.z
    }
}

impl LinearRgb for [f32; 3] {
    type Scalar = f32;
    fn y(self) -> f32 {
        Vec3::from_array(self).y()
    }
}

impl LinearRgb for [f64; 3] {
    type Scalar = f64;
    fn y(self) -> f64 {
        let w = Y_WEIGHTS.map(f64::from);
        w[0] * self[0] + w[1] * self[1] + w[2] * self[2]
    }
}

/// Luminance `Y = 0.2126 R + 0.7152 G + 0.0722 B` of linear Rec.709 RGB, in the unit of
/// the RGB value (W/(m²·sr) for radiance; times [`LUMENS_PER_WATT`] for cd/m²).
pub fn luminance<C: LinearRgb>(rgb: C) -> C::Scalar {
    rgb.y()
}

/// Photometric value `683 · Y(v)` of a radiometric RGB value `v` (cd/m² of a radiance
/// W/(m²·sr), cd of W/sr, lx of W/m², lm of W).
pub fn photometric(v: Vec3) -> f32 {
    LUMENS_PER_WATT * luminance(v)
}

/// The radiometric RGB of a photometric value `q` (lm, cd, lx or cd/m²) with colour `c`:
/// `v = (q / 683) · c / Y(c)`, so that [`photometric`]`(v) = q`. `Err` with the reason when
/// `c` has a negative or non-finite channel or zero luminance.
pub fn radiometric(q: f32, c: Vec3) -> Result<Vec3, String> {
    if !c.is_finite() || c.min_element() < 0.0 {
        return Err(format!(
            "colour {:?} must have finite channels >= 0",
            c.to_array()
        ));
    }
    let y = luminance(c);
    if y <= 0.0 {
        return Err(format!(
            "colour {:?} has zero luminance, so no photometric value can be given to it",
            c.to_array()
        ));
    }
    Ok(c * (q / (LUMENS_PER_WATT * y)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand calculations: 683 lm of white light is 1 W per channel; 100 cd of pure green
    /// is 100 / (683 · 0.7152) W/sr in G only; the photometric value of any conversion is
    /// the value given.
    #[test]
    fn conversions_match_hand_calculations() {
        assert!(
            (radiometric(683.0, Vec3::ONE).unwrap() - Vec3::ONE)
                .abs()
                .max_element()
                < 1e-6
        );
        let g = radiometric(100.0, Vec3::Y).unwrap();
        assert!((g.y - 100.0 / (683.0 * 0.7152)).abs() < 1e-6 * g.y);
        assert_eq!((g.x, g.z), (0.0, 0.0));
        let c = Vec3::new(1.0, 0.5, 0.2);
        let v = radiometric(800.0, c).unwrap();
        assert!((photometric(v) - 800.0).abs() < 1e-3);
        // Chromaticity kept: v ∝ c.
        assert!((v / c - Vec3::splat(v.x / c.x)).abs().max_element() < 1e-6);
        assert!(radiometric(1.0, Vec3::ZERO).is_err());
        assert!(radiometric(1.0, Vec3::new(1.0, -0.1, 0.0)).is_err());
        assert_eq!(luminance([0.0f64, 1.0, 0.0]), f64::from(0.7152f32));
        assert_eq!(luminance([1.0f32, 1.0, 1.0]), luminance(Vec3::ONE));
    }
}
