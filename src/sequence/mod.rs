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

mod defaults;
mod files;
pub mod flicker;
mod frame;
pub mod path;
pub mod pattern;
mod plan;
mod run;
pub mod shard;
pub mod signal;
mod video;

pub use crate::scene::file::{CameraKeySpec, LightKeySpec, SequenceSpec, TimeMap};
pub use files::{frame_done, frame_outputs, remove_stale_temps, sequence_inputs};
pub use frame::build_frame;
pub use plan::{FrameSteps, Plan, plan, steps_for};
pub use run::{Summary, run};
pub use video::ffmpeg_available;

use std::path::PathBuf;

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
