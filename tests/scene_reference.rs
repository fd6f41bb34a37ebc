//! `docs/SCENE.md` against the scene-file parser, both ways: every key a section's serde
//! struct accepts has a row in that section's table, every row names a key the parser
//! accepts, and every default written as a TOML value (in code font) is the value the
//! code uses when the key is absent.
//!
//! A struct's keys come from serde itself: a recording [`Deserializer`] is handed to the
//! struct's `Deserialize` impl, which passes it the list of its field names.

mod common;

use fumee::scene::CacheSettings;
use fumee::scene::file::{CameraKeySpec, LightKeySpec, SequenceSpec, TimeMap};
use fumee::scene::file::{
    CameraSpec, EmissionSpec, EnvironmentSpec, LegibilitySpec, PointSpec, QuadSpec, RenderSpec,
    SceneFile, SpotSpec, SunSpec, SurfaceSpec, TransformSpec, UpAxis, VisibilitySpec, VolumeSpec,
    VoxelCentreSpec,
};
use fumee::scene::{Light, Scene};
use serde::Deserialize;
use serde::de::{self, Deserializer, Visitor};
use serde_json::{Map, Value, json};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

// ---------------------------------------------------------------------------------------
// The keys serde accepts.

/// The error that stops a recording deserialisation as soon as the fields are known.
#[derive(Debug)]
struct Stop;

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("stop")
    }
}

impl std::error::Error for Stop {}

impl de::Error for Stop {
    fn custom<T: std::fmt::Display>(_: T) -> Self {
        Stop
    }
}

/// A deserializer that records the field list `deserialize_struct` is given, then stops.
struct FieldRecorder<'a>(&'a mut Option<&'static [&'static str]>);

impl<'de> Deserializer<'de> for FieldRecorder<'_> {
    type Error = Stop;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Stop> {
        Err(Stop)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        _visitor: V,
    ) -> Result<V::Value, Stop> {
        *self.0 = Some(fields);
        Err(Stop)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
        byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map enum
        identifier ignored_any
    }
}

/// The keys (serialised field names) the derived `Deserialize` of struct `T` accepts.
fn keys_of<T: for<'de> Deserialize<'de>>() -> BTreeSet<String> {
    let mut fields = None;
    let _ = T::deserialize(FieldRecorder(&mut fields));
    fields
        .expect("a struct deserialised through deserialize_struct")
        .iter()
        .map(|f| f.to_string())
        .collect()
}

/// One table of the reference: its heading, the keys the code accepts there, and TOML
/// prefixes that open the table (a key written right after one lands in the table).
struct Section {
    heading: String,
    keys: BTreeSet<String>,
    prefixes: Vec<String>,
}

/// A [`Section`] from its heading, keys and prefixes.
fn section(heading: &str, keys: BTreeSet<String>, prefixes: &[&str]) -> Section {
    Section {
        heading: heading.to_string(),
        keys,
        prefixes: prefixes.iter().map(|p| p.to_string()).collect(),
    }
}

