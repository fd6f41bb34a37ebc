//! The files of a sequence: what each frame writes, what the sequence reads, which
//! frames are done, and the temp files a killed run left behind.

use super::Plan;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The files a frame's render writes (EXR, and PNG / false-colour PNG / luminance PNG /
/// the undenoised `_noisy.exr` if enabled).
pub fn frame_outputs(plan: &Plan, frame: i64) -> Vec<PathBuf> {
    let exr = plan.output.path_for(frame).expect("numbered output");
    let r = plan.spec.render.clone().unwrap_or_default();
    let mut v = vec![exr.clone()];
    if r.png.unwrap_or(true) {
        v.push(exr.with_extension("png"));
    }
    let stem = exr
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    if r.false_colour.unwrap_or(false) {
        v.push(exr.with_file_name(format!("{stem}_false.png")));
    }
    if r.luminance.unwrap_or(false) {
        v.push(exr.with_file_name(format!("{stem}_luminance.png")));
    }
    if r.denoise.unwrap_or(false) {
        v.push(exr.with_file_name(format!("{stem}_noisy.exr")));
    }
    let map = plan
        .spec
        .visibility
        .as_ref()
        .is_some_and(|v| v.map.unwrap_or(true));
    let slice = plan
        .spec
        .visibility
        .as_ref()
        .is_some_and(|v| v.slice_axis.is_some());
    for (_, suffix) in crate::scene::fire_outputs(map, slice, plan.spec.legibility_on()) {
        v.push(exr.with_file_name(format!("{stem}{suffix}")));
    }
    v
}

/// The files the legibility curve of a sequence is written to: `legibility.csv` and
/// `legibility.png` in the frames' folder (`None` when the scene marks no sign).
pub fn legibility_outputs(plan: &Plan) -> Option<(PathBuf, PathBuf)> {
    if !plan.spec.legibility_on() {
        return None;
    }
    let any = plan.output.path_for(0).expect("numbered output");
    let dir = any.parent().map(Path::to_path_buf).unwrap_or_default();
    Some((dir.join("legibility.csv"), dir.join("legibility.png")))
}

/// Every file a sequence reads: the scene file, every step of every series found on disk
/// (not only this run's), the other volumes' files, the glTF files and what they
/// reference, and the lights' IES profiles.
pub fn sequence_inputs(plan: &Plan) -> Vec<PathBuf> {
    let base = plan.scene_path.parent().unwrap_or(Path::new(""));
    let mut inputs = vec![plan.scene_path.clone()];
    for (v, series) in plan.spec.volumes.iter().zip(&plan.patterns) {
        match series {
            Some((_, found)) => inputs.extend(found.values().map(|p| base.join(p))),
            None => inputs.push(base.join(&v.file)),
        }
    }
    for s in &plan.spec.surfaces {
        let file = base.join(&s.file);
        inputs.extend(crate::surface::referenced_files(&file));
        inputs.push(file);
    }
    for l in plan.spec.lights.iter().flatten() {
        if let Some(ies) = l.ies_file() {
            inputs.push(base.join(ies));
        }
    }
    inputs
}

/// A frame is done when every output exists and its EXR header reads.
pub fn frame_done(outputs: &[PathBuf]) -> bool {
    outputs.iter().all(|p| p.is_file()) && crate::film::read_exr_metadata(&outputs[0]).is_ok()
}

/// Removes temp files (`.NAME.tmpPID.N`, see [`crate::film::temp_path_for`]) of our
/// outputs left by a killed run: only for processes that no longer exist (Linux /proc).
pub fn remove_stale_temps(outputs: &[PathBuf]) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    if !Path::new("/proc/self").exists() {
        return removed;
    }
    let mut by_dir: BTreeMap<PathBuf, Vec<String>> = BTreeMap::new();
    for o in outputs {
        let dir = o.parent().map(Path::to_path_buf).unwrap_or_default();
        if let Some(n) = o.file_name() {
            by_dir
                .entry(dir)
                .or_default()
                .push(n.to_string_lossy().into_owned());
        }
    }
    let me = std::process::id();
    for (dir, names) in by_dir {
        let list = if dir.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            dir.clone()
        };
        let Ok(entries) = std::fs::read_dir(&list) else {
            continue;
        };
        let names: std::collections::HashSet<String> = names.into_iter().collect();
        for e in entries.flatten() {
            let f = e.file_name().to_string_lossy().into_owned();
            let Some(rest) = f.strip_prefix('.') else {
                continue;
            };
            let Some(pos) = rest.rfind(".tmp") else {
                continue;
            };
            if !names.contains(&rest[..pos]) {
                continue;
            }
            let Some(pid) = rest[pos + 4..]
                .split('.')
                .next()
                .and_then(|p| p.parse::<u32>().ok())
            else {
                continue;
            };
            if pid != me && !Path::new(&format!("/proc/{pid}")).exists() {
                let p = dir.join(&f);
                if std::fs::remove_file(&p).is_ok() {
                    removed.push(p);
                }
            }
        }
    }
    removed
}
