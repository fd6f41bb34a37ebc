//! Frame sequences: simulation time steps rendered along a camera path, resumable
//! and shardable (`fumee sequence`), plus a temporal-flicker metric (`fumee flicker`).
//!
//! * The `[[volume]] file` of a sequence scene is a pattern ([`pattern`]): `####`,
//!   `%04d` or a glob. Output frame `f` shows simulation time
//!   `s(f) = start_step + (f − first_frame) · steps_per_frame`: `hold` takes step
//!   `⌊s⌋`, `linear` blends steps `⌊s⌋` and `⌊s⌋ + 1` with weight `s − ⌊s⌋`
//!   ([`crate::volume::blend`]).
//! * Time unit of every key: output frame numbers.
//! * Each frame is written atomically (EXR, then PNG, via
//!   [`crate::integrator::write_outputs`]); a frame is done when all its files exist,
//!   and is skipped on a rerun unless `force`.
//! * Sharding: round-robin by position ([`shard`]).

pub mod flicker;
pub mod path;
pub mod pattern;
pub mod shard;
pub mod signal;

use crate::scene::{Camera, Light, Scene, SceneFile, file::Rgb};
use glam::Vec3;
use path::{CameraKey, CameraPath, LightTrack};
use pattern::Pattern;
use serde::Deserialize;
use shard::Shard;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How output frames map to simulation steps.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum TimeMap {
    /// Step `⌊s⌋` (the last step at or before the frame's time).
    #[default]
    Hold,
    /// `(1−w)·step ⌊s⌋ + w·step ⌊s⌋+1`, `w = s − ⌊s⌋`.
    Linear,
}

/// `[[sequence.camera]]`: a camera keyframe.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraKeySpec {
    /// Output frame number (may be fractional).
    pub time: f64,
    #[serde(deserialize_with = "crate::scene::file::exact::array")]
    pub position: [f32; 3],
    #[serde(deserialize_with = "crate::scene::file::exact::array")]
    pub look_at: [f32; 3],
    /// Vertical fov, degrees (default: `[camera] fov`, else 40).
    pub fov: Option<f32>,
}

/// `[[sequence.light]]`: a keyframe of light `light` (index into `[[light]]`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightKeySpec {
    pub light: usize,
    pub time: f64,
    /// Point and spot lights.
    #[serde(default, deserialize_with = "crate::scene::file::exact::option")]
    pub position: Option<[f32; 3]>,
    /// W/sr for point and spot lights, W/m² (irradiance) for a sun.
    pub intensity: Option<Rgb>,
}

/// `[sequence]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceSpec {
    /// First and last output frame, inclusive (default: the steps found on disk).
    #[serde(default, deserialize_with = "crate::scene::file::exact::option")]
    pub frames: Option<[i64; 2]>,
    /// Render every `step`-th frame (default 1).
    pub step: Option<i64>,
    pub time_map: Option<TimeMap>,
    /// Simulation step shown at the first frame (default: the first frame's number).
    pub start_step: Option<f64>,
    /// Simulation steps per output frame (default 1; 0.5 = slow motion).
    pub steps_per_frame: Option<f64>,
    /// Output pattern (default `frames/frame_####.exr`, relative to the current folder).
    pub output: Option<String>,
    /// Frames per second of the `--video` (default 24).
    pub fps: Option<f64>,
    /// Seed of frame f = render.seed + f (default false: the same seed every frame).
    pub vary_seed: Option<bool>,
    /// CSV camera path `time,px,py,pz,lx,ly,lz,fov` (relative to the scene file).
    pub camera_csv: Option<PathBuf>,
    #[serde(default)]
    pub camera: Vec<CameraKeySpec>,
    #[serde(default)]
    pub light: Vec<LightKeySpec>,
}

/// Command-line options of `fumee sequence`.
#[derive(Clone, Debug, Default)]
pub struct SequenceArgs {
    pub scene: PathBuf,
    pub frames: Option<String>,
    pub shard: Option<String>,
    /// `--shard-mode blocks`: contiguous blocks instead of round-robin ([`shard`]).
    pub shard_blocks: bool,
    pub force: bool,
    pub spp: Option<u32>,
    pub resolution: Option<(u32, u32)>,
    pub seed: Option<u64>,
    pub threads: Option<usize>,
    pub video: Option<PathBuf>,
    /// Print the plan (frames, steps, files) and render nothing.
    pub dry_run: bool,
}

