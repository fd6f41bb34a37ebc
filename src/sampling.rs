//! Random numbers and the sampling of directions.
//!
//! Every pixel sample gets its own PCG32 stream seeded from (seed, pixel, sample),
//! so an image depends only on the seed, never on the thread count or order.

use glam::Vec3;
use std::f32::consts::PI;

/// PCG32 (O'Neill 2014): 64-bit LCG state, xorshift-rotate output.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    inc: u64,
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// The stream of sample `sample` of pixel `pixel` under `seed`.
    pub fn for_sample(seed: u64, pixel: u64, sample: u64) -> Self {
        let a = splitmix64(seed ^ splitmix64(pixel.wrapping_mul(0x1000_0000_01B3)));
        let b = splitmix64(a ^ sample.wrapping_mul(0xD6E8_FEB8_6659_FD93));
        let mut r = Rng {
            state: 0,
            inc: (splitmix64(b ^ 0x5851_F42D_4C95_7F2D) << 1) | 1,
        };
        r.next_u32();
        r.state = r.state.wrapping_add(b);
        r.next_u32();
        r
    }

    /// A seeded stream (for tests and non-pixel work).
    pub fn new(seed: u64) -> Self {
        Self::for_sample(seed, u64::MAX, 0)
    }

    /// Next 32 random bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in [0, 1), with 24 bits of precision (never returns 1).
    #[inline]
    pub fn uniform(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
}

/// Kensler's hashed permutation of `0..l` (Correlated Multi-Jittered Sampling, 2013):
/// `i ↦ π_p(i)`, a different permutation for each pattern `p`, by cycle-walking a
/// reversible hash over the next power of two.
fn permute(mut i: u32, l: u32, p: u32) -> u32 {
    let mut w = l - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    loop {
        i ^= p;
        i = i.wrapping_mul(0xe170_893d);
        i ^= p >> 16;
        i ^= (i & w) >> 4;
        i ^= p >> 8;
        i = i.wrapping_mul(0x0929_eb3f);
        i ^= p >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | p >> 27);
        i = i.wrapping_mul(0x6935_fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dc_b303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e50_1cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860_a3df);
        i &= w;
        i ^= i >> 5;
        if i < l {
            break;
        }
    }
    (i.wrapping_add(p)) % l
}

/// Kensler's hashed uniform in [0, 1) of `(i, p)`.
fn hashed_uniform(mut i: u32, p: u32) -> f32 {
    i ^= p;
    i ^= i >> 17;
    i ^= i >> 10;
    i = i.wrapping_mul(0xb365_34e5);
    i ^= i >> 12;
    i ^= i >> 21;
    i = i.wrapping_mul(0x93fc_4795);
    i ^= 0xdf6e_307f;
    i ^= i >> 17;
    i = i.wrapping_mul(1 | p >> 18);
    (i >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Sample `s` of `n` of a correlated multi-jittered pattern in [0, 1)² (Kensler 2013),
/// the pattern chosen by `pattern`. With `m = ⌊√n⌋` columns and `⌈n/m⌉` rows, the `n`
/// points fall one per cell of the m × (n/m) grid (when m divides n) and one per
/// 1/n-wide column and row of each axis (n-rooks): a pixel's samples cover its area
/// evenly, so a smooth image converges faster than with independent jitter, while each
/// point is still uniform over the pixel (no bias).
pub fn multi_jittered(s: u32, n: u32, pattern: u32) -> (f32, f32) {
    let n = n.max(1);
    let m = ((n as f32).sqrt() as u32).max(1);
    let rows = n.div_ceil(m);
    let s = permute(s % n, n, pattern.wrapping_mul(0x5163_3e2d));
    let sx = permute(s % m, m, pattern.wrapping_mul(0x68bc_21eb));
    let sy = permute(s / m, rows, pattern.wrapping_mul(0x02e5_be93));
    let jx = hashed_uniform(s, pattern.wrapping_mul(0x967a_889b));
    let jy = hashed_uniform(s, pattern.wrapping_mul(0x368c_c8b7));
    let x = ((s % m) as f32 + (sy as f32 + jx) / rows as f32) / m as f32;
    let y = ((s / m) as f32 + (sx as f32 + jy) / m as f32) / rows as f32;
    (x.min(1.0 - f32::EPSILON), y.min(1.0 - f32::EPSILON))
}

/// The multi-jittered pattern of pixel `pixel` under `seed`.
pub fn pixel_pattern(seed: u64, pixel: u64) -> u32 {
    (splitmix64(seed ^ splitmix64(pixel ^ 0x00A1_1A5E_D5A3_F1E5)) >> 32) as u32
}

/// An orthonormal basis (t, b, n) around unit `n` (Duff et al. 2017).
#[inline]
pub fn basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// Uniform direction on the unit sphere; pdf 1/(4π).
#[inline]
pub fn uniform_sphere(u1: f32, u2: f32) -> Vec3 {
    let z = 1.0 - 2.0 * u1;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u2;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Cosine-weighted direction on the hemisphere around `n`; pdf cosθ/π.
#[inline]
pub fn cosine_hemisphere(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let phi = 2.0 * PI * u2;
    let (t, b) = basis(n);
    let z = (1.0 - u1).max(0.0).sqrt();
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * z).normalize()
}

/// Uniform direction in the cone of half-angle acos(cos_max) around `axis`; pdf 1/(2π(1 − cos_max)).
#[inline]
pub fn uniform_cone(axis: Vec3, cos_max: f32, u1: f32, u2: f32) -> Vec3 {
    let cos_t = 1.0 - u1 * (1.0 - cos_max);
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let phi = 2.0 * PI * u2;
    let (t, b) = basis(axis);
    (t * (sin_t * phi.cos()) + b * (sin_t * phi.sin()) + axis * cos_t).normalize()
}

/// Uniform point on the disk of radius 1: (x, y).
#[inline]
pub fn uniform_disk(u1: f32, u2: f32) -> (f32, f32) {
    let r = u1.sqrt();
    let phi = 2.0 * PI * u2;
    (r * phi.cos(), r * phi.sin())
}

/// Power heuristic (β = 2) weight of a strategy with pdf `a` against one with pdf `b`.
#[inline]
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 && a2.is_finite() {
        a2 / (a2 + b2)
    } else if a.is_infinite() {
        1.0
    } else {
        0.0
    }
}
