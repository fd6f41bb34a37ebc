//! Visibility through smoke, as fire-safety engineering reads it.
//!
//! * Along a view ray: the mean extinction coefficient `K̄ = τ / ℓ`, `τ = ∫₀^ℓ K(o + t d) dt`,
//!   from the eye to the first surface the ray hits or, when it hits none, to where it
//!   leaves the last medium's support box (active voxels dilated by one voxel) (a ray that meets neither has `ℓ = 0` and
//!   `K̄ = 0`); the visibility distance `S = C / K̄` (Jin: C = 8 for a light-emitting
//!   sign, 3 for a light-reflecting one), capped at `max_visibility`.
//! * At a point (FDS' local form): `S(x) = C / K(x)`, on an axis-aligned slice.
//!
//! `K(x) = Σ_media w_m · max(v_m(x), 0)` with `v_m` the trilinear density and `w_m` the
//! Rec.709 luminance of the medium's RGB σ_t per unit density (grey smoke: σ_t itself).
//! τ is integrated deterministically and exactly for the trilinear field: the ray is cut
//! where it crosses the lattice planes of each grid, inside each cell the trilinear
//! field along a line is a cubic in t, and Simpson's rule is exact for cubics
//! ([`density_integral`]).

pub mod chart;
pub mod cli;
pub mod legibility;

use crate::film::{Aov, FilmError, Image, Image8, false_colour_log, luminance};
use crate::medium::Medium;
use crate::scene::Scene;
use crate::scene::fire::{C_EMITTING, C_REFLECTING, SlicePlane, VisibilitySettings};
use glam::Vec3;

/// The part `[t0, t1] ∩ [ta, tb]` of the ray `o + t d` inside the box `[lo, hi]` (slab
/// test), if not empty.
fn clip_to_box(o: Vec3, d: Vec3, t0: f32, t1: f32, lo: Vec3, hi: Vec3) -> Option<(f32, f32)> {
    let (mut a, mut b) = (t0, t1);
    for k in 0..3 {
        if d[k] == 0.0 {
            if o[k] < lo[k] || o[k] > hi[k] {
                return None;
            }
            continue;
        }
        let (p, q) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
        a = a.max(p.min(q));
        b = b.min(p.max(q));
    }
    (a < b).then_some((a, b))
}

/// `∫_{t0}^{t1} max(v(o + t d), 0) dt` of medium `m`'s trilinear density `v` (grid units
/// × the units of t), exact up to rounding where `v ≥ 0`: the span is clipped to the
/// medium's support box, cut at every crossing of an integer lattice plane of the grid's
/// lookup index space (the affine map keeps the ray parameter), and each piece
/// `[a, b]`, inside one trilinear cell where `v(t)` is a cubic, is integrated by
/// Simpson's rule `(b − a)/6 · (v(a) + 4 v((a+b)/2) + v(b))`.
pub fn density_integral(m: &Medium, o: Vec3, d: Vec3, t0: f32, t1: f32) -> f64 {
    let Some((lo, hi)) = m.world_bounds() else {
        return 0.0;
    };
    let Some((ta, tb)) = clip_to_box(o, d, t0, t1, lo, hi) else {
        return 0.0;
    };
    let g = &m.density;
    let u0 = g.index_of_world(o).as_dvec3();
    let du = g.index_of_world(o + d).as_dvec3() - u0;
    let (ta, tb) = (f64::from(ta), f64::from(tb));
    let mut cuts = vec![ta, tb];
    for k in 0..3 {
        if du[k].abs() < 1e-12 {
            continue;
        }
        let (ua, ub) = (u0[k] + ta * du[k], u0[k] + tb * du[k]);
        let (first, last) = (ua.min(ub).ceil() as i64, ua.max(ub).floor() as i64);
        for n in first..=last {
            let t = (n as f64 - u0[k]) / du[k];
            if t > ta && t < tb {
                cuts.push(t);
            }
        }
    }
    cuts.sort_by(f64::total_cmp);
    let v = |t: f64| f64::from(g.trilinear_index((u0 + du * t).as_vec3()).max(0.0));
    let mut sum = 0.0;
    let mut va = v(ta);
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b <= a {
            continue;
        }
        let vb = v(b);
        sum += (b - a) / 6.0 * (va + 4.0 * v(0.5 * (a + b)) + vb);
        va = vb;
    }
    sum
}

/// The weight `w_m` of medium `m` in K: the Rec.709 luminance of its σ_t per unit
/// density, 1/m.
pub fn extinction_weight(m: &Medium) -> f64 {
    f64::from(luminance(m.sigma_t_scale.to_array()))
}

/// `K(x) = Σ_m w_m max(v_m(x), 0)`, 1/m: the extinction coefficient visibility uses.
pub fn extinction_at(media: &[Medium], x: Vec3) -> f64 {
    media
        .iter()
        .map(|m| extinction_weight(m) * f64::from(m.density.trilinear(x).max(0.0)))
        .sum()
}

