//! `fumee bench scale`: the same picture from ever finer copies of one smoke field.
//!
//! A bundled Mantaflow frame's density is upsampled trilinearly by `base·f` per axis for
//! f = 1, 2, 4, 8 (same world extent, voxel size divided by `base·f`, so the image does not
//! change), each copy written once with fumee's VDB writer into a cache folder. The
//! sun-lit plume is then rendered from each copy by fumee and by Cycles 5.0 (bpy) and,
//! optionally, Cycles 3.4 (`blender`), each run in its own child process so that its
//! wall time and peak RSS are its own. The table gives fumee's render-only time (wall and
//! CPU time of all its threads, the latter unaffected by other programs holding cores) and its
//! time per sample relative to the 1× grid, both programs' whole-run times and peak RSS.

use super::BenchError;
use super::suite::families::{PLUME_DENSITY_SCALE, PLUME_EYE, PLUME_LOOK_AT, SUN_AND_SKY};
use crate::vdb::{FloatGridSpec, VdbFile};
use crate::volume::{self, NonFinitePolicy, ScalarGrid, VoxelCentre};
use glam::{DAffine3, DVec3, IVec3, Vec3};
use rayon::prelude::*;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Changes whenever [`upsample`] would write different values (part of the cache key).
const UPSAMPLE_VERSION: u32 = 1;

/// Options of `fumee bench scale`.
#[derive(Clone, Debug, clap::Args)]
pub struct ScaleBench {
    /// The frame whose `density` grid is upsampled (default: volumes/fluid_data_0040.vdb).
    #[arg(long)]
    pub source: Option<PathBuf>,
    /// Folder of the upsampled grids, scenes and renders; grids already there are reused.
    #[arg(long, default_value = "target/bench-scale")]
    pub dir: PathBuf,
    /// Upsampling factor per axis of the 1× grid over the source (2.5 gives ≈ 0.39 M
    /// active voxels from the bundled frame's 23 k).
    #[arg(long, default_value_t = 2.5)]
    pub base: f64,
    /// Largest factor over the 1× grid: 1, 2, 4 or 8 (8× is ≈ 200 M voxels; its
    /// generation needs ≈ 8 GB of memory once).
    #[arg(long, default_value_t = 8)]
    pub max_factor: u32,
    /// Samples per pixel.
    #[arg(long, default_value_t = 64)]
    pub spp: u32,
    /// Image width and height, pixels.
    #[arg(long, default_value_t = 256)]
    pub size: u32,
    /// Bounce limit (Cycles' counting).
    #[arg(long, default_value_t = 16)]
    pub max_bounces: u32,
    /// fumee's worker threads (Cycles uses all cores).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Leave out Cycles 5.0.
    #[arg(long)]
    pub no_cycles: bool,
    /// Also render with the `blender` binary on PATH (Debian's Cycles 3.4), up to this factor.
    #[arg(long)]
    pub blender_max_factor: Option<u32>,
    /// Also write the table as Markdown to this file.
    #[arg(long)]
    pub markdown: Option<PathBuf>,
}

/// The index→world map of the copy upsampled by `k`: voxel `j` of the copy covers the
/// `1/k` sub-cube of the source's voxel cell, `u(j) = (j + ½)/k − ½` in source index
/// coordinates, so `x = A·u(j) + b = (A/k)·j + A·(½/k − ½)·1 + b`.
pub fn upsampled_transform(a: DAffine3, k: f64) -> DAffine3 {
    DAffine3 {
        matrix3: a.matrix3 * (1.0 / k),
        translation: a.translation + a.matrix3 * DVec3::splat(0.5 / k - 0.5),
    }
}

/// The source index coordinate of the copy's voxel `j` (see [`upsampled_transform`]).
#[inline]
fn source_index(j: IVec3, k: f64) -> Vec3 {
    ((j.as_dvec3() + DVec3::splat(0.5)) / k - DVec3::splat(0.5)).as_vec3()
}

