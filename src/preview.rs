//! `fumee preview`: a contact sheet of VDB files — one thumbnail per density-like grid of
//! each file, rendered with every default a bare `.vdb` gets (the extinction scale chosen
//! from the grid, the three-quarter framing, sun and sky) by the single-scattering
//! preview, with the file and grid names and key figures under each: the look of a
//! folder of simulation output in seconds, before reading it closely.

use crate::film::{Image8, OutputBatch, check_outputs, encode_png8, tonemap_srgb8};
use crate::scene::{Scene, SceneFile};
use crate::vdb::{GridClass, ValueType, VdbFile};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// What `fumee preview` does.
#[derive(Clone, Debug, clap::Args)]
pub struct PreviewOptions {
    /// The .vdb files.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// The contact sheet (.png).
    #[arg(short, long, default_value = "sheet.png")]
    pub output: PathBuf,
    /// Thumbnail size WxH.
    #[arg(long, default_value = "192x144", value_parser = crate::args::resolution_arg)]
    pub size: (u32, u32),
    /// Samples per pixel of each thumbnail.
    #[arg(long, default_value_t = 4)]
    pub spp: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// One thumbnail of the sheet.
#[derive(Clone, Debug)]
pub struct Thumbnail {
    pub file: String,
    pub grid: String,
    pub active_voxels: u64,
    pub max_value: f32,
    pub density_scale: f32,
    pub image: Image8,
}

/// Camera-ray march step of the thumbnails, voxels (a thumbnail pixel spans several).
const PREVIEW_STEP_VOXELS: f32 = 1.0;
/// Shadow-ray march step of the thumbnails, voxels.
const PREVIEW_SHADOW_STEP_VOXELS: f32 = 4.0;

/// Thumbnails per row of the sheet (fewer when there are fewer thumbnails).
const COLUMNS: usize = 4;
/// Height of the caption band under each thumbnail, pixels.
const CAPTION_HEIGHT: usize = 34;
/// Gap between tiles, pixels.
const GAP: usize = 6;

/// `fumee preview`: [`run`], then its lines on stderr and the sheet written on stdout.
pub fn command(opts: &PreviewOptions) -> Result<(), String> {
    for l in run(opts)? {
        eprintln!("{l}");
    }
    crate::outln!("wrote {}", opts.output.display());
    Ok(())
}

/// The grids of `vdb` a thumbnail is made of: scalar (float or double) grids that are not
/// level sets and have at least one active voxel, by their unique names.
pub fn density_like_grids(vdb: &VdbFile) -> Vec<String> {
    vdb.grids()
        .iter()
        .filter(|g| {
            matches!(g.value_type, ValueType::Float | ValueType::Double)
                && g.grid_class != GridClass::LevelSet
                && g.active_voxels.is_none_or(|n| n > 0)
        })
        .map(|g| g.unique_name.clone())
        .collect()
}

/// Renders one thumbnail: the grid `grid` of `file` as a bare `.vdb` would be rendered
/// (every default), at the thumbnail size, `method = "single"`; `None` when the grid has
/// no positive value (e.g. Blender's constant −1 `shadow` grid): nothing to see.
fn thumbnail(file: &Path, grid: &str, opts: &PreviewOptions) -> Result<Option<Thumbnail>, String> {
    let quote = |s: &str| serde_json::to_string(s).expect("a string serialises");
    let (w, h) = opts.size;
    let text = format!(
        "[camera]\nresolution = [{w}, {h}]\n[render]\nmethod = \"single\"\nspp = {}\naovs = []\nstep_voxels = {PREVIEW_STEP_VOXELS}\nshadow_step_voxels = {PREVIEW_SHADOW_STEP_VOXELS}\n[[volume]]\nfile = {}\ngrid = {}\n",
        opts.spp,
        quote(&file.to_string_lossy()),
        quote(grid)
    );
    let spec: SceneFile = toml::from_str(&text).map_err(|e| e.to_string())?;
    let mut scene = Scene::build(spec, file).map_err(|e| e.to_string())?;
    if scene.media[0]
        .density
        .active_range()
        .is_none_or(|r| r.1 <= 0.0)
    {
        return Ok(None);
    }
    scene.settings.threads = opts.threads;
    let (image, _) = crate::integrator::render(&scene, false);
    let m = &scene.media[0];
    Ok(Some(Thumbnail {
        file: file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        grid: grid.to_string(),
        active_voxels: m.density.active_voxels(),
        max_value: m.density.active_range().map_or(0.0, |r| r.1),
        density_scale: m.sigma_t_scale.x,
        image: tonemap_srgb8(&image, 0.0),
    }))
}

/// A count with a unit prefix (`465`, `72.1 k`, `1.05 M`).
fn count(n: u64) -> String {
    match n {
        0..=9_999 => n.to_string(),
        10_000..=999_999 => format!("{:.1} k", n as f64 / 1e3),
        _ => format!("{:.2} M", n as f64 / 1e6),
    }
}

/// Lays the thumbnails out in rows of [`COLUMNS`], each with two caption lines (file ·
/// grid; σ_t scale, active voxels, largest value), drawn in DejaVu Sans when it is
/// installed (without a font, the captions are left out and a warning is returned).
pub fn compose(thumbs: &[Thumbnail]) -> Result<(Image8, Option<String>), String> {
    let (tw, th) = thumbs
        .first()
        .map(|t| (t.image.width, t.image.height))
        .ok_or("no thumbnails")?;
    let cols = thumbs.len().min(COLUMNS);
    let rows = thumbs.len().div_ceil(COLUMNS);
    let (cw, ch) = (tw + GAP, th + CAPTION_HEIGHT + GAP);
    let (w, h) = (cols * cw + GAP, rows * ch + GAP);
    let mut sheet = Image8::filled(w, h, [24, 24, 24]);
    for (k, t) in thumbs.iter().enumerate() {
        sheet.blit(&t.image, GAP + (k % COLUMNS) * cw, GAP + (k / COLUMNS) * ch);
    }
    let warning = match crate::sweep::chart::font() {
        Err(w) => Some(w),
        Ok(()) => {
            let mut buf: Vec<u8> = sheet.pixels.iter().flatten().copied().collect();
            {
                let root =
                    BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
                let style = ("sans-serif", 12)
                    .into_font()
                    .color(&RGBColor(230, 230, 230));
                let dim = ("sans-serif", 11)
                    .into_font()
                    .color(&RGBColor(170, 170, 170));
                for (k, t) in thumbs.iter().enumerate() {
                    let x = (GAP + (k % COLUMNS) * cw) as i32;
                    let y = (GAP + (k / COLUMNS) * ch + th) as i32;
                    let first = format!("{} · {}", t.file, t.grid);
                    let second = format!(
                        "σt {:.3} /m · {} vox · max {:.3}",
                        t.density_scale,
                        count(t.active_voxels),
                        t.max_value
                    );
                    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
                    root.draw_text(&first, &style, (x + 2, y + 4)).map_err(e)?;
                    root.draw_text(&second, &dim, (x + 2, y + 19)).map_err(e)?;
                }
                root.present().map_err(|e| e.to_string())?;
            }
            sheet.pixels = buf.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
            None
        }
    };
    Ok((sheet, warning))
}

/// `fumee preview`: checks the output (a `.png` that is none of the inputs, see
/// [`check_outputs`]) before any work, opens every file (any file that cannot be read
/// stops the run: nothing is written), renders one [`Thumbnail`] per density-like grid
/// and writes the sheet atomically. Returns the lines to print (one per thumbnail, and
/// the files with no density-like grid).
pub fn run(opts: &PreviewOptions) -> Result<Vec<String>, String> {
    if opts.threads == Some(0) {
        return Err("--threads must be at least 1".into());
    }
    let is_png = opts
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        return Err(format!(
            "-o {}: the contact sheet is a PNG: give a path ending in .png",
            opts.output.display()
        ));
    }
    let (w, h) = opts.size;
    if !(16..=1024).contains(&w) || !(16..=1024).contains(&h) {
        return Err(format!(
            "--size must be within 16x16 and 1024x1024 (got {w}x{h})"
        ));
    }
    if opts.spp == 0 || opts.spp > 4096 {
        return Err(format!("--spp must be in [1, 4096] (got {})", opts.spp));
    }
    check_outputs(&[("-o".into(), opts.output.clone())], &opts.files).map_err(|e| e.to_string())?;
    let mut lines = Vec::new();
    let mut jobs = Vec::new();
    for f in &opts.files {
        let vdb = VdbFile::open(f).map_err(|e| e.to_string())?;
        let grids = density_like_grids(&vdb);
        if grids.is_empty() {
            lines.push(format!(
                "{}: no density-like grid (non-empty float grid that is not a level set); skipped",
                f.display()
            ));
        }
        jobs.extend(grids.into_iter().map(|g| (f.clone(), g)));
    }
    if jobs.is_empty() {
        return Err("no density-like grid in any file: nothing to preview".into());
    }
    let mut thumbs = Vec::with_capacity(jobs.len());
    for (n, (f, g)) in jobs.iter().enumerate() {
        eprint!(
            "\rpreview: {}/{} {}:{g}        ",
            n + 1,
            jobs.len(),
            f.display()
        );
        let t = thumbnail(f, g, opts).map_err(|e| format!("{}: grid '{g}': {e}", f.display()))?;
        let Some(t) = t else {
            lines.push(format!(
                "{}: grid '{g}' has no positive value; skipped",
                f.display()
            ));
            continue;
        };
        lines.push(format!(
            "{}: {}: σ_t scale {:.4} /m, {} active voxels, max {}",
            f.display(),
            t.grid,
            t.density_scale,
            t.active_voxels,
            t.max_value
        ));
        thumbs.push(t);
    }
    eprintln!();
    if thumbs.is_empty() {
        return Err("no grid with a positive value in any file: nothing to preview".into());
    }
    let (sheet, warning) = compose(&thumbs)?;
    if let Some(w) = warning {
        lines.push(format!("warning: {w}"));
    }
    let mut batch = OutputBatch::new();
    batch.add(
        &opts.output,
        encode_png8(&opts.output, &sheet).map_err(|e| e.to_string())?,
    );
    batch.commit().map_err(|e| e.to_string())?;
    Ok(lines)
}