/// Every table the reference must hold, with the code's keys of each.
fn sections() -> Vec<Section> {
    let mut v = vec![
        section("Sections", keys_of::<SceneFile>(), &[""]),
        section("`[camera]`", keys_of::<CameraSpec>(), &["[camera]\n"]),
        section("`[render]`", keys_of::<RenderSpec>(), &["[render]\n"]),
        section("`[cache]`", keys_of::<CacheSettings>(), &["[cache]\n"]),
        section("`[[volume]]`", keys_of::<VolumeSpec>(), &["[[volume]]\n"]),
        section(
            "`[volume.transform]`, `[surface.transform]`",
            keys_of::<TransformSpec>(),
            &[
                "[[volume]]\nfile = \"a.vdb\"\n[volume.transform]\n",
                "[[surface]]\nfile = \"a.glb\"\n[surface.transform]\n",
            ],
        ),
        section(
            "`[volume.emission]`",
            keys_of::<EmissionSpec>(),
            &["[[volume]]\nfile = \"a.vdb\"\n[volume.emission]\n"],
        ),
        section(
            "`[[surface]]`",
            keys_of::<SurfaceSpec>(),
            &["[[surface]]\n"],
        ),
        section("`[[quad]]`", keys_of::<QuadSpec>(), &["[[quad]]\n"]),
        section("`[sequence]`", keys_of::<SequenceSpec>(), &["[sequence]\n"]),
        section(
            "`[visibility]`",
            keys_of::<VisibilitySpec>(),
            &["[visibility]\n"],
        ),
        section(
            "`[legibility]`",
            keys_of::<LegibilitySpec>(),
            &["[legibility]\n"],
        ),
        section(
            "`[[sequence.camera]]`",
            keys_of::<CameraKeySpec>(),
            &["[[sequence.camera]]\n"],
        ),
        section(
            "`[[sequence.light]]`",
            keys_of::<LightKeySpec>(),
            &["[[sequence.light]]\n"],
        ),
    ];
    for (t, keys, prefix) in [
        ("sun", keys_of::<SunSpec>(), "[[light]]\ntype = \"sun\"\n"),
        (
            "point",
            keys_of::<PointSpec>(),
            "[[light]]\ntype = \"point\"\n",
        ),
        (
            "spot",
            keys_of::<SpotSpec>(),
            "[[light]]\ntype = \"spot\"\n",
        ),
        (
            "environment",
            keys_of::<EnvironmentSpec>(),
            "[[light]]\ntype = \"environment\"\n",
        ),
    ] {
        let mut keys = keys;
        keys.insert("type".into()); // the variant's tag is a key of the table too
        let heading = format!("`[[light]]` `type = \"{t}\"`");
        v.push(section(&heading, keys, &[prefix]));
    }
    v
}

// ---------------------------------------------------------------------------------------
// The reference.

/// One row of a table: the key, its default cell, and the line it is on.
#[derive(Debug)]
struct Row {
    key: String,
    default: String,
    line: usize,
}

/// `docs/SCENE.md`'s tables by their `## ` heading, rows in order.
fn reference() -> BTreeMap<String, Vec<Row>> {
    let path = common::repo().join("docs/SCENE.md");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    parse_reference(&text)
}

/// The tables of a reference text by heading: each row `| key | default | unit |
/// meaning |` whose key cell is one code span.
fn parse_reference(text: &str) -> BTreeMap<String, Vec<Row>> {
    let mut tables: BTreeMap<String, Vec<Row>> = BTreeMap::new();
    let mut heading: Option<String> = None;
    for (n, line) in text.lines().enumerate() {
        if let Some(h) = line.strip_prefix("## ") {
            let h = h.trim().to_string();
            assert!(
                !tables.contains_key(&h),
                "docs/SCENE.md:{}: heading '{h}' appears twice",
                n + 1
            );
            tables.insert(h.clone(), Vec::new());
            heading = Some(h);
            continue;
        }
        if !line.starts_with('|') || line.starts_with("| key ") || line.starts_with("|---") {
            continue;
        }
        let cells: Vec<&str> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(str::trim)
            .collect();
        assert_eq!(
            cells.len(),
            4,
            "docs/SCENE.md:{}: a row has four cells (key, default, unit, meaning): {line}",
            n + 1
        );
        let key = cells[0];
        assert!(
            key.len() > 2
                && key.starts_with('`')
                && key.ends_with('`')
                && key.matches('`').count() == 2,
            "docs/SCENE.md:{}: the key cell is one key in code font: {line}",
            n + 1
        );
        let h = heading.as_ref().unwrap_or_else(|| {
            panic!("docs/SCENE.md:{}: a table row before any ## heading", n + 1)
        });
        tables.get_mut(h).unwrap().push(Row {
            key: key.trim_matches('`').to_string(),
            default: cells[1].to_string(),
            line: n + 1,
        });
    }
    tables
}

