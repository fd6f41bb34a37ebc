//! Film: the rendered picture and everything that leaves the renderer as a file.
//!
//! * [`Image`] — linear HDR RGB pixels plus optional named AOV layers ([`Aov`]).
//! * [`write_atomic`] — temp file + fsync + rename, used by every writer here.
//! * [`check_outputs`] / [`OutputBatch`] — a run's outputs checked before any work (never
//!   an input, a folder or a special file) and written all or none.
//! * [`write_exr`] / [`read_exr`] / [`read_exr_metadata`] — OpenEXR (float32, lossless ZIP),
//!   reading also what Blender writes.
//! * [`write_png`] / [`read_png`] / [`tonemap_srgb8`] — 8-bit sRGB with an exposure in stops.
//! * [`false_colour_luminance`], [`false_colour_relative_difference`], [`side_by_side`] —
//!   viridis false-colour maps with a legend drawn by a tiny built-in bitmap font.
//! * [`compare`] — error metrics of a test image against a reference ([`Metrics`]).
//! * [`FilmError`] — every error names the file (or the images) and the problem.

mod atomic;
mod chart_font;
mod colour_map;
mod error;
mod exr_io;
mod false_colour;
mod font;
mod image;
mod image8;
mod metrics;
mod output;
mod png_io;

pub use atomic::{Staged, stage_file, temp_path_for, write_atomic};
pub use chart_font::chart_font;
pub use colour_map::viridis;
pub use error::FilmError;
pub use exr_io::{encode_exr, read_exr, read_exr_metadata, write_exr};
pub use false_colour::{
    false_colour_log, false_colour_luminance, false_colour_relative_difference, legend_width,
    log_range, log_range_of, side_by_side,
};
pub use font::{GLYPH_HEIGHT, GLYPH_WIDTH, draw_text, text_width};
pub use image::{Aov, Image, luminance};
pub use image8::Image8;
pub use metrics::{Metrics, block_means, compare, compare_skipping_non_finite};
pub use output::{OutputBatch, check_output_location, check_outputs};
pub use png_io::{
    encode_png8, linear_to_srgb, read_png, srgb_to_linear, tonemap_srgb8, write_png, write_png8,
};
