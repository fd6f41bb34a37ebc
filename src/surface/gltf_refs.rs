//! The external files a glTF file references (buffers and images by relative URI), so
//! that a run can refuse to write an output over any file it reads.

use std::path::{Path, PathBuf};

/// The files `path` (a `.gltf` or `.glb`) references through `buffers[].uri` and
/// `images[].uri`, resolved against its folder; `data:` URIs and URIs with a scheme
/// (`http:` ...) are not files and are left out, `%XX` escapes are decoded. A file that
/// cannot be read or parsed references nothing here (loading it reports the error).
pub fn referenced_files(path: &Path) -> Vec<PathBuf> {
    let Ok(bytes) = std::fs::read(path) else {
        return Vec::new();
    };
    let Some(json) = json_chunk(&bytes) else {
        return Vec::new();
    };
    let Ok(root) = serde_json::from_slice::<serde_json::Value>(json) else {
        return Vec::new();
    };
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut files = Vec::new();
    for list in ["buffers", "images"] {
        let Some(items) = root.get(list).and_then(|v| v.as_array()) else {
            continue;
        };
        for uri in items
            .iter()
            .filter_map(|item| item.get("uri").and_then(|u| u.as_str()))
        {
            if has_scheme(uri) {
                continue;
            }
            files.push(folder.join(percent_decode(uri)));
        }
    }
    files
}

/// The JSON of a glTF file: the whole file for `.gltf`, the first chunk (type `JSON`) of a
/// binary `.glb` (12-byte header `glTF`, version, length; then chunk length, type, data).
fn json_chunk(bytes: &[u8]) -> Option<&[u8]> {
    if !bytes.starts_with(b"glTF") {
        return Some(bytes);
    }
    let word = |at: usize| -> Option<usize> {
        let b = bytes.get(at..at + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let length = word(12)?;
    if bytes.get(16..20)? != b"JSON" {
        return None;
    }
    bytes.get(20..20usize.checked_add(length)?)
}

/// Whether a URI starts with a scheme (`data:`, `http:`, `file:` ...), RFC 3986:
/// a letter, then letters, digits, `+`, `-` or `.`, then `:`. A Windows drive letter
/// (`C:`) does not count.
fn has_scheme(uri: &str) -> bool {
    let Some((scheme, _)) = uri.split_once(':') else {
        return false;
    };
    scheme.len() > 1
        && scheme.starts_with(|c: char| c.is_ascii_alphabetic())
        && scheme
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'))
}

/// Decodes `%XX` escapes of a URI path (an invalid escape is kept as written).
fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%'
            && let Some(hex) = uri.get(i + 1..i + 3)
            && let Ok(v) = u8::from_str_radix(hex, 16)
        {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemes_and_escapes() {
        assert!(has_scheme("data:application/octet-stream;base64,AAAA"));
        assert!(has_scheme("https://example.com/a.bin"));
        assert!(!has_scheme("C:/models/a.bin"));
        assert!(!has_scheme("textures/wall.png"));
        assert_eq!(percent_decode("my%20wall.png"), "my wall.png");
        assert_eq!(percent_decode("100%zz"), "100%zz");
    }
}