/// The density upsampled by `k` per axis: voxel `j` holds the source's trilinear value at
/// `u(j)` (OpenVDB's convention, value of voxel i at index i) and is active where that
/// value is positive. Bricks of the copy are independent and filled in parallel; the
/// copy is stored as half floats, as the source frame.
pub fn upsample(src: &ScalarGrid, k: f64) -> Result<FloatGridSpec, BenchError> {
    let (lo, hi) = src
        .active_index_bounds()
        .ok_or_else(|| BenchError::Input(format!("grid '{}' has no active voxel", src.name())))?;
    let xf = upsampled_transform(src.transform().index_to_world(), k);
    let t = volume::IndexTransform::from_affine(xf)
        .map_err(|e| BenchError::Input(format!("upsampled transform: {e}")))?;
    let mut spec = FloatGridSpec::fog("density", 1.0, [0.0; 3]);
    spec.index_to_world = t.to_openvdb_rows();
    spec.save_as_half = true;
    // The source is non-zero for u in (lo − 1, hi + 1): j in (k(lo − ½) − ½, k(hi + 1.5) − ½).
    let j_lo = ((lo.as_dvec3() - DVec3::splat(0.5)) * k - DVec3::splat(0.5))
        .floor()
        .as_ivec3();
    let j_hi = ((hi.as_dvec3() + DVec3::splat(1.5)) * k - DVec3::splat(0.5))
        .ceil()
        .as_ivec3();
    let b_lo = IVec3::new(j_lo.x >> 3, j_lo.y >> 3, j_lo.z >> 3);
    let b_hi = IVec3::new(j_hi.x >> 3, j_hi.y >> 3, j_hi.z >> 3);
    let n = b_hi - b_lo + IVec3::ONE;
    let bricks = (n.x as usize) * (n.y as usize) * (n.z as usize);
    let brick = |i: usize| -> Vec<([i32; 3], f32)> {
        let i = i as i32;
        let b = b_lo + IVec3::new(i % n.x, i / n.x % n.y, i / (n.x * n.y));
        let o = b * 8;
        // Skip the brick when every source voxel its lookups read is non-positive.
        let r_lo = source_index(o, k).floor().as_ivec3();
        let r_hi = source_index(o + IVec3::splat(7), k).floor().as_ivec3() + IVec3::ONE;
        let mut any = false;
        'scan: for z in r_lo.z..=r_hi.z {
            for y in r_lo.y..=r_hi.y {
                for x in r_lo.x..=r_hi.x {
                    if src.value(IVec3::new(x, y, z)) > 0.0 {
                        any = true;
                        break 'scan;
                    }
                }
            }
        }
        let mut out = Vec::new();
        if !any {
            return out;
        }
        for x in 0..8 {
            for y in 0..8 {
                for z in 0..8 {
                    let j = o + IVec3::new(x, y, z);
                    let v = src.trilinear_index(source_index(j, k));
                    if v > 0.0 {
                        out.push((j.to_array(), v));
                    }
                }
            }
        }
        out
    };
    let all: Vec<usize> = (0..bricks).collect();
    for batch in all.chunks(8192) {
        let parts: Vec<Vec<([i32; 3], f32)>> = batch.par_iter().map(|&i| brick(i)).collect();
        for p in parts {
            spec.voxels.extend_from_slice(&p);
        }
    }
    Ok(spec)
}

/// FNV-1a, 64 bits.
pub(super) fn fnv(bytes: &[u8], mut h: u64) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}

/// One grid of the series.
struct ScaledGrid {
    factor: u32,
    path: PathBuf,
    active_voxels: u64,
    file_bytes: u64,
}

