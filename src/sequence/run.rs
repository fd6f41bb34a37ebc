//! The render loop of `fumee sequence`: checks, then every frame of this run rendered
//! (or skipped when done) and written atomically, with temporal reuse of the cached
//! method's records between consecutive frames.

use super::video::assemble_video;
use super::{
    EXIT_BAD_INPUT, EXIT_OK, Plan, SequenceArgs, build_frame, ffmpeg_available, frame_done,
    frame_outputs, legibility_outputs, plan, remove_stale_temps, sequence_inputs, signal,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Totals of a run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Summary {
    pub rendered: usize,
    pub skipped: usize,
    pub failed: usize,
    pub seconds: f64,
}

/// `fumee sequence`: returns the exit code (0, or 2 for bad input / failed frames).
pub fn run(args: &SequenceArgs) -> u8 {
    let fail = |m: String| {
        eprintln!("error: {m}");
        EXIT_BAD_INPUT
    };
    if args.spp.is_some_and(|n| n == 0 || n > 1_000_000) {
        return fail(format!(
            "--spp must be in [1, 1000000] (got {})",
            args.spp.unwrap()
        ));
    }
    if let Some(t) = args.threads {
        if let Err(m) = crate::scene::check_threads("--threads", t) {
            return fail(m);
        }
        if let Some(w) = crate::scene::threads_warning("--threads", t) {
            eprintln!("warning: {w}");
        }
    }
    if let Some((w, h)) = args.resolution
        && (w == 0 || h == 0 || w > 65536 || h > 65536)
    {
        return fail(format!(
            "--resolution must be within 1x1 and 65536x65536 (got {w}x{h})"
        ));
    }
    let plan = match plan(args) {
        Ok(p) => p,
        Err(e) => return fail(e),
    };
    if let Some((w, h)) = args.resolution {
        let names = plan.spec.render.as_ref().and_then(|r| r.aovs.as_deref());
        let aovs = crate::scene::named_aovs(names);
        let denoise = plan.spec.render.as_ref().and_then(|r| r.denoise) == Some(true);
        if let Err(m) = crate::scene::check_render_memory(w, h, &aovs, denoise) {
            return fail(format!("--resolution {w}x{h}: {m}"));
        }
    }
    if let Some(r) = plan.spec.render.as_ref()
        && (r.target_error.is_some()
            || r.max_spp.is_some()
            || r.method == Some(crate::scene::MethodSpec::Auto))
    {
        return fail(format!(
            "{}: render.target_error, render.max_spp and method = \"auto\" are for fumee render; a sequence renders every frame with the same method and spp (set render.spp and a method)",
            args.scene.display()
        ));
    }
    if plan.spec.render.as_ref().and_then(|r| r.denoise) == Some(true)
        && let Err(m) = crate::denoise::library()
    {
        return fail(format!(
            "{}: render.denoise = true: {m}",
            args.scene.display()
        ));
    }
    if args.video.is_some() && !ffmpeg_available() {
        return fail(
            "--video needs ffmpeg, which is not installed (Debian: apt-get install ffmpeg); drop --video to render the frames only"
                .into(),
        );
    }
    if args.video.is_some()
        && !plan
            .spec
            .render
            .as_ref()
            .and_then(|r| r.png)
            .unwrap_or(true)
    {
        return fail("--video assembles the PNG frames: set render.png = true".into());
    }
    let total = plan.frames.len();
    for n in &plan.notes {
        eprintln!("note: {n}");
    }
    eprintln!(
        "sequence {}: {} frame(s) of {} in this run ({}), output {}",
        plan.scene_path.display(),
        total,
        plan.all_frames.len(),
        args.shard
            .as_deref()
            .map_or("no shard".to_string(), |s| format!("shard {s}")),
        plan.output_text
    );
    if args.dry_run {
        for fs in &plan.frames {
            let step = match fs.b {
                None => format!("step {}", fs.a),
                Some((b, w)) => format!("{:.3}·step {} + {w:.3}·step {b}", 1.0 - w, fs.a),
            };
            crate::outln!(
                "frame {} {} -> {}",
                fs.frame,
                step,
                plan.output.path_for(fs.frame).unwrap().display()
            );
        }
        return EXIT_OK;
    }
    if plan.frames.is_empty() && args.video.is_none() {
        eprintln!("no frame falls in this run: nothing to do");
        return EXIT_OK;
    }
    let outputs: Vec<Vec<PathBuf>> = plan
        .frames
        .iter()
        .map(|fs| frame_outputs(&plan, fs.frame))
        .collect();
    for p in remove_stale_temps(&outputs.concat()) {
        eprintln!(
            "removed a temp file left by an interrupted run: {}",
            p.display()
        );
    }
    let folder = outputs
        .first()
        .and_then(|o| o[0].parent())
        .filter(|d| !d.as_os_str().is_empty())
        .map(Path::to_path_buf);
    let created = folder.as_ref().filter(|d| !d.exists()).cloned();
    if let Some(dir) = &folder
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        return fail(format!(
            "cannot create the output folder {}: {e}",
            dir.display()
        ));
    }
    let mut keyed: Vec<(String, PathBuf)> = outputs
        .iter()
        .flatten()
        .map(|p| ("sequence.output".to_string(), p.clone()))
        .collect();
    if let Some(v) = &args.video {
        keyed.push(("--video".to_string(), v.clone()));
    }
    let curve = legibility_outputs(&plan);
    if let Some((csv, png)) = &curve {
        keyed.push(("[legibility] curve".to_string(), csv.clone()));
        keyed.push(("[legibility] curve".to_string(), png.clone()));
    }
    if let Err(e) = crate::film::check_outputs(&keyed, &sequence_inputs(&plan)) {
        if let Some(dir) = created {
            let _ = std::fs::remove_dir(dir);
        }
        return fail(e.to_string());
    }
    if let Err(e) = signal::install() {
        eprintln!(
            "warning: {e}; an interrupted frame may leave a temp file (the next run removes it)"
        );
    }
    let start = Instant::now();
    let mut sum = Summary::default();
    // Temporal reuse (method = "cached"): the previous frame's records and irradiance
    // lattice, if it was rendered in this run; the first frame, and the one after a
    // skipped or failed frame, start a fresh cache (`FrameCache::start`).
    use crate::cache::{FrameCache, TemporalCache};
    let mut carry: Option<FrameCache> = Some(FrameCache::start());
    // Temporal radiance caching (method = "cached", `[cache] temporal_span` > 1): records
    // made at key frames and interpolated in time; a frame's records depend only on the
    // frames of its interval, whichever run or shard renders it.
    let position: std::collections::HashMap<i64, usize> = (plan.sequence_frames.iter())
        .enumerate()
        .map(|(p, &f)| (f, p))
        .collect();
    let scene_of = |p: usize| {
        let fs = plan.all_steps.get(p).ok_or("no such frame")?;
        build_frame(&plan, args, fs)
            .map(std::sync::Arc::new)
            .map_err(|e| format!("frame {}: {e}", fs.frame))
    };
    let mut temporal: Option<TemporalCache> = None;
    for (k, (fs, outs)) in plan.frames.iter().zip(&outputs).enumerate() {
        let tag = format!("frame {}/{total} (#{})", k + 1, fs.frame);
        if !args.force && frame_done(outs) {
            sum.skipped += 1;
            carry = Some(FrameCache::start());
            eprintln!("{tag}: skipped, already done ({})", outs[0].display());
            continue;
        }
        let t0 = Instant::now();
        let built = match build_frame(&plan, args, fs) {
            Ok(s) => s,
            Err(e) => {
                sum.failed += 1;
                carry = Some(FrameCache::start());
                eprintln!("{tag}: FAILED: {e}");
                continue;
            }
        };
        let spans = built.settings.method == crate::scene::Method::Cached
            && built.settings.cache.temporal
            && built.settings.cache.temporal_span > 1;
        let mut fixed = None;
        let mut temporal_note = String::new();
        let scene = if spans {
            let tc = temporal.get_or_insert_with(|| {
                TemporalCache::new(plan.sequence_frames.len(), &built.settings.cache, &scene_of)
            });
            match tc.frame(position[&fs.frame], carry.take()) {
                Ok((scene, records, ts)) => {
                    fixed = Some(records);
                    temporal_note = format!(
                        "; temporal cache: frames {}-{}, {} records at {:.1} keys each{}",
                        plan.sequence_frames[ts.interval.0],
                        plan.sequence_frames[ts.interval.1],
                        ts.records,
                        ts.keys_per_record,
                        if ts.key_fills + ts.evaluations > 0 {
                            format!(
                                ", {} key fill(s) and {} record evaluations in {:.2} s",
                                ts.key_fills,
                                ts.evaluations,
                                ts.fill_seconds + ts.evaluation_seconds
                            )
                        } else {
                            String::new()
                        }
                    );
                    scene
                }
                Err(e) => {
                    sum.failed += 1;
                    eprintln!("{tag}: FAILED: {e}");
                    continue;
                }
            }
        } else {
            std::sync::Arc::new(built)
        };
        if let Err(e) = scene.check_outputs("sequence.output") {
            sum.failed += 1;
            carry = Some(FrameCache::start());
            eprintln!("{tag}: FAILED: {e}");
            continue;
        }
        if scene.legibility.is_some()
            && let Err(m) = crate::visibility::legibility::sign_pixels(&scene)
        {
            sum.failed += 1;
            carry = Some(FrameCache::start());
            eprintln!("{tag}: FAILED: {m}");
            continue;
        }
        for w in &scene.warnings {
            eprintln!("{tag}: warning: {w}");
        }
        let (image, stats, next) = match fixed {
            Some(records) => crate::integrator::render_with_cache(&scene, false, Some(records)),
            None => crate::integrator::render_with_cache(&scene, false, carry.take()),
        };
        carry = next;
        let reuse = stats
            .cache
            .as_ref()
            .filter(|_| !spans)
            .map_or(temporal_note, |c| {
                let surface = c.surface.as_ref().map_or(String::new(), |s| {
                    format!(
                        "; surface records {} kept {} new {} dropped {}",
                        s.records,
                        s.kept,
                        s.new_records,
                        s.dropped_smoke + s.dropped_scene
                    )
                });
                format!(
                    ", records {} kept {} new {} dropped {}{surface}",
                    c.records,
                    c.kept,
                    c.new_records,
                    c.dropped_smoke + c.dropped_view + c.dropped_scene
                )
            });
        let denoised = if scene.settings.denoise {
            match crate::denoise::denoise(&scene, &image) {
                Ok(d) => {
                    eprintln!("{tag}: {}", d.summary());
                    Some(d)
                }
                Err(e) => {
                    sum.failed += 1;
                    eprintln!("{tag}: FAILED to denoise: {e}");
                    continue;
                }
            }
        } else {
            None
        };
        let (res, sig) = signal::writing(|| {
            crate::integrator::write_outputs(&scene, &image, &stats, denoised.as_ref())
        });
        match res {
            Ok(_) => {
                sum.rendered += 1;
                let step = match fs.b {
                    None => format!("step {}", fs.a),
                    Some((b, w)) => format!("steps {}+{b} w={w:.3}", fs.a),
                };
                eprintln!(
                    "{tag}: {step}, rendered in {:.2} s{reuse} -> {}",
                    t0.elapsed().as_secs_f64(),
                    outs[0].display()
                );
            }
            Err(e) => {
                sum.failed += 1;
                eprintln!("{tag}: FAILED to write: {e}");
            }
        }
        if let Some(sig) = sig {
            sum.seconds = start.elapsed().as_secs_f64();
            eprintln!(
                "interrupted by signal {sig} after a complete frame; rerun to resume. {}",
                summary_line(&sum)
            );
            return (128 + sig) as u8;
        }
    }
    sum.seconds = start.elapsed().as_secs_f64();
    eprintln!("{}", summary_line(&sum));
    if let Some((csv, png)) = &curve {
        match write_legibility_curve(&plan, csv, png) {
            Ok(n) => eprintln!("wrote {} and {} ({n} frames)", csv.display(), png.display()),
            Err(e) => return fail(e),
        }
    }
    if let Some(video) = &args.video {
        match assemble_video(&plan, video) {
            Ok(n) => eprintln!("wrote {} ({n} frames at {} fps)", video.display(), plan.fps),
            Err(e) => return fail(e),
        }
    }
    if sum.failed > 0 {
        EXIT_BAD_INPUT
    } else {
        EXIT_OK
    }
}

