//! Analytic scenes and their closed forms, written independently of fumee: the Henyey–
//! Greenstein phase function, camera ray directions, the test smoke's optical depth, the
//! single-scattering integrals and the Lambert plane's radiance.

use super::write_box;
use std::f64::consts::PI;
use std::path::Path;

/// The Henyey–Greenstein phase function, written independently of fumee's.
pub fn hg(cos: f64, g: f64) -> f64 {
    (1.0 - g * g) / (4.0 * PI * (1.0 + g * g - 2.0 * g * cos).powf(1.5))
}

/// Camera ray direction of pixel centre (i, j), from CYCLES.md's formula (independent of fumee).
/// `(w, h)` is the image size, `(i, j)` the pixel.
pub fn ray_dir(
    pos: [f64; 3],
    look: [f64; 3],
    up: [f64; 3],
    vfov_deg: f64,
    (w, h): (u32, u32),
    (i, j): (u32, u32),
) -> [f64; 3] {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let norm = |a: [f64; 3]| {
        let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        [a[0] / l, a[1] / l, a[2] / l]
    };
    let f = norm(sub(look, pos));
    let r = norm(cross(f, up));
    let u = cross(r, f);
    let t = (vfov_deg.to_radians() / 2.0).tan();
    let sx = (2.0 * (i as f64 + 0.5) / w as f64 - 1.0) * t * (w as f64 / h as f64);
    let sy = (1.0 - 2.0 * (j as f64 + 0.5) / h as f64) * t;
    norm([
        f[0] + sx * r[0] + sy * u[0],
        f[1] + sx * r[1] + sy * u[1],
        f[2] + sx * r[2] + sy * u[2],
    ])
}

/// Channel mean of a pixel.
pub fn lum(p: [f32; 3]) -> f64 {
    (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0
}

/// `o + t d`.
pub fn at(o: [f64; 3], d: [f64; 3], t: f64) -> [f64; 3] {
    [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]]
}

/// The unit cube of [`write_unit_cube`] (voxels of `h`, density 1, centred on the origin)
/// as the trilinear field fumee reads, scaled to σ_t = `k` per unit density.
pub struct CubeSmoke {
    pub h: f64,
    pub k: f64,
}

impl CubeSmoke {
    /// The trilinear box is the product of 1D ramps, 1 inside the outer voxel centres
    /// (|s| ≤ 0.5 − h/2), 0 beyond |s| = 0.5 + h/2.
    pub fn rho(&self, p: [f64; 3]) -> f64 {
        let f = |s: f64| ((0.5 + self.h / 2.0 - s.abs()) / self.h).clamp(0.0, 1.0);
        f(p[0]) * f(p[1]) * f(p[2])
    }

    /// Optical depth from `a` to `b`, midpoint rule on `n` steps.
    pub fn depth(&self, a: [f64; 3], b: [f64; 3], n: usize) -> f64 {
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let mean = (0..n)
            .map(|i| self.rho(at(a, d, (i as f64 + 0.5) / n as f64)))
            .sum::<f64>()
            / n as f64;
        self.k * mean * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    }
}

/// Writes `cube.vdb` in `dir`: density 1 on 32³ voxels of 1/32 m centred on the origin
/// (the [`CubeSmoke`] field); returns the voxel size.
pub fn write_unit_cube(dir: &Path) -> f64 {
    let h = 1.0 / 32.0;
    write_box(
        dir,
        "cube.vdb",
        h,
        [-0.5 + h / 2.0; 3],
        [0, 0, 0],
        [31, 31, 31],
        1.0,
    );
    h
}

/// Voxel edge of [`write_slab`]'s slab, metres.
pub const SLAB_VOXEL: f64 = 1.0 / 32.0;

/// Writes `slab.vdb` in `dir`: a 1 × 1 × 0.25 m slab (x, y ∈ [−0.5, 0.5], z ∈ [0, 0.25])
/// of density 1 on 32 × 32 × 8 voxels of 1/32 m. `∫ density dz = 0.25` exactly for the
/// trilinear tent field along any vertical line inside the constant region.
pub fn write_slab(dir: &Path) {
    let h = SLAB_VOXEL;
    write_box(
        dir,
        "slab.vdb",
        h,
        [-0.5 + h / 2.0, -0.5 + h / 2.0, h / 2.0],
        [0, 0, 0],
        [31, 31, 7],
        1.0,
    );
}

