//! Damaged `.vdb` files: `fumee info` either reports exactly what the intact file
//! holds or refuses the file with exit 2 and a message naming it, within a time
//! and a memory bound, and writes nothing.
//!
//! The corpus is generated here, deterministically, from the bundled volumes and
//! a few small files of `../shared`: truncations (every length up to 100 bytes,
//! then spread to the last byte), byte flips in the header, the grid descriptors,
//! the grid metadata and the voxel data, huge values written over length, count
//! and offset fields, plus a FIFO, a directory and an empty file.
//!
//! What can be asserted depends on where the damage is:
//! - A truncation, or a flip or a huge value in a *structural* field (magic,
//!   versions, UUID, lengths, counts, offsets, compression flags, type names),
//!   must be refused, or (when the changed field is not used, e.g. a flip to
//!   another valid value) give output identical to the intact file's.
//! - A flip in a *payload* byte (metadata values, transform coefficients, voxel
//!   values and masks) may give a different but consistent file, because the
//!   format carries no checksum over them (zlib blocks do, Blosc blocks do not).
//!   There the test asserts what it can: exit 0 or a refusal naming the file,
//!   no crash, no hang, no allocation failure, and (checked by the loader) that
//!   every compressed block decompresses to exactly the size its node needs.

mod common;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Wall-clock bound of one `fumee info` run.
const TIME_LIMIT: Duration = Duration::from_secs(10);
/// Address-space bound of one run, in KiB (`ulimit -v`): 2 GiB.
const MEMORY_LIMIT_KIB: u64 = 2 * 1024 * 1024;

/// How one `fumee info --json` run ended.
#[derive(Debug)]
struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    timed_out: bool,
}

/// Runs `fumee info --json path` in `cwd` under the time and memory bounds.
fn info(path: &Path, cwd: &Path) -> Run {
    let p = path.to_str().unwrap();
    fumee_bounded(&["info", "--json", p], cwd)
}

/// Runs fumee with `args` in `cwd` under the time and memory bounds (killed at the time bound).
fn fumee_bounded(args: &[&str], cwd: &Path) -> Run {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {MEMORY_LIMIT_KIB} && exec \"$0\" \"$@\""
        ))
        .arg(env!("CARGO_BIN_EXE_fumee"))
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sh runs");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let t_out = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = out.read_to_end(&mut s);
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = err.read_to_end(&mut s);
        s
    });
    let start = Instant::now();
    let mut timed_out = false;
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if start.elapsed() > TIME_LIMIT {
            timed_out = true;
            let _ = child.kill();
            break child.wait().expect("wait after kill");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    Run {
        code: status.code(),
        stdout: String::from_utf8_lossy(&t_out.join().unwrap()).into_owned(),
        stderr: String::from_utf8_lossy(&t_err.join().unwrap()).into_owned(),
        timed_out,
    }
}

/// The JSON report with every file path removed, for comparing a copy with its original.
fn report_without_paths(json: &str) -> Option<serde_json::Value> {
    let mut v: serde_json::Value = serde_json::from_str(json).ok()?;
    for f in v.as_array_mut()? {
        f.as_object_mut()?.remove("path");
    }
    Some(v)
}

/// What a case's outcome is allowed to be.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Expect {
    /// Refused with exit 2.
    Refused,
    /// Refused, or output identical to the intact file's.
    RefusedOrIdentical,
    /// Refused, or any successful report (payload damage the format cannot reveal).
    RefusedOrAccepted,
}

/// One damaged variant of a source file.
struct Case {
    label: String,
    bytes: Vec<u8>,
    expect: Expect,
}

