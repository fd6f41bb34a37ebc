//! Where and how a render is written, and the list of every file it writes.

use super::{AovKind, Method, RenderSettings, Scene};
use std::path::{Path, PathBuf};

/// Where and how to write the result.
#[derive(Clone, Debug)]
pub struct OutputSettings {
    pub exr: PathBuf,
    pub png: bool,
    pub exposure: f32,
    pub false_colour: bool,
    /// Write the luminance in cd/m²: a `luminance.Y` layer in the EXR and the
    /// false-colour map `<stem>_luminance.png`.
    pub luminance: bool,
    pub aovs: Vec<AovKind>,
    /// `[visibility] map`: the `visibility` layer in the EXR and `<stem>_visibility.png`.
    pub visibility_map: bool,
    /// `[visibility] slice_axis`: `<stem>_slice.exr` and `<stem>_slice.png`.
    pub slice: bool,
    /// `[legibility]`: `<stem>_legibility.json`.
    pub legibility: bool,
}

impl OutputSettings {
    /// Points the outputs at `path`, by its extension (case-insensitive): `X.exr` writes
    /// the EXR there and, when `png` is on, the PNG beside it as `X.png`; `X.png` writes
    /// the PNG there and the EXR beside it as `X.exr` (the HDR result is always written).
    /// Any other extension is refused, so the EXR and the PNG never share a path.
    pub fn set_path(&mut self, path: &Path) -> Result<(), String> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("exr") => self.exr = path.to_path_buf(),
            Some("png") => {
                self.exr = path.with_extension("exr");
                self.png = true;
            }
            _ => {
                return Err(format!(
                    "{}: an output must end in .exr (EXR, and a PNG beside it) or .png (PNG, and the EXR beside it)",
                    path.display()
                ));
            }
        }
        Ok(())
    }

    /// The stem-derived path `<stem><suffix>` beside the EXR (e.g. `_false.png`).
    pub fn beside(&self, suffix: &str) -> PathBuf {
        let stem = self
            .exr
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        self.exr.with_file_name(format!("{stem}{suffix}"))
    }

    /// `<stem>_noisy.exr` beside the EXR: the undenoised image of a denoised render.
    pub fn noisy_exr(&self) -> PathBuf {
        self.beside("_noisy.exr")
    }

    /// Every file a render with `settings` writes: the EXR; the PNG (same stem) when
    /// `png` is on; `<stem>_records.png` and `<stem>_surface_records.png` (the cached
    /// method's record pictures, when asked for); `<stem>_false.png` (false-colour
    /// luminance) when `false_colour` is on; `<stem>_luminance.png` (false-colour
    /// luminance in cd/m²) when `luminance` is on; `<stem>_noisy.exr` (the undenoised
    /// image) with `denoise` on.
    pub fn files(&self, settings: &RenderSettings) -> Vec<(OutputKind, PathBuf)> {
        let mut v = vec![(OutputKind::Exr, self.exr.clone())];
        if settings.denoise {
            v.push((OutputKind::Noisy, self.noisy_exr()));
        }
        if self.png {
            v.push((OutputKind::Png, self.exr.with_extension("png")));
        }
        if settings.method == Method::Cached && settings.cache.record_image {
            v.push((OutputKind::Records, self.beside("_records.png")));
            if settings.cache.surfaces != super::SurfaceMethod::Path {
                v.push((
                    OutputKind::SurfaceRecords,
                    self.beside("_surface_records.png"),
                ));
            }
        }
        if self.false_colour {
            v.push((OutputKind::FalseColour, self.beside("_false.png")));
        }
        if self.luminance {
            v.push((OutputKind::Luminance, self.beside("_luminance.png")));
        }
        for (kind, suffix) in fire_outputs(self.visibility_map, self.slice, self.legibility) {
            v.push((kind, self.beside(suffix)));
        }
        v
    }

    /// [`OutputSettings::files`], each with `key` (where the output path came from, e.g.
    /// `-o`), for [`crate::film::check_outputs`].
    pub fn keyed_files(&self, settings: &RenderSettings, key: &str) -> Vec<(String, PathBuf)> {
        self.files(settings)
            .into_iter()
            .map(|(_, p)| (key.to_string(), p))
            .collect()
    }
}

/// The fire-safety files of a render beside its EXR, as `(kind, suffix)`: the
/// visibility map's PNG, the slice's EXR and PNG, the legibility sidecar, for the
/// outputs switched on.
pub fn fire_outputs(map: bool, slice: bool, legibility: bool) -> Vec<(OutputKind, &'static str)> {
    let mut v = Vec::new();
    if map {
        v.push((OutputKind::VisibilityPng, "_visibility.png"));
    }
    if slice {
        v.push((OutputKind::SliceExr, "_slice.exr"));
        v.push((OutputKind::SlicePng, "_slice.png"));
    }
    if legibility {
        v.push((OutputKind::Legibility, "_legibility.json"));
    }
    v
}

/// One kind of file a render writes ([`OutputSettings::files`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputKind {
    /// The linear HDR image with its AOV layers and metadata (denoised with `denoise`).
    Exr,
    /// The undenoised linear HDR image of a denoised render, with the same layers.
    Noisy,
    /// The image tone-mapped to 8-bit sRGB.
    Png,
    /// The volume records' positions over the render in grey.
    Records,
    /// The surface records' positions over the render in grey.
    SurfaceRecords,
    /// False-colour luminance with a legend.
    FalseColour,
    /// False-colour luminance in cd/m² on a log scale, with a legend in cd/m².
    Luminance,
    /// False-colour visibility distance S = C/K with a legend.
    VisibilityPng,
    /// The slice of K(x) and C/K(x) (EXR layers).
    SliceExr,
    /// The slice's visibility C/K(x) in false colour.
    SlicePng,
    /// The sign legibility (JSON).
    Legibility,
}

impl Scene {
    /// Checks, before any work, that every output of rendering this scene may be written
    /// ([`crate::film::check_outputs`]): none is one of [`Scene::inputs`], a folder or a
    /// special file, two never coincide, and each folder exists and is writable. `key`
    /// names where the output path came from (e.g. `-o`, `render.output`).
    pub fn check_outputs(&self, key: &str) -> Result<(), crate::film::FilmError> {
        crate::film::check_outputs(&self.output.keyed_files(&self.settings, key), &self.inputs)
    }
}
