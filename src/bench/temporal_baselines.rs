//! What `fumee bench temporal` measures its sequences against: a converged reference
//! sequence (fumee's path tracer, cached on disk), Cycles 5.0 with and without its OIDN
//! denoiser on the same frames, and the table of per-frame error and flicker of every
//! run ([`print_table`]).
//!
//! - [`reference_halves`] / [`reference_frames`]: each frame path traced as two
//!   independent halves A and B of `spp / 2` samples (as the sweep's
//!   [`crate::sweep::path_reference_halves`]); the reference is (A + B)/2 and its own relative RMSE is
//!   `relrmse(A, B)/2`. With a cache folder, each half is an EXR named by a hash of what
//!   determines it ([`frame_key`]) and reused by later runs.
//! - [`cycles_frames`]: each frame written as a scene file ([`frame_scene_toml`]),
//!   converted by [`crate::cycles::generate`] and rendered by the bpy module's Cycles.
//! - [`sequence_figures`]: per-frame relative RMSE over the smoke pixels (the suite's
//!   per-pixel metric, the reference's noise removed in quadrature), its mean and max,
//!   the relative bias of the mean, and the flicker (`fumee flicker`'s metric) over the
//!   whole image and over the smoke pixels, with the reference's own flicker as floor.

use super::BenchError;
use super::suite::{quadrature, smoke_bias, smoke_mask};
use crate::film::{Image, compare, read_exr, write_exr};
use crate::scene::{Method, PixelFilter, Scene};
use crate::sequence::flicker::flicker;
use crate::sweep::{RenderContext, average};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `--reference-spp` without a value. Measured at 96×72 on the first two Mantaflow corridor
/// steps (σ_t = 10 per unit density), as `relrmse(A, B)/2` of two independent halves over
/// the smoke pixels: 4.20 % at 512 spp, 1.51 % at 4096 spp (the ratio 2.78 is √8 = 2.83 to
/// the estimate's own noise: the error falls as 1/√spp). A reference whose noise is well
/// below 1 % per pixel, ≈ 0.5 %, so needs ≈ 37 000 spp; 32768 gives ≈ 0.53 %.
pub const DEFAULT_REFERENCE_SPP: u32 = 32768;

/// Seed of every Cycles frame (fumee's frames of the bench use seed 1 too: a renderer's
/// animation left at its defaults reuses one seed).
pub const CYCLES_SEED: u64 = 1;

/// Options of the baselines (flattened into `fumee bench temporal`).
#[derive(Clone, Debug, clap::Args)]
pub struct BaselineOptions {
    /// Converged reference: fumee's path tracer at N spp per frame (two independent
    /// halves of N/2; without N, 32768: ≈ 0.5 % own noise at 96x72); 0 or absent = no
    /// reference (no errors, no flicker floor).
    #[arg(long, value_name = "N", num_args = 0..=1, default_value_t = 0, default_missing_value = "32768")]
    pub reference_spp: u32,
    /// Keep the reference frames in DIR (EXR, named by a hash of scene, camera, step
    /// file, spp and seed) and reuse them on later runs.
    #[arg(long, value_name = "DIR")]
    pub reference_dir: Option<PathBuf>,
    /// Cycles 5.0 (bpy) on the same frames at these samples per pixel, each without and
    /// with OpenImageDenoise, e.g. 4,16,64 (default: none).
    #[arg(long, value_name = "N,N,...", value_delimiter = ',')]
    pub cycles_samples: Vec<u32>,
    /// Measure the sequence table (reference, Cycles, errors, flicker, seconds) on the
    /// first N frames only, e.g. the frames whose reference exists in a longer
    /// sequence's run (default: all frames).
    #[arg(long, value_name = "N")]
    pub table_frames: Option<usize>,
}

/// One rendering of the sequence for [`print_table`].
#[derive(Clone, Debug)]
pub struct SequenceRun {
    pub name: String,
    pub frames: Vec<Image>,
    /// Seconds per frame (the render; for Cycles its own render time).
    pub seconds: Vec<f64>,
    /// Seconds per frame of the whole child process, when the run has one (Cycles).
    pub wall_seconds: Option<Vec<f64>>,
}

impl SequenceRun {
    pub fn new(name: impl Into<String>, frames: Vec<Image>, seconds: Vec<f64>) -> Self {
        Self {
            name: name.into(),
            frames,
            seconds,
            wall_seconds: None,
        }
    }
}

/// The reference sequence and what is measured against it.
#[derive(Clone, Debug)]
pub struct SequenceReference {
    /// (A + B)/2 per frame.
    pub frames: Vec<Image>,
    /// The halves A and B per frame.
    pub halves: Vec<(Image, Image)>,
    /// The no-smoke background per frame (the scene without its volumes).
    pub backgrounds: Vec<Image>,
    pub spp: u32,
    /// Seconds spent rendering (0 for frames read from the cache).
    pub seconds: f64,
}

