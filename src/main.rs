//! The `fumee` command line: each subcommand calls a library function.

use clap::{Parser, Subcommand};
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
    Info {
        /// The .vdb files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Replace NaN and infinite voxels by 0 instead of reporting an error.
        #[arg(long)]
        sanitize: bool,
        /// Only this grid (`name[k]` picks the k-th of several grids with one name).
        #[arg(long)]
        grid: Option<String>,
    },
    /// Write fumee's analytic sample volumes (slab, Gaussian blob) into a folder.
    Samples {
        /// Output folder (created if missing).
        dir: PathBuf,
    },
}

/// Exit code for bad input (missing or invalid files, bad values).
const EXIT_BAD_INPUT: u8 = 2;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Info {
            files,
            json,
            sanitize,
            grid,
        } => info(&files, json, sanitize, grid.as_deref()),
        Command::Samples { dir } => match fumee::samples::write_samples(&dir) {
            Ok(paths) => {
                for p in paths {
                    println!("wrote {}", p.display());
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(EXIT_BAD_INPUT)
            }
        },
    }
}

fn info(files: &[PathBuf], json: bool, sanitize: bool, grid: Option<&str>) -> ExitCode {
    let mut failed = false;
    let mut reports = Vec::new();
    for f in files {
        match fumee::info::inspect(f, sanitize, grid) {
            Ok(r) => {
                for g in &r.grids {
                    if let Some(nf) = &g.non_finite
                        && !sanitize
                    {
                        eprintln!(
                            "error: {}: grid '{}' has {nf}; pass --sanitize to replace them with 0",
                            r.path, g.name
                        );
                        failed = true;
                    }
                }
                if json {
                    reports.push(r);
                } else {
                    print!("{}", fumee::info::format_table(&r));
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&reports).expect("reports serialise")
        );
    }
    if failed {
        ExitCode::from(EXIT_BAD_INPUT)
    } else {
        ExitCode::SUCCESS
    }
}
