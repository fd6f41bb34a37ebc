//! Colour textures (base colour, emission) with glTF's sRGB decoding and bilinear filtering.

use glam::{Vec2, Vec3};
use std::sync::LazyLock;

/// Index of a texture in [`super::Surfaces::textures`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TextureId(pub u32);

/// How texture coordinates outside [0, 1] are folded back (glTF sampler wrap modes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Wrap {
    /// Tile (glTF default, `REPEAT`).
    #[default]
    Repeat,
    /// Clamp to the edge texel (`CLAMP_TO_EDGE`).
    Clamp,
    /// Tile with every other copy mirrored (`MIRRORED_REPEAT`).
    Mirror,
}

impl From<gltf::texture::WrappingMode> for Wrap {
    fn from(mode: gltf::texture::WrappingMode) -> Self {
        match mode {
            gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
        }
    }
}

/// Texel storage: 8-bit sRGB-encoded RGB (decoded on lookup), or linear RGB floats.
#[derive(Clone, Debug)]
enum Texels {
    Srgb8(Vec<u8>),
    Linear(Vec<f32>),
}

/// An RGB colour texture. Values returned by [`Texture::sample`] are linear.
///
/// Image row 0 is the top of the image, and glTF's UV (0, 0) is the top-left corner, so
/// texel (x, y) covers u ∈ [x/w, (x+1)/w], v ∈ [y/h, (y+1)/h] with no flip.
#[derive(Clone, Debug)]
pub struct Texture {
    width: u32,
    height: u32,
    texels: Texels,
    /// Wrap mode along u.
    pub wrap_u: Wrap,
    /// Wrap mode along v.
    pub wrap_v: Wrap,
}

/// sRGB transfer function (IEC 61966-2-1) from encoded [0, 1] to linear [0, 1].
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

static SRGB8_LUT: LazyLock<[f32; 256]> = LazyLock::new(|| {
    let mut lut = [0.0; 256];
    for (i, v) in lut.iter_mut().enumerate() {
        *v = srgb_to_linear(i as f32 / 255.0);
    }
    lut
});

impl Texture {
    /// A texture from 8-bit sRGB-encoded RGB texels (`3 × width × height` bytes, row 0 at the top).
    /// Returns `None` if the size does not match or is zero.
    pub fn from_srgb8(width: u32, height: u32, rgb: Vec<u8>) -> Option<Texture> {
        let n = (width as usize)
            .checked_mul(height as usize)?
            .checked_mul(3)?;
        (n > 0 && rgb.len() == n).then_some(Texture {
            width,
            height,
            texels: Texels::Srgb8(rgb),
            wrap_u: Wrap::Repeat,
            wrap_v: Wrap::Repeat,
        })
    }

    /// A texture from linear RGB float texels (`3 × width × height` values, row 0 at the top).
    /// Returns `None` if the size does not match or is zero.
    pub fn from_linear(width: u32, height: u32, rgb: Vec<f32>) -> Option<Texture> {
        let n = (width as usize)
            .checked_mul(height as usize)?
            .checked_mul(3)?;
        (n > 0 && rgb.len() == n).then_some(Texture {
            width,
            height,
            texels: Texels::Linear(rgb),
            wrap_u: Wrap::Repeat,
            wrap_v: Wrap::Repeat,
        })
    }