impl SequenceReference {
    /// The smoke pixels of the sequence: those that are smoke ([`smoke_mask`]: the
    /// reference differs from the no-smoke background by more than 2 %) in every frame.
    pub fn smoke(&self) -> Vec<bool> {
        let mut m = vec![true; self.frames[0].pixels.len()];
        for (r, b) in self.frames.iter().zip(&self.backgrounds) {
            for (a, s) in m.iter_mut().zip(smoke_mask(r, b)) {
                *a &= s;
            }
        }
        m
    }

    /// The reference's own relative RMSE per frame over `mask`: `relrmse_mask(A, B)/2`.
    pub fn noise(&self, mask: &[bool]) -> Result<Vec<f64>, String> {
        self.halves
            .iter()
            .map(|(a, b)| {
                compare(a, b, Some(mask))
                    .map(|m| m.relative_rmse / 2.0)
                    .map_err(|e| e.to_string())
            })
            .collect()
    }
}

/// FNV-1a offset basis.
const FNV_BASIS: u64 = 0xcbf2_9ce4_8422_2325;

/// Bumped when what the cache keys cover changes.
const CACHE_FORMAT: &str = "fumee temporal reference 1";

/// The key of a cached frame: FNV-1a 64 of [`CACHE_FORMAT`], fumee's version, `kind`,
/// the bytes of every file the scene was built from (scene file, VDB step, glTF…), the
/// camera (position, look-at, up, fov, size, filter), the lights, each medium's σ_t and
/// σ_s per unit density and anisotropy, and the render settings as the reference renders
/// them (method path, `spp`, `seed`; the worker count and the cached method's settings
/// left out: they do not change a path-traced image). Err names an unreadable input.
pub fn frame_key(scene: &Scene, kind: &str, spp: u32, seed: u64) -> Result<u64, BenchError> {
    let fnv = super::scale::fnv;
    let mut h = fnv(CACHE_FORMAT.as_bytes(), FNV_BASIS);
    h = fnv(env!("CARGO_PKG_VERSION").as_bytes(), h);
    h = fnv(kind.as_bytes(), h);
    for f in &scene.inputs {
        let bytes = std::fs::read(f).map_err(|e| {
            BenchError::Input(format!(
                "{}: cannot read an input of the frame: {e}",
                f.display()
            ))
        })?;
        h = fnv(&(bytes.len() as u64).to_le_bytes(), h);
        h = fnv(&bytes, h);
    }
    let c = &scene.camera;
    let camera = format!(
        "{:?} {:?} {:?} {:?} {} {} {:?}",
        c.position.to_array(),
        c.look_at.to_array(),
        c.up.to_array(),
        c.fov,
        c.width,
        c.height,
        c.filter
    );
    h = fnv(camera.as_bytes(), h);
    h = fnv(format!("{:?}", scene.lights.lights).as_bytes(), h);
    for m in &scene.media {
        let s = format!(
            "{:?} {:?} {:?} {}",
            m.sigma_t_scale.to_array(),
            m.sigma_s_scale.to_array(),
            m.g,
            m.emission.is_some()
        );
        h = fnv(s.as_bytes(), h);
    }
    let mut settings = scene.settings.clone();
    reference_settings(&mut settings);
    settings.method = Method::Path;
    settings.spp = spp;
    settings.seed = seed;
    let mut v = serde_json::to_value(&settings).expect("render settings serialise");
    if let Some(o) = v.as_object_mut() {
        o.remove("threads");
        o.remove("cache");
    }
    h = fnv(v.to_string().as_bytes(), h);
    Ok(h)
}

/// What the reference changes in a frame's settings besides method, spp and seed: no
/// denoiser, no error target, no automatic method.
fn reference_settings(s: &mut crate::scene::RenderSettings) {
    s.denoise = false;
    s.target_error = None;
    s.auto_method = false;
}

/// Seeds of the sweep's reference halves ([`crate::sweep::path_reference_halves`]).
const HALF_SEEDS: [u64; 2] = [1_000_003, 2_000_029];

/// One half of a reference: the path tracer at `spp` with `seed`, rendered as the sweep's
/// reference halves are ([`RenderContext::render_fumee`]); the image and its seconds.
fn render_half(scene: &mut Scene, spp: u32, seed: u64) -> Result<(Image, f64), String> {
    let mut ctx = RenderContext {
        scene,
        scene_path: PathBuf::new(),
        work_dir: PathBuf::new(),
        resolution_overridden: false,
    };
    ctx.render_fumee(Method::Path, spp, seed, reference_settings)
        .map(|r| (r.image, r.seconds))
        .map_err(|e| e.to_string())
}

/// Seed of the no-smoke background.
const BACKGROUND_SEED: u64 = 3_000_017;

