//! A tiny built-in 5x7 bitmap font for legend labels (digits, `.`, `e`, `-`, `+`, `%`,
//! `>`, `=`, `<`, space, and for units `c`, `d`, `m`, `/` and `²`).

use super::image8::Image8;

/// Glyph width in font pixels (before scaling).
pub const GLYPH_WIDTH: usize = 5;
/// Glyph height in font pixels (before scaling).
pub const GLYPH_HEIGHT: usize = 7;
/// Horizontal advance per character in font pixels (glyph + 1 pixel spacing).
const ADVANCE: usize = GLYPH_WIDTH + 1;

/// Seven rows of five bits each; bit 4 is the leftmost pixel.
type Glyph = [u8; GLYPH_HEIGHT];

const DIGITS: [Glyph; 10] = [
    [
        0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110,
    ],
    [
        0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110,
    ],
    [
        0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111,
    ],
    [
        0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110,
    ],
    [
        0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010,
    ],
    [
        0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110,
    ],
    [
        0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110,
    ],
    [
        0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000,
    ],
    [
        0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110,
    ],
    [
        0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100,
    ],
];
const DOT: Glyph = [0, 0, 0, 0, 0, 0b01100, 0b01100];
const E: Glyph = [0, 0, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110];
const MINUS: Glyph = [0, 0, 0, 0b11111, 0, 0, 0];
const PLUS: Glyph = [0, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0];
const PERCENT: Glyph = [
    0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011,
];
const GREATER: Glyph = [
    0b10000, 0b01000, 0b00100, 0b00010, 0b00100, 0b01000, 0b10000,
];
const LESS: Glyph = [
    0b00001, 0b00010, 0b00100, 0b01000, 0b00100, 0b00010, 0b00001,
];
const EQUALS: Glyph = [0, 0, 0b11111, 0, 0b11111, 0, 0];
const SPACE: Glyph = [0; GLYPH_HEIGHT];
const C: Glyph = [0, 0, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110];
const D: Glyph = [
    0b00001, 0b00001, 0b01101, 0b10011, 0b10001, 0b10001, 0b01111,
];
const M: Glyph = [0, 0, 0b11010, 0b10101, 0b10101, 0b10101, 0b10101];
const SLASH: Glyph = [0, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0];
const SQUARED: Glyph = [0b01100, 0b10010, 0b00100, 0b01000, 0b11110, 0, 0];
/// Drawn for characters the font lacks: a hollow box.
const UNKNOWN: Glyph = [
    0b11111, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b11111,
];

fn glyph(c: char) -> &'static Glyph {
    match c {
        '0'..='9' => &DIGITS[c as usize - '0' as usize],
        '.' => &DOT,
        'e' | 'E' => &E,
        '-' => &MINUS,
        '+' => &PLUS,
        '%' => &PERCENT,
        '>' => &GREATER,
        '<' => &LESS,
        '=' => &EQUALS,
        ' ' => &SPACE,
        'c' => &C,
        'd' => &D,
        'm' => &M,
        '/' => &SLASH,
        '²' => &SQUARED,
        _ => &UNKNOWN,
    }
}

/// Width in image pixels of `text` drawn at `scale`:
/// `(chars * 6 - 1) * scale` (0 for empty text).
pub fn text_width(text: &str, scale: usize) -> usize {
    let n = text.chars().count();
    if n == 0 { 0 } else { (n * ADVANCE - 1) * scale }
}

/// Draws `text` with its top-left corner at `(x, y)`, each font pixel a `scale x scale`
/// square of `colour`; clipped to the image.
pub fn draw_text(
    image: &mut Image8,
    x: usize,
    y: usize,
    text: &str,
    scale: usize,
    colour: [u8; 3],
) {
    for (i, c) in text.chars().enumerate() {
        let g = glyph(c);
        let gx = x + i * ADVANCE * scale;
        for (row, bits) in g.iter().enumerate() {
            for col in 0..GLYPH_WIDTH {
                if bits & (1 << (GLYPH_WIDTH - 1 - col)) != 0 {
                    image.fill_rect(gx + col * scale, y + row * scale, scale, scale, colour);
                }
            }
        }
    }
}
