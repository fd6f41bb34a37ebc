//! Rendering to a target error (`[render] target_error`) and choosing the method
//! (`method = "auto"`).
//!
//! **Half-buffers.** Each pixel's samples go to two independent half-buffers A and B
//! (disjoint random streams: `Rng::for_sample` under two seeds derived from the scene's
//! seed, the method and the half). With `n` samples in each, the image is
//! `M = (A + B)/2`, and since A and B are independent estimates of the same mean,
//! `E[((A − B)/2)²] = Var(A)/2 = Var(M)`: `((L_A − L_B)/2)²` (luminances) is an unbiased
//! estimate of the variance of the pixel's mean luminance.
//!
//! **Smoke pixels.** The pixels whose camera ray crosses the media with an optical depth
//! above 0.01 (the mean transmittance of their samples is below 0.99) and whose mean
//! luminance is at least 5 % of those pixels' mean luminance (a relative error means
//! nothing in black pixels). Without any such pixel, every pixel with that much signal.
//!
//! **Noise.** `ε_n² = (1/N) Σ_p ((L_A,p − L_B,p)/2)² / L_p²` over the N smoke pixels: the
//! RMS over smoke pixels of each pixel's relative standard error.
//!
//! **Bias** (`single` and `cached`; the path tracer has none). Half-buffers cannot see a
//! bias, so a biased method is compared with a path-traced pilot P of the same pixels:
//! with `v_X = ((L_A,X − L_B,X)/2)²` each image's variance estimate, the terms
//! `t_p = ((L_C,p − L_P,p)² − v_C,p − v_P,p) / L_C,p²` have the mean square bias
//! relative to the method's own value as expectation (the two renders are independent,
//! and the denominator is the method's, free of the pilot's noise: dividing by the
//! noisy `L_P²` would add about `6 (v_P/L²)²` per pixel). Relative to the true value,
//! `ε_b² = κ mean(t_p)` with `κ = Σ (L_C² − v_C) / Σ (L_P² − v_P)`, the mean of
//! `(C/R)²` (exact where the ratio of the method to the truth is the same in every
//! smoke pixel, first order otherwise); `ε_b²` is taken as 0 when negative, and its
//! standard error is `se = κ sd(t_p)/√N`. A biased method's error estimate is `√(ε_n² + ε_b²)`, the pilot's
//! `ε_b²` held fixed while its noise falls.
//!
//! **Rounds.** The first round takes 4 samples per pixel in each half; each next round
//! at most doubles the count, reusing every sample taken, and takes no more than 1.1×
//! the count the noise's `1/n` law predicts for the target. Each round's samples are
//! stratified over the pixel (a multi-jittered pattern of the round's size). The render
//! stops when `√(ε_n² + ε_b²) ≤ target`, or at `max_spp`, or — when the bias alone
//! leaves less than half of the target to noise — once `ε_n ≤ ε_b/2` (more samples
//! cannot meet it). Every quantity the decisions use is a deterministic function of
//! the seed (no timing): the image does not depend on the thread count.
//!
//! **Auto.** A path pilot is rendered first (the first rounds of the path render,
//! kept if path is chosen), until the bias of a candidate can be resolved:
//! `2 √(mean((v_P/L²)²)/N) ≤ target²/8` (the standard error of `ε_b²` the pilot's own
//! noise gives), or until the path tracer's noise is within twice the target (the pilot
//! then cost a quarter of the path render it begins), or at a quarter of `max_spp`. The path tracer is chosen at once when it meets the target or needs at
//! most twice the pilot's samples. Otherwise the candidates are tried from the simplest
//! model: `single` (4 samples per half), then `cached`. A candidate is accepted when its bias is resolved within half the target's
//! square, `ε_b² + 2 se ≤ target²/2`, and it needs no more samples than the path tracer
//! (`cached`: at most half of them, its fill pass being paid once), the samples
//! needed being `n ε_n² / (target² − ε_b²)` per half. Else the path tracer renders.

use super::{Integrator, RenderStats, image_tiles, prepare_method};
use crate::film::{Aov, Image};
use crate::photometry::luminance;
use crate::sampling::Rng;
use crate::scene::{AovKind, Method, Scene};
use glam::Vec3;
use rayon::prelude::*;
use std::time::Instant;

/// Samples per pixel in each half-buffer in the first round.
const FIRST_HALF_SPP: u32 = crate::scene::FIRST_ROUND_SPP / 2;

