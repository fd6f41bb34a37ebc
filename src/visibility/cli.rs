//! `fumee visibility`: the visibility map and slice of a scene without rendering it
//! (the deterministic integrals only, in seconds).

use crate::args::{finite_f32, resolution_arg};
use crate::scene::Scene;
use crate::scene::file::{Axis, SignKind};
use crate::scene::fire::{SlicePlane, VisibilitySettings};
use std::path::PathBuf;

/// `--sign-kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SignKindArg {
    Emitting,
    Reflecting,
}

/// `--slice-axis`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AxisArg {
    X,
    Y,
    Z,
}

/// Options of `fumee visibility`.
#[derive(Clone, Debug, clap::Args)]
pub struct VisibilityArgs {
    /// Scene file (.toml) or a .vdb file.
    pub scene: PathBuf,
    /// Output EXR (RGB = S of --sign-kind, and the `visibility` layer); the false-colour
    /// PNG of S is written beside it. Default: `<scene stem>_visibility.exr`.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Image size WxH (overrides the scene), e.g. 256x256.
    #[arg(long, value_parser = resolution_arg)]
    pub resolution: Option<(u32, u32)>,
    /// The sign kind whose S = C/K the PNG shows (C = 8 emitting, 3 reflecting; overrides
    /// `visibility.sign_kind`).
    #[arg(long, value_enum)]
    pub sign_kind: Option<SignKindArg>,
    /// Cap of S, m (overrides `visibility.max_visibility`; default 30).
    #[arg(long, value_name = "M", value_parser = finite_f32)]
    pub max_visibility: Option<f32>,
    /// Also write the slice of C/K(x) on the plane normal to this axis
    /// (`<stem>_slice.exr`, `<stem>_slice.png` beside the output).
    #[arg(long, value_enum)]
    pub slice_axis: Option<AxisArg>,
    /// Coordinate of the slice along --slice-axis, m (default 1.8).
    #[arg(long, value_name = "M", value_parser = finite_f32, allow_negative_numbers = true, requires = "slice_axis")]
    pub slice_at: Option<f32>,
    /// Pixel size of the slice, m (default: the finest voxel).
    #[arg(long, value_name = "M", value_parser = finite_f32, requires = "slice_axis")]
    pub slice_step: Option<f32>,
}

/// `fumee visibility`: loads the scene, computes the visibility layer (and slice), writes
/// them atomically, all or none, and prints the files and the range of S.
pub fn command(a: &VisibilityArgs) -> Result<(), String> {
    let mut scene = Scene::load(&a.scene).map_err(|e| e.to_string())?;
    if let Some((w, h)) = a.resolution {
        scene.set_resolution(w, h).map_err(|e| e.to_string())?;
    }
    let mut v = scene.visibility.clone().unwrap_or(VisibilitySettings {
        map: true,
        sign_kind: SignKind::Emitting,
        max_visibility: crate::scene::fire::DEFAULT_MAX_VISIBILITY,
        slice: None,
        slice_at: crate::scene::fire::DEFAULT_SLICE_AT,
    });
    if let Some(k) = a.sign_kind {
        v.sign_kind = match k {
            SignKindArg::Emitting => SignKind::Emitting,
            SignKindArg::Reflecting => SignKind::Reflecting,
        };
    }
    if let Some(c) = a.max_visibility {
        if !(0.1..=1e5).contains(&c) {
            return Err(format!(
                "--max-visibility must be within [0.1, 1e5] m (got {c})"
            ));
        }
        v.max_visibility = c;
    }
    if let Some(s) = a.slice_step
        && s <= 0.0
    {
        return Err(format!(
            "--slice-step must be a positive length in m (got {s})"
        ));
    }
    if let Some(axis) = a.slice_axis {
        v.slice = Some(SlicePlane {
            axis: match axis {
                AxisArg::X => Axis::X,
                AxisArg::Y => Axis::Y,
                AxisArg::Z => Axis::Z,
            },
            at: a.slice_at.unwrap_or(v.slice_at),
            step: a.slice_step,
        });
    }
    let exr = match &a.output {
        Some(o) => {
            if o.extension().is_none_or(|e| !e.eq_ignore_ascii_case("exr")) {
                return Err(format!(
                    "-o {}: the output must end in .exr (the PNG is written beside it)",
                    o.display()
                ));
            }
            o.clone()
        }
        None => {
            let stem = a
                .scene
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scene".into());
            PathBuf::from(format!("{stem}_visibility.exr"))
        }
    };
    let png = exr.with_extension("png");
    let stem = exr
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let slice_files = v.slice.map(|_| {
        (
            exr.with_file_name(format!("{stem}_slice.exr")),
            exr.with_file_name(format!("{stem}_slice.png")),
        )
    });
    let key = if a.output.is_some() { "-o" } else { "output" };
    let mut outputs = vec![
        (key.to_string(), exr.clone()),
        (key.to_string(), png.clone()),
    ];
    if let Some((e, p)) = &slice_files {
        outputs.push((key.to_string(), e.clone()));
        outputs.push((key.to_string(), p.clone()));
    }
    crate::film::check_outputs(&outputs, &scene.inputs).map_err(|e| e.to_string())?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    for n in &scene.notes {
        eprintln!("note: {n}");
    }
    let t0 = std::time::Instant::now();
    let layer = super::visibility_layer(&scene, &v);
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    let shown = match v.sign_kind {
        SignKind::Emitting => 1,
        SignKind::Reflecting => 2,
    };
    let s = layer.channel(shown);
    let mut img = crate::film::Image::from_pixels(w, h, s.iter().map(|&x| [x; 3]).collect())
        .map_err(|e| e.to_string())?;
    img.add_aov(layer.clone()).map_err(|e| e.to_string())?;
    let meta = vec![
        (
            "software".to_string(),
            format!("fumee {}", env!("CARGO_PKG_VERSION")),
        ),
        (
            "fumee.visibility".to_string(),
            format!(
                "RGB = S = {}/K (m, capped at {} m); visibility.K: mean extinction coefficient (1/m) along the pixel-centre ray to the first surface, else to the exit of the last medium's box; visibility.S_emitting = 8/K, visibility.S_reflecting = 3/K (m, Jin); visibility.tau, visibility.length (m)",
                v.sign_kind.constant(),
                v.max_visibility
            ),
        ),
    ];
    let mut batch = crate::film::OutputBatch::new();
    batch.add(
        &exr,
        crate::film::encode_exr(&exr, &img, &meta).map_err(|e| e.to_string())?,
    );
    let fc = super::visibility_png(&layer, w, h, &v).map_err(|e| e.to_string())?;
    batch.add(
        &png,
        crate::film::encode_png8(&png, &fc).map_err(|e| e.to_string())?,
    );
    if let Some((e, p)) = &slice_files {
        let (eb, pb) = super::encode_slice(&scene, &v, e, p).map_err(|e| e.to_string())?;
        batch.add(e, eb);
        batch.add(p, pb);
    }
    let (smin, smax) = s
        .iter()
        .fold((f32::INFINITY, 0.0f32), |(a, b), &x| (a.min(x), b.max(x)));
    eprintln!(
        "visibility of {}x{} pixels in {:.2} s: S = {}/K from {smin:.2} to {smax:.2} m (cap {} m)",
        w,
        h,
        t0.elapsed().as_secs_f64(),
        v.sign_kind.constant(),
        v.max_visibility
    );
    for p in batch.commit().map_err(|e| e.to_string())? {
        crate::outln!("wrote {}", p.display());
    }
    Ok(())
}
