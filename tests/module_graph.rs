//! The source's import graph has no circle: between top-level modules (`scene`, `cache`,
//! `integrator`, ...) and between the files of `src/`.
//!
//! An edge `a → b` is a path `crate::…` or `super::…` in file a (outside comments, `mod`
//! declarations and `pub use` re-exports) that resolves to file b: the longest prefix of
//! the path that names a module file (`x.rs` or `x/mod.rs`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Module path of a file under `src/` (`src/cache/fill.rs` → `["cache", "fill"]`).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|c| c.to_string_lossy().into_owned())
        .collect();
    if parts
        .last()
        .is_some_and(|l| l == "mod" || l == "lib" || l == "main")
    {
        parts.pop();
    }
    parts
}

/// Every `crate::a::b` / `super::a` path in a line, as segments (braces and globs cut).
fn paths_in(line: &str) -> Vec<(bool, Vec<String>)> {
    let mut out = Vec::new();
    for (root, is_super) in [("crate::", false), ("super::", true)] {
        let mut rest = line;
        while let Some(i) = rest.find(root) {
            let before = rest[..i].chars().last();
            rest = &rest[i + root.len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let segs: Vec<String> = rest
                .split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                .next()
                .unwrap_or("")
                .split("::")
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect();
            out.push((is_super, segs));
        }
    }
    out
}

fn find_cycle(edges: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in edges.get(n).into_iter().flatten() {
            match state.get(m.as_str()) {
                Some(1) => {
                    let i = stack.iter().position(|s| s == m).unwrap();
                    return Some(stack[i..].to_vec());
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in edges.keys() {
        if !state.contains_key(n.as_str())
            && let Some(c) = visit(n, edges, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_import_circle_between_modules_or_files() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let modules: BTreeMap<Vec<String>, String> = files
        .iter()
        .map(|f| {
            (
                module_of(&src, f),
                f.strip_prefix(&src).unwrap().display().to_string(),
            )
        })
        .collect();
    let mut file_edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut module_edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let me = module_of(&src, f);
        let name = &modules[&me];
        let text = std::fs::read_to_string(f).unwrap();
        for line in text.lines() {
            let t = line.trim_start();
            if t.starts_with("//") || t.starts_with("pub use") || t.starts_with("mod ") {
                continue;
            }
            if t.starts_with("pub mod") || t.starts_with("pub(crate) mod") {
                continue;
            }
            for (is_super, segs) in paths_in(t) {
                let mut target: Vec<String> = if is_super {
                    // `super` of a mod.rs is its parent module's parent.
                    let mut m = me.clone();
                    m.pop();
                    m
                } else {
                    Vec::new()
                };
                target.extend(segs);
                let resolved = (0..=target.len())
                    .rev()
                    .find_map(|k| modules.get(&target[..k]).filter(|_| k > 0).cloned());
                let Some(to) = resolved else { continue };
                if &to != name {
                    file_edges
                        .entry(name.clone())
                        .or_default()
                        .insert(to.clone());
                }
                let (a, b) = (me.first().cloned(), target.first().cloned());
                if let (Some(a), Some(b)) = (a, b)
                    && a != b
                    && modules.contains_key(&vec![b.clone()])
                {
                    module_edges.entry(a).or_default().insert(b);
                }
            }
        }
    }
    assert!(
        module_edges.values().map(BTreeSet::len).sum::<usize>() > 20,
        "the graph was not read: {module_edges:?}"
    );
    if let Some(c) = find_cycle(&module_edges) {
        panic!("import circle between modules: {}", c.join(" → "));
    }
    if let Some(c) = find_cycle(&file_edges) {
        panic!("import circle between files: {}", c.join(" → "));
    }
}

/// The check finds a circle when there is one.
#[test]
fn a_circle_is_found() {
    let mut e: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    e.entry("a".into()).or_default().insert("b".into());
    e.entry("b".into()).or_default().insert("c".into());
    assert_eq!(find_cycle(&e), None);
    e.entry("c".into()).or_default().insert("a".into());
    assert_eq!(
        find_cycle(&e),
        Some(vec!["a".to_string(), "b".to_string(), "c".to_string()])
    );
}
