//! Checks of scene values, input files and grids, the camera's place and the memory a
//! render needs; every error names the key and what is wrong.

use super::{AovKind, Camera, Scene, SceneError, invalid};
use crate::surface::Surfaces;
use crate::volume;
use glam::Vec3;
use std::path::Path;

/// `v` when it is finite and every channel lies within `[lo, hi]`; else an error naming `what`.
pub(super) fn check_rgb(
    path: &Path,
    what: &str,
    v: Vec3,
    lo: f32,
    hi: f32,
) -> Result<Vec3, SceneError> {
    if !v.is_finite() || v.min_element() < lo || v.max_element() > hi {
        return Err(invalid(
            path,
            format!(
                "{what} must be finite and within [{lo}, {hi}] (got {:?})",
                v.to_array()
            ),
        ));
    }
    Ok(v)
}

/// `v` normalised when it is finite and non-zero; else an error naming `what`.
pub(super) fn check_dir(path: &Path, what: &str, v: [f32; 3]) -> Result<Vec3, SceneError> {
    let v = Vec3::from_array(v);
    if !v.is_finite() || v.length() < 1e-12 {
        return Err(invalid(
            path,
            format!(
                "{what} must be a non-zero finite vector (got {:?})",
                v.to_array()
            ),
        ));
    }
    Ok(v.normalize())
}

/// `v` when it is finite and within ±1e7 m of the origin; else an error naming `what`.
pub(super) fn check_point(path: &Path, what: &str, v: [f32; 3]) -> Result<Vec3, SceneError> {
    let v = Vec3::from_array(v);
    if !v.is_finite() || v.abs().max_element() > 1e7 {
        return Err(invalid(
            path,
            format!(
                "{what} must be finite and within ±1e7 m (got {:?})",
                v.to_array()
            ),
        ));
    }
    Ok(v)
}

/// Checks an input file named by scene key `key` (`given` as written, `path` resolved):
/// the error names the key and says what is wrong — empty, missing, a symlink loop, a
/// directory, or unreadable.
pub fn check_input_file(key: &str, given: &Path, path: &Path) -> Result<(), String> {
    if given.as_os_str().is_empty() {
        return Err(format!("{key} is empty: give the path of a file"));
    }
    let shown = path.display();
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => Err(format!("{key} = {shown} is a directory, not a file")),
        Ok(_) => Ok(()),
        Err(e) if is_symlink_loop(&e) => Err(format!(
            "{key} = {shown}: symlink loop (too many levels of symbolic links)"
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(format!("{key} = {shown}: no such file"))
        }
        Err(e) => Err(format!("{key} = {shown}: {e}")),
    }
}

/// Whether `e` is ELOOP (a symlink loop).
fn is_symlink_loop(e: &std::io::Error) -> bool {
    // ELOOP: 40 on Linux, 62 on macOS and the BSDs.
    let eloop = if cfg!(target_os = "linux") { 40 } else { 62 };
    e.raw_os_error() == Some(eloop)
}

/// Refuses grids whose coordinates are too large for f32 lookups: the spacing of
/// f32 numbers at the largest |index| or |world| coordinate must stay below 1/64 voxel.
pub(super) fn check_precision(
    source: &Path,
    what: &str,
    grid: &volume::ScalarGrid,
) -> Result<(), SceneError> {
    let Some((lo, hi)) = grid.active_index_bounds() else {
        return Ok(());
    };
    let max_index = lo.abs().max(hi.abs()).max_element() as f64 + 2.0;
    let index_ulp = max_index * f32::EPSILON as f64;
    let (wlo, whi) = grid.world_bounds().expect("non-empty grid has bounds");
    let max_world = wlo.abs().max(whi.abs()).max_element();
    let voxel = grid.transform().voxel_size().min_element();
    let world_ulp = max_world * f32::EPSILON as f64 / voxel;
    let worst = index_ulp.max(world_ulp);
    if worst > 1.0 / 64.0 {
        return Err(invalid(
            source,
            format!(
                "{what}: grid '{}' has coordinates too large for float precision (index up to {max_index:.0}, world up to {max_world:.1} m with {voxel} m voxels: positions resolve only to {worst:.3} voxel); re-export it near the origin",
                grid.name()
            ),
        ));
    }
    Ok(())
}

