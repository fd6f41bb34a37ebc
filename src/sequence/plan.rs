//! The plan of a sequence, checked before anything renders: the volume series found on
//! disk, the frames of this run and the simulation steps each one shows, the output
//! pattern, the camera path and the light tracks.

use super::defaults::{fix_default_camera, fix_density_scales};
use super::path::{CameraKey, CameraPath, LightTrack};
use super::pattern::Pattern;
use super::shard::{self, Shard};
use super::{SequenceArgs, TimeMap};
use crate::scene::SceneFile;
use glam::Vec3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The steps (and weight) one frame needs.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameSteps {
    pub frame: i64,
    pub time: f64,
    pub a: i64,
    /// `Some((b, w))` for a linear blend with weight `w` in (0, 1).
    pub b: Option<(i64, f32)>,
}

/// Maps frame `f` to simulation steps.
pub fn steps_for(f: i64, first: i64, start_step: f64, per_frame: f64, map: TimeMap) -> FrameSteps {
    let s = start_step + (f - first) as f64 * per_frame;
    let a = (s + 1e-9).floor();
    let w = s - a;
    let b = (map == TimeMap::Linear && w > 1e-6).then_some((a as i64 + 1, w as f32));
    FrameSteps {
        frame: f,
        time: s,
        a: a as i64,
        b,
    }
}

/// A planned sequence, checked before anything renders.
pub struct Plan {
    pub spec: SceneFile,
    /// Choices made for the user (automatic extinction scales), for the log.
    pub notes: Vec<String>,
    pub scene_path: PathBuf,
    /// Per `[[volume]]`: its pattern, if it is a series.
    pub patterns: Vec<Option<(Pattern, BTreeMap<i64, PathBuf>)>>,
    /// Every frame of the sequence (after `--frames`), and this shard's.
    pub all_frames: Vec<i64>,
    pub frames: Vec<FrameSteps>,
    /// Every frame of the sequence before `--frames`, and their steps (the temporal
    /// cache's key frames are laid on this list, and it evaluates its records at frames
    /// other shards or runs render).
    pub sequence_frames: Vec<i64>,
    pub all_steps: Vec<FrameSteps>,
    pub output: Pattern,
    /// The output pattern as written.
    pub output_text: String,
    pub camera: Option<CameraPath>,
    pub lights: Vec<LightTrack>,
    pub vary_seed: bool,
    pub fps: f64,
}

/// The scene file at `path`, parsed; the error names the file.
fn read_spec(path: &Path) -> Result<SceneFile, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read the scene file: {e}", path.display()))?;
    toml::from_str(&text).map_err(|e| format!("{}: {}", path.display(), e.to_string().trim_end()))
}