/// Checks one run against the rules common to every case and the case's own rule;
/// returns a description of the violation, if any.
fn judge(run: &Run, expect: Expect, shown: &str, intact: &serde_json::Value) -> Option<String> {
    if run.timed_out {
        return Some(format!("did not finish within {TIME_LIMIT:?}"));
    }
    if run.stderr.contains("out of memory") || run.stderr.contains("memory allocation") {
        return Some(format!(
            "hit the memory bound instead of being refused: {}",
            run.stderr
        ));
    }
    match run.code {
        Some(2) => {
            if !run.stderr.contains(shown) {
                return Some(format!("exit 2 without naming the file: {}", run.stderr));
            }
            if run.stderr.contains("panicked") {
                return Some(format!("panicked: {}", run.stderr));
            }
            None
        }
        Some(0) => match expect {
            Expect::Refused => Some(format!("accepted (exit 0): {}", first_line(&run.stdout))),
            Expect::RefusedOrIdentical => {
                if report_without_paths(&run.stdout).as_ref() == Some(intact) {
                    None
                } else {
                    Some(format!(
                        "accepted with a report that differs from the intact file's: {}",
                        run.stdout.chars().take(400).collect::<String>()
                    ))
                }
            }
            Expect::RefusedOrAccepted => None,
        },
        other => Some(format!("exit {other:?}: {}", run.stderr)),
    }
}

fn first_line(s: &str) -> String {
    s.lines().take(3).collect::<Vec<_>>().join(" ")
}

/// Writes `bytes` as `name` in a fresh folder, runs `fumee info` there and judges it;
/// also checks that the file is unchanged and nothing else appeared.
fn run_case(name: &str, case: &Case, intact: &serde_json::Value) -> Option<String> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, &case.bytes).unwrap();
    let run = info(&p, dir.path());
    let mut verdict = judge(&run, case.expect, name, intact);
    if verdict.is_none() {
        let entries: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        if entries.len() != 1 || std::fs::read(&p).unwrap() != case.bytes {
            verdict = Some("wrote into its folder or changed the input".into());
        }
    }
    verdict.map(|v| format!("{name} [{}]: {v}", case.label))
}

// ---- locating the fields of a file (the layout written by OpenVDB 3 and later) ----

/// Byte ranges and field offsets of a VDB file, found by walking its header,
/// its grid descriptors and each grid's metadata and transform.
#[derive(Debug, Default)]
struct Layout {
    /// Offset of the file's metadata count (the header ends here).
    header_end: usize,
    /// Offset of the grid count.
    grid_count_at: usize,
    /// Structural 4-byte little-endian fields: string lengths, counts, sizes.
    length_fields: Vec<usize>,
    /// Structural 8-byte fields: the grid descriptors' offsets.
    offset_fields: Vec<usize>,
    /// Payload byte ranges (metadata values, transform coefficients).
    payload: Vec<(usize, usize)>,
    /// Per grid: offset of the descriptor, and [topology start, end).
    grids: Vec<GridLayout>,
}

#[derive(Debug, Default, Clone)]
struct GridLayout {
    descriptor_at: usize,
    /// Offset of the grid's metadata count.
    meta_at: usize,
    /// Where the tree starts (its buffer count), where its buffers start, where the grid ends.
    tree_at: usize,
    block_pos: usize,
    end_pos: usize,
    /// Offset of the root node's tile count (float trees only).
    root_tiles_at: Option<usize>,
    /// Offset of the delayed-load metadata's leaf count, when there is one.
    delayed_load_count_at: Option<usize>,
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn u32(&mut self) -> u32 {
        let v = u32::from_le_bytes(self.b[self.at..self.at + 4].try_into().unwrap());
        self.at += 4;
        v
    }
    fn u64(&mut self) -> u64 {
        let v = u64::from_le_bytes(self.b[self.at..self.at + 8].try_into().unwrap());
        self.at += 8;
        v
    }
    fn string(&mut self, layout: &mut Layout) -> String {
        layout.length_fields.push(self.at);
        let n = self.u32() as usize;
        let s = String::from_utf8_lossy(&self.b[self.at..self.at + n]).into_owned();
        self.at += n;
        s
    }
}

/// Size in bytes of a map's coefficients, by its type name.
fn map_size(kind: &str) -> usize {
    match kind {
        "AffineMap" | "UnitaryMap" => 128,
        "ScaleMap" | "UniformScaleMap" => 120,
        "TranslationMap" => 24,
        "ScaleTranslateMap" | "UniformScaleTranslateMap" => 144,
        other => panic!("map type {other} not expected in the test corpus"),
    }
}