/// The stem of a frame's cache files: its scene file's stem.
fn stem(scene: &Scene) -> String {
    scene
        .inputs
        .first()
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "frame".into())
}

/// A cached image of `scene` at `path`, when it reads and has the camera's size (a
/// file that does not is reported and rendered again).
fn cached(path: &Path, scene: &Scene) -> Option<Image> {
    if !path.is_file() {
        return None;
    }
    match read_exr(path) {
        Ok(img) if img.size() == (scene.camera.width as usize, scene.camera.height as usize) => {
            Some(img)
        }
        Ok(img) => {
            eprintln!(
                "warning: {}: {}x{} instead of {}x{}: rendering it again",
                path.display(),
                img.width,
                img.height,
                scene.camera.width,
                scene.camera.height
            );
            None
        }
        Err(e) => {
            eprintln!("warning: {e}: rendering it again");
            None
        }
    }
}

/// Writes a rendered reference image into the cache (atomically: [`write_exr`]).
fn store(path: &Path, img: &Image, scene: &Scene, spp: u32, seed: u64) -> Result<(), BenchError> {
    let meta = vec![
        (
            "source".to_string(),
            scene
                .inputs
                .first()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
        ),
        ("spp".to_string(), spp.to_string()),
        ("seed".to_string(), seed.to_string()),
        ("method".to_string(), "path".to_string()),
    ];
    write_exr(path, img, &meta).map_err(|e| BenchError::Input(e.to_string()))
}

/// The two path-traced halves A and B (`spp / 2` samples each, seeds 1000003 and
/// 2000029) of every frame, and the frames' no-smoke backgrounds (the volumes left out,
/// `max(16, spp/4)` spp). With `cache_dir`, every image is first looked up there under
/// `STEM_KIND_KEY.exr` ([`frame_key`]) and every one rendered is stored there (not for
/// a frame whose input files are no longer on disk: it has no key). Progress
/// (one line per frame) goes to stderr. The scenes' settings and media are restored.
pub fn reference_halves(
    scenes: &mut [Scene],
    spp: u32,
    cache_dir: Option<&Path>,
) -> Result<SequenceReference, BenchError> {
    if spp < 2 {
        return Err(BenchError::Input(format!(
            "--reference-spp must be at least 2 (two halves; got {spp})"
        )));
    }
    if let Some(d) = cache_dir {
        std::fs::create_dir_all(d).map_err(|e| {
            BenchError::Input(format!("{}: cannot create the folder: {e}", d.display()))
        })?;
    }
    let half = spp / 2;
    let bg_spp = (spp / 4).max(16);
    let n = scenes.len();
    let (mut halves, mut backgrounds) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut seconds = 0.0;
    let t_all = Instant::now();
    for (k, scene) in scenes.iter_mut().enumerate() {
        let t = Instant::now();
        let name = stem(scene);
        // A frame whose input files are gone (a scene written to a temporary folder and
        // removed once loaded) has no key: it is rendered and not cached.
        let uncacheable = cache_dir.is_some() && scene.inputs.iter().any(|f| !f.is_file());
        if uncacheable && k == 0 {
            eprintln!(
                "warning: the frames' input files are not all on disk (e.g. {}): the reference is rendered but not cached",
                scene
                    .inputs
                    .iter()
                    .find(|f| !f.is_file())
                    .map_or(String::new(), |f| f.display().to_string())
            );
        }
        let path_of = |kind: &str, spp: u32, seed: u64, scene: &Scene| -> Result<_, BenchError> {
            Ok(match cache_dir {
                Some(d) if !uncacheable => Some(d.join(format!(
                    "{name}_{kind}_{:016x}.exr",
                    frame_key(scene, kind, spp, seed)?
                ))),
                _ => None,
            })
        };
        let pa = path_of("a", half, HALF_SEEDS[0], scene)?;
        let pb = path_of("b", half, HALF_SEEDS[1], scene)?;
        let pg = path_of("background", bg_spp, BACKGROUND_SEED, scene)?;
        let hit = |p: &Option<PathBuf>, s: &Scene| p.as_deref().and_then(|p| cached(p, s));
        let (ca, cb, cg) = (hit(&pa, scene), hit(&pb, scene), hit(&pg, scene));
        let mut rendered = Vec::new();
        let mut halves_of_frame = Vec::with_capacity(2);
        for (i, (c, p)) in [(ca, &pa), (cb, &pb)].into_iter().enumerate() {
            let img = match c {
                Some(img) => img,
                None => {
                    let (img, s) = render_half(scene, half, HALF_SEEDS[i]).map_err(|e| {
                        BenchError::Input(format!("reference frame {}: {e}", k + 1))
                    })?;
                    seconds += s;
                    if let Some(p) = p {
                        store(p, &img, scene, half, HALF_SEEDS[i])?;
                    }
                    rendered.push(["half A", "half B"][i]);
                    img
                }
            };
            halves_of_frame.push(img);
        }
        let b = halves_of_frame.pop().expect("two halves");
        let a = halves_of_frame.pop().expect("two halves");
        let bg = match cg {
            Some(g) => g,
            None => {
                let media = std::mem::take(&mut scene.media);
                let saved = scene.settings.clone();
                reference_settings(&mut scene.settings);
                scene.settings.method = Method::Path;
                scene.settings.spp = bg_spp;
                scene.settings.seed = BACKGROUND_SEED;
                let (g, stats) = crate::integrator::render(scene, false);
                scene.settings = saved;
                scene.media = media;
                seconds += stats.seconds;
                if let Some(p) = &pg {
                    store(p, &g, scene, bg_spp, BACKGROUND_SEED)?;
                }
                rendered.push("background");
                g
            }
        };
        eprintln!(
            "reference {spp} spp: frame {}/{n} {} in {:.1} s ({:.0} s so far)",
            k + 1,
            if rendered.is_empty() {
                "read from the cache".to_string()
            } else {
                format!("rendered ({})", rendered.join(", "))
            },
            t.elapsed().as_secs_f64(),
            t_all.elapsed().as_secs_f64()
        );
        halves.push((a, b));
        backgrounds.push(bg);
    }
    Ok(SequenceReference {
        frames: halves.iter().map(|(a, b)| average(a, b)).collect(),
        halves,
        backgrounds,
        spp: 2 * half,
        seconds,
    })
}

