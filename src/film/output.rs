//! A run's output files: checked before any work, written all or none.
//!
//! * [`check_outputs`] — before rendering, every output must be a path fumee may write:
//!   a file name in an existing, writable folder, not a directory, not a FIFO, device or
//!   socket, not the same file as any input of the run (same canonical path, or same
//!   device and inode: a hard link), and not the same file as another output.
//! * [`OutputBatch`] — the encoded files of one run; [`OutputBatch::commit`] writes every
//!   one to a temp file beside its target and fsyncs it, and only when all are written
//!   renames them into place. A failure before the renames leaves no output at all.

use std::fs;
use std::io::Write;
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Component, Path, PathBuf};

use super::atomic::{Staged, stage_file};
use super::error::FilmError;

/// What a path resolves to: its canonical form (the target's canonical folder joined with
/// its name when the file does not exist yet) and, when it exists, its device and inode.
#[derive(Clone, Debug)]
struct Identity {
    canonical: PathBuf,
    inode: Option<(u64, u64)>,
}

impl Identity {
    /// Whether two paths name the same file: the same canonical path, or the same
    /// (device, inode) pair.
    fn same_file(&self, other: &Identity) -> bool {
        self.canonical == other.canonical
            || matches!((self.inode, other.inode), (Some(a), Some(b)) if a == b)
    }
}

/// The identity of an existing or future file `path`, or `None` when its folder cannot be
/// resolved (then no file of the run can be it either).
fn identity(path: &Path) -> Option<Identity> {
    if let Ok(canonical) = fs::canonicalize(path) {
        let inode = fs::metadata(&canonical).ok().map(|m| (m.dev(), m.ino()));
        return Some(Identity { canonical, inode });
    }
    let name = path.file_name()?;
    let parent = folder_of(path);
    let canonical = fs::canonicalize(parent).ok()?.join(name);
    Some(Identity {
        canonical,
        inode: None,
    })
}

/// The folder a file path lives in (`.` for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// A word for a file that is neither a regular file nor a directory.
fn special_kind(t: &fs::FileType) -> &'static str {
    if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Checks that `target` is a path an output may be written to: it names a file (not
/// empty, no trailing `/`, not `.` or `..`), is not an existing directory or special file,
/// and its folder exists, is a folder and accepts a new file (tested by creating and
/// removing a probe file there). `key` names where the path came from (e.g. `-o`).
pub fn check_output_location(key: &str, target: &Path) -> Result<(), FilmError> {
    let bad =
        |message: String| FilmError::Invalid(format!("{key} {}: {message}", target.display()));
    let text = target.as_os_str().to_string_lossy();
    if text.is_empty() {
        return Err(FilmError::Invalid(format!(
            "{key} is empty: give a file path such as render.exr"
        )));
    }
    if text.ends_with('/')
        || matches!(
            target.components().next_back(),
            Some(Component::CurDir | Component::ParentDir | Component::RootDir)
        )
    {
        return Err(bad("names a folder, not a file".into()));
    }
    match fs::metadata(target) {
        Ok(m) if m.is_dir() => return Err(bad("is a directory".into())),
        Ok(m) if !m.is_file() => {
            return Err(bad(format!(
                "is {}: fumee writes only regular files (or new paths)",
                special_kind(&m.file_type())
            )));
        }
        Ok(_) => {}
        Err(e) if e.raw_os_error() == Some(40) => {
            return Err(bad("is a symlink loop".into()));
        }
        Err(e)
            if matches!(
                e.kind(),
                std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
            ) => {}
        Err(e) => return Err(bad(format!("cannot be inspected: {e}"))),
    }
    let folder = folder_of(target);
    match fs::metadata(folder) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(bad(format!("{} is not a folder", folder.display()))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(bad(format!(
                "the folder {} does not exist (create it first)",
                folder.display()
            )));
        }
        Err(e) => return Err(bad(format!("folder {}: {e}", folder.display()))),
    }
    let probe = super::atomic::temp_path_for(target)?;
    match fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(f) => {
            drop(f);
            let _ = fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(bad(format!(
            "cannot create a file in {}: {e}",
            folder.display()
        ))),
    }
}

