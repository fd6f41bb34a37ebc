//! Rendering an image: tiles in parallel (rayon), one deterministic random
//! stream per pixel sample, so a seed fixes the image whatever the thread count.

pub mod cached;
pub mod path;
pub mod single;
pub mod target;

use crate::cache::{CacheStats, FrameCache};

use crate::film::{Aov, Image};
use crate::sampling::Rng;
use crate::scene::{AovKind, Method, Scene};
use crate::transport::{FirstHit, PathTracer};
use glam::Vec3;
use rayon::prelude::*;
use std::time::Instant;

/// Edge of a square render tile, pixels.
const TILE: u32 = 16;

/// A rendering method, in pbrt-v4's shape: [`prepare`] is its preprocess step (it may
/// build state from the scene, and from the previous frame of a sequence), then
/// [`radiance`](Integrator::radiance) estimates each camera sample from any thread, and
/// [`finish`](Integrator::finish) hands over its figures and the state the next frame
/// starts from. The tile loop ([`render_with_cache`]) knows no method.
pub trait Integrator: Sync {
    /// One estimate of the radiance arriving at the camera along `o + t d` (unit `d`),
    /// what the ray saw first (for the AOVs), and, with `want_transmittance`, the ray's
    /// transmittance to its first surface (mean over channels).
    fn radiance(
        &self,
        o: Vec3,
        d: Vec3,
        rng: &mut Rng,
        want_transmittance: bool,
    ) -> (Vec3, FirstHit, f32);

    /// The method's figures and the state for the next frame, once every sample is done.
    fn finish(self: Box<Self>) -> MethodReport {
        MethodReport::default()
    }
}

/// What a method hands over after a render ([`Integrator::finish`]).
#[derive(Default)]
pub struct MethodReport {
    /// Cache figures (`method = "cached"`).
    pub cache: Option<CacheStats>,
    /// Volume and surface record positions (for the record images).
    pub record_positions: Vec<Vec3>,
    pub surface_record_positions: Vec<Vec3>,
    /// The records the next frame of a sequence starts from (`method = "cached"`).
    pub next_frame: Option<FrameCache>,
}

/// The preprocess step: the integrator of the scene's method, built over the scene
/// (the cached method runs its fill pass here, seeded with `previous`).
pub fn prepare<'a>(
    scene: &'a Scene,
    progress: bool,
    previous: Option<FrameCache>,
) -> Box<dyn Integrator + 'a> {
    prepare_method(scene, scene.settings.method, progress, previous)
}

/// As [`prepare`], for `method` instead of the scene's.
pub fn prepare_method<'a>(
    scene: &'a Scene,
    method: Method,
    progress: bool,
    previous: Option<FrameCache>,
) -> Box<dyn Integrator + 'a> {
    match method {
        Method::Path => Box::new(PathTracer::new(scene)),
        Method::Single => Box::new(single::SingleTracer::new(scene)),
        Method::Cached => Box::new(crate::cache::CachedVolume::fill_from(
            scene, progress, previous,
        )),
    }
}

/// Figures about a finished render.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RenderStats {
    pub seconds: f64,
    /// CPU time of the whole process (all threads) over the same span, s
    /// ([`process_cpu_seconds`]): unlike `seconds`, it does not grow when other programs
    /// take the cores. `None` where the system does not report it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu_seconds: Option<f64>,
    pub samples: u64,
    /// Samples whose radiance was not finite (set to 0 and counted; should stay 0).
    pub invalid_samples: u64,
    pub threads: usize,
    /// Cache figures for `method = "cached"`.
    pub cache: Option<CacheStats>,
    /// Record positions of the cached method (for the record image).
    #[serde(skip)]
    pub record_positions: Vec<Vec3>,
    /// Surface record positions of the cached method's surface cache (`*_surface_records.png`).
    #[serde(skip)]
    pub surface_record_positions: Vec<Vec3>,
    /// How a `target_error` render ended (`target::render_to_target`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<target::TargetReport>,
}