/// The copy of `source` upsampled by `k`, at `dir/<stem>_x<k>_<key>.vdb`, `key` the hash
/// of the source's bytes, `k` and [`UPSAMPLE_VERSION`]; reused when a file of that name
/// opens with a `density` grid of the expected voxel size, else written.
fn scaled_grid(
    source: &Path,
    source_bytes: &[u8],
    dir: &Path,
    k: f64,
    factor: u32,
) -> Result<ScaledGrid, BenchError> {
    let key = fnv(
        &[k.to_le_bytes(), (UPSAMPLE_VERSION as f64).to_le_bytes()].concat(),
        fnv(source_bytes, 0xcbf2_9ce4_8422_2325),
    );
    let stem = source
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "frame".into());
    let path = dir.join(format!("{stem}_x{k}_{key:016x}.vdb"));
    let open = |p: &Path| -> Result<(VdbFile, [f64; 3]), BenchError> {
        let f = VdbFile::open(p).map_err(|e| BenchError::Input(e.to_string()))?;
        let vs = f
            .find_grid("density")
            .map_err(|e| BenchError::Input(e.to_string()))?
            .voxel_size;
        Ok((f, vs))
    };
    let (src_file, src_vs) = open(source)?;
    let want = src_vs[0] / k;
    let reusable = path.is_file()
        && open(&path).is_ok_and(|(_, vs)| (vs[0] - want).abs() <= 1e-9 * want.max(1e-30));
    if !reusable {
        eprintln!(
            "bench scale: writing {} (×{k} per axis) ...",
            path.display()
        );
        let t0 = Instant::now();
        let grid = volume::load_scalar(
            &src_file,
            "density",
            VoxelCentre::OpenVdb,
            NonFinitePolicy::Refuse,
        )?;
        let spec = upsample(&grid, k)?;
        let count = spec.voxels.len();
        crate::vdb::write_float_grids(&path, std::slice::from_ref(&spec))
            .map_err(|e| BenchError::Input(e.to_string()))?;
        eprintln!(
            "bench scale: wrote {count} voxels in {:.1} s",
            t0.elapsed().as_secs_f64()
        );
    }
    let (f, _) = open(&path)?;
    let d = f
        .find_grid("density")
        .map_err(|e| BenchError::Input(e.to_string()))?;
    let active_voxels = match d.active_voxels {
        Some(n) => n,
        None => volume::load_scalar(&f, "density", VoxelCentre::OpenVdb, NonFinitePolicy::Keep)?
            .active_voxels(),
    };
    let file_bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    Ok(ScaledGrid {
        factor,
        path,
        active_voxels,
        file_bytes,
    })
}

/// The plume scene of `grid`: the suite's plume view and sun, σ_t = [`PLUME_DENSITY_SCALE`]
/// per unit density, `size`² pixels, `spp`, `max_bounces`, seed 1, `threads`; with
/// `cycles34`, voxel_centre = "cycles" (Blender 3.4's convention).
fn scene_text(grid: &Path, o: &ScaleBench, cycles34: bool) -> String {
    let vc = if cycles34 {
        "voxel_centre = \"cycles\"\n"
    } else {
        ""
    };
    format!(
        "[camera]\nposition = {PLUME_EYE:?}\nlook_at = {PLUME_LOOK_AT:?}\nfov = 34.0\nresolution = [{s}, {s}]\n\n\
         [render]\nspp = {spp}\nseed = 1\nmax_bounces = {b}\nthreads = {t}\n\n\
         [[volume]]\nfile = {file:?}\ndensity_scale = {PLUME_DENSITY_SCALE}\n{vc}\n{SUN_AND_SKY}",
        s = o.size,
        spp = o.spp,
        b = o.max_bounces,
        t = o.threads,
        file = grid.to_string_lossy(),
    )
}

/// What one child process did: wall seconds, peak RSS (bytes, sampled from
/// `/proc/<pid>/status` VmHWM until it exits), stdout.
struct ChildRun {
    wall: f64,
    peak_rss: Option<u64>,
    /// User plus system CPU time of the child (all its threads), s, as last sampled
    /// from `/proc/<pid>/stat` before it exited (within 5 ms of its end).
    cpu: Option<f64>,
    stdout: String,
}

