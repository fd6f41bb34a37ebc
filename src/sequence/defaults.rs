//! Choices a sequence makes once for every frame, so that nothing flickers or jumps from
//! a per-frame choice: the automatic extinction scale and the default camera framing.

use super::pattern::Pattern;
use crate::scene::{Scene, SceneFile};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Fixes the extinction scale of every series volume that gives neither `density_scale`
/// nor σ_s/σ_a: the automatic scale ([`crate::scene::auto::auto_density_scale`]) is
/// chosen once, from the series' first step on disk, and written into `spec`, so every
/// frame (in any shard, in any run that finds the same first step) uses the same scale
/// and the smoke does not flicker from a per-frame choice. Returns the notes to print.
pub(super) fn fix_density_scales(
    spec: &mut SceneFile,
    patterns: &[Option<(Pattern, BTreeMap<i64, PathBuf>)>],
    scene_path: &Path,
) -> Result<Vec<String>, String> {
    let mut notes = Vec::new();
    for (n, series) in patterns.iter().enumerate() {
        let Some((_, found)) = series else {
            continue;
        };
        let v = &spec.volumes[n];
        if v.density_scale.is_some() || v.sigma_s.is_some() || v.sigma_a.is_some() {
            continue;
        }
        let Some((step, file)) = found.iter().next() else {
            continue;
        };
        let mut probe = v.clone();
        probe.file = file.clone();
        let one = SceneFile {
            volumes: vec![probe],
            ..Default::default()
        };
        let scene = Scene::build(one, scene_path).map_err(|e| e.to_string())?;
        let k = scene.media[0].sigma_t_scale.x;
        spec.volumes[n].density_scale = Some(k);
        for note in scene.notes {
            notes.push(format!(
                "{note} (chosen once, from step {step}, for every frame)"
            ));
        }
    }
    Ok(notes)
}

/// Fixes the default camera of a sequence with no camera position and no camera path:
/// the framing of the first step on disk of every series ([`crate::scene::Camera::framing_points`]),
/// written into `spec`, so the view does not jump as the smoke grows. Returns the note.
pub(super) fn fix_default_camera(
    spec: &mut SceneFile,
    patterns: &[Option<(Pattern, BTreeMap<i64, PathBuf>)>],
    scene_path: &Path,
) -> Result<Vec<String>, String> {
    let given = spec
        .camera
        .as_ref()
        .is_some_and(|c| c.position.is_some() || c.look_at.is_some());
    if given {
        return Ok(Vec::new());
    }
    let mut probe = spec.clone();
    probe.sequence = None;
    for (v, series) in probe.volumes.iter_mut().zip(patterns) {
        if let Some((_, found)) = series
            && let Some(file) = found.values().next()
        {
            v.file = file.clone();
        }
    }
    let scene = Scene::build(probe, scene_path).map_err(|e| e.to_string())?;
    let c = &scene.camera;
    let cam = spec.camera.get_or_insert_with(Default::default);
    cam.position = Some(c.position.to_array());
    cam.look_at = Some(c.look_at.to_array());
    // The framing was fitted to this image shape (chosen from the smoke's when unset).
    cam.resolution.get_or_insert([c.width, c.height]);
    Ok(vec![format!(
        "camera framed once, on the first step of the sequence, for every frame: position {:?} look_at {:?} (set [camera] position and look_at to choose)",
        c.position.to_array(),
        c.look_at.to_array()
    )])
}
