//! File-name patterns of a numbered series: `fluid_data_####.vdb` (one `#` per digit,
//! zero-padded), `fluid_data_%04d.vdb` / `%d` (printf style), or a glob
//! (`fluid_data_*.vdb`, `*` and `?` in the file name only), whose number is the
//! last run of digits of each matching file name.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why a pattern cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PatternError {
    #[error("pattern '{pattern}': {message}")]
    Bad { pattern: String, message: String },
    #[error("pattern '{pattern}': cannot list the folder {dir}: {message}")]
    List {
        pattern: String,
        dir: String,
        message: String,
    },
}

/// A parsed pattern.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Pattern {
    /// `prefix` + the number zero-padded to `width` digits + `suffix` (width 0: no padding).
    Numbered {
        dir: PathBuf,
        prefix: String,
        suffix: String,
        width: usize,
    },
    /// A glob on the file name (`*`, `?`), in folder `dir`.
    Glob { dir: PathBuf, name: String },
    /// No placeholder: one fixed file.
    Literal(PathBuf),
}

fn bad(pattern: &str, message: impl Into<String>) -> PatternError {
    PatternError::Bad {
        pattern: pattern.to_string(),
        message: message.into(),
    }
}

/// Simple glob match of a file name: `*` any run of characters, `?` one character.
pub fn glob_match(glob: &str, name: &str) -> bool {
    let g: Vec<char> = glob.chars().collect();
    let n: Vec<char> = name.chars().collect();
    let (mut gi, mut ni) = (0usize, 0usize);
    let (mut star, mut mark) = (None, 0usize);
    while ni < n.len() {
        if gi < g.len() && (g[gi] == '?' || g[gi] == n[ni]) {
            gi += 1;
            ni += 1;
        } else if gi < g.len() && g[gi] == '*' {
            star = Some(gi);
            mark = ni;
            gi += 1;
        } else if let Some(s) = star {
            gi = s + 1;
            mark += 1;
            ni = mark;
        } else {
            return false;
        }
    }
    while gi < g.len() && g[gi] == '*' {
        gi += 1;
    }
    gi == g.len()
}

/// The number of a file name: its last run of ASCII digits.
pub fn last_number(name: &str) -> Option<i64> {
    let b = name.as_bytes();
    let end = b.iter().rposition(u8::is_ascii_digit)? + 1;
    let start = b[..end]
        .iter()
        .rposition(|c| !c.is_ascii_digit())
        .map_or(0, |p| p + 1);
    name[start..end].parse().ok()
}

impl Pattern {
    /// Parses a pattern. The folder part must be literal; the file name may hold one
    /// `#…#` run, one `%d`/`%0Nd`, or glob characters `*`/`?` (not mixed).
    pub fn parse(text: &str) -> Result<Pattern, PatternError> {
        let path = Path::new(text);
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or_else(|| bad(text, "has no file name"))?
            .to_string();
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        if let Some(parent) = path.parent().and_then(|p| p.to_str())
            && parent.contains(['#', '%', '*', '?', '['])
        {
            return Err(bad(
                text,
                "placeholders and glob characters are only allowed in the file name, not in folders",
            ));
        }
        if name.contains('[') {
            return Err(bad(text, "'[' glob classes are not supported; use * or ?"));
        }
        let hashes = name.matches('#').count();
        let percents = name.matches('%').count();
        let globby = name.contains(['*', '?']);
        let kinds = (hashes > 0) as u8 + (percents > 0) as u8 + globby as u8;
        if kinds > 1 {
            return Err(bad(
                text,
                "mixes placeholder kinds: use one of ####, %04d, or a glob",
            ));
        }
        if hashes > 0 {
            let start = name.find('#').expect("has #");
            let run = name[start..].chars().take_while(|&c| c == '#').count();
            if run != hashes {
                return Err(bad(text, "has more than one run of '#'"));
            }
            if run > 18 {
                return Err(bad(text, "more than 18 '#' digits"));
            }
            return Ok(Pattern::Numbered {
                dir,
                prefix: name[..start].to_string(),
                suffix: name[start + run..].to_string(),
                width: run,
            });
        }
        if percents > 0 {
            if percents > 1 {
                return Err(bad(text, "has more than one '%' placeholder"));
            }
            let start = name.find('%').expect("has %");
            let rest = &name[start + 1..];
            let spec_len = rest
                .find('d')
                .ok_or_else(|| bad(text, "a '%' placeholder must look like %d or %04d"))?;
            let spec = &rest[..spec_len];
            let width = if spec.is_empty() {
                0
            } else if spec.starts_with('0') && spec.len() >= 2 && spec.len() <= 3 {
                spec[1..]
                    .parse::<usize>()
                    .map_err(|_| bad(text, "a '%' placeholder must look like %d or %04d"))?
            } else {
                return Err(bad(text, "a '%' placeholder must look like %d or %04d"));
            };
            if width > 18 {
                return Err(bad(text, "a width above 18 digits"));
            }
            return Ok(Pattern::Numbered {
                dir,
                prefix: name[..start].to_string(),
                suffix: rest[spec_len + 1..].to_string(),
                width,
            });
        }
        if globby {
            return Ok(Pattern::Glob { dir, name });
        }
        Ok(Pattern::Literal(path.to_path_buf()))
    }

