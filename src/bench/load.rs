//! `fumee bench load`: time to load every grid of every file with fumee against a plain
//! OpenVDB read of the same files in the same process (`io::File::getGrids`, none of
//! fumee's checks) and against `vdb_print -l` (which reads every tree and computes its
//! statistics), measured in the same run; memory of each grid against its sparse content;
//! peak RSS against the grids' float data and OpenVDB's own in-memory footprint.

use super::{BenchError, locate, which};
use crate::vdb::VdbFile;
use crate::volume::{self, NonFinitePolicy, VoxelCentre};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Bytes of bookkeeping OpenVDB needs per leaf besides its values: the 512-bit
/// value mask (64 B) and the origin (12 B).
pub const BRICK_OVERHEAD: usize = 64 + 12;

/// Target of the load time: fumee's load ≤ this × a plain OpenVDB read of the same files.
pub const LOAD_TIME_TARGET: f64 = 1.2;
/// Target of the memory: growth of peak RSS while loading ≤ this × the float data
/// (active voxels × value size), or ≤ OpenVDB's own `memUsage()`, whichever is larger.
pub const PEAK_RSS_TARGET: f64 = 1.3;

/// Options of `fumee bench load`.
#[derive(Clone, Debug, clap::Args)]
pub struct LoadBench {
    /// .vdb files (default: every frame of ../shared/data/mantaflow_corridor).
    pub files: Vec<PathBuf>,
    /// Timed passes; the minimum is reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
}

/// The default files of `bench load`: every `.vdb` of `../shared/data/mantaflow_corridor`.
pub fn default_load_files() -> Result<Vec<PathBuf>, BenchError> {
    let dir = locate("../shared/data/mantaflow_corridor");
    let rd = std::fs::read_dir(&dir).map_err(|e| {
        BenchError::Input(format!(
            "{}: cannot list the default frames ({e}); pass .vdb files",
            dir.display()
        ))
    })?;
    let mut files: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "vdb"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(BenchError::Input(format!(
            "{}: no .vdb files",
            dir.display()
        )));
    }
    Ok(files)
}

/// Peak resident set size (VmHWM) of this process in bytes, from /proc/self/status.
pub fn peak_rss_bytes() -> Option<u64> {
    proc_status_kib("VmHWM:").map(|k| k * 1024)
}

/// Current resident set size (VmRSS) in bytes.
pub fn rss_bytes() -> Option<u64> {
    proc_status_kib("VmRSS:").map(|k| k * 1024)
}