/// User plus system CPU time of this process so far, all threads (Linux:
/// `/proc/self/stat` fields 14 and 15, in clock ticks of 1/100 s, the kernel's fixed
/// `USER_HZ`), or `None` elsewhere.
pub fn process_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: fields from the
    // last ')' on, the state (field 3) first.
    let rest = &s[s.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = f.get(11)?.parse().ok()?;
    let stime: u64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) as f64 / 100.0)
}

impl RenderStats {
    /// Pixel samples per second.
    pub fn samples_per_second(&self) -> f64 {
        self.samples as f64 / self.seconds.max(1e-9)
    }
}

struct TileResult {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
    rgb: Vec<Vec3>,
    depth: Vec<f32>,
    transmittance: Vec<f32>,
    albedo: Vec<Vec3>,
    normal: Vec<Vec3>,
    invalid: u64,
    /// Camera samples taken (more in edge pixels with `edge_spp`).
    samples: u64,
}

/// Whether pixel (i, j) straddles a geometric edge: of the first surface hits of camera
/// rays through its four corners and its centre, some miss and some hit, or two differ in
/// material, in geometric normal (more than ~8°) or in distance (more than 5 %). It looks
/// at geometry only, never at a sample's radiance, so taking `edge_spp` samples there
/// keeps every pixel's estimate unbiased.
pub fn is_edge_pixel(scene: &Scene, i: u32, j: u32) -> bool {
    let cam = &scene.camera;
    let probe = |u1: f32, u2: f32| {
        let (o, d) = cam.ray(i, j, u1, u2);
        scene
            .surfaces
            .closest_hit(o, d, 0.0, f32::INFINITY)
            .map(|h| (h.material, h.geometric_normal, h.t))
    };
    let centre = probe(0.5, 0.5);
    [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
        .into_iter()
        .any(|(u1, u2)| match (centre, probe(u1, u2)) {
            (None, None) => false,
            (Some((m0, n0, t0)), Some((m1, n1, t1))) => {
                m0 != m1 || n0.dot(n1).abs() < 0.99 || (t1 - t0).abs() > 0.05 * t0
            }
            _ => true,
        })
}

/// Renders the scene with its method and settings; `progress` shows a bar on a terminal.
pub fn render(scene: &Scene, progress: bool) -> (Image, RenderStats) {
    let (image, stats, _) = render_with_cache(scene, progress, None);
    (image, stats)
}

/// As [`render`], seeding `method = "cached"` with the still-valid records of the
/// previous frame (temporal reuse, `cached`'s module doc); returns the records for the
/// next frame (`None` for the other methods).
pub fn render_with_cache(
    scene: &Scene,
    progress: bool,
    previous: Option<FrameCache>,
) -> (Image, RenderStats, Option<FrameCache>) {
    let threads = scene
        .settings
        .threads
        .map_or_else(rayon::current_num_threads, crate::scene::capped_threads);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a rayon pool builds");
    pool.install(|| render_in_pool(scene, progress, threads, previous))
}

/// The image's tiles `(x0, y0, width, height)` of at most [`TILE`]² pixels, row by row.
pub(crate) fn image_tiles(w: u32, h: u32) -> Vec<(u32, u32, u32, u32)> {
    let mut tiles = Vec::new();
    for y0 in (0..h).step_by(TILE as usize) {
        for x0 in (0..w).step_by(TILE as usize) {
            tiles.push((x0, y0, TILE.min(w - x0), TILE.min(h - y0)));
        }
    }
    tiles
}

fn render_in_pool(
    scene: &Scene,
    progress: bool,
    threads: usize,
    previous: Option<FrameCache>,
) -> (Image, RenderStats, Option<FrameCache>) {
    let start = Instant::now();
    let cpu_start = process_cpu_seconds();
    let integrator = prepare(scene, progress, previous);
    let cam = &scene.camera;
    let (w, h) = (cam.width, cam.height);
    let tiles = image_tiles(w, h);
    let bar = crate::progress::bar(
        progress,
        tiles.len() as u64,
        "{spinner} rendering [{bar:40}] {percent:>3}% tiles {pos}/{len} · {elapsed} elapsed · ETA {eta}",
    );
    let want_tr = scene.output.aovs.contains(&AovKind::Transmittance);
    let spp = scene.settings.spp;
    let edge_spp = scene.settings.edge_spp;
    let seed = scene.settings.seed;
    // One task per tile: tiles cost very unequal times (sky against dense smoke), and a
    // run of consecutive tiles taken as one task leaves the other threads idle at the end.
    let results: Vec<TileResult> = tiles
        .par_iter()
        .with_max_len(1)
        .map(|&(x0, y0, tw, th)| {
            let n = (tw * th) as usize;
            let mut r = TileResult {
                x0,
                y0,
                w: tw,
                h: th,
                rgb: vec![Vec3::ZERO; n],
                depth: vec![0.0; n],
                transmittance: vec![0.0; n],
                albedo: vec![Vec3::ZERO; n],
                normal: vec![Vec3::ZERO; n],
                invalid: 0,
                samples: 0,
            };
            for j in 0..th {
                for i in 0..tw {
                    let (px, py) = (x0 + i, y0 + j);
                    let pixel = py as u64 * w as u64 + px as u64;
                    let k = (j * tw + i) as usize;
                    let mut sum = Vec3::ZERO;
                    let mut tr_sum = 0.0;
                    let pattern = crate::sampling::pixel_pattern(seed, pixel);
                    let spp = if edge_spp > spp && is_edge_pixel(scene, px, py) {
                        edge_spp
                    } else {
                        spp
                    };
                    r.samples += u64::from(spp);
                    for s in 0..spp {
                        let mut rng = Rng::for_sample(seed, pixel, s as u64);
                        // Pixel positions stratified over the pixel (multi-jittered).
                        let (u1, u2) = crate::sampling::multi_jittered(s, spp, pattern);
                        let (o, d) = cam.ray(px, py, u1, u2);
                        let (l, first, tr) = integrator.radiance(o, d, &mut rng, want_tr);
                        if l.is_finite() {
                            sum += l;
                        } else {
                            r.invalid += 1;
                        }
                        tr_sum += tr;
                        if s == 0 {
                            r.depth[k] = first.depth;
                            r.albedo[k] = first.albedo;
                            r.normal[k] = first.normal;
                        }
                    }
                    r.rgb[k] = sum / spp as f32;
                    r.transmittance[k] = tr_sum / spp as f32;
                }
            }
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();

    let mut image = Image::new(w as usize, h as usize);
    let npix = (w * h) as usize;
    let mut depth = vec![0.0f32; npix];
    let mut transmittance = vec![0.0f32; npix];
    let mut albedo = vec![0.0f32; 3 * npix];
    let mut normal = vec![0.0f32; 3 * npix];
    let mut invalid = 0;
    for r in &results {
        invalid += r.invalid;
        for j in 0..r.h {
            for i in 0..r.w {
                let k = (j * r.w + i) as usize;
                let p = ((r.y0 + j) * w + r.x0 + i) as usize;
                image.pixels[p] = r.rgb[k].to_array();
                depth[p] = r.depth[k];
                transmittance[p] = r.transmittance[k];
                albedo[3 * p..3 * p + 3].copy_from_slice(&r.albedo[k].to_array());
                normal[3 * p..3 * p + 3].copy_from_slice(&r.normal[k].to_array());
            }
        }
    }
    for a in &scene.output.aovs {
        let aov = match a {
            AovKind::Depth => Aov::new("depth", &["Z"], depth.clone()),
            AovKind::Transmittance => Aov::new("transmittance", &["T"], transmittance.clone()),
            AovKind::Albedo => Aov::new("albedo", &["R", "G", "B"], albedo.clone()),
            AovKind::Normal => Aov::new("normal", &["X", "Y", "Z"], normal.clone()),
        };
        image.add_aov(aov).expect("AOV sizes match the image");
    }
    let report = integrator.finish();
    let stats = RenderStats {
        seconds: start.elapsed().as_secs_f64(),
        cpu_seconds: cpu_start.zip(process_cpu_seconds()).map(|(a, b)| b - a),
        samples: results.iter().map(|r| r.samples).sum(),
        invalid_samples: invalid,
        threads,
        cache: report.cache,
        record_positions: report.record_positions,
        surface_record_positions: report.surface_record_positions,
        target: None,
    };
    (image, stats, report.next_frame)
}

/// Writes the image as EXR (with metadata) plus the PNGs the scene asks for
/// ([`crate::scene::OutputSettings::files`]), all or none ([`crate::film::OutputBatch`]);
/// returns the paths written. With `denoised` (`denoise = true`), the EXR and the PNGs
/// show the denoised image, and `image` is written as `<stem>_noisy.exr`; both EXRs
/// carry the denoising's metadata (bias, times).
pub fn write_outputs(
    scene: &Scene,
    image: &Image,
    stats: &RenderStats,
    denoised: Option<&crate::denoise::Denoised>,
) -> Result<Vec<std::path::PathBuf>, crate::film::FilmError> {
    let out = &scene.output;
    let cam = &scene.camera;
    let s = &scene.settings;
    let meta = vec![
        (
            "software".to_string(),
            format!("fumee {}", env!("CARGO_PKG_VERSION")),
        ),
        (
            "fumee.method".to_string(),
            format!("{:?}", s.method).to_lowercase(),
        ),
        ("fumee.spp".to_string(), s.spp.to_string()),
        ("fumee.seed".to_string(), s.seed.to_string()),
        (
            "fumee.render_seconds".to_string(),
            format!("{:.3}", stats.seconds),
        ),
        (
            "fumee.camera".to_string(),
            format!(
                "position {:?} look_at {:?} up {:?} vfov {:.4} deg {}x{} filter {:?}",
                cam.position.to_array(),
                cam.look_at.to_array(),
                cam.up.to_array(),
                cam.fov.to_degrees(),
                cam.width,
                cam.height,
                cam.filter
            ),
        ),
        (
            "fumee.bounces".to_string(),
            format!(
                "max {} volume {} surface {}",
                s.max_bounces, s.volume_bounces, s.surface_bounces
            ),
        ),
        (
            "fumee.step_voxels".to_string(),
            format!("camera {} shadow {}", s.step_voxels, s.shadow_step_voxels),
        ),
        (
            "fumee.voxel_centre".to_string(),
            scene
                .media
                .iter()
                .map(|m| format!("{}={:?}", m.name, m.density.voxel_centre()))
                .collect::<Vec<_>>()
                .join("; "),
        ),
        (
            "fumee.sigma_t_scale".to_string(),
            scene
                .media
                .iter()
                .map(|m| format!("{}={:?} 1/m", m.name, m.sigma_t_scale.to_array()))
                .collect::<Vec<_>>()
                .join("; "),
        ),
    ];
    let mut meta = meta;
    if !scene.notes.is_empty() {
        meta.push(("fumee.notes".to_string(), scene.notes.join("\n")));
    }
    if let Some(t) = &stats.target {
        meta.extend(t.metadata());
    }
    let noisy = image;
    let image = denoised.map_or(image, |d| &d.image);
    if let Some(d) = denoised {
        let name = out
            .noisy_exr()
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        meta.extend(d.metadata(&name));
    }
    if out.luminance {
        meta.push((
            "fumee.luminance".to_string(),
            "layer luminance.Y: 683 lm/W x (0.2126 R + 0.7152 G + 0.0722 B) of the radiance, cd/m2"
                .to_string(),
        ));
    }
    // The visibility layer rides in the render's EXR; its PNG and the slice beside it.
    let vis_layer = match &scene.visibility {
        Some(v) if out.visibility_map => Some(crate::visibility::visibility_layer(scene, v)),
        _ => None,
    };
    let with_layer;
    let image = match &vis_layer {
        Some(layer) => {
            let mut im = image.clone();
            im.add_aov(layer.clone())?;
            meta.push((
                "fumee.visibility".to_string(),
                "visibility.K: mean extinction coefficient (1/m) along the pixel-centre ray to the first surface, else to the exit of the last medium's box; visibility.S_emitting = 8/K, visibility.S_reflecting = 3/K (m, Jin), capped; visibility.tau, visibility.length (m)".to_string(),
            ));
            with_layer = im;
            &with_layer
        }
        None => image,
    };
    let mut slice_bytes = None;
    let mut batch = crate::film::OutputBatch::new();
    for (kind, path) in out.files(s) {
        use crate::scene::OutputKind;
        let bytes = match kind {
            OutputKind::Exr => crate::film::encode_exr(
                &path,
                with_luminance(image, out.luminance)?.as_ref(),
                &meta,
            )?,
            OutputKind::Noisy => crate::film::encode_exr(
                &path,
                with_luminance(noisy, out.luminance)?.as_ref(),
                &meta,
            )?,
            OutputKind::VisibilityPng => {
                let v = scene.visibility.as_ref().expect("visibility settings");
                let layer = vis_layer.as_ref().expect("visibility layer");
                let fc = crate::visibility::visibility_png(layer, image.width, image.height, v)?;
                crate::film::encode_png8(&path, &fc)?
            }
            OutputKind::SliceExr => {
                let v = scene.visibility.as_ref().expect("visibility settings");
                let png = out.beside("_slice.png");
                let (exr, png) = crate::visibility::encode_slice(scene, v, &path, &png)?;
                slice_bytes = Some(png);
                exr
            }
            OutputKind::SlicePng => slice_bytes.take().expect("slice encoded with its EXR"),
            OutputKind::Legibility => {
                let l = crate::visibility::legibility::measure(scene, image).map_err(|m| {
                    crate::film::FilmError::Invalid(format!("{}: {m}", path.display()))
                })?;
                eprintln!("{}", l.summary());
                let mut text = serde_json::to_string_pretty(&l).expect("legibility serialises");
                text.push('\n');
                text.into_bytes()
            }
            OutputKind::Png => {
                crate::film::encode_png8(&path, &crate::film::tonemap_srgb8(image, out.exposure))?
            }
            OutputKind::Records => {
                let img = record_image(scene, image, &stats.record_positions);
                crate::film::encode_png8(&path, &img)?
            }
            OutputKind::SurfaceRecords => {
                let img = record_image(scene, image, &stats.surface_record_positions);
                crate::film::encode_png8(&path, &img)?
            }
            OutputKind::FalseColour => {
                let fc = crate::film::false_colour_luminance(image, None, None)?;
                crate::film::encode_png8(&path, &fc)?
            }
            OutputKind::Luminance => {
                let l = luminance_cd_m2(image);
                let fc = crate::film::false_colour_log(
                    &l,
                    image.width,
                    image.height,
                    None,
                    None,
                    Some("cd/m²"),
                )?;
                crate::film::encode_png8(&path, &fc)?
            }
        };
        batch.add(path, bytes);
    }
    batch.commit()
}

/// `img`, with the layer [`LUMINANCE_LAYER`] of its luminance in cd/m² when `on`.
fn with_luminance(
    img: &Image,
    on: bool,
) -> Result<std::borrow::Cow<'_, Image>, crate::film::FilmError> {
    if !on {
        return Ok(std::borrow::Cow::Borrowed(img));
    }
    let mut copy = img.clone();
    copy.add_aov(Aov::new(LUMINANCE_LAYER, &["Y"], luminance_cd_m2(img)))?;
    Ok(std::borrow::Cow::Owned(copy))
}

/// Name of the EXR layer of luminance in cd/m² (channel `Y`).
pub const LUMINANCE_LAYER: &str = "luminance";

/// Per-pixel luminance in cd/m² of an image of radiance W/(m²·sr):
/// `683 · (0.2126 R + 0.7152 G + 0.0722 B)` ([`crate::photometry::photometric`]).
pub fn luminance_cd_m2(image: &Image) -> Vec<f32> {
    image
        .pixels
        .iter()
        .map(|p| crate::photometry::photometric(Vec3::from_array(*p)))
        .collect()
}

/// The thesis' diagnostic picture: the render in grey, darkened, with each record's
/// projected position marked in white.
pub fn record_image(scene: &Scene, image: &Image, positions: &[Vec3]) -> crate::film::Image8 {
    let mut img = crate::film::tonemap_srgb8(image, scene.output.exposure);
    for p in img.pixels.iter_mut() {
        let g = ((p[0] as u32 + p[1] as u32 + p[2] as u32) / 6) as u8;
        *p = [g, g, g];
    }
    for &x in positions {
        if let Some((px, py)) = scene.camera.project(x)
            && (px as usize) < img.width
            && (py as usize) < img.height
        {
            img.set(px as usize, py as usize, [255, 255, 255]);
        }
    }
    img
}
