//! The `fumee` command line: each subcommand's options are a library struct, passed to
//! the library function that runs it; this file prints its errors and sets the exit code.

use clap::{Parser, Subcommand};
use fumee::cli::EXIT_BAD_INPUT;
use std::fmt::Display;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "fumee",
    version,
    about = "Physically based rendering of simulated smoke (OpenVDB)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Describe every grid of one or more .vdb files.
    Info(fumee::cli::InfoArgs),
    /// A contact sheet of .vdb files: one thumbnail per density-like grid, in seconds.
    Preview(fumee::preview::PreviewOptions),
    /// Render a scene file (.toml) or a .vdb with default camera, lights and smoke.
    Render(fumee::cli::RenderArgs),
    /// Benchmarks that print figures: `bench load`, `bench render`.
    Bench {
        #[command(subcommand)]
        which: fumee::bench::BenchCommand,
    },
    /// Write fumee's analytic sample volumes (slab, Gaussian blob) into a folder.
    Samples {
        /// Output folder (created if missing).
        dir: PathBuf,
    },
    /// Write a Blender Python script that renders the same scene in Cycles (and run it).
    Cycles(fumee::cycles::cli::CyclesArgs),
    /// Render a frame sequence (time-step grids, camera path): resumable and shardable.
    Sequence(fumee::sequence::SequenceArgs),
    /// Temporal flicker of frames: mean frame-to-frame relative difference over a static region.
    Flicker(fumee::sequence::flicker::FlickerArgs),
    /// Speed against accuracy: every method over a ladder of settings, CSV and chart.
    Sweep(Box<fumee::sweep::SweepArgs>),
    /// Compare image A with the reference B (EXR or PNG): metrics and difference pictures.
    Compare(fumee::cycles::cli::CompareArgs),
    /// Visibility through the smoke (S = C/K along view rays, and a slice), no rendering.
    Visibility(fumee::visibility::cli::VisibilityArgs),
}

/// Exit code 0 for `Ok`; for an error, prints it and returns `code`.
fn exit<E: Display>(result: Result<(), E>, code: u8) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(code)
        }
    }
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Info(a) => {
            if fumee::cli::info(&a) {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(EXIT_BAD_INPUT)
            }
        }
        Command::Render(a) => exit(fumee::cli::render(&a), EXIT_BAD_INPUT),
        Command::Bench { which } => exit(fumee::bench::run(&which), EXIT_BAD_INPUT),
        Command::Preview(o) => exit(fumee::preview::command(&o), EXIT_BAD_INPUT),
        Command::Sweep(a) => match fumee::sweep::command(&a) {
            Err(e @ fumee::sweep::SweepError::Input(_)) => exit(Err(e), EXIT_BAD_INPUT),
            r => exit(r, 1),
        },
        Command::Samples { dir } => exit(
            fumee::samples::write_samples(&dir).map(|paths| {
                for p in paths {
                    fumee::outln!("wrote {}", p.display());
                }
            }),
            EXIT_BAD_INPUT,
        ),
        Command::Cycles(a) => ExitCode::from(fumee::cycles::cli::cycles_command(&a)),
        Command::Sequence(a) => ExitCode::from(fumee::sequence::run(&a)),
        Command::Flicker(a) => exit(fumee::sequence::flicker::run(&a), EXIT_BAD_INPUT),
        Command::Compare(a) => ExitCode::from(fumee::cycles::cli::compare_command(&a)),
        Command::Visibility(a) => exit(fumee::visibility::cli::command(&a), EXIT_BAD_INPUT),
    }
}