/// Transmittance below which a camera ray counts as crossing the smoke (optical depth
/// above 0.01).
const SMOKE_TRANSMITTANCE: f64 = 0.99;

/// Smallest luminance of a smoke pixel, relative to the smoke pixels' mean luminance.
const SIGNAL_FLOOR: f64 = 0.05;

/// One round of a target render: samples per pixel after it and the error estimates.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Round {
    pub method: &'static str,
    pub spp: u32,
    /// Relative noise `ε_n` over the smoke pixels.
    pub noise: f64,
    /// `√(ε_n² + ε_b²)`.
    pub error: f64,
    pub smoke_pixels: usize,
}

/// A biased method's pilot comparison with the path tracer.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct BiasEstimate {
    /// `ε_b²`, the mean square relative bias (may be negative before clamping).
    pub b2: f64,
    /// Standard error of `b2`.
    pub se: f64,
    /// Smoke pixels compared.
    pub pixels: usize,
    /// Samples per pixel of the path pilot and of the candidate.
    pub path_spp: u32,
    pub method_spp: u32,
}

impl BiasEstimate {
    /// `√max(ε_b², 0)`.
    pub fn bias(&self) -> f64 {
        self.b2.max(0.0).sqrt()
    }
}

/// How a target render ended: its method, samples, error estimates and rounds.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TargetReport {
    pub target: f32,
    pub method: Method,
    pub spp: u32,
    /// Relative noise `ε_n` of the final image's smoke pixels.
    pub noise: f64,
    /// `√max(ε_b², 0)` of the pilot comparison (0 for the path tracer).
    pub bias: f64,
    /// The error estimate `√(ε_n² + ε_b²)`.
    pub error: f64,
    pub smoke_pixels: usize,
    /// Whether the estimate met the target.
    pub reached: bool,
    /// Why the render stopped, in words.
    pub stop: String,
    /// `method = "auto"`: why the method was chosen, with the pilot's numbers.
    pub choice: Option<String>,
    pub rounds: Vec<Round>,
    /// The biased method's comparison with the path pilot.
    pub bias_estimate: Option<BiasEstimate>,
    /// The per-pixel smoke mask of the final image (row-major), for measuring.
    #[serde(skip)]
    pub smoke_mask: Vec<bool>,
    /// Per-pixel variance estimate `((L_A − L_B)/2)²` of the final image's luminance.
    #[serde(skip)]
    pub variance: Vec<f64>,
}

impl TargetReport {
    /// The EXR metadata entries of the report.
    pub fn metadata(&self) -> Vec<(String, String)> {
        let mut m = vec![
            ("fumee.target_error".to_string(), format!("{}", self.target)),
            (
                "fumee.error_estimate".to_string(),
                format!(
                    "{:.6} (noise {:.6}, bias {:.6}) relative RMS over {} smoke pixels at {} spp; target {}",
                    self.error,
                    self.noise,
                    self.bias,
                    self.smoke_pixels,
                    self.spp,
                    if self.reached { "met" } else { "not met" }
                ),
            ),
            (
                "fumee.error_rounds".to_string(),
                self.rounds
                    .iter()
                    .map(|r| format!("{} {} spp {:.6}", r.method, r.spp, r.error))
                    .collect::<Vec<_>>()
                    .join("; "),
            ),
            ("fumee.error_stop".to_string(), self.stop.clone()),
        ];
        if let Some(b) = &self.bias_estimate {
            m.push((
                "fumee.bias_estimate".to_string(),
                format!(
                    "mean square relative bias {:.4e} ± {:.4e} over {} pixels: {} at {} spp against path at {} spp",
                    b.b2,
                    b.se,
                    b.pixels,
                    method_name(self.method),
                    b.method_spp,
                    b.path_spp
                ),
            ));
        }
        if let Some(c) = &self.choice {
            m.push(("fumee.method_choice".to_string(), c.clone()));
        }
        m
    }
}

/// Method name as the scene file spells it.
pub fn method_name(m: Method) -> &'static str {
    match m {
        Method::Path => "path",
        Method::Single => "single",
        Method::Cached => "cached",
    }
}