/// CPU time (user + system, all threads) of process `pid` so far, s: fields 14 and 15 of
/// `/proc/<pid>/stat` in clock ticks of 1/100 s (the kernel's fixed `USER_HZ`).
fn cpu_of(pid: u32) -> Option<f64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let f: Vec<&str> = s[s.rfind(')')? + 1..].split_whitespace().collect();
    let utime: u64 = f.get(11)?.parse().ok()?;
    let stime: u64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) as f64 / 100.0)
}

/// VmHWM of process `pid`, bytes.
fn peak_rss_of(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line["VmHWM:".len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kib * 1024)
}

/// Runs `cmd` to its end, sampling its peak RSS every 5 ms; an error with its last
/// output when it fails.
fn run_child(mut cmd: Command, what: &str) -> Result<ChildRun, String> {
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    let t0 = Instant::now();
    let mut child = cmd
        .spawn()
        .map_err(|e| format!("{what}: cannot start: {e}"))?;
    let pid = child.id();
    let mut out = child.stdout.take().expect("piped stdout");
    let mut err = child.stderr.take().expect("piped stderr");
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let mut peak = None;
    let mut cpu = None;
    let status = loop {
        if let Some(r) = peak_rss_of(pid) {
            peak = Some(peak.map_or(r, |p: u64| p.max(r)));
        }
        if let Some(c) = cpu_of(pid) {
            cpu = Some(c);
        }
        match child.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => return Err(format!("{what}: {e}")),
        }
    };
    let wall = t0.elapsed().as_secs_f64();
    let stdout = t_out.join().unwrap_or_default();
    let stderr = t_err.join().unwrap_or_default();
    if !status.success() {
        let all: Vec<&str> = stdout.lines().chain(stderr.lines()).collect();
        let tail = all[all.len().saturating_sub(15)..].join("\n");
        return Err(format!("{what} failed ({status}):\n{tail}"));
    }
    Ok(ChildRun {
        wall,
        peak_rss: peak,
        cpu,
        stdout,
    })
}

/// One program's run on one grid.
#[derive(Clone, Copy, Debug)]
struct Timing {
    wall: f64,
    render: f64,
    /// fumee's CPU time (all threads) over its render, s.
    render_cpu: Option<f64>,
    /// CPU time of the whole run (all threads), s.
    cpu: Option<f64>,
    peak_rss: Option<u64>,
}

/// fumee's path tracer on `scene`, in a child process (this executable).
fn run_fumee(scene: &Path, out: &Path) -> Result<Timing, BenchError> {
    let exe = std::env::current_exe().map_err(|e| BenchError::Input(format!("fumee: {e}")))?;
    let mut cmd = Command::new(exe);
    cmd.arg("render")
        .arg(scene)
        .arg("-o")
        .arg(out)
        .arg("--json");
    let r = run_child(cmd, "fumee render").map_err(BenchError::Input)?;
    let json = r
        .stdout
        .find('{')
        .and_then(|i| serde_json::from_str::<serde_json::Value>(&r.stdout[i..]).ok())
        .ok_or_else(|| BenchError::Input("fumee render: no JSON statistics".into()))?;
    let render = json["seconds"]
        .as_f64()
        .ok_or_else(|| BenchError::Input("fumee render: no seconds in its statistics".into()))?;
    Ok(Timing {
        wall: r.wall,
        render,
        render_cpu: json["cpu_seconds"].as_f64(),
        cpu: r.cpu,
        peak_rss: r.peak_rss,
    })
}