/// Reads and checks a sequence: patterns, frames, shard, missing steps, camera path.
pub fn plan(args: &SequenceArgs) -> Result<Plan, String> {
    let spec = read_spec(&args.scene)?;
    let src = args.scene.display().to_string();
    let seq = spec.sequence.clone().unwrap_or_default();
    let base = args
        .scene
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let resolve = |p: &Path| {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            base.join(p)
        }
    };
    let mut patterns = Vec::new();
    for (n, v) in spec.volumes.iter().enumerate() {
        let full = resolve(&v.file);
        let text = full
            .to_str()
            .ok_or_else(|| format!("{src}: volume[{n}].file is not valid UTF-8"))?;
        let p = Pattern::parse(text).map_err(|e| format!("{src}: volume[{n}].file: {e}"))?;
        if p.is_series() {
            let found = p
                .scan(text)
                .map_err(|e| format!("{src}: volume[{n}].file: {e}"))?;
            patterns.push(Some((p, found)));
        } else {
            patterns.push(None);
        }
    }
    let Some(first_series) = patterns.iter().flatten().next() else {
        return Err(format!(
            "{src}: no [[volume]] file is a pattern: give e.g. file = \"data/fluid_data_####.vdb\" (or %04d, or a glob *)"
        ));
    };
    let (first, last) = match seq.frames {
        Some([a, b]) => (a, b),
        None => {
            let found = &first_series.1;
            match (found.keys().next(), found.keys().next_back()) {
                (Some(&a), Some(&b)) => (a, b),
                _ => {
                    return Err(format!(
                        "{src}: no file matches the volume pattern {} (and sequence.frames is not given)",
                        display_pattern(first_series)
                    ));
                }
            }
        }
    };
    let step = seq.step.unwrap_or(1);
    let mut all = shard::frame_list(first, last, step).map_err(|e| format!("{src}: {e}"))?;
    let whole = all.clone();
    if let Some(r) = &args.frames {
        let (a, b) = shard::parse_frames(r)?;
        all.retain(|f| (a..=b).contains(f));
        if all.is_empty() {
            return Err(format!(
                "--frames {r}: no frame of the sequence ({first}-{last} step {step}) lies in it"
            ));
        }
    }
    let shard = match &args.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    let mine = if args.shard_mode == super::ShardMode::Blocks {
        shard.select_blocks(&all)
    } else {
        shard.select(&all)
    };
    let map = seq.time_map.unwrap_or_default();
    let start_step = seq.start_step.unwrap_or(first as f64);
    let per_frame = seq.steps_per_frame.unwrap_or(1.0);
    if !start_step.is_finite() || !(0.0..=1e9).contains(&start_step) {
        return Err(format!(
            "{src}: sequence.start_step must be within [0, 1e9] (got {start_step})"
        ));
    }
    if !per_frame.is_finite() || !(0.0..=1e6).contains(&per_frame) {
        return Err(format!(
            "{src}: sequence.steps_per_frame must be within [0, 1e6] (got {per_frame})"
        ));
    }
    let frames: Vec<FrameSteps> = mine
        .iter()
        .map(|&f| steps_for(f, first, start_step, per_frame, map))
        .collect();
    // Missing steps, all reported at once.
    let mut missing = Vec::new();
    for fs in &frames {
        let mut steps = vec![fs.a];
        if let Some((b, _)) = fs.b {
            steps.push(b);
        }
        for s in steps {
            for (n, series) in patterns.iter().enumerate() {
                let Some((p, found)) = series else { continue };
                if !found.contains_key(&s) {
                    let file = p
                        .path_for(s)
                        .map(|p| p.display().to_string())
                        .unwrap_or_else(|| {
                            format!(
                                "a file numbered {s} matching {}",
                                display_pattern(series.as_ref().unwrap())
                            )
                        });
                    missing.push(format!(
                        "frame {} needs step {s} of volume[{n}]: {file} is missing",
                        fs.frame
                    ));
                }
            }
        }
    }
    if !missing.is_empty() {
        let n = missing.len();
        let shown: Vec<String> = missing.into_iter().take(20).collect();
        return Err(format!(
            "{src}: {n} missing time step file(s):\n  {}{}",
            shown.join("\n  "),
            if n > 20 { "\n  ..." } else { "" }
        ));
    }
    let out_text = seq
        .output
        .clone()
        .unwrap_or_else(|| "frames/frame_####.exr".into());
    let output = Pattern::parse(&out_text).map_err(|e| format!("{src}: sequence.output: {e}"))?;
    match &output {
        Pattern::Numbered { suffix, .. } if suffix.to_ascii_lowercase().ends_with(".exr") => {}
        _ => {
            return Err(format!(
                "{src}: sequence.output must be a numbered .exr pattern such as frames/frame_####.exr (got '{out_text}')"
            ));
        }
    }
    // Camera path.
    let default_fov = spec.camera.as_ref().and_then(|c| c.fov).unwrap_or(40.0);
    let camera = match (&seq.camera_csv, seq.camera.is_empty()) {
        (Some(_), false) => {
            return Err(format!(
                "{src}: give sequence.camera_csv or [[sequence.camera]] keys, not both"
            ));
        }
        (Some(csv), true) => {
            let p = resolve(csv);
            let text = std::fs::read_to_string(&p)
                .map_err(|e| format!("{}: cannot read the camera path: {e}", p.display()))?;
            Some(CameraPath::from_csv(&text, &p.display().to_string())?)
        }
        (None, false) => {
            let keys: Vec<CameraKey> = seq
                .camera
                .iter()
                .map(|k| CameraKey {
                    time: k.time,
                    position: Vec3::from_array(k.position),
                    look_at: Vec3::from_array(k.look_at),
                    fov: k.fov.unwrap_or(default_fov),
                })
                .collect();
            Some(CameraPath::new(&keys).map_err(|e| format!("{src}: {e}"))?)
        }
        (None, true) => None,
    };
    // Light tracks.
    let nlights = spec.lights.as_ref().map_or(0, Vec::len);
    let mut tracks: BTreeMap<usize, LightTrack> = BTreeMap::new();
    for (n, k) in seq.light.iter().enumerate() {
        if k.light >= nlights {
            return Err(format!(
                "{src}: sequence.light[{n}].light = {}: the scene has {nlights} [[light]] table(s) (indices from 0)",
                k.light
            ));
        }
        let t = tracks.entry(k.light).or_insert_with(|| LightTrack {
            light: k.light,
            positions: k.position.map(|_| Vec::new()),
            intensities: k.intensity.map(|_| Vec::new()),
            ..Default::default()
        });
        if t.positions.is_some() != k.position.is_some()
            || t.intensities.is_some() != k.intensity.is_some()
            || (k.position.is_none() && k.intensity.is_none())
        {
            return Err(format!(
                "{src}: sequence.light[{n}]: every key of light {} must give the same fields (position and/or intensity)",
                k.light
            ));
        }
        t.times.push(k.time);
        if let (Some(v), Some(p)) = (&mut t.positions, k.position) {
            v.push(Vec3::from_array(p));
        }
        if let (Some(v), Some(i)) = (&mut t.intensities, k.intensity) {
            v.push(i.vec3());
        }
    }
    let lights: Vec<LightTrack> = tracks.into_values().collect();
    for t in &lights {
        t.check().map_err(|e| format!("{src}: {e}"))?;
    }
    let fps = seq.fps.unwrap_or(24.0);
    if !fps.is_finite() || !(0.01..=1000.0).contains(&fps) {
        return Err(format!(
            "{src}: sequence.fps must be within [0.01, 1000] (got {fps})"
        ));
    }
    let mut spec = spec;
    let mut notes = fix_density_scales(&mut spec, &patterns, &args.scene)?;
    if camera.is_none() {
        notes.extend(fix_default_camera(&mut spec, &patterns, &args.scene)?);
    }
    Ok(Plan {
        spec,
        notes,
        scene_path: args.scene.clone(),
        patterns,
        all_steps: whole
            .iter()
            .map(|&f| steps_for(f, first, start_step, per_frame, map))
            .collect(),
        sequence_frames: whole,
        all_frames: all,
        frames,
        output,
        output_text: out_text,
        camera,
        lights,
        vary_seed: seq.vary_seed.unwrap_or(false),
        fps,
    })
}

/// A series' pattern as written, with `#` for the frame number.
fn display_pattern(s: &(Pattern, BTreeMap<i64, PathBuf>)) -> String {
    match &s.0 {
        Pattern::Numbered {
            dir,
            prefix,
            suffix,
            width,
        } => dir
            .join(format!("{prefix}{}{suffix}", "#".repeat((*width).max(1))))
            .display()
            .to_string(),
        Pattern::Glob { dir, name } => dir.join(name).display().to_string(),
        Pattern::Literal(p) => p.display().to_string(),
    }
}