/// The optical depth `τ = ∫_{t0}^{t1} K(o + t d) dt` of all media, by
/// [`density_integral`] (exact for trilinear fields).
pub fn optical_depth_exact(media: &[Medium], o: Vec3, d: Vec3, t0: f32, t1: f32) -> f64 {
    media
        .iter()
        .map(|m| extinction_weight(m) * density_integral(m, o, d, t0, t1))
        .sum()
}

/// The box of medium `m`'s smoke: its active voxels dilated by one voxel, where the
/// trilinear field can be non-zero.
fn support_box(m: &Medium) -> Option<(Vec3, Vec3)> {
    m.density
        .support_bounds()
        .map(|(lo, hi)| (lo.as_vec3(), hi.as_vec3()))
}

/// What a view ray sees of the smoke.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewRay {
    /// ℓ: to the first surface, else to the exit of the last medium's box, else 0 (m).
    pub length: f32,
    /// τ over `[0, ℓ]`.
    pub tau: f64,
    /// K̄ = τ / ℓ (0 when ℓ = 0), 1/m.
    pub k: f64,
    /// Whether ℓ ends on a surface.
    pub surface: bool,
}

/// The [`ViewRay`] of the ray `o + t d` (`d` unit) in `scene`.
pub fn view_ray(scene: &Scene, o: Vec3, d: Vec3) -> ViewRay {
    let hit = scene.surfaces.closest_hit(o, d, 0.0, f32::INFINITY);
    let length = match hit {
        Some(h) => h.t,
        None => scene
            .media
            .iter()
            .filter_map(support_box)
            .filter_map(|(lo, hi)| clip_to_box(o, d, 0.0, f32::INFINITY, lo, hi))
            .map(|(_, b)| b)
            .fold(0.0, f32::max),
    };
    let tau = if length > 0.0 {
        optical_depth_exact(&scene.media, o, d, 0.0, length)
    } else {
        0.0
    };
    ViewRay {
        length,
        tau,
        k: if length > 0.0 {
            tau / f64::from(length)
        } else {
            0.0
        },
        surface: hit.is_some(),
    }
}

/// The visibility distance `S = min(C / K, cap)` (m): `cap` where `K ≤ C / cap`.
pub fn visibility_distance(k: f64, c: f32, cap: f32) -> f32 {
    if k * f64::from(cap) <= f64::from(c) {
        cap
    } else {
        (f64::from(c) / k) as f32
    }
}

/// The channels of the `visibility` layer, in order.
pub const LAYER_CHANNELS: [&str; 5] = ["K", "S_emitting", "S_reflecting", "tau", "length"];

/// The `visibility` layer of `scene`'s camera: per pixel, through the pixel centre, K̄
/// (1/m), S for C = 8 and C = 3 (m, capped at `max_visibility`), τ and ℓ (m)
/// ([`view_ray`]).
pub fn visibility_layer(scene: &Scene, settings: &VisibilitySettings) -> Aov {
    use rayon::prelude::*;
    let cam = &scene.camera;
    let (w, h) = (cam.width, cam.height);
    let cap = settings.max_visibility;
    let data: Vec<f32> = (0..w * h)
        .into_par_iter()
        .flat_map_iter(|i| {
            let (x, y) = (i % w, i / w);
            let d = cam.direction(x as f32 + 0.5, y as f32 + 0.5);
            let r = view_ray(scene, cam.position, d);
            [
                r.k as f32,
                visibility_distance(r.k, C_EMITTING, cap),
                visibility_distance(r.k, C_REFLECTING, cap),
                r.tau as f32,
                r.length,
            ]
        })
        .collect();
    Aov::new("visibility", &LAYER_CHANNELS, data)
}

/// The channel of `layer` ([`LAYER_CHANNELS`]) that holds S for the settings' sign kind.
fn shown_channel(settings: &VisibilitySettings) -> usize {
    match settings.sign_kind {
        crate::scene::file::SignKind::Emitting => 1,
        crate::scene::file::SignKind::Reflecting => 2,
    }
}

/// False-colour PNG of S (the settings' sign kind) of a `visibility` layer on a log
/// scale over `[cap/100, cap]` m, the same range in every frame.
pub fn visibility_png(
    layer: &Aov,
    w: usize,
    h: usize,
    settings: &VisibilitySettings,
) -> Result<Image8, FilmError> {
    let cap = settings.max_visibility;
    false_colour_log(
        &layer.channel(shown_channel(settings)),
        w,
        h,
        Some(cap / 100.0),
        Some(cap),
        Some("m"),
    )
}

/// An axis-aligned slice of K(x) and S(x) = C/K(x).
#[derive(Clone, Debug)]
pub struct Slice {
    pub plane: SlicePlane,
    /// Pixel size, m.
    pub step: f32,
    /// The in-plane world axes (horizontal to the right, vertical upwards in the image).
    pub axes: [usize; 2],
    /// World coordinates along `axes` of the top-left pixel's outer corner (min of the
    /// horizontal axis, max of the vertical one).
    pub corner: [f32; 2],
    pub width: usize,
    pub height: usize,
    /// `[K, S_emitting, S_reflecting]` per pixel, row-major, row 0 at the top.
    pub data: Vec<f32>,
}

/// Largest slice side, pixels.
const MAX_SLICE_PX: f32 = 4096.0;

