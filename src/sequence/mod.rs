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
pub use files::{
    frame_done, frame_outputs, legibility_outputs, remove_stale_temps, sequence_inputs,
};
pub use frame::build_frame;
pub use plan::{FrameSteps, Plan, plan, steps_for};
pub use run::{Summary, run};
pub use video::ffmpeg_available;

use std::path::PathBuf;

/// How `--shard` splits the frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ShardMode {
    /// Positions k with k mod n == i: shards spread over the film.
    #[default]
    RoundRobin,
    /// Contiguous blocks of positions: keeps the cached method's temporal reuse within
    /// each shard ([`shard`]).
    Blocks,
}

/// Options of `fumee sequence`.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct SequenceArgs {
    /// Scene file (.toml) whose [[volume]] file is a pattern (####, %04d, glob).
    pub scene: PathBuf,
    /// Only frames a-b (inclusive) of the sequence, or one frame a.
    #[arg(long, value_name = "A-B")]
    pub frames: Option<String>,
    /// Shard i of n (0 <= i < n): the frames at positions k with k mod n == i.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// How --shard splits the frames: round-robin (spread over the film) or blocks
    /// (contiguous: keeps the cached method's temporal reuse within each shard).
    #[arg(long, value_name = "MODE", default_value = "round-robin", value_enum)]
    pub shard_mode: ShardMode,
    /// Re-render frames that are already done.
    #[arg(long)]
    pub force: bool,
    /// Samples per pixel (overrides the scene).
    #[arg(long)]
    pub spp: Option<u32>,
    /// Image size WxH (overrides the scene).
    #[arg(long, value_parser = crate::args::resolution_arg)]
    pub resolution: Option<(u32, u32)>,
    /// Random seed (overrides the scene).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Assemble every frame's PNG into a video with ffmpeg (after rendering).
    #[arg(long, value_name = "OUT.mp4")]
    pub video: Option<PathBuf>,
    /// Print the frames, steps and outputs of this run; render nothing.
    #[arg(long)]
    pub dry_run: bool,
}

/// Exit codes.
pub const EXIT_OK: u8 = 0;
pub const EXIT_BAD_INPUT: u8 = 2;
