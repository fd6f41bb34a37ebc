//! `fumee sequence` end to end on three Mantaflow corridor frames (32×24, few spp):
//! rendering, resume after a killed run, shards, linear steps, bad input; `fumee flicker`.

mod common;

use common::{fumee_in, stderr, stdout};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A temp folder with steps 20-22 of the corridor (or 39-40 from volumes/ without
/// ../shared) in `data/` and a scene `s.toml`; returns the folder and the first step.
fn setup(extra: &str) -> (tempfile::TempDir, i64) {
    setup_with_volume(extra, "density_scale = 10\n")
}

/// As [`setup`], with `volume_keys` in the `[[volume]]` table instead of a fixed scale.
fn setup_with_volume(extra: &str, volume_keys: &str) -> (tempfile::TempDir, i64) {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir(&data).unwrap();
    let (src, steps): (PathBuf, Vec<i64>) = match common::shared() {
        Some(s) => (s.join("data/mantaflow_corridor"), vec![20, 21, 22]),
        None => (common::volumes(), vec![39, 40]),
    };
    for s in &steps {
        let name = format!("fluid_data_{s:04}.vdb");
        std::fs::copy(src.join(&name), data.join(&name)).unwrap();
    }
    let scene = format!(
        "[camera]\nresolution = [32, 24]\n[render]\nspp = 4\n[[volume]]\nfile = \"data/fluid_data_####.vdb\"\n{volume_keys}{extra}"
    );
    std::fs::write(dir.path().join("s.toml"), scene).unwrap();
    (dir, steps[0])
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = match std::fs::read_dir(dir) {
        Ok(r) => r
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect(),
        Err(_) => Vec::new(),
    };
    v.sort();
    v
}

fn summary(err: &str) -> (usize, usize, usize) {
    let line = err
        .lines()
        .find(|l| l.contains("summary:"))
        .unwrap_or_else(|| panic!("no summary in: {err}"));
    let num = |key: &str| -> usize {
        let i = line.find(key).unwrap();
        line[..i]
            .split_whitespace()
            .last()
            .unwrap()
            .trim_start_matches("summary:")
            .trim()
            .parse()
            .unwrap()
    };
    (num(" rendered"), num(" skipped"), num(" failed"))
}

#[test]
fn renders_skips_and_forces() {
    let (dir, _) = setup("");
    let d = dir.path();
    let out = fumee_in(d, &["sequence", "s.toml"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    let n = names(&d.join("frames")).len() / 2;
    assert!(n >= 2, "{:?}", names(&d.join("frames")));
    assert_eq!(summary(&err), (n, 0, 0), "{err}");
    assert!(err.contains("frame 1/"), "progress lines: {err}");
    for f in names(&d.join("frames")) {
        assert!(
            f.starts_with("frame_00") && (f.ends_with(".exr") || f.ends_with(".png")),
            "{f}"
        );
        if f.ends_with(".exr") {
            let img = fumee::film::read_exr(d.join("frames").join(&f)).unwrap();
            assert_eq!((img.width, img.height), (32, 24));
            assert!(img.aov("transmittance").is_some());
        }
    }
    let again = fumee_in(d, &["sequence", "s.toml"]);
    assert!(again.status.success());
    assert_eq!(summary(&stderr(&again)), (0, n, 0), "{}", stderr(&again));
    let forced = fumee_in(d, &["sequence", "s.toml", "--force", "--frames", "0-21"]);
    assert!(forced.status.success());
    let (r, s, f) = summary(&stderr(&forced));
    assert!(r >= 1 && s == 0 && f == 0, "{}", stderr(&forced));
    // Flicker of the rendered frames, and against themselves as a reference.
    let fl = fumee_in(
        d,
        &[
            "flicker",
            "frames/frame_####.exr",
            "--reference",
            "frames/frame_%04d.exr",
        ],
    );
    assert!(fl.status.success(), "{}", stderr(&fl));
    let o = stdout(&fl);
    assert!(
        o.contains("mean frame-to-frame relative difference")
            && o.contains("ratio frames / reference: 1.000"),
        "{o}"
    );
    let roi = fumee_in(
        d,
        &[
            "flicker",
            "frames/frame_*.exr",
            "--roi",
            "0,0,4,4",
            "--json",
        ],
    );
    assert!(roi.status.success(), "{}", stderr(&roi));
    let v: serde_json::Value = serde_json::from_str(&stdout(&roi)).unwrap();
    assert_eq!(v["frames"]["pixels_in_mask"], 16);
    let bad = fumee_in(d, &["flicker", "frames/frame_*.exr", "--roi", "30,0,4,4"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("does not fit"));
}

#[test]
fn shards_together_render_every_frame_once() {
    let (dir, first) = setup("[sequence]\nsteps_per_frame = 0.5\ntime_map = \"linear\"\n");
    let d = dir.path();
    // frames first.. with steps first + 0.5 k: frames first..first+2·(n−1) exist.
    let last_step = if first == 20 { 22 } else { 40 };
    let last_frame = first + 2 * (last_step - first);
    let scene = std::fs::read_to_string(d.join("s.toml")).unwrap()
        + &format!("frames = [{first}, {last_frame}]\n");
    std::fs::write(d.join("s.toml"), scene).unwrap();
    let mut total = 0;
    for i in 0..3 {
        let out = fumee_in(d, &["sequence", "s.toml", "--shard", &format!("{i}/3")]);
        assert!(out.status.success(), "{}", stderr(&out));
        let (r, s, f) = summary(&stderr(&out));
        assert_eq!((s, f), (0, 0));
        total += r;
    }
    let expected = (last_frame - first + 1) as usize;
    assert_eq!(total, expected);
    let exrs: Vec<String> = names(&d.join("frames"))
        .into_iter()
        .filter(|n| n.ends_with(".exr"))
        .collect();
    assert_eq!(exrs.len(), expected);
    // A blended frame's optical depth is the blend of its two steps': density is blended
    // linearly, so along each camera ray τ_m = (τ_a + τ_b)/2 (its transmittance need not
    // lie between theirs: exp is convex). Per pixel −ln T is that up to the spread of
    // the pixel's 4 jittered rays, so the means agree to a few percent.
    let t_of = |f: i64| {
        let img = fumee::film::read_exr(d.join(format!("frames/frame_{f:04}.exr"))).unwrap();
        img.aov("transmittance").unwrap().data.clone()
    };
    let (ta, tm, tb) = (t_of(first), t_of(first + 1), t_of(first + 2));
    // Pixels seen through some smoke but not saturated in any of the three frames.
    let keep: Vec<usize> = (0..ta.len())
        .filter(|&k| {
            [ta[k], tm[k], tb[k]]
                .iter()
                .all(|&v| (0.01..0.99).contains(&v))
        })
        .collect();
    assert!(keep.len() > 50, "{} pixels kept", keep.len());
    let mean_tau =
        |t: &[f32]| keep.iter().map(|&k| -(t[k] as f64).ln()).sum::<f64>() / keep.len() as f64;
    let (a, m, b) = (mean_tau(&ta), mean_tau(&tm), mean_tau(&tb));
    let half = (a + b) / 2.0;
    assert!(
        (m - half).abs() <= 0.03 * half + 0.25 * (a - b).abs(),
        "blend τ {m} against the steps' mean {half} ({a}, {b})"
    );
    // Dry run prints the blend weights.
    let dry = fumee_in(
        d,
        &[
            "sequence",
            "s.toml",
            "--dry-run",
            "--frames",
            &format!("{}", first + 1),
        ],
    );
    assert!(stdout(&dry).contains("0.500·step"), "{}", stdout(&dry));
}

fn wait_for(path: &Path, timeout: Duration) -> bool {
    let t = Instant::now();
    while t.elapsed() < timeout {
        if path.exists() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

fn interrupted_run_resumes(signal: &str) {
    // Six frames, linear steps, slow enough (spp 300) to kill during frame 2.
    let (dir, first) = setup("");
    let d = dir.path();
    let last = if first == 20 { 22 } else { 40 };
    let extra = format!(
        "[sequence]\nframes = [0, 5]\nstart_step = {first}\nsteps_per_frame = {}\ntime_map = \"linear\"\n",
        (last - first) as f64 / 5.0
    );
    let scene = std::fs::read_to_string(d.join("s.toml")).unwrap() + &extra;
    std::fs::write(d.join("s.toml"), scene).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_fumee"))
        .current_dir(d)
        .args(["sequence", "s.toml", "--spp", "300"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(
        wait_for(&d.join("frames/frame_0000.png"), Duration::from_secs(120)),
        "the first frame appears"
    );
    let status = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let st = child.wait().unwrap();
    assert!(!st.success(), "killed");
    let files = names(&d.join("frames"));
    let exrs: Vec<&String> = files.iter().filter(|f| f.ends_with(".exr")).collect();
    assert!(!exrs.is_empty() && exrs.len() < 6, "{files:?}");
    for f in &exrs {
        fumee::film::read_exr(d.join("frames").join(f)).expect("every frame file is complete");
    }
    if signal == "-TERM" {
        assert!(
            files.iter().all(|f| !f.starts_with('.')),
            "no temp file: {files:?}"
        );
    }
    let done = exrs
        .iter()
        .filter(|e| files.contains(&e.replace(".exr", ".png")))
        .count();
    let rerun = fumee_in(d, &["sequence", "s.toml", "--spp", "300"]);
    assert!(rerun.status.success(), "{}", stderr(&rerun));
    assert_eq!(
        summary(&stderr(&rerun)),
        (6 - done, done, 0),
        "{}",
        stderr(&rerun)
    );
    let files = names(&d.join("frames"));
    assert_eq!(files.len(), 12, "{files:?}");
    assert!(files.iter().all(|f| !f.starts_with('.')), "{files:?}");
}

#[test]
fn sigterm_mid_run_leaves_complete_frames_and_resumes() {
    interrupted_run_resumes("-TERM");
}

#[test]
fn sigkill_mid_run_leaves_complete_frames_and_resumes() {
    interrupted_run_resumes("-KILL");
}

#[test]
fn missing_steps_are_named_per_frame() {
    let (dir, first) = setup("[sequence]\nframes = [0, 3]\nstart_step = 0\n");
    let d = dir.path();
    let scene = std::fs::read_to_string(d.join("s.toml"))
        .unwrap()
        .replace("start_step = 0", &format!("start_step = {}", first + 1));
    std::fs::write(d.join("s.toml"), scene).unwrap();
    let out = fumee_in(d, &["sequence", "s.toml"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let err = stderr(&out);
    let missing = format!("fluid_data_{:04}.vdb is missing", first + 3);
    assert!(
        err.contains(&format!("frame 2 needs step {}", first + 3)) && err.contains(&missing),
        "{err}"
    );
    assert!(!d.join("frames").exists(), "nothing rendered");
}

#[test]
fn bad_input_exits_2_with_the_reason() {
    let (dir, _) = setup("");
    let d = dir.path();
    for (args, scene_extra, needle) in [
        (vec!["--shard", "3/3"], "", "--array=0-2"),
        (vec!["--shard", "x"], "", "i/n"),
        (vec!["--frames", "9-3"], "", "empty"),
        (vec!["--frames", "100-200"], "", "no frame of the sequence"),
        (vec!["--spp", "0"], "", "--spp"),
        (vec!["--resolution", "0x10"], "", "--resolution"),
        (vec![], "[sequence]\nstep = 0\n", "step"),
        (
            vec![],
            "[sequence]\nsteps_per_frame = -1\n",
            "steps_per_frame",
        ),
        (
            vec![],
            "[sequence]\noutput = \"out.exr\"\n",
            "sequence.output",
        ),
        (vec![], "[sequence]\nbogus = 1\n", "bogus"),
        (
            vec![],
            "[sequence]\n[[sequence.camera]]\ntime = 0\nposition = [0, 0, 0]\nlook_at = [0, 0, 0]\n",
            "coincide",
        ),
        (
            vec![],
            "[sequence]\ncamera_csv = \"nope.csv\"\n",
            "nope.csv",
        ),
        (
            vec![],
            "[sequence]\n[[sequence.light]]\nlight = 3\ntime = 0\nintensity = 1\n",
            "[[light]]",
        ),
    ] {
        let base = std::fs::read_to_string(d.join("s.toml")).unwrap();
        let base = base.split("[sequence]").next().unwrap().to_string();
        std::fs::write(d.join("s.toml"), base.clone() + scene_extra).unwrap();
        let mut a = vec!["sequence", "s.toml"];
        a.extend(args.iter().copied());
        let out = fumee_in(d, &a);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{a:?} {scene_extra}: {}",
            stderr(&out)
        );
        assert!(stderr(&out).contains(needle), "{needle}: {}", stderr(&out));
        std::fs::write(d.join("s.toml"), base).unwrap();
    }
    // A scene whose volume is no pattern.
    std::fs::write(d.join("p.toml"), "[[volume]]\nfile = \"data/x.vdb\"\n").unwrap();
    let out = fumee_in(d, &["sequence", "p.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("no [[volume]] file is a pattern"));
    std::fs::write(d.join("q.toml"), "[[volume]]\nfile = \"data/x_%q.vdb\"\n").unwrap();
    let out = fumee_in(d, &["sequence", "q.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("%d or %04d"), "{}", stderr(&out));
    if !fumee::sequence::ffmpeg_available() {
        let out = fumee_in(d, &["sequence", "s.toml", "--video", "v.mp4"]);
        assert_eq!(out.status.code(), Some(2));
        assert!(stderr(&out).contains("ffmpeg"), "{}", stderr(&out));
    }
    assert!(!d.join("frames").exists(), "nothing rendered");
}

#[test]
fn camera_and_light_keyframes_move_the_view() {
    let (dir, first) =
        setup("[[light]]\ntype = \"point\"\nposition = [0, -2, 1]\nintensity = 1\n[sequence]\n");
    let d = dir.path();
    let extra = format!(
        "frames = [{first}, {}]\n[[sequence.camera]]\ntime = {first}\nposition = [0.5, -3, 0.6]\nlook_at = [0.5, 0.5, 0.4]\n[[sequence.camera]]\ntime = {}\nposition = [3, -2, 0.6]\nlook_at = [0.5, 0.5, 0.4]\nfov = 30\n[[sequence.light]]\nlight = 0\ntime = {first}\nintensity = 1\n[[sequence.light]]\nlight = 0\ntime = {}\nintensity = 5\n",
        first + 1,
        first + 1,
        first + 1
    );
    let scene = std::fs::read_to_string(d.join("s.toml")).unwrap() + &extra;
    std::fs::write(d.join("s.toml"), scene).unwrap();
    let out = fumee_in(d, &["sequence", "s.toml"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let cam = |f: i64| {
        fumee::film::read_exr_metadata(d.join(format!("frames/frame_{f:04}.exr")))
            .unwrap()
            .into_iter()
            .find(|(k, _)| k == "fumee.camera")
            .unwrap()
            .1
    };
    let (a, b) = (cam(first), cam(first + 1));
    assert!(
        a.contains("position [0.5, -3.0, 0.6]") && a.contains("vfov 40.0000"),
        "{a}"
    );
    assert!(
        b.contains("position [3.0, -2.0, 0.6]") && b.contains("vfov 30.0000"),
        "{b}"
    );
}

#[test]
fn blocks_shard_mode_gives_contiguous_frames() {
    let (dir, first) = setup("");
    let d = dir.path();
    let toml = std::fs::read_to_string(d.join("s.toml")).unwrap();
    let extra = format!(
        "[sequence]\nframes = [0, 5]\nstart_step = {first}\nsteps_per_frame = 0.25\ntime_map = \"hold\"\n"
    );
    std::fs::write(d.join("s.toml"), toml + &extra).unwrap();
    let mut seen = Vec::new();
    for i in 0..2 {
        let out = fumee_in(
            d,
            &[
                "sequence",
                "s.toml",
                "--dry-run",
                "--shard",
                &format!("{i}/2"),
                "--shard-mode",
                "blocks",
            ],
        );
        let frames: Vec<i64> = stdout(&out)
            .lines()
            .filter_map(|l| l.strip_prefix("frame ")?.split(' ').next()?.parse().ok())
            .collect();
        seen.push(frames);
    }
    assert_eq!(seen, vec![vec![0, 1, 2], vec![3, 4, 5]], "{seen:?}");
}

/// A sequence whose volume gives no extinction scale chooses one, once, from its first
/// step on disk: every frame, in every shard, is rendered with the same σ_t scale (else
/// the smoke would flicker with a per-frame choice), recorded in each EXR.
#[test]
fn an_automatic_scale_is_chosen_once_for_every_frame() {
    let (dir, first) = setup_with_volume("", "");
    let d = dir.path();
    let mut notes = String::new();
    for i in 0..2 {
        let out = fumee_in(d, &["sequence", "s.toml", "--shard", &format!("{i}/2")]);
        let err = stderr(&out);
        assert!(out.status.success(), "{err}");
        notes += &err;
    }
    assert!(
        notes.contains(&format!("chosen once, from step {first}, for every frame")),
        "{notes}"
    );
    let scales: Vec<String> = names(&d.join("frames"))
        .into_iter()
        .filter(|n| n.ends_with(".exr"))
        .map(|n| {
            let meta = fumee::film::read_exr_metadata(d.join("frames").join(&n)).unwrap();
            meta.into_iter()
                .find(|(k, _)| k == "fumee.sigma_t_scale")
                .map(|(_, v)| v.split('=').nth(1).unwrap().to_string())
                .unwrap()
        })
        .collect();
    assert!(scales.len() >= 2, "{scales:?}");
    assert!(scales.iter().all(|s| s == &scales[0]), "{scales:?}");
}

/// The cached method's temporal radiance cache (`[cache] temporal_span`): a frame's
/// records depend only on the frames of its interval, so two round-robin shards (each
/// rendering every other frame, so neither sees its frames' neighbours) and a `--frames`
/// range write the same frames, pixel for pixel, as one unsharded run.
#[test]
fn temporal_cache_frames_are_the_same_in_shards() {
    let (dir, first) = setup(
        "[cache]\ntemporal_span = 2\n[sequence]\nsteps_per_frame = 0.5\ntime_map = \"linear\"\n",
    );
    let d = dir.path();
    let last_step = if first == 20 { 22 } else { 40 };
    let last_frame = first + 2 * (last_step - first);
    let scene = std::fs::read_to_string(d.join("s.toml")).unwrap();
    let scene = scene
        .replace("[render]\n", "[render]\nmethod = \"cached\"\n")
        .replace(
            "[sequence]\n",
            &format!("[sequence]\nframes = [{first}, {last_frame}]\n"),
        );
    std::fs::write(d.join("s.toml"), &scene).unwrap();
    let whole = fumee_in(d, &["sequence", "s.toml"]);
    assert!(whole.status.success(), "{}", stderr(&whole));
    assert!(
        stderr(&whole).contains("temporal cache: frames"),
        "{}",
        stderr(&whole)
    );
    let pixels = |f: i64| {
        fumee::film::read_exr(d.join(format!("frames/frame_{f:04}.exr")))
            .unwrap()
            .pixels
    };
    let unsharded: Vec<_> = (first..=last_frame).map(pixels).collect();
    std::fs::remove_dir_all(d.join("frames")).unwrap();
    for i in 0..2 {
        let out = fumee_in(d, &["sequence", "s.toml", "--shard", &format!("{i}/2")]);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    for (k, f) in (first..=last_frame).enumerate() {
        assert!(pixels(f) == unsharded[k], "frame {f} differs between runs");
    }
    // A `--frames` range starting after a key frame: the keys stay on the whole
    // sequence's frames, so its frames are the unbroken run's too.
    std::fs::remove_dir_all(d.join("frames")).unwrap();
    let range = format!("{}-{last_frame}", first + 1);
    let out = fumee_in(d, &["sequence", "s.toml", "--frames", &range]);
    assert!(out.status.success(), "{}", stderr(&out));
    for (k, f) in (first..=last_frame).enumerate().skip(1) {
        assert!(
            pixels(f) == unsharded[k],
            "frame {f} differs with --frames {range}"
        );
    }
}
