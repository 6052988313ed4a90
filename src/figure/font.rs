//! The font every figure's text is drawn in.
//!
//! Text needs a TrueType font; plotters' pure-Rust `ab_glyph` renderer is
//! used so nothing links against the system's font libraries. The font is
//! read at run time from `EXOBENCH_FONT` or the usual places of DejaVu Sans
//! and Liberation Sans; without one, [`super::draw`] says so and writes
//! nothing, and the report lists the figures it could not draw.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::style::FontStyle;

const FONT_PATHS: [&str; 6] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
];

/// Registers a font with plotters once; the path used, or why none.
pub fn font() -> std::result::Result<&'static Path, &'static str> {
    static FONT: OnceLock<std::result::Result<PathBuf, &'static str>> = OnceLock::new();
    FONT.get_or_init(|| {
        let candidates: Vec<PathBuf> = std::env::var_os("EXOBENCH_FONT")
            .map(PathBuf::from)
            .into_iter()
            .chain(FONT_PATHS.iter().map(PathBuf::from))
            .collect();
        for p in candidates {
            if let Ok(bytes) = std::fs::read(&p) {
                // plotters keeps fonts for the whole process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(p);
                }
            }
        }
        Err("no TrueType font found (set EXOBENCH_FONT to a .ttf file)")
    })
    .as_ref()
    .map(PathBuf::as_path)
    .map_err(|e| *e)
}
