//! The methods a sweep measures: each is a [`SweepMethod`], a name plus a ladder of
//! quality settings and a way to render one setting. [`registry`] lists them; adding a
//! method (the lead's `cached`) is one `impl` and one line in [`registry`], e.g.
//!
//! ```ignore
//! struct CachedMethod;
//! impl SweepMethod for CachedMethod {
//!     fn name(&self) -> &'static str { "cached" }
//!     fn ladder(&self, o: &LadderOptions) -> Vec<Setting> {
//!         [0.1, 0.03, 0.01].iter().map(|&e| Setting::new(4).with("threshold", e)).collect()
//!     }
//!     fn render(&self, ctx: &mut RenderContext, s: &Setting, seed: u64) -> Result<Rendered, SweepError> {
//!         ctx.render_fumee(Method::Cached, s.spp, seed, |r| r.cache_threshold = s.param("threshold").unwrap() as f32)
//!     }
//! }
//! ```

use super::SweepError;
use crate::film::Image;
use crate::scene::{Method, RenderSettings, Scene};
use std::path::{Path, PathBuf};

/// One rung of a method's quality ladder: samples per pixel plus named parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub spp: u32,
    pub params: Vec<(&'static str, f64)>,
}

impl Setting {
    pub fn new(spp: u32) -> Self {
        Self {
            spp,
            params: Vec::new(),
        }
    }

    pub fn with(mut self, name: &'static str, value: f64) -> Self {
        self.params.push((name, value));
        self
    }

    pub fn param(&self, name: &str) -> Option<f64> {
        self.params.iter().find(|p| p.0 == name).map(|p| p.1)
    }

    /// The CSV/table label, e.g. `spp=4` or `step_voxels=0.5 spp=4`.
    pub fn label(&self) -> String {
        let mut parts: Vec<String> = self
            .params
            .iter()
            .map(|(n, v)| format!("{n}={v}"))
            .collect();
        parts.push(format!("spp={}", self.spp));
        parts.join(" ")
    }
}

/// What bounds the ladders.
#[derive(Clone, Debug)]
pub struct LadderOptions {
    /// Largest spp of the path tracer's ladder 1, 2, 4, …
    pub max_spp: u32,
    /// spp of the single-scattering ladder (each step).
    pub single_spp: u32,
}

/// One measured render.
pub struct Rendered {
    pub image: Image,
    /// Wall time of the render, seconds.
    pub seconds: f64,
    /// Samples the integrator dropped as not finite (0 for external renderers).
    pub invalid_samples: u64,
}

/// What a method needs to render: the loaded scene (settings restored after each
/// render), its file, a scratch folder.
pub struct RenderContext<'a> {
    pub scene: &'a mut Scene,
    pub scene_path: PathBuf,
    pub work_dir: PathBuf,
    /// The sweep changed the scene's resolution (Cycles renders the file's own).
    pub resolution_overridden: bool,
}

impl RenderContext<'_> {
    /// Renders with fumee's integrator `method` at `spp`/`seed`, after `tweak` sets any
    /// other setting; the scene's settings are restored afterwards.
    pub fn render_fumee(
        &mut self,
        method: Method,
        spp: u32,
        seed: u64,
        tweak: impl FnOnce(&mut RenderSettings),
    ) -> Result<Rendered, SweepError> {
        let saved = self.scene.settings.clone();
        self.scene.settings.method = method;
        self.scene.settings.spp = spp;
        self.scene.settings.seed = seed;
        // The cache settings derived for this scene and image (`scene::cache_auto`), under
        // the tweak's own values.
        self.scene.derive_cache_settings();
        tweak(&mut self.scene.settings);
        let (image, stats) = crate::integrator::render(self.scene, false);
        self.scene.settings = saved;
        Ok(Rendered {
            image,
            seconds: stats.seconds,
            invalid_samples: stats.invalid_samples,
        })
    }
}

