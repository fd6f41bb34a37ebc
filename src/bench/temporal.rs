//! `fumee bench temporal`: the cached method's temporal reuse on a Mantaflow sequence
//! with a moving camera.

use super::{BenchError, locate};
use crate::cache::{CacheStats, FrameCache, TemporalCache, TemporalStats};
use crate::film::{Image, compare};
use crate::integrator::render_with_cache;
use crate::scene::{Camera, Method, Scene};
use std::path::PathBuf;
use std::sync::Arc;

/// Options of `fumee bench temporal`.
#[derive(Clone, Debug, clap::Args)]
pub struct TemporalBench {
    /// Folder of .vdb steps (default: ../shared/data/mantaflow_corridor).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Number of frames.
    #[arg(long, default_value_t = 10)]
    pub frames: usize,
    /// First step (1 = the folder's first .vdb in sorted order).
    #[arg(long, default_value_t = 1)]
    pub first: usize,
    /// Render the first step in every frame (static smoke; the camera still moves).
    #[arg(long)]
    pub static_smoke: bool,
    /// Also time independent frames that each build their own irradiance lattice.
    #[arg(long)]
    pub lattice_baseline: bool,
    /// Put the smoke in the surface bench's corridor room with ARIC surface records
    /// (so surface records are carried too).
    #[arg(long)]
    pub room: bool,
    /// Image size WxH.
    #[arg(long, default_value = "96x72", value_parser = crate::args::resolution_arg)]
    pub resolution: (u32, u32),
    #[arg(long, default_value_t = 2)]
    pub spp: u32,
    /// Camera orbit per frame, degrees.
    #[arg(value_parser = crate::args::finite_f32, long, default_value_t = 1.0)]
    pub orbit: f32,
    /// `[cache] directions` (paths per volume record) of every run.
    #[arg(long, default_value_t = 128)]
    pub directions: usize,
    /// `[cache] directions` of the temporal-cache run only (default: `--directions`), to
    /// compare it with independent frames at equal error.
    #[arg(long)]
    pub temporal_directions: Option<usize>,
    /// Camera samples per pixel of the temporal-cache run only (default: `--spp`).
    #[arg(long)]
    pub temporal_spp: Option<u32>,
    /// temporal_tolerance of the reuse run.
    #[arg(value_parser = crate::args::finite_f32, long, default_value_t = 0.05)]
    pub tolerance: f32,
    /// temporal_span of the temporal-cache run (records interpolated in time between key
    /// frames this far apart); 1 skips that run.
    #[arg(long, default_value_t = 8)]
    pub span: u32,
    /// temporal_error of the temporal-cache run.
    #[arg(value_parser = crate::args::finite_f32, long, default_value_t = 0.05)]
    pub temporal_error: f32,
    /// Write every run's frames there as EXR (`independent_0001.exr`, `reuse_…`,
    /// `temporal_…`), to compare them with other renders.
    #[arg(long)]
    pub save_frames: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub baselines: super::temporal_baselines::BaselineOptions,
}

/// `[cache]` keys of the room's surface cache (`--room`): the surface bench's ARIC rung
/// 2048 + 512, ρ 0.02, R 0.03 (3.0 % on the corridor room at 64 spp).
const ROOM_CACHE: &str = "surfaces = \"aric\"\nsurface_directions = 2048\nsurface_light_samples = 512\n\
                          surface_threshold = 0.02\nsurface_max_radius = 0.03\n";

/// One way of rendering the sequence: per-frame images and figures.
#[derive(Default)]
struct Run {
    frames: Vec<Image>,
    stats: Vec<CacheStats>,
    seconds: Vec<f64>,
}

impl Run {
    fn total(&self) -> f64 {
        self.seconds.iter().sum()
    }
    fn fill(&self) -> f64 {
        self.stats.iter().map(|s| s.fill_seconds).sum()
    }
    fn render(&self) -> f64 {
        self.total() - self.fill()
    }
    fn built(&self) -> usize {
        self.stats.iter().map(|s| s.new_records).sum()
    }
}