/// The default cell's TOML value when the cell is a single code span (`` `64` ``), which
/// must then parse as TOML; `None` for a default in words.
fn literal_default(row: &Row) -> Option<toml::Value> {
    let d = &row.default;
    if !(d.len() > 2 && d.starts_with('`') && d.ends_with('`') && d.matches('`').count() == 2) {
        return None;
    }
    let text = format!("v = {}", d.trim_matches('`'));
    let mut table: toml::Table = toml::from_str(&text).unwrap_or_else(|e| {
        panic!(
            "docs/SCENE.md:{}: the default of {} in code font is not a TOML value: {e}",
            row.line, row.key
        )
    });
    table.remove("v")
}

// ---------------------------------------------------------------------------------------
// Keys, both ways.

#[test]
fn every_table_of_the_code_is_in_the_reference_and_no_other() {
    let doc: BTreeSet<String> = reference().into_keys().collect();
    let code: BTreeSet<String> = sections().into_iter().map(|s| s.heading).collect();
    let missing: Vec<_> = code.difference(&doc).collect();
    let extra: Vec<_> = doc.difference(&code).collect();
    assert!(
        missing.is_empty() && extra.is_empty(),
        "docs/SCENE.md: tables missing: {missing:?}; tables the code has no section for: {extra:?}"
    );
}

#[test]
fn every_accepted_key_is_documented_and_every_documented_key_is_accepted() {
    let doc = reference();
    let mut problems = Vec::new();
    for s in sections() {
        let Some(rows) = doc.get(&s.heading) else {
            continue;
        };
        let mut seen = BTreeSet::new();
        for r in rows {
            if !seen.insert(r.key.clone()) {
                problems.push(format!(
                    "line {}: {} is listed twice in {}",
                    r.line, r.key, s.heading
                ));
            }
            if !s.keys.contains(&r.key) {
                problems.push(format!(
                    "line {}: {} under {} is not a key the code accepts there (accepted: {:?})",
                    r.line, r.key, s.heading, s.keys
                ));
            }
        }
        for k in s.keys.difference(&seen) {
            problems.push(format!("{} accepts {k}, which has no row", s.heading));
        }
    }
    assert!(
        problems.is_empty(),
        "docs/SCENE.md:\n  {}",
        problems.join("\n  ")
    );
}

/// The parse error of `text` as a scene file, if any.
fn parse_error(text: &str) -> Option<String> {
    toml::from_str::<SceneFile>(text)
        .err()
        .map(|e| e.to_string())
}

#[test]
fn every_documented_key_parses_in_a_scene_file() {
    let doc = reference();
    let mut problems = Vec::new();
    for s in sections() {
        for prefix in &s.prefixes {
            // The parser refuses unknown keys in this table, so the test below means something.
            let bogus = format!("{prefix}no_such_key_here = 0\n");
            match parse_error(&bogus) {
                Some(e) if e.contains("unknown field") => {}
                other => problems.push(format!(
                    "{}: an unknown key is not refused ({other:?}):\n{bogus}",
                    s.heading
                )),
            }
            for r in doc.get(&s.heading).into_iter().flatten() {
                if r.key == "type" && s.heading.starts_with("`[[light]]`") {
                    continue; // the tag, already in the prefix
                }
                let value = literal_default(r).map_or("0".to_string(), |v| v.to_string());
                let text = format!("{prefix}{} = {value}\n", r.key);
                if let Some(e) = parse_error(&text)
                    && e.contains("unknown field")
                {
                    problems.push(format!("line {}: {} is refused: {e}", r.line, r.key));
                }
            }
        }
    }
    assert!(
        problems.is_empty(),
        "docs/SCENE.md:\n  {}",
        problems.join("\n  ")
    );
}