/// A method of the sweep: a name, a ladder of settings (increasing quality), a render.
pub trait SweepMethod {
    /// The name used by `--methods` and in the CSV.
    fn name(&self) -> &'static str;
    /// Unbiased: its error goes to 0 with quality (else the lowest error is a biased floor).
    fn unbiased(&self) -> bool {
        false
    }
    /// Its error falls as 1/√time beyond the ladder, so an equal-error time may be
    /// extrapolated (unbiased and no fixed start-up cost).
    fn extrapolates(&self) -> bool {
        self.unbiased()
    }
    /// Run when `--methods` is not given (else only when named).
    fn in_default_set(&self) -> bool {
        true
    }
    /// Writes files in the sweep's work folder (an external renderer's script and image).
    fn needs_work_dir(&self) -> bool {
        false
    }
    /// `Some(reason)` when the method cannot run here (it is then skipped with the reason).
    fn unavailable(&self, _ctx: &RenderContext) -> Option<String> {
        None
    }
    /// The settings to measure, from the cheapest to the best.
    fn ladder(&self, opts: &LadderOptions) -> Vec<Setting>;
    fn render(
        &self,
        ctx: &mut RenderContext,
        setting: &Setting,
        seed: u64,
    ) -> Result<Rendered, SweepError>;
}

/// Every method, in chart order (`path_oidn`, `cycles5` and `cycles5_oidn` run only when
/// named).
pub fn registry() -> Vec<Box<dyn SweepMethod>> {
    vec![
        Box::new(PathMethod),
        Box::new(PathDenoisedMethod),
        Box::new(SingleMethod),
        Box::new(CachedMethod),
        Box::new(CyclesMethod::DEFAULT),
        Box::new(CyclesMethod::BPY),
        Box::new(CyclesMethod::BPY_OIDN),
    ]
}

/// The names of [`registry`].
pub fn method_names() -> Vec<&'static str> {
    registry().iter().map(|m| m.name()).collect()
}

/// The reference path tracer: spp 1, 2, 4, …, max_spp.
pub struct PathMethod;

impl SweepMethod for PathMethod {
    fn name(&self) -> &'static str {
        "path"
    }
    fn unbiased(&self) -> bool {
        true
    }
    fn ladder(&self, o: &LadderOptions) -> Vec<Setting> {
        doubling(o.max_spp).into_iter().map(Setting::new).collect()
    }
    fn render(
        &self,
        ctx: &mut RenderContext,
        s: &Setting,
        seed: u64,
    ) -> Result<Rendered, SweepError> {
        ctx.render_fumee(Method::Path, s.spp, seed, |_| {})
    }
}

/// The path tracer's image denoised by Intel Open Image Denoise (`render.denoise`, the
/// first-interaction features): the same spp ladder; its time is the render's plus the
/// features' and the filter's. Biased (the filter's bias is measured by the sweep and
/// the suite). Runs only when named, and only where the library loads.
pub struct PathDenoisedMethod;

impl SweepMethod for PathDenoisedMethod {
    fn name(&self) -> &'static str {
        "path_oidn"
    }
    fn in_default_set(&self) -> bool {
        false
    }
    fn unavailable(&self, _ctx: &RenderContext) -> Option<String> {
        crate::denoise::library().err()
    }
    fn ladder(&self, o: &LadderOptions) -> Vec<Setting> {
        PathMethod.ladder(o)
    }
    fn render(
        &self,
        ctx: &mut RenderContext,
        s: &Setting,
        seed: u64,
    ) -> Result<Rendered, SweepError> {
        let noisy = PathMethod.render(ctx, s, seed)?;
        let d = crate::denoise::denoise(ctx.scene, &noisy.image).map_err(SweepError::Render)?;
        Ok(Rendered {
            image: d.image,
            seconds: noisy.seconds + d.feature_seconds + d.filter_seconds,
            invalid_samples: noisy.invalid_samples,
        })
    }
}

/// The single-scattering preview: step 4, 2, 1, 0.5, 0.25 voxels (shadow step the same).
pub struct SingleMethod;

/// Steps of the single-scattering ladder, voxels.
pub const SINGLE_STEPS: [f64; 5] = [4.0, 2.0, 1.0, 0.5, 0.25];

impl SweepMethod for SingleMethod {
    fn name(&self) -> &'static str {
        "single"
    }
    fn ladder(&self, o: &LadderOptions) -> Vec<Setting> {
        SINGLE_STEPS
            .iter()
            .map(|&h| Setting::new(o.single_spp).with("step_voxels", h))
            .collect()
    }
    fn render(
        &self,
        ctx: &mut RenderContext,
        s: &Setting,
        seed: u64,
    ) -> Result<Rendered, SweepError> {
        let h = s.param("step_voxels").unwrap_or(1.0) as f32;
        ctx.render_fumee(Method::Single, s.spp, seed, |r| {
            r.step_voxels = h;
            r.shadow_step_voxels = h;
        })
    }
}

