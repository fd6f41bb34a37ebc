//! The font of fumee's charts (`fumee sweep`, the legibility curve of `fumee sequence`):
//! plotters is built without `ttf` (font-kit, which looks fonts up through fontconfig)
//! and with `ab_glyph`, which needs a font registered from bytes. fumee reads DejaVu
//! Sans from the Debian package `fonts-dejavu-core`, or the TTF named by
//! `FUMEE_CHART_FONT`; `FUMEE_CHART_FONT=none` draws charts without text.

use plotters::style::FontStyle;
use std::sync::OnceLock;

/// Where DejaVu Sans is on Debian (fonts-dejavu-core) and a few other systems.
const FONT_CANDIDATES: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Registers the chart font once; `Err(why)` when there is none.
pub fn chart_font() -> Result<(), String> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let choice = std::env::var("FUMEE_CHART_FONT").ok();
        if choice.as_deref() == Some("none") {
            return Err("FUMEE_CHART_FONT=none: charts drawn without text".into());
        }
        let paths: Vec<String> = match &choice {
            Some(p) => vec![p.clone()],
            None => FONT_CANDIDATES.iter().map(|s| s.to_string()).collect(),
        };
        for p in &paths {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(format!(
            "no chart font ({}): charts drawn without text; install fonts-dejavu-core or set FUMEE_CHART_FONT=FILE.ttf",
            paths.join(", ")
        ))
    })
    .clone()
}