/// Exit codes.
pub const EXIT_OK: u8 = 0;
pub const EXIT_BAD_INPUT: u8 = 2;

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
    pub output: Pattern,
    /// The output pattern as written.
    pub output_text: String,
    pub camera: Option<CameraPath>,
    pub lights: Vec<LightTrack>,
    pub vary_seed: bool,
    pub fps: f64,
}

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
    let mine = if args.shard_blocks {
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

/// Fixes the extinction scale of every series volume that gives neither `density_scale`
/// nor σ_s/σ_a: the automatic scale ([`crate::scene::auto::auto_density_scale`]) is
/// chosen once, from the series' first step on disk, and written into `spec`, so every
/// frame (in any shard, in any run that finds the same first step) uses the same scale
/// and the smoke does not flicker from a per-frame choice. Returns the notes to print.
fn fix_density_scales(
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
/// the framing of the first step on disk of every series ([`Camera::framing_points`]),
/// written into `spec`, so the view does not jump as the smoke grows. Returns the note.
fn fix_default_camera(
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
    Ok(vec![format!(
        "camera framed once, on the first step of the sequence, for every frame: position {:?} look_at {:?} (set [camera] position and look_at to choose)",
        c.position.to_array(),
        c.look_at.to_array()
    )])
}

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

/// The files a frame's render writes (EXR, and PNG / false-colour PNG if enabled).
pub fn frame_outputs(plan: &Plan, frame: i64) -> Vec<PathBuf> {
    let exr = plan.output.path_for(frame).expect("numbered output");
    let r = plan.spec.render.clone().unwrap_or_default();
    let mut v = vec![exr.clone()];
    if r.png.unwrap_or(true) {
        v.push(exr.with_extension("png"));
    }
    if r.false_colour.unwrap_or(false) {
        let stem = exr
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        v.push(exr.with_file_name(format!("{stem}_false.png")));
    }
    v
}

/// Every file a sequence reads: the scene file, every step of every series found on disk
/// (not only this run's), the other volumes' files, the glTF files and what they reference.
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

/// Builds frame `fs`'s scene: the step files, the blend, camera, lights, overrides.
pub fn build_frame(plan: &Plan, args: &SequenceArgs, fs: &FrameSteps) -> Result<Scene, String> {
    let with_step = |step: i64, surfaces: bool| -> Result<Scene, String> {
        let mut spec = plan.spec.clone();
        spec.sequence = None;
        for (v, series) in spec.volumes.iter_mut().zip(&plan.patterns) {
            if let Some((_, found)) = series {
                v.file = found[&step].clone();
            }
        }
        if !surfaces {
            spec.surfaces.clear();
            spec.quads.clear();
        }
        Scene::build(spec, &plan.scene_path).map_err(|e| e.to_string())
    };
    let mut scene = with_step(fs.a, true)?;
    if let Some((b, w)) = fs.b {
        let other = with_step(b, false)?;
        scene.inputs.extend(other.inputs.iter().cloned());
        for (n, series) in plan.patterns.iter().enumerate() {
            if series.is_none() {
                continue;
            }
            let (ma, mb) = (&scene.media[n], &other.media[n]);
            let density = crate::volume::blend(&ma.density, &mb.density, w)
                .map_err(|e| format!("frame {}: {e}", fs.frame))?;
            let emission = match (&ma.emission, &mb.emission) {
                (Some(ea), Some(eb)) => Some(crate::medium::Emission {
                    grid: crate::volume::blend(&ea.grid, &eb.grid, w)
                        .map_err(|e| format!("frame {}: {e}", fs.frame))?,
                    scale: ea.scale,
                }),
                _ => None,
            };
            scene.media[n] = crate::medium::Medium::new(
                format!(
                    "{} ({:.3}·step {} + {:.3}·step {b})",
                    ma.name,
                    1.0 - w,
                    fs.a,
                    w
                ),
                density,
                ma.sigma_t_scale,
                ma.sigma_s_scale,
                ma.g,
                emission,
            );
        }
    }
    // Camera.
    let c = scene.camera.clone();
    let (w, h) = args.resolution.unwrap_or((c.width, c.height));
    let (pos, look, fov) = match &plan.camera {
        Some(path) => path.at(fs.frame as f64),
        None => (c.position, c.look_at, c.fov.to_degrees()),
    };
    scene.camera = Camera::new(pos, look, c.up, fov, w, h, c.filter)
        .map_err(|e| format!("frame {}: camera: {e}", fs.frame))?;
    scene.check_memory()?;
    // Lights.
    for t in &plan.lights {
        let (p, i) = t.at(fs.frame as f64);
        match &mut scene.lights.lights[t.light] {
            Light::Point {
                position,
                intensity,
                ..
            }
            | Light::Spot {
                position,
                intensity,
                ..
            } => {
                if let Some(p) = p {
                    *position = p;
                }
                if let Some(i) = i {
                    *intensity = i;
                }
            }
            Light::Sun { irradiance, .. } if p.is_none() => {
                if let Some(i) = i {
                    *irradiance = i;
                }
            }
            _ => {
                return Err(format!(
                    "sequence.light: light {} cannot be animated this way (position and intensity for point and spot lights, intensity for a sun)",
                    t.light
                ));
            }
        }
    }
    if !plan.lights.is_empty() {
        // Light selection follows the animated intensities.
        scene.lights.finalize(&scene.surfaces);
    }
    if let Some(n) = args.spp {
        scene.settings.spp = n;
    }
    if let Some(s) = args.seed {
        scene.settings.seed = s;
    }
    if plan.vary_seed {
        scene.settings.seed = scene.settings.seed.wrapping_add(fs.frame as u64);
    }
    if let Some(t) = args.threads {
        scene.settings.threads = Some(t);
    }
    scene.output.exr = plan.output.path_for(fs.frame).expect("numbered output");
    Ok(scene)
}

/// Totals of a run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Summary {
    pub rendered: usize,
    pub skipped: usize,
    pub failed: usize,
    pub seconds: f64,
}

/// `fumee sequence`: returns the exit code (0, or 2 for bad input / failed frames).
pub fn run(args: &SequenceArgs) -> u8 {
    let fail = |m: String| {
        eprintln!("error: {m}");
        EXIT_BAD_INPUT
    };
    if args.spp.is_some_and(|n| n == 0 || n > 1_000_000) {
        return fail(format!(
            "--spp must be in [1, 1000000] (got {})",
            args.spp.unwrap()
        ));
    }
    if let Some(t) = args.threads {
        if let Err(m) = crate::scene::check_threads("--threads", t) {
            return fail(m);
        }
        if let Some(w) = crate::scene::threads_warning("--threads", t) {
            eprintln!("warning: {w}");
        }
    }
    if let Some((w, h)) = args.resolution
        && (w == 0 || h == 0 || w > 65536 || h > 65536)
    {
        return fail(format!(
            "--resolution must be within 1x1 and 65536x65536 (got {w}x{h})"
        ));
    }
    let plan = match plan(args) {
        Ok(p) => p,
        Err(e) => return fail(e),
    };
    if let Some((w, h)) = args.resolution {
        let names = plan.spec.render.as_ref().and_then(|r| r.aovs.as_deref());
        let aovs = crate::scene::named_aovs(names);
        if let Err(m) = crate::scene::check_render_memory(w, h, &aovs) {
            return fail(format!("--resolution {w}x{h}: {m}"));
        }
    }
    if args.video.is_some() && !ffmpeg_available() {
        return fail(
            "--video needs ffmpeg, which is not installed (Debian: apt-get install ffmpeg); drop --video to render the frames only"
                .into(),
        );
    }
    if args.video.is_some()
        && !plan
            .spec
            .render
            .as_ref()
            .and_then(|r| r.png)
            .unwrap_or(true)
    {
        return fail("--video assembles the PNG frames: set render.png = true".into());
    }
    let total = plan.frames.len();
    for n in &plan.notes {
        eprintln!("note: {n}");
    }
    eprintln!(
        "sequence {}: {} frame(s) of {} in this run ({}), output {}",
        plan.scene_path.display(),
        total,
        plan.all_frames.len(),
        args.shard
            .as_deref()
            .map_or("no shard".to_string(), |s| format!("shard {s}")),
        plan.output_text
    );
    if args.dry_run {
        for fs in &plan.frames {
            let step = match fs.b {
                None => format!("step {}", fs.a),
                Some((b, w)) => format!("{:.3}·step {} + {w:.3}·step {b}", 1.0 - w, fs.a),
            };
            crate::outln!(
                "frame {} {} -> {}",
                fs.frame,
                step,
                plan.output.path_for(fs.frame).unwrap().display()
            );
        }
        return EXIT_OK;
    }
    if plan.frames.is_empty() && args.video.is_none() {
        eprintln!("no frame falls in this run: nothing to do");
        return EXIT_OK;
    }
    let outputs: Vec<Vec<PathBuf>> = plan
        .frames
        .iter()
        .map(|fs| frame_outputs(&plan, fs.frame))
        .collect();
    for p in remove_stale_temps(&outputs.concat()) {
        eprintln!(
            "removed a temp file left by an interrupted run: {}",
            p.display()
        );
    }
    let folder = outputs
        .first()
        .and_then(|o| o[0].parent())
        .filter(|d| !d.as_os_str().is_empty())
        .map(Path::to_path_buf);
    let created = folder.as_ref().filter(|d| !d.exists()).cloned();
    if let Some(dir) = &folder
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        return fail(format!(
            "cannot create the output folder {}: {e}",
            dir.display()
        ));
    }
    let mut keyed: Vec<(String, PathBuf)> = outputs
        .iter()
        .flatten()
        .map(|p| ("sequence.output".to_string(), p.clone()))
        .collect();
    if let Some(v) = &args.video {
        keyed.push(("--video".to_string(), v.clone()));
    }
    if let Err(e) = crate::film::check_outputs(&keyed, &sequence_inputs(&plan)) {
        if let Some(dir) = created {
            let _ = std::fs::remove_dir(dir);
        }
        return fail(e.to_string());
    }
    if let Err(e) = signal::install() {
        eprintln!(
            "warning: {e}; an interrupted frame may leave a temp file (the next run removes it)"
        );
    }
    let start = Instant::now();
    let mut sum = Summary::default();
    // Temporal reuse (method = "cached"): the previous frame's records and irradiance
    // lattice, if it was rendered in this run; the first frame, and the one after a
    // skipped or failed frame, start a fresh cache (`FrameCache::start`).
    use crate::integrator::cached::FrameCache;
    let mut carry: Option<FrameCache> = Some(FrameCache::start());
    for (k, (fs, outs)) in plan.frames.iter().zip(&outputs).enumerate() {
        let tag = format!("frame {}/{total} (#{})", k + 1, fs.frame);
        if !args.force && frame_done(outs) {
            sum.skipped += 1;
            carry = Some(FrameCache::start());
            eprintln!("{tag}: skipped, already done ({})", outs[0].display());
            continue;
        }
        let t0 = Instant::now();
        let scene = match build_frame(&plan, args, fs) {
            Ok(s) => s,
            Err(e) => {
                sum.failed += 1;
                carry = Some(FrameCache::start());
                eprintln!("{tag}: FAILED: {e}");
                continue;
            }
        };
        if let Err(e) = scene.check_outputs("sequence.output") {
            sum.failed += 1;
            carry = Some(FrameCache::start());
            eprintln!("{tag}: FAILED: {e}");
            continue;
        }
        for w in &scene.warnings {
            eprintln!("{tag}: warning: {w}");
        }
        let (image, stats, next) =
            crate::integrator::render_with_cache(&scene, false, carry.take());
        carry = next;
        let reuse = stats.cache.as_ref().map_or(String::new(), |c| {
            let surface = c.surface.as_ref().map_or(String::new(), |s| {
                format!(
                    "; surface records {} kept {} new {} dropped {}",
                    s.records,
                    s.kept,
                    s.new_records,
                    s.dropped_smoke + s.dropped_scene
                )
            });
            format!(
                ", records {} kept {} new {} dropped {}{surface}",
                c.records,
                c.kept,
                c.new_records,
                c.dropped_smoke + c.dropped_view + c.dropped_scene
            )
        });
        let (res, sig) =
            signal::writing(|| crate::integrator::write_outputs(&scene, &image, &stats));
        match res {
            Ok(_) => {
                sum.rendered += 1;
                let step = match fs.b {
                    None => format!("step {}", fs.a),
                    Some((b, w)) => format!("steps {}+{b} w={w:.3}", fs.a),
                };
                eprintln!(
                    "{tag}: {step}, rendered in {:.2} s{reuse} -> {}",
                    t0.elapsed().as_secs_f64(),
                    outs[0].display()
                );
            }
            Err(e) => {
                sum.failed += 1;
                eprintln!("{tag}: FAILED to write: {e}");
            }
        }
        if let Some(sig) = sig {
            sum.seconds = start.elapsed().as_secs_f64();
            eprintln!(
                "interrupted by signal {sig} after a complete frame; rerun to resume. {}",
                summary_line(&sum)
            );
            return (128 + sig) as u8;
        }
    }
    sum.seconds = start.elapsed().as_secs_f64();
    eprintln!("{}", summary_line(&sum));
    if let Some(video) = &args.video {
        match assemble_video(&plan, video) {
            Ok(n) => eprintln!("wrote {} ({n} frames at {} fps)", video.display(), plan.fps),
            Err(e) => return fail(e),
        }
    }
    if sum.failed > 0 {
        EXIT_BAD_INPUT
    } else {
        EXIT_OK
    }
}