/// The volume irradiance cache at 16 spp over [`CACHED_RUNGS`] (the surfaces behind, if
/// any, are path traced).
pub struct CachedMethod;

/// Samples per pixel of the cached rungs: with the render pass's lattice a sample costs
/// little, and with multi-jittered pixel positions 16 samples bring the pixel-footprint
/// noise below the records' error.
pub const CACHED_SPP: u32 = 16;

/// (threshold, max_radius_voxels, max_optical_radius) rungs of the cached ladder:
/// looser to tighter interpolation-error thresholds, then zones capped to shorter
/// optical depths (in heterogeneous smoke the error floor is set by how much smoke a
/// zone spans, `[cache] max_optical_radius`), then to 4 voxels (Mantaflow frame, 16 spp,
/// seeds 6–9: 0.25 mfp with 6 voxels 2.01 %, with 4 voxels 1.95 % for 7 % more records).
pub const CACHED_RUNGS: [(f64, f64, f64); 7] = [
    (0.2, 12.0, 1.0),
    (0.1, 8.0, 1.0),
    (0.05, 6.0, 1.0),
    (0.05, 6.0, 0.5),
    (0.05, 6.0, 0.35),
    (0.05, 6.0, 0.25),
    (0.05, 4.0, 0.25),
];

impl SweepMethod for CachedMethod {
    fn name(&self) -> &'static str {
        "cached"
    }
    fn extrapolates(&self) -> bool {
        false
    }
    fn ladder(&self, _o: &LadderOptions) -> Vec<Setting> {
        CACHED_RUNGS
            .iter()
            .map(|&(t, r, o)| {
                Setting::new(CACHED_SPP)
                    .with("threshold", t)
                    .with("max_radius_voxels", r)
                    .with("max_optical_radius", o)
            })
            .collect()
    }
    fn render(
        &self,
        ctx: &mut RenderContext,
        s: &Setting,
        seed: u64,
    ) -> Result<Rendered, SweepError> {
        // A rung's parameters override; a setting without them (the suite's spp rungs)
        // keeps the scene's own (written or derived) values.
        let t = s.param("threshold").map(|v| v as f32);
        let r = s.param("max_radius_voxels").map(|v| v as f32);
        let o = s.param("max_optical_radius").map(|v| v as f32);
        ctx.render_fumee(Method::Cached, s.spp, seed, |rs| {
            if let Some(t) = t {
                rs.cache.threshold = t;
            }
            if let Some(r) = r {
                rs.cache.max_radius_voxels = r;
            }
            if let Some(o) = o {
                rs.cache.max_optical_radius = o;
            }
        })
    }
}

/// Which Blender a [`CyclesMethod`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CyclesRunner {
    /// [`crate::cycles::find_runner`]: `blender` on PATH, else bpy.
    Default,
    /// Only the bpy module ([`crate::cycles::find_bpy_runner`], Blender 5.0).
    Bpy,
}

/// Blender Cycles through `fumee cycles` (script generation and run): spp 1, 4, 16, …
/// up to max_spp. Its time is the whole Blender process (start-up and scene load
/// included). Undenoised it is unbiased; denoised (OpenImageDenoise with the albedo and
/// normal passes) it is not: the denoiser's blur is a bias that does not vanish with spp.
pub struct CyclesMethod {
    pub name: &'static str,
    pub runner: CyclesRunner,
    pub denoise: bool,
}

impl CyclesMethod {
    /// `cycles`: whichever Blender [`crate::cycles::find_runner`] gives, undenoised.
    pub const DEFAULT: CyclesMethod = CyclesMethod {
        name: "cycles",
        runner: CyclesRunner::Default,
        denoise: false,
    };
    /// `cycles5`: Cycles of the bpy module (Blender 5.0), undenoised.
    pub const BPY: CyclesMethod = CyclesMethod {
        name: "cycles5",
        runner: CyclesRunner::Bpy,
        denoise: false,
    };
    /// `cycles5_oidn`: Cycles of the bpy module, denoised with OpenImageDenoise.
    pub const BPY_OIDN: CyclesMethod = CyclesMethod {
        name: "cycles5_oidn",
        runner: CyclesRunner::Bpy,
        denoise: true,
    };

