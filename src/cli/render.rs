//! `fumee render`: one scene rendered with the command line's overrides of its settings.

use crate::args::{finite_f32, resolution_arg};
use crate::scene::{Method, Scene};
use std::path::PathBuf;

/// `--method`: the rendering method, as [`Method`] (`[render] method` of a scene file).
/// The variants carry no doc comment, so that `--help` lists the values on one line
/// as `-h` does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    // Unbiased volumetric path tracing (the reference).
    Path,
    // Single-scattering preview by ray marching.
    Single,
    // The volume irradiance cache (settings in `[cache]`).
    Cached,
    // Chosen per scene by pilot renders, for the target error.
    Auto,
}

impl MethodArg {
    /// The scene method named by `m`, `None` for `auto`.
    fn method(self) -> Option<Method> {
        match self {
            MethodArg::Path => Some(Method::Path),
            MethodArg::Single => Some(Method::Single),
            MethodArg::Cached => Some(Method::Cached),
            MethodArg::Auto => None,
        }
    }
}

/// Options of `fumee render`.
#[derive(Clone, Debug, clap::Args)]
pub struct RenderArgs {
    /// Scene file (.toml) or a .vdb file.
    pub scene: PathBuf,
    /// Samples per pixel (overrides the scene, and its target_error).
    #[arg(long, conflicts_with = "target_error")]
    pub spp: Option<u32>,
    /// Render until the estimated relative error of the smoke pixels is at most this
    /// (e.g. 0.02), in rounds of doubling samples (overrides the scene's spp).
    #[arg(long, value_name = "ERROR", value_parser = finite_f32, allow_negative_numbers = true)]
    pub target_error: Option<f32>,
    /// Cap of a target-error render, samples per pixel (even; default 4096).
    #[arg(long, value_name = "SPP")]
    pub max_spp: Option<u32>,
    /// Random seed: the same seed gives the same image at any thread count.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output EXR (a PNG is written beside it).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Image size WxH (overrides the scene), e.g. 256x256.
    #[arg(long, value_parser = resolution_arg)]
    pub resolution: Option<(u32, u32)>,
    /// Method (overrides the scene's): path (the reference), single (single-scattering
    /// preview), cached (irradiance cache; isotropic smoke only), auto (the cheapest
    /// expected to meet the target error, 0.02 unless given).
    #[arg(long, value_enum)]
    pub method: Option<MethodArg>,
    /// Bounce limit (overrides the scene's): N allows N+1 scattering vertices; 0 is single
    /// scattering.
    #[arg(long, value_name = "N")]
    pub max_bounces: Option<u32>,
    /// Exposure of the PNG, stops (overrides the scene's).
    #[arg(long, value_name = "STOPS", value_parser = finite_f32, allow_negative_numbers = true)]
    pub exposure: Option<f32>,
    /// Denoise with Intel Open Image Denoise (overrides `render.denoise`): `--denoise`,
    /// `--denoise=true` or `--denoise=false`. The undenoised image is written beside the
    /// output as `<stem>_noisy.exr`.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true", require_equals = true)]
    pub denoise: Option<bool>,
    /// Print the render statistics as JSON.
    #[arg(long)]
    pub json: bool,
}