/// Two half-buffers of one method: per-pixel sums of each half's samples.
struct Halves {
    method: Method,
    /// Samples per pixel in each half.
    n: u32,
    /// Rounds rendered (a round's samples are stratified among themselves).
    rounds: u32,
    sum: [Vec<[f64; 3]>; 2],
    tr_sum: Vec<f64>,
    depth: Vec<f32>,
    albedo: Vec<Vec3>,
    normal: Vec<Vec3>,
    invalid: u64,
    /// Time spent rendering samples (not preparing), seconds.
    seconds: f64,
}

/// Luminance statistics of a pair of half-buffers.
struct PixelStats {
    /// Mean luminance of the image `(A + B)/2`.
    lum: Vec<f64>,
    /// `((L_A − L_B)/2)²`.
    var: Vec<f64>,
    mask: Vec<bool>,
    count: usize,
    /// `ε_n²`.
    noise2: f64,
}

/// The stream seed of half `half` of `method`'s buffers under `seed`.
fn half_seed(seed: u64, method: Method, half: usize) -> u64 {
    let m = match method {
        Method::Path => 0x51u64,
        Method::Single => 0x52,
        Method::Cached => 0x53,
    };
    seed ^ m.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (half as u64 + 1).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
}

impl Halves {
    fn new(method: Method, npix: usize) -> Self {
        Halves {
            method,
            n: 0,
            rounds: 0,
            sum: [vec![[0.0; 3]; npix], vec![[0.0; 3]; npix]],
            tr_sum: vec![0.0; npix],
            depth: vec![0.0; npix],
            albedo: vec![Vec3::ZERO; npix],
            normal: vec![Vec3::ZERO; npix],
            invalid: 0,
            seconds: 0.0,
        }
    }

    fn spp(&self) -> u32 {
        2 * self.n
    }

    /// Adds `add` samples per pixel to each half with `integrator`, tiles in parallel.
    fn add_round(&mut self, scene: &Scene, integrator: &dyn Integrator, add: u32, progress: bool) {
        let start = Instant::now();
        let cam = &scene.camera;
        let (w, h) = (cam.width, cam.height);
        let tiles = image_tiles(w, h);
        let bar = crate::progress::bar(
            progress,
            tiles.len() as u64,
            "{spinner} {msg} [{bar:40}] {percent:>3}% · {elapsed} elapsed · ETA {eta}",
        );
        bar.set_message(format!(
            "{} round {}: {} → {} spp",
            method_name(self.method),
            self.rounds + 1,
            self.spp(),
            self.spp() + 2 * add
        ));
        let seed = scene.settings.seed;
        let seeds = [
            half_seed(seed, self.method, 0),
            half_seed(seed, self.method, 1),
        ];
        let (first, round) = (self.n, self.rounds);
        let first_round = self.n == 0;
        type Px = ([Vec3; 2], f32, f32, Vec3, Vec3, u64);
        type Tile = (u32, u32, u32, u32);
        // One task per tile (tiles cost very unequal times).
        let results: Vec<(Tile, Vec<Px>)> = tiles
            .par_iter()
            .with_max_len(1)
            .map(|&(x0, y0, tw, th)| {
                let mut out = Vec::with_capacity((tw * th) as usize);
                for j in 0..th {
                    for i in 0..tw {
                        let (px, py) = (x0 + i, y0 + j);
                        let pixel = py as u64 * w as u64 + px as u64;
                        let mut sums = [Vec3::ZERO; 2];
                        let mut tr = 0.0f32;
                        let (mut depth, mut albedo, mut normal) = (0.0, Vec3::ZERO, Vec3::ZERO);
                        let mut invalid = 0u64;
                        for (half, &hs) in seeds.iter().enumerate() {
                            let pattern = crate::sampling::pixel_pattern(hs, pixel)
                                ^ round.wrapping_mul(0x9E37_79B9);
                            for k in 0..add {
                                let s = first + k;
                                let mut rng = Rng::for_sample(hs, pixel, s as u64);
                                let (u1, u2) = crate::sampling::multi_jittered(k, add, pattern);
                                let (o, d) = cam.ray(px, py, u1, u2);
                                let (l, hit, t) = integrator.radiance(o, d, &mut rng, true);
                                if l.is_finite() {
                                    sums[half] += l;
                                } else {
                                    invalid += 1;
                                }
                                tr += t;
                                if first_round && half == 0 && k == 0 {
                                    depth = hit.depth;
                                    albedo = hit.albedo;
                                    normal = hit.normal;
                                }
                            }
                        }
                        out.push((sums, tr, depth, albedo, normal, invalid));
                    }
                }
                bar.inc(1);
                ((x0, y0, tw, th), out)
            })
            .collect();
        bar.finish_and_clear();
        for ((x0, y0, tw, th), out) in results {
            for j in 0..th {
                for i in 0..tw {
                    let (sums, tr, depth, albedo, normal, invalid) = out[(j * tw + i) as usize];
                    let p = ((y0 + j) * w + x0 + i) as usize;
                    for (half, s) in sums.iter().enumerate() {
                        let acc = &mut self.sum[half][p];
                        acc[0] += f64::from(s.x);
                        acc[1] += f64::from(s.y);
                        acc[2] += f64::from(s.z);
                    }
                    self.tr_sum[p] += f64::from(tr);
                    if first_round {
                        self.depth[p] = depth;
                        self.albedo[p] = albedo;
                        self.normal[p] = normal;
                    }
                    self.invalid += invalid;
                }
            }
        }
        self.n += add;
        self.rounds += 1;
        self.seconds += start.elapsed().as_secs_f64();
    }