    fn runner(&self) -> Result<crate::cycles::Runner, String> {
        match self.runner {
            CyclesRunner::Default => crate::cycles::find_runner().ok_or_else(|| {
                format!(
                    "Blender is not installed (apt-get install -y --no-install-recommends blender, or {})",
                    crate::cycles::BPY_INSTALL_HINT
                )
            }),
            CyclesRunner::Bpy => {
                crate::cycles::find_bpy_runner().map(|b| crate::cycles::Runner::Bpy(b.python))
            }
        }
    }
}

impl SweepMethod for CyclesMethod {
    fn name(&self) -> &'static str {
        self.name
    }
    fn unbiased(&self) -> bool {
        !self.denoise
    }
    fn extrapolates(&self) -> bool {
        // Its time includes Blender's start-up: no 1/√t extrapolation.
        false
    }
    fn in_default_set(&self) -> bool {
        // `cycles` already runs bpy when there is no `blender`.
        self.runner == CyclesRunner::Default
    }
    fn needs_work_dir(&self) -> bool {
        true
    }
    fn unavailable(&self, ctx: &RenderContext) -> Option<String> {
        if let Err(why) = self.runner() {
            return Some(why);
        }
        if ctx.resolution_overridden {
            return Some(
                "--resolution changes the image size, but Cycles renders the scene file's own: set [camera] resolution in the scene instead".into(),
            );
        }
        None
    }
    fn ladder(&self, o: &LadderOptions) -> Vec<Setting> {
        let mut v = Vec::new();
        let mut n = 1u32;
        while n <= o.max_spp.max(1) {
            v.push(Setting::new(n));
            n *= 4;
        }
        v
    }
    fn render(
        &self,
        ctx: &mut RenderContext,
        s: &Setting,
        seed: u64,
    ) -> Result<Rendered, SweepError> {
        let runner = self.runner().map_err(SweepError::Render)?;
        let stem = format!("{}_{}_{seed}", self.name, s.spp);
        let exr = ctx.work_dir.join(format!("{stem}.exr"));
        let script_path = ctx.work_dir.join(format!("{stem}.py"));
        let script = crate::cycles::generate(
            &ctx.scene_path,
            &crate::cycles::ScriptOptions {
                spp: Some(s.spp),
                seed: Some(seed),
                output: Some(exr.clone()),
                denoise: self.denoise,
            },
        )
        .map_err(|e| SweepError::Input(e.to_string()))?;
        write_text(&script_path, &script.text)?;
        let rep = crate::cycles::run(&script_path, &runner, &[]).map_err(|e| match e {
            crate::cycles::CyclesError::Unsupported(m) => {
                SweepError::Input(format!("{}: {m}", self.name))
            }
            e => SweepError::Render(e.to_string()),
        })?;
        if let (Some(vc), Some(needed)) = (
            script.voxel_centre,
            rep.result["voxel_centre_needed"].as_str(),
        ) && crate::cycles::vc_name(vc) != needed
        {
            eprintln!(
                "warning: {}: Blender {} places voxel centres as voxel_centre = \"{needed}\", the scene uses \"{}\": its error includes a half-voxel offset",
                self.name,
                rep.result["blender"].as_str().unwrap_or("?"),
                crate::cycles::vc_name(vc)
            );
        }
        let image = crate::film::read_exr(&exr).map_err(|e| SweepError::Render(e.to_string()))?;
        let _ = std::fs::remove_file(&exr);
        let _ = std::fs::remove_file(&script_path);
        Ok(Rendered {
            image,
            seconds: rep.wall_seconds,
            invalid_samples: 0,
        })
    }
}

/// 1, 2, 4, … ≤ max (at least [1]).
pub fn doubling(max: u32) -> Vec<u32> {
    let mut v = vec![1u32];
    while let Some(&l) = v.last() {
        if l.saturating_mul(2) > max {
            break;
        }
        v.push(l * 2);
    }
    v
}

pub(crate) fn write_text(path: &Path, text: &str) -> Result<(), SweepError> {
    std::fs::write(path, text)
        .map_err(|e| SweepError::Output(format!("{}: cannot write: {e}", path.display())))
}
