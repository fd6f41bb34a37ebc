//! 8-bit sRGB PNG output (with exposure) and input (decoded back to linear).

use std::io::Write;
use std::path::Path;

use ::image::codecs::png::PngEncoder;
use ::image::{ExtendedColorType, ImageEncoder, ImageReader};

use super::atomic::write_atomic;
use super::error::FilmError;
use super::image::Image;
use super::image8::Image8;

/// The exact sRGB transfer curve (IEC 61966-2-1) of a linear value `x` in [0, 1]:
/// `12.92 x` for `x <= 0.0031308`, else `1.055 x^(1/2.4) - 0.055` (computed in f64).
pub fn linear_to_srgb(x: f32) -> f32 {
    let x = f64::from(x);
    let s = if x <= 0.0031308 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    s as f32
}

/// Inverse of [`linear_to_srgb`] for an encoded value `s` in [0, 1]:
/// `s / 12.92` for `s <= 0.04045`, else `((s + 0.055) / 1.055)^2.4`.
pub fn srgb_to_linear(s: f32) -> f32 {
    let s = f64::from(s);
    let x = if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    };
    x as f32
}

/// Encodes one linear value to an 8-bit sRGB byte: `v = x * scale`, clamped to [0, 1]
/// (NaN → 0), then `round(255 * linear_to_srgb(v))` (round half away from zero).
fn encode(x: f32, scale: f32) -> u8 {
    let v = x * scale;
    let v = if v > 0.0 { v.min(1.0) } else { 0.0 };
    (f64::from(linear_to_srgb(v)) * 255.0).round() as u8
}

/// Tone-maps a linear HDR image for display: every channel of every pixel becomes
/// `round(255 * srgb(clamp(x * 2^exposure_stops, 0, 1)))` (see [`linear_to_srgb`]).
/// AOVs are ignored.
pub fn tonemap_srgb8(image: &Image, exposure_stops: f32) -> Image8 {
    let scale = exposure_stops.exp2();
    Image8 {
        width: image.width,
        height: image.height,
        pixels: image
            .pixels
            .iter()
            .map(|p| p.map(|x| encode(x, scale)))
            .collect(),
    }
}

/// Writes an 8-bit RGB image as PNG, atomically (see [`write_atomic`]).
pub fn write_png8(path: impl AsRef<Path>, image: &Image8) -> Result<(), FilmError> {
    let path = path.as_ref();
    let bytes = encode_png8(path, image)?;
    write_atomic(path, |out: &mut dyn Write| {
        out.write_all(&bytes)
            .map_err(|e| FilmError::io(path, "write", e))
    })
}

/// The bytes of the PNG file [`write_png8`] writes; `path` only names the file in errors.
pub fn encode_png8(path: &Path, image: &Image8) -> Result<Vec<u8>, FilmError> {
    if image.pixels.len() != image.width * image.height || image.width == 0 || image.height == 0 {
        return Err(FilmError::Invalid(format!(
            "{}: cannot write a {}x{} image with {} pixels",
            path.display(),
            image.width,
            image.height,
            image.pixels.len()
        )));
    }
    let (w, h) = (
        u32::try_from(image.width).map_err(|_| FilmError::Invalid("image too wide".into()))?,
        u32::try_from(image.height).map_err(|_| FilmError::Invalid("image too tall".into()))?,
    );
    let bytes: Vec<u8> = image.pixels.iter().flatten().copied().collect();
    let mut encoded = Vec::new();
    PngEncoder::new(&mut encoded)
        .write_image(&bytes, w, h, ExtendedColorType::Rgb8)
        .map_err(|source| FilmError::Png {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(encoded)
}

/// Writes a linear HDR image as an 8-bit sRGB PNG, atomically: the pixels are tone-mapped
/// by [`tonemap_srgb8`] with `exposure_stops` (0 = unchanged, +1 = twice as bright).
pub fn write_png(
    path: impl AsRef<Path>,
    image: &Image,
    exposure_stops: f32,
) -> Result<(), FilmError> {
    write_png8(path, &tonemap_srgb8(image, exposure_stops))
}

/// Reads a PNG (8 or 16 bit, grey or RGB, alpha ignored) into a linear image: each
/// channel `s = value / max` is decoded with [`srgb_to_linear`]. This inverts
/// [`write_png`] at exposure 0 up to the 8-bit quantisation.
pub fn read_png(path: impl AsRef<Path>) -> Result<Image, FilmError> {
    let path = path.as_ref();
    let png_err = |source| FilmError::Png {
        path: path.to_path_buf(),
        source,
    };
    let decoded = ImageReader::open(path)
        .map_err(|e| FilmError::io(path, "open", e))?
        .with_guessed_format()
        .map_err(|e| FilmError::io(path, "read", e))?
        .decode()
        .map_err(png_err)?;
    let rgb = decoded.into_rgb32f();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let pixels = rgb
        .pixels()
        .map(|p| p.0.map(|s| srgb_to_linear(s.clamp(0.0, 1.0))))
        .collect();
    Image::from_pixels(w, h, pixels)
}
