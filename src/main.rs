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
    /// A contact sheet of .vdb files: one thumbnail per density-like grid, in seconds.
    Preview {
        /// The .vdb files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// The contact sheet (.png).
        #[arg(short, long, default_value = "sheet.png")]
        output: PathBuf,
        /// Thumbnail size WxH.
        #[arg(long, default_value = "192x144", value_parser = resolution_arg)]
        size: (u32, u32),
        /// Samples per pixel of each thumbnail.
        #[arg(long, default_value_t = 4)]
        spp: u32,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Render a scene file (.toml) or a .vdb with default camera, lights and smoke.
    Render {
        /// Scene file (.toml) or a .vdb file.
        scene: PathBuf,
        /// Samples per pixel (overrides the scene).
        #[arg(long)]
        spp: Option<u32>,
        /// Random seed: the same seed gives the same image at any thread count.
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Output EXR (a PNG is written beside it).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Image size WxH (overrides the scene), e.g. 256x256.
        #[arg(long, value_parser = resolution_arg)]
        resolution: Option<(u32, u32)>,
        /// Print the render statistics as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Benchmarks that print figures: `bench load`, `bench render`.
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
    /// Write fumee's analytic sample volumes (slab, Gaussian blob) into a folder.
    Samples {
        /// Output folder (created if missing).
        dir: PathBuf,
    },
    /// Write a Blender Python script that renders the same scene in Cycles (and run it).
    Cycles {
        /// Scene file (.toml) or a .vdb file.
        scene: PathBuf,
        /// The script to write (default <stem>_cycles.py).
        #[arg(short = 'o', long = "script")]
        script: Option<PathBuf>,
        /// Run the script (with `blender` on PATH, else python3 with bpy).
        #[arg(long)]
        run: bool,
        /// Blender executable to run the script with.
        #[arg(long, value_name = "PATH")]
        blender: Option<PathBuf>,
        /// Run with python3 and the bpy module instead of a Blender executable.
        #[arg(long)]
        bpy: bool,
        /// Samples per pixel (overrides the scene).
        #[arg(long)]
        spp: Option<u32>,
        /// Cycles seed (overrides the scene's).
        #[arg(long)]
        seed: Option<u64>,
        /// The EXR Cycles writes (default <stem>_cycles.exr).
        #[arg(long)]
        output: Option<PathBuf>,
    },
    /// Render a frame sequence (time-step grids, camera path): resumable and shardable.
    Sequence {
        /// Scene file (.toml) whose [[volume]] file is a pattern (####, %04d, glob).
        scene: PathBuf,
        /// Only frames a-b (inclusive) of the sequence, or one frame a.
        #[arg(long, value_name = "A-B")]
        frames: Option<String>,
        /// Shard i of n (0 <= i < n): the frames at positions k with k mod n == i.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// How --shard splits the frames: round-robin (spread over the film) or blocks
        /// (contiguous: keeps the cached method's temporal reuse within each shard).
        #[arg(long, value_name = "MODE", default_value = "round-robin", value_parser = ["round-robin", "blocks"])]
        shard_mode: String,
        /// Re-render frames that are already done.
        #[arg(long)]
        force: bool,
        /// Samples per pixel (overrides the scene).
        #[arg(long)]
        spp: Option<u32>,
        /// Image size WxH (overrides the scene).
        #[arg(long, value_parser = resolution_arg)]
        resolution: Option<(u32, u32)>,
        /// Random seed (overrides the scene).
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Assemble every frame's PNG into a video with ffmpeg (after rendering).
        #[arg(long, value_name = "OUT.mp4")]
        video: Option<PathBuf>,
        /// Print the frames, steps and outputs of this run; render nothing.
        #[arg(long)]
        dry_run: bool,
    },
    /// Temporal flicker of frames: mean frame-to-frame relative difference over a static region.
    Flicker {
        /// Frame pattern, e.g. 'frames/frame_####.exr' (or %04d, or a glob).
        pattern: String,
        /// A reference frame set (e.g. independently converged frames), same region.
        #[arg(long, value_name = "PATTERN")]
        reference: Option<String>,
        /// Static region: pixels whose transmittance AOV stays >= T in every frame.
        #[arg(value_parser = finite_f32, long, value_name = "T", default_value_t = 0.99, conflicts_with = "roi")]
        mask_transmittance_above: f32,
        /// Static region: x,y,w,h (row 0 at the top).
        #[arg(long, value_name = "X,Y,W,H")]
        roi: Option<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Leave out the pixels that are NaN or infinite in some frame (counted) instead of refusing.
        #[arg(long)]
        skip_non_finite: bool,
    },
    /// Speed against accuracy: every method over a ladder of settings, CSV and chart.
    Sweep(Box<SweepArgs>),
    /// Compare image A with the reference B (EXR or PNG): metrics and difference pictures.
    Compare {
        /// Test image.
        a: PathBuf,
        /// Reference image.
        b: PathBuf,
        /// Only the smoke pixels: transmittance AOV (of B, else A) below T.
        #[arg(value_parser = finite_f32, long, value_name = "T", conflicts_with_all = ["roi", "mask_transmittance_above"])]
        mask_transmittance_below: Option<f32>,
        /// Only the pixels seen past little smoke: transmittance AOV (of B, else A) at least T.
        #[arg(value_parser = finite_f32, long, value_name = "T", conflicts_with = "roi")]
        mask_transmittance_above: Option<f32>,
        /// Only the region x,y,w,h (row 0 at the top).
        #[arg(long, value_name = "X,Y,W,H")]
        roi: Option<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Write a false-colour relative-difference PNG with a legend.
        #[arg(long, value_name = "PNG")]
        diff: Option<PathBuf>,
        /// Write an A | B | difference PNG.
        #[arg(long, value_name = "PNG")]
        side_by_side: Option<PathBuf>,
        /// Relative difference (%) at the top of the colour scale.
        #[arg(value_parser = finite_f32, long, default_value_t = 8.0)]
        max_pct: f32,
        /// Exposure (stops) of A and B in the side-by-side PNG.
        #[arg(value_parser = finite_f32, long, default_value_t = 0.0)]
        exposure: f32,
        /// Leave out the pixels that are NaN or infinite in A or B (counted) instead of refusing.
        #[arg(long)]
        skip_non_finite: bool,
    },
}

#[derive(clap::Args)]
struct SweepArgs {
    /// Scene file (.toml) or .vdb (not with --suite).
    scene: Option<PathBuf>,
    /// A converged reference EXR (default: a path-traced one made on the spot).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Methods, comma separated (default: all: path,single,cached,cycles).
    #[arg(long, value_delimiter = ',')]
    methods: Vec<String>,
    /// Time budget per method, seconds (rungs predicted to exceed it are skipped).
    #[arg(value_parser = finite_f64, long)]
    budget_seconds: Option<f64>,
    /// Output folder (sweep.csv, sweep.png, sweep.svg, readings.txt).
    #[arg(short, long, default_value = "sweep")]
    output: PathBuf,
    /// Image size WxH (overrides the scene; then Cycles is skipped).
    #[arg(long, value_parser = resolution_arg)]
    resolution: Option<(u32, u32)>,
    /// Largest spp of the path tracer's ladder 1, 2, 4, ... (and Cycles' 1, 4, 16, ...).
    #[arg(long, default_value_t = 256)]
    max_spp: u32,
    /// spp of the on-the-spot reference (default 16 x --max-spp; stability: 1024).
    #[arg(long)]
    reference_spp: Option<u32>,
    /// spp of each single-scattering rung.
    #[arg(long, default_value_t = 4)]
    single_spp: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Run a suite instead of one scene: `stability`.
    #[arg(long)]
    suite: Option<String>,
    /// Stability suite: image edge, pixels.
    #[arg(long, default_value_t = 32)]
    suite_resolution: u32,
    /// Stability suite: spp of the path tracer.
    #[arg(long, default_value_t = 64)]
    path_spp: u32,
    /// Stability suite: only these scenes (comma separated).
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Time loading every grid (fumee vs OpenVDB's vdb_print -l), memory per grid, peak RSS.
    Load {
        /// .vdb files (default: every frame of ../shared/data/mantaflow_corridor).
        files: Vec<PathBuf>,
        /// Timed passes; the minimum is reported.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
    /// Path-tracer samples/s and time to a relative RMSE; preview vs vdb_render.
    Render {
        /// Scene file or .vdb (default: volumes/fluid_data_0040.vdb).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Image size WxH.
        #[arg(long, default_value = "256x256", value_parser = resolution_arg)]
        resolution: (u32, u32),
        /// Samples per pixel of the path-traced reference.
        #[arg(long, default_value_t = 1024)]
        reference_spp: u32,
        /// Largest spp of the measured series 1, 2, 4, ...
        #[arg(long, default_value_t = 64)]
        max_spp: u32,
        /// March step of the preview comparison, voxels.
        #[arg(value_parser = finite_f32, long, default_value_t = 1.0)]
        step: f32,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Volume cache vs path tracer at equal error; adaptive vs spherical zones (records).
    Cache {
        /// Scene file or .vdb (default: volumes/fluid_data_0040.vdb).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Image size WxH.
        #[arg(long, default_value = "128x96", value_parser = resolution_arg)]
        resolution: (u32, u32),
        /// Samples per pixel of the path-traced reference.
        #[arg(long, default_value_t = 2048)]
        reference_spp: u32,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Surface cache (ARIC, MDIC, HMDIC) vs path tracer at equal error: the thesis' table 2.1.
    Surface {
        /// Scenes, comma-separated: cornell, corridor (the Mantaflow frame in a glTF room).
        #[arg(long, value_delimiter = ',', default_value = "cornell,corridor")]
        scenes: Vec<String>,
        /// Image size WxH (default: 64x64 cornell, 64x48 corridor).
        #[arg(long, value_parser = resolution_arg)]
        resolution: Option<(u32, u32)>,
        /// Samples per pixel of the path-traced reference (two halves).
        #[arg(long, default_value_t = 2048)]
        reference_spp: u32,
        /// Mean relative differences at which the methods are compared, comma-separated.
        #[arg(value_parser = finite_f64, long, value_delimiter = ',', default_value = "0.05,0.02,0.01")]
        targets: Vec<f64>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Keep the scenes and write every image (EXR) into this folder.
        #[arg(long, value_name = "DIR")]
        keep: Option<PathBuf>,
    },
    /// Temporal reuse of the cached method: a Mantaflow sequence with a moving camera,
    /// independent frames vs reuse (time, records rebuilt, flicker).
    Temporal {
        /// Folder of .vdb steps (default: ../shared/data/mantaflow_corridor).
        #[arg(long)]
        dir: Option<PathBuf>,
        /// Number of frames.
        #[arg(long, default_value_t = 10)]
        frames: usize,
        /// First step (1 = the folder's first .vdb in sorted order).
        #[arg(long, default_value_t = 1)]
        first: usize,
        /// Render the first step in every frame (static smoke; the camera still moves).
        #[arg(long)]
        static_smoke: bool,
        /// Also time independent frames that each build their own irradiance lattice.
        #[arg(long)]
        lattice_baseline: bool,
        /// Put the smoke in the surface bench's corridor room with ARIC surface records
        /// (so surface records are carried too).
        #[arg(long)]
        room: bool,
        /// Image size WxH.
        #[arg(long, default_value = "96x72", value_parser = resolution_arg)]
        resolution: (u32, u32),
        #[arg(long, default_value_t = 2)]
        spp: u32,
        /// Camera orbit per frame, degrees.
        #[arg(value_parser = finite_f32, long, default_value_t = 1.0)]
        orbit: f32,
        /// temporal_tolerance of the reuse run.
        #[arg(value_parser = finite_f32, long, default_value_t = 0.05)]
        tolerance: f32,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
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
        Command::Render {
            scene,
            spp,
            seed,
            threads,
            output,
            resolution,
            json,
        } => render(&scene, spp, seed, threads, output, resolution, json),
        Command::Bench { which } => bench(which),
        Command::Preview {
            files,
            output,
            size,
            spp,
            threads,
        } => {
            if threads == Some(0) {
                eprintln!("error: --threads must be at least 1");
                return ExitCode::from(EXIT_BAD_INPUT);
            }
            let opts = fumee::preview::PreviewOptions {
                files,
                output: output.clone(),
                thumbnail: size,
                spp,
                threads,
            };
            match fumee::preview::run(&opts) {
                Ok(lines) => {
                    for l in lines {
                        eprintln!("{l}");
                    }
                    fumee::outln!("wrote {}", output.display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(EXIT_BAD_INPUT)
                }
            }
        }
        Command::Sweep(args) => sweep(&args),
        Command::Samples { dir } => match fumee::samples::write_samples(&dir) {
            Ok(paths) => {
                for p in paths {
                    fumee::outln!("wrote {}", p.display());
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(EXIT_BAD_INPUT)
            }
        },
        Command::Cycles {
            scene,
            script,
            run,
            blender,
            bpy,
            spp,
            seed,
            output,
        } => ExitCode::from(fumee::cycles::cli::cycles_command(
            &fumee::cycles::cli::CyclesArgs {
                scene,
                script,
                run,
                blender,
                bpy,
                spp,
                seed,
                output,
            },
        )),
        Command::Sequence {
            scene,
            frames,
            shard,
            shard_mode,
            force,
            spp,
            resolution,
            seed,
            threads,
            video,
            dry_run,
        } => ExitCode::from(fumee::sequence::run(&fumee::sequence::SequenceArgs {
            scene,
            frames,
            shard,
            shard_blocks: shard_mode == "blocks",
            force,
            spp,
            resolution,
            seed,
            threads,
            video,
            dry_run,
        })),
        Command::Flicker {
            pattern,
            reference,
            mask_transmittance_above,
            roi,
            json,
            skip_non_finite,
        } => flicker(
            &pattern,
            reference.as_deref(),
            mask_transmittance_above,
            roi.as_deref(),
            (json, skip_non_finite),
        ),
        Command::Compare {
            a,
            b,
            mask_transmittance_below,
            mask_transmittance_above,
            roi,
            json,
            diff,
            side_by_side,
            max_pct,
            exposure,
            skip_non_finite,
        } => ExitCode::from(fumee::cycles::cli::compare_command(
            &fumee::cycles::cli::CompareArgs {
                a,
                b,
                mask_transmittance_below,
                mask_transmittance_above,
                roi,
                json,
                diff,
                side_by_side,
                max_pct,
                exposure,
                skip_non_finite,
            },
        )),
    }
}

fn bench(which: BenchCommand) -> ExitCode {
    let result = match which {
        BenchCommand::Load { files, repeat } => {
            let files = if files.is_empty() {
                fumee::bench::default_load_files()
            } else {
                Ok(files)
            };
            files.and_then(|f| fumee::bench::load(&f, repeat))
        }
        BenchCommand::Render {
            scene,
            resolution,
            reference_spp,
            max_spp,
            step,
            threads,
        } => {
            let (width, height) = resolution;
            if threads == Some(0)
                || max_spp == 0
                || !(step.is_finite() && (0.01..=64.0).contains(&step))
            {
                eprintln!(
                    "error: --threads and --max-spp must be at least 1 and --step within [0.01, 64]"
                );
                return ExitCode::from(EXIT_BAD_INPUT);
            }
            fumee::bench::render(&fumee::bench::RenderBench {
                scene,
                width,
                height,
                reference_spp,
                max_spp,
                step,
                threads,
                ..Default::default()
            })
        }
        BenchCommand::Cache {
            scene,
            resolution,
            reference_spp,
            threads,
        } => {
            let (width, height) = resolution;
            if threads == Some(0) || reference_spp < 64 {
                eprintln!("error: --threads must be at least 1 and --reference-spp at least 64");
                return ExitCode::from(EXIT_BAD_INPUT);
            }
            fumee::bench::cache(&fumee::bench::CacheBench {
                scene,
                width,
                height,
                reference_spp,
                threads,
            })
        }
        BenchCommand::Surface {
            scenes,
            resolution,
            reference_spp,
            targets,
            threads,
            keep,
        } => {
            if threads == Some(0)
                || reference_spp < 64
                || targets.iter().any(|t| !(t.is_finite() && *t > 0.0))
            {
                eprintln!(
                    "error: --threads must be at least 1, --reference-spp at least 64, --targets positive"
                );
                return ExitCode::from(EXIT_BAD_INPUT);
            }
            fumee::bench::surface(&fumee::bench::SurfaceBench {
                scenes,
                resolution,
                reference_spp,
                targets,
                threads,
                keep,
            })
        }
        BenchCommand::Temporal {
            dir,
            frames,
            first,
            static_smoke,
            lattice_baseline,
            room,
            resolution,
            spp,
            orbit,
            tolerance,
            threads,
        } => {
            let (width, height) = resolution;
            if threads == Some(0)
                || frames < 2
                || spp == 0
                || !orbit.is_finite()
                || tolerance.is_nan()
                || tolerance < 0.0
            {
                eprintln!(
                    "error: --threads must be at least 1, --frames at least 2, --spp at least 1"
                );
                return ExitCode::from(EXIT_BAD_INPUT);
            }
            fumee::bench::temporal(&fumee::bench::TemporalBench {
                dir,
                frames,
                first,
                static_smoke,
                lattice_baseline,
                room,
                width,
                height,
                spp,
                orbit_degrees: orbit,
                tolerance,
                threads,
            })
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

fn sweep(a: &SweepArgs) -> ExitCode {
    let fail = |msg: String| {
        eprintln!("error: {msg}");
        ExitCode::from(EXIT_BAD_INPUT)
    };
    if a.threads == Some(0) {
        return fail("--threads must be at least 1".into());
    }
    let result = match a.suite.as_deref() {
        Some("stability") => {
            if a.scene.is_some() || a.reference.is_some() {
                return fail(
                    "--suite stability makes its own scenes: give no SCENE or --reference".into(),
                );
            }
            let opts = fumee::sweep::stability::SuiteOptions {
                out_dir: a.output.clone(),
                resolution: a.suite_resolution,
                path_spp: a.path_spp,
                reference_spp: a.reference_spp.unwrap_or(1024),
                single_spp: a.single_spp.max(1),
                threads: a.threads,
                only: a.only.clone(),
                progress: true,
            };
            fumee::sweep::stability::run_suite(&opts).map(|rows| {
                for r in &rows {
                    fumee::outln!("{}", fumee::sweep::stability::format_row(r));
                }
                fumee::outln!("wrote {}", a.output.join("stability.csv").display());
                fumee::outln!("wrote {}", a.output.join("stability.md").display());
            })
        }
        Some(other) => {
            return fail(format!(
                "--suite: unknown suite '{other}' (known: stability)"
            ));
        }
        None => {
            let Some(scene) = a.scene.clone() else {
                return fail("give a SCENE (.toml or .vdb) or --suite stability".into());
            };
            let resolution = a.resolution;
            let opts = fumee::sweep::SweepOptions {
                scene,
                reference: a.reference.clone(),
                methods: a.methods.clone(),
                budget_seconds: a.budget_seconds,
                out_dir: a.output.clone(),
                resolution,
                max_spp: a.max_spp,
                reference_spp: a.reference_spp,
                single_spp: a.single_spp,
                threads: a.threads,
                ..Default::default()
            };
            fumee::sweep::run(&opts).map(|r| {
                let _ = fumee::sweep::print_report(&r, &mut std::io::stdout());
            })
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e @ fumee::sweep::SweepError::Input(_)) => fail(e.to_string()),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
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
                    fumee::out!("{}", fumee::info::format_table(&r));
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    if json {
        fumee::outln!(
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

fn flicker(
    pattern: &str,
    reference: Option<&str>,
    t: f32,
    roi: Option<&str>,
    (json, skip_non_finite): (bool, bool),
) -> ExitCode {
    use fumee::sequence::flicker::{Region, run};
    let region = match roi {
        Some(r) => {
            let v: Vec<Option<usize>> = r.split(',').map(|x| x.trim().parse().ok()).collect();
            match v.as_slice() {
                [Some(x), Some(y), Some(w), Some(h)] => Region::Roi(*x, *y, *w, *h),
                _ => {
                    eprintln!("error: --roi must look like x,y,w,h (got '{r}')");
                    return ExitCode::from(EXIT_BAD_INPUT);
                }
            }
        }
        None => {
            if !t.is_finite() || !(0.0..=1.0).contains(&t) {
                eprintln!("error: --mask-transmittance-above must be within [0, 1] (got {t})");
                return ExitCode::from(EXIT_BAD_INPUT);
            }
            Region::TransmittanceAbove(t)
        }
    };
    match run(pattern, reference, region, json, skip_non_finite) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

/// A finite f32 option (clap value parser: NaN and ±inf are refused with exit code 2).
fn finite_f32(text: &str) -> Result<f32, String> {
    let v = finite_f64(text)? as f32;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!(
            "must be a finite number (got '{text}', beyond f32)"
        ))
    }
}

/// A finite f64 option (clap value parser: NaN and ±inf are refused with exit code 2).
fn finite_f64(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("must be a finite number (got '{text}')")),
        Err(e) => Err(format!("must be a finite number (got '{text}': {e})")),
    }
}

/// `--resolution WxH` (clap value parser: a malformed size is refused with exit code 2).
fn resolution_arg(text: &str) -> Result<(u32, u32), String> {
    text.split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)))
        .ok_or_else(|| format!("must look like 256x256 (got '{text}')"))
}

fn render(
    path: &std::path::Path,
    spp: Option<u32>,
    seed: Option<u64>,
    threads: Option<usize>,
    output: Option<PathBuf>,
    resolution: Option<(u32, u32)>,
    json: bool,
) -> ExitCode {
    let fail = |msg: String| {
        eprintln!("error: {msg}");
        ExitCode::from(EXIT_BAD_INPUT)
    };
    let mut scene = match fumee::scene::Scene::load(path) {
        Ok(s) => s,
        Err(e) => return fail(e.to_string()),
    };
    if let Some(n) = spp {
        if n == 0 || n > 1_000_000 {
            return fail(format!("--spp must be in [1, 1000000] (got {n})"));
        }
        scene.settings.spp = n;
    }
    if let Some(s) = seed {
        scene.settings.seed = s;
    }
    if let Some(t) = threads {
        if let Err(m) = fumee::scene::check_threads("--threads", t) {
            return fail(m);
        }
        scene
            .warnings
            .extend(fumee::scene::threads_warning("--threads", t));
        scene.settings.threads = Some(t);
    }
    let output_key = if output.is_some() {
        "-o"
    } else {
        "render.output"
    };
    if let Some(o) = output {
        if o.as_os_str().is_empty() {
            return fail("-o is empty: give a file path such as render.exr".into());
        }
        if let Err(m) = scene.output.set_path(&o) {
            return fail(format!("-o {m}"));
        }
    }
    if let Some((w, h)) = resolution {
        match scene.camera.with_resolution(w, h) {
            Ok(c) => scene.camera = c,
            Err(e) => return fail(e.to_string()),
        }
        if let Err(m) = scene.check_memory() {
            return fail(format!("--resolution {w}x{h}: {m}"));
        }
    }
    if let Err(e) = scene.check_outputs(output_key) {
        return fail(e.to_string());
    }
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    for n in &scene.notes {
        eprintln!("note: {n}");
    }
    let progress = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let (image, stats) = fumee::integrator::render(&scene, progress);
    let written = match fumee::integrator::write_outputs(&scene, &image, &stats) {
        Ok(w) => w,
        Err(e) => return fail(e.to_string()),
    };
    if json {
        fumee::outln!(
            "{}",
            serde_json::to_string_pretty(&stats).expect("stats serialise")
        );
    } else {
        let mean = image.mean();
        eprintln!(
            "rendered {}x{} at {} spp in {:.2} s ({:.0} samples/s, {} threads); mean RGB ({:.4}, {:.4}, {:.4})",
            scene.camera.width,
            scene.camera.height,
            scene.settings.spp,
            stats.seconds,
            stats.samples_per_second(),
            stats.threads,
            mean[0],
            mean[1],
            mean[2]
        );
        if stats.invalid_samples > 0 {
            eprintln!(
                "warning: {} samples were not finite and were dropped",
                stats.invalid_samples
            );
        }
        for p in written {
            fumee::outln!("wrote {}", p.display());
        }
    }
    ExitCode::SUCCESS
}