    /// Mean of half `half` at pixel `p`.
    fn half_mean(&self, half: usize, p: usize) -> [f64; 3] {
        let s = self.sum[half][p];
        let n = f64::from(self.n.max(1));
        [s[0] / n, s[1] / n, s[2] / n]
    }

    /// Per-pixel luminance, variance estimate, the smoke mask and `ε_n²` (module doc).
    fn stats(&self) -> PixelStats {
        let npix = self.tr_sum.len();
        let mut lum = Vec::with_capacity(npix);
        let mut var = Vec::with_capacity(npix);
        for p in 0..npix {
            let (a, b) = (
                luminance(self.half_mean(0, p)),
                luminance(self.half_mean(1, p)),
            );
            lum.push(0.5 * (a + b));
            var.push((0.25 * (a - b) * (a - b)).max(0.0));
        }
        let trans: Vec<f64> = self
            .tr_sum
            .iter()
            .map(|t| t / f64::from(self.spp().max(1)))
            .collect();
        let in_smoke: Vec<bool> = trans.iter().map(|&t| t < SMOKE_TRANSMITTANCE).collect();
        let any_smoke = in_smoke.iter().any(|&s| s);
        let candidate = |p: usize| !any_smoke || in_smoke[p];
        let (mut total, mut count) = (0.0, 0usize);
        for (p, &l) in lum.iter().enumerate() {
            if candidate(p) {
                total += l;
                count += 1;
            }
        }
        let floor = SIGNAL_FLOOR * total / count.max(1) as f64;
        let mask: Vec<bool> = (0..npix)
            .map(|p| candidate(p) && lum[p] > 0.0 && lum[p] >= floor)
            .collect();
        let (mut sum, mut n) = (0.0, 0usize);
        for p in 0..npix {
            if mask[p] {
                sum += var[p] / (lum[p] * lum[p]);
                n += 1;
            }
        }
        PixelStats {
            lum,
            var,
            mask,
            count: n,
            noise2: if n > 0 { sum / n as f64 } else { 0.0 },
        }
    }

    /// `2 √(mean((v/L²)²)/N)` over the smoke pixels: the standard error its own noise
    /// gives a bias comparison against this image.
    fn bias_resolution(&self) -> f64 {
        let s = self.stats();
        let (mut sum, mut n) = (0.0, 0usize);
        for p in 0..s.lum.len() {
            if s.mask[p] {
                let r = s.var[p] / (s.lum[p] * s.lum[p]);
                sum += r * r;
                n += 1;
            }
        }
        if n == 0 {
            return f64::INFINITY;
        }
        2.0 * (sum / n as f64 / n as f64).sqrt()
    }

    /// The image `(A + B)/2` with the scene's AOVs.
    fn image(&self, scene: &Scene) -> Image {
        let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
        let mut image = Image::new(w, h);
        let npix = w * h;
        let n2 = f64::from(self.spp().max(1));
        for p in 0..npix {
            let (a, b) = (self.sum[0][p], self.sum[1][p]);
            image.pixels[p] = [
                ((a[0] + b[0]) / n2) as f32,
                ((a[1] + b[1]) / n2) as f32,
                ((a[2] + b[2]) / n2) as f32,
            ];
        }
        for a in &scene.output.aovs {
            let aov = match a {
                AovKind::Depth => Aov::new("depth", &["Z"], self.depth.clone()),
                AovKind::Transmittance => Aov::new(
                    "transmittance",
                    &["T"],
                    self.tr_sum.iter().map(|t| (t / n2) as f32).collect(),
                ),
                AovKind::Albedo => Aov::new(
                    "albedo",
                    &["R", "G", "B"],
                    self.albedo.iter().flat_map(|v| v.to_array()).collect(),
                ),
                AovKind::Normal => Aov::new(
                    "normal",
                    &["X", "Y", "Z"],
                    self.normal.iter().flat_map(|v| v.to_array()).collect(),
                ),
            };
            image.add_aov(aov).expect("AOV sizes match the image");
        }
        image
    }
}