/// Single scattering from a sun in [`write_slab`]'s slab (σ_t = `k` per unit density)
/// seen straight down:
/// `L = ∫ E σ_s(z) p e^{−τ_cam(z)} e^{−τ_sun(z)} dz`, integrated numerically over the
/// slab's tent profile along z (independent of fumee).
pub fn single_scatter_reference(e: f64, k: f64, albedo: f64, g: f64, sun_deg: f64) -> f64 {
    let h = SLAB_VOXEL;
    // Tent profile of 8 voxels of 1 centred at z = (m + ½)h, m = 0..7.
    let rho = |z: f64| -> f64 {
        (0..8)
            .map(|m| (1.0 - ((z - (m as f64 + 0.5) * h) / h).abs()).max(0.0))
            .sum()
    };
    let n = 20_000;
    let (z0, z1) = (-h, 9.0 * h);
    let dz = (z1 - z0) / n as f64;
    let cos_s = sun_deg.to_radians().cos();
    let p = hg(-cos_s, g);
    let mut tau_above = 0.0; // ∫ from z up to the top
    let mut l = 0.0;
    for i in (0..n).rev() {
        let z = z0 + (i as f64 + 0.5) * dz;
        let s = k * rho(z);
        let tau_mid = tau_above + 0.5 * s * dz;
        l += e * albedo * s * p * (-tau_mid).exp() * (-tau_mid / cos_s).exp() * dz;
        tau_above += s * dz;
    }
    l
}

/// `∫_{ta}^{tb} f(t, o + t d) dt` for an integrand peaked near the point `c`, on `n`
/// midpoints of θ with `t = Δ + h tan θ` (Δ, h: foot and distance of `c` from the line).
pub fn integrate_toward(
    o: [f64; 3],
    d: [f64; 3],
    c: [f64; 3],
    (ta, tb): (f64, f64),
    n: usize,
    mut f: impl FnMut(f64, [f64; 3]) -> f64,
) -> f64 {
    let delta = (c[0] - o[0]) * d[0] + (c[1] - o[1]) * d[1] + (c[2] - o[2]) * d[2];
    let foot = at(o, d, delta);
    let h = ((c[0] - foot[0]).powi(2) + (c[1] - foot[1]).powi(2) + (c[2] - foot[2]).powi(2)).sqrt();
    let (qa, qb) = (((ta - delta) / h).atan(), ((tb - delta) / h).atan());
    (0..n)
        .map(|s| {
            let th = qa + (qb - qa) * (s as f64 + 0.5) / n as f64;
            let t = delta + h * th.tan();
            f(t, at(o, d, t)) * h / th.cos().powi(2) * (qb - qa) / n as f64
        })
        .sum()
}

/// Single scattering of an isotropic point light of `power` at `light` inside the
/// [`CubeSmoke`] (albedo `albedo`) along the ray `o + t d`, which meets the smoke on
/// `span`: `L = ∫ σ_s T_cam(t) (1/4π) I/r² T_light dt`, on `n` θ steps of
/// [`integrate_toward`] and midpoint optical depths of `n_depth` steps.
pub fn point_light_single_scatter(
    cube: &CubeSmoke,
    albedo: f64,
    (light, power): ([f64; 3], f64),
    (o, d): ([f64; 3], [f64; 3]),
    span: (f64, f64),
    (n, n_depth): (usize, usize),
) -> f64 {
    let entry = at(o, d, span.0);
    let intensity = power / (4.0 * PI);
    integrate_toward(o, d, light, span, n, |_, x| {
        let r2 = (light[0] - x[0]).powi(2) + (light[1] - x[1]).powi(2) + (light[2] - x[2]).powi(2);
        let tau = cube.depth(entry, x, n_depth) + cube.depth(x, light, n_depth);
        cube.k * albedo * cube.rho(x) * (-tau).exp() * intensity / (4.0 * PI * r2)
    })
}

/// Radiance of the Lambert plane z = 0 (albedo `rho`) lit by an isotropic point light of
/// `power` at `light` (z > 0), where the ray `o + t d` meets it: `ρ/π · I cos θ / r²`.
pub fn lambert_plane_point(
    o: [f64; 3],
    d: [f64; 3],
    (light, power): ([f64; 3], f64),
    rho: f64,
) -> f64 {
    let x = at(o, d, -o[2] / d[2]);
    let v = [light[0] - x[0], light[1] - x[1], light[2]];
    let d2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let e = power / (4.0 * PI) * (light[2] / d2.sqrt()) / d2;
    rho * e / PI
}