/// The converged reference frames: (A + B)/2 of [`reference_halves`] (which see).
pub fn reference_frames(
    scenes: &mut [Scene],
    spp: u32,
    cache_dir: Option<&Path>,
) -> Result<Vec<Image>, BenchError> {
    Ok(reference_halves(scenes, spp, cache_dir)?.frames)
}

fn toml_vec(v: glam::Vec3) -> toml::Value {
    toml::Value::Array(
        v.to_array()
            .iter()
            .map(|&x| toml::Value::Float(x as f64))
            .collect(),
    )
}

fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p)
        .or_else(|_| std::path::absolute(p))
        .unwrap_or_else(|_| p.to_path_buf())
}

/// The scene file of one frame: its source (`scene.inputs[0]`) with `[camera]` replaced
/// by the frame's camera (position, look-at, up, fov, resolution, pixel filter) and the
/// volumes' and surfaces' files made absolute; a bare `.vdb` source becomes one
/// `[[volume]]` of that file with the medium's σ_t per unit density as `density_scale`,
/// σ_s/σ_t as `albedo` and its anisotropy (grey media only), and the default lights.
/// The text is checked by building it back ([`check_frame_scene`]).
pub fn frame_scene_toml(scene: &Scene) -> Result<String, BenchError> {
    let source = scene
        .inputs
        .first()
        .ok_or_else(|| BenchError::Input("the frame's scene has no source file".into()))?;
    let is_vdb = source
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("vdb"));
    let mut table = if is_vdb {
        let [m] = scene.media.as_slice() else {
            return Err(BenchError::Input(format!(
                "{}: a bare .vdb frame with {} media",
                source.display(),
                scene.media.len()
            )));
        };
        let (t, s) = (m.sigma_t_scale, m.sigma_s_scale);
        if t.x != t.y || t.x != t.z || s.x != s.y || s.x != s.z || t.x <= 0.0 {
            return Err(BenchError::Input(format!(
                "{}: coloured or empty smoke (σ_t {t}, σ_s {s} per unit density): only grey smoke from a bare .vdb is written as a scene file",
                source.display()
            )));
        }
        let mut v = toml::Table::new();
        v.insert(
            "file".into(),
            toml::Value::String(absolute(source).to_string_lossy().into_owned()),
        );
        v.insert("density_scale".into(), toml::Value::Float(t.x as f64));
        v.insert("albedo".into(), toml::Value::Float((s.x / t.x) as f64));
        v.insert("anisotropy".into(), toml::Value::Float(m.g as f64));
        let mut t = toml::Table::new();
        t.insert(
            "volume".into(),
            toml::Value::Array(vec![toml::Value::Table(v)]),
        );
        t
    } else {
        let text = std::fs::read_to_string(source).map_err(|e| {
            BenchError::Input(format!(
                "{}: cannot read the frame's scene file ({e}); Cycles renders a frame from its scene file, so the frames must be built from files still on disk (not --room, whose scenes are written to a temporary folder)",
                source.display()
            ))
        })?;
        let mut t: toml::Table = toml::from_str(&text)
            .map_err(|e| BenchError::Input(format!("{}: {e}", source.display())))?;
        let dir = source.parent().unwrap_or(Path::new("."));
        for key in ["volume", "surface"] {
            if let Some(toml::Value::Array(items)) = t.get_mut(key) {
                for it in items {
                    if let Some(toml::Value::String(f)) = it.get_mut("file") {
                        let p = Path::new(f.as_str());
                        if p.is_relative() {
                            *f = absolute(&dir.join(p)).to_string_lossy().into_owned();
                        }
                    }
                }
            }
        }
        t
    };
    let c = &scene.camera;
    let mut cam = toml::Table::new();
    cam.insert("position".into(), toml_vec(c.position));
    cam.insert("look_at".into(), toml_vec(c.look_at));
    cam.insert("up".into(), toml_vec(c.up));
    cam.insert("fov".into(), toml::Value::Float(c.fov.to_degrees() as f64));
    cam.insert(
        "resolution".into(),
        toml::Value::Array(vec![
            toml::Value::Integer(c.width as i64),
            toml::Value::Integer(c.height as i64),
        ]),
    );
    cam.insert(
        "pixel_filter".into(),
        toml::Value::String(
            match c.filter {
                PixelFilter::Box => "box",
                PixelFilter::Point => "point",
            }
            .into(),
        ),
    );
    table.insert("camera".into(), toml::Value::Table(cam));
    toml::to_string(&table).map_err(|e| BenchError::Input(format!("{}: {e}", source.display())))
}

