//! `fumee bench`: benchmarks that print figures.
//!
//! - [`load`]: time to load every grid of every file with fumee against OpenVDB's
//!   own read of the same files (`vdb_print -l`, which reads every tree), measured
//!   in the same run; memory of each grid against its sparse content; peak RSS.
//! - [`render`]: path-tracer throughput and time to a relative RMSE against a
//!   high-spp reference rendered in the same run (with a 1/√spp fit); the
//!   single-scattering preview against OpenVDB's `vdb_render` on the same grid,
//!   view and step.
//! - [`surface`]: the surface cache (ARIC, MDIC, HMDIC) against the path tracer at equal
//!   error, the thesis' table 2.1 (`bench/surface.rs`).

mod surface;
pub use surface::{SurfaceBench, surface};

use crate::film::{Image, compare};
use crate::scene::{Light, Method, Scene};
use crate::sweep::methods::CACHED_SPP;
use crate::vdb::VdbFile;
use crate::volume::{self, NonFinitePolicy, VoxelCentre};
use glam::Vec3;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

mod temporal;
pub use temporal::{TemporalBench, temporal};

/// Why a benchmark cannot run (bad input: exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{0}")]
    Input(String),
}

impl From<volume::LoadError> for BenchError {
    fn from(e: volume::LoadError) -> Self {
        BenchError::Input(e.to_string())
    }
}

impl From<crate::scene::SceneError> for BenchError {
    fn from(e: crate::scene::SceneError) -> Self {
        BenchError::Input(e.to_string())
    }
}

/// Bytes of bookkeeping OpenVDB needs per leaf besides its values: the 512-bit
/// value mask (64 B) and the origin (12 B).
pub const BRICK_OVERHEAD: usize = 64 + 12;

/// A path relative to the current folder, else to the source tree's root (where
/// `volumes/` and `../shared` are).
fn locate(rel: &str) -> PathBuf {
    let p = PathBuf::from(rel);
    if p.exists() {
        return p;
    }
    let q = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    if q.exists() { q } else { p }
}

/// The default files of `bench load`: every `.vdb` of `../shared/data/mantaflow_corridor`.
pub fn default_load_files() -> Result<Vec<PathBuf>, BenchError> {
    let dir = locate("../shared/data/mantaflow_corridor");
    let rd = std::fs::read_dir(&dir).map_err(|e| {
        BenchError::Input(format!(
            "{}: cannot list the default frames ({e}); pass .vdb files",
            dir.display()
        ))
    })?;
    let mut files: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "vdb"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(BenchError::Input(format!(
            "{}: no .vdb files",
            dir.display()
        )));
    }
    Ok(files)
}

/// Peak resident set size (VmHWM) of this process in bytes, from /proc/self/status.
pub fn peak_rss_bytes() -> Option<u64> {
    proc_status_kib("VmHWM:").map(|k| k * 1024)
}

/// Current resident set size (VmRSS) in bytes.
pub fn rss_bytes() -> Option<u64> {
    proc_status_kib("VmRSS:").map(|k| k * 1024)
}

