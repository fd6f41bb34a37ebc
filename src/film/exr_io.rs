//! OpenEXR output and input (float32 RGB main layer + AOV layers + string metadata).
//!
//! File layout written by [`write_exr`]: a single-part scan-line file, ZIP16 compressed
//! (lossless), all channels float32. The main layer is the un-prefixed channels `R`, `G`,
//! `B`; every AOV `name` with channels `c1, c2, ...` is stored as channels `name.c1`,
//! `name.c2`, ... — the OpenEXR multi-layer naming convention ("layer.channel") that
//! Blender, Nuke and OpenImageIO understand.

use std::collections::BTreeMap;
use std::io::{Cursor, Write};
use std::path::Path;

use exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Encoding, FlatSamples, Layer, LayerAttributes,
    ReadChannels, ReadLayers, SmallVec, Text, WritableImage,
};

use super::atomic::{write_atomic, write_err};
use super::error::FilmError;
use super::image::{Aov, Image, validate_aov};

/// Standard OpenEXR attribute names that may not be used as metadata keys (except the
/// four text attributes mapped in [`write_exr`]).
const RESERVED: &[&str] = &[
    "tiles",
    "name",
    "type",
    "version",
    "chunkCount",
    "maxSamplesPerPixel",
    "channels",
    "compression",
    "dataWindow",
    "displayWindow",
    "lineOrder",
    "pixelAspectRatio",
    "screenWindowCenter",
    "screenWindowWidth",
    "whiteLuminance",
    "adoptedNeutral",
    "renderingTransform",
    "lookModTransform",
    "xDensity",
    "utcOffset",
    "longitude",
    "latitude",
    "altitude",
    "focus",
    "expTime",
    "aperture",
    "isoSpeed",
    "envmap",
    "keyCode",
    "timeCode",
    "wrapmodes",
    "framesPerSecond",
    "multiView",
    "worldToCamera",
    "worldToNDC",
    "deepImageState",
    "originalDataWindow",
    "dwaCompressionLevel",
    "preview",
    "view",
    "chromaticities",
    "near",
    "far",
    "fieldOfViewHorizontal",
    "fieldOfViewVertical",
];

/// UTF-8 text as EXR text (EXR strings are byte strings; OpenEXR itself stores UTF-8).
fn text(s: &str) -> Text {
    Text::from_slice_unchecked(s.as_bytes())
}

fn string(t: &Text) -> String {
    String::from_utf8_lossy(t.as_slice()).into_owned()
}

/// Writes `image` to `path` as OpenEXR, atomically (see [`write_atomic`]).
///
/// * Main layer: channels `R`, `G`, `B`, float32, the linear values bit-exact.
/// * Each AOV: channels `"{aov.name}.{channel}"`, float32 (e.g. `depth.Z`).
/// * `metadata`: each `(key, value)` becomes a string attribute `key` (e.g. `camera`,
///   `spp`, `seed`, `renderTime`). Keys `owner`, `comments`, `capDate` and `software`
///   fill the standard attributes of those names; other standard attribute names (e.g.
///   `channels`) are refused, as are empty or duplicate keys.
pub fn write_exr(
    path: impl AsRef<Path>,
    image: &Image,
    metadata: &[(String, String)],
) -> Result<(), FilmError> {
    let path = path.as_ref();
    let bytes = encode_exr(path, image, metadata)?;
    write_atomic(path, |out: &mut dyn Write| {
        out.write_all(&bytes).map_err(write_err(path))
    })
}

