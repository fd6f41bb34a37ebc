//! The options and bodies of the `fumee` subcommands that have no module of their own
//! (`render`, `info`). The value parsers every option struct shares are in [`crate::args`].

mod info;
mod render;

pub use info::{InfoArgs, info};
pub use render::{MethodArg, RenderArgs, render};

pub use crate::args::EXIT_BAD_INPUT;
