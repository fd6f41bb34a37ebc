//! The options of `fumee sweep` and what it runs: one scene's sweep ([`super::run`]) or
//! a suite ([`super::stability::run_suite`]).

use super::SweepError;
use super::stability::{SuiteOptions, format_row, run_suite};
use std::path::PathBuf;

/// Options of `fumee sweep`.
#[derive(Clone, Debug, clap::Args)]
pub struct SweepArgs {
    /// Scene file (.toml) or .vdb (not with --suite).
    pub scene: Option<PathBuf>,
    /// A converged reference EXR (default: a path-traced one made on the spot).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Methods, comma separated (default: path,single,cached,cycles; also cycles5 and
    /// cycles5_oidn: Cycles of bpy 5.0, undenoised and denoised with OpenImageDenoise).
    #[arg(long, value_delimiter = ',')]
    pub methods: Vec<String>,
    /// Time budget per method, seconds (rungs predicted to exceed it are skipped).
    #[arg(value_parser = crate::args::finite_f64, long)]
    pub budget_seconds: Option<f64>,
    /// Output folder (sweep.csv, sweep.png, sweep.svg, readings.txt).
    #[arg(short, long, default_value = "sweep")]
    pub output: PathBuf,
    /// Image size WxH (overrides the scene; then Cycles is skipped).
    #[arg(long, value_parser = crate::args::resolution_arg)]
    pub resolution: Option<(u32, u32)>,
    /// Largest spp of the path tracer's ladder 1, 2, 4, ... (and Cycles' 1, 4, 16, ...).
    #[arg(long, default_value_t = 256)]
    pub max_spp: u32,
    /// spp of the on-the-spot reference (default 16 x --max-spp; stability: 1024).
    #[arg(long)]
    pub reference_spp: Option<u32>,
    /// spp of each single-scattering rung.
    #[arg(long, default_value_t = 4)]
    pub single_spp: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run a suite instead of one scene: `stability`.
    #[arg(long)]
    pub suite: Option<String>,
    /// Stability suite: image edge, pixels.
    #[arg(long, default_value_t = 32)]
    pub suite_resolution: u32,
    /// Stability suite: spp of the path tracer.
    #[arg(long, default_value_t = 64)]
    pub path_spp: u32,
    /// Stability suite: only these scenes (comma separated).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
}

impl SweepArgs {
    /// The options of one scene's sweep, or the message of bad input (no scene).
    pub fn sweep_options(&self) -> Result<super::SweepOptions, SweepError> {
        let Some(scene) = self.scene.clone() else {
            return Err(SweepError::Input(
                "give a SCENE (.toml or .vdb) or --suite stability".into(),
            ));
        };
        Ok(super::SweepOptions {
            scene,
            reference: self.reference.clone(),
            methods: self.methods.clone(),
            budget_seconds: self.budget_seconds,
            out_dir: self.output.clone(),
            resolution: self.resolution,
            max_spp: self.max_spp,
            reference_spp: self.reference_spp,
            single_spp: self.single_spp,
            threads: self.threads,
            ..Default::default()
        })
    }

    /// The options of the stability suite, or the message of bad input (a scene or a
    /// reference given: the suite makes its own).
    pub fn suite_options(&self) -> Result<SuiteOptions, SweepError> {
        if self.scene.is_some() || self.reference.is_some() {
            return Err(SweepError::Input(
                "--suite stability makes its own scenes: give no SCENE or --reference".into(),
            ));
        }
        Ok(SuiteOptions {
            out_dir: self.output.clone(),
            resolution: self.suite_resolution,
            path_spp: self.path_spp,
            reference_spp: self.reference_spp.unwrap_or(1024),
            single_spp: self.single_spp.max(1),
            threads: self.threads,
            only: self.only.clone(),
            progress: true,
        })
    }
}

/// `fumee sweep`: runs the sweep or the suite `a` asks for and prints its report (the
/// rows and the files written).
pub fn command(a: &SweepArgs) -> Result<(), SweepError> {
    if a.threads == Some(0) {
        return Err(SweepError::Input("--threads must be at least 1".into()));
    }
    match a.suite.as_deref() {
        Some("stability") => {
            let rows = run_suite(&a.suite_options()?)?;
            for r in &rows {
                crate::outln!("{}", format_row(r));
            }
            crate::outln!("wrote {}", a.output.join("stability.csv").display());
            crate::outln!("wrote {}", a.output.join("stability.md").display());
            Ok(())
        }
        Some(other) => Err(SweepError::Input(format!(
            "--suite: unknown suite '{other}' (known: stability)"
        ))),
        None => {
            let r = super::run(&a.sweep_options()?)?;
            let _ = super::print_report(&r, &mut std::io::stdout());
            Ok(())
        }
    }
}
