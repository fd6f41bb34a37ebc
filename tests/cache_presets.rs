//! The `[cache]` presets: how a table's `preset` fills the keys it leaves out, and that
//! `fumee bench presets` measures every choice on which the presets differ.

use fumee::bench::PRESET_CHOICES;
use fumee::scene::{CachePreset, CacheSettings};

#[test]
fn the_thesis_preset_fills_the_keys_a_cache_table_leaves_out() {
    use fumee::scene::SceneFile;
    let parse = |cache: &str| -> CacheSettings {
        let f: SceneFile = toml::from_str(&format!("[cache]\n{cache}\n")).unwrap();
        f.cache.unwrap().settings
    };
    assert_eq!(parse(""), CacheSettings::default());
    assert_eq!(parse("preset = \"default\""), CacheSettings::default());
    assert_eq!(parse("preset = \"thesis\""), CacheSettings::thesis());
    let t = parse("preset = \"thesis\"\nlattice = true\ndirections = 64");
    assert_eq!(t.preset, CachePreset::Thesis);
    assert!(t.lattice);
    assert_eq!(t.directions, 64);
    assert_eq!(
        t,
        CacheSettings {
            lattice: true,
            directions: 64,
            ..CacheSettings::thesis()
        }
    );
    // Every key the thesis preset sets differs from the default's value: a preset that
    // equals the default would measure nothing.
    assert_ne!(
        CacheSettings::thesis().direct,
        CacheSettings::default().direct
    );
    assert!(CacheSettings::thesis().max_optical_radius.is_infinite());
}

#[test]
fn the_presets_bench_measures_every_choice_the_presets_differ_on() {
    let (default, thesis) = (CacheSettings::default(), CacheSettings::thesis());
    let mut all = default.clone();
    for c in &PRESET_CHOICES {
        // Each choice changes something on its own, and its text names the values.
        let mut one = default.clone();
        (c.apply)(&mut one, &thesis);
        assert_ne!(one, default, "{} changes nothing", c.name);
        // The keys as written are the settings applied.
        let parse = |keys: &str| -> CacheSettings {
            let f: fumee::scene::SceneFile =
                toml::from_str(&format!("[cache]\n{}\n", keys.replace(", ", "\n"))).unwrap();
            f.cache.unwrap().settings
        };
        assert_eq!(parse(c.thesis), one, "{}", c.name);
        assert_eq!(parse(c.default), default, "{}", c.name);
        (c.apply)(&mut all, &thesis);
    }
    // Together they are the whole difference (but the preset's name itself, and the
    // analysis of the scene, which the thesis preset leaves off: `auto`).
    assert_eq!(
        CacheSettings {
            preset: CachePreset::Thesis,
            auto: false,
            ..all
        },
        thesis
    );
}