/// Checks that the scene file at `path` builds the frame `scene`: the same camera (to
/// 1e-5 relative: the fov passes through degrees), the same lights, the same media (σ_t,
/// σ_s per unit density to 1e-5 relative, anisotropy) and as many surfaces.
pub fn check_frame_scene(path: &Path, scene: &Scene) -> Result<(), BenchError> {
    let back = Scene::load(path)?;
    let fail = |what: &str| {
        Err(BenchError::Input(format!(
            "{}: the frame's scene file builds a different {what} than the frame",
            path.display()
        )))
    };
    let close = |a: f32, b: f32| (a - b).abs() <= 1e-5 * a.abs().max(b.abs()).max(1e-3);
    let close3 = |a: glam::Vec3, b: glam::Vec3| (0..3).all(|i| close(a[i], b[i]));
    let (a, b) = (&back.camera, &scene.camera);
    if !(close3(a.position, b.position)
        && close3(a.look_at, b.look_at)
        && close3(a.up, b.up)
        && close(a.fov, b.fov)
        && (a.width, a.height, a.filter) == (b.width, b.height, b.filter))
    {
        return fail("camera");
    }
    if format!("{:?}", back.lights.lights) != format!("{:?}", scene.lights.lights) {
        return fail("set of lights");
    }
    if back.media.len() != scene.media.len()
        || back.media.iter().zip(&scene.media).any(|(a, b)| {
            !close3(a.sigma_t_scale, b.sigma_t_scale)
                || !close3(a.sigma_s_scale, b.sigma_s_scale)
                || a.g != b.g
        })
    {
        return fail("smoke");
    }
    if back.surfaces.len() != scene.surfaces.len() {
        return fail("set of surfaces");
    }
    Ok(())
}

/// A Cycles rendering of the sequence.
#[derive(Clone, Debug)]
pub struct CyclesFrames {
    pub frames: Vec<Image>,
    /// Cycles' own render time per frame (its `render_seconds`).
    pub render_seconds: Vec<f64>,
    /// The whole child process per frame (Python start-up, bpy import, scene build,
    /// render, EXR write).
    pub wall_seconds: Vec<f64>,
    /// The bpy module's Blender version.
    pub blender: String,
}

