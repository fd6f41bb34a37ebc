//! The linear HDR image produced by the renderer, with optional AOV layers.

use super::error::FilmError;

pub use crate::photometry::luminance;

/// An extra named layer of per-pixel data (an "arbitrary output variable"), e.g. depth.
///
/// `data` is interleaved: the value of channel `c` at pixel `(x, y)` is
/// `data[(y * width + x) * channels.len() + c]`, with the image's `width`.
#[derive(Debug, Clone, PartialEq)]
pub struct Aov {
    /// Layer name, e.g. `"depth"`; in EXR the channels are written as `"name.channel"`.
    pub name: String,
    /// Channel names, e.g. `["Z"]`, `["T"]`, `["R", "G", "B"]`, `["X", "Y", "Z"]`.
    pub channels: Vec<String>,
    /// Interleaved samples, `width * height * channels.len()` of them.
    pub data: Vec<f32>,
}

impl Aov {
    /// Builds an AOV from a name, channel names and interleaved data (not checked against an
    /// image size here; [`Image::add_aov`] checks it).
    pub fn new(name: impl Into<String>, channels: &[&str], data: Vec<f32>) -> Self {
        Aov {
            name: name.into(),
            channels: channels.iter().map(|c| c.to_string()).collect(),
            data,
        }
    }

    /// The samples of pixel index `i = y * width + x` (one per channel).
    pub fn pixel(&self, i: usize) -> &[f32] {
        let n = self.channels.len();
        &self.data[i * n..(i + 1) * n]
    }

    /// All samples of channel index `c`, in pixel order (de-interleaved copy).
    pub fn channel(&self, c: usize) -> Vec<f32> {
        let n = self.channels.len();
        self.data
            .iter()
            .skip(c)
            .step_by(n.max(1))
            .copied()
            .collect()
    }
}

/// A linear HDR RGB image: `width * height` pixels, row-major, row 0 = top of the picture,
/// plus optional AOV layers of the same size.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    /// Linear RGB, `pixels[y * width + x]`.
    pub pixels: Vec<[f32; 3]>,
    pub aovs: Vec<Aov>,
}

impl Image {
    /// A black image of `width x height` without AOVs.
    pub fn new(width: usize, height: usize) -> Self {
        Image {
            width,
            height,
            pixels: vec![[0.0; 3]; width * height],
            aovs: Vec::new(),
        }
    }

    /// An image from row-major pixels; fails unless `pixels.len() == width * height`.
    pub fn from_pixels(
        width: usize,
        height: usize,
        pixels: Vec<[f32; 3]>,
    ) -> Result<Self, FilmError> {
        if pixels.len() != width * height {
            return Err(FilmError::Invalid(format!(
                "image of {width}x{height} needs {} pixels, got {}",
                width * height,
                pixels.len()
            )));
        }
        Ok(Image {
            width,
            height,
            pixels,
            aovs: Vec::new(),
        })
    }

    /// An image whose every pixel is `value`.
    pub fn filled(width: usize, height: usize, value: [f32; 3]) -> Self {
        Image {
            width,
            height,
            pixels: vec![value; width * height],
            aovs: Vec::new(),
        }
    }

    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The pixel at column `x`, row `y` (row 0 = top). Panics when out of bounds.
    pub fn get(&self, x: usize, y: usize) -> [f32; 3] {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) out of bounds"
        );
        self.pixels[y * self.width + x]
    }

    /// Sets the pixel at column `x`, row `y`. Panics when out of bounds.
    pub fn set(&mut self, x: usize, y: usize, value: [f32; 3]) {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) out of bounds"
        );
        self.pixels[y * self.width + x] = value;
    }

    /// Per-channel mean over all pixels, `mean_c = (1/N) Σ_p pixel_p[c]` (accumulated in
    /// f64); `[0, 0, 0]` for an empty image.
    pub fn mean(&self) -> [f32; 3] {
        if self.pixels.is_empty() {
            return [0.0; 3];
        }
        let mut sum = [0.0f64; 3];
        for p in &self.pixels {
            for c in 0..3 {
                sum[c] += f64::from(p[c]);
            }
        }
        let n = self.pixels.len() as f64;
        sum.map(|s| (s / n) as f32)
    }

    /// Rec.709 luminance of every pixel (see [`luminance`]), row-major.
    pub fn luminances(&self) -> Vec<f32> {
        self.pixels.iter().map(|&p| luminance(p)).collect()
    }

    /// Adds an AOV after checking its name is non-empty and unique, its channel names are
    /// non-empty, contain no '.', and `data.len() == width * height * channels.len()`.
    pub fn add_aov(&mut self, aov: Aov) -> Result<(), FilmError> {
        validate_aov(&aov, self.width, self.height)?;
        if self.aov(&aov.name).is_some() {
            return Err(FilmError::Invalid(format!(
                "AOV {:?} is already present",
                aov.name
            )));
        }
        self.aovs.push(aov);
        Ok(())
    }

    /// The AOV named `name`, if any.
    pub fn aov(&self, name: &str) -> Option<&Aov> {
        self.aovs.iter().find(|a| a.name == name)
    }
}

/// Checks an AOV's layout against an image size (see [`Image::add_aov`]).
pub(crate) fn validate_aov(aov: &Aov, width: usize, height: usize) -> Result<(), FilmError> {
    if aov.name.is_empty() {
        return Err(FilmError::Invalid("AOV name must not be empty".into()));
    }
    if aov.channels.is_empty() {
        return Err(FilmError::Invalid(format!(
            "AOV {:?} has no channels",
            aov.name
        )));
    }
    for c in &aov.channels {
        if c.is_empty() || c.contains('.') {
            return Err(FilmError::Invalid(format!(
                "AOV {:?}: channel name {c:?} must be non-empty and contain no '.'",
                aov.name
            )));
        }
    }
    let expected = width * height * aov.channels.len();
    if aov.data.len() != expected {
        return Err(FilmError::Invalid(format!(
            "AOV {:?}: {} channels on {width}x{height} need {expected} samples, got {}",
            aov.name,
            aov.channels.len(),
            aov.data.len()
        )));
    }
    Ok(())
}
