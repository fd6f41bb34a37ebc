//! The viridis perceptual colour map (matplotlib's), as an interpolated table.

/// Viridis sampled at t = 0, 0.1, ..., 1 (sRGB bytes, matplotlib's values).
const VIRIDIS: [[u8; 3]; 11] = [
    [68, 1, 84],
    [72, 36, 117],
    [65, 68, 135],
    [53, 95, 141],
    [42, 120, 142],
    [33, 145, 140],
    [34, 168, 132],
    [68, 191, 112],
    [122, 209, 81],
    [189, 223, 38],
    [253, 231, 37],
];

/// Viridis colour of `t` in [0, 1] (clamped; NaN → 0): linear interpolation between the
/// two nearest of 11 table entries, `c = c_i + (c_{i+1} − c_i) (10 t − i)`, rounded.
pub fn viridis(t: f32) -> [u8; 3] {
    let t = if t > 0.0 { t.min(1.0) } else { 0.0 };
    let x = t * (VIRIDIS.len() - 1) as f32;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [0, 1, 2].map(|c| (f32::from(a[c]) + (f32::from(b[c]) - f32::from(a[c])) * f).round() as u8)
}