#[test]
fn every_light_type_has_a_table() {
    let e = parse_error("[[light]]\ntype = \"no_such_light\"\n")
        .expect("an unknown light type is refused");
    let expected = e
        .split("expected one of")
        .nth(1)
        .unwrap_or_else(|| panic!("the error lists the light types: {e}"));
    let code: BTreeSet<String> = expected
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|t| format!("`[[light]]` `type = \"{t}\"`"))
        .collect();
    let doc: BTreeSet<String> = reference()
        .into_keys()
        .filter(|h| h.starts_with("`[[light]]`"))
        .collect();
    assert_eq!(doc, code, "docs/SCENE.md: one table per light type");
}

// ---------------------------------------------------------------------------------------
// Defaults.

/// A value as JSON, for the comparisons below.
fn js<T: serde::Serialize>(v: T) -> Value {
    serde_json::to_value(v).unwrap()
}

/// The name of an enum's default variant as written in a scene file.
fn variant_name<T: Default + std::fmt::Debug>() -> Value {
    json!(format!("{:?}", T::default()).to_ascii_lowercase())
}

/// Builds a scene from `text`, written as `scene.toml` in `dir`.
fn build(dir: &Path, text: &str) -> Result<Scene, String> {
    let path = common::write_scene(dir, text);
    let spec = fumee::scene::read_scene_file(&path).map_err(|e| e.to_string())?;
    Scene::build(spec, &path).map_err(|e| e.to_string())
}

/// The full angle, degrees, of a cone of half-angle cosine `cos_half` (0 for 1).
fn full_angle_deg(cos_half: f32) -> f64 {
    2.0 * f64::from(cos_half.min(1.0)).acos().to_degrees()
}