/// Every frame rendered by the bpy module's Cycles ([`crate::cycles::find_bpy_runner`])
/// at `samples` spp, seed [`CYCLES_SEED`], denoised with OpenImageDenoise when `denoise`
/// ([`crate::cycles::ScriptOptions::denoise`]): frame k's scene file
/// ([`frame_scene_toml`], checked by [`check_frame_scene`]), script and EXR go into
/// `workdir` and are removed once read. Err without bpy (the message says how to
/// install it), or naming the frame whose render failed.
pub fn cycles_frames(
    scenes: &[Scene],
    samples: u32,
    denoise: bool,
    workdir: &Path,
) -> Result<CyclesFrames, BenchError> {
    if samples == 0 {
        return Err(BenchError::Input(
            "--cycles-samples: each count must be at least 1".into(),
        ));
    }
    let bpy = crate::cycles::find_bpy_runner()
        .map_err(|e| BenchError::Input(format!("Cycles 5.0: {e}")))?;
    std::fs::create_dir_all(workdir).map_err(|e| {
        BenchError::Input(format!(
            "{}: cannot create the folder: {e}",
            workdir.display()
        ))
    })?;
    let runner = crate::cycles::Runner::Bpy(bpy.python.clone());
    let label = format!(
        "Cycles {} {samples} spp{}",
        bpy.version,
        if denoise { " + OIDN" } else { "" }
    );
    let mut out = CyclesFrames {
        frames: Vec::new(),
        render_seconds: Vec::new(),
        wall_seconds: Vec::new(),
        blender: bpy.version.clone(),
    };
    let n = scenes.len();
    for (k, scene) in scenes.iter().enumerate() {
        let frame_err = |e: String| BenchError::Input(format!("{label}: frame {}: {e}", k + 1));
        let stem = format!(
            "frame_{k:04}_{samples}{}",
            if denoise { "_oidn" } else { "" }
        );
        let scene_path = workdir.join(format!("{stem}.toml"));
        let script_path = workdir.join(format!("{stem}.py"));
        let exr = workdir.join(format!("{stem}.exr"));
        let text = frame_scene_toml(scene)?;
        write_text(&scene_path, &text)?;
        check_frame_scene(&scene_path, scene)?;
        let script = crate::cycles::generate(
            &scene_path,
            &crate::cycles::ScriptOptions {
                spp: Some(samples),
                seed: Some(CYCLES_SEED),
                output: Some(exr.clone()),
                denoise,
            },
        )
        .map_err(|e| frame_err(e.to_string()))?;
        write_text(&script_path, &script.text)?;
        let rep =
            crate::cycles::run(&script_path, &runner, &[]).map_err(|e| frame_err(e.to_string()))?;
        if let (Some(vc), Some(needed)) = (
            script.voxel_centre,
            rep.result["voxel_centre_needed"].as_str(),
        ) && crate::cycles::vc_name(vc) != needed
            && k == 0
        {
            eprintln!(
                "warning: {label}: Blender places voxel centres as voxel_centre = \"{needed}\", the scene uses \"{}\": its error includes a half-voxel offset",
                crate::cycles::vc_name(vc)
            );
        }
        let render = rep.result["render_seconds"]
            .as_f64()
            .ok_or_else(|| frame_err("the Cycles script reported no render_seconds".to_string()))?;
        let img = read_exr(&exr).map_err(|e| frame_err(e.to_string()))?;
        if img.size() != (scene.camera.width as usize, scene.camera.height as usize) {
            return Err(frame_err(format!(
                "{}: {}x{} instead of {}x{}",
                exr.display(),
                img.width,
                img.height,
                scene.camera.width,
                scene.camera.height
            )));
        }
        for p in [&exr, &script_path, &scene_path] {
            let _ = std::fs::remove_file(p);
        }
        eprintln!(
            "{label}: frame {}/{n}: render {render:.2} s, process {:.2} s",
            k + 1,
            rep.wall_seconds
        );
        out.frames.push(img);
        out.render_seconds.push(render);
        out.wall_seconds.push(rep.wall_seconds);
    }
    Ok(out)
}

fn write_text(path: &Path, text: &str) -> Result<(), BenchError> {
    crate::film::write_atomic(path, |w| {
        w.write_all(text.as_bytes())
            .map_err(|e| crate::film::FilmError::io(path, "write", e))
    })
    .map_err(|e| BenchError::Input(e.to_string()))
}

/// The figures of one sequence.
#[derive(Clone, Debug)]
pub struct SequenceFigures {
    /// Per frame: relative RMSE over the mask against the reference frame,
    /// `sqrt(max(0, e² − n²))` with `n` the reference's own noise (empty without a
    /// reference).
    pub errors: Vec<f64>,
    pub mean_error: f64,
    pub max_error: f64,
    /// Mean over frames of the relative bias of the mean over the mask ([`smoke_bias`]).
    pub bias: f64,
    /// Flicker (mean over frame pairs, a fraction) over the whole image and the mask.
    pub flicker_image: f64,
    pub flicker_mask: f64,
    /// The reference's own flicker over the whole image and over the mask (the floor).
    pub floor_image: Option<f64>,
    pub floor_mask: Option<f64>,
}