    /// Whether this pattern names a series (not a single fixed file).
    pub fn is_series(&self) -> bool {
        !matches!(self, Pattern::Literal(_))
    }

    /// The path of number `n` for a numbered pattern (the literal path for a literal;
    /// `None` for a glob, whose files are found by [`Pattern::scan`]).
    pub fn path_for(&self, n: i64) -> Option<PathBuf> {
        match self {
            Pattern::Numbered {
                dir,
                prefix,
                suffix,
                width,
            } => {
                if n < 0 {
                    return None;
                }
                Some(dir.join(format!("{prefix}{n:0width$}{suffix}")))
            }
            Pattern::Glob { .. } => None,
            Pattern::Literal(p) => Some(p.clone()),
        }
    }

    /// Whether file name `name` belongs to the series, and its number.
    pub fn number_of(&self, name: &str) -> Option<i64> {
        match self {
            Pattern::Numbered { prefix, suffix, .. } => {
                let mid = name
                    .strip_prefix(prefix.as_str())?
                    .strip_suffix(suffix.as_str())?;
                if mid.is_empty() || !mid.bytes().all(|c| c.is_ascii_digit()) {
                    return None;
                }
                mid.parse().ok()
            }
            Pattern::Glob { name: g, .. } => {
                if glob_match(g, name) {
                    last_number(name)
                } else {
                    None
                }
            }
            Pattern::Literal(_) => None,
        }
    }

    /// The folder the series lives in.
    pub fn dir(&self) -> &Path {
        match self {
            Pattern::Numbered { dir, .. } | Pattern::Glob { dir, .. } => dir,
            Pattern::Literal(p) => p.parent().unwrap_or(Path::new("")),
        }
    }

    /// The existing files of the series, by number (sorted). Two files with one number
    /// (e.g. `f_7.vdb` and `f_007.vdb`, or two glob matches) are refused as ambiguous.
    pub fn scan(&self, display: &str) -> Result<BTreeMap<i64, PathBuf>, PatternError> {
        let mut out = BTreeMap::new();
        if let Pattern::Literal(p) = self {
            if p.is_file() {
                out.insert(0, p.clone());
            }
            return Ok(out);
        }
        let dir = self.dir();
        let listing = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        let entries = std::fs::read_dir(listing).map_err(|e| PatternError::List {
            pattern: display.to_string(),
            dir: listing.display().to_string(),
            message: e.to_string(),
        })?;
        for e in entries.flatten() {
            let name = e.file_name();
            let Some(name) = name.to_str() else { continue };
            if name.starts_with('.') {
                continue;
            }
            if let Some(n) = self.number_of(name) {
                let p = dir.join(name);
                if let Some(prev) = out.insert(n, p.clone()) {
                    return Err(bad(
                        display,
                        format!(
                            "two files have number {n}: {} and {}",
                            prev.display(),
                            p.display()
                        ),
                    ));
                }
            }
        }
        Ok(out)
    }
}