/// What the code uses for each key left out, by table heading: read from `Default`
/// impls where the code has them, else from scenes built with the key absent.
fn code_defaults() -> BTreeMap<&'static str, Map<String, Value>> {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut out = BTreeMap::new();
    let obj = |v: Value| v.as_object().unwrap().clone();

    out.insert("`[cache]`", obj(js(CacheSettings::default())));

    // Render, output and camera: a scene with nothing in it.
    let empty = build(d, "").unwrap();
    let mut render = obj(js(&empty.settings));
    render.insert("png".into(), json!(empty.output.png));
    render.insert("exposure".into(), json!(empty.output.exposure));
    render.insert("false_colour".into(), json!(empty.output.false_colour));
    render.insert("luminance".into(), json!(empty.output.luminance));
    render.insert("aovs".into(), js(&empty.output.aovs));
    out.insert("`[render]`", render);
    let placed = build(d, "[camera]\nposition = [0, -5, 1]\nlook_at = [0, 0, 0]\n").unwrap();
    let c = &placed.camera;
    out.insert(
        "`[camera]`",
        obj(json!({
            "up": c.up.to_array(),
            "fov": f64::from(c.fov).to_degrees(),
            "resolution": [c.width, c.height],
            "pixel_filter": js(c.filter),
        })),
    );

    // Volumes: a box of smoke with a second grid for emission.
    let density = fumee::samples::constant_box("density", 0.1, [0.0; 3], [0; 3], [3; 3], 1.0);
    let heat = fumee::samples::constant_box("heat", 0.1, [0.0; 3], [0; 3], [3; 3], 1.0);
    fumee::vdb::write_float_grids(d.join("box.vdb"), &[density, heat]).unwrap();
    let nan = fumee::samples::constant_box("density", 0.1, [0.0; 3], [0; 3], [3; 3], f32::NAN);
    fumee::vdb::write_float_grids(d.join("nan.vdb"), &[nan]).unwrap();
    let smoke = build(d, "[[volume]]\nfile = \"box.vdb\"\n").unwrap();
    let m = &smoke.media[0];
    let nan_sanitized = build(d, "[[volume]]\nfile = \"nan.vdb\"\nsanitize = true\n");
    assert!(
        nan_sanitized.is_ok(),
        "a NaN grid loads with sanitize = true: {nan_sanitized:?}"
    );
    let nan_default = build(d, "[[volume]]\nfile = \"nan.vdb\"\n");
    out.insert(
        "`[[volume]]`",
        obj(json!({
            "albedo": (m.sigma_s_scale / m.sigma_t_scale).to_array(),
            "anisotropy": m.g,
            "voxel_centre": variant_name::<VoxelCentreSpec>(),
            "sanitize": nan_default.is_ok(),
        })),
    );
    let glowing = build(
        d,
        "[[volume]]\nfile = \"box.vdb\"\n[volume.emission]\ngrid = \"heat\"\n",
    )
    .unwrap();
    let e = glowing.media[0].emission.as_ref().unwrap().scale.to_array();
    out.insert(
        "`[volume.emission]`",
        obj(json!({ "scale": e, "colour": e })),
    );
    let t = fumee::scene::object_transform(
        Path::new("scene.toml"),
        "t",
        Some(&TransformSpec::default()),
    )
    .unwrap();
    let (scale, rotation, translation) = t.to_scale_rotation_translation();
    let (z, y, x) = rotation.to_euler(glam::EulerRot::ZYX);
    out.insert(
        "`[volume.transform]`, `[surface.transform]`",
        obj(json!({
            "translate": translation.to_array(),
            "rotate_deg": [x.to_degrees(), y.to_degrees(), z.to_degrees()],
            "scale": scale.to_array(),
        })),
    );

    // Lights, each given only its required keys.
    let lights = build(
        d,
        "[[light]]\ntype = \"sun\"\ndirection_to_sun = [0, 0, 1]\nirradiance = 1\n\
         [[light]]\ntype = \"point\"\nposition = [0, 0, 1]\npower = 1\n\
         [[light]]\ntype = \"spot\"\nposition = [0, 0, 1]\ndirection = [0, 0, -1]\npower = 1\n",
    )
    .unwrap();
    for l in &lights.lights.lights {
        match *l {
            Light::Sun { cos_half, .. } => {
                out.insert(
                    "`[[light]]` `type = \"sun\"`",
                    obj(json!({ "angle_deg": full_angle_deg(cos_half) })),
                );
            }
            Light::Point { radius, .. } => {
                out.insert(
                    "`[[light]]` `type = \"point\"`",
                    obj(json!({ "radius": radius })),
                );
            }
            Light::Spot {
                radius,
                cos_outer,
                smooth,
                ..
            } => {
                out.insert(
                    "`[[light]]` `type = \"spot\"`",
                    obj(json!({
                        "radius": radius,
                        "cone_deg": full_angle_deg(cos_outer),
                        "blend": smooth / (1.0 - cos_outer),
                    })),
                );
            }
            _ => {}
        }
    }

    out.insert(
        "`[[surface]]`",
        obj(json!({ "up_axis": variant_name::<UpAxis>() })),
    );
    let quad = build(
        d,
        "[[quad]]\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\n",
    )
    .unwrap();
    let mat = &quad.surfaces.materials()[0];
    out.insert(
        "`[[quad]]`",
        obj(json!({ "albedo": mat.albedo, "emission": mat.emission, "sign": quad.legibility.is_some() })),
    );
    let soot = build(d, "[[volume]]\nfile = \"box.vdb\"\nsoot_density = true\n").unwrap();
    let v = out.get_mut("`[[volume]]`").unwrap();
    // Without the key the grid is not read as soot: its σ_t scale is not the soot one.
    v.insert(
        "soot_density".into(),
        json!(smoke.media[0].sigma_t_scale == soot.media[0].sigma_t_scale),
    );
    v.insert(
        "mass_extinction".into(),
        json!(soot.media[0].sigma_t_scale.to_array()),
    );
    let vis = build(d, "[visibility]\n").unwrap();
    out.insert("`[visibility]`", obj(js(vis.visibility.as_ref().unwrap())));
    let signed = build(
        d,
        "[[quad]]\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\nsign = true\n",
    )
    .unwrap();
    let l = signed.legibility.as_ref().unwrap();
    out.insert(
        "`[legibility]`",
        obj(json!({ "threshold": l.threshold, "ring_px": l.ring_px, "gap_px": l.gap_px })),
    );

    // A sequence of three steps on disk.
    for n in 1..=3 {
        let g = fumee::samples::constant_box("density", 0.1, [0.0; 3], [0; 3], [3; 3], 1.0);
        fumee::vdb::write_float_grids(d.join(format!("step_{n:04}.vdb")), &[g]).unwrap();
    }
    let scene = common::write_scene(d, "[[volume]]\nfile = \"step_####.vdb\"\n[sequence]\n");
    let plan = fumee::sequence::plan(&fumee::sequence::SequenceArgs {
        scene,
        ..Default::default()
    })
    .unwrap();
    out.insert(
        "`[sequence]`",
        obj(json!({
            "step": plan.all_frames[1] - plan.all_frames[0],
            "time_map": variant_name::<TimeMap>(),
            "steps_per_frame": plan.frames[1].time - plan.frames[0].time,
            "output": plan.output_text,
            "fps": plan.fps,
            "vary_seed": plan.vary_seed,
        })),
    );
    out
}