fn proc_status_kib(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line[key.len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

fn mib(b: f64) -> f64 {
    b / (1024.0 * 1024.0)
}

/// A loaded grid's memory figures.
struct GridMemory {
    file: String,
    name: String,
    active: u64,
    /// Active voxels in leaves (not in tiles).
    leaf_active: u64,
    bricks: usize,
    tiles: usize,
    value_size: usize,
    memory: usize,
}

enum Loaded {
    Scalar(volume::ScalarGrid),
    Vec3(volume::Vec3Grid),
}

/// Opens `file` and loads every scalar and vec3 grid (values kept as stored,
/// NaN scan skipped, like OpenVDB's read).
fn load_file(file: &Path) -> Result<Vec<(String, Loaded)>, BenchError> {
    let vdb = VdbFile::open(file).map_err(volume::LoadError::from)?;
    let mut out = Vec::new();
    for d in vdb.grids() {
        let g = if d.value_type.is_scalar() {
            Loaded::Scalar(volume::load_scalar(
                &vdb,
                &d.unique_name,
                VoxelCentre::OpenVdb,
                NonFinitePolicy::Keep,
            )?)
        } else if d.value_type.is_vec3() {
            Loaded::Vec3(volume::load_vec3(
                &vdb,
                &d.unique_name,
                VoxelCentre::OpenVdb,
                NonFinitePolicy::Keep,
            )?)
        } else {
            continue;
        };
        out.push((d.unique_name.clone(), g));
    }
    Ok(out)
}

/// Voxels covered by active tiles.
fn tile_voxels<T>(tiles: &[volume::Tile<T>]) -> u64 {
    tiles.iter().map(|t| (t.size as u64).pow(3)).sum()
}

/// Wall time of one run of `cmd`, or an error message.
fn time_command(cmd: &mut Command) -> Result<f64, String> {
    let t = Instant::now();
    let o = cmd.output().map_err(|e| format!("cannot run: {e}"))?;
    let s = t.elapsed().as_secs_f64();
    if !o.status.success() {
        return Err(format!(
            "failed ({}): {}",
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    Ok(s)
}

/// `fumee bench load`: prints load times (fumee vs `vdb_print -l`), per-grid memory
/// ratios and peak RSS. `repeat` timed passes; the minimum is reported.
pub fn load(files: &[PathBuf], repeat: usize) -> Result<(), BenchError> {
    for f in files {
        if !f.is_file() {
            return Err(BenchError::Input(format!("{}: no such file", f.display())));
        }
    }
    let repeat = repeat.max(1);
    // Warm the page cache so both readers measure decoding, not the disk.
    let mut bytes = 0u64;
    for f in files {
        bytes += std::fs::read(f)
            .map_err(|e| BenchError::Input(format!("{}: {e}", f.display())))?
            .len() as u64;
    }
    crate::outln!(
        "bench load: {} files, {:.2} MiB on disk, {repeat} timed passes (minimum reported)",
        files.len(),
        mib(bytes as f64)
    );

    // First pass: keep everything loaded to measure memory.
    let hwm_before = peak_rss_bytes();
    let rss_before = rss_bytes();
    let t = Instant::now();
    let mut kept = Vec::new();
    for f in files {
        kept.push((f.clone(), load_file(f)?));
    }
    let first_pass = t.elapsed().as_secs_f64();
    let hwm_after = peak_rss_bytes();
    let rss_after = rss_bytes();
    let mut mems = Vec::new();
    for (f, grids) in &kept {
        let file = f
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for (name, g) in grids {
            let (active, in_tiles, tiles, bricks, value_size, memory) = match g {
                Loaded::Scalar(g) => (
                    g.active_voxels(),
                    tile_voxels(g.tiles()),
                    g.tiles().len(),
                    g.brick_count(),
                    4,
                    g.memory_bytes(),
                ),
                Loaded::Vec3(g) => (
                    g.active_voxels(),
                    tile_voxels(g.tiles()),
                    g.tiles().len(),
                    g.brick_count(),
                    12,
                    g.memory_bytes(),
                ),
            };
            mems.push(GridMemory {
                file: file.clone(),
                name: name.clone(),
                active,
                leaf_active: active - in_tiles,
                bricks,
                tiles,
                value_size,
                memory,
            });
        }
    }
    let n_grids = mems.len();
    drop(kept);

    // Timed passes: fumee, then OpenVDB.
    let mut fumee_best = first_pass;
    for _ in 1..repeat {
        let t = Instant::now();
        for f in files {
            let g = load_file(f)?;
            std::hint::black_box(&g);
        }
        fumee_best = fumee_best.min(t.elapsed().as_secs_f64());
    }
    let vdb_print = which("vdb_print");
    let mut openvdb: Option<(f64, f64)> = None;
    if let Some(vp) = &vdb_print {
        let mut best = f64::INFINITY;
        let mut startup = f64::INFINITY;
        let mut failed = None;
        for _ in 0..repeat {
            match time_command(Command::new(vp).arg("-version")) {
                Ok(s) => startup = startup.min(s),
                Err(e) => failed = Some(e),
            }
            let mut total = 0.0;
            for f in files {
                match time_command(Command::new(vp).arg(f).arg("-l")) {
                    Ok(s) => total += s,
                    Err(e) => failed = Some(format!("vdb_print -l {}: {e}", f.display())),
                }
            }
            best = best.min(total);
        }
        match failed {
            Some(e) => eprintln!("warning: {e}"),
            None => openvdb = Some((best, startup)),
        }
    } else {
        eprintln!("warning: vdb_print not found (Debian: libopenvdb-tools); no OpenVDB figure");
    }

    crate::outln!();
    crate::outln!("load time (every grid of every file, {n_grids} grids)");
    crate::outln!(
        "  fumee (VdbFile::open + load_scalar/load_vec3)   {:8.3} s   {:7.2} ms/file",
        fumee_best,
        1e3 * fumee_best / files.len() as f64
    );
    if let Some((ov, startup)) = openvdb {
        let n = files.len() as f64;
        let ov_read = (ov - n * startup).max(1e-9);
        crate::outln!(
            "  OpenVDB (vdb_print -l, one process per file)     {:8.3} s   {:7.2} ms/file",
            ov,
            1e3 * ov / n
        );
        crate::outln!(
            "  OpenVDB minus process start-up ({:.2} ms × {})   {:8.3} s",
            1e3 * startup,
            files.len(),
            ov_read
        );
        crate::outln!(
            "  ratio fumee / OpenVDB: {:.2}x (whole processes), {:.2}x (start-up subtracted); target ≤ 1.5x",
            fumee_best / ov,
            fumee_best / ov_read
        );
    }

    crate::outln!();
    crate::outln!(
        "memory per grid: fumee memory_bytes() against the sparse content = active leaf voxels × value size + bricks × {BRICK_OVERHEAD} B (mask + origin) + tiles × (16 B + value size)"
    );
    // The file with the most memory is listed in full.
    let mut per_file: std::collections::BTreeMap<&str, usize> = Default::default();
    for m in &mems {
        *per_file.entry(m.file.as_str()).or_default() += m.memory;
    }
    let largest = per_file
        .iter()
        .max_by_key(|(_, v)| **v)
        .map(|(k, _)| k.to_string())
        .unwrap_or_default();
    crate::outln!(
        "  {:<22} {:<12} {:>9} {:>7} {:>11} {:>11} {:>7}",
        "file",
        "grid",
        "active",
        "bricks",
        "fumee",
        "content",
        "ratio"
    );
    let (mut sum_mem, mut sum_content) = (0usize, 0usize);
    let mut worst: Option<(f64, String)> = None;
    let show_all = files.len() <= 2;
    for m in &mems {
        let content = m.leaf_active as usize * m.value_size
            + m.bricks * BRICK_OVERHEAD
            + m.tiles * (16 + m.value_size);
        sum_mem += m.memory;
        sum_content += content;
        let ratio = m.memory as f64 / content.max(1) as f64;
        if content > 0 && worst.as_ref().is_none_or(|w| ratio > w.0) {
            worst = Some((ratio, format!("{} {}", m.file, m.name)));
        }
        if show_all || m.file == largest {
            crate::outln!(
                "  {:<22} {:<12} {:>9} {:>7} {:>9.1}Ki {:>9.1}Ki {:>7.2}",
                m.file,
                m.name,
                m.active,
                m.bricks,
                m.memory as f64 / 1024.0,
                content as f64 / 1024.0,
                ratio
            );
        }
    }
    if !show_all {
        crate::outln!(
            "  (the file with the most memory shown; {} more files)",
            files.len() - 1
        );
    }
    crate::outln!(
        "  all {n_grids} grids: fumee {:.2} MiB, content {:.2} MiB, ratio {:.2}",
        mib(sum_mem as f64),
        mib(sum_content as f64),
        sum_mem as f64 / sum_content.max(1) as f64
    );
    if let Some((r, w)) = worst {
        crate::outln!(
            "  largest ratio: {r:.2} ({w}; a grid of few active voxels in one brick or tile)"
        );
    }
    crate::outln!();
    match (hwm_before, hwm_after, rss_before, rss_after) {
        (Some(hb), Some(ha), Some(rb), Some(ra)) => {
            crate::outln!(
                "peak RSS (VmHWM) before loading {:.1} MiB, after loading all {} files (kept in memory) {:.1} MiB",
                mib(hb as f64),
                files.len(),
                mib(ha as f64)
            );
            crate::outln!(
                "  growth of VmHWM {:.1} MiB = {:.2} × Σ memory_bytes ({:.1} MiB); growth of VmRSS {:.1} MiB = {:.2} ×",
                mib((ha - hb) as f64),
                (ha - hb) as f64 / sum_mem.max(1) as f64,
                mib(sum_mem as f64),
                mib(ra as f64 - rb as f64),
                (ra as f64 - rb as f64) / sum_mem.max(1) as f64
            );
            crate::outln!("  peak RSS after / before: {:.2}", ha as f64 / hb as f64);
        }
        _ => crate::outln!("peak RSS: /proc/self/status is not readable here"),
    }
    Ok(())
}

/// The first executable `name` on PATH.
fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

fn render_image(scene: &mut Scene, method: Method, spp: u32, seed: u64) -> (Image, f64) {
    scene.settings.method = method;
    scene.settings.spp = spp;
    scene.settings.seed = seed;
    let (img, stats) = crate::integrator::render(scene, false);
    (img, stats.seconds)
}

/// Options of `fumee bench render`.
#[derive(Clone, Debug)]
pub struct RenderBench {
    /// Scene file or .vdb (default: the bundled Mantaflow frame).
    pub scene: Option<PathBuf>,
    pub width: u32,
    pub height: u32,
    /// Samples per pixel of the path-traced reference.
    pub reference_spp: u32,
    /// Largest spp of the measured series 1, 2, 4, …
    pub max_spp: u32,
    /// Relative RMSE targets.
    pub targets: Vec<f64>,
    /// March step of the preview comparison, voxels.
    pub step: f32,
    pub threads: Option<usize>,
}

impl Default for RenderBench {
    fn default() -> Self {
        Self {
            scene: None,
            width: 256,
            height: 256,
            reference_spp: 1024,
            max_spp: 64,
            targets: vec![0.05, 0.02],
            step: 1.0,
            threads: None,
        }
    }
}

/// σ_t per unit density with which the benchmarks render a bare `.vdb` (their tables were
/// measured with it; a bare `.vdb` rendered by `fumee render` gets a scale chosen from
/// the grid instead).
pub const BENCH_DENSITY_SCALE: f32 = 10.0;

/// Loads a benchmark scene: a scene file as it is; a bare `.vdb` with σ_t =
/// [`BENCH_DENSITY_SCALE`] per unit density (so every step of a sequence shares it) and
/// the front view the tables were measured with: looking at the centre of the smoke's
/// bounds from the direction (0.25, −1, 0.3), at 1.1 times the distance at which the
/// bounds' sphere fills the narrower field of view.
pub fn load_bench_scene(path: &Path) -> Result<Scene, BenchError> {
    if !path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("vdb"))
    {
        return Ok(Scene::load(path)?);
    }
    let mut spec = crate::scene::read_scene_file(path)?;
    for v in &mut spec.volumes {
        v.density_scale = Some(BENCH_DENSITY_SCALE);
    }
    let mut scene = Scene::build(spec, path)?;
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for m in &scene.media {
        if let Some((a, b)) = m.world_bounds() {
            lo = lo.min(a);
            hi = hi.max(b);
        }
    }
    if lo.x <= hi.x {
        let c = &scene.camera;
        let centre = (lo + hi) * 0.5;
        let radius = ((hi - lo) * 0.5).length().max(1e-3);
        let vfov = c.fov;
        let hfov = 2.0 * ((vfov / 2.0).tan() * c.width as f32 / c.height as f32).atan();
        let dist = 1.1 * radius / (vfov.min(hfov) / 2.0).sin();
        let from = Vec3::new(0.25, -1.0, 0.3).normalize();
        scene.camera = crate::scene::Camera::new(
            centre + from * dist,
            centre,
            Vec3::Z,
            c.fov.to_degrees(),
            c.width,
            c.height,
            c.filter,
        )
        .map_err(|e| BenchError::Input(format!("{}: {e}", path.display())))?;
    }
    Ok(scene)
}

/// The benchmark's scene: `scene` if given, else the bundled Mantaflow frame; an error
/// when the file is missing.
fn scene_or_bundled_frame(scene: Option<&Path>) -> Result<PathBuf, BenchError> {
    let path = scene
        .map(Path::to_path_buf)
        .unwrap_or_else(|| locate("volumes/fluid_data_0040.vdb"));
    if !path.is_file() {
        return Err(BenchError::Input(format!(
            "{}: no such file",
            path.display()
        )));
    }
    Ok(path)
}

/// `fumee bench render`: see the module documentation.
pub fn render(opts: &RenderBench) -> Result<(), BenchError> {
    let path = scene_or_bundled_frame(opts.scene.as_deref())?;
    if opts.reference_spp < 4 * opts.max_spp {
        return Err(BenchError::Input(format!(
            "--reference-spp ({}) must be at least 4 × --max-spp ({})",
            opts.reference_spp, opts.max_spp
        )));
    }
    let mut scene = load_bench_scene(&path)?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    scene.camera = scene
        .camera
        .with_resolution(opts.width, opts.height)
        .map_err(|e| BenchError::Input(e.to_string()))?;
    scene.settings.threads = opts.threads;
    let threads = opts.threads.unwrap_or_else(rayon::current_num_threads);
    let pixels = (opts.width * opts.height) as f64;
    crate::outln!(
        "bench render: {} at {}x{}, {threads} threads",
        path.display(),
        opts.width,
        opts.height
    );

    // Path tracer: reference, then a series of spp with other seeds.
    let (reference, ref_s) = render_image(&mut scene, Method::Path, opts.reference_spp, 1_000_003);
    let sps = pixels * opts.reference_spp as f64 / ref_s;
    crate::outln!();
    crate::outln!(
        "path tracer: reference {} spp in {:.2} s: {:.3} M samples/s ({:.0} samples/s per thread)",
        opts.reference_spp,
        ref_s,
        sps / 1e6,
        sps / threads as f64
    );
    let mut series = Vec::new();
    let mut spp = 1u32;
    while spp <= opts.max_spp {
        let (img, s) = render_image(&mut scene, Method::Path, spp, 17 + spp as u64);
        let m = compare(&img, &reference, None).map_err(|e| BenchError::Input(e.to_string()))?;
        series.push((spp, s, m.relative_rmse));
        spp *= 2;
    }
    // The reference's own noise adds in quadrature: measured² = c² (1/n + 1/N).
    let n_ref = opts.reference_spp as f64;
    let a = |n: u32| 1.0 / n as f64 + 1.0 / n_ref;
    let c2 = series.iter().map(|&(n, _, e)| e * e / a(n)).sum::<f64>() / series.len() as f64;
    let c = c2.sqrt();
    // Free-exponent fit of the corrected errors: log e = log c' − α log n.
    let pts: Vec<(f64, f64)> = series
        .iter()
        .filter_map(|&(n, _, e)| {
            let corr2 = e * e - c2 / n_ref;
            (corr2 > 0.0).then(|| ((n as f64).ln(), corr2.sqrt().ln()))
        })
        .collect();
    let (alpha, c_free) = if pts.len() >= 2 {
        let k = pts.len() as f64;
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / k;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / k;
        let sxy = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>();
        let sxx = pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        let slope = sxy / sxx;
        (-slope, (my - slope * mx).exp())
    } else {
        (f64::NAN, f64::NAN)
    };
    crate::outln!(
        "  {:>5} {:>9} {:>14} {:>14} {:>10}",
        "spp",
        "seconds",
        "rel RMSE",
        "minus ref",
        "fit c/√n"
    );
    for &(n, s, e) in &series {
        let corr = (e * e - c2 / n_ref).max(0.0).sqrt();
        crate::outln!(
            "  {:>5} {:>9.3} {:>13.2}% {:>13.2}% {:>9.2}%",
            n,
            s,
            100.0 * e,
            100.0 * corr,
            100.0 * c / (n as f64).sqrt()
        );
    }
    crate::outln!(
        "  fit: relative RMSE = {:.3} / √spp (reference noise {:.2}% removed in quadrature); free fit {:.3} · spp^-{:.3}",
        c,
        100.0 * c / n_ref.sqrt(),
        c_free,
        alpha
    );
    for &t in &opts.targets {
        let n = c2 / (t * t);
        crate::outln!(
            "  time to {:.1}% relative RMSE: {:.0} spp → {:.2} s at {:.3} M samples/s",
            100.0 * t,
            n,
            n * pixels / sps,
            sps / 1e6
        );
    }

    // Preview against vdb_render: sun only, same view, step and shadow step.
    let sun = scene
        .lights
        .lights
        .iter()
        .find_map(|l| match l {
            Light::Sun {
                to_sun, irradiance, ..
            } => Some((*to_sun, *irradiance)),
            _ => None,
        })
        .ok_or_else(|| BenchError::Input("the preview comparison needs a sun light".into()))?;
    let Some(medium) = scene.media.first() else {
        return Err(BenchError::Input(format!(
            "{}: no volume to render",
            path.display()
        )));
    };
    let sigma_s = medium.sigma_s_scale;
    let sigma_a = medium.sigma_t_scale - medium.sigma_s_scale;
    let grid_name = medium
        .name
        .rsplit(':')
        .next()
        .unwrap_or("density")
        .to_string();
    let vdb_file = medium
        .name
        .rsplit_once(':')
        .map(|(f, _)| PathBuf::from(f))
        .unwrap_or_else(|| path.clone());
    scene
        .lights
        .lights
        .retain(|l| matches!(l, Light::Sun { .. }));
    scene.settings.step_voxels = opts.step;
    scene.settings.shadow_step_voxels = opts.step;
    let _ = render_image(&mut scene, Method::Single, 1, 1); // warm-up
    let mut single_s = f64::INFINITY;
    for r in 0..3 {
        let (_, s) = render_image(&mut scene, Method::Single, 1, 2 + r);
        single_s = single_s.min(s);
    }
    crate::outln!();
    crate::outln!(
        "single-scattering preview (sun only, step {} voxel, shadow step {} voxel, 1 spp): {:.3} s ({:.3} M camera rays/s)",
        opts.step,
        opts.step,
        single_s,
        pixels / single_s / 1e6
    );
    let cam = &scene.camera;
    let Some(vr) = which("vdb_render") else {
        eprintln!("warning: vdb_render not found (Debian: libopenvdb-tools); no comparison");
        return Ok(());
    };
    let out = std::env::temp_dir().join(format!("fumee_bench_{}.exr", std::process::id()));
    let v3 = |v: glam::Vec3| format!("{},{},{}", v.x, v.y, v.z);
    let mut cmd = Command::new(&vr);
    cmd.arg(&vdb_file)
        .arg(&out)
        .args(["-name", &grid_name])
        .args(["-res", &format!("{}x{}", opts.width, opts.height)])
        .args(["-translate", &v3(cam.position)])
        .args(["-lookat", &v3(cam.look_at)])
        .args(["-up", &v3(cam.up)])
        // vdb_render's fov is horizontal; match the horizontal extent.
        .args([
            "-fov",
            &format!(
                "{}",
                (2.0 * ((cam.fov / 2.0).tan() * opts.width as f32 / opts.height as f32).atan())
                    .to_degrees()
            ),
        ])
        .args(["-step", &opts.step.to_string()])
        .args(["-shadowstep", &opts.step.to_string()])
        .args(["-scatter", &v3(sigma_s)])
        .args(["-absorb", &v3(sigma_a)])
        .args(["-light", &format!("{},{}", v3(sun.0), v3(sun.1))])
        .args(["-cpus", &threads.to_string()])
        .arg("-v");
    crate::outln!("  vdb_render command: {cmd:?}");
    let mut best_render = f64::INFINITY;
    let mut best_wall = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        let o = cmd
            .output()
            .map_err(|e| BenchError::Input(format!("cannot run vdb_render: {e}")))?;
        let wall = t.elapsed().as_secs_f64();
        if !o.status.success() {
            eprintln!(
                "warning: vdb_render failed: {}",
                String::from_utf8_lossy(&o.stderr).trim()
            );
            return Ok(());
        }
        best_wall = best_wall.min(wall);
        // "-v" prints "ray-tracing <grid>..." then "...completed in S sec".
        let text =
            String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
        let mut lines = text.lines();
        while let Some(l) = lines.next() {
            if l.contains("ray-tracing") {
                if let Some(s) = lines
                    .next()
                    .and_then(|n| n.split("completed in ").nth(1))
                    .and_then(|r| r.split_whitespace().next())
                    .and_then(|x| x.parse::<f64>().ok())
                {
                    best_render = best_render.min(s);
                }
                break;
            }
        }
    }
    let _ = std::fs::remove_file(&out);
    crate::outln!(
        "  vdb_render: ray tracing {:.3} s (its -v timing), whole process {:.3} s",
        best_render,
        best_wall
    );
    crate::outln!(
        "  time ratio fumee single / vdb_render: {:.2}x (render only)",
        single_s / best_render
    );
    Ok(())
}

/// Options of `fumee bench cache`.
#[derive(Clone, Debug)]
pub struct CacheBench {
    /// Scene file or .vdb (default: the bundled Mantaflow frame).
    pub scene: Option<PathBuf>,
    pub width: u32,
    pub height: u32,
    /// Samples per pixel of the path-traced reference.
    pub reference_spp: u32,
    pub threads: Option<usize>,
}

/// The median of `v` (mean of the middle two for an even count).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Seeds of each cached rung in `fumee bench cache`.
const CACHE_SEEDS: [u64; 3] = [3, 4, 5];

/// `fumee bench cache`: the volume cache against the path tracer at equal error, and
/// adaptive against spherical zones at equal settings.
///
/// Errors are relative RMSE over smoke pixels (reference transmittance < 0.95), with the
/// reference's own noise removed in quadrature. The path tracer's error follows
/// `c/√spp` (fitted on 4, 16, 64, 256 spp), so its time to reach an error e is
/// `(c/e)² · seconds per spp`, its seconds per spp timed at 64 spp right after each of
/// the rung's cached renders (same load); the speed-up is that time over the cached
/// render's (medians over the seeds).
pub fn cache(opts: &CacheBench) -> Result<(), BenchError> {
    let path = scene_or_bundled_frame(opts.scene.as_deref())?;
    let mut scene = load_bench_scene(&path)?;
    scene.camera = scene
        .camera
        .with_resolution(opts.width, opts.height)
        .map_err(|e| BenchError::Input(e.to_string()))?;
    scene.settings.threads = opts.threads;
    crate::scene::check_cached_media(&scene.media).map_err(BenchError::Input)?;
    crate::outln!(
        "bench cache: {} at {}x{}",
        path.display(),
        opts.width,
        opts.height
    );
    let (reference, t_ref) = render_image(&mut scene, Method::Path, opts.reference_spp, 1);
    let mask: Vec<bool> = reference
        .aov("transmittance")
        .map(|a| a.data.iter().map(|&t| t < 0.95).collect())
        .unwrap_or_else(|| vec![true; reference.pixels.len()]);
    crate::outln!(
        "  reference: path tracer {} spp in {t_ref:.1} s; {} smoke pixels",
        opts.reference_spp,
        mask.iter().filter(|&&m| m).count()
    );
    let err = |img: &Image| {
        compare(img, &reference, Some(&mask))
            .map(|m| m.relative_rmse)
            .unwrap_or(f64::NAN)
    };
    let mut fit = Vec::new();
    for spp in [4u32, 16, 64, 256] {
        let (img, t) = render_image(&mut scene, Method::Path, spp, 2);
        let e = err(&img);
        fit.push(e * (spp as f64).sqrt());
        crate::outln!(
            "  path {spp:>3} spp: relative RMSE {:.2} % in {t:.2} s",
            100.0 * e
        );
    }
    let c = fit.iter().sum::<f64>() / fit.len() as f64;
    let ref_noise = c / (opts.reference_spp as f64).sqrt();
    crate::outln!(
        "  path error ≈ {:.3}/√spp; the reference's own noise ≈ {:.2} %",
        c,
        100.0 * ref_noise
    );
    crate::outln!(
        "  zone       threshold  radius  opt.radius  records  seconds (fill)  rel.RMSE  (−ref noise)  path time to it  speed-up"
    );
    for zone in [
        crate::scene::ZoneShape::Adaptive,
        crate::scene::ZoneShape::Spherical,
    ] {
        for &(threshold, radius, optical) in &crate::sweep::methods::CACHED_RUNGS {
            scene.settings.cache.zone = zone;
            scene.settings.cache.threshold = threshold as f32;
            scene.settings.cache.max_radius_voxels = radius as f32;
            scene.settings.cache.max_optical_radius = optical as f32;
            scene.settings.method = Method::Cached;
            scene.settings.spp = CACHED_SPP;
            // The cache's error varies from seed to seed by a few tenths of a point (its
            // records are Monte Carlo estimates): RMS error over seeds. Each seed's cached
            // render is followed by a path-traced 64-spp render, so that both times are
            // taken under the same machine load; times are the medians of the seeds'.
            let (mut e2, mut fill, mut records) = (0.0, 0.0, 0usize);
            let (mut cached_t, mut path_t) = (Vec::new(), Vec::new());
            for &seed in &CACHE_SEEDS {
                scene.settings.method = Method::Cached;
                scene.settings.spp = CACHED_SPP;
                scene.settings.seed = seed;
                let (img, stats) = crate::integrator::render(&scene, false);
                e2 += err(&img).powi(2);
                cached_t.push(stats.seconds);
                fill += stats.cache.as_ref().map_or(0.0, |s| s.fill_seconds);
                records += stats.cache.as_ref().map_or(0, |s| s.records);
                let (_, t) = render_image(&mut scene, Method::Path, 64, 100 + seed);
                path_t.push(t / 64.0);
            }
            let n = CACHE_SEEDS.len() as f64;
            let e = (e2 / n).sqrt();
            let (fill, records) = (fill / n, records / CACHE_SEEDS.len());
            let seconds = median(&mut cached_t);
            let per_spp = median(&mut path_t);
            let e_net = (e * e - ref_noise * ref_noise).max(0.0).sqrt();
            let t_path = (c / e_net.max(1e-6)).powi(2) * per_spp;
            crate::outln!(
                "  {:<10} {threshold:>9} {radius:>7} {optical:>11} {records:>8} {:>8.2} ({fill:>4.2}) {:>8.2} % {:>10.2} % {:>14.1} s {:>8.1}x",
                format!("{zone:?}").to_lowercase(),
                seconds,
                100.0 * e,
                100.0 * e_net,
                t_path,
                t_path / seconds
            );
        }
    }
    Ok(())
}