/// Checks every output of a run before any work: each passes [`check_output_location`],
/// none is the same file as any of `inputs` (every file the run reads), and no two outputs
/// are the same file. `outputs` pairs each path with the key it came from (e.g. `-o`,
/// `render.output`, `--diff`). The error names both files.
pub fn check_outputs(outputs: &[(String, PathBuf)], inputs: &[PathBuf]) -> Result<(), FilmError> {
    let input_ids: Vec<(&PathBuf, Identity)> = inputs
        .iter()
        .filter_map(|p| identity(p).map(|id| (p, id)))
        .collect();
    let mut seen: Vec<(&PathBuf, Identity)> = Vec::new();
    for (key, target) in outputs {
        check_output_location(key, target)?;
        let Some(id) = identity(target) else {
            continue;
        };
        if let Some((input, _)) = input_ids.iter().find(|(_, i)| i.same_file(&id)) {
            return Err(FilmError::Invalid(format!(
                "{key} {} is the same file as {}, which this run reads: refusing to overwrite an input; choose another output path",
                target.display(),
                input.display()
            )));
        }
        if let Some((other, _)) = seen.iter().find(|(_, i)| i.same_file(&id)) {
            return Err(FilmError::Invalid(format!(
                "{key} {} and {} are the same file: two outputs of this run would overwrite each other",
                target.display(),
                other.display()
            )));
        }
        seen.push((target, id));
    }
    Ok(())
}

/// The encoded files of one run, written all or none by [`OutputBatch::commit`].
#[derive(Default)]
pub struct OutputBatch {
    files: Vec<(PathBuf, Vec<u8>)>,
}

impl OutputBatch {
    /// An empty batch.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the file `path` with content `bytes`.
    pub fn add(&mut self, path: impl Into<PathBuf>, bytes: Vec<u8>) {
        self.files.push((path.into(), bytes));
    }

    /// The paths in the batch, in the order added.
    pub fn paths(&self) -> Vec<PathBuf> {
        self.files.iter().map(|(p, _)| p.clone()).collect()
    }

    /// Writes every file to a temp file beside its target (fsynced), then renames them all
    /// into place, in the order added. If writing any temp file fails, every temp file is
    /// removed and no target is touched. Returns the written paths.
    pub fn commit(self) -> Result<Vec<PathBuf>, FilmError> {
        let mut staged: Vec<Staged> = Vec::with_capacity(self.files.len());
        for (path, bytes) in &self.files {
            staged.push(stage_file(path, |out: &mut dyn Write| {
                out.write_all(bytes)
                    .map_err(|e| FilmError::io(path, "write", e))
            })?);
        }
        let mut written = Vec::with_capacity(staged.len());
        for s in staged {
            written.push(s.commit()?);
        }
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_that_cannot_write_every_file_writes_none() {
        let dir = tempfile::tempdir().unwrap();
        let first = dir.path().join("first.png");
        let mut batch = OutputBatch::new();
        batch.add(&first, b"one".to_vec());
        batch.add(dir.path().join("missing/second.png"), b"two".to_vec());
        assert!(batch.commit().is_err());
        let left: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert!(left.is_empty(), "no target and no temp file: {left:?}");
    }

    #[test]
    fn a_batch_writes_every_file() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.bin"), dir.path().join("b.bin"));
        let mut batch = OutputBatch::new();
        batch.add(&a, b"alpha".to_vec());
        batch.add(&b, b"beta".to_vec());
        assert_eq!(batch.commit().unwrap(), vec![a.clone(), b.clone()]);
        assert_eq!(fs::read(&a).unwrap(), b"alpha");
        assert_eq!(fs::read(&b).unwrap(), b"beta");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn same_file_through_dot_segments_and_symlinks() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.vdb");
        fs::write(&input, b"data").unwrap();
        std::os::unix::fs::symlink(&input, dir.path().join("alias.exr")).unwrap();
        for out in [
            dir.path().join("sub/../in.vdb"),
            dir.path().join("./alias.exr"),
        ] {
            fs::create_dir_all(dir.path().join("sub")).unwrap();
            let err = check_outputs(&[("-o".into(), out.clone())], std::slice::from_ref(&input))
                .unwrap_err()
                .to_string();
            assert!(err.contains("this run reads"), "{}: {err}", out.display());
        }
        let fresh = dir.path().join("new.exr");
        check_outputs(&[("-o".into(), fresh.clone())], &[input]).unwrap();
        assert!(!fresh.exists(), "checking writes nothing");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 3);
    }
}