/// `ε_b²` of `c` against the path pilot `p` over `p`'s smoke pixels (module doc).
fn compare(c: &Halves, p: &Halves) -> BiasEstimate {
    let (sc, sp) = (c.stats(), p.stats());
    let mut terms = Vec::new();
    let (mut c2, mut r2) = (0.0, 0.0);
    for k in 0..sp.lum.len() {
        let den = sc.lum[k];
        if sp.mask[k] && den > 0.0 {
            let d = sc.lum[k] - sp.lum[k];
            terms.push((d * d - sc.var[k] - sp.var[k]) / (den * den));
            c2 += den * den - sc.var[k];
            r2 += sp.lum[k] * sp.lum[k] - sp.var[k];
        }
    }
    let n = terms.len();
    let kappa = if r2 > 0.0 && c2 > 0.0 { c2 / r2 } else { 1.0 };
    let (b2, se) = if n > 1 {
        let mean = terms.iter().sum::<f64>() / n as f64;
        let var = terms.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        (kappa * mean, kappa * (var / n as f64).sqrt())
    } else {
        (0.0, f64::INFINITY)
    };
    BiasEstimate {
        b2,
        se,
        pixels: n,
        path_spp: p.spp(),
        method_spp: c.spp(),
    }
}

/// Samples per half the noise's `1/n` law predicts for a noise budget `budget2` (`ε²`).
fn needed_half_spp(h: &Halves, noise2: f64, budget2: f64) -> f64 {
    if budget2 <= 0.0 {
        return f64::INFINITY;
    }
    f64::from(h.n) * noise2 / budget2
}

/// Renders `scene` to its `target_error` (module doc), choosing the method first when
/// `auto_method`; `log` receives one line per pilot, choice and round. The image and
/// statistics carry the [`TargetReport`] (`stats.target`); the caller sets the scene's
/// method and spp from it before writing outputs.
pub fn render_to_target(
    scene: &Scene,
    progress: bool,
    log: &mut (dyn FnMut(String) + Send),
) -> (Image, RenderStats) {
    let threads = scene
        .settings
        .threads
        .map_or_else(rayon::current_num_threads, crate::scene::capped_threads);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a rayon pool builds");
    pool.install(|| render_in_pool(scene, progress, threads, log))
}