/// Whether a documented default equals the code's value: numbers to 1e-6 relative (the
/// code holds f32), one number for an RGB or vector of that number in every channel.
fn same(doc: &toml::Value, code: &Value) -> bool {
    let num = |v: &toml::Value| match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    };
    match (doc, code) {
        (toml::Value::Boolean(a), Value::Bool(b)) => a == b,
        (toml::Value::String(a), Value::String(b)) => a == b,
        (toml::Value::Array(a), Value::Array(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| same(x, y))
        }
        (d, Value::Array(b)) if num(d).is_some() => !b.is_empty() && b.iter().all(|y| same(d, y)),
        (d, Value::Number(n)) => match (num(d), n.as_f64()) {
            (Some(a), Some(b)) => (a - b).abs() <= 1e-6 * a.abs().max(b.abs()).max(1.0),
            _ => false,
        },
        _ => false,
    }
}

#[test]
fn documented_defaults_are_the_code_defaults() {
    let doc = reference();
    let code = code_defaults();
    let mut problems = Vec::new();
    let mut checked = 0;
    for (heading, rows) in &doc {
        for r in rows {
            let Some(value) = literal_default(r) else {
                continue;
            };
            match code.get(heading.as_str()).and_then(|m| m.get(&r.key)) {
                Some(c) if same(&value, c) => checked += 1,
                Some(c) => problems.push(format!(
                    "line {}: {} {}: documented default {value}, the code uses {c}",
                    r.line, heading, r.key
                )),
                None => problems.push(format!(
                    "line {}: {} {}: default {value} documented, but this test does not read the code's (add it to code_defaults)",
                    r.line, heading, r.key
                )),
            }
        }
    }
    assert!(
        problems.is_empty(),
        "docs/SCENE.md:\n  {}",
        problems.join("\n  ")
    );
    assert!(checked > 50, "only {checked} defaults checked");
}

#[test]
fn the_reference_parser_reads_rows_and_literals() {
    let t = parse_reference(
        "## `[x]`\n\n| key | default | unit | meaning |\n|---|---|---|---|\n| `a` | `[1, 2]` | m | A |\n| `b` | chosen | — | B |\n",
    );
    let rows = &t["`[x]`"];
    assert_eq!(rows.len(), 2);
    assert_eq!(
        literal_default(&rows[0]),
        Some(toml::Value::Array(vec![1.into(), 2.into()]))
    );
    assert_eq!(literal_default(&rows[1]), None);
    assert!(same(
        &toml::Value::Float(0.8),
        &json!([0.8f32, 0.8f32, 0.8f32])
    ));
    assert!(!same(&toml::Value::Integer(64), &json!(65)));
}