/// Cycles on `scene` (script generated by [`crate::cycles::generate`]) with `runner`.
fn run_cycles(
    scene: &Path,
    out: &Path,
    runner: &crate::cycles::Runner,
    o: &ScaleBench,
) -> Result<Timing, String> {
    let script = crate::cycles::generate(
        scene,
        &crate::cycles::ScriptOptions {
            spp: Some(o.spp),
            seed: Some(1),
            output: Some(out.to_path_buf()),
            denoise: false,
        },
    )
    .map_err(|e| e.to_string())?;
    let py = out.with_extension("py");
    std::fs::write(&py, &script.text).map_err(|e| format!("{}: {e}", py.display()))?;
    let py = std::path::absolute(&py).unwrap_or(py);
    let cmd = match runner {
        crate::cycles::Runner::Blender(b) => {
            let mut c = Command::new(b);
            c.args(["-b", "--factory-startup", "--python-exit-code", "2", "-P"]);
            c.arg(&py);
            c
        }
        crate::cycles::Runner::Bpy(p) => {
            let mut c = Command::new(p);
            c.arg(&py);
            c
        }
    };
    let r = run_child(cmd, "Cycles")?;
    let result = r
        .stdout
        .lines()
        .find_map(|l| l.strip_prefix("FUMEE_CYCLES_RESULT "))
        .and_then(|j| serde_json::from_str::<serde_json::Value>(j).ok())
        .ok_or("Cycles: no FUMEE_CYCLES_RESULT line")?;
    Ok(Timing {
        wall: r.wall,
        render: result["render_seconds"].as_f64().unwrap_or(f64::NAN),
        render_cpu: None,
        cpu: r.cpu,
        peak_rss: r.peak_rss,
    })
}

/// Writes `text` to `path` atomically.
fn write_text(path: &Path, text: &str) -> Result<(), BenchError> {
    crate::film::write_atomic(path, |w| {
        w.write_all(text.as_bytes())
            .map_err(|e| crate::film::FilmError::io(path, "write", e))
    })
    .map_err(|e| BenchError::Input(e.to_string()))
}

fn mb(b: Option<u64>) -> String {
    match b {
        Some(b) if b >= 1_000_000_000 => format!("{:.2} GB", b as f64 / 1e9),
        Some(b) => format!("{:.0} MB", b as f64 / 1e6),
        None => "?".into(),
    }
}

fn voxels(n: u64) -> String {
    if n >= 1_000_000 {
        format!("{:.2} M", n as f64 / 1e6)
    } else {
        format!("{:.1} k", n as f64 / 1e3)
    }
}