/// Walks an intact file's header, descriptors, metadata and transforms.
fn layout(b: &[u8]) -> Layout {
    let mut l = Layout::default();
    let mut r = Reader { b, at: 0 };
    r.at = 8 + 4 + 4 + 4 + 1 + 36;
    l.header_end = r.at;
    read_meta_map(&mut r, &mut l, None);
    l.grid_count_at = r.at;
    l.length_fields.push(r.at);
    let count = r.u32();
    for _ in 0..count {
        let descriptor_at = r.at;
        let _name = r.string(&mut l);
        let tree_type = r.string(&mut l);
        let _parent = r.string(&mut l);
        l.offset_fields.extend([r.at, r.at + 8, r.at + 16]);
        let grid_pos = r.u64() as usize;
        let block_pos = r.u64() as usize;
        let end_pos = r.u64() as usize;
        let mut g = GridLayout {
            descriptor_at,
            block_pos,
            end_pos,
            ..Default::default()
        };
        let mut gr = Reader { b, at: grid_pos };
        l.length_fields.push(gr.at); // compression flags
        gr.at += 4;
        g.meta_at = gr.at;
        read_meta_map(&mut gr, &mut l, Some(&mut g));
        let map = gr.string(&mut l);
        l.payload.push((gr.at, gr.at + map_size(&map)));
        gr.at += map_size(&map);
        g.tree_at = gr.at;
        if tree_type.starts_with("Tree_float_") {
            // buffer count, background, then the tile count.
            g.root_tiles_at = Some(gr.at + 4 + 4);
            l.length_fields.extend([gr.at, gr.at + 8, gr.at + 12]);
        }
        l.grids.push(g);
        r.at = end_pos;
    }
    l
}

fn read_meta_map(r: &mut Reader, l: &mut Layout, mut grid: Option<&mut GridLayout>) {
    l.length_fields.push(r.at);
    let n = r.u32();
    for _ in 0..n {
        // A changed key or type name is a legal entry of another name or of an
        // unknown type: payload.
        let key_at = r.at + 4;
        let key = r.string(l);
        l.payload.push((key_at, key_at + key.len()));
        let kind_at = r.at + 4;
        let kind = r.string(l);
        l.payload.push((kind_at, kind_at + kind.len()));
        l.length_fields.push(r.at);
        let size = r.u32() as usize;
        if kind == "__delayedload" {
            if let Some(g) = grid.as_deref_mut() {
                g.delayed_load_count_at = Some(r.at);
            }
            l.length_fields.extend([r.at, r.at + 4]);
        } else {
            l.payload.push((r.at, r.at + size));
        }
        r.at += size;
    }
}

// ---- the corpus ----

/// A small deterministic generator (64-bit LCG) for spreading offsets.
struct Lcg(u64);
impl Lcg {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 33) as usize) % n.max(1)
    }
}

fn truncated(b: &[u8], len: usize) -> Case {
    Case {
        label: format!("truncated to {len} of {} bytes", b.len()),
        bytes: b[..len].to_vec(),
        expect: Expect::Refused,
    }
}

fn flipped(b: &[u8], at: usize, expect: Expect, what: &str) -> Case {
    let mut bytes = b.to_vec();
    bytes[at] ^= 0xff;
    Case {
        label: format!("byte {at} ({what}) flipped"),
        bytes,
        expect,
    }
}

fn overwritten(b: &[u8], at: usize, value: &[u8], what: &str) -> Case {
    let mut bytes = b.to_vec();
    bytes[at..at + value.len()].copy_from_slice(value);
    Case {
        label: format!("{what} at byte {at} set to {value:02x?}"),
        bytes,
        expect: Expect::RefusedOrIdentical,
    }
}

fn in_payload(l: &Layout, at: usize) -> bool {
    l.payload.iter().any(|&(a, e)| (a..e).contains(&at))
        || l.grids.iter().any(|g| (g.tree_at..g.end_pos).contains(&at))
}

/// `n` items spread evenly over `items` (all of them when there are fewer).
fn spread<T: Copy>(items: &[T], n: usize) -> Vec<T> {
    if items.len() <= n {
        return items.to_vec();
    }
    (0..n).map(|k| items[k * items.len() / n]).collect()
}

