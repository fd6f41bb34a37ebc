//! `fumee bench presets`: the cached method's `default` preset against the thesis as
//! written (`preset = "thesis"`), and the effect of each choice on which they differ.
//!
//! For every scene: a path-traced reference rendered as two independent halves; then,
//! over `--seeds`, the default preset, the thesis preset, and the default with one
//! thesis choice at a time (the choice's keys set to the thesis preset's values), each at
//! 16 spp like the cached ladder of `fumee sweep`. A surface choice is measured only on a
//! scene with surfaces, on top of `surfaces = "aric"` (the thesis' surface method), and
//! against that configuration.
//!
//! **Error**: relative RMSE ([`crate::film::Metrics`]) against the reference over the
//! scene's pixels (smoke scenes: the pixels whose reference transmittance is below 0.95;
//! the room: every pixel), RMS over the seeds, with the reference's own noise removed in
//! quadrature: the mean of two halves has half the variance of one, so its RMSE is
//! `rmse(h1, h2)/2`, and `e_net = sqrt(max(0, e² − e_ref²))`. **Time**: wall-clock
//! seconds of the whole render (fill included), median over the seeds, and the median
//! over the seeds of its ratio to its baseline's (the default preset, or `surfaces =
//! "aric"` for the ARIC choice), the two rendered one after the other with the same seed
//! so that both see the same machine load.
//!
//! Scenes (`--scenes`):
//! - **smoke**: the bundled Mantaflow frame under the default sun and sky, open (the
//!   benchmarks' front view, σ_t = 10 per unit density);
//! - **corridor**: the thesis' corridor (`examples/corridor.toml`): 18 m of thin
//!   homogeneous smoke lit by five point lights, no walls;
//! - **room**: the Mantaflow frame inside a glTF room lit by a ceiling panel
//!   (`fumee bench surface`'s corridor room).

use super::room::write_scene;
use super::{BenchError, load_bench_scene, locate, median};
use crate::film::{Image, compare};
use crate::scene::{CacheSettings, Method, Scene, SurfaceMethod};
use crate::sweep::average;
use crate::sweep::methods::CACHED_SPP;