/// The bytes of the OpenEXR file [`write_exr`] writes; `path` only names the file in
/// errors.
pub fn encode_exr(
    path: &Path,
    image: &Image,
    metadata: &[(String, String)],
) -> Result<Vec<u8>, FilmError> {
    let invalid = |m: String| FilmError::Invalid(format!("{}: {m}", path.display()));
    let (w, h) = image.size();
    if w == 0 || h == 0 {
        return Err(invalid(format!("cannot write an empty {w}x{h} image")));
    }
    if image.pixels.len() != w * h {
        return Err(invalid(format!(
            "image of {w}x{h} has {} pixels",
            image.pixels.len()
        )));
    }

    let mut channels: Vec<AnyChannel<FlatSamples>> = Vec::new();
    for (c, name) in ["R", "G", "B"].iter().enumerate() {
        let samples = image.pixels.iter().map(|p| p[c]).collect();
        channels.push(AnyChannel::new(text(name), FlatSamples::F32(samples)));
    }
    let mut seen = std::collections::HashSet::new();
    for aov in &image.aovs {
        validate_aov(aov, w, h).map_err(|e| invalid(e.to_string()))?;
        if !seen.insert(aov.name.as_str()) {
            return Err(invalid(format!("AOV {:?} appears twice", aov.name)));
        }
        for (c, ch) in aov.channels.iter().enumerate() {
            let name = format!("{}.{ch}", aov.name);
            channels.push(AnyChannel::new(
                text(&name),
                FlatSamples::F32(aov.channel(c)),
            ));
        }
    }

    let mut attributes = LayerAttributes::default();
    let mut keys = std::collections::HashSet::new();
    for (key, value) in metadata {
        if key.is_empty() || !keys.insert(key.as_str()) {
            return Err(invalid(format!(
                "metadata key {key:?} is empty or repeated"
            )));
        }
        if RESERVED.contains(&key.as_str()) {
            return Err(invalid(format!(
                "metadata key {key:?} is a standard EXR attribute name"
            )));
        }
        let v = Some(text(value));
        match key.as_str() {
            "owner" => attributes.owner = v,
            "comments" => attributes.comments = v,
            "capDate" => attributes.capture_date = v,
            "software" => attributes.software_name = v,
            _ => {
                attributes
                    .other
                    .insert(text(key), AttributeValue::Text(text(value)));
            }
        }
    }

    let layer = Layer::new(
        (w, h),
        attributes,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    let exr_image = exr::prelude::Image::from_layer(layer);
    let mut buffer = Cursor::new(Vec::new());
    exr_image
        .write()
        .to_buffered(&mut buffer)
        .map_err(|source| FilmError::Exr {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(buffer.into_inner())
}

/// One channel found in a file: its full name split at the last '.', and its samples.
struct Found<'a> {
    prefix: String,
    suffix: String,
    samples: &'a FlatSamples,
}

/// Rank for ordering an AOV's channels canonically (R,G,B,A / X,Y,Z,W / U,V); unknown
/// names keep the file's (alphabetical) order after the known ones.
fn channel_rank(name: &str) -> usize {
    match name {
        "R" => 0,
        "G" => 1,
        "B" => 2,
        "A" => 3,
        "X" => 10,
        "Y" => 11,
        "Z" => 12,
        "W" => 13,
        "U" => 20,
        "V" => 21,
        _ => 100,
    }
}

/// Reads an OpenEXR file (as written by [`write_exr`], Blender, or most other tools).
///
/// Channel names are split at their last '.' into a layer prefix and a channel name
/// (`"ViewLayer.Combined.R"` → `"ViewLayer.Combined"` + `"R"`; in a multi-part file a part
/// name is prepended as another prefix). The main RGB layer is, in that order of
/// preference: the un-prefixed `R`, `G`, `B`; a layer whose last prefix component is
/// `Combined` (Blender's render pass); the first layer having `R`, `G` and `B`. Its `A`
/// is ignored. All other layers of the same size become AOVs named by their prefix (an
/// un-prefixed extra channel such as a lone `Z` becomes an AOV of that name), with
/// channels ordered R,G,B,A / X,Y,Z,W / U,V first. Any pixel type (f16, f32, u32) is
/// converted to f32. Only the largest mip/rip level is read; deep data and sub-sampled
/// channels are refused. The data window's size is used and its offset ignored.
pub fn read_exr(path: impl AsRef<Path>) -> Result<Image, FilmError> {
    let path = path.as_ref();
    let file = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(path)
        .map_err(|source| FilmError::Exr {
            path: path.to_path_buf(),
            source,
        })?;

    // (part index, size, channels) per part.
    let mut parts = Vec::new();
    for layer in &file.layer_data {
        let size = (layer.size.0, layer.size.1);
        let part_name = layer.attributes.layer_name.as_ref().map(string);
        let mut found = Vec::new();
        for ch in &layer.channel_data.list {
            let name = string(&ch.name);
            if ch.sampling.0 != 1 || ch.sampling.1 != 1 {
                return Err(FilmError::format(
                    path,
                    format!("channel {name:?} is sub-sampled, which is not supported"),
                ));
            }
            if ch.sample_data.len() != size.0 * size.1 {
                return Err(FilmError::format(
                    path,
                    format!("channel {name:?} has a wrong number of samples"),
                ));
            }
            let full = match &part_name {
                Some(p) if !p.is_empty() && !name.starts_with(&format!("{p}.")) => {
                    format!("{p}.{name}")
                }
                _ => name,
            };
            let (prefix, suffix) = match full.rsplit_once('.') {
                Some((p, s)) => (p.to_string(), s.to_string()),
                None => (String::new(), full),
            };
            found.push(Found {
                prefix,
                suffix,
                samples: &ch.sample_data,
            });
        }
        parts.push((size, found));
    }

    let has_rgb = |chs: &[Found], prefix: &str| {
        ["R", "G", "B"]
            .iter()
            .all(|c| chs.iter().any(|f| f.prefix == prefix && f.suffix == *c))
    };
    // Candidate (part, prefix) in preference order.
    let mut main: Option<(usize, String)> = None;
    'pref: for pass in 0..3 {
        for (pi, (_, chs)) in parts.iter().enumerate() {
            for f in chs {
                let ok = match pass {
                    0 => f.prefix.is_empty(),
                    1 => f.prefix.rsplit('.').next() == Some("Combined"),
                    _ => true,
                };
                if ok && has_rgb(chs, &f.prefix) {
                    main = Some((pi, f.prefix.clone()));
                    break 'pref;
                }
            }
        }
    }
    let Some((main_part, main_prefix)) = main else {
        let names: Vec<String> = parts
            .iter()
            .flat_map(|(_, chs)| chs.iter())
            .map(|f| {
                if f.prefix.is_empty() {
                    f.suffix.clone()
                } else {
                    format!("{}.{}", f.prefix, f.suffix)
                }
            })
            .collect();
        return Err(FilmError::format(
            path,
            format!(
                "no layer with R, G and B channels (channels: {})",
                names.join(", ")
            ),
        ));
    };

    let ((w, h), chs) = &parts[main_part];
    let (w, h) = (*w, *h);
    let get = |c: &str| {
        chs.iter()
            .find(|f| f.prefix == main_prefix && f.suffix == c)
            .map(|f| f.samples.values_as_f32().collect::<Vec<f32>>())
            .unwrap_or_default()
    };
    let (r, g, b) = (get("R"), get("G"), get("B"));
    let pixels = (0..w * h).map(|i| [r[i], g[i], b[i]]).collect();
    let mut image =
        Image::from_pixels(w, h, pixels).map_err(|e| FilmError::format(path, e.to_string()))?;

    // Group the remaining channels into AOVs (BTreeMap keeps a deterministic order).
    let mut groups: BTreeMap<String, Vec<&Found>> = BTreeMap::new();
    for ((size, chs), pi) in parts.iter().zip(0..) {
        if *size != (w, h) {
            continue;
        }
        for f in chs {
            let is_main = pi == main_part && f.prefix == main_prefix;
            if is_main && ["R", "G", "B", "A"].contains(&f.suffix.as_str()) {
                continue;
            }
            if is_main && !main_prefix.is_empty() {
                continue;
            }
            let name = if f.prefix.is_empty() {
                f.suffix.clone()
            } else {
                f.prefix.clone()
            };
            groups.entry(name).or_default().push(f);
        }
    }
    for (name, mut chs) in groups {
        chs.sort_by_key(|f| channel_rank(&f.suffix));
        let columns: Vec<Vec<f32>> = chs
            .iter()
            .map(|f| f.samples.values_as_f32().collect())
            .collect();
        let n = columns.len();
        let mut data = vec![0.0f32; w * h * n];
        for (c, col) in columns.iter().enumerate() {
            for (i, v) in col.iter().enumerate() {
                data[i * n + c] = *v;
            }
        }
        let aov = Aov {
            name,
            channels: chs.iter().map(|f| f.suffix.clone()).collect(),
            data,
        };
        if image.aov(&aov.name).is_none() {
            image.aovs.push(aov);
        }
    }
    Ok(image)
}

/// Reads the string attributes of an OpenEXR file's headers: every text-valued custom
/// attribute plus the standard `owner`, `comments`, `capDate` and `software` when set.
/// Returned sorted by key; a key present in several parts is listed once (first part).
pub fn read_exr_metadata(path: impl AsRef<Path>) -> Result<Vec<(String, String)>, FilmError> {
    let path = path.as_ref();
    let meta =
        exr::meta::MetaData::read_from_file(path, false).map_err(|source| FilmError::Exr {
            path: path.to_path_buf(),
            source,
        })?;
    let mut out: BTreeMap<String, String> = BTreeMap::new();
    for header in meta.headers.iter() {
        let own = &header.own_attributes;
        let standard = [
            ("owner", &own.owner),
            ("comments", &own.comments),
            ("capDate", &own.capture_date),
            ("software", &own.software_name),
        ];
        for (key, value) in standard {
            if let Some(v) = value {
                out.entry(key.to_string()).or_insert_with(|| string(v));
            }
        }
        for (key, value) in own
            .other
            .iter()
            .chain(header.shared_attributes.other.iter())
        {
            if let AttributeValue::Text(v) = value {
                out.entry(string(key)).or_insert_with(|| string(v));
            }
        }
    }
    Ok(out.into_iter().collect())
}