    /// Converts an image decoded by the gltf crate. Colour textures in glTF are sRGB-encoded:
    /// 8- and 16-bit channels are decoded with the sRGB curve, float images are taken as linear.
    /// Grey images give grey RGB; alpha is dropped. `None` if the data is inconsistent.
    pub(crate) fn from_gltf(data: &gltf::image::Data) -> Option<Texture> {
        use gltf::image::Format;
        let (w, h) = (data.width, data.height);
        let n = (w as usize).checked_mul(h as usize)?;
        let px = &data.pixels;
        let (channels, bytes) = match data.format {
            Format::R8 => (1, 1),
            Format::R8G8 => (2, 1),
            Format::R8G8B8 => (3, 1),
            Format::R8G8B8A8 => (4, 1),
            Format::R16 => (1, 2),
            Format::R16G16 => (2, 2),
            Format::R16G16B16 => (3, 2),
            Format::R16G16B16A16 => (4, 2),
            Format::R32G32B32FLOAT => (3, 4),
            Format::R32G32B32A32FLOAT => (4, 4),
        };
        if px.len() != n.checked_mul(channels * bytes)? {
            return None;
        }
        // Channel c of texel i as an integer or float, depending on the format.
        let pick = |i: usize, c: usize| -> usize {
            // Grey and grey-alpha: replicate the grey channel.
            let c = if channels < 3 { 0 } else { c };
            (i * channels + c) * bytes
        };
        match bytes {
            1 => {
                let mut rgb = Vec::with_capacity(n * 3);
                for i in 0..n {
                    for c in 0..3 {
                        rgb.push(px[pick(i, c)]);
                    }
                }
                Texture::from_srgb8(w, h, rgb)
            }
            2 => {
                let mut rgb = Vec::with_capacity(n * 3);
                for i in 0..n {
                    for c in 0..3 {
                        let o = pick(i, c);
                        let v = u16::from_ne_bytes([px[o], px[o + 1]]);
                        rgb.push(srgb_to_linear(v as f32 / 65535.0));
                    }
                }
                Texture::from_linear(w, h, rgb)
            }
            _ => {
                let mut rgb = Vec::with_capacity(n * 3);
                for i in 0..n {
                    for c in 0..3 {
                        let o = pick(i, c);
                        let v = f32::from_ne_bytes([px[o], px[o + 1], px[o + 2], px[o + 3]]);
                        rgb.push(if v.is_finite() { v } else { 0.0 });
                    }
                }
                Texture::from_linear(w, h, rgb)
            }
        }
    }

    /// Width in texels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in texels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The linear RGB value of texel (x, y), row 0 at the top.
    pub fn texel(&self, x: u32, y: u32) -> Vec3 {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        match &self.texels {
            Texels::Srgb8(t) => {
                let lut = &*SRGB8_LUT;
                Vec3::new(
                    lut[t[i] as usize],
                    lut[t[i + 1] as usize],
                    lut[t[i + 2] as usize],
                )
            }
            Texels::Linear(t) => Vec3::new(t[i], t[i + 1], t[i + 2]),
        }
    }

    /// Bilinearly filtered linear RGB at texture coordinate `uv` (glTF convention: (0, 0) is
    /// the top-left corner of the image), with each texel decoded to linear before blending and
    /// the wrap modes applied to the four texels. Non-finite coordinates give texel (0, 0).
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        let (x, y) = if x.is_finite() && y.is_finite() {
            // Keep the integer texel indices far from overflow.
            (x.clamp(-1.0e9, 1.0e9), y.clamp(-1.0e9, 1.0e9))
        } else {
            (0.0, 0.0)
        };
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let xa = wrap(x0, self.width, self.wrap_u);
        let xb = wrap(x0 + 1, self.width, self.wrap_u);
        let ya = wrap(y0, self.height, self.wrap_v);
        let yb = wrap(y0 + 1, self.height, self.wrap_v);
        let top = self.texel(xa, ya).lerp(self.texel(xb, ya), fx);
        let bottom = self.texel(xa, yb).lerp(self.texel(xb, yb), fx);
        top.lerp(bottom, fy)
    }
}

/// Folds texel index `i` into [0, n) according to `mode`.
fn wrap(i: i64, n: u32, mode: Wrap) -> u32 {
    let n = n as i64;
    let j = match mode {
        Wrap::Clamp => i.clamp(0, n - 1),
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::Mirror => {
            let k = i.rem_euclid(2 * n);
            if k < n { k } else { 2 * n - 1 - k }
        }
    };
    j as u32
}