fn render_in_pool(
    scene: &Scene,
    progress: bool,
    threads: usize,
    log: &mut (dyn FnMut(String) + Send),
) -> (Image, RenderStats) {
    let start = Instant::now();
    let cpu_start = super::process_cpu_seconds();
    let s = &scene.settings;
    let target = f64::from(s.target_error.unwrap_or(crate::scene::DEFAULT_AUTO_TARGET));
    let t2 = target * target;
    let n_max = (s.max_spp / 2).max(FIRST_HALF_SPP);
    let npix = (scene.camera.width * scene.camera.height) as usize;
    let mut rounds = Vec::new();
    let mut record = |h: &Halves, b2: f64, log: &mut (dyn FnMut(String) + Send)| {
        let st = h.stats();
        let error = (st.noise2 + b2.max(0.0)).sqrt();
        log(format!(
            "{} {} spp: error estimate {:.2} % (noise {:.2} %{}) over {} smoke pixels",
            method_name(h.method),
            h.spp(),
            100.0 * error,
            100.0 * st.noise2.sqrt(),
            if h.method == Method::Path {
                String::new()
            } else {
                format!(", bias {:.2} %", 100.0 * b2.max(0.0).sqrt())
            },
            st.count
        ));
        rounds.push(Round {
            method: method_name(h.method),
            spp: h.spp(),
            noise: st.noise2.sqrt(),
            error,
            smoke_pixels: st.count,
        });
        st
    };

    let needs_path_pilot = s.auto_method || s.method != Method::Path;
    let mut path = Halves::new(Method::Path, npix);
    let mut path_integrator: Option<Box<dyn Integrator + '_>> = None;
    let mut choice = None;
    let mut chosen = s.method;
    let mut bias_estimate = None;
    let mut prepared: Option<(Halves, Box<dyn Integrator + '_>)> = None;

    if needs_path_pilot {
        let integ = prepare_method(scene, Method::Path, progress, None);
        let pilot_cap = (n_max / 4).max(FIRST_HALF_SPP);
        let mut add = FIRST_HALF_SPP;
        let (noise2, resolution) = loop {
            path.add_round(scene, integ.as_ref(), add, progress);
            let st = record(&path, 0.0, log);
            let res = path.bias_resolution();
            // For auto, the pilot costs at most a quarter of the path render it begins:
            // it stops once the path tracer's noise is within twice the target.
            let enough = if s.auto_method {
                st.noise2 <= 4.0 * t2
            } else {
                st.noise2 <= t2
            };
            if enough || res <= t2 / 8.0 || path.n >= pilot_cap {
                break (st.noise2, res);
            }
            add = path.n.min(pilot_cap - path.n);
        };
        let path_need = needed_half_spp(&path, noise2, t2);
        log(format!(
            "path pilot {} spp: noise {:.2} %, {:.0} spp predicted for the target; bias resolution (se of ε_b²) {:.2e} against target²/8 = {:.2e}",
            path.spp(),
            100.0 * noise2.sqrt(),
            2.0 * path_need,
            resolution,
            t2 / 8.0
        ));
        path_integrator = Some(integ);
        let mut candidates: Vec<Method> = Vec::new();
        if s.auto_method {
            if noise2 <= t2 {
                choice = Some(format!(
                    "path: the path pilot met the target ({:.2} % ≤ {:.2} %) at {} spp",
                    100.0 * noise2.sqrt(),
                    100.0 * target,
                    path.spp()
                ));
            } else if path_need <= 2.0 * f64::from(path.n) {
                choice = Some(format!(
                    "path: it needs {:.0} spp, at most twice the pilot's {} spp; no biased method could save more",
                    2.0 * path_need,
                    path.spp()
                ));
            } else {
                candidates.push(Method::Single);
                candidates.push(Method::Cached);
            }
        } else {
            candidates.push(s.method);
        }
        let mut reasons = Vec::new();
        for m in candidates {
            let integ = prepare_method(scene, m, progress, None);
            let mut h = Halves::new(m, npix);
            h.add_round(scene, integ.as_ref(), FIRST_HALF_SPP, progress);
            let b = compare(&h, &path);
            let st = h.stats();
            let budget2 = t2 - b.b2.max(0.0);
            let need = needed_half_spp(&h, st.noise2, budget2).max(f64::from(h.n));
            log(format!(
                "{} pilot {} spp against the path pilot's {} spp: bias {:.2} % (ε_b² = {:.3e} ± {:.3e} over {} pixels), noise {:.2} %, {} spp predicted for the target",
                method_name(m),
                h.spp(),
                path.spp(),
                100.0 * b.bias(),
                b.b2,
                b.se,
                b.pixels,
                100.0 * st.noise2.sqrt(),
                if need.is_finite() {
                    format!("{:.0}", 2.0 * need)
                } else {
                    "∞".into()
                }
            ));
            if !s.auto_method {
                bias_estimate = Some(b);
                prepared = Some((h, integ));
                break;
            }
            let resolved = b.b2.max(0.0) + 2.0 * b.se <= t2 / 2.0;
            let factor = if m == Method::Cached { 0.5 } else { 1.0 };
            let cheaper = need <= factor * path_need;
            if resolved && cheaper {
                choice = Some(format!(
                    "{}: bias {:.2} % (ε_b² + 2 se = {:.3e} ≤ target²/2 = {:.3e}), {:.0} spp predicted against the path tracer's {:.0}{}",
                    method_name(m),
                    100.0 * b.bias(),
                    b.b2.max(0.0) + 2.0 * b.se,
                    t2 / 2.0,
                    2.0 * need,
                    2.0 * path_need,
                    reasons
                        .iter()
                        .map(|r: &String| format!("; {r}"))
                        .collect::<String>()
                ));
                chosen = m;
                bias_estimate = Some(b);
                prepared = Some((h, integ));
                break;
            }
            reasons.push(format!(
                "not {}: {}",
                method_name(m),
                if !resolved {
                    format!(
                        "bias {:.2} % not within the target's budget (ε_b² + 2 se = {:.3e} > target²/2 = {:.3e})",
                        100.0 * b.bias(),
                        b.b2.max(0.0) + 2.0 * b.se,
                        t2 / 2.0
                    )
                } else {
                    format!(
                        "{:.0} spp predicted, more than {} the path tracer's {:.0}",
                        2.0 * need,
                        if factor < 1.0 { "half" } else { "" },
                        2.0 * path_need
                    )
                }
            ));
        }
        if s.auto_method && choice.is_none() {
            choice = Some(format!("path: {}", reasons.join("; ")));
        }
        if let Some(c) = &choice {
            log(format!("auto: chose {c}"));
        }
    }

    let (mut buf, integ, b2) = match prepared {
        Some((h, integ)) => {
            let b2 = bias_estimate.map_or(0.0, |b: BiasEstimate| b.b2.max(0.0));
            (h, integ, b2)
        }
        None => {
            let integ = path_integrator
                .take()
                .unwrap_or_else(|| prepare_method(scene, chosen, progress, None));
            (
                std::mem::replace(&mut path, Halves::new(Method::Path, 0)),
                integ,
                0.0,
            )
        }
    };
    // A biased method whose bias leaves less than half of the target to noise stops
    // once its noise is half its bias.
    let (budget2, reachable) = if t2 - b2 >= b2 / 4.0 {
        (t2 - b2, true)
    } else {
        (b2 / 4.0, false)
    };
    if !reachable {
        log(format!(
            "warning: {}'s bias estimate {:.2} % leaves less than half of the target {:.2} % to noise; rendering until the noise is half the bias",
            method_name(buf.method),
            100.0 * b2.sqrt(),
            100.0 * target
        ));
    }
    let mut st = if buf.n == 0 {
        buf.add_round(scene, integ.as_ref(), FIRST_HALF_SPP, progress);
        record(&buf, b2, log)
    } else if buf.method != Method::Path {
        // The biased method's pilot round, now with its bias.
        record(&buf, b2, log)
    } else {
        buf.stats()
    };
    let stop = loop {
        if st.noise2 + b2 <= t2 {
            break format!(
                "the error estimate {:.2} % met the target {:.2} %",
                100.0 * (st.noise2 + b2).sqrt(),
                100.0 * target
            );
        }
        if !reachable && st.noise2 <= budget2 {
            break format!(
                "the noise {:.2} % is half the bias estimate {:.2} %: more samples cannot meet the target {:.2} %",
                100.0 * st.noise2.sqrt(),
                100.0 * b2.sqrt(),
                100.0 * target
            );
        }
        if buf.n >= n_max {
            break format!(
                "render.max_spp = {} reached with the error estimate {:.2} % above the target {:.2} %",
                2 * n_max,
                100.0 * (st.noise2 + b2).sqrt(),
                100.0 * target
            );
        }
        let need = needed_half_spp(&buf, st.noise2, budget2);
        let n = buf.n;
        let next = ((1.1 * need).ceil().min(f64::from(u32::MAX)) as u32)
            .max(n + n.div_ceil(4))
            .min(2 * n)
            .min(n_max);
        buf.add_round(scene, integ.as_ref(), next - n, progress);
        st = record(&buf, b2, log);
    };
    let reached = st.noise2 + b2 <= t2;
    log(format!("stopped: {stop}"));
    let image = buf.image(scene);
    let report_method = integ.finish();
    let invalid = buf.invalid + path.invalid;
    let report = TargetReport {
        target: target as f32,
        method: buf.method,
        spp: buf.spp(),
        noise: st.noise2.sqrt(),
        bias: b2.sqrt(),
        error: (st.noise2 + b2).sqrt(),
        smoke_pixels: st.count,
        reached,
        stop,
        choice,
        rounds,
        bias_estimate,
        smoke_mask: st.mask,
        variance: st.var,
    };
    let stats = RenderStats {
        seconds: start.elapsed().as_secs_f64(),
        cpu_seconds: cpu_start
            .zip(super::process_cpu_seconds())
            .map(|(a, b)| b - a),
        samples: u64::from(buf.spp()) * npix as u64,
        invalid_samples: invalid,
        threads,
        cache: report_method.cache,
        record_positions: report_method.record_positions,
        surface_record_positions: report_method.surface_record_positions,
        target: Some(report),
    };
    (image, stats)
}