fn proc_status_kib(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line[key.len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

fn mib(b: f64) -> f64 {
    b / (1024.0 * 1024.0)
}

/// A loaded grid's memory figures.
struct GridMemory {
    file: String,
    name: String,
    active: u64,
    /// Active voxels in leaves (not in tiles).
    leaf_active: u64,
    bricks: usize,
    tiles: usize,
    value_size: usize,
    memory: usize,
}

enum Loaded {
    Scalar(volume::ScalarGrid),
    Vec3(volume::Vec3Grid),
}

/// Opens `file` and loads every scalar and vec3 grid (values kept as stored,
/// NaN scan skipped, like OpenVDB's read).
fn load_file(file: &Path) -> Result<Vec<(String, Loaded)>, BenchError> {
    let vdb = VdbFile::open(file).map_err(volume::LoadError::from)?;
    let mut out = Vec::new();
    for d in vdb.grids() {
        let g = if d.value_type.is_scalar() {
            Loaded::Scalar(volume::load_scalar(
                &vdb,
                &d.unique_name,
                VoxelCentre::OpenVdb,
                NonFinitePolicy::Keep,
            )?)
        } else if d.value_type.is_vec3() {
            Loaded::Vec3(volume::load_vec3(
                &vdb,
                &d.unique_name,
                VoxelCentre::OpenVdb,
                NonFinitePolicy::Keep,
            )?)
        } else {
            continue;
        };
        out.push((d.unique_name.clone(), g));
    }
    Ok(out)
}

/// Seconds spent in each stage of loading every grid of `files` (non-finite values
/// refused): opening (descriptors and the structural check), reading the voxels (tree
/// layout and the parallel decoding of the leaves), building the grid (the bricks'
/// active ranges, non-finite flags and active bounds, the brick table) and the
/// non-finite scan (scalar grids). Here the bricks are summarised after the read, so that
/// the stages separate; `load_scalar`, as a render loads, summarises each brick in the
/// task that decoded it.
fn load_stages(files: &[PathBuf]) -> Result<[f64; 4], BenchError> {
    let mut s = [0.0f64; 4];
    for f in files {
        let t = Instant::now();
        let vdb = VdbFile::open(f).map_err(volume::LoadError::from)?;
        s[0] += t.elapsed().as_secs_f64();
        for d in vdb.grids() {
            if !d.value_type.is_scalar() && !d.value_type.is_vec3() {
                continue;
            }
            let transform = volume::transform_of(&vdb, d)?;
            let err = |e| BenchError::from(volume::LoadError::from(e));
            if d.value_type.is_scalar() {
                let t = Instant::now();
                let data = vdb.read_scalar_grid(&d.unique_name).map_err(err)?;
                s[1] += t.elapsed().as_secs_f64();
                let t = Instant::now();
                let g = volume::ScalarGrid::from_sparse(
                    &d.unique_name,
                    data,
                    transform,
                    VoxelCentre::OpenVdb,
                );
                s[2] += t.elapsed().as_secs_f64();
                let t = Instant::now();
                std::hint::black_box(volume::NonFiniteReport::of(&g));
                s[3] += t.elapsed().as_secs_f64();
            } else {
                let t = Instant::now();
                let data = vdb.read_vec3_grid(&d.unique_name).map_err(err)?;
                s[1] += t.elapsed().as_secs_f64();
                let t = Instant::now();
                let g = volume::Vec3Grid::from_sparse_xyz(
                    &d.unique_name,
                    data,
                    transform,
                    VoxelCentre::OpenVdb,
                );
                s[2] += t.elapsed().as_secs_f64();
                std::hint::black_box(&g);
            }
        }
    }
    Ok(s)
}

/// Voxels covered by active tiles.
fn tile_voxels<T>(tiles: &[volume::Tile<T>]) -> u64 {
    tiles.iter().map(|t| (t.size as u64).pow(3)).sum()
}

/// Wall time of one run of `cmd`, or an error message.
fn time_command(cmd: &mut Command) -> Result<f64, String> {
    let t = Instant::now();
    let o = cmd.output().map_err(|e| format!("cannot run: {e}"))?;
    let s = t.elapsed().as_secs_f64();
    if !o.status.success() {
        return Err(format!(
            "failed ({}): {}",
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    Ok(s)
}

/// `fumee bench load`: prints load times (fumee vs `vdb_print -l`), per-grid memory
/// ratios and peak RSS of `opts.files` ([`default_load_files`] when empty).
/// `opts.repeat` timed passes; the minimum is reported.
pub fn load(opts: &LoadBench) -> Result<(), BenchError> {
    let defaults;
    let files: &[PathBuf] = if opts.files.is_empty() {
        defaults = default_load_files()?;
        &defaults
    } else {
        &opts.files
    };
    for f in files {
        if !f.is_file() {
            return Err(BenchError::Input(format!("{}: no such file", f.display())));
        }
    }
    let repeat = opts.repeat.max(1);
    // Warm the page cache so both readers measure decoding, not the disk (read in
    // chunks, so that the warming adds nothing to this process's peak RSS).
    let mut bytes = 0u64;
    let mut chunk = vec![0u8; 8 << 20];
    for f in files {
        use std::io::Read;
        let err = |e: std::io::Error| BenchError::Input(format!("{}: {e}", f.display()));
        let mut file = std::fs::File::open(f).map_err(err)?;
        loop {
            let n = file.read(&mut chunk).map_err(err)?;
            if n == 0 {
                break;
            }
            bytes += n as u64;
        }
    }
    drop(chunk);
    crate::outln!(
        "bench load: {} files, {:.2} MiB on disk, {repeat} timed passes (minimum reported)",
        files.len(),
        mib(bytes as f64)
    );

    // The fixed overhead before the first pass: the thread pool started and OpenVDB's
    // registries initialised (by opening a file, which reads no voxels).
    rayon::broadcast(|_| ());
    for f in files {
        drop(VdbFile::open(f).map_err(volume::LoadError::from)?);
    }

    // First pass: keep everything loaded to measure memory.
    let hwm_before = peak_rss_bytes();
    let rss_before = rss_bytes();
    let t = Instant::now();
    let mut kept = Vec::new();
    for f in files {
        kept.push((f.clone(), load_file(f)?));
    }
    let first_pass = t.elapsed().as_secs_f64();
    let hwm_after = peak_rss_bytes();
    let rss_after = rss_bytes();
    let mut mems = Vec::new();
    for (f, grids) in &kept {
        let file = f
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for (name, g) in grids {
            let (active, in_tiles, tiles, bricks, value_size, memory) = match g {
                Loaded::Scalar(g) => (
                    g.active_voxels(),
                    tile_voxels(g.tiles()),
                    g.tiles().len(),
                    g.brick_count(),
                    4,
                    g.memory_bytes(),
                ),
                Loaded::Vec3(g) => (
                    g.active_voxels(),
                    tile_voxels(g.tiles()),
                    g.tiles().len(),
                    g.brick_count(),
                    12,
                    g.memory_bytes(),
                ),
            };
            mems.push(GridMemory {
                file: file.clone(),
                name: name.clone(),
                active,
                leaf_active: active - in_tiles,
                bricks,
                tiles,
                value_size,
                memory,
            });
        }
    }
    let n_grids = mems.len();
    drop(kept);

    // Timed passes: fumee, then OpenVDB.
    let mut fumee_best = first_pass;
    for _ in 1..repeat {
        let t = Instant::now();
        for f in files {
            let g = load_file(f)?;
            std::hint::black_box(&g);
        }
        fumee_best = fumee_best.min(t.elapsed().as_secs_f64());
    }
    let stages = load_stages(files)?;
    // The same files read by OpenVDB alone, in this process (after the memory figures:
    // OpenVDB's trees raise the peak RSS).
    let mut plain_best = f64::INFINITY;
    let mut openvdb_memory = 0u64;
    for _ in 0..repeat {
        let t = Instant::now();
        let mut mem = 0u64;
        for f in files {
            mem += crate::vdb::openvdb_plain_read(f)
                .map_err(volume::LoadError::from)?
                .memory_bytes;
        }
        plain_best = plain_best.min(t.elapsed().as_secs_f64());
        openvdb_memory = mem;
    }
    let vdb_print = which("vdb_print");
    let mut openvdb: Option<(f64, f64)> = None;
    if let Some(vp) = &vdb_print {
        let mut best = f64::INFINITY;
        let mut startup = f64::INFINITY;
        let mut failed = None;
        for _ in 0..repeat {
            match time_command(Command::new(vp).arg("-version")) {
                Ok(s) => startup = startup.min(s),
                Err(e) => failed = Some(e),
            }
            let mut total = 0.0;
            for f in files {
                match time_command(Command::new(vp).arg(f).arg("-l")) {
                    Ok(s) => total += s,
                    Err(e) => failed = Some(format!("vdb_print -l {}: {e}", f.display())),
                }
            }
            best = best.min(total);
        }
        match failed {
            Some(e) => eprintln!("warning: {e}"),
            None => openvdb = Some((best, startup)),
        }
    } else {
        eprintln!("warning: vdb_print not found (Debian: libopenvdb-tools); no OpenVDB figure");
    }

    crate::outln!();
    crate::outln!("load time (every grid of every file, {n_grids} grids)");
    crate::outln!(
        "  fumee (VdbFile::open + load_scalar/load_vec3)   {:8.3} s   {:7.2} ms/file",
        fumee_best,
        1e3 * fumee_best / files.len() as f64
    );
    crate::outln!(
        "  OpenVDB plain read (io::File::getGrids)         {:8.3} s   {:7.2} ms/file",
        plain_best,
        1e3 * plain_best / files.len() as f64
    );
    crate::outln!(
        "  stages of one fumee load with the non-finite scan: open + check {:.3} s, read voxels (layout + parallel decode) {:.3} s, build grid {:.3} s, non-finite scan {:.3} s",
        stages[0],
        stages[1],
        stages[2],
        stages[3]
    );
    let time_ratio = fumee_best / plain_best.max(1e-9);
    crate::outln!(
        "  ratio fumee / OpenVDB plain read: {time_ratio:.2}x; target ≤ {LOAD_TIME_TARGET}x: {}",
        if time_ratio <= LOAD_TIME_TARGET {
            "met"
        } else {
            "not met"
        }
    );
    if let Some((ov, startup)) = openvdb {
        let n = files.len() as f64;
        let ov_read = (ov - n * startup).max(1e-9);
        crate::outln!(
            "  OpenVDB (vdb_print -l, one process per file)     {:8.3} s   {:7.2} ms/file",
            ov,
            1e3 * ov / n
        );
        crate::outln!(
            "  OpenVDB minus process start-up ({:.2} ms × {})   {:8.3} s",
            1e3 * startup,
            files.len(),
            ov_read
        );
        crate::outln!(
            "  ratio fumee / vdb_print -l: {:.2}x (whole processes), {:.2}x (start-up subtracted)",
            fumee_best / ov,
            fumee_best / ov_read
        );
    }

    crate::outln!();
    crate::outln!(
        "memory per grid: fumee memory_bytes() against the sparse content = active leaf voxels × value size + bricks × {BRICK_OVERHEAD} B (mask + origin) + tiles × (16 B + value size)"
    );
    // The file with the most memory is listed in full.
    let mut per_file: std::collections::BTreeMap<&str, usize> = Default::default();
    for m in &mems {
        *per_file.entry(m.file.as_str()).or_default() += m.memory;
    }
    let largest = per_file
        .iter()
        .max_by_key(|(_, v)| **v)
        .map(|(k, _)| k.to_string())
        .unwrap_or_default();
    crate::outln!(
        "  {:<22} {:<12} {:>9} {:>7} {:>11} {:>11} {:>7}",
        "file",
        "grid",
        "active",
        "bricks",
        "fumee",
        "content",
        "ratio"
    );
    let (mut sum_mem, mut sum_content, mut float_data) = (0usize, 0usize, 0u64);
    let mut worst: Option<(f64, String)> = None;
    let show_all = files.len() <= 2;
    for m in &mems {
        let content = m.leaf_active as usize * m.value_size
            + m.bricks * BRICK_OVERHEAD
            + m.tiles * (16 + m.value_size);
        sum_mem += m.memory;
        sum_content += content;
        float_data += m.active * m.value_size as u64;
        let ratio = m.memory as f64 / content.max(1) as f64;
        if content > 0 && worst.as_ref().is_none_or(|w| ratio > w.0) {
            worst = Some((ratio, format!("{} {}", m.file, m.name)));
        }
        if show_all || m.file == largest {
            crate::outln!(
                "  {:<22} {:<12} {:>9} {:>7} {:>9.1}Ki {:>9.1}Ki {:>7.2}",
                m.file,
                m.name,
                m.active,
                m.bricks,
                m.memory as f64 / 1024.0,
                content as f64 / 1024.0,
                ratio
            );
        }
    }
    if !show_all {
        crate::outln!(
            "  (the file with the most memory shown; {} more files)",
            files.len() - 1
        );
    }
    crate::outln!(
        "  all {n_grids} grids: fumee {:.2} MiB, content {:.2} MiB, ratio {:.2}",
        mib(sum_mem as f64),
        mib(sum_content as f64),
        sum_mem as f64 / sum_content.max(1) as f64
    );
    if let Some((r, w)) = worst {
        crate::outln!(
            "  largest ratio: {r:.2} ({w}; a grid of few active voxels in one brick or tile)"
        );
    }
    crate::outln!();
    match (hwm_before, hwm_after, rss_before, rss_after) {
        (Some(hb), Some(ha), Some(rb), Some(ra)) => {
            crate::outln!(
                "peak RSS (VmHWM) before loading {:.1} MiB (fixed overhead), after loading all {} files (kept in memory) {:.1} MiB",
                mib(hb as f64),
                files.len(),
                mib(ha as f64)
            );
            crate::outln!(
                "  growth of VmHWM {:.1} MiB = {:.2} × Σ memory_bytes ({:.1} MiB); growth of VmRSS {:.1} MiB = {:.2} ×",
                mib((ha - hb) as f64),
                (ha - hb) as f64 / sum_mem.max(1) as f64,
                mib(sum_mem as f64),
                mib(ra as f64 - rb as f64),
                (ra as f64 - rb as f64) / sum_mem.max(1) as f64
            );
            let growth = (ha - hb) as f64;
            let allowed = (PEAK_RSS_TARGET * float_data as f64).max(openvdb_memory as f64);
            crate::outln!(
                "  float data (active voxels × value size) {:.1} MiB; OpenVDB's memUsage() {:.1} MiB = {:.2} × float data",
                mib(float_data as f64),
                mib(openvdb_memory as f64),
                openvdb_memory as f64 / float_data.max(1) as f64
            );
            crate::outln!(
                "  growth of VmHWM / float data: {:.2}; / OpenVDB memUsage(): {:.2}; target ≤ max({PEAK_RSS_TARGET} × float data, OpenVDB memUsage()) = {:.1} MiB: {}",
                growth / float_data.max(1) as f64,
                growth / openvdb_memory.max(1) as f64,
                mib(allowed),
                if growth <= allowed { "met" } else { "not met" }
            );
        }
        _ => crate::outln!("peak RSS: /proc/self/status is not readable here"),
    }
    Ok(())
}