impl RenderArgs {
    /// Applies the overrides to `scene`, checking each as the scene file's key would be;
    /// returns where the output path comes from (`-o` or `render.output`), or the message
    /// of the first override refused.
    pub fn apply(&self, scene: &mut Scene) -> Result<&'static str, String> {
        if let Some(n) = self.spp {
            if n == 0 || n > 1_000_000 {
                return Err(format!("--spp must be in [1, 1000000] (got {n})"));
            }
            scene.settings.spp = n;
            scene.settings.target_error = None;
        }
        if let Some(t) = self.target_error {
            crate::scene::check_target_error("--target-error", t)?;
            if scene.settings.edge_spp > 0 {
                return Err(format!(
                    "--target-error: the scene's render.edge_spp = {} cannot be combined with a target (a target render takes the same samples in every pixel)",
                    scene.settings.edge_spp
                ));
            }
            scene.settings.target_error = Some(t);
        }
        if let Some(s) = self.seed {
            scene.settings.seed = s;
        }
        if let Some(t) = self.threads {
            crate::scene::check_threads("--threads", t)?;
            scene
                .warnings
                .extend(crate::scene::threads_warning("--threads", t));
            scene.settings.threads = Some(t);
        }
        if let Some(m) = self.method {
            scene.settings.auto_method = m == MethodArg::Auto;
            scene.settings.method = m.method().unwrap_or(Method::Path);
            if scene.settings.auto_method && scene.settings.target_error.is_none() {
                if self.spp.is_some() {
                    return Err(
                        "--method auto chooses the method for a target error: give --target-error instead of --spp".into(),
                    );
                }
                if scene.settings.edge_spp > 0 {
                    return Err(format!(
                        "--method auto: the scene's render.edge_spp = {} cannot be combined with a target error (a target render takes the same samples in every pixel)",
                        scene.settings.edge_spp
                    ));
                }
                scene.settings.target_error = Some(crate::scene::DEFAULT_AUTO_TARGET);
            }
            scene.derive_cache_settings();
        }
        if let Some(n) = self.max_spp {
            if scene.settings.target_error.is_none() {
                return Err(format!(
                    "--max-spp {n} caps a target-error render, but there is no target: give --target-error (e.g. 0.02)"
                ));
            }
            crate::scene::check_max_spp("--max-spp", n)?;
            scene.settings.max_spp = n;
        }
        if scene.settings.auto_method && scene.settings.target_error.is_none() {
            return Err(
                "method = \"auto\" chooses the method for a target error, and --spp removed the scene's render.target_error: give --target-error instead".into(),
            );
        }
        if let Some(n) = self.max_bounces {
            scene.settings.max_bounces = n;
        }
        if let Some(d) = self.denoise {
            scene.settings.denoise = d;
            scene
                .check_memory()
                .map_err(|m| format!("--denoise: {m}"))?;
        }
        if let Some(e) = self.exposure {
            if e.abs() > 64.0 {
                return Err(format!("--exposure must be within ±64 stops (got {e})"));
            }
            scene.output.exposure = e;
        }
        let output_key = if self.output.is_some() {
            "-o"
        } else {
            "render.output"
        };
        if let Some(o) = &self.output {
            if o.as_os_str().is_empty() {
                return Err("-o is empty: give a file path such as render.exr".into());
            }
            scene.output.set_path(o).map_err(|m| format!("-o {m}"))?;
        }
        if let Some((w, h)) = self.resolution {
            scene.set_resolution(w, h).map_err(|e| e.to_string())?;
            scene
                .check_memory()
                .map_err(|m| format!("--resolution {w}x{h}: {m}"))?;
        }
        Ok(output_key)
    }
}

/// `fumee render`: loads the scene, applies the overrides, renders it, writes its outputs
/// and prints what was written (or the statistics as JSON); the error message of bad
/// input otherwise.
pub fn render(a: &RenderArgs) -> Result<(), String> {
    let mut scene = Scene::load(&a.scene).map_err(|e| e.to_string())?;
    let output_key = a.apply(&mut scene)?;
    scene.check_outputs(output_key).map_err(|e| e.to_string())?;
    if scene.settings.denoise {
        let key = if a.denoise.is_some() {
            "--denoise".to_string()
        } else {
            format!("{}: render.denoise = true", a.scene.display())
        };
        crate::denoise::library().map_err(|m| format!("{key}: {m}"))?;
    }
    if scene.legibility.is_some() {
        crate::visibility::legibility::sign_pixels(&scene)
            .map_err(|m| format!("{}: {m}", a.scene.display()))?;
    }
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    for n in &scene.notes {
        eprintln!("note: {n}");
    }
    let progress = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let (image, stats) = if scene.settings.target_error.is_some() {
        let (image, stats) =
            crate::integrator::target::render_to_target(&scene, progress, &mut |line| {
                eprintln!("{line}")
            });
        let t = stats.target.as_ref().expect("a target render reports");
        scene.settings.spp = t.spp;
        scene.settings.method = t.method;
        if !t.reached {
            eprintln!(
                "warning: the target error {} was not met: {}",
                t.target, t.stop
            );
        }
        (image, stats)
    } else {
        crate::integrator::render(&scene, progress)
    };
    let denoised = if scene.settings.denoise {
        Some(crate::denoise::denoise(&scene, &image)?)
    } else {
        None
    };
    let written = crate::integrator::write_outputs(&scene, &image, &stats, denoised.as_ref())
        .map_err(|e| e.to_string())?;
    if a.json {
        crate::outln!(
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
        if let Some(d) = &denoised {
            eprintln!("{}", d.summary());
        }
        if stats.invalid_samples > 0 {
            eprintln!(
                "warning: {} samples were not finite and were dropped",
                stats.invalid_samples
            );
        }
        for p in written {
            crate::outln!("wrote {}", p.display());
        }
    }
    Ok(())
}
