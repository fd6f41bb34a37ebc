//! An 8-bit display image (tone-mapped picture, false-colour map, figure).

/// An 8-bit RGB display image, row-major, row 0 = top. Values are sRGB-encoded bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image8 {
    pub width: usize,
    pub height: usize,
    /// `pixels[y * width + x]`.
    pub pixels: Vec<[u8; 3]>,
}

impl Image8 {
    /// An image of `width x height` filled with `colour`.
    pub fn filled(width: usize, height: usize, colour: [u8; 3]) -> Self {
        Image8 {
            width,
            height,
            pixels: vec![colour; width * height],
        }
    }

    /// The pixel at column `x`, row `y`. Panics when out of bounds.
    pub fn get(&self, x: usize, y: usize) -> [u8; 3] {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) out of bounds"
        );
        self.pixels[y * self.width + x]
    }

    /// Sets the pixel at column `x`, row `y`; does nothing when out of bounds (so drawing
    /// code may clip freely).
    pub fn set(&mut self, x: usize, y: usize, colour: [u8; 3]) {
        if x < self.width && y < self.height {
            self.pixels[y * self.width + x] = colour;
        }
    }

    /// Fills the rectangle `[x0, x0 + w) x [y0, y0 + h)`, clipped to the image.
    pub fn fill_rect(&mut self, x0: usize, y0: usize, w: usize, h: usize, colour: [u8; 3]) {
        for y in y0..(y0 + h).min(self.height) {
            for x in x0..(x0 + w).min(self.width) {
                self.pixels[y * self.width + x] = colour;
            }
        }
    }

    /// Copies `src` into this image with its top-left corner at `(x0, y0)`, clipped.
    pub fn blit(&mut self, src: &Image8, x0: usize, y0: usize) {
        for y in 0..src.height {
            for x in 0..src.width {
                self.set(x0 + x, y0 + y, src.pixels[y * src.width + x]);
            }
        }
    }

    /// Writes this image as an 8-bit RGB PNG, atomically (see [`super::write_png8`]).
    pub fn write_png(&self, path: impl AsRef<std::path::Path>) -> Result<(), super::FilmError> {
        super::write_png8(path, self)
    }
}
