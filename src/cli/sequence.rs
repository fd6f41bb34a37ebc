//! The command-line spelling of [`crate::sequence::SequenceArgs`].

use crate::sequence::SequenceArgs;
use std::path::PathBuf;

/// Options of `fumee sequence`, as given on the command line.
#[derive(Clone, Debug, clap::Args)]
pub struct SequenceCommand {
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
    #[arg(long, value_name = "MODE", default_value = "round-robin", value_parser = ["round-robin", "blocks"])]
    pub shard_mode: String,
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

impl From<SequenceCommand> for SequenceArgs {
    /// The sequence options of `c` (`--shard-mode blocks` becomes `shard_blocks`).
    fn from(c: SequenceCommand) -> Self {
        SequenceArgs {
            scene: c.scene,
            frames: c.frames,
            shard: c.shard,
            shard_blocks: c.shard_mode == "blocks",
            force: c.force,
            spp: c.spp,
            resolution: c.resolution,
            seed: c.seed,
            threads: c.threads,
            video: c.video,
            dry_run: c.dry_run,
        }
    }
}