/// The one-line totals of a run.
fn summary_line(s: &Summary) -> String {
    format!(
        "summary: {} rendered, {} skipped, {} failed, {:.2} s",
        s.rendered, s.skipped, s.failed, s.seconds
    )
}

/// Writes the legibility curve of every frame of the sequence whose sidecar
/// (`<stem>_legibility.json`) exists, from this run or an earlier one or another shard:
/// the CSV and the chart ([`crate::visibility::chart`]), each atomically. Returns the
/// number of frames in it.
fn write_legibility_curve(plan: &Plan, csv: &Path, png: &Path) -> Result<usize, String> {
    use crate::visibility::legibility::Legibility;
    let mut rows = Vec::new();
    for &f in &plan.all_frames {
        let exr = plan.output.path_for(f).expect("numbered output");
        let stem = exr
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let side = exr.with_file_name(format!("{stem}_legibility.json"));
        let Ok(text) = std::fs::read_to_string(&side) else {
            continue;
        };
        let l: Legibility = serde_json::from_str(&text)
            .map_err(|e| format!("{}: not a legibility sidecar: {e}", side.display()))?;
        rows.push((f, l));
    }
    let body = crate::visibility::chart::csv(&rows);
    crate::film::write_atomic(csv, |out: &mut dyn std::io::Write| {
        out.write_all(body.as_bytes())
            .map_err(|e| crate::film::FilmError::io(csv, "write", e))
    })
    .map_err(|e| e.to_string())?;
    let title = format!(
        "sign {} through the smoke: {}",
        rows.first().map_or("-".to_string(), |r| r.1.sign.clone()),
        plan.scene_path
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned())
    );
    let (img, warning) = crate::visibility::chart::chart(&rows, &title)?;
    if let Some(w) = warning {
        eprintln!("warning: {w}");
    }
    crate::film::write_png8(png, &img).map_err(|e| e.to_string())?;
    Ok(rows.len())
}
