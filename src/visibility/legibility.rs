//! Sign legibility: the luminance contrast of a marked sign against its surround, as the
//! rendered image shows it through the smoke.
//!
//! * Sign pixels: pixels whose 3×3 sub-pixel rays (at 1/6, 1/2, 5/6 of the pixel) all
//!   hit the sign first. Pixels where only some do are the outline, left out.
//! * Surround: the ring of pixels none of whose sub-pixel rays hit the sign, at a
//!   Chebyshev distance of more than `gap_px` and at most `gap_px + ring_px` from the
//!   sign and its outline.
//! * Luminance: Rec.709 Y of the linear rendered RGB ([`crate::film::luminance`]), mean
//!   over each set: `L_sign`, `L_surround`.
//! * Contrast (Weber): `C = |L_sign − L_surround| / L_surround`; legible when
//!   `C ≥ threshold`. A black surround with a lit sign has C = ∞.
//!
//! Beside it, Jin's estimate along the sign pixels' rays: K̄ the mean over them of the
//! mean extinction to the sign, and S = C_J / K̄ with C_J = 8 for an emissive sign, 3 for
//! a reflecting one, against the mean distance to the sign.

use super::{view_ray, visibility_distance};
use crate::film::{Image, luminance};
use crate::scene::Scene;
use crate::scene::fire::{C_EMITTING, C_REFLECTING, DEFAULT_MAX_VISIBILITY, LegibilitySettings};

/// The legibility of the sign in one rendered image (the JSON sidecar).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Legibility {
    /// What the sign is (`quad[2]`, `'ExitSign'`).
    pub sign: String,
    pub sign_pixels: usize,
    pub surround_pixels: usize,
    /// Mean Rec.709 luminance of the sign pixels (the renderer's radiance units).
    pub luminance_sign: f64,
    /// Mean Rec.709 luminance of the surround ring.
    pub luminance_surround: f64,
    /// Weber contrast |L_sign − L_surround| / L_surround (`null` in JSON when infinite).
    pub contrast: Option<f64>,
    /// Standard error of the contrast from the pixels' spread (each set's standard
    /// error of the mean, `s/√n`, propagated to first order); an upper bound of the
    /// Monte Carlo error where the sign or surround is not uniform.
    pub contrast_se: Option<f64>,
    pub threshold: f64,
    /// `contrast ≥ threshold` (an infinite contrast is legible).
    pub legible: bool,
    /// Mean distance from the eye to the sign over the sign pixels, m.
    pub distance: f64,
    /// Mean over the sign pixels of the mean extinction coefficient to the sign, 1/m.
    pub mean_extinction: f64,
    /// Jin's visibility distance of the sign, `C_J / K̄`, capped at `max_visibility`
    /// (30 m without `[visibility]`).
    pub jin_visibility: f64,
    /// C_J used: 8 for an emissive sign, 3 for a reflecting one.
    pub jin_constant: f64,
}

/// Which pixels see the sign: 2 = all nine sub-pixel rays, 1 = some, 0 = none.
fn coverage(scene: &Scene, s: &LegibilitySettings) -> Vec<u8> {
    use rayon::prelude::*;
    let cam = &scene.camera;
    let (w, h) = (cam.width, cam.height);
    (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let mut n = 0;
            for a in [1.0 / 6.0, 0.5, 5.0 / 6.0] {
                for b in [1.0 / 6.0, 0.5, 5.0 / 6.0] {
                    let d = cam.direction(x + a, y + b);
                    if let Some(hit) =
                        scene
                            .surfaces
                            .closest_hit(cam.position, d, 0.0, f32::INFINITY)
                        && s.is_sign[hit.triangle as usize]
                    {
                        n += 1;
                    }
                }
            }
            match n {
                9 => 2,
                0 => 0,
                _ => 1,
            }
        })
        .collect()
}

/// `touched` dilated by `r` pixels (Chebyshev distance ≤ r).
fn dilate(touched: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    let mut rows = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            if touched[y * w + x] {
                for xx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                    rows[y * w + xx] = true;
                }
            }
        }
    }
    let mut out = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            if rows[y * w + x] {
                for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                    out[yy * w + x] = true;
                }
            }
        }
    }
    out
}

