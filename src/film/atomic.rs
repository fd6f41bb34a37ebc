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

/// A complete temp file waiting to be renamed onto its target ([`Staged::commit`]); the
/// temp file is removed if it is dropped uncommitted.
pub struct Staged {
    target: PathBuf,
    guard: TempGuard,
}

impl Staged {
    /// Renames the temp file onto its target, then fsyncs the folder (best effort).
    /// Returns the target.
    pub fn commit(mut self) -> Result<PathBuf, FilmError> {
        fs::rename(&self.guard.path, &self.target)
            .map_err(|e| FilmError::io(&self.target, "rename temp file onto", e))?;
        self.guard.armed = false;
        sync_parent_dir(&self.target);
        Ok(std::mem::take(&mut self.target))
    }
}

/// Writes the temp file of `path` (see [`temp_path_for`]): `write` fills it through a
/// buffer, then it is flushed and fsynced. Nothing is renamed yet: the returned
/// [`Staged`] commits it. If `write` fails (or panics) or any step fails, the temp file
/// is removed.
pub fn stage_file<F>(path: impl AsRef<Path>, write: F) -> Result<Staged, FilmError>
where
    F: FnOnce(&mut dyn Write) -> Result<(), FilmError>,
{
    let path = path.as_ref();
    let tmp = temp_path_for(path)?;
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| FilmError::io(&tmp, "create temp file", e))?;
    let guard = TempGuard {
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
    Ok(Staged {
        target: path.to_path_buf(),
        guard,
    })
}

/// Writes `path` atomically: [`stage_file`], then [`Staged::commit`]. Readers see either
/// the old file or the complete new one, never a partial file; on any failure an
/// existing `path` is left untouched.
pub fn write_atomic<F>(path: impl AsRef<Path>, write: F) -> Result<(), FilmError>
where
    F: FnOnce(&mut dyn Write) -> Result<(), FilmError>,
{
    stage_file(path, write)?.commit().map(|_| ())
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
