//! Atomic file output: write a temp file in the target's directory, fsync, rename.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::error::FilmError;

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temp file used for writing `target`: `DIR/.NAME.tmpPID.N`, in the same directory
/// as the target (so the final rename stays on one file system), where `PID` is this
/// process id and `N` a per-process counter (two threads writing the same target never
/// share a temp file).
pub fn temp_path_for(target: &Path) -> Result<PathBuf, FilmError> {
    let name = target
        .file_name()
        .ok_or_else(|| FilmError::Invalid(format!("{}: not a file path", target.display())))?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp_name = format!(".{}.tmp{}.{n}", name.to_string_lossy(), std::process::id());
    Ok(match target.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(tmp_name),
        _ => PathBuf::from(tmp_name),
    })
}

/// Removes the temp file on drop unless disarmed (covers errors and panics in the writer).
struct TempGuard {
    path: PathBuf,
    armed: bool,
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if self.armed {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// Writes `path` atomically: `write` fills a buffered temp file (see [`temp_path_for`]),
/// which is then flushed, fsynced and renamed over `path`; finally the directory is
/// fsynced (best effort). If `write` fails (or panics) or any step fails, the temp file is
/// removed and an existing `path` is left untouched: readers see either the old file or
/// the complete new one, never a partial file.
pub fn write_atomic<F>(path: impl AsRef<Path>, write: F) -> Result<(), FilmError>
where
    F: FnOnce(&mut dyn Write) -> Result<(), FilmError>,
{
    let path = path.as_ref();
    let tmp = temp_path_for(path)?;
    let file = OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .open(&tmp)
        .map_err(|e| FilmError::io(&tmp, "create temp file", e))?;
    let mut guard = TempGuard {
        path: tmp.clone(),
        armed: true,
    };
    let mut writer = BufWriter::new(file);
    write(&mut writer)?;
    let file: File = writer
        .into_inner()
        .map_err(|e| FilmError::io(&tmp, "write temp file", e.into_error()))?;
    file.sync_all()
        .map_err(|e| FilmError::io(&tmp, "fsync temp file", e))?;
    drop(file);
    fs::rename(&tmp, path).map_err(|e| FilmError::io(path, "rename temp file onto", e))?;
    guard.armed = false;
    sync_parent_dir(path);
    Ok(())
}

/// Fsyncs the directory holding `path` so the rename itself is durable (best effort: not
/// every platform lets a directory be opened).
fn sync_parent_dir(path: &Path) {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Maps an I/O error of writing into the output stream of `path` to a [`FilmError`].
pub(crate) fn write_err(path: &Path) -> impl FnOnce(std::io::Error) -> FilmError + '_ {
    move |e| FilmError::io(path, "write", e)
}