/// The damaged variants of one file; `dense` adds every truncation below 100 bytes,
/// flips of every header byte and more samples of each other kind.
fn corpus(b: &[u8], dense: bool, seed: u64) -> Vec<Case> {
    let l = layout(b);
    let mut rng = Lcg(seed);
    let mut cases = Vec::new();
    let k = if dense { 2 } else { 1 };
    // Truncations.
    let mut lens: Vec<usize> = (0..100.min(b.len()))
        .step_by(if dense { 1 } else { 12 })
        .collect();
    let n = 8 * k;
    for i in 1..=n {
        lens.push(100 + (b.len().saturating_sub(101)) * i / n);
    }
    lens.extend([b.len() - 1, b.len() - 2, b.len() - 8]);
    for g in &l.grids {
        lens.extend([g.tree_at, g.block_pos, g.end_pos - 1]);
    }
    lens.sort_unstable();
    lens.dedup();
    for len in lens.into_iter().filter(|&n| n < b.len()) {
        cases.push(truncated(b, len));
    }
    // Header flips.
    for at in (0..l.header_end).step_by(if dense { 1 } else { 8 }) {
        cases.push(flipped(b, at, Expect::RefusedOrIdentical, "header"));
    }
    // Flips in descriptors and metadata (structural or payload by the layout).
    let region_end = l.grids.first().map_or(b.len(), |g| g.tree_at);
    for _ in 0..8 * k {
        let at = l.header_end + rng.below(region_end - l.header_end);
        let expect = if in_payload(&l, at) {
            Expect::RefusedOrAccepted
        } else {
            Expect::RefusedOrIdentical
        };
        cases.push(flipped(b, at, expect, "descriptor/metadata"));
    }
    // Structural length fields: a flip of their low or high byte, and huge values.
    for (i, &at) in spread(&l.length_fields, 6 * k).iter().enumerate() {
        let byte = if i % 2 == 0 { 0 } else { 3 };
        cases.push(flipped(
            b,
            at + byte,
            Expect::RefusedOrIdentical,
            "length/count",
        ));
    }
    let huge = [u32::MAX, 0x7fff_ffff, 0x8000_0000];
    for (i, &at) in spread(&l.length_fields, 6 * k).iter().enumerate() {
        cases.push(overwritten(
            b,
            at,
            &huge[i % 3].to_le_bytes(),
            "length/count",
        ));
    }
    let far = [u64::MAX, i64::MAX as u64, b.len() as u64 + 1];
    for (i, &at) in spread(&l.offset_fields, 3 * k).iter().enumerate() {
        cases.push(overwritten(b, at, &far[i % 3].to_le_bytes(), "grid offset"));
    }
    // Flips in the trees (voxel data, masks, block sizes).
    for g in &l.grids {
        for _ in 0..2 * k {
            let at = g.tree_at + rng.below(g.end_pos - g.tree_at);
            cases.push(flipped(b, at, Expect::RefusedOrAccepted, "tree"));
        }
    }
    cases
}

/// The files the corpus is made from: (path, dense).
fn sources() -> Vec<(PathBuf, bool)> {
    let v = common::volumes();
    let mut s = vec![
        (v.join("corridor.vdb"), true),
        (v.join("blob.vdb"), false),
        (v.join("fluid_data_0040.vdb"), true),
    ];
    if let Some(shared) = common::shared() {
        let a = shared.join("data/analytic");
        s.push((a.join("box_tiles.vdb"), false));
        s.push((a.join("empty_grid.vdb"), false));
        s.push((a.join("no_grids.vdb"), false));
        let p = shared.join("vdb_public");
        s.push((p.join("openusd/smoke_000001.vdb"), false));
        s.push((p.join("gaffer/sphere_fog.vdb"), false));
        s.push((p.join("gaffer/points.vdb"), false));
    }
    s
}

/// The intact file's report (paths removed); panics unless it reads cleanly.
fn intact_report(path: &Path) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let run = info(path, dir.path());
    assert_eq!(run.code, Some(0), "{}: {}", path.display(), run.stderr);
    report_without_paths(&run.stdout).expect("a JSON report")
}

/// Runs cases on all cores; returns the violations.
fn run_all(name: &str, cases: Vec<Case>, intact: &serde_json::Value) -> Vec<String> {
    let workers = std::thread::available_parallelism().map_or(2, |n| n.get());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(case) = cases.get(i) else { break };
                    if let Some(f) = run_case(name, case, intact) {
                        failures.lock().unwrap().push(f);
                    }
                }
            });
        }
    });
    failures.into_inner().unwrap()
}

