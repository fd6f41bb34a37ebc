//! Atomic writes: failures leave neither a partial target nor a temp file.

use std::io::Write;
use std::path::{Path, PathBuf};

use fumee::film::{FilmError, Image, write_atomic, write_png};

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("film_atomic")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Writes a lot, then fails: enough data that part of it reaches the temp file.
fn failing_writer(w: &mut dyn Write) -> Result<(), FilmError> {
    w.write_all(&vec![b'x'; 100_000])
        .map_err(|e| FilmError::io("t", "write", e))?;
    Err(FilmError::Invalid("writer failed midway".into()))
}

#[test]
fn failing_writer_leaves_no_target_and_no_temp() {
    let dir = scratch("no_target");
    let target = dir.join("out.bin");
    let err = write_atomic(&target, failing_writer).unwrap_err();
    assert!(err.to_string().contains("midway"), "{err}");
    assert!(!target.exists());
    assert!(entries(&dir).is_empty(), "left behind: {:?}", entries(&dir));
}

#[test]
fn failing_writer_leaves_existing_target_untouched() {
    let dir = scratch("existing");
    let target = dir.join("out.bin");
    write_atomic(&target, |w: &mut dyn Write| {
        w.write_all(b"old content")
            .map_err(|e| FilmError::io("t", "write", e))
    })
    .unwrap();
    assert!(write_atomic(&target, failing_writer).is_err());
    assert_eq!(std::fs::read(&target).unwrap(), b"old content");
    assert_eq!(entries(&dir), vec!["out.bin"]);
}

#[test]
fn panicking_writer_leaves_no_temp() {
    let dir = scratch("panic");
    let target = dir.join("out.bin");
    let result = std::panic::catch_unwind(|| {
        let _ = write_atomic(&target, |w: &mut dyn Write| {
            w.write_all(b"some").unwrap();
            panic!("writer panicked");
        });
    });
    assert!(result.is_err());
    assert!(entries(&dir).is_empty(), "left behind: {:?}", entries(&dir));
}

#[test]
fn successful_write_replaces_target_and_cleans_up() {
    let dir = scratch("success");
    let target = dir.join("pic.png");
    std::fs::write(&target, b"stale").unwrap();
    write_png(&target, &Image::filled(4, 3, [0.5; 3]), 0.0).unwrap();
    let bytes = std::fs::read(&target).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    assert_eq!(entries(&dir), vec!["pic.png"]);
}