fn summary_line(s: &Summary) -> String {
    format!(
        "summary: {} rendered, {} skipped, {} failed, {:.2} s",
        s.rendered, s.skipped, s.failed, s.seconds
    )
}

/// Whether `ffmpeg` runs.
pub fn ffmpeg_available() -> bool {
    std::process::Command::new("ffmpeg")
        .arg("-version")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Assembles the PNGs of every frame of the sequence (all shards) into `video` with
/// ffmpeg's concat demuxer; written to a temp name and renamed.
fn assemble_video(plan: &Plan, video: &Path) -> Result<usize, String> {
    let pngs: Vec<PathBuf> = plan
        .all_frames
        .iter()
        .map(|&f| plan.output.path_for(f).unwrap().with_extension("png"))
        .collect();
    let missing: Vec<String> = pngs
        .iter()
        .filter(|p| !p.is_file())
        .take(5)
        .map(|p| p.display().to_string())
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "--video: not every frame is rendered yet (e.g. {}); run the other shards first, then rerun with --video",
            missing.join(", ")
        ));
    }
    let dir = video
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = video
        .file_name()
        .ok_or_else(|| format!("--video {}: not a file path", video.display()))?
        .to_string_lossy()
        .into_owned();
    let ext = video
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or("mp4".into());
    let pid = std::process::id();
    let list = dir.join(format!(".{name}.tmp{pid}.txt"));
    let tmp = dir.join(format!(".{name}.tmp{pid}.{ext}"));
    let dur = 1.0 / plan.fps;
    let mut text = String::new();
    for p in &pngs {
        let abs = std::fs::canonicalize(p).map_err(|e| format!("{}: {e}", p.display()))?;
        text.push_str(&format!(
            "file '{}'\nduration {dur}\n",
            abs.display().to_string().replace('\'', "'\\''")
        ));
    }
    std::fs::write(&list, text).map_err(|e| format!("{}: {e}", list.display()))?;
    let out = std::process::Command::new("ffmpeg")
        .args([
            "-y",
            "-loglevel",
            "error",
            "-f",
            "concat",
            "-safe",
            "0",
            "-i",
        ])
        .arg(&list)
        .args([
            "-r",
            &plan.fps.to_string(),
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            "-pix_fmt",
            "yuv420p",
        ])
        .arg(&tmp)
        .output();
    let _ = std::fs::remove_file(&list);
    match out {
        Ok(o) if o.status.success() => {
            std::fs::rename(&tmp, video).map_err(|e| format!("{}: {e}", video.display()))?;
            Ok(pngs.len())
        }
        Ok(o) => {
            let _ = std::fs::remove_file(&tmp);
            Err(format!(
                "ffmpeg failed: {}",
                String::from_utf8_lossy(&o.stderr).trim()
            ))
        }
        Err(e) => Err(format!("cannot run ffmpeg: {e}")),
    }
}