/// Options of `fumee bench presets`.
#[derive(Clone, Debug, clap::Args)]
pub struct PresetsBench {
    /// Scenes, comma-separated: smoke, corridor, room.
    #[arg(long, value_delimiter = ',', default_value = "smoke,corridor,room")]
    pub scenes: Vec<String>,
    /// Image size WxH (default: 96x72 smoke, 96x48 corridor, 64x48 room).
    #[arg(long, value_parser = crate::args::resolution_arg)]
    pub resolution: Option<(u32, u32)>,
    /// Samples per pixel of the path-traced reference (two halves).
    #[arg(long, default_value_t = 2048)]
    pub reference_spp: u32,
    /// Seeds of every cached configuration, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "3,4")]
    pub seeds: Vec<u64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Where a [`PresetChoice`] is measured, and against which baseline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChoiceScope {
    /// Every scene, against the default preset.
    Volume,
    /// Scenes with surfaces, against the default preset.
    Surfaces,
    /// Scenes with surfaces, on top of and against `surfaces = "aric"`.
    Aric,
}

/// One choice on which the presets differ: its name, the default's and the thesis'
/// values (`[cache]` keys, comma-separated), and how to set it to the thesis' value.
pub struct PresetChoice {
    pub name: &'static str,
    pub default: &'static str,
    pub thesis: &'static str,
    /// Where the choice is measured.
    pub scope: ChoiceScope,
    pub apply: fn(&mut CacheSettings, &CacheSettings),
}

/// Every choice of [`CacheSettings::thesis`] that departs from the default, with the
/// keys it sets (`temporal_lattice` goes with `lattice`).
pub const PRESET_CHOICES: [PresetChoice; 12] = [
    PresetChoice {
        name: "direct light",
        default: "direct = \"exact\"",
        thesis: "direct = \"records\"",
        scope: ChoiceScope::Volume,
        apply: |s, t| s.direct = t.direct,
    },
    PresetChoice {
        name: "gradients",
        default: "gradients = \"analytic\"",
        thesis: "gradients = \"fit\"",
        scope: ChoiceScope::Volume,
        apply: |s, t| s.gradients = t.gradients,
    },
    PresetChoice {
        name: "sources' κ",
        default: "source_extinction = \"local\"",
        thesis: "source_extinction = \"path\"",
        scope: ChoiceScope::Volume,
        apply: |s, t| s.source_extinction = t.source_extinction,
    },
    PresetChoice {
        name: "integration",
        default: "integration = \"voxel\"",
        thesis: "integration = \"trapezoid\"",
        scope: ChoiceScope::Volume,
        apply: |s, t| s.integration = t.integration,
    },
    PresetChoice {
        name: "lattice",
        default: "lattice = true, temporal_lattice = true",
        thesis: "lattice = false, temporal_lattice = false",
        scope: ChoiceScope::Volume,
        apply: |s, t| {
            s.lattice = t.lattice;
            s.temporal_lattice = t.temporal_lattice;
        },
    },
    PresetChoice {
        name: "optical cap",
        default: "max_optical_radius = 1",
        thesis: "max_optical_radius = inf",
        scope: ChoiceScope::Volume,
        apply: |s, t| s.max_optical_radius = t.max_optical_radius,
    },
    PresetChoice {
        name: "initial axes",
        default: "initial_axes = \"axis\"",
        thesis: "initial_axes = \"samples\"",
        scope: ChoiceScope::Volume,
        apply: |s, t| s.initial_axes = t.initial_axes,
    },
    PresetChoice {
        name: "first records",
        default: "first_records = \"importance\"",
        thesis: "first_records = \"uniform\"",
        scope: ChoiceScope::Volume,
        apply: |s, t| s.first_records = t.first_records,
    },
    PresetChoice {
        name: "fill skip",
        default: "fill_skip_covered = true",
        thesis: "fill_skip_covered = false",
        scope: ChoiceScope::Volume,
        apply: |s, t| s.fill_skip_covered = t.fill_skip_covered,
    },
    PresetChoice {
        name: "surfaces",
        default: "surfaces = \"path\"",
        thesis: "surfaces = \"aric\"",
        scope: ChoiceScope::Surfaces,
        apply: |s, t| s.surfaces = t.surfaces,
    },
    PresetChoice {
        name: "ARIC shape shadows",
        default: "surface_shape_shadow_rays = 32",
        thesis: "surface_shape_shadow_rays = 0",
        scope: ChoiceScope::Aric,
        apply: |s, t| s.surface_shape_shadow_rays = t.surface_shape_shadow_rays,
    },
    PresetChoice {
        name: "ARIC guided paths",
        default: "surface_guide = 0.25",
        thesis: "surface_guide = 0",
        scope: ChoiceScope::Aric,
        apply: |s, t| s.surface_guide = t.surface_guide,
    },
];

/// One measured configuration.
struct Measured {
    error: f64,
    seconds: f64,
    /// Median over the seeds of its time over its baseline's (rendered just before).
    time_ratio: f64,
    records: usize,
}

/// `fumee bench presets` (see the module doc).
pub fn presets(opts: &PresetsBench) -> Result<(), BenchError> {
    if opts.threads == Some(0) || opts.reference_spp < 64 || opts.seeds.is_empty() {
        return Err(BenchError::Input(
            "--threads must be at least 1, --reference-spp at least 64, --seeds not empty".into(),
        ));
    }
    if let Some(other) = opts
        .scenes
        .iter()
        .find(|s| !["smoke", "corridor", "room"].contains(&s.as_str()))
    {
        return Err(BenchError::Input(format!(
            "unknown scene '{other}' (smoke, corridor, room)"
        )));
    }
    crate::outln!(
        "bench presets: cached at {CACHED_SPP} spp, seeds {:?}; path reference 2 × {} spp",
        opts.seeds,
        opts.reference_spp / 2
    );
    let dir = std::env::temp_dir().join(format!("fumee-bench-presets-{}", std::process::id()));
    std::fs::create_dir_all(&dir)
        .map_err(|e| BenchError::Input(format!("{}: {e}", dir.display())))?;
    let result = opts
        .scenes
        .iter()
        .try_for_each(|which| scene_of(which, &dir, opts));
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// Loads scene `which` (writes the room's files into `dir`) and benches it.
fn scene_of(which: &str, dir: &std::path::Path, opts: &PresetsBench) -> Result<(), BenchError> {
    let (mut scene, masked) = if which == "room" {
        let res = opts.resolution.unwrap_or((64, 48));
        let (path, _) = write_scene(dir, "corridor", res)?;
        (Scene::load(&path)?, false)
    } else {
        let (file, res) = match which {
            "smoke" => ("volumes/fluid_data_0040.vdb", (96, 72)),
            _ => ("examples/corridor.toml", (96, 48)),
        };
        let mut scene = load_bench_scene(&locate(file))?;
        let (w, h) = opts.resolution.unwrap_or(res);
        scene.camera = scene
            .camera
            .with_resolution(w, h)
            .map_err(|e| BenchError::Input(e.to_string()))?;
        (scene, true)
    };
    scene.settings.threads = opts.threads;
    bench_scene(which, &mut scene, masked, opts)
}

fn bench_scene(
    which: &str,
    scene: &mut Scene,
    masked: bool,
    opts: &PresetsBench,
) -> Result<(), BenchError> {
    let has_surfaces = !scene.surfaces.is_empty();
    let half = opts.reference_spp / 2;
    let run = |scene: &mut Scene, method: Method, spp: u32, seed: u64| {
        scene.settings.method = method;
        scene.settings.spp = spp;
        scene.settings.seed = seed;
        crate::integrator::render(scene, false)
    };
    let (h1, s1) = run(scene, Method::Path, half, 1);
    let (h2, s2) = run(scene, Method::Path, half, 2);
    let mask: Vec<bool> = match h1.aov("transmittance") {
        Some(a) if masked => a.data.iter().map(|&t| t < 0.95).collect(),
        _ => vec![true; h1.pixels.len()],
    };
    let rel_rmse =
        |a: &Image, b: &Image| compare(a, b, Some(&mask)).map_or(f64::NAN, |m| m.relative_rmse);
    let reference = average(&h1, &h2);
    let e_ref = 0.5 * rel_rmse(&h1, &h2);
    let (w, h) = (scene.camera.width, scene.camera.height);
    crate::outln!(
        "scene {which}: {w}x{h}, {} pixels compared; reference in {:.1} s, its own relative RMSE ≈ {:.2} % (removed in quadrature)",
        mask.iter().filter(|&&m| m).count(),
        s1.seconds + s2.seconds,
        100.0 * e_ref
    );
    let thesis = CacheSettings::thesis();
    // Each configuration's renders alternate with its baseline's, seed by seed, so that
    // both see the same machine load: the time ratio is the median of the pairs' ratios.
    let measure =
        |scene: &mut Scene, settings: &CacheSettings, baseline: Option<&CacheSettings>| {
            let (mut e2, mut secs, mut ratios, mut records) = (0.0, Vec::new(), Vec::new(), 0);
            for &seed in &opts.seeds {
                let base_seconds = baseline.map(|b| {
                    scene.settings.cache = b.clone();
                    run(scene, Method::Cached, CACHED_SPP, seed).1.seconds
                });
                scene.settings.cache = settings.clone();
                let (img, stats) = run(scene, Method::Cached, CACHED_SPP, seed);
                let e = rel_rmse(&img, &reference);
                e2 += e * e;
                secs.push(stats.seconds);
                ratios.push(base_seconds.map_or(1.0, |b| stats.seconds / b.max(1e-9)));
                if let Some(c) = &stats.cache {
                    records += c.records + c.surface.as_ref().map_or(0, |s| s.records);
                }
            }
            let n = opts.seeds.len();
            let e = (e2 / n as f64).sqrt();
            Measured {
                error: (e * e - e_ref * e_ref).max(0.0).sqrt(),
                seconds: median(&mut secs),
                time_ratio: median(&mut ratios),
                records: records / n,
            }
        };
    let row = |label: &str, m: &Measured| {
        crate::outln!(
            "  {label:<56} {:>8.2} % {:>9.2} s {:>7.2}x {:>8}",
            100.0 * m.error,
            m.seconds,
            m.time_ratio,
            m.records
        );
    };
    crate::outln!(
        "  {:<56} {:>10} {:>11} {:>8} {:>8}",
        "configuration",
        "rel.RMSE",
        "seconds",
        "time",
        "records"
    );
    let default = CacheSettings::default();
    row("default preset", &measure(scene, &default, None));
    row("thesis preset", &measure(scene, &thesis, Some(&default)));
    let aric = CacheSettings {
        surfaces: SurfaceMethod::Aric,
        ..default.clone()
    };
    for c in &PRESET_CHOICES {
        let (base, name) = match c.scope {
            ChoiceScope::Volume => (&default, "default"),
            _ if !has_surfaces => continue,
            ChoiceScope::Surfaces => (&default, "default"),
            ChoiceScope::Aric => (&aric, "aric"),
        };
        let mut s = base.clone();
        (c.apply)(&mut s, &thesis);
        let label = format!("{name} + {}", c.thesis);
        row(&label, &measure(scene, &s, Some(base)));
    }
    Ok(())
}
