//! The `[sequence]` section of a scene file: frames, time mapping, output pattern, and
//! camera and light keyframes, read by `fumee sequence` (and ignored by `fumee render`).

use super::file::{Rgb, exact};
use serde::Deserialize;
use std::path::PathBuf;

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
    #[serde(deserialize_with = "exact::array")]
    pub position: [f32; 3],
    #[serde(deserialize_with = "exact::array")]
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
    #[serde(default, deserialize_with = "exact::option")]
    pub position: Option<[f32; 3]>,
    /// W/sr for point and spot lights, W/m² (irradiance) for a sun.
    pub intensity: Option<Rgb>,
}

/// `[sequence]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceSpec {
    /// First and last output frame, inclusive (default: the steps found on disk).
    #[serde(default, deserialize_with = "exact::option")]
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