/// The sign's pixels and its surround ring in `scene`'s camera: `(cover, ring)` with
/// `cover[i]` = 2 for a pixel entirely on the sign, 1 for its outline, 0 elsewhere, and
/// `ring[i]` for a surround pixel; `Err` (naming the sign) when no pixel is entirely on
/// the sign or the ring is empty. Cheap: run it before rendering.
pub fn sign_pixels(scene: &Scene) -> Result<(Vec<u8>, Vec<bool>), String> {
    let s = scene
        .legibility
        .as_ref()
        .ok_or("the scene marks no sign ([legibility] or sign = true on a [[quad]])")?;
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    let cover = coverage(scene, s);
    let touched: Vec<bool> = cover.iter().map(|&c| c > 0).collect();
    let inner = dilate(&touched, w, h, s.gap_px as usize);
    let outer = dilate(&touched, w, h, (s.gap_px + s.ring_px) as usize);
    let ring: Vec<bool> = (0..w * h).map(|i| outer[i] && !inner[i]).collect();
    if !cover.contains(&2) {
        return Err(format!(
            "legibility: the sign {} covers no whole pixel of the {w}x{h} image (outside the view, hidden, or smaller than a pixel): move the camera or raise the resolution",
            s.sign
        ));
    }
    if !ring.contains(&true) {
        return Err(format!(
            "legibility: the sign {} fills the view: no surround pixel is left around it",
            s.sign
        ));
    }
    Ok((cover, ring))
}

/// The legibility of `scene`'s sign in `image` (rendered from `scene`'s camera); `Err`
/// as [`sign_pixels`], or when the image is not the camera's size.
pub fn measure(scene: &Scene, image: &Image) -> Result<Legibility, String> {
    let (cover, ring) = sign_pixels(scene)?;
    let s = scene.legibility.as_ref().expect("checked by sign_pixels");
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    if image.size() != (w, h) {
        return Err(format!(
            "legibility: the image is {}x{}, the camera {w}x{h}",
            image.width, image.height
        ));
    }
    let (mut ls, mut ns, mut lb, mut nb) = (0.0f64, 0usize, 0.0f64, 0usize);
    let (mut ls2, mut lb2) = (0.0f64, 0.0f64);
    let (mut dist, mut kbar) = (0.0f64, 0.0f64);
    let cam = &scene.camera;
    for i in 0..w * h {
        let l = f64::from(luminance(image.pixels[i]));
        if cover[i] == 2 {
            ls += l;
            ls2 += l * l;
            ns += 1;
            let d = cam.direction((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
            let r = view_ray(scene, cam.position, d);
            dist += f64::from(r.length);
            kbar += r.k;
        } else if ring[i] {
            lb += l;
            lb2 += l * l;
            nb += 1;
        }
    }
    // Standard error of a mean from the sum and the sum of squares of n values.
    let se = |sum: f64, sum2: f64, n: usize| {
        let n = n as f64;
        let var = ((sum2 - sum * sum / n) / (n - 1.0).max(1.0)).max(0.0);
        (var / n).sqrt()
    };
    let (se_s, se_b) = (se(ls, ls2, ns), se(lb, lb2, nb));
    let (ls, lb) = (ls / ns as f64, lb / nb as f64);
    let contrast = if lb > 0.0 {
        Some((ls - lb).abs() / lb)
    } else if ls > 0.0 {
        None
    } else {
        Some(0.0)
    };
    let emissive = scene
        .surfaces
        .triangles()
        .iter()
        .zip(&s.is_sign)
        .any(|(t, &is)| is && scene.surfaces.materials()[t.material as usize].is_emissive());
    let c_j = if emissive { C_EMITTING } else { C_REFLECTING };
    let kbar = kbar / ns as f64;
    let cap = scene
        .visibility
        .as_ref()
        .map_or(DEFAULT_MAX_VISIBILITY, |v| v.max_visibility);
    Ok(Legibility {
        sign: s.sign.clone(),
        sign_pixels: ns,
        surround_pixels: nb,
        luminance_sign: ls,
        luminance_surround: lb,
        contrast,
        // dC/dL_sign = ±1/L_b, dC/dL_b = ∓L_s/L_b².
        contrast_se: (lb > 0.0)
            .then(|| ((se_s / lb).powi(2) + (ls * se_b / (lb * lb)).powi(2)).sqrt()),
        // The f32 setting as the decimal it was written as (0.05, not 0.0500000007).
        threshold: s.threshold.to_string().parse().expect("a float's own text"),
        legible: contrast.is_none_or(|c| c as f32 >= s.threshold),
        distance: dist / ns as f64,
        mean_extinction: kbar,
        jin_visibility: f64::from(visibility_distance(kbar, c_j, cap)),
        jin_constant: f64::from(c_j),
    })
}

impl Legibility {
    /// One line for the log: contrast, threshold, verdict and Jin's estimate.
    pub fn summary(&self) -> String {
        format!(
            "sign {}: L_sign {:.4}, L_surround {:.4}, Weber contrast {} (threshold {}): {}; Jin S = {:.0}/K = {:.2} m at a distance of {:.2} m",
            self.sign,
            self.luminance_sign,
            self.luminance_surround,
            match (self.contrast, self.contrast_se) {
                (Some(c), Some(e)) => format!("{c:.4} ± {e:.4}"),
                (Some(c), None) => format!("{c:.4}"),
                _ => "inf".to_string(),
            },
            self.threshold,
            if self.legible {
                "legible"
            } else {
                "NOT legible"
            },
            self.jin_constant,
            self.jin_visibility,
            self.distance
        )
    }
}