/// The figures of `frames` over the pixels `mask` (with a `reference` and its own noise
/// per frame `noise`, e.g. [`SequenceReference::noise`]): per frame
/// `e_k = sqrt(max(0, relrmse_mask(frame_k, ref_k)² − n_k²))` (the suite's per-pixel
/// metric restricted to the mask), their mean and max, the mean over frames of the
/// relative bias of the mean `Σ_mask (L_t − L_r) / Σ_mask L_r`, the flicker
/// ([`flicker`]) over the whole image and over the mask, and the reference's own.
/// Err when the sizes differ, the mask is empty or a pixel is non-finite.
pub fn sequence_figures(
    frames: &[Image],
    reference: Option<(&[Image], &[f64])>,
    mask: &[bool],
) -> Result<SequenceFigures, String> {
    if frames.len() < 2 {
        return Err(format!(
            "{} frame(s): the flicker needs at least 2",
            frames.len()
        ));
    }
    let whole = vec![true; frames[0].pixels.len()];
    let flicker_image = flicker(frames, &whole, "whole image")?.mean;
    let flicker_mask = flicker(frames, mask, "smoke pixels")?.mean;
    let (mut errors, mut bias) = (Vec::new(), 0.0);
    let (mut floor_image, mut floor_mask) = (None, None);
    if let Some((r, noise)) = reference {
        if r.len() != frames.len() || noise.len() != frames.len() {
            return Err(format!(
                "{} frames, {} reference frames, {} noise figures",
                frames.len(),
                r.len(),
                noise.len()
            ));
        }
        for ((f, rf), &n) in frames.iter().zip(r).zip(noise) {
            let m = compare(f, rf, Some(mask)).map_err(|e| e.to_string())?;
            errors.push(quadrature(m.relative_rmse, n));
            bias += smoke_bias(f, rf, mask);
        }
        bias /= frames.len() as f64;
        floor_image = Some(flicker(r, &whole, "whole image")?.mean);
        floor_mask = Some(flicker(r, mask, "smoke pixels")?.mean);
    }
    let (mean_error, max_error) = if errors.is_empty() {
        (f64::NAN, f64::NAN)
    } else {
        (
            errors.iter().sum::<f64>() / errors.len() as f64,
            errors.iter().cloned().fold(0.0, f64::max),
        )
    };
    Ok(SequenceFigures {
        errors,
        mean_error,
        max_error,
        bias: if reference.is_some() { bias } else { f64::NAN },
        flicker_image,
        flicker_mask,
        floor_image,
        floor_mask,
    })
}

fn pct(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else if x.abs() >= 0.1 {
        format!("{:.1} %", 100.0 * x)
    } else {
        format!("{:.2} %", 100.0 * x)
    }
}

fn ratio(a: f64, b: Option<f64>) -> String {
    match b {
        Some(b) if b > 0.0 => format!("{:.2}", a / b),
        _ => "—".into(),
    }
}

/// Prints the table of `runs` (a Markdown table): per run the total seconds (and the
/// child processes' when it has them), the mean and max per-frame error, the bias, the
/// flicker over the whole image and over the `mask` pixels, and those flickers over the
/// reference's; then the reference itself (its spp, seconds, own noise and flicker).
/// `reference` is the reference frames with their own noise per frame over `mask`.
pub fn print_table(
    runs: &[SequenceRun],
    reference: Option<(&[Image], &[f64])>,
    mask: &[bool],
    reference_line: &str,
) {
    let n_mask = mask.iter().filter(|&&m| m).count();
    let frames = runs.first().map_or(0, |r| r.frames.len());
    if reference.is_some() {
        crate::outln!(
            "\n  sequence figures: {frames} frames; error = relative RMSE per frame over the {n_mask} smoke pixels (smoke in every frame) against the reference, its own noise removed in quadrature; bias = relative bias of the mean over them; flicker = `fumee flicker`'s mean frame-to-frame relative difference\n"
        );
    } else {
        crate::outln!(
            "\n  sequence figures: {frames} frames, no reference (--reference-spp 0): flicker only, `fumee flicker`'s mean frame-to-frame relative difference over the whole image and over the {n_mask} pixels with transmittance < 0.9 in every frame\n"
        );
    }
    crate::outln!(
        "| run | total s | processes s | mean error | max error | bias | flicker, image | flicker, smoke | ÷ reference, image | ÷ reference, smoke |"
    );
    crate::outln!("|---|---|---|---|---|---|---|---|---|---|");
    let row = |name: &str, seconds: String, wall: String, f: &SequenceFigures| {
        crate::outln!(
            "| {name} | {seconds} | {wall} | {} | {} | {} | {} | {} | {} | {} |",
            pct(f.mean_error),
            pct(f.max_error),
            if f.bias.is_nan() {
                "—".into()
            } else {
                format!("{:+.2} %", 100.0 * f.bias)
            },
            pct(f.flicker_image),
            pct(f.flicker_mask),
            ratio(f.flicker_image, f.floor_image),
            ratio(f.flicker_mask, f.floor_mask),
        );
    };
    for r in runs {
        match sequence_figures(&r.frames, reference, mask) {
            Ok(f) => row(
                &r.name,
                format!("{:.2}", r.seconds.iter().sum::<f64>()),
                r.wall_seconds
                    .as_ref()
                    .map_or("—".into(), |w| format!("{:.2}", w.iter().sum::<f64>())),
                &f,
            ),
            Err(e) => crate::outln!("| {} | cannot be measured: {e} |", r.name),
        }
    }
    if let Some((frames, noise)) = reference {
        let zero = vec![0.0; noise.len()];
        match sequence_figures(frames, Some((frames, &zero)), mask) {
            Ok(f) => {
                let mean = noise.iter().sum::<f64>() / noise.len().max(1) as f64;
                let max = noise.iter().cloned().fold(0.0, f64::max);
                crate::outln!(
                    "| {reference_line} (own noise: mean {}, max {}) | | | — | — | — | {} | {} | 1 | 1 |",
                    pct(mean),
                    pct(max),
                    pct(f.flicker_image),
                    pct(f.flicker_mask)
                );
            }
            Err(e) => crate::outln!("| reference | cannot be measured: {e} |"),
        }
    }
}