/// Runs `fumee bench scale` (see the module documentation); prints the table.
pub fn scale(o: &ScaleBench) -> Result<(), BenchError> {
    if !o.base.is_finite() || o.base <= 0.0 || o.base > 64.0 {
        return Err(BenchError::Input(format!(
            "--base must be in (0, 64] (got {})",
            o.base
        )));
    }
    if ![1, 2, 4, 8].contains(&o.max_factor) {
        return Err(BenchError::Input(format!(
            "--max-factor must be 1, 2, 4 or 8 (got {})",
            o.max_factor
        )));
    }
    if o.spp == 0 || o.size == 0 || o.threads == 0 {
        return Err(BenchError::Input(
            "--spp, --size and --threads must be positive".into(),
        ));
    }
    let source = super::scene_or_bundled_frame(o.source.as_deref())?;
    let source_bytes = std::fs::read(&source)
        .map_err(|e| BenchError::Input(format!("{}: {e}", source.display())))?;
    std::fs::create_dir_all(&o.dir)
        .map_err(|e| BenchError::Input(format!("{}: cannot create: {e}", o.dir.display())))?;
    let dir = std::fs::canonicalize(&o.dir)
        .map_err(|e| BenchError::Input(format!("{}: {e}", o.dir.display())))?;
    let factors: Vec<u32> = [1, 2, 4, 8]
        .into_iter()
        .filter(|&f| f <= o.max_factor)
        .collect();
    let mut grids = Vec::new();
    for &f in &factors {
        grids.push(scaled_grid(
            &source,
            &source_bytes,
            &dir,
            o.base * f as f64,
            f,
        )?);
    }
    let bpy = if o.no_cycles {
        Err("left out (--no-cycles)".to_string())
    } else {
        crate::cycles::find_bpy_runner().map(|b| crate::cycles::Runner::Bpy(b.python))
    };
    if let Err(why) = &bpy {
        eprintln!("bench scale: Cycles 5.0 skipped: {why}");
    }
    let blender = match o.blender_max_factor {
        None => None,
        Some(_) => match super::which("blender") {
            Some(b) => Some(crate::cycles::Runner::Blender(b)),
            None => {
                eprintln!("bench scale: Cycles 3.4 skipped: no `blender` on PATH");
                None
            }
        },
    };
    struct Row {
        g: ScaledGrid,
        fumee: Timing,
        cycles: Option<Result<Timing, String>>,
        cycles34: Option<Result<Timing, String>>,
    }
    let mut rows: Vec<Row> = Vec::new();
    for g in grids {
        let scene = dir.join(format!("plume_x{}.toml", g.factor));
        write_text(&scene, &scene_text(&g.path, o, false))?;
        eprintln!(
            "bench scale: ×{} ({} active voxels): fumee ...",
            g.factor,
            voxels(g.active_voxels)
        );
        let fumee = run_fumee(&scene, &dir.join(format!("fumee_x{}.exr", g.factor)))?;
        let cycles = bpy.as_ref().ok().map(|r| {
            eprintln!("bench scale: ×{}: Cycles 5.0 ...", g.factor);
            run_cycles(
                &scene,
                &dir.join(format!("cycles50_x{}.exr", g.factor)),
                r,
                o,
            )
        });
        let cycles34 = match (&blender, o.blender_max_factor) {
            (Some(r), Some(m)) if g.factor <= m => {
                eprintln!("bench scale: ×{}: Cycles 3.4 ...", g.factor);
                let s34 = dir.join(format!("plume_x{}_cycles34.toml", g.factor));
                write_text(&s34, &scene_text(&g.path, o, true))?;
                Some(run_cycles(
                    &s34,
                    &dir.join(format!("cycles34_x{}.exr", g.factor)),
                    r,
                    o,
                ))
            }
            _ => None,
        };
        for (what, c) in [("Cycles 5.0", &cycles), ("Cycles 3.4", &cycles34)] {
            if let Some(Err(e)) = c {
                eprintln!("bench scale: ×{}: {what} failed: {e}", g.factor);
            }
        }
        rows.push(Row {
            g,
            fumee,
            cycles,
            cycles34,
        });
    }
    let samples = (o.size as f64).powi(2) * o.spp as f64;
    let per_sample_1 = rows[0].fumee.render / samples;
    let mut t = String::new();
    t.push_str(&format!(
        "Sun-lit plume, {s}×{s}, {spp} spp, {b} bounces, fumee {th} threads; source {src} upsampled ×{base} per axis for the 1× grid.\n\n",
        s = o.size,
        spp = o.spp,
        b = o.max_bounces,
        th = o.threads,
        src = source.file_name().unwrap_or_default().to_string_lossy(),
        base = o.base
    ));
    t.push_str("| grid | active voxels | file | fumee render-only | per sample vs 1× | render CPU time | CPU per sample vs 1× | fumee whole run / peak RSS | Cycles 5.0 whole run / peak RSS | fumee / Cycles 5.0 whole run | whole-run CPU time fumee / Cycles 5.0 | Cycles 3.4 whole run |\n");
    t.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let cell = |c: &Option<Result<Timing, String>>| match c {
        Some(Ok(c)) => format!("{:.2} s / {}", c.wall, mb(c.peak_rss)),
        Some(Err(_)) => "failed".into(),
        None => "–".into(),
    };
    let cpu_1 = rows[0].fumee.render_cpu;
    let cpu_growth = |r: &Timing| r.render_cpu.zip(cpu_1).map(|(c, c1)| c / c1);
    for r in &rows {
        let (cpu, cpu_ratio) = match (r.fumee.render_cpu, cpu_growth(&r.fumee)) {
            (Some(c), Some(g)) => (format!("{c:.2} s"), format!("{g:.2}")),
            _ => ("–".into(), "–".into()),
        };
        let ratio = match &r.cycles {
            Some(Ok(c)) => format!("{:.2}", r.fumee.wall / c.wall),
            _ => "–".into(),
        };
        let cpu_vs = match (&r.cycles, r.fumee.cpu) {
            (Some(Ok(Timing { cpu: Some(c), .. })), Some(f)) => {
                format!("{f:.1} s / {c:.1} s = {:.2}", f / c)
            }
            _ => "–".into(),
        };
        let c34 = match &r.cycles34 {
            Some(Ok(c)) => format!("{:.1} s", c.wall),
            Some(Err(_)) => "failed".into(),
            None => "–".into(),
        };
        t.push_str(&format!(
            "| {}× | {} | {} | {:.2} s | {:.2} | {cpu} | {cpu_ratio} | {:.2} s / {} | {} | {} | {cpu_vs} | {} |\n",
            r.g.factor,
            voxels(r.g.active_voxels),
            mb(Some(r.g.file_bytes)),
            r.fumee.render,
            r.fumee.render / samples / per_sample_1,
            r.fumee.wall,
            mb(r.fumee.peak_rss),
            cell(&r.cycles),
            ratio,
            c34
        ));
    }
    let last = rows.last().expect("at least the 1× grid");
    let growth = last.fumee.render / samples / per_sample_1;
    t.push_str(&format!(
        "\nRender-only time per sample, {}× against 1× ({} → {} active voxels): {growth:.2} (target ≤ 1.3: {}).\n",
        last.g.factor,
        voxels(rows[0].g.active_voxels),
        voxels(last.g.active_voxels),
        if growth <= 1.3 { "met" } else { "not met" }
    ));
    if let Some(g) = cpu_growth(&last.fumee) {
        t.push_str(&format!(
            "Render CPU time (all threads) per sample, {}× against 1×: {g:.2} (target ≤ 1.3: {}; CPU time does not count the waits for cores other programs hold).\n",
            last.g.factor,
            if g <= 1.3 { "met" } else { "not met" }
        ));
    }
    match &last.cycles {
        Some(Ok(c)) => {
            let q = last.fumee.wall / c.wall;
            t.push_str(&format!(
                "Whole run at {}×: fumee {:.2} s, Cycles 5.0 {:.2} s, ratio {q:.2} (target ≤ 1/3: {}).\n",
                last.g.factor,
                last.fumee.wall,
                c.wall,
                if q <= 1.0 / 3.0 { "met" } else { "not met" }
            ));
            if let (Some(f), Some(cc)) = (last.fumee.cpu, c.cpu) {
                t.push_str(&format!(
                    "Whole-run CPU time at {}× (all threads): fumee {f:.1} s, Cycles 5.0 {cc:.1} s, ratio {:.2}.\n",
                    last.g.factor,
                    f / cc
                ));
            }
        }
        _ => t.push_str("Whole run against Cycles 5.0: not measured (no Cycles 5.0 run).\n"),
    }
    print!("{t}");
    if let Some(p) = &o.markdown {
        crate::film::write_atomic(p, |w| {
            w.write_all(t.as_bytes())
                .map_err(|e| crate::film::FilmError::io(p, "write", e))
        })
        .map_err(|e| BenchError::Input(e.to_string()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The copy's voxels tile the source's: the `k` voxels of the copy inside source voxel
    /// `i` have centres `A·u + b` with `u = i − ½ + (m + ½)/k`, m = 0..k.
    #[test]
    fn upsampled_voxels_tile_the_source_voxels() {
        let a = DAffine3::from_scale_rotation_translation(
            DVec3::splat(0.0625),
            glam::DQuat::IDENTITY,
            DVec3::new(0.1, -0.2, 0.3),
        );
        let k = 4.0;
        let up = upsampled_transform(a, k);
        for m in 0..4 {
            let j = DVec3::splat(3.0 * k + m as f64);
            let want = a.transform_point3(DVec3::splat(3.0 - 0.5 + (m as f64 + 0.5) / k));
            let got = up.transform_point3(j);
            assert!((got - want).length() < 1e-12, "{got} vs {want}");
            let u = source_index(j.as_ivec3(), k).as_dvec3();
            assert!((a.transform_point3(u) - got).length() < 1e-6);
        }
    }
}
