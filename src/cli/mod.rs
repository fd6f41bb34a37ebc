//! The options and bodies of the `fumee` subcommands that have no module of their own
//! (`render`, `info`) or whose options are spelled differently on the command line
//! (`sequence`). The value parsers every option struct shares are in [`crate::args`].

mod info;
mod render;
mod sequence;

pub use info::{InfoArgs, info};
pub use render::{MethodArg, RenderArgs, render};
pub use sequence::SequenceCommand;

pub use crate::args::EXIT_BAD_INPUT;
