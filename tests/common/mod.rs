//! Helpers shared by the integration tests: paths, the fumee binary, scratch folders.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `volumes/` of the repository.
pub fn volumes() -> PathBuf {
    repo().join("volumes")
}

/// The project's `shared/` folder (beside the clone, as CI lays it out), if present.
/// CI's `.ci/run` fails when it is missing, so tests that use it do run there.
pub fn shared() -> Option<PathBuf> {
    let p = repo().join("..").join("shared");
    if p.join("data").is_dir() {
        Some(p)
    } else {
        eprintln!("note: ../shared/data is missing; skipping the tests that read it");
        None
    }
}

/// Runs the fumee binary with arguments.
pub fn fumee(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fumee"))
        .args(args)
        .output()
        .expect("the fumee binary runs")
}

/// Runs fumee in a working directory.
pub fn fumee_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fumee"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the fumee binary runs")
}

/// Standard error of a run as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Standard output of a run as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}