#[test]
fn corruption_corpus_is_refused_or_read_identically() {
    let start = Instant::now();
    let mut failures = Vec::new();
    let mut total = 0;
    for (i, (path, dense)) in sources().into_iter().enumerate() {
        let bytes = std::fs::read(&path).unwrap();
        let intact = intact_report(&path);
        let cases = corpus(&bytes, dense, 0x5eed + i as u64);
        total += cases.len();
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        failures.extend(run_all(&name, cases, &intact));
    }
    eprintln!(
        "{total} damaged files checked in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    assert!(total > 600, "the corpus has {total} cases");
    assert!(
        failures.is_empty(),
        "{} of {total} damaged files broke the rules:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---- one regression test per known way of being fooled ----

fn corridor() -> Vec<u8> {
    std::fs::read(common::volumes().join("corridor.vdb")).unwrap()
}

/// Runs one damaged file and asserts it is refused with a message naming it.
fn assert_refused(name: &str, bytes: &[u8]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    let run = info(&p, dir.path());
    assert!(
        !run.timed_out,
        "{name}: did not finish within {TIME_LIMIT:?}"
    );
    assert_eq!(
        run.code,
        Some(2),
        "{name}: expected a refusal, got exit {:?}; stdout: {} stderr: {}",
        run.code,
        first_line(&run.stdout),
        run.stderr
    );
    assert!(run.stderr.contains(name), "{name}: {}", run.stderr);
    assert!(
        !run.stderr.contains("out of memory"),
        "{name}: refused only by running out of memory: {}",
        run.stderr
    );
    run
}

#[test]
fn header_cut_anywhere_in_its_first_60_bytes_is_refused() {
    let b = corridor();
    for len in 8..=60 {
        assert_refused(&format!("cut{len}.vdb"), &b[..len]);
    }
}

#[test]
fn header_cut_inside_the_library_version_is_refused_the_same_way_every_time() {
    let b = corridor();
    for len in [14, 16, 18, 20] {
        let a = assert_refused("lib.vdb", &b[..len]);
        let again = assert_refused("lib.vdb", &b[..len]);
        let reason = |r: &Run| r.stderr.split("lib.vdb").nth(1).unwrap_or("").to_string();
        assert_eq!(reason(&a), reason(&again), "cut at {len}");
    }
}

#[test]
fn one_flipped_uuid_byte_is_refused() {
    let b = corridor();
    let l = layout(&b);
    for at in [l.header_end - 36, l.header_end - 20, l.header_end - 1] {
        let mut d = b.clone();
        d[at] ^= 0xff;
        assert_refused("uuid.vdb", &d);
    }
}

#[test]
fn negative_grid_count_is_refused() {
    let b = corridor();
    let l = layout(&b);
    for count in [-1i32, i32::MIN] {
        let mut d = b.clone();
        d[l.grid_count_at..l.grid_count_at + 4].copy_from_slice(&count.to_le_bytes());
        assert_refused("count.vdb", &d);
    }
}

#[test]
fn file_missing_only_its_last_byte_is_refused() {
    for name in ["corridor.vdb", "fluid_data_0040.vdb", "blob.vdb"] {
        let b = std::fs::read(common::volumes().join(name)).unwrap();
        let run = assert_refused(name, &b[..b.len() - 1]);
        assert!(run.stderr.contains("truncated"), "{}", run.stderr);
    }
}

#[test]
fn huge_string_length_is_refused_without_allocating_it() {
    let b = corridor();
    let l = layout(&b);
    // The first grid's name length, and its first metadata key length.
    let g = &l.grids[0];
    for at in [g.descriptor_at, g.meta_at + 4] {
        for v in [0xffff_fff0u32, 0xc000_0000] {
            let mut d = b.clone();
            d[at..at + 4].copy_from_slice(&v.to_le_bytes());
            assert_refused("long.vdb", &d);
        }
    }
}

#[test]
fn huge_delayed_load_count_is_refused_without_allocating_it() {
    let b = corridor();
    let l = layout(&b);
    let at = l.grids[0]
        .delayed_load_count_at
        .expect("corridor.vdb has delayed-load metadata");
    for v in [0xffff_fff0u32, 0x2000_0000] {
        let mut d = b.clone();
        d[at..at + 4].copy_from_slice(&v.to_le_bytes());
        assert_refused("delayed.vdb", &d);
    }
}

#[test]
fn huge_root_tile_count_is_refused_quickly() {
    let b = corridor();
    let l = layout(&b);
    let at = l.grids[0].root_tiles_at.expect("a float tree");
    let mut d = b.clone();
    d[at..at + 4].copy_from_slice(&0xffff_fff0u32.to_le_bytes());
    assert_refused("tiles.vdb", &d);
    // `fumee render` opens the file the same way: refused quickly, no image written.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("tiles.vdb");
    std::fs::write(&p, &d).unwrap();
    let run = fumee_bounded(
        &[
            "render",
            p.to_str().unwrap(),
            "--spp",
            "1",
            "--resolution",
            "8x8",
            "-o",
            "out.exr",
        ],
        dir.path(),
    );
    assert!(
        !run.timed_out,
        "render did not finish within {TIME_LIMIT:?}"
    );
    assert_eq!(run.code, Some(2), "{}", run.stderr);
    assert!(run.stderr.contains("tiles.vdb"), "{}", run.stderr);
    assert!(!dir.path().join("out.exr").exists());
}

#[test]
fn fifo_directory_and_empty_file_are_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("x.vdb");
    let ok = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(ok.success());
    let folder = dir.path().join("folder.vdb");
    std::fs::create_dir(&folder).unwrap();
    let empty = dir.path().join("empty.vdb");
    std::fs::write(&empty, b"").unwrap();
    for (p, needle) in [
        (&fifo, "not a regular file"),
        (&folder, "directory"),
        (&empty, "empty"),
    ] {
        let run = info(p, dir.path());
        assert!(!run.timed_out, "{}: blocked", p.display());
        assert_eq!(run.code, Some(2), "{}: {}", p.display(), run.stderr);
        let name = p.file_name().unwrap().to_str().unwrap();
        assert!(run.stderr.contains(name), "{}", run.stderr);
        assert!(run.stderr.contains(needle), "{}", run.stderr);
    }
}

/// The shim itself, built with AddressSanitizer and UBSan by
/// `scripts/shim_sanitize.sh` (a standalone C++ driver over the shim's C API,
/// cached in `target/shim-sanitize/`), reads a corpus of damaged files and the
/// intact ones: every file is read or refused with a message, and any memory
/// error or undefined behaviour in the shim aborts the driver and fails here.
/// (OpenVDB itself is the uninstrumented system library.)
#[test]
fn shim_under_sanitizers_reads_the_corpus() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    let mut sources = vec![
        (common::volumes().join("corridor.vdb"), true),
        (common::volumes().join("fluid_data_0040.vdb"), false),
    ];
    if let Some(shared) = common::shared() {
        let p = shared.join("vdb_public");
        sources.push((p.join("openusd/smoke_000001.vdb"), false));
        sources.push((p.join("gaffer/points.vdb"), false));
        sources.push((shared.join("data/analytic/box_tiles.vdb"), false));
    }
    for (i, (path, dense)) in sources.iter().enumerate() {
        let bytes = std::fs::read(path).unwrap();
        files.push(path.clone());
        for (k, case) in corpus(&bytes, *dense, 0xa5a + i as u64).iter().enumerate() {
            let p = dir.path().join(format!("{i}-{k}.vdb"));
            std::fs::write(&p, &case.bytes).unwrap();
            files.push(p);
        }
    }
    let driver = common::repo().join("target/shim-sanitize/fv_corpus_driver");
    let out = Command::new(common::repo().join("scripts/shim_sanitize.sh"))
        .arg(&driver)
        .args(&files)
        .output()
        .expect("scripts/shim_sanitize.sh runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "the sanitized shim failed (exit {:?}):\n{}\n{}",
        out.status.code(),
        stderr.chars().take(6000).collect::<String>(),
        stdout.lines().rev().take(5).collect::<Vec<_>>().join("\n")
    );
    let ok = stdout.lines().filter(|l| l.contains(": ok ")).count();
    let refused = stdout.lines().filter(|l| l.contains(": refused ")).count();
    assert_eq!(ok + refused, files.len(), "{stdout}");
    assert!(
        ok >= sources.len() && refused > files.len() / 2,
        "{ok} read, {refused} refused"
    );
}