/// The baselines of `fumee bench temporal` after its own runs: the reference (when
/// `opts.reference_spp > 0`), Cycles at each of `opts.cycles_samples` without and with
/// OIDN (left out with the reason when bpy is absent or a render fails), then
/// [`print_table`] of `runs` and those. The smoke pixels are the reference's
/// ([`SequenceReference::smoke`]); without a reference, those whose transmittance AOV is
/// below 0.9 in every frame of the first run. With `opts.table_frames = Some(n)`, all of
/// it over the first `n` frames of `scenes` and `runs`.
pub fn run(
    opts: &BaselineOptions,
    scenes: &mut [Scene],
    mut runs: Vec<SequenceRun>,
) -> Result<(), BenchError> {
    if let Some(n) = opts.table_frames {
        if n < 2 || n > scenes.len() {
            return Err(BenchError::Input(format!(
                "--table-frames must be between 2 and the sequence's {} frames (got {n})",
                scenes.len()
            )));
        }
        for r in &mut runs {
            r.frames.truncate(n);
            r.seconds.truncate(n);
            if let Some(w) = &mut r.wall_seconds {
                w.truncate(n);
            }
        }
    }
    let n = opts.table_frames.unwrap_or(scenes.len()).min(scenes.len());
    let scenes = &mut scenes[..n];
    if opts.cycles_samples.contains(&0) {
        return Err(BenchError::Input(
            "--cycles-samples: each count must be at least 1".into(),
        ));
    }
    if opts.reference_spp == 1 {
        return Err(BenchError::Input(
            "--reference-spp must be 0 (no reference) or at least 2 (two halves)".into(),
        ));
    }
    let reference = if opts.reference_spp > 0 {
        Some(reference_halves(
            scenes,
            opts.reference_spp,
            opts.reference_dir.as_deref(),
        )?)
    } else {
        None
    };
    if !opts.cycles_samples.is_empty() {
        match crate::cycles::find_bpy_runner() {
            Err(why) => eprintln!("Cycles 5.0 left out: {why}"),
            Ok(bpy) => {
                let work = std::env::temp_dir()
                    .join(format!("fumee-temporal-cycles-{}", std::process::id()));
                eprintln!(
                    "Cycles {} ({}): {} frames at {:?} spp, without and with OIDN",
                    bpy.version,
                    bpy.python.display(),
                    scenes.len(),
                    opts.cycles_samples
                );
                for &n in &opts.cycles_samples {
                    for denoise in [false, true] {
                        match cycles_frames(scenes, n, denoise, &work) {
                            Ok(c) => runs.push(SequenceRun {
                                name: format!(
                                    "Cycles {} {n} spp{}",
                                    c.blender,
                                    if denoise { " + OIDN" } else { "" }
                                ),
                                frames: c.frames,
                                seconds: c.render_seconds,
                                wall_seconds: Some(c.wall_seconds),
                            }),
                            Err(e) => eprintln!("left out: {e}"),
                        }
                    }
                }
                let _ = std::fs::remove_dir_all(&work);
            }
        }
    }
    let Some(first) = runs.first() else {
        return Ok(());
    };
    let (mask, noise) = match &reference {
        Some(r) => {
            let m = r.smoke();
            let noise = r.noise(&m).unwrap_or_else(|e| {
                eprintln!("warning: the reference's own noise cannot be measured ({e}): no errors against it");
                Vec::new()
            });
            (m, noise)
        }
        None => {
            let n = first.frames[0].pixels.len();
            let m = (0..n)
                .map(|p| {
                    first.frames.iter().all(|f| {
                        f.aov("transmittance")
                            .is_some_and(|t| t.data.get(p).is_some_and(|&v| v < 0.9))
                    })
                })
                .collect();
            (m, Vec::new())
        }
    };
    let line = reference.as_ref().map(|r| {
        format!(
            "reference: path tracer {} spp ({:.0} s rendered this run)",
            r.spp, r.seconds
        )
    });
    print_table(
        &runs,
        reference
            .as_ref()
            .filter(|_| noise.len() == runs[0].frames.len())
            .map(|r| (r.frames.as_slice(), noise.as_slice())),
        &mask,
        line.as_deref().unwrap_or(""),
    );
    Ok(())
}