/// Refuses a camera inside a closed solid: when rays from the camera in 14
/// directions (axes and diagonals) all hit the back face of a surface.
pub(super) fn check_camera_outside_solids(
    source: &Path,
    camera: &Camera,
    surfaces: &Surfaces,
) -> Result<(), SceneError> {
    if surfaces.is_empty() {
        return Ok(());
    }
    let mut dirs = vec![Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    for n in 0..8 {
        dirs.push(
            Vec3::new(
                if n & 1 == 0 { 1.0 } else { -1.0 },
                if n & 2 == 0 { 1.0 } else { -1.0 },
                if n & 4 == 0 { 1.0 } else { -1.0 },
            )
            .normalize(),
        );
    }
    let mut first = None;
    for d in dirs {
        match surfaces.closest_hit(camera.position, d, 0.0, f32::INFINITY) {
            Some(h) if !h.front_face => first = first.or(Some(h)),
            _ => return Ok(()),
        }
    }
    let h = first.expect("14 back-face hits");
    let mesh = surfaces
        .meshes()
        .iter()
        .find(|m| m.triangles.contains(&h.triangle))
        .map(|m| format!("mesh '{}' of {}", m.name, m.source))
        .unwrap_or_else(|| "a surface".into());
    Err(invalid(
        source,
        format!(
            "camera at {:?} is inside a closed solid ({mesh}): every ray from it hits a back face; move the camera (or flip the normals if this is a room seen from inside)",
            camera.position.to_array()
        ),
    ))
}

/// Bytes the renderer may allocate: half of the smaller of the physical memory
/// (`MemTotal` of /proc/meminfo) and the cgroup memory limit, or 8 GiB when neither can
/// be read.
pub fn memory_limit_bytes() -> u64 {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let mut limit = read("/proc/meminfo").and_then(|m| {
        m.lines()
            .find_map(|l| l.strip_prefix("MemTotal:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            .map(|kib| kib * 1024)
    });
    for p in [
        "/sys/fs/cgroup/memory.max",
        "/sys/fs/cgroup/memory/memory.limit_in_bytes",
    ] {
        if let Some(v) = read(p).and_then(|t| t.trim().parse::<u64>().ok()) {
            limit = Some(limit.map_or(v, |l| l.min(v)));
        }
    }
    limit.map_or(8 << 30, |l| l / 2)
}

/// Refuses a `width`×`height` render with `aovs` (and `denoise`) that would allocate more
/// than [`memory_limit_bytes`] (estimated by [`render_memory_bytes`]), with both figures.
pub fn check_render_memory(
    width: u32,
    height: u32,
    aovs: &[AovKind],
    denoise: bool,
) -> Result<(), String> {
    let need = render_memory_bytes(width, height, aovs, denoise);
    let limit = memory_limit_bytes();
    if need > limit {
        let gb = |b: u64| b as f64 / 1e9;
        return Err(format!(
            "a {width}x{height} render needs at least {:.1} GB, more than the {:.1} GB allowed (half of this machine's memory limit); lower the resolution",
            gb(need),
            gb(limit)
        ));
    }
    Ok(())
}

/// Bytes a render of `width`×`height` pixels with `aovs` allocates, at least: per pixel,
/// the tiles' beauty and first-hit buffers (44 B), the assembled copies (44 B), the AOV
/// layers copied into the image and encoded (2 × 4 B per channel) and the beauty's EXR
/// and PNG encodings (16 B); with `denoise`, also the feature images (24 B), the filter's
/// input and output copies (24 B), and the denoised image with its two feature layers,
/// held and encoded (2 × 36 B), and the AOV layers copied into it (4 B per channel); the
/// filter's own working memory is not counted.
pub fn render_memory_bytes(width: u32, height: u32, aovs: &[AovKind], denoise: bool) -> u64 {
    let channels: u64 = aovs
        .iter()
        .map(|a| match a {
            AovKind::Depth | AovKind::Transmittance => 1,
            AovKind::Albedo | AovKind::Normal => 3,
        })
        .sum();
    let denoise_bytes = if denoise {
        24 + 24 + 72 + 4 * channels
    } else {
        0
    };
    u64::from(width) * u64::from(height) * (44 + 44 + 8 * channels + 16 + denoise_bytes)
}

impl Scene {
    /// Refuses a resolution whose render would allocate more than [`memory_limit_bytes`]
    /// (estimated by [`render_memory_bytes`]), with both figures.
    pub fn check_memory(&self) -> Result<(), String> {
        check_render_memory(
            self.camera.width,
            self.camera.height,
            &self.output.aovs,
            self.settings.denoise,
        )
    }
}