/// The sequence's scenes: Mantaflow steps with the first step's lights and the camera
/// orbiting the first step's target, rendered at `spp` camera samples per pixel with
/// `directions` paths per volume record.
fn load_scenes(
    opts: &TemporalBench,
    spp: u32,
    directions: usize,
) -> Result<(Vec<Scene>, PathBuf), BenchError> {
    let dir = opts
        .dir
        .clone()
        .unwrap_or_else(|| locate("../shared/data/mantaflow_corridor"));
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| BenchError::Input(format!("{}: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "vdb"))
        .collect();
    files.sort();
    let skip = opts.first.max(1) - 1;
    let files: Vec<PathBuf> = if opts.static_smoke {
        files
            .get(skip)
            .map(|f| vec![f.clone(); opts.frames])
            .unwrap_or_default()
    } else {
        files.into_iter().skip(skip).take(opts.frames).collect()
    };
    if files.len() < 2 {
        return Err(BenchError::Input(format!(
            "{}: needs at least 2 .vdb steps from step {}",
            dir.display(),
            opts.first
        )));
    }
    // With `room`, each step's scene file is written (with the room's glTF) into a
    // temporary folder and loaded from there.
    let room_dir = opts
        .room
        .then(|| std::env::temp_dir().join(format!("fumee-bench-temporal-{}", std::process::id())));
    if let Some(d) = &room_dir {
        std::fs::create_dir_all(d)
            .map_err(|e| BenchError::Input(format!("{}: {e}", d.display())))?;
    }
    let load = |k: usize, f: &PathBuf| -> Result<Scene, BenchError> {
        let Some(d) = &room_dir else {
            return super::load_bench_scene(f);
        };
        let text = super::room::corridor_room_text(d, opts.resolution, f, ROOM_CACHE)?;
        let p = d.join(format!("frame_{k:04}.toml"));
        std::fs::write(&p, text).map_err(|e| BenchError::Input(format!("{}: {e}", p.display())))?;
        Ok(Scene::load(&p)?)
    };
    let loaded: Result<Vec<Scene>, BenchError> =
        files.iter().enumerate().map(|(k, f)| load(k, f)).collect();
    if let Some(d) = &room_dir {
        let _ = std::fs::remove_dir_all(d);
    }
    let mut scenes = loaded?;
    let c0 = scenes[0].camera.clone();
    let lights = scenes[0].lights.clone();
    for (k, s) in scenes.iter_mut().enumerate() {
        let a = (opts.orbit * k as f32).to_radians();
        let v = c0.position - c0.look_at;
        let v = glam::Vec3::new(
            v.x * a.cos() - v.y * a.sin(),
            v.x * a.sin() + v.y * a.cos(),
            v.z,
        );
        s.camera = Camera::new(
            c0.look_at + v,
            c0.look_at,
            c0.up,
            c0.fov.to_degrees(),
            opts.resolution.0,
            opts.resolution.1,
            c0.filter,
        )
        .map_err(|e| BenchError::Input(e.to_string()))?;
        s.lights = lights.clone();
        s.settings.method = Method::Cached;
        s.settings.spp = spp;
        s.settings.seed = 1;
        s.settings.threads = opts.threads;
        s.settings.cache.temporal_tolerance = opts.tolerance;
        s.settings.cache.temporal_span = opts.span.max(1);
        s.settings.cache.directions = directions.max(1);
        s.settings.cache.temporal_error = opts.temporal_error;
    }
    Ok((scenes, dir))
}

/// Renders one frame into `run`, returning the records for the next frame.
fn frame(run: &mut Run, s: &Scene, previous: Option<FrameCache>) -> Option<FrameCache> {
    let (img, stats, next) = render_with_cache(s, false, previous);
    run.seconds.push(stats.seconds);
    run.stats.push(stats.cache.unwrap_or_default());
    run.frames.push(img);
    next
}

/// `fumee bench temporal`: renders the sequence as independent cached frames and with
/// temporal reuse (records and irradiance lattice carried from frame to frame), frame
/// after frame in the same process (so both see the same machine load), and prints per
/// frame the records kept, dropped and rebuilt, the lattice values carried and computed,
/// the reused frame's difference from the independent one; then the total, fill-pass
/// and render-pass time ratios (reuse / independent), the records built, and the
/// flicker (`fumee flicker`'s metric) of both runs over the whole image and over the
/// pixels that show smoke (transmittance < 0.9) in every independent frame.
pub fn temporal(opts: &TemporalBench) -> Result<(), BenchError> {
    if opts.threads == Some(0)
        || opts.frames < 2
        || opts.spp == 0
        || !opts.orbit.is_finite()
        || opts.tolerance.is_nan()
        || opts.tolerance < 0.0
    {
        return Err(BenchError::Input(
            "--threads must be at least 1, --frames at least 2, --spp at least 1".into(),
        ));
    }
    let (scenes, dir) = load_scenes(opts, opts.spp, opts.directions)?;
    if let Some(n) = opts.baselines.table_frames
        && !(2..=scenes.len()).contains(&n)
    {
        return Err(BenchError::Input(format!(
            "--table-frames must be between 2 and the sequence's {} frames (got {n})",
            scenes.len()
        )));
    }
    let scenes: Vec<Arc<Scene>> = scenes.into_iter().map(Arc::new).collect();
    // The temporal-cache run's own scenes when its settings differ from the others'.
    let (t_spp, t_dirs) = (
        opts.temporal_spp.unwrap_or(opts.spp),
        opts.temporal_directions.unwrap_or(opts.directions),
    );
    let own: Option<Vec<Arc<Scene>>> = if (t_spp, t_dirs) != (opts.spp, opts.directions) {
        if t_spp == 0 {
            return Err(BenchError::Input(
                "--temporal-spp must be at least 1".into(),
            ));
        }
        let (s, _) = load_scenes(opts, t_spp, t_dirs)?;
        Some(s.into_iter().map(Arc::new).collect())
    } else {
        None
    };
    let temporal_scenes = own.as_ref().unwrap_or(&scenes);
    let scene_of = |f: usize| {
        (temporal_scenes.get(f).cloned()).ok_or_else(|| format!("the bench has no frame {f}"))
    };
    let mut spans = (opts.span > 1).then(|| {
        TemporalCache::new(
            temporal_scenes.len(),
            &temporal_scenes[0].settings.cache,
            &scene_of,
        )
    });
    let (mut spn, mut span_stats) = (Run::default(), Vec::<TemporalStats>::new());
    let mut span_carry: Option<FrameCache> = None;
    crate::outln!(
        "bench temporal: {} frames of {} from step {}{}{} at {}x{}, {} spp, {} directions per record, camera orbit {}°/frame, temporal_tolerance {}",
        scenes.len(),
        dir.display(),
        opts.first,
        if opts.static_smoke {
            " (static smoke)"
        } else {
            ""
        },
        if opts.room {
            " in the corridor room (ARIC surface records)"
        } else {
            ""
        },
        opts.resolution.0,
        opts.resolution.1,
        opts.spp,
        opts.directions,
        opts.orbit,
        opts.tolerance
    );
    crate::outln!(
        "  frame  indep.s (fill) records | reuse.s (fill)  kept  dropped s/v/sc   new  records  lattice carried/computed  uncov.%  rel.RMSE  mean ratio"
    );
    let (mut ind, mut reu, mut lat) = (Run::default(), Run::default(), Run::default());
    let mut carry = Some(FrameCache::start());
    let (mut ratio_sum, mut ratio_n) = (0.0, 0);
    for (k, s) in scenes.iter().enumerate() {
        frame(&mut ind, s, None);
        carry = frame(&mut reu, s, carry.take());
        if opts.lattice_baseline {
            frame(&mut lat, s, Some(FrameCache::start()));
        }
        if let Some(tc) = &mut spans {
            let (scene, records, ts) = tc.frame(k, span_carry.take()).map_err(BenchError::Input)?;
            span_carry = frame(&mut spn, &scene, Some(records));
            if let Some(t) = spn.seconds.last_mut() {
                *t += ts.fill_seconds + ts.evaluation_seconds;
            }
            let m = compare(&spn.frames[k], &ind.frames[k], None).ok();
            crate::outln!(
                "        temporal cache: {:.2} s (key fills {} in {:.2} s, evaluations {} in {:.2} s), interval {}-{}, {} records, {:.2} keys/record, uncov. {:.2} %, rel.RMSE vs indep. {:.2} %, mean ratio {:.4}",
                spn.seconds[k],
                ts.key_fills,
                ts.fill_seconds,
                ts.evaluations,
                ts.evaluation_seconds,
                ts.interval.0 + 1,
                ts.interval.1 + 1,
                ts.records,
                ts.keys_per_record,
                100.0 * spn.stats[k].uncovered_lookups as f64 / spn.stats[k].lookups.max(1) as f64,
                100.0 * m.as_ref().map_or(f64::NAN, |m| m.relative_rmse),
                m.as_ref().map_or(f64::NAN, |m| m.mean_ratio),
            );
            span_stats.push(ts);
        }
        let (a, b) = (&ind.frames[k], &reu.frames[k]);
        let (ca, cb) = (&ind.stats[k], &reu.stats[k]);
        let m = compare(b, a, None).ok();
        if let Some(m) = &m {
            ratio_sum += m.mean_ratio;
            ratio_n += 1;
        }
        crate::outln!(
            "  {:>5} {:>7.2} ({:.2}) {:>7} | {:>7.2} ({:.2}) {:>5} {:>6}/{}/{} {:>5} {:>8} {:>13}/{:<10} {:>7.2} {:>8.2} % {:>10.4}",
            k + 1,
            ind.seconds[k],
            ca.fill_seconds,
            ca.records,
            reu.seconds[k],
            cb.fill_seconds,
            cb.kept,
            cb.dropped_smoke,
            cb.dropped_view,
            cb.dropped_scene,
            cb.new_records,
            cb.records,
            cb.lattice_carried,
            cb.lattice_computed,
            100.0 * cb.uncovered_lookups as f64 / cb.lookups.max(1) as f64,
            100.0 * m.as_ref().map_or(f64::NAN, |m| m.relative_rmse),
            m.as_ref().map_or(f64::NAN, |m| m.mean_ratio),
        );
        if let (Some(sa), Some(sb)) = (&ca.surface, &cb.surface) {
            crate::outln!(
                "        surface records: independent {} | reuse kept {} dropped {} new {} (surface fill {:.2} s | {:.2} s)",
                sa.records,
                sb.kept,
                sb.dropped_smoke + sb.dropped_scene,
                sb.new_records,
                sa.fill_seconds,
                sb.fill_seconds
            );
        }
    }
    if let Some(dir) = &opts.save_frames {
        std::fs::create_dir_all(dir)
            .map_err(|e| BenchError::Input(format!("{}: {e}", dir.display())))?;
        for (name, run) in [("independent", &ind), ("reuse", &reu), ("temporal", &spn)] {
            for (k, img) in run.frames.iter().enumerate() {
                let p = dir.join(format!("{name}_{:04}.exr", k + 1));
                crate::film::write_exr(&p, img, &[])
                    .map_err(|e| BenchError::Input(e.to_string()))?;
            }
        }
    }
    let pct = |a: f64, b: f64| 100.0 * a / b.max(1e-9);
    crate::outln!(
        "  total: independent {:.2} s, reuse {:.2} s: reuse costs {:.1} % of independent",
        ind.total(),
        reu.total(),
        pct(reu.total(), ind.total())
    );
    crate::outln!(
        "  fill pass: independent {:.2} s ({:.0} % of its total), reuse {:.2} s: {:.1} % of the independent fill",
        ind.fill(),
        pct(ind.fill(), ind.total()),
        reu.fill(),
        pct(reu.fill(), ind.fill())
    );
    crate::outln!(
        "  render pass: independent {:.2} s, reuse {:.2} s: {:.1} % of the independent render",
        ind.render(),
        reu.render(),
        pct(reu.render(), ind.render())
    );
    if spans.is_some() {
        let fills: f64 = span_stats.iter().map(|t| t.fill_seconds).sum();
        let evals: f64 = span_stats.iter().map(|t| t.evaluation_seconds).sum();
        crate::outln!(
            "  temporal cache (temporal_span {}, temporal_error {}, {} spp, {} directions per record): {:.2} s: {:.1} % of independent (key fills {:.2} s, evaluations {:.2} s, render {:.2} s); {} evaluations",
            opts.span,
            opts.temporal_error,
            t_spp,
            t_dirs,
            spn.total(),
            pct(spn.total(), ind.total()),
            fills,
            evals,
            spn.total() - fills - evals,
            span_stats.iter().map(|t| t.evaluations).sum::<usize>()
        );
    }
    if opts.lattice_baseline {
        crate::outln!(
            "  independent frames with their own lattice: {:.2} s ({:.1} % of independent; fill {:.2} s, render {:.2} s); reuse costs {:.1} % of them",
            lat.total(),
            pct(lat.total(), ind.total()),
            lat.fill(),
            lat.render(),
            pct(reu.total(), lat.total())
        );
    }
    let rays = |run: &Run| {
        (
            run.stats.iter().map(|s| s.fill_rays).sum::<usize>(),
            run.stats.iter().map(|s| s.fill_rays_skipped).sum::<usize>(),
        )
    };
    let ((ri, si), (rr, sr)) = (rays(&ind), rays(&reu));
    crate::outln!(
        "  fill rays traced: independent {ri} ({si} skipped as covered), reuse {rr} ({sr} skipped)"
    );
    crate::outln!(
        "  records built: independent {}, reuse {} ({:.1} %); mean image ratio reuse/independent {:.4}",
        ind.built(),
        reu.built(),
        pct(reu.built() as f64, ind.built() as f64),
        ratio_sum / ratio_n.max(1) as f64
    );
    let surface_built = |run: &Run| -> usize {
        run.stats
            .iter()
            .filter_map(|s| s.surface.as_ref())
            .map(|s| s.new_records)
            .sum()
    };
    if opts.room {
        crate::outln!(
            "  surface records built: independent {}, reuse {} ({:.1} %)",
            surface_built(&ind),
            surface_built(&reu),
            pct(surface_built(&reu) as f64, surface_built(&ind) as f64)
        );
    }
    let whole = vec![true; ind.frames[0].pixels.len()];
    let smoke: Vec<bool> = (0..whole.len())
        .map(|p| {
            ind.frames.iter().all(|f| {
                f.aov("transmittance")
                    .is_some_and(|t| t.data.get(p).is_some_and(|&v| v < 0.9))
            })
        })
        .collect();
    let n_smoke = smoke.iter().filter(|&&b| b).count();
    let fl = |run: &Run, mask: &[bool]| {
        crate::sequence::flicker::flicker(&run.frames, mask, "")
            .map_or(f64::NAN, |f| 100.0 * f.mean)
    };
    crate::out!(
        "  flicker, whole image: independent {:.3} %, reuse {:.3} %",
        fl(&ind, &whole),
        fl(&reu, &whole)
    );
    if opts.lattice_baseline {
        crate::out!(", independent with lattice {:.3} %", fl(&lat, &whole));
    }
    if spans.is_some() {
        crate::out!(", temporal cache {:.3} %", fl(&spn, &whole));
    }
    crate::outln!();
    if n_smoke > 0 {
        crate::out!(
            "  flicker, {n_smoke} smoke pixels (transmittance < 0.9 in every frame): independent {:.3} %, reuse {:.3} %",
            fl(&ind, &smoke),
            fl(&reu, &smoke)
        );
        if opts.lattice_baseline {
            crate::out!(", independent with lattice {:.3} %", fl(&lat, &smoke));
        }
        if spans.is_some() {
            crate::out!(", temporal cache {:.3} %", fl(&spn, &smoke));
        }
        crate::outln!();
    }
    use super::temporal_baselines::{SequenceRun, run};
    let mut runs = vec![
        SequenceRun::new("fumee cached, independent frames", ind.frames, ind.seconds),
        SequenceRun::new("fumee cached, temporal reuse", reu.frames, reu.seconds),
    ];
    if opts.lattice_baseline {
        runs.push(SequenceRun::new(
            "fumee cached, own lattice",
            lat.frames,
            lat.seconds,
        ));
    }
    if spans.is_some() {
        runs.push(SequenceRun::new(
            format!(
                "fumee cached, temporal cache (span {}, {t_spp} spp, {t_dirs} directions)",
                opts.span
            ),
            spn.frames,
            spn.seconds,
        ));
    }
    drop(spans);
    let mut scenes: Vec<Scene> = scenes
        .into_iter()
        .map(|s| {
            Arc::try_unwrap(s)
                .map_err(|_| BenchError::Input("a frame's scene is still in use".into()))
        })
        .collect::<Result<_, _>>()?;
    run(&opts.baselines, &mut scenes, runs)
}