/// The slice of `scene`'s media on `plane`, over the union of the media's support boxes
/// projected on the plane, one sample at each pixel centre; `Err` when the plane misses
/// every medium.
pub fn slice(scene: &Scene, plane: SlicePlane, cap: f32) -> Result<Slice, String> {
    let a = plane.axis.index();
    let axes = match a {
        0 => [1, 2],
        1 => [0, 2],
        _ => [0, 1],
    };
    let boxes: Vec<(Vec3, Vec3)> = scene.media.iter().filter_map(support_box).collect();
    if boxes.is_empty() {
        return Err("visibility.slice_axis: the scene has no smoke to slice".into());
    }
    let (lo, hi) = boxes
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), (a, b)| {
            (l.min(*a), h.max(*b))
        });
    if plane.at < lo[a] || plane.at > hi[a] {
        return Err(format!(
            "visibility.slice_at = {} misses the smoke: its support spans {} in [{}, {}] m",
            plane.at,
            ["x", "y", "z"][a],
            lo[a],
            hi[a]
        ));
    }
    let finest = scene
        .media
        .iter()
        .map(|m| m.density.transform().voxel_size().min_element() as f32)
        .fold(f32::INFINITY, f32::min);
    let extent = [hi[axes[0]] - lo[axes[0]], hi[axes[1]] - lo[axes[1]]];
    let step = plane
        .step
        .unwrap_or(finest)
        .max(extent[0].max(extent[1]) / MAX_SLICE_PX);
    let width = (extent[0] / step).ceil().max(1.0) as usize;
    let height = (extent[1] / step).ceil().max(1.0) as usize;
    let corner = [lo[axes[0]], lo[axes[1]] + height as f32 * step];
    let mut data = Vec::with_capacity(width * height * 3);
    for j in 0..height {
        for i in 0..width {
            let mut x = Vec3::ZERO;
            x[a] = plane.at;
            x[axes[0]] = corner[0] + (i as f32 + 0.5) * step;
            x[axes[1]] = corner[1] - (j as f32 + 0.5) * step;
            let k = extinction_at(&scene.media, x);
            data.extend([
                k as f32,
                visibility_distance(k, C_EMITTING, cap),
                visibility_distance(k, C_REFLECTING, cap),
            ]);
        }
    }
    Ok(Slice {
        plane,
        step,
        axes,
        corner,
        width,
        height,
        data,
    })
}

impl Slice {
    /// The slice as an image: RGB = S of `shown` (0 = K, 1 = S_emitting, 2 = S_reflecting)
    /// in every channel, and a `slice` layer with `K`, `S_emitting`, `S_reflecting`.
    fn image(&self, shown: usize) -> Image {
        let pixels = self.data.chunks_exact(3).map(|p| [p[shown]; 3]).collect();
        let mut img = Image::from_pixels(self.width, self.height, pixels).expect("sized");
        img.add_aov(Aov::new(
            "slice",
            &["K", "S_emitting", "S_reflecting"],
            self.data.clone(),
        ))
        .expect("sized layer");
        img
    }

    /// What the slice's pixels are, for the EXR metadata: the plane, the axes and the
    /// world position of the top-left corner.
    fn metadata(&self) -> Vec<(String, String)> {
        let n = ["x", "y", "z"];
        vec![
            (
                "fumee.slice".to_string(),
                format!(
                    "{} = {} m; pixel {} m; columns along +{}, rows along -{}; top-left corner {} = {}, {} = {}",
                    n[self.plane.axis.index()],
                    self.plane.at,
                    self.step,
                    n[self.axes[0]],
                    n[self.axes[1]],
                    n[self.axes[0]],
                    self.corner[0],
                    n[self.axes[1]],
                    self.corner[1]
                ),
            ),
            (
                "fumee.visibility".to_string(),
                "K in 1/m; S_emitting = 8/K, S_reflecting = 3/K in m (Jin), capped".to_string(),
            ),
        ]
    }
}

/// The encoded slice files of `scene` beside `exr_path`: `(exr bytes, png bytes)`.
pub fn encode_slice(
    scene: &Scene,
    settings: &VisibilitySettings,
    exr_path: &std::path::Path,
    png_path: &std::path::Path,
) -> Result<(Vec<u8>, Vec<u8>), FilmError> {
    let plane = settings
        .slice
        .ok_or_else(|| FilmError::Invalid("no slice asked for".into()))?;
    let s = slice(scene, plane, settings.max_visibility)
        .map_err(|m| FilmError::Invalid(format!("{}: {m}", exr_path.display())))?;
    let shown = shown_channel(settings);
    let img = s.image(shown);
    let exr = crate::film::encode_exr(exr_path, &img, &s.metadata())?;
    let cap = settings.max_visibility;
    let values: Vec<f32> = s.data.chunks_exact(3).map(|p| p[shown]).collect();
    let fc = false_colour_log(
        &values,
        s.width,
        s.height,
        Some(cap / 100.0),
        Some(cap),
        Some("m"),
    )?;
    let png = crate::film::encode_png8(png_path, &fc)?;
    Ok((exr, png))
}
