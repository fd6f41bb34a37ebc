//! Anisotropic smoke in the volume cache: records of the light scattered toward the
//! camera.
//!
//! The render pass needs, at a point x of a camera ray, the in-scattered radiance
//! `L_s(x, ω_o) = σ_s ∫ L(x, ω) p(ω_o, ω) dω` toward the camera (`ω_o`, from x to the
//! camera's position). For an isotropic medium `p = 1/4π` and this is `σ_s E_4π/4π`,
//! which is what a record stores. For Henyey–Greenstein smoke (g ≠ 0), records store
//! instead the **view-weighted irradiance**
//!
//! `Ẽ(x) = ∫ L(x, ω) 4π p(ω_o(x), ω) dω`,
//!
//! which equals E_4π when g = 0, so that `L_s = σ_s Ẽ/4π` keeps the whole pipeline
//! (zones, interpolation, lattice, memo) as it is. The camera is known before the fill,
//! so `ω_o(x)` is too: this is exact for any g (no truncation of the phase function, as a
//! spherical-harmonic radiance record has at g = 0.9), and varies smoothly in x, which the
//! zones already test. The delta lights' direct light, the sharp part of the
//! anisotropy, is weighted per lookup with the exact phase value
//! ([`ViewPhase::weight`]).
//!
//! The records' reference paths are drawn from a stratified half-and-half mixture of
//! uniform directions and HG directions about `−ω_o` (the directions light arrives
//! from to be scattered toward the camera), combined by the balance heuristic (Veach's
//! multi-sample MIS): the forward peak is sampled where it matters and the uniform half
//! bounds the weight where the light comes from elsewhere.
//!
//! What this does not serve: a record's value is the light toward this camera only, so
//! the surface cache's rays (any direction) integrate anisotropic smoke with the path
//! tracer, and a sequence drops the volume records when the camera moves.

use crate::medium::Medium;
use crate::medium::phase::hg;
use glam::Vec3;
use std::f32::consts::PI;

/// The camera position and the media's phase functions, for the view-weighted
/// irradiance of anisotropic media.
#[derive(Clone, Debug)]
pub struct ViewPhase {
    /// The camera's position: `ω_o(x) = (camera − x)/|camera − x|`.
    pub camera: Vec3,
    /// Each medium's HG anisotropy.
    g: Vec<f32>,
    /// The common g when all media share it (no per-point mixture to compute).
    common: Option<f32>,
}

impl ViewPhase {
    /// `Some` when any medium is anisotropic (g ≠ 0); `None` for isotropic media, whose
    /// records hold E_4π.
    pub fn new(media: &[Medium], camera: Vec3) -> Option<ViewPhase> {
        if media.iter().all(|m| m.g == 0.0) {
            return None;
        }
        let g: Vec<f32> = media.iter().map(|m| m.g).collect();
        let common = g.iter().all(|&x| x == g[0]).then_some(g[0]);
        Some(ViewPhase { camera, g, common })
    }

    /// The direction from `x` toward the camera (`+Z` at the camera itself).
    #[inline]
    pub fn view(&self, x: Vec3) -> Vec3 {
        (self.camera - x).try_normalize().unwrap_or(Vec3::Z)
    }

    /// The media's phase function at `x` for light arriving from direction `wi` (unit,
    /// from x toward where the light comes from) scattered toward the camera:
    /// `p(x) = Σ_m σ_s,m(x) p_HG(−wi·ω_o; g_m) / Σ_m σ_s,m(x)` (one HG when all media
    /// share g; the uniform mean of the media's where none scatters at x).
    pub fn phase(&self, media: &[Medium], x: Vec3, wi: Vec3) -> f32 {
        let cos = -wi.dot(self.view(x));
        self.mix(media, x, |g| hg(cos, g))
    }

    /// `Σ_m σ_s,m(x) f(g_m) / Σ_m σ_s,m(x)` (`f(g)` when all media share g; the uniform
    /// mean over the media where none scatters at x).
    fn mix(&self, media: &[Medium], x: Vec3, f: impl Fn(f32) -> f32) -> f32 {
        if let Some(g) = self.common {
            return f(g);
        }
        let (mut sum, mut weight) = (0.0f32, 0.0f32);
        for (m, &g) in media.iter().zip(&self.g) {
            let s = crate::surface::luminance(m.coefficients(x).sigma_s);
            sum += s * f(g);
            weight += s;
        }
        if weight > 0.0 {
            sum / weight
        } else {
            self.g.iter().map(|&g| f(g)).sum::<f32>() / self.g.len() as f32
        }
    }

    /// `4π p(x; wi → ω_o)`: the factor that turns light arriving from `wi` into its
    /// share of the view-weighted irradiance Ẽ (1 for an isotropic medium).
    #[inline]
    pub fn weight(&self, media: &[Medium], x: Vec3, wi: Vec3) -> f32 {
        4.0 * PI * self.phase(media, x, wi)
    }

    /// The g the records' HG half samples about `−ω_o` at `x`: the media's
    /// σ_s-weighted mean anisotropy (the common g when they share it).
    pub fn sampling_g(&self, media: &[Medium], x: Vec3) -> f32 {
        self.mix(media, x, |g| g)
    }
}
